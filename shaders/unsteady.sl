/*
 * unsteady: an unsteady hand line for stroke layers (Attribute "strokes" "string
 * shader" ["unsteady"], docs/sections.md "Line styles"). The pen line of pen.sl,
 * moved sideways on the page by a low-frequency wobble along the line (`offset`,
 * pixels), seeded by the line's own number, so a line wobbles the same way in every
 * frame; its width wavers a little too.
 */
surface unsteady(varying float tone = 0, spacing = 4, gap = 1, along = 0, line = 0;
                 float pen = 1, darkest = 0.9, amplitude = 0.8, waves = 3, waver = 0.25;
                 output varying float width = 1, density = 1, offset = 0)
{
    float w = min(tone, darkest) * spacing * clamp(gap, 1, 1.5);
    float n = noise(along * waves + line * 97.13);
    float m = noise(along * waves * 2.3 + line * 51.7 + 13.1);
    offset = amplitude * (2 * n - 1);
    w *= 1 + waver * (2 * m - 1);
    width = max(w, pen);
    density = min(w / pen, 1);
}
