// The built-in functions of the shading language (RISpec 3.2 chapter 15): argument
// checking with RSL's overloads, and the bytecode each one becomes.
#include <algorithm>
#include <cmath>
#include <map>

#include "regex_match.h"
#include "spline_basis.h"
#include "codegen_internal.h"

namespace inkray::sl {

using namespace slo;

namespace {
bool numeric(const Val& v) { return !v.isVoid && !v.arr && (v.type == Type::Float || isTriple(v.type)); }
}  // namespace

Val Gen::space(const Val& from, const Val& to, const Loc& loc) { return op(Op::SpaceMatrix, Type::Matrix, {from, to}, loc); }

// The variable an output argument names, or null (with an error).
Gen::Var* Gen::outputVar(const Expr& e, const std::string& fn, int argNo, Var& scratch) {
    if (e.kind == Expr::Ident) {
        if (Var* v = lookup(e.text, false)) return v;
        Global g;
        if (lookupGlobal(e.text, g)) {
            scratch = Var();
            scratch.sym = globalVal(g).sym;
            scratch.name = e.text;
            if (!globalInfo(g).varying) scratch.readonly = true, scratch.readonlyWhy = "it is a uniform global";
            return &scratch;
        }
    }
    diags_.error(e.loc, "argument " + std::to_string(argNo) + " of " + fn + "() is an output: it needs a variable");
    return nullptr;
}

Val Gen::call(const Expr& e, const Type* hint) {
    std::vector<Val> args;
    int channel = -1;  // texture("name"[n], ...)
    static const std::set<std::string> textureLike = {"texture", "environment", "shadow"};
    for (size_t i = 0; i < e.args.size(); ++i) {
        const Expr& a = *e.args[i];
        // The channel subscript of a texture name, a literal or a string variable
        // (`texture(mapname[1], s, t)`), not an array index.
        const bool nameSubscript =
            i == 0 && textureLike.count(e.text) && a.kind == Expr::Index &&
            (a.args[0]->kind == Expr::String ||
             (a.args[0]->kind == Expr::Ident && [&] {
                 const Val base = expr(*a.args[0], nullptr);
                 return base.type == Type::String && !base.arr;
             }()));
        if (nameSubscript) {
            args.push_back(a.args[0]->kind == Expr::String ? constString(a.args[0]->text) : expr(*a.args[0], nullptr));
            Val ch = expr(*a.args[1], nullptr);
            if (!isConst(ch) || ch.type != Type::Float) diags_.error(a.args[1]->loc, "a texture channel must be a constant number");
            else channel = int(constData(ch)[0]);
            continue;
        }
        args.push_back(expr(a, nullptr));
    }
    bool found = false;
    if (const FunctionDef* f = findFunction(e.text, args, e.loc, found)) return inlineCall(*f, e, args);
    if (found) return poison();
    Val result;
    if (channel >= 0) {
        args.push_back(constString("firstchannel"));
        args.push_back(constFloat(float(channel)));
    }
    if (builtin(e, e.text, args, hint, result)) return result;
    diags_.error(e.loc, "unknown function '" + e.text + "'");
    return poison();
}

bool Gen::builtin(const Expr& e, const std::string& name, std::vector<Val>& args, const Type* hint, Val& result) {
    const Loc& loc = e.loc;
    const size_t n = args.size();
    auto argLoc = [&](size_t i) -> const Loc& { return i < e.args.size() ? e.args[i]->loc : loc; };
    auto fail = [&](const std::string& msg) {
        diags_.error(loc, name + "(): " + msg);
        result = poison();
        return true;
    };
    auto sig = [&]() {
        std::string s;
        for (size_t i = 0; i < n; ++i) s += (i ? ", " : "") + typeText(args[i]);
        return s;
    };
    auto badArgs = [&]() { return fail("no version takes (" + sig() + ")"); };
    auto F = [&](size_t i) { return convert(args[i], Type::Float, 0, argLoc(i), name + "() argument " + std::to_string(i + 1)); };
    auto T = [&](size_t i, Type t) { return convert(args[i], t, 0, argLoc(i), name + "() argument " + std::to_string(i + 1)); };
    auto S = [&](size_t i) {
        if (args[i].type != Type::String || args[i].arr) {
            diags_.error(argLoc(i), name + "() argument " + std::to_string(i + 1) + " must be a string");
            return constString("");
        }
        return args[i];
    };
    auto numType = [&](size_t from, Type& t) {
        t = Type::Float;
        for (size_t i = from; i < n; ++i) {
            if (!numeric(args[i])) return false;
            Val acc;
            acc.type = t;
            acc.flex = t == Type::Float;
            if (!arithType(acc, args[i], "+", t)) return false;
        }
        return true;
    };
    auto resultTriple = [&](Type dflt) { return hint && (isTriple(*hint) || *hint == Type::Float) ? *hint : dflt; };

    // ---- elementwise math
    static const std::map<std::string, Op> unary = {
        {"radians", Op::Radians}, {"degrees", Op::Degrees}, {"sin", Op::Sin},   {"cos", Op::Cos},
        {"tan", Op::Tan},         {"asin", Op::Asin},       {"acos", Op::Acos}, {"exp", Op::Exp},
        {"sqrt", Op::Sqrt},       {"inversesqrt", Op::InvSqrt}, {"abs", Op::Abs}, {"sign", Op::Sign},
        {"floor", Op::Floor},     {"ceil", Op::Ceil},       {"round", Op::Round}};
    if (auto it = unary.find(name); it != unary.end()) {
        if (n != 1 || !numeric(args[0])) return badArgs();
        result = op(it->second, args[0].type, {args[0]}, loc);
        return true;
    }
    if (name == "log" || name == "atan") {
        if (n == 1 && numeric(args[0])) {
            result = op(name == "log" ? Op::Log : Op::Atan, args[0].type, {args[0]}, loc);
            return true;
        }
        Type t;
        if (n != 2 || !numType(0, t)) return badArgs();
        result = op(name == "log" ? Op::LogBase : Op::Atan2, t, {args[0], args[1]}, loc);
        return true;
    }
    static const std::map<std::string, Op> binaryOps = {
        {"pow", Op::Pow}, {"mod", Op::Mod}, {"step", Op::Step}, {"min", Op::Min}, {"max", Op::Max}};
    if (auto it = binaryOps.find(name); it != binaryOps.end()) {
        Type t;
        const bool nary = it->second == Op::Min || it->second == Op::Max;
        if ((nary ? n < 2 : n != 2) || !numType(0, t)) return badArgs();
        Val acc = convert(args[0], t, 0, argLoc(0), name + "()");
        for (size_t i = 1; i < n; ++i) acc = op(it->second, t, {acc, args[i]}, loc);
        result = acc;
        return true;
    }
    if (name == "clamp" || name == "mix" || name == "smoothstep") {
        Type t;
        if (n != 3 || !numType(0, t)) return badArgs();
        if (name == "mix" && args[2].type != Type::Float && !numType(0, t)) return badArgs();
        result = op(name == "clamp" ? Op::Clamp : name == "mix" ? Op::Mix : Op::Smoothstep, t, {args[0], args[1], args[2]}, loc);
        return true;
    }
    if (name == "filterstep") {
        if (n < 2) return badArgs();
        Val edge = F(0), x = F(1);
        size_t i = 2;
        Val width;
        if (n > 2 && args[2].type == Type::Float) {
            width = op(Op::Abs, Type::Float, {op(Op::Sub, Type::Float, {F(2), x}, loc)}, loc);
            i = 3;
        } else {
            width = op(Op::FilterWidth, Type::Float, {x}, loc);
        }
        for (; i + 1 < n + 1 && i < n; i += 2) {
            if (args[i].type != Type::String || !isConst(args[i])) return fail("expected a parameter name string");
            const std::string& p = constStringOf(args[i]);
            if (i + 1 >= n) return fail("parameter \"" + p + "\" has no value");
            if (p == "width") width = op(Op::Mul, Type::Float, {width, F(i + 1)}, loc);
            else if (p != "filter") diags_.warning(argLoc(i), "filterstep(): parameter \"" + p + "\" is ignored");
        }
        result = op(Op::Filterstep, Type::Float, {edge, x, width}, loc);
        return true;
    }
    if (name == "spline") {
        // spline([basis,] t, v0, v1, ...) or spline([basis,] t, values[]).
        size_t first = 0;
        slo::SplineBasis basis = slo::SplineBasis::CatmullRom;
        std::string basisName = "catmull-rom";
        if (n && args[0].type == Type::String) {
            if (!isConst(args[0])) return fail("the basis must be a constant string");
            basisName = constStringOf(args[0]);
            if (!slo::splineBasisByName(basisName, basis))
                return fail("unknown basis \"" + basisName +
                            "\" (catmull-rom, bezier, bspline, hermite, power, linear or constant)");
            first = 1;
        }
        if (n < first + 2) return badArgs();
        Val t = F(first);
        std::vector<Val> vals{constFloat(float(int(basis))), t};
        Type rt;
        size_t count = 0;
        if (n == first + 2 && args[first + 1].arr) {
            count = size_t(args[first + 1].arr);
            rt = args[first + 1].type;
            if (!(rt == Type::Float || isTriple(rt))) return badArgs();
            vals.push_back(args[first + 1]);
        } else {
            count = n - first - 1;
            if (!numType(first + 1, rt)) return badArgs();
            for (size_t i = first + 1; i < n; ++i) vals.push_back(convert(args[i], rt, 0, argLoc(i), "spline value"));
        }
        const int step = slo::splineBasisStep(basis);
        if (count < 4 || (count - 4) % size_t(step) != 0)
            return fail("the " + basisName + " basis needs " +
                        (step == 1 ? std::string("at least 4 values") : std::to_string(step) + "k + 4 values") + " (got " +
                        std::to_string(count) + ")");
        result = op(Op::Spline, rt, vals, loc);
        return true;
    }

    // ---- geometry
    auto triples = [&](size_t count) {
        if (n != count) return false;
        for (size_t i = 0; i < n; ++i)
            if (!isTriple(args[i].type) || args[i].arr) return false;
        return true;
    };
    if (name == "length") {
        if (!triples(1)) return badArgs();
        result = op(Op::Length, Type::Float, {args[0]}, loc);
        return true;
    }
    if (name == "normalize") {
        if (!triples(1)) return badArgs();
        result = op(Op::Normalize, args[0].type == Type::Normal ? Type::Normal : Type::Vector, {args[0]}, loc);
        return true;
    }
    if (name == "distance") {
        if (!triples(2)) return badArgs();
        result = op(Op::Distance, Type::Float, {args[0], args[1]}, loc);
        return true;
    }
    if (name == "ptlined") {
        if (!triples(3)) return badArgs();
        // Distance from q to the segment p1-p2.
        Val d = op(Op::Sub, Type::Vector, {args[1], args[0]}, loc);
        Val w = op(Op::Sub, Type::Vector, {args[2], args[0]}, loc);
        Val dd = op(Op::Dot, Type::Float, {d, d}, loc);
        Val t = op(Op::Clamp, Type::Float, {op(Op::Div, Type::Float, {op(Op::Dot, Type::Float, {w, d}, loc), dd}, loc), constFloat(0), constFloat(1)}, loc);
        Val pt = op(Op::Add, Type::Point, {args[0], op(Op::Mul, Type::Vector, {d, t}, loc)}, loc);
        result = op(Op::Distance, Type::Float, {pt, args[2]}, loc);
        return true;
    }
    if (name == "dot" || name == "cross") {
        if (!triples(2)) return badArgs();
        result = name == "dot" ? op(Op::Dot, Type::Float, {args[0], args[1]}, loc) : op(Op::Cross, Type::Vector, {args[0], args[1]}, loc);
        return true;
    }
    if (name == "faceforward") {
        if (!triples(2) && !triples(3)) return badArgs();
        Val nref = n == 3 ? args[2] : globalVal(Global::Ng);
        result = op(Op::Faceforward, args[0].type == Type::Normal ? Type::Normal : Type::Vector, {args[0], args[1], nref}, loc);
        return true;
    }
    if (name == "reflect") {
        if (!triples(2)) return badArgs();
        result = op(Op::Reflect, Type::Vector, {args[0], args[1]}, loc);
        return true;
    }
    if (name == "refract") {
        if (n != 3 || !isTriple(args[0].type) || !isTriple(args[1].type)) return badArgs();
        result = op(Op::Refract, Type::Vector, {args[0], args[1], F(2)}, loc);
        return true;
    }
    if (name == "fresnel") {
        if ((n != 5 && n != 7) || !isTriple(args[0].type) || !isTriple(args[1].type)) return badArgs();
        Val eta = F(2);
        Val kr = temp(Type::Float, 0, true), kt = temp(Type::Float, 0, true);
        Val r = temp(Type::Vector, 0, true), t = temp(Type::Vector, 0, true);
        emit(Op::Fresnel, {uint32_t(kr.sym), uint32_t(kt.sym), uint32_t(r.sym), uint32_t(t.sym), uint32_t(args[0].sym),
                           uint32_t(args[1].sym), uint32_t(eta.sym)},
             loc);
        const Val outs[4] = {kr, kt, r, t};
        for (size_t i = 3; i < n; ++i) {
            Var scratch;
            if (Var* v = outputVar(*e.args[i], name, int(i + 1), scratch)) store(*v, outs[i - 3], e.args[i]->loc);
        }
        result.isVoid = true;
        return true;
    }
    if (name == "transform" || name == "vtransform" || name == "ntransform") {
        if (n < 2 || n > 3) return badArgs();
        Val p = args[n - 1];
        if (!isTriple(p.type) || p.arr) return badArgs();
        Op x = name == "vtransform" ? Op::XformVector : name == "ntransform" ? Op::XformNormal
               : p.type == Type::Vector ? Op::XformVector : p.type == Type::Normal ? Op::XformNormal : Op::XformPoint;
        Type rt = x == Op::XformPoint ? Type::Point : x == Op::XformVector ? Type::Vector : Type::Normal;
        Val m;
        if (n == 2 && args[0].type == Type::String) m = space(constString("current"), args[0], loc);
        else if (n == 2 && args[0].type == Type::Matrix) m = args[0];
        else if (n == 3 && args[0].type == Type::String && args[1].type == Type::String) m = space(args[0], args[1], loc);
        else if (n == 3 && args[0].type == Type::String && args[1].type == Type::Matrix)
            m = op(Op::MatMul, Type::Matrix, {space(args[0], constString("current"), loc), args[1]}, loc);
        else return badArgs();
        result = op(x, rt, {m, p}, loc);
        return true;
    }
    if (name == "ctransform") {
        if (n == 2 && args[0].type == Type::String && isTriple(args[1].type)) {
            result = op(Op::CTransform, Type::Color, {constString("rgb"), args[0], T(1, Type::Color)}, loc);
            return true;
        }
        if (n == 3 && args[0].type == Type::String && args[1].type == Type::String && isTriple(args[2].type)) {
            result = op(Op::CTransform, Type::Color, {args[0], args[1], T(2, Type::Color)}, loc);
            return true;
        }
        return badArgs();
    }
    if (name == "xcomp" || name == "ycomp" || name == "zcomp") {
        if (!triples(1)) return badArgs();
        result = op(Op::Comp, Type::Float, {args[0], constFloat(float(name[0] - 'x'))}, loc);
        return true;
    }
    if (name == "comp") {
        if (n == 2 && isTriple(args[0].type) && !args[0].arr) {
            result = op(Op::Comp, Type::Float, {args[0], F(1)}, loc);
            return true;
        }
        if (n == 3 && args[0].type == Type::Matrix && !args[0].arr) {
            result = op(Op::MComp, Type::Float, {args[0], F(1), F(2)}, loc);
            return true;
        }
        return badArgs();
    }
    if (name == "setxcomp" || name == "setycomp" || name == "setzcomp" || name == "setcomp") {
        const bool named = name != "setcomp";
        if (n < 2) return badArgs();
        Var scratch;
        Var* v = outputVar(*e.args[0], name, 1, scratch);
        if (!v) return result = poison(), true;
        const Symbol s = m_.symbols[size_t(v->sym)];
        if (s.type == Type::Matrix && !named && n == 4) {
            Val r = F(1), c = F(2), x = F(3);
            if (!checkWrite(*v, r.varying || c.varying || x.varying, loc)) return result = poison(), true;
            emit(Op::MSetComp, {uint32_t(v->sym), uint32_t(r.sym), uint32_t(c.sym), uint32_t(x.sym)}, loc);
        } else if (isTriple(s.type) && !s.arrayLen && n == (named ? 2u : 3u)) {
            Val idx = named ? constFloat(float(name[3] - 'x')) : F(1);
            Val x = F(named ? 1 : 2);
            if (!checkWrite(*v, idx.varying || x.varying, loc)) return result = poison(), true;
            emit(Op::SetComp, {uint32_t(v->sym), uint32_t(idx.sym), uint32_t(x.sym)}, loc);
        } else {
            return badArgs();
        }
        result.isVoid = true;
        return true;
    }
    if (name == "determinant") {
        if (n != 1 || args[0].type != Type::Matrix || args[0].arr) return badArgs();
        result = op(Op::Determinant, Type::Float, {args[0]}, loc);
        return true;
    }
    if (name == "translate" || name == "scale") {
        if (n != 2 || args[0].type != Type::Matrix || !isTriple(args[1].type)) return badArgs();
        result = op(name == "translate" ? Op::Translate : Op::Scale, Type::Matrix, {args[0], args[1]}, loc);
        return true;
    }
    if (name == "rotate") {
        if (n != 3 || args[0].type != Type::Matrix || !isTriple(args[2].type)) return badArgs();
        result = op(Op::Rotate, Type::Matrix, {args[0], F(1), args[2]}, loc);
        return true;
    }
    if (name == "area" || name == "depth" || name == "calculatenormal") {
        if (!triples(1)) return badArgs();
        if (name == "calculatenormal") result = op(Op::CalcNormal, Type::Normal, {args[0]}, loc);
        else result = op(name == "area" ? Op::Area : Op::Depth, Type::Float, {args[0]}, loc);
        return true;
    }
    if (name == "Du" || name == "Dv") {
        if (n != 1 || !numeric(args[0])) return badArgs();
        Type t = args[0].type == Type::Point ? Type::Vector : args[0].type;
        result = op(name == "Du" ? Op::Du : Op::Dv, t, {args[0]}, loc);
        return true;
    }
    if (name == "Deriv") {
        if (n != 2 || !numeric(args[0])) return badArgs();
        Type t = args[0].type == Type::Point ? Type::Vector : args[0].type;
        result = op(Op::Deriv, t, {args[0], F(1)}, loc);
        return true;
    }
    if (name == "filterwidth") {
        if (n != 1 || !numeric(args[0])) return badArgs();
        result = op(Op::FilterWidth, Type::Float, {args[0]}, loc);
        return true;
    }

    // ---- noise
    if (name == "noise" || name == "cellnoise" || name == "pnoise") {
        const bool periodic = name == "pnoise";
        const size_t inputs = periodic ? n / 2 : n;
        if (n == 0 || (periodic && n % 2) || inputs > 2) return badArgs();
        std::vector<Val> in;
        for (size_t i = 0; i < inputs; ++i) {
            if (!numeric(args[i])) return badArgs();
            if (i == 1 && args[i].type != Type::Float) return badArgs();
            in.push_back(args[i]);
        }
        if (periodic)
            for (size_t i = 0; i < inputs; ++i) in.push_back(convert(args[inputs + i], args[i].type, 0, argLoc(inputs + i), "pnoise period"));
        Type rt = resultTriple(Type::Float);
        if (rt == Type::Point && hint && *hint != Type::Point) rt = *hint;
        result = op(name == "noise" ? Op::Noise : name == "pnoise" ? Op::PNoise : Op::CellNoise, rt, in, loc);
        return true;
    }
    if (name == "random") {
        if (n) return badArgs();
        // Uniform where its value goes to a uniform variable: one value per object.
        Val d = temp(resultTriple(Type::Float), 0, uniformTarget_ == 0);
        emit(Op::Random, {uint32_t(d.sym)}, loc);
        result = d;
        return true;
    }

    // ---- lighting and ray tracing
    if (name == "ambient") {
        if (n) return badArgs();
        Val d = temp(Type::Color, 0, true);
        emit(Op::Ambient, {uint32_t(d.sym)}, loc);
        result = d;
        return true;
    }
    if (name == "diffuse") {
        if (!triples(1)) return badArgs();
        result = op(Op::Diffuse, Type::Color, {args[0]}, loc);
        return true;
    }
    if (name == "specular" || name == "phong") {
        // A float where a direction goes is promoted to (f, f, f), as RSL promotes it.
        if (n != 3 || args[0].arr || args[1].arr) return badArgs();
        const Val a = args[0].type == Type::Float ? T(0, Type::Vector) : args[0];
        const Val b = args[1].type == Type::Float ? T(1, Type::Vector) : args[1];
        if (!isTriple(a.type) || !isTriple(b.type)) return badArgs();
        result = op(name == "specular" ? Op::Specular : Op::Phong, Type::Color, {a, b, F(2)}, loc);
        return true;
    }
    if (name == "specularbrdf") {
        if (n != 4 || !isTriple(args[0].type) || !isTriple(args[1].type) || !isTriple(args[2].type)) return badArgs();
        result = op(Op::SpecularBrdf, Type::Color, {args[0], args[1], args[2], F(3)}, loc);
        return true;
    }
    if (name == "trace") {
        if (n < 2 || !isTriple(args[0].type) || !isTriple(args[1].type)) return badArgs();
        if (n > 2) diags_.warning(argLoc(2), "trace(): optional parameters are ignored");
        result = op(Op::Trace, Type::Color, {args[0], args[1]}, loc);
        return true;
    }
    // Pixie's visibility(p1, p2) is the light that gets from p1 to p2: transmission.
    if (name == "transmission" || name == "visibility") {
        if (n < 2 || !isTriple(args[0].type) || !isTriple(args[1].type)) return badArgs();
        if (n > 2) diags_.warning(argLoc(2), name + "(): optional parameters are ignored");
        result = op(Op::Transmission, Type::Color, {args[0], args[1]}, loc);
        return true;
    }
    static const std::set<std::string> textureParams = {"blur", "width", "swidth", "twidth", "fill", "filter",
                                                        "firstchannel", "samples", "bias"};
    auto paramPairs = [&](size_t from, std::vector<Val>& out, const std::set<std::string>* knownNames = nullptr) {
        const std::set<std::string>& known = knownNames ? *knownNames : textureParams;
        for (size_t i = from; i < n; i += 2) {
            if (args[i].type != Type::String || !isConst(args[i])) {
                diags_.error(argLoc(i), name + "(): expected a parameter name string, got " + typeText(args[i]));
                return false;
            }
            if (i + 1 >= n) {
                diags_.error(argLoc(i), name + "(): parameter \"" + constStringOf(args[i]) + "\" has no value");
                return false;
            }
            if (!known.count(constStringOf(args[i])))
                diags_.warning(argLoc(i), name + "(): parameter \"" + constStringOf(args[i]) + "\" is ignored");
            out.push_back(args[i]);
            out.push_back(args[i + 1].type == Type::String ? args[i + 1] : F(i + 1));
        }
        return true;
    };
    if (name == "texture") {
        if (n == 0) return badArgs();
        Val file = S(0);
        std::vector<Val> ops{file};
        size_t from = 1;
        if (n >= 3 && args[1].type == Type::Float && args[2].type == Type::Float) {
            if (n >= 9 && args[3].type == Type::Float) {
                // Four corners: their centre.
                Val s = F(1), t = F(2);
                for (int k = 1; k < 4; ++k) s = op(Op::Add, Type::Float, {s, F(1 + 2 * size_t(k))}, loc), t = op(Op::Add, Type::Float, {t, F(2 + 2 * size_t(k))}, loc);
                ops.push_back(op(Op::Mul, Type::Float, {s, constFloat(0.25f)}, loc));
                ops.push_back(op(Op::Mul, Type::Float, {t, constFloat(0.25f)}, loc));
                from = 9;
            } else {
                ops.push_back(F(1)), ops.push_back(F(2));
                from = 3;
            }
        } else {
            ops.push_back(globalVal(Global::s));
            ops.push_back(globalVal(Global::t));
        }
        if (!paramPairs(from, ops)) return result = poison(), true;
        Type rt = hint && *hint == Type::Float ? Type::Float : Type::Color;
        result = op(Op::Texture, rt, ops, loc);
        return true;
    }
    if (name == "environment") {
        if (n < 2 || !isTriple(args[1].type)) return badArgs();
        std::vector<Val> ops{S(0), args[1]};
        if (!paramPairs(2, ops)) return result = poison(), true;
        result = op(Op::Environment, hint && *hint == Type::Float ? Type::Float : Type::Color, ops, loc);
        return true;
    }
    if (name == "shadow") {
        if (n < 2 || !isTriple(args[1].type)) return badArgs();
        std::vector<Val> ops{S(0), args[1]};
        if (!paramPairs(2, ops)) return result = poison(), true;
        result = op(Op::Shadow, Type::Float, ops, loc);
        return true;
    }
    if (name == "occlusion" || name == "indirectdiffuse") {
        // occlusion(P, N, samples, ...) and indirectdiffuse(P, N, samples, ...), ray
        // traced. The older occlusion(mapname, P, N, samples, ...) form (Aqsis, PRMan
        // 12) is read too: the map is not needed, the rays answer the same question.
        size_t at = 0;
        if (name == "occlusion" && n >= 1 && args[0].type == Type::String && !args[0].arr) {
            diags_.warning(argLoc(0), "occlusion(): the map name is ignored: occlusion is ray traced");
            at = 1;
        }
        if (n < at + 2 || !isTriple(args[at].type) || !isTriple(args[at + 1].type) || args[at].arr || args[at + 1].arr)
            return badArgs();
        std::vector<Val> ops{args[at], args[at + 1]};
        size_t from = at + 2;
        if (from < n && args[from].type != Type::String) ops.push_back(F(from++));
        else ops.push_back(constFloat(0));  // 0: the default count
        static const std::set<std::string> known = {"maxdist", "coneangle", "bias", "hitsides", "adaptive",
                                                    "minsamples", "distribution", "samples", "environmentmap"};
        if (!paramPairs(from, ops, &known)) return result = poison(), true;
        for (size_t i = from; i + 1 < n; i += 2) {
            const std::string p = constStringOf(args[i]);
            if ((p != "hitsides" && p != "distribution") || !isConst(args[i + 1])) continue;
            if (args[i + 1].type != Type::String) return fail("\"" + p + "\" takes a string");
            const std::string v = constStringOf(args[i + 1]);
            if (p == "hitsides" && v != "front" && v != "back" && v != "both")
                return fail("\"hitsides\" is \"front\", \"back\" or \"both\", not \"" + v + "\"");
            if (p == "distribution" && v != "cosine" && v != "uniform")
                return fail("\"distribution\" is \"cosine\" or \"uniform\", not \"" + v + "\"");
        }
        result = op(name == "occlusion" ? Op::Occlusion : Op::IndirectDiffuse,
                    name == "occlusion" ? Type::Float : Type::Color, ops, loc);
        return true;
    }

    // ---- strings
    if (name == "match") {
        // match(pattern, subject): a POSIX extended regular expression found anywhere
        // in the subject (RSL's regex(3) semantics). A constant pattern is checked here.
        if (n != 2 || args[0].type != Type::String || args[1].type != Type::String || args[0].arr || args[1].arr)
            return badArgs();
        if (isConst(args[0])) {
            std::string why;
            if (!slo::checkRegex(constStringOf(args[0]), why)) return fail(why);
        }
        result = op(Op::Match, Type::Float, {S(0), S(1)}, loc);
        return true;
    }
    if (name == "concat") {
        if (n < 1) return badArgs();
        std::vector<Val> ops;
        for (size_t i = 0; i < n; ++i) ops.push_back(S(i));
        result = op(Op::Concat, Type::String, ops, loc);
        return true;
    }
    if (name == "format" || name == "printf") {
        if (n < 1 || args[0].type != Type::String) return fail("the first argument is the format string");
        for (size_t i = 1; i < n; ++i) {
            if (args[i].isVoid) return badArgs();
            if (name == "format" && args[i].varying) return fail("format() of varying values is not supported (strings are uniform)");
        }
        if (name == "format") {
            result = op(Op::Format, Type::String, args, loc);
            result.varying = false;
        } else {
            std::vector<uint32_t> ops;
            for (auto& a : args) ops.push_back(uint32_t(a.sym));
            emit(Op::Printf, ops, loc);
            result.isVoid = true;
        }
        return true;
    }

    // ---- message passing
    static const std::map<std::string, Op> messages = {{"attribute", Op::Attribute}, {"option", Op::Option},
                                                       {"rendererinfo", Op::RendererInfo}, {"lightsource", Op::LightSource},
                                                       {"surface", Op::SurfaceParam}};
    if (auto it = messages.find(name); it != messages.end()) {
        if (n != 2 || args[0].type != Type::String) return badArgs();
        if (it->second == Op::LightSource && illuminanceDepth_ == 0)
            return fail("lightsource() reads the current light: use it inside illuminance");
        if (it->second == Op::SurfaceParam && kind_ != slo::ShaderKind::Light) return fail("surface() is for light shaders");
        Var scratch;
        Var* v = outputVar(*e.args[1], name, 2, scratch);
        if (!v) return result = poison(), true;
        // The object's number differs between the primitives of one attribute set.
        const bool objectNumber = it->second == Op::Attribute && isConst(args[0]) && constStringOf(args[0]) == "identifier:id";
        const bool perPoint = it->second == Op::LightSource || it->second == Op::SurfaceParam || objectNumber;
        if (!checkWrite(*v, perPoint, loc)) return result = poison(), true;
        Val found = temp(Type::Float, 0, perPoint || varyingControl_ > 0);
        emit(it->second, {uint32_t(found.sym), uint32_t(args[0].sym), uint32_t(v->sym)}, loc);
        result = found;
        return true;
    }
    if (name == "arraylength") {
        if (n != 1 || !args[0].arr) return fail("needs an array");
        result = constFloat(float(args[0].arr));
        return true;
    }
    if (name == "gather") {
        // Only the gather statement calls it (parser.cpp): (category, P, dir, angle,
        // sample number, name/value pairs...).
        if (e.space != "gather-statement") return fail("a loop statement, not a function: gather (category, P, dir, angle, samples, ...) statement [else statement]");
        if (n < 5 || args[0].type != Type::String || !isTriple(args[1].type) || !isTriple(args[2].type)) return badArgs();
        if (!isConst(args[0]) || (constStringOf(args[0]) != "illuminance" && constStringOf(args[0]) != "samplepattern")) {
            diags_.error(argLoc(0), "gather(): the category must be \"illuminance\" or \"samplepattern\"");
            return result = poison(), true;
        }
        const bool traced = constStringOf(args[0]) == "illuminance";
        // Outputs (the hit's values, written where the ray hit) and options.
        static const std::map<std::string, bool> outputs = {  // name -> is a triple
            {"surface:Ci", true}, {"surface:Oi", true}, {"ray:length", false}, {"ray:direction", true},
            {"ray:origin", true}, {"primitive:P", true}, {"primitive:N", true}, {"primitive:Ng", true}};
        static const std::set<std::string> options = {"maxdist", "bias", "distribution", "samplebase", "label", "subset"};
        std::vector<Val> ops{args[0], T(1, Type::Point), T(2, Type::Vector), F(3), F(4), constFloat(0)};
        std::vector<std::pair<std::string, size_t>> wanted;  // output name, argument index
        bool shade = false;
        for (size_t i = 5; i < n; i += 2) {
            if (args[i].type != Type::String || !isConst(args[i])) {
                diags_.error(argLoc(i), "gather(): expected a parameter name string, got " + typeText(args[i]));
                return result = poison(), true;
            }
            const std::string key = constStringOf(args[i]);
            if (i + 1 >= n) {
                diags_.error(argLoc(i), "gather(): parameter \"" + key + "\" has no value");
                return result = poison(), true;
            }
            if (outputs.count(key)) {
                if (!traced && key != "ray:direction" && key != "ray:origin") {
                    diags_.error(argLoc(i), "gather(): \"samplepattern\" traces no rays, so \"" + key + "\" has no value; only ray:direction and ray:origin");
                    return result = poison(), true;
                }
                wanted.push_back({key, i + 1});
                shade |= key == "surface:Ci" || key == "surface:Oi";
                continue;
            }
            if (!options.count(key)) {
                diags_.error(argLoc(i), "gather(): unknown parameter \"" + key +
                                            "\" (outputs: surface:Ci, surface:Oi, ray:length, ray:direction, ray:origin, "
                                            "primitive:P, primitive:N, primitive:Ng; options: maxdist, bias, distribution)");
                return result = poison(), true;
            }
            if (key == "samplebase" || key == "label" || key == "subset") {
                diags_.warning(argLoc(i), "gather(): parameter \"" + key + "\" is ignored");
                continue;
            }
            if (key == "distribution" && args[i + 1].type != Type::String) {
                diags_.error(argLoc(i + 1), "gather(): \"distribution\" is a string (\"cosine\" or \"uniform\")");
                return result = poison(), true;
            }
            ops.push_back(args[i]);
            ops.push_back(args[i + 1].type == Type::String ? args[i + 1] : F(i + 1));
        }
        ops[5] = constFloat(shade ? 1 : 0);
        Val hit = temp(Type::Float, 0, true);
        std::vector<uint32_t> words{uint32_t(hit.sym)};
        for (const Val& v : ops) words.push_back(uint32_t(v.sym));
        emit(Op::Gather, words, loc);
        for (const auto& [key, at] : wanted) {
            Var scratch;
            Var* v = outputVar(*e.args[at], name, int(at + 1), scratch);
            if (!v) return result = poison(), true;
            const slo::Symbol& sym = m_.symbols[size_t(v->sym)];
            if (sym.arrayLen || (outputs.at(key) ? !isTriple(sym.type) : sym.type != Type::Float)) {
                diags_.error(argLoc(at), "gather(): \"" + key + "\" is " + (outputs.at(key) ? "a triple" : "a float") +
                                             ", not " + typeText(Val{v->sym, sym.type, int(sym.arrayLen)}));
                return result = poison(), true;
            }
            if (!checkWrite(*v, true, argLoc(at))) return result = poison(), true;
            emit(Op::GatherOutput, {uint32_t(constString(key).sym), uint32_t(v->sym)}, loc);
        }
        result = hit;
        return true;
    }
    static const std::set<std::string> unsupported = {"displacement", "atmosphere", "incident", "opposite", "bake",
                                                       "photonmap", "textureinfo",
                                                       "rayinfo", "caustic", "subsurface"};
    if (unsupported.count(name)) return fail("not supported by inkray");
    return false;
}

}  // namespace inkray::sl
