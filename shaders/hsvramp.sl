/* hsvramp: hue around the surface in u, value in v, built with color "hsv". */
surface hsvramp(float saturation = 0.8;)
{
    color c = color "hsv" (u, saturation, 0.3 + 0.7 * v);
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * c * (0.3 + 0.7 * diffuse(Nf));
}
