/* Constructs inkray does not support are errors, never wrong output. */
surface unsupported()
{
    Ci = occlusion(P, N) + indirectdiffuse(P, N, 16);
    illuminance(P) {
        break;
    }
}
