#!/usr/bin/python3
"""The straightforward Python torch peer of the streaming predictor's decision latency.

  python_latency_peer.py DATASET RUN REPLAY_CSV [WINDOW_S]

For every motion that `reachcast replay` decided, takes the same window rows from the dataset
(the offline extraction: the predictor builds exactly these rows, a test checks it), turns
them into tensors and runs the run's model the straightforward way (the Python
reimplementation tests/python/reachnet.py with the run's weights, eval, no_grad, one
thread), timing conversion + inference per motion. Prints one JSON object: the latency
summary (ms) and how many decisions agree with the replay's."""
import csv
import json
import os
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "python"))
sys.path.insert(0, os.path.dirname(__file__))
import reachnet  # noqa: E402
from dataset_windows import DatasetWindows  # noqa: E402


def main():
    ds, run, replay_csv = sys.argv[1:4]
    window = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5
    torch.set_num_threads(1)
    windows = DatasetWindows(ds, window)
    cfg = json.load(open(os.path.join(run, "run.json")))["model"]
    cfg_path = os.path.join(run, "_peer_config.json")
    json.dump(cfg, open(cfg_path, "w"))
    net = reachnet.load(cfg_path, os.path.join(run, "model.pt"))
    classes = json.load(open(os.path.join(run, "run.json")))["classes"]
    times, agree, n = [], 0, 0
    rows = [r for r in csv.DictReader(open(replay_csv)) if r["decided"] == "1"]
    with torch.no_grad():
        for r in rows:
            t0 = time.perf_counter()
            face, imu, depth = (torch.from_numpy(windows.rows_of(r["motion_id"], k)[None]) for k in ("face", "imu", "depth"))
            p = torch.softmax(net(face, imu, depth), 1)[0]
            times.append((time.perf_counter() - t0) * 1e3)
            n += 1
            agree += classes[int(p.argmax())] == r["predicted"]
    t = np.array(times)
    print(json.dumps({"n": n, "agree_with_replay": agree, "mean": t.mean(), "sd": t.std(ddof=1), "p50": np.quantile(t, 0.5),
                      "p99": np.quantile(t, 0.99), "max": t.max()}))


if __name__ == "__main__":
    main()
