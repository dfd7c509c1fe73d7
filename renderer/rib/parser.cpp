#include "rib/parser.h"

#include <cctype>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <unordered_map>

#include "util/diagnostics.h"

namespace inkray::rib {

// One positional argument or parameter-list item as it appeared in the file.
struct Parser::Arg {
    enum Kind { Number, String, NumberArray, StringArray } kind = Number;
    double number = 0;
    bool isInteger = false;
    std::string string;
    std::vector<double> numbers;
    std::vector<std::string> strings;
    Loc loc;

    const char* kindName() const {
        switch (kind) {
            case Number: return "a number";
            case String: return "a string";
            case NumberArray: return "a number array";
            case StringArray: return "a string array";
        }
        return "?";
    }
};

struct Parser::Request {
    std::string name;
    Loc loc;
    std::vector<Arg> args;
    size_t cursor = 0;

    bool atEnd() const { return cursor >= args.size(); }
    const Arg* peek() const { return atEnd() ? nullptr : &args[cursor]; }

    [[noreturn]] void fail(const Loc& at, const std::string& msg) const { sceneError(at, name + ": " + msg); }
    [[noreturn]] void missing(const char* what) const {
        fail(args.empty() ? loc : args.back().loc, std::string("missing argument; expected ") + what);
    }
    const Arg& take(const char* what) {
        if (atEnd()) missing(what);
        return args[cursor++];
    }
    float number(const char* what = "a number") {
        const Arg& a = take(what);
        if (a.kind == Arg::Number) return checkedFloat(a.number, a.loc);
        if (a.kind == Arg::NumberArray && a.numbers.size() == 1) return checkedFloat(a.numbers[0], a.loc);
        fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
    }
    float checkedFloat(double v, const Loc& at) const {
        if (std::fabs(v) > std::numeric_limits<float>::max() && std::isfinite(v))
            fail(at, "number " + formatNumber(v) + " is out of range for a float");
        return float(v);
    }
    int toInt(double v, const Loc& at) const {
        if (v != std::floor(v)) fail(at, "expected an integer, got " + formatNumber(v));
        if (v > std::numeric_limits<int>::max() || v < std::numeric_limits<int>::min())
            fail(at, "integer " + formatNumber(v) + " is out of range");
        return int(v);
    }
    static std::string formatNumber(double v) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.17g", v);
        return buf;
    }
    int integer(const char* what = "an integer") {
        const Arg& a = take(what);
        if (a.kind == Arg::Number) return toInt(a.number, a.loc);
        if (a.kind == Arg::NumberArray && a.numbers.size() == 1) return toInt(a.numbers[0], a.loc);
        fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
    }
    std::string string(const char* what = "a string") {
        const Arg& a = take(what);
        if (a.kind == Arg::String) return a.string;
        if (a.kind == Arg::StringArray && a.strings.size() == 1) return a.strings[0];
        fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
    }
    // n numbers, either bare or as one array.
    std::vector<float> numbers(size_t n, const char* what) {
        std::vector<float> out;
        const Arg* a = peek();
        if (!a) missing(what);
        if (a->kind == Arg::NumberArray) {
            ++cursor;
            if (a->numbers.size() != n)
                fail(a->loc, std::string("expected ") + what + ", got an array of " +
                                 std::to_string(a->numbers.size()) + " numbers");
            for (double v : a->numbers) out.push_back(checkedFloat(v, a->loc));
            return out;
        }
        for (size_t i = 0; i < n; ++i) out.push_back(number(what));
        return out;
    }
    std::vector<int> intArray(const char* what) {
        const Arg& a = take(what);
        std::vector<int> out;
        if (a.kind == Arg::Number) return {toInt(a.number, a.loc)};
        if (a.kind == Arg::StringArray && a.strings.empty()) return out;  // [] is ambiguous
        if (a.kind != Arg::NumberArray) fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
        out.reserve(a.numbers.size());
        for (double v : a.numbers) out.push_back(toInt(v, a.loc));
        return out;
    }
    std::vector<float> floatArray(const char* what) {
        const Arg& a = take(what);
        std::vector<float> out;
        if (a.kind == Arg::Number) return {checkedFloat(a.number, a.loc)};
        if (a.kind == Arg::StringArray && a.strings.empty()) return out;
        if (a.kind != Arg::NumberArray) fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
        for (double v : a.numbers) out.push_back(checkedFloat(v, a.loc));
        return out;
    }
    std::vector<std::string> stringArray(const char* what) {
        const Arg& a = take(what);
        if (a.kind == Arg::String) return {a.string};
        if (a.kind == Arg::NumberArray && a.numbers.empty()) return {};
        if (a.kind != Arg::StringArray) fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
        return a.strings;
    }
    Handle handle(const char* what) {
        const Arg& a = take(what);
        Handle h;
        if (a.kind == Arg::Number) {
            h.number = toInt(a.number, a.loc);
        } else if (a.kind == Arg::String) {
            h.isString = true;
            h.name = a.string;
        } else {
            fail(a.loc, std::string("expected ") + what + ", got " + a.kindName());
        }
        return h;
    }
    Basis basis(const char* what) {
        const Arg& a = take(what);
        Basis b;
        if (a.kind == Arg::String) {
            static const char* known[] = {"bezier", "b-spline", "bspline", "catmull-rom", "hermite", "power"};
            bool ok = false;
            for (const char* k : known) ok |= a.string == k;
            if (!ok) fail(a.loc, "unknown basis '" + a.string + "'");
            b.name = a.string == "b-spline" ? "bspline" : a.string;
            return b;
        }
        if (a.kind == Arg::NumberArray && a.numbers.size() == 16) {
            for (int i = 0; i < 16; ++i) b.matrix[size_t(i)] = checkedFloat(a.numbers[size_t(i)], a.loc);
            return b;
        }
        fail(a.loc, std::string("expected ") + what);
    }
};

