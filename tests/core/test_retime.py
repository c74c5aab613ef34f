"""Retiming to a new frame rate (core.retime): output times and names, in-between frames
against an analytic reference, on-frame outputs equal to the plain blur, the command line."""

import subprocess
from dataclasses import replace
import sys
from pathlib import Path

import numpy as np
import pytest

import synth_smear as S
from core.errors import LocusError
from core.frames_io import open_sequence, read_image
from core.pipeline import analyze, render_frame
from core.retime import output_names, output_times, retime_frame
from core.settings import EstimateSettings, RenderSettings
from synth import rigid_sequence, translating_square, write_frames

ROOT = Path(__file__).resolve().parents[2]
W, H, SIDE, V = 192, 128, 40, (32.0, 0.0)
START = (40.0, 64.0)


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    d = tmp_path_factory.mktemp("retime")
    s = translating_square(n=5, width=W, height=H, side=SIDE, start=START, velocity=V)
    write_frames(d / "shot", s.frames)
    seq = open_sequence(d / "shot")
    return seq, analyze(seq, EstimateSettings(), d / "cache"), s


def test_output_times():
    assert output_times(5, 12, 24) == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    assert output_times(5, 24, 12) == [0.0, 2.0, 4.0]
    # the whole duration: 5 frames at 12 fps last 10 frames at 24 fps
    assert output_times(5, 12, 24, whole=True) == [0.5 * k for k in range(10)]
    assert output_times(6, 10, 24, whole=True)[-1] < 6 and len(output_times(6, 10, 24, True)) == 15
    t = output_times(25, 24, 30)
    assert len(t) == 31 and abs(t[-1] - 24.0) < 1e-9 and abs(t[1] - 0.8) < 1e-12
    for bad in ((5, 0, 24), (5, 12, -1), (1, 12, 24)):
        with pytest.raises(LocusError):
            output_times(*bad)


def test_output_names(tmp_path):
    write_frames(tmp_path / "a", [np.zeros((8, 8, 3), np.float32)] * 2, prefix="shot_", start=7,
                 digits=3)
    seq = open_sequence(tmp_path / "a")
    assert output_names(seq, 3, ".png") == ["shot_0001.png", "shot_0002.png", "shot_0003.png"]


def test_in_between_frame_is_the_square_halfway_smeared(analysed):
    seq, cache, s = analysed
    rnd = RenderSettings(shutter=1 / 24, fps=12, shadows=False)   # half an input frame
    out = retime_frame(seq, cache, 1.5, rnd)
    # the truth: the square drawn halfway between frames 1 and 2, box-smeared over 0.5 frame
    mid = rigid_sequence(W, H, [(START[0] + 1.5 * V[0], START[1])], [0.0],
                         (SIDE / 2.0, SIDE / 2.0), seed=0)
    plate = cache.load_plate()  # the backdrop, as the written 8-bit frames give it
    a = mid.masks[0].astype(np.float32)
    ref = S.horizontal_box_reference(mid.frames[0] * a[..., None], a, plate, V[0],
                                     rnd.shutter_frames)
    region = np.abs(ref - plate).max(axis=2) > 1e-3
    psnr = S.psnr(out[region], ref[region])
    # neither input frame is anywhere near it
    far = max(S.psnr(seq.read(1)[region], ref[region]), S.psnr(seq.read(2)[region], ref[region]))
    print(f"in-between {psnr:.1f} dB, nearest input frame {far:.1f} dB")
    assert psnr > 30.0 and psnr > far + 10.0


def test_on_frame_output_is_the_plain_blur(analysed):
    seq, cache, _ = analysed
    rnd = RenderSettings(shutter=1 / 24, fps=12, shadows=False)
    np.testing.assert_allclose(retime_frame(seq, cache, 2.0, rnd), render_frame(seq, cache, 2, rnd),
                               atol=2e-5)


def test_time_outside_the_shot_is_an_error(analysed):
    seq, cache, _ = analysed
    with pytest.raises(LocusError, match="outside"):
        retime_frame(seq, cache, 5.0, RenderSettings(fps=12))
    with pytest.raises(LocusError, match="outside"):
        retime_frame(seq, cache, -0.5, RenderSettings(fps=12))
    with pytest.raises(LocusError, match="outside"):
        retime_frame(seq, cache, 3.0, RenderSettings(fps=12), span=(0, 2))


