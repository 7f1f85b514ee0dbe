#!/usr/bin/env bash
# The test suite under sanitizers, each in its own build folder. Any report fails the test that
# triggered it. Run before a change is called done; pass ctest arguments through (e.g.
# `scripts/test-sanitized.sh -R Mcap`).
#
#   scripts/test-sanitized.sh [ctest args]            AddressSanitizer + UndefinedBehaviorSanitizer
#                                                     (GCC), the whole suite, in build-asan
#   scripts/test-sanitized.sh --thread [REPEAT]       ThreadSanitizer (GCC), in build-tsan: the
#       threaded code (the model's split products and recurrence in halves, the streaming
#       predictor and its joiners, replay, the ROS node), then the halves test REPEAT times
#       (default 500) with two busy processes beside it
#
# Leak reports from Debian's non-instrumented libraries (LibTorch, rosbag's class loader,
# OpenBLAS) are suppressed by tests/sanitizers/lsan.supp; our own code's leaks are not.
# Debian's libgomp is not instrumented either: direct.cpp tells ThreadSanitizer each parallel
# region's fork and join (ParallelFor), so what runs inside the regions is checked against
# the calling thread; tests/sanitizers/tsan.supp lists what is suppressed and why.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
./scripts/fetch-assets.sh
# A sanitized build folder: $1 the folder, $2 the -fsanitize list, $3 the per-test timeout
# scale (sanitized code runs slower), $4 further compile flags.
configure() {
  cmake -S . -B "$1" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DREACHCAST_BUILD_BENCHMARKS=OFF \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g -fsanitize=$2 ${4:+$4 }-fno-omit-frame-pointer" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$2" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=$2" \
    -DREACHCAST_TIMEOUT_SCALE="$3" >/dev/null
}
if [ "${1:-}" = "--thread" ]; then
  repeat=${2:-500}
  BUILD_DIR=${BUILD_DIR:-build-tsan}
  configure "$BUILD_DIR" thread 8
  cmake --build "$BUILD_DIR" -j "$(nproc)" --target model_test realtime_test ros_test core_test reachcast reachcast-nn
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp"
  # The threaded paths on two threads (the tests set their own counts where they compare).
  export OMP_NUM_THREADS=2
  cd "$BUILD_DIR"
  ctest -j 1 --output-on-failure -R 'Model\.|Predictor\.|Replay\.|ImuJoiner\.|RosNode\.'
  # The recurrence in halves, many times, with the cores busy (a late or preempted partner).
  busy=()
  for i in 1 2; do (while :; do :; done) & busy+=($!); done
  trap 'for p in "${busy[@]}"; do kill "$p" 2>/dev/null || true; done' EXIT
  ./bin/model_test --gtest_filter='Model.ARecurrenceInHalvesGivesOneThreadsValues' --gtest_repeat="$repeat" \
    --gtest_brief=1
  echo "ThreadSanitizer: clean (the threaded tests, and the halves test $repeat times under load)"
  exit 0
fi
BUILD_DIR=${BUILD_DIR:-build-asan}
configure "$BUILD_DIR" address,undefined 4 -fno-sanitize-recover=undefined
cmake --build "$BUILD_DIR" -j "$(nproc)"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=0"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
cd "$BUILD_DIR"
# Sanitized code runs 2-5x slower: the per-test timeouts are scaled by 4 (REACHCAST_TIMEOUT_SCALE).
ctest -j "$(nproc)" --output-on-failure "$@"
