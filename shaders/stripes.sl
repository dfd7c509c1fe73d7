/* stripes: bands along t with a soft edge, in two colours. */
#define STRIPE_EDGE 0.05
surface stripes(float frequency = 10; float duty = 0.5; color stripecolor = color(0.8, 0.1, 0.1);)
{
    float f = mod(t * frequency, 1);
    float inStripe = smoothstep(0, STRIPE_EDGE, f) * (1 - smoothstep(duty, duty + STRIPE_EDGE, f));
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * mix(Cs, stripecolor, inStripe) * (0.2 * ambient() + 0.8 * diffuse(Nf));
}
