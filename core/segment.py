"""Stage 2: segmentation (Brostow & Essa 2001, sec. 2.1, eq. 1-3), in colour.

The moving mask is where the colour difference between a frame and the clean plate exceeds a
threshold, measured on *display* values: both images are sRGB-encoded
(:func:`core.colour.linear_to_srgb`) and the distance is the RMS over the three channels of
their difference (:func:`colour_distance`), so the threshold is a fraction of the 0..1 display
range and a gray change by d measures d, as the paper's gray difference did. Measured on an
object that differs from the backdrop in hue at equal luma (display noise 0.01, 0.1 % false
positives on the backdrop): the luma of the difference image finds 7 %, the per-channel
maximum 48 %, Euclidean linear RGB 58 %, CIE Lab 22 %, Oklab 9 %, this RMS of the sRGB
differences 72 % of its pixels at a channel shift of 0.03, and all of them from 0.05 (the
luma 45 %); on the benchmark's scenes all six separate objects from the backdrop alike.
The threshold defaults to NOISE_K times the footage's noise (:func:`noise_sigma`, the MAD of
temporal differences of static pixels), clipped to [THRESHOLD_FLOOR, THRESHOLD_CEIL]
(:func:`auto_threshold`); a threshold the user gives is used as it is. Specks are removed by a
morphological open + close and by dropping connected regions smaller than ``min_area`` pixels;
what the open takes from a part thinner than 3 px (a wire, a stick, a leg) is put back where no
shift of the plate by a pixel explains it (speckle and a backdrop out of register are);
the holes a region encloses are filled; its anti-aliased rim (pixels around it that differ by
more than RIM_FRACTION of the threshold, RIM_STEPS deep) is taken in without merging two
regions. Each remaining 8-connected region is a blob. :func:`segment_frame` brings the plate
to the frame's exposure first (flicker).

Orientation (eq. 2) uses the blob's second central moments in the usual image frame (x right,
y down): ``theta = 0.5 * atan2(2 mu11, mu20 - mu02)``, the angle of the major axis measured from
+x toward +y, i.e. **clockwise positive on screen**, defined modulo pi.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .boxes import cluster_boxes
from .colour import linear_to_srgb, luma
from .errors import LocusError

__all__ = ["Blob", "display_gray", "display_rgb", "fast_luma", "colour_distance", "noise_sigma",
           "auto_threshold", "grow_level", "moving_mask", "segment_frame", "find_blobs", "blob_orientation"]

_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))


@dataclass
class Blob:
    """One connected moving region.

    label: its value in the label image (>= 1).
    area: pixel count.
    centroid: (x, y) in pixels (first moments of the region).
    theta: orientation of the major axis, radians, clockwise positive (x right, y down), mod pi.
    bbox: (x, y, w, h) of the region in pixels.
    """

    label: int
    area: int
    centroid: Tuple[float, float]
    theta: float
    bbox: Tuple[int, int, int, int]


def display_gray(frame: np.ndarray) -> np.ndarray:
    """Display-referred gray of a linear (H, W, C>=3) float frame: luma of the sRGB encoding,
    clipped to [0, 1]; (H, W) float32. A 2-D input is taken as linear gray."""
    frame = np.asarray(frame, dtype=np.float32)
    if frame.ndim == 2:
        g = linear_to_srgb(frame)
    elif frame.ndim == 3 and frame.shape[2] >= 3:
        g = luma(linear_to_srgb(frame[..., :3]))
    else:
        raise LocusError(f"expected an (H, W, 3|4) frame, got shape {frame.shape}")
    return np.clip(g, 0.0, 1.0).astype(np.float32, copy=False)


def display_rgb(frame: np.ndarray) -> np.ndarray:
    """sRGB encoding of a linear (H, W, C>=3) float frame's RGB, clipped to [0, 1]; (H, W, 3)
    float32. What :func:`moving_mask` compares; compute it once for an image used many times
    (the plate) and pass it as ``plate_display`` / ``frame_display``."""
    frame = np.asarray(frame, np.float32)
    if frame.ndim != 3 or frame.shape[2] < 3:
        raise LocusError(f"expected an (H, W, 3|4) frame, got shape {frame.shape}")
    # core.colour.linear_to_srgb, then clipped, with the same float32 operations done in place
    # (about twice as fast at 1080p)
    x = frame[..., :3]
    out = np.maximum(x, np.float32(0.0031308))
    np.power(out, np.float32(1.0 / 2.4), out=out)
    out *= np.float32(1.055)
    out -= np.float32(0.055)
    low = x <= np.float32(0.0031308)
    if low.any():
        out[low] = x[low] * np.float32(12.92)
    np.maximum(out, np.float32(0.0), out=out)
    return np.minimum(out, np.float32(1.0), out=out)


_LUMA = np.array([[0.2126, 0.7152, 0.0722]], np.float32)


def fast_luma(rgb: np.ndarray) -> np.ndarray:
    """:func:`core.colour.luma` of an (H, W, 3) float32 array in one OpenCV pass (equal to it
    within float32 rounding); (H, W) float32."""
    rgb = np.asarray(rgb, np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        return luma(rgb)
    out = cv2.transform(np.ascontiguousarray(rgb), _LUMA)
    return out.reshape(rgb.shape[:2])


_THIRD = np.array([[1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0]], np.float32)


def colour_distance(frame_display: np.ndarray, plate_display: np.ndarray) -> np.ndarray:
    """RMS over the three channels of the display-referred (sRGB-encoded) difference,
    ``sqrt(sum_c (a_c - b_c)^2 / 3)``: (H, W) float32, a fraction of the display range (a gray
    change by d gives exactly d). (H, W, 3) float32 inputs as :func:`display_rgb` makes them."""
    a = np.asarray(frame_display, np.float32)
    if a.size == 0:   # OpenCV returns None for empty arrays
        return np.zeros(a.shape[:2], np.float32)
    d = cv2.absdiff(a, np.asarray(plate_display, np.float32))
    np.multiply(d, d, out=d)
    out = cv2.transform(np.ascontiguousarray(d), _THIRD).reshape(d.shape[:2])
    return np.sqrt(out, out=out)


def _difference(frame: np.ndarray, plate: np.ndarray,
                frame_display: Optional[np.ndarray] = None,
                plate_display: Optional[np.ndarray] = None) -> np.ndarray:
    """The colour difference of a frame to the plate, (H, W) float32 (:func:`colour_distance`;
    |gray difference| for 2-D gray images)."""
    if frame_display is not None and plate_display is not None:
        return colour_distance(frame_display, plate_display)
    frame = np.asarray(frame, np.float32)
    plate = np.asarray(plate, np.float32)
    if frame.ndim == 2 or plate.ndim == 2:
        return np.abs(display_gray(frame) - display_gray(plate))
    if frame.shape[2] < 3 or plate.shape[2] < 3:
        raise LocusError(f"expected (H, W, 3|4) images, got {frame.shape} and {plate.shape}")
    fd = display_rgb(frame) if frame_display is None else frame_display
    pd = display_rgb(plate) if plate_display is None else plate_display
    return colour_distance(fd, pd)


#: the automatic threshold is this many standard deviations of the footage's noise ...
NOISE_K = 3.5
#: ... but never below this (noise-free or 8-bit-quantised footage: the lighting changes a
#: moving object causes around it, bounce light and soft shadow edges, stay static) ...
THRESHOLD_FLOOR = 0.078
#: ... nor above this (fraction of the display range)
THRESHOLD_CEIL = 0.25
#: a region grows from the pixels above the threshold over the connected pixels above this
#: fraction of it (hysteresis): a dark object on a dark backdrop, ~10-15 levels of 255 apart,
#: is found whole from the parts of its texture that stand out ...
GROW_FRACTION = 0.5
#: ... but never over pixels within this many standard deviations of the footage's noise (the
#: MAD-based sigma understates the heavy tails of compressed footage and foliage: a tree in
#: the wind at sigma 0.013 does not grow; where the threshold is NOISE_K sigma nothing does) ...
GROW_NOISE_K = 6.5
#: ... and only over pixels at least this deep inside an area that differs as much (a
#: consistent difference, not scattered noisy pixels nor a strip along an outline) ...
GROW_DEPTH = 2
#: ... where the local means (this many pixels square) differ as much too ...
GROW_MEAN = 7
#: ... from regions holding at least this many pixels above the threshold itself
SEED_MIN = 8
#: around the mask, pixels whose difference exceeds this fraction of the threshold are taken
#: in, RIM_STEPS pixels deep: the anti-aliased rim (part object, part backdrop) moves with it
RIM_FRACTION = 0.75
RIM_STEPS = 2
#: rounds of the noise estimate, each over the pixels within 5 sigma of the last one
NOISE_ROUNDS = 5
#: pixels subsampled (every this many both ways) to estimate the noise
NOISE_STEP = 2


def noise_sigma(pairs: Sequence[Tuple[np.ndarray, np.ndarray]],
                plate_display: Optional[np.ndarray] = None, step: int = NOISE_STEP) -> float:
    """Standard deviation (fraction of the display range) of the footage's per-channel noise,
    from pairs of display-referred frames (:func:`display_rgb`, typically consecutive ones):
    the median absolute deviation of their per-channel difference, times 1.4826 (a Gaussian's
    sigma), over sqrt 2 (a difference of two noisy frames), over the pixels that do not move.
    Those are found in rounds: each drops the pixels whose difference lies beyond 5 sigma of
    the last estimate and, when the plate is given, those farther from it than
    max(THRESHOLD_FLOOR, 3 sigma) in either frame (a moving object); truncating a Gaussian
    there changes its MAD by under 1 %. Channels pooled in quadrature, the pairs by their
    median; the rounds stop early when one keeps the same pixels as the last (the estimate
    would not change). 0 without pairs. step: pixels subsampled every this many both ways (1:
    the pairs come subsampled)."""
    s = max(1, int(step))
    var = []
    for a, b in pairs:
        a = np.asarray(a, np.float32)[::s, ::s, :3]
        b = np.asarray(b, np.float32)[::s, ::s, :3]
        # channels as rows (each channel's median over contiguous values)
        e = np.ascontiguousarray((a - b).reshape(-1, 3).T)
        far = None
        if plate_display is not None:
            p = np.asarray(plate_display, np.float32)[::s, ::s, :3]
            far = np.maximum(colour_distance(a, p), colour_distance(b, p)).ravel()
        keep = np.ones(e.shape[1], bool) if far is None else far <= THRESHOLD_CEIL
        sig = None
        for _ in range(NOISE_ROUNDS):
            ek = e[:, keep]
            if ek.shape[1] < 64:
                sig = None
                break
            med = np.median(ek, axis=1)[:, None]
            sig = 1.4826 * np.median(np.abs(ek - med), axis=1)  # of the difference, per channel
            new = (np.abs(e - med) <= 5.0 * np.maximum(sig, 1e-6)[:, None]).all(axis=0)
            if far is not None:
                frame_sigma = float(np.sqrt(np.mean(sig ** 2) / 2.0))
                new &= far <= max(THRESHOLD_FLOOR, 3.0 * frame_sigma)
            if np.array_equal(new, keep):
                break           # the same pixels again: the same estimate
            keep = new
        if sig is not None:
            var.append(float(np.mean((sig / math.sqrt(2.0)) ** 2)))
    return float(math.sqrt(np.median(var))) if var else 0.0


def auto_threshold(sigma: float) -> float:
    """The segmentation threshold for noise ``sigma`` (see :func:`noise_sigma`): NOISE_K sigma,
    clipped to [THRESHOLD_FLOOR, THRESHOLD_CEIL]. The colour distance of a static pixel to a
    clean plate is sigma * sqrt(chi2_3 / 3): above 3.5 sigma with probability ~1e-7."""
    return float(min(THRESHOLD_CEIL, max(THRESHOLD_FLOOR, NOISE_K * float(sigma))))


def _fill_holes(m: np.ndarray) -> np.ndarray:
    """uint8 mask with every region of background it encloses (not reached from the border
    through 4-connected background) set."""
    h, w = m.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = m
    flood = pad.copy()
    ff = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(flood, ff, (0, 0), 1, flags=4)
    holes = flood[1:-1, 1:-1] == 0
    out = m.copy()
    out[holes] = 1
    return out



def moving_mask(frame: np.ndarray, plate: np.ndarray, threshold: float = 0.078,
                min_area: int = 64, *, frame_display: Optional[np.ndarray] = None,
                plate_display: Optional[np.ndarray] = None,
                noise: Optional[float] = None) -> np.ndarray:
    """Moving mask of eq. 1 in colour: the pixels whose :func:`colour_distance` to the plate
    exceeds ``threshold`` (a fraction of the display range), grown over the connected pixels
    that differ consistently by more than the noise (:func:`_hysteresis`), minus specks (open
    + close, then regions under ``min_area`` pixels; the thin parts the open takes that no 1-px
    shift of the plate explains are kept, :func:`_thin_parts`), with the holes each region
    encloses filled and its anti-aliased rim taken in (up to RIM_STEPS pixels around it where
    the distance exceeds RIM_FRACTION of the threshold). frame, plate: linear float32 (H, W,
    3|4) (or (H, W) linear gray). noise: the footage's noise (:func:`noise_sigma`; default
    ``threshold / NOISE_K``, the most a threshold derived from it allows). Returns bool (H, W).
    frame_display / plate_display: optional precomputed :func:`display_rgb` of the frame /
    plate (saves re-encoding a plate shared by every frame)."""
    if not (0.0 < float(threshold) < 1.0):
        raise LocusError(f"threshold must be in (0, 1), got {threshold}")
    if frame.shape[:2] != plate.shape[:2]:
        raise LocusError(f"frame size {frame.shape[1]}x{frame.shape[0]} differs from the plate's "
                         f"{plate.shape[1]}x{plate.shape[0]}")
    diff = _difference(frame, plate, frame_display, plate_display)
    raw, grown = _hysteresis(diff, float(threshold), noise, frame, plate, frame_display,
                             plate_display)
    out = np.zeros(diff.shape, bool)
    # the rest on the bounding box of what passed, grown by the rim's reach: nothing else
    # can join the mask
    x, y, w, h = cv2.boundingRect(raw)
    if w == 0:
        return out
    H, W = diff.shape
    r = RIM_STEPS + 3
    box = (slice(max(y - r, 0), min(y + h + r, H)), slice(max(x - r, 0), min(x + w + r, W)))
    out[box] = _clean(raw[box], grown[box], diff[box], frame, plate, float(threshold),
                      int(min_area), noise, frame_display, plate_display,
                      (box[0].start, box[1].start))
    return out


def _clean(raw: np.ndarray, grown: np.ndarray, diff: np.ndarray, frame: np.ndarray,
           plate: np.ndarray, threshold: float, min_area: int, noise: Optional[float],
           frame_display: Optional[np.ndarray], plate_display: Optional[np.ndarray],
           origin: Tuple[int, int]) -> np.ndarray:
    """:func:`moving_mask` after the hysteresis, on a box of the frame (top left corner at
    ``origin``, (row, column)) that holds every pixel of ``raw`` (:func:`_hysteresis`'s mask;
    ``grown``: its grown pixels) RIM_STEPS + 3 px inside it: specks removed, thin parts kept,
    holes filled, the rim taken in. raw, grown, diff: the box's; frame, plate, displays: the
    whole frame's. bool, the box's shape."""
    m = cv2.morphologyEx(raw, cv2.MORPH_OPEN, _KERNEL)
    thin = _thin_parts(raw, m, frame, plate, threshold, min_area, frame_display,
                       plate_display, origin=origin)
    if thin is not None:
        m |= thin
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _KERNEL)
    if min_area > 1 and m.any():
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= min_area
        keep[0] = False
        m = keep[labels].view(np.uint8)
    if m.any():
        rim = diff > np.float32(RIM_FRACTION * threshold)
        if grown.any():
            # the rim of a region that grew is taken in down to the level it grew over
            near = cv2.dilate(grown.view(np.uint8), _KERNEL, iterations=RIM_STEPS) > 0
            rim |= near & (diff > np.float32(grow_level(threshold, noise)))
        m = _grow_rim(_fill_holes(m), rim)
    return m.view(bool)


#: a part the speck-removing open takes away (thinner than 3 px: a wire, a stick, a leg) is kept
#: where no shift of the plate by up to THIN_SHIFT px explains it (a texture a little unlike
#: the plate, speckle, or an edge of the backdrop a little out of register is explained by
#: one) and it is a line: a connected piece at least THIN_ASPECT times as long (sqrt(12 x the
#: larger variance of its pixels' positions) + 1) as it is wide (its area over its length),
#: not a speck or a stirring clump of leaves (on the tree clip the pieces are at most ~6 times
#: as long as wide, the benchmark's wire and stick 12-22 times)
THIN_SHIFT = 1
THIN_ASPECT = 8.0


def _thin_parts(raw: np.ndarray, opened: np.ndarray, frame: np.ndarray, plate: np.ndarray,
                threshold: float, min_area: int, frame_display: Optional[np.ndarray] = None,
                plate_display: Optional[np.ndarray] = None,
                origin: Tuple[int, int] = (0, 0)) -> Optional[np.ndarray]:
    """uint8 mask of the pixels of ``raw`` (the thresholded difference) that the open
    (``opened``) removed and whose colour differs by more than ``threshold`` from the plate at
    every shift by up to THIN_SHIFT px each way (the least :func:`colour_distance` over the
    (2 THIN_SHIFT + 1)² shifts), in connected pieces that are lines (THIN_ASPECT; a piece taken
    with the bits of ``opened`` smaller than ``min_area`` it touches): the thin parts of an
    object, not speckle nor a tangle. Not within THIN_SHIFT px of the frame's edge (what a shift
    brings in there cannot be tested). None when there is none. Isolated pixels are left to the
    area filter that follows. raw, opened (and the result) may be a box of the frame whose
    top left corner is at ``origin`` (row, column) and that holds every pixel of ``raw``;
    frame, plate and their displays are the whole frame's."""
    removed = raw & (1 - opened)
    r = THIN_SHIFT
    y0, x0 = (int(v) for v in origin)
    h, w = np.shape(frame)[:2]
    bh, bw = raw.shape
    # not within r of the frame's edge
    removed[:max(r - y0, 0)], removed[max(h - r - y0, 0):] = 0, 0
    removed[:, :max(r - x0, 0)], removed[:, max(w - r - x0, 0):] = 0, 0
    if not removed.any():
        return None
    ys, xs = np.nonzero(removed)
    ys, xs = ys + y0, xs + x0
    if frame_display is not None and plate_display is not None:
        fa, pa = np.asarray(frame_display, np.float32), np.asarray(plate_display, np.float32)
    elif np.asarray(frame).ndim == 2 or np.asarray(plate).ndim == 2:
        fa, pa = display_gray(frame)[..., None], display_gray(plate)[..., None]
    else:
        fa = display_rgb(frame) if frame_display is None else np.asarray(frame_display, np.float32)
        pa = display_rgb(plate) if plate_display is None else np.asarray(plate_display, np.float32)
    fv = fa[ys, xs]
    least = np.full(ys.shape, np.inf, np.float32)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            pv = pa[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)]
            np.minimum(least, np.sqrt(((fv - pv) ** 2).mean(axis=1)), out=least)
    ok = least > np.float32(threshold)
    if not ok.any():
        return None
    out = np.zeros((bh, bw), np.uint8)
    out[ys[ok] - y0, xs[ok] - x0] = 1
    # each piece with the bits of the open's result too small to be kept on their own (the
    # thicker stretches of a wire, the knots of a tangle), not with a region big enough
    part = out.copy()
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] < int(min_area)
    small[0] = False
    part[small[labels]] = 1
    n, labels = cv2.connectedComponents(part, connectivity=8, ltype=cv2.CV_32S)
    ys, xs = np.nonzero(part)
    lab = labels[ys, xs]
    ys, xs = ys + y0, xs + x0       # the frame's coordinates
    area = np.bincount(lab, minlength=n).astype(np.float64)
    area[0] = 1.0
    mx = np.bincount(lab, xs, n) / area
    my = np.bincount(lab, ys, n) / area
    vxx = np.bincount(lab, xs.astype(np.float64) ** 2, n) / area - mx ** 2
    vyy = np.bincount(lab, ys.astype(np.float64) ** 2, n) / area - my ** 2
    vxy = np.bincount(lab, xs.astype(np.float64) * ys, n) / area - mx * my
    big = 0.5 * (vxx + vyy) + np.sqrt(np.maximum(0.25 * (vxx - vyy) ** 2 + vxy ** 2, 0.0))
    length = np.sqrt(12.0 * np.maximum(big, 0.0)) + 1.0
    line = length >= THIN_ASPECT * area / length     # long for its width
    line[0] = False
    if not line.any():
        return None
    return (line[labels] & (out > 0)).astype(np.uint8)


