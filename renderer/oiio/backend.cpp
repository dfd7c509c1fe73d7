// libinkray_oiio.so: OpenImageIO behind output/oiio_backend.h, opened by the
// renderer on first use (image formats other than EXR, textures, `render diff`).
// It only fills plain data: no call back into the renderer.
// (Imath before OIIO's texture header, which otherwise declares a stand-in V3f.)
#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/texture.h>

#include <algorithm>
#include <atomic>
#include <unordered_map>

#include "output/oiio_backend.h"
#include "util/files.h"

namespace {

using inkray::output::CompareStats;
using inkray::output::Image;
using inkray::output::OiioBackend;
using inkray::output::PlainSpec;
using inkray::output::StoredAs;
using inkray::output::TextureQuery;

class Backend final : public OiioBackend {
public:
    int abi() const override { return kAbi; }

    std::string encode(const std::string& path, const PlainSpec& p, const float* pixels,
                       std::vector<unsigned char>& bytes) override {
        const OIIO::TypeDesc type = p.stored == StoredAs::UInt16  ? OIIO::TypeDesc::UINT16
                                    : p.stored == StoredAs::Float ? OIIO::TypeDesc::FLOAT
                                                                  : OIIO::TypeDesc::UINT8;
        OIIO::ImageSpec spec(p.width, p.height, p.channels, type);
        spec.alpha_channel = p.alphaChannel;
        if (!p.colorSpace.empty()) spec.attribute("oiio:ColorSpace", p.colorSpace);
        for (const auto& [k, v] : p.attributes) spec.attribute(k, v);
        auto out = OIIO::ImageOutput::create(path);
        if (!out) return OIIO::geterror();
        bytes.clear();
        // Into memory where the format's writer takes an I/O proxy (PNG, JPEG, TIFF,
        // ...): no write of the library's can fail half way or end the process.
        OIIO::Filesystem::IOVecOutput memory(bytes);
        const bool inMemory = out->supports("ioproxy") && out->set_ioproxy(&memory);
        if (!out->open(path, spec)) return out->geterror();
        const bool ok = out->write_image(OIIO::TypeDesc::FLOAT, pixels);
        std::string err = ok ? "" : out->geterror();
        if (!out->close() && err.empty()) err = out->geterror();
        if (!ok || !err.empty()) return err.empty() ? "write failed" : err;
        if (inMemory) return "";
        // Otherwise the writer wrote `path`: read it back, and decode it, so a file
        // cut short by a full disk is caught.
        std::string why;
        {
            auto in = OIIO::ImageInput::open(path);
            std::vector<float> check(size_t(p.width) * size_t(p.height) * size_t(p.channels));
            if (!in || !in->read_image(0, 0, 0, p.channels, OIIO::TypeDesc::FLOAT, check.data()))
                why = "the file written does not read back (a full disk?)";
        }
        OIIO::Filesystem::IOFile file(path, OIIO::Filesystem::IOProxy::Read);
        bytes.resize(file.size());
        if (why.empty() && (!file.opened() || file.read(bytes.data(), bytes.size()) != bytes.size()))
            why = "the file written does not read back";
        return why;
    }

    std::string read(const std::string& path, Image& img) override {
        if (const std::string why = inkray::whyNotARegularFile(path); !why.empty()) return path + ": " + why;
        auto in = OIIO::ImageInput::open(path);
        if (!in) return OIIO::geterror();
        const OIIO::ImageSpec& spec = in->spec();
        if (const std::string why = tooLarge(spec); !why.empty()) return path + ": " + why;
        img.width = spec.width, img.height = spec.height, img.x = spec.x, img.y = spec.y;
        img.fullWidth = spec.full_width, img.fullHeight = spec.full_height;
        img.channelNames = spec.channelnames;
        img.formats.clear();
        for (int c = 0; c < spec.nchannels; ++c)
            img.formats.push_back(spec.channelformat(c) == OIIO::TypeDesc::HALF ? inkray::output::ChannelFormat::Half
                                                                                : inkray::output::ChannelFormat::Float);
        img.pixels.resize(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
        if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, img.pixels.data())) return in->geterror();
        img.metadata.clear();
        for (const auto& a : spec.extra_attribs) img.metadata[a.name().string()] = a.get_string();
        return "";
    }

    bool texture(const std::string& file, const TextureQuery& q, float s, float t, float dsdx, float dtdx, float dsdy,
                 float dtdy, int channels, float* result) override {
        if (!acceptable(file)) return false;
        OIIO::TextureOpt opt = options(q);
        return system()->texture(OIIO::ustring(file), opt, s, t, dsdx, dtdx, dsdy, dtdy, channels, result);
    }

