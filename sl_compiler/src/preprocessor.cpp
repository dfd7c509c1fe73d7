#include "preprocessor.h"

#include <filesystem>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

namespace inkray::sl {

namespace fs = std::filesystem;

namespace {

constexpr int kMaxIncludeDepth = 64;
constexpr size_t kMaxExpansion = 1 << 20;  // tokens one macro use may produce
// Tokens all macro expansion of one compile may make (with their intermediate
// arguments): a function-like macro doubling its argument at each of 30 levels
// must end in an error, not in gigabytes.
constexpr size_t kMaxTotalExpansion = size_t(1) << 22;
constexpr std::uintmax_t kMaxSourceBytes = 16u << 20;  // a shader source or include

// Integer expressions of #if, by precedence climbing.
class CondEval {
public:
    CondEval(const std::vector<Token>& t, Diagnostics& d, const Loc& at) : t_(t), d_(d), at_(at) {}
    long long run() {
        long long v = ternary();
        if (pos_ < t_.size()) fail("unexpected '" + t_[pos_].text + "' in #if expression");
        return v;
    }
    bool failed() const { return failed_; }

private:
    const Token* peek() const { return pos_ < t_.size() ? &t_[pos_] : nullptr; }
    bool accept(const char* p) {
        if (peek() && peek()->is(p)) {
            ++pos_;
            return true;
        }
        return false;
    }
    void fail(const std::string& m, const Loc* where = nullptr) {
        if (!failed_) d_.error(where ? *where : peek() ? peek()->loc : at_, m);
        failed_ = true;
    }
    long long ternary() {
        long long c = binary(0);
        if (accept("?")) {
            long long a = ternary();
            if (!accept(":")) fail("expected ':' in #if expression");
            long long b = ternary();
            return c ? a : b;
        }
        return c;
    }
    static int prec(const std::string& op) {
        static const std::map<std::string, int> p = {{"||", 1}, {"&&", 2}, {"|", 3},  {"^", 4},  {"&", 5},
                                                     {"==", 6}, {"!=", 6}, {"<", 7},  {">", 7},  {"<=", 7},
                                                     {">=", 7}, {"<<", 8}, {">>", 8}, {"+", 9},  {"-", 9},
                                                     {"*", 10}, {"/", 10}, {"%", 10}};
        auto it = p.find(op);
        return it == p.end() ? -1 : it->second;
    }
    long long binary(int minPrec) {
        long long lhs = unary();
        for (;;) {
            const Token* t = peek();
            if (!t || t->kind != Tok::Punct) return lhs;
            int p = prec(t->text);
            if (p < 0 || p <= minPrec - 1 || p < minPrec) return lhs;
            std::string op = t->text;
            const Loc opLoc = t->loc;
            ++pos_;
            long long rhs = binary(p + 1);
            if (op == "||") lhs = lhs || rhs;
            else if (op == "&&") lhs = lhs && rhs;
            else if (op == "|") lhs |= rhs;
            else if (op == "^") lhs ^= rhs;
            else if (op == "&") lhs &= rhs;
            else if (op == "==") lhs = lhs == rhs;
            else if (op == "!=") lhs = lhs != rhs;
            else if (op == "<") lhs = lhs < rhs;
            else if (op == ">") lhs = lhs > rhs;
            else if (op == "<=") lhs = lhs <= rhs;
            else if (op == ">=") lhs = lhs >= rhs;
            // Arithmetic wraps in two's complement (unsigned), so no operand is undefined behaviour.
            else if (op == "<<") lhs = rhs >= 0 && rhs < 63 ? wrap(u(lhs) << rhs) : 0;
            else if (op == ">>") lhs = rhs >= 0 && rhs < 63 ? lhs >> rhs : 0;
            else if (op == "+") lhs = wrap(u(lhs) + u(rhs));
            else if (op == "-") lhs = wrap(u(lhs) - u(rhs));
            else if (op == "*") lhs = wrap(u(lhs) * u(rhs));
            else if (rhs == 0) {
                fail("division by zero in #if expression", &opLoc);
                lhs = 0;
            } else if (rhs == -1) lhs = op == "/" ? wrap(0 - u(lhs)) : 0;  // LLONG_MIN / -1 overflows
            else if (op == "/") lhs /= rhs;
            else lhs %= rhs;
        }
    }
    static unsigned long long u(long long v) { return static_cast<unsigned long long>(v); }
    static long long wrap(unsigned long long v) {
        long long r;
        std::memcpy(&r, &v, sizeof r);
        return r;
    }
    long long unary() {
        if (accept("!")) return !unary();
        if (accept("-")) return wrap(0 - u(unary()));
        if (accept("+")) return unary();
        if (accept("~")) return ~unary();
        if (accept("(")) {
            long long v = ternary();
            if (!accept(")")) fail("expected ')' in #if expression");
            return v;
        }
        const Token* t = peek();
        if (!t) {
            fail("missing operand in #if expression");
            return 0;
        }
        ++pos_;
        if (t->kind == Tok::Number) {
            if (!(t->number >= 0 && t->number < 9223372036854775808.0)) {  // 2^63; also NaN: the cast would be undefined
                fail("integer constant '" + t->text + "' is too large for an #if expression", &t->loc);
                return 0;
            }
            return (long long)t->number;
        }
        if (t->kind == Tok::Identifier) return 0;  // undefined names are 0, as in C
        fail("unexpected '" + t->text + "' in #if expression");
        return 0;
    }
    const std::vector<Token>& t_;
    Diagnostics& d_;
    Loc at_;
    size_t pos_ = 0;
    bool failed_ = false;
};

}  // namespace

Preprocessor::Preprocessor(SourceFiles& sources, Diagnostics& diags, PreprocessOptions options)
    : sources_(sources), diags_(diags), options_(std::move(options)) {
    auto file = sources_.add("<command line>", "");
    for (auto& [name, value] : options_.defines) {
        Macro m;
        m.loc = Loc{file, 0, 0};
        Diagnostics scratch;
        m.body = lex(value.empty() ? "1" : value, file, scratch);
        macros_[name] = m;
    }
}

bool isShaderSourceName(const std::string& name) {
    std::string lower;
    for (char ch : name) lower += char(std::tolower(static_cast<unsigned char>(ch)));
    for (const char* e : {".sl", ".h", ".slh", ".sli"}) {
        const std::string ext = e;
        if (lower.size() >= ext.size() && lower.compare(lower.size() - ext.size(), ext.size(), ext) == 0) return true;
    }
    return false;
}

bool Preprocessor::insideRoots(const std::string& path) const {
    std::error_code ec;
    const std::string c = fs::weakly_canonical(fs::absolute(path, ec), ec).string();
    for (const std::string& root : options_.includeRoots) {
        std::string r = fs::weakly_canonical(fs::absolute(root, ec), ec).string();
        if (c == r) return true;
        if (!r.empty() && r.back() != '/') r += '/';
        if (c.compare(0, r.size(), r) == 0) return true;
    }
    return false;
}

bool Preprocessor::readFile(const std::string& path, std::string& text, std::string& why) {
    why.clear();
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (ec || !fs::exists(st)) return false;
    // Devices, FIFOs and folders would hang or never end (/dev/zero, a pipe).
    if (!fs::is_regular_file(st)) return why = "is not a regular file", false;
    const std::uintmax_t size = fs::file_size(path, ec);
    if (ec) return why = ec.message(), false;
    if (size > kMaxSourceBytes)
        return why = "is larger than " + std::to_string(kMaxSourceBytes >> 20) + " MB", false;
    std::ifstream in(path, std::ios::binary);
    if (!in) return why = "cannot be opened", false;
    std::ostringstream ss;
    ss << in.rdbuf();
    text = ss.str();
    return true;
}

std::vector<Token> Preprocessor::runFile(const std::string& path) {
    std::vector<Token> out;
    std::string text, why;
    if (!readFile(path, text, why)) {
        diags_.error(Loc{sources_.add(path, ""), 0, 0}, why.empty() ? "cannot open '" + path + "'" : "'" + path + "' " + why);
        return out;
    }
    files_.push_back(path);
    auto name = sources_.add(path, text);
    includeStack_.push_back(fs::weakly_canonical(path).string());
    process(lex(text, name, diags_), path, 0, out);
    includeStack_.pop_back();
    return out;
}

std::vector<Token> Preprocessor::runText(const std::string& text, const std::string& name) {
    std::vector<Token> out;
    auto file = sources_.add(name, text);
    files_.push_back(name);
    process(lex(text, file, diags_), name, 0, out);
    return out;
}

void Preprocessor::process(const std::vector<Token>& toks, const std::string& fileName, int depth,
                           std::vector<Token>& out) {
    std::vector<Cond> conds;
    auto active = [&] { return conds.empty() || conds.back().active; };
    size_t i = 0;
    while (i < toks.size()) {
        if (toks[i].is("#") && toks[i].lineStart) {
            size_t e = i + 1;
            while (e < toks.size() && !toks[e].lineStart) ++e;
            std::vector<Token> line(toks.begin() + long(i), toks.begin() + long(e));
            directive(line, fileName, depth, out, conds);
            i = e;
            continue;
        }
        if (!active()) {
            ++i;
            continue;
        }
        // Text: expand macros up to the next directive line.
        size_t e = i;
        while (e < toks.size() && !(toks[e].is("#") && toks[e].lineStart)) ++e;
        std::vector<Token> chunk(toks.begin() + long(i), toks.begin() + long(e));
        std::set<std::string> disabled;
        expandAll(chunk, disabled, out, nullptr);
        i = e;
    }
    for (const Cond& c : conds) diags_.error(c.loc, "unterminated #if (no #endif before the end of the file)");
}

void Preprocessor::directive(const std::vector<Token>& line, const std::string& fileName, int depth,
                             std::vector<Token>& out, std::vector<Cond>& conds) {
    const Loc& at = line[0].loc;
    bool active = conds.empty() || conds.back().active;
    if (line.size() == 1) return;  // a lone '#'
    const Token& d = line[1];
    const std::string name = d.kind == Tok::Identifier ? d.text : d.text;
    auto needName = [&]() -> const Token* {
        if (line.size() < 3 || line[2].kind != Tok::Identifier) {
            diags_.error(line.size() < 3 ? d.loc : line[2].loc, "#" + name + " needs a macro name");
            return nullptr;
        }
        return &line[2];
    };
    if (name == "if" || name == "ifdef" || name == "ifndef") {
        Cond c{false, false, false, active, at};
        if (active) {
            bool v = false;
            if (name == "if") {
                v = evalCondition(line, 2) != 0;
            } else if (const Token* n = needName()) {
                v = (macros_.count(n->text) > 0) == (name == "ifdef");
            }
            c.active = c.taken = v;
        }
        conds.push_back(c);
        return;
    }
    if (name == "elif" || name == "else" || name == "endif") {
        if (conds.empty()) {
            diags_.error(at, "#" + name + " without #if");
            return;
        }
        Cond& c = conds.back();
        if (name == "endif") {
            conds.pop_back();
            return;
        }
        if (c.sawElse) {
            diags_.error(at, "#" + name + " after #else");
            return;
        }
        if (name == "else") {
            c.sawElse = true;
            c.active = c.parentActive && !c.taken;
            c.taken = c.taken || c.active;
            return;
        }
        bool v = c.parentActive && !c.taken && evalCondition(line, 2) != 0;
        c.active = v;
        c.taken = c.taken || v;
        return;
    }
    if (!active) return;
    if (name == "define") {
        const Token* n = needName();
        if (!n) return;
        Macro m;
        m.loc = n->loc;
        size_t k = 3;
        // Function-like only when '(' follows the name with no space between.
        if (k < line.size() && line[k].is("(") && !line[k].spaceBefore) {
            m.functionLike = true;
            ++k;
            bool ok = true;
            while (k < line.size() && !line[k].is(")")) {
                if (line[k].kind != Tok::Identifier) {
                    diags_.error(line[k].loc, "expected a parameter name in #define");
                    ok = false;
                    break;
                }
                m.params.push_back(line[k].text);
                ++k;
                if (k < line.size() && line[k].is(",")) ++k;
            }
            if (ok && k >= line.size()) {
                diags_.error(n->loc, "missing ')' in the parameters of macro '" + n->text + "'");
                return;
            }
            if (!ok) return;
            ++k;
        }
        m.body.assign(line.begin() + long(std::min(k, line.size())), line.end());
        macros_[n->text] = std::move(m);
        return;
    }
    if (name == "undef") {
        if (const Token* n = needName()) macros_.erase(n->text);
        return;
    }
    if (name == "include") {
        std::string target;
        bool angled = false;
        if (line.size() >= 3 && line[2].kind == Tok::String) {
            target = line[2].text;
        } else if (line.size() >= 3 && line[2].is("<")) {
            angled = true;
            for (size_t k = 3; k < line.size() && !line[k].is(">"); ++k) target += line[k].text;
        } else {
            diags_.error(d.loc, "#include expects \"file\" or <file>");
            return;
        }
        if (depth + 1 > kMaxIncludeDepth) {
            diags_.error(at, "#include nested deeper than " + std::to_string(kMaxIncludeDepth) + " files");
            return;
        }
        // Only shader sources: an include's text may be quoted in a message.
        if (!isShaderSourceName(target)) {
            diags_.error(line[2].loc, "#include '" + target + "' is not a shader source (.h, .sl, .slh)");
            return;
        }
        std::vector<std::string> candidates;
        if (!angled) candidates.push_back((fs::path(fileName).parent_path() / target).string());
        for (const std::string& dir : options_.includeDirs) candidates.push_back((fs::path(dir) / target).string());
        for (const std::string& c : candidates) {
            if (!options_.includeRoots.empty() && !insideRoots(c)) {
                std::error_code ec;
                if (!fs::exists(c, ec)) continue;
                diags_.error(line[2].loc, "#include '" + target +
                                              "' is outside the folders this shader may include from (its own folder and the "
                                              "include folders)");
                return;
            }
            std::string text, why;
            if (!readFile(c, text, why)) {
                if (why.empty()) continue;  // not there: the next folder
                diags_.error(line[2].loc, "#include '" + target + "' " + why);
                return;
            }
            std::string canon = fs::weakly_canonical(c).string();
            // A file may include one that is already open, as in C: guarded mutual
            // includes are legal. Without a guard the depth cap ends it, named so.
            if (depth + 1 >= kMaxIncludeDepth)
                for (const std::string& s : includeStack_)
                    if (s == canon) {
                        diags_.error(at, "#include of '" + target + "' includes itself (no include guard?)");
                        return;
                    }
            files_.push_back(c);
            auto file = sources_.add(c, text);
            includeStack_.push_back(canon);
            process(lex(text, file, diags_), c, depth + 1, out);
            includeStack_.pop_back();
            return;
        }
        diags_.error(line[2].loc, "cannot find include file '" + target + "'");
        return;
    }
    if (name == "error") {
        std::vector<Token> rest(line.begin() + 2, line.end());
        diags_.error(at, "#error " + spell(rest));
        return;
    }
    if (name == "warning") {
        std::vector<Token> rest(line.begin() + 2, line.end());
        diags_.warning(at, "#warning " + spell(rest));
        return;
    }
    if (name == "pragma" || name == "line" || name == "ident") return;
    diags_.error(d.loc, "unknown preprocessor directive '#" + name + "'");
}

long long Preprocessor::evalCondition(const std::vector<Token>& line, size_t start) {
    // defined X / defined(X) first, then macro expansion, then arithmetic.
    std::vector<Token> pre;
    for (size_t k = start; k < line.size(); ++k) {
        if (line[k].isIdent("defined")) {
            size_t n = k + 1;
            bool paren = n < line.size() && line[n].is("(");
            if (paren) ++n;
            if (n >= line.size() || line[n].kind != Tok::Identifier) {
                diags_.error(line[k].loc, "'defined' needs a macro name");
                return 0;
            }
            Token one = line[n];
            one.kind = Tok::Number;
            one.number = macros_.count(line[n].text) ? 1 : 0;
            one.text = one.number ? "1" : "0";
            pre.push_back(one);
            k = n;
            if (paren) {
                if (k + 1 >= line.size() || !line[k + 1].is(")")) {
                    diags_.error(line[n].loc, "expected ')' after 'defined(" + line[n].text + "'");
                    return 0;
                }
                ++k;
            }
            continue;
        }
        pre.push_back(line[k]);
    }
    if (pre.empty()) {
        diags_.error(line[1].loc, "#" + line[1].text + " needs an expression");
        return 0;
    }
    std::vector<Token> expanded;
    std::set<std::string> disabled;
    expandAll(pre, disabled, expanded, nullptr);
    CondEval e(expanded, diags_, line[0].loc);
    return e.run();
}

void Preprocessor::expandAll(const std::vector<Token>& in, std::set<std::string>& disabled, std::vector<Token>& out,
                             const Loc* useLoc) {
    size_t i = 0;
    while (i < in.size()) expand(in, i, disabled, out, useLoc);
}

// Expands the token at in[i] (and a function-like macro's arguments after it).
void Preprocessor::expand(const std::vector<Token>& in, size_t& i, std::set<std::string>& disabled,
                          std::vector<Token>& out, const Loc* useLoc) {
    const Token& t = in[i];
    if (expandDepth_ == 0) topUse_ = t.loc;
    struct Depth {
        int& d;
        ~Depth() { --d; }
    } depthGuard{++expandDepth_};
    if (expansionOverflow_) {  // reported once; the rest is dropped
        i = in.size();
        return;
    }
    auto emit = [&](Token tok) {
        if (useLoc) tok.loc = *useLoc;
        ++expandedTokens_;
        out.push_back(std::move(tok));
    };
    auto it = t.kind == Tok::Identifier && !disabled.count(t.text) ? macros_.find(t.text) : macros_.end();
    if (it == macros_.end()) {
        emit(t);
        ++i;
        return;
    }
    const Macro& m = it->second;
    const Loc loc = useLoc ? *useLoc : t.loc;
    if (out.size() > kMaxExpansion || expandedTokens_ > kMaxTotalExpansion) {
        diags_.error(topUse_, "macro expansion of '" + t.text + "' is too large (over " +
                                  std::to_string(out.size() > kMaxExpansion ? kMaxExpansion : kMaxTotalExpansion) + " tokens)");
        expansionOverflow_ = expandedTokens_ > kMaxTotalExpansion;
        i = in.size();
        return;
    }
    if (!m.functionLike) {
        ++i;
        disabled.insert(t.text);
        std::vector<Token> body = m.body;
        if (!body.empty()) body[0].spaceBefore = t.spaceBefore, body[0].lineStart = t.lineStart;
        expandAll(body, disabled, out, &loc);
        disabled.erase(t.text);
        return;
    }
    // A function-like macro name not followed by '(' is an ordinary identifier.
    if (i + 1 >= in.size() || !in[i + 1].is("(")) {
        emit(t);
        ++i;
        return;
    }
    size_t k = i + 2;
    std::vector<std::vector<Token>> args(1);
    int level = 0;
    for (; k < in.size(); ++k) {
        const Token& a = in[k];
        if (a.is("(")) ++level;
        if (a.is(")")) {
            if (level == 0) break;
            --level;
        }
        if (a.is(",") && level == 0) {
            args.emplace_back();
            continue;
        }
        args.back().push_back(a);
    }
    if (k >= in.size()) {
        diags_.error(t.loc, "unterminated call of macro '" + t.text + "'");
        i = in.size();
        return;
    }
    i = k + 1;
    if (m.params.empty() && args.size() == 1 && args[0].empty()) args.clear();
    if (args.size() != m.params.size()) {
        diags_.error(loc, "macro '" + t.text + "' takes " + std::to_string(m.params.size()) + " argument" +
                              (m.params.size() == 1 ? "" : "s") + ", got " + std::to_string(args.size()));
        return;
    }
    auto paramIndex = [&](const Token& b) -> int {
        if (b.kind != Tok::Identifier) return -1;
        for (size_t p = 0; p < m.params.size(); ++p)
            if (m.params[p] == b.text) return int(p);
        return -1;
    };
    // Substitute: #param stringizes, a ## b pastes, other parameters are the
    // fully expanded arguments.
    std::vector<Token> subst;
    for (size_t b = 0; b < m.body.size(); ++b) {
        const Token& bt = m.body[b];
        if (bt.is("#") && b + 1 < m.body.size() && paramIndex(m.body[b + 1]) >= 0) {
            Token s = bt;
            s.kind = Tok::String;
            s.text = spell(args[size_t(paramIndex(m.body[b + 1]))]);
            subst.push_back(s);
            ++b;
            continue;
        }
        if (bt.is("##") && !subst.empty() && b + 1 < m.body.size()) {
            const Token& next = m.body[b + 1];
            int p = paramIndex(next);
            std::string right = p >= 0 ? spell(args[size_t(p)]) : next.text;
            Diagnostics scratch;
            std::vector<Token> pasted = lex(spell({subst.back()}) + right, subst.back().loc.file, scratch);
            subst.pop_back();
            for (Token& pt : pasted) pt.loc = bt.loc;
            subst.insert(subst.end(), pasted.begin(), pasted.end());
            ++b;
            continue;
        }
        int p = paramIndex(bt);
        bool pasteNext = b + 1 < m.body.size() && m.body[b + 1].is("##");
        if (p >= 0) {
            std::vector<Token> arg;
            if (pasteNext) {
                arg = args[size_t(p)];
            } else {
                std::set<std::string> argDisabled = disabled;
                expandAll(args[size_t(p)], argDisabled, arg, nullptr);
            }
            if (!arg.empty()) arg[0].spaceBefore = bt.spaceBefore;
            if (expansionOverflow_ || expandedTokens_ + subst.size() + arg.size() > kMaxTotalExpansion) {
                if (!expansionOverflow_)
                    diags_.error(topUse_, "macro expansion of '" + t.text + "' is too large (over " +
                                              std::to_string(kMaxTotalExpansion) + " tokens)");
                expansionOverflow_ = true;
                return;
            }
            subst.insert(subst.end(), arg.begin(), arg.end());
            continue;
        }
        subst.push_back(bt);
    }
    expandedTokens_ += subst.size();
    if (!subst.empty()) subst[0].spaceBefore = t.spaceBefore, subst[0].lineStart = t.lineStart;
    disabled.insert(t.text);
    expandAll(subst, disabled, out, &loc);
    disabled.erase(t.text);
}

}  // namespace inkray::sl
