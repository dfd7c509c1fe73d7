// Colour management through OpenColorIO: the config built into the binary (see
// ocio/inkray.ocio), or $OCIO, or an explicit file.
#pragma once
#include <memory>
#include <string>
#include <vector>

namespace inkray::output {

class ColorManager {
public:
    // `configPath` empty: $OCIO if set, else the built-in config. Throws InkrayError
    // (kExitIO) when a config cannot be read.
    explicit ColorManager(const std::string& configPath = "");
    ~ColorManager();

    // Scene-linear RGB (interleaved, `channels` per pixel, colour in the first three)
    // to the display/view encoding, in place. Empty names: the config's defaults.
    void toDisplay(float* pixels, size_t count, int channels, const std::string& display = "",
                   const std::string& view = "") const;

    std::string description() const;  // "built-in", or the file name
    std::string defaultDisplay() const;
    std::string defaultView() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The text of the built-in config (embedded at build time).
const char* builtinOcioConfig();

}  // namespace inkray::output
