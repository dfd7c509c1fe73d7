#include "scene/tessellate.h"

#include <algorithm>
#include <cmath>

#include "util/diagnostics.h"

namespace inkray::scene {

using rib::Param;
using rib::ParamClass;
using rib::ParamList;

void checkPrimvarCount(const SourceLoc& loc, const std::string& request, const Param& p,
                       size_t expectedItems) {
    size_t per = size_t(p.decl.valuesPerItem());
    size_t items = p.valueCount() / per;
    if (items != expectedItems)
        sceneError(p.loc.line ? p.loc : loc,
                   request + ": \"" + p.name + "\" (" + rib::paramClassName(p.decl.cls) + ") needs " +
                       std::to_string(expectedItems) + " values of " + std::to_string(per) +
                       " floats, got " + std::to_string(items));
}

static std::vector<float> paramFloats(const Param& p) {
    if (!p.ints.empty()) return std::vector<float>(p.ints.begin(), p.ints.end());
    return p.floats;
}

// A primvar named and typed after its parameter, with no data yet.
static Primvar primvarFor(const Param& p) {
    Primvar pv;
    pv.name = p.name;
    pv.type = p.decl.type;
    pv.components = p.decl.valuesPerItem();
    return pv;
}

static bool skipPrimvar(const Param& p) {
    return p.name == "P" || p.name == "N" || p.name == "Pw" || p.name == "Pz" || p.isStringType() ||
           p.decl.type == rib::ParamType::Matrix;
}

// ---------------------------------------------------------------- polygons

namespace {

// Projects loops onto the plane most perpendicular to the Newell normal.
struct Projector {
    int ax = 0, ay = 1;
    bool flip = false;
    explicit Projector(const std::vector<V3f>& outline) {
        V3d n(0, 0, 0);
        for (size_t i = 0; i < outline.size(); ++i) {
            const V3f& a = outline[i];
            const V3f& b = outline[(i + 1) % outline.size()];
            n.x += double(a.y - b.y) * (a.z + b.z);
            n.y += double(a.z - b.z) * (a.x + b.x);
            n.z += double(a.x - b.x) * (a.y + b.y);
        }
        V3d an(std::fabs(n.x), std::fabs(n.y), std::fabs(n.z));
        int drop = an.x >= an.y && an.x >= an.z ? 0 : (an.y >= an.z ? 1 : 2);
        ax = (drop + 1) % 3;
        ay = (drop + 2) % 3;
        flip = n[drop] < 0;  // keep outline counter-clockwise in 2-D
    }
    V2f operator()(const V3f& p) const { return flip ? V2f(p[ay], p[ax]) : V2f(p[ax], p[ay]); }
};

double cross2(const V2f& o, const V2f& a, const V2f& b) {
    return double(a.x - o.x) * (b.y - o.y) - double(a.y - o.y) * (b.x - o.x);
}

double signedArea(const std::vector<V2f>& pts, const std::vector<uint32_t>& ids) {
    double a = 0;
    for (size_t i = 0; i < ids.size(); ++i) {
        const V2f& p = pts[ids[i]];
        const V2f& q = pts[ids[(i + 1) % ids.size()]];
        a += double(p.x) * q.y - double(q.x) * p.y;
    }
    return 0.5 * a;
}

bool pointInTriangle(const V2f& p, const V2f& a, const V2f& b, const V2f& c) {
    return cross2(a, b, p) >= 0 && cross2(b, c, p) >= 0 && cross2(c, a, p) >= 0;
}

// Ear clipping over a doubly linked ring, in O(n log n) for the polygons met in
// practice: the test that no vertex lies inside a candidate ear looks only at the
// vertices near it, found along a z-order (Morton) list of the ring; holes are
// joined to the outline one at a time by a bridge found with one ray each, so
// thousands of holes cost thousands of passes over the ring, not a search of
// every pair. (The method of mapbox's earcut, written afresh here.)
class EarClipper {
public:
    explicit EarClipper(const std::vector<V2f>& pts) : pts_(pts) {}

    // A ring of the given point ids, in their order; returns its first node.
    int ring(const std::vector<uint32_t>& ids) {
        int first = -1, last = -1;
        for (uint32_t id : ids) {
            const int n = node(id);
            if (first < 0) {
                first = last = n;
                N_[size_t(n)].prev = N_[size_t(n)].next = n;
                continue;
            }
            link(last, n);
            last = n;
        }
        return first;
    }

    // Joins the hole rings (clockwise, the outline counter-clockwise) into the
    // outline, leftmost holes first; a hole that cannot be bridged is left out.
    int joinHoles(int outer, std::vector<int> holes) {
        std::vector<std::pair<float, int>> order;
        for (int h : holes) order.push_back({P(leftmost(h)).x, leftmost(h)});
        std::sort(order.begin(), order.end());
        for (const auto& [x, h] : order) {
            (void)x;
            const int bridge = findBridge(h, outer);
            if (bridge < 0) continue;
            split(bridge, h);
        }
        return outer;
    }

