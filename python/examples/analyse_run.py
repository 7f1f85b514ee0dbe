#!/usr/bin/python3
"""A dataset and a run from Python: the learning curve and the confusion matrix with
matplotlib, then a recording through the streaming predictor.

    /usr/bin/python3 analyse_run.py --dataset demo_out/dataset --run demo_out/runs/face+imu+depth \\
        --recordings demo_out/recordings --out figures/

(PYTHONPATH=build/python in a build tree; the Debian package installs the module for python3.)
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import reachcast  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--run", required=True)
    ap.add_argument("--recordings", help="folder of recordings and annotations.csv: one is replayed")
    ap.add_argument("--out", default=".")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)

    ds = reachcast.Dataset(a.dataset)
    m = ds.manifest
    print(f"{ds}: {m['split'].value_counts().to_dict()}, classes {ds.classes}")
    run = reachcast.Run(a.run)
    print(f"{run}: test top-1 {run.metrics['test']['top1_accuracy']:.3f}, macro-F1 {run.metrics['test']['macro_f1']:.3f}")

    h = run.history
    if h is not None:
        fig, (l, r) = plt.subplots(1, 2, figsize=(10, 4))
        l.plot(h["epoch"], h["train_loss"], label="training")
        l.plot(h["epoch"], h["val_loss"], label="validation")
        l.set_xlabel("epoch"), l.set_ylabel("cross-entropy"), l.legend()
        r.plot(h["epoch"], h["val_macro_f1"], label="validation")
        r.set_xlabel("epoch"), r.set_ylabel("macro-F1"), r.set_ylim(0, 1)
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, "learning_curve.png"))
        print(f"wrote {os.path.join(a.out, 'learning_curve.png')} ({len(h)} epochs)")

    c = run.confusion
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(c.values, cmap="Blues")
    ax.set_xticks(range(len(c.columns)), c.columns), ax.set_yticks(range(len(c.index)), c.index)
    ax.set_xlabel("predicted"), ax.set_ylabel("true")
    for i in range(c.shape[0]):
        for j in range(c.shape[1]):
            ax.text(j, i, int(c.values[i, j]), ha="center", va="center")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "confusion.png"))
    print(f"wrote {os.path.join(a.out, 'confusion.png')}")

    if a.recordings:
        motions = reachcast.annotations(os.path.join(a.recordings, "annotations.csv"))
        bag = motions[0]["bag"]
        p = reachcast.Predictor(run.artefact, detect_onsets=False)
        rec = reachcast.read_recording(os.path.join(a.recordings, bag), face=p.reads_face, depth=p.reads_depth)
        decisions = reachcast.stream(p, rec, onsets=[r["onset_ns"] for r in motions if r["bag"] == bag])
        truth = {r["onset_ns"]: r["target"] for r in motions if r["bag"] == bag}
        right = sum(d["region"] == truth.get(d["onset_ns"]) for d in decisions if d["refinement"] == 0)
        print(f"{bag}: {len(decisions)} decisions at {p.window_s:.2f} s after onset, {right} right; "
              f"median latency {sorted(d['total_ms'] for d in decisions)[len(decisions) // 2]:.2f} ms")


if __name__ == "__main__":
    main()