Parser::Parser(RibTarget& target, DeclarationTable& declarations) : target_(target), decls_(declarations) {}

void Parser::parseFile(const std::string& path) {
    Tokenizer tok(openMaybeGzipped(path), std::make_shared<const std::string>(path == "-" ? "<stdin>" : path),
                  maxInputBytes_);
    run(tok);
}

void Parser::parseString(const std::string& text, const std::string& fileName) {
    Tokenizer tok(text, std::make_shared<const std::string>(fileName));
    run(tok);
}

void Parser::run(Tokenizer& tok) {
    for (;;) {
        Token t = tok.next();
        if (t.kind == TokenKind::End) {
            if (!blocks_.empty()) {
                const Block& b = blocks_.back();
                sceneError(t.loc, "end of file inside " + b.kind + "Begin (opened at " + b.loc.str() + ")");
            }
            if (topLevel_) target_.endOfInput(t.loc);
            return;
        }
        if (t.kind != TokenKind::Request) {
            sceneError(t.loc, t.kind == TokenKind::String ? "expected a request name, got string \"" + t.text + "\""
                              : t.kind == TokenKind::Number ? "expected a request name, got number " + t.text
                                                            : "expected a request name, got '['");
        }
        Request r;
        r.name = t.text;
        r.loc = t.loc;
        // Gather arguments up to the next request.
        for (;;) {
            const Token& p = tok.peek();
            if (p.kind == TokenKind::End || p.kind == TokenKind::Request) break;
            Token a = tok.next();
            Arg arg;
            arg.loc = a.loc;
            if (a.kind == TokenKind::Number) {
                arg.kind = Arg::Number;
                arg.number = a.number;
                arg.isInteger = a.isInteger;
            } else if (a.kind == TokenKind::String) {
                arg.kind = Arg::String;
                arg.string = std::move(a.text);
            } else if (a.kind == TokenKind::ArrayClose) {
                sceneError(a.loc, "unexpected ']'");
            } else {  // array
                arg.kind = Arg::StringArray;  // empty arrays stay "StringArray" with no items
                bool sawNumber = false, sawString = false;
                for (;;) {
                    Token e = tok.next();
                    if (e.kind == TokenKind::ArrayClose) break;
                    if (e.kind == TokenKind::Request) {
                        std::string w = e.text;
                        for (char& ch : w) ch = char(std::tolower(static_cast<unsigned char>(ch)));
                        if (w == "nan" || w == "inf" || w == "infinity")
                            sceneError(e.loc, "'" + e.text + "' is not a number (RIB writes numbers in digits)");
                    }
                    if (e.kind == TokenKind::End || e.kind == TokenKind::Request)
                        sceneError(a.loc, "unterminated array");
                    if (e.kind == TokenKind::ArrayOpen) sceneError(e.loc, "nested arrays are not allowed");
                    if (e.kind == TokenKind::Number) {
                        sawNumber = true;
                        arg.numbers.push_back(e.number);
                    } else {
                        sawString = true;
                        arg.strings.push_back(std::move(e.text));
                    }
                    if (sawNumber && sawString) sceneError(e.loc, "array mixes numbers and strings");
                }
                if (sawNumber) arg.kind = Arg::NumberArray;
            }
            r.args.push_back(std::move(arg));
        }
        if (frames_ && skipRequest(r)) continue;
        if (!frames_ || !frames_->failed) {
            dispatchChecked(r);
            continue;
        }
        // In a batch, an error inside a frame fails that frame only.
        size_t frameBlock = blocks_.size();
        for (size_t i = 0; i < blocks_.size(); ++i)
            if (blocks_[i].kind == "Frame") frameBlock = i;
        try {
            dispatchChecked(r);
        } catch (const InkrayError& e) {
            if (frameBlock >= blocks_.size()) throw;  // not inside a frame: the batch stops
            frames_->failed(frames_->currentFrame, e);
            target_.abandonFrame(r.loc);
            blocks_.resize(frameBlock);  // the frame's FrameEnd is read while skipping
            if (r.name != "FrameEnd") {
                frames_->skipping = true;
                frames_->skipDepth = 0;
            }
        }
    }
}