    bool environment(const std::string& file, const TextureQuery& q, const float d[3], int channels,
                     float* result) override {
        if (!acceptable(file)) return false;
        OIIO::TextureOpt opt = options(q);
        const Imath::V3f dir(d[0], d[1], d[2]), zero(0, 0, 0);
        return system()->environment(OIIO::ustring(file), opt, dir, zero, zero, channels, result);
    }

    void refreshTextures() override {
        system()->invalidate_all(false);
        ++generation_;  // files are checked again
    }

    CompareStats compare(const Image& a, const Image& b, float fail, float warn) override {
        const OIIO::ImageBuf A = wrap(a), B = wrap(b);
        const OIIO::ImageBufAlgo::CompareResults r = OIIO::ImageBufAlgo::compare(A, B, fail, warn);
        CompareStats c;
        c.meanError = r.meanerror, c.rmsError = r.rms_error, c.psnr = r.PSNR, c.maxError = r.maxerror;
        c.maxX = r.maxx, c.maxY = r.maxy, c.maxChannel = r.maxc;
        c.warned = size_t(r.nwarn), c.failed = size_t(r.nfail);
        return c;
    }

    std::string writeDifference(const Image& a, const Image& b, const std::string& path) override {
        OIIO::ImageBuf diff = OIIO::ImageBufAlgo::absdiff(wrap(a), wrap(b));
        return diff.write(path) ? "" : diff.geterror();
    }

private:
    // Images larger than this many values (width x height x channels, 2^30: 4 GB of
    // floats) are refused from the header, before any pixel is read: a 74-byte PNG
    // may claim 65535 x 65535 pixels.
    static constexpr double kMaxImageValues = double(1u << 30);
    static std::string tooLarge(const OIIO::ImageSpec& spec) {
        const double values = double(spec.width) * double(spec.height) * double(std::max(1, spec.depth)) *
                              double(std::max(1, spec.nchannels));
        if (spec.width <= 0 || spec.height <= 0) return "has no pixels";
        if (values > kMaxImageValues)
            return "is " + std::to_string(spec.width) + " x " + std::to_string(spec.height) + " x " +
                   std::to_string(spec.nchannels) + ", more than the " + std::to_string(size_t(kMaxImageValues)) +
                   " values an image may have";
        return "";
    }
    // A texture is looked up only if it is a regular file whose header is within
    // the limit; each thread checks a file once (per refresh), without a lock.
    std::atomic<int> generation_{0};
    bool acceptable(const std::string& file) {
        thread_local std::unordered_map<std::string, bool> verdicts;
        thread_local int seen = -1;
        if (seen != generation_.load(std::memory_order_relaxed)) verdicts.clear(), seen = generation_.load();
        auto it = verdicts.find(file);
        if (it != verdicts.end()) return it->second;
        bool ok = inkray::whyNotARegularFile(file).empty();
        if (ok) {
            auto in = OIIO::ImageInput::open(file);
            ok = in && tooLarge(in->spec()).empty();
            if (!in) (void)OIIO::geterror();  // (the lookup reports the failure)
        }
        return verdicts[file] = ok;
    }
    // An ImageBuf over the image's own floats (no copy).
    static OIIO::ImageBuf wrap(const Image& img) {
        OIIO::ImageSpec spec(img.width, img.height, img.channels(), OIIO::TypeDesc::FLOAT);
        spec.x = img.x, spec.y = img.y;
        spec.channelnames = img.channelNames;
        return OIIO::ImageBuf(spec, const_cast<float*>(img.pixels.data()));
    }
    static OIIO::TextureOpt options(const TextureQuery& q) {
        OIIO::TextureOpt opt;
        opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
        opt.sblur = q.sblur, opt.tblur = q.tblur, opt.swidth = q.swidth, opt.twidth = q.twidth, opt.fill = q.fill;
        opt.firstchannel = q.firstChannel;
        return opt;
    }
    // OIIO's process-wide texture system: its cache serves every render of the
    // process (animation frames, re-renders); it is never destroyed.
    static OIIO::TextureSystem* system() {
        static OIIO::TextureSystem* ts = [] {
            auto* t = OIIO::TextureSystem::create(true);
            t->attribute("automip", 1);
            return t;
        }();
        return ts;
    }
};

}  // namespace

extern "C" __attribute__((visibility("default"))) inkray::output::OiioBackend* inkray_oiio_backend() {
    static Backend backend;
    return &backend;
}
