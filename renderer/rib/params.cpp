#include "rib/params.h"

#include <sstream>

namespace inkray::rib {

int ParamDecl::componentsPerElement() const {
    switch (type) {
        case ParamType::Float:
        case ParamType::Integer:
        case ParamType::String: return 1;
        case ParamType::Point:
        case ParamType::Vector:
        case ParamType::Normal:
        case ParamType::Color: return 3;
        case ParamType::HPoint: return 4;
        case ParamType::Matrix: return 16;
    }
    return 1;
}

const char* paramTypeName(ParamType t) {
    switch (t) {
        case ParamType::Float: return "float";
        case ParamType::Integer: return "int";
        case ParamType::String: return "string";
        case ParamType::Point: return "point";
        case ParamType::Vector: return "vector";
        case ParamType::Normal: return "normal";
        case ParamType::Color: return "color";
        case ParamType::HPoint: return "hpoint";
        case ParamType::Matrix: return "matrix";
    }
    return "?";
}

const char* paramClassName(ParamClass c) {
    switch (c) {
        case ParamClass::Constant: return "constant";
        case ParamClass::Uniform: return "uniform";
        case ParamClass::Varying: return "varying";
        case ParamClass::Vertex: return "vertex";
        case ParamClass::FaceVarying: return "facevarying";
        case ParamClass::FaceVertex: return "facevertex";
    }
    return "?";
}

std::string ParamDecl::str() const {
    std::string s = std::string(paramClassName(cls)) + " " + paramTypeName(type);
    if (arraySize != 1) s += "[" + std::to_string(arraySize) + "]";
    return s;
}

std::optional<ParamDecl> parseDeclaration(const std::string& text, std::string* name) {
    std::istringstream in(text);
    std::vector<std::string> words;
    for (std::string w; in >> w;) words.push_back(w);
    ParamDecl d;
    size_t i = 0;
    static const std::pair<const char*, ParamClass> classes[] = {
        {"constant", ParamClass::Constant},       {"uniform", ParamClass::Uniform},
        {"varying", ParamClass::Varying},         {"vertex", ParamClass::Vertex},
        {"facevarying", ParamClass::FaceVarying}, {"facevertex", ParamClass::FaceVertex}};
    if (i < words.size()) {
        for (auto& [n, c] : classes)
            if (words[i] == n) {
                d.cls = c;
                ++i;
                break;
            }
    }
    if (i >= words.size()) return std::nullopt;
    std::string typeWord = words[i++];
    // Array suffix may be attached ("float[2]") or separate ("float [2]").
    std::string suffix;
    size_t br = typeWord.find('[');
    if (br != std::string::npos) {
        suffix = typeWord.substr(br);
        typeWord = typeWord.substr(0, br);
    } else if (i < words.size() && words[i][0] == '[') {
        suffix = words[i++];
    }
    static const std::pair<const char*, ParamType> types[] = {
        {"float", ParamType::Float},   {"integer", ParamType::Integer}, {"int", ParamType::Integer},
        {"string", ParamType::String}, {"point", ParamType::Point},     {"vector", ParamType::Vector},
        {"normal", ParamType::Normal}, {"color", ParamType::Color},     {"hpoint", ParamType::HPoint},
        {"matrix", ParamType::Matrix}, {"bool", ParamType::Integer}};
    bool found = false;
    for (auto& [n, t] : types)
        if (typeWord == n) {
            d.type = t;
            found = true;
        }
    if (!found) return std::nullopt;
    if (!suffix.empty()) {
        if (suffix.size() < 3 || suffix.back() != ']') return std::nullopt;
        std::string num = suffix.substr(1, suffix.size() - 2);
        if (num.empty() || num.size() > 7 || num.find_first_not_of("0123456789") != std::string::npos)
            return std::nullopt;
        d.arraySize = std::stoi(num);
        if (d.arraySize < 1) return std::nullopt;
    }
    if (i < words.size()) {
        if (name) *name = words[i];
        ++i;
    } else if (name) {
        name->clear();
    }
    if (i != words.size()) return std::nullopt;
    return d;
}

size_t Param::valueCount() const {
    if (decl.type == ParamType::String) return strings.size();
    if (decl.type == ParamType::Integer) return ints.size();
    return floats.size();
}

const Param* ParamList::find(const std::string& name) const {
    for (auto& p : params)
        if (p.name == name) return &p;
    return nullptr;
}

float ParamList::getFloat(const std::string& name, float def) const {
    const Param* p = find(name);
    if (!p) return def;
    if (!p->floats.empty()) return p->floats[0];
    if (!p->ints.empty()) return float(p->ints[0]);
    return def;
}

int ParamList::getInt(const std::string& name, int def) const {
    const Param* p = find(name);
    if (!p) return def;
    if (!p->ints.empty()) return p->ints[0];
    if (!p->floats.empty()) return int(p->floats[0]);
    return def;
}

std::string ParamList::getString(const std::string& name, const std::string& def) const {
    const Param* p = find(name);
    if (!p || p->strings.empty()) return def;
    return p->strings[0];
}

V3f ParamList::getVec3(const std::string& name, const V3f& def) const {
    const Param* p = find(name);
    if (!p || p->floats.size() < 3) return def;
    return V3f(p->floats[0], p->floats[1], p->floats[2]);
}

DeclarationTable::DeclarationTable() {
    // Standard names from the RenderMan Interface 3.2, section 5 and the standard shaders.
    auto d = [&](const char* name, const char* decl) {
        std::string ignored;
        table_[name] = *parseDeclaration(decl, &ignored);
    };
    d("P", "vertex point");
    d("Pz", "vertex float");
    d("Pw", "vertex hpoint");
    d("N", "varying normal");
    d("Np", "uniform normal");
    d("Cs", "varying color");
    d("Os", "varying color");
    d("s", "varying float");
    d("t", "varying float");
    d("st", "varying float[2]");
    d("Pref", "vertex point");
    d("width", "varying float");
    d("constantwidth", "constant float");
    // Light and surface shader parameters of the standard library.
    d("intensity", "uniform float");
    d("lightcolor", "uniform color");
    d("from", "uniform point");
    d("to", "uniform point");
    d("coneangle", "uniform float");
    d("conedeltaangle", "uniform float");
    d("beamdistribution", "uniform float");
    d("shadowname", "uniform string");
    d("Ka", "uniform float");
    d("Kd", "uniform float");
    d("Ks", "uniform float");
    d("roughness", "uniform float");
    d("specularcolor", "uniform color");
    d("texturename", "uniform string");
    // Options and attributes.
    d("fov", "uniform float");
    d("shader", "uniform string");
    d("archive", "uniform string");
    d("texture", "uniform string");
    d("procedural", "uniform string");
    d("name", "uniform string");
    d("filename", "uniform string");
    d("seed", "uniform integer");
    d("shadows", "uniform string");
    d("quantize", "uniform float[4]");
    d("dither", "uniform float");
    d("filter", "uniform string");
    d("filterwidth", "uniform float[2]");
    d("exposure", "uniform float[2]");
    d("subdivlevel", "uniform integer");
    d("tessellation", "uniform integer");
    d("background", "uniform color");
    d("sides", "uniform integer");
    d("camera", "uniform integer");
    d("transmission", "uniform integer");
    d("diffuse", "uniform integer");
    d("specular", "uniform integer");
    // Names RenderMan renderers predeclare that public scenes use without a type:
    // REYES limits and hider settings (accepted; a ray tracer has no buckets or
    // grids), displacement bounds, statistics, the background imager's colour.
    d("bucketsize", "uniform integer[2]");
    d("eyesplits", "uniform integer");
    d("gridsize", "uniform integer");
    d("texturememory", "uniform integer");
    d("othreshold", "uniform color");
    d("zthreshold", "uniform color");
    d("jitter", "uniform integer");
    d("footprintsamples", "uniform integer");
    d("footprintdepth", "uniform float");
    d("depthfilter", "uniform string");
    d("endofframe", "uniform integer");
    d("sphere", "uniform float");
    d("sense", "uniform string");  // Attribute "trimcurve"
    d("coordinatesystem", "uniform string");
    d("color", "uniform color");
}

const ParamDecl* DeclarationTable::find(const std::string& name) const {
    auto it = table_.find(name);
    return it == table_.end() ? nullptr : &it->second;
}

}  // namespace inkray::rib