// Running out of memory is an error at the request that did (a frame renders at
// its WorldEnd), so it says where, and in a batch fails that frame only.
void Parser::dispatchChecked(Request& r) {
    try {
        dispatch(r);
    } catch (const std::bad_alloc&) {
        const bool renders = r.name == "WorldEnd" || r.name == "FrameEnd";
        throw InkrayError(kExitRenderedWithErrors, r.loc,
                          r.name + ": out of memory" +
                              (renders ? " rendering the frame (lower its resolution, PixelSamples or tessellation)"
                                       : ""));
    }
}

bool Parser::skipRequest(Request& r) {
    FrameControl& F = *frames_;
    if (!F.skipping) {
        if (r.name != "FrameBegin") return false;
        // The number as FrameBegin will read it (a bad one fails there, with its error).
        const double n = r.args.empty() || r.args[0].kind != Arg::Number ? 0 : r.args[0].number;
        F.currentFrame = std::isfinite(n) ? int(std::clamp(n, -2e9, 2e9)) : 0;
        if (!F.wanted || F.wanted(F.currentFrame)) return false;
        F.skipping = true;
        F.skipDepth = 0;
        return true;
    }
    if (r.name == "FrameBegin") ++F.skipDepth;
    else if (r.name == "FrameEnd" && F.skipDepth-- == 0) F.skipping = false;
    else if (r.name == "Declare") dispatch(r);  // declarations are global
    return true;
}

void Parser::pushBlock(const std::string& kind, const Loc& loc) {
    if (int(blocks_.size()) >= kMaxNesting)
        sceneError(loc, kind + "Begin: nesting deeper than " + std::to_string(kMaxNesting) + " blocks");
    blocks_.push_back({kind, loc});
}

void Parser::popBlock(const std::string& kind, const std::string& request, const Loc& loc) {
    if (blocks_.empty()) sceneError(loc, request + " without matching " + kind + "Begin");
    if (blocks_.back().kind != kind)
        sceneError(loc, request + " does not match " + blocks_.back().kind + "Begin at " + blocks_.back().loc.str());
    blocks_.pop_back();
}

