// A rendered image: interleaved float channels over a data window inside the full
// frame, plus per-channel storage format and metadata. Plain data.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace inkray::output {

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
