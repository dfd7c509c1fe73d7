#include "ast.h"

#include <cstdio>
#include <sstream>

namespace inkray::sl {

const char* baseTypeName(BaseType t) {
    switch (t) {
        case BaseType::Void: return "void";
        case BaseType::Float: return "float";
        case BaseType::String: return "string";
        case BaseType::Color: return "color";
        case BaseType::Point: return "point";
        case BaseType::Vector: return "vector";
        case BaseType::Normal: return "normal";
        case BaseType::Matrix: return "matrix";
    }
    return "?";
}

namespace {

std::string typeText(const TypeSpec& t) {
    std::string s = t.detail == Detail::Uniform ? "uniform " : t.detail == Detail::Varying ? "varying " : "";
    s += baseTypeName(t.base);
    if (t.arraySize > 0) s += "[" + std::to_string(t.arraySize) + "]";
    if (t.arraySize < 0) s += "[]";
    return s;
}

std::string expr(const Expr* e) {
    if (!e) return "";
    auto list = [&](size_t from = 0) {
        std::string s;
        for (size_t i = from; i < e->args.size(); ++i) s += (i > from ? ", " : "") + expr(e->args[i].get());
        return s;
    };
    switch (e->kind) {
        case Expr::Number: {
            char b[32];
            std::snprintf(b, sizeof b, "%g", e->number);
            return b;
        }
        case Expr::String: return "\"" + e->text + "\"";
        case Expr::Ident: return e->text;
        case Expr::Index: return expr(e->args[0].get()) + "[" + expr(e->args[1].get()) + "]";
        case Expr::Call: return e->text + "(" + list() + ")";
        case Expr::Unary: return "(" + e->text + expr(e->args[0].get()) + ")";
        case Expr::Binary:
        case Expr::Assign: return "(" + expr(e->args[0].get()) + " " + e->text + " " + expr(e->args[1].get()) + ")";
        case Expr::Ternary:
            return "(" + expr(e->args[0].get()) + " ? " + expr(e->args[1].get()) + " : " + expr(e->args[2].get()) + ")";
        case Expr::Tuple: return e->text == "{}" ? "{" + list() + "}" : "(" + list() + ")";
        case Expr::Cast:
            return std::string(baseTypeName(e->castType)) + (e->space.empty() ? "" : " \"" + e->space + "\"") + " " +
                   expr(e->args[0].get());
        case Expr::Increment: return e->prefix ? e->text + expr(e->args[0].get()) : expr(e->args[0].get()) + e->text;
    }
    return "?";
}

void params(std::ostringstream& o, const std::vector<VarDecl>& ps) {
    for (size_t i = 0; i < ps.size(); ++i) {
        const VarDecl& p = ps[i];
        o << (i ? "; " : "") << (p.output ? "output " : "") << typeText(p.type) << " " << p.name;
        if (p.init) o << " = " << expr(p.init.get());
    }
}

void stmt(std::ostringstream& o, const Stmt* s, int depth);

void function(std::ostringstream& o, const FunctionDef& f, int depth) {
    o << std::string(size_t(depth) * 2, ' ') << "function " << typeText(f.returnType) << " " << f.name << "(";
    params(o, f.params);
    o << ")\n";
    stmt(o, f.body.get(), depth + 1);
}

void stmt(std::ostringstream& o, const Stmt* s, int depth) {
    if (!s) return;
    std::string pad(size_t(depth) * 2, ' ');
    auto exprs = [&] {
        std::string r;
        for (size_t i = 0; i < s->exprs.size(); ++i) r += (i ? "; " : "") + expr(s->exprs[i].get());
        return r;
    };
    switch (s->kind) {
        case Stmt::Block:
            o << pad << "{\n";
            for (auto& b : s->body) stmt(o, b.get(), depth + 1);
            o << pad << "}\n";
            return;
        case Stmt::Decl:
            for (const VarDecl& v : s->decls)
                o << pad << "decl " << (v.isExtern ? "extern " : "") << typeText(v.type) << " " << v.name
                  << (v.init ? " = " + expr(v.init.get()) : "") << "\n";
            return;
        case Stmt::ExprStmt: o << pad << exprs() << "\n"; return;
        case Stmt::If:
            o << pad << "if " << exprs() << "\n";
            stmt(o, s->body[0].get(), depth + 1);
            if (s->body.size() > 1) {
                o << pad << "else\n";
                stmt(o, s->body[1].get(), depth + 1);
            }
            return;
        case Stmt::While: o << pad << "while " << exprs() << "\n"; break;
        case Stmt::For: o << pad << "for " << exprs() << "\n"; break;
        case Stmt::Illuminance: o << pad << "illuminance " << exprs() << "\n"; break;
        case Stmt::Illuminate: o << pad << "illuminate " << exprs() << "\n"; break;
        case Stmt::Solar: o << pad << "solar " << exprs() << "\n"; break;
        case Stmt::Break: o << pad << "break " << s->levels << "\n"; return;
        case Stmt::Continue: o << pad << "continue " << s->levels << "\n"; return;
        case Stmt::Return: o << pad << "return " << exprs() << "\n"; return;
        case Stmt::Function: function(o, *s->function, depth); return;
        case Stmt::Empty: o << pad << ";\n"; return;
    }
    stmt(o, s->body[0].get(), depth + 1);
}

}  // namespace

std::string dump(const Program& p) {
    std::ostringstream o;
    for (auto& f : p.functions) function(o, *f, 0);
    for (const ShaderDef& s : p.shaders) {
        o << shaderKindName(s.kind) << " " << s.name << "(";
        params(o, s.params);
        o << ")\n";
        stmt(o, s.body.get(), 1);
    }
    return o.str();
}

}  // namespace inkray::sl
