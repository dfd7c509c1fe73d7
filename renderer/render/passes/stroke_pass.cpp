#include "render/passes/stroke_pass.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

#include "inkray/slc/compiler.h"
#include "render/passes/contouring.h"
#include "render/passes/section_layer.h"
#include "render/session.h"
#include "shading/builtin_lights.h"
#include "strokes/contours.h"
#include "strokes/line_cache.h"
#include "util/diagnostics.h"
#include "util/hash.h"

namespace inkray::render {

namespace {

constexpr float kPi = 3.14159265358979f;
// A streamline hierarchy's middle level (1/128 of the mesh's diagonal apart): the
// unit of its field's lengths, and of the steps and shortest lines of the coarser
// levels, so that those are sampled finely enough to be drawn close up.
constexpr int kReferenceLevel = 5;
// Pixels beyond the frame's edge where stroke samples still count.
constexpr float kFrameMargin = 64;

// The symbols, in parameter order, with the meaning docs/strokes.md gives them.
const std::vector<std::string> kSymbols = {
    "light",      // diffuse light: N.L summed over the object's lights (shadows included)
    "rim",        // 1 - |N.V|: 1 at silhouettes
    "facing",     // |N.V|
    "curvature",  // max(|k1|, |k2|), 1 / world units
    "depth",      // camera-space z
    "spacing",    // the layer's line spacing in pixels at this point
    "along",      // 0 at the start of the line, 1 at its end
    "gap",        // distance to the nearest neighbouring line / spacing (at most 2)
    "tone",       // the shaded frame's darkness under the point (0 paper .. 1 black)
    "line",       // a number in [0, 1) of the line's own, the same every frame (seeds)
    "rule",       // contouring layers: the emphasis rules' width here, pixels (0 elsewhere)
    "fluid_d",    // -(l . n) / |l||n|, l the layer's gravity (its light for tone): 1 facing up it, -1 down
};

}  // namespace

struct CompiledFormula {
    std::shared_ptr<const vm::Program> program;
    std::vector<int> symbolParam;  // per symbol: parameter index or -1
    bool ok = false;
    // What compiling it found, reported by every render that uses it.
    std::vector<Diagnostic> messages;
};

namespace {

// Reports one compile problem of a formula at the RIB attribute's location,
// quoting the formula with a caret under the column.
void formulaErrors(const slc::Result& result, int formulaLine, const std::string& which, const std::string& text,
                   const SourceLoc& loc, std::vector<Diagnostic>& out) {
    for (const slc::Message& d : result.messages) {
        if (!d.error) continue;
        std::ostringstream m;
        m << "Attribute \"strokes\" \"" << which << "\": " << d.text;
        if (d.loc.line == formulaLine) {
            const int col = std::max(1, d.loc.column);
            const auto [shown, caret] = slc::quoteSourceLine(text, col);
            m << " (column " << col << " of the formula)\n    " << shown << "\n    " << caret;
        }
        out.push_back({loc, m.str(), true});
        return;  // the first error is the useful one
    }
}

// Inline formulas are kept in the session's cache (by their text); stroke shaders
// in the render's own (`perRender`), since their files may change between renders.
std::shared_ptr<CompiledFormula> compileFormula(const scene::StrokeLayer& L, shading::ShaderLibrary* library,
                                                FormulaCache& session, FormulaCache& perRender) {
    FormulaCache& cache = L.shader.empty() ? session : perRender;
    const std::string key = L.shader.empty() ? "f\n" + L.width + "\n" + L.density : "s\n" + L.shader;
    std::lock_guard<std::mutex> lock(cache.mutex);
    auto it = cache.byKey.find(key);
    if (it != cache.byKey.end()) return it->second;
    auto f = std::make_shared<CompiledFormula>();
    cache.byKey[key] = f;
    auto error = [&](const SourceLoc& loc, const std::string& m) { f->messages.push_back({loc, m, true}); };
    if (!L.shader.empty()) {
        std::string why;
        f->program = library ? library->find(L.shader, why) : nullptr;
        if (!f->program) {
            error(L.widthLoc, "Attribute \"strokes\" \"shader\": stroke shader \"" + L.shader + "\" " +
                                  (why.empty() ? "not found" : why));
            return f;
        }
        if (f->program->module.kind != slo::ShaderKind::Surface) {
            error(L.widthLoc, "Attribute \"strokes\" \"shader\": \"" + L.shader +
                                  "\" is not a surface shader (a stroke shader is one "
                                                        "with output width and density)");
            f->program = nullptr;
            return f;
        }
    } else {
        // Both formulas in one shader; only when that fails, each alone, so the
        // error names the formula it is in (a missing ')' in one would otherwise
        // show up in the other).
        auto compile = [&](const std::string& w, const std::string& d, std::string& src) {
            src = strokeFormulaSource(w, d);
            slc::Options options;
            options.caretIsPower = true;
            return slc::compileText(src, "<stroke formula>", options);
        };
        std::string src;
        slc::Result out = compile(L.width, L.density, src);
        if (!out.ok) {
            for (const bool isWidth : {true, false}) {
                std::string one;
                const slc::Result o1 = compile(isWidth ? L.width : "1", isWidth ? "1" : L.density, one);
                if (o1.ok) continue;
                // The formula sits alone on its line of the generated source.
                int line = 1;
                const std::string marker = isWidth ? "    width = (\n" : "    density = (\n";
                const size_t at = one.find(marker);
                for (size_t i = 0; i < at + marker.size() && i < one.size(); ++i)
                    line += one[i] == '\n';
                formulaErrors(o1, line, isWidth ? "width" : "density", isWidth ? L.width : L.density,
                              isWidth ? L.widthLoc : L.densityLoc, f->messages);
                return f;
            }
            formulaErrors(out, 0, "width", L.width, L.widthLoc, f->messages);
            return f;
        }
        try {
            f->program = vm::Program::create(std::move(out.shaders.front()), "<stroke formula>");
        } catch (const slo::BytecodeError& e) {
            error(L.widthLoc, std::string("stroke formula: ") + e.what());
            return f;
        }
    }
    const slo::Module& m = f->program->module;
    bool hasWidth = false;
    for (const auto& p : m.params) {
        const slo::Symbol& s = m.symbols[p.symbol];
        if (s.output && s.name == "width" && s.type == slo::Type::Float) hasWidth = true;
    }
    if (!hasWidth) {
        error(L.widthLoc, "Attribute \"strokes\" \"shader\": \"" + L.shader +
                              "\" has no output float parameter 'width'");
        f->program = nullptr;
        return f;
    }
    for (const std::string& name : kSymbols) {
        int pi = f->program->param(name);
        if (pi >= 0) {
            const slo::Symbol& s = m.symbols[m.params[size_t(pi)].symbol];
            if (s.type != slo::Type::Float || s.output || !s.varying) {
                f->messages.push_back(
                    {L.widthLoc, "stroke shader \"" + L.shader + "\": parameter \"" + name +
                                      "\" must be a varying float to receive the symbol; it keeps its default"});
                pi = -1;
            }
        }
        f->symbolParam.push_back(pi);
    }
    f->ok = true;
    return f;
}

float luminance(const V3f& c) {
    return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z;
}

// A piece or dot nowhere wider than this (pixels) lays no ink, and would be an
// empty path in SVG: it is not emitted.
constexpr float kMinInkWidth = 0.05f;

bool laysInk(const std::vector<float>& widths) {
    return std::any_of(widths.begin(), widths.end(), [](float w) { return w > kMinInkWidth; });
}

// One line vertex after evaluation.
struct Vertex {
    V2f raster;
    float width = 0;    // pixels, signed (negative: not drawn)
    float density = 1;  // 0..1
    bool visible = false;
    V3f world;
};

// Everything one layer of one mesh needs to become pieces.
struct LayerJob {
    const scene::Mesh* mesh = nullptr;
    uint32_t meshIndex = 0, layerIndex = 0;
    const scene::StrokeLayer* layer = nullptr;
    std::shared_ptr<const strokes::LineSet> lines;
    bool traced = false;  // by this pass (not from a cache)
    std::shared_ptr<CompiledFormula> formula;
    float spacingObject = 0, scale = 1;  // object spacing, and world units per object unit
    float pixelObject = 0;               // a pixel at the object's centre, object units
    // Level of detail (streamlines at "pixelspacing"): the hierarchy's level 0
    // spacing (object units), and how many levels this camera can need.
    bool lod = false;
    float baseObject = 0;
    uint32_t levels = 1;
    // The level at that near depth: nearer points draw as if they were there, so
    // the finest level is never asked for before it is traced (and does not pop in
    // when it is).
    float lambdaCap = 0;
    size_t drawn = 0;  // lines of the levels this camera needs (the first ones)
    bool cullBack = true;  // closed or one-sided, and not "twosided" (set once the lines are in)
    std::string problem;   // why the layer has no lines (reported, the layer skipped)
};

class Evaluator {
  public:
    Evaluator(const scene::SceneDesc& scene, const accel::EmbreeScene& embree,
              const CameraModel& cam, const vm::Services& services, Diagnostics& diagnostics,
              const std::map<std::string, ToneImage>* tones)
        : scene_(scene), embree_(embree), cam_(cam), sv_(services), diag_(diagnostics), tones_(tones) {
        eye_ = xformPoint(cam.cameraToWorld(), V3f(0, 0, 0));
        viewAxis_ = normalizedOr(xformVector(cam.cameraToWorld(), V3f(0, 0, 1)), V3f(0, 0, 1));
    }

