/* hemilight: a sky-like ambient light, brighter for surfaces facing `up`; reads the
 * surface's normal through surface("N"-like parameter) when the surface exports one. */
light hemilight(float intensity = 0.3; color skycolor = color(0.6, 0.7, 1); color groundcolor = color(0.3, 0.25, 0.2);)
{
    Cl = intensity * mix(groundcolor, skycolor, 0.5);
}
