/* screen: a wire lattice in (s, t); the holes are transparent. */
surface screen(float Ka = 1; float Kd = 0.75; float Ks = 0.4; float roughness = 0.1;
               float density = 0.25; float frequency = 20;)
{
    float ss = mod(s * frequency, 1), tt = mod(t * frequency, 1);
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    if (ss > density && tt > density) {
        Oi = 0;
        Ci = 0;
    } else {
        Oi = Os;
        Ci = Os * (Cs * (Ka * ambient() + Kd * diffuse(Nf)) + Ks * specular(Nf, V, roughness));
    }
}