def run(*args):
    return subprocess.run([sys.executable, "-m", "core", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_cli_retime_writes_every_output_frame(analysed, tmp_path):
    seq, _, _ = analysed
    src = seq.paths[0].parent
    r = run("retime", src, tmp_path / "out", "--fps", "12", "--to-fps", "24", "--shutter", "1/48",
            "-q")
    assert r.returncode == 0, r.stderr
    files = sorted((tmp_path / "out").glob("frame_*.png"))
    assert [f.name for f in files] == [f"frame_{k:04d}.png" for k in range(1, 10)]
    img, _ = read_image(files[3])
    assert img.shape == (H, W, 3)


@pytest.mark.parametrize("args,message", [
    (["--to-fps", "0"], "--to-fps"),
    (["--fps", "-12"], "fps"),
    (["--frames", "1-3"], "whole shot"),
    (["--shutter", "0"], "shutter"),
])
def test_cli_retime_bad_input_writes_nothing(analysed, tmp_path, args, message):
    seq, _, _ = analysed
    out = tmp_path / "out"
    r = run("retime", seq.paths[0].parent, out, *args)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert not out.exists()


def _single_run_columns(img, plate, rows):
    """Column runs (start, end) where ``img`` differs from ``plate`` in ``rows``."""
    diff = np.abs(img[rows] - plate[rows]).max(axis=2).max(axis=0) > 0.01
    runs, start = [], None
    for x, on in enumerate(np.append(diff, False)):
        if on and start is None:
            start = x
        elif not on and start is not None:
            runs.append((start, x - 1))
            start = None
    return runs


def test_in_between_of_a_fast_object_is_where_it_is_then(tmp_path):
    """10 -> 24 fps: a 24 px square moving 48 px/frame (twice its size) is, at every in-between
    time, one square at its position then, smeared over the shutter."""
    side, v = 24, 48.0
    s = translating_square(n=4, width=256, height=96, side=side, start=(30.0, 48.0),
                           velocity=(v, 0.0), seed=5)
    write_frames(tmp_path / "shot", s.frames, dtype="uint16")
    write_frames(tmp_path / "p", [s.plate], dtype="uint16", prefix="plate")
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png")),
                    tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 48, fps=10, shadows=False)   # 0.21 input frames
    plate = cache.load_plate()
    rows = slice(40, 56)
    for t in output_times(4, 10, 24)[1:-1]:
        if abs(t - round(t)) < 1e-6:
            continue
        out = retime_frame(seq, cache, t, rnd)
        runs = _single_run_columns(out, plate, rows)
        assert len(runs) == 1, (t, runs)                     # shown once
        x = 30.0 + t * v                                     # where the square is at t
        mid = rigid_sequence(256, 96, [(x, 48.0)], [0.0], (side / 2, side / 2), seed=5)
        a = mid.masks[0].astype(np.float32)
        ref = S.horizontal_box_reference(mid.frames[0] * a[..., None], a, plate, v,
                                         rnd.shutter_frames)
        region = np.abs(ref - plate).max(axis=2) > 1e-3
        region |= np.abs(out - plate).max(axis=2) > 1e-3
        assert S.psnr(out[region], ref[region]) > 30.0, (t, S.psnr(out[region], ref[region]))


def test_retime_on_twos_makes_the_held_frame_an_in_between(tmp_path):
    """A shot on twos at 24 fps retimed to 24 fps: a pose's first frame is its blur, the second
    frame of the hold the square halfway to the next pose (motion on ones)."""
    step = 32.0
    xs = [40.0 + step * (k // 2) for k in range(8)]
    s = rigid_sequence(W, H, [(x, 64.0) for x in xs], [0.0] * 8, (SIDE / 2, SIDE / 2), seed=0)
    write_frames(tmp_path / "shot", s.frames, dtype="uint16")
    write_frames(tmp_path / "p", [s.plate], dtype="uint16", prefix="plate")
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png")),
                    tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 48, fps=24, shadows=False)
    plate = cache.load_plate()
    np.testing.assert_allclose(retime_frame(seq, cache, 2.0, rnd), render_frame(seq, cache, 2, rnd),
                               atol=2e-5)
    out = retime_frame(seq, cache, 3.0, rnd)
    mid = rigid_sequence(W, H, [(40.0 + 1.5 * step, 64.0)], [0.0], (SIDE / 2, SIDE / 2), seed=0)
    a = mid.masks[0].astype(np.float32)
    ref = S.horizontal_box_reference(mid.frames[0] * a[..., None], a, plate, step / 2,
                                     rnd.shutter_frames)
    region = (np.abs(ref - plate).max(axis=2) > 1e-3) | (np.abs(out - plate).max(axis=2) > 1e-3)
    got = S.psnr(out[region], ref[region])
    held = S.psnr(render_frame(seq, cache, 3, rnd)[region], ref[region])
    assert got > 30.0 and got > held + 8.0, (got, held)


def test_in_between_of_a_stretching_object_is_not_see_through(tmp_path):
    """An object that changes shape between frames (an animator's stretch: 20 -> 60 -> 100 px
    wide) is no rigid motion, so frame i's and frame i+1's renditions of an in-between time do
    not coincide: a cross-dissolve would show both, one see-through over the other. The
    in-between is the nearer frame's smear: opaque wherever it covers (partial coverage only in
    the short blur ramps)."""
    from synth import backdrop
    w, h = 256, 96
    plate = backdrop(h, w, seed=9)
    frames = []
    for k, width in enumerate((20, 60, 100)):
        f = plate.copy()
        x0 = 60 + 10 * k - width // 2
        f[33:63, x0:x0 + width] = 0.8
        frames.append(f)
    write_frames(tmp_path / "shot", frames, dtype="uint16")
    write_frames(tmp_path / "p", [plate], dtype="uint16", prefix="plate")
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png")),
                    tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 200, fps=10, shadows=False, interp="linear")
    plate = cache.load_plate()
    for t in (0.3, 0.7, 1.3, 1.7):
        out = retime_frame(seq, cache, t, rnd)
        cov = ((out - plate) / (0.8 - plate))[40:56].mean(axis=2)
        partial = (cov > 0.15) & (cov < 0.85)
        assert np.median(partial.sum(axis=1)) <= 12, (t, partial.sum(axis=1))


def _grainy_square_shot(tmp_path, sigma):
    """A 40 px square translating 32 px/frame, 5 frames with gaussian grain of ``sigma``
    (linear) on every frame, its clean plate given."""
    s = translating_square(n=5, width=W, height=H, side=SIDE, start=START, velocity=V)
    rng = np.random.default_rng(3)
    frames = [np.clip(f + rng.normal(0.0, sigma, f.shape), 0, 1).astype(np.float32)
              for f in s.frames]
    write_frames(tmp_path / "shot", frames, dtype="uint16")
    write_frames(tmp_path / "p", [s.plate], dtype="uint16", prefix="plate")
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png")),
                    tmp_path / "cache")
    return seq, cache, s


