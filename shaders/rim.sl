/* rim: diffuse shading plus a bright rim where the surface turns away from view. */
surface rim(float Kd = 0.8; float Krim = 0.6; float rimwidth = 0.3; color rimcolor = 1;)
{
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    float facing = Nf . V;
    float rimk = 1 - smoothstep(0, rimwidth, facing);
    Oi = Os;
    Ci = Os * (Cs * Kd * diffuse(Nf) + Krim * rimk * rimcolor);
}
