/* planehatch: the benchmark's pen-and-ink plane hatching, the simplest form of the
 * hatching in penink.sl (next milestone). Planes with normal `dir` in shader space
 * cut the surface into lines `detail` per unit; noise bends them; the line is as
 * wide as the surface is dark (a smoothstep taper of the diffuse light). */
surface planehatch(float detail = 40; float noisefreq = 10; float noiseamp = 0.1;
                   vector dir = vector "shader" (1, 0.3, 0.2);
                   float widthofink = 0.9; float clipvalue = 0.85; float taperinitialise = 0.05;
                   color inkcolor = 0; color papercolor = 1;)
{
    point PP = transform("shader", P);
    PP += noise(PP * noisefreq) * noiseamp;
    float d = (PP . normalize(vtransform("shader", dir))) * detail;
    float stripe = d - floor(d);

    normal Nf = faceforward(normalize(N), I);
    float lit = 0;
    illuminance(P, Nf, PI / 2) {
        lit += comp(Cl, 0) * (normalize(L) . Nf);
    }
    float width = widthofink * (1 - smoothstep(taperinitialise, clipvalue, lit));
    float ink = stripe < width ? 1 : 0;
    Oi = Os;
    Ci = Os * mix(papercolor, inkcolor, ink);
}
