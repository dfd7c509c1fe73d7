/* Constructs inkray does not support are errors, never wrong output. */
surface unsupported()
{
    Ci = photonmap("caustics", P, N) + bake("baked", s, t, Ci);
    illuminance(P) {
        break;
    }
}
