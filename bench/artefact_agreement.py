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

sys.path.insert(0, os.path.dirname(__file__))
from dataset_windows import DatasetWindows  # noqa: E402


def main():
    ds, artefact, replay_csv = sys.argv[1:4]
    window = float(sys.argv[4]) if len(sys.argv) > 4 else 0.5
    torch.set_num_threads(2)
    windows = DatasetWindows(ds, window)
    net = torch.jit.load(artefact)
    net.eval()
    classes = json.loads(net.reachcast_classes)
    rows = [r for r in csv.DictReader(open(replay_csv)) if r["decided"] == "1"]
    agree, worst, n = 0, 0.0, 0

    with torch.no_grad():
        for b in range(0, len(rows), 16):
            batch = rows[b:b + 16]
            ids = [r["motion_id"] for r in batch]
            face, imu, depth = (torch.from_numpy(np.stack([windows.rows_of(i, k) for i in ids]))
                                for k in ("face", "imu", "depth"))
            p = torch.softmax(net(face, imu, depth), 1).numpy()
            for r, q in zip(batch, p):
                replay = np.array([float(r["p_" + c]) for c in classes])
                worst = max(worst, float(np.abs(replay - q).max()))
                agree += classes[int(q.argmax())] == r["predicted"]
                n += 1
    print(json.dumps({"n": n, "regions_agreeing": agree, "max_abs_probability_difference": worst}))


if __name__ == "__main__":
    main()
