// The code generator's internals, shared by codegen.cpp (expressions, statements,
// functions, shaders), builtins.cpp (the built-in functions) and optimize.cpp.
#pragma once
#include <cstring>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "ast.h"
#include "bytecode.h"
#include "compiler.h"
#include "diagnostics.h"

namespace inkray::sl {

// The most instructions one shader may compile to (functions inlined).
inline constexpr size_t kMaxInstructions = size_t(1) << 21;
struct CodeTooLarge {};


// A value during generation: a register and what the checker knows of it.
struct Val {
    int sym = -1;
    slo::Type type = slo::Type::Float;
    int arr = 0;
    bool varying = false;
    bool flex = false;    // a bare (a, b, c): converts to any triple
    bool isVoid = false;  // the result of a void call
};

// After generation: dead-code removal, compaction, derivative analysis, the
// globals-used mask.
void finish(slo::Module& m, int optimize);

class Gen {
public:
    Gen(const Program& program, Diagnostics& diags, int optimize, std::set<std::string>& varyingKeys, bool& changed)
        : program_(program), diags_(diags), optimize_(optimize > 0), varyingKeys_(varyingKeys), changed_(changed) {}
    slo::Module shader(const ShaderDef& sd);

private:
    struct Var {
        int sym = -1;
        std::string name;
        bool inferred = false;  // rate not declared: becomes varying when it must
        std::string key;        // identity across inference passes
        bool readonly = false;
        std::string readonlyWhy;
    };
    struct Scope {
        std::map<std::string, Var> vars;
        std::map<std::string, std::vector<const FunctionDef*>> functions;
        bool barrier = false;  // a function's scope: callers' locals are not visible
    };
    struct LoopCtx {
        int brk = -1, cont = -1;  // run flags, when the body can leave or continue
        std::string brkKey, contKey;
        int exits = 0;
    };
    struct FuncCtx {
        TypeSpec returnType;
        bool isShader = false;
        Var result;
        int ret = -1;
        bool retInferred = false;
        std::string retKey;
        size_t loopBase = 0;
        int illuminanceBase = 0;
        int exits = 0;
    };

    // module building
    uint16_t fileIndex(const Loc& loc);
    uint32_t emit(slo::Op op, const std::vector<uint32_t>& args, const Loc& loc);
    void patch(uint32_t pc, int operand, uint32_t value);
    int addSymbol(slo::Symbol s);
    Val valOf(int sym) const;
    Val constant(slo::Type t, const std::vector<float>& values, int arr = 0);
    Val constFloat(float f);
    Val constTriple(slo::Type t, float a, float b, float c);
    Val constString(const std::string& text);
    bool isConst(const Val& v) const;
    const float* constData(const Val& v) const;
    const std::string& constStringOf(const Val& v) const;
    Val temp(slo::Type t, int arr, bool varying);
    void releaseTemps(size_t mark);
    Val globalVal(slo::Global g);
    Val poison();
    Val op(slo::Op o, slo::Type t, const std::vector<Val>& srcs, const Loc& loc, int arr = 0);
    bool fold(slo::Op o, slo::Type t, const std::vector<Val>& srcs, std::vector<float>& out);

    // variables and rates
    Var* lookup(const std::string& name, bool pastBarrier);
    bool lookupGlobal(const std::string& name, slo::Global& g) const;
    bool checkWrite(Var& var, bool varyingValue, const Loc& loc);
    std::string declKey(const Loc& loc, const std::string& name) const;
    int declareLocal(const std::string& name, slo::Type t, int arr, Detail detail, const Loc& loc, bool& inferred,
                     std::string& key, slo::SymKind kind);

    // types
    static std::string typeText(const Val& v);
    Val convert(const Val& v, slo::Type to, int arr, const Loc& loc, const std::string& what);
    bool arithType(const Val& a, const Val& b, const std::string& opText, slo::Type& out);
    void store(Var& var, const Val& value, const Loc& loc);

    // expressions
    Val expr(const Expr& e, const slo::Type* hint);
    Val condition(const Val& v, const Loc& loc);
    Val binary(const Expr& e, const slo::Type* hint);
    Val ternary(const Expr& e, const slo::Type* hint);
    static bool hasEffects(const Expr& e);
    Val assign(const Expr& e);
    Val cast(const Expr& e);
    Val compound(const Expr& e, const Val& cur, const Val& rhs);
    Val call(const Expr& e, const slo::Type* hint);
    bool builtin(const Expr& e, const std::string& name, std::vector<Val>& args, const slo::Type* hint, Val& result);
    Var* outputVar(const Expr& e, const std::string& fn, int argNo, Var& scratch);
    Val space(const Val& from, const Val& to, const Loc& loc);

    // statements
    void block(const std::vector<StmtPtr>& list, size_t from);
    int exitCounter() const;
    Val aliveFlag(const Loc& loc);
    void setFlag(int sym, const std::string& key, const Loc& loc);
    void statement(const Stmt& s);
    void scoped(const Stmt& s);
    void loop(const Expr* init, const Expr* cond, const Expr* step, const Stmt& body, const Loc& loc);
    void returnStmt(const Stmt& s);
    void lightLoop(const Stmt& s);
    void declare(const Stmt& s);
    void initialize(Var& v, const Expr& init, const Loc& loc);
    const FunctionDef* findFunction(const std::string& name, const std::vector<Val>& args, const Loc& loc, bool& found);
    Val inlineCall(const FunctionDef& f, const Expr& call, std::vector<Val>& args);

    const Program& program_;
    Diagnostics& diags_;
    bool optimize_;
    std::set<std::string>& varyingKeys_;
    bool& changed_;
    slo::Module m_;
    slo::ShaderKind kind_ = slo::ShaderKind::Surface;
    std::map<std::string, uint16_t> fileIdx_;
    std::map<std::string, int> consts_, stringConsts_;
    std::map<int, int> globals_;
    std::map<int, std::vector<int>> freeTemps_;
    std::vector<int> liveTemps_;
    std::vector<Scope> scopes_;
    std::vector<LoopCtx> loops_;
    std::vector<FuncCtx> funcs_;
    std::vector<size_t> lightLoopLoops_;
    std::vector<const FunctionDef*> inlineStack_;
    int varyingControl_ = 0;
    // > 0 while compiling a value for a uniform variable: random() is uniform there
    // (RSL's rule: `uniform color c = color(random(), random(), random())`).
    int uniformTarget_ = 0;
    struct UniformTarget {
        int& depth;
        bool on;
        UniformTarget(int& d, bool o) : depth(d), on(o) { depth += on; }
        ~UniformTarget() { depth -= on; }
    };
    bool isUniformTarget(const Var& v) const {
        return !v.inferred && !m_.symbols[size_t(v.sym)].varying && varyingControl_ == 0;
    }
    int illuminanceDepth_ = 0;
    int instance_ = 0, instanceCounter_ = 0;
    int lastDest_ = -1;  // the temp the last instruction wrote (store() may retarget it)
    // -O2 constant propagation: variables known to hold a constant here (set by a
    // store outside any control flow; forgotten on any other write, and all of
    // them at the start of a loop, whose body may run again after a write).
    std::map<int, int> knownConst_;
    int controlDepth_ = 0;
};

}  // namespace inkray::sl
