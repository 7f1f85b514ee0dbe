#!/usr/bin/env bash
# Quick start, step 1: install everything, build, and run the main job on the simulated default.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/fetch-assets.sh
./scripts/build.sh
./build/bin/reachcast demo --out demo_out
