"""Blob tracking: rotation + translation by normalised cross-correlation, blob fields."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core.segment import Blob, display_gray, find_blobs, moving_mask  # noqa: E402
from core.track import BlobMotion, blob_field, track_blobs  # noqa: E402
import synth_motion as sm  # noqa: E402

PAIRS = [(0, 1), (1, 0), (1, 2), (2, 1)]


def _track(shot: sm.Shot, i: int, j: int):
    ma = moving_mask(shot.frames[i], shot.plate)
    mb = moving_mask(shot.frames[j], shot.plate)
    la, ba = find_blobs(ma)
    _, bb = find_blobs(mb)
    return la, ba, track_blobs(display_gray(shot.frames[i]), la, ba, display_gray(shot.frames[j]),
                               mb, bb)


def _check(shot: sm.Shot, i: int, j: int, min_score: float = 0.9):
    labels, blobs, motions = _track(shot, i, j)
    assert len(blobs) == 1 and len(motions) == 1
    m = motions[0]
    assert m.label == blobs[0].label and m.centroid == blobs[0].centroid
    assert m.matched and m.score > min_score
    true_angle, true_t = shot.true_motion(i, j, m.centroid)
    err = (m.angle - true_angle + math.pi) % (2 * math.pi) - math.pi
    assert abs(math.degrees(err)) < 2.0
    assert math.hypot(m.translation[0] - true_t[0], m.translation[1] - true_t[1]) < 1.0
    return labels, m


@pytest.mark.parametrize("i,j", PAIRS)
def test_translating_square(i, j):
    shot = sm.translating_square()
    _, m = _check(shot, i, j)
    assert math.hypot(*m.translation) > 30


@pytest.mark.parametrize("i,j", PAIRS)
def test_rotating_bar(i, j):
    shot = sm.rotating_bar()
    _, m = _check(shot, i, j)
    assert abs(math.degrees(m.angle)) > 30


@pytest.mark.parametrize("i,j", PAIRS)
def test_object_entering_from_the_edge(i, j):
    shot = sm.entering()
    labels, m = _check(shot, i, j)
    # where the match puts the blob's pixels in frame j
    moved_x = np.nonzero(labels == m.label)[1] + blob_field(labels, [m])[..., 0][labels == m.label]
    if j < i:  # going back in time the block leaves the screen: the match pushes it off-screen
        assert moved_x.min() < -5


def test_bar_rotating_more_than_90_degrees():
    shot = sm.rotating_bar(step_deg=120.0)
    for i, j in PAIRS:
        _check(shot, i, j)


@pytest.mark.parametrize("i,j", PAIRS)
def test_texture_tells_a_half_turn_of_a_symmetric_silhouette(i, j):
    _, m = _check(sm.half_turning_block(), i, j)
    assert abs(abs(math.degrees(m.angle)) - 180.0) < 2.0


@pytest.mark.parametrize("i,j", PAIRS)
def test_flat_asymmetric_shape_matched_by_its_silhouette(i, j):
    _check(sm.flat_l_shape(), i, j)


@pytest.mark.parametrize("i,j", [(0, 1), (1, 0)])
def test_coarse_to_fine_levels(monkeypatch, i, j):
    # on a 1080p frame the search runs at 1/8 and is finished at 1/4 (bigger templates); force
    # the same levels on this small shot by lowering the size limits
    import core.track as track
    monkeypatch.setattr(track, "_COARSE_MIN_SIDE", 4)
    monkeypatch.setattr(track, "_FINE_MAX_SIDE", 48)
    shot = sm.rotating_bar()
    _, blobs, _ = _track(shot, i, j)
    fc, ff = track._factors(blobs[0], track._Template(np.zeros((sm.H, sm.W), np.float32),
                                                      np.zeros((sm.H, sm.W), np.int32),
                                                      blobs[0], 8).size)
    assert (fc, ff) == (8, 4)
    _check(shot, i, j, min_score=0.8)  # the score is judged at 1/4 scale: an 8 px wide bar


def test_two_blobs_tracked_independently():
    a = sm.translating_square(step=(31.2, 4.4))
    b = sm.rotating_bar()
    # compose: the square from one shot over the bar shot, both moving
    frames = []
    for k in range(2):
        f = b.frames[k].copy()
        sq = a.masks[k]
        sq_shift = np.roll(sq, (80, -40), axis=(0, 1))
        f[sq_shift] = np.roll(a.frames[k], (80, -40), axis=(0, 1))[sq_shift]
        frames.append(f)
    masks = [moving_mask(f, b.plate) for f in frames]
    la, ba = find_blobs(masks[0])
    _, bb = find_blobs(masks[1])
    assert len(ba) == 2 and len(bb) == 2
    motions = track_blobs(display_gray(frames[0]), la, ba, display_gray(frames[1]), masks[1], bb)
    by_size = sorted(motions, key=lambda m: m.centroid[1])
    bar, square = by_size  # the square sits below the bar
    assert square.matched and bar.matched
    assert square.translation == pytest.approx((31.2, 4.4), abs=1.0)
    assert abs(math.degrees(square.angle)) < 2.0
    true_angle, true_t = b.true_motion(0, 1, bar.centroid)
    assert abs(math.degrees(bar.angle - true_angle)) < 2.0
    assert bar.translation == pytest.approx(true_t, abs=1.0)


def test_no_blob_in_b_is_unmatched():
    shot = sm.translating_square()
    ma = moving_mask(shot.frames[0], shot.plate)
    la, ba = find_blobs(ma)
    empty = np.zeros_like(ma)
    motions = track_blobs(display_gray(shot.frames[0]), la, ba, display_gray(shot.plate), empty, [])
    assert len(motions) == 1 and not motions[0].matched
    assert not blob_field(la, motions).any()


def test_different_object_is_not_a_convincing_match():
    sq = sm.translating_square()
    bar = sm.rotating_bar(step_deg=90.0)
    ma = moving_mask(sq.frames[0], sq.plate)
    mb = moving_mask(bar.frames[1], bar.plate)
    la, ba = find_blobs(ma)
    _, bb = find_blobs(mb)
    motions = track_blobs(display_gray(sq.frames[0]), la, ba, display_gray(bar.frames[1]), mb, bb)
    assert not motions[0].matched and motions[0].score < 0.6


def test_blob_field_formula():
    labels = np.zeros((50, 60), np.int32)
    labels[10:20, 5:25] = 1
    labels[30:45, 30:50] = 2
    angle = math.radians(20.0)
    m1 = BlobMotion(1, angle, (3.0, -2.0), (14.5, 14.5), 0.99, True)
    m2 = BlobMotion(2, 0.5, (9.0, 9.0), (39.5, 37.0), 0.2, False)  # not matched: no motion
    f = blob_field(labels, [m1, m2])
    assert f.dtype == np.float32 and f.shape == (50, 60, 2)
    c, s = math.cos(angle), math.sin(angle)
    for (x, y) in [(5, 10), (24, 19), (14, 14), (20, 12)]:
        rx, ry = x - 14.5, y - 14.5
        expect = (c * rx - s * ry + 14.5 + 3.0 - x, s * rx + c * ry + 14.5 - 2.0 - y)
        assert tuple(f[y, x]) == pytest.approx(expect, abs=1e-4)
    assert not f[labels != 1].any()


def test_blob_field_clockwise_positive():
    # a point to the right of the centre moves down (+y) under a small clockwise rotation
    labels = np.ones((21, 21), np.int32)
    f = blob_field(labels, [BlobMotion(1, 0.1, (0.0, 0.0), (10.0, 10.0), 1.0, True)])
    assert f[10, 20, 1] > 0.9 and abs(f[10, 10]).max() < 1e-6


def test_blob_dataclass_fields():
    b = Blob(label=1, area=10, centroid=(1.0, 2.0), theta=0.1, bbox=(0, 0, 2, 5))
    assert b.bbox == (0, 0, 2, 5)


def test_many_specks_bound_the_work_but_the_object_is_still_tracked():
    # a poor plate: besides the object, a dozen static 10x10 specks in both frames. Only the
    # largest blobs are tracked (core.track.MAX_TRACKED, MIN_SHARE); the specks come back
    # unmatched with score -1 (left to the flow) and the object's motion is still found
    import core.track as tr
    shot = sm.translating_square()
    masks = [moving_mask(f, shot.plate) for f in shot.frames[:2]]
    specks = np.zeros_like(masks[0])
    for k in range(12):
        y, x = 4 + 14 * (k % 3), 4 + 14 * (k // 3)
        specks[y:y + 10, x:x + 10] = True
    masks = [m | specks for m in masks]
    la, ba = find_blobs(masks[0])
    _, bb = find_blobs(masks[1])
    assert len(ba) == 13 and len(bb) == 13
    tracked = tr.tracked_blobs(ba)
    assert len(tracked) <= tr.MAX_TRACKED
    big = max(ba, key=lambda b: b.area)
    assert big.label in tracked
    motions = track_blobs(display_gray(shot.frames[0]), la, ba, display_gray(shot.frames[1]),
                          masks[1], bb)
    assert len(motions) == 13
    for m in motions:
        if m.label not in tracked:
            assert not m.matched and m.score == -1.0
    m = next(m for m in motions if m.label == big.label)
    true_angle, true_t = shot.true_motion(0, 1, m.centroid)
    assert m.matched
    assert math.hypot(m.translation[0] - true_t[0], m.translation[1] - true_t[1]) < 1.0
    assert abs(math.degrees(m.angle - true_angle)) < 2.0


def _direct_scores(tp, angle: float, f: int, level, x0: int, y0: int, nx: int, ny: int):
    """Eq. 4 x texture score of the n x n rendition at placements (x0..x0+nx, y0..y0+ny) of a
    level, summed pixel by pixel over the whole square window (the reference for the tracker's
    support-cut correlations and box sums)."""
    import cv2
    from core.track import MIN_VISIBLE, _to_level
    tpl, known, sup = tp.level(f)
    n = tpl.shape[0]
    if angle != 0.0:
        c = (_to_level(tp.center[0], f), _to_level(tp.center[1], f))
        m = cv2.getRotationMatrix2D(c, -math.degrees(angle), 1.0)

        def rot(a, border):
            return cv2.warpAffine(a, m, (n, n), flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_CONSTANT, borderValue=border)
        tpl, sup, known = rot(tpl, 0.0), rot(sup, 0.0), rot(known, 0.0 if tp.edge else 1.0)
    value = np.where(sup > 1e-3, tpl / np.maximum(sup, 1e-3), 0.0)
    core = cv2.erode(sup, np.ones((3, 3), np.uint8))
    if core.sum() < 0.5 * sup.sum():
        core = sup
    mean = (core * value).sum() / core.sum()
    t = np.where(core > 0, value - mean, 0.0)
    img, msk, vis, sq, cx, cy = level.crop(x0, y0, x0 + nx + n - 1, y0 + ny + n - 1)
    assert (cx, cy) == (x0, y0)
    out = np.full((ny, nx), -1.0)
    for y in range(ny):
        for x in range(nx):
            win = (slice(y, y + n), slice(x, x + n))
            mb_w, img_w, sq_w = msk[win], img[win], sq[win]
            vis_w = 1.0 if vis is None else vis[win]   # None: all of the region on screen
            on, ov, mb = (vis_w * sup).sum(), (mb_w * sup).sum(), (mb_w * known).sum()
            if on < MIN_VISIBLE * sup.sum() or mb <= 0:
                continue
            sil = min(max(ov / math.sqrt(on * mb), 0.0), 1.0)
            cnt = (mb_w * core).sum()
            if cnt <= 0.2 * core.sum():
                out[y, x] = 0.0
                continue
            st, stt = (mb_w * core * t).sum(), (mb_w * core * t * t).sum()
            sti, si, sii = (img_w * core * t).sum(), (img_w * core).sum(), (sq_w * core).sum()
            cov = sti - st * si / cnt
            den = math.sqrt(max(stt - st * st / cnt, 0.0) * max(sii - si * si / cnt, 0.0))
            z = min(max(cov / den, 0.0), 1.0) if den > 1e-9 * core.sum() else 0.0
            out[y, x] = math.sqrt(sil) * z
    return out


@pytest.mark.parametrize("shot,off,f", [(sm.rotating_bar, 0.02, 1), (sm.rotating_bar, 0.0, 2),
                                        (sm.entering, 0.0, 1), (sm.entering, 0.05, 1)])
def test_cut_renditions_score_as_the_whole_window(shot, off, f):
    # the tracker correlates each rendition cut to its support's box (and b's mask under the
    # window as a box sum); the scores are those of eq. 4 x texture over the whole window,
    # also for a template partly off-screen (the entering block) and at a reduced level
    import core.track as tr
    s = shot()
    ma = moving_mask(s.frames[0], s.plate)
    mb = moving_mask(s.frames[1], s.plate)
    la, ba = find_blobs(ma)
    tp = tr._Template(display_gray(s.frames[0]), la, ba[0], 8)
    pad = tp.size + (-tp.size) % 8
    level = tr._Search(tr.Target(display_gray(s.frames[1]), mb), pad).level(f)
    # the true turn (off radians off it), at placements around where the blob went in b
    true_angle, true_t = s.true_motion(0, 1, ba[0].centroid)
    angle = true_angle + off
    rd = tp.rotated(angle, f)
    assert rd.sup.size < 0.8 * rd.n * rd.n   # cut to the support
    assert (rd.known is None) == (not tp.edge)
    x0 = int((pad + tp.origin[0] + true_t[0]) / f) - 6
    y0 = int((pad + tp.origin[1] + true_t[1]) / f) - 6
    got, gx, gy = tr._ncc(level, rd, x0, y0, x0 + 12 + rd.n, y0 + 12 + rd.n)
    assert (gx, gy) == (x0, y0) and got.shape == (13, 13)
    want = _direct_scores(tp, angle, f, level, x0, y0, 13, 13)
    assert np.abs(got - want).max() < 1e-3
    assert want.max() > 0.5   # the blob's own neighbourhood: scores that mean something


def test_reach_bounds_the_search():
    # frame b shows the square 130 px to the right of where it went: found when the search may
    # reach that far, not when the blob's reach (how far it may plausibly have moved) is 60 px
    shot = sm.translating_square()
    m1 = moving_mask(shot.frames[1], shot.plate)
    frame_b = shot.plate.copy()
    far = np.roll(m1, 130, axis=1)
    frame_b[far] = np.roll(shot.frames[1], 130, axis=1)[far]
    ma = moving_mask(shot.frames[0], shot.plate)
    mb = moving_mask(frame_b, shot.plate)
    la, ba = find_blobs(ma)
    _, bb = find_blobs(mb)
    ga, gb = display_gray(shot.frames[0]), display_gray(frame_b)
    _, true_t = shot.true_motion(0, 1, ba[0].centroid)
    wide = track_blobs(ga, la, ba, gb, mb, bb, reach={ba[0].label: 200.0})[0]
    assert wide.matched and wide.translation == pytest.approx((true_t[0] + 130, true_t[1]),
                                                              abs=1.0)
    near = track_blobs(ga, la, ba, gb, mb, bb, reach={ba[0].label: 60.0})[0]
    assert not near.matched
    assert abs(near.translation[0]) <= 60 + 8 and abs(near.translation[1]) <= 60 + 8


def test_a_round_blob_is_tried_at_every_turn():
    """Three blades on a textured hub turning with them, all one blob: its second moments give
    no orientation (the blob's own and the next frame's are noise), so the renditions are
    turned every way; the tracker finds the true turn (-40 degrees a frame) both ways."""
    shot = sm.rotor(n=5, turning_hub=True)
    for i, j in [(1, 0), (1, 2), (2, 1), (2, 3), (3, 2), (3, 4), (4, 3)]:
        labels, blobs, motions = _track(shot, i, j)
        hub = labels[120, 160]
        assert hub > 0
        m = next(m for m in motions if m.label == hub)
        assert m.matched and m.score > 0.9, (i, j, m.score)
        err = (m.angle - math.radians(-40.0 * (j - i)) + math.pi) % (2 * math.pi) - math.pi
        assert abs(math.degrees(err)) < 2.0, (i, j, math.degrees(m.angle))
