/* velvet: back-scattered sheen near the silhouette, from every light. */
surface velvet(float Ka = 0.05; float Kd = 0.1; float Ks = 0.1; float backscatter = 0.1;
               float edginess = 10; color sheen = 0.25; float roughness = 0.1;)
{
    normal Nf = faceforward(normalize(N), I);
    vector V = -normalize(I);
    color shiny = 0;
    illuminance(P, Nf, PI / 2) {
        vector Ln = normalize(L);
        float cosine = max(Ln . V, 0);
        shiny += pow(cosine, 1 / roughness) * backscatter * Cl * sheen;
        cosine = max(Nf . V, 0);
        float sine = sqrt(1 - cosine * cosine);
        shiny += pow(sine, edginess) * (Ln . Nf) * Cl * sheen;
    }
    Oi = Os;
    Ci = Os * (Ka * ambient() + Kd * diffuse(Nf)) * Cs + shiny;
}
