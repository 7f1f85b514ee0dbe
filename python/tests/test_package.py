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


def test_missing_paths_raise_file_not_found(study, tmp_path):
    missing = str(tmp_path / "nowhere")
    for make in (reachcast.Dataset, reachcast.Run, reachcast.read_recording, reachcast.Predictor,
                 reachcast.annotations):
        with pytest.raises(FileNotFoundError) as e:
            make(missing)
        assert e.value.filename == missing
    with pytest.raises(ValueError, match="metrics.json"):  # there, but not a run
        reachcast.Run(study["recordings"])


def test_columns_are_typed(study):
    m = reachcast.Dataset(study["dataset"]).manifest
    assert m["participant"].dtype == np.int64 and m["trial"].dtype == np.int64
    assert m["onset"].dtype == np.float64 and m["cue"].dtype == np.float64
    rows = reachcast.annotations(os.path.join(study["recordings"], "annotations.csv"))
    by_id = {f"p{r['participant']:02d}_s{r['set']}_t{r['trial']:02d}": r for r in rows}
    for _, row in m.head(5).iterrows():
        assert int(row["onset_ns"]) == by_id[row["id"]]["onset_ns"]  # exact nanoseconds
        assert row["onset"] == pytest.approx(row["onset_ns"] / 1e9, abs=1e-6)
    assert isinstance(rows[0]["participant"], int)
    p = reachcast.Run(study["run"]).predictions
    assert p["participant"].dtype == np.int64
    assert set(p["participant"]) <= {1, 2}


def test_documented_and_typed():
    import inspect
    import typing
    for obj in (reachcast.Dataset, reachcast.Run, reachcast.Predictor, reachcast.read_recording, reachcast.stream,
                reachcast.annotations, reachcast.Dataset.window, reachcast.Run.history):
        assert inspect.getdoc(obj), obj
    assert typing.get_type_hints(reachcast.Dataset.window)["return"] == typing.Optional[np.ndarray]
    assert "motion" in typing.get_type_hints(reachcast.Dataset.window)
    package = os.path.dirname(reachcast.__file__)
    assert os.path.exists(os.path.join(package, "py.typed"))
    assert os.path.exists(os.path.join(package, "_reachcast.pyi"))


def test_window_dataset_feeds_a_dataloader(study):
    torch = pytest.importorskip("torch")  # Debian's python3-torch: installed with the tests' oracles
    from torch.utils.data import DataLoader
    from reachcast.torch import WindowDataset, pad_collate
    ds = reachcast.Dataset(study["dataset"])
    train = WindowDataset(ds, modalities=("face", "imu"), split="train")
    assert len(train) == len(ds.splits["train"])
    item = train[0]
    assert item["imu"].dtype == torch.float32
    assert torch.equal(item["imu"], torch.from_numpy(np.array(ds.window(train.indices[0], "imu"))))
    batch = next(iter(DataLoader(train, batch_size=5, shuffle=False, collate_fn=pad_collate)))
    assert batch["imu"].shape[0] == 5 and batch["imu"].shape[2] == ds.feature_sizes["imu"]
    assert batch["imu_mask"].sum(1).tolist() == [int(train[k]["imu"].shape[0]) for k in range(5)]
    assert batch["label"].tolist() == [int(ds.motions[i]["label"]) for i in train.indices[:5]]
    with pytest.raises(ValueError, match="split"):
        WindowDataset(ds, split="validation")


def test_the_wheel_installs_into_a_fresh_venv(study, tmp_path):
    """The wheel the build makes, pip-installed into a new venv (numpy and pandas from Debian's
    site packages, nothing from an index): the package, its module and its metadata, outside
    the build tree."""
    wheels = os.environ.get("REACHCAST_WHEELS", "")
    found = [f for f in os.listdir(wheels) if f.endswith(".whl")] if wheels and os.path.isdir(wheels) else []
    assert len(found) == 1, f"no wheel in {wheels!r}: the build makes it (target reachcast_wheel)"
    venv = tmp_path / "venv"
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_ROOT_USER_ACTION="ignore")
    r = subprocess.run([str(venv / "bin" / "pip"), "install", "-q", os.path.join(wheels, found[0])],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    code = ("import importlib.metadata as md, os, reachcast\n"
            "print(md.version('reachcast'), reachcast.__version__, reachcast.__file__)\n"
            f"print(len(reachcast.Dataset({study['dataset']!r})))\n"
            f"print(reachcast.Predictor({os.path.join(study['run'], 'reachnet.ts.pt')!r}).window_s)\n")
    r = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, env=env,
                       cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
    version, module_version, path = r.stdout.splitlines()[0].split()
    assert version == module_version == reachcast.__version__
    assert path.startswith(str(venv))
    assert r.stdout.splitlines()[1] == "72"
    assert float(r.stdout.splitlines()[2]) == pytest.approx(0.5)
