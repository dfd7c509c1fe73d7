/* messages: tints the surface from an object attribute ("user:tint"), and reads the
 * renderer's name, the image size and a light's output parameter. */
surface messages(color fallback = color(0.5, 0.5, 0.5);)
{
    color tint = fallback;
    attribute("user:tint", tint);
    string who = "";
    rendererinfo("renderer", who);
    normal Nf = faceforward(normalize(N), I);
    color C = 0;
    illuminance(P, Nf, PI / 2) {
        float boost = 1;
        lightsource("boost", boost);
        C += Cl * boost * (normalize(L) . Nf);
    }
    Oi = Os;
    Ci = Os * tint * C * (who == "inkray" ? 1 : 0.5);
}
