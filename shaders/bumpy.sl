/* bumpy: bump-mapped noise bumps: moves P along N for shading only (the ray tracer
 * does not move the geometry) and recomputes N. */
displacement bumpy(float Km = 0.03; float frequency = 8;)
{
    point PP = transform("shader", P) * frequency;
    float h = noise(PP) - 0.5;
    P += Km * h * normalize(N);
    N = calculatenormal(P);
}
