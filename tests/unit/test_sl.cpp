// The shading language end to end: code generation (golden opcode listings),
// compile errors (exact text), the bytecode file (round trip, stale and corrupt
// files), and the VM through testshade (batched vs one point at a time, -O0 vs
// -O2, defined values, the step budget) and in renders (the analytic matte test).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "inkray/slc/compiler.h"

#include <cfloat>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <OpenImageIO/imageio.h>

#include "compiler.h"
#include "regex_match.h"
#include "scalar_ops.h"
#include "shading/sl_shading.h"
#include "shading/testshade.h"
#include "shading/vm/specialize.h"
#include "temp_dir.h"
#include "test_util.h"

using namespace inkray;
namespace fs = std::filesystem;

namespace {

struct Compiled {
    std::vector<slo::Module> shaders;
    std::vector<std::string> errors;  // headlines
};

Compiled compile(const std::string& src, int opt = 2, const std::string& name = "t.sl") {
    sl::SourceFiles sources;
    sl::Diagnostics diags(&sources);
    sl::CompileOptions o;
    o.optimize = opt;
    sl::CompileOutput out = sl::compileText(src, name, o, sources, diags);
    return {out.shaders, diags.headlines()};
}

// The main code of the first shader, one instruction per line.
std::string listing(const std::string& src, int opt = 2) {
    Compiled c = compile(src, opt);
    EXPECT_TRUE(c.errors.empty()) << (c.errors.empty() ? "" : c.errors[0]);
    if (c.shaders.empty()) return "";
    const slo::Module& m = c.shaders[0];
    std::string s;
    for (uint32_t pc = m.mainBegin; pc < m.mainEnd; ++pc) s += slo::instrText(m, m.code[pc]) + "\n";
    return s;
}

std::string firstError(const std::string& src) {
    Compiled c = compile(src);
    return c.errors.empty() ? "<no error>" : c.errors[0];
}

fs::path shaderDir() { return fs::path(INKRAY_SOURCE_DIR) / "shaders"; }

}  // namespace

// ---------------------------------------------------------------------------
// Code generation

TEST(SlCodegen, GoldenMatte) {
    const std::string src =
        "surface matte(float Ka = 1; float Kd = 1;) {\n"
        "  normal Nf = faceforward(normalize(N), I);\n"
        "  Oi = Os;\n"
        "  Ci = Os * Cs * (Ka * ambient() + Kd * diffuse(Nf));\n"
        "}\n";
    EXPECT_EQ(listing(src),
              "Normalize $t5, N\n"
              "Faceforward Nf, $t5, I, Ng\n"
              "Mov Oi, Os\n"
              "Mul $t13, Os, Cs\n"
              "Ambient $t14\n"
              "Mul $t15, Ka, $t14\n"
              "Diffuse $t16, Nf\n"
              "Mul $t17, Kd, $t16\n"
              "Add $t18, $t15, $t17\n"
              "Mul Ci, $t13, $t18\n");
}

TEST(SlCodegen, ConstantFoldingOnlyAtO2) {
    const std::string src = "surface t() { float a = 1 + 2 * 3; Ci = color(a, a - 7, 2 / 0); }\n";
    EXPECT_EQ(listing(src, 2), "Mov Ci, (7, 0, 0)\n");
    const std::string o0 = listing(src, 0);
    EXPECT_NE(o0.find("Mul"), std::string::npos) << o0;
    EXPECT_NE(o0.find("MakeTriple"), std::string::npos) << o0;
}

TEST(SlCodegen, DeadCodeRemovedAtO2) {
    const std::string src = "surface t() { float unused = sin(u) * 3; Ci = Cs; }\n";
    EXPECT_EQ(listing(src, 2), "Mov Ci, Cs\n");
    EXPECT_NE(listing(src, 0).find("Sin"), std::string::npos);
}

TEST(SlCodegen, BreakBecomesRunFlags) {
    const std::string src =
        "surface t() { float i, x = 0;\n"
        "  for (i = 0; i < 4; i += 1) { if (u > i) break; x += 1; }\n"
        "  Ci = x; }\n";
    EXPECT_EQ(listing(src),
              "Mov x, 0\n"
              "Mov i, 0\n"
              "Mov $break, 0\n"
              "Loop $t7, @7, @13, @16\n"
              "Lt $t5, i, 4\n"
              "Not $t6, $break\n"
              "And $t7, $t5, $t6\n"
              "Gt $t9, u, i\n"
              "If $t9, @10, @10\n"
              "Mov $break, 1\n"
              "Not $t11, $break\n"
              "If $t11, @13, @13\n"
              "Add x, x, 1\n"
              "Not $t13, $break\n"
              "If $t13, @16, @16\n"
              "Add i, i, 1\n"
              "Mov Ci, x\n");
}

TEST(SlCodegen, RatesAreInferred) {
    // `k` only ever holds uniform values; `x` takes a varying one.
    Compiled c = compile("surface t(float Kd = 1;) { float k = Kd * 2; float x = k * u; Ci = x; }\n", 0);
    ASSERT_EQ(c.shaders.size(), 1u);
    for (const slo::Symbol& s : c.shaders[0].symbols) {
        if (s.name == "k") { EXPECT_FALSE(s.varying); }
        if (s.name == "x") { EXPECT_TRUE(s.varying); }
    }
}

TEST(SlCodegen, FunctionsInlineWithOutputParameters) {
    const std::string src =
        "void split(float v; output float lo; output float hi) { lo = floor(v); hi = v - lo; }\n"
        "surface t() { float a, b; split(u * 4, a, b); Ci = color(a, b, 0); }\n";
    EXPECT_EQ(listing(src),
              "Mul $t4, u, 4\n"
              "Floor a, $t4\n"
              "Sub b, $t4, a\n"
              "MakeTriple Ci, a, b, 0\n");
}

TEST(SlCodegen, DerivativesMarkTheirInputs) {
    Compiled c = compile("surface t() { float f = s * 10; Ci = filterwidth(f); }\n");
    ASSERT_EQ(c.shaders.size(), 1u);
    for (const slo::Symbol& sym : c.shaders[0].symbols) {
        if (sym.name == "f" || sym.name == "s") { EXPECT_TRUE(sym.derivs) << sym.name; }
        if (sym.name == "Ci") { EXPECT_FALSE(sym.derivs); }
    }
}

// A value computed after a derivative's argument, in a temporary of the same type,
// takes no neighbour planes (temporaries are not shared between them); the shipped
// hatching shaders mark only their line coordinates' chains.
TEST(SlCodegen, DerivativesStayOnTheirChains) {
    Compiled c = compile("surface t() { float f = (s * 10) * t; float w = filterwidth(f);\n"
                         "  float lit = 0; illuminance(P, N, PI / 2) { lit += comp(Cl, 0) * (normalize(L) . N); }\n"
                         "  Ci = w + (lit * 2) * u; }\n");
    ASSERT_EQ(c.shaders.size(), 1u);
    int marked = 0;
    for (const slo::Symbol& sym : c.shaders[0].symbols) {
        if (sym.name == "f" || sym.name == "s" || sym.name == "t") {
            EXPECT_TRUE(sym.derivs) << sym.name;
        }
        if (sym.name == "lit" || sym.name == "Cl" || sym.name == "L" || sym.name == "u" || sym.name == "w") {
            EXPECT_FALSE(sym.derivs) << sym.name;
        }
        marked += sym.derivs;
    }
    EXPECT_EQ(marked, 4) << "f, s, t and the temporary of s * 10";
}

TEST(SlCodegen, ShaderLibraryCompilesAtBothLevels) {
    int count = 0;
    for (const auto& e : fs::directory_iterator(shaderDir())) {
        if (e.path().extension() != ".sl") continue;
        ++count;
        for (int opt : {0, 2}) {
            sl::SourceFiles sources;
            sl::Diagnostics diags(&sources);
            sl::CompileOptions o;
            o.optimize = opt;
            o.preprocess.includeDirs = {(shaderDir() / "include").string()};
            sl::CompileOutput out = sl::compileFile(e.path().string(), o, sources, diags);
            EXPECT_TRUE(out.ok) << e.path() << " -O" << opt << ": " << (diags.headlines().empty() ? "" : diags.headlines()[0]);
        }
    }
    EXPECT_GE(count, 30);
}

// ---------------------------------------------------------------------------
// Compile errors: exact text.

