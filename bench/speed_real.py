"""Speed on real content: a real-footage clip (bench/footage.py) upscaled to 1920x1080, and to
3840x2160 for the 4K memory figures, beside DIS + a gather vector blur timed in the same run.

The clip (default ``walkers``: pedestrians on a plaza, fixed camera, many blobs) is cropped to
16:9 about its middle and upscaled bicubically, written as 8-bit sRGB PNGs to a temp dir.

* DIS + gather: per frame, read the PNGs, DIS medium forward + backward
  (:func:`bench.baselines.dis_flow`), the gather blur of :func:`bench.baselines.gather_blur`
  at shutter 0.5 frame, write an 8-bit PNG; seconds per frame over all frames (the end frames
  have one neighbour). DIS alone (forward + backward, per frame) is timed on the same frames;
* Locus end to end: ``python -m core blur`` (the command line, shutter 1/48 s at 24 fps, every
  default) in a child process whose ``core.pipeline.analyze`` and ``render`` are timed, so the
  one run gives end to end (plate + camera + analysis + render + I/O), estimation (everything
  ``analyze`` does: camera pass, plate, noise, tracking, flow, confidence) and the render job
  (read + smear + write) per frame, and its peak RSS;
* render from the cache: ``render_frame`` of the interior frames (read + smear), in this process;
* preview re-render: :class:`core.preview.PreviewRenderer` at 960x540 (scale 0.5) of the interior
  frames, each prepared once (read and shrunk), then re-rendered with a new shutter (a slider
  move: only the smear from the inputs in memory), seconds per re-render;
* 4K: ``python -m core blur`` on ``lengths`` frames of the clip at 3840x2160 (played forwards
  and backwards to reach the length), peak RSS and seconds per frame of each: memory flat with
  length is what "any length" needs.

Run alone: ``.venv/bin/python -m bench.speed_real [--clip walkers] [--frames 10] [--k4 12,36]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CLIP = "walkers"
SHUTTER_FRAMES = 0.5        # 1/48 s at 24 fps
#: the targets of issue 16 (seconds per frame at 1920x1080 on real content, MB at 4K)
TARGETS = {"end_to_end_s": 1.5, "end_to_end_over_dis_gather": 1.5, "render_s": 0.5,
           "estimate_s": 1.5, "k4_peak_rss_mb": 4096.0, "preview_s": 0.1}


def write_clip(src: Path, out: Path, n: int, size: Tuple[int, int]) -> List[Path]:
    """The first frames of a footage clip folder (``NNNN.png``), cropped to the aspect of
    ``size`` (w, h) about the middle and resized bicubically to it, as ``f_NNNN.png``; more
    frames than the clip has are taken back and forth (..., n-1, n, n-1, ...: never a repeat)."""
    frames = sorted(src.glob("[0-9][0-9][0-9][0-9].png"))
    if len(frames) < 2:
        raise RuntimeError(f"{src}: fewer than 2 frames")
    cycle = list(range(len(frames))) + list(range(len(frames) - 2, 0, -1))
    out.mkdir(parents=True, exist_ok=True)
    w, h = size
    done: Dict[int, np.ndarray] = {}
    paths = []
    for k in range(n):
        j = cycle[k % len(cycle)]
        if j not in done:
            im = cv2.imread(str(frames[j]))
            ih, iw = im.shape[:2]
            ch, cw = min(ih, int(round(iw * h / w))), min(iw, int(round(ih * w / h)))
            y0, x0 = (ih - ch) // 2, (iw - cw) // 2
            done[j] = cv2.resize(im[y0:y0 + ch, x0:x0 + cw], (w, h), interpolation=cv2.INTER_CUBIC)
        p = out / f"f_{k + 1:04d}.png"
        cv2.imwrite(str(p), done[j], [cv2.IMWRITE_PNG_COMPRESSION, 1])
        paths.append(p)
    return paths


def time_dis_gather(paths: Sequence[Path], out: Path) -> Dict[str, float]:
    """Seconds per frame of DIS alone (forward + backward) and of DIS + gather end to end
    (read, flow both ways, gather blur, write), over ``paths``."""
    from bench import baselines as B
    from bench.metrics import linear_to_srgb, srgb_to_linear
    out.mkdir(parents=True, exist_ok=True)
    n = len(paths)
    grays = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2GRAY) for p in paths]
    B.dis_flow(grays[0], grays[1])  # warm-up (creates the DIS object)
    t = time.perf_counter()
    for a, b in zip(grays[:-1], grays[1:]):
        B.dis_flow(a, b)
    dis = 2.0 * (time.perf_counter() - t) / (n - 1)
    del grays
    t = time.perf_counter()
    held: Dict[int, Tuple[np.ndarray, np.ndarray]] = {}

    def get(j: int) -> Tuple[np.ndarray, np.ndarray]:
        if j not in held:
            bgr = cv2.imread(str(paths[j]))
            held[j] = (srgb_to_linear(bgr[..., ::-1].astype(np.float32) / 255.0),
                       cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        return held[j]
    for i in range(n):
        for j in [j for j in held if abs(j - i) > 1]:
            del held[j]
        lin, g = get(i)
        fwd = B.dis_flow(g, get(i + 1)[1]) if i + 1 < n else None
        bwd = B.dis_flow(g, get(i - 1)[1]) if i > 0 else None
        res = B.gather_blur(lin, fwd, bwd, SHUTTER_FRAMES)
        enc = np.clip(np.rint(linear_to_srgb(np.clip(res, 0.0, 1.0)) * 255.0), 0, 255)
        cv2.imwrite(str(out / paths[i].name), enc.astype(np.uint8)[..., ::-1])
    return {"dis_s_per_frame": dis, "dis_gather_s_per_frame": (time.perf_counter() - t) / n}


def time_preview(seq, cache, frames: Sequence[int], scale: float = 0.5) -> Tuple[float, float]:
    """(wall, CPU) seconds per slider move of the scrub preview
    (:class:`core.preview.PreviewRenderer` at ``scale``): each of ``frames`` is shown once (its
    inputs read and shrunk), then re-rendered with another shutter (1/72, 1/36, 1/24 s in turn),
    which only re-runs the smear. CPU: this process's user + system time (all its threads)."""
    from core.preview import PreviewRenderer
    from core.settings import RenderSettings
    prev = PreviewRenderer(seq, cache, capacity=max(8, len(frames)), prefetch=False)
    for i in frames:
        prev.render(i, RenderSettings(shutter=1.0 / 48.0, fps=24.0), scale)
    t, c = time.perf_counter(), time.process_time()
    for k, i in enumerate(frames):
        prev.render(i, RenderSettings(shutter=(1.0 + k % 3) / 72.0, fps=24.0), scale)
    return ((time.perf_counter() - t) / len(frames), (time.process_time() - c) / len(frames))


