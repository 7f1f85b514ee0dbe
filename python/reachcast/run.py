"""A run folder (`reachcast train`; each model's folder of `compare` and `demo`) as pandas."""
from __future__ import annotations

import glob
import json
import os
from typing import Any, Dict, List, Optional, Union

import numpy as np
import pandas as pd

PathLike = Union[str, "os.PathLike[str]"]


class Run:
    """A run folder: its records (metrics.json, run.json) as dicts, its tables (history,
    predictions, folds, the left-out people) as DataFrames, and its deployed artefact.

    >>> run = Run("demo_out/runs/face+imu+depth")
    >>> run.metrics["test"]["top1_accuracy"], run.deployed
    >>> run.history.plot(x="epoch", y=["train_loss", "val_loss"])

    Raises FileNotFoundError when the folder does not exist, ValueError when it is not a run.
    """

    path: str
    run: Dict[str, Any]

    def __init__(self, path: PathLike) -> None:
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(2, "no such run folder", self.path)
        self._metrics = self._json("metrics.json")
        if self._metrics is None:
            raise ValueError(f"{self.path}: not a run folder (no metrics.json; `reachcast train` writes one)")
        self.run = self._json("run.json") or {}  # absent for leave-one-participant-out runs

    def __repr__(self) -> str:
        return f"reachcast.Run({self.path!r}: deployed {self.deployed})"

    @property
    def metrics(self) -> Dict[str, Any]:
        """metrics.json: the test split's and the cross-validation's figures, what was deployed."""
        return self._metrics

    @property
    def deployed(self) -> Any:
        """What the run deployed: "network", "trees" or "blend" (run.json), or the choice's
        record (metrics.json's `deployed`: its kind, validation scores and reason)."""
        return self.run.get("deployed", self._metrics.get("deployed"))

    @property
    def classes(self) -> List[str]:
        """The class names in the model's order (TL, TC, ... BR)."""
        return list(self.run.get("classes", [c["name"] for c in self._metrics.get("test", {}).get("classes", [])]))

    @property
    def hyperparameters(self) -> Dict[str, Any]:
        """The run's settings as run.json records them (preset, modalities, epochs, seed, ...)."""
        return dict(self.run.get("hyperparameters", self._metrics.get("hyperparameters", {})))

    @property
    def history(self) -> Optional[pd.DataFrame]:
        """The deployed network's fit, one row per epoch (epoch, train_loss, val_loss,
        val_macro_f1, learning_rate, seconds)."""
        return self._csv("history.csv")

    @property
    def histories(self) -> Dict[str, pd.DataFrame]:
        """Every fit's history (the folds', the recipe search's), by fit name."""
        return {os.path.splitext(os.path.basename(p))[0]: pd.read_csv(p)
                for p in sorted(glob.glob(os.path.join(self.path, "history", "*.csv")))}

    @property
    def predictions(self) -> Optional[pd.DataFrame]:
        """The deployed model's predictions, with the class probabilities: of the test split,
        or (leave one participant out) of every left-out person's motions."""
        return self._csv("predictions.csv")

    @property
    def candidate_predictions(self) -> Optional[pd.DataFrame]:
        """The same for every candidate the run fitted (column `candidate`: network, trees,
        blend)."""
        return self._csv("candidate_predictions.csv")

    @property
    def participants(self) -> Optional[pd.DataFrame]:
        """Leave one participant out: the left-out people's metrics and what each deployed
        (lopo.csv); None for the paper protocol."""
        return self._csv("lopo.csv")

    @property
    def cv_folds(self) -> Optional[pd.DataFrame]:
        """The deployed model's cross-validation folds (cv_folds.csv): each fold's metrics and
        what it deployed (column `deployed`; where the run chose on these folds, the choice the
        other folds made). None without cross-validation."""
        return self._csv("cv_folds.csv")

    @property
    def confusion(self) -> Optional[pd.DataFrame]:
        """The test split's confusion matrix: rows true, columns predicted."""
        c = self._metrics.get("test", {}).get("confusion_counts")
        if c is None:
            return None
        names = self.classes or [str(i) for i in range(len(c))]
        return pd.DataFrame(np.array(c, dtype=np.int64), index=pd.Index(names, name="true"),
                            columns=pd.Index(names, name="predicted"))

    @property
    def artefact(self) -> str:
        """The deployed artefact (reachnet.ts.pt): reachcast.Predictor runs it; torch.jit.load
        loads it (a network's TorchScript module)."""
        return os.path.join(self.path, self.run.get("torchscript", "reachnet.ts.pt"))

    def load_artefact(self) -> Any:
        """The artefact as a TorchScript module (Debian's python3-torch's torch.jit.load)."""
        import torch  # Debian's python3-torch, only when asked
        return torch.jit.load(self.artefact, map_location="cpu")

    def _json(self, name: str) -> Optional[Dict[str, Any]]:
        p = os.path.join(self.path, name)
        if not os.path.exists(p):
            return None
        with open(p) as f:
            return json.load(f)

    def _csv(self, name: str) -> Optional[pd.DataFrame]:
        p = os.path.join(self.path, name)
        if not os.path.exists(p):
            return None
        df = pd.read_csv(p)
        # Participants as integers where they are numbers (an imported study's names stay text).
        if "participant" in df and df["participant"].dtype == object:
            numbers = pd.to_numeric(df["participant"].astype(str).str.lstrip("p"), errors="coerce")
            if numbers.notna().all():
                df["participant"] = numbers.astype(np.int64)
        return df