    // The pieces of one line, appended to `out`.
    void line(const LayerJob& job, size_t lineIndex, uint32_t setLayer,
              std::vector<StrokePiece>& out, StrokeStats& st) {
        const strokes::Streamline& l = job.lines->lines[lineIndex];
        const scene::Mesh& m = *job.mesh;
        const scene::StrokeLayer& L = *job.layer;
        const size_t n = l.points.size();
        rayCount_ = 0;
        if (n < 2) return;
        // (mesh, layer, line): stable while the lines are (they are cached and ordered).
        const float lineSeed =
            float(mix64(uint64_t(job.meshIndex) * 0x9e3779b97f4a7c15ull ^ (uint64_t(job.layerIndex) << 32) ^ lineIndex) >>
                  40) / float(1 << 24);
        gravityDir_ = normalizedOr(L.gravity, V3f(0, -1, 0));
        tone_ = nullptr;
        if (tones_)
            if (auto it = tones_->find(L.toneSource); it != tones_->end()) tone_ = &it->second;
        st.samples += n;
        resize(n);
        // Arc length, for `along` and the tips.
        std::vector<float> arc(n, 0.f);
        for (size_t k = 1; k < n; ++k)
            arc[k] = arc[k - 1] + (l.points[k] - l.points[k - 1]).length();
        const float total = std::max(arc[n - 1], 1e-20f);
        const bool identity = m.objectToWorld == M44d();
        const float spacingWorld = job.spacingObject * job.scale;
        std::vector<Vertex> vx(n);
        std::vector<uint8_t> front(n, 0);
        // Curves drawn as ink are seen as contours are: no culling, no crowding.
        const bool contour = L.lines == scene::StrokeLines::Contours || L.lines == scene::StrokeLines::Curves || l.feature;
        for (size_t k = 0; k < n; ++k)
            vx[k].world = identity ? l.points[k] : xformPoint(m.objectToWorld, l.points[k]);
        for (size_t k = 0; k < n; ++k) {
            const V3f p = vx[k].world;
            const V3f N = normalAt(m, l.triangles[k], p);
            const V3f V = cam_.perspective() ? normalizedOr(eye_ - p, -viewAxis_) : -viewAxis_;
            float facing = N.dot(V);
            front[k] = facing > 0 || !job.cullBack || contour;
            const V3f Nf = facing < 0 ? -N : N;
            facing = std::fabs(facing);
            float depth = 0;
            const bool inFront = cam_.project(p, vx[k].raster, depth);
            front[k] &= inFront && depth >= cam_.nearClip() && depth <= cam_.farClip();
            // Far outside the frame: no rays (a pen width's taper there is not seen).
            front[k] &= vx[k].raster.x > -kFrameMargin && vx[k].raster.y > -kFrameMargin &&
                        vx[k].raster.x < float(scene_.options.xres) + kFrameMargin &&
                        vx[k].raster.y < float(scene_.options.yres) + kFrameMargin;
            const float pix = std::max(cam_.pixelSizeAt(depth), 1e-20f);
            // Density correction: the line's sideways direction (tangent x normal)
            // seen on the view plane; short where lines crowd towards a silhouette.
            const V3f t = normalizedOr(
                vx[std::min(k + 1, n - 1)].world - vx[k > 0 ? k - 1 : 0].world, V3f(0, 0, 0));
            const V3f side = t.length2() > 0 ? t.cross(Nf) : V3f(0, 0, 0);
            const V3f sideView = side - viewAxis(p) * side.dot(viewAxis(p));
            // (Contours run along the silhouette, where that length is zero: none.)
            corr_[k] = contour ? 1.f : std::min(1.f, sideView.length());
            sym_[0][k] = 0;  // light: below, batched
            sym_[1][k] = 1 - facing;
            sym_[2][k] = facing;
            sym_[3][k] = (k < l.curvature.size() ? l.curvature[k] : 0.f) / job.scale;
            sym_[4][k] = depth;
            sym_[6][k] = arc[k] / total;
            sym_[8][k] = tone_ ? tone_->at(vx[k].raster) : 0.f;
            sym_[9][k] = lineSeed;
            sym_[10][k] = k < l.rule.size() ? l.rule[k] : 0.f;
            sym_[11][k] = -gravityDir_.dot(Nf);  // (the normal facing the eye: soups of any orientation)
            if (job.lod) {
                lodAt(job, lineIndex, k, pix);
            } else {
                lod_[k] = 1;
                sym_[5][k] = spacingWorld / pix;
                sym_[7][k] = job.lines->gap(lineIndex, 0, k);
            }
            P_[k] = p, N_[k] = Nf;
        }
        // Tips first computed (with the full line), then the line ends.
        light(m, n);
        visibility(n, front, vx, st, contour);
        if (!run(job, n)) return;
        // Tips where a line ends; a closed contour or section (a loop) has none.
        const bool loop = L.lines != scene::StrokeLines::Streamlines && (l.points.front() - l.points.back()).length2() == 0;
        const float tip = loop ? 0.f : L.tipLength * job.spacingObject;
        for (size_t k = 0; k < n; ++k) {
            float w = width_[k];
            const float gap = std::clamp(sym_[7][k], 0.f, 1.f);
            float f = corr_[k] * (1 - L.taper + L.taper * gap);
            // Towards the silhouette, where the surface turns away, hatching thins out
            // (the silhouette itself is a contour's to draw).
            if (!contour && L.silhouetteFade > 0) {
                const float u = std::clamp(sym_[2][k] / L.silhouetteFade, 0.f, 1.f);
                f *= u * u * (3 - 2 * u);
            }
            if (tip > 0) f *= std::clamp(std::min(arc[k], arc[n - 1] - arc[k]) / tip, 0.f, 1.f);
            vx[k].width = w > 0 ? w * f * lod_[k] : w;
            vx[k].density = std::clamp(density_[k], 0.f, 1.f);
        }
        // A stroke shader's `offset`: the line moved sideways on the page (an
        // unsteady hand), along the normal of its raster path.
        if (std::any_of(offset_.begin(), offset_.begin() + long(n), [](float o) { return o != 0; })) {
            std::vector<V2f> moved(n);
            for (size_t k = 0; k < n; ++k) {
                const V2f d = vx[std::min(k + 1, n - 1)].raster - vx[k > 0 ? k - 1 : 0].raster;
                const float len = d.length();
                moved[k] = len > 0 ? vx[k].raster + V2f(-d.y, d.x) * (offset_[k] / len) : vx[k].raster;
            }
            for (size_t k = 0; k < n; ++k) vx[k].raster = moved[k];
        }
        const size_t first = out.size();
        split(vx, L, setLayer, out, st);
        if (L.halo > 0) {
            // Every 4th line first, then every 2nd, then the rest (Deussen et al.):
            // in a hierarchy whose finest whole level is W, levels up to W - 2, then
            // W - 1, then W and the one fading in; in one set, by the line's place.
            int priority;
            if (job.lod) {
                const int whole = int(std::floor(std::max(job.lambdaCap, 0.f)));
                priority = std::clamp(int(l.level) - (whole - 2), 0, 2);
            } else {
                priority = lineIndex % 4 == 0 ? 0 : lineIndex % 2 == 0 ? 1 : 2;
            }
            // The halo takes at most half the line's free space (the median over the
            // line of half its region's width beyond the line), so it keeps lines
            // apart without cutting into its neighbours' ink, and the tone holds.
            // A level still fading in squeezes between whole lines: its halo fades in
            // with it (else it would cut the whole lines' ink and lighten the tone).
            std::vector<float> free;
            for (size_t k = 0; k < n; ++k)
                if (vx[k].width > 0)
                    free.push_back(std::max(0.f, sym_[5][k] * std::max(sym_[7][k], 0.f) - vx[k].width) * 0.5f *
                                   lod_[k] * lod_[k]);
            float halo = 0;
            if (!free.empty()) {
                std::nth_element(free.begin(), free.begin() + long(free.size() / 2), free.end());
                halo = std::min(L.halo, 0.5f * free[free.size() / 2]);
            }
            for (size_t i = first; i < out.size(); ++i) {
                out[i].priority = uint8_t(priority);
                out[i].halo = priority > 0 ? halo : 0.f;
            }
        }
        st.rays = rayCount_;
    }

