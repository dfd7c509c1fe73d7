#include "render/passes/post_passes.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "util/diagnostics.h"

namespace inkray::render {

int FrameBuffer::aovIndex(const std::string& name) const {
    for (size_t k = 0; k < aovs->aovs.size(); ++k)
        if (aovs->aovs[k].name == name) return int(k);
    return -1;
}

int FrameBuffer::aovOffset(const std::string& name) const {
    const int k = aovIndex(name);
    return k < 0 ? -1 : aovs->aovs[size_t(k)].offset;
}

std::map<std::string, ToneImage> toneImages(const scene::SceneDesc& scene, const FrameBuffer& frame) {
    std::set<std::string> wanted;
    for (const scene::Mesh& m : scene.meshes)
        for (const scene::StrokeLayer& L : scene.attributes[m.attributes].strokes) wanted.insert(L.toneSource);
    std::map<std::string, ToneImage> out;
    const int alpha = frame.aovOffset("a");
    const size_t C = size_t(frame.channels), n = size_t(frame.width) * size_t(frame.height);
    for (const std::string& name : wanted) {
        const int k = frame.aovIndex(name);
        if (k < 0) continue;
        const AovSpec& spec = frame.aovs->aovs[size_t(k)];
        if (spec.components != 1 && spec.components != 3) continue;
        ToneImage& t = out[name];
        t.region = frame.region;
        t.tone.resize(n);
        for (size_t p = 0; p < n; ++p) {
            const float* v = frame.pixels + p * C + size_t(spec.offset);
            const float a = alpha >= 0 ? frame.pixels[p * C + size_t(alpha)] : 1.f;
            const float y = spec.components == 3 ? 0.2126f * v[0] + 0.7152f * v[1] + 0.0722f * v[2] : v[0];
            t.tone[p] = a > 0 ? std::clamp(1 - y / std::min(a, 1.f), 0.f, 1.f) : 0.f;
        }
    }
    return out;
}

void exposurePass(const scene::Options& options, FrameBuffer& frame) {
    const float gain = options.gain, gamma = options.gamma;
    if (gain == 1 && gamma == 1) return;
    const size_t C = size_t(frame.channels), n = size_t(frame.width) * size_t(frame.height);
    for (const AovSpec& spec : frame.aovs->aovs) {
        if (spec.source != AovSource::Ci) continue;
        for (size_t p = 0; p < n; ++p)
            for (int c = 0; c < 3; ++c) {
                float& v = frame.pixels[p * C + size_t(spec.offset + c)];
                v = std::pow(std::max(0.f, v * gain), 1.f / gamma);
            }
    }
}

PeninkLayers peninkPostPass(const scene::Options& options, FrameBuffer& frame, std::vector<ExtraLayer>& extras,
                            Diagnostics& diag) {
    PeninkLayers penink;
    if (!options.penink.composite) return penink;
    const auto& aovs = frame.aovs->aovs;
    const int ci = frame.aovIndex("Ci"), al = frame.aovIndex("a"), ink = frame.aovIndex("ink"),
              nrm = frame.aovIndex("N"), edge = frame.aovIndex("edge");
    if (ci < 0 || al < 0 || ink < 0 || edge < 0 || aovs[size_t(edge)].components != 3 ||
        aovs[size_t(ink)].components != 1) {
        diag.warning(
            "Option \"penink\" \"composite\": the edge and ink outputs must be a color and a float; no pass");
        return penink;
    }
    penink = peninkPass(options.penink, frame.pixels, frame.width, frame.height, frame.channels,
                        aovs[size_t(ci)].offset, aovs[size_t(al)].offset, aovs[size_t(edge)].offset,
                        aovs[size_t(ink)].offset, nrm >= 0 ? aovs[size_t(nrm)].offset : -1);
    for (const Diagnostic& d : penink.warnings) diag.report(d);
    if (penink.outline.empty()) return penink;
    extras.push_back({"hatch", penink.hatch.data(), 1, output::ChannelFormat::Float});
    extras.push_back({"outline", penink.outline.data(), 1, output::ChannelFormat::Float});
    for (int c = 0; c < 3; ++c)
        extras.push_back({std::string("paper.") + "RGB"[c], penink.paper.data() + c, 3, output::ChannelFormat::Half});
    const AovSpec& spec = aovs[size_t(edge)];
    for (int c = 0; c < 3; ++c)
        extras.push_back({std::string("edge.") + "RGB"[c], frame.pixels + spec.offset + c, size_t(frame.channels),
                          output::ChannelFormat::Half, edge});
    return penink;
}

void strokesPostPass(const scene::Options& options, const output::FloatBuffer& strokeRaster, FrameBuffer& frame,
                     std::vector<ExtraLayer>& extras) {
    if (strokeRaster.empty()) return;
    const int ci = frame.aovOffset("Ci"), al = frame.aovOffset("a");
    const scene::StrokeComposite mode = options.strokes.composite;
    const V3f bg = options.strokes.background;
    const size_t C = size_t(frame.channels);
    for (size_t s = 0; s < size_t(frame.width) * size_t(frame.height) && ci >= 0; ++s) {
        const float* k = &strokeRaster[4 * s];
        float* c = &frame.pixels[s * C + size_t(ci)];
        for (int j = 0; j < 3; ++j) {
            if (mode == scene::StrokeComposite::Over) c[j] = k[j] + c[j] * (1 - k[3]);
            else if (mode == scene::StrokeComposite::Multiply) c[j] *= 1 - k[3] + k[j];
            else c[j] = k[j] + bg[j] * (1 - k[3]);
        }
        if (al >= 0) {
            float& a = frame.pixels[s * C + size_t(al)];
            a = mode == scene::StrokeComposite::Replace ? 1.f : k[3] + a * (1 - k[3]);
        }
    }
    for (int c = 0; c < 4; ++c)
        extras.push_back({std::string("strokes.") + "RGBA"[c], strokeRaster.data() + c, 4, output::ChannelFormat::Half});
}

std::vector<output::Image> assembleOutputs(const scene::Options& options, const FrameBuffer& frame,
                                           output::FloatBuffer&& buffer, const PixelRange& out,
                                           const std::vector<ExtraLayer>& extras) {
    const AovTable& table = *frame.aovs;
    const PixelRange& crop = frame.region;
    const int W = frame.width, H = frame.height, C = frame.channels;
    std::vector<output::Image> images;
    const int OW = out.width(), OH = out.height();
    const bool sameRegion = out.x0 == crop.x0 && out.y0 == crop.y0 && OW == W && OH == H;
    bool identity = table.files.size() == 1 && sameRegion && extras.empty();
    if (identity) {
        int expect = 0;
        for (int ai : table.files[0].aovs) identity &= ai == expect++;
        identity &= expect == int(table.aovs.size());
    }
    for (const OutputFile& f : table.files) {
        output::Image img;
        img.fullWidth = options.xres, img.fullHeight = options.yres;
        img.x = out.x0, img.y = out.y0, img.width = OW, img.height = OH;
        std::vector<int> map;  // offset in the combined vector, per channel
        for (int ai : f.aovs) {
            const AovSpec& spec = table.aovs[size_t(ai)];
            for (int c = 0; c < spec.components; ++c) {
                img.channelNames.push_back(spec.channelNames[size_t(c)]);
                img.formats.push_back(spec.format);
                map.push_back(spec.offset + c);
            }
        }
        // The passes' layers go into the main file.
        std::vector<const ExtraLayer*> mine;
        if (f.isMain)
            for (const ExtraLayer& e : extras)
                if (e.unlessAov < 0 || std::find(f.aovs.begin(), f.aovs.end(), e.unlessAov) == f.aovs.end())
                    mine.push_back(&e);
        const size_t base = map.size();
        for (const ExtraLayer* e : mine) img.channelNames.push_back(e->name), img.formats.push_back(e->format);
        const size_t nc = img.channelNames.size();
        if (!mine.empty()) {
            img.pixels.resize(size_t(OW) * size_t(OH) * nc);
            for (int y = 0; y < OH; ++y)
                for (int x = 0; x < OW; ++x) {
                    const size_t s = size_t(y + out.y0 - crop.y0) * size_t(W) + size_t(x + out.x0 - crop.x0);
                    float* dst = &img.pixels[(size_t(y) * size_t(OW) + size_t(x)) * nc];
                    for (size_t c = 0; c < base; ++c) dst[c] = frame.pixels[s * size_t(C) + size_t(map[c])];
                    for (size_t e = 0; e < mine.size(); ++e) dst[base + e] = mine[e]->data[s * mine[e]->stride];
                }
        } else if (identity) {
            img.pixels = std::move(buffer);
        } else {
            img.pixels.resize(size_t(OW) * size_t(OH) * nc);
            for (int y = 0; y < OH; ++y)
                for (int x = 0; x < OW; ++x) {
                    const size_t src = size_t(y + out.y0 - crop.y0) * size_t(W) + size_t(x + out.x0 - crop.x0);
                    const size_t dst = size_t(y) * size_t(OW) + size_t(x);
                    for (size_t c = 0; c < nc; ++c)
                        img.pixels[dst * nc + c] = frame.pixels[src * size_t(C) + size_t(map[c])];
                }
        }
        images.push_back(std::move(img));
    }
    return images;
}

}  // namespace inkray::render
