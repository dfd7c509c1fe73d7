// Shading-language front end: lexer and preprocessor (macros, conditionals,
// includes) with exact diagnostics.
#include <gtest/gtest.h>

#include "temp_dir.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "parser.h"
#include "preprocessor.h"

using namespace inkray::sl;
namespace fs = std::filesystem;
using inkray::testing::tempDir;

namespace {

struct Run {
    SourceFiles sources;
    Diagnostics diags{&sources};
    std::vector<Token> tokens;
    std::string text() const { return spell(tokens); }
    std::vector<std::string> errors() const { return diags.headlines(); }
};

std::unique_ptr<Run> pp(const std::string& src, PreprocessOptions o = {}) {
    auto r = std::make_unique<Run>();
    Preprocessor p(r->sources, r->diags, o);
    r->tokens = p.runText(src, "t.sl");
    return r;
}


}  // namespace

TEST(SlLexer, TokensAndLocations) {
    SourceFiles s;
    Diagnostics d(&s);
    auto f = s.add("x.sl", "");
    auto t = lex("surface foo(float Kd = 0.5;)\n{ Ci = Cs ^ N . I; /* c */ x += 1e-3; // end\n \"s\\n\" }", f, d);
    EXPECT_EQ(d.errorCount(), 0);
    ASSERT_GE(t.size(), 20u);
    EXPECT_TRUE(t[0].isIdent("surface"));
    EXPECT_TRUE(t[4].isIdent("Kd"));  // surface foo ( float Kd = 0.5 ; ) {
    EXPECT_TRUE(t[5].is("="));
    EXPECT_DOUBLE_EQ(t[6].number, 0.5);
    EXPECT_TRUE(t[9].lineStart);  // '{' starts line 2
    EXPECT_EQ(t[9].loc.str(), "x.sl:2:1");
    bool sawCross = false, sawDot = false, sawPlusEq = false;
    for (auto& k : t) {
        sawCross |= k.is("^");
        sawDot |= k.is(".");
        sawPlusEq |= k.is("+=");
    }
    EXPECT_TRUE(sawCross && sawDot && sawPlusEq);
    EXPECT_EQ(t[t.size() - 2].kind, Tok::String);
    EXPECT_EQ(t[t.size() - 2].text, "s\n");
}

TEST(SlLexer, Errors) {
    SourceFiles s;
    Diagnostics d(&s);
    auto f = s.add("x.sl", "a @ b\n\"open\n/* never");
    lex("a @ b\n\"open\n/* never", f, d);
    EXPECT_EQ(d.headlines(), (std::vector<std::string>{"x.sl:1:3: error: unexpected character '@'",
                                                       "x.sl:2:1: error: unterminated string",
                                                       "x.sl:3:1: error: unterminated comment"}));
    std::ostringstream out;
    d.print(out);
    EXPECT_NE(out.str().find("x.sl:1:3: error: unexpected character '@'\n  a @ b\n    ^\n"), std::string::npos) << out.str();
}

TEST(SlPreprocessor, ObjectAndFunctionMacros) {
    auto r = pp("#define PI 3.14159\n#define SQR(x) ((x)*(x))\n#define MAX2(a, b) ((a) > (b) ? (a) : (b))\n"
                "float a = SQR(PI + 1);\nfloat b = MAX2(SQR(2), 3);\nfloat SQR;\n");
    EXPECT_EQ(r->errors(), std::vector<std::string>{});
    std::string t = r->text();
    EXPECT_NE(t.find("float a = ((3.14159 + 1)*(3.14159 + 1));"), std::string::npos) << t;
    EXPECT_NE(t.find("float b = ((((2)*(2))) > (3) ? (((2)*(2))) : (3));"), std::string::npos) << t;
    EXPECT_NE(t.find("float SQR;"), std::string::npos) << t;  // not a call: left alone
    // A macro's tokens take the location of its use.
    for (const Token& k : r->tokens) {
        if (k.text == "3.14159") {
            EXPECT_EQ(k.loc.line, 4);
        }
    }
}

TEST(SlPreprocessor, StringizePasteAndRecursion) {
    auto r = pp("#define STR(x) #x\n#define CAT(a, b) a ## b\n#define SELF SELF + 1\nSTR(hello world) CAT(foo, bar) SELF\n");
    EXPECT_EQ(r->errors(), std::vector<std::string>{});
    EXPECT_EQ(r->text(), "\"hello world\" foobar SELF + 1");
}

TEST(SlPreprocessor, Conditionals) {
    PreprocessOptions o;
    o.defines = {{"FAST", ""}, {"LEVEL", "3"}};
    auto r = pp("#ifdef FAST\nfast\n#else\nslow\n#endif\n"
                "#if LEVEL > 2 && defined(FAST)\nhigh\n#elif LEVEL > 1\nmid\n#else\nlow\n#endif\n"
                "#ifndef NOPE\nyes\n#endif\n#if 0\n#error not reached\n#endif\n"
                "#if (1 + 2) * 3 == 9 ? !UNDEFINED : 0\nmath\n#endif\n",
                o);
    EXPECT_EQ(r->errors(), std::vector<std::string>{});
    EXPECT_EQ(r->text(), "fast high yes math");
}

