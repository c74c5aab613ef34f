"""Colour segmentation with a noise-adaptive threshold: known answers on synthetic frames."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from core.colour import linear_to_srgb, srgb_to_linear
from core.segment import (auto_threshold, colour_distance, display_rgb, moving_mask,
                          noise_sigma, segment_frame)

H, W = 120, 160


def _backdrop(seed: int = 1) -> np.ndarray:
    """A smooth blue-grey textured backdrop, display values (H, W, 3) in about 0.3..0.6."""
    rng = np.random.default_rng(seed)
    t = cv2.resize(rng.random((H // 10 + 2, W // 10 + 2)).astype(np.float32), (W, H),
                   interpolation=cv2.INTER_CUBIC)
    t = (t - t.min()) / (t.max() - t.min())
    lo, hi = np.float32([0.30, 0.38, 0.50]), np.float32([0.40, 0.46, 0.60])
    return lo + (hi - lo) * t[..., None]


def _noisy(display: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """Linear frame from display values plus Gaussian display noise of ``sigma``."""
    rng = np.random.default_rng(seed)
    d = display + rng.normal(0.0, sigma, display.shape).astype(np.float32)
    return srgb_to_linear(np.clip(d, 0.0, 1.0))


def _hue_object(bg: np.ndarray, amount: float) -> np.ndarray:
    """The backdrop shifted in hue at equal Rec. 709 luma: R and B up by ``amount``, G down."""
    shift = np.float32([amount, -(0.2126 + 0.0722) * amount / 0.7152, amount])
    return np.clip(bg + shift, 0.0, 1.0)


def test_colour_distance_of_a_gray_change_is_the_change():
    a = np.full((4, 4, 3), 0.5, np.float32)
    assert np.allclose(colour_distance(a + 0.1, a), 0.1, atol=1e-6)
    red = a.copy()
    red[..., 0] += 0.3
    assert np.allclose(colour_distance(red, a), 0.3 / math.sqrt(3.0), atol=1e-6)


@pytest.mark.parametrize("sigma", [0.004, 0.01, 0.02])
def test_noise_estimate_is_the_noise_even_with_a_moving_object(sigma):
    bg = _backdrop()
    obj = np.zeros((H, W), bool)
    obj[20:80, 30:110] = True            # 25 % of the frame differs in the second frame
    a = _noisy(bg, sigma, 1)
    second = np.where(obj[..., None], _hue_object(bg, 0.2), bg)
    b = _noisy(second, sigma, 2)
    est = noise_sigma([(display_rgb(a), display_rgb(b))], display_rgb(srgb_to_linear(bg)))
    assert est == pytest.approx(sigma, rel=0.1)


def _noise_every_round(pairs, plate_display=None, step=2):
    """noise_sigma's rounds written out plainly, every one of NOISE_ROUNDS taken."""
    from core import segment as seg
    var = []
    for a, b in pairs:
        a, b = a[::step, ::step, :3], b[::step, ::step, :3]
        e = (a - b).reshape(-1, 3)
        far = None
        if plate_display is not None:
            p = plate_display[::step, ::step, :3]
            far = np.maximum(colour_distance(a, p), colour_distance(b, p)).ravel()
        keep = np.ones(e.shape[0], bool) if far is None else far <= seg.THRESHOLD_CEIL
        sig = None
        for _ in range(seg.NOISE_ROUNDS):
            ek = e[keep]
            if ek.shape[0] < 64:
                sig = None
                break
            med = np.median(ek, axis=0)
            sig = 1.4826 * np.median(np.abs(ek - med), axis=0)
            keep = (np.abs(e - med) <= 5.0 * np.maximum(sig, 1e-6)).all(axis=1)
            if far is not None:
                keep &= far <= max(seg.THRESHOLD_FLOOR, 3.0 * float(np.sqrt(np.mean(sig ** 2) / 2)))
        if sig is not None:
            var.append(float(np.mean((sig / math.sqrt(2.0)) ** 2)))
    return float(math.sqrt(np.median(var))) if var else 0.0


