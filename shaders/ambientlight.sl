/* ambientlight: light from no direction, the same everywhere (RISpec standard). */
light ambientlight(float intensity = 1; color lightcolor = 1;)
{
    Cl = intensity * lightcolor;
    L = 0;
}
