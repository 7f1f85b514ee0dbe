#!/usr/bin/python3
"""Independent implementation of reachcast's ReachNet in Python torch (Debian's python3-torch).

Loads the weights that reachcast's C++ code saved (a TorchScript module, src/model/reachnet.py,
that torch.jit.load reads: parameters and buffers) into torch.nn layers and runs the same
forward pass with them:

  reachnet.py logits CONFIG.json MODEL.pt INPUT_DIR   prints the logits as JSON
  reachnet.py scripted EXPORT.pt INPUT_DIR            runs `reachcast export`'s TorchScript module
                                                      (torch.jit.load, no code of ours) and prints its logits

INPUT_DIR holds face.f32 / imu.f32 / depth.f32 (float32, C order) and shapes.json.
"""
import json
import os
import sys

import numpy as np
import torch
import torch.nn as nn


class SequenceBranch(nn.Module):
    def __init__(self, inp, hidden, heads):
        super().__init__()
        self.lstm = nn.LSTM(inp, hidden, batch_first=True, bidirectional=True)
        self.attention = nn.MultiheadAttention(2 * hidden, heads)

    def forward(self, x, lengths=None):
        if lengths is None:
            h, _ = self.lstm(x)
            t = h.transpose(0, 1)
            a, _ = self.attention(t, t, t)
            return a.mean(0)
        # Padded windows, through torch's own packed sequences and key padding mask.
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True, enforce_sorted=False)
        h, _ = nn.utils.rnn.pad_packed_sequence(self.lstm(packed)[0], batch_first=True, total_length=x.shape[1])
        pad = torch.arange(x.shape[1]).unsqueeze(0) >= lengths.unsqueeze(1)
        t = h.transpose(0, 1)
        a, _ = self.attention(t, t, t, key_padding_mask=pad)
        keep = (~pad).transpose(0, 1).unsqueeze(2).float()
        return (a * keep).sum(0) / lengths.unsqueeze(1).float()


