"""Stage 7, retiming: motion-blurred frames at a new frame rate, from the motion cache of the input.

An output frame at time t (in input frames, t = k * fps_in / fps_out) is smeared from the
*nearer pose*, along the motion: with poses p shown from frame s_p (each frame its own pose on
ones; a hold's run on twos or threes, ``FrameMotion.cadence``), the pose whose start is nearest
to t (at a tie the earlier one, unless that is the shot's first frame: see :func:`nearest_pose`)
is rendered over the exposure u in [t - s_p - h, t - s_p + h] around that offset (h = shutter / 2
in input frames) with its cached velocities: its moving pixels travel their loci to where they
are at t, and the fill (clean plate where the object was, the frame elsewhere) takes the rest.
The pose on the other side of t is rendered the same way (backwards along its loci) and joins
by its share of the time (|t - s_near| / (|t - s_near| + |t - s_far|), at most a half) *only
where the two renditions agree* (:func:`agreeing_blend`): where one shows something the other
does not show within AGREE_SHIFT px (colour distance past AGREE x the shot's segmentation
threshold) the nearer alone is kept. So a moving object is never shown twice (a 50 : 50 blend of
two frames shows it twice, half see-through), while where both poses put the same thing the
error of each is halved. The farther pose is not used across a cut, past the retimed span, or
when only its object is cut by the frame edge (what lies beyond is a guess). An output frame
on the first frame of a pose is that frame's blur; on twos the second frame of a hold becomes a
true in-between. This is the paper's "retiming to a new frame rate" open problem: a shot on
twos retimed to 24 fps shows the motion as a camera running at 24 fps would have. Objects are
retimed by the whole frame's runs (an object on another cadence than the frame is timed by the
frame's). Cast shadows are smeared like any moving pixel here, and comet weighting is not
applied.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

from .cache import MotionCache
from .cadence import MAX_HOLD
from .compose import foreground_mask, smear_frame
from .errors import LocusError
from .frames_io import FrameSequence, PathLike, check_output_location, write_image
from .progress import Progress, as_progress
from .settings import RenderSettings

#: an output time this close to an input frame (in frames) is that frame
ON_FRAME = 1e-6


def output_times(n_in: int, fps_in: float, fps_out: float, whole: bool = False) -> List[float]:
    """Times (in input frames, 0 = the first) of the output frames: k * fps_in / fps_out for
    every k that stays within the input (0 .. n_in - 1), or with ``whole`` within its duration
    (t < n_in: the last frame is shown for a frame period too), so that the output lasts as long
    as the input (n_in / fps_in seconds)."""
    if not (fps_in > 0 and fps_out > 0 and math.isfinite(fps_in) and math.isfinite(fps_out)):
        raise LocusError(f"retime: frame rates must be > 0, got {fps_in} and {fps_out}")
    if n_in < 2:
        raise LocusError("retime: needs at least two input frames")
    step = fps_in / fps_out
    if whole:
        n_out = int(math.ceil(n_in / step - ON_FRAME))
    else:
        n_out = int(math.floor((n_in - 1) / step + ON_FRAME)) + 1
    return [k * step for k in range(n_out)]


def output_names(seq: FrameSequence, count: int, ext: str) -> List[str]:
    """Names of ``count`` output frames: the first input file's name with its frame number
    replaced by 1..count (same zero padding, at least 4 digits); a movie gives
    '<movie stem>_<k:04d>'."""
    first = seq.output_name(0, ext)
    stem = first[:-len(ext)]
    m = re.search(r"(\d+)(?!.*\d)", stem)
    width = max(4, len(m.group(1))) if m else 4
    if m is None:
        return [f"{stem}_{k:0{width}d}{ext}" for k in range(1, count + 1)]
    return [f"{stem[:m.start()]}{k:0{width}d}{stem[m.end():]}{ext}" for k in range(1, count + 1)]


def retime_frame(seq: FrameSequence, cache: MotionCache, t: float, rnd: RenderSettings,
                 plate: Optional[np.ndarray] = None, get=None,
                 span: Optional[Tuple[int, int]] = None, two_sided: bool = True) -> np.ndarray:
    """The output frame at time ``t`` (input frames), blurred with ``rnd`` (shutter in seconds,
    ``rnd.fps`` the INPUT frame rate). get(j): (frame j, its FrameMotion), for a caller that
    holds them (default: read and load). span: (first, last) input frames (0-based, inclusive)
    retimed, default the whole shot; t lies within [first, last + 1) (the last frame is shown
    for one frame period) and only frames of the span are read. two_sided: the other pose's
    rendition of the same time joins where the two agree (:func:`agreeing_blend`); False
    gives the nearer pose's alone. Returns (H, W, C) float32 linear, straight alpha."""
    rnd.validate()
    n = len(seq)
    lo, hi = span if span is not None else (0, n - 1)
    if not (0 <= lo <= hi < n):
        raise LocusError(f"retime: frames {lo}..{hi} are outside the input (0..{n - 1})")
    if not (lo - ON_FRAME <= t < hi + 1):
        raise LocusError(f"retime: time {t} is outside the input ({lo}..{hi} frames)")
    if get is None:
        memo: dict = {}

        def get(j: int):
            if j not in memo:   # a few frames, each asked for several times
                memo[j] = (seq.read(j), cache.load(j))
            return memo[j]
    fg = foreground_mask(rnd, seq)
    h = 0.5 * rnd.shutter_frames
    j, u = nearest_pose(max(t, lo), hi + 1, lambda k: get(k)[1], lo)
    # a pose that starts before the span is shown by its copy at the span's first frame
    j = max(j, lo)
    u = t - j

    def plate_of(q: int) -> Optional[np.ndarray]:
        motion = get(q)[1]
        if rnd.fill != "frame" and (plate is None or motion.camera is not None):
            return cache.frame_plate(motion)   # its shot's plate, in its view
        return plate

    def render_from(q: int, uq: float, pl: Optional[np.ndarray]) -> np.ndarray:
        frame, motion = get(q)
        return smear_frame(frame, motion, pl, rnd, fg.get(q) if fg else None,
                           window=(uq - h, uq + h))

    k = other_pose(j, u, lo, hi, lambda q: get(q)[1]) if two_sided else None
    if k is None:
        return render_from(j, u, plate_of(j))
    uk = t - k
    near = render_from(j, u, plate_of(j))
    far = render_from(k, uk, plate_of(k))
    return agreeing_blend(near, far, abs(u) / (abs(u) + abs(uk)), agreement_scale(cache, get(j)[1]))