TEST(SlPreprocessor, Includes) {
    std::string dir = tempDir("sl_inc");
    fs::create_directories(dir + "/lib");
    std::ofstream(dir + "/local.h") << "#define LOCAL 1\nlocal\n";
    std::ofstream(dir + "/lib/sys.h") << "sys\n";
    std::ofstream(dir + "/main.sl") << "#include \"local.h\"\n#include <sys.h>\nLOCAL\n";
    std::ofstream(dir + "/loop.h") << "#include \"loop.h\"\n";
    std::ofstream(dir + "/loop.sl") << "#include \"loop.h\"\n";
    SourceFiles s;
    Diagnostics d(&s);
    PreprocessOptions o;
    o.includeDirs = {dir + "/lib"};
    Preprocessor p(s, d, o);
    auto toks = p.runFile(dir + "/main.sl");
    EXPECT_EQ(d.errorCount(), 0);
    EXPECT_EQ(spell(toks), "local sys 1");
    EXPECT_EQ(p.filesRead().size(), 3u);
    EXPECT_EQ(toks[0].loc.str(), dir + "/local.h:2:1");
    SourceFiles s2;
    Diagnostics d2(&s2);
    Preprocessor p2(s2, d2, {});
    p2.runFile(dir + "/loop.sl");
    ASSERT_EQ(d2.errorCount(), 1);
    EXPECT_EQ(d2.headlines()[0], dir + "/loop.h:1:1: error: #include of 'loop.h' includes itself (no include guard?)");
    // Guarded mutual includes are legal, as in C.
    std::ofstream(dir + "/a.h") << "#ifndef A_H\n#define A_H\n#include \"b.h\"\nfloat fa() { return 1; }\n#endif\n";
    std::ofstream(dir + "/b.h") << "#ifndef B_H\n#define B_H\n#include \"a.h\"\nfloat fb() { return 2; }\n#endif\n";
    std::ofstream(dir + "/mutual.sl") << "#include \"a.h\"\n#include \"b.h\"\nsurface t() { Ci = fa() + fb(); }\n";
    SourceFiles s4;
    Diagnostics d4(&s4);
    Preprocessor p4(s4, d4, {});
    p4.runFile(dir + "/mutual.sl");
    EXPECT_EQ(d4.errorCount(), 0) << (d4.headlines().empty() ? "" : d4.headlines()[0]);
    // Angle brackets do not look beside the including file.
    std::ofstream(dir + "/angled.sl") << "#include <local.h>\n";
    SourceFiles s3;
    Diagnostics d3(&s3);
    Preprocessor p3(s3, d3, {});
    p3.runFile(dir + "/angled.sl");
    EXPECT_EQ(d3.headlines(), std::vector<std::string>{dir + "/angled.sl:1:10: error: cannot find include file 'local.h'"});
}

TEST(SlPreprocessor, IfArithmeticWrapsAndHugeConstantsAreErrors) {
    // Overflow wraps as two's complement instead of being undefined (found by sl_fuzz).
    auto r = pp("#if 9000000000000000000 + 9000000000000000000 < 0 && (1 << 62) * 2 < 0\nwrapped\n#endif\n"
                "#if ((1 << 62) * 2) / -1 < 0 && -((1 << 62) * 2) < 0 && ((1 << 62) * 2) % -1 == 0\nneg\n#endif\n");
    EXPECT_EQ(r->errors(), std::vector<std::string>{});
    EXPECT_EQ(r->text(), "wrapped neg");
    auto big = pp("#if 88888888888888888888888888(p)\n#endif\n");
    EXPECT_EQ(big->errors(), std::vector<std::string>{
                                 "t.sl:1:5: error: integer constant '88888888888888888888888888' is too large for an #if expression"});
}

TEST(SlPreprocessor, Errors) {
    auto r = pp("#if 1\nx\n#endif\n#endif\n#else\n#if\n#endif\n#define F(a, b) a\nF(1)\n#foo\n#error stop here\n"
                "#if 1\n#else\n#else\n#endif\n#if 1 / 0\n#endif\nF(2, 3\n");
    EXPECT_EQ(r->errors(), (std::vector<std::string>{
                               "t.sl:4:1: error: #endif without #if",
                               "t.sl:5:1: error: #else without #if",
                               "t.sl:6:2: error: #if needs an expression",
                               "t.sl:9:1: error: macro 'F' takes 2 arguments, got 1",
                               "t.sl:10:2: error: unknown preprocessor directive '#foo'",
                               "t.sl:11:1: error: #error stop here",
                               "t.sl:14:1: error: #else after #else",
                               "t.sl:16:7: error: division by zero in #if expression",
                               "t.sl:18:1: error: unterminated call of macro 'F'",
                           }));
    auto open = pp("#ifdef X\n");
    EXPECT_EQ(open->errors(), std::vector<std::string>{"t.sl:1:1: error: unterminated #if (no #endif before the end of the file)"});
}

