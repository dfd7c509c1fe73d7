/* softspot: a spotlight with a soft penumbra between two angles, and shadows from
 * transmission() (ray traced) when `shadows` is on. */
light softspot(float intensity = 1; color lightcolor = 1;
               point from = point "shader" (0, 0, 0); point to = point "shader" (0, 0, 1);
               float innerangle = radians(20); float outerangle = radians(30);
               float falloff = 2; float shadows = 1; string __category = "";)
{
    uniform vector axis = normalize(to - from);
    uniform float cosouter = cos(outerangle), cosinner = cos(innerangle);
    illuminate(from, axis, outerangle) {
        float dist = length(L);
        float cosangle = (L . axis) / dist;
        float cone = smoothstep(cosouter, cosinner, cosangle);
        Cl = intensity * lightcolor * cone / pow(dist, falloff);
        if (shadows > 0)
            Cl *= transmission(Ps, from);
    }
}
