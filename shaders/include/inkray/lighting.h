/* lighting.h: illumination models written as illuminance loops, for shaders that
 * want more control than diffuse() and specular() give. */
#ifndef INKRAY_LIGHTING_H
#define INKRAY_LIGHTING_H 1

/* Diffuse light from lights within `angle` of the normal, and the summed
 * unshadowed intensity in `raw` (the red channel, for tone decisions). */
color diffusewithin(normal Nf; float angle; output float raw)
{
    color C = 0;
    raw = 0;
    illuminance(P, Nf, angle) {
        float k = normalize(L) . Nf;
        C += Cl * k;
        raw += comp(Cl, 0) * k;
    }
    return C;
}

/* Blinn-Phong highlights, as specular() computes them. */
color blinn(normal Nf; vector V; float roughness)
{
    color C = 0;
    illuminance(P, Nf, PI / 2) {
        vector H = normalize(normalize(L) + V);
        C += Cl * pow(max(0, Nf . H), 1 / roughness);
    }
    return C;
}

#endif
