/*
 * engraving: a copper-plate line for stroke layers (Attribute "strokes" "string
 * shader" ["engraving"], docs/sections.md "Line styles"). The burin's line swells
 * with the tone and tapers to a point at both ends; it is always solid (an
 * engraver does not stipple), so light tones are thin lines, not dots.
 */
surface engraving(varying float tone = 0, spacing = 4, gap = 1, along = 0;
                  float swell = 1.2, darkest = 0.9, hairline = 0.25, taper = 0.15;
                  output varying float width = 1, density = 1)
{
    float ends = smoothstep(0, taper, along) * smoothstep(0, taper, 1 - along);
    float t = min(tone, darkest);
    width = max(pow(t, 1 / swell) * spacing * clamp(gap, 1, 1.5) * ends, hairline * ends);
    density = 1;
}
