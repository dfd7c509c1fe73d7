// gather takes the "illuminance" or "samplepattern" category.
surface gather_category() {
    float hits = 0;
    gather("photon", P, N, 0.5, 8) hits += 1;
    Ci = hits;
}
