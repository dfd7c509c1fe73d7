#include "output/stroke_draw.h"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>

#include "util/atomic_write.h"
#include "util/diagnostics.h"

namespace inkray::output {

namespace fs = std::filesystem;
using strokes::StrokePiece;
using strokes::StrokeSet;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxPriority = 2;

// Appends the piece's outline to the current path. Orientation: every sub-path
// runs the same way (caps and joins drawn with cairo_arc_negative), so with
// non-zero winding the overlaps of one piece fill instead of cancelling.
void outline(cairo_t* cr, const StrokePiece& p) {
    const size_t n = p.points.size();
    if (n == 0) return;
    if (p.dot || n == 1) {
        const double r = 0.5 * double(p.widths[0]);
        if (!(r > 0)) return;
        cairo_new_sub_path(cr);
        cairo_arc_negative(cr, p.points[0].x, p.points[0].y, r, 0, -2 * kPi);
        cairo_close_path(cr);
        return;
    }
    // Unit normals per vertex from the averaged tangent.
    std::vector<double> nx(n), ny(n);
    for (size_t k = 0; k < n; ++k) {
        const V2f a = p.points[k > 0 ? k - 1 : 0], b = p.points[std::min(k + 1, n - 1)];
        double tx = double(b.x - a.x), ty = double(b.y - a.y);
        const double len = std::hypot(tx, ty);
        if (len > 0)
            tx /= len, ty /= len;
        else
            tx = 1, ty = 0;
        nx[k] = -ty, ny[k] = tx;
    }
    auto r = [&](size_t k) { return 0.5 * double(std::max(p.widths[k], 0.f)); };
    cairo_new_sub_path(cr);
    cairo_move_to(cr, p.points[0].x + nx[0] * r(0), p.points[0].y + ny[0] * r(0));
    for (size_t k = 1; k < n; ++k)
        cairo_line_to(cr, p.points[k].x + nx[k] * r(k), p.points[k].y + ny[k] * r(k));
    // The end cap: half a circle around the tip, from the +normal side to the -normal side.
    const double ae = std::atan2(ny[n - 1], nx[n - 1]);
    if (r(n - 1) > 0)
        cairo_arc_negative(cr, p.points[n - 1].x, p.points[n - 1].y, r(n - 1), ae, ae - kPi);
    for (size_t k = n; k-- > 0;)
        cairo_line_to(cr, p.points[k].x - nx[k] * r(k), p.points[k].y - ny[k] * r(k));
    const double as = std::atan2(-ny[0], -nx[0]);
    if (r(0) > 0) cairo_arc_negative(cr, p.points[0].x, p.points[0].y, r(0), as, as - kPi);
    cairo_close_path(cr);
    // Round joins where the line turns sharply enough for the offsets to open a gap.
    for (size_t k = 1; k + 1 < n; ++k) {
        const double ax = double(p.points[k].x - p.points[k - 1].x),
                     ay = double(p.points[k].y - p.points[k - 1].y);
        const double bx = double(p.points[k + 1].x - p.points[k].x),
                     by = double(p.points[k + 1].y - p.points[k].y);
        const double la = std::hypot(ax, ay), lb = std::hypot(bx, by);
        if (!(la > 0 && lb > 0) || !(r(k) > 0)) continue;
        if ((ax * bx + ay * by) / (la * lb) > 0.9)
            continue;  // under ~25 degrees: the outline is smooth
        cairo_new_sub_path(cr);
        cairo_arc_negative(cr, p.points[k].x, p.points[k].y, r(k), 0, -2 * kPi);
        cairo_close_path(cr);
    }
}

// The piece widened by its halo on each side: the paper it clears.
StrokePiece haloOf(const StrokePiece& p) {
    StrokePiece h = p;
    for (float& w : h.widths) w = std::max(w, 0.f) + 2 * p.halo;
    return h;
}

// The pieces of layer `li` with priority `pr`, in their order.
template <class F>
void eachPiece(const StrokeSet& set, size_t li, int pr, F&& f) {
    for (const StrokePiece& p : set.pieces)
        if (p.layer == li && p.priority == pr) f(p);
}

// Vectors: per layer and priority, the halos as paper-coloured paths, then the
// lines, so a plotter or a print shop gets the raster's picture.
void drawLayers(cairo_t* cr, const StrokeSet& set) {
    cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
    for (size_t li = 0; li < set.layers.size(); ++li) {
        const V3f c = set.layers[li].color;
        for (int pr = 0; pr <= kMaxPriority; ++pr) {
            cairo_set_source_rgb(cr, double(set.background.x), double(set.background.y), double(set.background.z));
            eachPiece(set, li, pr, [&](const StrokePiece& p) {
                if (p.halo > 0) outline(cr, haloOf(p)), cairo_fill(cr);
            });
            cairo_set_source_rgb(cr, double(c.x), double(c.y), double(c.z));
            eachPiece(set, li, pr, [&](const StrokePiece& p) {
                outline(cr, p);
                cairo_fill(cr);  // one path element per piece
            });
        }
    }
}

}  // namespace