TEST(SlErrors, Messages) {
    EXPECT_EQ(firstError("surface t() { Ci = x; }"), "t.sl:1:20: error: unknown variable 'x'");
    EXPECT_EQ(firstError("surface t() { color c = point(1, 2, 3); }"),
              "t.sl:1:21: error: assignment to 'c': cannot convert point to color");
    EXPECT_EQ(firstError("surface t() { uniform float k = u; }"),
              "t.sl:1:29: error: cannot assign a varying value to uniform variable 'k'");
    EXPECT_EQ(firstError("surface t() { uniform float k = 0; if (u > 0.5) k = 1; }"),
              "t.sl:1:51: error: cannot assign to uniform variable 'k' under a varying condition");
    EXPECT_EQ(firstError("surface t() { Ci = frobnicate(P); }"), "t.sl:1:20: error: unknown function 'frobnicate'");
    EXPECT_EQ(firstError("surface t() { Ci = sqrt(\"a\"); }"), "t.sl:1:20: error: sqrt(): no version takes (string)");
    EXPECT_EQ(firstError("float f(float x) { return f(x); }\nsurface t() { Ci = f(1); }"),
              "t.sl:1:27: error: recursive call of function 'f': shading-language functions cannot recurse");
    EXPECT_EQ(firstError("surface t() { break; }"), "t.sl:1:15: error: 'break 1' is not inside 1 loop(s)");
    EXPECT_EQ(firstError("surface t() { illuminate(P) { Cl = 1; } }"),
              "t.sl:1:15: error: illuminate is only allowed in light shaders");
    EXPECT_EQ(firstError("surface t() { float a[2] = {1, 2, 3}; }"),
              "t.sl:1:28: error: array 'a' has 2 elements; the initializer has 3");
    // Sizes past what an array holds (16-bit lengths): an error, not a wrapped size.
    EXPECT_EQ(firstError("surface t() { float a[100000]; }"),
              "t.sl:1:23: error: array size 100000 is too large (at most 65535)");
    EXPECT_EQ(firstError("surface t() { float a[1e300]; }"), "t.sl:1:23: error: array size 1e300 is too large (at most 65535)");
    EXPECT_EQ(firstError("surface t() { float a[0.5]; }"),
              "t.sl:1:23: error: expected a positive whole array size, got '0.5'");
    EXPECT_EQ(firstError("surface t() { while (1) { break 1e300; } }"),
              "t.sl:1:33: error: number of loops 1e300 is too large (at most 65535)");
    {
        std::string zeros;
        for (int k = 0; k < 65536; ++k) zeros += k ? ",0" : "0";
        EXPECT_EQ(firstError("surface t() { float a[] = {" + zeros + "}; }"),
                  "t.sl:1:21: error: array 'a' has 65536 elements, more than the 65535 an array holds");
    }
    EXPECT_EQ(firstError("surface t() { E = P; }"), "t.sl:1:17: error: cannot assign to 'E': it is a uniform global");
    EXPECT_EQ(firstError("void g(float x) { x = 1; }\nsurface t() { g(u); }"),
              "t.sl:1:21: error: cannot assign to 'x': it is a parameter not declared output");
    EXPECT_EQ(firstError("surface t() { Ci = P . Cs + 1; }"), "t.sl:1:22: error: operator '.' cannot take point and color");
    EXPECT_EQ(firstError("surface t() { Ci = photonmap(\"map\", P); }"), "t.sl:1:20: error: photonmap(): not supported by inkray");
    EXPECT_EQ(firstError("surface t() { Ci = occlusion(P, N, 4, \"distribution\", \"gaussian\"); }"),
              "t.sl:1:20: error: occlusion(): \"distribution\" is \"cosine\" or \"uniform\", not \"gaussian\"");
    EXPECT_EQ(firstError("surface t() { Ci = spline(\"bezier\", u, 0, 1, 2, 3, 4); }"),
              "t.sl:1:20: error: spline(): the bezier basis needs 3k + 4 values (got 5)");
    EXPECT_EQ(firstError("surface t() { Ci = spline(\"cubic\", u, 0, 1, 2, 3); }"),
              "t.sl:1:20: error: spline(): unknown basis \"cubic\" (catmull-rom, bezier, bspline, hermite, power, linear or constant)");
    EXPECT_EQ(firstError("surface t(string b = \"linear\") { Ci = spline(b, u, 0, 1, 2, 3); }"),
              "t.sl:1:39: error: spline(): the basis must be a constant string");
    EXPECT_EQ(firstError("surface t() { Ci = spline(u, 0, 1, 2); }"),
              "t.sl:1:20: error: spline(): the catmull-rom basis needs at least 4 values (got 3)");
    EXPECT_EQ(firstError("surface t() { string names[2] = {\"a\", \"b\"}; string n = names[u * 2]; }"),
              "t.sl:1:64: error: a varying index into a string array: strings are uniform");
    EXPECT_EQ(firstError("float helper() { return 1; }"),
              "t.sl:1:1: error: no shader definition (surface, light, displacement, volume or imager) in the file");
}

// Hostile nesting ends in an error, not a stack overflow (issue 18): parentheses,
// unary operators, statements, and long chains of operators, which make a deep
// tree without deep parsing.
TEST(SlErrors, NestingIsCapped) {
    auto starts = [](const std::string& msg, const std::string& prefix) { return msg.rfind(prefix, 0) == 0; };
    const std::string parens = "surface t() { Ci = " + std::string(30000, '(') + "1" + std::string(30000, ')') + "; }";
    EXPECT_TRUE(starts(firstError(parens), "t.sl:1:")) << firstError(parens);
    EXPECT_NE(firstError(parens).find(": error: expression nested deeper than 256"), std::string::npos);
    const std::string minus = "surface t() { Ci = " + std::string(50000, '-') + "1; }";
    EXPECT_NE(firstError(minus).find(": error: expression nested deeper than 256"), std::string::npos);
    std::string chain = "surface t() { float x = 1; Ci = x";
    for (int i = 0; i < 100000; ++i) chain += "+x";
    EXPECT_NE(firstError(chain + "; }").find(": error: expression nested deeper than 1000 (operators included)"),
              std::string::npos);
    const std::string blocks = "surface t() { " + std::string(5000, '{') + std::string(5000, '}') + " }";
    EXPECT_NE(firstError(blocks).find(": error: statements nested deeper than 256"), std::string::npos);
    // What real shaders nest stays well inside.
    std::string fine = "surface t() { float x = 1; Ci = " + std::string(200, '(') + "x";
    for (int i = 0; i < 200; ++i) fine += "+x)";
    EXPECT_EQ(firstError(fine + "; }"), "<no error>");
}

// Compiler bombs end in errors (issue 18 item 2): a function-like macro that
// doubles at every level, includes of devices and FIFOs, and functions whose
// inlining doubles at every level.
TEST(SlErrors, BombsAreCapped) {
    std::string bomb = "#define A0(x) x x\n";
    for (int i = 1; i < 40; ++i) bomb += "#define A" + std::to_string(i) + "(x) A" + std::to_string(i - 1) + "(A" + std::to_string(i - 1) + "(x))\n";
    bomb += "surface t() { float y = A39(1 +) 0; Ci = y; }\n";
    EXPECT_EQ(firstError(bomb), "t.sl:41:25: error: macro expansion of 'A1' is too large (over 4194304 tokens)");
    EXPECT_EQ(firstError("#include \"/dev/zero\"\nsurface t() { Ci = 1; }\n"),
              "t.sl:1:10: error: #include '/dev/zero' is not a shader source (.h, .sl, .slh)");
    {  // a FIFO named as a header would block a reader forever
        const std::string dir = ::testing::TempDir() + "/inkray_include_fifo";
        std::filesystem::create_directories(dir);
        std::filesystem::remove(dir + "/pipe.h");
        ASSERT_EQ(mkfifo((dir + "/pipe.h").c_str(), 0600), 0);
        EXPECT_EQ(firstError("#include \"" + dir + "/pipe.h\"\nsurface t() { Ci = 1; }\n"),
                  "t.sl:1:10: error: #include '" + dir + "/pipe.h' is not a regular file");
    }
    std::string calls = "float f0(float x) { return x * 2; }\n";
    for (int i = 1; i < 40; ++i)
        calls += "float f" + std::to_string(i) + "(float x) { return f" + std::to_string(i - 1) + "(x) + f" + std::to_string(i - 1) + "(x + 1); }\n";
    calls += "surface t() { Ci = f39(u); }\n";
    EXPECT_EQ(firstError(calls), "t.sl:41:1: error: shader 't' is larger than 2097152 instructions once its function calls are inlined");
}

// The source line under a diagnostic: whole when short; a window around the column
// when long, the caret under the same character.
TEST(SlErrors, QuotedSourceLines) {
    EXPECT_EQ(slc::quoteSourceLine("Ci = x;", 6), (std::pair<std::string, std::string>{"Ci = x;", "     ^"}));
    EXPECT_EQ(slc::quoteSourceLine("\tCi = x;", 7).second, "\t     ^");
    std::string line(1000, 'a');
    line[500] = 'X';
    const auto [shown, caret] = slc::quoteSourceLine(line, 501);
    EXPECT_LE(shown.size(), 170u);
    EXPECT_EQ(shown.substr(0, 3), "...");
    EXPECT_EQ(shown.substr(shown.size() - 3), "...");
    EXPECT_EQ(shown[caret.size() - 1], 'X');
}

