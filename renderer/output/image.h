// A rendered image: interleaved float channels over a data window inside the full
// frame, plus per-channel storage format and metadata. Plain data.
#pragma once
#include <cstdlib>
#include <map>
#include <new>
#include <memory>
#include <string>
#include <vector>

#include <sys/mman.h>

namespace inkray::output {

// Asks for transparent huge pages where the system has them (a hint: no error).
inline void adviseHugePages(void* p, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
    madvise(p, bytes, MADV_HUGEPAGE);
#else
    (void)p, (void)bytes;
#endif
}

// An allocator that leaves new floats uninitialized, so that large frame buffers
// are first touched (and zeroed) by the worker threads that fill them.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    DefaultInitAllocator() = default;
    template <class U>
    DefaultInitAllocator(const DefaultInitAllocator<U>&) {}
    // Large buffers (a frame's image, its filtered sums) on 2 MB boundaries and
    // marked for transparent huge pages: a fresh 1080p frame is otherwise thousands
    // of page faults at its first touch, a fifth of the render in a virtual machine.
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
using FloatBuffer = std::vector<float, DefaultInitAllocator<float>>;

enum class ChannelFormat { Half, Float };

struct Image {
    int fullWidth = 0, fullHeight = 0;  // the whole frame (Format)
    int x = 0, y = 0;                   // data window origin (crop)
    int width = 0, height = 0;          // data window size
    std::vector<std::string> channelNames;
    std::vector<ChannelFormat> formats;
    FloatBuffer pixels;  // width * height * channels
    std::map<std::string, std::string> metadata;

    int channels() const { return int(channelNames.size()); }
    float* at(int px, int py) { return &pixels[(size_t(py) * size_t(width) + size_t(px)) * size_t(channels())]; }
    const float* at(int px, int py) const {
        return &pixels[(size_t(py) * size_t(width) + size_t(px)) * size_t(channels())];
    }
    int channelIndex(const std::string& name) const {
        for (size_t i = 0; i < channelNames.size(); ++i)
            if (channelNames[i] == name) return int(i);
        return -1;
    }
};

}  // namespace inkray::output
