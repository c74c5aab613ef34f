"""The clean plate excludes moving pixels: overlapping paths leave no ghost, and the share of
the frame whose backdrop is seen in fewer than half the frames is named in a warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from core.errors import LocusWarning
from core.frames_io import open_sequence
from core.plate import clean_plate
from synth import quantize, texture, write_frames

H, W, N = 90, 120, 20


def _overlapping_paths():
    """A dark textured backdrop; a red card drifts over the middle in frames 0-5, a green one
    in frames 6-11 (their paths overlap), nothing in frames 12-19. Returns (frames, backdrop,
    how many frames cover each pixel)."""
    bg = texture(H, W, 5, 0.02, 0.10)
    frames, cover = [], np.zeros((H, W), int)
    for i in range(N):
        f = bg.copy()
        if i < 12:
            x0 = 30 + 2 * (i % 6) + (5 if i >= 6 else 0)
            colour = (0.8, 0.05, 0.05) if i < 6 else (0.05, 0.7, 0.05)
            f[25:65, x0:x0 + 50] = colour
            cover[25:65, x0:x0 + 50] += 1
        frames.append(f)
    return frames, bg, cover


def test_overlapping_paths_leave_no_ghost_and_the_uncertain_share_is_named(tmp_path):
    frames, bg, cover = _overlapping_paths()
    write_frames(tmp_path / "f", frames)
    seq = open_sequence(tmp_path / "f")
    stats = {}
    with pytest.warns(LocusWarning, match=r"clean plate .*: (\d+\.\d) % of the frame") as rec:
        plate = clean_plate(seq, tol=0.03, stats=stats)
    # the backdrop, exactly (8-bit samples), although 12 of the 20 frames cover the middle
    assert np.array_equal(plate, quantize(bg))
    # uncertain: the pixels that show the backdrop in fewer than half (10) of the 20 frames
    truth = float((N - cover < 10).mean())
    assert truth > 0.05
    assert stats["uncertain"] == pytest.approx(truth, abs=1e-9)
    assert f"{100.0 * truth:.1f} %" in str(rec[0].message)


def test_plate_of_a_clean_shot_warns_nothing(tmp_path):
    frames, bg, cover = _overlapping_paths()
    frames = frames[:1] + frames[12:]            # the red card in one frame of nine
    write_frames(tmp_path / "f", frames)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plate = clean_plate(open_sequence(tmp_path / "f"), tol=0.03)
    assert np.array_equal(plate, quantize(bg))


def test_noisy_overlapping_paths_give_the_backdrop_within_the_noise(tmp_path):
    frames, bg, _ = _overlapping_paths()
    rng = np.random.default_rng(0)
    from core.colour import linear_to_srgb, srgb_to_linear
    noisy = [srgb_to_linear(np.clip(linear_to_srgb(f) + rng.normal(0, 0.01, f.shape)
                                    .astype(np.float32), 0, 1)) for f in frames]
    write_frames(tmp_path / "f", noisy)
    seq = open_sequence(tmp_path / "f")
    with pytest.warns(LocusWarning):
        plate = clean_plate(seq)                  # the tolerance from the measured noise
    err = np.abs(linear_to_srgb(plate) - linear_to_srgb(bg))
    assert err[25:65, 30:95].max() < 0.05         # no ghost (a card is 0.5+ away)
    assert np.median(err) < 0.01


def _sliding_cards(n: int = 11, speed: int = 6):
    """Two textured cards (rows 25-65, 40 px wide) on the same row sliding past each other
    ``speed`` px a frame, the left one in front, over a dark textured backdrop: the middle of
    the row is covered in most frames, by each card in turn, and each card's colours there
    come back in several frames. Returns (frames, backdrop, bool (n, H, W) cover)."""
    bg = texture(H, W, 5, 0.02, 0.10)
    left = texture(40, 40, 8, 0.3, 0.9)
    right = texture(40, 40, 9, 0.25, 0.8)
    frames, cover = [], np.zeros((n, H, W), bool)
    for t in range(n):
        f = bg.copy()
        xr = 80 - speed * t
        xl = 0 + speed * t
        for x0, tex in ((xr, right), (xl, left)):
            a, b = max(0, x0), min(W, x0 + 40)
            if b > a:
                f[25:65, a:b] = tex[:, a - x0:b - x0]
                cover[t, 25:65, a:b] = True
        frames.append(f)
    return frames, bg, cover


def test_plate_is_clean_where_moving_cards_cover_the_backdrop_most_of_the_time(tmp_path):
    """Where the backdrop is seen in two frames in a row it is the plate exactly, although
    the cards cover it in most frames (the median is a card's colour there); where it is never
    seen so, the plate is filled in from the backdrop around, not a card, and the warning
    names that share."""
    frames, bg, cover = _sliding_cards()
    n = len(frames)
    write_frames(tmp_path / "f", frames)
    stats = {}
    with pytest.warns(LocusWarning, match=r"\((\d+\.\d) % of the frame\) it is filled in") as rec:
        plate = clean_plate(open_sequence(tmp_path / "f"), tol=0.03, stats=stats)
    q = quantize(bg)
    # the backdrop seen in two frames in a row, its 5x5 window too (the still test's)
    import cv2
    near = np.stack([cv2.dilate(c.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
                     for c in cover])
    seen = ((~near[:-1]) & (~near[1:])).any(axis=0)
    most = cover.sum(axis=0) > n // 2
    assert (seen & most).sum() > 400            # where a median shows a card
    assert np.array_equal(plate[seen], q[seen])
    # never seen twice in a row: filled in from the backdrop around, far from the cards
    never = ~(((~cover[:-1]) & (~cover[1:])).any(axis=0))
    assert never.sum() > 200
    assert np.abs(plate[never] - q[never]).max() < 0.1
    assert stats["filled"] >= float(never.mean())
    assert f"{100.0 * stats['filled']:.1f} %" in str(rec[0].message)
