/* brick: running-bond bricks and mortar in (s, t), each brick a little different. */
#include "inkray/patterns.h"

surface brick(float Ka = 0.3; float Kd = 0.8;
              color brickcolor = color(0.6, 0.15, 0.1);
              color mortarcolor = color(0.55, 0.55, 0.5);
              float brickwidth = 0.25; float brickheight = 0.08; float mortarthickness = 0.01;)
{
    uniform float bmwidth = brickwidth + mortarthickness;
    uniform float bmheight = brickheight + mortarthickness;
    uniform float mwf = mortarthickness * 0.5 / bmwidth;
    uniform float mhf = mortarthickness * 0.5 / bmheight;
    float ss = s / bmwidth, tt = t / bmheight;
    /* every other row is shifted by half a brick */
    if (mod(tt * 0.5, 1) > 0.5)
        ss += 0.5;
    float sbrick = floor(ss), tbrick = floor(tt);
    ss -= sbrick;
    tt -= tbrick;
    float w = step(mwf, ss) - step(1 - mwf, ss);
    float h = step(mhf, tt) - step(1 - mhf, tt);
    color bc = brickcolor * (0.8 + 0.4 * cellnoise(sbrick + 0.5, tbrick + 0.5));
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * mix(mortarcolor, bc, w * h) * (Ka * ambient() + Kd * diffuse(Nf));
}
