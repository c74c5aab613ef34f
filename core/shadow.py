"""Stage 6: cast shadows inside the moving mask (the paper's open problem, sec. 4 "Shadows").

A shadow moving over a static backdrop is segmented as a moving blob, but the texture under it
does not move: only its *attenuation* does. In linear light a shadowed pixel is
``frame ~= k * plate`` with 0 < k < 1 about the same in every channel (the chromaticity is
kept) and the local texture of frame and plate correlates.

At analysis (:func:`core.pipeline.analyze`, cached as ``FrameMotion.shadow``):

* :func:`separate_shadows` finds those pixels inside the moving mask (:func:`shadow_mask`); an
  object is tracked without the shadow it touches, so its texture match is not spoilt by the
  static texture under the shadow;
* :func:`track_shadows` tracks each shadow region into the neighbour frames on its own
  (normalised cross-correlation of its darkness layer 1 - k against the neighbour's,
  sub-pixel: optical flow on a darkened copy of a static backdrop mostly sees the static
  texture), searched in a window around its caster's motion, or at a coarser scale over all of
  the neighbour's shadow when it has no caster; without a convincing match it moves with its
  caster.

At render (``RenderSettings.shadows``, put together in :func:`core.compose.smear_frame` by
:func:`shadow_layers`, nothing searched):

* the shadow pixels are taken out of the set of smeared (texture) pixels;
* the shadow's attenuation k (:func:`attenuation`, 1 outside shadows) is smeared along that motion
  by :func:`smear_attenuation` with fill 1 (unexposed time is unshadowed), which is the time
  average of the attenuation over the open shutter at every pixel;
* the static image behind the smear is the clean plate there, times that smeared attenuation.

So a fast shadow comes out as a broader, lighter, blurred darkening of the sharp backdrop.
All images are (H, W, C) float32 linear RGB(A); only RGB is looked at.
"""

from __future__ import annotations

from typing import Callable, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .boxes import cluster_boxes
from .cache import FrameMotion
from .colour import luma
from .settings import RenderSettings
from .smear import Exposure, smear

__all__ = ["shadow_mask", "attenuation", "darkness", "local_ncc", "match_region",
           "shadow_motions", "region_motion", "smear_attenuation", "shadow_layers",
           "separate_shadows", "track_shadows", "ShadowLayer"]

#: Side (pixels) of the square window of the local statistics (ratio, chromaticity, NCC).
WINDOW = 7
#: Least normalised cross-correlation of the window's luma between frame and plate.
NCC_MIN = 0.6
#: Attenuation range of a shadow: darker than K_MAX (a real change), brighter than K_MIN
#: (a black object is not a shadow).
K_MIN = 0.03
K_MAX = 0.9
#: Largest difference of chromaticity (r, g, b over their sum) between the window means.
CHROMA_TOL = 0.03
#: Shadow regions smaller than this (pixels) are dropped as specks.
MIN_AREA = 32
#: Windows whose luma standard deviation is below this fraction of their mean are flat: they
#: correlate when both frame and plate are flat.
FLAT = 0.02

#: The shadow found is grown back this many pixels into the moving mask (the windows that
#: straddle the shadow's soft edge fail the correlation test).
GROW = 4
#: Least normalised correlation for a shadow region's match in a neighbour frame; below it the
#: region falls back to the median of its cached field.
MATCH_MIN = 0.5
#: Zero margin (pixels) kept around a shadow region's template (its outline is what matches).
MATCH_PAD = 8
#: Largest |F + B| (a fraction of the larger of |F|, |B|, plus 1 px) of a shadow region's two
#: matches before they count as inconsistent (a rotation of about 11 degrees per frame).
CONSISTENCY = 0.2

_EPS = 1e-6


def _box(x: np.ndarray, w: int) -> np.ndarray:
    return cv2.boxFilter(x, cv2.CV_32F, (w, w), normalize=True, borderType=cv2.BORDER_REFLECT)


