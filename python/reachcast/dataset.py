"""A dataset folder (`reachcast extract` or `reachcast import`) as numpy arrays and pandas.

The windows are float32 rows in face.f32, imu.f32 and depth.f32 (little-endian, one feature
vector per row, its last value the time since onset in seconds); dataset.json lists each
motion's rows per modality (offset, counted in floats, and rows). The arrays are memory maps:
nothing is read or copied until used.
"""
from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Union

import numpy as np
import pandas as pd

MODALITIES = ("face", "imu", "depth")

#: The manifest's stamps, written as exact decimal seconds ("1700000004.443461608"): read as
#: float seconds, and as exact integer nanoseconds in the column of the same name + "_ns".
STAMP_KEYS = ("cue", "onset", "annotated_onset", "end", "window_begin", "window_end")

PathLike = Union[str, "os.PathLike[str]"]


def seconds_to_ns(text: str) -> int:
    """Exact nanoseconds of a stamp written as decimal seconds ("1700000004.443461608")."""
    sec, _, frac = str(text).partition(".")
    sign = -1 if sec.startswith("-") else 1
    return int(sec) * 1_000_000_000 + sign * int((frac + "000000000")[:9])


class Dataset:
    """A dataset folder: its manifest (dataset.json), each modality's rows as memory maps, and
    each motion's window.

    >>> ds = Dataset("demo_out/dataset")
    >>> ds.manifest.head()           # one row per motion
    >>> ds.window("p01_s1_t01", "imu")   # that motion's IMU window, [rows, features]

    Raises FileNotFoundError when the folder does not exist, ValueError when it is not a dataset.
    """

    path: str
    info: Dict[str, Any]
    classes: List[str]
    feature_sizes: Dict[str, int]
    rates_hz: Dict[str, float]
    motions: List[Dict[str, Any]]

    def __init__(self, path: PathLike) -> None:
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FileNotFoundError(2, "no such dataset folder", self.path)
        meta_path = os.path.join(self.path, "dataset.json")
        try:
            with open(meta_path) as f:
                self.info = json.load(f)
        except FileNotFoundError:
            raise ValueError(f"{meta_path}: not a dataset folder (no dataset.json; `reachcast extract` writes one)")
        if self.info.get("format") != "reachcast-dataset":
            raise ValueError(f"{meta_path}: format = {self.info.get('format')!r}: expected 'reachcast-dataset'")
        self.classes = list(self.info["classes"])
        self.feature_sizes = {k: int(v) for k, v in self.info["feature_sizes"].items()}
        self.rates_hz = {k: float(v) for k, v in self.info.get("rates_hz", {}).items()}
        self.motions = list(self.info["motions"])
        self._arrays: Dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.motions)

    def __repr__(self) -> str:
        return f"reachcast.Dataset({self.path!r}: {len(self)} motions, {len(self.participants)} participants)"

    @property
    def study(self) -> str:
        """What the recordings were ("simulated study (paper difficulty)"), "" for a lab's."""
        return str(self.info.get("study", ""))

    def array(self, modality: str) -> np.ndarray:
        """All rows of a modality, [rows, features] float32, memory-mapped (read-only)."""
        if modality not in MODALITIES:
            raise ValueError(f"{self.path}: modality = {modality!r}: expected one of {', '.join(MODALITIES)}")
        if modality not in self._arrays:
            name = self.info.get("files", {}).get(modality, f"{modality}.f32")
            path = os.path.join(self.path, name)
            width = int(self.feature_sizes[modality])
            size = os.path.getsize(path) if os.path.exists(path) else 0
            if size == 0:
                self._arrays[modality] = np.zeros((0, width), dtype="<f4")
            elif size % (4 * width):
                raise ValueError(f"{path}: size = {size} bytes: not a whole number of rows of {width} float32 values")
            else:
                self._arrays[modality] = np.memmap(path, dtype="<f4", mode="r", shape=(size // (4 * width), width))
        return self._arrays[modality]

    def window(self, motion: Union[int, str], modality: str) -> Optional[np.ndarray]:
        """One motion's window of a modality, [rows, features] (a view of the memory map);
        `motion` is its index or its id ("p01_s1_t01"). None when the modality is missing."""
        m = self.motions[self._index(motion)]
        entry = m.get(modality)
        if not entry or not entry.get("present", False):
            return None
        width = int(self.feature_sizes[modality])
        offset, rows = int(entry["offset"]), int(entry["rows"])  # the offset counts floats
        if offset % width:
            raise ValueError(f"{self.path}: motion {m['id']} {modality}: offset = {offset}: not a whole row of "
                             f"{width} values")
        begin = offset // width
        a = self.array(modality)
        if begin + rows > a.shape[0]:
            raise ValueError(f"{self.path}: motion {m['id']} {modality}: rows {begin}..{begin + rows} beyond the "
                             f"file's {a.shape[0]}")
        return a[begin:begin + rows]

    def labels(self) -> np.ndarray:
        """Each motion's class index (int64), in the manifest's order."""
        return np.array([m["label"] for m in self.motions], dtype=np.int64)

    @property
    def manifest(self) -> pd.DataFrame:
        """One row per motion: its identity (participant, set and trial as integers), label,
        split, timing (stamps as float seconds, and exact int64 nanoseconds in `<stamp>_ns`),
        and each modality's rows (offset: in floats, as dataset.json counts it)."""
        rows = []
        for m in self.motions:
            r: Dict[str, Any] = {k: v for k, v in m.items() if not isinstance(v, (dict, list))}
            for k in STAMP_KEYS:
                if isinstance(r.get(k), str) and r[k]:
                    r[k + "_ns"] = seconds_to_ns(r[k])
                    r[k] = float(r[k])
            for mod in MODALITIES:
                e = m.get(mod) or {}
                for k in ("present", "offset", "rows", "missing", "gaps"):
                    r[f"{mod}_{k}"] = e.get(k)
            rows.append(r)
        df = pd.DataFrame(rows)
        for k in STAMP_KEYS:
            if k + "_ns" in df:
                df[k + "_ns"] = df[k + "_ns"].astype("Int64")
        return df

    @property
    def participants(self) -> List[int]:
        """The participants' numbers, sorted."""
        return sorted({int(m["participant"]) for m in self.motions})

    @property
    def splits(self) -> Dict[str, List[str]]:
        """The split each motion is in (train, test), as lists of motion ids."""
        out: Dict[str, List[str]] = {}
        for m in self.motions:
            out.setdefault(m.get("split", ""), []).append(m["id"])
        return out

    @property
    def normalization(self) -> Dict[str, Any]:
        """normalization.json: the training split's means and SDs the model was fed with."""
        with open(os.path.join(self.path, self.info.get("files", {}).get("normalization", "normalization.json"))) as f:
            return json.load(f)

    def _index(self, motion: Union[int, str]) -> int:
        if isinstance(motion, str):
            for i, m in enumerate(self.motions):
                if m["id"] == motion:
                    return i
            raise ValueError(f"{self.path}: motion = {motion!r}: not in the dataset")
        if not 0 <= int(motion) < len(self.motions):
            raise ValueError(f"{self.path}: motion = {motion}: expected 0..{len(self.motions) - 1}")
        return int(motion)
