/* ambientocclusion: a matte surface whose ambient light is the sky each point sees.
   The ambient term is scaled by 1 - occlusion(), ray traced over the hemisphere
   (or a cone of half-angle coneangle) about the normal, up to maxdist away; the
   diffuse term is the lights' Lambert term as in matte. With Ka = 1 and Kd = 0 it
   is the plain occlusion pass compositors use. */
surface ambientocclusion(float Ka = 1; float Kd = 0; float samples = 64; float maxdist = 1e30;
                         float coneangle = PI / 2; color skycolor = 1;)
{
    normal Nf = faceforward(normalize(N), I);
    float occ = occlusion(P, Nf, samples, "maxdist", maxdist, "coneangle", coneangle);
    Oi = Os;
    Ci = Os * Cs * (Ka * skycolor * (1 - occ) + Kd * diffuse(Nf));
}
