"""Coarse displacement of a blob that no rigid motion explains (a walker, a puppet, cloth, a
rolling ball whose texture turns inside its silhouette): where its silhouette went.

The blob's mask is matched against frame b's moving mask by normalised cross-correlation
(``cv2.matchTemplate``, TM_CCORR_NORMED on the binary masks: overlap / sqrt(|blob| |b's mask
under the template|), the silhouette term of eq. 4 of Brostow & Essa 2001), translation only,
over placements within ``SEARCH`` blob sizes of where the blob is. Large blobs are matched on
masks reduced so that the blob's longer side is at most ``MAX_SIDE`` px (the flow that starts
from this displacement corrects what that rounding leaves). The displacement is that of the best
placement; it is what dense optical flow starts from, so that it follows moves larger than it
would find from zero.

A round blob is also tried as a ball rolling without slipping (:class:`RollingStart`, from
the silhouette's shift; :func:`round_silhouette`), its flow run on contrast-normalised gray
(:func:`contrast_gray8`) and judged by :func:`contrast_error`: the shading of a lit ball stays
with the light while its texture turns, so plain gray differences favour a slide.

Conventions: pixels, x right / y down; the displacement points from the blob in a to where it
is in b.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Optional, Tuple

import cv2
import numpy as np

from .segment import Blob

__all__ = ["SilhouetteShift", "silhouette_shift", "SmoothStart", "texture_start", "MIN_OVERLAP",
           "RollingStart", "round_silhouette", "contrast_gray8", "contrast_error"]

#: least silhouette NCC of a placement that counts as the blob found in b
MIN_OVERLAP = 0.5
#: placements are searched within this many times the blob's longer side (plus SEARCH_PAD px)
#: of its position in a
SEARCH = 1.0
SEARCH_PAD = 32
#: longest blob side, in pixels, of the reduced masks the match runs on
MAX_SIDE = 64
#: score handicap of a placement at the search's reach (linear in the distance moved)
NEAR_PENALTY = 0.05


@dataclass(frozen=True)
class SilhouetteShift:
    """translation: (dx, dy) pixels from the blob in a to its best placement in b;
    score: the silhouette NCC there (0..1)."""

    translation: Tuple[float, float]
    score: float


#: how many silhouette shifts are remembered (a frame's blobs are matched into the same
#: neighbour by the tracker's reach, the plausibility test, the merged-blob fit and the flow's
#: start: the same search, done once)
_SHIFTS_KEPT = 256
_shifts: "OrderedDict[bytes, Optional[SilhouetteShift]]" = OrderedDict()
_shifts_lock = threading.Lock()


def _parabola(lo: float, mid: float, hi: float) -> float:
    """Offset in [-0.5, 0.5] of the vertex of the parabola through (-1,lo), (0,mid), (1,hi)."""
    den = lo - 2.0 * mid + hi
    if not np.isfinite(den) or den >= 0:
        return 0.0
    return float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))


def _subpixel(res: np.ndarray, ix: int, iy: int) -> Tuple[float, float]:
    """Sub-pixel offsets of the peak (ix, iy) of a score map (parabolic fits in x and y)."""
    fx = fy = 0.0
    if 0 < ix < res.shape[1] - 1:
        fx = _parabola(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1])
    if 0 < iy < res.shape[0] - 1:
        fy = _parabola(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix])
    return fx, fy


def silhouette_shift(labels_a: np.ndarray, blob: Blob, mask_b: np.ndarray
                     ) -> Optional[SilhouetteShift]:
    """Where the silhouette of ``blob`` (label ``blob.label`` of ``labels_a``) lies best on
    ``mask_b`` (bool (H, W)), translation only, within the search window; None if b's mask
    does not reach the window."""
    h, w = labels_a.shape
    bx, by, bw, bh = blob.bbox
    f = max(1, int(math.ceil(max(bw, bh) / MAX_SIDE)))
    reach = int(SEARCH * max(bw, bh)) + SEARCH_PAD
    reach += (-reach) % f  # the reduced grids of template and area then line up
    # the search area in b (full resolution), a multiple of f from the template's origin
    x0, y0 = bx - reach, by - reach
    x1, y1 = bx + bw + reach, by + bh + reach
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    sub_b = mask_b[cy0:cy1, cx0:cx1]
    if not sub_b.any():
        return None
    sel = labels_a[by:by + bh, bx:bx + bw] == blob.label
    # the answer depends on the blob's silhouette and b's mask in the window alone: remembered
    # by their content (the same search is asked for by several stages)
    key = hashlib.blake2b(np.packbits(sel).tobytes() + np.packbits(sub_b).tobytes()
                          + repr((blob.bbox, (h, w), sub_b.shape)).encode(),
                          digest_size=16).digest()
    with _shifts_lock:
        if key in _shifts:
            _shifts.move_to_end(key)
            return _shifts[key]
    out = _silhouette_shift(sel, sub_b, blob.bbox, reach, f, (cx0, cy0))
    with _shifts_lock:
        _shifts[key] = out
        while len(_shifts) > _SHIFTS_KEPT:
            _shifts.popitem(last=False)
    return out


def _silhouette_shift(sel: np.ndarray, sub_b: np.ndarray, bbox: Tuple[int, int, int, int],
                      reach: int, f: int, corner: Tuple[int, int]) -> Optional[SilhouetteShift]:
    """:func:`silhouette_shift` of the blob's pixels ``sel`` (its bounding box ``bbox``) on
    b's mask ``sub_b`` (the window's part on screen, its top-left at ``corner``)."""
    bx, by, bw, bh = bbox
    x0, y0 = bx - reach, by - reach
    x1, y1 = bx + bw + reach, by + bh + reach
    cx0, cy0 = corner
    cy1, cx1 = cy0 + sub_b.shape[0], cx0 + sub_b.shape[1]
    area = np.zeros((y1 - y0, x1 - x0), np.float32)
    area[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0] = sub_b
    tpl = sel.astype(np.float32)
    if f > 1:
        def down(a: np.ndarray) -> np.ndarray:
            return cv2.resize(a, (max(a.shape[1] // f, 1), max(a.shape[0] // f, 1)),
                              interpolation=cv2.INTER_AREA)
        area_r, tpl_r = down(area[:area.shape[0] // f * f, :area.shape[1] // f * f]), \
            down(tpl[:max(bh // f, 1) * f, :max(bw // f, 1) * f])
    else:
        area_r, tpl_r = area, tpl
    if tpl_r.shape[0] > area_r.shape[0] or tpl_r.shape[1] > area_r.shape[1] or tpl_r.sum() <= 0:
        return None
    res = cv2.matchTemplate(area_r, tpl_r, cv2.TM_CCORR_NORMED)
    res = np.nan_to_num(res, nan=0.0, posinf=0.0, neginf=0.0)
    # between placements that fit about equally well (two alike walkers) the shorter move wins
    raw = res
    gy, gx = np.mgrid[0:res.shape[0], 0:res.shape[1]].astype(np.float32)
    res = res - NEAR_PENALTY * np.hypot(gx - reach / f, gy - reach / f) * f / reach
    _, val, _, (ix, iy) = cv2.minMaxLoc(res)
    if val <= 0.0:
        return None
    fx, fy = _subpixel(res, ix, iy)
    # template top-left at (ix + fx, iy + fy) reduced px of the area, whose origin is (x0, y0)
    dx = x0 + (ix + fx) * f - bx
    dy = y0 + (iy + fy) * f - by
    return SilhouetteShift((float(dx), float(dy)), float(min(raw[iy, ix], 1.0)))


#: texture matching inside the silhouette: patches of (2 PATCH + 1)^2 px, on images reduced so
#: that the blob's longer side is at most MATCH_SIDE px, at most MAX_POINTS of them, searched
#: within REACH times the blob's longer side of where the silhouette's shift puts them
PATCH = 6
MATCH_SIDE = 96
MAX_POINTS = 150
REACH = 0.35
#: least zero-mean NCC of a patch match, least texture (std of display gray) of a patch, least
#: number of matches and least share of them the fit explains (else no texture start)
MIN_NCC = 0.8
MIN_STD = 0.02
MIN_MATCHES = 12
MIN_INLIERS = 0.5
#: the fitted field is kept within the range of the matched displacements widened by this
#: share of it (plus two reduced pixels): the blob's rim, where no patch fits, may move a little
#: beyond what the inside does, but a quadratic does not run away where nothing was matched
EXTRAPOLATE = 0.5


@dataclass
class SmoothStart:
    """A smooth start field over a blob, fitted to its texture's matches: the displacement at
    (x, y) is ``basis(x, y) @ coef`` (a quadratic in the position about ``centre`` in units of
    ``scale`` px), pixels, pointing from a to b, kept within the range ``lo``..``hi`` (dx, dy)
    of the matches it explains (no extrapolation beyond what was seen). matches: how many
    patch matches it explains."""

    coef: np.ndarray
    centre: Tuple[float, float]
    scale: float
    matches: int
    lo: np.ndarray
    hi: np.ndarray

    def at(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Displacements (..., 2) float32 at pixel positions xs, ys (same shape)."""
        v = (_basis(xs, ys, self.centre, self.scale) @ self.coef).astype(np.float32)
        return np.clip(v, self.lo, self.hi)


