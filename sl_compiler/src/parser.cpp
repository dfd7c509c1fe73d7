#include "parser.h"

#include <cmath>
#include <map>
#include <string>

#include "bytecode.h"

namespace inkray::sl {

namespace {

struct SyntaxError {};  // thrown to unwind to the recovery point

class Parser {
public:
    Parser(const std::vector<Token>& t, Diagnostics& d) : t_(t), d_(d) {
        end_.kind = Tok::End;
        end_.loc = t.empty() ? Loc{} : t.back().loc;
    }

    bool caretIsPower = false;

    Program program() {
        Program p;
        while (!atEnd()) {
            size_t before = pos_;
            try {
                definition(p);
            } catch (const SyntaxError&) {
                recoverTopLevel();
            }
            if (pos_ == before) ++pos_;  // always make progress
        }
        return p;
    }

private:
    // ---- tokens
    const Token& peek(size_t k = 0) const { return pos_ + k < t_.size() ? t_[pos_ + k] : end_; }
    bool atEnd() const { return pos_ >= t_.size(); }
    const Token& next() {
        const Token& t = peek();
        if (!atEnd()) ++pos_;
        return t;
    }
    bool accept(const char* p) {
        if (peek().is(p)) {
            ++pos_;
            return true;
        }
        return false;
    }
    bool acceptIdent(const char* s) {
        if (peek().isIdent(s)) {
            ++pos_;
            return true;
        }
        return false;
    }
    [[noreturn]] void fail(const Token& at, const std::string& m) {
        d_.error(at.loc, m);
        throw SyntaxError{};
    }
    [[noreturn]] void failAt(const Loc& at, const std::string& m) {
        d_.error(at, m);
        throw SyntaxError{};
    }

    // Nesting caps: the parser and every later pass recurse over the tree, so a
    // hostile `((((...` or a 100 000-term chain must end in an error, not overflow
    // the stack. No hand-written shader comes near either.
    static constexpr int kMaxNesting = 256;     // parentheses, unary operators, statements
    static constexpr uint32_t kMaxTreeDepth = 1000;  // an expression tree, chains of operators too
    int nesting_ = 0;
    struct Nest {
        Parser& p;
        Nest(Parser& parser, const char* what) : p(parser) {
            if (++p.nesting_ > kMaxNesting) {
                --p.nesting_;
                p.fail(p.peek(), std::string(what) + " nested deeper than " + std::to_string(kMaxNesting));
            }
        }
        ~Nest() { --p.nesting_; }
    };
    void add(Expr& e, ExprPtr child) {
        e.depth = std::max(e.depth, child->depth + 1);
        if (e.depth > kMaxTreeDepth)
            failAt(e.loc, "expression nested deeper than " + std::to_string(kMaxTreeDepth) + " (operators included)");
        e.args.push_back(std::move(child));
    }
    static std::string describe(const Token& t) {
        switch (t.kind) {
            case Tok::End: return "the end of the file";
            case Tok::String: return "a string";
            case Tok::Number: return "'" + t.text + "'";
            default: return "'" + t.text + "'";
        }
    }
    void expect(const char* p, const char* what = nullptr) {
        if (accept(p)) return;
        fail(peek(), std::string("expected '") + p + "'" + (what ? std::string(" ") + what : "") + ", got " +
                         describe(peek()));
    }
    std::string expectName(const char* what) {
        if (peek().kind != Tok::Identifier || isReserved(peek().text))
            fail(peek(), std::string("expected ") + what + ", got " + describe(peek()));
        return next().text;
    }
    void recoverTopLevel() {
        // Skip to just after a '}' that closes a top-level brace, or a ';' at depth 0.
        int depth = 0;
        while (!atEnd()) {
            const Token& t = next();
            if (t.is("{")) ++depth;
            else if (t.is("}")) {
                if (--depth <= 0) return;
            } else if (t.is(";") && depth == 0)
                return;
        }
    }
    void recoverStatement() {
        int depth = 0;
        while (!atEnd()) {
            if (peek().is("}") && depth == 0) return;  // let the block close
            const Token& t = next();
            if (t.is("{")) ++depth;
            else if (t.is("}")) {
                if (--depth == 0) return;
            } else if (t.is(";") && depth == 0)
                return;
        }
    }

