// Temporal coherence benchmark (issue 6, docs/animation.md): the demo animation
// scenes/animation/turntable.rib rendered as it is (object-space hatching: penink
// planes in each object's space, streamlines on the bunny, the flag through Pref)
// and with screen-space hatching (shaders/screenhatch.sl), every pair of
// consecutive frames warped onto each other (bench/flicker.h).
// Prints flicker (ours), flicker_baseline and flicker_ratio over the moving
// objects, medians over the frame pairs, and per object. Then the same for a
// turntable of perspective contouring (issue 14, docs/contouring.md): the curved
// vessel of scenes/contouring/vessel.rib with two ROIs, turning 3 degrees a frame,
// against screen-space hatching of the same frames (contouring_flicker_ratio;
// the goal is 0.1 at most).
// flicker_bench [--frames N] [--res WxH] [--errors DIR]   (default: 24 frames at 640x400;
// --errors writes the first pair's per-pixel differences)
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "bench_cli.h"
#include "flicker.h"
#include "output/image_io.h"
#include "trace_only.h"

using namespace inkray;

int main(int argc, char** argv) try {
    int frames = 24, W = 640, H = 400, spp = 0;
    std::string errorsDir;  // --errors DIR: the per-pixel differences of the first pair, as EXR
    std::string res;
    bench::Cli cli("flicker_bench", "Frame-to-frame flicker of the turntable against screen-space hatching");
    cli.app().add_option("--frames", frames, "frames of the turntable")->check(CLI::Range(2, 10000));
    cli.app().add_option("--spp", spp, "samples per pixel side (0: the scene's)")->check(CLI::Range(0, 64));
    cli.app().add_option("--errors", errorsDir, "write the first pair's per-pixel differences here, as EXR");
    cli.app()
        .add_option("--res", res, "resolution, WxH")
        ->check([](const std::string& s) {
            int w = 0, h = 0;
            char end = 0;
            return std::sscanf(s.c_str(), "%dx%d%c", &w, &h, &end) == 2 && w > 0 && h > 0 && w <= 16384 && h <= 16384
                       ? std::string()
                       : std::string("expected WxH, e.g. 640x400");
        });
    cli.parse(argc, argv);
    if (!res.empty()) std::sscanf(res.c_str(), "%dx%d", &W, &H);
    const std::string path = std::string(INKRAY_SOURCE_DIR) + "/scenes/animation/turntable.rib";
    const std::string ours = flicker::readText(path);
    const std::string base = flicker::screenSpaceVersion(ours);
    std::set<int> wanted;
    for (int f = 1; f <= frames; ++f) wanted.insert(f);
    const auto A = flicker::renderFrames(ours, path, wanted, W, H, 2, spp);
    const auto B = flicker::renderFrames(base, path, wanted, W, H, 2, spp);
    const std::set<std::string> moving = {"bunny", "torus", "flag"};
    std::vector<double> fo, fb, ratio, io, ib, rel;
    std::map<std::string, std::vector<double>> objO, objB;
    for (int f = 1; f < frames; ++f) {
        if (!A.count(f) || !A.count(f + 1)) continue;
        std::vector<float> eo, eb;
        const auto o = flicker::measure(A.at(f), A.at(f + 1), moving, &eo);
        const auto b = flicker::measure(B.at(f), B.at(f + 1), moving, &eb);
        if (!errorsDir.empty() && f == 1) {
            for (auto* e : {&eo, &eb}) {
                output::Image img;
                img.width = img.fullWidth = W, img.height = img.fullHeight = H;
                img.channelNames = {"Y"};
                img.formats = {output::ChannelFormat::Float};
                img.pixels.assign(e->begin(), e->end());
                output::writeImage(
                    errorsDir + (e == &eo ? "/flicker_ours.exr" : "/flicker_baseline.exr"), img,
                    output::ColorManager(""));
            }
            output::writeImage(errorsDir + "/frame2.exr", A.at(2).image, output::ColorManager(""));
        }
        fo.push_back(o.flicker), fb.push_back(b.flicker),
            ratio.push_back(b.flicker > 0 ? o.flicker / b.flicker : 0);
        io.push_back(o.ink), ib.push_back(b.ink),
            rel.push_back(b.relative() > 0 ? o.relative() / b.relative() : 0);
        for (auto& [n, v] : o.perObject) objO[n].push_back(v);
        for (auto& [n, v] : b.perObject) objB[n].push_back(v);
    }
    std::printf("frames=%d resolution=%dx%d pairs=%zu\n", frames, W, H, fo.size());
    std::printf("flicker=%.4f\nflicker_baseline=%.4f\nflicker_ratio=%.3f\n", bench::median(fo),
                bench::median(fb), bench::median(ratio));
    // The same per unit of ink (the two looks draw different amounts of it).
    std::printf("ink=%.3f\nink_baseline=%.3f\nrelative_flicker_ratio=%.3f\n", bench::median(io),
                bench::median(ib), bench::median(rel));
    for (auto& [n, v] : objO)
        std::printf("%s_flicker=%.4f %s_flicker_baseline=%.4f\n", n.c_str(), bench::median(v),
                    n.c_str(), bench::median(objB[n]));
    // Perspective contouring on a turntable.
    std::string axis;
    for (int i = 0; i <= 24; ++i) {
        const double t = 240.0 * M_PI / 180 * i / 24;
        char b[64];
        std::snprintf(b, sizeof b, "%.4f %.4f 0  ", 1.3 * std::cos(t), 1.3 * std::sin(t));
        axis += b;
    }
    std::string rib =
        "Option \"penink\" \"int composite\" [1] \"color papercolor\" [0.97 0.95 0.89]\n"
        "Option \"strokes\" \"string composite\" [\"over\"]\n"
        "Format 640 400 1\nPixelSamples 3 3\nPixelFilter \"gaussian\" 2 2\nProjection \"perspective\" \"fov\" [32]\n";
    for (int f = 1; f <= frames; ++f) {
        rib += "FrameBegin " + std::to_string(f) + "\n";
        rib += "Display \"c.####.exr\" \"openexr\" \"rgba\"\nDisplay \"+c.####.exr\" \"openexr\" \"P\"\n"
               "Display \"+c.####.exr\" \"openexr\" \"id\"\n";  // (a torus: no Pref)
        rib += "Translate 0 -0.5 6\nRotate -40 1 0 0\nWorldBegin\n"
               "LightSource \"distantlight\" 1 \"from\" [-3 5 -4] \"to\" [0 0 0] \"intensity\" [1]\n"
               "AttributeBegin\nAttribute \"identifier\" \"name\" [\"vessel\"]\n";
        rib += "Rotate " + std::to_string(3 * (f - 1) - 30) + " 0 0 1\n";
        rib += "Surface \"penink\" \"float planes\" [0]\n";
        rib += "Attribute \"strokes\" \"string lines\" [\"contouring\"] \"float pixelspacing\" [5] \"point axis\" [" +
               axis + "] \"float roi\" [0.2 0.42 0.62 0.84] \"float silhouette\" [0]\n";
        rib += "Torus 1.3 0.35 0 360 240\nAttributeEnd\nWorldEnd\nFrameEnd\n";
    }
    const std::string cbase = flicker::screenSpaceVersion(rib);
    const std::string contouringPath = "contouring-turntable.rib";  // generated here, named for messages
    const auto C = flicker::renderFrames(rib, contouringPath, wanted, W, H, 2, spp);
    const auto D = flicker::renderFrames(cbase, contouringPath, wanted, W, H, 2, spp);
    std::vector<double> co, cb, cr;
    for (int f = 1; f < frames; ++f) {
        if (!C.count(f) || !C.count(f + 1)) continue;
        const auto o = flicker::measure(C.at(f), C.at(f + 1), {"vessel"});
        const auto b = flicker::measure(D.at(f), D.at(f + 1), {"vessel"});
        co.push_back(o.flicker), cb.push_back(b.flicker), cr.push_back(b.flicker > 0 ? o.flicker / b.flicker : 0);
    }
    std::printf("contouring_flicker=%.4f\ncontouring_flicker_baseline=%.4f\ncontouring_flicker_ratio=%.3f\n",
                bench::median(co), bench::median(cb), bench::median(cr));
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("flicker_bench", e);
}
