// Tone fidelity of the pen-and-ink shader (docs/penink.md): prints tone_mae, the
// mean difference between the blurred ink coverage on a lit sphere and 1 - N.L,
// and the antialiasing comparison: one filtered sample per pixel against 64.
#include <cstdio>
#include <cstdlib>

#include "tone.h"

using namespace inkray;

int main(int argc, char** argv) {
    const int res = argc > 1 ? std::atoi(argv[1]) : 400;
    // The line spacing on screen: the sphere's radius in pixels over the lines per unit.
    const float radiusPx = float(res) / 2 / std::tan(15 * float(M_PI) / 180) / 5;
    const float spacingPx = radiusPx / 18;  // penink's detail x scale
    const output::Image img = tone::render(tone::sphereScene("Surface \"penink\"", res, 1));
    const tone::Result t = tone::measure(img, spacingPx);
    std::printf("resolution=%d line_spacing_px=%.1f pixels=%d\ntone_mae=%.4f\n", res, spacingPx, t.pixels, t.mae);
    // uvhatch on the same sphere, its poles on the screen's left and right: lines
    // of latitude 20 to a half turn.
    const output::Image uv = tone::render(tone::sphereScene("Rotate 90 1 0 0 Surface \"uvhatch\"", res, 1));
    std::printf("uvhatch_tone_mae=%.4f\n", tone::measure(uv, radiusPx * float(M_PI) / 20).mae);
    return 0;
}
