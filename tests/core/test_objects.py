"""Objects, not blobs: one rigid motion for the blobs of one object, several for a merged blob
(core.objects, through core.motion.estimate_motion and core.pipeline.analyze)."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core.frames_io import open_sequence  # noqa: E402
from core.motion import estimate_motion  # noqa: E402
from core.objects import about, carry, fit_merged, invert, mirrored, residual  # noqa: E402
from core.pipeline import analyze  # noqa: E402
from core.segment import display_gray, find_blobs, moving_mask  # noqa: E402
from core.settings import EstimateSettings  # noqa: E402
from core.track import BlobMotion  # noqa: E402
import synth_motion as sm  # noqa: E402
from synth import write_frames  # noqa: E402


def _epe(field: np.ndarray, truth: np.ndarray, on: np.ndarray) -> float:
    return float(np.linalg.norm(field - truth, axis=-1)[on].mean())


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """The crossing cards analysed as a shot with the true plate: (shot, cache)."""
    shot = sm.crossing_pair()
    root = tmp_path_factory.mktemp("crossing")
    write_frames(root / "f", shot.frames, dtype="uint16")
    write_frames(root / "p", [shot.plate], prefix="plate", dtype="uint16")
    est = EstimateSettings(plate=str(root / "p" / "plate0001.png"))
    return shot, analyze(open_sequence(root / "f"), est, root / "cache")


def test_crossing_objects_both_move_right_while_merged(crossing):
    shot, cache = crossing
    merged = []
    errs = {0: [], 1: []}
    for i in range(len(shot.frames)):
        fm = cache.load(i)
        if len(find_blobs(fm.mask)[1]) != 1:
            continue
        merged.append(i)
        for field, j in ((fm.forward, i + 1), (fm.backward, i - 1)):
            for k in range(2):          # 0: the back card, 1: the front card
                on = shot.masks[i][k] & fm.mask
                assert on.sum() > 500
                err = _epe(field, shot.true_field(i, j, k), on)
                print(f"frame {i} -> {j}, card {k}: EPE {err:.2f} px")
                errs[k].append(err)
                assert err <= 8.0
    assert merged == list(range(2, 8))  # the cards are one silhouette in frames 2-7
    # each card's mean end-point error while merged (measured: back card 2.1 px, the part
    # covered in the next frame guessed from its neighbours; front card 0.7 px)
    assert float(np.mean(errs[0])) <= 2.5
    assert float(np.mean(errs[1])) <= 1.5


def test_merged_blob_gets_one_motion_per_object():
    # frame 2 (merged) to 1 (apart), with the motions of pair 1 -> 2 inverted (what the
    # pipeline carries): the tracker matches the merged blob to the back card alone; the fit
    # gives the front card its own
    shot = sm.crossing_pair()
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    st = EstimateSettings()
    p12 = estimate_motion(shot.frames[1], masks[1], shot.frames[2], masks[2], st)
    assert len(p12.rigid) == 2
    pm = estimate_motion(shot.frames[2], masks[2], shot.frames[1], masks[1], st,
                         carry=[invert(m) for m in p12.rigid])
    assert len(pm.blobs) == 1 and not pm.unexplained
    assert pm.objects is not None and len(np.unique(pm.objects[masks[2]])) == 2
    errs = []
    for k in range(2):
        on = shot.masks[2][k] & masks[2]
        errs.append(_epe(pm.field, shot.true_field(2, 1, k), on))
        assert errs[-1] < 0.5
    # without the carried motions the pair has one rigid motion (the back card's) and the
    # front card is left to the flow
    alone = estimate_motion(shot.frames[2], masks[2], shot.frames[1], masks[1], st)
    assert alone.objects is None
    on = shot.masks[2][1] & masks[2]
    assert _epe(alone.field, shot.true_field(2, 1, 1), on) > 3 * errs[1]


def test_fit_merged_assigns_pixels_to_the_motion_that_explains_them():
    shot = sm.crossing_pair()
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    gray = [display_gray(f) for f in shot.frames]
    labels, blobs = find_blobs(masks[3])
    (blob,) = blobs
    truth = []
    for k in range(2):
        m = shot.placements[4][k] @ np.linalg.inv(shot.placements[3][k])
        c = blob.centroid
        p = m @ np.array([c[0], c[1], 1.0])
        truth.append(BlobMotion(0, 0.0, (p[0] - c[0], p[1] - c[1]), c, 1.0, True))
    _, blobs_b = find_blobs(masks[4])
    fit = fit_merged(gray[3], labels, blob, gray[4], masks[4], blobs_b, truth)
    assert fit is not None
    choice, ok, field, used = fit
    x, y, w, h = blob.bbox
    for k in range(2):
        seen = shot.masks[3][k][y:y + h, x:x + w] & ok
        assert float((choice[seen] == k).mean()) > 0.97
    # a wrong candidate alone explains too little of the blob
    wrong = BlobMotion(0, 0.0, (4.0, 9.0), blob.centroid, 1.0, True)
    assert fit_merged(gray[3], labels, blob, gray[4], masks[4], blobs_b, [wrong], peels=0) is None


def test_blobs_of_one_rigid_object_share_its_motion():
    # a textured blade and a flat round cap that the plate separates, turning together about a
    # pivot: alone, the cap's turn cannot be seen (flat, round), so it took a wrong one
    shot = sm.blade_and_cap()
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    st = EstimateSettings()
    for i, j in ((0, 1), (1, 0), (1, 2), (2, 1)):
        assert len(find_blobs(masks[i])[1]) == 2
        pm = estimate_motion(shot.frames[i], masks[i], shot.frames[j], masks[j], st)
        blade, cap = pm.blobs
        assert blade.matched and cap.matched
        step = math.radians(24.0) * (j - i)
        assert blade.angle == pytest.approx(step, abs=math.radians(1.0))
        # one rigid motion (within half a degree and half a pixel): the cap's is the blade's,
        # expressed about the cap's centroid
        assert cap.angle == pytest.approx(blade.angle, abs=math.radians(0.5))
        moved = about(blade, find_blobs(masks[i])[1][1])
        assert cap.translation == pytest.approx(moved.translation, abs=0.5)
        for k in range(2):
            on = shot.masks[i][k] & masks[i]
            assert _epe(pm.field, shot.true_field(i, j, k), on) < 0.5


def test_residual_tells_the_true_motion_from_a_shifted_one():
    shot = sm.translating_square(step=(12.0, 3.0))
    masks = [moving_mask(f, shot.plate) for f in shot.frames]
    gray = [display_gray(f) for f in shot.frames]
    ys, xs = np.nonzero(shot.masks[0])
    c = (float(xs.mean()), float(ys.mean()))
    true = BlobMotion(1, 0.0, (12.0, 3.0), c, 1.0, True)
    off = BlobMotion(1, 0.0, (15.0, 3.0), c, 1.0, True)
    r_true = residual(gray[0], gray[1], masks[1], true, xs.astype(float), ys.astype(float))
    r_off = residual(gray[0], gray[1], masks[1], off, xs.astype(float), ys.astype(float))
    assert np.nanmean(r_true) < 0.01 < np.nanmean(r_off)
    # the inverse motion takes frame 1 back to frame 0
    back = invert(true)
    assert back.translation == (-12.0, -3.0) and back.centroid == (c[0] + 12.0, c[1] + 3.0)


def test_carry_mirrors_the_frames_own_other_side():
    m = BlobMotion(1, 0.1, (6.0, -2.0), (50.0, 40.0), 0.9, True)
    fwd = carry({(5, 6): [m], (4, 5): [m], (5, 7): [m]}, 5, 4)   # only frame 5's own pairs
    assert len(fwd) == 2
    assert fwd[0] == mirrored(m)
    assert fwd[1].translation == pytest.approx((-3.0, 1.0)) and fwd[1].angle == pytest.approx(-0.05)
    assert carry({(5, 4): [m]}, 5, 6)[0].translation == (-6.0, 2.0)
    assert carry({(5, 4): [m]}, 5, 3) == []                        # the same side: nothing
