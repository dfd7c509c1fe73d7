/*
 * hardhatch: hatching the way legacy RSL shaders draw it, with a hard step
 * threshold and no filterwidth, so only the pixel samples antialias it. Lines
 * run across the object's y axis; they are as wide as the surface is dark.
 * Plain RSL: Aqsis and PRMan compile it too (the peer comparison, docs/speed.md).
 */
surface hardhatch(float Ka = 0.1; float Kd = 0.9; float frequency = 24;
                  color inkcolor = 0; color papercolor = 1;)
{
    normal Nf = faceforward(normalize(N), I);
    float lit = clamp(Ka + Kd * comp(diffuse(Nf), 0), 0, 1);
    point Pobj = transform("object", P);
    float d = mod(ycomp(Pobj) * frequency, 1);
    Oi = Os;
    Ci = Os * mix(papercolor, inkcolor, step(lit, d));
}
