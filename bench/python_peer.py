#!/usr/bin/python3
"""The Python torch peer of model_bench: the same network (tests/python/reachnet.py), the
straightforward way (eval, no_grad), batch 1 and 32, compact preset; prints ms per call."""
import json
import os
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "python"))
from reachnet import ReachNet  # noqa: E402

COMPACT = {"preset": "compact", "modalities": "face,imu,depth", "num_classes": 9, "face_in": 1405, "imu_in": 11,
           "depth_width": 256, "depth_height": 188, "face_hidden": 32, "face_heads": 4, "imu_hidden": 32,
           "imu_heads": 4, "depth_input_pool": 4, "conv1": [4, 4, 2, 3], "conv2": [8, 2, 2, 2],
           "conv_dropout": 0.25, "depth_latent": 63, "depth_lstm_hidden": 64,
           "classifier_hidden": [128, 64, 32], "classifier_dropout": [0.6, 0.4, 0.2]}


def bench(batch, threads, reps):
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    net = ReachNet(COMPACT).eval()
    face, imu = torch.rand(batch, 7, 1405), torch.randn(batch, 50, 11)
    depth = torch.rand(batch, 7, 256 * 188 + 1)
    with torch.no_grad():
        for _ in range(3):
            net(face, imu, depth)
        t = time.perf_counter()
        for _ in range(reps):
            net(face, imu, depth)
    return (time.perf_counter() - t) / reps * 1e3


if __name__ == "__main__":
    print(json.dumps({"compact_batch1_threads1_ms": bench(1, 1, 200), "compact_batch32_threads2_ms": bench(32, 2, 20)}))
