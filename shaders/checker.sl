/* checker: a box-filtered checkerboard in (s, t): no moire at a distance. */
#include "inkray/patterns.h"

surface checker(float Kd = 0.8; float Ka = 0.2; float frequency = 8;
                color blackcolor = color(0.1, 0.1, 0.1);)
{
    float ss = s * frequency, tt = t * frequency;
    float fs = filterwidth(ss), ft = filterwidth(tt);
    /* 1 on the white squares: two pulse trains of duty 1/2, combined by XOR */
    float a = filteredpulsetrain(ss, 0.5, fs), b = filteredpulsetrain(tt, 0.5, ft);
    float white = a * b + (1 - a) * (1 - b);
    normal Nf = faceforward(normalize(N), I);
    color base = mix(blackcolor, Cs, white);
    Oi = Os;
    Ci = Os * base * (Ka * ambient() + Kd * diffuse(Nf));
}
