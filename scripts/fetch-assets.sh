#!/usr/bin/env bash
# Installs MediaPipe's npm package @mediapipe/face_mesh (Apache-2.0) into
# third_party/mediapipe/node_modules, exactly as pinned by package-lock.json (npm checks the
# tarball's integrity hash), then checks the asset file reachcast reads by its SHA-256.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=third_party/mediapipe
data=$dir/node_modules/@mediapipe/face_mesh/face_mesh_solution_packed_assets.data
want=dbe5905c582c0462cdaea17e7e6ecea92edaa8cccc515c5e2e7291f2cbb5fb99
have() { [ -f "$data" ] && [ "$(sha256sum "$data" | cut -d' ' -f1)" = "$want" ]; }
if ! have; then
  command -v npm >/dev/null || { echo "fetch-assets: npm not found; run scripts/install-deps.sh" >&2; exit 1; }
  echo "[fetch-assets] npm ci in $dir"
  npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error
fi
if ! have; then
  echo "fetch-assets: $data does not have the expected SHA-256 $want" >&2
  exit 1
fi
# The face detector and the face landmark model, out of the packed assets at the byte ranges
# the package's loader lists, each checked by its SHA-256.
models=$dir/models
mkdir -p "$models"
loader=$dir/node_modules/@mediapipe/face_mesh/face_mesh_solution_packed_assets_loader.js
extract() {  # NAME SHA256
  local name="$1" sum="$2" range start end
  if [ -f "$models/$name" ] && [ "$(sha256sum "$models/$name" | cut -d' ' -f1)" = "$sum" ]; then return; fi
  range=$(grep -o "\"filename\": *\"[^\"]*/$name\", *\"start\": *[0-9]*, *\"end\": *[0-9]*" "$loader" | grep -o '[0-9]*, *"end": *[0-9]*$' | tr -dc '0-9 ')
  start=$(echo "$range" | awk '{print $1}'); end=$(echo "$range" | awk '{print $2}')
  [ -n "$start" ] && [ -n "$end" ] || { echo "fetch-assets: $name is not listed in $loader" >&2; exit 1; }
  dd if="$data" of="$models/$name.partial" bs=64K iflag=skip_bytes,count_bytes skip="$start" count=$((end - start)) status=none
  if [ "$(sha256sum "$models/$name.partial" | cut -d' ' -f1)" != "$sum" ]; then
    echo "fetch-assets: $name does not have the expected SHA-256 $sum" >&2; rm -f "$models/$name.partial"; exit 1
  fi
  mv "$models/$name.partial" "$models/$name"
}
extract face_detection_short_range.tflite 3bc182eb9f33925d9e58b5c8d59308a760f4adea8f282370e428c51212c26633
extract face_landmark.tflite c603fa6149219a3e9487dc9abd7a0c24474c77263273d24868378cdf40aa26d1
echo "[fetch-assets] @mediapipe/face_mesh present, assets and face models verified"
# The tests' independent MCAP/CDR oracle: Foxglove's readers and writers (tests/mcap_oracle),
# exactly as pinned by its package-lock.json.
oracle=tests/mcap_oracle
if ! [ -f "$oracle/node_modules/@mcap/core/package.json" ] || ! [ -f "$oracle/node_modules/@foxglove/rosmsg2-serialization/package.json" ] ||
   ! [ -f "$oracle/node_modules/@foxglove/wasm-zstd/package.json" ]; then
  echo "[fetch-assets] npm ci in $oracle"
  npm ci --prefix "$oracle" --no-audit --no-fund --loglevel=error
fi
echo "[fetch-assets] MCAP oracle (@mcap/core, @foxglove/rosmsg2-serialization) present"
# The report's browser test: Playwright's client for Debian's Chromium (tests/report_browser;
# no browser of its own is downloaded), exactly as pinned by its package-lock.json.
browser=tests/report_browser
if ! [ -f "$browser/node_modules/playwright-core/package.json" ]; then
  echo "[fetch-assets] npm ci in $browser"
  PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --prefix "$browser" --no-audit --no-fund --loglevel=error
fi
echo "[fetch-assets] report browser driver (playwright-core) present"