TEST(SlErrors, SeveralErrorsInOneFile) {
    Compiled c = compile("surface t() {\n  Ci = a;\n  Oi = b;\n  float x = \"s\";\n}\n");
    ASSERT_EQ(c.errors.size(), 3u);
    EXPECT_EQ(c.errors[0], "t.sl:2:8: error: unknown variable 'a'");
    EXPECT_EQ(c.errors[1], "t.sl:3:8: error: unknown variable 'b'");
    EXPECT_EQ(c.errors[2], "t.sl:4:9: error: assignment to 'x': cannot convert string to float");
}

// ---------------------------------------------------------------------------
// The .slo file

TEST(SlBytecode, RoundTripAndRejections) {
    Compiled c = compile("surface t(float Kd = 0.5; output varying color edge = 0;) { edge = color(N); Ci = Kd * Cs; }\n");
    ASSERT_EQ(c.shaders.size(), 1u);
    const std::string bytes = slo::serialize(c.shaders[0]);
    EXPECT_EQ(slo::disassemble(slo::deserialize(bytes)), slo::disassemble(c.shaders[0]));
    auto rejection = [](const std::string& b) {
        try {
            slo::deserialize(b);
        } catch (const slo::BytecodeError& e) {
            return std::string(e.what());
        }
        return std::string("<accepted>");
    };
    std::string corrupt = bytes;
    corrupt[corrupt.size() - 5] ^= 0x40;
    EXPECT_EQ(rejection(corrupt), "corrupt compiled shader (checksum mismatch)");
    // A file from another opcode table: intact, but of another version.
    std::string stale = bytes;
    const uint32_t other = slo::kBytecodeVersion ^ 0x00010000u;
    for (int k = 0; k < 4; ++k) stale[8 + size_t(k)] = char((other >> (8 * k)) & 0xff);
    EXPECT_EQ(rejection(stale), "stale compiled shader: bytecode version " + slo::versionText(other) +
                                    ", this renderer reads " + slo::versionText(slo::kBytecodeVersion) +
                                    "; recompile it with slc");
    // Damage wins over the version: a corrupt file of another version is corrupt.
    corrupt.replace(8, 4, stale.substr(8, 4));
    EXPECT_EQ(rejection(corrupt), "corrupt compiled shader (checksum mismatch)");
    EXPECT_EQ(rejection(bytes.substr(0, bytes.size() / 2)), "truncated file");
    EXPECT_EQ(rejection("hello"), "not a compiled shader (bad magic)");
    // A well-formed file with a bad operand: the verifier names the instruction.
    slo::Module bad = c.shaders[0];
    bad.args[bad.code[bad.mainBegin].arg + 1] = 999;
    EXPECT_EQ(rejection(slo::serialize(bad)), "invalid bytecode: instruction " + std::to_string(bad.mainBegin) +
                                                  " (Mov at t.sl:1): register 999 out of range");
    // Found by vm_fuzz: an instruction no range reaches was never checked; now it is
    // refused (the renderer reads the whole code when it specializes a shader).
    slo::Module stray = c.shaders[0];
    stray.code.push_back(stray.code[stray.mainBegin]);
    EXPECT_EQ(rejection(slo::serialize(stray)), "invalid bytecode: instruction " + std::to_string(stray.code.size() - 1) +
                                                    " (Mov at t.sl:1): outside the main code and every parameter's default code");
    // Found by vm_fuzz: an option name that is not a string (the handlers read names
    // as strings) is refused, for every opcode with name, value pairs.
    Compiled o = compile("surface t() { Ci = occlusion(P, N, 4, \"maxdist\", 2) + float texture(\"x.tx\", s, t, \"blur\", 0.1); }\n");
    ASSERT_EQ(o.shaders.size(), 1u);
    for (slo::Op op : {slo::Op::Occlusion, slo::Op::Texture}) {
        slo::Module m = o.shaders[0];
        size_t pc = 0;
        while (pc < m.code.size() && m.code[pc].op != op) ++pc;
        ASSERT_LT(pc, m.code.size());
        m.args[m.code[pc].arg + 4] = m.args[m.code[pc].arg + 5];  // the name operand: now a number
        EXPECT_NE(rejection(slo::serialize(m)).find("operand types: name, value pairs"), std::string::npos)
            << slo::opInfo(op).name;
    }
}

// ---------------------------------------------------------------------------
// The VM through testshade

