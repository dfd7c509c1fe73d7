#!/usr/bin/env bash
# Tries every RIB scene and RSL shader under a folder the way a new user would, and
# prints one line per file: whether it compiles or renders, and the first error or
# the warnings it gave. The compatibility tables in docs/rib.md and
# docs/sl_language.md were measured with it on public collections.
#   scripts/compat_sweep.sh FOLDER [BUILD_DIR]
set -u
dir=${1:?usage: scripts/compat_sweep.sh FOLDER [BUILD_DIR]}
build=${2:-$(cd "$(dirname "$0")/.." && pwd)/build}
render="$build/bin/render"
# The collection's scenes read its shaders and archives from anywhere in it.
export INKRAY_ALLOW_PATH="$(cd "$dir" && pwd)"
slc="$build/bin/slc"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
ok=0 bad=0
echo "# shaders (slc)"
while IFS= read -r f; do
    includes=()
    while IFS= read -r inc; do includes+=(-I "$inc"); done < <(find "$dir" -type d -name include)
    if out=$("$slc" "$f" -I "$(dirname "$f")" "${includes[@]}" -o "$tmp/x.slo" 2>&1); then
        ok=$((ok + 1)); echo "compiles  $f"
    else
        bad=$((bad + 1)); echo "fails     $f: $(grep -m1 'error' <<<"$out")"
    fi
done < <(find "$dir" -name '*.sl' -not -path '*/include/*' | sort)
echo "shaders: $ok compile, $bad fail"
ok=0 bad=0
echo "# scenes (render at 160x120, 1 sample)"
while IFS= read -r f; do
    out=$(cd "$(dirname "$f")" && timeout 120 "$render" "$(basename "$f")" --res 160x120 --spp 1 -o "$tmp/out.exr" 2>&1)
    rc=$?
    if [ $rc -eq 0 ]; then
        ok=$((ok + 1))
        echo "renders   $f: $(grep -c 'warning' <<<"$out") warnings; $(grep 'warning' <<<"$out" | sed 's/.*warning: //' | sort -u | head -4 | tr '\n' '|')"
    else
        bad=$((bad + 1)); echo "stops $rc   $f: $(grep -m1 -i 'error\|failed' <<<"$out")"
    fi
done < <(find "$dir" -name '*.rib' | sort)
echo "scenes: $ok render, $bad stop"
