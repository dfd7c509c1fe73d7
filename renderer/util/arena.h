// A monotonic arena for many small vectors that live as long as one structure
// (a stroke layer's grid of line samples): blocks on transparent huge pages,
// released all at once (and kept, a few, for the next arena). Growing vectors
// leave their old storage behind (at most about as much again), but a fresh block
// costs a few page faults instead of a thousand: on the development machine a
// first touch of a 4 KB page costs about 8 us.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <memory>
#include <mutex>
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
        for (const Block& b : blocks_) release(b);
    }
    void* allocate(std::size_t bytes, std::size_t align) {
        std::size_t at = (used_ + align - 1) / align * align;
        if (!top_ || at + bytes > size_) {
            size_ = std::max(kBlock, (bytes + kBlock - 1) / kBlock * kBlock);
            top_ = static_cast<char*>(obtain(size_));
            blocks_.push_back({top_, size_});
            at = 0;
        }
        used_ = at + bytes;
        return top_ + at;
    }

private:
    static constexpr std::size_t kBlockAlign = std::size_t(2) << 20, kBlock = std::size_t(4) << 20;
    // Standard blocks freed by arenas are kept (up to kKept of them) for the next
    // arena: a warm process reuses memory already backed instead of faulting in
    // new pages.
    static constexpr std::size_t kKept = 16;
    struct Block {
        void* p;
        std::size_t size;
    };
    struct Kept {
        std::mutex m;
        std::vector<void*> blocks;
        ~Kept() {
            for (void* b : blocks) std::free(b);
        }
    };
    static Kept& kept() {
        static Kept k;
        return k;
    }
    static void* obtain(std::size_t size) {
        if (size == kBlock) {
            Kept& k = kept();
            std::lock_guard<std::mutex> lock(k.m);
            if (!k.blocks.empty()) {
                void* p = k.blocks.back();
                k.blocks.pop_back();
                return p;
            }
        }
        void* p = std::aligned_alloc(kBlockAlign, size);
        if (!p) throw std::bad_alloc();
        adviseHugePages(p, size);
        return p;
    }
    static void release(const Block& b) {
        if (b.size == kBlock) {
            Kept& k = kept();
            std::lock_guard<std::mutex> lock(k.m);
            if (k.blocks.size() < kKept) return k.blocks.push_back(b.p);
        }
        std::free(b.p);
    }
    std::vector<Block> blocks_;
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
