/* depthcue: matte shading fading into a fog colour with distance. */
surface depthcue(float Kd = 0.8; float mindistance = 0; float maxdistance = 20;
                 color fogcolor = color(0.85, 0.85, 0.9);)
{
    normal Nf = faceforward(normalize(N), I);
    color C = Cs * (Kd * diffuse(Nf) + ambient());
    float d = length(I);
    float fog = smoothstep(mindistance, maxdistance, d);
    Oi = Os;
    Ci = Os * mix(C, fogcolor, fog);
}
