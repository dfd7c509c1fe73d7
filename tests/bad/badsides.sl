// occlusion() with a "hitsides" value, from a parameter, that is not a side.
surface badsides(string sides = "sideways") {
    Ci = occlusion(P, N, 4, "hitsides", sides);
}