    // ---- types
    static bool typeWord(const std::string& s, BaseType& out) {
        static const std::map<std::string, BaseType> m = {
            {"float", BaseType::Float}, {"string", BaseType::String}, {"color", BaseType::Color},
            {"point", BaseType::Point}, {"vector", BaseType::Vector}, {"normal", BaseType::Normal},
            {"matrix", BaseType::Matrix}, {"void", BaseType::Void}};
        auto it = m.find(s);
        if (it == m.end()) return false;
        out = it->second;
        return true;
    }
    static bool isReserved(const std::string& s) {
        static const char* words[] = {"float", "string", "color", "point", "vector", "normal", "matrix", "void",
                                      "uniform", "varying", "output", "extern", "if", "else", "for", "while",
                                      "break", "continue", "return", "illuminance", "illuminate", "solar"};
        // The shader kinds (surface, light, ...) are keywords only where a shader
        // definition starts: elsewhere they are names (a stroke shader's `light`).
        for (const char* w : words)
            if (s == w) return true;
        return false;
    }
    bool startsTypeSpec(size_t k = 0) const {
        const Token& t = peek(k);
        if (t.kind != Tok::Identifier) return false;
        BaseType b;
        return t.text == "uniform" || t.text == "varying" || t.text == "output" || t.text == "extern" ||
               (typeWord(t.text, b) && !peek(k + 1).is("(") && !(peek(k + 1).kind == Tok::String));
    }
    TypeSpec typeSpec() {
        TypeSpec ts;
        if (acceptIdent("uniform")) ts.detail = Detail::Uniform;
        else if (acceptIdent("varying")) ts.detail = Detail::Varying;
        const Token& t = peek();
        if (t.kind != Tok::Identifier || !typeWord(t.text, ts.base)) fail(t, "expected a type, got " + describe(t));
        ++pos_;
        return ts;
    }

    // ---- definitions
    void definition(Program& p) {
        static const std::map<std::string, ShaderKind> kinds = {{"surface", ShaderKind::Surface},
                                                                {"light", ShaderKind::Light},
                                                                {"displacement", ShaderKind::Displacement},
                                                                {"volume", ShaderKind::Volume},
                                                                {"imager", ShaderKind::Imager}};
        auto k = kinds.find(peek().text);
        if (peek().kind == Tok::Identifier && k != kinds.end()) {
            ShaderDef s;
            s.loc = peek().loc;
            s.kind = k->second;
            ++pos_;
            s.name = expectName("a shader name");
            expect("(", "after the shader name");
            s.params = formals(true);
            s.body = block();
            p.shaders.push_back(std::move(s));
            return;
        }
        p.functions.push_back(functionDef());
    }

    std::shared_ptr<FunctionDef> functionDef() {
        auto f = std::make_shared<FunctionDef>();
        f->loc = peek().loc;
        BaseType b;
        if (peek().kind == Tok::Identifier && typeWord(peek().text, b) && peek(1).kind == Tok::Identifier) {
            f->returnType = typeSpec();
        } else if (peek().isIdent("uniform") || peek().isIdent("varying")) {
            f->returnType = typeSpec();
        } else {
            f->returnType.base = BaseType::Void;  // "[type] identifier (" : no type is void
        }
        f->name = expectName("a shader or function definition");
        expect("(", "after the function name");
        f->params = formals(false);
        f->body = block();
        return f;
    }

