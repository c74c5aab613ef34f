"""Segmentation worked out in boxes around its candidate pixels: the same masks as the same
rules worked out over the whole frame."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import core.boxes as boxes
import core.segment as seg
from core.colour import srgb_to_linear
from core.segment import auto_threshold, moving_mask

H, W = 240, 360


def _scene(sigma: float, seed: int):
    """A textured backdrop (display values) with, over it, dark cards 12-20 levels of 255 off
    the backdrop (found by growth), bright objects, a soft shadow and a patch of bounce light,
    several of them cut by the frame's edge; display noise ``sigma``. (plate, frame) linear."""
    rng = np.random.default_rng(seed)
    t = cv2.resize(rng.random((H // 12, W // 12)).astype(np.float32), (W, H),
                   interpolation=cv2.INTER_CUBIC)
    t = (t - t.min()) / (t.max() - t.min())
    bg = (0.12 + 0.05 * t)[..., None] * np.float32([1.0, 1.05, 1.1])
    shown = bg.copy()
    for k in range(14):
        h, w = rng.integers(12, 40, 2)
        y, x = rng.integers(-8, H - 8), rng.integers(-8, W - 8)
        sl = (slice(max(y, 0), y + h), slice(max(x, 0), x + w))
        if k % 3 == 0:
            shown[sl] = rng.uniform(0.5, 0.9, 3)                  # a bright object
        else:
            shown[sl] = bg[sl].mean(axis=(0, 1)) + rng.uniform(12, 20) / 255.0   # a dark card
    lin = srgb_to_linear(np.clip(shown, 0, 1).astype(np.float32))
    lin[150:200, 20:120] *= 0.7      # a soft shadow
    lin[10:60, 250:330] *= 1.3       # bounce light
    from core.colour import linear_to_srgb
    d = linear_to_srgb(lin) + rng.normal(0.0, sigma, lin.shape).astype(np.float32)
    return srgb_to_linear(bg.astype(np.float32)), srgb_to_linear(np.clip(d, 0, 1))


def _whole_frame(where, margin):
    h, w = where.shape
    return [((slice(0, h), slice(0, w)), None)] if where.any() else []


def test_cluster_boxes_cover_each_pixel_and_its_neighbourhood():
    rng = np.random.default_rng(4)
    where = np.zeros((H, W), bool)
    for _ in range(30):
        y, x = rng.integers(0, H), rng.integers(0, W)
        where[y:y + rng.integers(1, 9), x:x + rng.integers(1, 9)] = True
    margin = 3
    found = boxes.cluster_boxes(where, margin)
    assert 1 < len(found) <= boxes.MAX_BOXES
    owner = np.zeros((H, W), np.int32)
    for k, (box, sel) in enumerate(found, 1):
        assert sel is not None and sel.shape == where[box].shape
        assert not (owner[box][sel] > 0).any()       # a pixel in one box only
        owner[box][sel] = k
    ys, xs = np.nonzero(where)
    assert (owner[ys, xs] > 0).all()
    for y, x in zip(ys, xs):
        (by, bx), _ = found[owner[y, x] - 1]
        # its neighbourhood lies in its box (cut to the frame)
        assert by.start <= max(y - margin, 0) and min(y + margin + 1, H) <= by.stop
        assert bx.start <= max(x - margin, 0) and min(x + margin + 1, W) <= bx.stop
    assert boxes.cluster_boxes(np.zeros((H, W), bool), margin) == []


@pytest.mark.parametrize("sigma,seed", [(0.002, 1), (0.004, 2), (0.006, 3)])
def test_masks_in_boxes_equal_the_whole_frame_rules(sigma, seed, monkeypatch):
    plate, frame = _scene(sigma, seed)
    thr = auto_threshold(sigma)
    fast = moving_mask(frame, plate, thr, noise=sigma)
    # the scene asks for growth in several boxes
    diff = seg._difference(frame, plate)
    raw, grown = seg._hysteresis(diff, thr, sigma, frame, plate)
    assert grown.sum() > 500
    assert len(boxes.cluster_boxes(grown, seg.GROW_MEAN // 2)) > 2
    assert len(boxes.cluster_boxes(fast, 3 * seg.RIM_STEPS)) > 2
    with monkeypatch.context() as mp:
        mp.setattr(seg, "cluster_boxes", _whole_frame)
        whole = moving_mask(frame, plate, thr, noise=sigma)
    assert np.array_equal(fast, whole)
    with monkeypatch.context() as mp:
        mp.setattr(boxes, "MAX_BOXES", 1)              # too many clusters: one box round them all
        assert np.array_equal(moving_mask(frame, plate, thr, noise=sigma), whole)
    # the scene inside a larger static frame: what follows the hysteresis is worked out on
    # the bounding box of what passed it; the same over the whole frame
    pad = 30
    bplate = np.pad(plate, ((pad, pad), (pad, pad), (0, 0)), mode="reflect")
    big = bplate.copy()
    big[pad:-pad, pad:-pad] = frame
    fast = moving_mask(big, bplate, thr, noise=sigma)
    with monkeypatch.context() as mp:
        mp.setattr(seg, "cluster_boxes", _whole_frame)
        diff = seg._difference(big, bplate)
        raw, grown = seg._hysteresis(diff, thr, sigma, big, bplate)
        assert cv2.boundingRect(raw)[2] + 2 * (seg.RIM_STEPS + 3) < big.shape[1]   # not all of it
        ref = seg._clean(raw, grown, diff, big, bplate, thr, 64, sigma, None, None, (0, 0))
    assert ref.sum() > 1000
    assert np.array_equal(fast, ref)


def test_shadows_in_boxes_equal_the_whole_frame_rules(monkeypatch):
    """Objects each casting a shadow on a textured plate, some cut by the frame's edge: the
    shadow split worked out in boxes is the one worked out over the whole frame."""
    import core.shadow as shadow
    rng = np.random.default_rng(7)
    t = cv2.resize(rng.random((H // 6, W // 6)).astype(np.float32), (W, H),
                   interpolation=cv2.INTER_CUBIC)
    plate = (0.2 + 0.3 * t)[..., None] * np.float32([1.0, 0.9, 0.8])
    frame = plate.copy()
    moving = np.zeros((H, W), bool)
    for k in range(8):
        h, w = rng.integers(15, 35, 2)
        y, x = rng.integers(-5, H - 20), rng.integers(-5, W - 40)
        obj = (slice(max(y, 0), y + h), slice(max(x, 0), x + w))
        cast = (slice(max(y + 6, 0), y + h + 10), slice(max(x + w, 0), x + w + 18))
        frame[cast] *= rng.uniform(0.4, 0.7)
        frame[obj] = rng.uniform(0.1, 0.9, 3)
        moving[obj] = moving[cast] = True
    frame = (frame + rng.normal(0, 0.002, frame.shape)).astype(np.float32)
    fast = shadow.separate_shadows(frame, plate, moving, 64)
    assert fast[1].sum() > 1000 and fast[0].sum() > 1000       # shadows and objects found
    assert len(boxes.cluster_boxes(moving, shadow.WINDOW)) > 2
    with monkeypatch.context() as mp:
        mp.setattr(shadow, "cluster_boxes", _whole_frame)
        whole = shadow.separate_shadows(frame, plate, moving, 64)
    for a, b in zip(fast, whole):
        assert np.array_equal(a, b)
    # the window tests themselves at every pixel of the mask (no grow-back to cover an edge)
    monkeypatch.setattr(shadow, "GROW", 0)
    fast = shadow.shadow_mask(frame, plate, moving, min_area=1)
    monkeypatch.setattr(shadow, "cluster_boxes", _whole_frame)
    assert np.array_equal(fast, shadow.shadow_mask(frame, plate, moving, min_area=1))