  private:
    // A hierarchy's level of detail at point k of line i, `pix` world units a pixel
    // there: the continuous level lambda at which the lines are `pixelspacing`
    // apart; levels up to floor(lambda) are drawn whole, the next one fades in by
    // width (lod_), finer ones not at all. `spacing` is then the spacing of the
    // whole lines over (1 + fade), so the ink per area, and the tone, hold through
    // the fade; `gap` is blended between the two levels' gaps the same way.
    void lodAt(const LayerJob& job, size_t i, size_t k, float pix) {
        const strokes::LineSet& set = *job.lines;
        const float baseWorld = job.baseObject * job.scale;
        const float lambda = std::min(
            std::log2(std::max(baseWorld / (job.layer->pixelSpacing * pix), 1e-30f)), job.lambdaCap);
        const uint32_t level = set.lines[i].level;
        lod_[k] = level == 0 ? 1.f : std::clamp(lambda - float(level) + 1, 0.f, 1.f);
        const float clamped = std::clamp(lambda, 0.f, float(job.levels - 1));
        const uint32_t whole = uint32_t(clamped);
        const float fade = clamped - float(whole);
        sym_[5][k] = std::ldexp(baseWorld, -int(whole)) / pix / (1 + fade);
        const float g0 = set.gap(i, whole, k), g1 = fade > 0 ? set.gap(i, whole + 1, k) : g0;
        sym_[7][k] = g0 + (g1 - g0) * fade;
    }

    V3f viewAxis(const V3f& p) const {
        return cam_.perspective() ? normalizedOr(p - eye_, viewAxis_) : viewAxis_;
    }

    void resize(size_t n) {
        for (auto& s : sym_) s.assign(n, 0.f);
        corr_.assign(n, 1.f), lod_.assign(n, 1.f);
        P_.assign(n, V3f(0)), N_.assign(n, V3f(0));
        width_.assign(n, 1.f), density_.assign(n, 1.f), offset_.assign(n, 0.f);
    }

    V3f normalAt(const scene::Mesh& m, uint32_t tri, const V3f& p) const {
        const uint32_t* t = &m.indices[3 * size_t(tri)];
        const V3f a = m.P[t[0]], b = m.P[t[1]], c = m.P[t[2]];
        V3f ng = (b - a).cross(c - a);
        if (m.flipNormals) ng = -ng;
        ng = normalizedOr(ng, V3f(0, 0, 1));
        if (m.N.size() != m.P.size()) return ng;
        // Barycentrics of p (it lies in the triangle), then the smooth normal.
        const V3f e1 = b - a, e2 = c - a, w = p - a;
        const float d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2),
                    det = d11 * d22 - d12 * d12;
        if (!(det > 0)) return ng;
        const float w1 = w.dot(e1), w2 = w.dot(e2);
        const float b1 = (d22 * w1 - d12 * w2) / det, b2 = (d11 * w2 - d12 * w1) / det;
        V3f ns = m.N[t[0]] * (1 - b1 - b2) + m.N[t[1]] * b1 + m.N[t[2]] * b2;
        ns = normalizedOr(ns, ng);
        return ns.dot(ng) < 0 ? -ns : ns;  // shading normal on the geometric normal's side
    }

