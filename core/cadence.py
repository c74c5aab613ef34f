"""Holds: animation on twos, threes (a pose photographed once and shown for several frames).

A frame *holds* the previous pose where it equals the previous frame within the footage's
noise: for the whole frame, or for one object (a blob of the moving mask) while others move.
Motion is then estimated between distinct poses only, and every frame of a hold gets the motion
of its pose timed by the pose interval, so both frames of a hold on twos get the blur the pose
would have had filmed at 12 fps with the same shutter in seconds.

Conventions: frame indices are 0-based positions in the sequence; a *run* ``(s, e)`` is the
inclusive range of frames showing one pose; its length ``L = e - s + 1`` is the pose's cadence
(1 = on ones, 2 = on twos, ...). A pose's velocity (pixels per frame) is its displacement to the
next pose over ``L`` (forward) and to the previous pose over the previous run's length
(backward). Runs longer than :data:`MAX_HOLD` are *still* (the object rests): they are timed as
on ones (each frame against its neighbours), so a long pause does not spread one move over it.

Equality within the noise (:func:`changed_map`): both frames' display gray is smoothed
(Gaussian, :data:`HOLD_BLUR` px), and a pixel has changed where the difference exceeds
``max(HOLD_ABS, HOLD_NOISE * sigma)``, sigma the pair's own noise (1.4826 x the median absolute
difference over the frame: most of a frame is static, so this is the sensor / grain /
compression noise between the two files); specks are opened away. The whole frame holds when
fewer than ``min_area`` pixels changed; an object holds when fewer than :data:`OBJECT_CHANGED`
of the pixels around it (its blob grown by :data:`OBJECT_GROW` px) changed. Each test reads
only the two frames, so a chunk of a shot finds the same holds as the whole shot.

Under a moving camera (a character on twos over a camera move on ones) the whole frame changes
every frame, so the previous frame is first brought to the frame's view by the camera's
homography between them (``camera(a, b)``: frame a's pixels to frame b's, the
``core.camera`` convention) and the objects are compared there; a blob's region is carried
along by the camera to the frame it is tested in. The whole frame never holds while the camera
moves (each frame has its own view). An object held under a moving camera is timed as it moves
in the world: its own displacement to the next (previous) pose, the camera taken out, over the
pose interval, plus the camera's motion over one frame (the camera runs on ones).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

#: runs longer than this many frames are a still (timed as on ones), not a cadence
MAX_HOLD = 4
#: Gaussian smoothing (sigma, pixels) of the gray before the hold test
HOLD_BLUR = 1.5
#: smallest difference (display gray, 0..1) that counts as a change (5/255)
HOLD_ABS = 0.02
#: a change is also at least this many times the pair's noise sigma
HOLD_NOISE = 6.0
#: an object holds when fewer changed pixels than this are around it
OBJECT_CHANGED = 12
#: the object's region for its hold test: its blob grown by this many pixels
OBJECT_GROW = 3

#: a camera whose frame corners move less than this (pixels) between two frames is still for
#: the whole-frame hold test
CAMERA_STILL = 0.5

CADENCE_NAMES = {1: "on ones", 2: "on twos", 3: "on threes", 4: "on fours"}

#: camera(a, b): the 3x3 homography from frame a's pixels to frame b's (None: locked off)
Camera = Callable[[int, int], Optional[np.ndarray]]


def smoothed(gray: np.ndarray) -> np.ndarray:
    """A display gray (0..1 float32) smoothed for the hold test (Gaussian, HOLD_BLUR px)."""
    return cv2.GaussianBlur(np.asarray(gray, np.float32), (0, 0), HOLD_BLUR)


def changed_map(gray_a: np.ndarray, gray_b: np.ndarray,
                b_to_a: Optional[np.ndarray] = None, smooth: bool = True) -> np.ndarray:
    """(H, W) bool, in frame b's pixels: where two frames' display grays (0..1 float32) differ
    beyond the noise. b_to_a: the camera from b's pixels to a's (a 3x3 homography): a is
    brought to b's view first (smoothed, then bicubic), and what a does not show is unchanged.
    smooth=False: the grays are :func:`smoothed` already."""
    a, b = (smoothed(g) if smooth else g for g in (gray_a, gray_b))
    h, w = b.shape
    valid = None
    if b_to_a is not None:
        g = np.asarray(b_to_a, np.float64)
        a = cv2.warpPerspective(a, g, (w, h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REPLICATE)
        inside = cv2.warpPerspective(np.ones((h, w), np.uint8), g, (w, h),
                                     flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                     borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        valid = cv2.erode(inside, np.ones((5, 5), np.uint8)).astype(bool)
    d = cv2.absdiff(a, b)
    if valid is not None:
        d[~valid] = 0.0
    sub = d[::4, ::4]
    sigma = 1.4826 * float(np.median(np.abs(sub - np.median(sub))))
    ch = (d > max(HOLD_ABS, HOLD_NOISE * sigma)).astype(np.uint8)
    return cv2.morphologyEx(ch, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


@dataclass
class FrameCadence:
    """What the hold detection found at one frame (cached with its motion).

    held: the whole frame equals the previous one (within the noise).
    run: (start, length) of the whole frame's run (length MAX_HOLD + 1 = a still or longer).
    objects: run length of each moving object (blob) of the frame, same capping (blobs that do
        not move, such as a ghost of the object in the median plate, are left out).
    intervals: (backward, forward) pose interval in frames the frame's motion was timed by
        (the largest share of its moving pixels; (1, 1) on ones).
    """

    held: bool
    run: Tuple[int, int]
    objects: Tuple[int, ...] = ()
    intervals: Tuple[float, float] = (1.0, 1.0)

    @property
    def on_ones(self) -> bool:
        """The frame, and every moving object in it, is a new pose each frame, and its motion is
        timed by one-frame intervals both ways."""
        return (self.run[1] == 1 and all(o == 1 for o in self.objects)
                and self.intervals == (1.0, 1.0))

    def to_array(self) -> np.ndarray:
        return np.array([int(self.held), self.run[0], self.run[1], self.intervals[0],
                         self.intervals[1], *self.objects], np.float64)

    @staticmethod
    def from_array(a: np.ndarray) -> "FrameCadence":
        a = np.asarray(a, np.float64)
        return FrameCadence(bool(a[0]), (int(a[1]), int(a[2])),
                            tuple(int(v) for v in a[5:]), (float(a[3]), float(a[4])))


Region = Tuple[Tuple[slice, slice], np.ndarray]


def _map_point(g: np.ndarray, x, y):
    """Where the homography g (3x3) takes the point(s) (x, y) (floats or arrays, pixels)."""
    d = g[2, 0] * x + g[2, 1] * y + g[2, 2]
    return (g[0, 0] * x + g[0, 1] * y + g[0, 2]) / d, (g[1, 0] * x + g[1, 1] * y + g[1, 2]) / d


def shift_region(region: Region, g: np.ndarray, shape: Tuple[int, int]) -> Region:
    """A region (box slices, mask in the box) of one frame carried to another by the camera
    ``g`` (3x3, this frame's pixels to the other's): shifted by the whole pixels its box centre
    moves, cut to the frame (shape: (H, W))."""
    (ys, xs), sel = region
    cx, cy = 0.5 * (xs.start + xs.stop - 1), 0.5 * (ys.start + ys.stop - 1)
    tx, ty = _map_point(np.asarray(g, np.float64), cx, cy)
    dx, dy = int(round(tx - cx)), int(round(ty - cy))
    h, w = shape
    y0, y1, x0, x1 = ys.start + dy, ys.stop + dy, xs.start + dx, xs.stop + dx
    cy0, cy1, cx0, cx1 = max(y0, 0), min(y1, h), max(x0, 0), min(x1, w)
    if cy0 >= cy1 or cx0 >= cx1:
        return (slice(0, 0), slice(0, 0)), np.zeros((0, 0), bool)
    return (slice(cy0, cy1), slice(cx0, cx1)), sel[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0]


class HoldFinder:
    """Memoised hold tests over a shot of ``n`` frames. gray(j): the (H, W) display gray of
    frame j (0..1 float32); min_area: the whole frame holds below this many changed pixels;
    camera(a, b): the camera from frame a's pixels to frame b's (None, or returning None:
    locked off)."""

    def __init__(self, n: int, gray: Callable[[int], np.ndarray], min_area: int,
                 camera: Optional[Camera] = None) -> None:
        self.n = int(n)
        self.gray = gray
        self.min_area = int(min_area)
        self.camera = camera
        self._changed: Dict[int, tuple] = {}   # packed maps, counts, shapes
        self._smoothed: Dict[int, np.ndarray] = {}   # the last frames' smoothed grays
        self._cam: Dict[Tuple[int, int], Optional[np.ndarray]] = {}

    def relative(self, a: int, b: int) -> Optional[np.ndarray]:
        """The camera from frame a's pixels to frame b's, or None (locked off, or a == b)."""
        if self.camera is None or a == b:
            return None
        if (a, b) not in self._cam:
            if len(self._cam) > 64:
                self._cam.clear()
            g = self.camera(a, b)
            self._cam[(a, b)] = None if g is None else np.asarray(g, np.float64) / g[2][2]
        return self._cam[(a, b)]

    def camera_moves(self, j: int) -> bool:
        """Whether the camera moved between frames j-1 and j (a frame corner by CAMERA_STILL px)."""
        from .camera import corner_shift
        g = self.relative(j, j - 1)
        if g is None:
            return False
        h, w = self.gray(j).shape[:2]
        return corner_shift(g, w, h) >= CAMERA_STILL

    def changed(self, j: int) -> np.ndarray:
        """Changed pixels between frames j-1 and j (1 <= j < n), (H, W) bool."""
        bits, _, shape = self._change(j)
        return np.unpackbits(bits, axis=1, count=shape[1]).astype(bool)

    def _change(self, j: int) -> Tuple[np.ndarray, int, Tuple[int, int]]:
        """Frame j's change map packed 8 pixels a byte along its rows (np.packbits, axis 1),
        its count of changed pixels and its (H, W): a shot's maps are kept (memoised) at an
        eighth of the size of a bool map (a 3840x2160 map 1 MB)."""
        if j not in self._changed:
            if len(self._changed) > 4 * MAX_HOLD + 8:  # keep the memo small: far frames go
                for k in sorted(self._changed, key=lambda k: abs(k - j))[2 * MAX_HOLD + 4:]:
                    del self._changed[k]
            ch = changed_map(self._smooth(j - 1), self._smooth(j), self.relative(j, j - 1),
                             smooth=False)
            self._changed[j] = (np.packbits(ch, axis=1), int(np.count_nonzero(ch)), ch.shape)
        return self._changed[j]

    def _smooth(self, j: int) -> np.ndarray:
        """Frame j's gray :func:`smoothed`, kept for the next test (each frame takes part in
        two: with the frame before it and the frame after it)."""
        if j not in self._smoothed:
            if len(self._smoothed) >= 3:
                del self._smoothed[max(self._smoothed, key=lambda k: abs(k - j))]
            self._smoothed[j] = smoothed(self.gray(j))
        return self._smoothed[j]

    def held(self, j: int, region: Optional[Region] = None, origin: Optional[int] = None) -> bool:
        """Whether frame j repeats frame j-1: the whole frame (never while the camera moves), or
        on ``region`` ((box slices, bool mask inside the box) in frame ``origin``'s pixels,
        default j; carried to frame j by the camera) only. Frame 0 holds nothing."""
        if not 1 <= j < self.n:
            return False
        if region is None and self.camera_moves(j):
            return False
        bits, count, shape = self._change(j)
        if region is None:
            return count < self.min_area
        g = self.relative(origin, j) if origin is not None else None
        if g is not None:
            region = shift_region(region, g, shape)
        (ys, xs), sel = region
        if ys.stop <= ys.start or xs.stop <= xs.start:
            return True
        # the box's columns unpacked from the bytes that hold them
        b0 = xs.start // 8
        part = np.unpackbits(bits[ys, b0:(xs.stop + 7) // 8], axis=1)
        part = part[:, xs.start - 8 * b0:xs.stop - 8 * b0].astype(bool)
        return int(np.count_nonzero(part[sel])) < OBJECT_CHANGED

    def run(self, j: int, region: Optional[Region] = None) -> Tuple[int, int]:
        """(start, end) inclusive of the run through frame j (whole frame or ``region``, in
        frame j's pixels), looking at most MAX_HOLD + 1 frames each way (a longer run is a
        still)."""
        s = j
        while s > 0 and j - s <= MAX_HOLD and self.held(s, region, j):
            s -= 1
        e = j
        while e + 1 < self.n and e - j <= MAX_HOLD and self.held(e + 1, region, j):
            e += 1
        return s, e


def blob_region(labels: np.ndarray, label: int, bbox: Tuple[int, int, int, int]
                ) -> Tuple[Tuple[slice, slice], np.ndarray]:
    """(box, mask in the box) of a blob grown by OBJECT_GROW px. bbox: (x, y, w, h)."""
    h, w = labels.shape
    g = OBJECT_GROW
    x, y, bw, bh = bbox
    box = (slice(max(y - g, 0), min(y + bh + g, h)), slice(max(x - g, 0), min(x + bw + g, w)))
    sel = (labels[box] == label).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1))
    return box, cv2.dilate(sel, k).astype(bool)


def run_length(s: int, e: int) -> int:
    """A run's length, capped at MAX_HOLD + 1 (a still)."""
    return min(e - s + 1, MAX_HOLD + 1)


