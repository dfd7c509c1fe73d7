// The renderer's one door to OpenImageIO. OIIO (as Debian builds it) pulls in some
// 260 shared libraries (OpenCV, FFmpeg, DCMTK, ...), whose loading and static
// initializers cost a quarter of a second, so it is not linked into the renderer:
// it lives in libinkray_oiio.so (renderer/oiio/backend.cpp), opened on first use,
// next to the executable. A render that writes EXR (written with OpenEXR
// directly, output/image_io.cpp) and reads no texture never opens it.
#pragma once
#include <string>
#include <vector>

#include "output/image.h"

namespace inkray::output {

// How a non-EXR file stores its pixels (the pixels handed over are floats).
enum class StoredAs { UInt8, UInt16, Float };

struct PlainSpec {
    int width = 0, height = 0, channels = 0;
    StoredAs stored = StoredAs::UInt8;
    int alphaChannel = -1;
    std::string colorSpace;  // "oiio:ColorSpace"
    std::map<std::string, std::string> attributes;
};

// Texture lookup options (RSL texture() / environment() parameters).
struct TextureQuery {
    float sblur = 0, tblur = 0, swidth = 1, twidth = 1, fill = 0;
    int firstChannel = 0;
};

// ImageBufAlgo::compare's figures (idiff's), for `render diff`.
struct CompareStats {
    double meanError = 0, rmsError = 0, psnr = 0, maxError = 0;
    int maxX = 0, maxY = 0, maxChannel = 0;
    size_t warned = 0, failed = 0;
};

class OiioBackend {
public:
    static constexpr int kAbi = 2;  // bumped when this interface changes
    virtual ~OiioBackend() = default;
    virtual int abi() const = 0;
    // Encodes `pixels` (floats, spec.channels per pixel) in the format of `path`'s
    // extension into `bytes`; "" or the reason it failed. In memory where the
    // format's writer allows; otherwise the file is written at `path` (a scratch
    // name) and read back, so the caller writes the bytes out either way.
    virtual std::string encode(const std::string& path, const PlainSpec& spec, const float* pixels,
                               std::vector<unsigned char>& bytes) = 0;
    // Reads any image OIIO reads as floats into `out`; "" or the reason.
    virtual std::string read(const std::string& path, Image& out) = 0;
    // Filtered lookups through OIIO's process-wide texture system (automip on),
    // periodic wrap; false when the file cannot be read.
    virtual bool texture(const std::string& file, const TextureQuery& q, float s, float t, float dsdx, float dtdx,
                         float dsdy, float dtdy, int channels, float* result) = 0;
    virtual bool environment(const std::string& file, const TextureQuery& q, const float direction[3], int channels,
                             float* result) = 0;
    // Two images of the same size and channels compared as idiff does.
    virtual CompareStats compare(const Image& a, const Image& b, float failThreshold, float warnThreshold) = 0;
    // |a - b| written to `path`; "" or the reason.
    virtual std::string writeDifference(const Image& a, const Image& b, const std::string& path) = 0;
    // Forgets cached textures whose files changed on disk.
    virtual void refreshTextures() = 0;
};

// The backend, opened on first use (thread-safe). Throws InkrayError (kExitIO)
// naming the library and the loader's reason when it cannot be opened.
OiioBackend& oiioBackend();
// The same without throwing: nullptr, and the reason in *why.
OiioBackend* oiioBackendOrNull(std::string* why = nullptr);
// Whether this process has opened it (for tests of the lazy load).
bool oiioBackendLoaded();

}  // namespace inkray::output

// The one symbol libinkray_oiio.so exports.
extern "C" inkray::output::OiioBackend* inkray_oiio_backend();