    // Formal parameters up to and including ')'. Groups are separated by ';'
    // (shaders) or ',' (functions, as most RSL compilers accept).
    std::vector<VarDecl> formals(bool shader) {
        std::vector<VarDecl> out;
        while (!peek().is(")")) {
            VarDecl proto;
            proto.loc = peek().loc;
            if (acceptIdent("output")) proto.output = true;
            proto.type = typeSpec();
            for (;;) {
                VarDecl v;
                v.type = proto.type;
                v.output = proto.output;
                v.loc = peek().loc;
                v.name = expectName("a parameter name");
                arraySuffix(v.type);
                if (accept("=")) v.init = initializer();
                else if (shader) fail(peek(), "shader parameter '" + v.name + "' needs a default value");
                out.push_back(std::move(v));
                if (accept(",")) {
                    // In functions "float a, float b" starts a new group.
                    if (startsTypeSpec()) break;
                    continue;
                }
                break;
            }
            if (accept(";")) continue;
            if (!peek().is(")")) fail(peek(), "expected ';' or ')' in the parameter list, got " + describe(peek()));
        }
        expect(")");
        return out;
    }

    // An optional "[n]" (or "[]": sized by the initializer) after a name.
    void arraySuffix(TypeSpec& type) {
        if (!accept("[")) return;
        type.arraySize = accept("]") ? -1 : positiveWhole("array size");
        if (type.arraySize != -1) expect("]");
    }

    // A positive whole number (`what`: an array's size, a break's levels), at most
    // kMaxArrayLength: a larger one is an error, not a conversion past its type.
    int positiveWhole(const char* what) {
        const Token& t = peek();
        if (t.kind != Tok::Number || t.number < 1 || t.number != std::floor(t.number))
            fail(t, std::string("expected a positive whole ") + what + ", got " + describe(t));
        if (t.number > double(slo::kMaxArrayLength))
            fail(t, std::string(what) + " " + t.text + " is too large (at most " + std::to_string(slo::kMaxArrayLength) + ")");
        ++pos_;
        return int(t.number);
    }

    // ---- statements
    StmtPtr block() {
        auto s = std::make_unique<Stmt>();
        s->kind = Stmt::Block;
        s->loc = peek().loc;
        expect("{");
        while (!peek().is("}")) {
            if (atEnd()) fail(peek(), "expected '}' before the end of the file (block opened at " + s->loc.str() + ")");
            size_t before = pos_;
            try {
                s->body.push_back(statement());
            } catch (const SyntaxError&) {
                recoverStatement();
                if (pos_ == before) ++pos_;
            }
        }
        expect("}");
        return s;
    }

    // gather(category, P, dir, angle, samples, ...) statement [else statement], as
    // PRMan and Pixie have it, becomes a loop over the samples whose body asks the
    // builtin gather() (one ray per point and sample) whether the ray hit:
    //   { float __gatherK; for (__gatherK = 0; __gatherK < samples; __gatherK += 1)
    //       if (gather(category, P, dir, angle, __gatherK, ...) != 0) statement else statement }
    // The builtin, called so only from here, writes the output variables where it hit.
    StmtPtr gather() {
        const Loc loc = next().loc;
        expect("(", "after 'gather'");
        std::vector<ExprPtr> args;
        while (!peek().is(")")) {
            args.push_back(expression());
            if (!accept(",")) break;
        }
        expect(")", "after the gather arguments");
        if (args.size() < 5) fail(peek(), "gather takes (category, P, dir, angle, samples, ...)");
        StmtPtr hitBody = statement();
        StmtPtr missBody = acceptIdent("else") ? statement() : nullptr;

        const std::string counter = "__gather" + std::to_string(++gathers_);
        auto ident = [&](const Loc& at) {
            auto e = std::make_unique<Expr>();
            e->kind = Expr::Ident, e->loc = at, e->text = counter;
            return e;
        };
        auto number = [&](double v, const Loc& at) {
            auto e = std::make_unique<Expr>();
            e->kind = Expr::Number, e->loc = at, e->number = v;
            return e;
        };
        auto binary = [&](Expr::Kind kind, const char* op, ExprPtr a, ExprPtr b, const Loc& at) {
            auto e = std::make_unique<Expr>();
            e->kind = kind, e->loc = at, e->text = op;
            e->depth = 1 + std::max(a->depth, b->depth);
            e->args.push_back(std::move(a));
            e->args.push_back(std::move(b));
            return e;
        };
        ExprPtr samples = std::move(args[4]);
        const Loc samplesLoc = samples->loc;
        auto call = std::make_unique<Expr>();
        call->kind = Expr::Call, call->loc = loc, call->text = "gather", call->space = "gather-statement";
        for (size_t i = 0; i < args.size(); ++i) {
            if (i == 4) {
                call->args.push_back(ident(samplesLoc));
                continue;
            }
            call->depth = std::max(call->depth, 1 + args[i]->depth);
            call->args.push_back(std::move(args[i]));
        }
        auto test = std::make_unique<Stmt>();
        test->kind = Stmt::If, test->loc = loc;
        test->exprs.push_back(binary(Expr::Binary, "!=", std::move(call), number(0, loc), loc));
        test->body.push_back(std::move(hitBody));
        if (missBody) test->body.push_back(std::move(missBody));
        auto loop = std::make_unique<Stmt>();
        loop->kind = Stmt::For, loop->loc = loc;
        loop->exprs.push_back(binary(Expr::Assign, "=", ident(loc), number(0, loc), loc));
        loop->exprs.push_back(binary(Expr::Binary, "<", ident(loc), std::move(samples), samplesLoc));
        loop->exprs.push_back(binary(Expr::Assign, "+=", ident(loc), number(1, loc), loc));
        loop->body.push_back(std::move(test));
        auto decl = std::make_unique<Stmt>();
        decl->kind = Stmt::Decl, decl->loc = loc;
        VarDecl v;
        v.name = counter, v.loc = loc;
        decl->decls.push_back(std::move(v));
        auto block = std::make_unique<Stmt>();
        block->kind = Stmt::Block, block->loc = loc;
        block->body.push_back(std::move(decl));
        block->body.push_back(std::move(loop));
        return block;
    }