@dataclass
class PosePlan:
    """How one frame's objects are timed. For each blob label: its forward / backward target
    frame (None past the shot's ends) and the pose intervals (frames) to divide by."""

    fwd: Dict[int, Optional[int]] = field(default_factory=dict)
    bwd: Dict[int, Optional[int]] = field(default_factory=dict)
    dt_fwd: Dict[int, float] = field(default_factory=dict)
    dt_bwd: Dict[int, float] = field(default_factory=dict)
    runs: Dict[int, Tuple[int, int]] = field(default_factory=dict)


def plan_frame(i: int, labels: np.ndarray, blobs: Sequence, finder: HoldFinder) -> PosePlan:
    """Targets and intervals of each blob of frame i (see the module docstring); the previous
    pose's interval is the run of what lies in the previous pose under the blob (its blob in
    the target frame is found later, with the motion: :func:`previous_interval`)."""
    plan = PosePlan()
    n = finder.n
    for b in blobs:
        region = blob_region(labels, b.label, b.bbox)
        s, e = finder.run(i, region)
        length = run_length(s, e)
        plan.runs[b.label] = (s, e)
        if length > MAX_HOLD:  # a still: as on ones
            s = e = i
            length = 1
        plan.fwd[b.label] = e + 1 if e + 1 < n else None
        plan.bwd[b.label] = s - 1 if s >= 1 else None
        plan.dt_fwd[b.label] = float(length)
        plan.dt_bwd[b.label] = float(length)  # refined by previous_interval
    return plan


