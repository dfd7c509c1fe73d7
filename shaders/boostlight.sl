/* boostlight: a distant light with an output parameter surfaces can read with
 * lightsource("boost", x) inside illuminance. */
light boostlight(float intensity = 1; color lightcolor = 1;
                 point from = point "shader" (0, 0, 0); point to = point "shader" (0, 0, 1);
                 output float boost = 2;)
{
    solar(to - from, 0) {
        Cl = intensity * lightcolor;
    }
}
