// A monotonic arena for many small vectors that live as long as one structure
// (a stroke layer's grid of line samples): blocks on transparent huge pages,
// freed all at once. Growing vectors leave their old storage behind (at most about
// as much again), but a fresh block costs a few page faults instead of a thousand:
// on the development machine a first touch of a 4 KB page costs about 8 us.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>
#include <vector>

#include "util/big_buffer.h"

namespace inkray {

class MonotonicArena {
public:
    MonotonicArena() = default;
    MonotonicArena(const MonotonicArena&) = delete;
    MonotonicArena& operator=(const MonotonicArena&) = delete;
    ~MonotonicArena() {
        for (void* b : blocks_) std::free(b);
    }
    void* allocate(std::size_t bytes, std::size_t align) {
        std::size_t at = (used_ + align - 1) / align * align;
        if (!top_ || at + bytes > size_) {
            size_ = std::max(kBlock, (bytes + kBlock - 1) / kBlock * kBlock);
            top_ = static_cast<char*>(std::aligned_alloc(kBlockAlign, size_));
            if (!top_) throw std::bad_alloc();
            adviseHugePages(top_, size_);
            blocks_.push_back(top_);
            at = 0;
        }
        used_ = at + bytes;
        return top_ + at;
    }

private:
    static constexpr std::size_t kBlockAlign = std::size_t(2) << 20, kBlock = std::size_t(4) << 20;
    std::vector<void*> blocks_;
    char* top_ = nullptr;
    std::size_t used_ = 0, size_ = 0;
};

// An allocator drawing from a MonotonicArena (deallocation is a no-op).
template <class T>
struct ArenaAllocator {
    using value_type = T;
    MonotonicArena* arena;
    explicit ArenaAllocator(MonotonicArena* a) : arena(a) {}
    template <class U>
    ArenaAllocator(const ArenaAllocator<U>& o) : arena(o.arena) {}
    T* allocate(std::size_t n) { return static_cast<T*>(arena->allocate(n * sizeof(T), alignof(T))); }
    void deallocate(T*, std::size_t) {}
    template <class U>
    bool operator==(const ArenaAllocator<U>& o) const { return arena == o.arena; }
    template <class U>
    bool operator!=(const ArenaAllocator<U>& o) const { return arena != o.arena; }
};

}  // namespace inkray
