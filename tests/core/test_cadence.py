"""Animation on twos and threes (core.cadence): holds found for the whole frame and per object,
motion between distinct poses timed by the pose interval, both frames of a hold blurred alike
and as the poses filmed at the pose rate would be."""

from dataclasses import replace

import numpy as np
import pytest

from core.cadence import HoldFinder, changed_map, describe, report
from core.frames_io import open_sequence
from core.pipeline import analyze, render_frame
from core.settings import EstimateSettings, RenderSettings
from synth import rigid_sequence, write_frames
from synth_smear import horizontal_box_reference, psnr

W, H, SIDE = 256, 96, 40


def held(poses, cadence):
    """Each pose repeated ``cadence`` times (a list or a list of per-pose counts)."""
    counts = cadence if isinstance(cadence, (list, tuple)) else [cadence] * len(poses)
    return [p for p, c in zip(poses, counts) for _ in range(c)]


def square_shot(xs, seed=0):
    return rigid_sequence(W, H, [(x, 48.0) for x in xs], [0.0] * len(xs), (SIDE / 2, SIDE / 2),
                          seed=seed)


def shot_dir(tmp_path, frames, plate, name="shot"):
    write_frames(tmp_path / name, frames, dtype="uint16")
    write_frames(tmp_path / f"{name}_plate", [plate], dtype="uint16", prefix="plate")
    return tmp_path / name, EstimateSettings(plate=str(tmp_path / f"{name}_plate" / "plate0001.png"))


def mean_vx(m, sel=None):
    sel = m.mask if sel is None else (m.mask & sel)
    return (float(np.median(m.forward[sel, 0])) if m.forward is not None else None,
            float(np.median(m.backward[sel, 0])) if m.backward is not None else None)


@pytest.mark.parametrize("cadence,step", [(2, 24.0), (3, 30.0)])
def test_translation_on_twos_and_threes(tmp_path, cadence, step):
    poses = [40.0 + step * k for k in range(5)]
    xs = held(poses, cadence)
    s = square_shot(xs)
    src, est = shot_dir(tmp_path, s.frames, s.plate)
    seq = open_sequence(src)
    cache = analyze(seq, est, tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 24, fps=24, interp="linear")   # shutter = 1 frame
    v = step / cadence                                               # pixels per frame
    outs = []
    for i in range(len(seq)):
        m = cache.load(i)
        assert m.cadence.run[1] == cadence and m.cadence.held == (i % cadence != 0)
        fx, bx = mean_vx(m)
        if i < len(seq) - cadence:
            assert abs(fx - v) < 0.3, (i, fx)
        if i >= cadence:
            assert abs(bx + v) < 0.3, (i, bx)
        outs.append(render_frame(seq, cache, i, rnd))
    frame = [seq.read(i) for i in range(len(seq))]
    for i in range(len(seq)):
        # every frame is blurred: the square's edges moved into the background
        assert np.abs(outs[i] - frame[i]).max() > 0.1, i
        # the frames of a hold are the same picture
        if i % cadence:
            assert np.array_equal(outs[i], outs[i - 1]), i
    # blur length = shutter x displacement per pose / pose interval: the analytic box blur of
    # v * 1 frame matches, twice or none of it does not
    for i in range(cadence, len(seq) - cadence):
        obj = np.where(s.masks[i][..., None], frame[i], 0.0).astype(np.float32)
        ref = lambda vx: horizontal_box_reference(obj, s.masks[i].astype(np.float32), frame[0] * 0
                                                  + s.plate, vx, rnd.shutter_frames)
        band = np.zeros((H, W), bool)
        band[28:68, :] = True
        got = psnr(outs[i][band], ref(v)[band])
        assert got > 38.0, (i, got)
        assert got > psnr(outs[i][band], ref(step)[band]) + 8.0
        assert got > psnr(outs[i][band], frame[i][band]) + 8.0
    # the cadence report
    lines = report(cache, seq.numbers, list(range(len(seq))), 24.0)
    name = {2: "on twos: 12 poses/s", 3: "on threes: 8 poses/s"}[cadence]
    assert lines == [f"{name}, frames 1-{len(seq)}"]