def previous_interval(target: int, landing_labels: np.ndarray, finder: HoldFinder,
                      labels_t: np.ndarray, blobs_t: Sequence, default: float) -> float:
    """The run length of the previous pose: the blob of frame ``target`` on which most of an
    object's pixels land (``landing_labels``: labels_t at the landed positions, 0 = none) and
    its run backwards from ``target``; ``default`` when nothing lands or it is a still."""
    lab = landing_labels[landing_labels > 0]
    if lab.size == 0:
        return default
    best = int(np.bincount(lab).argmax())
    blob = next((b for b in blobs_t if b.label == best), None)
    if blob is None:
        return default
    region = blob_region(labels_t, best, blob.bbox)
    s = target
    while s > 0 and target - s <= MAX_HOLD and finder.held(s, region, target):
        s -= 1
    length = target - s + 1
    return float(length) if length <= MAX_HOLD else 1.0


@dataclass
class PoseMotion:
    """One frame's motion at the pose rate (what :func:`pose_motion` returns).

    forward / backward: (H, W, 2) float32 velocities, pixels per frame, of the pose towards
        the next / previous pose (zero outside the mask; None past the shot's ends): the
        displacement between the poses divided by the pose interval.
    forward_disp / backward_disp: the same as displacements to the target frames (for the
        frame-edge extents, which compare with the target frames' masks).
    mask_prev / mask_next: the moving masks of the backward / forward target frames (the one
        most of the frame's moving pixels point to), None past the ends or for an empty mask.
    """

    mask: np.ndarray
    forward: Optional[np.ndarray]
    backward: Optional[np.ndarray]
    forward_disp: Optional[np.ndarray]
    backward_disp: Optional[np.ndarray]
    mask_prev: Optional[np.ndarray]
    mask_next: Optional[np.ndarray]
    cadence: FrameCadence