ParamList Parser::readParams(Request& r) {
    ParamList list;
    while (!r.atEnd()) {
        const Arg& nameArg = r.args[r.cursor++];
        if (nameArg.kind != Arg::String)
            r.fail(nameArg.loc, std::string("expected a parameter name, got ") + nameArg.kindName());
        if (r.atEnd()) r.fail(nameArg.loc, "parameter '" + nameArg.string + "' has no value");
        const Arg& value = r.args[r.cursor++];
        Param p;
        p.loc = nameArg.loc;
        std::string declaredName;
        auto inlineDecl = parseDeclaration(nameArg.string, &declaredName);
        if (inlineDecl && !declaredName.empty()) {
            p.name = declaredName;
            p.decl = *inlineDecl;
            p.inlineDeclared = true;
        } else if (const ParamDecl* d = decls_.find(nameArg.string)) {
            p.name = nameArg.string;
            p.decl = *d;
        } else {
            diag_->warning(nameArg.loc, r.name + ": parameter '" + nameArg.string + "' is not declared; ignored");
            continue;
        }
        bool wantStrings = p.decl.type == ParamType::String;
        bool haveStrings = value.kind == Arg::String || value.kind == Arg::StringArray;
        bool emptyArray = value.kind == Arg::StringArray && value.strings.empty();
        if (!emptyArray && wantStrings != haveStrings)
            r.fail(value.loc, "parameter '" + p.name + "' expects " + (wantStrings ? "strings" : "numbers") +
                                  ", got " + value.kindName());
        if (wantStrings) {
            if (value.kind == Arg::String) p.strings.push_back(value.string);
            else p.strings = value.strings;
        } else {
            std::vector<double> nums;
            if (value.kind == Arg::Number) nums.push_back(value.number);
            else nums = value.numbers;
            if (p.decl.type == ParamType::Integer) {
                p.ints.reserve(nums.size());
                for (double v : nums) p.ints.push_back(r.toInt(v, value.loc));
            } else {
                p.floats.reserve(nums.size());
                for (double v : nums) p.floats.push_back(r.checkedFloat(v, value.loc));
            }
        }
        size_t per = size_t(p.decl.valuesPerItem());
        if (p.valueCount() % per != 0 || p.valueCount() == 0)
            r.fail(value.loc, "parameter '" + p.name + "' (" + p.decl.str() + ") has " +
                                  std::to_string(p.valueCount()) + " values, not a multiple of " +
                                  std::to_string(per));
        list.params.push_back(std::move(p));
    }
    return list;
}

// The points of a request that must have "P" (Polygon, Points).
int Parser::pointCount(Request& r, const ParamList& pl) {
    const Param* p = pl.find("P");
    if (!p) r.fail(r.loc, "requires a \"P\" parameter");
    return int(p->floats.size() / 3);
}

