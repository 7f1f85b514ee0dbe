#!/usr/bin/env bash
# The Debian packages as a user gets them (CTest Package.DebInstallsAndRunsTheDemo, slow):
# cpack builds reachcast and reachcast-dev; apt resolves their dependencies (--simulate: it
# checks, installs nothing); both are unpacked into a clean prefix, away from the build
# tree, where the demo runs on the installed executables and data (one participant, 4 epochs,
# 2 folds: the installation is under test, not the models), the Python package
# imports, and a C++ project builds against the installed reachcastConfig.cmake.
# Usage: package_test.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -euo pipefail
build=$1 src=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
cd "$build"
cpack -G DEB -B "$work/debs" > "$work/cpack.log" 2>&1 || { tail -30 "$work/cpack.log"; exit 1; }
deb=$(ls "$work"/debs/reachcast_*.deb) dev=$(ls "$work"/debs/reachcast-dev_*.deb)
echo "packages: $(basename "$deb") ($(du -h "$deb" | cut -f1)), $(basename "$dev") ($(du -h "$dev" | cut -f1))"
depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends"
for want in libtorch libopencv libopenblas0-openmp python3-numpy librosbag libfastrtps libxgboost; do
  grep -q "$want" <<<"$depends" || { echo "the package does not depend on $want"; exit 1; }
done
apt-get install --simulate -q "$deb" > "$work/apt.log" 2>&1 || { cat "$work/apt.log"; exit 1; }
prefix="$work/root"
dpkg-deb -x "$deb" "$prefix" && dpkg-deb -x "$dev" "$prefix"
for f in usr/bin/reachcast usr/bin/reachcast-nn usr/share/reachcast/models/face_landmark.tflite \
         usr/share/reachcast/mediapipe/face_mesh/face_mesh_solution_packed_assets.data \
         usr/share/bash-completion/completions/reachcast usr/lib/cmake/reachcast/reachcastConfig.cmake \
         usr/include/reachcast/realtime/predictor.h; do
  [ -e "$prefix/$f" ] || { echo "not installed: $f"; exit 1; }
done
ls "$prefix"/usr/lib/python3/dist-packages/reachcast/_reachcast*.so > /dev/null
# The installed executables find their data beside themselves, not in the build tree, started
# by their whole path or, as a user starts them, by name through PATH from another folder
# (glibc's dladdr then names the program only as argv[0]).
for program in "$prefix/usr/bin/reachcast" reachcast reachcast-nn; do
  version=$(cd "$work" && env -u REACHCAST_MEDIAPIPE_DIR -u REACHCAST_FACEMESH_MODELS PATH="$prefix/usr/bin:$PATH" \
            "$program" --version)
  grep -q "data: $prefix/usr/share/reachcast" <<<"$version" ||
    { echo "$program: the data folder is not the installed one: $version"; exit 1; }
done
echo "$version"
cd "$work"
env -u REACHCAST_MEDIAPIPE_DIR -u REACHCAST_FACEMESH_MODELS PATH="$prefix/usr/bin:$PATH" \
  reachcast demo --participants 1 --epochs 4 --folds 2 --out "$work/demo" > "$work/demo.log" 2>&1 || { tail -30 "$work/demo.log"; exit 1; }
tail -4 "$work/demo.log"
[ -s "$work/demo/report.html" ] || { echo "the demo wrote no report"; exit 1; }
PYTHONPATH="$prefix/usr/lib/python3/dist-packages" /usr/bin/python3 -c \
  "import reachcast, sys; print('python: reachcast', reachcast.__version__, reachcast.Dataset(sys.argv[1]))" "$work/demo/dataset"
cmake -S "$src/tests/package/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix/usr" -DCMAKE_BUILD_TYPE=Release \
  > "$work/consumer.log" 2>&1 || { tail -30 "$work/consumer.log"; exit 1; }
cmake --build "$work/consumer" >> "$work/consumer.log" 2>&1 || { tail -30 "$work/consumer.log"; exit 1; }
"$work/consumer/consumer"
echo "package test passed"
