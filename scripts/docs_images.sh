#!/usr/bin/env bash
# Renders the pictures docs/penink.md shows: every pen-and-ink study scene and the
# pen-and-ink scene, as PNGs in docs/images/penink/ (generated, not committed).
# scripts/docs_images.sh [BUILD_DIR]   (default: build)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# The project's scenes read models from ../shared and archives from scenes/: allow
# those folders (docs/cli.md, "What a scene can touch").
export INKRAY_ALLOW_PATH="$root/scenes:$root/bench:$root/../shared/models${INKRAY_ALLOW_PATH:+:$INKRAY_ALLOW_PATH}"
build="${1:-$root/build}"
out="$root/docs/images/penink"
mkdir -p "$out"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for rib in "$root"/scenes/penink/*.rib "$root/scenes/penink.rib"; do
  name="$(basename "$rib" .rib)"
  [ "$name" = setup ] && continue
  (cd "$(dirname "$rib")" && "$build/bin/render" -q "$rib" -o "$tmp/$name.exr" --preview "$out/$name.png")
done
"$build/bin/tone_bench" 400 --images "$out" > /dev/null
# The fidelity scenes, with the level of detail and without (docs/penink.md "Fidelity").
for mode in "" legacy; do
  fdir="$tmp/fidelity$mode"
  mkdir -p "$fdir"
  "$build/bin/fidelity_bench" ${mode:+--legacy} --images "$fdir" > /dev/null
  for f in ground sphere ramp; do cp "$fdir/$f.png" "$out/fidelity_$f${mode:+_$mode}.png"; done
done
echo "docs images: $(ls "$out" | wc -l) pictures in docs/images/penink/"
# docs/strokes.md: the stroke scenes and the image-diff cases' scenes, larger.
sout="$root/docs/images/strokes"
mkdir -p "$sout"
(cd "$root/scenes/strokes" && "$build/bin/render" -q demo.rib -o "$tmp/demo.exr" --preview "$sout/demo.png" \
  && "$build/bin/render" -q bunny.rib -o "$tmp/bunny.exr" --preview "$sout/bunny.png" --svg "$sout/bunny.svg")
(cd "$root/tests/render/strokes_fandisk" && "$build/bin/render" -q scene.rib --res 640x480 -o "$tmp/fandisk.exr" --preview "$sout/fandisk.png")
for study in "$root"/scenes/strokes/study_*.rib; do
  [ -e "$study" ] || continue
  name="$(basename "$study" .rib)"
  (cd "$root/scenes/strokes" && "$build/bin/render" -q "$study" -o "$tmp/$name.exr" --preview "$sout/$name.png")
done
# The fidelity bunny with and without the silhouette clean-up (docs/strokes.md).
(cd "$root/scenes/fidelity" && "$build/bin/render" -q bunny.rib -o "$tmp/fbunny.exr" --preview "$sout/fidelity_bunny.png" \
  && { echo 'Attribute "strokes" "float minpiece" [0] "float silhouettefade" [0]'; cat bunny.rib; } > "$tmp/fbunny_raw.rib" \
  && cp "$tmp/fbunny_raw.rib" ./.fbunny_raw.rib \
  && "$build/bin/render" -q .fbunny_raw.rib -o "$tmp/fbunny_raw.exr" --preview "$sout/fidelity_bunny_raw.png"; \
  rm -f ./.fbunny_raw.rib)
# The bunny's line hierarchy at three distances (docs/strokes.md "Level of detail").
(cd "$root/scenes/fidelity" && for z in 8.4 4.2 2.1; do
   sed "s|Translate 0 0.05 4.2|Translate 0 0.05 $z|; s|Format 960 720 1|Format 480 360 1|" bunny.rib > ./.fbunny_$z.rib
   "$build/bin/render" -q .fbunny_$z.rib -o "$tmp/fbunny_$z.exr" --preview "$tmp/fbunny_$z.png"
   rm -f ./.fbunny_$z.rib
 done)
oiiotool "$tmp/fbunny_8.4.png" "$tmp/fbunny_4.2.png" "$tmp/fbunny_2.1.png" --mosaic 3x1 -o "$sout/hierarchy_distances.png"
echo "docs images: $(ls "$sout" | wc -l) pictures in docs/images/strokes/"
# Every scene of a folder rendered to docs/images/<name>/ (sketch files read by
# the scenes are not scenes).
scene_pictures() {
  local folder="$1" out="$root/docs/images/$1"
  mkdir -p "$out"
  for rib in "$root"/scenes/"$folder"/*.rib; do
    local name
    name="$(basename "$rib" .rib)"
    case "$name" in *.sketch) continue ;; esac
    (cd "$root/scenes/$folder" && "$build/bin/render" -q "$rib" -o "$tmp/${folder}_$name.exr" --preview "$out/$name.png")
  done
  echo "docs images: $(ls "$out" | wc -l) pictures in docs/images/$folder/"
}
scene_pictures sections    # docs/sections.md
scene_pictures contouring  # docs/contouring.md
scene_pictures fluid       # docs/fluid.md
# docs/animation.md: frames 1, 12 and 24 of the demo animation, side by side.
aout="$root/docs/images/animation"
mkdir -p "$aout"
(cd "$root/scenes/animation" && "$build/bin/render" -q turntable.rib --frames 1,12,24 --res 480x300 \
  -o "$tmp/turntable.####.exr" --preview "$tmp/turntable.####.png" > /dev/null)
oiiotool "$tmp/turntable.0001.png" "$tmp/turntable.0012.png" "$tmp/turntable.0024.png" --mosaic 3x1 -o "$aout/turntable.png"
echo "docs images: the animation strip in docs/images/animation/"
# docs/live.md: the live page in headless Chromium, showing a compile error.
if python3 "$root/tests/live/live_test.py" "$build/bin/render" "$tmp/live" --screenshot "$root/docs/images/live/page.png" > /dev/null; then
  echo "docs images: the live page in docs/images/live/"
else
  echo "docs images: no screenshot of the live page (see ctest -R live.chromium)"
fi
