/* distantlight: parallel light along from->to (RISpec standard), with ray-traced
 * shadows when shadowname is set (any name: inkray traces shadow rays). */
light distantlight(float intensity = 1; color lightcolor = 1;
                   point from = point "shader" (0, 0, 0);
                   point to = point "shader" (0, 0, 1);
                   string shadowname = "";)
{
    solar(to - from, 0) {
        Cl = intensity * lightcolor;
        if (shadowname != "")
            Cl *= 1 - shadow(shadowname, Ps);
    }
}