def other_pose(j: int, u: float, lo: int, hi: int, motion_of) -> Optional[int]:
    """The first frame of the pose on the other side of time j + u from pose j (the next pose
    when u > 0, the previous one when u < 0), within frames lo..hi and in the same shot; None
    at an input frame, past the span's ends, or across a cut."""
    if abs(u) <= ON_FRAME:
        return None
    if u > 0:
        k = j + pose_start(motion_of(j), j)[1]
        if k > hi or j + u > k:
            return None
    else:
        if j - 1 < lo:
            return None
        k = max(pose_start(motion_of(j - 1), j - 1)[0], lo)
    a, b = motion_of(j), motion_of(k)
    ca, cb = getattr(a, "camera", None), getattr(b, "camera", None)
    if ca is not None and cb is not None and ca.shot != cb.shot:
        return None
    if getattr(b, "beyond", None) is not None and getattr(a, "beyond", None) is None:
        return None   # its object is cut by the frame edge: what lies beyond is a guess
    return k


#: the two renditions of an in-between are blended where they differ by less than this many
#: times the shot's segmentation threshold (linearly less towards it): the strongest copy that
#: can show of an object only one rendition has is then w_far x AGREE x threshold / 4
#: (5/255 at the threshold's floor)
AGREE = 2.0


def agreement_scale(cache: MotionCache, motion) -> float:
    """The colour distance (display units) below which two renditions show the same thing: the
    segmentation threshold of the frame's shot (:func:`core.segment.auto_threshold` of its
    cached noise; the threshold's floor when none is cached), times AGREE."""
    from .segment import THRESHOLD_FLOOR, auto_threshold
    cam = getattr(motion, "camera", None)
    noise = cache.load_noise(cam.shot if cam is not None else 0)
    return AGREE * (auto_threshold(noise) if noise is not None else THRESHOLD_FLOOR)


#: two renditions agree at a pixel where one matches the other within this many pixels
AGREE_SHIFT = 6
#: shifts tried per axis, evenly spaced over [-AGREE_SHIFT, AGREE_SHIFT]
AGREE_STEPS = 7


def nearest_match(a: np.ndarray, b: np.ndarray, ys: np.ndarray, xs: np.ndarray, r: int,
                  steps: int = AGREE_STEPS) -> np.ndarray:
    """(N,) float32: at the pixels (ys, xs) of display image ``a`` (H, W, 3), the smallest colour
    distance (:func:`core.segment.colour_distance`) to ``b`` shifted by up to ``r`` pixels
    (``steps`` shifts per axis, edges replicated): small where ``b`` shows the same thing
    nearby."""
    from .segment import colour_distance
    h, w = a.shape[:2]
    pa = np.ascontiguousarray(a[ys, xs].reshape(-1, 1, 3))
    best = None
    offsets = sorted({int(round(v)) for v in np.linspace(-r, r, steps)})
    for dy in offsets:
        yy = np.clip(ys + dy, 0, h - 1)
        for dx in offsets:
            pb = np.ascontiguousarray(b[yy, np.clip(xs + dx, 0, w - 1)].reshape(-1, 1, 3))
            d = colour_distance(pa, pb).reshape(-1)
            best = d if best is None else np.minimum(best, d, out=best)
    return best


def disagreement(a: np.ndarray, b: np.ndarray, r: int, scale: float) -> np.ndarray:
    """(H, W) float32: how far two display images (H, W, 3) differ where neither matches the
    other within ``r`` pixels (the larger of the two :func:`nearest_match` distances), worked
    out where their plain colour distance reaches half ``scale`` (elsewhere it is that plain
    distance, already small)."""
    from .segment import colour_distance
    d = colour_distance(a, b)
    ys, xs = np.nonzero(d >= 0.5 * scale)
    if ys.size and r > 0:
        d[ys, xs] = np.maximum(nearest_match(a, b, ys, xs, r), nearest_match(b, a, ys, xs, r))
    return d