FloatBuffer rasterizeStrokes(const StrokeSet& set, int x0, int y0, int w, int h) {
    // (A frame's floats: on huge pages, zeroed here.)
    FloatBuffer out(size_t(std::max(w, 0)) * size_t(std::max(h, 0)) * 4);
    std::fill(out.begin(), out.end(), 0.f);
    if (w <= 0 || h <= 0 || set.pieces.empty()) return out;
    // Which (layer, priority) groups have pieces, and halos: no mask for an empty one.
    std::vector<uint8_t> has(set.layers.size() * (kMaxPriority + 1), 0);
    for (const StrokePiece& p : set.pieces)
        if (p.layer < set.layers.size() && p.priority <= kMaxPriority)
            has[p.layer * (kMaxPriority + 1) + p.priority] |= p.halo > 0 ? 3 : 1;
    // Each piece's rows (raster y, its widest reach and halo, a pixel to spare), so
    // a band of rows draws only the pieces that reach it.
    std::vector<float> top(set.pieces.size()), bottom(set.pieces.size());
    for (size_t i = 0; i < set.pieces.size(); ++i) {
        const StrokePiece& p = set.pieces[i];
        float reach = 0, lo = INFINITY, hi = -INFINITY;
        for (float wd : p.widths) reach = std::max(reach, wd);
        for (const V2f& q : p.points) lo = std::min(lo, q.y), hi = std::max(hi, q.y);
        reach = 0.5f * reach + 2 * p.halo + 2;
        top[i] = lo - reach - float(y0), bottom[i] = hi + reach - float(y0);
    }
    // Bands of rows, drawn in parallel, each into an 8-bit coverage mask of its own
    // per layer, composited in order in float. A band is the frame's surface moved by
    // whole rows, so its pixels get the same coverage as one surface would give.
    constexpr int kBand = 64;
    const int bands = (h + kBand - 1) / kBand;
    std::atomic<bool> failed{false};
    tbb::parallel_for(0, bands, [&](int bi) {
        const int b0 = bi * kBand, bh = std::min(kBand, h - b0);
        cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_A8, w, bh);
        if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) {
            cairo_surface_destroy(s);
            failed = true;
            return;
        }
        const int stride = cairo_image_surface_get_stride(s);
        auto inBand = [&](const StrokePiece& p) {
            const size_t i = size_t(&p - set.pieces.data());
            return bottom[i] >= float(b0) && top[i] <= float(b0 + bh);
        };
        // Fills the mask with the pieces `pick` takes (as `shape` gives them); false if none.
        auto mask = [&](auto&& pick, auto&& shape) {
            cairo_t* cr = cairo_create(s);
            cairo_set_operator(cr, CAIRO_OPERATOR_CLEAR);
            cairo_paint(cr);
            cairo_set_operator(cr, CAIRO_OPERATOR_OVER);
            cairo_translate(cr, -x0, -(y0 + b0));
            cairo_set_fill_rule(cr, CAIRO_FILL_RULE_WINDING);
            cairo_set_source_rgba(cr, 0, 0, 0, 1);
            bool any = false;
            for (const StrokePiece& p : set.pieces)
                if (pick(p) && inBand(p)) outline(cr, shape(p)), any = true;
            if (any) cairo_fill(cr);
            cairo_destroy(cr);
            cairo_surface_flush(s);
            return any;
        };
        const unsigned char* data = cairo_image_surface_get_data(s);
        auto each = [&](auto&& f) {
            for (int y = 0; y < bh; ++y)
                for (int x = 0; x < w; ++x) {
                    const float a = float(data[size_t(y) * size_t(stride) + size_t(x)]) / 255.f;
                    if (a != 0) f(&out[(size_t(b0 + y) * size_t(w) + size_t(x)) * 4], a);
                }
        };
        for (size_t li = 0; li < set.layers.size(); ++li) {
            const V3f c = set.layers[li].color;
            for (int pr = 0; pr <= kMaxPriority; ++pr) {
                const uint8_t group = has[li * (kMaxPriority + 1) + size_t(pr)];
                if (!group) continue;
                // Halos clear the strokes drawn so far (the paper shows), then the lines go on.
                if ((group & 2) && mask([&](const StrokePiece& p) { return p.layer == li && p.priority == pr && p.halo > 0; },
                                        [](const StrokePiece& p) { return haloOf(p); }))
                    each([](float* o, float a) {
                        for (int k = 0; k < 4; ++k) o[k] *= 1 - a;
                    });
                if (!mask([&](const StrokePiece& p) { return p.layer == li && p.priority == pr; },
                          [](const StrokePiece& p) -> const StrokePiece& { return p; }))
                    continue;
                each([&](float* o, float a) {
                    o[0] = c.x * a + o[0] * (1 - a);
                    o[1] = c.y * a + o[1] * (1 - a);
                    o[2] = c.z * a + o[2] * (1 - a);
                    o[3] = a + o[3] * (1 - a);
                });
            }
        }
        cairo_surface_destroy(s);
    });
    if (failed)
        throw InkrayError(kExitIO, "strokes: cannot make a " + std::to_string(w) + "x" + std::to_string(kBand) +
                                       " drawing surface");
    return out;
}

