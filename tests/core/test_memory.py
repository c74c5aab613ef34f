"""What the analysis keeps in memory: a bounded number of frames whatever the shot's length
(a 4K frame's data is hundreds of MB), observed through the real pipeline: the FrameData
(gray, labels, the tracker's planes) and decoded frames alive after each analysed frame."""

import gc
import weakref

import numpy as np
import pytest

import core.pipeline as pipeline
from core.frames_io import open_sequence
from core.progress import Progress
from core.settings import EstimateSettings
from synth import rigid_sequence, write_frames


def held_during_analysis(tmp_path, monkeypatch, n: int, holds: bool):
    """(most FrameData alive, most decoded frames alive) after any analysed frame of an
    n-frame shot of a square moving on ones."""
    s = rigid_sequence(160, 96, [(30.0 + 8.0 * k, 48.0) for k in range(n)], [0.0] * n,
                       (14.0, 14.0), seed=1)
    write_frames(tmp_path / f"shot{n}", s.frames)
    seq = open_sequence(tmp_path / f"shot{n}")
    preps, frames = [], []
    real_frame_data, real_read = pipeline.frame_data, seq.read

    def frame_data(*a, **k):
        fd = real_frame_data(*a, **k)
        preps.append(weakref.ref(fd))
        return fd

    def read(i):
        img = real_read(i)
        owner = img
        while isinstance(owner.base, np.ndarray):   # what views of it keep alive
            owner = owner.base
        frames.append(weakref.ref(owner))
        return img
    monkeypatch.setattr(pipeline, "frame_data", frame_data)
    monkeypatch.setattr(seq, "read", read)
    most = [0, 0]

    def report(stage, done, total):
        if stage == "analyze" and done:
            gc.collect()
            most[0] = max(most[0], sum(r() is not None for r in preps))
            most[1] = max(most[1], sum(r() is not None for r in frames))
    pipeline.analyze(seq, EstimateSettings(holds=holds), tmp_path / f"cache{n}",
                     progress=Progress(report))
    return tuple(most)


@pytest.mark.parametrize("holds", [True, False])
def test_analysis_keeps_three_frames_at_any_length(tmp_path, monkeypatch, holds):
    short = held_during_analysis(tmp_path, monkeypatch, 6, holds)
    long = held_during_analysis(tmp_path, monkeypatch, 14, holds)
    # on ones frame i's analysis needs frames i-1, i, i+1: nothing older stays, and no
    # decoded frame (the segmentation's input) outlives its segmentation
    assert long == short
    assert long[0] <= 3 and long[1] == 0
