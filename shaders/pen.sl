/*
 * pen: the plain pen line for stroke layers (Attribute "strokes" "string shader"
 * ["pen"], docs/sections.md "Line styles"). As wide as the tone's share of the
 * line's region, never thinner than the pen: under it the line breaks into dots of
 * the pen. `tone` is the shaded frame's darkness (section layers); for streamline
 * layers set usetone to 0 to take 1 - light instead.
 */
surface pen(varying float tone = 0, light = 0, spacing = 4, gap = 1;
            float pen = 1, darkest = 0.9, usetone = 1;
            output varying float width = 1, density = 1)
{
    float t = usetone != 0 ? tone : 1 - light;
    float w = min(t, darkest) * spacing * clamp(gap, 1, 1.5);
    width = max(w, pen);
    density = min(w / pen, 1);
}
