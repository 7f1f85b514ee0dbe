#!/usr/bin/env bash
# Decision latency, window closed to decision, side by side in one run.
#
#   scripts/bench-latency.sh [--load N] [--rate R] [--threads "1 2"] [--kinds "RUN ..."]
#                            [--paper-kinds "RUN ..."] [--rounds R] RECORDINGS DATASET RUN [PAPER_TS]
#
# Always: the C++ streaming predictor (reachcast replay, one thread, as fast as possible) and
# the same model run the straightforward way in Python torch on the same inputs
# (bench/python_latency_peer.py), with each stream's arrival work against its period.
# PAPER_TS (optional): a paper-preset TorchScript artefact; its replay latency is reported next
# to the paper's 8.6 ms mean / 22 ms max, with its decisions checked against the artefact's
# whole-window forward in Python (bench/artefact_agreement.py). Without PAPER_TS, --load makes
# one with random weights (build/bin/model_bench --preset paper: they cost what trained ones do).
# --load N: the paper preset replayed quiet and then with N busy processes beside it (a robot
# computer also runs perception, planning and ROS), for each thread count of --threads, paced
# by the recording's stamps at --rate R (default 2) as the paper measured it ("recorded data
# replayed with its timestamps"), every replay with the deciding threads' default scheduling
# (real-time where permitted: run as root or with an rtprio limit to measure that; the table
# says what each got).
# --kinds / --paper-kinds: other deployed kinds of the same study (runs or artefacts deployed as
# trees or blend: `reachcast train --model trees|blend`, compact and --preset paper), each
# replayed on the same recordings in the same run as RUN (compact, one thread) or PAPER_TS
# (paper, two threads), in a table of every kind's decision latency and its p99 against the
# network's of its preset (docs/model.md, "The deployed model": within 1.2x), over --rounds R
# (default 3) interleaved replays, their decisions pooled.
# e.g. after `reachcast demo`: scripts/bench-latency.sh --load 2 demo_out/recordings
#        demo_out/dataset "demo_out/runs/face+imu+depth"
set -euo pipefail
cd "$(dirname "$0")/.."
load=0; rate=2; thread_counts="1 2"; kinds=""; paper_kinds=""; rounds=3
while [ $# -gt 0 ]; do
  case "$1" in
    --load) load="$2"; shift 2 ;;
    --rate) rate="$2"; shift 2 ;;
    --threads) thread_counts="$2"; shift 2 ;;
    --kinds) kinds="$2"; shift 2 ;;
    --paper-kinds) paper_kinds="$2"; shift 2 ;;
    --rounds) rounds="$2"; shift 2 ;;
    --) shift; break ;;
    -*) echo "bench-latency.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
if [ $# -lt 3 ]; then
  echo "usage: scripts/bench-latency.sh [--load N] [--rate R] [--threads \"1 2\"] [--kinds \"RUN ...\"] [--paper-kinds \"RUN ...\"] RECORDINGS DATASET RUN [PAPER_TS]" >&2
  exit 2
fi
case "$load" in ''|*[!0-9]*) echo "bench-latency.sh: --load takes a count of busy processes, not '$load'" >&2; exit 2 ;; esac
rec="$1"; ds="$2"; run="$3"; paper="${4:-}"
tmp="$(mktemp -d)"
busy=()
stop_busy() { for p in "${busy[@]}"; do kill "$p" 2>/dev/null || true; done; busy=(); }
trap 'stop_busy; rm -rf "$tmp"' EXIT
if [ -z "$paper" ] && [ "$load" -gt 0 ]; then
  ./build/bin/model_bench --preset paper --out "$tmp/paper_model" --reps 1 --train-steps 1 > /dev/null
  paper="$tmp/paper_model/reachnet.ts.pt"
fi
./build/bin/reachcast replay --recordings "$rec" --model "$run" --out "$tmp/cpp" --threads 1 > /dev/null
/usr/bin/python3 bench/python_latency_peer.py "$ds" "$run" "$tmp/cpp/replay.csv" > "$tmp/py.json"
if [ -n "$paper" ]; then
  ./build/bin/reachcast replay --recordings "$rec" --model "$paper" --out "$tmp/paper" --threads 2 > /dev/null
  # The paper preset's decisions against its whole-window forward in Python torch (same rows).
  /usr/bin/python3 bench/artefact_agreement.py "$ds" "$paper" "$tmp/paper/replay.csv" > "$tmp/paper_agree.json"
fi
# The other deployed kinds, each beside its preset's network (compact: one thread, paper: two),
# in --rounds interleaved rounds (a p99 of one replay is its motions' second-slowest or so).
kind_runs=()
if [ -n "$paper_kinds" ] && [ -z "$paper" ]; then
  echo "bench-latency.sh: --paper-kinds needs PAPER_TS (the paper preset's network) to compare with" >&2
  exit 2