namespace {

std::string parseDump(const std::string& src, std::vector<std::string>* errors = nullptr) {
    SourceFiles s;
    Diagnostics d(&s);
    Preprocessor p(s, d, {});
    auto toks = p.runText(src, "p.sl");
    Program prog = parse(toks, d);
    if (errors) *errors = d.headlines();
    else EXPECT_EQ(d.headlines(), std::vector<std::string>{});
    return dump(prog);
}

}  // namespace

TEST(SlParser, ShaderWithLightingAndFunctions) {
    std::string d = parseDump(R"(
#define SQR(x) ((x)*(x))
float luminance(color c; output float maxc) {
    maxc = max(comp(c, 0), max(comp(c, 1), comp(c, 2)));
    return .2126 * comp(c, 0) + .7152 * comp(c, 1) + .0722 * comp(c, 2);
}
surface hatch(float Ka = 1, Kd = .5; color ink = color "rgb" (0, 0, 0);
              string space = "shader"; float widths[3] = {0.1, 0.2, 0.3};
              output varying color edge = 0)
{
    normal Nf = faceforward(normalize(N), I);
    point PP = transform(space, P) * 4;
    uniform float i;
    color C = 0;
    illuminance(P, Nf, PI / 2) {
        C += Cl * (normalize(L) . Nf);
    }
    for (i = 0; i < 3; i += 1) {
        if (comp(PP, 0) - floor(comp(PP, 0)) < SQR(0.5)) break;
        else continue 1;
    }
    vector T = Nf ^ vector (0, 1, 0);
    float m;
    Ci = Os * (Ka * ambient() + Kd * C) * (luminance(Cs, m) > 0.5 ? 1 : -1);
    Oi = Os;
}
)");
    EXPECT_NE(d.find("function float luminance(color c; output float maxc)"), std::string::npos) << d;
    EXPECT_NE(d.find("surface hatch(float Ka = 1; float Kd = 0.5; color ink = color \"rgb\" (0, 0, 0);"), std::string::npos) << d;
    EXPECT_NE(d.find("decl normal Nf = faceforward(normalize(N), I)"), std::string::npos) << d;
    EXPECT_NE(d.find("illuminance P; Nf; (PI / 2)"), std::string::npos) << d;
    EXPECT_NE(d.find("(C += (Cl * (normalize(L) . Nf)))"), std::string::npos) << d;
    EXPECT_NE(d.find("if ((comp(PP, 0) - floor(comp(PP, 0))) < (0.5 * 0.5))"), std::string::npos) << d;
    EXPECT_NE(d.find("continue 1"), std::string::npos) << d;
    EXPECT_NE(d.find("decl vector T = (Nf ^ vector (0, 1, 0))"), std::string::npos) << d;
    EXPECT_NE(d.find("output varying color edge = 0"), std::string::npos) << d;
}

TEST(SlParser, PrecedenceFollowsTheSpec) {
    // '.' binds tighter than '*', which binds tighter than '^', then '+'.
    std::string d = parseDump("surface s() { float x = a + b * c . d ^ e - f; }");
    EXPECT_NE(d.find("decl float x = ((a + ((b * (c . d)) ^ e)) - f)"), std::string::npos) << d;
}

TEST(SlParser, RecoversAndReportsEveryError) {
    std::vector<std::string> errors;
    parseDump("surface s(float Kd) {\n  float x = ;\n  y = 1\n  z = (1, 2);\n  3 = x;\n}\nsurface t() { Ci = 1; }\n",
              &errors);
    EXPECT_EQ(errors, (std::vector<std::string>{
                          "p.sl:1:19: error: shader parameter 'Kd' needs a default value",
                      }));
    errors.clear();
    std::string d = parseDump("surface s() {\n  float x = ;\n  y = 1\n  z = (1, 2);\n  3 = x;\n}\nsurface t() { Ci = 1; }\n", &errors);
    EXPECT_EQ(errors, (std::vector<std::string>{
                          "p.sl:2:13: error: expected an expression, got ';'",
                          "p.sl:4:3: error: expected ';' after the expression, got 'z'",
                          "p.sl:5:5: error: the left side of '=' must be a variable or an array element",
                      }));
    EXPECT_NE(d.find("surface t()"), std::string::npos) << d;  // parsing went on
    errors.clear();
    parseDump("surface s() { z = (1, 2); }", &errors);
    EXPECT_EQ(errors, std::vector<std::string>{"p.sl:1:19: error: a tuple has 3 (point, color...) or 16 (matrix) values, not 2"});
    errors.clear();
    parseDump("surface s() {\n  if (x {\n", &errors);
    ASSERT_FALSE(errors.empty());
    EXPECT_EQ(errors[0], "p.sl:2:9: error: expected ')' after the condition, got '{'");
}
