#!/usr/bin/python3
"""Do the streaming predictor's decisions equal the whole-window path? An independent check
in Python torch.

  artefact_agreement.py DATASET ARTEFACT REPLAY_CSV [WINDOW_S]

For every motion that `reachcast replay --onset annotated` decided, takes the same window
rows from the dataset (the offline extraction of the same recordings: the predictor builds
exactly these rows, a test checks it), runs the TorchScript artefact's forward (the whole
window at once, as Python's torch.jit.load runs it, no reachcast code) and compares: the
region, and the largest difference of the nine probabilities. Prints one JSON object."""
import csv
import json
import os
import sys

import numpy as np
import torch


def main():
    ds, artefact, replay_csv = sys.argv[1:4]
    window = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5
    torch.set_num_threads(2)
    info = json.load(open(os.path.join(ds, "dataset.json")))
    rates = info.get("rates_hz", {"camera": 15.0, "imu": 100.0})
    n_cam = max(1, int(window * rates["camera"] + 1e-9))
    n_imu = max(1, int(window * rates["imu"] + 1e-9))
    sizes = info["feature_sizes"]
    files = {k: np.memmap(os.path.join(ds, k + ".f32"), dtype="<f4", mode="r") for k in ("face", "imu", "depth")}
    motions = {m["id"]: m for m in info["motions"]}
    net = torch.jit.load(artefact)
    net.eval()
    classes = json.loads(net.reachcast_classes)
    rows = [r for r in csv.DictReader(open(replay_csv)) if r["decided"] == "1"]
    agree, worst, n = 0, 0.0, 0

    def window_rows(m, k, n_rows):
        ref = m[k]
        return np.array(files[k][ref["offset"]:ref["offset"] + n_rows * sizes[k]]).reshape(n_rows, sizes[k])

    with torch.no_grad():
        for b in range(0, len(rows), 16):
            batch = rows[b:b + 16]
            ms = [motions[r["motion_id"]] for r in batch]
            face = torch.from_numpy(np.stack([window_rows(m, "face", n_cam) for m in ms]))
            imu = torch.from_numpy(np.stack([window_rows(m, "imu", n_imu) for m in ms]))
            depth = torch.from_numpy(np.stack([window_rows(m, "depth", n_cam) for m in ms]))
            p = torch.softmax(net(face, imu, depth), 1).numpy()
            for r, q in zip(batch, p):
                replay = np.array([float(r["p_" + c]) for c in classes])
                worst = max(worst, float(np.abs(replay - q).max()))
                agree += classes[int(q.argmax())] == r["predicted"]
                n += 1
    print(json.dumps({"n": n, "regions_agreeing": agree, "max_abs_probability_difference": worst}))


if __name__ == "__main__":
    main()