def _basis(xs: np.ndarray, ys: np.ndarray, centre: Tuple[float, float], scale: float
           ) -> np.ndarray:
    u = (np.asarray(xs, np.float64) - centre[0]) / scale
    v = (np.asarray(ys, np.float64) - centre[1]) / scale
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=-1)


def _robust_fit(a: np.ndarray, d: np.ndarray, floor: float) -> Tuple[np.ndarray, np.ndarray]:
    """Least squares ``a @ coef ~ d`` with Tukey weights (cut at 3 robust sigmas, sigma at
    least ``floor``), started from the distance to the median displacement. Returns (coef,
    inlier flags)."""
    res = np.linalg.norm(d - np.median(d, axis=0), axis=1)
    coef = np.zeros((a.shape[1], 2))
    for _ in range(10):
        s = max(1.4826 * float(np.median(res)), floor)
        wt = np.clip(1.0 - (res / (3.0 * s)) ** 2, 0.0, None) ** 2
        if np.count_nonzero(wt) < a.shape[1]:
            break
        sw = np.sqrt(wt)[:, None]
        coef = np.linalg.lstsq(a * sw, d * sw, rcond=None)[0]
        res = np.linalg.norm(a @ coef - d, axis=1)
    s = max(1.4826 * float(np.median(res)), floor)
    return coef, res < 3.0 * s


