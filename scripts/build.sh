#!/usr/bin/env bash
# Configures and builds inkray. Usage: scripts/build.sh [build-dir] [extra cmake args...]
# Release by default (-O3 -fno-trapping-math -fno-math-errno); the build folder is
# kept between runs, and ccache is used when present.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="${1:-$root/build}"
shift || true
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$dir/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$dir" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
else
  cmake -S "$root" -B "$dir" "$@" >/dev/null
fi
cmake --build "$dir" -j "${INKRAY_JOBS:-2}"
