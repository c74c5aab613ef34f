"""Segmentation: threshold on display gray, speck removal, blobs and their orientation."""

from __future__ import annotations

import math
import os
import sys

import cv2
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core.colour import srgb_to_linear  # noqa: E402
from core.errors import LocusError  # noqa: E402
from core.segment import display_gray, find_blobs, moving_mask  # noqa: E402
import synth_motion as sm  # noqa: E402


def _grey(h: int, w: int, v: float) -> np.ndarray:
    return np.full((h, w, 3), v, np.float32)


def _patch_frame(delta: float, base: float = 0.40):
    """Plate of sRGB gray `base`; frame with a 40x30 patch brighter by `delta` (sRGB), linear."""
    plate = _grey(120, 160, base)
    frame = plate.copy()
    frame[40:70, 50:90] = base + delta
    return srgb_to_linear(frame), srgb_to_linear(plate)


def test_display_gray_is_srgb_luma():
    lin = srgb_to_linear(np.float32([[[0.2, 0.5, 0.8]]]))
    expect = 0.2126 * 0.2 + 0.7152 * 0.5 + 0.0722 * 0.8
    assert display_gray(lin)[0, 0] == pytest.approx(expect, abs=1e-5)


@pytest.mark.parametrize("delta", [0.075, -0.075])
def test_difference_just_below_threshold_is_not_moving(delta):
    frame, plate = _patch_frame(delta)
    assert not moving_mask(frame, plate).any()


@pytest.mark.parametrize("delta", [0.082, -0.082])
def test_difference_just_above_threshold_is_moving(delta):
    frame, plate = _patch_frame(delta)
    m = moving_mask(frame, plate)
    assert m[40:70, 50:90].all()
    assert m.sum() == 40 * 30


def test_threshold_is_a_parameter():
    frame, plate = _patch_frame(0.075)
    assert moving_mask(frame, plate, threshold=0.07).sum() == 40 * 30
    frame, plate = _patch_frame(0.082)
    assert not moving_mask(frame, plate, threshold=0.09).any()


def test_threshold_on_display_not_linear_values():
    # in the darks a 0.1 sRGB step is a tiny linear step (~0.01): still moving
    frame, plate = _patch_frame(0.10, base=0.05)
    lin_diff = float(frame[50, 60, 0] - plate[50, 60, 0])
    assert lin_diff < 0.078
    assert moving_mask(frame, plate).sum() == 40 * 30


def test_colour_change_at_equal_brightness_is_moving():
    # the paper thresholds the gray version of the colour *difference* image: a patch of another
    # colour with the same luma as the plate (|gray difference| = 0) is still found
    plate = _grey(120, 160, 0.5)
    frame = plate.copy()
    rgb = np.float32([0.5 + 0.3, 0.5 - 0.3 * 0.2126 / 0.7152, 0.5])  # same luma as 0.5 gray
    frame[40:70, 50:90] = rgb
    frame, plate = srgb_to_linear(frame), srgb_to_linear(plate)
    assert abs(float(display_gray(frame)[50, 60] - display_gray(plate)[50, 60])) < 1e-3
    assert moving_mask(frame, plate).sum() == 40 * 30


def test_specks_and_small_regions_removed():
    plate = _grey(120, 160, 0.3)
    frame = plate.copy()
    frame[10, 10] = 0.9                      # single-pixel speck
    frame[20:22, 100:140] = 0.9              # a 2-px wire, 80 px: a thin object, kept
    frame[40:42, 10:20] = 0.9                # a 2 x 10 px dash: a speck, not a line
    frame[60:66, 20:26] = 0.9                # 6x6 = 36 px: smaller than min_area 64
    frame[60:100, 90:130] = 0.9              # a real 40x40 region
    frame, plate = srgb_to_linear(frame), srgb_to_linear(plate)
    m = moving_mask(frame, plate)
    assert m[60:100, 90:130].all() and m[20:22, 100:140].all()
    assert m.sum() == 1600 + 80
    m16 = moving_mask(frame, plate, min_area=16)
    assert m16[60:66, 20:26].all() and not m16[40:42, 10:20].any()
    assert m16.sum() == 1600 + 80 + 36