def _crop(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """img[y0:y1, x0:x1] with zeros where the window leaves the frame."""
    h, w = img.shape[:2]
    out = np.zeros((y1 - y0, x1 - x0), np.float32)
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if cx1 > cx0 and cy1 > cy0:
        out[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0] = img[cy0:cy1, cx0:cx1]
    return out


def texture_start(gray_a: np.ndarray, gray_b: np.ndarray, labels_a: np.ndarray, blob: Blob,
                  mask_b: np.ndarray, shift: Tuple[float, float]) -> Optional[SmoothStart]:
    """A smooth start field for ``blob`` from its texture: patches inside the blob (the
    silhouette's edge left out, so its motion does not decide) are matched in b by zero-mean
    NCC around where ``shift`` (the silhouette's displacement) puts them, and a quadratic in
    the position is fitted to the matches robustly. It follows a texture that moves unlike its
    silhouette (a rolling ball's middle moves about twice as far) or deforms smoothly (cloth,
    a bending body), where a single translation leaves the flow more than it can correct.
    gray_a / gray_b: display gray (H, W) float32. None when too few matches agree."""
    h, w = labels_a.shape
    bx, by, bw, bh = blob.bbox
    side = max(bw, bh)
    f = max(1, int(math.ceil(side / MATCH_SIDE)))
    reach = int(REACH * side) + f
    pad = (PATCH + 1) * f
    tx, ty = shift
    # a's crop: the blob's box; b's: that box moved by the shift, grown by the reach
    ax0, ay0 = bx - pad, by - pad
    an_x, an_y = (bw + 2 * pad) // f, (bh + 2 * pad) // f
    sx0, sy0 = int(math.floor(bx + tx)) - pad - reach, int(math.floor(by + ty)) - pad - reach
    sn_x, sn_y = (bw + 2 * (pad + reach)) // f, (bh + 2 * (pad + reach)) // f

    def reduce(img: np.ndarray, x0: int, y0: int, nx: int, ny: int) -> np.ndarray:
        c = _crop(img, x0, y0, x0 + nx * f, y0 + ny * f)
        return c if f == 1 else cv2.resize(c, (nx, ny), interpolation=cv2.INTER_AREA)
    a_r = reduce(np.asarray(gray_a, np.float32), ax0, ay0, an_x, an_y)
    sup = reduce((labels_a == blob.label).astype(np.float32), ax0, ay0, an_x, an_y)
    b_r = reduce(np.asarray(gray_b, np.float32), sx0, sy0, sn_x, sn_y)
    mb_r = reduce(np.asarray(mask_b, np.float32), sx0, sy0, sn_x, sn_y)
    k = 2 * PATCH + 1
    inner = cv2.erode((sup > 0.99).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    if not inner.any():
        return None
    step = max(2, int(math.ceil(math.sqrt(np.count_nonzero(inner) / MAX_POINTS))))
    r = int(math.ceil(reach / f))
    # reduced b-crop coordinates of a reduced a-crop pixel shifted by the silhouette's motion
    ox, oy = (ax0 + tx - sx0) / f, (ay0 + ty - sy0) / f
    src, dst = [], []
    ys, xs = np.nonzero(inner[::step, ::step])
    for y, x in zip(ys * step, xs * step):
        tpl = a_r[y - PATCH:y + PATCH + 1, x - PATCH:x + PATCH + 1]
        if float(tpl.std()) < MIN_STD:
            continue
        cx, cy = int(round(x + ox)), int(round(y + oy))
        x0, y0 = max(cx - r - PATCH, 0), max(cy - r - PATCH, 0)
        x1, y1 = min(cx + r + PATCH + 1, b_r.shape[1]), min(cy + r + PATCH + 1, b_r.shape[0])
        if x1 - x0 < k + 2 or y1 - y0 < k + 2:
            continue
        res = cv2.matchTemplate(b_r[y0:y1, x0:x1], tpl, cv2.TM_CCOEFF_NORMED)
        _, val, _, (ix, iy) = cv2.minMaxLoc(res)
        if val < MIN_NCC:
            continue
        fx, fy = _subpixel(res, ix, iy)
        px, py = x0 + ix + fx + PATCH, y0 + iy + fy + PATCH
        if mb_r[int(round(py)), int(round(px))] < 0.5:
            continue
        # full-resolution positions (reduced pixel k covers [k f, (k + 1) f) of its crop)
        src.append((ax0 + (x + 0.5) * f - 0.5, ay0 + (y + 0.5) * f - 0.5))
        dst.append((sx0 + (px + 0.5) * f - 0.5, sy0 + (py + 0.5) * f - 0.5))
    if len(src) < MIN_MATCHES:
        return None
    p, q = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    centre, scale = blob.centroid, max(side / 2.0, 1.0)
    coef, inl = _robust_fit(_basis(p[:, 0], p[:, 1], centre, scale), q - p, float(f))
    if np.count_nonzero(inl) < max(MIN_MATCHES, MIN_INLIERS * len(src)):
        return None
    d = (q - p)[inl]
    lo, hi = d.min(axis=0), d.max(axis=0)
    margin = EXTRAPOLATE * (hi - lo) + 2 * f
    return SmoothStart(coef, centre, scale, int(np.count_nonzero(inl)),
                       (lo - margin).astype(np.float32), (hi + margin).astype(np.float32))


#: a blob is taken as a ball's silhouette when a disc of its area (radius at least MIN_RADIUS
#: px) overlaps it by at least ROUND of their union
ROUND = 0.85
MIN_RADIUS = 8.0
#: the rolling hypothesis is kept when its contrast-normalised error on the ball's face (the
#: pixels within FACE radii of the centre) is below ROLL_BETTER of the rigid estimate's;
#: CONTRAST_SIGMA: the gaussian (px) of the local mean and contrast taken out
FACE = 0.8
ROLL_BETTER = 0.9
CONTRAST_SIGMA = 2.0
#: the gaussian (px) of the local mean and contrast taken out of the images the rolling ball's
#: flow runs on (:func:`contrast_gray8`)
FLOW_SIGMA = 4.0


@dataclass
class RollingStart:
    """A ball rolling without slipping, seen from the side its support faces away from (from
    above a floor, or the camera's axis tilted to it): its silhouette, a disc of ``radius`` px
    about ``centre``, moves by ``translation`` (dx, dy) px; the ball turns by |translation| /
    radius rad about the axis in the image plane perpendicular to the translation, so the
    point facing the camera moves twice as far as the silhouette and the limb along the
    translation as far as it. Orthographic; pixels, pointing from a to b."""

    centre: Tuple[float, float]
    radius: float
    translation: Tuple[float, float]

    def at(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Displacements (..., 2) float32 at pixel positions xs, ys: the visible surface point
        (depth sqrt(R^2 - r^2) towards the camera) turned by the ball's rotation, plus the
        translation; beyond the disc, that of the nearest point of its rim."""
        tx, ty = self.translation
        speed = math.hypot(tx, ty)
        px = np.asarray(xs, np.float64) - self.centre[0]
        py = np.asarray(ys, np.float64) - self.centre[1]
        out = np.empty(px.shape + (2,), np.float32)
        out[..., 0], out[..., 1] = tx, ty
        if speed < 1e-6:
            return out
        ux, uy = tx / speed, ty / speed
        # beyond the disc: the motion of the nearest point of its rim (continuous there)
        r = np.hypot(px, py)
        out_of = r > self.radius
        px = np.where(out_of, px * self.radius / np.maximum(r, 1e-9), px)
        py = np.where(out_of, py * self.radius / np.maximum(r, 1e-9), py)
        pz = np.sqrt(np.maximum(self.radius ** 2 - px * px - py * py, 0.0))
        a = speed / self.radius
        u = px * ux + py * uy
        du = u * (math.cos(a) - 1.0) + pz * math.sin(a)
        out[..., 0] += (du * ux).astype(np.float32)
        out[..., 1] += (du * uy).astype(np.float32)
        return out


def round_silhouette(labels_a: np.ndarray, blob: Blob
                     ) -> Optional[Tuple[Tuple[float, float], float]]:
    """(centre (x, y), radius) px of the disc of ``blob``'s area centred on the middle of its
    largest inscribed circle, when the blob is round: that disc and the blob overlap by at
    least ROUND of their union (intersection over union) and the radius is at least
    MIN_RADIUS px; else None. A bump on the outline (a patch of shadow left on it) moves the
    centre less than the centroid would."""
    bx, by, bw, bh = blob.bbox
    inside = np.zeros((bh + 2, bw + 2), np.uint8)
    inside[1:-1, 1:-1] = labels_a[by:by + bh, bx:bx + bw] == blob.label
    dist = cv2.distanceTransform(inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    _, _, _, (ix, iy) = cv2.minMaxLoc(dist)
    area = float(np.count_nonzero(inside))
    radius = math.sqrt(area / math.pi)
    if radius < MIN_RADIUS:
        return None
    ys, xs = np.mgrid[0:bh + 2, 0:bw + 2]
    disc = (xs - ix) ** 2 + (ys - iy) ** 2 <= radius * radius
    both = float(np.count_nonzero(disc & (inside > 0)))
    union = area + float(np.count_nonzero(disc)) - both
    if both < ROUND * union:
        return None
    return (float(bx + ix - 1), float(by + iy - 1)), radius


def contrast_gray8(gray: np.ndarray, sigma: float = FLOW_SIGMA) -> np.ndarray:
    """uint8 of display gray with its local mean (gaussian ``sigma`` px) taken out and divided
    by its local contrast (128 = the local mean, 40 levels a local standard deviation): what
    the flow of a turning ball runs on, so the shading that stays with the light does not pull
    it towards the silhouette's motion."""
    g = np.asarray(gray, np.float32)
    mu = cv2.GaussianBlur(g, (0, 0), sigma)
    var = cv2.GaussianBlur(g * g, (0, 0), sigma) - mu * mu
    n = (g - mu) / (np.sqrt(np.maximum(var, 0.0)) + 0.02)
    return np.clip(128.0 + 40.0 * n + 0.5, 0, 255).astype(np.uint8)


def contrast_error(gray_a: np.ndarray, warped_b: np.ndarray, sel: np.ndarray,
                   sigma: float = CONTRAST_SIGMA) -> float:
    """Mean absolute difference of a and b warped into a (display gray, same shape) over
    ``sel`` once each has its local mean (gaussian ``sigma`` px) taken out and is divided by
    its local contrast: texture compared without the shading that stays with the image (a
    turning ball's lit side stays where the light is while its texture moves on)."""
    def norm(g: np.ndarray) -> np.ndarray:
        g = np.asarray(g, np.float32)
        mu = cv2.GaussianBlur(g, (0, 0), sigma)
        var = cv2.GaussianBlur(g * g, (0, 0), sigma) - mu * mu
        return (g - mu) / (np.sqrt(np.maximum(var, 0.0)) + 0.01)
    return float(np.abs(norm(gray_a) - norm(warped_b))[sel].mean())
