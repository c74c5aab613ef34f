"""Speed and memory of Locus at 1920x1080, beside DIS optical flow (medium) in the same run.

Synthetic frames (as issue 2 specifies): a textured object covering ~15 % of the frame moving
40 px/frame (back and forth) over a textured backdrop, written as 8-bit sRGB PNGs to a temp dir.

* estimation: ``core.pipeline.analyze`` one frame at a time (mask + forward + backward fields),
  seconds per frame = mean over the frames with both neighbours, excluding the first call (which
  also builds the clean plate; reported apart); DIS: seconds per ``calc`` (one direction) on the same frames, and per frame (forward +
  backward, what a flow-only vector blur needs).  Stops after ``est_budget`` seconds;
* estimation of the same frames in one ``analyze`` call (in order, as ``locus blur`` does),
  seconds per frame (the camera pass included);
* render: ``render_frame`` at full size, s = tau/2 (shutter 1/48 s at 24 fps);
* preview: ``render_frame(scale=0.5)`` (960x540) from the cache;
* memory, on a ``long``-frame sequence (default 300): peak RSS of ``python -m core blur``
  (stopped after ``long_budget`` seconds if it has not finished: then the peak so far and the
  frames analysed are reported), of ``core.pipeline.render`` streaming all frames from a motion
  cache filled with the known motion, and of a process streaming DIS over the same frames.

Beside it, the real-content shot (:mod:`bench.speed_real`: a real clip upscaled to 1080p, DIS +
gather timed in the same run, and 4K peak memory at two lengths), under ``'real'``.

Run alone: ``.venv/bin/python -m bench.speed [--frames 6] [--long 300] [--no-real]``.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.bench_estimation import texture  # noqa: E402  (the same noise texture)

W, H = 1920, 1080
SPEED = 40.0  # px/frame


def _geometry(n: int, w: int, h: int) -> Tuple[int, int, List[Tuple[int, int]]]:
    side_w = int(round(math.sqrt(0.15 * w * h) * 1.3))
    side_h = int(round(0.15 * w * h / side_w))
    span = w - side_w - 20
    pos = []
    for i in range(n):
        d = (i * SPEED) % (2 * span)
        x = int(10 + (d if d <= span else 2 * span - d))
        y = (h - side_h) // 2 + int(round(20 * math.sin(i * 0.2)))
        pos.append((x, y))
    return side_w, side_h, pos


def write_frames(folder: Path, n: int, w: int = W, h: int = H) -> np.ndarray:
    """n 8-bit sRGB PNG frames f_0001.png ... of the synthetic shot; returns the backdrop (sRGB)."""
    folder.mkdir(parents=True, exist_ok=True)
    side_w, side_h, pos = _geometry(n, w, h)
    bg = np.stack([texture(h, w, 1 + k, 0.10 + 0.05 * k, 0.45, w / 640.0) for k in range(3)], -1)
    obj = np.stack([texture(side_h, side_w, 7 + k, 0.55, 0.95 - 0.1 * k, w / 640.0)
                    for k in range(3)], -1)
    bg8 = np.clip(np.rint(bg * 255), 0, 255).astype(np.uint8)
    obj8 = np.clip(np.rint(obj * 255), 0, 255).astype(np.uint8)
    for i, (x, y) in enumerate(pos):
        img = bg8.copy()
        img[y:y + side_h, x:x + side_w] = obj8
        cv2.imwrite(str(folder / f"f_{i + 1:04d}.png"), img[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 1])
    return bg8


def fill_true_cache(folder: Path, cache_dir: Path, bg8: np.ndarray) -> None:
    """Fill the motion cache of ``folder`` (default estimation settings) with the known motion."""
    from core.cache import FrameMotion, MotionCache
    from core.colour import srgb_to_linear
    from core.frames_io import open_sequence
    from core.pipeline import cache_key
    from core.settings import EstimateSettings
    seq = open_sequence(folder)
    n = len(seq)
    side_w, side_h, pos = _geometry(n, seq.info.width, seq.info.height)
    cache = MotionCache(cache_dir, cache_key(seq, EstimateSettings()))
    cache.save_plate(srgb_to_linear(bg8.astype(np.float32) / 255.0))
    for i, (x, y) in enumerate(pos):
        mask = np.zeros((seq.info.height, seq.info.width), bool)
        mask[y:y + side_h, x:x + side_w] = True

        def field(j: int) -> Optional[np.ndarray]:
            if not 0 <= j < n:
                return None
            f = np.zeros(mask.shape + (2,), np.float32)
            f[mask] = (pos[j][0] - x, pos[j][1] - y)
            return f
        cache.save(i, FrameMotion(mask, field(i + 1), field(i - 1)))


def _run_with_peak(cmd: List[str], budget: float, progress_dir: Optional[Path] = None,
                   pattern: str = "*") -> Dict:
    """Run cmd (cwd = repo root), polling its peak RSS (VmHWM); stop it after ``budget`` s."""
    t0 = time.time()
    p = subprocess.Popen(cmd, cwd=str(ROOT), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak_kb = 0
    finished = True
    while p.poll() is None:
        try:
            for line in open(f"/proc/{p.pid}/status"):
                if line.startswith("VmHWM:"):
                    peak_kb = max(peak_kb, int(line.split()[1]))
        except OSError:
            pass
        if time.time() - t0 > budget:
            finished = False
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            break
        time.sleep(0.2)
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if finished and p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {p.returncode}): {err[-400:]}")
    done = None
    if progress_dir is not None:
        done = len(list(progress_dir.rglob(pattern))) if progress_dir.exists() else 0
    return {"peak_rss_mb": peak_kb / 1024.0, "seconds": time.time() - t0, "finished": finished,
            "done": done}


def dis_stream_main(folder: str) -> None:
    """Stream DIS (medium) forward + backward over a folder of frames (for the memory figure)."""
    paths = sorted(Path(folder).glob("f_*.png"))
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    prev = None
    for p in paths:
        g = cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2GRAY)
        if prev is not None:
            dis.calc(prev, g, None)
            dis.calc(g, prev, None)
        prev = g


def render_stream_main(folder: str, cache_dir: str, out: str) -> None:
    """core.pipeline.render of every frame of ``folder`` from the (pre-filled) cache."""
    from core.cache import MotionCache
    from core.frames_io import open_sequence
    from core.pipeline import cache_key, render
    from core.settings import EstimateSettings, RenderSettings
    seq = open_sequence(folder)
    cache = MotionCache(cache_dir, cache_key(seq, EstimateSettings()))
    render(seq, cache, RenderSettings(shutter=1.0 / 48.0, fps=24.0), out)


def measure(n_frames: int = 6, long: int = 300, est_budget: float = 240.0,
            long_budget: float = 900.0, log=print, real: bool = True,
            real_frames: int = 10, k4: Tuple[int, ...] = (12, 36)) -> Dict:
    """All speed figures (seconds per frame, MB); see the module docstring. real: also the
    real-content shot and the 4K lengths ``k4`` (:mod:`bench.speed_real`), under ``'real'``."""
    from core.frames_io import open_sequence
    from core.pipeline import analyze, render_frame
    from core.settings import EstimateSettings, RenderSettings
    tmp = Path(tempfile.mkdtemp(prefix="locus_speed_"))
    res: Dict = {"size": f"{W}x{H}", "frames": n_frames, "object_speed_px": SPEED,
                 "object_area": 0.15}
    try:
        fdir = tmp / "frames"
        total = max(n_frames, long or 0)
        log(f"speed: writing {total} synthetic {W}x{H} frames ...", flush=True)
        bg8 = write_frames(fdir, total)
        short = sorted(fdir.glob("f_*.png"))[:n_frames]
        seq = open_sequence([str(p) for p in short])
        # DIS alone, same frames, same run
        grays = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2GRAY) for p in short]
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        dis.calc(grays[0], grays[1], None)  # warm-up
        t = time.perf_counter()
        for a, b in zip(grays[:-1], grays[1:]):
            dis.calc(a, b, None)
        dis_call = (time.perf_counter() - t) / (len(grays) - 1)
        res["dis_s_per_call"] = dis_call
        res["dis_s_per_frame"] = 2 * dis_call
        log(f"speed: DIS medium {dis_call * 1000:.0f} ms per call", flush=True)
        # The clean plate: the temporal median cannot be clean on this shot (the object covers its
        # middle for more than half the frames), so, as a user would, give the backdrop as the
        # plate (--plate); the median's cost is timed on its own.
        plate_png = tmp / "plate.png"
        cv2.imwrite(str(plate_png), bg8[..., ::-1])
        from core.plate import clean_plate
        t = time.perf_counter()
        clean_plate(seq)
        res["median_plate_s"] = time.perf_counter() - t
        log(f"speed: temporal-median plate of {len(seq)} frames {res['median_plate_s']:.2f} s", flush=True)
        # Locus estimation, one frame at a time (interior frames first: they have both sides)
        est = EstimateSettings(plate=str(plate_png))
        order = list(range(1, n_frames - 1)) + [0, n_frames - 1]
        times, t_all = [], time.perf_counter()
        for i in order:
            t = time.perf_counter()
            cache = analyze(seq, est, tmp / "cache", frames=[i])
            times.append(time.perf_counter() - t)
            log(f"speed: estimated frame {i} in {times[-1]:.2f} s", flush=True)
            if time.perf_counter() - t_all > est_budget:
                break
        done = order[:len(times)]
        res["estimate_first_call_s"] = times[0]
        res["estimate_frames_timed"] = len(times)
        res["estimate_call_s"] = {int(i): float(x) for i, x in zip(done, times)}
        # per frame = frames with both neighbours (forward + backward), the first call excluded
        inner = [x for i, x in zip(done[1:], times[1:]) if 0 < i < n_frames - 1]
        rest = inner or times[1:]
        res["estimate_s_per_frame"] = float(np.mean(rest)) if rest else times[0]
        res["estimate_includes_plate"] = not rest
        # the same frames analysed in one call, in order, as `locus blur` does (each frame read
        # and segmented once; the calls above rebuild their neighbours' data every time)
        t = time.perf_counter()
        analyze(seq, est, tmp / "cache_seq", frames=done)
        res["estimate_seq_s_per_frame"] = (time.perf_counter() - t) / len(done)
        rnd = RenderSettings(shutter=1.0 / 48.0, fps=24.0)
        mid = [i for i in done if 0 < i < n_frames - 1] or done
        render_frame(seq, cache, mid[0], rnd)  # warm-up
        t = time.perf_counter()
        for i in mid:
            render_frame(seq, cache, i, rnd)
        res["render_s_per_frame"] = (time.perf_counter() - t) / len(mid)
        # what a user's render job does per frame: core.pipeline.render of the analysed frames,
        # reading, smearing and writing PNG files (its I/O overlaps the smear)
        from core.pipeline import render
        t = time.perf_counter()
        render(seq, cache, rnd, tmp / "out_seq", frames=done)
        res["render_seq_s_per_frame"] = (time.perf_counter() - t) / len(done)
        t = time.perf_counter()
        for i in mid:
            render_frame(seq, cache, i, rnd, scale=0.5)
        res["preview_cold_s_per_frame"] = (time.perf_counter() - t) / len(mid)
        # the scrub preview: the first visit of a frame prepares its inputs, a slider move (new
        # shutter) on that frame re-smears from memory; 'preview' is the slider move
        from core.preview import PreviewRenderer
        # stepping through the shot frame after frame (each frame new): the renderer prepares
        # the next frame in the background while one is smeared; the first step is cold
        prev = PreviewRenderer(seq, cache)
        steps = list(range(n_frames)) if len(done) == n_frames else sorted(done)
        prev.render(steps[0], rnd, 0.5)
        t = time.perf_counter()
        for i in steps[1:]:
            prev.render(i, rnd, 0.5)
        res["preview_step_s_per_frame"] = (time.perf_counter() - t) / max(1, len(steps) - 1)
        res["preview_step_frames"] = len(steps) - 1
        prev.wait()
        prev = PreviewRenderer(seq, cache)
        for i in mid:
            prev.render(i, rnd, 0.5)
        t = time.perf_counter()
        for k, i in enumerate(mid):
            prev.render(i, RenderSettings(shutter=(1.0 + k % 3) / 72.0, fps=24.0), 0.5)
        res["preview_s_per_frame"] = (time.perf_counter() - t) / len(mid)
        log(f"speed: render {res['render_s_per_frame']:.2f} s/frame "
            f"(a sequence to files {res['render_seq_s_per_frame']:.2f} s/frame), "
            f"preview (960x540) {res['preview_s_per_frame']:.3f} s/frame", flush=True)
        for k in ("estimate", "estimate_seq", "render", "render_seq", "preview"):
            res[f"{k}_over_dis_frame"] = res[f"{k}_s_per_frame"] / res["dis_s_per_frame"]
        if long:
            py = sys.executable
            log(f"speed: peak memory, {long} frames: core blur (budget {long_budget:.0f} s) ...", flush=True)
            r = _run_with_peak([py, "-m", "core", "blur", str(fdir), str(tmp / "out"), "--shutter",
                                "1/48", "--fps", "24", "-q", "--cache", str(tmp / "cache_long"),
                                "--plate", str(plate_png)],
                               long_budget, tmp / "cache_long", "frame_*.npz")
            res["long_frames"] = long
            res["blur_run"] = r
            fill_true_cache(fdir, tmp / "cache_true", bg8)
            log("speed: peak memory: render from cache ...", flush=True)
            res["render_run"] = _run_with_peak([py, "-m", "bench.speed", "--render-stream", str(fdir),
                                                str(tmp / "cache_true"), str(tmp / "out_r")],
                                               long_budget, tmp / "out_r", "*.png")
            log("speed: peak memory: DIS stream ...", flush=True)
            res["dis_run"] = _run_with_peak([py, "-m", "bench.speed", "--dis-stream", str(fdir)],
                                            long_budget)
            log(f"speed: peak RSS blur {r['peak_rss_mb']:.0f} MB ({r['seconds']:.0f} s, "
                f"{'finished' if r['finished'] else 'stopped at the budget'}), render "
                f"{res['render_run']['peak_rss_mb']:.0f} MB, DIS {res['dis_run']['peak_rss_mb']:.0f} MB",
                flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if real:
        from bench import speed_real
        res["real"] = speed_real.measure(n_frames=real_frames, k4=k4, log=log)
    return res


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description="Locus speed and memory at 1920x1080")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--long", type=int, default=300, help="frames of the memory run (0 = skip)")
    ap.add_argument("--est-budget", type=float, default=240.0)
    ap.add_argument("--long-budget", type=float, default=900.0)
    ap.add_argument("--no-real", action="store_true", help="skip the real-content shot and 4K")
    ap.add_argument("--real-frames", type=int, default=10)
    ap.add_argument("--k4", default="12,36", help="4K lengths in frames ('' = skip)")
    ap.add_argument("--dis-stream", help=argparse.SUPPRESS)
    ap.add_argument("--render-stream", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.dis_stream:
        dis_stream_main(args.dis_stream)
        return 0
    if args.render_stream:
        render_stream_main(*args.render_stream)
        return 0
    k4 = tuple(int(x) for x in args.k4.split(",") if x)
    print(json.dumps(measure(args.frames, args.long, args.est_budget, args.long_budget,
                             real=not args.no_real, real_frames=args.real_frames, k4=k4), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