def _stripes(h: int, w: int, shift: int = 0) -> np.ndarray:
    """sRGB gray backdrop of sharp-edged vertical bars (4 px dark, 3 px light) plus a smooth
    horizontal ramp, moved right by ``shift`` px; linear."""
    x = np.arange(w)[None, :] - shift
    bars = np.where((x % 7) < 4, 0.25, 0.75) + 0.1 * np.sin(np.arange(h)[:, None] / 9.0)
    return srgb_to_linear(np.repeat(bars[..., None], 3, axis=2).astype(np.float32))


@pytest.mark.parametrize("deg", [0.0, 17.0, 45.0, 80.0])
def test_thin_wire_over_a_textured_backdrop_is_in_the_mask(deg):
    """A 2-px wire (thinner than the 3x3 open that removes specks) across sharp-edged texture:
    every pixel it covers fully is moving, at any angle; nothing else is."""
    h, w = 120, 160
    plate = _stripes(h, w)
    cover = np.zeros((h * 4, w * 4), np.uint8)       # drawn at 4x, area-averaged: anti-aliased
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    p0 = (int(4 * (80 - 55 * c)), int(4 * (60 - 55 * s)))
    p1 = (int(4 * (80 + 55 * c)), int(4 * (60 + 55 * s)))
    cv2.line(cover, p0, p1, 255, thickness=8)
    a = cv2.resize(cover.astype(np.float32) / 255.0, (w, h), interpolation=cv2.INTER_AREA)
    frame = plate * (1.0 - a[..., None]) + srgb_to_linear(np.float32(0.95)) * a[..., None]
    m = moving_mask(frame.astype(np.float32), plate)
    full = a > 0.5
    assert full.sum() > 200
    assert m[full].all()
    assert not m[cv2.dilate((a > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) == 0].any()


def test_backdrop_a_pixel_out_of_register_is_not_moving():
    """The backdrop moved by one pixel (a jitter, a resampled plate): its sharp edges differ
    from the plate along 1-px lines far above the threshold, explained by the shift: static."""
    plate = _stripes(120, 160)
    for shift in (1, -1):
        frame = _stripes(120, 160, shift)
        assert (np.abs(frame - plate).max(axis=2) > 0.2).sum() > 1000
        assert not moving_mask(frame, plate).any()


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, 1.5])
def test_threshold_outside_range_is_an_error(bad):
    frame, plate = _patch_frame(0.1)
    with pytest.raises(LocusError, match="threshold"):
        moving_mask(frame, plate, threshold=bad)


def test_size_mismatch_is_an_error():
    with pytest.raises(LocusError, match="plate"):
        moving_mask(_grey(10, 20, 0.5), _grey(10, 21, 0.5))


def _bar_mask(angle: float, centre=(150.3, 100.7), size=(120.0, 24.0)) -> np.ndarray:
    """Filled rectangle rotated by angle (clockwise positive, x right / y down)."""
    c, s = math.cos(angle), math.sin(angle)
    hw, hh = size[0] / 2, size[1] / 2
    ys, xs = np.mgrid[0:220, 0:300].astype(np.float64)
    u = c * (xs - centre[0]) + s * (ys - centre[1])      # inverse rotation into bar coordinates
    v = -s * (xs - centre[0]) + c * (ys - centre[1])
    return (np.abs(u) <= hw) & (np.abs(v) <= hh)


@pytest.mark.parametrize("deg", [-75.0, -30.0, 0.0, 12.0, 45.0, 89.0])
def test_orientation_of_bar_from_moments(deg):
    labels, blobs = find_blobs(_bar_mask(math.radians(deg)))
    assert len(blobs) == 1
    err = (blobs[0].theta - math.radians(deg) + math.pi / 2) % math.pi - math.pi / 2
    assert abs(math.degrees(err)) < 0.5
    assert blobs[0].centroid == pytest.approx((150.3, 100.7), abs=0.3)