void Parser::dispatch(Request& r) {
    using Fn = std::function<void(Parser&, Request&)>;
    static const std::unordered_map<std::string, Fn> table = {
        {"version", [](Parser& P, Request& r) { P.target_.version(r.loc, r.number("a version number")); }},
        {"Declare",
         [](Parser& P, Request& r) {
             std::string name = r.string("a name");
             const Arg& declArg = r.args[r.cursor - 1];
             std::string decl = r.string("a declaration");
             std::string trailing;
             auto d = parseDeclaration(decl, &trailing);
             if (!d || !trailing.empty()) r.fail(declArg.loc, "malformed declaration \"" + decl + "\"");
             P.decls_.declare(name, *d);
             P.target_.declare(r.loc, name, decl);
         }},
        {"Option", [](Parser& P, Request& r) { auto n = r.string("an option name"); P.target_.option(r.loc, n, P.readParams(r)); }},
        {"Attribute", [](Parser& P, Request& r) { auto n = r.string("an attribute name"); P.target_.attribute(r.loc, n, P.readParams(r)); }},
        {"FrameBegin", [](Parser& P, Request& r) { int f = r.atEnd() ? 0 : r.integer("a frame number"); P.pushBlock("Frame", r.loc); P.target_.frameBegin(r.loc, f); }},
        {"FrameEnd", [](Parser& P, Request& r) { P.popBlock("Frame", "FrameEnd", r.loc); P.target_.frameEnd(r.loc); }},
        {"WorldBegin", [](Parser& P, Request& r) { P.pushBlock("World", r.loc); P.target_.worldBegin(r.loc); }},
        {"WorldEnd", [](Parser& P, Request& r) { P.popBlock("World", "WorldEnd", r.loc); P.target_.worldEnd(r.loc); }},
        {"AttributeBegin", [](Parser& P, Request& r) { P.pushBlock("Attribute", r.loc); P.target_.attributeBegin(r.loc); }},
        {"AttributeEnd", [](Parser& P, Request& r) { P.popBlock("Attribute", "AttributeEnd", r.loc); P.target_.attributeEnd(r.loc); }},
        {"TransformBegin", [](Parser& P, Request& r) { P.pushBlock("Transform", r.loc); P.target_.transformBegin(r.loc); }},
        {"TransformEnd", [](Parser& P, Request& r) { P.popBlock("Transform", "TransformEnd", r.loc); P.target_.transformEnd(r.loc); }},
        {"Format",
         [](Parser& P, Request& r) {
             int x = r.integer("the x resolution"), y = r.integer("the y resolution");
             float a = r.number("the pixel aspect ratio");
             // (A negative value asks for the default: the scene builder gives it.)
             if (x == 0 || y == 0 || x > 65536 || y > 65536)
                 r.fail(r.loc, "resolution " + std::to_string(x) + "x" + std::to_string(y) +
                                   " is out of range (1 to 65536; negative for the default)");
             P.target_.format(r.loc, x, y, a);
         }},
        {"FrameAspectRatio", [](Parser& P, Request& r) { P.target_.frameAspectRatio(r.loc, r.number("an aspect ratio")); }},
        {"ScreenWindow", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (left right bottom top)"); P.target_.screenWindow(r.loc, v[0], v[1], v[2], v[3]); }},
        {"CropWindow", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (xmin xmax ymin ymax)"); P.target_.cropWindow(r.loc, v[0], v[1], v[2], v[3]); }},
        {"Clipping", [](Parser& P, Request& r) { float n = r.number("the near distance"); float f = r.number("the far distance"); P.target_.clipping(r.loc, n, f); }},
        {"Projection", [](Parser& P, Request& r) { auto n = r.string("a projection name"); P.target_.projection(r.loc, n, P.readParams(r)); }},
        {"PixelSamples", [](Parser& P, Request& r) { float x = r.number("x samples"); float y = r.number("y samples"); P.target_.pixelSamples(r.loc, x, y); }},
        {"PixelFilter", [](Parser& P, Request& r) { auto n = r.string("a filter name"); float x = r.number("the x width"); float y = r.number("the y width"); P.target_.pixelFilter(r.loc, n, x, y); }},
        {"Exposure", [](Parser& P, Request& r) { float g = r.number("the gain"); float gm = r.number("the gamma"); P.target_.exposure(r.loc, g, gm); }},
        {"Quantize",
         [](Parser& P, Request& r) {
             auto t = r.string("a type");
             int one = r.integer("one"), mn = r.integer("min"), mx = r.integer("max");
             float d = r.number("the dither amplitude");
             P.target_.quantize(r.loc, t, one, mn, mx, d);
         }},
        {"Display",
         [](Parser& P, Request& r) {
             auto n = r.string("a file name");
             auto t = r.string("a display type");
             auto m = r.string("a display mode");
             P.target_.display(r.loc, n, t, m, P.readParams(r));
         }},
        {"DisplayChannel", [](Parser& P, Request& r) { auto c = r.string("a channel declaration"); P.target_.displayChannel(r.loc, c, P.readParams(r)); }},
        {"Hider", [](Parser& P, Request& r) { auto t = r.string("a hider type"); P.target_.hider(r.loc, t, P.readParams(r)); }},
        {"ShadingRate", [](Parser& P, Request& r) { P.target_.shadingRate(r.loc, r.number("a shading rate")); }},
        {"ShadingInterpolation", [](Parser& P, Request& r) { P.target_.shadingInterpolation(r.loc, r.string("\"constant\" or \"smooth\"")); }},
        {"PixelVariance", [](Parser& P, Request& r) { P.target_.pixelVariance(r.loc, r.number("a variance")); }},
        {"Shutter", [](Parser& P, Request& r) { float o = r.number("the open time"); float c = r.number("the close time"); P.target_.shutter(r.loc, o, c); }},
        {"DepthOfField",
         [](Parser& P, Request& r) {
             if (r.atEnd()) return P.target_.depthOfField(r.loc, INFINITY, 0, 0);  // pinhole
             auto v = r.numbers(3, "3 numbers (fstop focallength focaldistance)");
             P.target_.depthOfField(r.loc, v[0], v[1], v[2]);
         }},
        {"Camera", [](Parser& P, Request& r) { auto n = r.string("a camera name"); P.target_.camera(r.loc, n, P.readParams(r)); }},
        {"Imager", [](Parser& P, Request& r) { auto n = r.string("an imager name"); P.target_.imager(r.loc, n, P.readParams(r)); }},
        {"Matte", [](Parser& P, Request& r) { P.target_.matte(r.loc, r.integer("0 or 1") != 0); }},
        {"Bound",
         [](Parser& P, Request& r) {
             auto b = r.numbers(6, "a bound of 6 numbers");
             std::array<float, 6> a;
             std::copy(b.begin(), b.end(), a.begin());
             P.target_.bound(r.loc, a);
         }},
        {"GeometricApproximation",
         [](Parser& P, Request& r) {
             auto t = r.string("an approximation type");
             float v = r.number("a value");
             P.target_.geometricApproximation(r.loc, t, v);
         }},
        {"Identity", [](Parser& P, Request& r) { P.target_.identity(r.loc); }},
        {"Transform", [](Parser& P, Request& r) { auto v = r.numbers(16, "16 numbers"); Matrix16 m; std::copy(v.begin(), v.end(), m.begin()); P.target_.transform(r.loc, m); }},
        {"ConcatTransform", [](Parser& P, Request& r) { auto v = r.numbers(16, "16 numbers"); Matrix16 m; std::copy(v.begin(), v.end(), m.begin()); P.target_.concatTransform(r.loc, m); }},
        {"Translate", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers"); P.target_.translate(r.loc, v[0], v[1], v[2]); }},
        {"Rotate", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (angle x y z)"); P.target_.rotate(r.loc, v[0], v[1], v[2], v[3]); }},
        {"Scale", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers"); P.target_.scale(r.loc, v[0], v[1], v[2]); }},
        {"Skew", [](Parser& P, Request& r) { auto v = r.numbers(7, "7 numbers"); P.target_.skew(r.loc, v[0], v[1], v[2], v[3], v[4], v[5], v[6]); }},
        {"CoordinateSystem", [](Parser& P, Request& r) { P.target_.coordinateSystem(r.loc, r.string("a space name")); }},
        {"CoordSysTransform", [](Parser& P, Request& r) { P.target_.coordSysTransform(r.loc, r.string("a space name")); }},
        {"Color", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers"); P.target_.color(r.loc, V3f(v[0], v[1], v[2])); }},
        {"Opacity", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers"); P.target_.opacity(r.loc, V3f(v[0], v[1], v[2])); }},
        {"Sides",
         [](Parser& P, Request& r) {
             int s = r.integer("1 or 2");
             if (s != 1 && s != 2) r.fail(r.args[0].loc, "expected 1 or 2, got " + std::to_string(s));
             P.target_.sides(r.loc, s);
         }},
        {"Orientation",
         [](Parser& P, Request& r) {
             auto o = r.string("an orientation");
             if (o != "outside" && o != "inside" && o != "lh" && o != "rh")
                 r.fail(r.args[0].loc, "unknown orientation '" + o + "' (outside, inside, lh, rh)");
             P.target_.orientation(r.loc, o);
         }},
        {"ReverseOrientation", [](Parser& P, Request& r) { P.target_.reverseOrientation(r.loc); }},
        {"Surface", [](Parser& P, Request& r) { auto n = r.string("a shader name"); P.target_.surface(r.loc, n, P.readParams(r)); }},
        {"Displacement", [](Parser& P, Request& r) { auto n = r.string("a shader name"); P.target_.displacement(r.loc, n, P.readParams(r)); }},
        {"Atmosphere", [](Parser& P, Request& r) { auto n = r.string("a shader name"); P.target_.atmosphere(r.loc, n, P.readParams(r)); }},
        {"LightSource",
         [](Parser& P, Request& r) {
             auto n = r.string("a shader name");
             // Handle: a number (RIB 3.2) or a string (3.3+). Parameters come in pairs,
             // so an odd number of remaining arguments means the first is the handle.
             Handle h;
             size_t remaining = r.args.size() - r.cursor;
             if (remaining % 2 == 1) h = r.handle("a light handle");
             else r.fail(r.loc, "missing light handle");
             P.target_.lightSource(r.loc, n, h, P.readParams(r));
         }},
        {"Illuminate",
         [](Parser& P, Request& r) {
             Handle h = r.handle("a light handle");
             int on = r.integer("0 or 1");
             P.target_.illuminate(r.loc, h, on != 0);
         }},
        {"Sphere", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (radius zmin zmax thetamax)"); P.target_.sphere(r.loc, v[0], v[1], v[2], v[3], P.readParams(r)); }},
        {"Cylinder", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (radius zmin zmax thetamax)"); P.target_.cylinder(r.loc, v[0], v[1], v[2], v[3], P.readParams(r)); }},
        {"Cone", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers (height radius thetamax)"); P.target_.cone(r.loc, v[0], v[1], v[2], P.readParams(r)); }},
        {"Disk", [](Parser& P, Request& r) { auto v = r.numbers(3, "3 numbers (height radius thetamax)"); P.target_.disk(r.loc, v[0], v[1], v[2], P.readParams(r)); }},
        {"Torus", [](Parser& P, Request& r) { auto v = r.numbers(5, "5 numbers (rmajor rminor phimin phimax thetamax)"); P.target_.torus(r.loc, v[0], v[1], v[2], v[3], v[4], P.readParams(r)); }},
        {"Paraboloid", [](Parser& P, Request& r) { auto v = r.numbers(4, "4 numbers (rmax zmin zmax thetamax)"); P.target_.paraboloid(r.loc, v[0], v[1], v[2], v[3], P.readParams(r)); }},
        {"Hyperboloid", [](Parser& P, Request& r) { auto v = r.numbers(7, "7 numbers (point1 point2 thetamax)"); P.target_.hyperboloid(r.loc, V3f(v[0], v[1], v[2]), V3f(v[3], v[4], v[5]), v[6], P.readParams(r)); }},
        {"Polygon",
         [](Parser& P, Request& r) {
             ParamList pl = P.readParams(r);
             P.target_.polygon(r.loc, pointCount(r, pl), pl);
         }},
        {"GeneralPolygon", [](Parser& P, Request& r) { auto n = r.intArray("an array of loop vertex counts"); P.target_.generalPolygon(r.loc, n, P.readParams(r)); }},
        {"PointsPolygons",
         [](Parser& P, Request& r) {
             auto n = r.intArray("an array of vertex counts");
             auto v = r.intArray("an array of vertex indices");
             P.target_.pointsPolygons(r.loc, n, v, P.readParams(r));
         }},
        {"PointsGeneralPolygons",
         [](Parser& P, Request& r) {
             auto l = r.intArray("an array of loop counts");
             auto n = r.intArray("an array of vertex counts");
             auto v = r.intArray("an array of vertex indices");
             P.target_.pointsGeneralPolygons(r.loc, l, n, v, P.readParams(r));
         }},
        {"Curves",
         [](Parser& P, Request& r) {
             auto type = r.string("a curve type (\"linear\" or \"cubic\")");
             auto n = r.intArray("an array of vertex counts");
             auto wrap = r.string("\"periodic\" or \"nonperiodic\"");
             P.target_.curves(r.loc, type, n, wrap, P.readParams(r));
         }},
        {"Points",
         [](Parser& P, Request& r) {
             ParamList pl = P.readParams(r);
             P.target_.points(r.loc, pointCount(r, pl), pl);
         }},
        {"Blobby",
         [](Parser& P, Request& r) {
             const int nleaf = r.integer("the number of leaves");
             if (nleaf < 0) r.fail(r.args[0].loc, "the number of leaves must not be negative");
             auto code = r.intArray("an array of code");
             auto floats = r.floatArray("an array of floats");
             auto strings = r.stringArray("an array of strings");
             P.target_.blobby(r.loc, nleaf, code, floats, strings, P.readParams(r));
         }},
        {"Basis",
         [](Parser& P, Request& r) {
             Basis u = r.basis("a basis name or 16 numbers");
             int us = r.integer("the u step");
             Basis v = r.basis("a basis name or 16 numbers");
             int vs = r.integer("the v step");
             P.target_.basis(r.loc, u, us, v, vs);
         }},
        {"Patch", [](Parser& P, Request& r) { auto t = r.string("a patch type"); P.target_.patch(r.loc, t, P.readParams(r)); }},
        {"PatchMesh",
         [](Parser& P, Request& r) {
             auto t = r.string("a patch type");
             int nu = r.integer("nu");
             auto uw = r.string("\"periodic\" or \"nonperiodic\"");
             int nv = r.integer("nv");
             auto vw = r.string("\"periodic\" or \"nonperiodic\"");
             P.target_.patchMesh(r.loc, t, nu, uw, nv, vw, P.readParams(r));
         }},
        {"NuPatch",
         [](Parser& P, Request& r) {
             NuPatchArgs a;
             a.nu = r.integer("nu");
             a.uorder = r.integer("the u order");
             a.uknot = r.floatArray("an array of u knots");
             a.umin = r.number("umin");
             a.umax = r.number("umax");
             a.nv = r.integer("nv");
             a.vorder = r.integer("the v order");
             a.vknot = r.floatArray("an array of v knots");
             a.vmin = r.number("vmin");
             a.vmax = r.number("vmax");
             P.target_.nuPatch(r.loc, a, P.readParams(r));
         }},
        {"TrimCurve",
         [](Parser& P, Request& r) {
             TrimCurveArgs a;
             a.ncurves = r.intArray("an array of curve counts (one per loop)");
             a.order = r.intArray("an array of orders");
             a.knot = r.floatArray("an array of knots");
             a.min = r.floatArray("an array of min values");
             a.max = r.floatArray("an array of max values");
             a.n = r.intArray("an array of control point counts");
             a.u = r.floatArray("an array of u values");
             a.v = r.floatArray("an array of v values");
             a.w = r.floatArray("an array of w values");
             P.target_.trimCurve(r.loc, a);
         }},
        {"SubdivisionMesh",
         [](Parser& P, Request& r) {
             auto scheme = r.string("a scheme name");
             auto nv = r.intArray("an array of vertex counts");
             auto v = r.intArray("an array of vertex indices");
             std::vector<std::string> tags;
             std::vector<int> nargs, intargs;
             std::vector<float> floatargs;
             // Tags are optional; present when the next argument is an array of strings.
             const Arg* a = r.peek();
             if (a && (a->kind == Arg::StringArray || a->kind == Arg::NumberArray)) {
                 tags = r.stringArray("an array of tags");
                 nargs = r.intArray("an array of tag argument counts");
                 intargs = r.intArray("an array of integer tag arguments");
                 floatargs = r.floatArray("an array of float tag arguments");
             }
             P.target_.subdivisionMesh(r.loc, scheme, nv, v, tags, nargs, intargs, floatargs, P.readParams(r));
         }},
        {"Geometry", [](Parser& P, Request& r) { auto t = r.string("a geometry type"); P.target_.geometry(r.loc, t, P.readParams(r)); }},
        {"ObjectBegin", [](Parser& P, Request& r) { Handle h = r.handle("an object handle"); P.pushBlock("Object", r.loc); P.target_.objectBegin(r.loc, h); }},
        {"ObjectEnd", [](Parser& P, Request& r) { P.popBlock("Object", "ObjectEnd", r.loc); P.target_.objectEnd(r.loc); }},
        {"ObjectInstance", [](Parser& P, Request& r) { P.target_.objectInstance(r.loc, r.handle("an object handle")); }},
        {"ReadArchive", [](Parser& P, Request& r) { P.target_.readArchive(r.loc, r.string("an archive name")); }},
        {"Procedural",
         [](Parser& P, Request& r) {
             auto t = r.string("a procedural type");
             auto args = r.stringArray("an array of string arguments");
             auto b = r.numbers(6, "a bound of 6 numbers");
             std::array<float, 6> bound;
             std::copy(b.begin(), b.end(), bound.begin());
             P.target_.procedural(r.loc, t, args, bound);
         }},
        {"MotionBegin", [](Parser& P, Request& r) { auto t = r.floatArray("an array of times"); P.pushBlock("Motion", r.loc); P.target_.motionBegin(r.loc, t); }},
        {"MotionEnd", [](Parser& P, Request& r) { P.popBlock("Motion", "MotionEnd", r.loc); P.target_.motionEnd(r.loc); }},
    };
    auto it = table.find(r.name);
    if (it == table.end()) {
        diag_->warning(r.loc, "unknown request '" + r.name + "'; skipped");
        return;
    }
    it->second(*this, r);
    if (!r.atEnd()) {
        const Arg& extra = r.args[r.cursor];
        r.fail(extra.loc, std::string("unexpected extra argument (") + extra.kindName() + ")");
    }
}

}  // namespace inkray::rib
