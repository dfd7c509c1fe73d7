/* showst: the texture coordinates as red and green. */
surface showst()
{
    Oi = 1;
    Ci = color(s, t, 0);
}