    void clip(int start, std::vector<uint32_t>& tris) {
        size_t count = 0;
        for (int p = start;;) {
            ++count;
            p = N_[size_t(p)].next;
            if (p == start) break;
        }
        if (count > 64) zIndex(start);
        int ear = start, stop = start;
        int pass = 0;
        while (N_[size_t(ear)].prev != N_[size_t(ear)].next) {
            const int a = N_[size_t(ear)].prev, c = N_[size_t(ear)].next;
            if (isEar(ear)) {
                tris.insert(tris.end(), {N_[size_t(a)].id, N_[size_t(ear)].id, N_[size_t(c)].id});
                remove(ear);
                ear = N_[size_t(c)].next;
                stop = ear;
                pass = 0;
                continue;
            }
            ear = c;
            if (ear != stop) continue;
            // A whole turn without an ear: drop repeated and collinear vertices and try
            // again; then fan what is left (self-touching or degenerate input).
            if (pass == 0) {
                ear = stop = filter(ear);
                pass = 1;
                continue;
            }
            const int first = ear;
            for (int q = N_[size_t(first)].next; N_[size_t(q)].next != first; q = N_[size_t(q)].next)
                tris.insert(tris.end(), {N_[size_t(first)].id, N_[size_t(q)].id, N_[size_t(N_[size_t(q)].next)].id});
            return;
        }
    }

private:
    struct Node {
        uint32_t id;
        int prev = -1, next = -1, prevZ = -1, nextZ = -1;
        uint32_t z = 0;
        bool removed = false;
    };
    const std::vector<V2f>& pts_;
    std::vector<Node> N_;
    bool zOrdered_ = false;

    const V2f& P(int n) const { return pts_[N_[size_t(n)].id]; }
    int node(uint32_t id) {
        N_.push_back(Node{id});
        return int(N_.size()) - 1;
    }
    void link(int a, int b) {  // inserts b after a
        const int an = N_[size_t(a)].next < 0 ? a : N_[size_t(a)].next;
        N_[size_t(b)].prev = a, N_[size_t(b)].next = an;
        N_[size_t(a)].next = b, N_[size_t(an)].prev = b;
    }
    void remove(int n) {
        Node& x = N_[size_t(n)];
        N_[size_t(x.prev)].next = x.next, N_[size_t(x.next)].prev = x.prev;
        if (x.prevZ >= 0) N_[size_t(x.prevZ)].nextZ = x.nextZ;
        if (x.nextZ >= 0) N_[size_t(x.nextZ)].prevZ = x.prevZ;
        x.removed = true;
    }
    double turn(int n) const { return cross2(P(N_[size_t(n)].prev), P(n), P(N_[size_t(n)].next)); }

    bool isEar(int b) const {
        const int a = N_[size_t(b)].prev, c = N_[size_t(b)].next;
        const V2f &pa = P(a), &pb = P(b), &pc = P(c);
        if (cross2(pa, pb, pc) <= 0) return false;  // reflex or degenerate
        auto blocks = [&](int q) {
            if (q == a || q == b || q == c) return false;
            const V2f& pq = P(q);
            if (pq == pa || pq == pb || pq == pc) return false;  // a bridge's twin
            return pointInTriangle(pq, pa, pb, pc);
        };
        if (!zOrdered_) {
            for (int q = N_[size_t(c)].next; q != a; q = N_[size_t(q)].next)
                if (blocks(q)) return false;
            return true;
        }
        // Only the vertices whose z-order lies within the ear's bounding box.
        const float x0 = std::min({pa.x, pb.x, pc.x}), x1 = std::max({pa.x, pb.x, pc.x});
        const float y0 = std::min({pa.y, pb.y, pc.y}), y1 = std::max({pa.y, pb.y, pc.y});
        const uint32_t z0 = zOf(x0, y0), z1 = zOf(x1, y1);
        for (int q = N_[size_t(b)].nextZ; q >= 0 && N_[size_t(q)].z <= z1; q = N_[size_t(q)].nextZ)
            if (blocks(q)) return false;
        for (int q = N_[size_t(b)].prevZ; q >= 0 && N_[size_t(q)].z >= z0; q = N_[size_t(q)].prevZ)
            if (blocks(q)) return false;
        return true;
    }

    float minX_ = 0, minY_ = 0, inv_ = 0;
    uint32_t zOf(float x, float y) const {
        auto spread = [](uint32_t v) {
            v = (v | (v << 8)) & 0x00FF00FFu;
            v = (v | (v << 4)) & 0x0F0F0F0Fu;
            v = (v | (v << 2)) & 0x33333333u;
            v = (v | (v << 1)) & 0x55555555u;
            return v;
        };
        const auto q = [&](float v, float lo) {
            return uint32_t(std::clamp(double(v - lo) * double(inv_), 0.0, 32767.0));
        };
        return spread(q(x, minX_)) | (spread(q(y, minY_)) << 1);
    }
    void zIndex(int start) {
        minX_ = minY_ = INFINITY;
        float maxX = -INFINITY, maxY = -INFINITY;
        std::vector<int> ring;
        int p = start;
        do {
            const V2f& v = P(p);
            minX_ = std::min(minX_, v.x), minY_ = std::min(minY_, v.y);
            maxX = std::max(maxX, v.x), maxY = std::max(maxY, v.y);
            ring.push_back(p);
            p = N_[size_t(p)].next;
        } while (p != start);
        const float size = std::max(maxX - minX_, maxY - minY_);
        inv_ = size > 0 ? 32767.f / size : 0.f;
        for (int n : ring) N_[size_t(n)].z = zOf(P(n).x, P(n).y);
        std::stable_sort(ring.begin(), ring.end(), [&](int a, int b) { return N_[size_t(a)].z < N_[size_t(b)].z; });
        for (size_t k = 0; k < ring.size(); ++k) {
            N_[size_t(ring[k])].prevZ = k ? ring[k - 1] : -1;
            N_[size_t(ring[k])].nextZ = k + 1 < ring.size() ? ring[k + 1] : -1;
        }
        zOrdered_ = true;
    }