def grow_level(threshold: float, noise: Optional[float] = None) -> float:
    """The difference (fraction of the display range) a region grows over: GROW_FRACTION of
    the threshold, at least GROW_NOISE_K times the noise (``threshold / NOISE_K`` when not
    given). At or above the threshold nothing grows."""
    sigma = float(threshold) / NOISE_K if noise is None else float(noise)
    return max(GROW_FRACTION * float(threshold), GROW_NOISE_K * sigma)


def _shading(frame: np.ndarray, plate: np.ndarray, where: np.ndarray) -> np.ndarray:
    """bool (H, W): the pixels of ``where`` at which the frame is the plate lit differently
    (a soft shadow, bounce light), by :mod:`core.shadow`'s tests over its WINDOW neighbourhood
    (linear light): the chromaticities agree and the luma textures correlate. A brighter
    window must show texture (a flat patch brighter than a flat backdrop is taken for an
    object: a dark card on a dark backdrop); a darker one may be flat (a shadow on a wall).
    Worked out in the boxes around the clusters of ``where`` (:func:`core.boxes.cluster_boxes`)."""
    from .shadow import WINDOW
    out = np.zeros(where.shape, bool)
    frame, plate = np.asarray(frame, np.float32), np.asarray(plate, np.float32)
    for box, sel in cluster_boxes(where, WINDOW):
        ok = _shading_box(frame[box], plate[box])
        ok &= where[box] if sel is None else (where[box] & sel)
        out[box] |= ok
    return out


