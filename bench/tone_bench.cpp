// Tone fidelity of the pen-and-ink shader (docs/penink.md): prints tone_mae, the
// mean difference between the blurred ink coverage on a lit sphere and 1 - N.L,
// and the antialiasing comparison: one filtered sample per pixel against 64.
#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "bench_cli.h"
#include "tone.h"

using namespace inkray;

namespace {

// A grey PNG of a W x H plane (-1: the paper colour around the sphere).
void writeGrey(const std::string& path, const std::vector<float>& v, int W, int H) {
    std::vector<unsigned char> px(v.size());
    for (size_t i = 0; i < v.size(); ++i) px[i] = v[i] < 0 ? 235 : (unsigned char)(255 * (1 - std::clamp(v[i], 0.f, 1.f)));
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(W, H, 1, OIIO::TypeDesc::UINT8);
    if (out && out->open(path, spec)) out->write_image(OIIO::TypeDesc::UINT8, px.data()), out->close();
}

}  // namespace

// tone_bench [resolution] [--images DIR] [--stroke-width FORMULA]: with --images,
// also writes the beauty, the blurred ink and the target tone as PNGs
// (docs/penink.md shows them); --stroke-width tries another width formula for the
// streamline tone (strokes_tone_mae).
int main(int argc, char** argv) try {
    int res = 400;
    std::string images;
    std::string strokeFormula = "(1 - light) * spacing * 1.3";  // --stroke-width: another formula
    bench::Cli cli("tone_bench", "Printed tone against the target on a sphere and a ramp");
    cli.app().add_option("resolution", res, "the frame's side in pixels")->check(CLI::Range(16, 8192));
    cli.app().add_option("--images", images, "write the measured pictures to this folder");
    cli.app().add_option("--stroke-width", strokeFormula, "another width formula for the stroke layers");
    cli.parse(argc, argv);
    // The line spacing on screen: the sphere's radius in pixels over the lines per unit.
    const float radiusPx = float(res) / 2 / std::tan(15 * float(M_PI) / 180) / 5;
    const float spacingPx = radiusPx / 18;  // penink's detail x scale
    const output::Image img = tone::render(tone::sphereScene("Surface \"penink\"", res, 1));
    const tone::Result t = tone::measure(img, spacingPx);
    std::printf("resolution=%d line_spacing_px=%.1f pixels=%d\ntone_mae=%.4f\n", res, spacingPx, t.pixels, t.mae);
    if (!images.empty()) {
        std::vector<float> ink(size_t(res * res), -1.f);
        const int ic = img.channelIndex("ink"), ac = img.channelIndex("A");
        for (int y = 0; y < res; ++y)
            for (int x = 0; x < res; ++x)
                if (img.at(x, y)[ac] > 0.5f) ink[size_t(y * res + x)] = img.at(x, y)[ic];
        writeGrey(images + "/tone_ink.png", ink, res, res);
        writeGrey(images + "/tone_blurred.png", t.blurred, res, res);
        writeGrey(images + "/tone_target.png", t.target, res, res);
    }
    // uvhatch on the same sphere, its poles on the screen's left and right: lines
    // of latitude 20 to a half turn.
    const output::Image uv = tone::render(tone::sphereScene("Rotate 90 1 0 0 Surface \"uvhatch\"", res, 1));
    std::printf("uvhatch_tone_mae=%.4f\n", tone::measure(uv, radiusPx * float(M_PI) / 20).mae);
    // Object-space streamlines on the same sphere (docs/strokes.md), 5 pixels apart,
    // as wide as the dark fraction of their mean distance: their ink is the strokes
    // layer's coverage. The line cache is off so the figure is always fresh.
    setenv("INKRAY_CACHE", "off", 1);
    auto strokesToneMae = [&](const std::string& attribute) {
        output::Image st = tone::render(tone::sphereScene(attribute, res, 1));
        const int ic = st.channelIndex("ink"), sc = st.channelIndex("strokes.A");
        if (ic < 0 || sc < 0) return -1.0;
        for (int y = 0; y < st.height; ++y)
            for (int x = 0; x < st.width; ++x) st.at(x, y)[ic] = st.at(x, y)[sc];
        return tone::measure(st, 5).mae;
    };
    std::printf("strokes_line_spacing_px=5.0\nstrokes_tone_mae=%.4f\n",
                strokesToneMae("Attribute \"strokes\" \"float pixelspacing\" [5] \"string width\" [\"" +
                               strokeFormula + "\"]"));
    // The layer's default width and density formulas (the tone, a 1-pixel pen at least).
    std::printf("strokes_default_tone_mae=%.4f\n", strokesToneMae("Attribute \"strokes\" \"float pixelspacing\" [5]"));
    // Plane sections half-toning the frame (docs/sections.md), 5 pixels apart.
    std::printf("sections_tone_mae=%.4f\n",
                strokesToneMae("Attribute \"strokes\" \"string lines\" [\"sections\"] \"vector normal\" [1 1 0] "
                               "\"float pixelspacing\" [5]"));
    return 0;
} catch (const std::exception& e) {
    return bench::reportError("tone_bench", e);
}
