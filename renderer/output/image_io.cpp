#include "output/image_io.h"

#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "util/diagnostics.h"

namespace inkray::output {

namespace fs = std::filesystem;
OIIO_NAMESPACE_USING

namespace {

std::string extensionOf(const std::string& path) {
    std::string e = fs::path(path).extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return e;
}

}  // namespace

bool isDisplayFormat(const std::string& path) {
    std::string e = extensionOf(path);
    return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".tif" || e == ".tiff" || e == ".bmp" || e == ".tga";
}

void writeImage(const std::string& path, const Image& image, const ColorManager& color) {
    fs::path target(path);
    fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) ioError("cannot write '" + path + "': directory '" + dir.string() + "' does not exist");
    std::string ext = extensionOf(path);
    if (ext.empty()) ioError("cannot write '" + path + "': the file name has no extension");
    // The temporary keeps the extension so OIIO picks the same format.
    fs::path tmp = dir / ("." + target.stem().string() + ".tmp" + std::to_string(getpid()) + ext);

    ImageSpec spec;
    std::vector<float> pixels;
    const bool display = isDisplayFormat(path);
    if (display) {
        // Colour channels R G B (A) through the display transform, unpremultiplied.
        int r = image.channelIndex("R"), g = image.channelIndex("G"), b = image.channelIndex("B"),
            a = image.channelIndex("A");
        int nc = r >= 0 && g >= 0 && b >= 0 ? (a >= 0 ? 4 : 3) : std::min(image.channels(), 4);
        if (r < 0 && nc == 4) nc = 3;
        size_t n = size_t(image.width) * size_t(image.height);
        pixels.resize(n * size_t(nc));
        for (size_t p = 0; p < n; ++p) {
            const float* s = &image.pixels[p * size_t(image.channels())];
            float* d = &pixels[p * size_t(nc)];
            if (r >= 0 && g >= 0 && b >= 0) {
                float alpha = a >= 0 ? s[a] : 1.f;
                float inv = alpha > 1e-6f ? 1.f / alpha : 0.f;
                d[0] = s[r] * (a >= 0 ? inv : 1.f), d[1] = s[g] * (a >= 0 ? inv : 1.f), d[2] = s[b] * (a >= 0 ? inv : 1.f);
                if (nc == 4) d[3] = alpha;
            } else {
                for (int c = 0; c < nc; ++c) d[c] = s[c];
            }
        }
        if (r >= 0 && g >= 0 && b >= 0) color.toDisplay(pixels.data(), n, nc);
        spec = ImageSpec(image.width, image.height, nc, ext == ".tif" || ext == ".tiff" ? TypeDesc::UINT16 : TypeDesc::UINT8);
        if (nc == 4) spec.alpha_channel = 3;
        spec.attribute("oiio:ColorSpace", nc >= 3 && r >= 0 ? "sRGB" : "raw");
    } else {
        spec = ImageSpec(image.width, image.height, image.channels(), TypeDesc::FLOAT);
        spec.channelnames = image.channelNames;
        spec.channelformats.clear();
        for (ChannelFormat f : image.formats) spec.channelformats.push_back(f == ChannelFormat::Half ? TypeDesc::HALF : TypeDesc::FLOAT);
        spec.x = image.x, spec.y = image.y;
        spec.full_x = 0, spec.full_y = 0, spec.full_width = image.fullWidth, spec.full_height = image.fullHeight;
        spec.alpha_channel = image.channelIndex("A");
        spec.z_channel = image.channelIndex("Z");
        spec.attribute("compression", "zip");
        spec.attribute("oiio:ColorSpace", "lin_rec709");
        pixels.assign(image.pixels.begin(), image.pixels.end());
    }
    for (auto& [k, v] : image.metadata) spec.attribute(k, v);
    auto out = ImageOutput::create(tmp.string());
    if (!out) ioError("cannot write '" + path + "': " + OIIO::geterror());
    if (!out->open(tmp.string(), spec)) {
        std::string err = out->geterror();
        fs::remove(tmp, ec);
        ioError("cannot write '" + path + "': " + err);
    }
    bool ok = out->write_image(TypeDesc::FLOAT, pixels.data());
    std::string err = ok ? "" : out->geterror();
    ok = out->close() && ok;
    if (!ok) {
        if (err.empty()) err = out->geterror();
        fs::remove(tmp, ec);
        ioError("cannot write '" + path + "': " + err);
    }
    fs::rename(tmp, target, ec);
    if (ec) {
        fs::remove(tmp, ec);
        ioError("cannot write '" + path + "': " + ec.message());
    }
}

Image readImage(const std::string& path) {
    auto in = ImageInput::open(path);
    if (!in) ioError("cannot read '" + path + "': " + OIIO::geterror());
    const ImageSpec& spec = in->spec();
    Image img;
    img.width = spec.width, img.height = spec.height, img.x = spec.x, img.y = spec.y;
    img.fullWidth = spec.full_width, img.fullHeight = spec.full_height;
    img.channelNames = spec.channelnames;
    for (int c = 0; c < spec.nchannels; ++c)
        img.formats.push_back(spec.channelformat(c) == TypeDesc::HALF ? ChannelFormat::Half : ChannelFormat::Float);
    img.pixels.resize(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
    if (!in->read_image(0, 0, 0, spec.nchannels, TypeDesc::FLOAT, img.pixels.data()))
        ioError("cannot read '" + path + "': " + in->geterror());
    for (const auto& p : spec.extra_attribs) img.metadata[p.name().string()] = p.get_string();
    return img;
}

}  // namespace inkray::output
