/* stipple: ink dots on a cell grid in shader space, larger where the surface is
 * darker, jittered per cell with cellnoise. */
surface stipple(float cellsize = 0.05; float maxradius = 0.6; color ink = 0; color paper = 1;)
{
    point PP = transform("shader", P) / cellsize;
    point cell = point(floor(xcomp(PP)), floor(ycomp(PP)), floor(zcomp(PP)));
    point centre = cell + vector(0.5, 0.5, 0.5) + (vector cellnoise(cell) - 0.5) * 0.4;
    normal Nf = faceforward(normalize(N), I);
    float lit = comp(diffuse(Nf), 0);
    float radius = maxradius * sqrt(clamp(1 - lit, 0, 1));
    float inked = 1 - smoothstep(radius * 0.9, radius, distance(PP, centre));
    Oi = Os;
    Ci = Os * mix(paper, ink, inked);
}