#: a blob whose median speed on both sides is below this (pixels per frame) is not moving (a
#: ghost of the object in the median plate, a still prop): left out of the cadence it reports
STILL_SPEED = 0.25


def _moves(blob, labels: np.ndarray, f: Optional[np.ndarray], b: Optional[np.ndarray]) -> bool:
    x, y, w, h = blob.bbox
    sel = labels[y:y + h, x:x + w] == blob.label
    for fld in (f, b):
        if fld is not None:
            v = fld[y:y + h, x:x + w][sel]
            if float(np.median(np.hypot(v[:, 0], v[:, 1]))) >= STILL_SPEED:
                return True
    return False


def pose_velocity(disp: np.ndarray, dmap: np.ndarray, tmap: np.ndarray, mask: np.ndarray,
                  i: int, step: int, finder: HoldFinder) -> np.ndarray:
    """(H, W, 2) float32 velocity (pixels per frame) of frame i's moving pixels from their
    displacement ``disp`` to their target frames ``tmap`` (per pixel) over their pose interval
    ``dmap`` (frames). Locked off: ``disp / dmap``. Under a moving camera (``finder.camera``)
    the pose's own displacement (the camera from i to the target taken out) over the interval,
    plus the camera's motion from i to i + step (one frame: the camera runs on ones)."""
    vel = disp / dmap[..., None]
    if finder.camera is None:
        return vel
    from .camera import object_field
    one = finder.relative(i, i + step)
    for t in set(int(v) for v in np.unique(tmap[mask])) - {-1}:
        g = finder.relative(i, t)
        if g is None:
            continue
        sel = mask & (tmap == t)
        own = object_field(disp, sel, g)
        ys, xs = np.nonzero(sel)
        x, y = xs.astype(np.float64), ys.astype(np.float64)
        if one is not None:
            cx, cy = _map_point(one, x, y)
        else:  # the shot's end: the camera's mean motion towards the target
            cx, cy = _map_point(g, x, y)
            cx, cy = x + (cx - x) / abs(t - i), y + (cy - y) / abs(t - i)
        vel[ys, xs, 0] = own[ys, xs, 0] / dmap[ys, xs] + (cx - x)
        vel[ys, xs, 1] = own[ys, xs, 1] / dmap[ys, xs] + (cy - y)
    return vel


