// The shading-language syntax tree, as the parser builds it: no types resolved yet
// (the type checker annotates it).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "bytecode.h"
#include "diagnostics.h"

namespace inkray::sl {

enum class BaseType { Void, Float, String, Color, Point, Vector, Normal, Matrix };
enum class Detail { Default, Uniform, Varying };

const char* baseTypeName(BaseType t);

struct TypeSpec {
    BaseType base = BaseType::Float;
    Detail detail = Detail::Default;
    int arraySize = 0;  // 0: not an array; -1: sized by its initializer
};

struct Expr;
using ExprPtr = std::unique_ptr<Expr>;

struct Expr {
    enum Kind {
        Number,    // number
        String,    // text
        Ident,     // name
        Index,     // args[0][args[1]]
        Call,      // name(args...)
        Unary,     // op args[0]: "-" "!"
        Binary,    // args[0] op args[1]: + - * / . ^ == != < > <= >= && ||
        Assign,    // args[0] op args[1]: = += -= *= /=
        Ternary,   // args[0] ? args[1] : args[2]
        Tuple,     // (a, b, c) or 16 values; text "{}" for an array initializer {a, b, ...}
        Cast,      // castType [space] args[0]
        Increment, // ++/-- (op, prefix flag in `prefix`)
    };
    Kind kind = Number;
    Loc loc;
    double number = 0;
    std::string text;  // ident/call name, string contents, operator
    std::string space;  // Cast: "shader", "hsv", ... (empty for none)
    BaseType castType = BaseType::Float;
    bool prefix = false;
    std::vector<ExprPtr> args;
    uint32_t depth = 1;  // of the tree below (the parser caps it)
};

struct Stmt;
using StmtPtr = std::unique_ptr<Stmt>;

struct VarDecl {
    TypeSpec type;
    bool output = false, isExtern = false;
    std::string name;
    ExprPtr init;
    Loc loc;
};

struct FunctionDef;

struct Stmt {
    enum Kind { Block, Decl, ExprStmt, If, While, For, Break, Continue, Return, Illuminance, Illuminate, Solar, Function, Empty };
    Kind kind = Empty;
    Loc loc;
    std::vector<StmtPtr> body;      // Block; loop/If bodies in body[0] (else in body[1])
    std::vector<VarDecl> decls;     // Decl
    std::vector<ExprPtr> exprs;     // ExprStmt, condition, For init/cond/step, Return value, loop arguments
    int levels = 1;                 // Break/Continue [n]
    std::shared_ptr<FunctionDef> function;  // Function (nested definition)
};

struct FunctionDef {
    TypeSpec returnType;
    std::string name;
    std::vector<VarDecl> params;
    StmtPtr body;
    Loc loc;
};

// The shader types are the bytecode's (one list for the compiler and the VM).
using slo::ShaderKind;
using slo::shaderKindName;

struct ShaderDef {
    ShaderKind kind = ShaderKind::Surface;
    std::string name;
    std::vector<VarDecl> params;
    StmtPtr body;
    Loc loc;
};

struct Program {
    std::vector<std::shared_ptr<FunctionDef>> functions;
    std::vector<ShaderDef> shaders;
};

// The tree as indented text, for golden tests and `slc --ast`.
std::string dump(const Program& p);

}  // namespace inkray::sl