    // Drops repeated vertices and collinear ones; returns a node still in the ring.
    int filter(int start) {
        int p = start;
        bool again;
        do {
            again = false;
            const int nx = N_[size_t(p)].next;
            if (nx == p || N_[size_t(nx)].next == p) return p;
            if (P(p) == P(nx) || turn(p) == 0) {
                remove(p);
                p = start = N_[size_t(p)].prev;
                again = true;
            } else {
                p = nx;
            }
        } while (again || p != start);
        return p;
    }

    int leftmost(int start) const {
        int best = start;
        for (int p = N_[size_t(start)].next; p != start; p = N_[size_t(p)].next)
            if (P(p).x < P(best).x || (P(p).x == P(best).x && P(p).y < P(best).y)) best = p;
        return best;
    }

    // Whether the segment from a toward point b leaves a into the polygon's inside
    // (counter-clockwise ring: the inside is on the left of each edge).
    bool locallyInside(int a, const V2f& b) const {
        const V2f &pp = P(N_[size_t(a)].prev), &pa = P(a), &pn = P(N_[size_t(a)].next);
        const bool leftOfNext = cross2(pa, pn, b) >= 0, leftOfPrev = cross2(pp, pa, b) >= 0;
        return cross2(pp, pa, pn) >= 0 ? leftOfNext && leftOfPrev : leftOfNext || leftOfPrev;
    }

    // The outline vertex to join hole vertex h to: the ray from h toward -x meets
    // the nearest edge at q; of that edge's left end and the vertices inside the
    // triangle (h, q, that end), the one seen at the smallest angle from the ray.
    int findBridge(int h, int outer) const {
        const V2f hp = P(h);
        double qx = -INFINITY;
        int m = -1;
        int p = outer;
        do {
            const int n = N_[size_t(p)].next;
            const V2f &a = P(p), &b = P(n);
            if (a.y != b.y && hp.y >= std::min(a.y, b.y) && hp.y <= std::max(a.y, b.y)) {
                const double x = double(a.x) + (double(hp.y) - a.y) * (double(b.x) - a.x) / (double(b.y) - a.y);
                if (x <= hp.x && x > qx) {
                    qx = x;
                    m = a.x < b.x ? p : n;
                    // The hole touches the outline at a vertex: join them there.
                    if (x == hp.x && hp.y == a.y) return p;
                    if (x == hp.x && hp.y == b.y) return n;
                }
            }
            p = n;
        } while (p != outer);
        if (m < 0) return -1;
        const V2f mp = P(m);
        const V2f q(float(qx), hp.y);
        auto inTriangle = [&](const V2f& v) {
            const double d1 = cross2(hp, q, v), d2 = cross2(q, mp, v), d3 = cross2(mp, hp, v);
            return (d1 >= 0 && d2 >= 0 && d3 >= 0) || (d1 <= 0 && d2 <= 0 && d3 <= 0);
        };
        int best = m;
        double bestTan = INFINITY;
        p = m;
        do {
            const V2f& v = P(p);
            if (hp.x >= v.x && v.x >= mp.x && hp.x != v.x && inTriangle(v)) {
                const double t = std::fabs(double(hp.y) - v.y) / (double(hp.x) - v.x);
                if (locallyInside(p, hp) && (t < bestTan || (t == bestTan && v.x > P(best).x))) best = p, bestTan = t;
            }
            p = N_[size_t(p)].next;
        } while (p != m);
        return best;
    }