def local_ncc(a: np.ndarray, b: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """(H, W) float32 normalised cross-correlation of the ``window`` x ``window`` neighbourhoods
    of the 2-D images a and b (1 where both are flat, 0 where only one is)."""
    a = np.asarray(a, np.float32)
    b = np.asarray(b, np.float32)
    ma, mb = _box(a, window), _box(b, window)
    va = np.maximum(_box(a * a, window) - ma * ma, 0.0)
    vb = np.maximum(_box(b * b, window) - mb * mb, 0.0)
    cov = _box(a * b, window) - ma * mb
    den = np.sqrt(va * vb)
    ncc = np.where(den > _EPS * _EPS, cov / np.maximum(den, _EPS * _EPS), 0.0)
    flat_a = np.sqrt(va) <= FLAT * np.maximum(np.abs(ma), _EPS)
    flat_b = np.sqrt(vb) <= FLAT * np.maximum(np.abs(mb), _EPS)
    ncc = np.where(flat_a & flat_b, 1.0, np.where(flat_a | flat_b, 0.0, ncc))
    return ncc.astype(np.float32)


def shadow_mask(frame: np.ndarray, plate: np.ndarray, mask: np.ndarray,
                window: int = WINDOW, ncc_min: float = NCC_MIN,
                min_area: int = MIN_AREA) -> np.ndarray:
    """(H, W) bool: the pixels of ``mask`` that are a shadow cast on the plate.

    A pixel is a shadow where, over its ``window`` neighbourhood (linear light), the frame is
    the plate attenuated by K_MIN < k < K_MAX (ratio of the window luma means), the window
    chromaticities of frame and plate agree within CHROMA_TOL, and the luma textures correlate
    (NCC >= ``ncc_min``). The result is opened (3x3) to drop specks, regions under ``min_area``
    pixels are dropped, and it is grown by GROW px back into ``mask`` (the windows straddling the
    shadow's edge fail the correlation test).
    """
    mask = np.asarray(mask, bool)
    ok = np.zeros(mask.shape, bool)
    # the window tests in the boxes around the mask's clusters (core.boxes)
    for box, sel in cluster_boxes(mask, window):
        t = _window_tests(frame[box], plate[box], window, ncc_min)
        t &= mask[box] if sel is None else mask[box] & sel
        ok[box] |= t
    if not ok.any():
        return ok
    # the morphology on the bounding box of what passed, grown by its reach
    x, y, w, h = cv2.boundingRect(ok.view(np.uint8))
    H, W = mask.shape
    r = GROW + 2
    box = (slice(max(y - r, 0), min(y + h + r, H)), slice(max(x - r, 0), min(x + w + r, W)))
    k3 = np.ones((3, 3), np.uint8)
    ok8 = cv2.morphologyEx(ok[box].view(np.uint8), cv2.MORPH_OPEN, k3)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ok8, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= int(min_area)
    grown = keep[labels]
    if not grown.any():
        return np.zeros(mask.shape, bool)
    # grow back into the mask over the edge band (GROW px), one pixel at a time
    inside = mask[box]
    for _ in range(GROW):
        grown = cv2.dilate(grown.view(np.uint8), k3).view(bool) & inside
    out = np.zeros(mask.shape, bool)
    out[box] = grown
    return out


def _window_tests(frame: np.ndarray, plate: np.ndarray, window: int, ncc_min: float
                  ) -> np.ndarray:
    """:func:`shadow_mask`'s tests over the ``window`` neighbourhood of every pixel of a box
    of the frame and plate (linear, (h, w, 3+)): bool (h, w). Windows reflect at the box's
    edges (a box is cut ``window`` px beyond what is asked of it, or at the frame's edge)."""
    f = np.ascontiguousarray(frame[..., :3], np.float32)
    p = np.ascontiguousarray(plate[..., :3], np.float32)
    fl, pl = luma(f).astype(np.float32), luma(p).astype(np.float32)
    mf, mp = _box(fl, window), _box(pl, window)
    k = mf / np.maximum(mp, _EPS)
    ok = (k > K_MIN) & (k < K_MAX) & (mp > _EPS)
    if not ok.any():                    # nothing darker than the plate: no shadow
        return ok
    # chromaticity of the window means
    fb = _box(f, window)
    pb = _box(p, window)
    cf = fb / np.maximum(fb.sum(axis=2, keepdims=True), _EPS)
    cp = pb / np.maximum(pb.sum(axis=2, keepdims=True), _EPS)
    ok &= np.abs(cf - cp).max(axis=2) <= CHROMA_TOL
    ok &= local_ncc(fl, pl, window) >= ncc_min
    return ok


def attenuation(frame: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """(H, W) float32 per-pixel attenuation k = luma(frame) / luma(plate), linear light,
    clipped to [0, 1] (1 where the plate is black)."""
    fl = luma(np.asarray(frame[..., :3], np.float32)).astype(np.float32)
    pl = luma(np.asarray(plate[..., :3], np.float32)).astype(np.float32)
    k = np.where(pl > _EPS, fl / np.maximum(pl, _EPS), 1.0)
    return np.clip(k, 0.0, 1.0).astype(np.float32)


def region_motion(regions: np.ndarray, field: Optional[np.ndarray]) -> Optional[np.ndarray]:
    """(H, W, 2) float32: ``field`` replaced on each 8-connected region of ``regions`` by its
    per-component median (zero elsewhere); None stays None."""
    if field is None:
        return None
    field = np.asarray(field, np.float32)
    out = np.zeros_like(field)
    n, labels = cv2.connectedComponents(np.asarray(regions, np.uint8), connectivity=8)
    for j in range(1, n):
        sel = labels == j
        out[sel] = np.median(field[sel], axis=0)
    return out


def smear_attenuation(att: np.ndarray, shadow: np.ndarray, forward: Optional[np.ndarray],
                      backward: Optional[np.ndarray], shutter_frames: float,
                      interp: str = "linear", comet: float = 0.0,
                      fg_mask: Optional[np.ndarray] = None, rigid: bool = True) -> np.ndarray:
    """(H, W) float32 time average over the open shutter of the attenuation layer.

    att: (H, W) attenuation of the frame (used on ``shadow`` only: 1 elsewhere); the shadow's
    pixels are smeared along their loci with ``core.smear.smear`` (same shutter, locus and
    comet as the texture), the exposure they leave is filled with 1 (unshadowed). ``rigid``: each
    connected shadow region moves by the median of its field (:func:`region_motion`): flow is
    unreliable on a darkened copy of the static backdrop, and a shadow's edge is what moves."""
    shadow = np.asarray(shadow, bool)
    if rigid:
        forward, backward = region_motion(shadow, forward), region_motion(shadow, backward)
    a = np.where(shadow, np.asarray(att, np.float32), np.float32(1.0))
    a3 = np.repeat(a[..., None], 3, axis=2)
    out = smear(a3, FrameMotion(shadow, forward, backward), np.ones_like(a3),
                Exposure(shutter_frames, interp, comet), fg_mask)
    return np.clip(np.asarray(out[..., 0], np.float32), 0.0, 1.0)


def shadow_layers(frame: np.ndarray, plate: np.ndarray, motion: FrameMotion,
                  rnd: RenderSettings, fg_mask: Optional[np.ndarray] = None,
                  neighbours=None) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """What a frame's shadows change in its smear: (texture mask, attenuation, under), or None
    when the frame has no shadow that moves (it is then smeared as it is).

    plate: the clean plate at the frame's exposure. The shadow is ``motion.shadow`` with its
    motion in ``motion.forward`` / ``.backward`` when the analysis found it (a cached frame:
    nothing is searched here). A motion without it (made elsewhere, e.g. from true vectors)
    has its shadow found here (:func:`shadow_mask`) and tracked (:func:`shadow_motions`) into
    ``neighbours``: (prev, next), each (frame, moving mask) of frame i-1 / i+1 or None, or a
    zero-argument callable returning that pair (called only when the frame has a shadow);
    without them each region moves by the median of its field.

    The texture mask is ``motion.mask`` without its shadow pixels: only it is smeared.
    attenuation: (H, W) float32 the shadow's attenuation smeared over the shutter of ``rnd``
    (1 where unshadowed), which multiplies (RGB) the static image behind the smear. under:
    (H, W) bool the shadow grown by 2 px outside the texture mask (the soft edge the
    segmentation leaves out) and off the foreground: the static image is the clean plate there
    (:func:`core.compose.smear_frame` puts it together)."""
    mask = np.asarray(motion.mask, bool)
    if motion.shadow is not None:
        sh = np.asarray(motion.shadow, bool) & mask
        if not sh.any():
            return None
        fwd, bwd = motion.forward, motion.backward
    else:
        sh = shadow_mask(frame, plate, mask)
        if not sh.any():
            return None
        if callable(neighbours):
            neighbours = neighbours()
        prev, nxt = neighbours if neighbours else (None, None)
        fwd, bwd = shadow_motions(frame, plate, sh, motion.forward, motion.backward, prev, nxt)
    if fwd is None and bwd is None:
        return None
    tex = mask & ~sh
    # the attenuation is smeared on the shadow's bounding box grown by the farthest its pixels
    # travel over the shutter (no crop edge that is not the frame's touches the shadow)
    ys, xs = np.nonzero(sh)
    reach = 0.0
    for fld in (fwd, bwd):
        if fld is not None:
            reach = max(reach, float(np.abs(np.asarray(fld, np.float32)[ys, xs]).max()))
    reach *= 0.5 * float(rnd.shutter_frames) * (2.0 if rnd.interp == "curved" else 1.0)
    m = int(np.ceil(reach * np.sqrt(2.0))) + 4
    H, W = sh.shape
    win = (slice(max(int(ys.min()) - m, 0), min(int(ys.max()) + m + 1, H)),
           slice(max(int(xs.min()) - m, 0), min(int(xs.max()) + m + 1, W)))

    def crop(a: Optional[np.ndarray]) -> Optional[np.ndarray]:
        return None if a is None else np.asarray(a)[win]
    att = np.ones(sh.shape, np.float32)
    att[win] = smear_attenuation(attenuation(frame[win], plate[win]), sh[win], crop(fwd),
                                 crop(bwd), rnd.shutter_frames, rnd.interp, float(rnd.comet),
                                 crop(fg_mask), rigid=False)
    under = cv2.dilate(sh.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & ~tex
    if fg_mask is not None:
        under &= ~np.asarray(fg_mask, bool)
    return tex, att, under


def darkness(frame: np.ndarray, plate: np.ndarray, shadow: np.ndarray) -> np.ndarray:
    """(H, W) float32 shadow layer 1 - attenuation on ``shadow``, 0 elsewhere (worked out on
    the shadow's bounding box)."""
    shadow = np.asarray(shadow, bool)
    out = np.zeros(shadow.shape, np.float32)
    x, y, w, h = cv2.boundingRect(shadow.view(np.uint8))
    if w == 0:
        return out
    box = (slice(y, y + h), slice(x, x + w))
    out[box] = np.where(shadow[box], np.float32(1.0) - attenuation(frame[box], plate[box]),
                        np.float32(0.0))
    return out


def _subpixel(r: np.ndarray, x: int, y: int) -> Tuple[float, float]:
    """Parabola vertex offsets (dx, dy) in [-0.5, 0.5] around the peak (x, y) of r."""
    def vert(a: float, b: float, c: float) -> float:
        den = a - 2.0 * b + c
        return 0.0 if abs(den) < 1e-12 else float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    h, w = r.shape
    dx = vert(r[y, x - 1], r[y, x], r[y, x + 1]) if 0 < x < w - 1 else 0.0
    dy = vert(r[y - 1, x], r[y, x], r[y + 1, x]) if 0 < y < h - 1 else 0.0
    return dx, dy


def _window_sums(img: np.ndarray, th: int, tw: int) -> np.ndarray:
    """Sums of ``img`` over every th x tw window (matchTemplate's result layout), float32."""
    ii = cv2.integral(img, sdepth=cv2.CV_64F)
    return (ii[th:, tw:] - ii[:-th, tw:] - ii[th:, :-tw] + ii[:-th, :-tw]).astype(np.float32)


def _crop(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """float32 ``img[y0:y1, x0:x1]``, zero where the rectangle leaves the image."""
    h, w = img.shape
    out = np.zeros((y1 - y0, x1 - x0), np.float32)
    ax0, ay0, ax1, ay1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if ax1 > ax0 and ay1 > ay0:
        out[ay0 - y0:ay1 - y0, ax0 - x0:ax1 - x0] = img[ay0:ay1, ax0:ax1]
    return out


def _ncc_map(big: np.ndarray, tpl: np.ndarray) -> np.ndarray:
    """TM_CCOEFF_NORMED of ``tpl`` over ``big``, -1 where the window of ``big`` has no
    variance (empty, or the zero border: it correlates with nothing)."""
    th, tw = tpl.shape
    r = cv2.matchTemplate(big, tpl, cv2.TM_CCOEFF_NORMED)
    s1 = _window_sums(big, th, tw)
    s2 = _window_sums(big * big, th, tw)
    var = s2 / tpl.size - (s1 / tpl.size) ** 2
    r = np.where(var > 1e-6 * max(float(tpl.var()), 1e-12), r, -1.0)
    return np.nan_to_num(r, nan=-1.0, posinf=-1.0, neginf=-1.0).astype(np.float32)


#: Object pixels within this many pixels of a shadow region make their object the region's
#: caster: the search for the shadow in a neighbour frame starts from the caster's motion.
CASTER_REACH = 12
#: Radius (pixels) of the search around a predicted motion: SEARCH_MIN + SEARCH_FRACTION x the
#: prediction's length (a shadow moves like its caster along the ground, less when the caster
#: moves towards the light).
SEARCH_MIN = 8
SEARCH_FRACTION = 0.5
#: The search without a prediction (or when the predicted window holds no match) runs on the
#: shadow layers reduced by up to COARSE_MAX (a template keeps at least COARSE_SIDE pixels on
#: its shorter side), then is refined at full resolution around the coarse peak.
COARSE_MAX = 4
COARSE_SIDE = 12
#: Least score of a match outside the window around a caster's motion (a shadow goes where
#: its caster goes, give or take; small shadow regions match other shadows far off at 0.6-0.8).
FAR_MIN = 0.85


class ShadowLayer:
    """A neighbour frame's shadow layer (:func:`darkness`) prepared for :func:`match_region`:
    the bounding box of its shadow and, once asked for, its block averages over f x f pixels."""

    def __init__(self, dark: np.ndarray) -> None:
        self.dark = np.asarray(dark, np.float32)
        nz = (self.dark > 0).astype(np.uint8)
        self.bbox: Optional[Tuple[int, int, int, int]] = \
            tuple(int(v) for v in cv2.boundingRect(nz)) if nz.any() else None
        self._reduced: dict = {}

    def reduced(self, f: int) -> np.ndarray:
        """The layer averaged over f x f blocks (its size rounded up; pixel (x, y) covers
        full-resolution x*f .. x*f + f - 1)."""
        if f == 1:
            return self.dark
        if f not in self._reduced:
            h, w = self.dark.shape
            big = cv2.copyMakeBorder(self.dark, 0, -h % f, 0, -w % f, cv2.BORDER_CONSTANT,
                                     value=0.0)
            self._reduced[f] = cv2.resize(big, (big.shape[1] // f, big.shape[0] // f),
                                          interpolation=cv2.INTER_AREA)
        return self._reduced[f]


def _template(dark_a: np.ndarray, region: np.ndarray, x: int, y: int, align: int = 1
              ) -> Tuple[np.ndarray, int, int]:
    """(template, x0, y0): ``dark_a`` on ``region`` (a bool crop whose top-left pixel is (x, y)
    in dark_a), zero elsewhere, with MATCH_PAD px of zeros around the region inside the frame;
    its top-left (x0, y0) and its size are multiples of ``align`` (on the right and bottom
    edges it may then reach up to align - 1 px past the frame)."""
    ys, xs = np.nonzero(region)
    pad = MATCH_PAD
    H, W = dark_a.shape
    # not past the frame edge: what the shadow does there is unknown (no zeros to match)
    x0, y0 = max(x + int(xs.min()) - pad, 0), max(y + int(ys.min()) - pad, 0)
    x1, y1 = min(x + int(xs.max()) + pad + 1, W), min(y + int(ys.max()) + pad + 1, H)
    x0, y0 = x0 - x0 % align, y0 - y0 % align
    x1, y1 = x1 + (-x1) % align, y1 + (-y1) % align
    sel = _crop(region.astype(np.float32), x0 - x, y0 - y, x1 - x, y1 - y) > 0
    return np.where(sel, _crop(dark_a, x0, y0, x1, y1), np.float32(0.0)), x0, y0


def _search_window(tpl: np.ndarray, x0: int, y0: int, layer: np.ndarray,
                   predict: Tuple[float, float], radius: int, edge_ok: bool = False
                   ) -> Tuple[Optional[Tuple[float, float]], float]:
    """The template placed at (x0, y0) in frame a, matched in ``layer`` at the offsets within
    ``radius`` px of ``predict`` (dx, dy); a peak on the window's rim (the best match may lie
    outside) counts as none unless ``edge_ok``. Returns (offset or None, score)."""
    th, tw = tpl.shape
    px, py = int(round(predict[0])), int(round(predict[1]))
    r = int(radius)
    big = _crop(layer, x0 + px - r, y0 + py - r, x0 + px + r + tw, y0 + py + r + th)
    res = _ncc_map(big, tpl)
    _, score, _, (bx, by) = cv2.minMaxLoc(res)
    if not edge_ok and (bx in (0, 2 * r) or by in (0, 2 * r)):
        return None, float(score)
    sx, sy = _subpixel(res, bx, by)
    return (px - r + bx + sx, py - r + by + sy), float(score)


def _search_everywhere(tpl: np.ndarray, x0: int, y0: int, target: ShadowLayer, f: int = 1
                       ) -> Tuple[Optional[Tuple[float, float]], float]:
    """The template (at (x0, y0) in frame a) matched at every offset where it overlaps the
    target's shadow, the region allowed to go partly off-screen; with f > 1 on the layers
    averaged over f x f blocks (x0, y0 and the template's size are multiples of f), the coarse
    peak then refined at full resolution."""
    if target.bbox is None:
        return None, 0.0
    th, tw = tpl.shape
    tc = tpl if f == 1 else cv2.resize(tpl, (tw // f, th // f), interpolation=cv2.INTER_AREA)
    if float(tc.std()) <= 1e-6:
        return None, 0.0
    lay = target.reduced(f)
    bx0, by0, bw, bh = target.bbox
    bx0, by0 = bx0 // f, by0 // f
    bx1, by1 = -(-(target.bbox[0] + bw) // f), -(-(target.bbox[1] + bh) // f)
    cth, ctw = tc.shape
    # only where b has shadow (plus a template of zeros around it) can the region match;
    # outside the frame b is zero too, so the region may leave the frame
    big = _crop(lay, bx0 - ctw, by0 - cth, bx1 + ctw, by1 + cth)
    res = _ncc_map(big, tc)
    _, score, _, (bx, by) = cv2.minMaxLoc(res)
    if f == 1:
        sx, sy = _subpixel(res, bx, by)
        return ((bx0 - tw + bx + sx) - x0, (by0 - th + by + sy) - y0), float(score)
    # the template at (bx, by) in ``big`` = (bx0 - ctw + bx) * f in the full-size layer
    coarse = ((bx0 - ctw + bx) * f - x0, (by0 - cth + by) * f - y0)
    return _search_window(tpl, x0, y0, target.dark, coarse, f + 1, edge_ok=True)


def _match(dark_a: np.ndarray, region: np.ndarray, x: int, y: int, target: ShadowLayer,
           predict: Optional[Tuple[float, float]] = None, everywhere: bool = True
           ) -> Tuple[Optional[Tuple[float, float]], float]:
    """:func:`match_region` of a region given as a bool crop whose top-left is (x, y);
    ``everywhere`` False: beyond the window around ``predict`` only a match of FAR_MIN."""
    if target.bbox is None or not region.any():
        return None, 0.0
    tpl, x0, y0 = _template(dark_a, region, x, y)
    if float(tpl.std()) <= 1e-6:
        return None, 0.0
    if predict is not None:
        radius = int(np.ceil(SEARCH_MIN + SEARCH_FRACTION * float(np.hypot(*predict))))
        mv, score = _search_window(tpl, x0, y0, target.dark, predict, radius)
        if mv is not None and score >= MATCH_MIN:
            return mv, score
    f = int(np.clip(min(tpl.shape) // COARSE_SIDE, 1, COARSE_MAX))
    if f > 1:
        tpl, x0, y0 = _template(dark_a, region, x, y, f)
    mv, score = _search_everywhere(tpl, x0, y0, target, f)
    if not everywhere and score < FAR_MIN:
        return None, score
    return mv, score


def match_region(dark_a: np.ndarray, region: np.ndarray, dark_b: "np.ndarray | ShadowLayer",
                 predict: Optional[Tuple[float, float]] = None, everywhere: bool = True
                 ) -> Tuple[Optional[Tuple[float, float]], float]:
    """Translation (dx, dy) pixels of the shadow layer ``dark_a`` on ``region`` ((H, W) bool)
    into ``dark_b`` (position in b minus position in a) by normalised cross-correlation
    (cv2.matchTemplate, TM_CCOEFF_NORMED), refined to sub-pixel by a parabola; returns
    (motion or None, score). With ``predict`` (dx, dy) the offsets within SEARCH_MIN +
    SEARCH_FRACTION x |predict| px of it are searched first; without it, or when that window
    holds no match of MATCH_MIN, every offset where the region overlaps b's shadow (the region
    may go partly off-screen), at a coarser scale for a large region; ``everywhere`` False
    takes a match there only if it scores FAR_MIN (a shadow whose caster says where it goes)."""
    region = np.asarray(region, bool)
    target = dark_b if isinstance(dark_b, ShadowLayer) else ShadowLayer(dark_b)
    return _match(np.asarray(dark_a, np.float32), region, 0, 0, target, predict,
                  everywhere or predict is None)


def _regions(shadow: np.ndarray):
    """(labels, [(label, x, y, bool crop of the region)]) of the 8-connected regions."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(np.asarray(shadow, np.uint8),
                                                           connectivity=8)
    out = []
    for j in range(1, n):
        x, y, w, h = (int(v) for v in stats[j, :4])
        out.append((j, x, y, labels[y:y + h, x:x + w] == j))
    return labels, out


def _track(shadow: np.ndarray, dark_a: np.ndarray,
           sides: Sequence[Tuple[bool, Optional[ShadowLayer]]],
           guess: Callable[[int, int, int, np.ndarray, int],
                           Tuple[Optional[np.ndarray], bool]]
           ) -> List[Optional[np.ndarray]]:
    """Each shadow region's motion on each of ``sides`` (forward, backward): (exists, the
    neighbour's layer or None). guess(side, x, y, crop, label) -> (the region's expected
    motion on that side or None, whether a match beyond the window around it counts): the
    search starts there, and it is the motion without a convincing match. A region without a
    match or a guess does not move on that side; see :func:`shadow_motions` for the
    consistency of the two sides."""
    out = [np.zeros(shadow.shape + (2,), np.float32) if ok else None for ok, _ in sides]
    _, regions = _regions(shadow)
    for j, x, y, crop in regions:
        got: List[Optional[Tuple[np.ndarray, float]]] = []
        for k, (ok, target) in enumerate(sides):
            if not ok:
                got.append(None)
                continue
            g, wide = guess(k, x, y, crop, j)
            mv, score = (_match(dark_a, crop, x, y, target, None if g is None else
                                (float(g[0]), float(g[1])), wide or g is None)
                         if target is not None else (None, 0.0))
            if mv is not None and score >= MATCH_MIN:
                got.append((np.array(mv, np.float32), score))
            elif g is not None:
                got.append((np.asarray(g, np.float32), 0.0))
            else:
                got.append(None)
        if got[0] is not None and got[1] is not None and got[0][1] > 0 and got[1][1] > 0:
            f, b = got[0][0], got[1][0]
            tol = CONSISTENCY * max(float(np.hypot(*f)), float(np.hypot(*b))) + 1.0
            if float(np.hypot(*(f + b))) > tol:
                if got[0][1] < got[1][1]:
                    got[0] = (-b, got[1][1])
                else:
                    got[1] = (-f, got[0][1])
        for k, g in enumerate(got):
            if g is not None and out[k] is not None:
                h, w = crop.shape
                out[k][y:y + h, x:x + w][crop] = g[0]
    return out


def shadow_motions(frame: np.ndarray, plate: np.ndarray, shadow: np.ndarray,
                   forward: Optional[np.ndarray], backward: Optional[np.ndarray],
                   prev: Optional[Tuple[np.ndarray, np.ndarray]] = None,
                   next: Optional[Tuple[np.ndarray, np.ndarray]] = None
                   ) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """(forward, backward) (H, W, 2) float32 motion of each shadow region (zero elsewhere), for
    a frame whose motion did not come from :func:`track_shadows` at analysis (the fields cover
    the shadow).

    prev / next: (frame, moving mask) of frames i-1 / i+1, or None. Each 8-connected region of
    ``shadow`` is matched into the neighbour's shadow layer (:func:`match_region`, the search
    starting from the median of the field over the region); a side without a neighbour or a
    convincing match (score < MATCH_MIN) takes that median. When both sides matched but
    disagree (|F + B| > CONSISTENCY * max(|F|, |B|) + 1 px: not a smooth motion; a region
    leaving the frame matches badly on that side), the weaker match is replaced by the other
    one mirrored. A side is None when it has neither a field nor a neighbour (the smear
    mirrors the other)."""
    shadow = np.asarray(shadow, bool)
    dark_a = darkness(frame, plate, shadow)
    fields = (forward, backward)
    sides = []
    for field, nb in zip(fields, (next, prev)):
        layer = None
        if nb is not None:
            layer = ShadowLayer(darkness(nb[0], plate, shadow_mask(nb[0], plate, nb[1])))
        sides.append((field is not None or layer is not None, layer))
    if not sides[0][0] and not sides[1][0]:
        return None, None

    def guess(k: int, x: int, y: int, crop: np.ndarray, j: int
              ) -> Tuple[Optional[np.ndarray], bool]:
        fld = fields[k]
        if fld is None:
            return None, True
        h, w = crop.shape
        return np.median(np.asarray(fld, np.float32)[y:y + h, x:x + w][crop], axis=0), True
    f, b = _track(shadow, dark_a, sides, guess)
    return f, b


def separate_shadows(frame: np.ndarray, plate: np.ndarray, moving: np.ndarray,
                     min_area: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The analysis's split of a frame's moving mask: (tracked, shadow, shadow layer).

    plate: the clean plate at the frame's exposure. shadow: :func:`shadow_mask` of ``moving``,
    plus the slivers of the objects it cuts off (8-connected pieces under ``min_area`` px:
    the segmentation leaves no object that small). tracked: what the blob tracker sees,
    ``moving`` without the shadow that touches an object (the object is tracked alone); a
    moving region that is all shadow stays (its blob's motion is its fallback, see
    :func:`track_shadows`). layer: :func:`darkness` on the shadow. All (H, W), bool / float32."""
    moving = np.asarray(moving, bool)
    sh = shadow_mask(frame, plate, moving)
    if not sh.any():
        return moving, sh, np.zeros(moving.shape, np.float32)
    # the rest on the moving mask's bounding box (nothing outside it moves)
    x, y, w, h = cv2.boundingRect(moving.view(np.uint8))
    box = (slice(y, y + h), slice(x, x + w))
    mv = moving[box]
    obj = mv & ~sh[box]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(obj.view(np.uint8), connectivity=8)
    small = np.zeros(n, bool)
    small[1:] = stats[1:, cv2.CC_STAT_AREA] < int(min_area)
    if small.any():
        sliver = small[labels]
        sh[box] |= sliver
        obj &= ~sliver
    n, regions = cv2.connectedComponents(mv.view(np.uint8), connectivity=8)
    with_object = np.zeros(n, bool)
    with_object[np.unique(regions[obj])] = True
    with_object[0] = True
    tracked = np.zeros(moving.shape, bool)
    tracked[box] = obj | ~with_object[regions]
    return tracked, sh, darkness(frame, plate, sh)


def track_shadows(shadow: np.ndarray, dark: np.ndarray, tracked: np.ndarray,
                  forward: Optional[np.ndarray], backward: Optional[np.ndarray],
                  next_layer: Optional[np.ndarray] = None,
                  prev_layer: Optional[np.ndarray] = None
                  ) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """(forward, backward) (H, W, 2) float32 motion of each shadow region of a frame, zero
    elsewhere; None for a side whose objects' field is None. Pixels; position in frame i+1
    (forward) / i-1 (backward) minus position in frame i.

    shadow / dark / tracked: :func:`separate_shadows` of frame i; forward, backward: the
    fields of the tracked blobs (zero elsewhere); next_layer / prev_layer: the shadow layers of
    frames i+1 / i-1 where the shadow is tracked into them (None: not tracked on that side,
    e.g. across a hold). Each region's caster is the object (tracked, not shadow) with most
    pixels within CASTER_REACH px of it: the search (:func:`match_region`) starts in the
    window around the median of the caster's field (a shadow goes where its caster goes, give
    or take) and takes a match beyond it only if it scores FAR_MIN; that median is also the
    region's motion without a convincing match. A region without a caster that was tracked as a blob of its
    own starts from the median of its field and may match anywhere; one with neither is
    searched everywhere, and without a match does not move on that side."""
    shadow = np.asarray(shadow, bool)
    tracked = np.asarray(tracked, bool)
    objects = tracked & ~shadow
    fields = (forward, backward)
    sides = [(fields[k] is not None, ShadowLayer(layer) if layer is not None and
              fields[k] is not None else None)
             for k, layer in enumerate((next_layer, prev_layer))]
    if not sides[0][0] and not sides[1][0]:
        return None, None
    n, olab, ostats, _ = cv2.connectedComponentsWithStats(objects.astype(np.uint8),
                                                          connectivity=8)
    H, W = shadow.shape
    reach = cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                      (2 * CASTER_REACH + 1, 2 * CASTER_REACH + 1))
    casters: dict = {}
    medians: dict = {}

    def caster(j: int, x: int, y: int, crop: np.ndarray) -> int:
        if j not in casters:
            h, w = crop.shape
            r = CASTER_REACH
            x0, y0, x1, y1 = max(x - r, 0), max(y - r, 0), min(x + w + r, W), min(y + h + r, H)
            near = np.zeros((y1 - y0, x1 - x0), np.uint8)
            near[y - y0:y - y0 + h, x - x0:x - x0 + w] = crop
            near = cv2.dilate(near, reach).astype(bool)
            counts = np.bincount(olab[y0:y1, x0:x1][near], minlength=n)
            counts[0] = 0
            casters[j] = int(counts.argmax()) if counts.max() > 0 else 0
        return casters[j]

    def guess(k: int, x: int, y: int, crop: np.ndarray, j: int
              ) -> Tuple[Optional[np.ndarray], bool]:
        if fields[k] is None:
            return None, True
        c = caster(j, x, y, crop)
        if c == 0:
            h, w = crop.shape
            own = crop & tracked[y:y + h, x:x + w]
            if not own.any():
                return None, True
            return np.median(np.asarray(fields[k], np.float32)[y:y + h, x:x + w][own],
                             axis=0), True
        if (c, k) not in medians:
            cx, cy, cw, ch = (int(v) for v in ostats[c, :4])
            sel = olab[cy:cy + ch, cx:cx + cw] == c
            medians[(c, k)] = np.median(
                np.asarray(fields[k], np.float32)[cy:cy + ch, cx:cx + cw][sel], axis=0)
        return medians[(c, k)], False
    f, b = _track(shadow, np.asarray(dark, np.float32), sides, guess)
    return f, b