def timed_blur_main(folder: str, out: str, cache: str, report: str) -> None:
    """``locus blur`` (core.cli) of a folder with its analyze and render phases timed; writes
    {cli_s, analyze_s, render_s} to ``report``."""
    from core import cli, pipeline
    times: Dict[str, float] = {}

    def timed(name: str, fn):
        def run(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                times[name] = times.get(name, 0.0) + time.perf_counter() - t
        return run
    pipeline.analyze = timed("analyze_s", pipeline.analyze)
    pipeline.render = timed("render_s", pipeline.render)
    t = time.perf_counter()
    rc = cli.main(["blur", folder, out, "--shutter", "1/48", "--fps", "24", "-q", "--cache", cache])
    times["cli_s"] = time.perf_counter() - t
    if rc != 0:
        raise SystemExit(rc)
    Path(report).write_text(json.dumps(times))


def locus_blur(folder: Path, out: Path, cache: Path, budget: float) -> Dict:
    """The timed ``locus blur`` child process (see :func:`timed_blur_main`): its phase times,
    wall seconds and peak RSS."""
    from bench.speed import _run_with_peak
    rep = out.with_suffix(".json")
    r = _run_with_peak([sys.executable, "-m", "bench.speed_real", "--timed-blur", str(folder),
                        str(out), str(cache), str(rep)], budget, cache, "frame_*.npz")
    if r["finished"] and rep.exists():
        r.update(json.loads(rep.read_text()))
    return r


def measure(clip: str = CLIP, n_frames: int = 10, k4: Sequence[int] = (12, 36),
            budget: float = 1800.0, log=print) -> Dict:
    """All real-content figures (see the module docstring)."""
    from bench.footage import clip_info, fetch
    from core.frames_io import open_sequence
    from core.pipeline import cache_key, render_frame
    from core.cache import MotionCache
    from core.settings import EstimateSettings, RenderSettings
    src = fetch([clip], log=log)[clip]
    info = clip_info(src)
    res: Dict = {"clip": clip, "source_size": f"{info['width']}x{info['height']}",
                 "shows": info["shows"], "size": "1920x1080", "frames": n_frames,
                 "targets": dict(TARGETS), "load_average_start": os.getloadavg()[0]}
    tmp = Path(tempfile.mkdtemp(prefix="locus_speed_real_"))
    try:
        fdir = tmp / "hd"
        paths = write_clip(src, fdir, n_frames, (1920, 1080))
        log(f"speed (real): {clip} upscaled to 1920x1080, {n_frames} frames", flush=True)
        res.update(time_dis_gather(paths, tmp / "dis_out"))
        log(f"speed (real): DIS {res['dis_s_per_frame']:.2f} s/frame, DIS + gather "
            f"{res['dis_gather_s_per_frame']:.2f} s/frame", flush=True)
        r = locus_blur(fdir, tmp / "hd_out", tmp / "hd_cache", budget)
        res["blur_run"] = r
        if not r["finished"] or "cli_s" not in r:
            log("speed (real): locus blur did not finish in the budget", flush=True)
        else:
            res["end_to_end_s_per_frame"] = r["cli_s"] / n_frames
            res["process_s_per_frame"] = r["seconds"] / n_frames
            res["estimate_s_per_frame"] = r["analyze_s"] / n_frames
            res["render_job_s_per_frame"] = r["render_s"] / n_frames
            seq = open_sequence([str(p) for p in paths])
            cache = MotionCache(tmp / "hd_cache", cache_key(seq, EstimateSettings()))
            rnd = RenderSettings(shutter=1.0 / 48.0, fps=24.0)
            mid = list(range(1, n_frames - 1))
            render_frame(seq, cache, mid[0], rnd)  # warm-up
            t = time.perf_counter()
            for i in mid:
                render_frame(seq, cache, i, rnd)
            res["render_s_per_frame"] = (time.perf_counter() - t) / len(mid)
            res["preview_s_per_frame"], res["preview_cpu_s_per_frame"] = time_preview(seq, cache,
                                                                                      mid)
            for k in ("end_to_end", "estimate", "render", "render_job"):
                res[f"{k}_over_dis"] = res[f"{k}_s_per_frame"] / res["dis_s_per_frame"]
            res["end_to_end_over_dis_gather"] = (res["end_to_end_s_per_frame"]
                                                 / res["dis_gather_s_per_frame"])
            log(f"speed (real): locus blur {res['end_to_end_s_per_frame']:.2f} s/frame "
                f"({res['end_to_end_over_dis_gather']:.2f}x DIS + gather): estimation "
                f"{res['estimate_s_per_frame']:.2f}, render job {res['render_job_s_per_frame']:.2f},"
                f" render_frame {res['render_s_per_frame']:.2f} s/frame, preview re-render "
                f"(960x540) {res['preview_s_per_frame']:.3f} s (CPU "
                f"{res['preview_cpu_s_per_frame']:.3f} s); peak RSS "
                f"{r['peak_rss_mb']:.0f} MB", flush=True)
        shutil.rmtree(fdir.parent / "hd_out", ignore_errors=True)
        res["k4"] = []
        for n in k4:
            kdir = tmp / f"k4_{n}"
            write_clip(src, kdir, n, (3840, 2160))
            log(f"speed (real): 3840x2160, {n} frames: locus blur ...", flush=True)
            r = locus_blur(kdir, tmp / f"k4_{n}_out", tmp / f"k4_{n}_cache", budget)
            row = {"frames": n, "peak_rss_mb": r["peak_rss_mb"], "finished": r["finished"],
                   "seconds": r["seconds"], "analysed": r["done"]}
            if "cli_s" in r:
                row.update(s_per_frame=r["cli_s"] / n, estimate_s_per_frame=r["analyze_s"] / n,
                           render_job_s_per_frame=r["render_s"] / n)
            res["k4"].append(row)
            log(f"speed (real): 4K {n} frames: peak RSS {r['peak_rss_mb']:.0f} MB, "
                f"{r['seconds']:.0f} s" + ("" if r["finished"] else " (stopped at the budget)"),
                flush=True)
            shutil.rmtree(kdir, ignore_errors=True)
            shutil.rmtree(tmp / f"k4_{n}_out", ignore_errors=True)
            shutil.rmtree(tmp / f"k4_{n}_cache", ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    res["load_average_end"] = os.getloadavg()[0]
    res["verdicts"] = verdicts(res)
    return res


def verdicts(res: Dict) -> Dict[str, Optional[bool]]:
    """Which of issue 16's speed targets hold (None: not measured)."""
    t = res.get("targets", TARGETS)

    def le(key: str, limit: float) -> Optional[bool]:
        return None if key not in res else bool(res[key] <= limit)
    k4 = [r for r in res.get("k4", []) if r.get("finished")]
    return {
        "end to end ≤ 1.5 s/frame": le("end_to_end_s_per_frame", t["end_to_end_s"]),
        "end to end ≤ 1.5× DIS+gather": le("end_to_end_over_dis_gather",
                                            t["end_to_end_over_dis_gather"]),
        "render ≤ 0.5 s/frame": le("render_s_per_frame", t["render_s"]),
        "estimation ≤ 1.5 s/frame": le("estimate_s_per_frame", t["estimate_s"]),
        "preview re-render at 960×540 ≤ 0.1 s": le("preview_s_per_frame",
                                                   t.get("preview_s", TARGETS["preview_s"])),
        "4K peak RSS ≤ 4 GB": (None if not k4 else
                               all(r["peak_rss_mb"] <= t["k4_peak_rss_mb"] for r in k4)),
    }


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description="Locus speed on real content at 1080p and 4K")
    ap.add_argument("--clip", default=CLIP)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--k4", default="12,36", help="4K lengths in frames ('' = skip)")
    ap.add_argument("--budget", type=float, default=1800.0, help="seconds per locus blur run")
    ap.add_argument("--timed-blur", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.timed_blur:
        timed_blur_main(*args.timed_blur)
        return 0
    k4 = [int(s) for s in args.k4.split(",") if s]
    print(json.dumps(measure(args.clip, args.frames, k4, args.budget), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
