// RenderMan parameter lists: "token" value pairs typed by declarations, either
// global (Declare) or inline ("uniform float Kd").
#pragma once
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "util/math.h"
#include "inkray/source_loc.h"

namespace inkray::rib {

enum class ParamType { Float, Integer, String, Point, Vector, Normal, Color, HPoint, Matrix };
enum class ParamClass { Constant, Uniform, Varying, Vertex, FaceVarying, FaceVertex };

struct ParamDecl {
    ParamClass cls = ParamClass::Uniform;
    ParamType type = ParamType::Float;
    int arraySize = 1;

    // Floats (or ints, strings) per element, e.g. 3 for a point, 16 for a matrix.
    int componentsPerElement() const;
    int valuesPerItem() const { return componentsPerElement() * arraySize; }
    std::string str() const;  // "uniform float[2]"
};

const char* paramTypeName(ParamType t);
const char* paramClassName(ParamClass c);

// Parses "[class] type[n]" (with or without a trailing name). Returns nullopt on
// malformed text; *name receives the trailing name when present.
std::optional<ParamDecl> parseDeclaration(const std::string& text, std::string* name);

struct Param {
    std::string name;
    ParamDecl decl;
    bool inlineDeclared = false;  // written as "class type name" in the file
    std::vector<float> floats;    // Float, Point, Vector, Normal, Color, HPoint, Matrix
    std::vector<int> ints;        // Integer
    std::vector<std::string> strings;
    SourceLoc loc;

    size_t valueCount() const;
    bool isStringType() const { return decl.type == ParamType::String; }
    bool isIntType() const { return decl.type == ParamType::Integer; }
};

class ParamList {
public:
    std::vector<Param> params;

    const Param* find(const std::string& name) const;
    float getFloat(const std::string& name, float def) const;
    int getInt(const std::string& name, int def) const;
    std::string getString(const std::string& name, const std::string& def) const;
    V3f getVec3(const std::string& name, const V3f& def) const;
    bool empty() const { return params.empty(); }
};

// The declaration table: standard RenderMan names plus whatever Declare adds.
class DeclarationTable {
public:
    DeclarationTable();
    const ParamDecl* find(const std::string& name) const;
    void declare(const std::string& name, const ParamDecl& decl) { table_[name] = decl; }

private:
    std::map<std::string, ParamDecl> table_;
};

}  // namespace inkray::rib
