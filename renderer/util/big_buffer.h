// Large scratch and frame buffers: an allocator that leaves new elements
// uninitialized and puts large blocks on transparent huge pages.
#pragma once
#include <cstdlib>
#include <memory>
#include <new>
#include <utility>

#include <sys/mman.h>

namespace inkray {

// Asks for transparent huge pages where the system has them (a hint: no error).
inline void adviseHugePages(void* p, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
    madvise(p, bytes, MADV_HUGEPAGE);
#else
    (void)p, (void)bytes;
#endif
}

// An allocator that leaves new elements uninitialized, so that large buffers are
// first touched (and zeroed) by the worker threads that fill them.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    DefaultInitAllocator() = default;
    template <class U>
    DefaultInitAllocator(const DefaultInitAllocator<U>&) {}
    // Large buffers (a frame's image, its filtered sums, a stroke layer's tables) on
    // 2 MB boundaries and marked for transparent huge pages: a fresh 1080p frame is
    // otherwise thousands of page faults at its first touch, a fifth of the render
    // in a virtual machine (about 8 us a 4 KB page on the development machine).
    static constexpr std::size_t kHuge = std::size_t(2) << 20;
    T* allocate(std::size_t n) {
        const std::size_t bytes = n * sizeof(T);
        if (bytes < 2 * kHuge) return std::allocator<T>::allocate(n);
        const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
        void* p = std::aligned_alloc(kHuge, rounded);
        if (!p) throw std::bad_alloc();
        adviseHugePages(p, rounded);
        return static_cast<T*>(p);
    }
    void deallocate(T* p, std::size_t n) {
        if (n * sizeof(T) < 2 * kHuge) return std::allocator<T>::deallocate(p, n);
        std::free(p);
    }
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

}  // namespace inkray
