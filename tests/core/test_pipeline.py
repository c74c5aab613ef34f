"""Orchestration with the real estimation and smear modules: caching, formats, streaming,
foreground masks, previews, cancellation."""

import os
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from core.flow import FLOW_METHODS
from core.errors import Cancelled, LocusError
from core.frames_io import open_sequence, read_image
from core.pipeline import analyze, blur, cache_key, render, render_frame
from core.plate import NOISE_PAIRS
from core.progress import Progress
from core.settings import EstimateSettings, RenderSettings
from synth import quantize, static_shot, translating_square, with_alpha, write_frames

EST = EstimateSettings()
RND = RenderSettings(shutter=1 / 24, fps=24)


@pytest.fixture(scope="module")
def square_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("square")
    s = translating_square(n=5, velocity=(32.0, 0.0))
    write_frames(d / "shot", s.frames)
    return d / "shot", s


def _files(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.is_file())


def test_blur_writes_every_frame_in_the_input_format(square_dir, tmp_path):
    src, s = square_dir
    out = blur(src, tmp_path / "out", EST, RND)
    assert [p.name for p in out] == [f"frame_{i:04d}.png" for i in range(1, 6)]
    assert _files(tmp_path / "out") == [p.name for p in out]       # no temporaries
    assert (tmp_path / "out" / ".locus-cache").is_dir()
    img, info = read_image(out[2])
    assert info.dtype == "uint8" and info.channels == 3 and img.shape == (128, 192, 3)
    before = read_image(src / "frame_0003.png")[0]
    moving = s.masks[2]
    assert np.abs(img - before)[moving].mean() > 0.02               # the square is blurred
    # the exposure is conserved: mean intensity within 1 %
    assert abs(img.mean() - before.mean()) / before.mean() < 0.01


def test_rerender_from_cache_equals_fresh_run_and_skips_estimation(square_dir, tmp_path):
    src, _ = square_dir
    seq = open_sequence(src)
    cache = analyze(seq, EST, tmp_path / "cache")
    assert cache.stats["saves"] == 5
    again = analyze(seq, EST, tmp_path / "cache")
    assert again.stats["saves"] == 0 and again.stats["hits"] == 5
    a = render(seq, again, RND, tmp_path / "a")
    b = blur(src, tmp_path / "b", EST, RND)     # fresh run, its own new cache
    for p, q in zip(a, b):
        assert p.read_bytes() == q.read_bytes()
    # a new shutter re-renders from the same cache, no new estimation
    c2 = analyze(seq, EST, tmp_path / "cache")
    render(seq, c2, RenderSettings(shutter=1 / 96, fps=24, interp="curved"), tmp_path / "c")
    assert c2.stats["saves"] == 0 and c2.stats["loads"] == 5


def test_changing_settings_or_frames_invalidates_the_cache(tmp_path):
    s = translating_square(n=4, velocity=(30.0, 0.0))
    paths = write_frames(tmp_path / "shot", s.frames)
    seq = open_sequence(tmp_path / "shot")
    cdir = tmp_path / "cache"
    analyze(seq, EST, cdir)
    k0 = cache_key(seq, EST)
    other = EstimateSettings(threshold=0.1)
    assert cache_key(seq, other) != k0
    assert analyze(seq, other, cdir).stats["saves"] == 4
    assert analyze(seq, EstimateSettings(flow=next(m for m in FLOW_METHODS if m != EST.flow)), cdir).stats["saves"] == 4
    # editing a frame file changes the key, so nothing stale is loaded
    write_frames(tmp_path / "shot", [s.frames[0]], start=2)
    st = os.stat(paths[1])
    os.utime(paths[1], ns=(st.st_atime_ns, st.st_mtime_ns + 10 ** 9))
    seq2 = open_sequence(tmp_path / "shot")
    assert cache_key(seq2, EST) != k0
    assert analyze(seq2, EST, cdir).stats["saves"] == 4


