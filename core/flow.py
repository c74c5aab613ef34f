"""Stage 4: flow correction (Brostow & Essa 2001, sec. 2.3).

The blob motions give a per-pixel map V (position in b minus position in a, at a's pixels). The
paper warps frame a forward by V into I_r(b) and refines with optical flow between I_r(b) and b.
We do the equivalent *backward* warp, which leaves no holes: frame b is resampled into a's
coordinates, ``W(x) = b(x + V(x))`` (cv2.remap), so W looks like a wherever V is right. The
residual flow r from a to W (``a(x) ~ W(x + r(x))``) is computed with the chosen optical flow, and
composed with V::

    V'(x) = r(x) + V(x + r(x))          (V resampled at x + r by cv2.remap)

since a's pixel x sits at x + r in W, which is b's pixel (x + r) + V(x + r).

Fields are float32 (H, W, 2), pixels, x right / y down. Flow runs on 8-bit display gray (or BGR
for RLOF). At 1080p only a region of interest around the moving pixels need be computed (``roi``);
``hold`` marks pixels where W is taken from a itself (the static background), so the flow is not
disturbed by where the object went in b.
"""

from __future__ import annotations

from typing import Callable, Dict, Optional, Tuple

import cv2
import numpy as np

from .errors import LocusError
from .segment import display_gray

__all__ = ["FLOW_METHODS", "refine_field", "compute_flow", "to_gray8", "warp_backward", "local_error"]

#: refining flows: 'dis' (DIS medium preset, the default: lowest end-point error and best
#: motion-region PSNR on the benchmark's Cycles scenes), 'dis_fast' (DIS fast preset), 'pcaflow',
#: 'rlof' (robust local flow, hierarchical, opencv-contrib), 'deepflow', 'none' (blob motion
#: only). Their accuracy and speed are in BENCHMARKS.md ('Refining flow methods') and
#: bench/bench_estimation.py. Farneback and TV-L1 were measured and left out (Farneback did not
#: correct an 8 px residual; TV-L1 took over 2 s on a 700x700 crop).
FLOW_METHODS: Tuple[str, ...] = ("dis", "dis_fast", "pcaflow", "rlof", "deepflow", "none")


