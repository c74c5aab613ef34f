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


def test_alike_deforming_walkers_get_no_vector_beyond_what_they_move(tmp_path):
    """Two alike walker-like figures (legs swinging, so no rigid match is convincing) 110 px
    apart, walking 15 px/frame: neither is matched to the other one. Every vector of every
    frame, both ways, stays under 30 px (the truth stays under ~25 px) and each frame's
    median motion is the walk."""
    shot = sm.walkers(n=6)
    synth.write_png_sequence(tmp_path / "f", shot.frames)
    cache = analyze(open_sequence(tmp_path / "f"), EstimateSettings(), tmp_path / "c")
    for i in range(len(shot.frames)):
        m = cache.load(i)
        assert m.mask.sum() > 0.9 * shot.masks[i].sum()
        for fld, sign in ((m.forward, 1.0), (m.backward, -1.0)):
            if fld is None:
                continue
            v = fld[m.mask]
            assert np.linalg.norm(v, axis=-1).max() < 30.0, i
            assert np.median(v, axis=0) == pytest.approx([15.0 * sign, 0.0], abs=1.5)


def test_a_match_much_longer_than_its_silhouette_moved_is_not_taken():
    """A blob whose silhouette lies 15 px on in b, 'matched' 120 px away, comes back unmatched;
    the 15 px match and a match of a blob that the silhouette does not place stay."""
    from core.coherence import plausible_motions
    mask_a = np.zeros((120, 320), bool)
    mask_a[40:84, 50:76] = True
    mask_b = np.zeros_like(mask_a)
    mask_b[40:84, 65:91] = True
    la, ba = find_blobs(mask_a)
    c = ba[0].centroid
    far = BlobMotion(ba[0].label, 0.0, (120.0, 0.0), c, 0.8, True)
    near = BlobMotion(ba[0].label, 0.0, (15.0, 0.0), c, 0.8, True)
    assert not plausible_motions([far], la, ba, mask_b)[0].matched
    assert plausible_motions([near], la, ba, mask_b)[0].matched
    # nothing in b near the blob: no silhouette support, no bound
    assert plausible_motions([far], la, ba, np.zeros_like(mask_b))[0].matched
    # a prediction of a long move supports it
    assert plausible_motions([far], la, ba, mask_b, {ba[0].label: Prior(0.0, (110.0, 0.0))})[0].matched


def test_a_vector_much_longer_than_its_blob_moves_is_not_trusted():
    from core.confidence import RADIUS_FACTOR, RADIUS_PX, radius_confidence
    labels = np.zeros((60, 80), np.int32)
    labels[10:50, 10:40] = 1
    labels[10:50, 50:70] = 2
    field = np.zeros((60, 80, 2), np.float32)
    field[labels == 1] = (10.0, 0.0)
    field[labels == 2] = (-3.0, 4.0)
    limit = RADIUS_FACTOR * 10.0 + RADIUS_PX            # blob 1's median vector is 10 px
    field[20:23, 20:23] = (0.0, limit + 1.0)
    field[30, 30] = (0.0, limit - 1.0)
    conf = radius_confidence(field, labels)
    assert (conf[20:23, 20:23] == 0).all()
    conf[20:23, 20:23] = 1.0
    assert (conf == 1).all()


def test_a_real_speed_up_the_silhouette_confirms_is_kept(tmp_path):
    """A square moving 6 px then 34 px a frame (a pendulum through the bottom of its swing, a
    dropped ball): its forward side is far longer than its backward one, but its silhouette went
    that far, so it is not taken for a wrong match and mirrored from the slow side."""
    xs = [20.0, 26.0, 60.0, 94.0, 128.0, 162.0, 196.0]     # the plate is clean (median)
    shot = sm._shot((60, 60), [(0.0, (x, 90.0)) for x in xs])
    synth.write_png_sequence(tmp_path / "f", shot.frames)
    cache = analyze(open_sequence(tmp_path / "f"), EstimateSettings(), tmp_path / "c")
    m = cache.load(1)
    assert np.median(m.forward[m.mask], axis=0) == pytest.approx([34.0, 0.0], abs=1.5)
    assert np.median(m.backward[m.mask], axis=0) == pytest.approx([-6.0, 0.0], abs=1.5)


def test_a_long_match_beside_a_still_side_needs_its_silhouette():
    """A 4 x 46 px strip moving 1 px a frame forward, 'matched' 170 px away backward (on the
    bikes_pan clip, a strip at a bollard's edge): where the previous frame's mask has nothing
    there the long side is not believed (it is mirrored from the still one); a stop (40 px
    backward, the silhouette the previous frame shows there) keeps it; without the masks
    nothing is judged."""
    from core.coherence import implausible_sides
    from core.motion import PairMotion
    h, w = 120, 400
    mask = np.zeros((h, w), bool)
    mask[40:86, 20:24] = True
    labels, blobs = find_blobs(mask)

    def sides(back: float):
        f = np.zeros((h, w, 2), np.float32)
        b = np.zeros((h, w, 2), np.float32)
        f[mask] = (-1.0, 0.0)
        b[mask] = (back, 0.0)
        return PairMotion(f), PairMotion(b)

    nothing = np.zeros((h, w), bool)
    fwd, bwd = sides(170.0)
    implausible_sides(fwd, bwd, labels, blobs, (mask, nothing))
    assert bwd.unexplained == [blobs[0].label] and fwd.unexplained == []
    stop = np.zeros((h, w), bool)
    stop[40:86, 60:64] = True                   # where it came from, 40 px to the right
    fwd, bwd = sides(40.0)
    implausible_sides(fwd, bwd, labels, blobs, (mask, stop))
    assert bwd.unexplained == []
    fwd, bwd = sides(40.0)
    implausible_sides(fwd, bwd, labels, blobs, (mask, nothing))
    assert bwd.unexplained == [blobs[0].label]
    # the silhouette supports it, but the long side explains the previous frame worse than the
    # still side mirrored (the judge says so): not believed either
    seen = []

    def judge(forward, label, box, sel, long_, mirrored):
        seen.append((forward, label, float(np.median(long_[:, 0])), float(np.median(mirrored[:, 0]))))
        return False
    fwd, bwd = sides(40.0)
    implausible_sides(fwd, bwd, labels, blobs, (mask, stop), judge)
    assert bwd.unexplained == [blobs[0].label]
    assert seen == [(False, blobs[0].label, 40.0, 1.0)]
    fwd, bwd = sides(170.0)
    implausible_sides(fwd, bwd, labels, blobs, None)
    assert bwd.unexplained == []
