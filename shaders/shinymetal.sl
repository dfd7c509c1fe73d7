/* shinymetal: metal that also reflects its surroundings, by ray tracing
 * (or from an environment map when texturename is given). */
surface shinymetal(float Ka = 1; float Ks = 1; float Kr = 1; float roughness = 0.1;
                   string texturename = "";)
{
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    vector R = reflect(normalize(I), Nf);
    color Cr;
    if (texturename != "")
        Cr = color environment(texturename, R);
    else
        Cr = trace(P, R);
    Oi = Os;
    Ci = Os * Cs * (Ka * ambient() + Ks * specular(Nf, V, roughness) + Kr * Cr);
}