class DepthBranch(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        c1, c2 = c["conv1"], c["conv2"]
        self.conv1 = nn.Conv2d(1, c1[0], c1[1])
        self.pool1 = nn.MaxPool2d((c1[2], c1[3]))
        self.conv2 = nn.Conv2d(c1[0], c2[0], c2[1])
        self.pool2 = nn.MaxPool2d((c2[2], c2[3]))
        h, w = c["depth_height"] // c["depth_input_pool"], c["depth_width"] // c["depth_input_pool"]
        h, w = (h - c1[1] + 1) // c1[2], (w - c1[1] + 1) // c1[3]
        h, w = (h - c2[1] + 1) // c2[2], (w - c2[1] + 1) // c2[3]
        self.fc = nn.Linear(c2[0] * h * w, c["depth_latent"])
        self.lstm = nn.LSTM(c["depth_latent"] + 1, c["depth_lstm_hidden"], batch_first=True)

    def forward(self, rows, lengths=None):
        c = self.c
        b, t = rows.shape[0], rows.shape[1]
        hw = c["depth_width"] * c["depth_height"]
        x = rows[:, :, :hw].reshape(b * t, 1, c["depth_height"], c["depth_width"])
        if c["depth_input_pool"] > 1:
            x = torch.nn.functional.avg_pool2d(x, c["depth_input_pool"])
        x = self.pool1(torch.relu(self.conv1(x)))
        x = self.pool2(torch.relu(self.conv2(x)))
        latent = torch.relu(self.fc(x.flatten(1))).reshape(b, t, -1)
        seq = torch.cat([latent, rows[:, :, hw:]], 2)
        if lengths is not None:
            seq = nn.utils.rnn.pack_padded_sequence(seq, lengths, batch_first=True, enforce_sorted=False)
        _, (h, _) = self.lstm(seq)
        return h.squeeze(0)


class ReachNet(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        mods = c["modalities"].split(",")
        self.use = mods
        if "face" in mods:
            self.face = SequenceBranch(c["face_in"], c["face_hidden"], c["face_heads"])
        if "imu" in mods:
            self.imu = SequenceBranch(c["imu_in"], c["imu_hidden"], c["imu_heads"])
        if "depth" in mods:
            self.depth = DepthBranch(c)
        width = (2 * c["face_hidden"] if "face" in mods else 0) + (2 * c["imu_hidden"] if "imu" in mods else 0) + \
                (c["depth_lstm_hidden"] if "depth" in mods else 0)
        layers = []
        for h, p in zip(c["classifier_hidden"], c["classifier_dropout"]):
            layers += [nn.Linear(width, h), nn.ReLU(), nn.Dropout(p)]
            width = h
        layers.append(nn.Linear(width, c["num_classes"]))
        self.classifier = nn.Sequential(*layers)
        self.register_buffer("imu_mean", torch.zeros(c["imu_in"] - 1))
        self.register_buffer("imu_sd", torch.ones(c["imu_in"] - 1))
        self.register_buffer("face_mean", torch.zeros(3))
        self.register_buffer("face_sd", torch.ones(3))
        self.register_buffer("depth_stats", torch.tensor([0.0, 1.0]))

    def forward(self, face, imu, depth, lengths=None):
        lengths = lengths or {}
        parts = []
        if "face" in self.use:
            k = self.c["face_in"] - 1
            xyz = face[:, :, :k]
            present = (xyz.abs().sum(2, keepdim=True) > 0).float()
            if self.c.get("face_per_frame", False):
                # Each row's landmarks centred on their mean, over their RMS distance from it.
                pts = xyz.reshape(xyz.shape[0], xyz.shape[1], k // 3, 3)
                d = pts - pts.mean(dim=2, keepdim=True)
                rms = torch.sqrt((d * d).sum(3).mean(2) + 1e-18)
                xyz = (d / rms[:, :, None, None]).reshape(xyz.shape)
            if self.c.get("face_relative", False):
                # Displacement from each window's first row with landmarks.
                first = torch.stack([w[int(torch.nonzero(p[:, 0])[0])] if p.any() else torch.zeros_like(w[0])
                                     for w, p in zip(xyz, present)]).unsqueeze(1)
                d = xyz - first
                n = (d.reshape(xyz.shape[0], xyz.shape[1], k // 3, 3) / self.face_sd).reshape(xyz.shape)
            else:
                n = ((xyz.reshape(xyz.shape[0], xyz.shape[1], k // 3, 3) - self.face_mean) / self.face_sd).reshape(xyz.shape)
            parts.append(self.face(torch.cat([n * present, face[:, :, k:]], 2), lengths.get("face")))
        if "imu" in self.use:
            k = self.c["imu_in"] - 1
            parts.append(self.imu(torch.cat([(imu[:, :, :k] - self.imu_mean) / self.imu_sd, imu[:, :, k:]], 2),
                                  lengths.get("imu")))
        if "depth" in self.use:
            hw = self.c["depth_width"] * self.c["depth_height"]
            d = depth[:, :, :hw]
            valid = (d > 0).float()
            x = (d - self.depth_stats[0]) / self.depth_stats[1] * valid
            if self.c.get("depth_relative", False):
                x = (x - x[:, :1]) * valid * valid[:, :1]
            parts.append(self.depth(torch.cat([x, depth[:, :, hw:]], 2), lengths.get("depth")))
        return self.classifier(torch.cat(parts, 1))


def load(config_path, model_path):
    c = json.load(open(config_path))
    net = ReachNet(c)
    saved = torch.jit.load(model_path)
    tensors = {k: v for k, v in saved.named_parameters()}
    tensors.update({k: v for k, v in saved.named_buffers()})
    # The saved module names each tensor by its layer path with '_' for '.' (the tensor table,
    # src/model/parameters.cpp), except the classifier's layers: hidden layer i is
    # `classifier_<i>`, the output layer `classifier_out`, where this Sequential has 3i and 3n.
    # The landmarks' normalisation as saved: [landmarks, 3] (or [3] in models saved before).
    for name in ("face_mean", "face_sd"):
        net.register_buffer(name, tensors[name].clone())
    hidden = len(c["classifier_hidden"])

    def saved_name(k):
        parts = k.split(".")
        if parts[0] == "classifier":
            j = int(parts[1])
            parts[1] = "out" if j == 3 * hidden else str(j // 3)
        return "_".join(parts)

    state = {k: tensors[saved_name(k)] for k in net.state_dict()}
    if len(state) != len(tensors):
        raise SystemExit("model.pt holds %d tensors, this network %d" % (len(tensors), len(state)))
    missing = net.load_state_dict(state, strict=True)
    net.eval()
    return net


def read_inputs(inputs):
    shapes = json.load(open(os.path.join(inputs, "shapes.json")))
    t = {}
    for name in ("face", "imu", "depth"):
        if name in shapes:
            a = np.fromfile(os.path.join(inputs, name + ".f32"), dtype="<f4").reshape(shapes[name])
            t[name] = torch.from_numpy(a)
        else:
            t[name] = torch.empty(0)
    t["lengths"] = {k: torch.tensor(v, dtype=torch.long) for k, v in shapes.get("lengths", {}).items()}
    return t


def main():
    if sys.argv[1] == "scripted":
        _, _, export_path, inputs = sys.argv
        m = torch.jit.load(export_path)
        t = read_inputs(inputs)
        with torch.no_grad():
            if t["lengths"]:
                full = {k: torch.full((t[k].shape[0],), t[k].shape[1], dtype=torch.long) if t[k].numel() else torch.empty(0)
                        for k in ("face", "imu", "depth")}
                full.update(t["lengths"])
                out = m.forward_lengths(t["face"], t["imu"], t["depth"], full["face"], full["imu"], full["depth"])
            else:
                out = m(t["face"], t["imu"], t["depth"])
        json.dump({"logits": out.tolist(), "classes": json.loads(m.reachcast_classes)}, sys.stdout)
        return
    _, cmd, config_path, model_path, inputs = sys.argv
    assert cmd == "logits"
    net = load(config_path, model_path)
    t = read_inputs(inputs)
    with torch.no_grad():
        out = net(t["face"], t["imu"], t["depth"], t["lengths"] or None)
    json.dump(out.tolist(), sys.stdout)


if __name__ == "__main__":
    main()
