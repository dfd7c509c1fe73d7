#!/usr/bin/env bash
# Command-line tests of `render`: options, exit codes, stdin/gzip input, catrib
# round trips, progress and stats output, determinism across thread counts, and
# the diff subcommand. Usage: cli_test.sh RENDER OUTDIR SHARED_DIR
set -u
RENDER="$1"
OUT="$2"
SHARED="${3:-}"
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
rm -rf "$OUT" && mkdir -p "$OUT"
cd "$OUT"
passed=0
failed=0
check() {  # check NAME COMMAND...: the command must succeed
    local name="$1"
    shift
    if "$@" >"$OUT/last.log" 2>&1; then
        passed=$((passed + 1))
    else
        failed=$((failed + 1))
        echo "FAIL: $name"
        sed 's/^/    /' "$OUT/last.log" | head -20
    fi
}
exit_code() {  # exit_code EXPECTED COMMAND...
    local want="$1"
    shift
    "$@" >/dev/null 2>&1
    local got=$?
    [ "$got" -eq "$want" ] || { echo "exit code $got, expected $want: $*"; return 1; }
}

cat >scene.rib <<'RIB'
Format 64 48 1
PixelSamples 2 2
PixelFilter "gaussian" 2 2
Projection "perspective" "fov" [40]
Display "scene.exr" "openexr" "rgba"
Display "+scene.exr" "openexr" "z"
Display "+scene_n.exr" "openexr" "N"
Translate 0 0 5
WorldBegin
  LightSource "distantlight" 1 "from" [1 1 -1] "to" [0 0 0] "string shadowname" ["raytrace"]
  Sphere 1 -1 1 360
  Translate 0 -1 0
  Polygon "P" [-3 0 -3  3 0 -3  3 0 3  -3 0 3]
WorldEnd
RIB

