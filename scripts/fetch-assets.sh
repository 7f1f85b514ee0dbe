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
echo "[fetch-assets] @mediapipe/face_mesh present, assets verified"
