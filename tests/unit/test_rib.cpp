// Tokenizer, parameter lists, parser dispatch and errors, catrib round trips.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "rib/catrib.h"
#include "rib/parser.h"
#include "rib/tokenizer.h"
#include "test_util.h"

using namespace inkray;
using namespace inkray::rib;
using inkray::testing::errorOf;

namespace {

std::vector<Token> lexAll(const std::string& text) {
    Tokenizer t(text, std::make_shared<const std::string>("t.rib"));
    std::vector<Token> out;
    for (;;) {
        Token k = t.next();
        if (k.kind == TokenKind::End) break;
        out.push_back(k);
    }
    return out;
}

std::string catrib(const std::string& text, Diagnostics* diag = nullptr) {
    std::ostringstream out;
    CatribTarget printer(out);
    DeclarationTable decls;
    Parser p(printer, decls);
    p.setDiagnostics(diag);
    p.parseString(text, "t.rib");
    return out.str();
}

std::string parseError(const std::string& text) {
    Diagnostics quiet;
    quiet.setQuiet(true);
    return errorOf([&] { catrib(text, &quiet); });
}

}  // namespace

TEST(Tokenizer, KindsAndLocations) {
    auto t = lexAll("Sphere 1 -1.5e0 \"a b\" # comment\n  [ 2 3 ]\n");
    ASSERT_EQ(t.size(), 8u);
    EXPECT_EQ(t[0].kind, TokenKind::Request);
    EXPECT_EQ(t[0].text, "Sphere");
    EXPECT_EQ(t[1].kind, TokenKind::Number);
    EXPECT_TRUE(t[1].isInteger);
    EXPECT_DOUBLE_EQ(t[2].number, -1.5);
    EXPECT_FALSE(t[2].isInteger);
    EXPECT_EQ(t[3].kind, TokenKind::String);
    EXPECT_EQ(t[3].text, "a b");
    EXPECT_EQ(t[3].loc.column, 17);
    EXPECT_EQ(t[4].kind, TokenKind::ArrayOpen);
    EXPECT_EQ(t[4].loc.line, 2);
    EXPECT_EQ(t[4].loc.column, 3);
    EXPECT_EQ(t[7].kind, TokenKind::ArrayClose);
    EXPECT_EQ(t[7].loc.str(), "t.rib:2:9");
}

TEST(Tokenizer, StringEscapes) {
    auto t = lexAll(R"("a\"b\\c\n")");
    ASSERT_EQ(t.size(), 1u);
    EXPECT_EQ(t[0].text, "a\"b\\c\n");
    auto multi = lexAll("\"two\nlines\" 1");
    ASSERT_EQ(multi.size(), 2u);
    EXPECT_EQ(multi[0].text, "two\nlines");
    EXPECT_EQ(multi[1].loc.line, 2);
}

TEST(Tokenizer, Errors) {
    EXPECT_EQ(errorOf([] { lexAll("Sphere \"open"); }), "t.rib:1:8: error: unterminated string");
    EXPECT_EQ(errorOf([] { lexAll("Sphere 1..2"); }), "t.rib:1:8: error: malformed number '1..2'");
    EXPECT_EQ(errorOf([] { lexAll("Sphere \x81"); }),
              "t.rib:1:8: error: unexpected byte 0x81 (binary RIB is not supported)");
}

TEST(Tokenizer, ReadsGzip) {
    std::string path = ::testing::TempDir() + "/gz_test.rib.gz";
    gzFile f = gzopen(path.c_str(), "wb");
    const char text[] = "WorldBegin\nWorldEnd\n";
    gzwrite(f, text, sizeof text - 1);
    gzclose(f);
    EXPECT_EQ(readMaybeGzipped(path), text);
    std::remove(path.c_str());
}

// A compressed file is read a window at a time, tokens spanning the windows, and
// stops with an error where it passes the cap on its size as read.
TEST(Tokenizer, StreamsAndCapsTheInflatedSize) {
    const std::string path = ::testing::TempDir() + "/gz_stream.rib.gz";
    gzFile f = gzopen(path.c_str(), "wb9");
    std::string body;
    for (int i = 0; i < 40000; ++i) body += "Translate " + std::to_string(i) + " 0.5 \"x" + std::to_string(i) + "\"\n";
    gzwrite(f, body.data(), unsigned(body.size()));  // 1.2 MB, many windows of 128 KB
    gzclose(f);
    auto lexFile = [&](uint64_t cap) {
        Tokenizer t(openMaybeGzipped(path), std::make_shared<const std::string>("s.rib.gz"), cap);
        size_t n = 0;
        double last = 0;
        for (Token k = t.next(); k.kind != TokenKind::End; k = t.next()) ++n, last = k.kind == TokenKind::Number ? k.number : last;
        return std::make_pair(n, last);
    };
    const auto [n, last] = lexFile(0);
    EXPECT_EQ(n, 40000u * 4);
    EXPECT_EQ(last, 0.5);
    EXPECT_EQ(errorOf([&] { lexFile(1 << 20); }),
              "s.rib.gz:36925:1: error: the file is larger than the limit of 1 MiB as read (after gunzipping; "
              "Option \"limits\" \"int ribmegabytes\" raises it)");
    std::remove(path.c_str());
    // Words are short: a number or a request name of megabytes is an error, not a
    // buffer that grows with the input.
    EXPECT_EQ(errorOf([] { lexAll("Sphere " + std::string(5000, '7')); }), "t.rib:1:8: error: number longer than 1024 characters");
    EXPECT_EQ(errorOf([] { lexAll(std::string(5000, 'S')); }), "t.rib:1:1: error: request name longer than 1024 characters");
}

