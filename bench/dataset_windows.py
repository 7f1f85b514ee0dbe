"""The window rows of a reachcast dataset (DATASET/dataset.json and its .f32 files) for the
benchmark peers: the rows the streaming predictor builds for the same motions."""
import json
import os

import numpy as np


class DatasetWindows:
    def __init__(self, ds, window_s):
        info = json.load(open(os.path.join(ds, "dataset.json")))
        rates = info.get("rates_hz", {"camera": 15.0, "imu": 100.0})
        self.rows = {"face": max(1, int(window_s * rates["camera"] + 1e-9)),
                     "imu": max(1, int(window_s * rates["imu"] + 1e-9))}
        self.rows["depth"] = self.rows["face"]
        self.sizes = info["feature_sizes"]
        self.files = {k: np.memmap(os.path.join(ds, k + ".f32"), dtype="<f4", mode="r") for k in ("face", "imu", "depth")}
        self.motions = {m["id"]: m for m in info["motions"]}

    def rows_of(self, motion_id, modality):
        """[T, F] float32: the window's first T rows of one modality."""
        ref = self.motions[motion_id][modality]
        n, f = self.rows[modality], self.sizes[modality]
        return np.array(self.files[modality][ref["offset"]:ref["offset"] + n * f]).reshape(n, f)
