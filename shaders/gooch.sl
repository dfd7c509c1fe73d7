/* gooch: Gooch et al.'s cool-to-warm technical illustration shading (1998). */
surface gooch(color warm = color(0.6, 0.6, 0.2); color cool = color(0.1, 0.1, 0.5);
              float alpha = 0.25; float beta = 0.5;)
{
    normal Nf = faceforward(normalize(N), I);
    color kw = warm + beta * Cs, kc = cool + alpha * Cs;
    color C = 0;
    float nlights = 0;
    illuminance(P) {
        float t = (1 + (normalize(L) . Nf)) / 2;
        C += mix(kc, kw, t);
        nlights += 1;
    }
    Oi = Os;
    Ci = Os * (nlights > 0 ? C / nlights : kc);
}
