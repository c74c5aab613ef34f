"""Each estimate of a shot's analysis is made once (core.pipeline.analyze through core.motion's
three stages, the real estimator counted, not replaced), and the staged estimate is the same as
the one-call estimate_motion."""

from __future__ import annotations

import hashlib
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import core.pipeline as pipeline  # noqa: E402
from core.frames_io import open_sequence  # noqa: E402
from core.motion import (estimate_motion, explain_pair, finish_pair, frame_data,  # noqa: E402
                         track_pair)
from core.segment import moving_mask  # noqa: E402
from core.settings import EstimateSettings  # noqa: E402
import synth_motion as sm  # noqa: E402
from synth import write_frames  # noqa: E402


def _frame(fd) -> str:
    """A frame's identity: the digest of its gray (each frame of the shot differs)."""
    return hashlib.sha1(np.ascontiguousarray(fd.gray).tobytes()).hexdigest()


@pytest.mark.parametrize("holds", [True, False])
def test_each_pair_is_tracked_once_per_priors_and_flowed_once(tmp_path, monkeypatch, holds):
    # the crossing cards merge into one blob in frames 2-7: their pairs are re-estimated with
    # the motions carried from the neighbouring pairs, so every stage is exercised
    shot = sm.crossing_pair()
    write_frames(tmp_path / "f", shot.frames, dtype="uint16")
    write_frames(tmp_path / "p", [shot.plate], prefix="plate", dtype="uint16")
    est = EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png"), holds=holds)
    tracks, explains, flows = [], [], []

    def counted_track(*args, **kw):
        t = track_pair(*args, **kw)
        priors = kw.get("priors")
        tracks.append((_frame(t.a), _frame(t.b),
                       repr(sorted(priors.items())) if priors else None))
        return t

    def counted_explain(t, carry=()):
        explains.append((_frame(t.a), _frame(t.b), t.key(), tuple(repr(m) for m in carry)))
        return explain_pair(t, carry)

    def counted_finish(e):
        flows.append((_frame(e.tracked.a), _frame(e.tracked.b)))
        return finish_pair(e)

    monkeypatch.setattr(pipeline, "track_pair", counted_track)
    monkeypatch.setattr(pipeline, "explain_pair", counted_explain)
    monkeypatch.setattr(pipeline, "finish_pair", counted_finish)
    cache = pipeline.analyze(open_sequence(tmp_path / "f"), est, tmp_path / "cache")
    n = len(shot.frames)
    assert cache.complete(n)
    assert len(set(tracks)) == len(tracks)          # no tracking repeated
    assert len(set(explains)) == len(explains)      # nor an explanation
    assert any(e[3] for e in explains)              # carried motions were tried
    # every directed pair i -> i+-1 flowed, each once: 2 (n - 1) flows in all
    assert len(flows) == len(set(flows)) == 2 * (n - 1)


def test_staged_estimate_equals_estimate_motion():
    shot = sm.crossing_pair()
    est = EstimateSettings()
    masks = [moving_mask(f, shot.plate, 0.05) for f in shot.frames]
    for i, j in ((3, 4), (4, 3)):
        one = estimate_motion(shot.frames[i], masks[i], shot.frames[j], masks[j], est)
        pa, pb = (frame_data(shot.frames[k], masks[k]) for k in (i, j))
        t = track_pair(shot.frames[i], masks[i], shot.frames[j], masks[j], est,
                       prep_a=pa, prep_b=pb)
        e = explain_pair(t)
        staged = finish_pair(e)
        np.testing.assert_array_equal(staged.field, one.field)
        assert staged.unexplained == one.unexplained and staged.partial == one.partial
        assert [repr(m) for m in staged.rigid] == [repr(m) for m in one.rigid]
        with pytest.raises(Exception):
            finish_pair(e)                          # the flow's start is used up
