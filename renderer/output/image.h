// A rendered image: interleaved float channels over a data window inside the full
// frame, plus per-channel storage format and metadata. Plain data.
#pragma once
#include <cstdlib>
#include <map>
#include <new>
#include <memory>
#include <string>
#include <vector>

#include "util/big_buffer.h"

namespace inkray::output {

using inkray::DefaultInitAllocator;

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