TEST(Params, Declarations) {
    std::string name;
    auto d = parseDeclaration("uniform float[2] foo", &name);
    ASSERT_TRUE(d);
    EXPECT_EQ(name, "foo");
    EXPECT_EQ(d->cls, ParamClass::Uniform);
    EXPECT_EQ(d->arraySize, 2);
    EXPECT_EQ(d->valuesPerItem(), 2);
    d = parseDeclaration("facevarying normal", &name);
    ASSERT_TRUE(d);
    EXPECT_EQ(d->cls, ParamClass::FaceVarying);
    EXPECT_EQ(d->valuesPerItem(), 3);
    EXPECT_TRUE(name.empty());
    EXPECT_FALSE(parseDeclaration("uniform flot x", &name));
    EXPECT_FALSE(parseDeclaration("float[0] x", &name));
}

// A target that records request names and a few arguments.
struct Recorder : CatribTarget {
    std::ostringstream sink;
    Recorder() : CatribTarget(sink) {}
};

TEST(Parser, InlineAndGlobalDeclarations) {
    std::string out = catrib(
        "Declare \"Kd2\" \"uniform float\"\n"
        "Surface \"plastic\" \"Kd2\" 0.5 \"varying color foo\" [1 0 0]\n");
    EXPECT_NE(out.find("Surface \"plastic\" \"uniform float Kd2\" [0.5] \"varying color foo\" [1 0 0]"),
              std::string::npos)
        << out;
}

TEST(Parser, Errors) {
    EXPECT_EQ(parseError("Sphere 1 -1 \"x\" 360"), "t.rib:1:13: error: Sphere: expected 4 numbers (radius zmin zmax thetamax), got a string");
    EXPECT_EQ(parseError("Sphere 1 -1"), "t.rib:1:10: error: Sphere: missing argument; expected 4 numbers (radius zmin zmax thetamax)");
    EXPECT_EQ(parseError("AttributeEnd"), "t.rib:1:1: error: AttributeEnd without matching AttributeBegin");
    EXPECT_EQ(parseError("AttributeBegin\nTransformEnd"),
              "t.rib:2:1: error: TransformEnd does not match AttributeBegin at t.rib:1:1");
    EXPECT_EQ(parseError("WorldBegin\nAttributeBegin\n"),
              "t.rib:3:1: error: end of file inside AttributeBegin (opened at t.rib:2:1)");
    EXPECT_EQ(parseError("Color [1 0"), "t.rib:1:7: error: unterminated array");
    EXPECT_EQ(parseError("Surface \"m\" \"Kd\" \"x\""),
              "t.rib:1:18: error: Surface: parameter 'Kd' expects numbers, got a string");
    EXPECT_EQ(parseError("Surface \"m\" \"uniform point p\" [1 2]"),
              "t.rib:1:31: error: Surface: parameter 'p' (uniform point) has 2 values, not a multiple of 3");
    EXPECT_EQ(parseError("Sides 3"), "t.rib:1:7: error: Sides: expected 1 or 2, got 3");
    EXPECT_EQ(parseError("PointsPolygons [2147483648] [0]"),
              "t.rib:1:16: error: PointsPolygons: integer 2147483648 is out of range");
    EXPECT_EQ(parseError("Identity 1"), "t.rib:1:10: error: Identity: unexpected extra argument (a number)");
    EXPECT_EQ(parseError("1 2"), "t.rib:1:1: error: expected a request name, got number 1");
}

TEST(Parser, DeepNestingIsAnErrorNotACrash) {
    std::string text;
    for (int i = 0; i < 20000; ++i) text += "AttributeBegin\n";
    EXPECT_EQ(parseError(text), "t.rib:10001:1: error: AttributeBegin: nesting deeper than 10000 blocks");
}

TEST(Parser, UnknownRequestWarnsAndSkips) {
    std::string err;
    {
        char* buf = nullptr;
        size_t len = 0;
        FILE* mem = open_memstream(&buf, &len);
        Diagnostics diag;
        diag.setStream(mem);
        std::string out = catrib("Frobnicate 1 2 \"x\"\nSphere 1 -1 1 360\n", &diag);
        std::fclose(mem);
        err.assign(buf, len);
        std::free(buf);
        EXPECT_NE(out.find("Sphere 1 -1 1 360"), std::string::npos);
    }
    EXPECT_EQ(err, "t.rib:1:1: warning: unknown request 'Frobnicate'; skipped\n");
}

