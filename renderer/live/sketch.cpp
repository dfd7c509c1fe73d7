#include "live/sketch.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "util/atomic_write.h"
#include "accel/embree_scene.h"
#include "util/diagnostics.h"
#include "render/camera.h"
#include "strokes/sections.h"

namespace fs = std::filesystem;

namespace inkray::live {

std::string sketchPath(const std::string& scenePath) {
    const fs::path p(scenePath);
    return (p.parent_path() / (p.stem().string() + ".sketch.rib")).string();
}

std::vector<SketchCurve> readSketches(const std::string& path) {
    std::vector<SketchCurve> out;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream ls(line);
        std::string hash, word, kind;
        if (!(ls >> hash >> word >> kind) || hash != "#" || word != "sketch" || (kind != "axis" && kind != "roi"))
            continue;
        SketchCurve c{kind, {}};
        float x, y, z;
        while (ls >> x >> y >> z) c.points.push_back(V3f(x, y, z));
        if (c.points.size() >= 3) out.push_back(std::move(c));
    }
    return out;
}

void writeSketches(const std::string& path, const std::vector<SketchCurve>& curves) {
    std::ostringstream o;
    o << "# inkray sketches: the axis and ROI curves drawn on the live page (render --watch --serve;\n"
         "# docs/contouring.md \"Sketching\"), in world space. The page rewrites this file after\n"
         "# each curve; each \"# sketch\" line is one curve (undo drops the last), the request\n"
         "# below uses the latest of each kind.\n";
    const SketchCurve *axis = nullptr, *roi = nullptr;
    char b[64];
    for (const SketchCurve& c : curves) {
        o << "# sketch " << c.kind;
        for (const V3f& p : c.points) std::snprintf(b, sizeof b, " %.6g %.6g %.6g", p.x, p.y, p.z), o << b;
        o << "\n";
        (c.kind == "axis" ? axis : roi) = &c;
    }
    if (axis || roi) {
        o << "TransformBegin\n  CoordSysTransform \"world\"\n  Attribute \"strokes\"";
        for (const SketchCurve* c : {axis, roi}) {
            if (!c) continue;
            o << (c == axis ? " \"point axis\" [" : " \"point roicurve\" [");
            for (size_t i = 0; i < c->points.size(); ++i) {
                std::snprintf(b, sizeof b, "%s%.6g %.6g %.6g", i ? "  " : "", c->points[i].x, c->points[i].y,
                              c->points[i].z);
                o << b;
            }
            o << "]";
        }
        o << "\nTransformEnd\n";
    }
    util::writeFileAtomically(path, o.str());
}

std::vector<V3f> castStroke(const scene::SceneDesc& scene, const std::vector<V2f>& raster, bool closed) {
    // A pointer's points: noisy, uneven, many. Three levels of reverse subdivision
    // give a quadratic B-spline's control points; corner cutting, the curve.
    std::vector<V3f> pts;
    for (const V2f& r : raster) pts.push_back(V3f(r.x, r.y, 0));
    pts = strokes::chaikinSubdivide(strokes::chaikinReverse(pts, 3, closed), 2, closed);
    const accel::EmbreeScene embree(scene);
    const render::CameraModel camera(scene.options, scene.camera);
    const size_t n = pts.size();
    std::vector<float> ox(n), oy(n), oz(n), dx(n), dy(n), dz(n), t(n);
    std::vector<RTCHit> hits(n);
    for (size_t i = 0; i < n; ++i) {
        V3f o, d;
        camera.ray(pts[i].x, pts[i].y, o, d);
        ox[i] = o.x, oy[i] = o.y, oz[i] = o.z, dx[i] = d.x, dy[i] = d.y, dz[i] = d.z;
    }
    if (n) embree.intersect(n, ox.data(), oy.data(), oz.data(), dx.data(), dy.data(), dz.data(), 0, INFINITY,
                            hits.data(), t.data(), accel::kCameraRays, false);
    std::vector<V3f> out;
    for (size_t i = 0; i < n; ++i)
        if (hits[i].geomID != RTC_INVALID_GEOMETRY_ID)
            out.push_back(V3f(ox[i] + dx[i] * t[i], oy[i] + dy[i] * t[i], oz[i] + dz[i] * t[i]));
    return out;
}

bool parseSketchRequest(const std::string& body, std::string& kind, std::vector<V2f>& points, std::string& error) {
    auto valueOf = [&](const std::string& key) -> size_t {
        const size_t k = body.find("\"" + key + "\"");
        if (k == std::string::npos) return k;
        const size_t colon = body.find(':', k);
        return colon == std::string::npos ? colon : colon + 1;
    };
    const size_t k = valueOf("kind");
    if (k != std::string::npos) {
        const size_t q0 = body.find('"', k), q1 = q0 == std::string::npos ? q0 : body.find('"', q0 + 1);
        if (q1 != std::string::npos) kind = body.substr(q0 + 1, q1 - q0 - 1);
    }
    if (kind != "axis" && kind != "roi") {
        error = "sketch: \"kind\" must be \"axis\" or \"roi\"";
        return false;
    }
    const size_t p = valueOf("points");
    const size_t open = p == std::string::npos ? p : body.find('[', p);
    const size_t close = open == std::string::npos ? open : body.find(']', open);
    if (close == std::string::npos) {
        error = "sketch: \"points\" must be a list of numbers [x0, y0, x1, y1, ...]";
        return false;
    }
    std::vector<float> v;
    const char* s = body.c_str() + open + 1;
    const char* end = body.c_str() + close;
    while (s < end) {
        while (s < end && (*s == ' ' || *s == ',' || *s == '\n' || *s == '\t' || *s == '\r')) ++s;
        if (s >= end) break;
        char* next = nullptr;
        errno = 0;
        const double x = std::strtod(s, &next);
        if (next == s || errno || !std::isfinite(x) || next > end) {
            error = "sketch: \"points\" must be a list of numbers [x0, y0, x1, y1, ...]";
            return false;
        }
        v.push_back(float(x));
        s = next;
        if (v.size() > 40000) {
            error = "sketch: more than 20000 points";
            return false;
        }
    }
    if (v.size() % 2 || v.size() < 6) {
        error = "sketch: a curve needs at least 3 points (x, y pairs)";
        return false;
    }
    points.clear();
    for (size_t i = 0; i + 1 < v.size(); i += 2) points.push_back(V2f(v[i], v[i + 1]));
    return true;
}

}  // namespace inkray::live
