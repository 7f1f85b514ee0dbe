#!/usr/bin/env bash
# Decision latency, window closed to decision, side by side in one run: the C++ streaming
# predictor (reachcast replay, one thread) and the same model run the straightforward way
# in Python torch on the same inputs (bench/python_latency_peer.py).
#   scripts/bench-latency.sh RECORDINGS DATASET RUN [PAPER_TS]
# e.g. after `reachcast demo`: scripts/bench-latency.sh reachcast_demo/recordings
#        reachcast_demo/dataset "reachcast_demo/runs/face+imu+depth"
# PAPER_TS (optional): a paper-preset TorchScript artefact (model_bench writes one) whose
# replay latency is reported next to the paper's 8.6 ms mean / 22 ms max, with its decisions
# checked against the artefact's whole-window forward in Python (bench/artefact_agreement.py).
set -euo pipefail
cd "$(dirname "$0")/.."
rec="$1"; ds="$2"; run="$3"; paper="${4:-}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
./build/bin/reachcast replay --recordings "$rec" --model "$run" --out "$tmp/cpp" --threads 1 > /dev/null
/usr/bin/python3 bench/python_latency_peer.py "$ds" "$run" "$tmp/cpp/replay.csv" > "$tmp/py.json"
if [ -n "$paper" ]; then
  ./build/bin/reachcast replay --recordings "$rec" --model "$paper" --out "$tmp/paper" --threads 2 > /dev/null
  # The paper preset's decisions against its whole-window forward in Python torch (same rows).
  /usr/bin/python3 bench/artefact_agreement.py "$ds" "$paper" "$tmp/paper/replay.csv" > "$tmp/paper_agree.json"
fi
/usr/bin/python3 - "$tmp/cpp/replay.json" "$tmp/py.json" "$tmp/paper/replay.json" "$tmp/paper_agree.json" <<'PY'
import json, os, sys
c = json.load(open(sys.argv[1]))["latency_ms"]["total"]
p = json.load(open(sys.argv[2]))
print(f"decision latency over {c['n']} motions, ms (window's last input in to decision, one thread)")
print(f"  {'':26s} {'mean':>7s} {'SD':>7s} {'p50':>7s} {'p99':>7s} {'max':>7s}")
for name, x in (("C++ streaming predictor", c), ("Python, straightforward", p)):
    print(f"  {name:26s} {x['mean']:7.2f} {x['sd']:7.2f} {x['p50']:7.2f} {x['p99']:7.2f} {x['max']:7.2f}")
print(f"  Python / C++: mean {p['mean'] / c['mean']:.2f}x, p99 {p['p99'] / c['p99']:.2f}x; "
      f"decisions agreeing: {p['agree_with_replay']}/{p['n']}")
def work(path, label):
    w = json.load(open(path))["arrival_work_ms"]
    cam = w["face"]["p99"] + w["depth"]["p99"]
    print(f"  {label} arrival work per message, ms (p99 / max): face {w['face']['p99']:.2f} / {w['face']['max']:.2f}, "
          f"depth {w['depth']['p99']:.2f} / {w['depth']['max']:.2f}, imu {w['imu']['p99']:.2f} / {w['imu']['max']:.2f}")
    print(f"    camera frame (face + depth, p99) {cam:.1f} of its {w['camera_period']:.1f} ms period: "
          f"{'keeps up' if cam < w['camera_period'] else 'falls behind'}; imu {w['imu']['p99']:.2f} of "
          f"{w['imu_period']:.1f} ms: {'keeps up' if w['imu']['p99'] < w['imu_period'] else 'falls behind'}")
work(sys.argv[1], "C++ compact (1 thread)")
if os.path.exists(sys.argv[3]):
    q = json.load(open(sys.argv[3]))["latency_ms"]["total"]
    print(f"  paper preset (2 threads): mean {q['mean']:.1f}, SD {q['sd']:.1f}, p99 {q['p99']:.1f}, max {q['max']:.1f} "
          f"[paper: 8.6 mean, 3.6 SD, 22 max on an RTX A5000 with TensorRT]")
    work(sys.argv[3], "paper preset (2 threads)")
    a = json.load(open(sys.argv[4]))
    print(f"  paper preset against its whole-window forward (Python torch): regions {a['regions_agreeing']}/{a['n']}, "
          f"largest probability difference {a['max_abs_probability_difference']:.1e}")
PY