TEST(Catrib, RoundTripsEveryRequest) {
    const std::string scene = R"(version 3.04
Declare "foo" "uniform float"
Option "searchpath" "string archive" ["a:b"]
FrameBegin 3
Format 320 240 1
FrameAspectRatio 1.33333337
ScreenWindow -1.5 1.5 -1 1
CropWindow 0 0.5 0.25 1
Clipping 0.100000001 1000
Projection "perspective" "fov" [45]
PixelSamples 2 2
PixelFilter "catmull-rom" 4 4
Exposure 1.5 2.20000005
Quantize "rgba" 255 0 255 0.5
Display "a.exr" "openexr" "rgba"
Display "+b.exr" "openexr" "N"
DisplayChannel "color edge"
Hider "hidden" "int jitter" [1]
ShadingRate 1
ShadingInterpolation "smooth"
PixelVariance 0.01
Shutter 0 1
DepthOfField
DepthOfField 2.8 0.05 4
Camera "main" "float[2] shutteropening" [0 1]
Imager "null"
Translate 0 0 5
WorldBegin
LightSource "distantlight" 1 "intensity" [2]
LightSource "pointlight" "key" "from" [1 2 3]
Illuminate 1 0
AttributeBegin
Attribute "identifier" "name" ["obj"]
Color [1 0.5 0.25]
Opacity [1 1 1]
Sides 1
Orientation "inside"
ReverseOrientation
Surface "plastic" "foo" [0.5]
Displacement "bumpy"
Atmosphere "fog"
TransformBegin
Identity
Transform [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]
ConcatTransform [2 0 0 0 0 2 0 0 0 0 2 0 0 0 0 1]
Rotate 30 0 1 0
Scale 1 2 3
Skew 45 0 1 0 1 0 0
CoordinateSystem "mine"
CoordSysTransform "mine"
TransformEnd
Sphere 1 -1 1 360
Cylinder 1 -1 1 180
Cone 2 1 360
Disk 0 1 360
Torus 1 0.25 0 360 270
Paraboloid 1 0 1 360
Hyperboloid 1 0 0 0 1 1 360
Polygon "P" [0 0 0 1 0 0 1 1 0]
GeneralPolygon [4 3] "P" [0 0 0 4 0 0 4 4 0 0 4 0 1 1 0 2 1 0 1 2 0]
PointsPolygons [3 3] [0 1 2 0 2 3] "P" [0 0 0 1 0 0 1 1 0 0 1 0]
Curves "linear" [2] "nonperiodic" "P" [0 0 0 1 0 0] "constantwidth" [0.1]
Points "P" [0 0 0 1 1 1] "width" [0.1 0.2]
PointsGeneralPolygons [1] [3] [0 1 2] "P" [0 0 0 1 0 0 1 1 0]
Basis "catmull-rom" 1 "bspline" 1
Patch "bilinear" "P" [0 0 0 1 0 0 0 1 0 1 1 0]
PatchMesh "bilinear" 2 "nonperiodic" 2 "nonperiodic" "P" [0 0 0 1 0 0 0 1 0 1 1 0]
SubdivisionMesh "catmull-clark" [4] [0 1 3 2] ["crease"] [2 1] [0 1] [2] "P" [0 0 0 1 0 0 0 1 0 1 1 0]
Geometry "mesh" "string filename" ["x.obj"]
AttributeEnd
ObjectBegin 1
Sphere 1 -1 1 360
ObjectEnd
ObjectInstance 1
ReadArchive "other.rib"
Procedural "DelayedReadArchive" ["x.rib"] [-1 1 -1 1 -1 1]
MotionBegin [0 1]
Translate 0 0 0
Translate 1 0 0
MotionEnd
Matte 0
Bound [-1 1 -1 1 -1 1]
GeometricApproximation "flatness" 0.5
WorldEnd
FrameEnd
)";
    std::string once = catrib(scene);
    std::string twice = catrib(once);
    EXPECT_EQ(once, twice);
    // Every request survives the trip.
    for (const char* req : {"Quantize", "DisplayChannel", "Skew", "Hyperboloid", "PointsGeneralPolygons", "PatchMesh",
                            "SubdivisionMesh", "Procedural", "MotionBegin", "Illuminate", "CoordSysTransform",
                            "Shutter", "DepthOfField", "Camera", "Imager", "Matte", "Bound", "GeometricApproximation",
                            "PixelVariance", "ShadingInterpolation"})
        EXPECT_NE(once.find(req), std::string::npos) << req;
    EXPECT_NE(once.find("LightSource \"pointlight\" \"key\""), std::string::npos);
    EXPECT_NE(once.find("DepthOfField\n"), std::string::npos);
    EXPECT_EQ(once.find("inf"), std::string::npos);
}
