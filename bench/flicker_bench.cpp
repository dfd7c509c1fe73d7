// Temporal coherence benchmark (issue 6, docs/animation.md): the demo animation
// scenes/animation/turntable.rib rendered as it is (object-space hatching: penink
// planes in each object's space, streamlines on the bunny, the flag through Pref)
// and with screen-space hatching (shaders/screenhatch.sl), every pair of
// consecutive frames warped onto each other (bench/flicker.h).
// Prints flicker (ours), flicker_baseline and flicker_ratio over the moving
// objects, medians over the frame pairs, and per object.
// flicker_bench [--frames N] [--res WxH] [--errors DIR]   (default: 24 frames at 640x400;
// --errors writes the first pair's per-pixel differences)
#include <cstdio>
#include <cstring>
#include <string>

#include "flicker.h"
#include "output/image_io.h"
#include "trace_only.h"

using namespace inkray;

int main(int argc, char** argv) {
    int frames = 24, W = 640, H = 400, spp = 0;
    std::string errorsDir;  // --errors DIR: the per-pixel differences of the first pair, as EXR
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) frames = std::atoi(argv[++i]);
        if (!std::strcmp(argv[i], "--spp") && i + 1 < argc)
            spp = std::atoi(argv[++i]);
        else if (!std::strcmp(argv[i], "--errors") && i + 1 < argc)
            errorsDir = argv[++i];
        else if (!std::strcmp(argv[i], "--res") && i + 1 < argc)
            std::sscanf(argv[++i], "%dx%d", &W, &H);
    }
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
    return 0;
}
