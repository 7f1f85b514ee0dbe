#!/usr/bin/env bash
# Quick start, step 1: install everything, build, and run the main job on the simulated default.
# The assets (npm) download while the executables build; the tests, benchmarks and the Python
# package are built by step 2 (scripts/test.sh), which the demo does not need.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
./scripts/install-deps.sh
./scripts/fetch-assets.sh > build-assets.log 2>&1 &
assets=$!
./scripts/build.sh reachcast
if ! wait "$assets"; then cat build-assets.log >&2; exit 1; fi
cat build-assets.log && rm -f build-assets.log
echo "[setup] dependencies and build: $(( $(date +%s) - start )) s"
./build/bin/reachcast demo --out demo_out
echo "[setup] done in $(( $(date +%s) - start )) s"
