"""Where the neighbour frames hold a pixel's colour nothing left it over the exposure: the clean
plate never shows there (a plate that is wrong where an object lingered draws no outline, no
patch), and a static backdrop outside the object's reach comes out as it went in."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from core.cache import FrameMotion, MotionCache, revealed_region
from core.colour import srgb_to_linear
from core.compose import smear_frame
from core.confidence import revealed
from core.frames_io import open_sequence
from core.pipeline import analyze, render_frame
from core.segment import display_rgb
from core.settings import EstimateSettings, RenderSettings
from synth import texture, write_png_sequence

H, W = 80, 160
X0, X1, Y0, Y1 = 50, 90, 20, 60      # a plain 40 x 40 card
V = 6                                 # px/frame to the right
NOISE = 0.004                         # display range, about 1 level of 255


def _three(shift: int = 0):
    """Frames i-1, i, i+1 (linear) of a plain card moving V px right over a textured backdrop
    with noise of NOISE in the display, the camera panning so that the backdrop moves
    ``shift`` px left per frame (the card V - shift on screen), and frame i's card mask."""
    rng = np.random.default_rng(3)
    bg = texture(H, W + 4 * abs(shift) + 2, 4, 0.2, 0.7)
    out = []
    for k in (-1, 0, 1):
        x0 = abs(shift) * 2 + shift * k
        f = bg[:, x0:x0 + W].copy()
        f[Y0:Y1, X0 + (V - shift) * k:X1 + (V - shift) * k] = (0.05, 0.04, 0.03)
        d = display_rgb(f) + rng.normal(0.0, NOISE, f.shape)
        out.append(srgb_to_linear(np.clip(d, 0.0, 1.0)).astype(np.float32))
    mask = np.zeros((H, W), bool)
    mask[Y0:Y1, X0:X1] = True
    return out, mask


@pytest.mark.parametrize("shift", [0, 3])
def test_only_what_an_object_leaves_or_enters_is_revealed(shift):
    (a, b, c), mask = _three(shift)
    where = revealed_region(mask)
    # frame i's pixel x is at x + shift in frame i-1 and x - shift in frame i+1 (a pan)
    g_prev = np.array([[1.0, 0.0, shift], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    g_next = np.array([[1.0, 0.0, -shift], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    cams = (g_prev, g_next) if shift else (None, None)
    r = revealed(display_rgb(b), [(display_rgb(a), cams[0]), (display_rgb(c), cams[1])],
                 NOISE, where)
    rows = slice(Y0 + 2, Y1 - 2)
    # the card covers x in [X0 + V, X1 - V) in all three frames, the camera's motion taken
    # out (a plain colour: held)
    lo, hi = X0 + V, X1 - V
    assert r[rows, lo + 1:hi - 1].max() == 0.0
    # it leaves [X0, lo) by frame i+1 and enters [hi, X1) after i-1: revealed
    assert r[rows, X0:lo - 1].min() == 1.0
    assert r[rows, hi + 1:X1].min() == 1.0
    # the static backdrop around it is held; beyond the ring nothing is said (1)
    ring = where & ~cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    ring[:, :X0], ring[:, X1:] = False, False   # above and below the card
    assert np.mean(r[ring] == 0.0) > 0.99
    assert (r[~where] == 1.0).all()


def test_a_wrong_plate_never_shows_where_the_object_stays():
    (a, b, c), mask = _three()
    # the mask also holds a strip of plain static backdrop below the card, given the card's
    # motion, where the plate is wrong (something lingered there in the shot: a ghost)
    strip = (slice(Y1, Y1 + 6), slice(X0 - 12, X1 + 12))
    for f in (a, b, c):
        f[strip] = 0.3
    mask = mask.copy()
    mask[strip] = True
    fwd = np.zeros((H, W, 2), np.float32)
    fwd[mask] = (V, 0.0)
    plate = b.copy()
    plate[strip] = 0.9
    rnd = RenderSettings(shutter=1.0 / 24, fps=24, shadows=False)
    r = revealed(display_rgb(b), [(display_rgb(a), None), (display_rgb(c), None)],
                 NOISE, revealed_region(mask))
    held = smear_frame(b, FrameMotion(mask, fwd, -fwd, revealed=r), plate, rnd)
    plain = smear_frame(b, FrameMotion(mask, fwd, -fwd), plate, rnd)
    lift = lambda out: float(np.abs(display_rgb(out[strip]) - display_rgb(b[strip])).max())
    assert lift(plain) > 0.1            # without it the wrong plate shows where the strip "left"
    assert lift(held) <= 2.0 / 255.0


def _shot(tmp_path):
    """A dark textured card moving 3 px/frame over a noisy textured backdrop, with a soft
    shadow of its own that moves with it; the card covers its middle in most frames, so the
    median plate holds parts of it there (as a hand that lingers does)."""
    n, h, w, v = 9, 120, 240, 3
    rng = np.random.default_rng(1)
    bg = texture(h, w, 5, 0.25, 0.6, cell=8)
    card = texture(36, 30, 7, 0.02, 0.08, cell=6)
    frames = []
    for k in range(n):
        x = 60 + v * k
        sh = np.zeros((h, w), np.float32)
        cv2.rectangle(sh, (x + 6, 40), (x + 40, 80), 1.0, -1)
        f = bg * (1.0 - 0.35 * cv2.GaussianBlur(sh, (0, 0), 5.0))[..., None]
        f[30:66, x:x + 30] = card
        frames.append(np.clip(f + rng.normal(0.0, NOISE, f.shape), 0.0, 1.0).astype(np.float32))
    write_png_sequence(tmp_path / "in", frames)
    return open_sequence(str(tmp_path / "in"))


def test_nothing_beyond_the_object_and_its_shadow_changes(tmp_path):
    seq = _shot(tmp_path)
    cache = analyze(seq, EstimateSettings(), tmp_path / "cache")
    rnd = RenderSettings(shutter=0.5 / 24, fps=24)
    worst = 0.0
    for i in range(1, len(seq) - 1):
        m = cache.load(i)
        assert m.revealed is not None and m.revealed.shape == m.mask.shape
        inp = display_rgb(seq.read(i))
        out = display_rgb(render_frame(seq, cache, i, rnd))
        # the object's and its shadow's reach: what changes between frames, grown by 3 px
        moving = np.zeros(m.mask.shape, bool)
        for j in (i - 1, i + 1):
            moving |= np.abs(display_rgb(seq.read(j)) - inp).max(axis=2) > 0.02
        reach = cv2.dilate(moving.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        worst = max(worst, float(np.abs(out - inp).max(axis=2)[~reach].max()))
    print(f"largest change beyond the object's reach: {worst * 255:.2f} levels")
    # (8.0 levels where the plate fills as it is; a plate within the noise of the frame may
    # stand in for it, a few levels)
    assert worst <= 6.0 / 255.0


def test_revealed_survives_the_cache(tmp_path):
    (a, b, c), mask = _three()
    r = revealed(display_rgb(b), [(display_rgb(a), None), (display_rgb(c), None)], NOISE,
                 revealed_region(mask))
    cache = MotionCache(tmp_path, "k")
    z = np.zeros((H, W, 2), np.float32)
    cache.save(0, FrameMotion(mask, z, z, revealed=r))
    back = cache.load(0).revealed
    assert np.abs(back - r).max() <= 0.5 / 255.0 + 1e-6
    half = cache.load(0).resized((W // 2, H // 2)).revealed
    assert half.shape == (H // 2, W // 2)