    // Joins the ring of b into the ring of a by the segment a-b, walked both ways:
    // a, b, (b's ring), b', a', (the rest of a's ring).
    void split(int a, int b) {
        const int a2 = node(N_[size_t(a)].id), b2 = node(N_[size_t(b)].id);
        const int an = N_[size_t(a)].next, bp = N_[size_t(b)].prev;
        N_[size_t(a)].next = b, N_[size_t(b)].prev = a;
        N_[size_t(a2)].next = an, N_[size_t(an)].prev = a2;
        N_[size_t(b2)].next = a2, N_[size_t(a2)].prev = b2;
        N_[size_t(bp)].next = b2, N_[size_t(b2)].prev = bp;
    }
};

}  // namespace

std::vector<uint32_t> triangulatePolygon(const std::vector<std::vector<V3f>>& loops) {
    std::vector<uint32_t> tris;
    if (loops.empty() || loops[0].size() < 3) return tris;
    Projector proj(loops[0]);
    std::vector<V2f> pts;
    std::vector<std::vector<uint32_t>> ids(loops.size());
    for (size_t l = 0; l < loops.size(); ++l)
        for (const V3f& p : loops[l]) {
            ids[l].push_back(uint32_t(pts.size()));
            pts.push_back(proj(p));
        }
    if (loops.size() == 1 && loops[0].size() == 3) return {0, 1, 2};
    std::vector<uint32_t> outline = ids[0];
    if (signedArea(pts, outline) < 0) std::reverse(outline.begin(), outline.end());
    EarClipper ec(pts);
    const int outer = ec.ring(outline);
    std::vector<int> holes;
    for (size_t l = 1; l < loops.size(); ++l) {
        if (ids[l].size() < 3) continue;
        std::vector<uint32_t> hole = ids[l];
        if (signedArea(pts, hole) > 0) std::reverse(hole.begin(), hole.end());  // holes clockwise
        holes.push_back(ec.ring(hole));
    }
    ec.clip(ec.joinHoles(outer, holes), tris);
    // The 2-D winding was made counter-clockwise; keep the original 3-D orientation.
    bool reversed = signedArea(pts, ids[0]) < 0;
    if (reversed)
        for (size_t t = 0; t < tris.size(); t += 3) std::swap(tris[t + 1], tris[t + 2]);
    return tris;
}

Mesh buildPolygonMesh(const SourceLoc& loc, const std::string& request, const std::vector<int>& nloops,
                      const std::vector<int>& nverts, const std::vector<int>& verts, const ParamList& params) {
    const Param* P = params.find("P");
    if (!P) sceneError(loc, request + ": requires a \"P\" parameter");
    if (P->decl.type != rib::ParamType::Point && P->decl.type != rib::ParamType::Vector &&
        P->decl.type != rib::ParamType::Normal)
        sceneError(P->loc, request + ": \"P\" must be a point, got " + P->decl.str());
    size_t npoints = P->floats.size() / 3;

    // Structure checks, before anything is allocated from the counts.
    size_t loopTotal = 0;
    for (size_t f = 0; f < nloops.size(); ++f) {
        if (nloops[f] < 1)
            sceneError(loc, request + ": polygon " + std::to_string(f) + " has " + std::to_string(nloops[f]) + " loops");
        loopTotal += size_t(nloops[f]);
    }
    if (loopTotal != nverts.size())
        sceneError(loc, request + ": the loop counts add up to " + std::to_string(loopTotal) + " loops, but " +
                            std::to_string(nverts.size()) + " vertex counts are given");
    size_t cornerTotal = 0;
    {
        size_t l = 0;
        for (size_t f = 0; f < nloops.size(); ++f)
            for (int k = 0; k < nloops[f]; ++k, ++l) {
                if (nverts[l] < 3)
                    sceneError(loc, request + ": polygon " + std::to_string(f) + " has " +
                                        std::to_string(nverts[l]) + " vertices; at least 3 are needed");
                cornerTotal += size_t(nverts[l]);
            }
    }
    if (cornerTotal != verts.size())
        sceneError(loc, request + ": the vertex counts add up to " + std::to_string(cornerTotal) +
                            " indices, but " + std::to_string(verts.size()) + " are given");
    for (size_t i = 0; i < verts.size(); ++i)
        if (verts[i] < 0 || size_t(verts[i]) >= npoints)
            sceneError(loc, request + ": vertex index " + std::to_string(verts[i]) + " is out of range (\"P\" has " +
                                std::to_string(npoints) + " points)");

    Mesh mesh;
    mesh.kind = request;
    mesh.loc = loc;
    mesh.P.resize(npoints);
    size_t badPoint = SIZE_MAX;
    for (size_t i = 0; i < npoints; ++i) {
        mesh.P[i] = V3f(P->floats[3 * i], P->floats[3 * i + 1], P->floats[3 * i + 2]);
        if (!finite(mesh.P[i]) && badPoint == SIZE_MAX) badPoint = i;
    }
    if (badPoint != SIZE_MAX)
        mesh.warnings.push_back({P->loc, request + ": \"P\" has a NaN or infinite value (point " +
                                             std::to_string(badPoint) + "); the polygons using it are dropped"});
    const size_t nfaces = nloops.size();

    // Triangulate, recording per triangle its face and its three face-corner indices.
    std::vector<uint32_t> triFace, triCorner;
    triFace.reserve(nfaces), triCorner.reserve(3 * nfaces), mesh.indices.reserve(3 * nfaces);
    size_t l = 0, corner = 0;
    std::vector<std::vector<V3f>> loops;
    std::vector<uint32_t> faceCorners;
    for (size_t f = 0; f < nfaces; ++f) {
        // A triangle is itself (triangulatePolygon gives it as it is): most faces.
        if (nloops[f] == 1 && nverts[l] == 3) {
            const uint32_t c0 = uint32_t(corner);
            ++l, corner += 3;
            const int* v3 = &verts[c0];
            if (!finite(mesh.P[size_t(v3[0])]) || !finite(mesh.P[size_t(v3[1])]) || !finite(mesh.P[size_t(v3[2])]))
                continue;
            triFace.push_back(uint32_t(f));
            for (uint32_t c = 0; c < 3; ++c) triCorner.push_back(c0 + c), mesh.indices.push_back(uint32_t(v3[c]));
            continue;
        }
        loops.clear(), faceCorners.clear();
        bool bad = false;
        for (int k = 0; k < nloops[f]; ++k, ++l) {
            loops.emplace_back();
            for (int j = 0; j < nverts[l]; ++j, ++corner) {
                uint32_t vi = uint32_t(verts[corner]);
                loops.back().push_back(mesh.P[vi]);
                faceCorners.push_back(uint32_t(corner));
                bad |= !finite(mesh.P[vi]);
            }
        }
        if (bad) continue;
        std::vector<uint32_t> local = triangulatePolygon(loops);
        for (size_t t = 0; t < local.size(); t += 3) {
            triFace.push_back(uint32_t(f));
            for (int c = 0; c < 3; ++c) {
                uint32_t fc = faceCorners[local[t + size_t(c)]];
                triCorner.push_back(fc);
                mesh.indices.push_back(uint32_t(verts[fc]));
            }
        }
    }

    const Param* N = params.find("N");
    for (const Param& p : params.params) {
        if (p.name != "N" && skipPrimvar(p)) continue;
        Primvar pv = primvarFor(p);
        std::vector<float> raw = paramFloats(p);
        size_t per = size_t(pv.components);
        switch (p.decl.cls) {
            case ParamClass::Constant:
                checkPrimvarCount(loc, request, p, 1);
                pv.storage = PrimvarStorage::Constant;
                pv.data = raw;
                break;
            case ParamClass::Uniform:
                checkPrimvarCount(loc, request, p, nfaces);
                pv.storage = PrimvarStorage::Triangle;
                for (uint32_t f : triFace) pv.data.insert(pv.data.end(), raw.begin() + long(f * per), raw.begin() + long((f + 1) * per));
                break;
            case ParamClass::Varying:
            case ParamClass::Vertex:
                checkPrimvarCount(loc, request, p, npoints);
                pv.storage = PrimvarStorage::Vertex;
                pv.data = raw;
                break;
            case ParamClass::FaceVarying:
            case ParamClass::FaceVertex:
                checkPrimvarCount(loc, request, p, cornerTotal);
                pv.storage = PrimvarStorage::Corner;
                for (uint32_t c : triCorner) pv.data.insert(pv.data.end(), raw.begin() + long(c * per), raw.begin() + long((c + 1) * per));
                break;
        }
        if (&p == N && pv.storage == PrimvarStorage::Vertex && pv.components == 3) {
            mesh.N.resize(npoints);
            for (size_t i = 0; i < npoints; ++i) mesh.N[i] = V3f(raw[3 * i], raw[3 * i + 1], raw[3 * i + 2]);
            continue;
        }
        mesh.primvars.push_back(std::move(pv));
    }
    return mesh;
}

// ---------------------------------------------------------------- parametric grids

void addParametricPrimvars(Mesh& mesh, const SourceLoc& loc, const std::string& request,
                           const ParamList& params, size_t uniformItems, size_t varyingItems, size_t vertexItems,
                           const std::function<void(const Param&, const std::vector<float>&, size_t vertex,
                                                    float* out)>& interpolate) {
    for (const Param& p : params.params) {
        if (skipPrimvar(p)) continue;
        Primvar pv = primvarFor(p);
        std::vector<float> raw = paramFloats(p);
        switch (p.decl.cls) {
            case ParamClass::Constant:
                checkPrimvarCount(loc, request, p, 1);
                pv.storage = PrimvarStorage::Constant;
                pv.data = raw;
                break;
            case ParamClass::Uniform:
                checkPrimvarCount(loc, request, p, uniformItems);
                if (uniformItems == 1) {
                    pv.storage = PrimvarStorage::Constant;
                    pv.data = raw;
                } else {
                    pv.storage = PrimvarStorage::Vertex;  // filled by interpolate (per patch)
                    pv.data.resize(mesh.P.size() * size_t(pv.components));
                    for (size_t i = 0; i < mesh.P.size(); ++i)
                        interpolate(p, raw, i, &pv.data[i * size_t(pv.components)]);
                }
                break;
            case ParamClass::Varying:
            case ParamClass::FaceVarying:
            case ParamClass::FaceVertex:
            case ParamClass::Vertex: {
                size_t want = p.decl.cls == ParamClass::Vertex ? vertexItems : varyingItems;
                checkPrimvarCount(loc, request, p, want);
                pv.storage = PrimvarStorage::Vertex;
                pv.data.resize(mesh.P.size() * size_t(pv.components));
                for (size_t i = 0; i < mesh.P.size(); ++i)
                    interpolate(p, raw, i, &pv.data[i * size_t(pv.components)]);
                break;
            }
        }
        mesh.primvars.push_back(std::move(pv));
    }
}

namespace {

using SurfaceFn = std::function<V3d(double u, double v)>;

// Builds a (nu+1) x (nv+1) grid over [0,1]^2 of a surface given by position; the
// derivatives come from central differences, normals from dPdu x dPdv.
void gridSurface(Mesh& mesh, int nu, int nv, const SurfaceFn& f, double u0 = 0, double u1 = 1,
                 double v0 = 0, double v1 = 1, double paramU0 = 0, double paramU1 = 1,
                 double paramV0 = 0, double paramV1 = 1) {
    uint32_t base = uint32_t(mesh.P.size());
    const double h = 1e-5;
    for (int j = 0; j <= nv; ++j) {
        double v = v0 + (v1 - v0) * j / nv;
        for (int i = 0; i <= nu; ++i) {
            double u = u0 + (u1 - u0) * i / nu;
            V3d p = f(u, v);
            V3d du = (f(u + h, v) - f(u - h, v)) / (2 * h);
            V3d dv = (f(u, v + h) - f(u, v - h)) / (2 * h);
            V3d n = du.cross(dv);
            if (n.length() < 1e-9 * (1 + du.length() * dv.length())) {
                // Degenerate (a pole or an apex): take the normal a little inside.
                double vi = v < 0.5 * (v0 + v1) ? v + 1e-3 : v - 1e-3;
                double ui = u < 0.5 * (u0 + u1) ? u + 1e-3 : u - 1e-3;
                V3d du2 = (f(ui + h, vi) - f(ui - h, vi)) / (2 * h);
                V3d dv2 = (f(ui, vi + h) - f(ui, vi - h)) / (2 * h);
                n = du2.cross(dv2);
                // At a pole of a surface of revolution the normal is the axis.
                bool atPole = std::fabs(v - v0) < 1e-12 || std::fabs(v - v1) < 1e-12;
                if (atPole && std::fabs(n.z) > 0.5 * n.length()) n = V3d(0, 0, n.z >= 0 ? 1 : -1);
            }
            mesh.P.push_back(V3f(float(p.x), float(p.y), float(p.z)));
            V3d nn = n.length() > 0 ? n / n.length() : V3d(0, 0, 1);
            mesh.N.push_back(V3f(float(nn.x), float(nn.y), float(nn.z)));
            // Derivatives with respect to the primitive's own u, v in [0,1].
            double su = (u1 - u0) / (paramU1 - paramU0), sv = (v1 - v0) / (paramV1 - paramV0);
            mesh.dPdu.push_back(V3f(float(du.x * su), float(du.y * su), float(du.z * su)));
            mesh.dPdv.push_back(V3f(float(dv.x * sv), float(dv.y * sv), float(dv.z * sv)));
            double pu = paramU0 + (paramU1 - paramU0) * (double(i) / nu);
            double pvv = paramV0 + (paramV1 - paramV0) * (double(j) / nv);
            mesh.uv.push_back(V2f(float(pu), float(pvv)));
        }
    }
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            uint32_t a = base + uint32_t(j * (nu + 1) + i), b = a + 1, c = a + uint32_t(nu + 1), d = c + 1;
            // (u, v) -> dPdu x dPdv is the RenderMan normal; keep that winding.
            mesh.indices.insert(mesh.indices.end(), {a, b, d, a, d, c});
        }
}

}  // namespace

