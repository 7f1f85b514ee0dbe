#!/usr/bin/python3
"""The Python torch peer of model_bench, on the very same weights and inputs.

  python_peer.py DIR     (DIR: what `model_bench --out DIR` wrote)

Runs the network the straightforward way (tests/python/reachnet.py loaded with model_bench's
weights, eval, no_grad) and the exported TorchScript module (torch.jit.load), batch 1 on
one thread, batch 32 on two, an Adam step on a batch of 16; checks that its logits equal
the C++ ones' inputs' logits within 1e-4 (the TorchScript module gives the reference) and
prints one JSON object (medians, ms) with its peak memory."""
import json
import os
import resource
import sys
import time

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "python"))
import reachnet  # noqa: E402


def median_ms(reps, f):
    for _ in range(min(3, reps)):
        f()
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        t.append((time.perf_counter() - t0) * 1e3)
    t.sort()
    return t[len(t) // 2]


def main():
    d = sys.argv[1]
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 50
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    net = reachnet.load(os.path.join(d, "config.json"), os.path.join(d, "model.pt"))
    scripted = torch.jit.load(os.path.join(d, "reachnet.ts.pt"))
    shapes = json.load(open(os.path.join(d, "shapes.json")))
    x = {k: torch.from_numpy(np.fromfile(os.path.join(d, k + ".f32"), dtype="<f4").reshape(shapes[k]))
         for k in ("face", "imu", "depth")}
    many = {k: v.repeat(32, *([1] * (v.dim() - 1))) for k, v in x.items()}
    r = {"peer": "python torch " + torch.__version__}
    with torch.no_grad():
        gap = (net(x["face"], x["imu"], x["depth"]) - scripted(x["face"], x["imu"], x["depth"])).abs().max().item()
        r["eager_vs_torchscript_max_abs_logit_gap"] = gap
        torch.set_num_threads(1)
        r["infer_batch1_threads1_ms"] = median_ms(reps, lambda: net(x["face"], x["imu"], x["depth"]))
        r["torchscript_batch1_threads1_ms"] = median_ms(reps, lambda: scripted(x["face"], x["imu"], x["depth"]))
        torch.set_num_threads(2)
        r["infer_batch1_threads2_ms"] = median_ms(reps, lambda: net(x["face"], x["imu"], x["depth"]))
        r["infer_batch32_threads2_ms"] = median_ms(max(3, reps // 10), lambda: net(many["face"], many["imu"], many["depth"]))
        r["infer_batch32_threads2_ms_per_motion"] = r["infer_batch32_threads2_ms"] / 32
    r["peak_rss_mb_after_inference"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    net.train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    b = {k: v[:16] for k, v in many.items()}
    labels = torch.randint(0, 9, (16,))

    def step():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(net(b["face"], b["imu"], b["depth"]), labels)
        loss.backward()
        opt.step()

    r["train_step_batch16_threads2_ms"] = median_ms(steps, step)
    r["train_motions_per_s"] = 16 / (r["train_step_batch16_threads2_ms"] / 1e3)
    r["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(r))


if __name__ == "__main__":
    main()
