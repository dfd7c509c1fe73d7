/* crosshatch: two families of hatching planes, the second only where it is darker,
 * written with a function that returns the ink of one family and its line phase. */
#include "inkray/patterns.h"
#include "inkray/lighting.h"

float hatchfamily(point PP; vector dir; float detail; float darkness; float fw; output float phase)
{
    float d = (PP . normalize(vtransform("shader", dir))) * detail;  /* dir is in current space */
    phase = d - floor(d);
    return filteredpulsetrain(d, darkness, fw * detail);
}

surface crosshatch(float detail = 30; float noiseamp = 0.08; float noisefreq = 8;
                   vector dir1 = vector "shader" (1, 0.2, 0); vector dir2 = vector "shader" (0, 0.3, 1);
                   float secondfrom = 0.5; color ink = 0; color paper = 1;)
{
    point PP = transform("shader", P);
    PP += vector(snoise(PP * noisefreq), snoise(PP * noisefreq + 3.1), snoise(PP * noisefreq + 7.7)) * noiseamp;
    float fw = filterwidth(xcomp(PP)) + filterwidth(ycomp(PP)) + filterwidth(zcomp(PP));
    normal Nf = faceforward(normalize(N), I);
    float lit;
    color unused = diffusewithin(Nf, PI / 2, lit);
    float dark = 1 - clamp(lit, 0, 1);
    float p1, p2;
    float a = hatchfamily(PP, dir1, detail, dark, fw, p1);
    float b = dark > secondfrom ? hatchfamily(PP, dir2, detail, (dark - secondfrom) * 2, fw, p2) : 0;
    float inked = max(a, b);
    Oi = Os;
    Ci = Os * mix(paper, ink, inked);
}
