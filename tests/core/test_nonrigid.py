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
def test_rolling_checkered_ball_is_not_taken_for_a_slide(i, j):
    # a checker whose period is the silhouette's move: where the ball faces the camera its
    # texture moves two periods, so it looks there as if it slid with its silhouette; the
    # light stays where it is while the texture turns under it
    shot = sn.rolling_ball(speed=32.0, radius=42.0, checker=True, shading=0.5)
    true = shot.true_field(i, j)[shot.seen(i, j)]
    assert np.abs(true[:, 0]).max() > 1.8 * 32.0
    _, err = _errors(shot, i, j)
    assert err.mean() <= 2.0
    assert np.percentile(err, 90) < 4.0


@pytest.mark.parametrize("checker", (False, True))
@pytest.mark.parametrize("i,j", ((0, 1), (2, 1)))
def test_sliding_ball_is_not_taken_for_a_roll(i, j, checker):
    # the same round silhouettes and textures without the turn: the rolling hypothesis is
    # tried on the round blob and must lose to the slide
    shot = sn.rolling_ball(speed=32.0, radius=42.0, checker=checker, shading=0.5, rolls=False)
    _, err = _errors(shot, i, j)
    assert err.mean() <= 1.0
    assert np.percentile(err, 90) < 2.0


def test_rolling_start_turns_the_face_twice_as_far():
    from core.coarse import RollingStart
    roll = RollingStart((100.0, 50.0), 40.0, (20.0, 0.0))
    xs = np.float32([100.0, 100.0, 140.0, 60.0, 200.0])
    ys = np.float32([50.0, 90.0, 50.0, 50.0, 50.0])
    v = roll.at(xs, ys)
    a = 20.0 / 40.0
    # the point facing the camera moves R sin(a) beyond the silhouette's move; the limb across
    # the motion moves with the silhouette; the leading and trailing limbs turn away / towards
    assert np.allclose(v[0], (20.0 + 40.0 * np.sin(a), 0.0), atol=1e-4)
    assert np.allclose(v[1], (20.0, 0.0), atol=1e-4)
    assert np.allclose(v[2], (20.0 + 40.0 * (np.cos(a) - 1.0), 0.0), atol=1e-4)
    assert np.allclose(v[3], (20.0 - 40.0 * (np.cos(a) - 1.0), 0.0), atol=1e-4)
    assert np.allclose(v[4], v[2], atol=1e-4)  # beyond the disc: its rim's motion


def test_round_silhouette_finds_the_disc_and_refuses_a_card():
    from core.coarse import round_silhouette
    mask = np.zeros((120, 160), bool)
    ys, xs = np.mgrid[0:120, 0:160]
    mask[(xs - 70) ** 2 + (ys - 60) ** 2 <= 30 ** 2] = True
    labels, blobs = find_blobs(mask)
    (cx, cy), r = round_silhouette(labels, blobs[0])
    assert abs(cx - 70) <= 1 and abs(cy - 60) <= 1 and abs(r - 30) < 1.0
    card = np.zeros_like(mask)
    card[30:90, 20:140] = True
    labels, blobs = find_blobs(card)
    assert round_silhouette(labels, blobs[0]) is None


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


def test_a_body_found_by_its_silhouette_keeps_its_own_motion():
    # rigid from frame 0 to 1 (matched), then it bends and turns down from 1 to 2 (no rigid
    # motion, found by its silhouette): frame 1's forward field is its own, not the backward
    # one mirrored (constant velocity is for a body that left or vanished)
    from core.motion import mirror_unexplained
    shot = sn.bending_sheet(poses=[(72.4, 96.3, 1.12, 0.94, 14.0), (112.4, 96.3, 1.12, 0.94, 14.0),
                                   (150.4, 118.3, 0.88, 1.06, -14.0)])
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    bwd = estimate_motion(shot.frames[1], masks[1], shot.frames[0], masks[0], EstimateSettings())
    fwd = estimate_motion(shot.frames[1], masks[1], shot.frames[2], masks[2], EstimateSettings())
    assert bwd.blobs[0].matched and not fwd.blobs[0].matched
    assert fwd.unexplained == fwd.started == [fwd.blobs[0].label]
    mirror_unexplained(fwd, bwd, find_blobs(masks[1])[0])
    on = shot.seen(1, 2) & masks[1]
    err = np.linalg.norm(fwd.field - shot.true_field(1, 2), axis=-1)[on]
    assert err.mean() < 1.0  # the mirrored backward motion is ~26 px off
