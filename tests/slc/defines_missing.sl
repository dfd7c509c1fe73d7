/* Without -D KD the shader stops with its #error. */
#ifndef KD
#error "compile with -D KD=..."
#endif
surface defines() {
#ifdef USE_SPEC
    Ci = KD * Cs + specular(faceforward(normalize(N), I), -normalize(I), 0.1);
#else
    Ci = KD * Cs;
#endif
}
