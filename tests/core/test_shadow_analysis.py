"""Cast shadows separated at analysis (core.shadow.separate_shadows / track_shadows, called by
core.pipeline.analyze): the cache carries each frame's shadow and the shadow's own motion, a
render from the cache searches nothing, and an object touching its shadow is tracked without
it (a rolling ball and the shadow it casts on the floor)."""

import cv2
import numpy as np
import pytest

import core.shadow as shadow_module
from core.cache import FrameMotion, MotionCache
from core.compose import render_inputs, smear_frame
from core.frames_io import open_sequence
from core.pipeline import analyze, render_frame
from core.settings import EstimateSettings, RenderSettings
from core.shadow import ShadowLayer, darkness, match_region
from synth import texture, write_frames

H, W = 192, 400
R = 22                      # ball radius (pixels)
STEP = 30.0                 # ball and shadow travel (pixels / frame, to the right)
TURN = 0.35 * STEP / R      # ball turn (radians / frame, clockwise; 27 degrees): rolls, slipping
K = 0.4                     # shadow attenuation (linear light)
N = 7


def _ball_scene():
    """A textured ball rolling right over a textured floor, its cast shadow (an ellipse
    darkening the floor by K) touching it from below-right. Returns frames (linear RGB), ball
    masks, visible shadow masks, the ball's true forward / backward fields, the plate."""
    plate = texture(H, W, seed=7, lo=0.15, hi=0.6, cell=8)
    tex = texture(2 * R + 9, 2 * R + 9, seed=21, lo=0.2, hi=0.95, cell=5) * \
        np.array([1.0, 0.6, 0.3], np.float32)
    yy, xx = np.mgrid[0:H, 0:W]
    frames, balls, shadows, fwd, bwd = [], [], [], [], []
    for i in range(N):
        cx, cy = 60.0 + STEP * i, 90.0
        f = plate.copy()
        sh = ((xx - (cx + 0.7 * R)) / (1.3 * R)) ** 2 + ((yy - (cy + R)) / (0.3 * R)) ** 2 <= 1.0
        f[sh] *= K
        ball = (xx - cx) ** 2 + (yy - cy) ** 2 <= R * R
        c = (tex.shape[1] - 1) / 2.0
        M = cv2.getRotationMatrix2D((c, c), -np.degrees(TURN * i), 1.0)
        M[:, 2] += (cx - c, cy - c)
        f[ball] = cv2.warpAffine(tex, M, (W, H), flags=cv2.INTER_LINEAR)[ball]
        frames.append(f.astype(np.float32))
        balls.append(ball)
        shadows.append(sh & ~ball)
        dx, dy = xx - cx, yy - cy
        for out, s in ((fwd, 1.0), (bwd, -1.0)):   # turn about the centre, then travel
            ca, sa = np.cos(s * TURN), np.sin(s * TURN)
            out.append(np.stack([cx + s * STEP + ca * dx - sa * dy - xx,
                                 cy + sa * dx + ca * dy - yy], -1).astype(np.float32))
    return frames, balls, shadows, fwd, bwd, plate


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ball")
    frames, balls, shadows, fwd, bwd, plate = _ball_scene()
    write_frames(tmp / "shot", frames, dtype="uint16")
    write_frames(tmp / "plate", [plate], dtype="uint16")
    seq = open_sequence(tmp / "shot")
    est = EstimateSettings(plate=str(sorted((tmp / "plate").iterdir())[0]))
    cache = analyze(seq, est, tmp / "cache")
    return seq, cache, balls, shadows, fwd, bwd


def test_the_ball_and_its_shadow_are_tracked_apart(analysed):
    """The ball alone is matched (end-point error <= 2 px over the ball, both directions),
    the shadow moves by its own match; tracked as one blob with its shadow the ball comes out
    5-7 px wrong on average."""
    seq, cache, balls, shadows, fwd, bwd = analysed
    errors = []
    for i in range(1, N - 1):
        m = cache.load(i)
        ball, sh = balls[i], shadows[i]
        assert m.shadow is not None
        assert m.shadow[sh].mean() > 0.7                 # the visible shadow is found
        assert m.shadow[ball].mean() < 0.03              # the ball is not taken for it
        assert not (m.shadow & ~m.mask).any()
        found = m.shadow & sh
        assert np.abs(m.forward[found] - (STEP, 0.0)).max() < 0.5
        assert np.abs(m.backward[found] + (STEP, 0.0)).max() < 0.5
        e = [float(np.hypot(*(got[ball] - want[ball]).T).mean())
             for got, want in ((m.forward, fwd[i]), (m.backward, bwd[i]))]
        assert max(e) < 3.0, (i, e)
        errors += e
    assert np.mean(errors) <= 2.0, errors