def _shading_box(frame: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """:func:`_shading`'s tests at every pixel of a box of the frame and plate (linear, (h, w,
    3+)); bool (h, w). Windows reflect at the box's edges (a box is cut WINDOW px beyond what
    is asked of it, or at the frame's edge)."""
    from .shadow import CHROMA_TOL, FLAT, NCC_MIN, WINDOW, _box, local_ncc
    f = np.ascontiguousarray(frame[..., :3])
    p = np.ascontiguousarray(plate[..., :3])
    fb, pb = _box(f, WINDOW), _box(p, WINDOW)
    cf = fb / np.maximum(fb.sum(axis=2, keepdims=True), 1e-6)
    cp = pb / np.maximum(pb.sum(axis=2, keepdims=True), 1e-6)
    fl, pl = fast_luma(f), fast_luma(p)
    mf, mp = _box(fl, WINDOW), _box(pl, WINDOW)
    ok = np.abs(cf - cp).max(axis=2) <= CHROMA_TOL
    ok &= local_ncc(fl, pl, WINDOW) >= NCC_MIN
    flat = np.sqrt(np.maximum(_box(pl * pl, WINDOW) - mp * mp, 0.0)) <= FLAT * np.maximum(mp, 1e-6)
    ok &= (mf < mp) | ~flat
    return ok


def _hysteresis(diff: np.ndarray, threshold: float, noise: Optional[float],
                frame: np.ndarray, plate: np.ndarray,
                frame_display: Optional[np.ndarray] = None,
                plate_display: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """(uint8 mask, bool grown pixels): the pixels above ``threshold``, and with them the
    connected regions of pixels above :func:`grow_level` that hold at least SEED_MIN of
    them, a pixel taken in only GROW_DEPTH or more inside such an area (a consistent
    difference: a dark object on a dark backdrop; not the noise, whose exceedances are
    scattered, nor a strip along an outline) and not where the frame is the plate lit
    differently (:func:`_shading`). frame, plate: linear, as :func:`moving_mask` has them;
    frame_display / plate_display: their :func:`display_rgb` when known. The tests of the
    candidate pixels are worked out in boxes around them (:func:`core.boxes.cluster_boxes`)."""
    seed = diff > np.float32(threshold)
    low = grow_level(threshold, noise)
    if low >= threshold or not seed.any():
        return seed.astype(np.uint8), np.zeros(seed.shape, bool)
    # the pixels at least GROW_DEPTH inside an area above the grow level (its specks closed):
    # the level's edge and strips along an outline (an anti-aliased rim, a thin shadow) do
    # not grow; the rim pass takes the edge of what did
    weak = cv2.morphologyEx((diff > np.float32(low)).astype(np.uint8), cv2.MORPH_CLOSE, _KERNEL)
    side = 2 * GROW_DEPTH + 1
    cand = (cv2.erode(weak, np.ones((side, side), np.uint8)) > 0) & ~seed
    colour = np.ndim(frame) == 3 and np.ndim(plate) == 3
    if cand.any() and colour:
        # the difference of the local means too (over GROW_MEAN pixels square): an offset
        # (a dark card brighter than its backdrop) keeps it, texture moved about in place (a
        # hub turning, leaves, a plate off by a pixel) and noise average out
        fd = display_rgb(frame) if frame_display is None else frame_display
        pd = display_rgb(plate) if plate_display is None else plate_display
        means = np.zeros(cand.shape, bool)
        for box, sel in cluster_boxes(cand, GROW_MEAN // 2):
            fm = cv2.blur(np.asarray(fd[box], np.float32), (GROW_MEAN, GROW_MEAN))
            pm = cv2.blur(np.asarray(pd[box], np.float32), (GROW_MEAN, GROW_MEAN))
            ok = colour_distance(fm, pm) > np.float32(low)
            means[box] |= ok if sel is None else ok & sel
        cand &= means
    if cand.any() and colour:
        from .shadow import GROW
        # a change of the lighting (a soft shadow, bounce light) is not grown over, nor the
        # windows straddling its edge, which fail its tests
        sh = _shading(frame, plate, cand).astype(np.uint8)
        cand &= ~(cv2.dilate(sh, _KERNEL, iterations=GROW) > 0)
    grow = (seed | cand).astype(np.uint8)
    n, labels = cv2.connectedComponents(grow, connectivity=8, ltype=cv2.CV_32S)
    keep = np.bincount(labels[seed], minlength=n) >= SEED_MIN
    keep[0] = False
    kept = keep[labels]
    return kept.view(np.uint8), kept & cand


def _single_label(labels: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(largest label in each pixel's 3x3 neighbourhood, True where every nonzero label there
    is that one)."""
    hi = cv2.dilate(labels, _KERNEL)
    lo = cv2.erode(np.where(labels > 0, labels, np.float32(2 ** 30)).astype(np.float32), _KERNEL)
    return hi, (lo == hi) | (lo == 2 ** 30)


def _grow_rim(m: np.ndarray, low: np.ndarray) -> np.ndarray:
    """uint8 mask grown by RIM_STEPS pixels into ``low`` (bool: pixels that differ a little),
    each region on its own: a pixel next to two regions is left out, so that no two blobs merge
    through their rims. Worked out in the boxes around the mask's clusters (a pixel's answer
    depends on the labels within 2 RIM_STEPS px of it, and only pixels within RIM_STEPS px of
    the mask can join it)."""
    n, labels = cv2.connectedComponents(m, connectivity=8, ltype=cv2.CV_32S)
    out = (labels > 0).view(np.uint8)
    for box, sel in cluster_boxes(m, 3 * RIM_STEPS):
        grown = _grow_rim_box(labels[box].astype(np.float32), low[box])
        if sel is None:
            out[box] = grown
        else:
            out[box][sel] = grown[sel]
    return out


def _grow_rim_box(labels: np.ndarray, low: np.ndarray) -> np.ndarray:
    """:func:`_grow_rim` on a box: labels float32 (h, w) (cv2.dilate/erode of int32 need
    float here), 0 outside the regions; uint8 (h, w)."""
    for _ in range(RIM_STEPS):
        hi, one = _single_label(labels)
        new = (labels == 0) & low & (hi > 0) & one
        if not new.any():
            break
        grown = np.where(new, hi, labels)
        # two pixels taken in for different regions side by side: neither
        hi2, one2 = _single_label(grown)
        new &= one2
        labels = np.where(new, hi, labels)
    return (labels > 0).view(np.uint8)


def segment_frame(frame: np.ndarray, plate: np.ndarray, threshold: float, min_area: int = 64,
                  *, frame_display: Optional[np.ndarray] = None,
                  plate_display: Optional[np.ndarray] = None,
                  noise: Optional[float] = None) -> np.ndarray:
    """:func:`moving_mask` of a frame against the plate brought to the frame's exposure first
    (:func:`core.plate.exposure_gain` over the whole frame: the median ratio is not moved by
    the moving minority), so that a flickering exposure is not taken for motion. Arguments as
    :func:`moving_mask` (``plate_display`` is used as it is when the gain is 1)."""
    from .plate import EXPOSURE_TOL, exposure_gain
    rgb = np.asarray(frame, np.float32)[..., :3]
    prgb = np.asarray(plate, np.float32)[..., :3]
    g = exposure_gain(rgb, prgb, np.zeros(rgb.shape[:2], bool))
    if not np.all(np.abs(g - 1.0) <= EXPOSURE_TOL):
        prgb = prgb * g.astype(np.float32)
        plate_display = None
    if plate_display is None:
        plate_display = display_rgb(prgb)
    if frame_display is None:
        frame_display = display_rgb(rgb)
    return moving_mask(rgb, prgb, threshold, min_area, frame_display=frame_display,
                       plate_display=plate_display, noise=noise)


def blob_orientation(moments: dict) -> float:
    """Eq. 2 from cv2.moments output: major-axis angle, radians, clockwise positive, in
    (-pi/2, pi/2]."""
    mu20, mu02, mu11 = moments["mu20"], moments["mu02"], moments["mu11"]
    theta = 0.5 * float(np.arctan2(2.0 * mu11, mu20 - mu02))
    return theta


def find_blobs(mask: np.ndarray, image: Optional[np.ndarray] = None
               ) -> Tuple[np.ndarray, List[Blob]]:
    """Connected components (8-connected) of a bool mask.

    image: optional (H, W) float weights (e.g. the moving image I_m of eq. 3); by default the
    moments are those of the binary region, which is steadier when texture or lighting changes.
    Returns (labels int32 (H, W), 0 = background, and the blobs in label order).
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise LocusError(f"mask must be 2-D, got shape {mask.shape}")
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                               connectivity=8,
                                                               ltype=cv2.CV_32S)
    blobs: List[Blob] = []
    for lab in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[lab])
        sub = labels[y:y + h, x:x + w] == lab
        if image is None:
            mom = cv2.moments(sub.astype(np.uint8), binaryImage=True)
        else:
            wts = np.where(sub, np.asarray(image, np.float32)[y:y + h, x:x + w], 0.0)
            mom = cv2.moments(wts.astype(np.float32), binaryImage=False)
        if mom["m00"] > 0:
            cx, cy = x + mom["m10"] / mom["m00"], y + mom["m01"] / mom["m00"]
        else:
            cx, cy = float(cents[lab][0]), float(cents[lab][1])
        blobs.append(Blob(label=lab, area=area, centroid=(float(cx), float(cy)),
                          theta=blob_orientation(mom), bbox=(x, y, w, h)))
    return labels.astype(np.int32, copy=False), blobs
