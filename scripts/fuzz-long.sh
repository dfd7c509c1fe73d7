#!/usr/bin/env bash
# Longer fuzzing than CI's, outside it: scripts/fuzz-long.sh MINUTES [TARGET...]
# Builds the libFuzzer targets (clang, ASan + UBSan, in build-fuzz), runs each
# target MINUTES minutes (default all six, one at a time) from its kept corpus
# fuzz/corpus/<target>/ plus the seeds fuzz/run.sh uses, then merges what grew the
# coverage back into fuzz/corpus/<target>/ (minimized: libFuzzer -merge=1), so the
# next run and CI's replay start from it. Crashes go to build-fuzz/fuzz-findings/;
# commit new corpus files, and fix and add a test for every finding.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
minutes="${1:?usage: scripts/fuzz-long.sh MINUTES [TARGET...]}"
shift
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(rib_fuzz scene_fuzz mesh_fuzz http_fuzz sl_fuzz vm_fuzz)
build="$root/build-fuzz"
bash "$root/scripts/build.sh" "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
  -DCMAKE_CXX_COMPILER=clang++ -DINKRAY_FUZZ=ON -DINKRAY_TESTS=OFF -DINKRAY_BENCH=OFF
# The seeds, as fuzz/run.sh lays them out (a 0-second run only prepares them).
bash "$root/fuzz/run.sh" "$build" 0 >/dev/null 2>&1 || true
findings="$build/fuzz-findings"
mkdir -p "$findings"
for t in "${targets[@]}"; do
  work="$build/fuzz-corpus/$t"
  kept="$root/fuzz/corpus/$t"
  mkdir -p "$work" "$kept"
  echo "== $t: $minutes min"
  # A finding ends that target's run, not the others' (it is listed at the end).
  (cd "$findings" && "$build/bin/$t" -max_total_time=$((minutes * 60)) -max_len=16384 -timeout=10 \
    -rss_limit_mb=2048 -artifact_prefix="$findings/$t-" -print_final_stats=1 "$work" 2>&1 |
    grep -avE 'Uses: [0-9]+$|^#[0-9]+[[:space:]]+(NEW|REDUCE|pulse|RELOAD)' | tail -n 14) \
    || echo "$t: stopped at a finding (build-fuzz/fuzz-findings/$t-*)"
  before=$(ls "$kept" | wc -l)
  "$build/bin/$t" -merge=1 -max_len=16384 "$kept" "$work" >/dev/null 2>&1 || true
  echo "$t: kept corpus $before -> $(ls "$kept" | wc -l) files"
done
ls "$findings" | sed 's/^/finding: /'
