/* palette: bands of colour from an array parameter, indexed by height; shows
 * arrays, arraylength and the array form of spline. */
surface palette(color colors[4] = {color(0.9, 0.3, 0.2), color(0.9, 0.8, 0.3), color(0.3, 0.7, 0.4), color(0.2, 0.3, 0.8)};
                float bandheight = 0.25; float smooth = 0;)
{
    float h = ycomp(transform("shader", P)) / bandheight;
    uniform float n = arraylength(colors);
    float i = mod(floor(h), n);
    color band = colors[i];
    float curve[5] = {0, 0, 0.5, 1, 1};
    color C = mix(band, spline(mod(h / n, 1), colors[0], colors[0], colors[1], colors[2], colors[3], colors[3]),
                  smooth * spline(0.5, curve));
    normal Nf = faceforward(normalize(N), I);
    Oi = Os;
    Ci = Os * C * (0.25 + 0.75 * diffuse(Nf));
}
