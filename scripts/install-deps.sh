#!/usr/bin/env bash
# Installs every build, run and test dependency of reachcast from Debian 12's archive.
# Idempotent: packages already present are skipped by apt. Needs root (or sudo).
#   install-deps.sh          everything
#   install-deps.sh build    what configuring, building and `reachcast demo` need
#   install-deps.sh assets   npm, for scripts/fetch-assets.sh (setup.sh: during the build)
#   install-deps.sh oracles  the rest: the tests' independent oracles and tools, which nothing
#                            in the build looks for (setup.sh: during the demo)
#   install-deps.sh build assets   several groups in one apt transaction
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
groups=("$@")
[ ${#groups[@]} -gt 0 ] || groups=(all)
for g in "${groups[@]}"; do
  case "$g" in all | build | assets | oracles) ;; *) echo "install-deps: unknown group '$g' (all, build, assets, oracles)" >&2; exit 2 ;; esac
done
group="${groups[*]}"
wants() { [[ " $group " == *" all "* || " $group " == *" $1 "* ]]; }
BUILD_PKGS=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git
  # networks (LibTorch) and a fast BLAS for it; gloo headers for c10d
  libtorch-dev libgloo-dev libopenblas0-openmp
  # TFLite models (MediaPipe's face mesh) read with flatbuffers
  flatbuffers-compiler libflatbuffers-dev
  # images, kinematics, CLI, JSON, logging
  libopencv-dev libeigen3-dev libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  # statistics distributions
  libboost-math-dev
  # ROS1 recordings and the live node
  librosbag-dev libroscpp-dev libroslz4-dev libsensor-msgs-dev libstd-msgs-dev
  libvisualization-msgs-dev libdiagnostic-msgs-dev
  # ROS 2 recordings: MCAP chunks (LZ4, Zstandard, CRC-32 from zlib), rosbag2 metadata.yaml
  liblz4-dev libzstd-dev zlib1g-dev libpng-dev libyaml-cpp-dev
  # ROS 2's wire without a ROS 2 installation: Fast DDS (the node, play, record) and Cyclone
  # DDS with its IDL compiler (the interop test's independent peer)
  libfastrtps-dev libfastcdr-dev cyclonedds-dev cyclonedds-tools
  # the classical baseline (gradient-boosted trees, XGBoost's C API)
  libxgboost-dev
  # tests and benchmarks, found when the build is configured
  libgtest-dev libgmock-dev libbenchmark-dev
  # the Python package (the pybind11 module, found when the build is configured) and its wheel
  # (built by Debian's pip and setuptools, installed by the test into a venv)
  pybind11-dev python3-dev python3-pip python3-setuptools python3-wheel python3-venv
)
ORACLE_PKGS=(
  # the face mesh golden test's face images
  opencv-doc
  # the protocol window's test runs under a virtual X server
  xvfb xauth
  # the HTML report's test renders it in headless Chromium (tests/report_browser)
  chromium
  # the Python package's tests and example (numpy/pandas readers, pytest; matplotlib)
  python3-pytest python3-pandas python3-matplotlib
  # the house style, checked by the test Style.ClangFormat (.clang-format)
  clang-format
  # independent oracles used by tests (Debian's /usr/bin/python3)
  python3-rosbag python3-roslaunch python3-roslz4 python3-sensor-msgs python3-std-msgs python3-numpy python3-scipy python3-statsmodels python3-sklearn python3-torch
)
PKGS=()
if wants build; then PKGS+=("${BUILD_PKGS[@]}"); fi
if wants oracles; then PKGS+=("${ORACLE_PKGS[@]}"); fi
# npm (for MediaPipe's canonical face geometry) comes from Debian only where no Node.js is present:
# a machine with another Node.js build conflicts with Debian's npm package.
if wants assets; then command -v npm >/dev/null 2>&1 || PKGS+=(npm); fi
export DEBIAN_FRONTEND=noninteractive
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[install-deps] $group: installing ${#missing[@]} packages: ${missing[*]}"
  $SUDO apt-get update -q
  # dpkg without an fsync per unpacked file (as Debian's container images set it): some 100 000
  # files on a fresh machine; an install that is cut off is run again, not recovered file by file.
  $SUDO apt-get install -y -q --no-install-recommends -o Dpkg::Options::=--force-unsafe-io "${missing[@]}"
else
  echo "[install-deps] $group: all ${#PKGS[@]} Debian packages present"
fi
# LibTorch's BLAS: OpenBLAS built for OpenMP, as LibTorch is. Debian's alternatives rank the
# pthread build above it (100 against 95), and the oracles pull that one in on a fresh machine
# (python3-scipy -> python3-pythran -> libopenblas-dev -> libopenblas0-pthread), which would
# then serve every later run; the OpenMP build is chosen explicitly wherever it is installed.
openmp=/usr/lib/x86_64-linux-gnu/openblas-openmp
for lib in libblas.so.3 liblapack.so.3 libopenblas.so.0; do
  name=$lib-x86_64-linux-gnu
  target=$openmp/$lib
  [ -e "$target" ] || continue
  if [ "$(readlink -f "/etc/alternatives/$name" 2>/dev/null)" != "$(readlink -f "$target")" ]; then
    echo "[install-deps] $name: the OpenMP build of OpenBLAS ($target)"
    $SUDO update-alternatives --set "$name" "$target"
  fi
done
