/* fbmcolor: fractal noise colouring; loops with break and continue decide how many
 * octaves a point gets (fewer where they would alias). */
#include "inkray/patterns.h"

surface fbmcolor(float frequency = 4; float octaves = 8; color c1 = color(0.2, 0.3, 0.1); color c2 = color(0.7, 0.6, 0.4);)
{
    point PP = transform("shader", P) * frequency;
    float fw = filterwidth(xcomp(PP));
    float sum = 0, amp = 0.5, freq = 1, i;
    for (i = 0; i < octaves; i += 1) {
        if (fw * freq > 0.5)
            break;          /* finer octaves would alias */
        freq *= 2;
        amp *= 0.5;
        if (i == 0)
            continue;       /* the first octave is the base colour */
        sum += amp * snoise(PP * freq);
    }
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * mix(c1, c2, clamp(0.5 + sum * 2, 0, 1)) * (0.2 + 0.8 * diffuse(Nf));
}