def test_twos_blur_is_the_pose_rate_blur(tmp_path):
    """Both frames of a hold on twos at 24 fps = the same pose on ones at 12 fps, same shutter
    in seconds."""
    poses = [40.0 + 26.0 * k for k in range(6)]
    ones = square_shot(poses, seed=4)
    twos = square_shot(held(poses, 2), seed=4)
    src1, est1 = shot_dir(tmp_path, ones.frames, ones.plate, "ones")
    src2, est2 = shot_dir(tmp_path, twos.frames, twos.plate, "twos")
    s1, s2 = open_sequence(src1), open_sequence(src2)
    c1, c2 = analyze(s1, est1, tmp_path / "c1"), analyze(s2, est2, tmp_path / "c2")
    for k in range(len(poses)):
        a = render_frame(s1, c1, k, RenderSettings(shutter=1 / 48, fps=12))
        for i in (2 * k, 2 * k + 1):
            b = render_frame(s2, c2, i, RenderSettings(shutter=1 / 48, fps=24))
            assert psnr(a, b) > 50.0, (k, i, psnr(a, b))


def test_holds_off_is_the_frame_rate_estimate(tmp_path):
    """--no-holds: each frame against its neighbours, so the second copy of a pose has no
    motion towards the first."""
    s = square_shot(held([40.0 + 24 * k for k in range(4)], 2))
    src, est = shot_dir(tmp_path, s.frames, s.plate)
    seq = open_sequence(src)
    cache = analyze(seq, replace(est, holds=False), tmp_path / "cache")
    m = cache.load(3)
    assert m.cadence is None
    assert abs(mean_vx(m)[1]) < 0.5 and abs(mean_vx(m)[0] - 24.0) < 0.5


