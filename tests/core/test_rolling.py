"""A ball rolling without slipping, rendered exactly (an orthographic textured, lit sphere),
smeared from its true motion: its exposure and shading move with its silhouette, its texture
with its surface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.cache import FrameMotion
from core.coarse import RollingStart
from core.compose import smear_frame
from core.rolling import bands, rolling_parts
from core.settings import RenderSettings

H, W = 120, 200
R = 28.0
V = 20.0                         # px/frame to the right; the ball turns V / R rad/frame
C0 = (90.0, 60.0)
LIGHT = np.array([-0.5, -0.5, 0.7]) / np.linalg.norm([-0.5, -0.5, 0.7])
BACK = np.array([0.30, 0.32, 0.35], np.float32)


def _ball(t: float):
    """(RGB image (H, W, 3) linear, coverage (H, W)) of the ball at frame time t: the sun's
    shading fixed in the world, a checker on the body turned by V t / R about the vertical
    axis; 4 x 4 supersampled for the coverage and the colour."""
    ss = 4
    ys, xs = np.mgrid[0:H * ss, 0:W * ss].astype(np.float64)
    xs = (xs + 0.5) / ss - 0.5
    ys = (ys + 0.5) / ss - 0.5
    px, py = xs - (C0[0] + V * t), ys - C0[1]
    r2 = px * px + py * py
    inside = r2 < R * R
    pz = np.sqrt(np.maximum(R * R - r2, 0.0))
    phi = V * t / R
    # body coordinates: the world point turned back by phi about y
    bx = px * math.cos(phi) - pz * math.sin(phi)
    bz = px * math.sin(phi) + pz * math.cos(phi)
    k = math.pi / 9.0
    check = (np.sign(np.sin(k * bx) * np.sin(k * py) * np.sin(k * bz + 0.3)) > 0)
    albedo = np.where(check[..., None], [0.9, 0.55, 0.2], [0.95, 0.95, 0.9])
    n = np.stack([px, py, pz], -1) / R
    shade = 0.15 + 0.85 * np.clip(n @ LIGHT, 0.0, None)
    col = np.where(inside[..., None], albedo * shade[..., None], BACK)
    img = col.reshape(H, ss, W, ss, 3).mean(axis=(1, 3)).astype(np.float32)
    cov = inside.reshape(H, ss, W, ss).mean(axis=(1, 3))
    return img, cov


def _exposure(shutter: float, n: int = 48) -> np.ndarray:
    """The ball's exposure over u in [-s/2, s/2] frames (the truth)."""
    us = (np.arange(n) + 0.5) / n * shutter - 0.5 * shutter
    return np.mean([_ball(u)[0] for u in us], axis=0)


def _motion():
    """Frame 0's true motion: the rolling field (core.coarse.RollingStart) on the ball's mask,
    and its masks at frames -1 and +1."""
    frame, cov = _ball(0.0)
    mask = cov > 0.5
    ys, xs = np.nonzero(mask)
    fwd = np.zeros((H, W, 2), np.float32)
    bwd = np.zeros((H, W, 2), np.float32)
    fwd[ys, xs] = RollingStart(C0, R, (V, 0.0)).at(xs, ys)
    bwd[ys, xs] = RollingStart(C0, R, (-V, 0.0)).at(xs, ys)
    nbm = (_ball(-1.0)[1] > 0.5, _ball(1.0)[1] > 0.5)
    return frame, mask, fwd, bwd, nbm


def _region_rms(out: np.ndarray, truth: np.ndarray, sharp: np.ndarray) -> float:
    region = np.abs(truth - sharp).max(axis=2) > 1.0 / 255.0
    return float(np.sqrt(((out - truth) ** 2)[region].mean()))


def test_the_rolling_ball_is_found_with_its_silhouettes_translation():
    frame, mask, fwd, bwd, nbm = _motion()
    parts = rolling_parts(mask, fwd, bwd, lambda: nbm)
    assert len(parts) == 1
    assert parts[0].forward == pytest.approx((V, 0.0), abs=0.5)
    assert parts[0].backward == pytest.approx((-V, 0.0), abs=0.5)
    # the bands add up to the frame on the ball
    lo, hi = bands(frame, parts[0])
    assert np.allclose((lo + hi)[mask], frame[mask], atol=1e-6)


def test_a_sliding_ball_is_not_taken_as_rolling():
    frame, mask, _, _, nbm = _motion()
    slide = np.zeros((H, W, 2), np.float32)
    slide[mask] = (V, 0.0)
    assert rolling_parts(mask, slide, -slide, lambda: nbm) == []


@pytest.mark.parametrize("shutter", [0.5, 1.0])
def test_rolling_ball_exposure_follows_its_silhouette(shutter):
    frame, mask, fwd, bwd, nbm = _motion()
    truth = _exposure(shutter)
    plate = np.broadcast_to(BACK, (H, W, 3)).astype(np.float32)
    rnd = RenderSettings(shutter=shutter / 24.0, fps=24.0, shadows=False)
    with_parts = smear_frame(frame, FrameMotion(mask, fwd, bwd, neighbour_masks=nbm), plate, rnd)
    alone = smear_frame(frame, FrameMotion(mask, fwd, bwd), plate, rnd)
    e_with = _region_rms(with_parts, truth, frame)
    e_alone = _region_rms(alone, truth, frame)
    print(f"s={shutter}: region RMS {e_alone:.4f} -> {e_with:.4f}")
    assert e_with < 0.8 * e_alone
    # nothing of the ball beyond where its silhouette reaches over the exposure
    reach = int(math.ceil(C0[0] + R + V * shutter / 2)) + 2
    assert np.allclose(with_parts[:, reach:], plate[:, reach:], atol=1e-6)
