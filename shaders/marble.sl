/* marble: veins from turbulence, coloured through a spline of marble tones. */
#include "inkray/patterns.h"

surface marble(float Ka = 0.2; float Kd = 0.6; float Ks = 0.4; float roughness = 0.08;
               float veinfreq = 2; float octaves = 6;)
{
    point PP = transform("shader", P) * veinfreq;
    float fw = filterwidth(xcomp(PP)) + filterwidth(ycomp(PP));
    float x = xcomp(PP) + turbulence(PP, fw, octaves) * 2;
    float v = 0.5 + 0.5 * sin(x * PI);
    color Ct = spline(v, color(0.9, 0.9, 0.85), color(0.9, 0.9, 0.85), color(0.75, 0.75, 0.7),
                      color(0.5, 0.5, 0.55), color(0.2, 0.2, 0.25), color(0.2, 0.2, 0.25));
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    Oi = Os;
    Ci = Os * (Ct * (Ka * ambient() + Kd * diffuse(Nf)) + Ks * specular(Nf, V, roughness));
}
