/* debugprint: prints the shading globals of the points near the centre of the
 * image (printf output is rate-limited), and shades them red. */
surface debugprint(float radius = 0.002;)
{
    point Pr = transform("raster", P);
    uniform float fmt[3];
    option("Format", fmt);
    float dx = xcomp(Pr) / fmt[0] - 0.5, dy = ycomp(Pr) / fmt[1] - 0.5;
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Cs * diffuse(Nf);
    if (dx * dx + dy * dy < radius * radius) {
        printf("P=%p N=%n s=%f t=%f raster=%p\n", P, N, s, t, Pr);
        Ci = color(1, 0, 0);
    }
}