    // `light`: like the default surface, the lights' luminance times the cosine and
    // the shadow rays; a headlight when the object has no lights.
    void light(const scene::Mesh& m, size_t n) {
        const auto& lights = scene_.attributes[m.attributes].lights;
        if (lights.empty()) {
            for (size_t k = 0; k < n; ++k) sym_[0][k] = sym_[2][k];
            return;
        }
        for (uint32_t li : lights) {
            const scene::Light& L = scene_.lights[li];
            const float lum = luminance(L.color);
            if (L.type == scene::LightType::Ambient) {
                for (size_t k = 0; k < n; ++k) sym_[0][k] += lum;
                continue;
            }
            const shading::LightCone cone(L);
            size_t q = 0;
            who_.resize(n), cos_.resize(n);
            for (auto* v : {&ox_, &oy_, &oz_, &dx_, &dy_, &dz_, &tn_, &tf_, &vis_}) v->resize(n);
            for (size_t k = 0; k < n; ++k) {
                const V3f P = P_[k];
                V3f toLight;
                float dist, atten;
                cone.toward(L, P, toLight, dist, atten);
                const float c = N_[k].dot(toLight) * atten;
                if (!(c > 0)) continue;
                who_[q] = uint32_t(k), cos_[q] = c, vis_[q] = 1;
                const float eps =
                    1e-4f * (1.f + std::max({std::fabs(P.x), std::fabs(P.y), std::fabs(P.z)}));
                const V3f o = P + N_[k] * eps;
                ox_[q] = o.x, oy_[q] = o.y, oz_[q] = o.z;
                dx_[q] = toLight.x, dy_[q] = toLight.y, dz_[q] = toLight.z;
                tn_[q] = 0, tf_[q] = std::isfinite(dist) ? dist * (1 - 1e-4f) : INFINITY;
                ++q;
            }
            if (L.shadows && q)
                embree_.occluded(q, ox_.data(), oy_.data(), oz_.data(), dx_.data(), dy_.data(),
                                 dz_.data(), tn_.data(), tf_.data(), vis_.data());
            for (size_t j = 0; j < q; ++j) sym_[0][who_[j]] += lum * cos_[j] * vis_[j];
        }
    }

    // Rays from the eye to each front-facing vertex: exact hidden-line removal
    // against every object, the line's own surface included (a relative epsilon
    // keeps a point from hiding itself).
    // Contours (`tolerance`) stop six pixels short: a silhouette point lies where the
    // ray grazes the surface, and the facets beside it, up to a few pixels along a
    // grazing ray, must not hide it (two pixels left the bunny's outline dashed).
    void rays(const std::vector<V3f>& pts, std::vector<float>& visible, bool tolerance = false) {
        const size_t n = pts.size();
        for (auto* v : {&ox_, &oy_, &oz_, &dx_, &dy_, &dz_, &tn_, &tf_}) v->resize(n);
        visible.assign(n, 0.f);
        for (size_t k = 0; k < n; ++k) {
            const V3f p = pts[k];
            const V3f o = cam_.perspective() ? eye_ : p - viewAxis_ * std::max(cam_.depth(p), 0.f);
            const V3f d = p - o;
            ox_[k] = o.x, oy_[k] = o.y, oz_[k] = o.z, dx_[k] = d.x, dy_[k] = d.y, dz_[k] = d.z;
            float eps = 1e-3f;
            if (tolerance) {
                const float len = std::max(d.length(), 1e-20f);
                eps = std::clamp(6.f * cam_.pixelSizeAt(std::max(cam_.depth(p), cam_.nearClip())) / len, 1e-3f, 0.5f);
            }
            tn_[k] = 0, tf_[k] = 1 - eps;
        }
        if (n)
            embree_.occluded(n, ox_.data(), oy_.data(), oz_.data(), dx_.data(), dy_.data(),
                             dz_.data(), tn_.data(), tf_.data(), visible.data(),
                             accel::kCameraRays);
        rayCount_ += n;
    }

    void visibility(size_t n, const std::vector<uint8_t>& front, std::vector<Vertex>& vx,
                    StrokeStats& st, bool tolerance) {
        tolerance_ = tolerance;
        pts_.clear();
        idx_.clear();
        for (size_t k = 0; k < n; ++k)
            if (front[k]) pts_.push_back(vx[k].world), idx_.push_back(uint32_t(k));
        rays(pts_, vis2_, tolerance);
        for (size_t j = 0; j < idx_.size(); ++j) vx[idx_[j]].visible = vis2_[j] > 0;
        for (size_t k = 0; k < n; ++k) st.visibleSamples += vx[k].visible;
    }

