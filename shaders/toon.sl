/* toon: cel shading in `bands` flat tones, lights within 90 degrees of the normal. */
#include "inkray/lighting.h"

surface toon(float bands = 3; float Ka = 0.1; color shadowcolor = color(0.2, 0.2, 0.35);)
{
    normal Nf = faceforward(normalize(N), I);
    float raw;
    color unused = diffusewithin(Nf, PI / 2, raw);
    float level = min(floor(raw * bands) / (bands - 1), 1);
    Oi = Os;
    Ci = Os * mix(shadowcolor * Cs, Cs, level) + Ka * ambient();
}
