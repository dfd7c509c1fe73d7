#!/usr/bin/env bash
# Quick start 1: install what is missing, build, render the demo scene to
# out/demo.exr (scene-linear, multi-layer) and out/demo.png (sRGB preview); then
# the pictures of docs/penink.md (docs/images/penink/).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# The project's scenes read models from ../shared and archives from scenes/: allow
# those folders (docs/cli.md, "What a scene can touch").
export INKRAY_ALLOW_PATH="$root/scenes:$root/bench:$root/../shared/models${INKRAY_ALLOW_PATH:+:$INKRAY_ALLOW_PATH}"
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh" "$root/build"
mkdir -p "$root/out"
"$root/build/bin/render" "$root/scenes/demo.rib" -o "$root/out/demo.exr" --preview "$root/out/demo.png" --stats
echo "demo: wrote $root/out/demo.exr and $root/out/demo.png"
# Streamline hatching over a pen-and-ink render: raster, SVG and PDF from one call.
(cd "$root/scenes/strokes" && "$root/build/bin/render" demo.rib -o "$root/out/strokes.exr" --preview "$root/out/strokes.png" \
  --svg "$root/out/strokes.svg" --pdf "$root/out/strokes.pdf")
echo "demo: wrote $root/out/strokes.exr, .png, .svg and .pdf"
# The pictures of docs/penink.md, rendered from their scenes.
bash "$root/scripts/docs_images.sh" "$root/build"