namespace {

shading::TestShadeResult shadeSource(const std::string& src, int width = 0, int opt = 2, int res = 12) {
    const std::string name = "case" + std::to_string(std::hash<std::string>()(src) % 100000);
    const fs::path dir = inkray::testing::tempDir("sl_" + name + "_" + std::to_string(width) + std::to_string(opt));
    std::ofstream(dir / (name + ".sl")) << src;
    shading::TestShadeOptions o;
    o.xres = o.yres = res;
    o.width = width;
    o.optimize = opt;
    o.searchPath = {dir.string(), shaderDir().string()};
    return shading::testShade(name, o);
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

// Every opcode family, batched and one point at a time, -O0 and -O2: the same bits.
// The opcode table is the one list: operand roles, operand counts, the folder's
// kernels and the bytecode version all come from it.
TEST(SlBytecode, TableDrivesRolesKernelsAndVersion) {
    using slo::Op;
    using slo::Role;
    // PNoise "wrrr?r?": d, x, (y), period x, (period y): 3 to 5 operands.
    EXPECT_EQ(slo::minOperands(Op::PNoise), 3);
    EXPECT_EQ(slo::maxOperands(Op::PNoise), 5);
    EXPECT_EQ(slo::operandRole(Op::PNoise, 0), Role::Write);
    EXPECT_EQ(slo::operandRole(Op::PNoise, 4), Role::Read);
    EXPECT_EQ(slo::maxOperands(Op::Texture), -1);  // "wsrr*"
    EXPECT_EQ(slo::operandRole(Op::Texture, 1), Role::String);
    EXPECT_EQ(slo::operandRole(Op::Texture, 9), Role::Read);
    EXPECT_EQ(slo::operandRole(Op::SetComp, 0), Role::ReadWrite);
    EXPECT_EQ(slo::operandRole(Op::Loop, 3), Role::Jump);
    // Every control opcode ends with the jump to the end of its region.
    for (size_t o = 0; o < slo::kOpCount; ++o) {
        if (slo::hasFlag(Op(o), slo::kControl)) {
            EXPECT_EQ(slo::operandRole(Op(o), slo::maxOperands(Op(o)) - 1), Role::Jump) << slo::opInfo(Op(o)).name;
        }
    }
    // The folder and the VM share the kernels, with the documented defined values.
    float r = -1;
    const float div[2] = {1, 0}, lg[1] = {-1}, st[2] = {0.5f, 0.5f};
    EXPECT_TRUE(slo::scalar::apply(Op::Div, div, r));
    EXPECT_EQ(r, 0.f);
    EXPECT_TRUE(slo::scalar::apply(Op::Log, lg, r));
    EXPECT_EQ(r, -FLT_MAX);
    EXPECT_TRUE(slo::scalar::apply(Op::Step, st, r));
    EXPECT_EQ(r, 1.f);
    EXPECT_FALSE(slo::scalar::apply(Op::Dot, st, r));  // not per component
    EXPECT_EQ(slo::scalar::clampedIndex(2.7f, 3), 2);
    EXPECT_EQ(slo::scalar::clampedIndex(std::nanf(""), 3), 0);
    // The version is the table's hash: recomputing it from the rows at run time
    // gives the compiled-in one, and a changed row would change it.
    uint32_t h = 2166136261u;
    for (size_t o = 0; o < slo::kOpCount; ++o) {
        const slo::OpInfo& info = slo::opInfo(Op(o));
        h = slo::fnv1a(h, info.name);
        h = slo::fnv1a(h, info.signature);
        h = (h ^ uint32_t(info.shape)) * 16777619u;
        h = (h ^ info.flags) * 16777619u;
    }
    EXPECT_EQ(h, slo::opcodeTableHash());
    uint32_t changed = slo::fnv1a(2166136261u, "Nop");
    changed = slo::fnv1a(changed, "w");  // Nop with another signature
    EXPECT_NE(changed, slo::fnv1a(slo::fnv1a(2166136261u, "Nop"), ""));
    EXPECT_EQ(slo::versionText(slo::kBytecodeVersion).size(), 8u);
}

TEST(SlVm, BatchedEqualsOneAtATimeAndO0EqualsO2) {
    const char* exprs[] = {
        "color(u + v, u - v, u * v)", "color(u / (v - 0.5), mod(u * 7, 0.3), -u)", "color(min(u, v), max(u, v), pow(u, 2.5))",
        "color(atan(u, v - 0.5), log(u, 2), step(0.5, u))", "color(clamp(u * 2 - 0.5, 0, 1), mix(u, v, 0.3), smoothstep(0.2, 0.8, v))",
        "color(sin(u * 7), cos(v * 7), tan(u))", "color(asin(u), acos(v), atan(u * 3))", "color(exp(u), log(v), sqrt(u - 0.3))",
        "color(inversesqrt(u), abs(u - 0.5), sign(v - 0.5))", "color(floor(u * 5), ceil(v * 5), round(u * 5))",
        "color(radians(u * 90), degrees(v), u > 0.5 ? 1 : 0)", "color(u == v, u != v, u <= v && v < 0.7 || u >= 0.9 || !(v > 0.2))",
        "color(P . N, length(P), distance(P, point(0.2, 0.1, 0)))", "color(normalize(P ^ vector(0.3, 1, 0.2)))",
        "color(faceforward(N, I) + reflect(normalize(I), N))", "color(refract(normalize(I), N, 0.7))",
        "color(comp(P, 0), xcomp(P) * ycomp(P), zcomp(N))",
        "color(transform(\"camera\", P)) + color(vtransform(\"world\", \"camera\", vector(1, 0, 0)))",
        "color(ntransform(\"camera\", N))", "color(noise(P * 3), noise(u * 5), noise(u * 4, v * 4))",
        "color noise(P * 4) + color noise(P, u) * 0.5", "color(pnoise(u * 8, 4), cellnoise(P * 4), cellnoise(u * 3))",
        "color \"hsv\" (u, v, 1)", "ctransform(\"hsl\", color(u, v, 0.5))", "color(spline(u, 0, 1, 0.3, 0.9, 0.2, 1))",
        "color(match(\"a.c\", \"xabcx\"), spline(\"bezier\", u, 0, 1, 0.2, 1), spline(\"hermite\", v, 0, 1, 1, 0))",
        "color(filterwidth(u * 10), area(P) * 100, Du(u * 3))", "color(Dv(v * v), Deriv(u * u, u), depth(P))",
        "diffuse(N) + 0.5 * specular(N, -normalize(I), 0.2) + phong(N, -normalize(I), 10) + ambient()",
        "specularbrdf(vector(0, 0, -1), N, -normalize(I), 0.3)", "color(random())",
        "color(determinant(matrix(2) * matrix(u)), comp(translate(matrix(1), vector(u, 0, 0)), 3, 0), 0)",
        "color(comp(rotate(scale(matrix(1), vector(2, 1, 1)), u, vector(0, 0, 1)), 0, 1))",
        "color(filterstep(0.5, u), filterstep(0.3, v, v + 0.1), 0)", "transmission(P, P + vector(0, 0, -1))",
    };
    // Statements for the opcodes an expression alone does not reach.
    const char* bodies[] = {
        "float kr, kt; vector R, T; fresnel(normalize(I), N, 0.6, kr, kt, R, T); Ci = color(kr, kt, comp(R, 0) + comp(T, 1));",
        "matrix m = matrix(1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 3, 0, u, v, 0, 1); matrix mi = 1 / m;"
        " Ci = color(comp(mi, 3, 0), comp(m * mi, 1, 1), determinant(mi));",
        "matrix m = 1; setcomp(m, 0, 1, u); color c = 0; setcomp(c, 1, v); setxcomp(c, u); Ci = c + comp(m, 0, 1);",
        "float a[4] = {u, v, u * v, 1}; float i = floor(u * 4); a[i] = 7; Ci = color(a[i], a[floor(v * 4)], spline(u, a));",
        "Ci = ctransform(\"hsv\", \"xyz\", color(u, v, 0.5)) + ctransform(\"YIQ\", color(u, v, 1)) + color \"xyY\" (0.3, 0.3, v);",
        "Ci = color(pnoise(P * 4, vector(2, 2, 2)), pnoise(u * 4, v * 4, 2, 2), cellnoise(u * 4, v * 4))"
        " + color noise(P * 3, u) + color cellnoise(P * 2, v) + color pnoise(P * 3, u * 2, vector(2, 2, 2), 2);",
        "uniform float k = 1; string s = format(\"%g\", k); Ci = color(s == \"1\", concat(\"a\", s) != \"a0\", u);",
        "float f = 0, g = 0; uniform float ok = attribute(\"Sides\", f); Ci = color(ok * f, option(\"Frame\", g), g);",
        "float s = 0; illuminance(P) { s += shadow(\"raytrace\", P); } Ci = color(s) + trace(P, N) + color(calculatenormal(P));",
        "Ci = color(occlusion(P, N, 8, \"maxdist\", 2)) + indirectdiffuse(P, N, 8, \"coneangle\", 0.5);",
        "float h = 0; vector d = 0; gather(\"samplepattern\", P, N, 0.5, 4, \"ray:direction\", d) h += comp(d, 0);"
        " color c = 0; gather(\"illuminance\", P, N, 0.5, 2, \"surface:Ci\", c, \"maxdist\", 3) h += 1; else h -= 1;"
        " Ci = color(h, comp(d, 1), comp(c, 0));",
    };
    std::vector<std::string> sources;
    for (const char* e : exprs) sources.push_back(std::string("surface t() { Ci = ") + e + "; }\n");
    for (const char* b : bodies) sources.push_back(std::string("surface t() { ") + b + " }\n");
    std::set<slo::Op> seen;
    for (const std::string& src : sources) {
        auto batched = shadeSource(src, 0, 2);
        ASSERT_TRUE(batched.ok) << src << ": " << batched.messages;
        auto single = shadeSource(src, 1, 2);
        auto o0 = shadeSource(src, 0, 0);
        EXPECT_TRUE(sameBits(batched.Ci, single.Ci)) << "batched vs one at a time: " << src;
        EXPECT_TRUE(sameBits(batched.Ci, o0.Ci)) << "-O2 vs -O0: " << src;
        for (int opt : {0, 2})
            for (const slo::Module& m : compile(src, opt).shaders)
                for (const slo::Instr& in : m.code) seen.insert(in.op);
    }
    // Every opcode is exercised, but for those with tests of their own.
    const std::set<slo::Op> elsewhere = {
        slo::Op::Nop,                                          // never emitted
        slo::Op::If, slo::Op::Loop,                            // SlVm.ControlFlowMasks
        slo::Op::Illuminate, slo::Op::Solar,                   // light shaders: the render cases
        slo::Op::Texture, slo::Op::Environment,                // SlVm.TexturesThroughOiio (a file)
        slo::Op::Printf,                                       // prints
        slo::Op::LightSource, slo::Op::SurfaceParam,           // SlVm.LightShaderOutputsAndSurfaceMessages
        slo::Op::RendererInfo,                                 // SlVm.OutputParametersAndMessages
    };
    for (size_t o = 0; o < slo::kOpCount; ++o)
        if (!seen.count(slo::Op(o)) && !elsewhere.count(slo::Op(o)))
            ADD_FAILURE() << "opcode " << slo::opInfo(slo::Op(o)).name << " is not exercised";
}

// Noise of a dense run (vectorized loops) and of a partial one (one point at a
// time) are the same function: same bits.
TEST(SlVm, NoiseSameUnderMasks) {
    const std::string src =
        "surface t() {\n"
        "  color a = noise(P * 7.3); float fa = noise(u * 5.1, v * 3.3); float ga = noise(u * 9.7);\n"
        "  color b = 0; float fb = 0, gb = 0;\n"
        "  if (u > 0.3) { b = noise(P * 7.3); fb = noise(u * 5.1, v * 3.3); gb = noise(u * 9.7); }\n"
        "  Ci = u > 0.3 ? color(a == b, fa == fb, ga == gb) : color(1);\n"
        "}\n";
    auto r = shadeSource(src, 0, 2, 16);
    ASSERT_TRUE(r.ok) << r.messages;
    for (float c : r.Ci) ASSERT_EQ(c, 1.f);
}

TEST(SlVm, ControlFlowMasks) {
    // Varying if/else, loops with break and continue, an inlined function with an
    // early return: each point takes its own path.
    const std::string src =
        "float f(float x) { if (x > 0.5) return 1; return 0.25; }\n"
        "surface t() {\n"
        "  float n = 0, i;\n"
        "  for (i = 0; i < 10; i += 1) {\n"
        "    if (i >= u * 10) break;\n"
        "    if (mod(i, 2) == 1) continue;\n"
        "    n += 1;\n"
        "  }\n"
        "  float w = 0; while (w < v * 3) w += 1;\n"
        "  float j, k, m = 0;\n"
        "  for (j = 0; j < 4; j += 1) for (k = 0; k < 4; k += 1) {\n"
        "    if (k > j) continue 2;\n"
        "    if (j + k > u * 8) break 2;\n"
        "    m += 1;\n"
        "  }\n"
        "  Ci = color(n, w, f(u)) + color(0, 0, m * 10);\n"
        "}\n";
    for (int width : {0, 1, 5}) {
        auto r = shadeSource(src, width, 2, 10);
        ASSERT_TRUE(r.ok) << r.messages;
        for (int y = 0; y < 10; ++y)
            for (int x = 0; x < 10; ++x) {
                const float u = (x + 0.5f) / 10, v = 1 - (y + 0.5f) / 10;
                float n = 0;
                for (int i = 0; i < 10; ++i) {
                    if (i >= u * 10) break;
                    if (i % 2 == 1) continue;
                    n += 1;
                }
                float w = 0;
                while (w < v * 3) w += 1;
                float m = 0;
                for (int j = 0; j < 4; ++j)
                    for (int k = 0; k < 4; ++k) {
                        if (k > j) break;            // continue 2: the next j
                        if (j + k > u * 8) goto out;  // break 2
                        m += 1;
                    }
            out:
                const float* c = &r.Ci[size_t(y * 10 + x) * 3];
                EXPECT_EQ(c[0], n) << x << "," << y;
                EXPECT_EQ(c[1], w) << x << "," << y;
                EXPECT_EQ(c[2], (u > 0.5f ? 1.f : 0.25f) + m * 10) << x << "," << y;
            }
    }
}

TEST(SlVm, DefinedValuesInsteadOfTraps) {
    auto r = shadeSource("surface t() { Ci = color(1 / (u - u), sqrt(-u), log(-u)) + color(mod(u, 0), asin(2), inversesqrt(-1)); }\n");
    ASSERT_TRUE(r.ok) << r.messages;
    EXPECT_EQ(r.Ci[0], 0.f + 0.f);
    EXPECT_EQ(r.Ci[1], 0.f + float(M_PI / 2));
    EXPECT_EQ(r.Ci[2], -FLT_MAX + 0.f);
}

// spline() in every basis against values worked out by hand from RISpec's matrices.
TEST(SlVm, SplineBases) {
    auto three = [](const std::string& a, const std::string& b, const std::string& c) {
        auto r = shadeSource("surface t() { Ci = color(" + a + ", " + b + ", " + c + "); }\n", 0, 2, 2);
        EXPECT_TRUE(r.ok) << r.messages;
        return r.ok ? std::vector<float>{r.Ci[0], r.Ci[1], r.Ci[2]} : std::vector<float>{0, 0, 0};
    };
    // Catmull-Rom passes through its inner values; linear data stays linear.
    auto v = three("spline(0, 5, 1, 2, 7)", "spline(\"catmull-rom\", 0.5, 0, 1, 2, 3)", "spline(\"catmullrom\", 1, 5, 1, 2, 7)");
    EXPECT_NEAR(v[0], 1, 1e-6);
    EXPECT_NEAR(v[1], 1.5, 1e-6);
    EXPECT_NEAR(v[2], 2, 1e-6);
    // Bezier: end points, and (0 1 1 0) at 1/2 is 3/4; a second segment starts 3 values on.
    v = three("spline(\"bezier\", 0.5, 0, 0, 1, 1)", "spline(\"bezier\", 0.5, 0, 1, 1, 0)", "spline(\"bezier\", 0.75, 0, 0, 0, 4, 8, 8, 8)");
    EXPECT_NEAR(v[0], 0.5, 1e-6);
    EXPECT_NEAR(v[1], 0.75, 1e-6);
    EXPECT_NEAR(v[2], (4 + 3 * 8 + 3 * 8 + 8) / 8.0, 1e-5);  // (4 8 8 8) at 1/2
    // B-spline: (p0 + 4 p1 + p2) / 6 at the start of a segment, (p1 + 4 p2 + p3) / 6 at its end.
    v = three("spline(\"bspline\", 0, 0, 6, 12, 30)", "spline(\"b-spline\", 1, 0, 6, 12, 30)", "spline(\"bspline\", 0.5, 0, 6, 12, 18)");
    EXPECT_NEAR(v[0], (0 + 24 + 12) / 6.0, 1e-5);
    EXPECT_NEAR(v[1], (6 + 48 + 30) / 6.0, 1e-5);
    EXPECT_NEAR(v[2], 9, 1e-5);
    // Hermite (p0 r0 p1 r1): from 0 to 1 with unit slopes is the straight line;
    // a second segment starts 2 values on.
    v = three("spline(\"hermite\", 0.5, 0, 1, 1, 1)", "spline(\"hermite\", 0.25, 0, 0, 1, 0)", "spline(\"hermite\", 1, 0, 0, 1, 0, 5, 0)");
    EXPECT_NEAR(v[0], 0.5, 1e-6);
    EXPECT_NEAR(v[1], 3 * 0.0625 - 2 * 0.015625, 1e-6);
    EXPECT_NEAR(v[2], 5, 1e-6);
    // Power: the values are the coefficients of u^3, u^2, u, 1. Linear and constant
    // use the inner values, as Catmull-Rom does.
    v = three("spline(\"power\", 0.5, 1, 0, 0, 2)", "spline(\"linear\", 0.25, 9, 0, 4, 8, 9)", "spline(\"constant\", 0.6, 9, 1, 2, 3, 9)");
    EXPECT_NEAR(v[0], 2.125, 1e-6);
    EXPECT_NEAR(v[1], 2, 1e-6);
    EXPECT_NEAR(v[2], 2, 1e-6);
    // The array form, and colours.
    auto r = shadeSource("surface t() { float k[4] = {0, 0, 1, 1}; color c[4] = {0, color(0, 1, 2), color(2, 3, 4), 0};\n"
                         "  Ci = color(spline(\"bezier\", 0.5, k), 0, 0) + spline(\"linear\", 0.5, c); }\n", 0, 2, 2);
    ASSERT_TRUE(r.ok) << r.messages;
    EXPECT_NEAR(r.Ci[0], 0.5 + 1, 1e-6);
    EXPECT_NEAR(r.Ci[1], 2, 1e-6);
    EXPECT_NEAR(r.Ci[2], 3, 1e-6);
}

// random() is uniform where its value goes to a uniform variable (RSL's rule, common
// in debug shaders): one value for the whole run, another for each call; varying
// elsewhere.
TEST(SlVm, UniformRandom) {
    auto r = shadeSource("surface t() { uniform color c = color(random(), random(), random());\n"
                         "  uniform float k; k = random(); float v = random();\n"
                         "  Ci = u < 0.5 ? c : color(k, v, 0); }\n", 0, 2, 8);
    ASSERT_TRUE(r.ok) << r.messages;
    const float* first = &r.Ci[0];
    EXPECT_NE(first[0], first[1]);
    EXPECT_NE(first[1], first[2]);
    std::set<float> ks, vs;
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) {
            const float* c = &r.Ci[3 * size_t(y * 8 + x)];
            if (x < 4) {
                for (int k = 0; k < 3; ++k) EXPECT_EQ(c[k], first[k]) << x << "," << y;
            } else {
                ks.insert(c[0]), vs.insert(c[1]);
                EXPECT_GE(c[0], 0.f);
                EXPECT_LT(c[0], 1.f);
            }
        }
    EXPECT_EQ(ks.size(), 1u);
    EXPECT_GT(vs.size(), 20u);
    EXPECT_EQ(firstError("surface t() { uniform float k = random() + u; }"),
              "t.sl:1:29: error: cannot assign a varying value to uniform variable 'k'");
}

// match(): POSIX extended regular expressions found anywhere in the subject, with
// patterns built at run time too (message passing names lights and objects).
TEST(SlVm, MatchRegularExpressions) {
    auto r = shadeSource("surface t(string who = \"keylight_02\") {\n"
                         "  float a = match(\"light_[0-9]+$\", who), b = match(\"^fill\", who);\n"
                         "  float c = match(concat(\"key\", \"(light)?\"), who) + match(\"(a|b)*c{2}\", \"xxabacc\");\n"
                         "  Ci = color(a, b, c); }\n", 0, 2, 2);
    ASSERT_TRUE(r.ok) << r.messages;
    EXPECT_EQ(r.Ci[0], 1.f);
    EXPECT_EQ(r.Ci[1], 0.f);
    EXPECT_EQ(r.Ci[2], 2.f);
    // A bad pattern: at compile time when it is a constant, at run time otherwise.
    EXPECT_EQ(firstError("surface t() { Ci = match(\"([a-z\", \"abc\"); }").rfind("t.sl:1:20: error: match(): bad regular expression \"([a-z\": ", 0), 0u);
    ::testing::internal::CaptureStderr();
    shadeSource("surface t(string p = \"(\") { Ci = match(concat(p, \"x\"), \"x\"); }\n", 0, 2, 2);
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_NE(err.find("match(): bad regular expression \"(x\""), std::string::npos) << err;
    EXPECT_EQ(firstError("surface t() { Ci = match(1, \"a\"); }"), "t.sl:1:20: error: match(): no version takes (float, string)");
    // Repetitions that expand past the automaton's cap are refused, at compile time
    // and at run time (a shader must not be able to take the memory or the time).
    EXPECT_EQ(firstError("surface t() { Ci = match(\"(a{99}){99}\", \"a\"); }"),
              "t.sl:1:20: error: match(): the regular expression \"(a{99}){99}\" is too complex (its repetitions "
              "expand to more than 4096 states)");
    EXPECT_LT(slo::regexStatesEstimate("light_[0-9]+$"), 20u);
    EXPECT_GT(slo::regexStatesEstimate("(a{99}){99}"), 9000u);
    EXPECT_GT(slo::regexStatesEstimate("[[:alpha:]]{3000}"), 4096u);
    ::testing::internal::CaptureStderr();
    shadeSource("surface t(string p = \"(x{70}\") { Ci = match(concat(p, \"){70}\"), \"x\"); }\n", 0, 2, 2);
    const std::string complex = ::testing::internal::GetCapturedStderr();
    EXPECT_NE(complex.find("is too complex"), std::string::npos) << complex;
    EXPECT_EQ(firstError("surface t() { Ci = rayinfo(\"depth\", 0); }"), "t.sl:1:20: error: rayinfo(): not supported by inkray");
    // gather is a loop statement with outputs of fixed types.
    EXPECT_EQ(firstError("surface t() { float x = gather(\"illuminance\", P, N, 1, 4); Ci = x; }"),
              "t.sl:1:25: error: gather(): a loop statement, not a function: gather (category, P, dir, angle, samples, "
              "...) statement [else statement]");
    EXPECT_EQ(firstError("surface t() { gather(\"photon\", P, N, 1, 4) Ci = 1; }"),
              "t.sl:1:22: error: gather(): the category must be \"illuminance\" or \"samplepattern\"");
    EXPECT_EQ(firstError("surface t() { float l; gather(\"illuminance\", P, N, 1, 4, \"ray:speed\", l) Ci = 1; }"),
              "t.sl:1:58: error: gather(): unknown parameter \"ray:speed\" (outputs: surface:Ci, surface:Oi, ray:length, "
              "ray:direction, ray:origin, primitive:P, primitive:N, primitive:Ng; options: maxdist, bias, distribution)");
    EXPECT_EQ(firstError("surface t() { float c; gather(\"illuminance\", P, N, 1, 4, \"surface:Ci\", c) Ci = c; }"),
              "t.sl:1:72: error: gather(): \"surface:Ci\" is a triple, not float");
    EXPECT_EQ(firstError("surface t() { color c; gather(\"samplepattern\", P, N, 1, 4, \"surface:Ci\", c) Ci = c; }"),
              "t.sl:1:60: error: gather(): \"samplepattern\" traces no rays, so \"surface:Ci\" has no value; only "
              "ray:direction and ray:origin");
    EXPECT_EQ(firstError("surface t() { gather(\"illuminance\", P, N, 1) Ci = 1; }"),
              "t.sl:1:46: error: gather takes (category, P, dir, angle, samples, ...)");
}

TEST(SlVm, StepBudgetStopsEndlessLoops) {
    auto r = shadeSource("surface stuck() {\n  float x = 0;\n  while (x < 1) { x *= 1; }\n  Ci = x;\n}\n", 0, 2, 4);
    EXPECT_FALSE(r.ok);  // the run's own diagnostics counted the error
    // The default surface shades those points instead: lit, not black.
    EXPECT_GT(r.Ci[0], 0.1f);
}

TEST(SlVm, OutputParametersAndMessages) {
    const fs::path dir = inkray::testing::tempDir("sl_outs");
    std::ofstream(dir / "outs.sl") << "surface outs(output varying color edge = 0; output varying float f = 0;) {\n"
                                             "  edge = color(u, v, 0); f = 2;\n"
                                             "  string r = \"\"; float ok = rendererinfo(\"renderer\", r);\n"
                                             "  uniform float fmt[3]; option(\"Format\", fmt);\n"
                                             "  string f = format(\"%d-%s\", fmt[0], concat(\"a\", \"b\"));\n"
                                             "  Ci = color(ok * (r == \"inkray\"), fmt[0], f == \"4-ab\"); }\n";
    shading::TestShadeOptions o;
    o.xres = o.yres = 4;
    o.searchPath = {dir.string(), shaderDir().string()};
    o.outputs = {"edge", "f"};
    auto r = shading::testShade("outs", o);
    ASSERT_TRUE(r.ok) << r.messages;
    ASSERT_EQ(r.outputComps[0], 3);
    ASSERT_EQ(r.outputComps[1], 1);
    EXPECT_FLOAT_EQ(r.outputs[0][0], 0.125f);
    EXPECT_FLOAT_EQ(r.outputs[1][5], 2.f);
    EXPECT_EQ(r.Ci[0], 1.f);
    EXPECT_EQ(r.Ci[1], 4.f);
    EXPECT_EQ(r.Ci[2], 1.f);
}

TEST(SlVm, TexturesThroughOiio) {
    // A 16x16 texture: red on the left half, blue on the right.
    const fs::path dir = inkray::testing::tempDir("sl_texture");
    const std::string file = (dir / "halves.exr").string();
    {
        OIIO::ImageSpec spec(16, 16, 3, OIIO::TypeDesc::FLOAT);
        std::vector<float> px(16 * 16 * 3, 0.f);
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x) px[size_t(y * 16 + x) * 3 + (x < 8 ? 0 : 2)] = 1;
        auto out = OIIO::ImageOutput::create(file);
        ASSERT_TRUE(out && out->open(file, spec));
        out->write_image(OIIO::TypeDesc::FLOAT, px.data());
        out->close();
    }
    std::ofstream(dir / "tex.sl") << "surface tex(string name = \"\";) { Ci = color texture(name, s, t); }\n";
    shading::TestShadeOptions o;
    o.xres = o.yres = 8;
    o.searchPath = {dir.string()};
    rib::Param p;
    p.name = "name", p.decl.type = rib::ParamType::String, p.strings = {file};
    o.params.params = {p};
    auto r = shading::testShade("tex", o);
    ASSERT_TRUE(r.ok) << r.messages;
    const float* left = &r.Ci[size_t(4 * 8 + 1) * 3];   // s = 0.19
    const float* right = &r.Ci[size_t(4 * 8 + 6) * 3];  // s = 0.81
    EXPECT_GT(left[0], 0.9f);
    EXPECT_LT(left[2], 0.1f);
    EXPECT_GT(right[2], 0.9f);
    EXPECT_LT(right[0], 0.1f);
}

