/* spin: checks in a rotated and scaled copy of shader space, built with matrix
 * functions (rotate, scale, translate) and transform by a matrix. */
surface spin(float angle = 30; float frequency = 4;)
{
    matrix m = scale(rotate(translate(matrix 1, vector(0.1, 0, 0)), radians(angle), vector(0, 1, 0)),
                     vector(frequency, frequency, frequency));
    point PP = transform(m, transform("shader", P));
    float checks = mod(floor(xcomp(PP)) + floor(ycomp(PP)) + floor(zcomp(PP)), 2);
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * mix(Cs, Cs * 0.3, checks) * diffuse(Nf) * (determinant(m) > 0 ? 1 : 0.5);
}
