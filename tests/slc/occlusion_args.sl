/* occlusion() and indirectdiffuse(): the forms slc takes and the mistakes it names. */
surface occlusion_args(string map = "occl.sm";)
{
    normal Nf = faceforward(normalize(N), I);
    float a = occlusion(P, Nf, 64, "maxdist", 2, "coneangle", 0.5, "hitsides", "front");
    float b = occlusion(map, P, Nf, 16, "bias", 0.01);
    color c = indirectdiffuse(P, Nf, 32, "falloff", 1);
    float d = occlusion(P, Nf, 16, 3, 4);
    float e = occlusion(P, Nf, 16, "maxdist");
    color f = indirectdiffuse(P, 1);
    float g = occlusion(P, Nf, 16, "hitsides", "sideways");
    Ci = a + b + c + d + e + f + g;
}