Mesh tessellateQuadric(const SourceLoc& loc, const std::string& request, const QuadricArgs& q, int segments,
                       const ParamList& params) {
    Mesh mesh;
    mesh.kind = request;
    mesh.loc = loc;
    auto bad = [&](const std::string& m) { sceneError(loc, request + ": " + m); };
    auto checkFinite = [&](std::initializer_list<float> vals) {
        for (float f : vals)
            if (!std::isfinite(f)) bad("arguments must be finite numbers");
    };
    checkFinite({q.radius, q.zmin, q.zmax, q.thetamax, q.height, q.majorRadius, q.minorRadius, q.phimin, q.phimax});
    double tmax = std::clamp(double(q.thetamax), -360.0, 360.0) * M_PI / 180;
    if (tmax == 0) return mesh;
    int nu = std::max(3, int(std::ceil(segments * std::fabs(tmax) / (2 * M_PI))));
    int nv = 1;
    SurfaceFn f;
    switch (q.kind) {
        case Quadric::Sphere: {
            double r = q.radius;
            if (r == 0) return mesh;
            double ar = std::fabs(r);
            double z0 = std::clamp(double(std::min(q.zmin, q.zmax)), -ar, ar);
            double z1 = std::clamp(double(std::max(q.zmin, q.zmax)), -ar, ar);
            double p0 = std::asin(z0 / ar), p1 = std::asin(z1 / ar);
            nv = std::max(2, int(std::ceil(segments * (p1 - p0) / (2 * M_PI))));
            f = [=](double u, double v) {
                double th = u * tmax, ph = p0 + v * (p1 - p0);
                return V3d(r * std::cos(th) * std::cos(ph), r * std::sin(th) * std::cos(ph), ar * std::sin(ph));
            };
            break;
        }
        case Quadric::Cylinder: {
            double r = q.radius, z0 = q.zmin, z1 = q.zmax;
            f = [=](double u, double v) {
                double th = u * tmax;
                return V3d(r * std::cos(th), r * std::sin(th), z0 + v * (z1 - z0));
            };
            break;
        }
        case Quadric::Cone: {
            double h = q.height, r = q.radius;
            nv = std::max(1, segments / 8);  // normals vary along v only through the apex
            f = [=](double u, double v) {
                double th = u * tmax;
                return V3d(r * (1 - v) * std::cos(th), r * (1 - v) * std::sin(th), v * h);
            };
            break;
        }
        case Quadric::Disk: {
            double h = q.height, r = q.radius;
            nv = std::max(1, segments / 16);
            f = [=](double u, double v) {
                double th = u * tmax;
                return V3d(r * (1 - v) * std::cos(th), r * (1 - v) * std::sin(th), h);
            };
            break;
        }
        case Quadric::Torus: {
            double R = q.majorRadius, r = q.minorRadius;
            double p0 = q.phimin * M_PI / 180, p1 = q.phimax * M_PI / 180;
            nv = std::max(3, int(std::ceil(segments * std::fabs(p1 - p0) / (2 * M_PI))));
            f = [=](double u, double v) {
                double th = u * tmax, ph = p0 + v * (p1 - p0);
                double rr = R + r * std::cos(ph);
                return V3d(rr * std::cos(th), rr * std::sin(th), r * std::sin(ph));
            };
            break;
        }
        case Quadric::Paraboloid: {
            double rmax = q.radius, z0 = q.zmin, z1 = q.zmax;
            if (z1 == 0) bad("zmax must not be 0");
            nv = std::max(2, segments / 4);
            f = [=](double u, double v) {
                double th = u * tmax, z = z0 + v * (z1 - z0);
                double r = rmax * std::sqrt(std::max(0.0, z / z1));
                return V3d(r * std::cos(th), r * std::sin(th), z);
            };
            break;
        }
        case Quadric::Hyperboloid: {
            V3d a(q.point1.x, q.point1.y, q.point1.z), b(q.point2.x, q.point2.y, q.point2.z);
            if (!finite(q.point1) || !finite(q.point2)) bad("arguments must be finite numbers");
            nv = std::max(2, segments / 4);
            f = [=](double u, double v) {
                double th = u * tmax;
                V3d p = a + (b - a) * v;
                return V3d(p.x * std::cos(th) - p.y * std::sin(th), p.x * std::sin(th) + p.y * std::cos(th), p.z);
            };
            break;
        }
    }
    // One primitive holds at most kMaxQuadricTriangles: a forced count of thousands
    // of segments would otherwise make gigabytes from one Sphere.
    if (const double tris = 2.0 * nu * nv; tris > double(kMaxQuadricTriangles)) {
        const double k = std::sqrt(double(kMaxQuadricTriangles) / tris);
        nu = std::max(3, int(nu * k)), nv = std::max(1, int(nv * k));
    }
    // A full sweep ends exactly where it starts (sin(2 pi) is not 0 in floating
    // point), so the seam's vertices coincide and weld: no false border there.
    const bool fullU = std::fabs(std::fabs(tmax) - 2 * M_PI) < 1e-9;
    const bool fullV = q.kind == Quadric::Torus &&
                       std::fabs(std::fabs(double(q.phimax) - double(q.phimin)) - 360.0) < 1e-9;
    const SurfaceFn closed = [f, fullU, fullV](double u, double v) {
        return f(fullU && u == 1 ? 0.0 : u, fullV && v == 1 ? 0.0 : v);
    };
    gridSurface(mesh, nu, nv, closed);
    mesh.derivedNormals = true;
    const int su = nu + 1;
    addParametricPrimvars(mesh, loc, request, params, 1, 4, 4,
                          [&](const Param&, const std::vector<float>& raw, size_t vi, float* out) {
                              size_t per = raw.size() / 4;
                              double u = double(vi % size_t(su)) / nu, v = double(vi / size_t(su)) / nv;
                              for (size_t c = 0; c < per; ++c)
                                  out[c] = float((1 - u) * (1 - v) * raw[c] + u * (1 - v) * raw[per + c] +
                                                 (1 - u) * v * raw[2 * per + c] + u * v * raw[3 * per + c]);
                          });
    return mesh;
}