def test_in_between_takes_both_poses_where_they_agree(tmp_path):
    """Half-way between two frames of a grainy translating square, both frames' renditions put
    the square at the same place: inside it their mean has the grain of each halved (up to
    +3 dB against the clean analytic in-between), and no second square appears."""
    seq, cache, s = _grainy_square_shot(tmp_path, 0.03)
    rnd = RenderSettings(shutter=1 / 24, fps=12, shadows=False)
    plate = s.plate
    mid = rigid_sequence(W, H, [(START[0] + 1.5 * V[0], START[1])], [0.0],
                         (SIDE / 2.0, SIDE / 2.0), seed=0)
    a = mid.masks[0].astype(np.float32)
    ref = S.horizontal_box_reference(mid.frames[0] * a[..., None], a, plate, V[0],
                                     rnd.shutter_frames)
    region = np.zeros((H, W), bool)
    region[48:80, 76:100] = True                  # inside the square at t = 1.5
    both = retime_frame(seq, cache, 1.5, rnd)
    near = retime_frame(seq, cache, 1.5, rnd, two_sided=False)
    p_both, p_near = S.psnr(both[region], ref[region]), S.psnr(near[region], ref[region])
    assert p_both > p_near + 1.5, (p_both, p_near)
    # one square, where it is at t = 1.5 (the grain makes specks, not a second square)
    cols = np.abs(both[50:78] - plate[50:78]).max(axis=2).mean(axis=0) > 0.1
    xs = np.nonzero(cols)[0]
    assert xs.size and xs.min() >= 56 and xs.max() < 120 and cols[xs.min():xs.max() + 1].all()


def test_in_between_where_the_poses_disagree_shows_the_nearer_alone(analysed):
    """The farther pose's motion is wrong (it says the square came from 30 px nearer than it
    did): its rendition puts the square 22 px from the nearer's. The in-between is the nearer
    rendition alone there: one square, and no copy of it, not even a faint one, where only the
    farther rendition has it (beyond the few pixels within which two renditions match)."""
    seq, cache, _ = analysed
    rnd = RenderSettings(shutter=1 / 48, fps=12, shadows=False)

    def get(j):
        m = cache.load(j)
        if j == 2 and m.backward is not None:
            b = m.backward.copy()
            b[m.mask, 0] += 30.0               # -32 px per frame becomes -2
            m = replace(m, backward=b)
        return seq.read(j), m
    plate = cache.load_plate()
    t = 1.25                                       # nearer: frame 1 (weight 0.75), frame 2 0.25
    out = retime_frame(seq, cache, t, rnd, get=get)
    near = retime_frame(seq, cache, t, rnd, get=get, two_sided=False)
    far_only = retime_frame(seq, cache, t, rnd, get=lambda j: get(2) if j == 1 else get(j),
                            two_sided=False)
    rows = slice(50, 78)
    assert len(_single_run_columns(out, plate, rows)) == 1
    # where the farther rendition's square sticks out beyond the matching distance of anything
    # the nearer shows, the in-between is the nearer's
    import cv2
    from core.retime import AGREE_SHIFT
    k = 2 * (AGREE_SHIFT + 2) + 1
    shown = cv2.dilate((np.abs(near - plate).max(axis=2) > 0.002).astype(np.uint8),
                       np.ones((k, k), np.uint8)) > 0
    ghost = (np.abs(far_only - plate).max(axis=2) > 0.05) & ~shown
    ghost[:44] = ghost[84:] = False
    assert ghost.sum() > 100, ghost.sum()
    assert np.abs(out[ghost] - near[ghost]).max() < 0.005