TEST(SlVm, LightShaderOutputsAndSurfaceMessages) {
    // lightsource() reads boostlight's output parameter inside illuminance; a light
    // reads the surface's parameter with surface().
    const fs::path dir = inkray::testing::tempDir("sl_lightsource");
    std::ofstream(dir / "probe.sl") << "light probe(point from = 0; point to = point(0, 0, 1); float intensity = 1;) {\n"
                                       "  solar(to - from, 0) { float k = -1; float got = surface(\"Kd\", k); Cl = color(k, got, 0); } }\n";
    std::ofstream(dir / "kd.sl") << "surface kd(float Kd = 0.25;) { color c = 0; illuminance(P) { c += Cl; } Ci = c; }\n";
    {
        shading::TestShadeOptions o;
        o.xres = o.yres = 2;
        o.searchPath = {dir.string(), shaderDir().string()};
        o.lights[0].shader = "probe";
        auto r = shading::testShade("kd", o);
        ASSERT_TRUE(r.ok) << r.messages;
        EXPECT_EQ(r.Ci[0], 0.25f);
        EXPECT_EQ(r.Ci[1], 1.f);
    }
    std::ofstream(dir / "reader.sl") << "surface reader() { float b = 0, got = 0;\n"
                                        "  illuminance(P) { got = lightsource(\"boost\", b); }\n"
                                        "  Ci = color(b, got, comp(Cl, 0)); }\n";
    shading::TestShadeOptions o;
    o.xres = o.yres = 2;
    o.searchPath = {dir.string(), shaderDir().string()};
    o.lights[0].shader = "boostlight";
    o.lights[0].intensity = 0.5f;
    auto r = shading::testShade("reader", o);
    ASSERT_TRUE(r.ok) << r.messages;
    EXPECT_EQ(r.Ci[0], 2.f);
    EXPECT_EQ(r.Ci[1], 1.f);
    EXPECT_EQ(r.Ci[2], 0.5f);
}

