"""Bodies no rigid motion explains (cloth, a walker, a rolling ball): the flow starts from where
the silhouette went, so it follows moves far larger than it finds from zero."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core.coarse import silhouette_shift  # noqa: E402
from core.motion import estimate_motion  # noqa: E402
from core.segment import find_blobs, moving_mask  # noqa: E402
from core.settings import EstimateSettings  # noqa: E402
import synth_nonrigid as sn  # noqa: E402

PAIRS = ((0, 1), (1, 0), (1, 2), (2, 1))


def _errors(shot, i: int, j: int):
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    pm = estimate_motion(shot.frames[i], masks[i], shot.frames[j], masks[j], EstimateSettings())
    on = shot.seen(i, j) & masks[i]
    assert on.sum() > 0.5 * shot.masks[i].sum()
    err = np.linalg.norm(pm.field - shot.true_field(i, j), axis=-1)[on]
    return pm, err


@pytest.mark.parametrize("i,j", PAIRS)
def test_bending_sheet_is_followed_over_a_large_move(i, j):
    shot = sn.bending_sheet()
    true = np.linalg.norm(shot.true_field(i, j), axis=-1)[shot.masks[i]]
    assert true.mean() > 30.0  # a large move, and the sheet bends and stretches
    pm, err = _errors(shot, i, j)
    assert not pm.blobs[0].matched  # no rigid motion fits it
    assert err.mean() < 3.0
    assert np.percentile(err, 90) < 8.0


def test_silhouette_shift_finds_a_deformed_blob():
    shot = sn.bending_sheet()
    ma, mb = (moving_mask(f, shot.plate) for f in shot.frames[:2])
    labels, blobs = find_blobs(ma)
    s = silhouette_shift(labels, blobs[0], mb)
    true = shot.true_field(0, 1)[shot.masks[0]].mean(axis=0)
    assert s is not None and s.score > 0.7
    assert np.hypot(*(np.array(s.translation) - true)) < 4.0


def test_silhouette_shift_without_b_is_none():
    shot = sn.bending_sheet()
    ma = moving_mask(shot.frames[0], shot.plate)
    labels, blobs = find_blobs(ma)
    assert silhouette_shift(labels, blobs[0], np.zeros_like(ma)) is None


@pytest.mark.parametrize("i,j", PAIRS)
def test_rolling_ball_is_followed_inside_its_silhouette(i, j):
    shot = sn.rolling_ball()
    true = shot.true_field(i, j)[shot.seen(i, j)]
    speed = abs(shot.centres[j][0] - shot.centres[i][0])
    assert speed >= 30.0  # the silhouette moves >= 30 px/frame ...
    assert np.abs(true[:, 0]).max() > 1.7 * speed  # ... and its middle about twice as far
    _, err = _errors(shot, i, j)
    assert err.mean() <= 2.0
    assert np.percentile(err, 90) < 4.0


@pytest.mark.parametrize("i,j", PAIRS)
def test_walker_is_followed(i, j):
    shot = sn.walker()
    true = np.linalg.norm(shot.true_field(i, j), axis=-1)[shot.masks[i]]
    assert true.mean() >= 28.0
    pm, err = _errors(shot, i, j)
    assert not pm.blobs[0].matched or pm.blobs[0].score < 0.65  # barely a rigid body
    assert err.mean() < 3.5


def test_texture_start_follows_the_rolling_texture():
    shot = sn.rolling_ball()
    from core.coarse import texture_start
    from core.segment import display_gray
    ma, mb = (moving_mask(f, shot.plate) for f in shot.frames[:2])
    labels, blobs = find_blobs(ma)
    s = silhouette_shift(labels, blobs[0], mb)
    start = texture_start(display_gray(shot.frames[0]), display_gray(shot.frames[1]), labels,
                          blobs[0], mb, s.translation)
    assert start is not None and start.matches >= 30
    seen = shot.seen(0, 1)
    ys, xs = np.nonzero(seen)
    err = np.linalg.norm(start.at(xs.astype(np.float32), ys.astype(np.float32))
                         - shot.true_field(0, 1)[ys, xs], axis=-1)
    assert err.mean() < 3.0  # the silhouette's shift alone is ~20 px off on average
