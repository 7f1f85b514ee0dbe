#!/usr/bin/env bash
# The networks' cost, C++ (LibTorch, eager and TorchScript) next to the Python torch peer on
# the same weights and inputs, in one run (this machine's speed drifts: read the ratios).
#   scripts/bench-models.sh [compact|paper|all]    (default: all; paper takes a few minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-all}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
presets=(compact paper)
[ "$which" != all ] && presets=("$which")
for p in "${presets[@]}"; do
  if [ "$p" = paper ]; then reps=10; steps=3; else reps=100; steps=20; fi
  ./build/bin/model_bench --preset "$p" --out "$tmp/$p" --reps "$reps" --train-steps "$steps" > "$tmp/$p.cpp.json"
  /usr/bin/python3 bench/python_peer.py "$tmp/$p" "$reps" "$steps" > "$tmp/$p.py.json"
  # The same peer with glibc told to keep large blocks on the heap, as reachcast does
  # (src/core/allocator.h): shows how much of the gap is the allocator, not the language.
  MALLOC_MMAP_THRESHOLD_=1073741824 MALLOC_TRIM_THRESHOLD_=1073741824 \
    /usr/bin/python3 bench/python_peer.py "$tmp/$p" "$reps" "$steps" > "$tmp/$p.pyheap.json"
  /usr/bin/python3 - "$tmp/$p.cpp.json" "$tmp/$p.py.json" "$tmp/$p.pyheap.json" <<'PY'
import json, sys
c, p, q = (json.load(open(f)) for f in sys.argv[1:4])
print(f"\npreset {c['preset']}: {c['parameters']:,} parameters; C++ LibTorch vs {p['peer']} (same weights, same inputs)")
print(f"  eager vs TorchScript logits in Python: max |gap| {p['eager_vs_torchscript_max_abs_logit_gap']:.2e}")
print(f"  {'measure':44s} {'C++':>10s} {'Python':>10s} {'Python/C++':>11s} {'Py, heap':>10s} {'ratio':>7s}")
rows = [("infer_batch1_threads1_ms", "inference, batch 1, 1 thread, ms"),
        ("torchscript_batch1_threads1_ms", "TorchScript artefact, batch 1, 1 thread, ms"),
        ("infer_batch1_threads2_ms", "inference, batch 1, 2 threads, ms"),
        ("infer_batch32_threads2_ms_per_motion", "inference, batch 32, 2 threads, ms/motion"),
        ("train_step_batch16_threads2_ms", "Adam step, batch 16, 2 threads, ms"),
        ("train_motions_per_s", "training throughput, motions/s"),
        ("peak_rss_mb", "peak memory (RSS), MB")]
for k, name in rows:
    print(f"  {name:44s} {c[k]:10.2f} {p[k]:10.2f} {p[k] / c[k]:11.2f} {q[k]:10.2f} {q[k] / c[k]:7.2f}")
print("  (Py, heap: the same Python peer with MALLOC_MMAP_THRESHOLD_/MALLOC_TRIM_THRESHOLD_ = 1 GiB)")
print(f"  floor of one decision, one thread: {c['flops_per_decision']:.3g} FLOPs at {c['machine_gflops_1thread']:.1f} "
      f"GFLOP/s (matrix multiply) = {c['floor_compute_ms']:.3f} ms; {c['weight_bytes'] / 1e6:.1f} MB of weights at "
      f"{c['machine_memory_gb_per_s']:.1f} GB/s = {c['floor_memory_ms']:.3f} ms; measured batch 1: "
      f"{c['infer_batch1_threads1_ms']:.2f} ms ({c['infer_batch1_threads1_ms'] / max(c['floor_compute_ms'], c['floor_memory_ms']):.0f}x the floor)")
print(f"  floor of the streaming decision (the per-input work done on arrival): {c['streamed_decision_flops']:.3g} FLOPs "
      f"= {c['streamed_floor_compute_ms']:.3f} ms; {c['streamed_decision_weight_bytes'] / 1e6:.1f} MB of weights = "
      f"{c['streamed_floor_memory_ms']:.3f} ms (measured: scripts/bench-latency.sh)")
PY
done
