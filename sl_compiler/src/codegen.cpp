// Code generation: a checked syntax tree to a bytecode module. Type checking
// happens here, as each expression is generated; see compiler.h for the passes.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "codegen_internal.h"
#include "scalar_ops.h"

namespace inkray::sl {

using namespace slo;

namespace {

Type fromBase(BaseType b) {
    switch (b) {
        case BaseType::Float: return Type::Float;
        case BaseType::String: return Type::String;
        case BaseType::Color: return Type::Color;
        case BaseType::Point: return Type::Point;
        case BaseType::Vector: return Type::Vector;
        case BaseType::Normal: return Type::Normal;
        case BaseType::Matrix: return Type::Matrix;
        case BaseType::Void: return Type::Float;
    }
    return Type::Float;
}

bool pointLike(Type t) { return t == Type::Point || t == Type::Vector || t == Type::Normal; }

}  // namespace

std::string Gen::typeText(const Val& v) {
    if (v.isVoid) return "void";
    std::string s = typeName(v.type);
    if (v.arr) s += "[" + std::to_string(v.arr) + "]";
    return s;
}

// ---------------------------------------------------------------------------
// Module building

uint16_t Gen::fileIndex(const Loc& loc) {
    const std::string name = loc.fileName();
    auto it = fileIdx_.find(name);
    if (it != fileIdx_.end()) return it->second;
    m_.files.push_back(name);
    return fileIdx_[name] = uint16_t(m_.files.size() - 1);
}

uint32_t Gen::emit(Op op, const std::vector<uint32_t>& args, const Loc& loc) {
    // Functions are inlined at every call, so calls that each call a function twice
    // grow the code exponentially: stop at a size no real shader reaches.
    if (m_.code.size() >= kMaxInstructions) throw CodeTooLarge{};
    Instr in;
    in.op = op;
    in.arg = uint32_t(m_.args.size());
    in.nargs = uint16_t(args.size());
    in.file = fileIndex(loc);
    in.line = uint32_t(std::max(0, loc.line));
    in.column = uint32_t(std::max(0, loc.column));
    m_.args.insert(m_.args.end(), args.begin(), args.end());
    m_.code.push_back(in);
    lastDest_ = -1;
    return uint32_t(m_.code.size() - 1);
}

void Gen::patch(uint32_t pc, int operand, uint32_t value) { m_.args[m_.code[pc].arg + uint32_t(operand)] = value; }

int Gen::addSymbol(Symbol s) {
    m_.symbols.push_back(std::move(s));
    return int(m_.symbols.size() - 1);
}

Val Gen::valOf(int sym) const {
    const Symbol s = m_.symbols[size_t(sym)];
    Val v;
    v.sym = sym;
    v.type = s.type;
    v.arr = s.arrayLen;
    v.varying = s.varying;
    return v;
}

Val Gen::constant(Type t, const std::vector<float>& values, int arr) {
    std::ostringstream key;
    key << int(t) << ":" << arr;
    for (float f : values) {
        uint32_t bits;
        std::memcpy(&bits, &f, 4);
        key << ":" << bits;
    }
    auto it = consts_.find(key.str());
    if (it != consts_.end()) return valOf(it->second);
    Symbol s;
    s.kind = SymKind::Const;
    s.type = t;
    s.arrayLen = uint16_t(arr);
    s.data = uint32_t(m_.constants.size());
    m_.constants.insert(m_.constants.end(), values.begin(), values.end());
    std::ostringstream name;
    name << "$c" << m_.symbols.size();
    s.name = name.str();
    const int id = addSymbol(s);
    consts_[key.str()] = id;
    return valOf(id);
}

Val Gen::constFloat(float f) { return constant(Type::Float, {f}); }
Val Gen::constTriple(Type t, float a, float b, float c) { return constant(t, {a, b, c}); }

Val Gen::constString(const std::string& text) {
    auto it = stringConsts_.find(text);
    if (it != stringConsts_.end()) return valOf(it->second);
    Symbol s;
    s.kind = SymKind::Const;
    s.type = Type::String;
    s.data = uint32_t(m_.strings.size());
    m_.strings.push_back(text);
    s.name = "$s" + std::to_string(m_.symbols.size());
    const int id = addSymbol(s);
    stringConsts_[text] = id;
    return valOf(id);
}

bool Gen::isConst(const Val& v) const { return v.sym >= 0 && m_.symbols[size_t(v.sym)].kind == SymKind::Const; }
const float* Gen::constData(const Val& v) const { return m_.constants.data() + m_.symbols[size_t(v.sym)].data; }
const std::string& Gen::constStringOf(const Val& v) const { return m_.strings[m_.symbols[size_t(v.sym)].data]; }

Val Gen::temp(Type t, int arr, bool varying) {
    const int key = int(t) * 2 + (varying ? 1 : 0) + arr * 64;
    auto& list = freeTemps_[key];
    int id;
    if (!list.empty()) {
        id = list.back();
        list.pop_back();
    } else {
        Symbol s;
        s.kind = SymKind::Temp;
        s.type = t;
        s.arrayLen = uint16_t(arr);
        s.varying = varying;
        s.name = "$t" + std::to_string(m_.symbols.size());
        id = addSymbol(s);
    }
    liveTemps_.push_back(id);
    return valOf(id);
}

void Gen::releaseTemps(size_t mark) {
    while (liveTemps_.size() > mark) {
        const int id = liveTemps_.back();
        liveTemps_.pop_back();
        const Symbol s = m_.symbols[size_t(id)];
        // Varying temporaries are not reused: the derivative marking (optimize.cpp)
        // is per register, so a temporary that once held part of a filterwidth()'s
        // argument would give neighbour planes to every later value it held (in
        // penink, to nearly every varying value). Unique temporaries keep the
        // marking to what needs it; the frame stays about as large, with a third of
        // the work.
        if (!s.varying) freeTemps_[int(s.type) * 2 + s.arrayLen * 64].push_back(id);
    }
}

Val Gen::globalVal(Global g) {
    auto it = globals_.find(int(g));
    if (it != globals_.end()) return valOf(it->second);
    const GlobalInfo& info = globalInfo(g);
    Symbol s;
    s.kind = SymKind::Global;
    s.type = info.type;
    s.varying = info.varying;
    s.name = info.name;
    s.data = uint32_t(g);
    const int id = addSymbol(s);
    globals_[int(g)] = id;
    return valOf(id);
}

Val Gen::poison() { return temp(Type::Float, 0, true); }

// A pure operation into a fresh temporary, folded when every input is a constant.
Val Gen::op(Op o, Type t, const std::vector<Val>& srcs, const Loc& loc, int arr) {
    bool varying = false, allConst = true;
    for (const Val& v : srcs) varying |= v.varying, allConst &= isConst(v);
    if (opInfo(o).flags & kNeedsPoints) varying = true;
    if (optimize_ && allConst && !srcs.empty()) {
        std::vector<float> out;
        if (fold(o, t, srcs, out)) return constant(t, out, arr);
    }
    Val d = temp(t, arr, varying);
    std::vector<uint32_t> a{uint32_t(d.sym)};
    for (const Val& v : srcs) a.push_back(uint32_t(v.sym));
    emit(o, a, loc);
    lastDest_ = d.sym;
    return d;
}

// Constant folding for the exactly rounded operations (so -O0 and -O2 agree to the
// bit with the VM, which computes the same IEEE operations).
bool Gen::fold(Op o, Type t, const std::vector<Val>& srcs, std::vector<float>& out) {
    const int n = typeComps(t);
    if (t == Type::String) return false;
    for (const Val& v : srcs)
        if (v.type == Type::String || v.arr) return false;
    auto at = [&](size_t k, int c) {
        const Val& v = srcs[k];
        return constData(v)[typeComps(v.type) == 1 ? 0 : c];
    };
    out.assign(size_t(n), 0.f);
    if (hasFlag(o, kExact) && scalar::arity(o) == int(srcs.size())) {
        // Matrices: only the per-entry operations mean the same as on floats.
        if (t == Type::Matrix && o != Op::Mov && o != Op::Add && o != Op::Sub && o != Op::Neg) return false;
        if (t == Type::Matrix && o == Op::Mov && typeComps(srcs[0].type) == 1) return false;  // identity scale
        for (int c = 0; c < n; ++c) {
            float args[3];
            for (size_t k = 0; k < srcs.size(); ++k) args[k] = at(k, c);
            scalar::apply(o, args, out[size_t(c)]);
        }
        return true;
    }
    switch (o) {
        case Op::Eq:
        case Op::Ne: {
            if (srcs[0].type == Type::String) return false;
            const int m = std::max(typeComps(srcs[0].type), typeComps(srcs[1].type));
            bool eq = true;
            for (int c = 0; c < m; ++c) eq &= at(0, c) == at(1, c);
            out[0] = (o == Op::Eq) == eq ? 1.f : 0.f;
            return true;
        }
        case Op::MakeTriple:
            for (int c = 0; c < 3; ++c) out[size_t(c)] = at(size_t(c), 0);
            return true;
        case Op::Comp: out[0] = at(0, scalar::clampedIndex(at(1, 0), 3)); return true;
        case Op::Dot:
            out[0] = at(0, 0) * at(1, 0) + at(0, 1) * at(1, 1) + at(0, 2) * at(1, 2);
            return true;
        default: return false;
    }
}

// ---------------------------------------------------------------------------
// Variables and rates

Gen::Var* Gen::lookup(const std::string& name, bool pastBarrier) {
    for (size_t i = scopes_.size(); i-- > 0;) {
        auto it = scopes_[i].vars.find(name);
        if (it != scopes_[i].vars.end()) return &it->second;
        if (scopes_[i].barrier && !pastBarrier) {
            // Past a function boundary only shader parameters remain visible... through
            // `extern`; globals are looked up by the caller.
            break;
        }
    }
    return nullptr;
}

bool Gen::lookupGlobal(const std::string& name, Global& g) const {
    for (uint32_t i = 0; i < uint32_t(Global::Count); ++i)
        if (name == globalInfo(Global(i)).name) {
            g = Global(i);
            return true;
        }
    return false;
}

// Checks that `var` may take a value of rate `varyingValue` here, promoting inferred
// variables to varying (another pass then regenerates the code).
bool Gen::checkWrite(Var& var, bool varyingValue, const Loc& loc) {
    knownConst_.erase(var.sym);
    if (var.readonly) {
        diags_.error(loc, "cannot assign to '" + var.name + "': " + var.readonlyWhy);
        return false;
    }
    const bool need = varyingValue || varyingControl_ > 0;
    if (!need || m_.symbols[size_t(var.sym)].varying) return true;
    if (var.inferred) {
        if (!varyingKeys_.count(var.key)) {
            varyingKeys_.insert(var.key);
            changed_ = true;
        }
        return true;
    }
    if (varyingValue)
        diags_.error(loc, "cannot assign a varying value to uniform variable '" + var.name + "'");
    else
        diags_.error(loc, "cannot assign to uniform variable '" + var.name + "' under a varying condition");
    return false;
}

std::string Gen::declKey(const Loc& loc, const std::string& name) const {
    return loc.str() + ":" + name + "#" + std::to_string(instance_);
}

int Gen::declareLocal(const std::string& name, Type t, int arr, Detail detail, const Loc& loc, bool& inferred,
                      std::string& key, SymKind kind) {
    if (arr > int(slo::kMaxArrayLength)) {  // (an array sized by its initializer)
        diags_.error(loc, "array '" + name + "' has " + std::to_string(arr) + " elements, more than the " +
                              std::to_string(slo::kMaxArrayLength) + " an array holds");
        arr = 1;
    }
    key = declKey(loc, name);
    inferred = detail == Detail::Default;
    Symbol s;
    s.kind = kind;
    s.type = t;
    s.arrayLen = uint16_t(arr);
    s.name = name;
    s.varying = detail == Detail::Varying || (inferred && varyingKeys_.count(key));
    return addSymbol(s);
}

// ---------------------------------------------------------------------------
// Conversions

// `v` as type `to` (an error names `what` when impossible). Float widens to any
// triple or matrix; points, vectors and normals convert to each other; a bare
// (a, b, c) tuple converts to any triple.
Val Gen::convert(const Val& v, Type to, int arr, const Loc& loc, const std::string& what) {
    if (v.isVoid) {
        diags_.error(loc, what + ": a void value");
        return poison();
    }
    if (v.type == to && v.arr == arr) return v;
    if (v.arr != arr) {
        diags_.error(loc, what + ": cannot convert " + typeText(v) + " to " + std::string(typeName(to)) +
                              (arr ? "[" + std::to_string(arr) + "]" : ""));
        return poison();
    }
    if (v.type == Type::Float && (isTriple(to) || to == Type::Matrix)) {
        if (to == Type::Matrix) return op(Op::MakeMatrix, to, {v}, loc);
        if (isConst(v)) {
            float f = constData(v)[0];
            return constTriple(to, f, f, f);
        }
        Val d = op(Op::Mov, to, {v}, loc);
        return d;
    }
    if (isTriple(v.type) && isTriple(to) && (v.flex || (pointLike(v.type) && pointLike(to)))) {
        Val r = v;
        r.type = to;
        r.flex = false;
        return r;
    }
    diags_.error(loc, what + ": cannot convert " + typeText(v) + " to " + typeName(to));
    return poison();
}

// The common type of arithmetic operands, RSL style.
bool Gen::arithType(const Val& a, const Val& b, const std::string& opText, Type& out) {
    if (a.arr || b.arr || a.type == Type::String || b.type == Type::String || a.isVoid || b.isVoid) return false;
    if (a.type == Type::Float) return out = b.type, b.type != Type::Matrix || opText == "*" || opText == "/" ? true : true;
    if (b.type == Type::Float) return out = a.type, true;
    if (a.type == Type::Matrix || b.type == Type::Matrix) return out = Type::Matrix, a.type == b.type;
    if (a.type == b.type) {
        out = (a.type == Type::Point && opText == "-") ? Type::Vector : a.type;
        return true;
    }
    if (a.flex) return out = b.type, true;
    if (b.flex) return out = a.type, true;
    if (a.type == Type::Color || b.type == Type::Color) return false;
    if (a.type == Type::Point || b.type == Type::Point)
        out = (a.type == Type::Point && b.type == Type::Point && opText == "-") ? Type::Vector : Type::Point;
    else if (a.type == Type::Vector || b.type == Type::Vector)
        out = Type::Vector;
    else
        out = Type::Normal;
    return true;
}

// ---------------------------------------------------------------------------
// Assignment

void Gen::store(Var& var, const Val& value, const Loc& loc) {
    const Symbol s = m_.symbols[size_t(var.sym)];
    Val v = convert(value, s.type, s.arrayLen, loc, "assignment to '" + var.name + "'");
    if (!checkWrite(var, v.varying, loc)) return;
    if (v.sym == var.sym) return;
    if (optimize_ && controlDepth_ == 0 && isConst(v) && m_.symbols[size_t(var.sym)].kind == SymKind::Local) knownConst_[var.sym] = v.sym;
    // Write the last instruction's result straight into the variable when it made
    // this value (no copy).
    if (optimize_ && lastDest_ >= 0 && v.sym == lastDest_ && m_.symbols[size_t(v.sym)].kind == SymKind::Temp &&
        !m_.code.empty()) {
        Instr& last = m_.code.back();
        const OpInfo& info = opInfo(last.op);
        const Symbol t = m_.symbols[size_t(v.sym)];
        const bool sameShape = t.comps() == s.comps() || (info.shape == Shape::Elem && t.comps() == 1 && !s.arrayLen && s.type != Type::Matrix);
        if (last.nargs && operandRole(last.op, 0) == Role::Write && m_.args[last.arg] == uint32_t(v.sym) && sameShape && (s.varying || !t.varying)) {
            bool readsVar = false;  // d = f(d...) rewrites are fine per component only for Elem ops
            for (uint32_t k = 1; k < last.nargs; ++k) readsVar |= m_.args[last.arg + k] == uint32_t(var.sym);
            if (!readsVar || info.shape == Shape::Elem) {
                m_.args[last.arg] = uint32_t(var.sym);
                lastDest_ = -1;
                return;
            }
        }
    }
    emit(Op::Mov, {uint32_t(var.sym), uint32_t(v.sym)}, loc);
}

// ---------------------------------------------------------------------------
// Expressions

Val Gen::expr(const Expr& e, const Type* hint) {
    switch (e.kind) {
        case Expr::Number: return constFloat(float(e.number));
        case Expr::String: return constString(e.text);
        case Expr::Ident: {
            if (Var* v = lookup(e.text, false)) {
                if (auto it = knownConst_.find(v->sym); it != knownConst_.end()) return valOf(it->second);
                return valOf(v->sym);
            }
            Global g;
            if (lookupGlobal(e.text, g)) return globalVal(g);
            if (e.text == "PI") return constFloat(float(M_PI));
            diags_.error(e.loc, "unknown variable '" + e.text + "'");
            return poison();
        }
        case Expr::Index: {
            Val base = expr(*e.args[0], nullptr);
            Val idx = expr(*e.args[1], nullptr);
            if (!base.arr) {
                diags_.error(e.loc, "'[]' needs an array, not " + typeText(base));
                return poison();
            }
            idx = convert(idx, Type::Float, 0, e.args[1]->loc, "array index");
            if (base.type == Type::String && idx.varying) {
                diags_.error(e.args[1]->loc, "a varying index into a string array: strings are uniform");
                return poison();
            }
            if (isConst(idx) && (constData(idx)[0] < 0 || constData(idx)[0] >= base.arr))
                diags_.error(e.args[1]->loc, "array index " + std::to_string(int(constData(idx)[0])) + " is outside [0, " +
                                                 std::to_string(base.arr - 1) + "]");
            return op(Op::ARef, base.type, {base, idx}, e.loc);
        }
        case Expr::Call: return call(e, hint);
        case Expr::Unary: {
            Val a = expr(*e.args[0], hint);
            if (e.text == "-") {
                if (a.type == Type::String || a.arr || a.isVoid) {
                    diags_.error(e.loc, "cannot negate " + typeText(a));
                    return poison();
                }
                Val r = op(Op::Neg, a.type, {a}, e.loc);
                r.flex = a.flex;
                return r;
            }
            return op(Op::Not, Type::Float, {condition(a, e.loc)}, e.loc);
        }
        case Expr::Binary: return binary(e, hint);
        case Expr::Assign: return assign(e);
        case Expr::Ternary: return ternary(e, hint);
        case Expr::Tuple: {
            if (e.text == "{}") {
                diags_.error(e.loc, "an array initializer {...} is only allowed in a declaration");
                return poison();
            }
            std::vector<Val> parts;
            for (auto& a : e.args) parts.push_back(convert(expr(*a, nullptr), Type::Float, 0, a->loc, "tuple element"));
            if (parts.size() == 16) return op(Op::MakeMatrix, Type::Matrix, parts, e.loc);
            Type t = hint && isTriple(*hint) ? *hint : Type::Point;
            Val r = op(Op::MakeTriple, t, parts, e.loc);
            r.flex = true;
            return r;
        }
        case Expr::Cast: return cast(e);
        case Expr::Increment: {
            Var* var = e.args[0]->kind == Expr::Ident ? lookup(e.args[0]->text, false) : nullptr;
            if (!var) {
                diags_.error(e.loc, "'" + e.text + "' needs a float variable");
                return poison();
            }
            Val cur = valOf(var->sym);
            if (cur.type != Type::Float || cur.arr) {
                diags_.error(e.loc, "'" + e.text + "' needs a float variable, not " + typeText(cur));
                return poison();
            }
            Val old = e.prefix ? cur : op(Op::Mov, Type::Float, {cur}, e.loc);
            Val next = op(e.text == "++" ? Op::Add : Op::Sub, Type::Float, {cur, constFloat(1)}, e.loc);
            store(*var, next, e.loc);
            return e.prefix ? valOf(var->sym) : old;
        }
    }
    return poison();
}

Val Gen::condition(const Val& v, const Loc& loc) {
    if (v.type != Type::Float || v.arr || v.isVoid) {
        diags_.error(loc, "a condition must be a float or a relation, not " + typeText(v));
        return constFloat(0);
    }
    return v;
}

Val Gen::binary(const Expr& e, const Type* hint) {
    const std::string& o = e.text;
    const bool relation = o == "==" || o == "!=" || o == "<" || o == ">" || o == "<=" || o == ">=";
    const bool logical = o == "&&" || o == "||";
    const Type* h = (relation || logical || o == "." || o == "^") ? nullptr : hint;
    Val a = expr(*e.args[0], h);
    Val b = expr(*e.args[1], h);
    if (logical) return op(o == "&&" ? Op::And : Op::Or, Type::Float, {condition(a, e.args[0]->loc), condition(b, e.args[1]->loc)}, e.loc);
    auto bad = [&]() {
        diags_.error(e.loc, "operator '" + o + "' cannot take " + typeText(a) + " and " + typeText(b));
        return poison();
    };
    if (relation) {
        if (a.isVoid || b.isVoid || a.arr || b.arr) return bad();
        if (o == "==" || o == "!=") {
            const bool strings = a.type == Type::String && b.type == Type::String;
            Type t;
            if (!strings && !arithType(a, b, "+", t)) return bad();
            return op(o == "==" ? Op::Eq : Op::Ne, Type::Float, {a, b}, e.loc);
        }
        if (a.type != Type::Float || b.type != Type::Float) return bad();
        Op r = o == "<" ? Op::Lt : o == "<=" ? Op::Le : o == ">" ? Op::Gt : Op::Ge;
        return op(r, Type::Float, {a, b}, e.loc);
    }
    if (o == ".") {
        if (!isTriple(a.type) || !isTriple(b.type) || a.arr || b.arr) return bad();
        if ((a.type == Type::Color) != (b.type == Type::Color) && !a.flex && !b.flex) return bad();
        return op(Op::Dot, Type::Float, {a, b}, e.loc);
    }
    if (o == "^" && a.type == Type::Float && b.type == Type::Float && !a.arr && !b.arr)
        return op(Op::Pow, Type::Float, {a, b}, e.loc);  // inkray: float ^ float is a power
    if (o == "^") {
        if (!isTriple(a.type) || !isTriple(b.type) || a.arr || b.arr) return bad();
        Type t = a.type == Type::Color && b.type == Type::Color ? Type::Color : Type::Vector;
        return op(Op::Cross, t, {a, b}, e.loc);
    }
    Type t;
    if (!arithType(a, b, o, t)) return bad();
    if (t == Type::Matrix) {
        // A float stands for that multiple of the identity: 1 / m is m's inverse.
        if (a.type == Type::Float) a = convert(a, Type::Matrix, 0, e.loc, "operator '" + o + "'");
        if (b.type == Type::Float) b = convert(b, Type::Matrix, 0, e.loc, "operator '" + o + "'");
        if (a.type != Type::Matrix || b.type != Type::Matrix) return bad();
        if (o == "*") return op(Op::MatMul, t, {a, b}, e.loc);
        if (o == "/") return op(Op::MatMul, t, {a, op(Op::MatInverse, t, {b}, e.loc)}, e.loc);
        return op(o == "+" ? Op::Add : Op::Sub, t, {a, b}, e.loc);
    }
    Op r = o == "+" ? Op::Add : o == "-" ? Op::Sub : o == "*" ? Op::Mul : Op::Div;
    Val v = op(r, t, {a, b}, e.loc);
    v.flex = a.flex && b.flex;
    return v;
}

Val Gen::ternary(const Expr& e, const Type* hint) {
    Val c = condition(expr(*e.args[0], nullptr), e.args[0]->loc);
    if (optimize_ && isConst(c)) return expr(*e.args[constData(c)[0] != 0 ? 1 : 2], hint);
    if (!hasEffects(*e.args[1]) && !hasEffects(*e.args[2])) {
        Val a = expr(*e.args[1], hint), b = expr(*e.args[2], hint);
        Type t;
        if (a.type == Type::String && b.type == Type::String) t = Type::String;
        else if (!arithType(a, b, "+", t) || a.arr || b.arr) {
            diags_.error(e.loc, "the branches of '?:' have types " + typeText(a) + " and " + typeText(b));
            return poison();
        }
        if (t == Type::String && c.varying) {
            diags_.error(e.loc, "a string chosen by a varying condition: strings are uniform");
            return poison();
        }
        a = convert(a, t, 0, e.loc, "'?:'");
        b = convert(b, t, 0, e.loc, "'?:'");
        return op(Op::Select, t, {c, a, b}, e.loc);
    }
    // Branches with side effects run under their own masks.
    Type t = hint ? *hint : Type::Float;
    {
        // Type of the result: from a dry look at the branches is not possible without
        // generating them, so generate each into the shared result.
    }
    Val resultTmp;
    const uint32_t at = emit(Op::If, {uint32_t(c.sym), 0, 0}, e.loc);
    varyingControl_ += c.varying;
    ++controlDepth_;
    Val a = expr(*e.args[1], hint);
    t = a.type;
    resultTmp = temp(t, 0, true);
    emit(Op::Mov, {uint32_t(resultTmp.sym), uint32_t(convert(a, t, 0, e.loc, "'?:'").sym)}, e.loc);
    patch(at, 1, uint32_t(m_.code.size()));
    Val b = expr(*e.args[2], hint);
    emit(Op::Mov, {uint32_t(resultTmp.sym), uint32_t(convert(b, t, 0, e.loc, "'?:'").sym)}, e.loc);
    patch(at, 2, uint32_t(m_.code.size()));
    varyingControl_ -= c.varying;
    --controlDepth_;
    return resultTmp;
}

bool Gen::hasEffects(const Expr& e) {
    if (e.kind == Expr::Assign || e.kind == Expr::Increment) return true;
    if (e.kind == Expr::Call) {
        static const std::set<std::string> pure = {
            "radians", "degrees", "sin", "cos", "tan", "asin", "acos", "atan", "pow", "exp", "sqrt",
            "inversesqrt", "log", "mod", "abs", "sign", "floor", "ceil", "round", "min", "max", "clamp",
            "mix", "step", "smoothstep", "length", "normalize", "distance", "xcomp", "ycomp", "zcomp", "comp",
            "noise", "cellnoise", "pnoise", "transform", "vtransform", "ntransform", "faceforward", "reflect"};
        if (!pure.count(e.text)) return true;
    }
    for (auto& a : e.args)
        if (hasEffects(*a)) return true;
    return false;
}

Val Gen::assign(const Expr& e) {
    const Expr& lhs = *e.args[0];
    Var* var = lookup(lhs.text.empty() && lhs.kind == Expr::Index ? lhs.args[0]->text : lhs.text, false);
    const std::string name = lhs.kind == Expr::Index ? lhs.args[0]->text : lhs.text;
    Global g;
    Var globalVar;
    if (!var && ((lhs.kind == Expr::Ident && lookupGlobal(lhs.text, g)) ||
                 (lhs.kind == Expr::Index && lhs.args[0]->kind == Expr::Ident && lookupGlobal(lhs.args[0]->text, g)))) {
        globalVar.sym = globalVal(g).sym;
        globalVar.name = globalInfo(g).name;
        if (!globalInfo(g).varying) {
            globalVar.readonly = true;
            globalVar.readonlyWhy = "it is a uniform global";
        }
        var = &globalVar;
    }
    if (lhs.kind == Expr::Index && lhs.args[0]->kind != Expr::Ident) {
        diags_.error(lhs.loc, "only array variables can be indexed on the left of '" + e.text + "'");
        return poison();
    }
    if (!var) {
        diags_.error(lhs.loc, "unknown variable '" + name + "'");
        return poison();
    }
    const Symbol s = m_.symbols[size_t(var->sym)];
    Type hintT = s.type;
    Val rhs;
    {
        UniformTarget target(uniformTarget_, isUniformTarget(*var));
        rhs = expr(*e.args[1], &hintT);
    }
    if (lhs.kind == Expr::Index) {
        if (!s.arrayLen) {
            diags_.error(lhs.loc, "'" + name + "' is not an array");
            return poison();
        }
        Val idx = convert(expr(*lhs.args[1], nullptr), Type::Float, 0, lhs.args[1]->loc, "array index");
        if (e.text != "=") rhs = compound(e, op(Op::ARef, s.type, {valOf(var->sym), idx}, e.loc), rhs);
        Val v = convert(rhs, s.type, 0, e.loc, "assignment to '" + name + "[]'");
        if (!checkWrite(*var, v.varying || idx.varying, e.loc)) return poison();
        emit(Op::ASet, {uint32_t(var->sym), uint32_t(idx.sym), uint32_t(v.sym)}, e.loc);
        return v;
    }
    if (e.text != "=") rhs = compound(e, valOf(var->sym), rhs);
    store(*var, rhs, e.loc);
    return valOf(var->sym);
}

// cur op rhs for a compound assignment (+= -= *= /=).
Val Gen::compound(const Expr& e, const Val& cur, const Val& rhs) {
    Type t;
    if (!arithType(cur, rhs, e.text.substr(0, 1), t)) {
        diags_.error(e.loc, "operator '" + e.text + "' cannot take " + typeText(cur) + " and " + typeText(rhs));
        return poison();
    }
    const char c = e.text[0];
    return op(c == '+' ? Op::Add : c == '-' ? Op::Sub : c == '*' ? Op::Mul : Op::Div, t, {cur, rhs}, e.loc);
}

Val Gen::cast(const Expr& e) {
    const Type to = fromBase(e.castType);
    Type hint = to;
    Val a = expr(*e.args[0], &hint);
    if (to == Type::String || a.type == Type::String) {
        if (to == a.type && e.space.empty()) return a;
        diags_.error(e.loc, std::string("cannot cast ") + typeText(a) + " to " + typeName(to));
        return poison();
    }
    if (to == Type::Float) {
        if (a.type != Type::Float) {
            diags_.error(e.loc, std::string("cannot cast ") + typeText(a) + " to float");
            return poison();
        }
        return a;
    }
    if (to == Type::Matrix) {
        Val m = a.type == Type::Matrix ? a : convert(a, Type::Matrix, 0, e.loc, "matrix cast");
        if (e.space.empty()) return m;
        // matrix "space" (...): the values are in that space.
        Val toCurrent = op(Op::SpaceMatrix, Type::Matrix, {constString(e.space), constString("current")}, e.loc);
        return op(Op::MatMul, Type::Matrix, {m, toCurrent}, e.loc);
    }
    // Triples: any triple (or float) casts to any triple.
    Val t;
    if (a.type == Type::Float) t = convert(a, to, 0, e.loc, "cast");
    else if (isTriple(a.type) && !a.arr) {
        t = a;
        t.type = to;
        t.flex = false;
    } else {
        diags_.error(e.loc, std::string("cannot cast ") + typeText(a) + " to " + typeName(to));
        return poison();
    }
    if (e.space.empty()) return t;
    if (to == Type::Color) return op(Op::CTransform, Type::Color, {constString(e.space), constString("rgb"), t}, e.loc);
    Val m = op(Op::SpaceMatrix, Type::Matrix, {constString(e.space), constString("current")}, e.loc);
    Op x = to == Type::Point ? Op::XformPoint : to == Type::Vector ? Op::XformVector : Op::XformNormal;
    return op(x, to, {m, t}, e.loc);
}

// ---------------------------------------------------------------------------
// Statements

void Gen::block(const std::vector<StmtPtr>& list, size_t from) {
    for (size_t i = from; i < list.size(); ++i) {
        const int before = exitCounter();
        statement(*list[i]);
        if (exitCounter() != before && i + 1 < list.size()) {
            // Some points left (break, continue, return): the rest runs without them.
            Val alive = aliveFlag(list[i + 1]->loc);
            const uint32_t at = emit(Op::If, {uint32_t(alive.sym), 0, 0}, list[i + 1]->loc);
            varyingControl_ += alive.varying;
            ++controlDepth_;
            block(list, i + 1);
            --controlDepth_;
            varyingControl_ -= alive.varying;
            patch(at, 1, uint32_t(m_.code.size()));
            patch(at, 2, uint32_t(m_.code.size()));
            return;
        }
    }
}

int Gen::exitCounter() const {
    if (!loops_.empty() && (funcs_.empty() || loops_.size() > funcs_.back().loopBase)) return loops_.back().exits;
    return funcs_.empty() ? 0 : funcs_.back().exits;
}

// 1 where the points still run the current block.
Val Gen::aliveFlag(const Loc& loc) {
    std::vector<Val> flags;
    if (!loops_.empty() && (funcs_.empty() || loops_.size() > funcs_.back().loopBase)) {
        if (loops_.back().brk >= 0) flags.push_back(valOf(loops_.back().brk));
        if (loops_.back().cont >= 0) flags.push_back(valOf(loops_.back().cont));
    } else if (!funcs_.empty() && funcs_.back().ret >= 0) {
        flags.push_back(valOf(funcs_.back().ret));
    }
    if (flags.empty()) return constFloat(1);
    Val any = flags[0];
    for (size_t i = 1; i < flags.size(); ++i) any = op(Op::Or, Type::Float, {any, flags[i]}, loc);
    return op(Op::Not, Type::Float, {any}, loc);
}

void Gen::setFlag(int sym, const std::string& key, const Loc& loc) {
    Var v;
    v.sym = sym;
    v.name = m_.symbols[size_t(sym)].name;
    v.inferred = true;
    v.key = key;
    checkWrite(v, false, loc);
    emit(Op::Mov, {uint32_t(sym), uint32_t(constFloat(1).sym)}, loc);
}

// What a loop body can do to its loop: [0] leave it (break, an outer break or
// continue, return), [1] continue it.
static void scanExits(const Stmt& s, int depth, bool& leaves, bool& continues) {
    switch (s.kind) {
        case Stmt::Break:
            if (s.levels > depth) leaves = true;
            return;
        case Stmt::Continue:
            if (s.levels == depth + 1) continues = true;
            else if (s.levels > depth + 1) leaves = true;
            return;
        case Stmt::Return: leaves = true; return;
        case Stmt::Function: return;
        case Stmt::While:
        case Stmt::For:
            for (auto& b : s.body) scanExits(*b, depth + 1, leaves, continues);
            return;
        default:
            for (auto& b : s.body) scanExits(*b, depth, leaves, continues);
    }
}

static bool needsReturnFlag(const Stmt& body) {
    // A return anywhere but as the last statement of the body needs a flag.
    std::function<bool(const Stmt&, bool)> any = [&](const Stmt& s, bool lastTop) -> bool {
        if (s.kind == Stmt::Return) return !lastTop;
        if (s.kind == Stmt::Function) return false;
        for (size_t i = 0; i < s.body.size(); ++i) {
            const bool last = lastTop && s.kind == Stmt::Block && i + 1 == s.body.size();
            if (any(*s.body[i], last)) return true;
        }
        return false;
    };
    return any(body, true);
}

void Gen::statement(const Stmt& s) {
    const size_t mark = liveTemps_.size();
    switch (s.kind) {
        case Stmt::Empty: break;
        case Stmt::Block: {
            scopes_.emplace_back();
            block(s.body, 0);
            scopes_.pop_back();
            break;
        }
        case Stmt::Decl: declare(s); break;
        case Stmt::ExprStmt: expr(*s.exprs[0], nullptr); break;
        case Stmt::If: {
            Val c = condition(expr(*s.exprs[0], nullptr), s.exprs[0]->loc);
            if (optimize_ && isConst(c)) {
                releaseTemps(mark);
                const bool taken = constData(c)[0] != 0;
                if (taken) scoped(*s.body[0]);
                else if (s.body.size() > 1) scoped(*s.body[1]);
                break;
            }
            const uint32_t at = emit(Op::If, {uint32_t(c.sym), 0, 0}, s.loc);
            varyingControl_ += c.varying;
            ++controlDepth_;
            scoped(*s.body[0]);
            patch(at, 1, uint32_t(m_.code.size()));
            if (s.body.size() > 1) scoped(*s.body[1]);
            patch(at, 2, uint32_t(m_.code.size()));
            --controlDepth_;
            varyingControl_ -= c.varying;
            break;
        }
        case Stmt::While: loop(nullptr, s.exprs[0].get(), nullptr, *s.body[0], s.loc); break;
        case Stmt::For: {
            scopes_.emplace_back();
            if (s.exprs[0]) expr(*s.exprs[0], nullptr);
            loop(nullptr, s.exprs[1].get(), s.exprs[2].get(), *s.body[0], s.loc);
            scopes_.pop_back();
            break;
        }
        case Stmt::Break:
        case Stmt::Continue: {
            const bool isBreak = s.kind == Stmt::Break;
            const size_t base = funcs_.empty() ? 0 : funcs_.back().loopBase;
            if (loops_.size() - base < size_t(s.levels)) {
                diags_.error(s.loc, std::string("'") + (isBreak ? "break" : "continue") + " " + std::to_string(s.levels) +
                                        "' is not inside " + std::to_string(s.levels) + " loop(s)");
                break;
            }
            if (!lightLoopLoops_.empty() && loops_.size() - size_t(s.levels) < lightLoopLoops_.back()) {
                diags_.error(s.loc, std::string("'") + (isBreak ? "break" : "continue") +
                                        "' out of illuminance/illuminate/solar is not supported");
                break;
            }
            const size_t target = loops_.size() - size_t(s.levels);
            const size_t last = isBreak ? target : target + 1;
            for (size_t i = loops_.size(); i-- > last;) {
                setFlag(loops_[i].brk, loops_[i].brkKey, s.loc);
                ++loops_[i].exits;
            }
            if (!isBreak) {
                setFlag(loops_[target].cont, loops_[target].contKey, s.loc);
                ++loops_[target].exits;
            }
            break;
        }
        case Stmt::Return: returnStmt(s); break;
        case Stmt::Illuminance:
        case Stmt::Illuminate:
        case Stmt::Solar: lightLoop(s); break;
        case Stmt::Function: {
            scopes_.back().functions[s.function->name].push_back(s.function.get());
            break;
        }
    }
    releaseTemps(mark);
}

void Gen::scoped(const Stmt& s) {
    scopes_.emplace_back();
    if (s.kind == Stmt::Block) block(s.body, 0);
    else statement(s);
    scopes_.pop_back();
}

void Gen::loop(const Expr* init, const Expr* cond, const Expr* step, const Stmt& body, const Loc& loc) {
    (void)init;
    bool leaves = false, continues = false;
    scanExits(body, 0, leaves, continues);
    LoopCtx ctx;
    if (leaves) {
        bool inf;
        ctx.brkKey = "";
        ctx.brk = declareLocal("$break", Type::Float, 0, Detail::Default, loc, inf, ctx.brkKey, SymKind::Local);
        Var v;
        v.sym = ctx.brk, v.name = "$break", v.inferred = true, v.key = ctx.brkKey;
        store(v, constFloat(0), loc);
    }
    if (continues) {
        bool inf;
        ctx.cont = declareLocal("$continue", Type::Float, 0, Detail::Default, body.loc, inf, ctx.contKey, SymKind::Local);
    }
    knownConst_.clear();  // the condition and body may run after writes in the body
    ++controlDepth_;
    const uint32_t at = emit(Op::Loop, {0, 0, 0, 0}, loc);
    // A loop whose flags or condition vary runs its whole body under varying
    // control; decide before generating it (inference settles the flags' rates).
    const bool flagsVary = (ctx.brk >= 0 && m_.symbols[size_t(ctx.brk)].varying) ||
                           (ctx.cont >= 0 && m_.symbols[size_t(ctx.cont)].varying);
    Val c = cond ? condition(expr(*cond, nullptr), cond->loc) : constFloat(1);
    if (ctx.brk >= 0) c = op(Op::And, Type::Float, {c, op(Op::Not, Type::Float, {valOf(ctx.brk)}, loc)}, loc);
    const bool vary = c.varying || flagsVary;
    if (vary && !c.varying) c = op(Op::Mov, Type::Float, {c}, loc);  // never: flags make c varying
    patch(at, 0, uint32_t(c.sym));
    patch(at, 1, uint32_t(m_.code.size()));
    varyingControl_ += vary;
    loops_.push_back(ctx);
    if (ctx.cont >= 0) {
        Var v;
        v.sym = ctx.cont, v.name = "$continue", v.inferred = true, v.key = ctx.contKey;
        store(v, constFloat(0), loc);
    }
    scoped(body);
    patch(at, 2, uint32_t(m_.code.size()));
    if (step) {
        if (ctx.brk >= 0) {
            Val alive = op(Op::Not, Type::Float, {valOf(ctx.brk)}, loc);
            const uint32_t ifAt = emit(Op::If, {uint32_t(alive.sym), 0, 0}, step->loc);
            const size_t mark = liveTemps_.size();
            expr(*step, nullptr);
            releaseTemps(mark);
            patch(ifAt, 1, uint32_t(m_.code.size()));
            patch(ifAt, 2, uint32_t(m_.code.size()));
        } else {
            const size_t mark = liveTemps_.size();
            expr(*step, nullptr);
            releaseTemps(mark);
        }
    }
    patch(at, 3, uint32_t(m_.code.size()));
    loops_.pop_back();
    varyingControl_ -= vary;
    --controlDepth_;
}

void Gen::returnStmt(const Stmt& s) {
    if (funcs_.empty()) {
        diags_.error(s.loc, "'return' outside a function or shader");
        return;
    }
    // By index: generating the value may inline calls, which grow funcs_.
    const size_t fi = funcs_.size() - 1;
    if (illuminanceDepth_ > funcs_[fi].illuminanceBase) {
        diags_.error(s.loc, "'return' inside illuminance/illuminate/solar is not supported");
        return;
    }
    if (funcs_[fi].returnType.base == BaseType::Void || funcs_[fi].isShader) {
        if (!s.exprs.empty())
            diags_.error(s.loc, funcs_[fi].isShader ? "a shader returns no value" : "a void function returns no value");
    } else if (s.exprs.empty()) {
        diags_.error(s.loc, "'return' needs a value of type " + std::string(baseTypeName(funcs_[fi].returnType.base)));
    } else {
        Type hint = fromBase(funcs_[fi].returnType.base);
        Val v = expr(*s.exprs[0], &hint);
        store(funcs_[fi].result, v, s.loc);
    }
    FuncCtx& f = funcs_[fi];
    for (size_t i = f.loopBase; i < loops_.size(); ++i) {
        setFlag(loops_[i].brk, loops_[i].brkKey, s.loc);
        ++loops_[i].exits;
    }
    if (f.ret >= 0) setFlag(f.ret, f.retKey, s.loc);
    ++f.exits;
}

void Gen::lightLoop(const Stmt& s) {
    std::vector<Val> a;
    for (auto& e : s.exprs) a.push_back(expr(*e, nullptr));
    const char* what = s.kind == Stmt::Illuminance ? "illuminance" : s.kind == Stmt::Illuminate ? "illuminate" : "solar";
    if (s.kind == Stmt::Illuminance && kind_ == slo::ShaderKind::Light) {
        diags_.error(s.loc, "illuminance is for surface shaders, not lights");
        return;
    }
    if (s.kind != Stmt::Illuminance && kind_ != slo::ShaderKind::Light) {
        diags_.error(s.loc, std::string(what) + " is only allowed in light shaders");
        return;
    }
    Val cat = constString("");
    size_t k = 0;
    if (s.kind == Stmt::Illuminance && !a.empty() && a[0].type == Type::String) cat = a[k++];
    std::vector<Val> rest(a.begin() + long(k), a.end());
    auto triple = [&](const Val& v, size_t i) { return convert(v, Type::Vector, 0, s.exprs[k + i]->loc, std::string(what) + " argument"); };
    auto flt = [&](const Val& v, size_t i) { return convert(v, Type::Float, 0, s.exprs[k + i]->loc, std::string(what) + " angle"); };
    std::vector<uint32_t> ops;
    const Val allAxis = constTriple(Type::Vector, 0, 0, 0), allAngle = constFloat(float(M_PI));
    if (s.kind == Stmt::Illuminance) {
        if (rest.size() != 1 && rest.size() != 3) {
            diags_.error(s.loc, "illuminance takes ([category,] P [, axis, angle])");
            return;
        }
        Val P = triple(rest[0], 0);
        Val axis = rest.size() == 3 ? triple(rest[1], 1) : allAxis;
        Val angle = rest.size() == 3 ? flt(rest[2], 2) : allAngle;
        ops = {uint32_t(cat.sym), uint32_t(P.sym), uint32_t(axis.sym), uint32_t(angle.sym), 0};
    } else if (s.kind == Stmt::Illuminate) {
        if (rest.size() != 1 && rest.size() != 3) {
            diags_.error(s.loc, "illuminate takes (from [, axis, angle])");
            return;
        }
        Val from = triple(rest[0], 0);
        Val axis = rest.size() == 3 ? triple(rest[1], 1) : allAxis;
        Val angle = rest.size() == 3 ? flt(rest[2], 2) : allAngle;
        ops = {uint32_t(from.sym), uint32_t(axis.sym), uint32_t(angle.sym), 0};
    } else {
        if (rest.size() != 2) {
            diags_.error(s.loc, "solar takes (axis, angle); solar() without an axis is not supported");
            return;
        }
        ops = {uint32_t(triple(rest[0], 0).sym), uint32_t(flt(rest[1], 1).sym), 0};
    }
    const Op o = s.kind == Stmt::Illuminance ? Op::Illuminance : s.kind == Stmt::Illuminate ? Op::Illuminate : Op::Solar;
    const uint32_t at = emit(o, ops, s.loc);
    knownConst_.clear();  // the body runs once per light
    ++controlDepth_;
    ++varyingControl_;
    ++illuminanceDepth_;
    lightLoopLoops_.push_back(loops_.size());
    scoped(*s.body[0]);
    lightLoopLoops_.pop_back();
    --illuminanceDepth_;
    --varyingControl_;
    --controlDepth_;
    patch(at, int(ops.size() - 1), uint32_t(m_.code.size()));
    if (s.kind == Stmt::Illuminance) globalVal(Global::L), globalVal(Global::Cl);
}

void Gen::declare(const Stmt& s) {
    for (const VarDecl& d : s.decls) {
        if (d.isExtern) {
            Var* outer = lookup(d.name, true);
            Global g;
            if (outer) scopes_.back().vars[d.name] = *outer;
            else if (!lookupGlobal(d.name, g)) diags_.error(d.loc, "extern '" + d.name + "' names no variable in an enclosing scope");
            continue;
        }
        if (scopes_.back().vars.count(d.name)) {
            diags_.error(d.loc, "'" + d.name + "' is already declared in this scope");
            continue;
        }
        Type t = fromBase(d.type.base);
        int arr = d.type.arraySize;
        if (arr == -1) {
            if (!d.init || d.init->kind != Expr::Tuple || d.init->text != "{}") {
                diags_.error(d.loc, "array '" + d.name + "[]' needs an initializer {...} to size it");
                arr = 1;
            } else {
                arr = int(d.init->args.size());
            }
        }
        Var v;
        v.name = d.name;
        v.sym = declareLocal(d.name, t, arr, d.type.detail, d.loc, v.inferred, v.key, SymKind::Local);
        if (t == Type::String && d.type.detail == Detail::Varying) {
            diags_.error(d.loc, "varying strings are not supported: strings are uniform");
            v.inferred = false;
        }
        if (t == Type::String) v.inferred = false, m_.symbols[size_t(v.sym)].varying = false;
        if (d.init) initialize(v, *d.init, d.loc);
        scopes_.back().vars[d.name] = v;
    }
}

void Gen::initialize(Var& v, const Expr& init, const Loc& loc) {
    const Symbol s = m_.symbols[size_t(v.sym)];
    UniformTarget target(uniformTarget_, isUniformTarget(v));
    if (init.kind == Expr::Tuple && init.text == "{}") {
        if (!s.arrayLen) {
            diags_.error(init.loc, "an array initializer {...} for '" + v.name + "', which is not an array");
            return;
        }
        if (int(init.args.size()) != s.arrayLen) {
            diags_.error(init.loc, "array '" + v.name + "' has " + std::to_string(s.arrayLen) + " elements; the initializer has " +
                                       std::to_string(init.args.size()));
            return;
        }
        const Type et = s.type;
        for (size_t i = 0; i < init.args.size(); ++i) {
            Type hint = et;
            Val e = convert(expr(*init.args[i], &hint), et, 0, init.args[i]->loc, "array element");
            if (!checkWrite(v, e.varying, loc)) return;
            emit(Op::ASet, {uint32_t(v.sym), uint32_t(constFloat(float(i)).sym), uint32_t(e.sym)}, init.args[i]->loc);
        }
        return;
    }
    Type hint = s.type;
    Val e = expr(init, &hint);
    store(v, e, loc);
}

// ---------------------------------------------------------------------------
// User functions, inlined at each call (RSL has no recursion).

const FunctionDef* Gen::findFunction(const std::string& name, const std::vector<Val>& args, const Loc& loc, bool& found) {
    std::vector<const FunctionDef*> cands;
    for (size_t i = scopes_.size(); i-- > 0;) {
        auto it = scopes_[i].functions.find(name);
        if (it != scopes_[i].functions.end()) cands.insert(cands.end(), it->second.begin(), it->second.end());
    }
    for (auto& f : program_.functions)
        if (f->name == name) cands.push_back(f.get());
    found = !cands.empty();
    if (cands.empty()) return nullptr;
    // Exact parameter types first, then with conversions.
    const FunctionDef* best = nullptr;
    int bestScore = -1;
    for (const FunctionDef* f : cands) {
        if (f->params.size() != args.size()) continue;
        int score = 2;
        for (size_t i = 0; i < args.size(); ++i) {
            const Type pt = fromBase(f->params[i].type.base);
            const int parr = std::max(0, f->params[i].type.arraySize);
            const Val& a = args[i];
            if (a.type == pt && (a.arr == parr || (f->params[i].type.arraySize == -1 && a.arr))) continue;
            if (a.arr || parr) score = -100;
            else if (a.type == Type::Float && (isTriple(pt) || pt == Type::Matrix)) score = std::min(score, 1);
            else if (isTriple(a.type) && isTriple(pt) && (a.flex || (pointLike(a.type) && pointLike(pt)))) score = std::min(score, 1);
            else score = -100;
        }
        if (score > bestScore) bestScore = score, best = f;
    }
    if (!best || bestScore < 0) {
        std::string sig;
        for (size_t i = 0; i < args.size(); ++i) sig += (i ? ", " : "") + typeText(args[i]);
        diags_.error(loc, "no function '" + name + "' takes (" + sig + ")");
        return nullptr;
    }
    return best;
}

Val Gen::inlineCall(const FunctionDef& f, const Expr& call, std::vector<Val>& args) {
    if (std::count(inlineStack_.begin(), inlineStack_.end(), &f)) {
        diags_.error(call.loc, "recursive call of function '" + f.name + "': shading-language functions cannot recurse");
        return poison();
    }
    if (inlineStack_.size() > 64) {
        diags_.error(call.loc, "functions nested too deeply");
        return poison();
    }
    const int savedInstance = instance_;
    instance_ = ++instanceCounter_;
    Scope scope;
    scope.barrier = true;
    for (size_t i = 0; i < f.params.size(); ++i) {
        const VarDecl& p = f.params[i];
        const Type pt = fromBase(p.type.base);
        Var v;
        v.name = p.name;
        if (p.output) {
            const Expr& a = *call.args[i];
            Var* target = a.kind == Expr::Ident ? lookup(a.text, false) : nullptr;
            Global g;
            Var gv;
            if (!target && a.kind == Expr::Ident && lookupGlobal(a.text, g)) {
                gv.sym = globalVal(g).sym, gv.name = a.text;
                if (!globalInfo(g).varying) gv.readonly = true, gv.readonlyWhy = "it is a uniform global";
                target = &gv;
            }
            if (!target) {
                diags_.error(a.loc, "argument " + std::to_string(i + 1) + " of '" + f.name + "' is an output: it needs a variable");
                instance_ = savedInstance;
                return poison();
            }
            const Symbol ts = m_.symbols[size_t(target->sym)];
            if (ts.type != pt && !(pointLike(ts.type) && pointLike(pt))) {
                diags_.error(a.loc, "output argument " + std::to_string(i + 1) + " of '" + f.name + "' is " + typeText(valOf(target->sym)) +
                                        ", the parameter is " + typeName(pt));
                instance_ = savedInstance;
                return poison();
            }
            v = *target;
            v.name = p.name;
        } else {
            const int parr = p.type.arraySize == -1 ? args[i].arr : std::max(0, p.type.arraySize);
            Val a = convert(args[i], pt, parr, call.args[i]->loc, "argument " + std::to_string(i + 1) + " of '" + f.name + "'");
            v.sym = a.sym;
            v.readonly = true;
            v.readonlyWhy = "it is a parameter not declared output";
        }
        scope.vars[p.name] = v;
    }
    FuncCtx ctx;
    ctx.returnType = f.returnType;
    ctx.loopBase = loops_.size();
    ctx.illuminanceBase = illuminanceDepth_;
    Val result;
    result.isVoid = true;
    if (f.returnType.base != BaseType::Void) {
        ctx.result.name = f.name + "()";
        ctx.result.sym = declareLocal("$" + f.name, fromBase(f.returnType.base), 0, f.returnType.detail, f.loc, ctx.result.inferred,
                                      ctx.result.key, SymKind::Local);
        result = valOf(ctx.result.sym);
    }
    if (needsReturnFlag(*f.body)) {
        ctx.ret = declareLocal("$return", Type::Float, 0, Detail::Default, f.loc, ctx.retInferred, ctx.retKey, SymKind::Local);
        Var rv;
        rv.sym = ctx.ret, rv.name = "$return", rv.inferred = true, rv.key = ctx.retKey;
        store(rv, constFloat(0), f.loc);
    }
    inlineStack_.push_back(&f);
    scopes_.push_back(std::move(scope));
    funcs_.push_back(ctx);
    block(f.body->body, 0);
    funcs_.pop_back();
    scopes_.pop_back();
    inlineStack_.pop_back();
    instance_ = savedInstance;
    return result.isVoid ? result : valOf(result.sym);
}

// ---------------------------------------------------------------------------
// Shaders

Module Gen::shader(const ShaderDef& sd) {
    kind_ = sd.kind;
    m_.kind = kind_;
    m_.name = sd.name;
    scopes_.emplace_back();
    FuncCtx ctx;
    ctx.isShader = true;
    ctx.returnType.base = BaseType::Void;
    if (needsReturnFlag(*sd.body)) {
        ctx.ret = declareLocal("$return", Type::Float, 0, Detail::Default, sd.loc, ctx.retInferred, ctx.retKey, SymKind::Local);
    }
    for (const VarDecl& p : sd.params) {
        Type t = fromBase(p.type.base);
        int arr = p.type.arraySize;
        if (arr == -1) arr = p.init && p.init->kind == Expr::Tuple && p.init->text == "{}" ? int(p.init->args.size()) : 1;
        if (scopes_.back().vars.count(p.name)) {
            diags_.error(p.loc, "parameter '" + p.name + "' is declared twice");
            continue;
        }
        Global g;
        if (lookupGlobal(p.name, g)) diags_.error(p.loc, "parameter '" + p.name + "' has the name of a global variable");
        Var v;
        v.name = p.name;
        // Parameters are uniform unless declared varying (RSL); output parameters
        // without a rate take the rate their writes need.
        Detail detail = p.type.detail;
        if (detail == Detail::Default && !p.output) detail = Detail::Uniform;
        if (t == Type::String) detail = Detail::Uniform;
        v.sym = declareLocal(p.name, t, arr, detail, p.loc, v.inferred, v.key, SymKind::Param);
        if (t == Type::String && p.type.detail == Detail::Varying)
            diags_.error(p.loc, "varying strings are not supported: strings are uniform");
        m_.symbols[size_t(v.sym)].output = p.output;
        Param prm;
        prm.symbol = uint32_t(v.sym);
        prm.initBegin = uint32_t(m_.code.size());
        if (p.init) {
            const size_t mark = liveTemps_.size();
            Var w = v;
            w.readonly = false;
            // A default runs before the body, once per point for varying parameters.
            initialize(w, *p.init, p.loc);
            releaseTemps(mark);
        }
        prm.initEnd = uint32_t(m_.code.size());
        m_.params.push_back(prm);
        scopes_.back().vars[p.name] = v;
    }
    m_.mainBegin = uint32_t(m_.code.size());
    if (ctx.ret >= 0) {
        Var rv;
        rv.sym = ctx.ret, rv.name = "$return", rv.inferred = true, rv.key = ctx.retKey;
        store(rv, constFloat(0), sd.loc);
    }
    funcs_.push_back(ctx);
    scopes_.emplace_back();
    block(sd.body->body, 0);
    scopes_.pop_back();
    funcs_.pop_back();
    m_.mainEnd = uint32_t(m_.code.size());
    return std::move(m_);
}

// ---------------------------------------------------------------------------

std::vector<Module> generate(const Program& program, Diagnostics& diags, int optimize) {
    std::vector<Module> out;
    for (const ShaderDef& sd : program.shaders) {
        // Rates are inferred by regenerating until no variable has to become varying.
        std::set<std::string> varyingKeys;
        for (int pass = 0;; ++pass) {
            Diagnostics local;
            bool changed = false;
            Gen g(program, local, optimize, varyingKeys, changed);
            Module m;
            try {
                m = g.shader(sd);
            } catch (const CodeTooLarge&) {
                diags.error(sd.loc, "shader '" + sd.name + "' is larger than " + std::to_string(kMaxInstructions) +
                                        " instructions once its function calls are inlined");
                break;
            }
            if (changed && pass < 64) continue;
            for (const Diagnostic& d : local.all()) {
                if (d.severity == Severity::Error) diags.error(d.loc, d.message);
                else diags.warning(d.loc, d.message);
            }
            if (local.errorCount()) break;
            finish(m, optimize);
            try {
                verify(m);
            } catch (const BytecodeError& e) {
                diags.error(sd.loc, std::string("internal compiler error: ") + e.what());
                break;
            }
            out.push_back(std::move(m));
            break;
        }
    }
    return out;
}

}  // namespace inkray::sl