std::string stableSvgIds(const std::string& svg) {
    // Cairo names a page's group, and the images and surfaces it draws from, after
    // surface numbers counted across the whole process (`<g id="surface12">`), so
    // the same strokes would be written differently as frame 5 of a batch and alone.
    // Each number is renumbered by first appearance, in ids and references (one
    // number for all prefixes: Cairo gives a surface's image the surface's number).
    static const char* const kPrefixes[] = {"surface", "image", "source"};
    std::map<std::string, size_t> renamed;
    std::string out;
    out.reserve(svg.size());
    for (size_t i = 0; i < svg.size();) {
        const char c = svg[i];
        const bool opens = (c == '"' && i >= 3 && svg.compare(i - 3, 3, "id=") == 0) || c == '#';
        size_t taken = 0;
        if (opens)
            for (int k = 0; k < 3 && !taken; ++k) {
                const size_t n = std::strlen(kPrefixes[k]);
                if (svg.compare(i + 1, n, kPrefixes[k]) != 0) continue;
                size_t e = i + 1 + n;
                while (e < svg.size() && std::isdigit(static_cast<unsigned char>(svg[e]))) ++e;
                if (e == i + 1 + n) continue;
                const std::string key = svg.substr(i + 1 + n, e - i - 1 - n);
                const size_t id = renamed.emplace(key, renamed.size() + 1).first->second;
                out += c, out += kPrefixes[k], out += std::to_string(id);
                taken = e - i;
            }
        if (taken) {
            i += taken;
        } else {
            out += c;
            ++i;
        }
    }
    return out;
}

void writeStrokeVectors(const StrokeSet& set, const std::string& path, VectorFormat format) {
    const fs::path target(path);
    const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        throw InkrayError(
            kExitIO, path + ": cannot write: the folder '" + dir.string() + "' does not exist");
    // Drawn into memory, then written whole (util/atomic_write.h).
    std::string bytes;
    auto append = [](void* closure, const unsigned char* data, unsigned int length) -> cairo_status_t {
        static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
        return CAIRO_STATUS_SUCCESS;
    };
    cairo_surface_t* s = format == VectorFormat::Svg
                             ? cairo_svg_surface_create_for_stream(append, &bytes, set.width, set.height)
                             : cairo_pdf_surface_create_for_stream(append, &bytes, set.width, set.height);
    if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) {
        const std::string why = cairo_status_to_string(cairo_surface_status(s));
        cairo_surface_destroy(s);
        throw InkrayError(kExitIO, path + ": cannot write: " + why);
    }
    if (format == VectorFormat::Svg)
        cairo_svg_surface_restrict_to_version(s, CAIRO_SVG_VERSION_1_1);
    else  // no creation date: the same strokes give the same bytes on any day
        cairo_pdf_surface_set_metadata(s, CAIRO_PDF_METADATA_CREATE_DATE, "");
    cairo_t* cr = cairo_create(s);
    cairo_rectangle(cr, 0, 0, set.width, set.height);
    cairo_set_source_rgb(cr, double(set.background.x), double(set.background.y),
                         double(set.background.z));
    cairo_fill(cr);
    drawLayers(cr, set);
    cairo_destroy(cr);
    cairo_surface_finish(s);
    const cairo_status_t st = cairo_surface_status(s);
    cairo_surface_destroy(s);
    if (st != CAIRO_STATUS_SUCCESS) throw InkrayError(kExitIO, path + ": cannot write: " + cairo_status_to_string(st));
    util::writeFileAtomically(path, format == VectorFormat::Svg ? stableSvgIds(bytes) : bytes);
}

}  // namespace inkray::output
