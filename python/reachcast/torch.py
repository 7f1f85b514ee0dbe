"""A reachcast dataset for PyTorch: `WindowDataset` hands each motion's windows to a
DataLoader, `pad_collate` pads a batch's windows to their longest (with a mask), as the
networks take them.

    from torch.utils.data import DataLoader
    from reachcast.torch import WindowDataset, pad_collate
    train = WindowDataset("demo_out/dataset", modalities=("face", "imu"), split="train")
    for batch in DataLoader(train, batch_size=16, shuffle=True, collate_fn=pad_collate):
        batch["imu"], batch["imu_mask"], batch["label"]

Needs Debian's python3-torch (`import torch`); the rest of the package does not.
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np
import torch
from torch.utils.data import Dataset as _TorchDataset

from .dataset import MODALITIES, Dataset, PathLike


class WindowDataset(_TorchDataset):
    """Each motion of a reachcast dataset (optionally one split's) as a dict of float32
    tensors, one [rows, features] window per modality (a modality a motion lacks: zero rows),
    its class index under "label" and its id under "id".

    dataset: a Dataset or its folder; modalities: which windows (default: those the dataset
    holds); split: "train" or "test" (None: every motion).
    """

    def __init__(self, dataset: Union[Dataset, PathLike], modalities: Optional[Sequence[str]] = None,
                 split: Optional[str] = None) -> None:
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        present = [m for m in MODALITIES if int(self.dataset.feature_sizes.get(m, 0)) > 0]
        self.modalities = list(modalities) if modalities is not None else present
        for m in self.modalities:
            if m not in MODALITIES:
                raise ValueError(f"{self.dataset.path}: modality = {m!r}: expected one of {', '.join(MODALITIES)}")
        if split is not None and split not in self.dataset.splits:
            raise ValueError(f"{self.dataset.path}: split = {split!r}: expected one of "
                             f"{', '.join(sorted(self.dataset.splits))}")
        self.indices = [i for i, m in enumerate(self.dataset.motions) if split is None or m.get("split") == split]

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, k: int) -> Dict[str, Any]:
        i = self.indices[k]
        motion = self.dataset.motions[i]
        item: Dict[str, Any] = {"id": motion["id"], "label": torch.tensor(int(motion["label"]), dtype=torch.int64)}
        for m in self.modalities:
            w = self.dataset.window(i, m)
            width = int(self.dataset.feature_sizes[m])
            item[m] = torch.from_numpy(np.array(w, dtype=np.float32)) if w is not None else torch.zeros((0, width))
        return item


def pad_collate(items: List[Dict[str, Any]]) -> Dict[str, Any]:
    """A batch of WindowDataset items: each modality [batch, longest rows, features] padded with
    zeros, with `<modality>_mask` [batch, rows] (True where a row is real), `label` [batch] and
    `id` (a list)."""
    out: Dict[str, Any] = {"id": [it["id"] for it in items], "label": torch.stack([it["label"] for it in items])}
    for m in (k for k in items[0] if k not in ("id", "label")):
        rows = max(int(it[m].shape[0]) for it in items)
        width = int(items[0][m].shape[1])
        batch = torch.zeros((len(items), rows, width), dtype=torch.float32)
        mask = torch.zeros((len(items), rows), dtype=torch.bool)
        for b, it in enumerate(items):
            n = int(it[m].shape[0])
            batch[b, :n] = it[m]
            mask[b, :n] = True
        out[m] = batch
        out[m + "_mask"] = mask
    return out
