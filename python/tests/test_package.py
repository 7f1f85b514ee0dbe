"""The Python package on a small simulated study made by the executables: the dataset as
memory maps, the run's records as DataFrames, and the streaming predictor deciding as
`reachcast replay` does on the same recording."""
import csv
import os
import subprocess

import numpy as np
import pytest

import reachcast

BIN = os.environ.get("REACHCAST_BIN", "")


def cli(*args):
    exe = os.path.join(BIN, "reachcast") if BIN else "reachcast"
    r = subprocess.run([exe, *args], capture_output=True, text=True)
    assert r.returncode == 0, f"reachcast {' '.join(args)}: {r.stderr[-2000:]}"
    return r.stdout


@pytest.fixture(scope="session")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    rec, ds, run, rep = (str(d / n) for n in ("recordings", "dataset", "run", "replay"))
    cli("simulate", "--participants", "2", "--sets", "1", "--out", rec, "--threads", "2")
    cli("extract", "--recordings", rec, "--out", ds, "--no-depth", "--window", "0.5s")
    cli("train", "--dataset", ds, "--out", run, "--modalities", "face,imu", "--epochs", "3", "--folds", "0",
        "--model", "network", "--threads", "2")
    cli("replay", "--recordings", rec, "--model", os.path.join(run, "reachnet.ts.pt"), "--out", rep)
    return {"recordings": rec, "dataset": ds, "run": run, "replay": rep}


def test_dataset_windows_are_memory_maps(study):
    ds = reachcast.Dataset(study["dataset"])
    m = ds.manifest
    assert len(m) == len(ds) == 72
    assert ds.participants == [1, 2]
    assert set(ds.splits) == {"train", "test"}
    imu = ds.array("imu")
    assert isinstance(imu, np.memmap) and imu.dtype == np.float32
    assert imu.shape[1] == ds.feature_sizes["imu"]
    w = ds.window(0, "imu")
    assert np.shares_memory(w, imu)  # a view, not a copy
    assert w.shape[0] == m.loc[0, "imu_rows"]
    assert w[0, -1] == pytest.approx(0.0, abs=0.02)  # the last column: time since onset
    assert ds.window(m.loc[3, "id"], "face").shape == (m.loc[3, "face_rows"], ds.feature_sizes["face"])
    assert ds.window(0, "depth") is None  # extracted without depth
    assert ds.labels().tolist() == m["label"].tolist()
    with pytest.raises(ValueError, match="modality"):
        ds.array("sound")
    with pytest.raises(ValueError, match="dataset.json"):
        reachcast.Dataset(study["recordings"])


def test_run_records_as_dataframes(study):
    run = reachcast.Run(study["run"])
    h = run.history
    assert list(h.columns) == ["epoch", "train_loss", "val_loss", "val_macro_f1", "learning_rate", "seconds"]
    assert h["epoch"].tolist() == list(range(1, len(h) + 1))
    assert run.run["epochs_run"] == len(h)
    assert run.hyperparameters["epochs"] == 3
    assert run.hyperparameters["modalities"] == "face,imu"
    assert "final" in run.histories
    p = run.predictions
    c = run.confusion
    assert c.values.sum() == len(p) == run.metrics["test"]["n"]
    assert list(c.index) == run.classes
    assert (p["true"] == p["predicted"]).mean() == pytest.approx(run.metrics["test"]["top1_accuracy"])
    assert run.deployed == "network"
    # Every fitted candidate's probabilities of the same motions: here the network alone.
    cp = run.candidate_predictions
    assert set(cp["candidate"]) == {"network"}
    assert cp.drop(columns="candidate").equals(p)
    assert run.participants is None  # the paper protocol


def test_the_artefact_loads_with_torch(study):
    torch = pytest.importorskip("torch")
    m = reachcast.Run(study["run"]).load_artefact()
    assert isinstance(m, torch.jit.ScriptModule)


def test_predictor_decides_as_replay_does(study):
    """Every motion of one recording through the Python predictor in the recording's order,
    onsets announced as replay announces the annotated ones: the same decisions as replay's."""
    run = reachcast.Run(study["run"])
    p = reachcast.Predictor(run.artefact, detect_onsets=False)
    assert p.window_s == pytest.approx(0.5)
    assert not p.off_window
    assert p.reads_face and p.reads_imu and not p.reads_depth
    motions = reachcast.annotations(os.path.join(study["recordings"], "annotations.csv"))
    bag = motions[0]["bag"]
    mine = [m for m in motions if m["bag"] == bag]
    rec = reachcast.read_recording(os.path.join(study["recordings"], bag), depth=False)
    assert rec["imu"]["accel"].shape == (len(rec["imu"]["stamp_ns"]), 3)
    assert rec["face"]["landmarks"].shape[1:] == (468, 3)
    assert len(rec["order_stream"]) == sum(len(rec[k]["stamp_ns"]) for k in ("imu", "mag", "pressure", "face", "depth"))
    decisions = reachcast.stream(p, rec, onsets=[m["onset_ns"] for m in mine])
    assert len(decisions) == len(mine)
    with open(os.path.join(study["replay"], "replay.csv")) as f:
        replayed = {r["motion_id"]: r for r in csv.DictReader(f)}
    by_onset = {d["onset_ns"]: d for d in decisions}
    classes = p.classes
    for m in mine:
        mid = f"p{int(m['participant']):02d}_s{m['set']}_t{int(m['trial']):02d}"
        r = replayed[mid]
        d = by_onset[m["onset_ns"]]
        assert d["region"] == r["predicted"], mid
        for k, c in enumerate(classes):
            assert d["probabilities"][k] == pytest.approx(float(r["p_" + c]), abs=2e-6), (mid, c)
    # A window other than the artefact's only on purpose, and then marked.
    assert reachcast.Predictor(run.artefact, window_s=0.4).off_window
    with pytest.raises(ValueError, match="accel"):
        p.add_imu(0, [1.0, 2.0], [0.0, 0.0, 0.0])


def test_the_example_script_draws_and_streams(study, tmp_path):
    script = os.path.join(os.path.dirname(__file__), "..", "examples", "analyse_run.py")
    r = subprocess.run(["/usr/bin/python3", script, "--dataset", study["dataset"], "--run", study["run"],
                        "--recordings", study["recordings"], "--out", str(tmp_path)],
                       capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "learning_curve.png").stat().st_size > 1000
    assert (tmp_path / "confusion.png").stat().st_size > 1000
    assert "decisions at 0.50 s" in r.stdout