TEST(SlBinding, PointParametersComeFromShaderSpace) {
    Compiled c = compile("light l(point from = 0; vector dir = 0; normal n = 0; float k = 0; float arr[2] = {0, 0};) { Cl = k; }\n");
    ASSERT_EQ(c.shaders.size(), 1u);
    auto prog = vm::Program::create(c.shaders[0], "l.sl");
    scene::ShaderRef ref;
    ref.name = "l";
    M44d m;
    m.setTranslation(Imath::V3d(10, 0, 0));
    m = M44d().setScale(Imath::V3d(2, 2, 2)) * m;  // scale by 2, then move by 10 in x
    ref.shaderToWorld = m;
    auto param = [&](const char* name, rib::ParamType t, std::vector<float> v) {
        rib::Param p;
        p.name = name, p.decl.type = t, p.floats = std::move(v);
        if (p.name == "arr") p.decl.arraySize = 2;
        ref.params.params.push_back(p);
    };
    param("from", rib::ParamType::Point, {1, 0, 0});
    param("dir", rib::ParamType::Vector, {1, 0, 0});
    param("n", rib::ParamType::Normal, {0, 1, 0});
    param("k", rib::ParamType::Float, {3});
    param("arr", rib::ParamType::Float, {4, 5});
    Diagnostics diag;
    auto inst = shading::bindShader(prog, ref, diag);
    ASSERT_EQ(inst->bound.size(), 5u);
    EXPECT_EQ(inst->bound[0].floats, (std::vector<float>{12, 0, 0}));  // points move
    EXPECT_EQ(inst->bound[1].floats, (std::vector<float>{2, 0, 0}));   // vectors do not
    EXPECT_EQ(inst->bound[2].floats, (std::vector<float>{0, 0.5f, 0}));  // normals: inverse transpose
    EXPECT_EQ(inst->bound[3].floats, (std::vector<float>{3}));
    EXPECT_EQ(inst->bound[4].floats, (std::vector<float>{4, 5}));
}

