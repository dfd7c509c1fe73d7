#!/usr/bin/env bash
# Quick start 2 (and CI): install what is missing, build, run every test; then the
# unit tests again under AddressSanitizer + UndefinedBehaviorSanitizer, and the
# fuzzers: RIB parser, scene builder, meshes and HTTP requests 20 s each,
# shading-language compiler and verifier + VM 60 s each.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# The project's scenes read models from ../shared and archives from scenes/: allow
# those folders (docs/cli.md, "What a scene can touch").
export INKRAY_ALLOW_PATH="$root/scenes:$root/bench:$root/../shared/models${INKRAY_ALLOW_PATH:+:$INKRAY_ALLOW_PATH}"
bash "$root/scripts/install-deps.sh"

echo "== Release build and full test suite"
bash "$root/scripts/build.sh" "$root/build"
(cd "$root/build" && ctest --output-on-failure -j 2)

echo "== ASan + UBSan build, unit tests"
bash "$root/scripts/build.sh" "$root/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DINKRAY_SANITIZE=ON -DINKRAY_BENCH=OFF
(cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j 2 -L unit)

echo "== ASan + UBSan: the demo and every render case"
asan_out="$root/build-asan/scene-out"
mkdir -p "$asan_out"
for scene in "$root/scenes/demo.rib" "$root"/tests/render/*/scene.rib; do
  (cd "$asan_out" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$root/build-asan/bin/render" "$scene" --res 320x180 -q -o "$asan_out/out.exr") \
    || { echo "sanitized render failed: $scene"; exit 1; }
done
echo "sanitized renders: ok"

echo "== libFuzzer: RIB parser, scene builder, meshes, HTTP (20 s each), SL compiler, verifier + VM (60 s each)"
# (The fuzz build runs the VM's computed-goto dispatch; the release and sanitizer
# builds its switch, the default, so both are exercised.)
bash "$root/scripts/build.sh" "$root/build-fuzz" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DINKRAY_FUZZ=ON -DINKRAY_TESTS=OFF -DINKRAY_BENCH=OFF -DINKRAY_VM_COMPUTED_GOTO=ON
bash "$root/fuzz/run.sh" "$root/build-fuzz" 60