// ---------------------------------------------------------------- patches

PatchBasis basisFromRib(const rib::Basis& b, int step) {
    PatchBasis pb;
    pb.step = step;
    static const double bezier[4][4] = {{-1, 3, -3, 1}, {3, -6, 3, 0}, {-3, 3, 0, 0}, {1, 0, 0, 0}};
    static const double bspline[4][4] = {{-1 / 6.0, 3 / 6.0, -3 / 6.0, 1 / 6.0},
                                         {3 / 6.0, -6 / 6.0, 3 / 6.0, 0},
                                         {-3 / 6.0, 0, 3 / 6.0, 0},
                                         {1 / 6.0, 4 / 6.0, 1 / 6.0, 0}};
    static const double catmull[4][4] = {{-0.5, 1.5, -1.5, 0.5}, {1, -2.5, 2, -0.5}, {-0.5, 0, 0.5, 0}, {0, 1, 0, 0}};
    static const double hermite[4][4] = {{2, 1, -2, 1}, {-3, -2, 3, -1}, {0, 1, 0, 0}, {1, 0, 0, 0}};
    static const double power[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    const double(*m)[4] = bezier;
    if (b.name == "bspline") m = bspline;
    else if (b.name == "catmull-rom") m = catmull;
    else if (b.name == "hermite") m = hermite;
    else if (b.name == "power") m = power;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) pb.matrix[i][j] = b.name.empty() ? b.matrix[size_t(i * 4 + j)] : m[i][j];
    return pb;
}

