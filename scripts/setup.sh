#!/usr/bin/env bash
# Quick start, step 1: install everything, build, and run the main job on the simulated default.
# What the build needs is installed first; npm installs and the assets download beside the
# build (npm's 339 small packages in the build's own apt transaction made setup 36 s longer on
# a fresh Debian 12: their unpacking alone takes longer than what it takes from the build).
# The tests' oracles (Debian packages nothing in the build looks for) install during the
# demo, at a lower priority: its training leaves part of the two cores idle, the build's two
# compilers none. The tests, benchmarks and the Python package are built by step 2
# (scripts/test.sh), which the demo does not need.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
./scripts/install-deps.sh build
(./scripts/install-deps.sh assets && ./scripts/fetch-assets.sh) > build-assets.log 2>&1 &
assets=$!
# Each background step's log is shown once it has ended; a failure ends setup with its log.
finish() {  # PID LOG
  if ! wait "$1"; then cat "$2" >&2; echo "setup: $2 above failed" >&2; exit 1; fi
  cat "$2" && rm -f "$2"
}
./scripts/build.sh reachcast
finish "$assets" build-assets.log
echo "[setup] dependencies and build: $(( $(date +%s) - start )) s"
if [ "$(id -u)" -ne 0 ]; then sudo -v; fi  # sudo asks now, if at all, not in the background
nice -n 10 ./scripts/install-deps.sh oracles > build-oracles.log 2>&1 &
oracles=$!
./build/bin/reachcast demo --out demo_out
finish "$oracles" build-oracles.log
echo "[setup] done in $(( $(date +%s) - start )) s"