def test_analyze_a_chunk_reads_only_its_neighbours(square_dir, tmp_path):
    src, s = square_dir
    write_frames(tmp_path / "p", [s.plate], prefix="plate")
    est = EstimateSettings(plate=str(tmp_path / "p" / "plate0001.png"), threshold=0.078)
    seq = open_sequence(src)
    seq.reads = 0
    cache = analyze(seq, est, tmp_path / "cache", frames=[2])
    # the camera and cuts are found once per clip (every frame read once), then kept; then
    # frames 1, 2, 3, and frame 0 to know whether frame 1's pose was a hold (its interval)
    assert seq.reads == 5 + 4
    assert cache.complete(0) and cache.has(2) and not cache.has(1)
    seq.reads = 0
    analyze(seq, est, tmp_path / "cache", frames=[3])
    assert seq.reads == 4                                   # frames 1-4 only
    seq.reads = 0
    analyze(seq, replace(est, camera=False), tmp_path / "cache2", frames=[2])
    assert seq.reads == 4                                   # locked off: no camera pass
    seq.reads = 0
    analyze(seq, replace(est, holds=False, camera=False), tmp_path / "cache_noholds",
            frames=[2])
    # frames 1, 2, 3, and frame 0: frame 1's forward (chosen with what its backward
    # predicts, core.coherence) is what frame 2's backward must agree with
    assert seq.reads == 4
    # the automatic threshold measures the clip's noise once (NOISE_PAIRS pairs of frames)
    auto = replace(est, threshold=None, holds=False, camera=False)
    seq.reads = 0
    analyze(seq, auto, tmp_path / "cache_auto", frames=[2])
    assert seq.reads == 4 + 2 * NOISE_PAIRS
    seq.reads = 0
    analyze(seq, auto, tmp_path / "cache_auto", frames=[3])
    assert seq.reads == 4                                   # frames 1-4, noise cached
    m = cache.load(2)
    assert m.forward is not None and m.backward is not None
    # with the true plate, the mask is the square and the motion is about +-32 px in x
    assert (m.mask ^ s.masks[2]).sum() < 0.05 * s.masks[2].sum()
    assert abs(np.median(m.forward[m.mask, 0]) - 32) < 1.0
    assert abs(np.median(m.backward[m.mask, 0]) + 32) < 1.0
    with pytest.raises(LocusError, match="not analysed"):
        render(seq, cache, RND, tmp_path / "out", frames=[1])
    assert not (tmp_path / "out").exists()
    # the whole shot streams: each frame is decoded once (a sliding window of 3), plus once
    # by the camera pass
    seq.reads = 0
    analyze(seq, est, tmp_path / "cache3")
    assert seq.reads == 2 * len(seq)
    seq.reads = 0
    analyze(seq, replace(est, camera=False), tmp_path / "cache4")
    assert seq.reads == len(seq)


def test_end_frames_have_one_side(square_dir, tmp_path):
    src, _ = square_dir
    seq = open_sequence(src)
    cache = analyze(seq, EST, tmp_path / "c", frames=[0, 4])
    assert cache.load(0).backward is None and cache.load(0).forward is not None
    assert cache.load(4).forward is None and cache.load(4).backward is not None


def test_static_shot_is_unchanged(tmp_path):
    s = static_shot(n=4)
    write_frames(tmp_path / "shot", s.frames)
    out = blur(tmp_path / "shot", tmp_path / "out", EST, RND)
    for p in out:
        a = cv2.imread(str(p), cv2.IMREAD_UNCHANGED).astype(int)
        b = cv2.imread(str(tmp_path / "shot" / p.name), cv2.IMREAD_UNCHANGED).astype(int)
        assert np.abs(a - b).max() <= 1


