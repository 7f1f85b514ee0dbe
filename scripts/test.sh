#!/usr/bin/env bash
# Quick start, step 2: build and run the whole test suite (CTest, both cores).
# Dependencies are checked (and installed only when missing) first, so this also works on a
# fresh machine. Pass ctest arguments through, e.g. `scripts/test.sh -LE slow`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/fetch-assets.sh
./scripts/build.sh
cd build
ctest -j "$(nproc)" --output-on-failure "$@"