def mask_box(mask: np.ndarray) -> Optional[Tuple[slice, slice]]:
    """The bounding box (row and column slices) of a mask's pixels; None when it has none."""
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    return None if w == 0 else (slice(y, y + h), slice(x, x + w))


def _timed(vel: np.ndarray, dmap: np.ndarray, box: Tuple[slice, slice]) -> np.ndarray:
    """Velocities (H, W, 2, zero outside ``box``) times their pose intervals ``dmap`` (the
    box's): the displacements to the target poses."""
    out = np.zeros(vel.shape, vel.dtype)   # calloc'd: only the box's pages are touched
    out[box] = vel[box] * dmap[..., None]
    return out


def pose_motion(i: int, get: Callable, pair: Callable, finder: HoldFinder) -> PoseMotion:
    """Frame i's motion between distinct poses.

    get(j) -> (image, mask, core.motion.FrameData) of frame j; pair(i, j[, priors]) ->
    core.motion.PairMotion from frame i to frame j (the estimator; priors: per label of i, the
    predicted motion, :mod:`core.coherence`). Each blob of frame i is
    timed by its own run (:func:`plan_frame`): its field comes from the pair towards the frame
    after its run (forward) and before it (backward), divided by the pose intervals; a blob
    that only one side explains keeps its velocity (``core.motion.mirror_unexplained``, here
    in velocities, so the other pose's interval does not matter)."""
    from .motion import PairMotion, gray8_of, mirror_unexplained, side_error
    n = finder.n
    _, mask, prep = get(i)
    held = finder.held(i)
    ws, we = finder.run(i)
    labels = prep.labels
    if not mask.any():
        z = np.zeros(mask.shape + (2,), np.float32)
        f = z if i + 1 < n else None
        b = z.copy() if i > 0 else None
        return PoseMotion(mask, f, b, f, b, None, None,
                          FrameCadence(held, (ws, run_length(ws, we))))
    plan = plan_frame(i, labels, prep.blobs, finder)
    nlab = int(labels.max()) + 1
    # the per-pixel maps are worked out in the box around the moving pixels (outside it every
    # field is zero, every interval 1)
    box = mask_box(mask)
    lab_box, in_box = labels[box], mask[box]
    sides = {}
    # backward first: each blob's forward match is chosen with the motion its backward one
    # predicts (constant velocity from pose to pose, core.coherence)
    priors: Dict[int, object] = {}
    for name, targets, default in (("bwd", plan.bwd, i - 1), ("fwd", plan.fwd, i + 1)):
        tlut = np.full(nlab, default if 0 <= default < n else -1, np.int64)
        for lab, t in targets.items():
            tlut[lab] = -1 if t is None else t
        tmap = tlut[lab_box]                       # target frame per pixel of the box
        disp = np.zeros(mask.shape + (2,), np.float32)
        guess = np.zeros(mask.shape, bool)
        pms: Dict[int, object] = {}
        for t in sorted(set(int(v) for v in np.unique(tmap[in_box])) - {-1}):
            pm = pair(i, t, priors) if name == "fwd" and priors else pair(i, t)
            pms[t] = pm
            sel = (tmap == t) & in_box
            disp[box][sel] = pm.field[box][sel]
            if pm.guessed is not None:
                guess[box] |= sel & pm.guessed[box]
        sides[name] = (tlut, tmap, disp, pms, guess)
        if name == "bwd":
            from .coherence import opposite_prior
            for t, pm in pms.items():
                priors.update(opposite_prior([m for m in pm.blobs if tlut[m.label] == t]))
    # the previous pose's interval, from the blob of the backward target each object lands on
    _, _, bdisp, _, _ = sides["bwd"]
    for b in prep.blobs:
        t = plan.bwd.get(b.label)
        s, e = plan.runs[b.label]
        if t is None or run_length(s, e) > MAX_HOLD:
            plan.dt_bwd[b.label] = 1.0 if run_length(s, e) > MAX_HOLD else plan.dt_bwd[b.label]
            continue
        ys, xs = np.nonzero(labels[b.bbox[1]:b.bbox[1] + b.bbox[3], b.bbox[0]:b.bbox[0] + b.bbox[2]]
                            == b.label)
        step = max(1, ys.size // 400)
        ys, xs = ys[::step] + b.bbox[1], xs[::step] + b.bbox[0]
        lx = np.rint(xs + bdisp[ys, xs, 0]).astype(np.int64)
        ly = np.rint(ys + bdisp[ys, xs, 1]).astype(np.int64)
        _, _, prep_t = get(t)
        h, w = labels.shape
        ok = (lx >= 0) & (lx < w) & (ly >= 0) & (ly < h)
        landing = prep_t.labels[ly[ok], lx[ok]]
        plan.dt_bwd[b.label] = previous_interval(t, landing, finder, prep_t.labels, prep_t.blobs,
                                                 plan.dt_bwd[b.label])
    vel: Dict[str, Optional[PairMotion]] = {}
    dtmaps = {}
    dluts = {}
    for name, dts in (("fwd", plan.dt_fwd), ("bwd", plan.dt_bwd)):
        tlut, tmap, disp, pms, guess = sides[name]
        dlut = np.ones(nlab, np.float32)
        for lab, dt in dts.items():
            dlut[lab] = dt
        dmap = dlut[lab_box]                       # pose interval per pixel of the box
        dtmaps[name] = dmap
        dluts[name] = dlut
        if not pms:
            vel[name] = None
            continue
        step = 1 if name == "fwd" else -1
        if finder.camera is None:
            field_v = np.zeros(mask.shape + (2,), np.float32)
            field_v[box] = pose_velocity(disp[box], dmap, tmap, in_box, i, step, finder)
        else:
            full_t = np.full(mask.shape, tlut[0], np.int64)
            full_d = np.ones(mask.shape, np.float32)
            full_t[box], full_d[box] = tmap, dmap
            field_v = pose_velocity(disp, full_d, full_t, mask, i, step, finder)
        blobs, unexplained, started = [], [], []
        for t, pm in pms.items():
            for m in pm.blobs:
                if tlut[m.label] == t:
                    dt = float(dlut[m.label])
                    blobs.append(replace(m, angle=m.angle / dt,
                                         translation=(m.translation[0] / dt, m.translation[1] / dt)))
            unexplained += [lab for lab in pm.unexplained if tlut[lab] == t]
            started += [lab for lab in pm.started if tlut[lab] == t]
        # a blob without a target on this side (its run reaches the shot's end) is unexplained
        unexplained += [lab for lab in range(1, nlab) if tlut[lab] == -1]
        vel[name] = PairMotion(field_v.astype(np.float32, copy=False), blobs, unexplained,
                               guessed=guess if guess.any() else None, started=started)
    fwd, bwd = vel["fwd"], vel["bwd"]
    from .coherence import implausible_sides
    # in velocities: pose intervals cancel; the silhouette confirms a long side only where
    # every object's target on both sides is the adjacent frame (the shot is on ones at i)
    ones = all(sides[n][0][b.label] == i + k and dts.get(b.label, 1.0) == 1.0
               for n, k, dts in (("fwd", 1, plan.dt_fwd), ("bwd", -1, plan.dt_bwd))
               for b in prep.blobs)

    def judged(forward: bool, lab: int, box, sel: np.ndarray, own: np.ndarray,
               mirrored: np.ndarray, camera_ok: bool = False) -> Optional[bool]:
        # whether a blob's own velocity explains its target pose at least as well as the other
        # side's mirrored one (locked off: velocity x interval = displacement; under a moving
        # camera only a one-frame interval is, and only with camera_ok); None: unknown
        name = "fwd" if forward else "bwd"
        t = int(sides[name][0][lab])
        dt = float(dluts[name][lab])
        if t < 0 or (finder.camera is not None and not (camera_ok and dt == 1.0)):
            return None
        a8, b8 = gray8_of(prep), gray8_of(get(t)[2])
        return side_error(a8, b8, box, sel, own * dt) <= side_error(a8, b8, box, sel, mirrored * dt)

    def keeps_own(*args) -> bool:   # a started blob: its own velocity where it explains
        return judged(*args) is True

    def explains(*args) -> bool:    # a long side the silhouette confirms: unless it does not
        return judged(*args, camera_ok=True) is not False
    implausible_sides(fwd, bwd, labels, prep.blobs,
                      (get(i + 1)[1], get(i - 1)[1]) if ones and fwd is not None
                      and bwd is not None else None, explains)
    mirror_unexplained(fwd, bwd, labels, keeps_own)
    f = None if fwd is None else fwd.field
    b = None if bwd is None else bwd.field

    def main_target(name: str) -> Optional[int]:
        tmap = sides[name][1][in_box]
        tmap = tmap[tmap >= 0]
        return None if tmap.size == 0 else int(np.bincount(tmap).argmax())

    tn, tp = main_target("fwd"), main_target("bwd")
    fd, bd = (None if v is None else _timed(v, dtmaps[name], box)
              for v, name in ((f, "fwd"), (b, "bwd")))
    moving = [bl for bl in prep.blobs if _moves(bl, labels, f, b)]
    big = max(moving or prep.blobs, key=lambda bl: bl.area).label if prep.blobs else 0
    cad = FrameCadence(held, (ws, run_length(ws, we)),
                       tuple(run_length(*plan.runs[bl.label]) for bl in moving),
                       (float(plan.dt_bwd.get(big, 1.0)), float(plan.dt_fwd.get(big, 1.0))))
    return PoseMotion(mask, f, b, fd, bd,
                      get(tp)[1] if tp is not None else None,
                      get(tn)[1] if tn is not None else None, cad)


class pose_frame_motion:
    """The analysis of a shot with holds: ``obj(i)`` is frame i's ``core.cache.FrameMotion``
    at the pose rate (:func:`pose_motion`, plus the frame-edge extents). A frame that holds the
    whole previous frame takes the motion worked out at its run's first frame, so every frame
    of a hold gets the same motion whichever frames are analysed (a chunk of the shot).
    get / pair: as for :func:`pose_motion`; min_area: ``EstimateSettings.min_blob_area``;
    camera(a, b): the camera between two frames of the shot (:class:`HoldFinder`).
    The analysis of frame i may read frames up to ``2 * MAX_HOLD + 2`` either side (the
    previous pose's run); :meth:`keep` says which frames are worth keeping in memory."""

    def __init__(self, n: int, get: Callable, pair: Callable, min_area: int,
                 camera: Optional[Camera] = None) -> None:
        self.get = get
        self.pair = pair
        self.finder = HoldFinder(n, lambda j: get(j)[2].gray, min_area, camera)
        self._memo: Dict[int, object] = {}

    def keep(self, i: int) -> Tuple[int, int]:
        """(first, last) frames worth keeping in memory when analysing frame i in order: its
        run and the frame before it (and the one before that when it holds: the previous
        pose's first frame), and the frames ahead the next runs may need; the hold tests of
        older frames are remembered as change maps, so an older frame asked for again (rarely)
        is read again."""
        s, e = self.finder.run(i)
        before = min(s, i) - 1
        return before - int(self.finder.held(before)), i + MAX_HOLD + 1

    def __call__(self, i: int):
        from .cache import FrameMotion
        from .edges import beyond_at_analysis
        s, e = self.finder.run(i)
        rep = s if run_length(s, e) <= MAX_HOLD else i
        if rep not in self._memo:
            # frames are analysed in order: an older run's motion is not asked for again (if
            # it is, it is worked out again, the same): each is several full-frame planes
            self._memo = {k: v for k, v in self._memo.items() if k > rep}
            pm = pose_motion(rep, self.get, self.pair, self.finder)
            beyond = beyond_at_analysis(pm.mask, pm.forward_disp, pm.backward_disp,
                                        pm.mask_prev, pm.mask_next)
            nbm = (pm.mask_prev, pm.mask_next) if (pm.mask_prev is not None
                                                   or pm.mask_next is not None) else None
            self._memo[rep] = FrameMotion(pm.mask, pm.forward, pm.backward, beyond, nbm,
                                          pm.cadence)
        m = self._memo[rep]
        cad = replace(m.cadence, held=self.finder.held(i))
        return replace(m, cadence=cad)


def describe(cadences: Sequence[Optional[FrameCadence]], fps: Optional[float],
             numbers: Sequence[int]) -> List[str]:
    """One line per stretch of one cadence, e.g. 'on twos: 12 poses/s, frames 1-48'
    (frame numbers as in the file names), with a note where objects move at another cadence
    ('; objects on ones and on twos'). Frames not analysed (None) are skipped; without
    ``fps`` the poses per second are left out."""
    def name(length: int) -> str:
        return CADENCE_NAMES.get(length, "still") if length <= MAX_HOLD else "still"

    items = [(k, c) for k, c in enumerate(cadences) if c is not None]
    lines: List[str] = []
    k0 = 0
    while k0 < len(items):
        length = items[k0][1].run[1]
        k1 = k0
        objs: set = set(items[k0][1].objects)
        while k1 + 1 < len(items) and items[k1 + 1][1].run[1] == length \
                and items[k1 + 1][0] == items[k1][0] + 1:
            k1 += 1
            objs |= set(items[k1][1].objects)
        a, b = numbers[items[k0][0]], numbers[items[k1][0]]
        text = f"{name(length)}"
        if length <= MAX_HOLD and fps:
            text += f": {fps / length:.3g} poses/s"
        text += f", frames {a}-{b}" if a != b else f", frame {a}"
        others = sorted(o for o in objs if o != length)
        if others:
            text += "; objects " + " and ".join(name(o) for o in sorted(objs))
        lines.append(text)
        k0 = k1 + 1
    return lines


def report(cache, numbers: Sequence[int], indices: Sequence[int],
           fps: Optional[float]) -> List[str]:
    """:func:`describe` of the analysed frames ``indices`` of a ``core.cache.MotionCache``
    (frames cached without hold detection are left out)."""
    cads: List[Optional[FrameCadence]] = [None] * (max(indices) + 1 if indices else 0)
    for i in indices:
        cads[i] = cache.load_cadence(i)
    return describe(cads, fps, numbers)


__all__ = ("MAX_HOLD", "PoseMotion", "mask_box", "pose_motion", "pose_velocity",
           "pose_frame_motion",
           "changed_map", "FrameCadence", "HoldFinder", "PosePlan", "plan_frame",
           "previous_interval", "blob_region", "shift_region", "run_length", "describe",
           "report")