def test_orientation_clockwise_positive():
    # a bar going from top-left to bottom-right (down to the right on screen) is clockwise > 0
    m = np.zeros((100, 100), bool)
    for k in range(60):
        m[20 + k // 2: 24 + k // 2, 20 + k] = True
    _, blobs = find_blobs(m)
    assert 0.3 < blobs[0].theta < 0.6  # atan(1/2) = 0.4636


def test_ellipse_orientation():
    m = np.zeros((200, 200), np.uint8)
    # cv2.ellipse's angle turns the axes the same way as ours (x toward y, clockwise on screen)
    cv2.ellipse(m, (100, 90), (70, 25), 30.0, 0, 360, 1, -1)
    _, blobs = find_blobs(m.astype(bool))
    assert math.degrees(blobs[0].theta) == pytest.approx(30.0, abs=0.5)


def test_find_blobs_labels_and_stats():
    m = np.zeros((100, 150), bool)
    m[10:30, 20:60] = True
    m[50:90, 100:120] = True
    labels, blobs = find_blobs(m)
    assert labels.dtype == np.int32 and labels.shape == m.shape
    assert len(blobs) == 2
    assert sorted(b.area for b in blobs) == [800, 800]
    for b in blobs:
        x, y, w, h = b.bbox
        assert (labels[y:y + h, x:x + w] == b.label).all()
        assert (labels == b.label).sum() == b.area
    assert (labels == 0).sum() == m.size - 1600
    first = next(b for b in blobs if b.bbox == (20, 10, 40, 20))
    assert first.centroid == pytest.approx((39.5, 19.5))
    assert first.theta == pytest.approx(0.0, abs=1e-6)
    tall = next(b for b in blobs if b.bbox == (100, 50, 20, 40))
    assert abs(abs(tall.theta) - math.pi / 2) < 1e-6


def test_empty_mask_has_no_blobs():
    labels, blobs = find_blobs(np.zeros((40, 50), bool))
    assert blobs == [] and not labels.any()


@pytest.mark.parametrize("make", [sm.translating_square, sm.rotating_bar, sm.entering])
def test_mask_of_synthetic_shots(make):
    shot = make()
    ring = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    for frame, truth in zip(shot.frames, shot.masks):
        m = moving_mask(frame, shot.plate)
        # the object (alpha > 0.5) is found, plus at most its anti-aliased one-pixel rim
        assert (truth & ~m).sum() <= 0.005 * truth.sum()
        assert not (m & ~cv2.dilate(truth.astype(np.uint8), ring).astype(bool)).any()
        assert len(find_blobs(m)[1]) == 1


def test_static_shot_has_empty_mask():
    shot = sm.static_shot()
    for frame in shot.frames:
        assert not moving_mask(frame, shot.plate).any()


def test_moments_weighted_by_an_image():
    m = np.zeros((60, 80), bool)
    m[10:30, 10:50] = True
    img = np.zeros((60, 80), np.float32)
    img[10:30, 10:30] = 1.0   # left half bright
    img[10:30, 30:50] = 0.25  # right half dim
    _, (binary,) = find_blobs(m)
    _, (weighted,) = find_blobs(m, img)
    assert binary.centroid[0] == pytest.approx(29.5)
    # weighted centroid: (1.0 * 19.5 + 0.25 * 39.5) / 1.25
    assert weighted.centroid[0] == pytest.approx((19.5 + 0.25 * 39.5) / 1.25, abs=1e-4)
    assert weighted.area == binary.area == 800


def test_precomputed_displays_give_the_same_mask():
    from core.colour import linear_to_srgb
    from core.segment import display_rgb
    shot = sm.translating_square()
    f, p = shot.frames[0], shot.plate
    assert np.array_equal(display_rgb(f), np.clip(linear_to_srgb(f[..., :3]), 0.0, 1.0))
    plain = moving_mask(f, p)
    assert plain.any()
    fast = moving_mask(f, p, frame_display=display_rgb(f), plate_display=display_rgb(p))
    assert np.array_equal(plain, fast)
