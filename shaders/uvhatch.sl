/* uvhatch: hatching along the surface parameters of quadrics and patches, the first
 * method of the pen-and-ink work: lines of constant u (and of constant v), each as
 * wide as the surface is dark. With `cross` on, u and v lines together give
 * cross-hatching whose combined coverage still matches the tone. Lines are
 * box-filtered over the pixel. Outputs the ink coverage as `ink`. */
#include "inkray/patterns.h"

surface uvhatch(float ufrequency = 40; float vfrequency = 20; float cross = 1;
                float filterscale = 2; color pencolor = 0; color papercolor = 1;
                output varying float ink = 0;)
{
    normal Nf = faceforward(normalize(N), I);
    float lit = 0;
    illuminance(P, Nf, PI / 2) {
        lit += comp(Cl, 0) * (normalize(L) . Nf);
    }
    float dark = clamp(1 - lit, 0, 1);
    /* Two families of duty w cover 1 - (1 - w)^2: choose w for the tone. */
    float duty = cross > 0 ? 1 - sqrt(1 - dark) : dark;
    float su = u * ufrequency, sv = v * vfrequency;
    float inku = filteredpulsetrain(su, duty, filterwidth(su) * filterscale);
    float inkv = cross > 0 ? filteredpulsetrain(sv, duty, filterwidth(sv) * filterscale) : 0;
    ink = 1 - (1 - inku) * (1 - inkv);
    Oi = Os;
    Ci = Os * mix(papercolor, pencolor, ink);
}