def test_a_render_from_the_cache_searches_no_shadow(analysed, monkeypatch):
    """The render takes the shadow and its motion from the cache: with the shadow search
    disabled it gives the same pixels, and those are what finding and tracking the shadow at
    render time (a motion without a cached shadow) gives."""
    seq, cache, *_ = analysed
    rnd = RenderSettings(shutter=1 / 24.0, fps=24.0, shadows=True)
    i = 3
    frame, motion, plate, _ = render_inputs(seq, cache, i, rnd)
    nbs = tuple((seq.read(j), cache.load(j).mask) for j in (i - 1, i + 1))
    searched = smear_frame(frame, FrameMotion(motion.mask, motion.forward, motion.backward,
                                              motion.beyond), plate, rnd, None, nbs)
    half = render_frame(seq, cache, i, rnd, scale=0.5)

    def no_search(*a, **k):
        raise AssertionError("the render searched for a shadow")
    for name in ("shadow_mask", "shadow_motions", "match_region", "_match", "_track"):
        monkeypatch.setattr(shadow_module, name, no_search)
    out = render_frame(seq, cache, i, rnd)
    off = render_frame(seq, cache, i, RenderSettings(shutter=1 / 24.0, fps=24.0, shadows=False))
    assert np.abs(out - off).max() > 0.05               # the shadow layers were used
    # alike but for the slivers of the ball the shadow cuts off (shadow at analysis only)
    differ = np.abs(out - searched).max(axis=2) > 2e-3
    assert differ.mean() < 0.005 and np.abs(out - searched).mean() < 1e-4
    np.testing.assert_array_equal(render_frame(seq, cache, i, rnd, scale=0.5), half)


def test_the_cache_keeps_the_shadow(tmp_path):
    rng = np.random.default_rng(3)
    mask = np.zeros((40, 60), bool)
    mask[5:30, 10:50] = True
    sh = mask & (rng.random(mask.shape) > 0.5)
    f = np.where(mask[..., None], rng.normal(size=(40, 60, 2)), 0).astype(np.float32)
    cache = MotionCache(tmp_path, "k")
    cache.save(0, FrameMotion(mask, f, -f, shadow=sh))
    cache.save(1, FrameMotion(mask, f, -f))
    got = cache.load(0)
    np.testing.assert_array_equal(got.shadow, sh)
    assert cache.load(1).shadow is None               # not looked for
    small = got.resized((30, 20))
    assert small.shadow.shape == (20, 30) and not (small.shadow & ~small.mask).any()
    assert small.shadow.any()


@pytest.mark.parametrize("predict", [None, (10.0, 0.0), (-30.0, 25.0)])
def test_match_region_coarse_and_windowed(predict):
    """A large shadow region is found at the same sub-pixel offset by the coarse search over
    the whole neighbour (no prediction, or a prediction far off) and by the windowed search
    around a prediction near it."""
    plate = texture(160, 240, seed=5, lo=0.2, hi=0.7, cell=6)
    sh_a = np.zeros((160, 240), bool)
    sh_a[40:110, 30:120] = True
    move = (17, 9)
    sh_b = np.roll(np.roll(sh_a, move[1], axis=0), move[0], axis=1)
    fa, fb = plate.copy(), plate.copy()
    fa[sh_a] *= 0.4
    fb[sh_b] *= 0.4
    da, db = darkness(fa, plate, sh_a), darkness(fb, plate, sh_b)
    mv, score = match_region(da, sh_a, ShadowLayer(db), predict)
    assert score > 0.95
    assert np.allclose(mv, move, atol=0.25)


@pytest.mark.parametrize("interp", ["linear", "curved"])
@pytest.mark.parametrize("shutter_frames", [0.5, 2.0])
def test_the_attenuation_smeared_on_the_shadow_window_is_the_whole_frame_one(interp,
                                                                              shutter_frames):
    """shadow_layers smears the attenuation on the shadow's window only (a shadow near the
    frame edge, moving past it during a long shutter): the pixels of the whole-frame smear."""
    from core.shadow import attenuation, shadow_layers, smear_attenuation
    plate = texture(120, 200, seed=7, lo=0.15, hi=0.6, cell=8)
    f = plate.copy()
    sh = np.zeros((120, 200), bool)
    sh[30:66, 150:186] = True
    f[sh] *= 0.35
    fw = np.zeros((120, 200, 2), np.float32)
    fw[sh] = (20.0, 3.0)
    rnd = RenderSettings(shutter=shutter_frames / 24.0, fps=24.0, interp=interp)
    _, att, _ = shadow_layers(f, plate, FrameMotion(sh, fw, -fw, shadow=sh), rnd)
    whole = smear_attenuation(attenuation(f, plate), sh, fw, -fw, rnd.shutter_frames, interp,
                              rigid=False)
    assert (att < 0.99).sum() > sh.sum()                # smeared beyond the shadow
    np.testing.assert_array_equal(att, whole)
