/* hatching.h: families of hatching lines with a screen-space level of detail, for
 * shaders that draw ink lines as a solid texture (penink, planehatch, crosshatch).
 *
 * A family is a line coordinate d (a line wherever d is an integer at level 0,
 * e.g. d = (P . n) * detail for parallel planes). Its lines form nested sets: level
 * k + 1 keeps every line of level k and adds the ones half-way between, so a set
 * is never re-laid out, only added to. Each point picks its level from how fast d
 * changes on screen (filterwidth(d), in d per pixel), so the lines stay `spacing`
 * pixels apart at every depth: a plane running to the horizon gets fewer lines far
 * away, not a grey wash, and a close-up gets more lines, not wide bars. The
 * fractional part of the level is the width of the lines of the next level, grown
 * from zero, so lines grow in rather than pop (the idea of tonal art maps and of
 * prioritized strokes).
 *
 * Tone is carried by line width, then by line count: a family of ink coverage c at
 * spacing s draws lines c * s pixels wide; where that would be thinner than
 * `minwidth` the family takes fewer lines (a coarser level, the lines of highest
 * priority stay), and where it would be wider than `maxwidth` it takes more. So a
 * line in the lights is as dark as one in the shadows: lines drop out instead of
 * turning into grey hairlines.
 *
 * Everything is filtered analytically (a tent a pixel wide each side), so one
 * sample per pixel gives clean lines and the mean tone holds to the horizon.
 */
#ifndef INKRAY_HATCHING_H
#define INKRAY_HATCHING_H 1

/* Built-in defaults of the level-of-detail settings; a scene overrides them with
 * Option "penink" (pixelspacing, minwidth, maxwidth, maxcoverage, autolod) and a
 * shader with its own parameters (a negative parameter means "not set"). */
#define INKRAY_PIXELSPACING 6
#define INKRAY_MINWIDTH 1
#define INKRAY_MAXWIDTH 3
#define INKRAY_MAXCOVERAGE 0.9

/* A setting: the shader parameter if it is set (>= 0), else Option "penink"
 * "float <name>", else the built-in default. */
float peninksetting(float param; string name; float fallback)
{
    float v = fallback;
    if (param >= 0)
        v = param;
    else {
        float o = 0;
        if (option(concat("penink:", name), o) == 1)
            v = o;
    }
    return v;
}

/* The fraction of a tent filter of half-width 1 centred on 0 that lies below v:
 * 0.5 (1 + v)^2 below 0 and 1 - 0.5 (1 - v)^2 above, as one expression. */
float tentbelow(float v)
{
    float c = clamp(v, -1, 1);
    return 0.5 + c - 0.5 * c * abs(c);
}

/* Coverage of a line of width w whose centre is `q` from the point, under the
 * tent of half-width 1/invh. */
float tentline(float q; float w; float invh)
{
    return tentbelow((q + w / 2) * invh) - tentbelow((q - w / 2) * invh);
}

/* The level (log2 of the density relative to level 0) at which a family whose line
 * coordinate changes by `dpx` per pixel lays lines `want` pixels apart. */
float hatchlevel(float dpx; float want)
{
    return clamp(-log(max(dpx * want, 1e-20), 2), -24, 8);
}

/* The spacing in pixels a family of coverage c takes: `spacing`, unless its lines
 * would be thinner than minwidth (then fewer lines, at most 16 spacings apart) or
 * wider than maxwidth (then more lines). */
float hatchspacing(float c; float spacing; float minwidth; float maxwidth)
{
    float want = spacing;
    if (c > 0)
        want = min(clamp(spacing, minwidth / c, maxwidth / c), 16 * spacing);
    return want;
}

/* Ink coverage of one family: line coordinate d, its change per pixel dpx
 * (filterwidth(d)), the coverage c it must lay down (0..1), spacing, minwidth and
 * maxwidth in pixels, and the filter's half-width in pixels.
 *
 * The lines are filtered with a tent (a pixel's box convolved with itself: its side
 * lobes are the square of a box's, so the lines' sharp edges alias less where a
 * plane recedes). The coordinate is reduced to the nearest full line first, so
 * that far from the origin nothing cancels away. A tent under half a period wide
 * sees only that line, its neighbour on the near side and the two half-way lines
 * of the next level (the level of detail keeps lines at least three pixels
 * apart, so this is the usual case); towards a half-width of one period, where a
 * tent averages a periodic pattern exactly, it blends to the mean coverage. */
float lodlines(float d; float dpx; float c; float spacing; float minwidth; float maxwidth; float filterscale)
{
    float cov = 0;
    if (c > 0) {  /* skipped for a whole run of points where the family is not wanted */
        float cc = min(c, 0.98);
        float level = hatchlevel(dpx, hatchspacing(cc, spacing, minwidth, maxwidth));
        float k = floor(level), t = level - k;
        float period = pow(2, -k);
        /* Full lines w wide every period, the next level's lines t * w wide between
         * them: the mean coverage is (w + t w) / period = cc at every t. */
        float w = cc * period / (1 + t);
        float h = max(dpx * filterscale, 1e-6 * period);
        float invh = 1 / h;
        float xr = d - period * floor(d / period + 0.5);
        float side = xr >= 0 ? period : -period;
        float near = tentline(-xr, w, invh) + tentline(side - xr, w, invh) +
                     tentline(0.5 * period - xr, w * t, invh) + tentline(-0.5 * period - xr, w * t, invh);
        cov = clamp(mix(near, cc, smoothstep(0.5 * period, period, h)), 0, 1);
    }
    return cov;
}

/* How much a family whose plane normal makes sin(angle) `sintheta` with the surface
 * normal may draw: near 0 the planes are nearly tangent (rings around a pole), so
 * the family fades out and hands its tone to the others. */
float tangency(float sintheta)
{
    return smoothstep(0.2, 0.45, sintheta);
}

/* Splits a total coverage C among three families so that 1 - prod(1 - c_i) = C:
 * c_i = 1 - (1 - C)^(w_i / sum w). `act` is how much each family is wanted at this
 * light (its clip values), `tang` how well it can draw here (tangency()); where
 * every wanted family is nearly tangent the others take over. */
void tonesplit(float C; float act1, act2, act3; float tang1, tang2, tang3;
               output float c1, c2, c3)
{
    float amax = max(max(act1, act2), max(act3, 1e-6));
    float a1 = act1 / amax, a2 = act2 / amax, a3 = act3 / amax;
    float fallback = clamp(1 - (a1 * tang1 + a2 * tang2 + a3 * tang3), 0, 1);
    float w1 = (tang1 + 1e-3) * max(a1, fallback * step(0, act1));
    float w2 = (tang2 + 1e-3) * max(a2, fallback * step(0, act2));
    float w3 = (tang3 + 1e-3) * max(a3, fallback * step(0, act3));
    float sum = max(w1 + w2 + w3, 1e-9);
    float logrest = log(1 - clamp(C, 0, 0.999)) / sum;
    c1 = 1 - exp(logrest * w1);
    c2 = 1 - exp(logrest * w2);
    c3 = 1 - exp(logrest * w3);
}

#endif