// ---------------------------------------------------------------------------
// Per-instance specialization (shading/vm/specialize.h)

namespace {

std::shared_ptr<vm::ShaderInstance> bindFloats(const std::shared_ptr<const vm::Program>& prog,
                                               std::vector<std::pair<std::string, float>> values) {
    scene::ShaderRef ref;
    ref.name = prog->module.name;
    for (auto& [name, v] : values) {
        rib::Param p;
        p.name = name, p.decl.type = rib::ParamType::Float, p.floats = {v};
        ref.params.params.push_back(p);
    }
    Diagnostics diag;
    return shading::bindShader(prog, ref, diag);
}

std::set<std::string> withDerivs(const vm::Program& p) {
    std::set<std::string> names;
    for (const slo::Symbol& s : p.module.symbols)
        if (s.derivs && s.kind != slo::SymKind::Temp) names.insert(s.name);
    return names;
}

// A filtered and an unfiltered look behind a uniform switch, as planehatch's autolod.
const char* kSwitched =
    "surface sw(float filtered = 1; float freq = 4;) {\n"
    "  point PP = transform(\"shader\", P);\n"
    "  float d = (xcomp(PP) + noise(PP * freq)) * 10;\n"
    "  float ink = 0;\n"
    "  if (filtered != 0) { float fw = filterwidth(d); ink = 1 - smoothstep(0.5 - fw, 0.5 + fw, d - floor(d)); }\n"
    "  else ink = d - floor(d) < 0.5 ? 1 : 0;\n"
    "  Ci = ink;\n"
    "}\n";

}  // namespace

// Bound to the unfiltered side, the noise and its chain lose their neighbour planes;
// the filtered side (bound or by default) keeps them.
TEST(SlSpecialize, DecidedBranchDropsDerivatives) {
    Compiled c = compile(kSwitched);
    ASSERT_EQ(c.shaders.size(), 1u);
    auto general = vm::Program::create(c.shaders[0], "sw.sl");
    const std::set<std::string> chain{"P", "PP", "d"};
    EXPECT_EQ(withDerivs(*general), chain);
    EXPECT_TRUE(general->hasDerivs);

    auto off = bindFloats(general, {{"filtered", 0}});
    EXPECT_NE(off->program, general);
    EXPECT_FALSE(off->program->hasDerivs);
    EXPECT_TRUE(withDerivs(*off->program).empty());
    EXPECT_LT(off->program->module.code.size(), general->module.code.size());
    // The filterwidth went with its side, and with it the derivative-reading globals.
    for (const slo::Instr& in : off->program->module.code) EXPECT_NE(in.op, slo::Op::FilterWidth);

    auto on = bindFloats(general, {{"filtered", 1}});
    EXPECT_TRUE(on->program->hasDerivs);
    EXPECT_EQ(withDerivs(*on->program), chain);
    auto byDefault = bindFloats(general, {});
    EXPECT_EQ(withDerivs(*byDefault->program), chain);

    // Instances that decide the same branches share a program; values that decide
    // nothing (freq) keep it.
    auto off2 = bindFloats(general, {{"filtered", 0}, {"freq", 9}});
    EXPECT_EQ(off2->program, off->program);
    EXPECT_EQ(bindFloats(general, {{"freq", 9}})->program, byDefault->program);
    EXPECT_EQ(bindFloats(general, {{"filtered", 0}, {"freq", 9}})->program, off->program);  // by the values
    // freq decides no branch, so other values of it are not walked again.
    const size_t walks = general->specializations->walks;
    for (float f : {1.f, 2.f, 3.f}) EXPECT_EQ(bindFloats(general, {{"filtered", 0}, {"freq", f}})->program, off->program);
    EXPECT_EQ(general->specializations->walks, walks);
    bindFloats(general, {{"filtered", 2}});
    EXPECT_EQ(general->specializations->walks, walks + 1);

    // The caches keep no program alive that is not in use.
    std::weak_ptr<const vm::Program> generalAlive = general, offAlive = off->program;
    general.reset(), off.reset(), off2.reset(), on.reset(), byDefault.reset();
    EXPECT_TRUE(generalAlive.expired());
    EXPECT_TRUE(offAlive.expired());
    // Nor one whose bindings decide nothing (it is its own answer).
    Compiled plain = compile("surface plain(float k = 1;) { Ci = k * s; }\n");
    ASSERT_EQ(plain.shaders.size(), 1u);
    auto plainProgram = vm::Program::create(plain.shaders[0], "plain.sl");
    EXPECT_EQ(bindFloats(plainProgram, {{"k", 2}})->program, plainProgram);
    EXPECT_EQ(bindFloats(plainProgram, {{"k", 2}})->program, plainProgram);  // from the cache
    std::weak_ptr<const vm::Program> plainAlive = plainProgram;
    plainProgram.reset();
    EXPECT_TRUE(plainAlive.expired());
}

// A light whose only solar() is on the side its values drop would turn ambient
// (lighting through ambient(), not illuminance): it keeps the general program.
TEST(SlSpecialize, LightsStayLights) {
    Compiled c = compile("light sw(float mode = 1;) {\n"
                         "  if (mode != 0) { solar(vector(0, 0, 1), 0) { Cl = 1; } } else { Cl = 0.5; }\n}\n");
    ASSERT_EQ(c.shaders.size(), 1u);
    auto general = vm::Program::create(c.shaders[0], "sw.sl");
    ASSERT_FALSE(general->ambientLight);
    auto lit = bindFloats(general, {{"mode", 1}});
    EXPECT_NE(lit->program, general);
    EXPECT_FALSE(lit->program->ambientLight);
    EXPECT_EQ(bindFloats(general, {{"mode", 0}})->program, general);
}

// What the walker may and may not know: values from both sides of an undecided If
// that agree, not those a loop writes. (A light loop's body is varying: it cannot
// write a uniform.)
TEST(SlSpecialize, OnlyWhatFollowsFromTheBindings) {
    // "filtered" or "plain": the side of the last If kept; "both": no If decided;
    // "some": another If decided, not the last.
    auto decided = [](const std::string& body, std::vector<std::pair<std::string, float>> values) {
        Compiled c = compile("surface k(float a = 0; float b = 2;) {\n  uniform float m = 0; float f = s * 3;\n" + body +
                             "\n  if (m != 0) Ci = filterwidth(f); else Ci = f;\n}\n", 0);
        EXPECT_EQ(c.shaders.size(), 1u);
        if (c.shaders.empty()) return std::string("?");
        auto prog = vm::Program::create(c.shaders[0], "k.sl");
        auto inst = bindFloats(prog, values);
        uint32_t last = 0;
        for (uint32_t pc = 0; pc < prog->module.code.size(); ++pc)
            if (prog->module.code[pc].op == slo::Op::If) last = pc;
        const auto decisions = vm::decideBranches(*prog, inst->bound).decided;
        for (const auto& [pc, then] : decisions)
            if (pc == last) {
                EXPECT_EQ(inst->program->hasDerivs, bool(then));
                return std::string(then ? "filtered" : "plain");
            }
        EXPECT_TRUE(inst->program->hasDerivs);
        return std::string(decisions.empty() ? "both" : "some");
    };
    EXPECT_EQ(decided("m = a + 1;", {}), "filtered");
    EXPECT_EQ(decided("m = a;", {}), "plain");  // the default
    EXPECT_EQ(decided("m = a;", {{"a", 3}}), "filtered");
    EXPECT_EQ(decided("m = clamp(a, 0, 1) * b;", {{"a", -1}}), "plain");
    // Sides that agree: known after the If.
    EXPECT_EQ(decided("uniform float q = sin(a); if (q > 0.5) m = 0; else m = 0;", {}), "plain");
    EXPECT_EQ(decided("if (b > 1) m = 1; else m = 0;", {}), "filtered");
    // Sides that disagree: unknown.
    EXPECT_EQ(decided("uniform float q = sin(a); if (q > 0.5) m = 0; else m = 1;", {}), "both");
    // A loop's writes: unknown after it (m toggles: 0 after two turns, 1 after one)...
    EXPECT_EQ(decided("uniform float i; for (i = 0; i < b; i += 1) m = 1 - m;", {}), "both");
    // ...and inside it, where a later turn sees the last one's value.
    EXPECT_EQ(decided("uniform float i; for (i = 0; i < b; i += 1) { if (m == 0) f += 1; m = 1; }", {}), "both");
    // A uniform value computed by an op that is not exactly rounded is not guessed.
    EXPECT_EQ(decided("m = sin(a);", {}), "both");
}

