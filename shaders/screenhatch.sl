/*
 * screenhatch: hatching drawn in screen space, the "shower door" look: diagonal
 * lines fixed to the raster, as wide as the surface is dark. The baseline the
 * animation flicker test compares object-space hatching with (docs/animation.md):
 * when the object moves, these lines stay where they are and slide over it.
 * Writes `ink` (coverage, like penink) so the pen-and-ink pass composites it.
 */
surface screenhatch(float spacing = 6; float widthofink = 0.9;
                    color inkcolor = 0; color papercolor = 1;
                    output varying float ink = 0;)
{
    point pr = transform("raster", P);
    normal Nf = faceforward(normalize(N), I);
    float lit = 0;
    illuminance(P, Nf, PI / 2) {
        lit += comp(Cl, 0) * (normalize(L) . Nf);
    }
    float dark = widthofink * (1 - clamp(lit, 0, 1));
    /* Distance across the lines in units of the spacing; box-filtered pulse. */
    float d = (xcomp(pr) + ycomp(pr)) * 0.70710678 / spacing;
    float w = max(filterwidth(d), 1e-6);
    float c0 = d - w / 2, c1 = d + w / 2;
    /* Integral of a pulse of width `dark` per period over [c0, c1]. */
    float i1 = floor(c1) * dark + min(c1 - floor(c1), dark);
    float i0 = floor(c0) * dark + min(c0 - floor(c0), dark);
    ink = clamp((i1 - i0) / w, 0, 1);
    Oi = Os;
    Ci = Os * mix(papercolor, inkcolor, ink);
}