check "version" bash -c "'$RENDER' --version | grep -qx 'inkray 0.1.0'"
check "help exits 0" exit_code 0 "$RENDER" --help
check "unknown option exits 2" exit_code 2 "$RENDER" --frobnicate scene.rib
check "no scene exits 2" exit_code 2 "$RENDER"
check "bad --res exits 2" exit_code 2 "$RENDER" scene.rib --res 12by4
check "bad --crop exits 2" exit_code 2 "$RENDER" scene.rib --crop 0.5 0.2 0 1
check "missing scene exits 4" bash -c "'$RENDER' nope.rib 2>err.txt; [ \$? -eq 4 ] && grep -qx \"error: cannot open 'nope.rib': No such file or directory\" err.txt"
check "renders" exit_code 0 "$RENDER" scene.rib
check "multi-file displays" test -f scene.exr -a -f scene_n.exr
check "-o renames the main file and its + displays" bash -c "'$RENDER' scene.rib -o main.exr && test -f main.exr && oiiotool --info main.exr | grep -q '5 channel'"
check "same bits with 1 and 2 threads" bash -c "'$RENDER' scene.rib -t 1 -o t1.exr && '$RENDER' scene.rib -t 2 -o t2.exr && '$RENDER' diff t1.exr t2.exr --fail 0 --warn 0"
check "stdin input" bash -c "'$RENDER' - -o stdin.exr < scene.rib && '$RENDER' diff stdin.exr t1.exr --fail 0"
check "gzip input" bash -c "gzip -c scene.rib > scene.rib.gz && '$RENDER' scene.rib.gz -o gz.exr && '$RENDER' diff gz.exr t1.exr --fail 0"
check "catrib round trip" bash -c "'$RENDER' --catrib scene.rib > a.rib && '$RENDER' --catrib a.rib > b.rib && cmp a.rib b.rib && '$RENDER' a.rib -o cat.exr && '$RENDER' diff cat.exr t1.exr --fail 0"
check "progress lines" bash -c "'$RENDER' scene.rib --progress -o p.exr > progress.txt && grep -Eq '^R90000 +[0-9]+%$' progress.txt && tail -n1 progress.txt | grep -qx 'R90000 100%' && ! grep -vEq '^R90000 +[0-9]+%$' progress.txt"
check "stats json" bash -c "'$RENDER' scene.rib --stats stats.json -o s.exr && grep -q '\"primary_rays\": 12288' stats.json"
check "--res and --spp" bash -c "'$RENDER' scene.rib --res 32x24 --spp 9 -o r.exr && oiiotool --info -v r.exr | grep -Eq '32 x +24' && oiiotool --info -v r.exr | grep -q 'inkray:samples: \"3x3\"'"
check "--crop writes the data window" bash -c "'$RENDER' scene.rib --crop 0.5 1 0 0.5 -o c.exr && oiiotool --info -v c.exr | grep -Eq '32 x +24' && oiiotool --info -v c.exr | grep -Eq 'full/display size: +64 x 48'"
check "metadata" bash -c "oiiotool --info -v t1.exr | grep -q 'Software: \"inkray 0.1.0\"' && oiiotool --info -v t1.exr | grep -q 'inkray:seed'"
check "re-renders give the same file bytes" bash -c "'$RENDER' scene.rib -t 1 -o b1.exr --preview b1.png && '$RENDER' scene.rib -t 2 -o b2.exr --preview b2.png && cmp b1.exr b2.exr && cmp b1.png b2.png && ! oiiotool --info -v b1.exr | grep -q renderTimeMs"
check "--stamp-time writes the render time" bash -c "'$RENDER' scene.rib --stamp-time -o st.exr --preview st.png && oiiotool --info -v st.exr | grep -Eq 'inkray:renderTimeMs: \"[0-9.]+\"' && oiiotool --info -v st.png | grep -q 'inkray:renderTimeMs'"
check "a frame larger than the memory left fails before it allocates" bash -c "printf 'Format 4000 4000 1\nWorldBegin\nSphere 1 -1 1 360\nWorldEnd\n' > huge.rib && INKRAY_MEMORY_AVAILABLE_MB=64 '$RENDER' huge.rib -o huge.exr 2>mem.txt; [ \$? -eq 1 ] && grep -qx \"error: the frame's buffers need about 875 MB, more than the 64 MB of memory available (lower its resolution or the channels it writes); it is not rendered\" mem.txt && ! test -e huge.exr"
check "png preview" bash -c "'$RENDER' scene.rib --preview prev.png -o pv.exr && oiiotool --info prev.png | grep -q '64 x   48, 4 channel, uint8 png'"
check "png display" bash -c "sed 's/\"+scene_n.exr\" \"openexr\" \"N\"/\"+shot.png\" \"png\" \"rgb\"/' scene.rib > png.rib && '$RENDER' png.rib && test -f shot.png"
check "display type gives the extension; null writes nothing" bash -c "sed -e 's/\"+scene_n.exr\" \"openexr\" \"N\"/\"+noext\" \"tiff\" \"rgba\"/' -e 's/Display \"+scene.exr\" \"openexr\" \"z\"/Display \"+gone\" \"null\" \"z\"/' scene.rib > ext.rib && '$RENDER' ext.rib -o ext.exr && test -f noext.tif && ! test -e gone && ! test -e gone.exr"
check "deep nesting from stdin" bash -c "yes AttributeBegin | head -n 1000000 | '$RENDER' - 2>deep.txt; [ \$? -eq 3 ] && grep -qx '<stdin>:10001:1: error: AttributeBegin: nesting deeper than 10000 blocks' deep.txt"
cat >gen.sh <<'SH'
#!/bin/sh
read request
printf 'Sphere 0.5 -0.5 0.5 360\n\377'
SH
chmod +x gen.sh
cat >run.rib <<RIB
Format 16 16 1
Translate 0 0 3
WorldBegin
Procedural "RunProgram" ["$OUT/gen.sh" ""] [-1 1 -1 1 -1 1]
WorldEnd
RIB
check "RunProgram refused by default" exit_code 3 "$RENDER" run.rib -o run.exr
check "RunProgram with --allow-procedurals" bash -c "'$RENDER' run.rib -o run.exr --allow-procedurals --allow-path '$OUT' --stats 2>&1 | grep -q '\"hits\": [1-9]'"
# A render starts again once with malloc on huge pages (docs/cli.md "Memory and
# speed"): a procedural's program sees the tunable and not the restart marker; a
# user's GLIBC_TUNABLES is kept as it is; INKRAY_MALLOC_HUGEPAGES=0 turns it off.
cat >envgen.sh <<SH
#!/bin/sh
read request
env | grep -E '^(GLIBC_TUNABLES|INKRAY_MALLOC_RESTARTED)=' > "$OUT/child_env.txt"
printf 'Sphere 0.5 -0.5 0.5 360\n\377'
SH
chmod +x envgen.sh
sed "s|gen.sh|envgen.sh|" run.rib > envrun.rib
if grep -q '\[always\]\|\[madvise\]' /sys/kernel/mm/transparent_hugepage/enabled 2>/dev/null; then
    check "malloc on huge pages by default" bash -c "env -u GLIBC_TUNABLES '$RENDER' envrun.rib -o env.exr --allow-procedurals --allow-path '$OUT' --stats 2>&1 | grep -q '\"malloc_huge_pages\": true' && [ \"\$(cat child_env.txt)\" = 'GLIBC_TUNABLES=glibc.malloc.hugetlb=1' ]"
