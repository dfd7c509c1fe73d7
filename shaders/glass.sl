/* glass: Fresnel-weighted reflection and refraction directions shown against a
 * simple sky gradient (no ray-traced transparency: the colour is what the
 * refracted direction sees of the sky). */
color sky(vector d)
{
    float up = 0.5 + 0.5 * ycomp(normalize(d));
    return mix(color(0.9, 0.9, 0.85), color(0.3, 0.45, 0.8), up);
}

surface glass(float eta = 1.5; float Ks = 0.8; float roughness = 0.05;)
{
    normal Nf = faceforward(normalize(N), I);
    vector In = normalize(I), V = -In;
    float Kr, Kt;
    vector R, T;
    fresnel(In, Nf, 1 / eta, Kr, Kt, R, T);
    Oi = Os;
    Ci = Kr * sky(R) + Kt * Cs * sky(T) + Ks * specular(Nf, V, roughness);
}
