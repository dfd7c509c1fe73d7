#include "scene/mesh_io.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <list>
#include <memory>
#include <mutex>
#include <map>
#include <sstream>
#include <string_view>

#include "scene/tessellate.h"
#include "util/diagnostics.h"
#include "util/files.h"

namespace inkray::scene {

namespace {

std::string readFile(const std::string& path) {
    if (const std::string why = whyNotARegularFile(path); why == "is not a regular file")
        ioError("cannot read mesh '" + path + "': it " + why);
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in) ioError("cannot open mesh '" + path + "': " + std::strerror(errno));
    // In one read of its size (a stream copy grows and copies a large mesh's text
    // several times); whatever follows, if the file grew meanwhile, read after.
    const std::streamoff size = in.tellg();
    std::string text;
    if (size > 0) {
        text.resize(size_t(size));
        in.seekg(0);
        in.read(text.data(), size);
        text.resize(size_t(in.gcount()));
    }
    if (in) {
        std::ostringstream rest;
        rest << in.rdbuf();
        text += rest.str();
    }
    return text;
}

SourceLoc locAt(const std::shared_ptr<const std::string>& file, int line, int col = 1) {
    return SourceLoc{file, line, col};
}

// Builds the mesh from unwelded polygons: `corners` holds, per face corner, the
// unique-vertex index; vertices carry P and optional N / st.
Mesh finishPolygons(const std::string& path, const std::vector<V3f>& P, const std::vector<V3f>& N,
                    const std::vector<V2f>& st, const std::vector<int>& faceSizes, const std::vector<int>& corners) {
    rib::ParamList params;
    rib::Param p;
    p.name = "P";
    p.decl = *rib::parseDeclaration("vertex point", nullptr);
    p.floats.reserve(P.size() * 3);
    for (auto& v : P) p.floats.insert(p.floats.end(), {v.x, v.y, v.z});
    params.params.push_back(std::move(p));
    if (!N.empty()) {
        rib::Param n;
        n.name = "N";
        n.decl = *rib::parseDeclaration("varying normal", nullptr);
        for (auto& v : N) n.floats.insert(n.floats.end(), {v.x, v.y, v.z});
        params.params.push_back(std::move(n));
    }
    if (!st.empty()) {
        rib::Param s;
        s.name = "st";
        s.decl = *rib::parseDeclaration("varying float[2]", nullptr);
        for (auto& v : st) s.floats.insert(s.floats.end(), {v.x, v.y});
        params.params.push_back(std::move(s));
    }
    std::vector<int> nloops(faceSizes.size(), 1);
    SourceLoc loc{std::make_shared<const std::string>(path), 0, 0};
    Mesh m = buildPolygonMesh(loc, "Geometry \"mesh\"", nloops, faceSizes, corners, params);
    m.kind = "mesh " + path;
    return m;
}

// The OBJ text is read in place: a cursor over each line, numbers by from_chars.
// The same values and messages as reading it with istreams (whose locale look-ups
// were most of the time of a large mesh's parse).
class ObjLine {
public:
    ObjLine(const char* begin, const char* end) : at_(begin), end_(end) {}
    // The next whitespace-separated word (empty at the end of the line).
    std::string_view word() {
        skipSpace();
        const char* start = at_;
        while (at_ < end_ && !isSpace(*at_)) ++at_;
        return std::string_view(start, size_t(at_ - start));
    }
    // A number where the cursor is, after spaces, as `in >> x` reads one: a sign,
    // digits, a fraction and an exponent; the cursor stops after it. Not inf or nan;
    // a value too large for a float fails, one too small becomes 0 or denormal.
    bool number(float& x) {
        skipSpace();
        const char* s = at_;
        const char* digits = s;  // after one sign
        if (s < end_ && *s == '+')
            digits = ++s;
        else if (s < end_ && *s == '-')
            digits = s + 1;
        if (digits >= end_ || !(std::isdigit(static_cast<unsigned char>(*digits)) || *digits == '.')) return false;
        const std::from_chars_result r = std::from_chars(s, end_, x, std::chars_format::general);
        if (r.ec == std::errc::result_out_of_range) {
            // (from_chars refuses underflow too; strtof gives its rounded value)
            const std::string copy(s, size_t(r.ptr - s));
            errno = 0;
            x = std::strtof(copy.c_str(), nullptr);
            if (errno == ERANGE && std::fabs(x) > 1) return false;
        } else if (r.ec != std::errc()) {
            return false;
        }
        if (r.ptr < end_ && (*r.ptr == 'e' || *r.ptr == 'E')) return false;  // an exponent without digits
        at_ = r.ptr;
        return true;
    }

private:
    static bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
    void skipSpace() {
        while (at_ < end_ && isSpace(*at_)) ++at_;
    }
    const char* at_;
    const char* end_;
};

Mesh parseObj(const std::string& text, const std::string& shown) {
    auto file = std::make_shared<const std::string>(shown);
    std::vector<V3f> v, vn;
    std::vector<V2f> vt;
    // Unique (v, vt, vn) triples become vertices, numbered as first met: the
    // triples met so far of each position, as a list from `firstOf[v]`.
    struct Triple {
        int vt, vn, index, next;
    };
    std::vector<int> firstOf;
    std::vector<Triple> triples;
    std::vector<V3f> P, N;
    std::vector<V2f> st;
    std::vector<int> faceSizes, corners;
    bool anyN = false, anyT = false;
    int lineNo = 0;
    auto resolve = [&](long i, size_t n, int ln, const char* what) -> int {
        long r = i > 0 ? i - 1 : long(n) + i;
        if (i == 0 || r < 0 || r >= long(n))
            sceneError(locAt(file, ln), std::string("face refers to ") + what + " " + std::to_string(i) +
                                            ", but only " + std::to_string(n) + " are defined");
        return int(r);
    };
    const char* const textEnd = text.data() + text.size();
    for (const char* lineStart = text.data(); lineStart < textEnd;) {
        const char* lineEnd = static_cast<const char*>(std::memchr(lineStart, '\n', size_t(textEnd - lineStart)));
        if (!lineEnd) lineEnd = textEnd;
        ++lineNo;
        ObjLine ls(lineStart, lineEnd);
        lineStart = lineEnd + 1;
        const std::string_view tag = ls.word();
        if (tag.empty() || tag[0] == '#') continue;
        if (tag == "v" || tag == "vn") {
            V3f p;
            if (!ls.number(p.x) || !ls.number(p.y) || !ls.number(p.z))
                sceneError(locAt(file, lineNo), "malformed '" + std::string(tag) + "' line");
            (tag == "v" ? v : vn).push_back(p);
        } else if (tag == "vt") {
            V2f t;
            if (!ls.number(t.x)) sceneError(locAt(file, lineNo), "malformed 'vt' line");
            if (!ls.number(t.y)) t.y = 0;
            vt.push_back(t);
        } else if (tag == "f") {
            int count = 0;
            for (std::string_view c = ls.word(); !c.empty(); c = ls.word()) {
                // (strtol: the word is followed by a space or the line's end)
                const std::string word(c);
                long iv = 0, it = 0, in_ = 0;
                const char* s = word.c_str();
                char* end;
                iv = std::strtol(s, &end, 10);
                if (end == s) sceneError(locAt(file, lineNo), "malformed face vertex '" + word + "'");
                if (*end == '/') {
                    s = end + 1;
                    if (*s != '/') {
                        it = std::strtol(s, &end, 10);
                        s = end;
                    }
                    if (*s == '/') {
                        in_ = std::strtol(s + 1, &end, 10);
                    }
                }
                int a = resolve(iv, v.size(), lineNo, "vertex");
                int b = it ? resolve(it, vt.size(), lineNo, "texture vertex") : -1;
                int d = in_ ? resolve(in_, vn.size(), lineNo, "normal") : -1;
                anyT |= b >= 0;
                anyN |= d >= 0;
                if (firstOf.size() < v.size()) firstOf.resize(v.size(), -1);
                int idx = -1;
                for (int k = firstOf[size_t(a)]; k >= 0; k = triples[size_t(k)].next)
                    if (triples[size_t(k)].vt == b && triples[size_t(k)].vn == d) {
                        idx = triples[size_t(k)].index;
                        break;
                    }
                if (idx < 0) {
                    idx = int(P.size());
                    triples.push_back({b, d, idx, firstOf[size_t(a)]});
                    firstOf[size_t(a)] = int(triples.size()) - 1;
                    P.push_back(v[size_t(a)]);
                    N.push_back(d >= 0 ? vn[size_t(d)] : V3f(0, 0, 0));
                    st.push_back(b >= 0 ? V2f(vt[size_t(b)].x, 1 - vt[size_t(b)].y) : V2f(0, 0));
                }
                corners.push_back(idx);
                ++count;
            }
            if (count < 3) sceneError(locAt(file, lineNo), "face with " + std::to_string(count) + " vertices");
            faceSizes.push_back(count);
        }
        // Other tags (o, g, s, usemtl, mtllib, l) are not needed for shading.
    }
    if (faceSizes.empty()) sceneError(locAt(file, lineNo), "mesh has no faces");
    if (!anyN) N.clear();
    if (!anyT) st.clear();
    return finishPolygons(shown, P, N, st, faceSizes, corners);
}

// ---- PLY

enum class PlyFormat { Ascii, BinaryLE, BinaryBE };

struct PlyProperty {
    std::string name, type, countType;  // countType non-empty for lists
};
struct PlyElement {
    std::string name;
    size_t count = 0;
    std::vector<PlyProperty> props;
};

size_t plyTypeSize(const std::string& t) {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
}

class PlyReader {
public:
    PlyReader(const std::string& data, size_t pos, PlyFormat f, std::shared_ptr<const std::string> file)
        : data_(data), pos_(pos), fmt_(f), file_(std::move(file)) {}
    double read(const std::string& type) {
        if (fmt_ == PlyFormat::Ascii) {
            while (pos_ < data_.size() && std::isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
            if (pos_ >= data_.size()) fail("unexpected end of data");
            const char* s = data_.c_str() + pos_;
            char* end;
            double v = std::strtod(s, &end);
            if (end == s) fail("malformed number");
            pos_ += size_t(end - s);
            return v;
        }
        size_t n = plyTypeSize(type);
        if (pos_ + n > data_.size()) fail("unexpected end of data");
        unsigned char b[8];
        std::memcpy(b, data_.data() + pos_, n);
        pos_ += n;
        bool little = true;
        uint16_t probe = 1;
        std::memcpy(&little, &probe, 1);
        bool hostLittle = *reinterpret_cast<unsigned char*>(&probe) == 1;
        if ((fmt_ == PlyFormat::BinaryLE) != hostLittle) std::reverse(b, b + n);
        auto as = [&](auto tag) {
            decltype(tag) x;
            std::memcpy(&x, b, sizeof x);
            return double(x);
        };
        if (type == "char" || type == "int8") return as(int8_t());
        if (type == "uchar" || type == "uint8") return as(uint8_t());
        if (type == "short" || type == "int16") return as(int16_t());
        if (type == "ushort" || type == "uint16") return as(uint16_t());
        if (type == "int" || type == "int32") return as(int32_t());
        if (type == "uint" || type == "uint32") return as(uint32_t());
        if (type == "float" || type == "float32") return as(float());
        return as(double());
    }
    [[noreturn]] void fail(const std::string& m) { sceneError(SourceLoc{file_, 0, 0}, "PLY data: " + m); }

private:
    const std::string& data_;
    size_t pos_;
    PlyFormat fmt_;
    std::shared_ptr<const std::string> file_;
};

Mesh parsePly(const std::string& data, const std::string& shown) {
    auto file = std::make_shared<const std::string>(shown);
    size_t pos = 0;
    int lineNo = 0;
    auto nextLine = [&]() -> std::string {
        size_t e = data.find('\n', pos);
        if (e == std::string::npos) sceneError(locAt(file, lineNo + 1), "truncated PLY header");
        std::string l = data.substr(pos, e - pos);
        pos = e + 1;
        ++lineNo;
        if (!l.empty() && l.back() == '\r') l.pop_back();
        return l;
    };
    if (nextLine() != "ply") sceneError(locAt(file, 1), "not a PLY file");
    PlyFormat fmt = PlyFormat::Ascii;
    std::vector<PlyElement> elems;
    for (;;) {
        std::string l = nextLine();
        std::istringstream ls(l);
        std::string w;
        ls >> w;
        if (w == "end_header") break;
        if (w == "format") {
            std::string f;
            ls >> f;
            if (f == "ascii") fmt = PlyFormat::Ascii;
            else if (f == "binary_little_endian") fmt = PlyFormat::BinaryLE;
            else if (f == "binary_big_endian") fmt = PlyFormat::BinaryBE;
            else sceneError(locAt(file, lineNo), "unknown PLY format '" + f + "'");
        } else if (w == "element") {
            PlyElement e;
            long long c = -1;
            ls >> e.name >> c;
            if (c < 0 || c > (1LL << 31)) sceneError(locAt(file, lineNo), "bad element count");
            e.count = size_t(c);
            elems.push_back(e);
        } else if (w == "property") {
            if (elems.empty()) sceneError(locAt(file, lineNo), "property before element");
            PlyProperty p;
            ls >> p.type;
            if (p.type == "list") {
                ls >> p.countType >> p.type;
                if (!plyTypeSize(p.countType)) sceneError(locAt(file, lineNo), "bad list count type");
            }
            ls >> p.name;
            if (!plyTypeSize(p.type)) sceneError(locAt(file, lineNo), "unknown property type '" + p.type + "'");
            elems.back().props.push_back(p);
        }
    }
    PlyReader rd(data, pos, fmt, file);
    std::vector<V3f> P, N;
    std::vector<V2f> st;
    std::vector<int> faceSizes, corners;
    for (const PlyElement& e : elems) {
        bool isVertex = e.name == "vertex", isFace = e.name == "face";
        // An element without properties takes no bytes: nothing to read, however
        // many it claims (mesh_fuzz: 66666666 of them took seconds). One with
        // properties takes at least a byte each, in any format.
        if (e.props.empty()) continue;
        if (e.count > data.size()) rd.fail("element count larger than the file");
        int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, iu = -1, iv = -1;
        for (size_t k = 0; k < e.props.size(); ++k) {
            const std::string& n = e.props[k].name;
            int ki = int(k);
            if (n == "x") ix = ki;
            else if (n == "y") iy = ki;
            else if (n == "z") iz = ki;
            else if (n == "nx") inx = ki;
            else if (n == "ny") iny = ki;
            else if (n == "nz") inz = ki;
            else if (n == "u" || n == "s" || n == "texture_u") iu = ki;
            else if (n == "v" || n == "t" || n == "texture_v") iv = ki;
        }
        std::vector<double> vals(e.props.size());
        for (size_t i = 0; i < e.count; ++i) {
            for (size_t k = 0; k < e.props.size(); ++k) {
                const PlyProperty& p = e.props[k];
                if (p.countType.empty()) {
                    vals[k] = rd.read(p.type);
                    continue;
                }
                double cnt = rd.read(p.countType);
                if (!(cnt >= 0 && cnt <= 1e6)) rd.fail("bad list length");  // (NaN too)
                int n = int(cnt);
                bool indices = isFace && (p.name == "vertex_indices" || p.name == "vertex_index");
                for (int j = 0; j < n; ++j) {
                    double x = rd.read(p.type);
                    // An index that is no integer an int holds (NaN, 1e300) is out of range.
                    if (indices) corners.push_back(x >= 0 && x < 2147483647.0 ? int(x) : -1);
                }
                if (indices) faceSizes.push_back(n);
            }
            if (isVertex) {
                if (ix < 0 || iy < 0 || iz < 0) rd.fail("vertex element lacks x, y, z");
                P.push_back(V3f(float(vals[size_t(ix)]), float(vals[size_t(iy)]), float(vals[size_t(iz)])));
                if (inx >= 0 && iny >= 0 && inz >= 0)
                    N.push_back(V3f(float(vals[size_t(inx)]), float(vals[size_t(iny)]), float(vals[size_t(inz)])));
                if (iu >= 0 && iv >= 0) st.push_back(V2f(float(vals[size_t(iu)]), 1 - float(vals[size_t(iv)])));
            }
        }
    }
    if (faceSizes.empty()) rd.fail("mesh has no faces");
    for (int c : corners)
        if (c < 0 || size_t(c) >= P.size()) rd.fail("face vertex index " + std::to_string(c) + " out of range");
    for (int n : faceSizes)
        if (n < 3) rd.fail("face with " + std::to_string(n) + " vertices");
    return finishPolygons(shown, P, N, st, faceSizes, corners);
}

}  // namespace

Mesh MeshFileCache::load(const std::string& path, const std::string& shownName) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    const auto time = std::filesystem::last_write_time(path, ec);
    if (ec) return loadMeshFile(path, shownName);  // let the loader report it
    const std::string key = path + "\n" + std::to_string(size) + "\n" +
                            std::to_string(time.time_since_epoch().count());
    {
        std::lock_guard<std::mutex> lock(mutex_);
        for (auto it = entries_.begin(); it != entries_.end(); ++it)
            if (it->key == key) {
                entries_.splice(entries_.begin(), entries_, it);
                return *entries_.front().mesh;
            }
    }
    auto mesh = std::make_shared<const Mesh>(loadMeshFile(path, shownName));
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.push_front({key, mesh});
    if (entries_.size() > 16) entries_.pop_back();
    return *mesh;
}

Mesh loadMeshFile(const std::string& path, const std::string& shownName) {
    const std::string& shown = shownName.empty() ? path : shownName;
    std::string ext = path.size() > 4 ? path.substr(path.size() - 4) : "";
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".obj") return parseObj(readFile(path), shown);
    if (ext == ".ply") return parsePly(readFile(path), shown);
    ioError("mesh '" + shown + "': unknown format (OBJ and PLY are supported)");
}

Mesh parseMeshText(const std::string& data, MeshFormat format, const std::string& name) {
    return format == MeshFormat::Obj ? parseObj(data, name) : parsePly(data, name);
}

}  // namespace inkray::scene