fi
check "a user's GLIBC_TUNABLES is kept" bash -c "GLIBC_TUNABLES=glibc.malloc.arena_max=2 '$RENDER' envrun.rib -o env.exr --allow-procedurals --allow-path '$OUT' --stats 2>&1 | grep -q '\"malloc_huge_pages\": false' && [ \"\$(cat child_env.txt)\" = 'GLIBC_TUNABLES=glibc.malloc.arena_max=2' ]"
check "a preloaded library turns it off" bash -c "env -u GLIBC_TUNABLES LD_PRELOAD=libm.so.6 '$RENDER' envrun.rib -o env.exr --allow-procedurals --allow-path '$OUT' --stats 2>&1 | grep -q '\"malloc_huge_pages\": false' && [ ! -s child_env.txt ]"
check "INKRAY_MALLOC_HUGEPAGES=0 turns it off" bash -c "env -u GLIBC_TUNABLES INKRAY_MALLOC_HUGEPAGES=0 '$RENDER' envrun.rib -o env.exr --allow-procedurals --allow-path '$OUT' --stats 2>&1 | grep -q '\"malloc_huge_pages\": false' && [ ! -s child_env.txt ]"
check "diff identical exits 0" exit_code 0 "$RENDER" diff t1.exr t2.exr
check "a new seed changes the noise" "$RENDER" scene.rib --seed 5 -o seed5.exr
check "diff different exits 2" exit_code 2 "$RENDER" diff t1.exr seed5.exr -o d.exr
check "diff --failpercent turns it into a warning" exit_code 1 "$RENDER" diff t1.exr seed5.exr --failpercent 100
check "diff thresholds pass it" exit_code 0 "$RENDER" diff t1.exr seed5.exr --fail 1 --warn 1 --failpercent 2 --warnpercent 2
cp t1.exr same.exr
check "diff different sizes exits 3" exit_code 3 "$RENDER" diff t1.exr r.exr
check "diff missing file exits 4" exit_code 4 "$RENDER" diff t1.exr nothere.exr
if [ -n "$SHARED" ] && [ -f "$SHARED/models/stanford-bunny.obj" ]; then
    check "demo scene (bunny from shared/models)" bash -c "'$RENDER' '$ROOT/scenes/demo.rib' --res 240x135 --spp 1 -o demo.exr --preview demo.png && oiiotool --info demo.exr | grep -q '9 channel'"