def agreeing_blend(near: np.ndarray, far: np.ndarray, w_far: float, scale: float) -> np.ndarray:
    """The in-between from its two renditions (straight alpha, (H, W, C) float32 linear): the
    nearer pose's, with the farther pose's mixed in by ``w_far`` (its share of the time to the
    two poses, at most 0.5) where the two agree, fading linearly to none where they differ by
    ``scale`` (display units) or more (:func:`disagreement`: neither matches the other within
    AGREE_SHIFT px; 1 px smoothed). Where the two disagree (a wrong motion, an object whose
    shape changes) only the nearer shows, so a moving object is never shown twice; where they
    agree the mean has half the error of each."""
    import cv2
    from .compose import premultiply, unpremultiply
    from .segment import display_rgb
    d = disagreement(display_rgb(near), display_rgb(far), AGREE_SHIFT, scale)
    d = cv2.GaussianBlur(d, (0, 0), 1.0)
    w = (float(w_far) * np.clip(1.0 - d / max(scale, 1e-6), 0.0, 1.0)).astype(np.float32)
    pn, pf = premultiply(near), premultiply(far)
    return unpremultiply((pn + w[..., None] * (pf - pn)).astype(np.float32))


def pose_start(motion, j: int) -> Tuple[int, int]:
    """(first frame, length) of the pose frame j shows: its hold run (``motion.cadence``), or
    (j, 1) on ones, for a still (a run longer than ``core.cadence.MAX_HOLD``) or without holds."""
    from .cadence import MAX_HOLD
    cad = getattr(motion, "cadence", None)
    if cad is None or cad.run[1] > MAX_HOLD:
        return j, 1
    return int(cad.run[0]), int(cad.run[1])


def nearest_pose(t: float, n: int, motion_of, first: int = 0) -> Tuple[int, float]:
    """(first frame of the pose nearest to time t, offset t - that frame) in input frames.
    motion_of(j): frame j's FrameMotion; frames first .. n-1 are available. At a tie (t half-way)
    the earlier pose is taken, unless it is the first frame and the later one is not the last:
    a shot's end frames have one neighbour (their other side is a guess), so the pose with both
    is smeared."""
    i = min(int(math.floor(t + ON_FRAME)), n - 1)
    s0, length = pose_start(motion_of(i), i)
    s1 = s0 + length
    if s1 < n:
        d0, d1 = t - s0, s1 - t
        tie = abs(d1 - d0) <= ON_FRAME
        if (d1 < d0 and not tie) or (tie and s0 <= first and s1 + pose_start(motion_of(s1), s1)[1] < n):
            return s1, t - s1
    return s0, t - s0


def retime(seq: FrameSequence, cache: MotionCache, fps_out: float, rnd: RenderSettings,
           out_dir: PathLike, fmt: Optional[str] = None,
           progress: Optional[Progress] = None, span: Optional[Tuple[int, int]] = None,
           whole: bool = False) -> List[Path]:
    """Write the shot at ``fps_out`` (``rnd.fps`` = the input's rate) into ``out_dir``,
    named by :func:`output_names`, in the input's format (``fmt`` overrides), each file
    atomically; only the frames of one pose and the next are in memory at a time.
    span: (first, last) input frames (0-based, inclusive) to retime, default all (they must be
    analysed); whole: keep the span's duration (:func:`output_times`).
    progress: update('retime', done, total). Returns the written paths."""
    rnd.validate()
    check_output_location(out_dir, seq)
    lo, hi = span if span is not None else (0, len(seq) - 1)
    times = [lo + t for t in output_times(hi - lo + 1, rnd.fps, fps_out, whole)]
    cache.require(seq, range(lo, hi + 1))
    info = seq.output_info(fmt)
    names = output_names(seq, len(times), info.ext)
    plate = None   # each frame's own (its shot's plate, in its view)
    prog = as_progress(progress)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    held: dict = {}

    def get(j: int) -> Tuple[np.ndarray, object]:
        if j not in held:
            held[j] = (seq.read(j), cache.load(j))
        return held[j]

    written: List[Path] = []
    prog.update("retime", 0, len(times))
    for k, (t, name) in enumerate(zip(times, names), 1):
        prog.check()
        i = int(math.floor(t + ON_FRAME))
        for j in [j for j in held if j < i - MAX_HOLD or j > i + MAX_HOLD + 1]:
            del held[j]
        img = retime_frame(seq, cache, t, rnd, plate, get, (lo, hi))
        path = out / name
        write_image(path, img, info)
        written.append(path)
        prog.update("retime", k, len(times))
    return written


__all__ = ("output_times", "output_names", "retime_frame", "retime", "nearest_pose", "pose_start",
           "other_pose", "agreeing_blend", "disagreement", "nearest_match")
