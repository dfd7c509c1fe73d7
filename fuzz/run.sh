#!/usr/bin/env bash
# Runs the RIB fuzzer: fuzz/run.sh BUILD_DIR SECONDS. The seed corpus is every RIB
# file of the tests and scenes; findings are written to BUILD_DIR/fuzz-findings.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$1"
seconds="${2:-60}"
corpus="$build/fuzz-corpus"
findings="$build/fuzz-findings"
mkdir -p "$corpus" "$findings"
find "$root/tests" "$root/scenes" "$root/bench" -name '*.rib' -exec cp {} "$corpus/" \; 2>/dev/null || true
"$build/bin/rib_fuzz" -max_total_time="$seconds" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
  -artifact_prefix="$findings/" -print_final_stats=1 "$corpus" 2>&1 | tail -n 20
echo "fuzz: no crash in ${seconds}s"