    // The formula (or stroke shader) over the line's vertices, 256 at a time.
    bool run(const LayerJob& job, size_t n) {
        const CompiledFormula& F = *job.formula;
        batch_.resize(n);
        for (size_t k = 0; k < n; ++k) {
            batch_.P.set(k, P_[k]);
            batch_.N.set(k, N_[k]), batch_.Ng.set(k, N_[k]);
            batch_.I.set(k, P_[k] - eye_);
            batch_.dPdu.set(k, V3f(0)), batch_.dPdv.set(k, V3f(0));
            batch_.dPdx.set(k, V3f(0)), batch_.dPdy.set(k, V3f(0));
            batch_.Cs.set(k, job.layer->color), batch_.Os.set(k, V3f(1));
            batch_.u[k] = batch_.s[k] = sym_[6][k];
            batch_.v[k] = batch_.t[k] = 0;
            batch_.depth[k] = sym_[4][k];
            batch_.objectId[k] = job.mesh->objectId;
            batch_.attributes[k] = job.mesh->attributes;
            shading::SurfaceRef r;
            r.mesh = job.mesh;
            batch_.where[k] = r;
        }
        present_.assign(n, 1);
        order_.resize(n);
        for (size_t k = 0; k < n; ++k) order_[k] = uint32_t(k);
        vm::Group g;
        g.batch = &batch_;
        g.attributes = job.mesh->attributes;
        g.lights = &scene_.attributes[g.attributes].lights;
        g.objectToWorld = job.mesh->objectToWorld;
        g.shaderToWorld = job.mesh->objectToWorld;
        for (size_t s = 0; s < kSymbols.size(); ++s) {
            if (F.symbolParam[s] < 0) continue;
            vm::Group::PrimvarValue v;
            v.param = F.symbolParam[s];
            v.comps = 1;
            v.data = sym_[s].data();
            v.present = present_.data();
            g.primvars.push_back(v);
        }
        if (!instance_ || instance_->program != F.program) {
            instance_ = std::make_shared<vm::ShaderInstance>();
            instance_->program = F.program;
            instance_->name = job.layer->shader.empty() ? "stroke formula" : job.layer->shader;
        }
        for (size_t c0 = 0; c0 < n; c0 += size_t(vm::kWidth)) {
            const size_t c1 = std::min(n, c0 + size_t(vm::kWidth));
            g.points = order_.data() + c0;
            g.n = int(c1 - c0);
            try {
                machine_.runSurface(sv_, *instance_, g);
            } catch (const vm::RunError& e) {
                diag_.error(job.layer->widthLoc, "stroke formula stopped: " + e.message);
                return false;
            }
            if (machine_.readOutput("width", tmp_) == 1)
                for (size_t i = c0; i < c1; ++i)
                    width_[i] = std::isfinite(tmp_[i - c0]) ? tmp_[i - c0] : 0.f;
            if (machine_.readOutput("density", tmp_) == 1)
                for (size_t i = c0; i < c1; ++i)
                    density_[i] = std::isfinite(tmp_[i - c0]) ? tmp_[i - c0] : 0.f;
            if (machine_.readOutput("offset", tmp_) == 1)
                for (size_t i = c0; i < c1; ++i)
                    offset_[i] = std::isfinite(tmp_[i - c0]) ? std::clamp(tmp_[i - c0], -100.f, 100.f) : 0.f;
        }
        return true;
    }

    // Visible vertices with positive width make runs. Where the width changes
    // sign inside a segment the run ends exactly at the zero; where visibility
    // changes, the crossing is found by bisection with more rays.
    void split(std::vector<Vertex>& vx, const scene::StrokeLayer& L, uint32_t setLayer,
               std::vector<StrokePiece>& out, StrokeStats& st) {
        const size_t n = vx.size();
        StrokePiece run;
        run.layer = setLayer;
        std::vector<float> dens;
        bool cutStart = false;  // the run starts where the line comes out from behind something
        auto flush = [&](bool cutEnd) {
            if (run.points.size() >= 2 && finish(run, cutStart, cutEnd, L)) stipple(run, dens, L, out, st);
            run.points.clear(), run.widths.clear(), dens.clear();
            cutStart = false;
        };
        auto add = [&](const V2f& p, float w, float d) {
            run.points.push_back(p), run.widths.push_back(std::max(w, 0.f)), dens.push_back(d);
        };
        auto on = [&](const Vertex& v) { return v.visible && v.width > 0; };
        for (size_t k = 0; k < n; ++k) {
            const Vertex& v = vx[k];
            if (k > 0) {
                const Vertex& a = vx[k - 1];
                if (on(a) != on(v)) {
                    // The boundary in this segment: width zero, or visibility change.
                    float t = 0.5f;
                    if (a.visible && v.visible) {
                        t = a.width / (a.width - v.width);  // the widths have opposite signs
                    } else {
                        float lo = 0, hi = 1;  // bisect between the visible and hidden ends
                        const bool aVis = a.visible;
                        for (int it = 0; it < 5; ++it) {
                            const float mid = 0.5f * (lo + hi);
                            bisect_.assign(1, a.world + (v.world - a.world) * mid);
                            rays(bisect_, vis2_, tolerance_);
                            ((vis2_[0] > 0) == aVis ? lo : hi) = mid;
                        }
                        t = aVis ? lo : hi;
                    }
                    t = std::clamp(t, 0.f, 1.f);
                    const V2f p = a.raster + (v.raster - a.raster) * t;
                    const float d = a.density + (v.density - a.density) * t;
                    const bool widthEdge = a.visible && v.visible;
                    const float w = widthEdge ? 0.f : (on(a) ? a.width : v.width);
                    if (on(a)) {
                        add(p, w, d);
                        flush(!widthEdge);
                    } else {
                        add(p, w, d);
                        cutStart = !widthEdge;
                    }
                }
            }
            if (on(v)) add(v.raster, v.width, v.density);
        }
        flush(false);
    }

    // A visible run's last touches, in raster space: where it is cut by something
    // in front (or by the silhouette it runs over) it comes to a point over twice
    // its width there, as a pen lifting, instead of a round cap that would bead the
    // silhouette; a run shorter than `minpiece` pixels thins out. False: drop it.
    static bool finish(StrokePiece& run, bool cutStart, bool cutEnd, const scene::StrokeLayer& L) {
        const size_t n = run.points.size();
        std::vector<float> arc(n, 0.f);
        for (size_t k = 1; k < n; ++k) arc[k] = arc[k - 1] + (run.points[k] - run.points[k - 1]).length();
        // Pieces under half of minpiece go; up to minpiece they thin in, so that a
        // piece whose length wavers about the limit from frame to frame does not pop.
        const float total = arc[n - 1];
        if (total < 0.5f * L.minPiece) return false;
        float keep = 1;
        if (L.minPiece > 0 && total < L.minPiece) {
            const float u = (total - 0.5f * L.minPiece) / (0.5f * L.minPiece);
            keep = u * u * (3 - 2 * u);
        }
        // A pen stroke is longer than it is wide: a short piece is thinned to a third
        // of its length rather than drawn as a blob.
        const float widest = *std::max_element(run.widths.begin(), run.widths.end());
        if (widest * keep > total / 3) keep = total / 3 / widest;
        if (keep < 1)
            for (float& w : run.widths) w *= keep;
        auto point = [&](size_t end, bool fromStart) {
            const float len = 2 * run.widths[end];
            if (!(len > 0)) return;
            for (size_t k = 0; k < n; ++k) {
                const float s = fromStart ? arc[k] : arc[n - 1] - arc[k];
                if (s >= len) continue;
                run.widths[k] *= s / len;
            }
        };
        if (cutStart) point(0, true);
        if (cutEnd) point(n - 1, false);
        return true;
    }