// The specialized program gives the bits of a shader written without the dropped side.
TEST(SlSpecialize, SameBitsAsTheShaderWithoutTheSide) {
    const std::string unfiltered = std::string(kSwitched).replace(std::string(kSwitched).find("if (filtered != 0)"),
                                                                  std::string("if (filtered != 0)").size(), "if (0)");
    auto run = [](const std::string& src, float filtered) {
        const fs::path dir = inkray::testing::tempDir("sl_specialize");
        std::ofstream(dir / "sw.sl") << src;
        shading::TestShadeOptions o;
        o.xres = o.yres = 16;
        o.searchPath = {dir.string(), shaderDir().string()};
        rib::Param p;
        p.name = "filtered", p.decl.type = rib::ParamType::Float, p.floats = {filtered};
        o.params.params = {p};
        return shading::testShade("sw", o);
    };
    auto a = run(kSwitched, 0), b = run(unfiltered, 0), filtered = run(kSwitched, 1);
    ASSERT_TRUE(a.ok && b.ok && filtered.ok) << a.messages << b.messages << filtered.messages;
    EXPECT_EQ(0, std::memcmp(a.Ci.data(), b.Ci.data(), a.Ci.size() * sizeof(float)));
    EXPECT_NE(a.Ci, filtered.Ci);
}

// ---------------------------------------------------------------------------
// Renders

// Shaded renders are the same bits with 1 and 2 threads (random() included).
TEST(SlRender, DeterministicAcrossThreads) {
    const fs::path dir = inkray::testing::tempDir("sl_threads");
    std::ofstream(dir / "grain.sl") << "surface grain() { Ci = Cs * diffuse(faceforward(normalize(N), I)) * (0.5 + 0.5 * random())"
                                       " + color noise(P * 9); }\n";
    const std::string rib = "Option \"searchpath\" \"string shader\" [\"" + dir.string() + ":&\"]\n"
        "Format 96 64 1\nPixelSamples 2 2\nProjection \"perspective\" \"fov\" [40]\nDisplay \"t.exr\" \"openexr\" \"rgba\"\n"
        "Translate 0 0 4\nWorldBegin\nLightSource \"distantlight\" 1 \"from\" [1 1 -1] \"to\" [0 0 0] \"string shadowname\" [\"raytrace\"]\n"
        "AttributeBegin Surface \"grain\" Sphere 1 -1 1 360 AttributeEnd\n"
        "AttributeBegin Surface \"checker\" Polygon \"P\" [-3 -1 -3 3 -1 -3 3 -1 3 -3 -1 3] AttributeEnd\nWorldEnd\n";
    auto one = inkray::testing::renderRib(rib, 1), two = inkray::testing::renderRib(rib, 2);
    ASSERT_EQ(one.size(), 1u);
    ASSERT_EQ(one[0].pixels.size(), two[0].pixels.size());
    EXPECT_EQ(std::memcmp(one[0].pixels.data(), two[0].pixels.data(), one[0].pixels.size() * sizeof(float)), 0);
}

// A primitive variable named like a varying parameter overrides it (Pref).
TEST(SlRender, PrimvarOverridesParameter) {
    const fs::path dir = inkray::testing::tempDir("sl_pref");
    std::ofstream(dir / "showpref.sl") << "surface showpref(varying point Pref = point(0, 0, 0);) { Ci = color(Pref); }\n";
    const std::string rib = "Option \"searchpath\" \"string shader\" [\"" + dir.string() + "\"]\n"
        "Format 64 64 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"orthographic\"\n"
        "Display \"p.exr\" \"openexr\" \"rgba\"\nTranslate 0 0 5\nWorldBegin\n"
        "Surface \"showpref\"\n"
        "Polygon \"P\" [-1 -1 0  1 -1 0  1 1 0  -1 1 0] \"vertex point Pref\" [0 0 0  1 0 0  1 1 0  0 1 0]\n"
        "AttributeBegin Translate 0 0 -0.5 Surface \"showpref\" Disk 0 0.05 360 AttributeEnd\n"
        "WorldEnd\n";
    auto img = inkray::testing::renderRib(rib);
    ASSERT_FALSE(img.empty());
    // Pixel (48, 16) sees x = 0.516, y = 0.484 of the polygon: Pref = ((x+1)/2, (y+1)/2, 0).
    EXPECT_NEAR(inkray::testing::channel(img[0], 48, 16, "R"), 0.758f, 0.016f);  // within the pixel's jitter
    EXPECT_NEAR(inkray::testing::channel(img[0], 48, 16, "G"), 0.742f, 0.016f);
    // The disk has no Pref: the parameter's default (black).
    EXPECT_EQ(inkray::testing::channel(img[0], 32, 32, "R"), 0.f);
}

// A matte sphere under one distant light is Kd * (N . L) at every pixel.
TEST(SlRender, MatteSphereIsLambert) {
    const std::string rib =
        "Format 96 96 1\nPixelSamples 1 1\nPixelFilter \"box\" 1 1\nProjection \"perspective\" \"fov\" [30]\n"
        "Display \"m.exr\" \"openexr\" \"rgba\"\nDisplay \"+m.exr\" \"openexr\" \"N\"\n"
        "Translate 0 0 5\nWorldBegin\n"
        "LightSource \"distantlight\" 1 \"from\" [1 1 -1] \"to\" [0 0 0] \"intensity\" [1]\n"
        "Surface \"matte\" \"float Kd\" [0.8] \"float Ka\" [0]\nSphere 1 -1 1 360\nWorldEnd\n";
    auto img = inkray::testing::renderRib(rib);
    ASSERT_FALSE(img.empty());
    const V3f L = V3f(1, 1, -1).normalized();
    int checked = 0;
    for (int y = 0; y < 96; ++y)
        for (int x = 0; x < 96; ++x) {
            if (inkray::testing::channel(img[0], x, y, "A") < 1) continue;
            const V3f n(inkray::testing::channel(img[0], x, y, "N.R"), inkray::testing::channel(img[0], x, y, "N.G"), inkray::testing::channel(img[0], x, y, "N.B"));
            const float expect = 0.8f * std::max(0.f, n.normalized().dot(L));
            ASSERT_NEAR(inkray::testing::channel(img[0], x, y, "R"), expect, 1e-3f) << x << "," << y;
            ++checked;
        }
    EXPECT_GT(checked, 2000);
}

// The whole gallery renders to the same bits with shaders compiled at -O0 and -O2.
TEST(SlRender, GalleryIdenticalAtO0AndO2) {
    std::ifstream in(fs::path(INKRAY_SOURCE_DIR) / "scenes" / "shaders.rib");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string rib = ss.str();
    auto replace = [&](const std::string& a, const std::string& b) {
        const size_t at = rib.find(a);
        ASSERT_NE(at, std::string::npos) << a;
        rib.replace(at, a.size(), b);
    };
    replace("Format 960 540 1", "Format 160 90 1");
    replace("PixelSamples 2 2", "PixelSamples 1 1");
    render::Session session;
    auto o2 = inkray::testing::renderRib(rib, 2, nullptr, &session);
    auto o0 = inkray::testing::renderRib("Option \"inkray\" \"int shaderoptimize\" [0]\n" + rib, 2, nullptr, &session);
    // Every shader was found and compiled (else both would be the default surface).
    EXPECT_EQ(session.diagnostics.warningCount(), 0);
    EXPECT_EQ(session.diagnostics.errorCount(), 0);
    ASSERT_EQ(o2.size(), 1u);
    ASSERT_EQ(o0[0].pixels.size(), o2[0].pixels.size());
    EXPECT_EQ(std::memcmp(o0[0].pixels.data(), o2[0].pixels.data(), o2[0].pixels.size() * sizeof(float)), 0);
}