    StmtPtr statement() {
        Nest nest(*this, "statements");
        auto s = std::make_unique<Stmt>();
        s->loc = peek().loc;
        if (peek().is("{")) return block();
        if (accept(";")) return s;  // Empty
        if (acceptIdent("if")) {
            s->kind = Stmt::If;
            expect("(", "after 'if'");
            s->exprs.push_back(expression());
            expect(")", "after the condition");
            s->body.push_back(statement());
            if (acceptIdent("else")) s->body.push_back(statement());
            return s;
        }
        if (peek().isIdent("gather") && peek(1).is("(")) return gather();
        if (acceptIdent("while")) {
            s->kind = Stmt::While;
            expect("(", "after 'while'");
            s->exprs.push_back(expression());
            expect(")", "after the condition");
            s->body.push_back(statement());
            return s;
        }
        if (acceptIdent("for")) {
            s->kind = Stmt::For;
            expect("(", "after 'for'");
            for (int part = 0; part < 3; ++part) {
                if (part < 2 ? peek().is(";") : peek().is(")")) s->exprs.push_back(nullptr);
                else s->exprs.push_back(expression());
                if (part < 2) expect(";", "in the for header");
            }
            expect(")", "after the for header");
            s->body.push_back(statement());
            return s;
        }
        if (peek().isIdent("break") || peek().isIdent("continue")) {
            s->kind = next().text == "break" ? Stmt::Break : Stmt::Continue;
            if (peek().kind == Tok::Number) s->levels = positiveWhole("number of loops");
            expect(";");
            return s;
        }
        if (acceptIdent("return")) {
            s->kind = Stmt::Return;
            if (!peek().is(";")) s->exprs.push_back(expression());
            expect(";");
            return s;
        }
        static const std::map<std::string, Stmt::Kind> loops = {
            {"illuminance", Stmt::Illuminance}, {"illuminate", Stmt::Illuminate}, {"solar", Stmt::Solar}};
        if (auto it = loops.find(peek().text); peek().kind == Tok::Identifier && it != loops.end()) {
            ++pos_;
            s->kind = it->second;
            expect("(", ("after '" + it->first + "'").c_str());
            while (!peek().is(")")) {
                s->exprs.push_back(expression());
                if (!accept(",")) break;
            }
            expect(")");
            s->body.push_back(statement());
            return s;
        }
        if (startsTypeSpec()) {
            // A local function definition, or variable declarations.
            size_t save = pos_;
            bool isExtern = acceptIdent("extern");
            TypeSpec ts = typeSpec();
            if (peek().kind == Tok::Identifier && peek(1).is("(")) {
                pos_ = save;
                s->kind = Stmt::Function;
                s->function = functionDef();
                return s;
            }
            s->kind = Stmt::Decl;
            for (;;) {
                VarDecl v;
                v.type = ts;
                v.isExtern = isExtern;
                v.loc = peek().loc;
                v.name = expectName("a variable name");
                arraySuffix(v.type);
                if (accept("=")) v.init = initializer();
                s->decls.push_back(std::move(v));
                if (!accept(",")) break;
            }
            expect(";", "after the declaration");
            return s;
        }
        s->kind = Stmt::ExprStmt;
        s->exprs.push_back(expression());
        expect(";", "after the expression");
        return s;
    }