@pytest.mark.parametrize("kind", ["uint16", "exr", "rgba", "gray"])
def test_output_keeps_format_depth_alpha_and_gray(tmp_path, kind):
    s = translating_square(n=3, width=96, height=64, side=24, start=(20, 32), velocity=(24, 0))
    frames = s.frames
    if kind == "uint16":
        write_frames(tmp_path / "in", frames, dtype="uint16")
    elif kind == "exr":
        write_frames(tmp_path / "in", frames, ext=".exr")
    elif kind == "rgba":
        alpha = np.full(frames[0].shape[:2], 0.75, np.float32)
        write_frames(tmp_path / "in", [with_alpha(f, alpha) for f in frames])
    else:
        write_frames(tmp_path / "in", frames, channels=1)
    out = blur(tmp_path / "in", tmp_path / "out", EST, RND)
    raw_in = cv2.imread(str(sorted((tmp_path / "in").iterdir())[0]), cv2.IMREAD_UNCHANGED)
    raw_out = cv2.imread(str(out[0]), cv2.IMREAD_UNCHANGED)
    assert raw_out.dtype == raw_in.dtype and raw_out.shape == raw_in.shape
    assert out[0].suffix == sorted((tmp_path / "in").iterdir())[0].suffix
    if kind == "rgba":
        # an opaque-alpha-constant shot keeps its alpha (straight alpha round trip)
        assert np.abs(raw_out[..., 3].astype(int) - 191).max() <= 1


def test_format_override(square_dir, tmp_path):
    src, _ = square_dir
    out = blur(src, tmp_path / "out", EST, RND, frames=[1, 2], fmt="exr")
    assert [p.name for p in out] == ["frame_0002.exr", "frame_0003.exr"]
    img, info = read_image(out[0])
    assert info.dtype == "float32" and info.colourspace == "Linear"
    png = blur(src, tmp_path / "out2", EST, RND, frames=[1, 2])
    np.testing.assert_allclose(img, read_image(png[0])[0], atol=0.006)


def test_full_foreground_mask_keeps_every_frame(square_dir, tmp_path):
    src, _ = square_dir
    m = np.ones((128, 192, 3), np.float32)
    write_frames(tmp_path / "m", [m], prefix="fg")
    rnd = RenderSettings(shutter=1 / 24, fps=24, mask=str(tmp_path / "m" / "fg0001.png"))
    out = blur(src, tmp_path / "out", EST, rnd)
    for p in out:
        a = cv2.imread(str(p)).astype(int)
        b = cv2.imread(str(src / p.name)).astype(int)
        assert np.abs(a - b).max() <= 1
    # a mask sequence aligned by frame number works too; a wrong-size mask is refused
    write_frames(tmp_path / "mseq", [m] * 5, prefix="fg")
    rnd2 = RenderSettings(shutter=1 / 24, fps=24, mask=str(tmp_path / "mseq"))
    out2 = blur(src, tmp_path / "out2", EST, rnd2)
    assert [p.read_bytes() for p in out2] == [p.read_bytes() for p in out]
    write_frames(tmp_path / "msmall", [m[:50]], prefix="fg")
    bad = RenderSettings(mask=str(tmp_path / "msmall" / "fg0001.png"))
    with pytest.raises(LocusError, match="fg0001.png is 192x50"):
        blur(src, tmp_path / "out3", EST, bad)
    assert not (tmp_path / "out3").exists()


def test_render_frame_preview(square_dir, tmp_path):
    src, _ = square_dir
    seq = open_sequence(src)
    cache = analyze(seq, EST, tmp_path / "c")
    full = render_frame(seq, cache, 2, RND)
    written = render(seq, cache, RND, tmp_path / "out", frames=[2])
    np.testing.assert_allclose(quantize(full), read_image(written[0])[0], atol=1e-6)
    half = render_frame(seq, cache, 2, RND, scale=0.5)
    assert half.shape == (64, 96, 3) and half.dtype == np.float32
    small = cv2.resize(full, (96, 64), interpolation=cv2.INTER_AREA)
    assert np.abs(half - small).mean() < 0.01          # same picture at half resolution


def test_cancel_leaves_only_complete_files(square_dir, tmp_path):
    src, _ = square_dir
    seq = open_sequence(src)
    cache = analyze(seq, EST, tmp_path / "c")

    def cb(stage, done, total):
        if stage == "render" and done == 2:
            prog.cancel()
    prog = Progress(cb)
    with pytest.raises(Cancelled):
        render(seq, cache, RND, tmp_path / "out", progress=prog)
    names = _files(tmp_path / "out")
    assert names == ["frame_0001.png", "frame_0002.png"]
    for n in names:
        assert read_image(tmp_path / "out" / n)[0].shape == (128, 192, 3)


