"""Temporal coherence: a blob's motion chosen with what its neighbouring frames predict."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core import analyze, open_sequence  # noqa: E402
from core.coherence import opposite_prior  # noqa: E402
from core.segment import display_gray, find_blobs, moving_mask  # noqa: E402
from core.settings import EstimateSettings  # noqa: E402
from core.track import BlobMotion, Prior, track_blobs  # noqa: E402
import synth  # noqa: E402
import synth_motion as sm  # noqa: E402

BLADE = (64, 22)


def _blades(shot: sm.Shot, i: int) -> list:
    """Boolean masks of the three blades in frame i."""
    import cv2
    return [cv2.warpAffine(np.ones(BLADE[::-1], np.float32), a[:2], (sm.W, sm.H),
                           flags=cv2.INTER_LINEAR) > 0.5 for a in shot.parts[i]]


def _track(shot: sm.Shot, i: int, j: int, priors=None):
    ma, mb = moving_mask(shot.frames[i], shot.plate), moving_mask(shot.frames[j], shot.plate)
    la, ba = find_blobs(ma)
    _, bb = find_blobs(mb)
    return la, ba, track_blobs(display_gray(shot.frames[i]), la, ba,
                               display_gray(shot.frames[j]), mb, bb, priors=priors)


def _true_motion(shot: sm.Shot, i: int, j: int, point) -> tuple:
    """(angle, translation of point) of the blade whose frame-i placement covers point."""
    best = None
    for a_i, a_j in zip(shot.parts[i], shot.parts[j]):
        p = np.linalg.inv(a_i) @ np.array([point[0], point[1], 1.0])
        d = math.hypot(p[0] - (BLADE[0] - 1) / 2, p[1] - (BLADE[1] - 1) / 2)
        if best is None or d < best[0]:
            m = a_j @ np.linalg.inv(a_i)
            q = m @ np.array([point[0], point[1], 1.0])
            best = (d, math.atan2(m[1, 0], m[0, 0]), (q[0] - point[0], q[1] - point[1]))
    return best[1], best[2]


def test_every_blade_of_a_symmetric_rotor_turns_the_smallest_way(tmp_path):
    """Three identical blades turning -40 degrees a frame look alike turned by +80 (the
    neighbouring blade): every blade's field, both ways, in every frame, is the true turn."""
    shot = sm.rotor(n=6)
    synth.write_png_sequence(tmp_path / "f", shot.frames)
    seq = open_sequence(tmp_path / "f")
    cache = analyze(seq, EstimateSettings(), tmp_path / "c")
    for i in range(len(shot.frames)):
        m = cache.load(i)
        for j, fld in ((i + 1, m.forward), (i - 1, m.backward)):
            if not 0 <= j < len(shot.frames):
                continue
            truth = sm.parts_true_field(shot, i, j, BLADE)
            for b, on in enumerate(_blades(shot, i)):
                on &= m.mask
                err = np.linalg.norm(fld[on] - truth[on], axis=-1)
                assert np.median(err) < 1.5, (i, j, b, float(np.median(err)))
                assert np.percentile(err, 90) < 4.0, (i, j, b)
    # the forward field of i and the backward field of i+1 agree: a blade pixel carried to
    # i+1 and back lands where it started
    for i in range(len(shot.frames) - 1):
        m, n = cache.load(i), cache.load(i + 1)
        ys, xs = np.nonzero(m.mask)
        tx = np.rint(xs + m.forward[ys, xs, 0]).astype(int)
        ty = np.rint(ys + m.forward[ys, xs, 1]).astype(int)
        ok = (tx >= 0) & (tx < sm.W) & (ty >= 0) & (ty < sm.H)
        ok[ok] &= n.mask[ty[ok], tx[ok]]
        assert ok.mean() > 0.9
        back = n.backward[ty[ok], tx[ok]] + m.forward[ys[ok], xs[ok]]
        assert np.median(np.linalg.norm(back, axis=-1)) < 1.5, i


@pytest.mark.parametrize("turn", [-40.0, 80.0])
def test_the_prediction_decides_between_identical_blades(turn):
    """Given the neighbours' prediction of either turn (each as good as the other in the
    images), every blade takes the predicted one."""
    shot = sm.rotor(n=3)
    la, ba, _ = _track(shot, 1, 2)
    priors = {}
    for blob in ba:
        # the blade's motion about the hub by ``turn``, as a turn about its own centroid
        c = np.array(blob.centroid) - np.array((160.0, 120.0))
        r = np.array([[math.cos(math.radians(turn)), -math.sin(math.radians(turn))],
                      [math.sin(math.radians(turn)), math.cos(math.radians(turn))]])
        t = r @ c - c
        priors[blob.label] = Prior(math.radians(turn), (float(t[0]), float(t[1])))
    _, _, motions = _track(shot, 1, 2, priors)
    for m in motions:
        assert m.matched
        assert abs(math.degrees(m.angle) - turn) < 2.0, (m.label, math.degrees(m.angle))


def test_prediction_from_the_other_side():
    """Constant velocity about the hub: the backward motion's inverse map predicts the true
    forward motion of each blade (to a pixel), not its centroid running on along the chord."""
    shot = sm.rotor(n=3)
    la, ba, _ = _track(shot, 1, 2)
    back = [BlobMotion(b.label, *_true_motion(shot, 1, 0, b.centroid), b.centroid, 1.0, True)
            for b in ba]
    pri = opposite_prior(back)
    assert sorted(pri) == sorted(b.label for b in ba)
    for b in ba:
        ang, t = _true_motion(shot, 1, 2, b.centroid)
        p = pri[b.label]
        assert abs(math.degrees(p.angle - ang)) < 0.5
        assert math.hypot(p.translation[0] - t[0], p.translation[1] - t[1]) < 1.0
    # an unmatched motion predicts nothing
    assert opposite_prior([BlobMotion(1, 0.3, (5.0, 0.0), (10.0, 10.0), 0.2, False)]) == {}
