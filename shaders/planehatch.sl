/* planehatch: the simplest plane hatching. Planes with normal `dir` in shader space
 * cut the surface into lines `detail` per unit; noise bends them; the line is as
 * wide as the surface is dark (a smoothstep taper of the diffuse light).
 *
 * With `autolod` (the default) the lines keep a pen's width and spacing on screen at
 * every depth and are filtered (inkray/hatching.h); `autolod 0` is the original
 * hard threshold in shader space, a legacy shader's look, which the VM benchmark
 * (bench/torus_hatch.rib) keeps measuring. */
#include "inkray/hatching.h"

surface planehatch(float detail = 40; float noisefreq = 10; float noiseamp = 0.1;
                   vector dir = vector "shader" (1, 0.3, 0.2);
                   float widthofink = 0.9; float clipvalue = 0.85; float taperinitialise = 0.05;
                   color inkcolor = 0; color papercolor = 1;
                   float autolod = -1; float pixelspacing = -1; float minwidth = -1; float maxwidth = -1;
                   float maxcoverage = -1;)
{
    point PP = transform("shader", P);
    PP += noise(PP * noisefreq) * noiseamp;
    float d = (PP . normalize(vtransform("shader", dir))) * detail;

    normal Nf = faceforward(normalize(N), I);
    float lit = 0;
    illuminance(P, Nf, PI / 2) {
        lit += comp(Cl, 0) * (normalize(L) . Nf);
    }
    float width = widthofink * (1 - smoothstep(taperinitialise, clipvalue, lit));
    float ink = 0;
    if (peninksetting(autolod, "autolod", 1) != 0) {
        float cap = clamp(peninksetting(maxcoverage, "maxcoverage", INKRAY_MAXCOVERAGE), 0, 1);
        float wmin = peninksetting(minwidth, "minwidth", INKRAY_MINWIDTH);
        ink = lodlines(d, filterwidth(d), min(width, cap), peninksetting(pixelspacing, "pixelspacing", INKRAY_PIXELSPACING),
                       wmin, max(peninksetting(maxwidth, "maxwidth", INKRAY_MAXWIDTH), wmin), 1);
    } else {
        float stripe = d - floor(d);
        ink = stripe < width ? 1 : 0;
    }
    Oi = Os;
    Ci = Os * mix(papercolor, inkcolor, ink);
}