def test_mixed_cadence_per_object(tmp_path):
    """A square on ones (12 px/frame) above a square on twos (30 px per pose, 15 px/frame)."""
    n = 10
    a = rigid_sequence(W, H * 2, [(40.0 + 12.0 * i, 48.0) for i in range(n)], [0.0] * n,
                       (SIDE / 2, SIDE / 2), seed=1)
    bx = held([40.0 + 30.0 * k for k in range(n // 2)], 2)
    b = rigid_sequence(W, H * 2, [(x, 140.0) for x in bx], [0.0] * n, (SIDE / 2, SIDE / 2),
                       plate=a.plate, seed=2)
    frames = [np.where(b.masks[i][..., None], b.frames[i], a.frames[i]).astype(np.float32)
              for i in range(n)]
    src, est = shot_dir(tmp_path, frames, a.plate)
    seq = open_sequence(src)
    cache = analyze(seq, est, tmp_path / "cache")
    rnd = RenderSettings(shutter=1 / 24, fps=24)
    top = np.zeros((H * 2, W), bool)
    top[:H] = True
    prev = None
    for i in range(n):
        m = cache.load(i)
        assert not m.cadence.held and sorted(m.cadence.objects) == [1, 2]
        fa, ba = mean_vx(m, top)
        fb, bb = mean_vx(m, ~top)
        if i < n - 2:
            assert abs(fa - 12.0) < 0.5 and abs(fb - 15.0) < 0.5, (i, fa, fb)
        if i >= 2:
            assert abs(ba + 12.0) < 0.5 and abs(bb + 15.0) < 0.5, (i, ba, bb)
        out = render_frame(seq, cache, i, rnd)
        if i % 2 and prev is not None:
            # the object on twos is the same picture in both frames of its hold, the one on
            # ones is not
            assert np.array_equal(out[H:], prev[H:]) or psnr(out[H:], prev[H:]) > 60.0
            assert psnr(out[:H], prev[:H]) < 40.0
        prev = out
    lines = report(cache, seq.numbers, list(range(n)), 24.0)
    assert lines == [f"on ones: 24 poses/s, frames 1-{n}; objects on ones and on twos"]


def test_noisy_copies_are_holds_and_small_moves_are_not():
    rng = np.random.default_rng(7)
    s = square_shot([60.0, 60.0, 62.0])
    grays = [np.clip(f.mean(axis=2) ** (1 / 2.2) + rng.normal(0, 2.5 / 255, f.shape[:2]), 0, 1)
             .astype(np.float32) for f in s.frames]
    finder = HoldFinder(3, lambda j: grays[j], 64)
    assert finder.held(1) and not finder.held(2)          # grain on a copy; a 2 px move
    assert finder.run(0) == (0, 1) and finder.run(2) == (2, 2)
    assert not changed_map(grays[0], grays[1]).any()


def test_describe_names_each_stretch():
    from core.cadence import FrameCadence
    cads = [FrameCadence(False, (0, 1))] * 3 + [FrameCadence(False, (3, 2))] * 4 \
        + [FrameCadence(False, (7, 5))] * 5
    assert describe(cads, 24.0, list(range(101, 113))) == [
        "on ones: 24 poses/s, frames 101-103", "on twos: 12 poses/s, frames 104-107",
        "still, frames 108-112"]


def test_cli_sample_doubled_on_twos(tmp_path):
    """The bundled sample with every frame doubled: every frame is blurred, the copies alike,
    and the command line reports the cadence."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    src = sorted((root / "samples" / "tumbling_block").glob("frame_*.png"))[:8]
    shot = tmp_path / "twos"
    shot.mkdir()
    for k, p in enumerate(src):
        for c in (0, 1):
            shutil.copy(p, shot / f"frame_{2 * k + c + 1:04d}.png")
    r = subprocess.run([sys.executable, "-m", "core", "blur", str(shot), str(tmp_path / "out"),
                        "--shutter", "1/48", "--fps", "24"], cwd=root, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "locus: cadence: on twos: 12 poses/s, frames 1-16" in r.stderr
    seq, out = open_sequence(shot), open_sequence(tmp_path / "out")
    for i in range(len(seq)):
        moved = np.abs(out.read(i) - seq.read(i)).max(axis=2) > 0.02
        assert moved.sum() > 500, i                      # blurred (no flicker to sharp)
        if i % 2:
            assert np.array_equal(out.read(i), out.read(i - 1)), i


def test_hold_tests_on_kept_change_maps_match_the_full_maps():
    # the finder keeps each change map packed (an eighth of a bool map); a region's hold test
    # on it counts the same changed pixels as on the full map, at any box position
    rng = np.random.default_rng(0)
    h, w = 77, 203
    g0 = (rng.random((h, w)) * 0.01 + 0.5).astype(np.float32)
    g1 = g0.copy()
    for _ in range(25):
        y, x = rng.integers(0, h - 6), rng.integers(0, w - 6)
        g1[y:y + rng.integers(2, 8), x:x + rng.integers(2, 8)] += 0.3
    grays = [g0, g1]
    finder = HoldFinder(2, lambda j: grays[j], 5)
    full = changed_map(g0, g1)
    assert full.sum() > 500 and (finder.changed(1) == full).all()
    held = 0
    for _ in range(600):
        y0, x0 = rng.integers(0, h), rng.integers(0, w)
        y1, x1 = rng.integers(y0, h + 1), rng.integers(x0, w + 1)
        sel = rng.random((y1 - y0, x1 - x0)) < 0.8
        box = (slice(y0, y1), slice(x0, x1))
        expected = int(np.count_nonzero(full[box][sel])) < 12
        held += expected
        assert finder.held(1, (box, sel)) == expected
    assert 0 < held < 600
    kept = sum(v[0].nbytes for v in finder._changed.values())
    assert kept <= h * ((w + 7) // 8)