    // A run with its densities: solid where density is full or the dots would
    // crowd closer than `dotspacing`, else dots of the line's width spaced so the
    // ink area per length matches (pi w^2 / 4 per dot every s: s = pi w / (4 d)).
    void stipple(StrokePiece& run, const std::vector<float>& dens, const scene::StrokeLayer& L,
                 std::vector<StrokePiece>& out, StrokeStats& st) {
        if (!laysInk(run.widths)) return;
        bool allSolid = true;
        for (size_t k = 0; k < run.points.size(); ++k)
            allSolid &= dens[k] >= 1 || solidAt(run.widths[k], dens[k], L);
        if (allSolid) {
            out.push_back(run);
            ++st.pieces;
            return;
        }
        StrokePiece solid;
        solid.layer = run.layer;
        auto endSolid = [&]() {
            if (solid.points.size() >= 2 && laysInk(solid.widths)) out.push_back(solid), ++st.pieces;
            solid.points.clear(), solid.widths.clear();
        };
        float toNext = 0;  // arc length to the next dot
        for (size_t k = 0; k + 1 < run.points.size(); ++k) {
            const V2f a = run.points[k], b = run.points[k + 1];
            const float len = (b - a).length();
            const float wm = 0.5f * (run.widths[k] + run.widths[k + 1]),
                        dm = 0.5f * (dens[k] + dens[k + 1]);
            if (solidAt(wm, dm, L)) {
                if (solid.points.empty())
                    solid.points.push_back(a), solid.widths.push_back(run.widths[k]);
                solid.points.push_back(b), solid.widths.push_back(run.widths[k + 1]);
                toNext = 0;
                continue;
            }
            endSolid();
            if (!(dm > 0) || !(wm > 0)) {
                toNext = 0;
                continue;
            }
            float at = toNext;
            while (at < len) {
                const float u = len > 0 ? at / len : 0;
                const float w = run.widths[k] + (run.widths[k + 1] - run.widths[k]) * u;
                const float d = std::max(dens[k] + (dens[k + 1] - dens[k]) * u, 1e-4f);
                StrokePiece dot;
                dot.layer = run.layer;
                dot.dot = true;
                dot.points.push_back(a + (b - a) * u);
                dot.widths.push_back(w);
                if (w > kMinInkWidth) out.push_back(dot), ++st.dots;
                at += std::max(kPi * std::max(w, 1e-3f) / (4 * d), 1e-3f);
            }
            toNext = at - len;
        }
        endSolid();
    }

    static bool solidAt(float w, float d, const scene::StrokeLayer& L) {
        if (d >= 1) return true;
        if (!(d > 0)) return false;
        const float s = kPi * w / (4 * d);
        return s < std::max(L.dotSpacing, w);  // dots closer than the minimum, or overlapping
    }

    const scene::SceneDesc& scene_;
    const accel::EmbreeScene& embree_;
    const CameraModel& cam_;
    const vm::Services& sv_;
    Diagnostics& diag_;
    const std::map<std::string, ToneImage>* tones_;
    const ToneImage* tone_ = nullptr;  // the current line's layer's
    V3f eye_, viewAxis_;
    std::vector<float> sym_[12];
    V3f gravityDir_{0, -1, 0};  // the layer's gravity, world space (fluid_d)
    std::vector<float> corr_, lod_, width_, density_, offset_, tmp_, cos_, vis2_;
    std::vector<V3f> P_, N_, pts_, bisect_;
    std::vector<uint32_t> who_, idx_, order_;
    std::vector<float> ox_, oy_, oz_, dx_, dy_, dz_, tn_, tf_, vis_;
    std::vector<uint8_t> present_;
    shading::ShadingBatch batch_;
    vm::Machine machine_;
    std::shared_ptr<vm::ShaderInstance> instance_;
    size_t rayCount_ = 0;
    bool tolerance_ = false;  // the current line's visibility rays stop short (contours)
};

// A contour layer's lines for this camera: creases and borders of the mesh, and
// its smooth silhouettes seen from the eye (in the mesh's object space, where the
// lines live like streamlines do).
std::shared_ptr<const strokes::LineSet> contourLines(const scene::Mesh& m, const std::vector<V3f>& P,
                                                    const std::vector<V3f>& N, const scene::StrokeLayer& L,
                                                    const CameraModel& camera, float step) {
    auto set = std::make_shared<strokes::LineSet>();
    strokes::FeatureOptions fo;
    fo.creases = L.creases, fo.borders = L.borders, fo.creaseAngle = L.creaseAngle;
    set->lines = strokes::featureEdges(P, m.indices, fo);
    if (L.silhouettes) {
        const M44d toObject = m.objectToWorld.inverse();
        const V3f eye = xformPoint(toObject, xformPoint(camera.cameraToWorld(), V3f(0, 0, 0)));
        const V3f view = normalizedOr(xformVector(toObject, xformVector(camera.cameraToWorld(), V3f(0, 0, 1))),
                                      V3f(0, 0, 1));
        // (The zero set of N . V is the same for N and -N: flipped normals need nothing.)
        // Without vertex normals the mesh is shaded flat, and its silhouette is made of edges.
        for (strokes::Streamline& l :
             N.size() == P.size() ? strokes::smoothSilhouettes(P, m.indices, N, eye, camera.perspective(), view)
                                  : strokes::facetSilhouettes(P, m.indices, eye, camera.perspective(), view))
            set->lines.push_back(std::move(l));
    }
    // Samples as close as a streamline's steps: visibility, widths and tips are per sample.
    for (strokes::Streamline& l : set->lines) l = strokes::resampled(l, step);
    set->gaps.resize(set->lines.size());
    return set;
}

}  // namespace

// A Curves primitive's own curves as one level of lines: its centre lines, each
// point's width in pixels as the "rule" symbol (the default width formula draws it).
std::shared_ptr<const strokes::LineSet> curveInk(const scene::Mesh& m, const CameraModel& camera, float scale,
                                                 std::string& problem) {
    if (m.curveLines.empty()) {
        problem = "Attribute \"strokes\" \"lines\" [\"curves\"] draws the curves of Curves primitives; this is " +
                  m.kind + " (" + m.loc.str() + ")";
        return nullptr;
    }
    auto set = std::make_shared<strokes::LineSet>();
    for (const scene::Mesh::CurveLine& c : m.curveLines) {
        if (c.points.size() < 2) continue;
        strokes::Streamline s;
        s.points = c.points, s.triangles = c.triangles;
        s.rule.resize(c.points.size());
        for (size_t k = 0; k < c.points.size(); ++k) {
            const float depth = std::max(camera.depth(xformPoint(m.objectToWorld, c.points[k])), camera.nearClip());
            s.rule[k] = c.widths[k] * scale / std::max(camera.pixelSizeAt(depth), 1e-20f);
        }
        set->lines.push_back(std::move(s));
    }
    set->baseSpacing = 1;
    return set;
}

const std::vector<std::string>& strokeSymbols() {
    return kSymbols;
}

std::string strokeFormulaSource(const std::string& width, const std::string& density) {
    std::string s = "surface inkray_stroke_formula(\n";
    for (const std::string& name : kSymbols) s += "    varying float " + name + " = 0;\n";
    s += "    output varying float width = 1; output varying float density = 1;)\n{\n";
    s += "    width = (\n" + width + "\n    );\n";
    s += "    density = (\n" + density + "\n    );\n}\n";
    return s;
}

