#!/usr/bin/env bash
# Fuzzes every reader of outside data with clang's libFuzzer under AddressSanitizer and
# UndefinedBehaviorSanitizer: builds the targets of tests/fuzz into build-fuzz (clang-14) and
# runs each for SECONDS (default 60), two at a time, from a working corpus seeded with
# tests/fuzz/corpus/<target> (and MediaPipe's two models for tflite). Every crash, hang or
# out-of-memory input is written into tests/fuzz/corpus/<target>/ (crash-*, timeout-*,
# oom-*), where the FuzzCorpus CTest replays it on every build: fix it, keep the file.
#   scripts/fuzz.sh [SECONDS] [TARGET ...]     scripts/fuzz.sh --seeds (rewrite the seeds)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--seeds" ]; then
  ./scripts/build.sh
  rm -f tests/fuzz/corpus/*/seed-*
  ./build/bin/fuzz_seeds tests/fuzz/corpus
  exit 0
fi
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(recording cdr ros1_payload tflite annotations topic_map dataset import depth_png run_manifest)
./scripts/install-deps.sh
./scripts/fetch-assets.sh
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
for p in clang-14 libclang-rt-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || $SUDO apt-get install -y -q --no-install-recommends "$p"
done
BUILD_DIR=${BUILD_DIR:-build-fuzz}
san="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_FLAGS="$san -fsanitize=fuzzer-no-link" -DCMAKE_EXE_LINKER_FLAGS="$san" \
  -DREACHCAST_FUZZ=ON -DREACHCAST_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)" --target $(printf 'fuzz_%s ' "${targets[@]}")
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=0:handle_abort=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
results="$BUILD_DIR/fuzz-results.txt"
: > "$results"
run_one() {
  local t=$1 work="$BUILD_DIR/corpus/$1" log="$BUILD_DIR/fuzz-$1.log"
  mkdir -p "$work" "tests/fuzz/corpus/$t"
  local seeds=("tests/fuzz/corpus/$t")
  [ "$t" = tflite ] && seeds+=(third_party/mediapipe/models)
  # -rss_limit_mb: no input may need more than 2 GiB; -timeout: none may take more than 10 s.
  "$BUILD_DIR/bin/fuzz_$t" "$work" "${seeds[@]}" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
    -malloc_limit_mb=2048 -print_final_stats=1 -artifact_prefix="tests/fuzz/corpus/$t/" >"$log" 2>&1 || true
  local execs found
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  found=$(grep -c -E '^==[0-9]+==ERROR|^SUMMARY: |deadly signal|Test unit written to' "$log" || true)
  echo "$t: ${execs:-0} executions in ${seconds} s, $( [ "$found" = 0 ] && echo "no finding" || echo "FINDINGS (see $log)" )" | tee -a "$results"
}
i=0
for t in "${targets[@]}"; do
  run_one "$t" &
  i=$((i + 1))
  if [ $((i % 2)) -eq 0 ]; then wait; fi
done
wait
echo "--- $results"
cat "$results"
! grep -q FINDINGS "$results"
