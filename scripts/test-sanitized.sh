#!/usr/bin/env bash
# The whole test suite under AddressSanitizer and UndefinedBehaviorSanitizer (GCC), in its own
# build folder (build-asan). Any report fails the test that triggered it. Run before a change
# is called done; pass ctest arguments through (e.g. `scripts/test-sanitized.sh -R Mcap`).
# Leak reports from Debian's non-instrumented libraries (LibTorch, rosbag's class loader,
# OpenBLAS) are suppressed by tests/sanitizers/lsan.supp; our own code's leaks are not.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/fetch-assets.sh
BUILD_DIR=${BUILD_DIR:-build-asan}
flags="-O1 -g -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DREACHCAST_BUILD_BENCHMARKS=OFF \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DREACHCAST_TIMEOUT_SCALE=4 >/dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=0"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
cd "$BUILD_DIR"
# Sanitized code runs 2-5x slower: the per-test timeouts are scaled by 4 (REACHCAST_TIMEOUT_SCALE).
ctest -j "$(nproc)" --output-on-failure "$@"
