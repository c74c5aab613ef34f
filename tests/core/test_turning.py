"""A turning part the moving mask misses (a hub turning in place, always in the plate) is found
from the motion of the blades around it (core.turning), through the whole analysis."""

from __future__ import annotations

import os
import sys

import cv2
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from core.frames_io import open_sequence  # noqa: E402
from core.pipeline import analyze  # noqa: E402
from core.settings import EstimateSettings  # noqa: E402
from synth import write_frames  # noqa: E402
import synth_motion as sm  # noqa: E402

N = 5


def _analysed(tmp_path, shot):
    paths = write_frames(tmp_path / "in", shot.frames)
    return analyze(open_sequence([str(p) for p in paths]), EstimateSettings(), tmp_path / "c")


def _hub(shot, i: int) -> np.ndarray:
    """The hub's pixels in frame i, 2 px in from its rim (anti-aliased edge left out)."""
    disc = np.zeros(shot.masks[i].shape, np.uint8)
    cv2.circle(disc, (160, 120), sm.HUB_RADIUS - 2, 1, -1)
    return disc > 0


def _hub_field(shot, i: int, j: int) -> np.ndarray:
    m = shot.hub_placements[j] @ np.linalg.inv(shot.hub_placements[i])
    h, w = shot.masks[i].shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.stack([m[0, 0] * xs + m[0, 1] * ys + m[0, 2] - xs,
                     m[1, 0] * xs + m[1, 1] * ys + m[1, 2] - ys], -1).astype(np.float32)


@pytest.fixture(scope="module")
def turning(tmp_path_factory):
    shot = sm.rotor(n=N, turning_hub=True)
    return shot, _analysed(tmp_path_factory.mktemp("turning"), shot)


@pytest.mark.parametrize("i", range(1, N - 1))
def test_a_hub_turning_in_place_is_found_and_turns(turning, i):
    shot, cache = turning
    fm = cache.load(i)
    hub = _hub(shot, i)
    # the plate holds the hub (its silhouette never moves): the blades alone are segmented,
    # the hub is found from their motion
    assert float(fm.mask[hub].mean()) > 0.9
    for fld, j in ((fm.forward, i + 1), (fm.backward, i - 1)):
        true = _hub_field(shot, i, j)
        assert np.abs(true[hub]).max() > 15.0          # its rim moves ~18 px a frame
        err = np.linalg.norm(fld - true, axis=-1)[hub & fm.mask]
        assert err.mean() < 1.5
    # nothing of the backdrop between the blades is taken with them
    blades = np.zeros_like(hub)
    for a in shot.parts[i]:
        blades |= cv2.warpAffine(np.ones((22, 64), np.float32), a[:2], hub.shape[::-1]) > 0
    near = cv2.dilate((blades | _hub(shot, i)).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    assert np.count_nonzero(fm.mask & ~near) < 0.02 * np.count_nonzero(fm.mask)


def test_a_still_flat_hub_is_left_in_the_backdrop(tmp_path):
    shot = sm.rotor(n=3)              # the hub a flat disc of the backdrop
    fm = _analysed(tmp_path, shot).load(1)
    hub = _hub(shot, 1)
    assert float(fm.mask[hub].mean()) < 0.05


def test_turning_parts_needs_a_turning_group():
    from core.segment import find_blobs
    from core.turning import turning_parts
    shot = sm.translating_square()
    g8 = [np.clip(f.mean(axis=2) ** (1 / 2.2) * 255, 0, 255).astype(np.uint8) for f in shot.frames]
    labels, blobs = find_blobs(shot.masks[1])
    assert turning_parts(g8[1], g8[2], g8[0], shot.masks[1], labels, blobs,
                         shot.true_field(1, 2), shot.true_field(1, 0)) is None