bool sceneHasStrokes(const scene::SceneDesc& scene) {
    for (const scene::Mesh& m : scene.meshes)
        if (m.master < 0 && !scene.attributes[m.attributes].strokes.empty()) return true;
    return false;
}

float ToneImage::at(const V2f& raster) const {
    if (tone.empty()) return 0;
    const float fx = std::clamp(raster.x - 0.5f - float(region.x0), 0.f, float(region.width() - 1));
    const float fy = std::clamp(raster.y - 0.5f - float(region.y0), 0.f, float(region.height() - 1));
    const int x = std::min(int(fx), region.width() - 2 < 0 ? 0 : region.width() - 2);
    const int y = std::min(int(fy), region.height() - 2 < 0 ? 0 : region.height() - 2);
    const int x1 = std::min(x + 1, region.width() - 1), y1 = std::min(y + 1, region.height() - 1);
    const float u = fx - float(x), v = fy - float(y);
    const size_t W = size_t(region.width());
    auto t = [&](int xx, int yy) { return tone[size_t(yy) * W + size_t(xx)]; };
    return (t(x, y) * (1 - u) + t(x1, y) * u) * (1 - v) + (t(x, y1) * (1 - u) + t(x1, y1) * u) * v;
}

StrokeSet strokePass(const scene::SceneDesc& scene, const accel::EmbreeScene& embree, const CameraModel& camera,
                     std::shared_ptr<shading::SlScene> sl, int threads, Session& session,
                     const std::map<std::string, ToneImage>* tones) {
    StrokeSet set;
    set.width = scene.options.xres, set.height = scene.options.yres;
    set.background = scene.options.strokes.background;
    if (!sceneHasStrokes(scene)) return set;
    if (!sl) sl = std::make_shared<shading::SlScene>(scene, camera.worldToCamera(), session.shaders, session.diagnostics);
    Diagnostics& diag = session.diagnostics;
    FormulaCache renderFormulas;
    std::set<const CompiledFormula*> reported;
    vm::Services sv = sl->services;
    const std::string cacheDir = strokes::cacheDirectory(scene.options.strokes.cacheDir);
    const auto t0 = std::chrono::steady_clock::now();

    // The layers, and their lines (traced in parallel over layers, or cached).
    std::vector<LayerJob> jobs;
    bool warnedMaster = false;
    for (uint32_t mi = 0; mi < scene.meshes.size(); ++mi) {
        const scene::Mesh& m = scene.meshes[mi];
        const auto& layers = scene.attributes[m.attributes].strokes;
        if (layers.empty()) continue;
        if (m.master >= 0) {
            if (!warnedMaster)
                diag.warning(m.loc,
                             "Attribute \"strokes\" on an object instance's "
                                              "master: instances get no streamlines");
            warnedMaster = true;
            continue;
        }
        if (m.triangleCount() == 0) continue;
        for (uint32_t li = 0; li < layers.size(); ++li) {
            LayerJob j;
            j.mesh = &m, j.meshIndex = mi, j.layerIndex = li, j.layer = &layers[li];
            j.formula = compileFormula(layers[li], sl->library.get(), session.formulas, renderFormulas);
            if (reported.insert(j.formula.get()).second)
                for (const Diagnostic& d : j.formula->messages) diag.report(d);
            if (!j.formula->ok) continue;
            const double det = std::fabs(m.objectToWorld.determinant());
            j.scale = det > 0 ? float(std::cbrt(det)) : 1.f;
            jobs.push_back(j);
        }
    }
    // Object-space geometry per mesh (lines are traced there, so a moving object
    // keeps its lines).
    // Per mesh, once for all its layers: its object-space geometry, bounds, and the
    // 10th percentile of the depths of its vertices in frame (the hierarchy's depth).
    struct MeshView {
        std::vector<V3f> P, N;
        V3f lo{1e30f}, hi{-1e30f};
        float nearDepth = 0;
    };
    std::map<uint32_t, MeshView> objectSpace;
    for (const LayerJob& j : jobs) {
        if (objectSpace.count(j.meshIndex)) continue;
        MeshView& view = objectSpace[j.meshIndex];
        auto& P = view.P;
        auto& N = view.N;
        const scene::Mesh& m = *j.mesh;
        if (!m.objectP.empty() && m.objectP.size() == m.P.size()) {
            P = m.objectP, N = m.objectN;
        } else if (m.objectToWorld == M44d()) {
            P = m.P, N = m.N;
        } else {
            const M44d inv = m.objectToWorld.inverse();
            P.reserve(m.P.size());
            for (const V3f& p : m.P) P.push_back(xformPoint(inv, p));
            for (const V3f& n : m.N) N.push_back(normalizedOr(xformNormal(m.objectToWorld, n), n));
        }
        for (const V3f& p : P)
            for (int c = 0; c < 3; ++c) view.lo[c] = std::min(view.lo[c], p[c]), view.hi[c] = std::max(view.hi[c], p[c]);
        // (m.P is in world space.)
        std::vector<float> depths;
        for (const V3f& w : m.P) {
            V2f r;
            float depth = 0;
            if (!camera.project(w, r, depth) || depth < camera.nearClip() || depth > camera.farClip()) continue;
            if (r.x >= 0 && r.y >= 0 && r.x <= float(scene.options.xres) && r.y <= float(scene.options.yres))
                depths.push_back(depth);
        }
        const V3f centre = xformPoint(m.objectToWorld, (view.lo + view.hi) * 0.5f);
        view.nearDepth = std::max(camera.depth(centre), camera.nearClip());
        if (!depths.empty()) {
            auto at = depths.begin() + long(depths.size() / 10);
            std::nth_element(depths.begin(), at, depths.end());
            view.nearDepth = *at;
        }
    }
    for (LayerJob& j : jobs) {
        const scene::StrokeLayer& L = *j.layer;
        const MeshView& view = objectSpace[j.meshIndex];
        const float diag = std::max((view.hi - view.lo).length(), 1e-20f);
        // From target pixels at the object's centre (tips, contour samples).
        const V3f centre = xformPoint(j.mesh->objectToWorld, (view.lo + view.hi) * 0.5f);
        const float pixCentre = camera.pixelSizeAt(std::max(camera.depth(centre), camera.nearClip()));
        j.pixelObject = pixCentre / j.scale;
        if (L.spacing > 0) {
            j.spacingObject = j.baseObject = L.spacing;
            continue;
        }
        j.spacingObject = std::clamp(L.pixelSpacing * pixCentre / j.scale, diag / 2000, diag / 4);
        if (L.lines == scene::StrokeLines::Contours || L.lines == scene::StrokeLines::Curves) continue;
        if ((L.lines == scene::StrokeLines::Sections && L.planes == scene::SectionPlanes::Spline) ||
            L.lines == scene::StrokeLines::Contouring) {
            j.baseObject = j.spacingObject;  // placed by count or by the emphasis rules: one level
            continue;
        }
        // A hierarchy from a quarter of the diagonal down, deep enough for the
        // near part of what is in frame (nearer points are drawn as if they were at
        // view.nearDepth), plus one level fading in. Its lines do not depend on the
        // camera, so they stay cached through a zoom, and a closer camera only adds
        // levels.
        j.lod = true;
        j.baseObject = diag / 4;
        const float nearDepth = view.nearDepth;
        const float lambda =
            std::log2(j.baseObject * j.scale / (L.pixelSpacing * camera.pixelSizeAt(nearDepth)));
        j.levels = uint32_t(std::clamp(std::floor(lambda) + 2, 1.f, float(strokes::kMaxLevels)));
        j.lambdaCap = std::min(lambda, float(j.levels) - 1);
    }
    StrokeStats& st = set.stats;
    tbb::task_arena arena(std::max(1, threads));
    arena.execute([&] {
        tbb::parallel_for(size_t(0), jobs.size(), [&](size_t ji) {
            LayerJob& j = jobs[ji];
            const scene::StrokeLayer& L = *j.layer;
            const auto& P = objectSpace[j.meshIndex].P;
            const auto& N = objectSpace[j.meshIndex].N;
            if (L.lines == scene::StrokeLines::Contours) {
                j.lines = contourLines(*j.mesh, P, N, L, camera, L.step * j.spacingObject);
                return;
            }
            if (L.lines == scene::StrokeLines::Curves) {
                j.lines = curveInk(*j.mesh, camera, j.scale, j.problem);
                return;
            }
            if (L.lines == scene::StrokeLines::Contouring) {
                j.lines = contouringLines(*j.mesh, P, N, L, camera, j.spacingObject, j.pixelObject, j.problem);
                return;
            }
            if (L.lines == scene::StrokeLines::Sections) {
                // Samples as close as a streamline's steps (coarse levels at the
                // reference level's).
                const float unitCap = j.lod ? std::ldexp(j.baseObject, -kReferenceLevel) : INFINITY;
                std::shared_ptr<const strokes::Skeleton> skeleton;
                if (L.planes == scene::SectionPlanes::Skeleton)
                    skeleton = session.skeletons.skeleton(P, j.mesh->indices, skeletonOptions(L));
                j.lines = sectionLines(*j.mesh, P, L, j.baseObject, j.levels, unitCap, j.problem, skeleton.get());
                return;
            }
            // The field is the hierarchy's, the same at every level and distance: its
            // lengths are in units of the layer's spacing, or of the reference level.
            const float fieldSpacing = j.lod ? std::ldexp(j.baseObject, -kReferenceLevel) : j.baseObject;
            strokes::FieldOptions fo;
            fo.anisotropy = L.anisotropy, fo.homogeneity = L.homogeneity;
            fo.smoothRadius = 2 * L.smoothing * fieldSpacing;
            // Bends with a radius over 40 line spacings count as flat.
            fo.flatCurvature = 1 / (40 * fieldSpacing);
            if (L.field == "fluid") {
                fo.fluid = true;
                fo.gravity = normalizedOr(xformVector(j.mesh->objectToWorld.inverse(), L.gravity), V3f(0, -1, 0)) *
                             L.gravity.length();
                fo.fluidSmoothing = L.sphH, fo.fluidSteps = L.sphSteps;
            }
            strokes::StreamlineOptions so;
            so.spacing = j.baseObject, so.step = L.step, so.minLength = L.minLength,
            so.rotation = L.rotation;
            so.tipApproach = L.tipApproach;
            if (j.lod) so.unitCap = fieldSpacing;
            j.lines = session.lines.lines(P, j.mesh->indices, N, fo, so, j.levels, cacheDir, &j.traced);
        });
    });
    // Layers that cannot be drawn are reported and left out.
    for (const LayerJob& j : jobs)
        if (!j.lines) diag.error(j.layer->loc, j.problem);
    jobs.erase(std::remove_if(jobs.begin(), jobs.end(), [](const LayerJob& j) { return !j.lines; }), jobs.end());
    for (LayerJob& j : jobs) {
        // Back faces are culled on closed meshes and one-sided ones: an open
        // two-sided sheet shows its lines from both sides.
        // Contours are drawn where the rays see them: a silhouette lies between front
        // and back faces, and a crease may join a front face to a back one.
        j.cullBack = j.layer->lines != scene::StrokeLines::Contours && j.layer->lines != scene::StrokeLines::Curves &&
                     !j.layer->twoSided &&
                     (j.lines->closed || scene.attributes[j.mesh->attributes].sides == 1);
        if (j.layer->lines == scene::StrokeLines::Streamlines) (j.traced ? st.tracedLayers : st.cachedLayers)++;
        if (j.traced) st.fieldMs += j.lines->fieldMs, st.streamlinesMs += j.lines->streamlinesMs;
        j.drawn = j.lines->levelEnd(j.levels - 1);
        st.lines += j.drawn;
        set.layers.push_back({j.layer->color, j.meshIndex, j.layerIndex});
    }
    const auto t1 = std::chrono::steady_clock::now();
    // Lines in parallel, pieces gathered in line order (deterministic).
    struct LineRef {
        uint32_t job, line;
    };
    std::vector<LineRef> refs;
    for (uint32_t ji = 0; ji < jobs.size(); ++ji)
        for (uint32_t li = 0; li < jobs[ji].drawn; ++li) refs.push_back({ji, li});
    std::vector<std::vector<StrokePiece>> pieces(refs.size());
    std::vector<StrokeStats> lineStats(refs.size());
    sv.tracer = nullptr;
    arena.execute([&] {
        tbb::enumerable_thread_specific<std::unique_ptr<Evaluator>> evals;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, refs.size(), 16),
                          [&](const tbb::blocked_range<size_t>& r) {
                              auto& e = evals.local();
                              if (!e) e = std::make_unique<Evaluator>(scene, embree, camera, sv, diag, tones);
                              for (size_t i = r.begin(); i != r.end(); ++i) {
                                  const LayerJob& j = jobs[refs[i].job];
                                  StrokeStats s;
                                  e->line(j, refs[i].line, refs[i].job, pieces[i], s);
                                  lineStats[i] = s;
                              }
                          });
    });
    for (size_t i = 0; i < refs.size(); ++i) {
        for (auto& p : pieces[i]) set.pieces.push_back(std::move(p));
        st.samples += lineStats[i].samples, st.visibleSamples += lineStats[i].visibleSamples;
        st.pieces += lineStats[i].pieces, st.dots += lineStats[i].dots,
            st.rays += lineStats[i].rays;
    }
    const auto t2 = std::chrono::steady_clock::now();
    (void)t0, (void)t1;
    st.evalMs = std::chrono::duration<double, std::milli>(t2 - t1).count();
    return set;
}

}  // namespace inkray::render
