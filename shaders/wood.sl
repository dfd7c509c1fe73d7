/* wood: concentric rings around the shader-space z axis, wobbled by noise. */
#include "inkray/patterns.h"

surface wood(float Ka = 0.2; float Kd = 0.7; float Ks = 0.2; float roughness = 0.15;
             float ringscale = 12; float grain = 0.3;
             color lightwood = color(0.7, 0.5, 0.3); color darkwood = color(0.35, 0.2, 0.1);)
{
    point PP = transform("shader", P);
    PP += vector(snoise(PP * 2), snoise(PP * 2 + 5.3), 0) * grain;
    float r = sqrt(xcomp(PP) * xcomp(PP) + ycomp(PP) * ycomp(PP)) * ringscale;
    r += abs(snoise(r)) * 0.4;
    float ring = smoothstep(0.2, 0.6, mod(r, 1)) - smoothstep(0.7, 0.9, mod(r, 1));
    color Ct = mix(lightwood, darkwood, ring);
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    Oi = Os;
    Ci = Os * (Ct * (Ka * ambient() + Kd * diffuse(Nf)) + Ks * specular(Nf, V, roughness));
}
