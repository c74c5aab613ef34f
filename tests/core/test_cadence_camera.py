"""Holds per object under a moving camera and beside other motion (core.cadence): a square on
twos filmed by a camera panning on ones, and a prop that rests, then moves on twos, beside a
square on ones. Known answers: the velocities (pixels per frame) the analysis must cache, the
blur length they give, and which frames of a hold render alike."""

import cv2
import numpy as np
import pytest

import synth_camera as SC
from core.cadence import HoldFinder, report
from core.frames_io import open_sequence
from core.pipeline import analyze, render_frame
from core.settings import EstimateSettings, RenderSettings
from synth import rigid_sequence, write_frames
from synth_smear import psnr

W, H = 256, 192
N = 10
PAN = 6.0            # the view moves 6 px/frame right over the world: the backdrop -6 px on screen
STEP = 24.0          # the square's pose changes by 24 world px every two frames (12 px/frame)
SIDE = 28
X0, Y0 = 180.0, 160.0  # the square's first world position (screen x 60, y 60)


def world_x(i: float) -> float:
    """The square's world x at frame i, on twos (pose k = frames 2k, 2k + 1)."""
    return X0 + STEP * (int(i) // 2)


def view(t: float) -> np.ndarray:
    return SC.translate(120.0 + PAN * t, 100.0)


def film_frame(world, t: float, square_x: float) -> np.ndarray:
    return SC.film(world, [view(t)], (W, H), [((square_x, Y0), (0.0, 0.0), SIDE, 3)]).frames[0]


@pytest.fixture(scope="module")
def twos_pan(tmp_path_factory):
    d = tmp_path_factory.mktemp("twos_pan")
    world = SC.world_texture()
    frames = [film_frame(world, i, world_x(i)) for i in range(N)]
    write_frames(d / "shot", frames, ".exr")
    seq = open_sequence(d / "shot")
    return d, world, seq, analyze(seq, EstimateSettings(), d / "cache")


def square_mask(i: int) -> np.ndarray:
    m = np.zeros((H, W), bool)
    x = int(round(world_x(i) - 120.0 - PAN * i))
    m[int(Y0 - 100):int(Y0 - 100) + SIDE, x:x + SIDE] = True
    return m


def test_hold_under_a_pan_is_found_after_the_camera(twos_pan):
    """The whole frame changes every frame (the pan), yet the square holds its pose for two:
    found per object once the previous frame is brought to the frame's view."""
    d, world, seq, cache = twos_pan
    grays = [cv2.cvtColor(np.clip(seq.read(j)[..., :3], 0, 1), cv2.COLOR_RGB2GRAY) ** (1 / 2.2)
             for j in range(N)]
    cam = [view(j) for j in range(N)]

    def camera(a, b):
        return np.linalg.inv(cam[b]) @ cam[a]
    region = ((slice(55, 95), slice(55, 95)), square_mask(2)[55:95, 55:95])
    seeing = HoldFinder(N, lambda j: grays[j], 64, camera)
    blind = HoldFinder(N, lambda j: grays[j], 64)
    assert seeing.held(3, region, 2) and not seeing.held(2, region, 2)
    assert not seeing.held(3)                 # the whole frame never holds under a pan
    assert not blind.held(3, region, 2)       # without the camera, the pan looks like a move
    assert seeing.run(2, region) == (2, 3)


def test_object_on_twos_under_a_pan_on_ones(twos_pan):
    d, world, seq, cache = twos_pan
    v_screen = STEP / 2 - PAN                      # 12 px/frame of its own, -6 of the camera
    for i in range(N):
        m = cache.load(i)
        assert m.camera is not None and m.camera.moving
        assert not m.cadence.held, i                # the frame changes (the camera moves)
        assert m.cadence.objects == (2,), (i, m.cadence.objects)
        sel = m.mask & square_mask(i)
        assert sel.sum() > 0.8 * SIDE * SIDE, i
        if i < N - 2:
            fx = float(np.median(m.forward[sel, 0]))
            assert abs(fx - v_screen) < 0.5, (i, fx)
        if i >= 2:
            bx = float(np.median(m.backward[sel, 0]))
            assert abs(bx + v_screen) < 0.5, (i, bx)
    lines = report(cache, seq.numbers, list(range(N)), 24.0)
    assert lines == [f"on ones: 24 poses/s, frames 1-{N}; objects on twos"]


def exposure(world, i: int, shutter_frames: float, steps: int = 32) -> np.ndarray:
    """What a camera panning on ones records at frame i of the square's pose filmed at the pose
    rate: the view moves on, the square moves on from its pose at its pose velocity."""
    acc = np.zeros((H, W, 3), np.float64)
    for k in range(steps):
        u = (k + 0.5) / steps * shutter_frames - 0.5 * shutter_frames
        acc += film_frame(world, i + u, world_x(i) + STEP / 2 * u)
    return (acc / steps).astype(np.float32)


def test_both_frames_of_a_hold_under_a_pan_blur_at_the_pose_rate(twos_pan, tmp_path):
    """Blur length = shutter x (own displacement per pose / pose interval + the camera's per
    frame): each frame is close to the ideal exposure, far closer than the same shot analysed
    without holds (whose copies alternate -6 / +18 px/frame) and than the sharp frame."""
    d, world, seq, cache = twos_pan
    rnd = RenderSettings(shutter=1 / 24, fps=24)       # a whole frame open: a 6 px smear
    plain = analyze(seq, EstimateSettings(holds=False), tmp_path / "plain")
    for i in range(2, N - 2):
        ideal = exposure(world, i, rnd.shutter_frames)
        near = cv2.dilate(square_mask(i).astype(np.uint8), np.ones((21, 21), np.uint8)) > 0
        got = render_frame(seq, cache, i, rnd)[..., :3]
        old = render_frame(seq, plain, i, rnd)[..., :3]
        p, p_old = psnr(got[near], ideal[near]), psnr(old[near], ideal[near])
        p_sharp = psnr(seq.read(i)[..., :3][near], ideal[near])
        assert p > 40.0 and p > p_old + 8.0 and p > p_sharp + 8.0, (i, p, p_old, p_sharp)


def test_prop_resting_then_on_twos_beside_a_square_on_ones(tmp_path):
    """Mixed cadence per object, locked off: a prop rests for frames 0-4 (a still: no blur,
    not reported) and then moves on twos (30 px per pose) while a square moves on ones
    (12 px/frame) all along."""
    side = 32
    a = rigid_sequence(W, H, [(40.0 + 12.0 * i, 48.0) for i in range(N)], [0.0] * N,
                       (side / 2, side / 2), seed=1)
    px = [60.0] * 5 + [90.0, 90.0, 120.0, 120.0, 150.0]
    b = rigid_sequence(W, H, [(x, 140.0) for x in px], [0.0] * N, (side / 2, side / 2),
                       plate=a.plate, seed=2)
    frames = [np.where(b.masks[i][..., None], b.frames[i], a.frames[i]).astype(np.float32)
              for i in range(N)]
    write_frames(tmp_path / "shot", frames, dtype="uint16")
    write_frames(tmp_path / "plate", [a.plate], dtype="uint16", prefix="plate")
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EstimateSettings(plate=str(tmp_path / "plate" / "plate0001.png")),
                    tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 24, fps=24)
    top = np.zeros((H, W), bool)
    top[:H // 2] = True
    outs = [render_frame(seq, cache, i, rnd) for i in range(N)]
    for i in range(N):
        m = cache.load(i)
        fa = float(np.median(m.forward[m.mask & top, 0])) if m.forward is not None else None
        prop = m.mask & ~top
        assert prop.sum() > 0.8 * side * side, i
        fb = float(np.median(m.forward[prop, 0])) if m.forward is not None else None
        bb = float(np.median(m.backward[prop, 0])) if m.backward is not None else None
        if i < N - 1:
            assert abs(fa - 12.0) < 0.5, (i, fa)
        if i <= 3:
            # resting: no motion, the prop comes out as it was shot; only the square moves
            assert abs(fb) < 0.25 and abs(bb or 0.0) < 0.25, (i, fb, bb)
            assert m.cadence.objects == (1,), (i, m.cadence.objects)
            assert np.abs(outs[i][~top] - seq.read(i)[~top]).max() < 0.01, i
            assert np.abs(outs[i][top] - seq.read(i)[top]).max() > 0.1, i
        if 5 <= i < N - 2:
            assert abs(fb - 15.0) < 0.5, (i, fb)
            assert sorted(m.cadence.objects) == [1, 2], (i, m.cadence.objects)
        if i >= 7:
            assert abs(bb + 15.0) < 0.5, (i, bb)
        if i in (6, 8):
            # the prop's hold renders alike in both frames; the square on ones does not
            assert psnr(outs[i][~top], outs[i - 1][~top]) > 60.0, i
            assert psnr(outs[i][top], outs[i - 1][top]) < 40.0, i
