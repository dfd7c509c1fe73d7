/* shownormal: the shading normal as a colour, (N + 1) / 2, in world or another space. */
surface shownormal(string space = "world";)
{
    normal Nn = normalize(ntransform(space, N));
    Oi = 1;
    Ci = (color(Nn) + 1) * 0.5;
}
