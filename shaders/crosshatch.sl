/* crosshatch: two families of hatching planes, the second only where it is darker.
 *
 * With `autolod` (the default) the tone 1 - light (capped at `maxcoverage`) is split
 * between the families, the second coming in from `secondfrom`, and each draws
 * lines that keep a pen's width and spacing on screen (inkray/hatching.h);
 * `autolod 0` draws the original fixed lines, each family's duty cycle its share of
 * the darkness, box-filtered. */
#include "inkray/patterns.h"
#include "inkray/lighting.h"
#include "inkray/hatching.h"

float hatchfamily(point PP; vector dir; float detail; float darkness; float fw; output float phase)
{
    float d = (PP . normalize(vtransform("shader", dir))) * detail;  /* dir is in current space */
    phase = d - floor(d);
    return filteredpulsetrain(d, darkness, fw * detail);
}

surface crosshatch(float detail = 30; float noiseamp = 0.08; float noisefreq = 8;
                   vector dir1 = vector "shader" (1, 0.2, 0); vector dir2 = vector "shader" (0, 0.3, 1);
                   float secondfrom = 0.5; color ink = 0; color paper = 1;
                   float autolod = -1; float pixelspacing = -1; float minwidth = -1; float maxwidth = -1;
                   float maxcoverage = -1;)
{
    point PP = transform("shader", P);
    PP += vector(snoise(PP * noisefreq), snoise(PP * noisefreq + 3.1), snoise(PP * noisefreq + 7.7)) * noiseamp;
    normal Nf = faceforward(normalize(N), I);
    float lit;
    color unused = diffusewithin(Nf, PI / 2, lit);
    float dark = 1 - clamp(lit, 0, 1);
    float inked = 0;
    if (peninksetting(autolod, "autolod", 1) != 0) {
        float cap = clamp(peninksetting(maxcoverage, "maxcoverage", INKRAY_MAXCOVERAGE), 0, 1);
        float spacing = peninksetting(pixelspacing, "pixelspacing", INKRAY_PIXELSPACING);
        float wmin = peninksetting(minwidth, "minwidth", INKRAY_MINWIDTH);
        float wmax = max(peninksetting(maxwidth, "maxwidth", INKRAY_MAXWIDTH), wmin);
        vector n1 = normalize(vtransform("shader", dir1)), n2 = normalize(vtransform("shader", dir2));
        normal Ns = normalize(ntransform("shader", Nf));
        float d1 = (PP . n1) * detail, d2 = (PP . n2) * detail;
        float c1, c2, c3;
        tonesplit(min(dark, cap), 1, smoothstep(secondfrom - 0.1, secondfrom + 0.1, dark), -1,
                  tangency(length(n1 ^ Ns)), tangency(length(n2 ^ Ns)), 0, c1, c2, c3);
        inked = 1 - (1 - lodlines(d1, filterwidth(d1), c1, spacing, wmin, wmax, 1)) *
                        (1 - lodlines(d2, filterwidth(d2), c2, spacing, wmin, wmax, 1));
    } else {
        float fw = filterwidth(xcomp(PP)) + filterwidth(ycomp(PP)) + filterwidth(zcomp(PP));
        float p1, p2;
        float a = hatchfamily(PP, dir1, detail, dark, fw, p1);
        float b = dark > secondfrom ? hatchfamily(PP, dir2, detail, (dark - secondfrom) * 2, fw, p2) : 0;
        inked = max(a, b);
    }
    Oi = Os;
    Ci = Os * mix(paper, ink, inked);
}