    // ---- expressions, lowest precedence first
    ExprPtr expression() { return assignment(); }

    // An initializer: an expression, or {a, b, ...} for an array.
    ExprPtr initializer() {
        if (!peek().is("{")) return expression();
        const Token& open = next();
        auto list = make(Expr::Tuple, open.loc, "{}");
        while (!peek().is("}")) {
            add(*list, expression());
            if (!accept(",")) break;
        }
        expect("}", "to close the array initializer");
        return list;
    }

    ExprPtr make(Expr::Kind k, const Loc& loc, std::string text = "") {
        auto e = std::make_unique<Expr>();
        e->kind = k;
        e->loc = loc;
        e->text = std::move(text);
        return e;
    }

    ExprPtr assignment() {
        ExprPtr lhs = ternary();
        static const char* ops[] = {"=", "+=", "-=", "*=", "/="};
        for (const char* op : ops)
            if (peek().is(op)) {
                const Token& t = next();
                if (lhs->kind != Expr::Ident && lhs->kind != Expr::Index)
                    fail(t, std::string("the left side of '") + op + "' must be a variable or an array element");
                auto e = make(Expr::Assign, t.loc, op);
                add(*e, std::move(lhs));
                Nest nest(*this, "expression");
                add(*e, assignment());  // right-associative
                return e;
            }
        return lhs;
    }

    ExprPtr ternary() {
        ExprPtr c = binary(0);
        if (peek().is("?")) {
            const Token& q = next();
            auto e = make(Expr::Ternary, q.loc, "?");
            add(*e, std::move(c));
            add(*e, assignment());
            expect(":", "in the conditional expression");
            add(*e, ternary());
            return e;
        }
        return c;
    }

    // RISpec precedence, high to low: . , * /, ^, + -, relations, &&, ||.
    int precedence(const Token& t) const {
        if (t.kind != Tok::Punct) return -1;
        if (caretIsPower && t.text == "^") return 9;
        static const std::map<std::string, int> p = {{"||", 1}, {"&&", 2}, {"==", 3}, {"!=", 3}, {"<", 4},
                                                     {">", 4},  {"<=", 4}, {">=", 4}, {"+", 5},  {"-", 5},
                                                     {"^", 6},  {"*", 7},  {"/", 7},  {".", 8}};
        auto it = p.find(t.text);
        return it == p.end() ? -1 : it->second;
    }

    ExprPtr binary(int minPrec) {
        ExprPtr lhs = unary();
        for (;;) {
            int p = precedence(peek());
            if (p < 0 || p < minPrec) return lhs;
            const Token& op = next();
            const bool rightAssoc = p == 9;  // a formula's power: 2^3^2 = 2^(3^2)
            ExprPtr rhs = rightAssoc ? binaryPowerOperand() : binary(p + 1);
            auto e = make(Expr::Binary, op.loc, op.text);
            add(*e, std::move(lhs));
            add(*e, std::move(rhs));
            lhs = std::move(e);
        }
    }

