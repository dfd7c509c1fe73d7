#!/usr/bin/env bash
# Runs the RIB fuzzer: fuzz/run.sh BUILD_DIR SECONDS. The seed corpus is every RIB
# file of the tests and scenes; findings are written to BUILD_DIR/fuzz-findings.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "$1" && pwd)"
seconds="${2:-60}"
corpus="$build/fuzz-corpus"
findings="$build/fuzz-findings"
mkdir -p "$corpus" "$findings"
find "$root/tests" "$root/scenes" "$root/bench" -name '*.rib' -exec cp {} "$corpus/" \; 2>/dev/null || true
# The time is shared between the targets: the RIB parser, the scene builder, and
# the shading-language preprocessor (seeded with the RIB files too: any text will do).
half=$(( (seconds + 2) / 3 ))
for target in rib_fuzz scene_fuzz sl_fuzz; do
  mkdir -p "$corpus/$target"
  cp "$corpus"/*.rib "$corpus/$target/" 2>/dev/null || true
  (cd "$findings" && "$build/bin/$target" -max_total_time="$half" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$findings/$target-" -print_final_stats=1 "$corpus/$target" 2>&1 | tail -n 8)
  echo "fuzz: $target: no crash in ${half}s"
done
