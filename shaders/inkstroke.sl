/*
 * inkstroke: a stroke shader for Attribute "strokes" "string shader" ["inkstroke"]
 * (docs/strokes.md). The stroke pass gives each line vertex its symbols through
 * varying float parameters of their names and reads width (pixels) and density.
 * Lines swell from a thin tip into the shadow and thin again at the far end;
 * towards the silhouette they dissolve a little into dots.
 */
surface inkstroke(varying float light = 0, rim = 0, along = 0, spacing = 4;
                  float thin = 0.4, thick = 2.4, fade = 0.6;
                  output varying float width = 1, density = 1)
{
    float ends = smoothstep(0, 0.08, along) * (1 - smoothstep(0.92, 1, along));
    width = mix(thin, thick, clamp(1 - light, 0, 1)) * ends;
    density = 1 - fade * rim;
}
