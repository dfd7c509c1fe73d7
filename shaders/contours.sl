/* contours: lines of equal height (shader-space y), like a topographic map. */
surface contours(float spacing = 0.1; float linewidth = 1.5; color linecolor = 0;)
{
    float h = ycomp(transform("shader", P)) / spacing;
    float fw = max(filterwidth(h), 1e-6);
    float d = abs(h - round(h)) / fw;
    float line = 1 - smoothstep(linewidth * 0.5, linewidth * 0.5 + 1, d);
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * mix(Cs * (0.3 + 0.7 * diffuse(Nf)), linecolor, line);
}