// Weights of the four control points of a cubic segment at parameter t: T * M.
void cubicWeights(const PatchBasis& b, double t, double w[4]) {
    double T[4] = {t * t * t, t * t, t, 1};
    for (int j = 0; j < 4; ++j) {
        w[j] = 0;
        for (int i = 0; i < 4; ++i) w[j] += T[i] * b.matrix[i][j];
    }
}

Mesh tessellatePatchMesh(const SourceLoc& loc, const std::string& request, const std::string& type, int nu,
                         bool uperiodic, int nv, bool vperiodic, const PatchBasis& ub, const PatchBasis& vb,
                         int segments, const ParamList& params) {
    if (type != "bilinear" && type != "bicubic")
        sceneError(loc, request + ": unknown patch type '" + type + "' (bilinear or bicubic)");
    const bool cubic = type == "bicubic";
    const Param* P = params.find("P");
    if (!P) sceneError(loc, request + ": requires a \"P\" parameter");
    int order = cubic ? 4 : 2;
    if (nu < order || nv < order) {
        if (nu < 1 || nv < 1 || (!uperiodic && nu < order) || (!vperiodic && nv < order))
            sceneError(loc, request + ": " + std::to_string(nu) + "x" + std::to_string(nv) +
                                " control points are too few for a " + type + " patch");
    }
    checkPrimvarCount(loc, request, *P, size_t(nu) * size_t(nv));
    int ustep = cubic ? ub.step : 1, vstep = cubic ? vb.step : 1;
    if (ustep < 1 || vstep < 1) sceneError(loc, request + ": basis steps must be at least 1");
    int nupatch = uperiodic ? nu / ustep : (nu - order) / ustep + 1;
    int nvpatch = vperiodic ? nv / vstep : (nv - order) / vstep + 1;
    if (nupatch < 1 || nvpatch < 1) sceneError(loc, request + ": no complete patch in the control mesh");
    auto cp = [&](int i, int j) {
        i = ((i % nu) + nu) % nu;
        j = ((j % nv) + nv) % nv;
        size_t k = size_t(j) * size_t(nu) + size_t(i);
        return V3d(P->floats[3 * k], P->floats[3 * k + 1], P->floats[3 * k + 2]);
    };
    for (float x : P->floats)
        if (!std::isfinite(x)) sceneError(P->loc, request + ": \"P\" has a NaN or infinite value");
    Mesh mesh;
    mesh.kind = request;
    mesh.loc = loc;
    int seg = std::max(2, cubic ? segments / 4 : 1);
    std::vector<std::pair<int, int>> vertexPatch;  // patch (pu, pv) of each vertex, for primvars
    for (int pv = 0; pv < nvpatch; ++pv)
        for (int pu = 0; pu < nupatch; ++pu) {
            int i0 = pu * ustep, j0 = pv * vstep;
            SurfaceFn f = [&, i0, j0](double u, double v) {
                double wu[4], wv[4];
                if (cubic) {
                    cubicWeights(ub, u, wu);
                    cubicWeights(vb, v, wv);
                } else {
                    wu[0] = 1 - u, wu[1] = u, wv[0] = 1 - v, wv[1] = v;
                }
                V3d p(0, 0, 0);
                for (int j = 0; j < order; ++j)
                    for (int i = 0; i < order; ++i) p += cp(i0 + i, j0 + j) * (wu[i] * wv[j]);
                return p;
            };
            size_t before = mesh.P.size();
            gridSurface(mesh, seg, seg, f, 0, 1, 0, 1, 0, 1, 0, 1);
            // uv over the whole mesh, as RenderMan defines it for patch meshes.
            for (size_t k = before; k < mesh.P.size(); ++k) {
                mesh.uv[k] = V2f((pu + mesh.uv[k].x) / nupatch, (pv + mesh.uv[k].y) / nvpatch);
                vertexPatch.push_back({pu, pv});
            }
        }
    mesh.derivedNormals = true;
    int nvaryU = uperiodic ? nupatch : nupatch + 1, nvaryV = vperiodic ? nvpatch : nvpatch + 1;
    addParametricPrimvars(
        mesh, loc, request, params, size_t(nupatch * nvpatch), size_t(nvaryU * nvaryV), size_t(nu * nv),
        [&](const Param& p, const std::vector<float>& raw, size_t vi, float* out) {
            size_t per = size_t(p.decl.valuesPerItem());
            auto [pu, pv] = vertexPatch[vi];
            double u = mesh.uv[vi].x * nupatch - pu, v = mesh.uv[vi].y * nvpatch - pv;
            if (p.decl.cls == ParamClass::Uniform) {
                for (size_t c = 0; c < per; ++c) out[c] = raw[size_t(pv * nupatch + pu) * per + c];
                return;
            }
            if (p.decl.cls == ParamClass::Vertex) {
                double wu[4], wv[4];
                if (cubic) {
                    cubicWeights(ub, u, wu);
                    cubicWeights(vb, v, wv);
                } else {
                    wu[0] = 1 - u, wu[1] = u, wv[0] = 1 - v, wv[1] = v;
                }
                for (size_t c = 0; c < per; ++c) {
                    double s = 0;
                    for (int j = 0; j < order; ++j)
                        for (int i = 0; i < order; ++i) {
                            int ii = ((pu * ustep + i) % nu + nu) % nu, jj = ((pv * vstep + j) % nv + nv) % nv;
                            s += raw[size_t(jj * nu + ii) * per + c] * wu[i] * wv[j];
                        }
                    out[c] = float(s);
                }
                return;
            }
            auto at = [&](int i, int j, size_t c) {
                i %= nvaryU;
                j %= nvaryV;
                return double(raw[size_t(j * nvaryU + i) * per + c]);
            };
            for (size_t c = 0; c < per; ++c)
                out[c] = float((1 - u) * (1 - v) * at(pu, pv, c) + u * (1 - v) * at(pu + 1, pv, c) +
                               (1 - u) * v * at(pu, pv + 1, c) + u * v * at(pu + 1, pv + 1, c));
        });
    return mesh;
}

}  // namespace inkray::scene