fi
# Animation batches (docs/animation.md).
mkdir -p batch && cd batch
{
    echo 'Format 48 32 1'
    echo 'PixelSamples 1 1'
    echo 'Projection "perspective" "fov" [40]'
    for f in 1 2 3 4 5 6; do
        echo "FrameBegin $f"
        echo 'Display "b.####.exr" "openexr" "rgba"'
        echo 'Translate 0 0 5'
        echo 'WorldBegin'
        if [ "$f" = 4 ]; then echo '  Geometry "mesh" "string filename" ["missing.obj"]'; fi
        echo "  Rotate $((f * 10)) 0 1 0"
        echo '  Sphere 1 -1 1 360'
        echo 'WorldEnd'
        echo 'FrameEnd'
    done
} >batch.rib
check "batch: a failed frame exits 1, the others render" exit_code 1 "$RENDER" batch.rib
check "batch: frames 1-3, 5, 6 written, 4 not" bash -c 'ls b.0001.exr b.0002.exr b.0003.exr b.0005.exr b.0006.exr && ! ls b.0004.exr'
cat >want.txt <<'TXT'
frame 4: failed: batch.rib:32:3: error: Geometry "mesh": cannot find 'missing.obj'
TXT
check "batch: the failure names the frame" bash -c "'$RENDER' batch.rib 2>err.txt >/dev/null; grep -qxFf want.txt err.txt"
check "batch: the summary" bash -c "'$RENDER' batch.rib | grep -q '^batch: 6 frames: 5 rendered, 0 skipped, 1 failed (4); '"
check "batch: --fail-fast stops at frame 4 with its code" exit_code 4 "$RENDER" batch.rib --fail-fast
rm -f b.*.exr
check "batch: --frames 2-6x2 renders 2 and 6 (4 fails)" bash -c "'$RENDER' batch.rib --frames 2-6x2 >log.txt; [ \$? = 1 ] && ls b.0002.exr b.0006.exr && ! ls b.0001.exr b.0003.exr b.0005.exr"
check "batch: --frames 1,3 exits 0" exit_code 0 "$RENDER" batch.rib --frames 1,3
cp b.0003.exr keep.exr
touch -d '2001-01-01' b.0003.exr
check "batch: --skip-existing skips finished frames" bash -c "'$RENDER' batch.rib --frames 1-3 --skip-existing | grep -q '^frame 3: skipped, its outputs exist' && [ \$(stat -c %Y b.0003.exr) -lt 1000000000 ] && ls b.0002.exr"
check "batch: --recover is the same flag" bash -c "'$RENDER' batch.rib --frames 1-3 --recover | grep -q 'batch: 3 frames: 0 rendered, 3 skipped'"
check "batch: -o with #### and a stats line per frame" bash -c "'$RENDER' batch.rib --frames 5,6 -o o.%03d.exr | grep -q '^frame 6: .* -> o.006.exr' && ls o.005.exr"
check "batch: bad --frames is a usage error" bash -c "'$RENDER' batch.rib --frames 5-2 2>&1 | grep -q \"error: --frames '5-2': range '5-2' ends before it starts\"; [ \${PIPESTATUS[0]} = 2 ]"
# (The file keeps the frame's number: jittered samples come from (seed, frame, pixel, sample).)
check "batch: frames render as in a single-frame file" bash -c "'$RENDER' batch.rib --frames 2 && sed -n '1,3p;12,19p' batch.rib > one.rib && '$RENDER' one.rib -o one.exr && '$RENDER' diff one.exr b.0002.exr"
cd ..
check "watch: a missing scene exits 4 at once" bash -c "timeout 10 '$RENDER' --watch nothere.rib 2>err.txt; [ \$? = 4 ] && grep -qx \"error: cannot open 'nothere.rib': No such file or directory\" err.txt"
check "submit: -o without a frame pattern exits 2" bash -c "'$RENDER' submit --slurm scene.rib --frames 1-3 -o out.exr --dry-run 2>err.txt; [ \$? = 2 ] && grep -qx 'error: submit: -o needs a frame pattern such as out.####.exr (one file per frame)' err.txt"
check "submit: a bad frame list exits 2" bash -c "'$RENDER' submit --slurm scene.rib --frames 3-1 -o 'o.####.exr' --dry-run 2>err.txt; [ \$? = 2 ] && grep -qx \"error: --frames '3-1': range '3-1' ends before it starts\" err.txt"
# OpenImageIO (some 260 libraries) is opened only when needed: not for --version
# or an EXR render, but for a PNG preview and for `render diff`.
# (The loader's log goes to a file: grep -q on a pipe could stop the render early.)
check "startup: no OpenImageIO for --version" bash -c "LD_DEBUG=libs '$RENDER' --version 2>ld1.txt >/dev/null; ! grep -q 'calling init: .*libOpenImageIO' ld1.txt"
check "startup: no OpenImageIO for an EXR render" bash -c "cd '$OUT' && LD_DEBUG=libs '$RENDER' scene.rib -o lazy.exr 2>ld2.txt && ! grep -q 'calling init: .*libOpenImageIO' ld2.txt && test -s lazy.exr"
check "startup: OpenImageIO opened for a PNG" bash -c "cd '$OUT' && LD_DEBUG=libs '$RENDER' scene.rib -o lazy.exr --preview lazy.png 2>ld3.txt && grep -q 'calling init: .*libOpenImageIO.so' ld3.txt && test -s lazy.png"
check "startup: render diff reads the EXR it wrote" bash -c "cd '$OUT' && '$RENDER' diff lazy.exr lazy.exr | grep -qx PASS"
python3 -c "import socket,time; s=socket.socket(); s.bind(('127.0.0.1',0)); s.listen(1); print(s.getsockname()[1], flush=True); time.sleep(15)" >port.txt &
busy=$!
for _ in $(seq 100); do [ -s port.txt ] && break; sleep 0.1; done  # python starts slowly on a busy machine
port=$(head -1 port.txt)
check "serve: a port in use exits 4" bash -c "timeout 10 '$RENDER' --watch --serve $port scene.rib -o w.exr 2>err.txt; [ \$? = 4 ] && grep -qx 'error: --serve $port: cannot listen on 127.0.0.1: Address already in use' err.txt"
kill $busy 2>/dev/null
# A full disk (issue 18): every writer checks its writes, exits 4 naming the file
# and the OS error, and leaves nothing under the file's name (nor a temporary).
# Needs a small tmpfs: skipped where mount is not allowed.
mkdir -p full
if mount -t tmpfs -o size=48k tmpfs full 2>/dev/null; then
    for f in x.exr x.png x.jpg x.tif; do
        check "full disk: $f exits 4 with the OS error, leaves nothing" bash -c "'$RENDER' '$ROOT/scenes/demo.rib' --res 1024x768 -o full/$f 2>err.txt; [ \$? = 4 ] && grep -qx \"error: cannot write 'full/$f': No space left on device\" err.txt && [ -z \"\$(ls -A full)\" ]"
    done
    check "full disk: a preview" bash -c "'$RENDER' scene.rib -o ok.exr --res 1024x768 --preview full/p.png 2>err.txt; [ \$? = 4 ] && grep -qx \"error: cannot write 'full/p.png': No space left on device\" err.txt && [ -z \"\$(ls -A full)\" ]"
    for f in x.svg x.pdf; do
        check "full disk: $f" bash -c "'$RENDER' '$ROOT/tests/render/sections_torus/scene.rib' --res 1600x1200 -o ok.exr --${f#x.} full/$f 2>err.txt; [ \$? = 4 ] && grep -q \"cannot write 'full/$f': No space left on device\" err.txt && [ -z \"\$(ls -A full)\" ]"
    done
    head -c 100000 /dev/zero > full/filler 2>/dev/null  # fills it
    check "full disk: stats" bash -c "'$RENDER' scene.rib -o ok.exr --stats full/stats.json 2>err.txt; [ \$? = 4 ] && grep -qx \"error: cannot write 'full/stats.json': No space left on device\" err.txt && [ \"\$(ls -A full)\" = filler ]"
    umount full
