/* penink: pen-and-ink hatching as a solid texture.
 *
 * Up to three families of parallel planes in shader space cut the surface into ink
 * and paper. For each family: the signed distance of the point to the planes
 * (P . n in shader space) times `detail` gives a line coordinate; the point is
 * ink where its fractional part is below the line's width. The light decides the
 * width: from `widthofink` (a full line) in the dark, tapering to nothing as the
 * diffuse light reaches the family's `clipvalue` (`taperinitialise` is how long
 * before the clip value the taper starts). Every other line of a family is
 * clipped at half the value, which adds tones. Noise bends the lines like a hand's.
 *
 * With `autolod` (the default) the lines keep a pen's width and spacing on screen
 * at every depth (inkray/hatching.h): the tone 1 - light, capped at `maxcoverage`
 * so paper always shows, is split among the families by their clip values, and a
 * family whose planes are nearly tangent to the surface (a pole) fades out and
 * hands its tone to the others. `autolod 0` draws the fixed shader-space lines of
 * the original method.
 *
 * The lines are box-filtered over the pixel (the analytic integral of the pulse
 * train), so one sample per pixel draws clean lines and distant surfaces settle
 * to their tone instead of moire. With a Pref primitive variable the hatching
 * follows a deforming mesh.
 *
 * Outputs: `ink` (the ink coverage, 0..1) and `edge`, the edge buffer: R the facing
 * ratio (its variation reduced with depth), G the depth between `near` and `far`,
 * B a value per object.
 */
#include "inkray/patterns.h"
#include "inkray/hatching.h"

/* The integral of a period-2 pulse train: line 0 of each pair is `wa` wide, line 1
 * is `wb` wide (widths as fractions of the line spacing). */
float pairintegral(float x; float wa; float wb)
{
    float pair = floor(x / 2);
    float f = x - 2 * pair;
    return pair * (wa + wb) + min(f, wa) + clamp(f - 1, 0, wb);
}

/* Ink coverage of one plane family over a pixel footprint `fw` of the line
 * coordinate `d`. */
float family(float d; float fw; float wa; float wb)
{
    float w = max(fw, 1e-6);
    float x0 = d - w / 2, x1 = d + w / 2;
    return clamp((pairintegral(x1, wa, wb) - pairintegral(x0, wa, wb)) / w, 0, 1);
}

/* How wide a line of a family is at light `lit`. */
float linewidth(float lit; float clipvalue; float taperinitialise; float widthofink)
{
    float start = clipvalue - max(taperinitialise, 1e-4);
    return widthofink * (1 - smoothstep(start, clipvalue, lit));
}

