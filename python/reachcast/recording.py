"""Recordings and the streaming predictor: reachcast's C++ code (_reachcast), called from
Python. `stream` feeds a recording's messages in the order the recording holds them, as
`reachcast replay` does, so its decisions are replay's."""
from __future__ import annotations

import csv
import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from . import _reachcast

PathLike = Union[str, "os.PathLike[str]"]


def _existing(path: PathLike, what: str) -> str:
    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileNotFoundError(2, f"no such {what}", p)
    return p

IMU, MAG, PRESSURE, FACE, DEPTH = range(5)


class Predictor(_reachcast.Predictor):
    """The streaming predictor on a deployed artefact (RUN/reachnet.ts.pt).

    window_s: None decides at the window the artefact was trained on; another window is
    taken on purpose and its decisions are marked off_window. refine_s: further decisions of
    an anytime model. detect_onsets: the online onset detector (False: onsets only from
    set_onset, e.g. annotations). Add samples with add_imu / add_mag / add_pressure /
    add_face / add_depth (stamps in nanoseconds), collect decisions with poll() and flush().
    """

    def __init__(self, artefact: PathLike, window_s: Optional[float] = None, refine_s: Sequence[float] = (),
                 detect_onsets: bool = True, threads: int = 1) -> None:
        super().__init__(_existing(artefact, "artefact"), 0.0 if window_s is None else float(window_s),
                         list(refine_s), bool(detect_onsets), int(threads))


def read_recording(path: PathLike, topic_map: Optional[PathLike] = None, face: bool = True, depth: bool = True,
                   imu: bool = True) -> Dict[str, Any]:
    """A ROS 1 bag or a rosbag2 folder's streams as numpy arrays (dict): imu (stamp_ns, accel,
    gyro), mag (stamp_ns, field_t), pressure (stamp_ns, pascal), face (stamp_ns, landmarks
    [N, 468, 3] with NaN where no face was found, detected), depth (stamp_ns, depth_mm
    [N, H, W]), cues, and order_stream / order_index: every message in the recording's order."""
    return _reachcast.read_recording(_existing(path, "recording"),
                                     "" if topic_map is None else _existing(topic_map, "topic map"), face, depth, imu)


def annotations(path: PathLike) -> List[Dict[str, Any]]:
    """An annotations.csv (`reachcast simulate`, `annotate`) as a list of dicts: participant,
    set and trial as integers, cue_ns, onset_ns and end_ns as exact integers (nanoseconds)
    beside the seconds as written."""
    rows: List[Dict[str, Any]] = []
    with open(_existing(path, "annotation file")) as f:
        for r in csv.DictReader(f):
            for k in ("participant", "set", "trial"):
                if r.get(k, "").strip().isdigit():
                    r[k] = int(r[k])  # type: ignore[assignment]
            for k in ("cue", "onset", "end"):
                text = r.get(k + "_s")
                if text:
                    sec, _, frac = text.partition(".")
                    r[k + "_ns"] = int(sec) * 1_000_000_000 + int((frac + "000000000")[:9])
            rows.append(r)
    return rows


def stream(predictor: Predictor, recording: Dict[str, Any],
           onsets: Optional[Iterable[int]] = None) -> List[Dict[str, Any]]:
    """Feeds a recording (read_recording) through the predictor in the recording's order and
    returns every decision. onsets (nanoseconds): announced as the stream reaches each (the
    annotated onsets, as replay takes them); None leaves onsets to the detector. Streams the
    model does not read are not fed, as replay does not read them."""
    pending = sorted(int(t) for t in (onsets or []))
    nxt = 0
    out = []
    imu, mag, pr, face, depth = (recording[k] for k in ("imu", "mag", "pressure", "face", "depth"))
    # Per stream: its stamps and how one of its messages goes in (None: the model does not read it).
    feeds = {
        IMU: (imu["stamp_ns"], lambda t, i: predictor.add_imu(t, imu["accel"][i], imu["gyro"][i])),
        MAG: (mag["stamp_ns"], lambda t, i: predictor.add_mag(t, mag["field_t"][i])),
        PRESSURE: (pr["stamp_ns"], lambda t, i: predictor.add_pressure(t, float(pr["pascal"][i]))),
        FACE: (face["stamp_ns"], (lambda t, i: predictor.add_face(t, face["landmarks"][i] if face["detected"][i] else None))
               if predictor.reads_face else None),
        DEPTH: (depth["stamp_ns"], (lambda t, i: predictor.add_depth(t, depth["depth_mm"][i]))
                if predictor.reads_depth else None),
    }
    for s, i in zip(recording["order_stream"].tolist(), recording["order_index"].tolist()):
        stamps, add = feeds[s]
        if add is None:
            continue
        t = int(stamps[i])
        while nxt < len(pending) and pending[nxt] <= t:
            predictor.set_onset(pending[nxt])
            nxt += 1
        add(t, i)
        out.extend(predictor.poll())
    out.extend(predictor.flush())
    return out
