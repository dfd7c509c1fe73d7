#!/usr/bin/env bash
# Installs every Debian 12 package inkray needs to build, test, benchmark and fuzz.
# Idempotent: packages already present are left alone, and apt is not touched at all
# when nothing is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git
  clang lld libclang-rt-14-dev           # libFuzzer + sanitizers
  libembree-dev                          # Embree 3 ray tracing
  libopenimageio-dev openimageio-tools   # image I/O (+ oiiotool/idiff for humans)
  libopenexr-dev libimath-dev            # EXR, Imath
  libopencolorio-dev                     # OCIO 2.1 (pkg-config only)
  libtbb-dev                             # oneTBB
  libgtest-dev libgmock-dev              # GoogleTest
  libbenchmark-dev                       # Google Benchmark
  libcli11-dev                           # argument parsing
  libcairo2-dev                          # strokes, SVG/PDF
  libosd-dev                             # OpenSubdiv
  libeigen3-dev                          # linear algebra
  zlib1g-dev                             # gzip RIB
  chromium chromium-driver python3       # the live preview page's end-to-end test
  slurm-wlm munge iproute2               # the farm test: a one-node Slurm in a network namespace
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