def test_progress_reports_each_stage(square_dir, tmp_path):
    src, _ = square_dir
    seen = []
    blur(src, tmp_path / "out", EST, RND, progress=Progress(lambda s, d, t: seen.append((s, d, t))))
    stages = [s for s, _, _ in seen]
    assert {"plate", "analyze", "render"} <= set(stages)
    assert ("analyze", 5, 5) in seen and ("render", 5, 5) in seen


def test_movie_input_renders_png_frames(tmp_path):
    s = translating_square(n=4, width=96, height=64, side=24, start=(20, 32), velocity=(20, 0))
    from core.colour import linear_to_srgb
    vw = cv2.VideoWriter(str(tmp_path / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 24, (96, 64))
    for f in s.frames:
        vw.write(np.ascontiguousarray((np.clip(linear_to_srgb(f), 0, 1) * 255).astype(np.uint8)[..., ::-1]))
    vw.release()
    out = blur(tmp_path / "clip.avi", tmp_path / "out", EST, RND)
    assert [p.name for p in out] == [f"clip_{i:04d}.png" for i in range(1, 5)]
    assert cv2.imread(str(out[0])).shape == (64, 96, 3)


def test_bundled_sample_demo(tmp_path):
    """The README demo: the sample opens, the static prop stays sharp, the block is blurred."""
    sample = Path(__file__).resolve().parents[2] / "samples" / "tumbling_block"
    seq = open_sequence(sample)
    assert len(seq) == 12 and (seq.info.width, seq.info.height) == (320, 180)
    assert sum(p.stat().st_size for p in seq.paths) < 2 * 2 ** 20
    out = blur(sample, tmp_path / "demo", EST, RenderSettings(shutter=1 / 48, fps=24), frames=[5, 6])
    for p in out:
        a = cv2.imread(str(p)).astype(int)
        b = cv2.imread(str(sample / p.name)).astype(int)
        assert np.abs(a - b)[112:172, 18:52].max() <= 1         # the static prop
        assert np.abs(a - b).max() > 60                         # the moving block changed


def test_frame_lost_after_analysis_stops_the_render_cleanly(tmp_path):
    # the render reads ahead on a thread: a frame that cannot be read any more (deleted since
    # the analysis) must still give its one-line error, and only complete files stay behind
    s = translating_square(n=5, velocity=(32.0, 0.0))
    paths = write_frames(tmp_path / "shot", s.frames)
    seq = open_sequence(tmp_path / "shot")
    cache = analyze(seq, EST, tmp_path / "c")
    paths[3].write_bytes(b"not a png any more")
    with pytest.raises(LocusError, match="frame_0004.png"):
        render(seq, cache, RND, tmp_path / "out")
    names = _files(tmp_path / "out")
    assert names and set(names) <= {"frame_0001.png", "frame_0002.png", "frame_0003.png"}
    for n in names:
        assert read_image(tmp_path / "out" / n)[0].shape == s.frames[0].shape


def test_flickering_exposure_fills_with_the_plate_at_the_frame_exposure():
    # stop-motion exposures flicker: frame 2 is 6 % darker than the median plate; the revealed
    # background behind its smear must be too, or it shows as a bright patch
    import synth_smear as S
    from core.cache import FrameMotion
    from core.compose import smear_frame
    from synth import rigid_sequence, texture
    gains = [1.0, 1.05, 0.94, 1.04, 0.97]
    bright = texture(128, 192, seed=5, lo=0.25, hi=0.6, cell=10)   # a lit backdrop
    s = rigid_sequence(192, 128, [(40.0 + 32.0 * i, 64.0) for i in range(5)], [0.0] * 5,
                       (20.0, 20.0), plate=bright)
    frames = [f * np.float32(g) for f, g in zip(s.frames, gains)]
    plate = np.median(np.stack(frames), axis=0)          # what the temporal median gives
    motion = FrameMotion(s.masks[2], s.forward[2], s.backward[2])   # the true motion
    rnd = RenderSettings(shutter=1 / 24, fps=24, shadows=False)
    m = s.masks[2].astype(np.float32)
    ref = S.horizontal_box_reference(frames[2] * m[..., None], m, bright * np.float32(gains[2]),
                                     32.0, rnd.shutter_frames)
    # the trailing part of the streak, where the smear leaves part of the exposure to the plate
    region = (np.abs(ref - frames[2]).max(axis=2) > 1e-3) & s.masks[2]
    good = S.psnr(smear_frame(frames[2], motion, plate, rnd)[region], ref[region])
    bad = S.psnr(smear_frame(frames[2], motion, plate, rnd, match_exposure_to_frame=False)[region],
                 ref[region])
    print(f"plate at the frame's exposure {good:.1f} dB, plate as it is {bad:.1f} dB")
    assert good > 40.0 and good > bad + 6.0


def test_exposure_gain_measures_the_static_background():
    from core.plate import exposure_gain, match_exposure
    s = translating_square(n=1)
    frame = s.frames[0] * np.float32([0.9, 1.0, 1.1])
    g = exposure_gain(frame, s.plate, s.masks[0])
    np.testing.assert_allclose(g, [0.9, 1.0, 1.1], atol=2e-3)
    assert match_exposure(s.plate, s.plate, s.masks[0]) is s.plate   # nothing to match


def test_a_chunk_renders_an_edge_frame_like_the_whole_shot(tmp_path):
    # how far an object cut by the frame edge extends past it is worked out when the frame is
    # analysed (from its neighbours, which that reads anyway) and cached with it: a render farm's
    # chunk gives the same pixels as one run over the shot
    from synth import entering_object
    s = entering_object(n=5)
    write_frames(tmp_path / "shot", s.frames)
    seq = open_sequence(tmp_path / "shot")
    whole = analyze(seq, EST, tmp_path / "c_all")
    chunk = analyze(seq, EST, tmp_path / "c_one", frames=[1])
    assert not chunk.has(0) and not chunk.has(2)
    m = whole.load(1)
    assert m.mask[:, 0].any() and m.beyond is not None
    assert np.isfinite(m.beyond["left"][m.mask[:, 0]]).all()  # bounded by frame 2
    np.testing.assert_array_equal(render_frame(seq, chunk, 1, RND), render_frame(seq, whole, 1, RND))
    np.testing.assert_array_equal(render_frame(seq, chunk, 1, RND, scale=0.5),
                                  render_frame(seq, whole, 1, RND, scale=0.5))


def test_moved_frames_and_plate_find_the_same_cache(tmp_path):
    """The cache key comes from content: a moved project (frames and plate copied elsewhere,
    new mtimes) re-uses its cache; a shared cache reached via two paths is not wiped."""
    import shutil
    s = translating_square(n=4, velocity=(30.0, 0.0))
    write_frames(tmp_path / "a" / "shot", s.frames)
    write_frames(tmp_path / "a" / "plate", [s.plate], prefix="plate")
    est = EstimateSettings(plate=str(tmp_path / "a" / "plate" / "plate0001.png"))
    cdir = tmp_path / "cache"
    assert analyze(open_sequence(tmp_path / "a" / "shot"), est, cdir).stats["saves"] == 4
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    est_b = EstimateSettings(plate=str(tmp_path / "b" / "plate" / "plate0001.png"))
    seq_b = open_sequence(tmp_path / "b" / "shot")
    assert cache_key(seq_b, est_b) == cache_key(open_sequence(tmp_path / "a" / "shot"), est)
    c = analyze(seq_b, est_b, cdir)
    assert c.stats["saves"] == 0
    write_frames(tmp_path / "b" / "plate", [s.frames[0]], prefix="plate")   # another plate
    assert cache_key(seq_b, est_b) != cache_key(open_sequence(tmp_path / "a" / "shot"), est)
