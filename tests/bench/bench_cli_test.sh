#!/bin/bash
# The benchmarks' command lines (issue 16): --help prints the usage and exits 0,
# an unknown argument is a usage error (exit 2, the argument named, no
# "terminate called"), and a missing scene is an error with its message (exit 1).
set -u
bin="$1"
fail=0
check() {  # name expected-rc expected-text command...
  local name="$1" want="$2" text="$3"
  shift 3
  local out rc
  out="$("$@" 2>&1)"
  rc=$?
  if [ "$rc" != "$want" ] || ! grep -qF -- "$text" <<<"$out" || grep -q "terminate called" <<<"$out"; then
    echo "FAIL $name: exit $rc (want $want), output:"
    echo "$out" | head -5
    fail=1
  else
    echo "ok   $name"
  fi
}
for b in render_bench vm_bench field_bench sections_bench tone_bench flicker_bench fidelity_bench peer_bench scale_bench occlusion_bench; do
  check "$b --help" 0 "Usage:" "$bin/$b" --help
  check "$b --bogus" 2 "The following argument was not expected: --bogus" "$bin/$b" --bogus
  check "$b --runs 0" 2 "--runs" "$bin/$b" --runs 0
done
for b in render_bench vm_bench peer_bench occlusion_bench; do
  check "$b missing scene" 1 "$b: error: cannot open '/nonexistent/scene.rib'" "$bin/$b" /nonexistent/scene.rib
done
exit $fail