@pytest.mark.parametrize("sigma", [0.002, 0.01, 0.03])
def test_noise_estimate_rounds_that_stop_early_give_every_round_s_answer(sigma):
    bg = _backdrop(4)
    pairs = []
    for k in range(3):
        obj = np.zeros((H, W), bool)
        obj[20 + 10 * k:80, 30:70 + 20 * k] = True
        second = np.where(obj[..., None], _hue_object(bg, 0.2), bg)
        pairs.append((display_rgb(_noisy(bg, sigma, 10 + k)),
                      display_rgb(_noisy(second, sigma, 20 + k))))
    plate = display_rgb(srgb_to_linear(bg))
    for pd in (None, plate):
        for step in (1, 2):
            assert noise_sigma(pairs, pd, step) == _noise_every_round(pairs, pd, step)


def test_threshold_follows_the_noise_within_its_bounds():
    assert auto_threshold(0.0) == pytest.approx(0.078)
    assert auto_threshold(0.03) == pytest.approx(3.5 * 0.03)
    assert auto_threshold(1.0) == pytest.approx(0.25)


def test_hue_contrast_object_is_wholly_in_the_mask():
    # an object that differs from the backdrop in hue only (equal luma; the gray of the
    # difference image is 0.057, under the threshold), in noisy footage
    bg = _backdrop()
    truth = np.zeros((H, W), bool)
    truth[30:90, 40:120] = True
    sigma = 0.025
    frame = _noisy(np.where(truth[..., None], _hue_object(bg, 0.14), bg), sigma, 3)
    other = _noisy(bg, sigma, 4)
    plate = srgb_to_linear(bg)
    thr = auto_threshold(noise_sigma([(display_rgb(frame), display_rgb(other))],
                                     display_rgb(plate)))
    m = moving_mask(frame, plate, thr)
    assert (truth & ~m).sum() == 0                     # all of the object
    ring = cv2.dilate(truth.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert (m & ~ring).sum() == 0                      # and nothing of the noisy backdrop
    assert not moving_mask(other, plate, thr).any()   # a frame of backdrop alone: empty


def test_holes_in_a_blob_are_filled():
    # a card whose middle matches the backdrop exactly (a hole in the difference)
    bg = _backdrop()
    truth = np.zeros((H, W), bool)
    truth[20:100, 30:130] = True
    frame = np.where(truth[..., None], 0.9, bg).astype(np.float32)
    frame[45:75, 60:100] = bg[45:75, 60:100]
    m = moving_mask(srgb_to_linear(frame), srgb_to_linear(bg), 0.078)
    assert np.array_equal(m, truth)


def _disc_coverage(cx: float, cy: float, r: float, ss: int = 8) -> np.ndarray:
    """Area coverage (H, W) of a disc, by ss x ss supersampling of each pixel."""
    ys, xs = np.mgrid[0:H * ss, 0:W * ss].astype(np.float32)
    inside = (((xs + 0.5) / ss - 0.5 - cx) ** 2 + ((ys + 0.5) / ss - 0.5 - cy) ** 2) <= r * r
    return inside.reshape(H, ss, W, ss).mean(axis=(1, 3)).astype(np.float32)


def test_anti_aliased_rim_is_part_of_the_object():
    # an anti-aliased disc (linear-light coverage blend) 0.2 above a gray backdrop in display
    # values: rim pixels a quarter covered differ by ~0.05 < the threshold, yet belong to it
    alpha = _disc_coverage(80.3, 60.6, 30.0)
    plate = np.full((H, W, 3), srgb_to_linear(np.float32(0.4)), np.float32)
    obj = srgb_to_linear(np.float32(0.6))
    frame = plate + alpha[..., None] * (obj - plate)
    m = moving_mask(frame, plate, 0.078)
    assert m[alpha >= 0.25].all()
    assert not m[alpha == 0.0].any()


def test_flicker_is_not_motion():
    # the whole frame 15 % brighter (an exposure flicker): no moving pixel; the object on it
    # is still found
    bg = _backdrop()
    plate = srgb_to_linear(bg)
    truth = np.zeros((H, W), bool)
    truth[30:90, 40:120] = True
    frame = np.where(truth[..., None], srgb_to_linear(_hue_object(bg, 0.1)), plate) * 1.15
    m = segment_frame(frame, plate, 0.078)
    assert np.array_equal(m, truth)


def _dark_scene(sigma: float, seed: int = 3):
    """A dark, faintly textured backdrop (display 0.13-0.14) and a card 12 levels of 255 brighter than
    the backdrop under it on average, with a faint texture of its own (a fine grain of 6 levels, and up to 10 more levels
    where a part of it stands out above the threshold's floor); display noise ``sigma``.
    (plate, frame) linear, card mask."""
    rng = np.random.default_rng(seed)
    t = cv2.resize(rng.random((14, 18)).astype(np.float32), (W, H), interpolation=cv2.INTER_CUBIC)
    t = (t - t.min()) / (t.max() - t.min())
    bg = (0.13 + 0.01 * t)[..., None].repeat(3, axis=2).astype(np.float32)
    card = np.zeros((H, W), bool)
    card[25:85, 35:115] = True
    detail = cv2.resize(rng.random((10, 12)).astype(np.float32), (W, H),
                        interpolation=cv2.INTER_CUBIC)
    detail = np.clip((detail - detail.min()) / (detail.max() - detail.min()), 0.0, 1.0) ** 2
    grain = cv2.resize(rng.random((40, 54)).astype(np.float32), (W, H),
                       interpolation=cv2.INTER_LINEAR)
    own = np.float32(bg[card].mean()) + (12.0 + 6.0 * grain + 10.0 * detail) / 255.0
    shown = np.where(card[..., None], own[..., None], bg)      # opaque: the backdrop hidden
    return srgb_to_linear(bg), _noisy(shown.astype(np.float32), sigma, seed + 1), card


@pytest.mark.parametrize("sigma", [0.0005, 0.003])
def test_dark_card_on_a_dark_noisy_backdrop_is_found_whole(sigma):
    plate, frame, card = _dark_scene(sigma)
    d = colour_distance(display_rgb(frame), display_rgb(plate))
    assert (d[card] <= 0.078).mean() > 0.5           # most of the card under the threshold
    assert auto_threshold(sigma) == 0.078
    before = moving_mask(frame, plate, 0.078)        # the noise unknown: no growth
    assert before[card].mean() < 0.6
    m = moving_mask(frame, plate, auto_threshold(sigma), noise=sigma)
    assert m[card].all()
    ring = cv2.dilate(card.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert not (m & ~ring).any()


@pytest.mark.parametrize("sigma", [0.004, 0.012, 0.03])
def test_noisy_static_scene_with_lighting_changes_stays_static(sigma):
    """Noise alone, a shadow and a patch of bounce light (the plate's texture kept, 0.04 - 0.07
    apart) next to a small bright object: only the object (and its 3-px rim) is moving,
    whatever the noise."""
    bg = _backdrop(5)
    rng = np.random.default_rng(11)
    t = cv2.resize(rng.random((30, 40)).astype(np.float32), (W, H), interpolation=cv2.INTER_CUBIC)
    bg = np.clip(bg + 0.15 * (t[..., None] - 0.5), 0.0, 1.0)        # some texture
    plate = srgb_to_linear(bg)
    obj = np.zeros((H, W), bool)
    obj[50:70, 20:40] = True
    lit = srgb_to_linear(bg).copy()
    lit[40:80, 40:90] *= 0.75       # a soft shadow beside the object
    lit[20:50, 20:60] *= 1.35       # bounce light above it
    shown = np.where(obj[..., None], np.float32(0.9), linear_to_srgb(lit))
    frame = _noisy(shown.astype(np.float32), sigma, 12)
    d = colour_distance(display_rgb(frame), display_rgb(plate))
    assert np.median(d[40:80, 45:90]) > 0.04         # the lighting changes do differ
    assert np.median(d[20:45, 20:60]) > 0.04
    thr = auto_threshold(sigma)
    m = moving_mask(frame, plate, thr, noise=sigma)
    grown = cv2.dilate(obj.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    assert m[obj].all()
    assert not (m & ~grown).any()
    # pure noise over a static plate: nothing at all
    still = _noisy(bg.astype(np.float32), sigma, 13)
    assert not moving_mask(still, plate, thr, noise=sigma).any()
