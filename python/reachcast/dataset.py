"""A dataset folder (`reachcast extract` or `reachcast import`) as numpy arrays and pandas.

The windows are float32 rows in face.f32, imu.f32 and depth.f32 (little-endian, one feature
vector per row, its last value the time since onset in seconds); dataset.json lists each
motion's rows per modality (offset, counted in floats, and rows). The arrays are memory maps: nothing is read or
copied until used.
"""
import json
import os

import numpy as np
import pandas as pd

MODALITIES = ("face", "imu", "depth")


class Dataset:
    def __init__(self, path):
        self.path = os.fspath(path)
        meta_path = os.path.join(self.path, "dataset.json")
        try:
            with open(meta_path) as f:
                self.info = json.load(f)
        except FileNotFoundError:
            raise ValueError(f"{meta_path}: not a dataset folder (no dataset.json; `reachcast extract` writes one)")
        if self.info.get("format") != "reachcast-dataset":
            raise ValueError(f"{meta_path}: format = {self.info.get('format')!r}: expected 'reachcast-dataset'")
        self.classes = list(self.info["classes"])
        self.feature_sizes = dict(self.info["feature_sizes"])
        self.rates_hz = dict(self.info.get("rates_hz", {}))
        self.motions = list(self.info["motions"])
        self._arrays = {}

    def __len__(self):
        return len(self.motions)

    def __repr__(self):
        return f"reachcast.Dataset({self.path!r}: {len(self)} motions, {len(self.participants)} participants)"

    def array(self, modality):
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

    def window(self, motion, modality):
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

    def labels(self):
        return np.array([m["label"] for m in self.motions], dtype=np.int64)

    @property
    def manifest(self):
        """One row per motion: its identity, label, split, timing, and each modality's rows
        (offset: in floats, as dataset.json counts it)."""
        rows = []
        for m in self.motions:
            r = {k: v for k, v in m.items() if not isinstance(v, (dict, list))}
            for mod in MODALITIES:
                e = m.get(mod) or {}
                for k in ("present", "offset", "rows", "missing", "gaps"):
                    r[f"{mod}_{k}"] = e.get(k)
            rows.append(r)
        return pd.DataFrame(rows)

    @property
    def participants(self):
        return sorted({int(m["participant"]) for m in self.motions})

    @property
    def splits(self):
        """The split each motion is in (train, test), as lists of motion ids."""
        out = {}
        for m in self.motions:
            out.setdefault(m.get("split", ""), []).append(m["id"])
        return out

    @property
    def normalization(self):
        with open(os.path.join(self.path, self.info.get("files", {}).get("normalization", "normalization.json"))) as f:
            return json.load(f)

    def _index(self, motion):
        if isinstance(motion, str):
            for i, m in enumerate(self.motions):
                if m["id"] == motion:
                    return i
            raise ValueError(f"{self.path}: motion = {motion!r}: not in the dataset")
        if not 0 <= int(motion) < len(self.motions):
            raise ValueError(f"{self.path}: motion = {motion}: expected 0..{len(self.motions) - 1}")
        return int(motion)
