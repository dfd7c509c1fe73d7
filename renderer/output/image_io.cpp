#include "output/image_io.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <thread>

#include "output/oiio_backend.h"
#include "util/atomic_write.h"
#include "util/diagnostics.h"

namespace inkray::output {

namespace fs = std::filesystem;

namespace {

std::string extensionOf(const std::string& path) {
    std::string e = fs::path(path).extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return e;
}

// OpenEXR's output stream into memory (the file is then written whole, checked).
class MemoryStream final : public Imf::OStream {
public:
    explicit MemoryStream(std::vector<unsigned char>& bytes) : Imf::OStream("memory"), bytes_(bytes) {}
    void write(const char c[], int n) override {
        if (pos_ + uint64_t(n) > bytes_.size()) bytes_.resize(size_t(pos_) + size_t(n));
        std::memcpy(bytes_.data() + pos_, c, size_t(n));
        pos_ += uint64_t(n);
    }
    uint64_t tellp() override { return pos_; }
    void seekp(uint64_t pos) override { pos_ = pos; }

private:
    std::vector<unsigned char>& bytes_;
    uint64_t pos_ = 0;
};

// EXR with OpenEXR itself (no OIIO to load): the channels in the image's order,
// half or float each, ZIP compression, the crop as the data window inside the
// full frame's display window, and the metadata as string attributes.
std::string encodeExr(const Image& image, std::vector<unsigned char>& bytes) {
    try {
        const Imath::Box2i display(Imath::V2i(0, 0), Imath::V2i(std::max(image.fullWidth, 1) - 1,
                                                               std::max(image.fullHeight, 1) - 1));
        const Imath::Box2i data(Imath::V2i(image.x, image.y),
                                Imath::V2i(image.x + image.width - 1, image.y + image.height - 1));
        Imf::Header header(display, data);
        header.compression() = Imf::ZIP_COMPRESSION;
        header.insert("oiio:ColorSpace", Imf::StringAttribute("lin_rec709"));
        for (const auto& [k, v] : image.metadata) header.insert(k, Imf::StringAttribute(v));
        const int nc = image.channels();
        const size_t w = size_t(image.width), n = w * size_t(image.height);
        // One plane per channel in its stored type (OpenEXR writes without converting).
        std::vector<std::vector<Imath::half>> halves{size_t(nc)};
        std::vector<std::vector<float>> floats{size_t(nc)};
        Imf::FrameBuffer fb;
        for (int c = 0; c < nc; ++c) {
            const bool half = size_t(c) < image.formats.size() && image.formats[size_t(c)] == ChannelFormat::Half;
            const std::string& name = image.channelNames[size_t(c)];
            header.channels().insert(name, Imf::Channel(half ? Imf::HALF : Imf::FLOAT));
            const size_t bytes = half ? sizeof(Imath::half) : sizeof(float);
            char* plane;
            if (half) {
                halves[size_t(c)].resize(n);
                for (size_t p = 0; p < n; ++p) halves[size_t(c)][p] = Imath::half(image.pixels[p * size_t(nc) + size_t(c)]);
                plane = reinterpret_cast<char*>(halves[size_t(c)].data());
            } else {
                floats[size_t(c)].resize(n);
                for (size_t p = 0; p < n; ++p) floats[size_t(c)][p] = image.pixels[p * size_t(nc) + size_t(c)];
                plane = reinterpret_cast<char*>(floats[size_t(c)].data());
            }
            // OpenEXR addresses pixel (x, y) of the data window at base + x xStride + y
            // yStride; formed as an integer, since that origin may lie before the plane.
            const uintptr_t origin = reinterpret_cast<uintptr_t>(plane) - uintptr_t(image.x) * bytes -
                                     uintptr_t(image.y) * bytes * w;
            fb.insert(name, Imf::Slice(half ? Imf::HALF : Imf::FLOAT, reinterpret_cast<char*>(origin), bytes, bytes * w));
        }
        MemoryStream stream(bytes);
        Imf::OutputFile out(stream, header);
        out.setFrameBuffer(fb);
        out.writePixels(image.height);
        return "";
    } catch (const std::exception& e) {
        return e.what();
    }
}

}  // namespace

void setWriterThreads(int threads) {
    Imf::setGlobalThreadCount(threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency())));
}

bool isDisplayFormat(const std::string& path) {
    std::string e = extensionOf(path);
    return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".tif" || e == ".tiff" || e == ".bmp" || e == ".tga";
}

void checkCanWrite(const std::string& path) {
    const fs::path target(path);
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) ioError("cannot write '" + path + "': directory '" + dir.string() + "' does not exist");
    if (fs::is_directory(target, ec)) ioError("cannot write '" + path + "': it is a folder");
    // The file is written beside its name and renamed into place: the folder must
    // take new files.
    // (A probe file rather than access(): root passes access() on read-only folders,
    // but not on a read-only filesystem.)
    const fs::path probe = dir / (".inkray-probe-" + std::to_string(getpid()));
    const int fd = ::open(probe.c_str(), O_CREAT | O_EXCL | O_WRONLY | O_CLOEXEC, 0600);
    if (fd < 0 && errno != EEXIST)
        ioError("cannot write '" + path + "': folder '" + dir.string() + "': " + std::strerror(errno));
    if (fd >= 0) ::close(fd), ::unlink(probe.c_str());
}

void writeImage(const std::string& path, const Image& image, const ColorManager& color) {
    fs::path target(path);
    fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::error_code ec;
    checkCanWrite(path);
    std::string ext = extensionOf(path);
    if (ext.empty()) ioError("cannot write '" + path + "': the file name has no extension");
    // Encoded in memory, then written whole (util/atomic_write.h). The scratch name
    // keeps the extension, for writers OIIO cannot point at memory.
    const std::string scratch = util::temporaryNameFor(path);
    std::vector<unsigned char> bytes;
    std::string err;
    if (ext == ".exr") {
        err = encodeExr(image, bytes);
    } else {
        PlainSpec spec;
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
            spec.width = image.width, spec.height = image.height, spec.channels = nc;
            spec.stored = ext == ".tif" || ext == ".tiff" ? StoredAs::UInt16 : StoredAs::UInt8;
            if (nc == 4) spec.alphaChannel = 3;
            spec.colorSpace = nc >= 3 && r >= 0 ? "sRGB" : "raw";
        } else {
            // Another float format (e.g. .hdr, .pfm): the channels as they are.
            spec.width = image.width, spec.height = image.height, spec.channels = image.channels();
            spec.stored = StoredAs::Float;
            spec.alphaChannel = image.channelIndex("A");
            spec.colorSpace = "lin_rec709";
            pixels.assign(image.pixels.begin(), image.pixels.end());
        }
        spec.attributes = image.metadata;
        std::string why;
        OiioBackend* oiio = oiioBackendOrNull(&why);
        err = oiio ? oiio->encode(scratch, spec, pixels.data(), bytes) : why;
    }
    if (!err.empty()) {
        fs::remove(scratch, ec);
        ioError("cannot write '" + path + "': " + err);
    }
    util::writeFileAtomically(path, bytes.data(), bytes.size());
}

Image readImage(const std::string& path) {
    Image img;
    const std::string err = oiioBackend().read(path, img);
    if (!err.empty()) ioError("cannot read '" + path + "': " + err);
    return img;
}

}  // namespace inkray::output