def to_gray8(frame: np.ndarray) -> np.ndarray:
    """8-bit display gray of a frame: uint8 (H, W) passes through; float (H, W) is taken as
    display gray in [0, 1]; float (H, W, 3|4) as linear RGB(A)."""
    frame = np.asarray(frame)
    if frame.dtype == np.uint8 and frame.ndim == 2:
        return frame
    if frame.ndim == 2:
        g = np.asarray(frame, np.float32)
    else:
        g = display_gray(frame)
    return np.clip(g * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _dis(preset: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    def run(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return cv2.DISOpticalFlow_create(preset).calc(a, b, None)
    return run


def _pcaflow(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return cv2.optflow.createOptFlow_PCAFlow().calc(a, b, None)


def _rlof(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # the EPIC interpolator behind dense RLOF takes fewer than 32767 seed points
    h, w = a.shape[:2]
    step = 6
    while (w // step + 1) * (h // step + 1) >= 32000:
        step += 2
    a3 = cv2.cvtColor(a, cv2.COLOR_GRAY2BGR)
    b3 = cv2.cvtColor(b, cv2.COLOR_GRAY2BGR)
    return cv2.optflow.calcOpticalFlowDenseRLOF(a3, b3, None, gridStep=(step, step))


def _deepflow(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return cv2.optflow.createOptFlow_DeepFlow().calc(a, b, None)


_RUNNERS: Dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "dis": _dis(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM),
    "dis_fast": _dis(cv2.DISOPTICAL_FLOW_PRESET_FAST),
    "pcaflow": _pcaflow,
    "rlof": _rlof,
    "deepflow": _deepflow,
}


def compute_flow(a8: np.ndarray, b8: np.ndarray, method: str) -> np.ndarray:
    """Dense flow from a to b (uint8 gray, same size): ``a(x) ~ b(x + flow(x))``; float32
    (H, W, 2). 'none' gives zeros."""
    if method not in FLOW_METHODS:
        raise LocusError(f"unknown flow method {method!r}; choose one of {', '.join(FLOW_METHODS)}")
    if method == "none":
        return np.zeros(a8.shape[:2] + (2,), np.float32)
    h, w = a8.shape[:2]
    if min(h, w) < 16:
        return np.zeros((h, w, 2), np.float32)
    flow = _RUNNERS[method](a8, b8)
    return np.nan_to_num(np.asarray(flow, np.float32), nan=0.0, posinf=0.0, neginf=0.0)


def _grid(h: int, w: int) -> Tuple[np.ndarray, np.ndarray]:
    """(xs, ys) float32 (h, w): each pixel's column and row."""
    xs = np.empty((h, w), np.float32)
    ys = np.empty((h, w), np.float32)
    xs[:] = np.arange(w, dtype=np.float32)
    ys[:] = np.arange(h, dtype=np.float32)[:, None]
    return xs, ys


def warp_backward(image: np.ndarray, field: np.ndarray,
                  interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """``W(x) = image(x + field(x))`` by cv2.remap, border replicated."""
    h, w = field.shape[:2]
    xs, ys = _grid(h, w)
    return cv2.remap(image, xs + field[..., 0], ys + field[..., 1], interpolation,
                     borderMode=cv2.BORDER_REPLICATE)


#: side, in pixels, of the box over which the photometric error decides whether a correction
#: is kept (refine_field's keep_better)
GUARD_WINDOW = 7


def local_error(a8: np.ndarray, b8: np.ndarray, field: np.ndarray,
                box: Tuple[slice, slice], window: int = GUARD_WINDOW) -> np.ndarray:
    """Photometric error of ``field`` (a -> b, pixels) on ``box`` of frame a: the absolute
    difference of 8-bit gray between a and b sampled (bilinear) where the field points,
    box-filtered over ``window`` px. float32 of the box's shape."""
    ys, xs = box
    gx, gy = _grid(ys.stop - ys.start, xs.stop - xs.start)
    gx += xs.start
    gy += ys.start
    sub = field[box]
    wb = cv2.remap(b8, gx + sub[..., 0], gy + sub[..., 1], cv2.INTER_LINEAR,
                   borderMode=cv2.BORDER_REPLICATE)
    e = cv2.absdiff(np.ascontiguousarray(a8[box]), wb).astype(np.float32)
    return cv2.boxFilter(e, -1, (window, window))


def refine_field(frame_a: np.ndarray, frame_b: np.ndarray, init: np.ndarray,
                 method: str = "dis", roi: Optional[Tuple[int, int, int, int]] = None,
                 hold: Optional[np.ndarray] = None, keep_better: bool = True) -> np.ndarray:
    """Correct a motion field a -> b with optical flow.

    frame_a, frame_b: uint8 gray, float display gray (H, W) or linear float (H, W, 3|4).
    init: (H, W, 2) float32 field V, position in b minus position in a, at a's pixels (best
        defined a little beyond the moving pixels so that the composition can sample it there).
    method: one of FLOW_METHODS.
    roi: (x, y, w, h) where the residual flow is computed (elsewhere r = 0, so V' = V).
    hold: optional bool (H, W); where True the warped image takes a's own pixels (use it for
        the static background when every blob has a trusted motion).
    keep_better: keep V'(x) only where the box-filtered (GUARD_WINDOW) photometric error
        |a - b(x + V')| is lower than |a - b(x + V)|, else keep V(x).
    Steps: W(x) = b(x + V(x)); r = flow(a -> W); V'(x) = r(x) + V(x + r(x)). Where x + V(x) is
    off-screen, b says nothing: W takes a's pixel and r = 0 (V is kept). Returns float32
    (H, W, 2).
    """
    a8 = to_gray8(frame_a)
    b8 = to_gray8(frame_b)
    init = np.asarray(init, np.float32)
    h, w = a8.shape
    if b8.shape != (h, w) or init.shape != (h, w, 2):
        raise LocusError(f"refine_field: frame and field sizes differ ({a8.shape}, {b8.shape}, "
                         f"{init.shape})")
    if method == "none":
        return init.copy()
    if method not in FLOW_METHODS:
        raise LocusError(f"unknown flow method {method!r}; choose one of {', '.join(FLOW_METHODS)}")
    x0, y0, rw, rh = (0, 0, w, h) if roi is None else roi
    x0, y0 = max(int(x0), 0), max(int(y0), 0)
    x1, y1 = min(x0 + int(rw), w), min(y0 + int(rh), h)
    if x1 - x0 < 16 or y1 - y0 < 16:
        return init.copy()
    sub_v = init[y0:y1, x0:x1]
    # backward warp of b into a's coordinates (whole b is available for sampling)
    xs, ys = _grid(y1 - y0, x1 - x0)
    xs += x0
    ys += y0
    dx, dy = xs + sub_v[..., 0], ys + sub_v[..., 1]
    warped = cv2.remap(b8, dx, dy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    sub_a = np.ascontiguousarray(a8[y0:y1, x0:x1])
    # pixels whose destination in b is off-screen cannot be checked: keep V there
    offscreen = (dx < -0.5) | (dx > w - 0.5) | (dy < -0.5) | (dy > h - 0.5)
    sub_hold = offscreen if hold is None else (offscreen | np.asarray(hold, bool)[y0:y1, x0:x1])
    warped_v = warped  # b warped by V (the guard's reference below)
    warped = np.where(sub_hold, sub_a, warped)
    r = compute_flow(sub_a, np.ascontiguousarray(warped), method)
    r[offscreen] = 0.0
    # compose: V'(x) = r(x) + V(x + r(x)), sampling the full V (positions may leave the roi)
    v_at = cv2.remap(init, xs + r[..., 0], ys + r[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    refined = r + v_at
    if keep_better:
        # keep the correction only where it makes b warped into a look more like a (photometric
        # error box-filtered over GUARD_WINDOW px): a rigid motion that is already right is not
        # roughened by the flow, and the flow's slips at object borders are not taken
        def err(wb: np.ndarray) -> np.ndarray:
            e = cv2.absdiff(sub_a, wb).astype(np.float32)
            return cv2.boxFilter(e, -1, (GUARD_WINDOW, GUARD_WINDOW))
        warped_r = cv2.remap(b8, xs + refined[..., 0], ys + refined[..., 1], cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        worse = err(warped_r) >= err(warped_v)
        refined[worse] = sub_v[worse]
    out = init.copy()
    out[y0:y1, x0:x1] = refined
    return out
