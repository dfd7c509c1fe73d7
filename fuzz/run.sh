#!/usr/bin/env bash
# Runs the fuzzers: fuzz/run.sh BUILD_DIR [SECONDS]. The RIB parser, the scene
# builder, the mesh files (mesh_fuzz) and the live server's HTTP reading
# (http_fuzz) get a third of SECONDS each; the shading-language compiler (sl_fuzz)
# and the verifier + VM (vm_fuzz) get SECONDS each. Each first replays the kept
# corpus, fuzz/corpus/<target>/ (scripts/fuzz-long.sh grows it), then the seeds:
# every RIB file of the tests and scenes; every shader of the library (sources, and
# for vm_fuzz their compiled bytecode, by the Release build's slc when it is there);
# the tests' OBJ and PLY files. Findings go to BUILD_DIR/fuzz-findings.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "$1" && pwd)"
seconds="${2:-60}"
corpus="$build/fuzz-corpus"
findings="$build/fuzz-findings"
targets="rib_fuzz scene_fuzz mesh_fuzz http_fuzz sl_fuzz vm_fuzz"
for t in $targets; do
  mkdir -p "$corpus/$t"
  if [ -d "$root/fuzz/corpus/$t" ]; then cp "$root/fuzz/corpus/$t"/* "$corpus/$t/" 2>/dev/null || true; fi
done
mkdir -p "$findings"
# Mesh seeds: a first byte picks the format (0 OBJ, 1 PLY), then the file.
while IFS= read -r f; do
  case "$f" in
    *.obj) { printf '\000'; cat "$f"; } > "$corpus/mesh_fuzz/seed-$(basename "$f")" ;;
    *.ply) { printf '\001'; cat "$f"; } > "$corpus/mesh_fuzz/seed-$(basename "$f")" ;;
  esac
done < <(find "$root/tests" -name '*.obj' -size -64k -o -name '*.ply' -size -64k)
for t in rib_fuzz scene_fuzz; do
  find "$root/tests" "$root/scenes" "$root/bench" -name '*.rib' -exec cp {} "$corpus/$t/" \; 2>/dev/null || true
done
find "$root/shaders" "$root/tests" -name '*.sl' -exec cp {} "$corpus/sl_fuzz/" \; 2>/dev/null || true
find "$root/shaders/include" -name '*.h' -exec cp {} "$corpus/sl_fuzz/" \; 2>/dev/null || true
slc="$root/build/bin/slc"
if [ -x "$slc" ]; then
  tmp="$(mktemp -d)"
  for sl in "$root"/shaders/*.sl; do
    name="$(basename "$sl" .sl)"
    if "$slc" -I "$root/shaders/include" "$sl" -o "$tmp/$name.slo" 2>/dev/null; then
      tail -c +21 "$tmp/$name.slo" > "$corpus/vm_fuzz/$name.payload"   # the 20-byte header is the harness's
    fi
  done
  rm -rf "$tmp"
fi
[ "$seconds" -gt 0 ] || exit 0  # 0: only lay out the corpus (scripts/fuzz-long.sh)
run() {
  local target="$1" secs="$2"
  (cd "$findings" && "$build/bin/$target" -max_total_time="$secs" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$findings/$target-" -print_final_stats=1 "$corpus/$target" 2>&1 | tail -n 8)
  echo "fuzz: $target: no crash in ${secs}s"
}
third=$(( (seconds + 2) / 3 ))
run rib_fuzz "$third"
run scene_fuzz "$third"
run mesh_fuzz "$third"
run http_fuzz "$third"
run sl_fuzz "$seconds"
run vm_fuzz "$seconds"
