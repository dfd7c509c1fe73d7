/* patterns.h: shared pattern helpers for inkray's shaders, in the classic RenderMan
 * style: macros for cheap things, functions for the rest. Include with
 *     #include "inkray/patterns.h"       (the shader folder is on the -I path)
 */
#ifndef INKRAY_PATTERNS_H
#define INKRAY_PATTERNS_H 1

#define MINFILTERWIDTH 1.0e-6
#define snoise(p) (2 * noise(p) - 1)
#define boxstep(a, b, x) clamp(((x) - (a)) / ((b) - (a)), 0, 1)
#define repeat(x, freq) mod((x) * (freq), 1)

/* The integral of a unit-period pulse train that is 1 on [0, w): used to box-filter
 * stripes analytically. */
float pulsetrainintegral(float x; float w)
{
    return floor(x) * w + min(x - floor(x), w);
}

/* A pulse train of duty w, box-filtered over [x - fw/2, x + fw/2]. */
float filteredpulsetrain(float x; float w; float fw)
{
    float width = max(fw, MINFILTERWIDTH);
    float x0 = x - width / 2, x1 = x0 + width;
    return (pulsetrainintegral(x1, w) - pulsetrainintegral(x0, w)) / width;
}

/* A single pulse on [edge0, edge1), box-filtered. */
float filteredpulse(float edge0, edge1, x, fw)
{
    float x0 = x - fw / 2, x1 = x0 + fw;
    return max(0, (min(x1, edge1) - max(x0, edge0)) / max(fw, MINFILTERWIDTH));
}

/* Fractional Brownian motion: `octaves` of noise, each twice the frequency and
 * `gain` the amplitude of the last; also returns the highest frequency used. */
float fbm(point p; float octaves; float lacunarity; float gain; output float maxfreq)
{
    float sum = 0, amp = 1, freq = 1, i;
    for (i = 0; i < octaves; i += 1) {
        sum += amp * snoise(p * freq);
        amp *= gain;
        freq *= lacunarity;
    }
    maxfreq = freq;
    return sum;
}

/* Turbulence: like fbm with |noise|, stopping early where the detail would be
 * smaller than the pixel (fw is the filter width of p). */
float turbulence(point p; float fw; float octaves)
{
    float sum = 0, scale = 1, i;
    for (i = 0; i < octaves; i += 1) {
        if (scale * fw > 0.5)
            break;
        sum += abs(snoise(p * scale)) / scale;
        scale *= 2;
    }
    return sum;
}

#endif