else
    echo "full disk: skipped (cannot mount a tmpfs here)"
fi
# Out of memory (under a 4 GB address-space limit, the frame's own check told that
# more is available): an error at the request that ran out, exit 1; and more
# threads than cores without TBB's own warnings.
printf 'Format 30000 30000 1\nDisplay "huge.exr" "openexr" "rgba"\nWorldBegin\nSphere 1 -1 1 360\nWorldEnd\n' >huge.rib
check "out of memory: the request and advice, exit 1" bash -c "(ulimit -v 4000000; INKRAY_MEMORY_AVAILABLE_MB=1000000 '$RENDER' huge.rib 2>err.txt; [ \$? = 1 ]) && grep -qx 'huge.rib:5:1: error: WorldEnd: out of memory rendering the frame (lower its resolution, PixelSamples or tessellation)' err.txt && ! ls huge.exr"
check "the frame's check sees an address-space limit" bash -c "(ulimit -v 4000000; '$RENDER' huge.rib 2>err.txt; [ \$? = 1 ]) && grep -Eqx \"error: the frame's buffers need about 48.0 GB, more than the [0-9.]+ [GM]B of memory available \\(lower its resolution or the channels it writes\\); it is not rendered\" err.txt && ! ls huge.exr"
check "-q -t 64: nothing on stderr" bash -c "'$RENDER' -q -t 64 scene.rib -o t64.exr 2>err.txt && [ ! -s err.txt ]"
# SIGTERM (scancel, a time limit) and SIGINT: the render stops with 128 + the
# signal and leaves no temporary; a later run removes temporaries of dead processes.
mkdir -p sig && touch sig/.s.tmp999999999.exr sig/.keep.tmp.exr sig/.t.tmp1.exr
"$RENDER" "$ROOT/scenes/demo.rib" --res 1920x1440 --spp 64 -o sig/s.exr 2>/dev/null &
pid=$!
sleep 1.5
kill -TERM $pid
wait $pid
rc=$?
check "SIGTERM: exit 143" test "$rc" = 143
check "SIGTERM: no output and no temporary of its own" bash -c "! ls sig/s.exr && ! ls sig/.s.tmp$pid.exr"
check "a new run removes stale temporaries of dead processes only" bash -c "'$RENDER' scene.rib -o sig/s.exr && ! ls sig/.s.tmp999999999.exr && ls sig/.keep.tmp.exr sig/.t.tmp1.exr sig/s.exr"
echo "cli: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
