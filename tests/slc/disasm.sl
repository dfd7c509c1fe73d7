/* The --disasm listing: symbols, parameters with their default code, code with
 * source lines. */
surface disasm(float Kd = 0.5; color tint = color(1, 0.5, 0.25); output varying float lit = 0;)
{
    normal Nf = faceforward(normalize(N), I);
    lit = comp(diffuse(Nf), 0);
    if (lit > 0.5)
        Ci = Kd * tint;
    else
        Ci = Cs * lit;
}