surface penink(float planes = 3;
               /* Pairwise 60 degrees apart on every axis-aligned face (k = 2 - sqrt 3),
                * none nearly tangent to one: no rope of two close families on a cube. */
               vector direction1 = vector "shader" (1, -1, -0.26795);
               float clipvalue1 = 1; float taperinitialise1 = 0.35; float widthofink1 = 0.66;
               vector direction2 = vector "shader" (1, 0.26795, 1);
               float clipvalue2 = 0.7; float taperinitialise2 = 0.63; float widthofink2 = 0.58;
               vector direction3 = vector "shader" (-0.26795, -1, 1);
               float clipvalue3 = 0.25; float taperinitialise3 = 0.27; float widthofink3 = 0.93;
               float detail = 18;          /* lines per unit of (scaled) shader space */
               float scale = 1;            /* scales shader space: spacing and noise together */
               float levelofdetail = 1;    /* density multiplier for this object */
               float noisefreq = 4; float noiseamp = 0.012;  /* wobble: 1/4 unit long, 1/5 of a spacing */
               color pencolor = 0; color papercolor = 1;
               float outline = 1;          /* edge-buffer strength */
               float near = 0; float far = 30;
               float filterscale = -1;     /* line filtering over this many pixel footprints (autolod 1, else 2) */
               /* Level of detail (inkray/hatching.h); negative: Option "penink", else the default. */
               float autolod = -1;         /* 1: lines keep their width and spacing on screen; 0: fixed in shader space */
               float pixelspacing = -1;    /* line spacing on screen, pixels (6) */
               float minwidth = -1;        /* thinnest line, pixels (1): lighter tones drop lines */
               float maxwidth = -1;        /* widest line, pixels (3): darker tones add lines */
               float maxcoverage = -1;     /* darkest tone (0.9): paper always shows */
               varying point Pref = point(1e30, 1e30, 1e30);
               output varying float ink = 0;
               output varying color edge = 0;)
{
    /* The surface point in shader space, or its reference position. */
    point Pw = xcomp(Pref) < 1e29 ? Pref : P;
    point PP = transform("shader", Pw) * scale;
    /* The wobble fades where it would be finer than the pixels (it would alias). */
    float noisefw = filterwidth(PP) * noisefreq;
    PP += vector noise(PP * noisefreq) * noiseamp * (1 - smoothstep(0.15, 0.5, noisefw));

    normal Nf = faceforward(normalize(N), I);
    float lit = 0;
    illuminance(P, Nf, PI / 2) {
        lit += comp(Cl, 0) * (normalize(L) . Nf);
    }

    float lod = peninksetting(autolod, "autolod", 1);
    float freq = detail * (lod != 0 ? 1 : levelofdetail);
    float fscale = peninksetting(filterscale, "filterscale", lod != 0 ? 1 : 2);
    float spacing = peninksetting(pixelspacing, "pixelspacing", INKRAY_PIXELSPACING) / max(levelofdetail, 1e-3);
    float wmin = peninksetting(minwidth, "minwidth", INKRAY_MINWIDTH);
    float wmax = max(peninksetting(maxwidth, "maxwidth", INKRAY_MAXWIDTH), wmin);
    float cap = clamp(peninksetting(maxcoverage, "maxcoverage", INKRAY_MAXCOVERAGE), 0, 1);
    normal Ns = normalize(ntransform("shader", Nf));

    /* Per family: the line coordinate, its change per pixel, how much the family is
     * wanted at this light, how well it can draw here. Absent families: act -1. */
    float d1 = 0, d2 = 0, d3 = 0, fw1 = 0, fw2 = 0, fw3 = 0;
    float act1 = -1, act2 = -1, act3 = -1, tang1 = 0, tang2 = 0, tang3 = 0;
    float paper = 1;   /* the product of what each family leaves uncovered */
    uniform float i;
    for (i = 1; i <= 3; i += 1) {
        if (i > planes)
            break;
        /* Directions arrive in "current" space (RIB values and defaults alike). */
        vector dir = vtransform("shader", i == 1 ? direction1 : (i == 2 ? direction2 : direction3));
        if (lod == 0) {
            /* autolod 0 reproduces the original method, its default directions too. */
            if (i == 1 && length(dir - vector(1, -1, -0.26795)) < 1e-4) dir = vector(1, 0.15, 0.1);
            if (i == 2 && length(dir - vector(1, 0.26795, 1)) < 1e-4) dir = vector(0.1, 1, 0.25);
            if (i == 3 && length(dir - vector(-0.26795, -1, 1)) < 1e-4) dir = vector(1, -1, 0.2);
        }
        float clipv = i == 1 ? clipvalue1 : (i == 2 ? clipvalue2 : clipvalue3);
        float taper = i == 1 ? taperinitialise1 : (i == 2 ? taperinitialise2 : taperinitialise3);
        float widthv = i == 1 ? widthofink1 : (i == 2 ? widthofink2 : widthofink3);
        if (length(dir) == 0) {
            printf("penink: direction%d is a zero vector, so that family of planes draws no lines\n", i);
            continue;
        }
        vector n = normalize(dir);
        float d = (PP . n) * freq;
        float fw = filterwidth(d);
        if (lod != 0) {
            /* How much this family is wanted: fully below its taper, none above its clip value. */
            float act = widthv > 0 ? 1 - smoothstep(clipv - max(taper, 1e-4), clipv, lit) : -1;
            float tang = tangency(length(n ^ Ns));
            if (i == 1) { d1 = d; fw1 = fw; act1 = act; tang1 = tang; }
            else if (i == 2) { d2 = d; fw2 = fw; act2 = act; tang2 = tang; }
            else { d3 = d; fw3 = fw; act3 = act; tang3 = tang; }
        } else {
            float wa = linewidth(lit, clipv, taper, widthv);
            float wb = linewidth(lit, clipv * 0.5, taper * 0.5, widthv);
            paper *= 1 - family(d, fw * fscale, wa, wb);
        }
    }
    if (lod != 0) {
        /* The tone: 1 - light, reaching paper at the largest clip value (1 by default;
         * above 1, lines even in full light; at or below 0, none). */
        float maxclip = max(max(planes >= 1 ? clipvalue1 : -1, planes >= 2 ? clipvalue2 : -1), planes >= 3 ? clipvalue3 : -1);
        float C = maxclip > 0 ? min(clamp(1 - lit / maxclip, 0, 1), cap) : 0;
        float c1, c2, c3;
        tonesplit(C, act1, act2, act3, tang1, tang2, tang3, c1, c2, c3);
        paper = (1 - lodlines(d1, fw1, c1, spacing, wmin, wmax, fscale)) *
                (1 - lodlines(d2, fw2, c2, spacing, wmin, wmax, fscale)) *
                (1 - lodlines(d3, fw3, c3, spacing, wmin, wmax, fscale));
    }
    ink = 1 - paper;

    /* The edge buffer. */
    float facing = abs(normalize(N) . normalize(I));
    float depthn = clamp((zcomp(transform("camera", P)) - near) / (far - near), 0, 1);
    float objectid = 0;
    attribute("identifier:id", objectid);
    edge = color(mix(0.5, facing, (1 - depthn) * outline), depthn, cellnoise(objectid + 0.5));

    Oi = Os;
    Ci = Os * mix(papercolor, pencolor, ink);
}
