#!/usr/bin/env bash
# The farm test (issue 6, docs/farm.md): a real one-node Slurm cluster inside a
# network namespace made for it (loopback only, plus a /32 address on lo: glibc
# needs an address that is not 127.0.0.1 for the node's name). It starts munged,
# slurmctld and slurmd, submits a 6-frame scene as an array job with
# `render submit --slurm --wait`, checks every frame exists and is bit-identical
# to a render on this machine, and stops the daemons by PID.
# usage: slurm_test.sh RENDER OUTDIR     (as root: namespaces and daemons)
set -euo pipefail
RENDER="$(readlink -f "$1")"
OUT="$2"
HERE="$(cd "$(dirname "$0")" && pwd)"

if [ "${INKRAY_SLURM_INNER:-}" != "1" ]; then
    [ "$(id -u)" -eq 0 ] || { echo "slurm test: needs root (network namespace, daemons)"; exit 1; }
    # Debian's packages, installed when missing (scripts/install-deps.sh has them too).
    missing=()
    for p in slurm-wlm munge iproute2; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    if [ ${#missing[@]} -gt 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >/dev/null
    fi
    rm -rf "$OUT" && mkdir -p "$OUT"
    ns="inkray-slurm-$$"
    ip netns add "$ns"
    trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
    INKRAY_SLURM_INNER=1 ip netns exec "$ns" bash "$0" "$RENDER" "$OUT"
    exit $?
fi

# ---- inside the namespace
cd "$OUT"
ip link set lo up
ip addr add 10.250.0.1/32 dev lo
node="$(hostname -s)"  # slurmctld must run on the host SlurmctldHost names
pids=()
cleanup() {
    for f in slurmd.pid slurmctld.pid munged.pid; do
        [ -f "$OUT/$f" ] && kill "$(cat "$OUT/$f")" 2>/dev/null || true
    done
    sleep 0.5
    for f in slurmd.pid slurmctld.pid munged.pid; do
        [ -f "$OUT/$f" ] && kill -9 "$(cat "$OUT/$f")" 2>/dev/null || true
    done
}
trap cleanup EXIT

# munge with its own key and socket.
dd if=/dev/urandom of=munge.key bs=1 count=1024 status=none
chmod 400 munge.key
mkdir -p munge
munged --force --socket="$OUT/munge/munge.socket" --key-file="$OUT/munge.key" --pid-file="$OUT/munged.pid" \
    --log-file="$OUT/munged.log" --seed-file="$OUT/munge.seed"

mkdir -p state spool
cat >slurm.conf <<EOF
ClusterName=inkray
SlurmctldHost=$node(10.250.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$OUT/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$OUT/state
SlurmdSpoolDir=$OUT/spool
SlurmctldPidFile=$OUT/slurmctld.pid
SlurmdPidFile=$OUT/slurmd.pid
SlurmctldLogFile=$OUT/slurmctld.log
SlurmdLogFile=$OUT/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
NodeName=$node NodeAddr=10.250.0.1 CPUs=2 State=UNKNOWN
PartitionName=main Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
# Name the cgroup plugin: 22.05's autodetection does not recognise v1 hierarchies
# under a tmpfs (as in containers). Nothing is constrained (task/none, linuxproc).
if [ "$(stat -f -c %T /sys/fs/cgroup 2>/dev/null)" = cgroup2fs ]; then
    printf 'CgroupPlugin=cgroup/v2\nIgnoreSystemd=yes\nCgroupMountpoint=/sys/fs/cgroup\n' >cgroup.conf
else
    printf 'CgroupPlugin=cgroup/v1\nCgroupMountpoint=/sys/fs/cgroup\n' >cgroup.conf
fi
export SLURM_CONF="$OUT/slurm.conf"
slurmctld
slurmd -N "$node"
for i in $(seq 1 100); do
    sinfo -h -o '%T' 2>/dev/null | grep -q idle && break
    sleep 0.2
done
sinfo -h -o '%T' | grep -q idle || { echo "slurm test: the node did not come up"; tail -20 slurmctld.log slurmd.log; exit 1; }

# Six frames of a small scene.
{
    echo 'Format 64 48 1'
    echo 'PixelSamples 2 2'
    echo 'Projection "perspective" "fov" [40]'
    for f in 1 2 3 4 5 6; do
        echo "FrameBegin $f"
        echo 'Display "unused.exr" "openexr" "rgba"'
        echo 'Translate 0 0 5'
        echo 'WorldBegin'
        echo '  LightSource "distantlight" 1 "from" [-1 1 -1] "to" [0 0 0]'
        echo "  Rotate $((f * 15)) 1 1 0"
        echo '  Torus 1 0.35 0 360 360'
        echo 'WorldEnd'
        echo 'FrameEnd'
    done
} >scene.rib
mkdir -p farm local
rc=0
"$RENDER" submit --slurm scene.rib --frames 1-6 --chunk 2 -o farm/f.####.exr --wait >submit.log 2>&1 || rc=$?
cat submit.log
failed=0
[ "$rc" -eq 0 ] || { echo "FAIL: render submit --wait exited $rc"; failed=1; tail -20 inkray-scene-*.log 2>/dev/null || true; }
"$RENDER" scene.rib --frames 1-6 -o local/f.####.exr >/dev/null
for f in 1 2 3 4 5 6; do
    n=$(printf '%04d' "$f")
    if [ ! -f "farm/f.$n.exr" ]; then
        echo "FAIL: frame $f was not rendered on the farm"
        failed=1
    elif ! "$RENDER" diff "farm/f.$n.exr" "local/f.$n.exr" --fail 0 --warn 0 >/dev/null; then
        echo "FAIL: frame $f differs from the local render"
        failed=1
    fi
done
ls inkray-scene-*.log >/dev/null 2>&1 || { echo "FAIL: no task logs"; failed=1; }
grep -q "^R90000 100%" inkray-scene-*.log || { echo "FAIL: no progress lines in the task logs"; failed=1; }
# A failing task: the worst task's exit code comes back through --wait.
sed -i 's/^FrameBegin 3$/FrameBegin 3\nGeometry "mesh" "string filename" ["missing.obj"]/' scene.rib
rm -f farm/f.0003.exr
rc=0
"$RENDER" submit --slurm scene.rib --frames 1-6 --chunk 2 -o farm/f.####.exr --wait >submit2.log 2>&1 || rc=$?
[ "$rc" -eq 1 ] || { echo "FAIL: a task with a failed frame should make --wait exit 1, got $rc"; failed=1; }
[ "$failed" -eq 0 ] && echo "slurm: 6 frames rendered by a 3-task array job, identical to the local render; a failed task reported"
exit "$failed"