    // The right operand of a formula's power: a unary operand, itself raised.
    ExprPtr binaryPowerOperand() {
        Nest nest(*this, "expression");
        ExprPtr base = unary();
        if (peek().is("^")) {
            const Token& op = next();
            auto e = make(Expr::Binary, op.loc, op.text);
            add(*e, std::move(base));
            add(*e, binaryPowerOperand());
            return e;
        }
        return base;
    }

    ExprPtr unary() {
        Nest nest(*this, "expression");
        if (peek().is("-") || peek().is("!") || peek().is("+")) {
            const Token& op = next();
            ExprPtr operand = unary();
            if (op.text == "+") return operand;
            auto e = make(Expr::Unary, op.loc, op.text);
            add(*e, std::move(operand));
            return e;
        }
        if (peek().is("++") || peek().is("--")) {
            const Token& op = next();
            auto e = make(Expr::Increment, op.loc, op.text);
            e->prefix = true;
            add(*e, unary());
            return e;
        }
        // Type casts and space-qualified constructors: color "hsv" (1, 0, 0), float x.
        BaseType b;
        if (peek().kind == Tok::Identifier && typeWord(peek().text, b) && b != BaseType::Void) {
            const Token& t = next();
            auto e = make(Expr::Cast, t.loc, t.text);
            e->castType = b;
            if (peek().kind == Tok::String) e->space = next().text;
            add(*e, unary());
            return e;
        }
        return postfix(primary());
    }

    ExprPtr postfix(ExprPtr e) {
        for (;;) {
            if (peek().is("[")) {
                const Token& t = next();
                auto ix = make(Expr::Index, t.loc);
                add(*ix, std::move(e));
                add(*ix, expression());
                expect("]");
                e = std::move(ix);
            } else if (peek().is("++") || peek().is("--")) {
                const Token& t = next();
                auto inc = make(Expr::Increment, t.loc, t.text);
                add(*inc, std::move(e));
                e = std::move(inc);
            } else {
                return e;
            }
        }
    }

    ExprPtr primary() {
        const Token& t = peek();
        if (t.kind == Tok::Number) {
            ++pos_;
            auto e = make(Expr::Number, t.loc, t.text);
            e->number = t.number;
            return e;
        }
        if (t.kind == Tok::String) {
            ++pos_;
            return make(Expr::String, t.loc, t.text);
        }
        // surface("name", v) and friends: message passing named like shader types.
        const bool message = t.kind == Tok::Identifier && peek(1).is("(") &&
                             (t.text == "surface" || t.text == "displacement" || t.text == "atmosphere");
        if (t.kind == Tok::Identifier && (!isReserved(t.text) || message)) {
            ++pos_;
            if (peek().is("(")) {
                auto call = make(Expr::Call, t.loc, t.text);
                ++pos_;
                // texture("map"[1], s, t): the channel index after the name is kept
                // as an Index expression on the first argument.
                while (!peek().is(")")) {
                    add(*call, expression());
                    if (!accept(",")) break;
                }
                expect(")", ("to close the call of '" + t.text + "'").c_str());
                return call;
            }
            return make(Expr::Ident, t.loc, t.text);
        }
        if (t.is("(")) {
            ++pos_;
            ExprPtr first = expression();
            if (accept(")")) return first;
            auto tuple = make(Expr::Tuple, t.loc);
            add(*tuple, std::move(first));
            while (accept(",")) add(*tuple, expression());
            expect(")", "to close the parenthesis");
            if (tuple->args.size() != 3 && tuple->args.size() != 16)
                fail(t, "a tuple has 3 (point, color...) or 16 (matrix) values, not " + std::to_string(tuple->args.size()));
            return tuple;
        }
        fail(t, "expected an expression, got " + describe(t));
    }

    const std::vector<Token>& t_;
    Diagnostics& d_;
    size_t pos_ = 0;
    int gathers_ = 0;  // gather statements so far: each loop's counter is named by its number
    Token end_;
};

}  // namespace

Program parse(const std::vector<Token>& tokens, Diagnostics& diags, bool caretIsPower) {
    Parser p(tokens, diags);
    p.caretIsPower = caretIsPower;
    return p.program();
}

}  // namespace inkray::sl
