#!/usr/bin/env bash
# Model inference and training throughput, C++ (LibTorch) and the Python torch peer, side by
# side in one run (this machine's speed drifts: compare the ratio, not across runs).
set -euo pipefail
cd "$(dirname "$0")/.."
./build/bin/model_bench --benchmark_counters_tabular=true
/usr/bin/python3 bench/python_peer.py
