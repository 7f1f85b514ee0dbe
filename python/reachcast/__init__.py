"""reachcast from Python: datasets, runs and the streaming predictor.

    import reachcast
    ds = reachcast.Dataset("demo_out/dataset")        # windows as numpy memory maps
    run = reachcast.Run("demo_out/runs/face+imu+depth")  # metrics, predictions, history
    p = reachcast.Predictor(run.artefact)             # the C++ streaming predictor
    rec = reachcast.read_recording("demo_out/recordings/p01_s1.bag")
    decisions = reachcast.stream(p, rec, onsets=...)  # as `reachcast replay` decides

The predictor and the recording reader are reachcast's C++ code (the module _reachcast,
pybind11); the readers of datasets and runs are plain Python over the files the commands
write (docs/python.md).
"""
from ._reachcast import __version__, git_revision
from .dataset import Dataset
from .recording import Predictor, read_recording, stream, annotations
from .run import Run

__all__ = ["Dataset", "Run", "Predictor", "read_recording", "stream", "annotations", "__version__", "git_revision"]