fi
if [ -n "$kinds$paper_kinds" ]; then
  for ((r = 1; r <= rounds; r++)); do
    i=0
    for k in "$run" $kinds; do
      i=$((i + 1))
      ./build/bin/reachcast replay --recordings "$rec" --model "$k" --out "$tmp/kind_${r}_$i" --threads 1 > /dev/null
      kind_runs+=("compact:$i:$tmp/kind_${r}_$i/replay.json")
    done
    if [ -n "$paper_kinds" ]; then
      for k in "$paper" $paper_kinds; do
        i=$((i + 1))
        ./build/bin/reachcast replay --recordings "$rec" --model "$k" --out "$tmp/kind_${r}_$i" --threads 2 > /dev/null
        kind_runs+=("paper:$i:$tmp/kind_${r}_$i/replay.json")
      done
    fi
  done
fi
printf '%s\n' "${kind_runs[@]}" > "$tmp/kinds.txt"
# Quiet, then with `load` busy processes, per thread count: one replay each, paced.
loaded_runs=()
if [ "$load" -gt 0 ]; then
  for t in $thread_counts; do
    for n in 0 "$load"; do
      for ((i = 0; i < n; i++)); do (while :; do :; done) & busy+=($!); done
      ./build/bin/reachcast replay --recordings "$rec" --model "$paper" --out "$tmp/load_${t}_${n}" --threads "$t" \
        --realtime --rate "$rate" > /dev/null
      stop_busy
      loaded_runs+=("$t:$n:$tmp/load_${t}_${n}/replay.json")
    done
  done
fi
/usr/bin/python3 - "$tmp/cpp/replay.json" "$tmp/py.json" "$tmp/paper/replay.json" "$tmp/paper_agree.json" "$rate" "$tmp/kinds.txt" "${loaded_runs[@]}" <<'PY'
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
kinds = [line.strip().split(":", 2) for line in open(sys.argv[6]) if line.strip()]
if kinds:
    import statistics
    by = {}
    for preset, i, path in kinds:
        j = json.load(open(path))
        j["_path"] = path
        by.setdefault((preset, int(i)), []).append(j)
    rounds = max(len(v) for v in by.values())
    print(f"decision latency by deployed kind, ms (the same recordings, {rounds} interleaved rounds of replays, "
          "every round's decisions pooled; p99 against the network's of its preset)")
    print(f"  {'preset':8s} {'kind':8s} {'n':>5s} {'mean':>7s} {'p50':>7s} {'p99':>7s} {'max':>7s} {'p99 / network':>14s}  artefact")
    import csv
    def pooled(js):
        t = []
        for j in js:
            with open(os.path.join(os.path.dirname(j["_path"]), "replay.csv")) as f:
                t += [float(r["total_ms"]) for r in csv.DictReader(f) if r["decided"] == "1"]
        t.sort()
        q = lambda p: t[min(len(t) - 1, int(p * (len(t) - 1) + 0.5))]
        return {"n": len(t), "mean": sum(t) / len(t), "p50": q(0.5), "p99": q(0.99), "max": t[-1]}
    first = {}
    for (preset, i), js in sorted(by.items(), key=lambda kv: kv[0][1]):
        first.setdefault(preset, js)
        x, ref = pooled(js), pooled(first[preset])
        kind = js[0].get("deployed", "network")
        ratio = f"{x['p99'] / ref['p99']:.2f}x" if js is not first[preset] else ("" if kind == "network" else "(not a network)")
        print(f"  {preset:8s} {kind:8s} {x['n']:5d} {x['mean']:7.3f} {x['p50']:7.3f} {x['p99']:7.3f} {x['max']:7.3f} "
              f"{ratio:>14s}  {js[0]['model']}")
runs = {}
for spec in sys.argv[7:]:
    t, n, path = spec.split(":", 2)
    runs[(int(t), int(n))] = json.load(open(path))
if runs:
    print(f"paper preset under load, paced replay at {sys.argv[5]}x the recording's timing, ms "
          "(quiet, then with the busy processes; the same run)")
    print(f"  {'threads':>7s} {'busy':>4s} {'mean':>7s} {'p99':>7s} {'max':>7s} {'CPU p99':>8s}  loaded p99 / quiet p99   scheduling")
    for (t, n), j in sorted(runs.items()):
        x = j["latency_ms"]["total"]
        cpu = j["latency_ms"]["deciding_thread_cpu"]
        ratio = ""
        if n > 0 and (t, 0) in runs:
            ratio = f"{x['p99'] / runs[(t, 0)]['latency_ms']['total']['p99']:.2f}x"
        print(f"  {j.get('threads', t):7d} {n:4d} {x['mean']:7.2f} {x['p99']:7.2f} {x['max']:7.2f} {cpu['p99']:8.2f}  "
              f"{ratio:>22s}   {j.get('scheduling', '')}")
PY
