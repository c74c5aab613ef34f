"""Objects, not blobs: one rigid motion for blobs that move as one, several for a merged blob.

The tracker (:mod:`core.track`) matches every blob of frame a on its own. Two things it cannot
see from one blob:

* **Blobs that move as one** (the blades of a rotor around a hub the plate hides, a limb that a
  highlight splits in two): each blob gets its own match, and a small or symmetric part may
  match the wrong place or nothing. :func:`group_motions` takes blobs lying near one another
  and tries each member's motion on the whole group; when one of them explains the group no
  worse than the members' separate motions do (the residual below), every member takes it.
* **Merged blobs** (two objects whose silhouettes touch or overlap in frame a, one passing in
  front of the other): no single rigid motion explains the blob. :func:`fit_merged` fits it
  with several: candidate motions (the objects' motions from the neighbouring pairs, where they
  were blobs of their own, :func:`carry`; the objects seen from frame b, tracked back and
  inverted; the tracker's own best match of the blob, which is usually one object's motion;
  and, peeling, the best match of what the motions so far leave unexplained, tracked as a
  template of its own), then each pixel takes the candidate whose warped frame b agrees with
  frame a best around it.

Residual of a rigid motion T at a pixel x of frame a (:func:`residual`): the absolute
difference of display gray ``|a(x) - b(T x)|``, plus ``OFF_MASK`` where T x lands off b's
moving mask (an object does not land on the backdrop; the penalty is small because a plate with
ghosts leaves holes in b's mask where the object still is, and the backdrop differs from the
object by the segmentation threshold anyway); unknown (not counted) where T x is off-screen. The *local* residual is its mean over a ``WINDOW`` x ``WINDOW`` neighbourhood within
the blob (one pixel's difference is noise; a window of texture tells motions apart).

Conventions: pixels, x right / y down; a rigid motion is a :class:`core.track.BlobMotion`:
``T(x) = R(angle) (x - centroid) + centroid + translation``, angles clockwise positive.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .segment import Blob, find_blobs
from .track import BlobMotion, Target, track_blobs

__all__ = ["residual", "local_residual", "local_contrast", "group_motions", "fit_merged", "invert",
           "moved_to", "about", "carried", "mirrored", "scaled", "carry", "news", "distinct",
           "explained_share"]

#: residual (display gray) added where a motion takes a pixel off b's moving mask
OFF_MASK = 0.04
#: side in pixels of the window the local residual is averaged over
WINDOW = 9
#: a pixel is explained by a motion whose local residual is at most EXPLAINED times the local
#: contrast of frame a there (the mean absolute deviation of its gray over the window, what a
#: wrong motion's residual is of the order of), and at least EXPLAINED_FLOOR (display gray: flat
#: parts, noise). Measured on the benchmark's overlap scene: the true motion's residual 0.0005,
#: a wrong one's 0.015 on the low-contrast checker card (contrast ~0.05)
EXPLAINED = 0.3
EXPLAINED_FLOOR = 0.008
#: ... raised to FLOOR_K times the median residual the best candidates leave over the blob
#: (the footage's noise and shading: ~0.015 on the rendered benchmark, ~0.001 on the tests'
#: synthetic frames), at most FLOOR_MAX
FLOOR_K = 1.5
FLOOR_MAX = 0.02
#: a joint motion is taken for a group when its residual exceeds the members' own by at most
#: this (display gray: interpolation and noise)
JOINT_SLACK = 0.005
#: blobs closer than this share of the larger one's side (bounding boxes, at least GAP_MIN px)
#: are tried as one object
GAP_SHARE = 0.3
GAP_MIN = 6
#: how many motions are added for the part of a merged blob that no candidate explains: the
#: tracker's own match of the blob, then its largest unexplained part tracked on its own
PEELS = 3
#: a part of a merged blob smaller than this share of it (or MIN_PART px) is not tracked alone
PART_SHARE = 0.08
MIN_PART = 40
#: a merged blob counts as explained when this share of its pixels is (the rest, typically
#: the part of the back object that the front one covers in b, takes the motion of the nearest
#: explained pixel)
COVER = 0.5
#: residual taken for a member without any match (or seen off-screen only)
_UNKNOWN = 0.25
#: a matched blob whose motion explains less than this share of it may hold another object
#: (``core.motion.PairMotion.partial``)
PARTIAL = 0.5
#: at most this many pixels of a group are evaluated per candidate motion (a regular subsample)
_SAMPLES = 20000


def moved_to(m: BlobMotion, xs: np.ndarray, ys: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Where the rigid motion m takes the points (xs, ys) (pixels): ``R (x - c) + c + t``."""
    c, s = math.cos(m.angle), math.sin(m.angle)
    cx, cy = m.centroid
    tx, ty = m.translation
    ux, uy = xs - cx, ys - cy
    return c * ux - s * uy + cx + tx, s * ux + c * uy + cy + ty


def invert(m: BlobMotion, label: int = 0) -> BlobMotion:
    """The inverse of a rigid motion (b -> a becomes a -> b), about the moved centroid."""
    cx, cy = m.centroid
    tx, ty = m.translation
    return BlobMotion(label, -m.angle, (-tx, -ty), (cx + tx, cy + ty), m.score, m.matched)


def carried(m: BlobMotion) -> BlobMotion:
    """Motion m (frame i-1 -> i) carried on to the next pair (i -> i+1) at constant velocity:
    the same turn and translation about the moved centroid."""
    cx, cy = m.centroid
    tx, ty = m.translation
    return replace(m, centroid=(cx + tx, cy + ty))


def mirrored(m: BlobMotion) -> BlobMotion:
    """Motion m (frame i -> i+1) mirrored to the other side (i -> i-1) at constant velocity."""
    return replace(m, angle=-m.angle, translation=(-m.translation[0], -m.translation[1]))


def distinct(m1: BlobMotion, m2: BlobMotion, blob: Blob) -> bool:
    """Whether two motions move blob's centroid more than 2 px apart or turn more than 2
    degrees apart (another object's, not the same one's seen twice)."""
    if abs(_wrap(m1.angle - m2.angle)) > math.radians(2.0):
        return True
    a, b = about(m1, blob), about(m2, blob)
    return math.hypot(a.translation[0] - b.translation[0],
                      a.translation[1] - b.translation[1]) > 2.0


def scaled(m: BlobMotion, s: float) -> BlobMotion:
    """Motion m over s times its interval at the same velocity (turn and translation times s,
    about the same centroid)."""
    return replace(m, angle=m.angle * s, translation=(m.translation[0] * s, m.translation[1] * s))


def carry(pairs: Dict[Tuple[int, int], Sequence[BlobMotion]], i: int, j: int
          ) -> List[BlobMotion]:
    """Candidate motions for the pair i -> j from the rigid motions of frame i's pairs to the
    other side (``pairs[(i, k)]``: motions i -> k, ``core.motion.PairMotion.rigid``, with k on
    the other side of i from j), mirrored at constant velocity and timed to j - i frames. Only
    frame i's own pairs count, so that frame i's analysis depends on the frames it reads and
    not on which frames were analysed before it."""
    d = j - i
    out: List[BlobMotion] = []
    for (a, k), ms in pairs.items():
        if a == i and (k - i) * d < 0:
            out += [scaled(mirrored(m), d / (i - k)) for m in ms]
    return out


def news(motions: Sequence[BlobMotion], known: Sequence[BlobMotion]) -> List[BlobMotion]:
    """The motions of ``motions`` that none of ``known`` matches (the same turn within half a
    degree, the same move of the centroid within half a pixel)."""
    out = []
    for m in motions:
        here = Blob(0, 1, m.centroid, 0.0, (0, 0, 1, 1))
        if not any(_same(m, k, here) for k in known):
            out.append(m)
    return out


def about(m: BlobMotion, blob: Blob) -> BlobMotion:
    """The same rigid motion expressed about ``blob``'s centroid, for that blob."""
    cx, cy = blob.centroid
    nx, ny = moved_to(m, np.float64(cx), np.float64(cy))
    return replace(m, label=blob.label, centroid=(cx, cy),
                   translation=(float(nx - cx), float(ny - cy)))


def _sample(img: np.ndarray, mx: np.ndarray, my: np.ndarray) -> np.ndarray:
    """Bilinear samples of img at (mx, my) (float32 arrays of any shape; edges replicated).
    cv2.remap takes maps under 32767 px a side: a long list of points is folded into rows."""
    if mx.ndim == 2 and max(mx.shape) < 32767:
        return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    n = mx.size
    cols = 1024
    rows = -(-n // cols)
    fx = np.zeros(rows * cols, np.float32)
    fy = np.zeros(rows * cols, np.float32)
    fx[:n], fy[:n] = mx.ravel(), my.ravel()
    out = cv2.remap(img, fx.reshape(rows, cols), fy.reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n].reshape(mx.shape)


def _sample_b(gray_b: np.ndarray, mask_b: np.ndarray, mx: np.ndarray, my: np.ndarray
              ) -> Tuple[np.ndarray, np.ndarray]:
    """Bilinear samples of frame b's gray and of its mask (0..1) at (mx, my) (float32), edges
    replicated; only the box of b the points reach is read (a blob's, not the frame)."""
    h, w = mask_b.shape
    if mx.size == 0:
        return np.zeros(mx.shape, np.float32), np.zeros(mx.shape, np.float32)
    x0 = min(max(int(math.floor(float(mx.min()))) - 1, 0), w - 1)
    y0 = min(max(int(math.floor(float(my.min()))) - 1, 0), h - 1)
    x1 = min(max(int(math.ceil(float(mx.max()))) + 2, x0 + 1), w)
    y1 = min(max(int(math.ceil(float(my.max()))) + 2, y0 + 1), h)
    box = (slice(y0, y1), slice(x0, x1))
    # shifting by whole pixels is exact in float32: the samples are those of the whole frame
    sx, sy = mx - np.float32(x0), my - np.float32(y0)
    return (_sample(np.ascontiguousarray(gray_b[box]), sx, sy),
            _sample(mask_b[box].astype(np.float32), sx, sy))


def residual(gray_a: np.ndarray, gray_b: np.ndarray, mask_b: np.ndarray, m: BlobMotion,
             xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Per-point residual of motion m at the points (xs, ys) of frame a (float arrays, any
    shape): ``|a(x) - b(T x)|`` (display gray), plus OFF_MASK where T x lands off b's moving
    mask, NaN where it lands off-screen. Bilinear in b."""
    return _residual_from(_Moved(gray_a, gray_b, mask_b, m, xs, ys))


class _Moved:
    """Frame a at the points (xs, ys) and frame b where motion m takes them: what
    :func:`residual` and :func:`zero_mean_residual` are made of (sampled once for both).
    va: a's gray at the nearest pixels; vb, on: b's gray and mask (0..1), bilinear; off: the
    points m takes off-screen."""

    def __init__(self, gray_a: np.ndarray, gray_b: np.ndarray, mask_b: np.ndarray,
                 m: BlobMotion, xs: np.ndarray, ys: np.ndarray):
        h, w = mask_b.shape
        mx, my = moved_to(m, xs.astype(np.float64), ys.astype(np.float64))
        mx, my = mx.astype(np.float32), my.astype(np.float32)
        self.va = gray_a[np.clip(np.rint(ys).astype(np.int64), 0, h - 1),
                         np.clip(np.rint(xs).astype(np.int64), 0, w - 1)]
        self.vb, self.on = _sample_b(gray_b, mask_b, mx, my)
        self.off = (mx < -0.5) | (mx > w - 0.5) | (my < -0.5) | (my > h - 0.5)


def _residual_from(s: _Moved) -> np.ndarray:
    r = (np.abs(s.va - s.vb) + np.where(s.on >= 0.5, 0.0, OFF_MASK)).astype(np.float32)
    r[s.off] = np.nan
    return r


def local_residual(r: np.ndarray, support: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean of the residual image r over a window x window neighbourhood, counting only pixels
    of ``support`` (bool) where r is known (not NaN); NaN where none is."""
    known = support & np.isfinite(r)
    wgt = known.astype(np.float32)
    val = np.where(known, r, 0.0).astype(np.float32)
    k = (window, window)
    num = cv2.boxFilter(val, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(wgt, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0.5, num / np.maximum(den, 1e-6), np.nan).astype(np.float32)


def zero_mean_residual(gray_a: np.ndarray, gray_b: np.ndarray, mask_b: np.ndarray,
                       m: BlobMotion, xs: np.ndarray, ys: np.ndarray, support: np.ndarray,
                       window: int = WINDOW) -> np.ndarray:
    """Local residual of motion m over a window x window neighbourhood with each image's local
    mean taken out: ``mean |(a - mean a) - (b(T x) - mean b(T x))|`` plus the share landing off
    b's mask times OFF_MASK, so that a change of shading as an object turns under a light (an
    offset of the gray) does not count. xs, ys: (h, w) pixel coordinates of a box of frame a;
    support: bool (h, w), the pixels that count; NaN where none is known."""
    return _zero_mean_from(_Moved(gray_a, gray_b, mask_b, m, xs, ys), support, window)


def _zero_mean_from(s: _Moved, support: np.ndarray, window: int = WINDOW) -> np.ndarray:
    va, vb = s.va, s.vb
    off = (s.on < 0.5).astype(np.float32)
    known = support & ~s.off
    k = (window, window)

    def box(v: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(np.where(known, v, 0.0).astype(np.float32), -1, k, normalize=False,
                             borderType=cv2.BORDER_CONSTANT)
    n = box(np.ones_like(va))
    nz = np.maximum(n, 1e-6)
    d = va - vb
    md = box(d) / nz                      # mean of a - b = mean a - mean b
    # mean |(a - b) - mean(a - b)| is approximated by the window's mean of |d - md| at the
    # window's centre mean: exact enough for a threshold (md varies slowly)
    r = box(np.abs(d - md)) / nz + OFF_MASK * box(off) / nz
    return np.where(n > 0.5, r, np.nan).astype(np.float32)


def local_contrast(gray: np.ndarray, support: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean absolute deviation of gray from its local mean over a window x window
    neighbourhood, counting only pixels of ``support`` (bool)."""
    mean = local_residual(np.where(support, gray, np.nan).astype(np.float32), support, window)
    dev = np.abs(gray - np.where(np.isfinite(mean), mean, gray)).astype(np.float32)
    out = local_residual(dev, support, window)
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)


def _core(labels: np.ndarray, blob: Blob) -> Tuple[np.ndarray, np.ndarray]:
    """(ys, xs) of the blob's pixels without its one-pixel anti-aliased rim (all of them for a
    blob thinner than that)."""
    x, y, w, h = blob.bbox
    sel = (labels[y:y + h, x:x + w] == blob.label).astype(np.uint8)
    core = cv2.erode(sel, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                     borderValue=1)
    if core.sum() < 0.3 * sel.sum():
        core = sel
    ys, xs = np.nonzero(core)
    return ys + y, xs + x


def _mean_residual(gray_a, gray_b, mask_b, m: BlobMotion, ys, xs) -> float:
    """Mean residual of m over the points (NaN: none on screen)."""
    r = residual(gray_a, gray_b, mask_b, m, xs.astype(np.float64), ys.astype(np.float64))
    r = r[np.isfinite(r)]
    return float(r.mean()) if r.size else float("nan")


def _groups(blobs: Sequence[Blob]) -> List[List[int]]:
    """Indices of blobs whose bounding boxes, grown by the gap, touch (union-find); only groups
    of two or more."""
    n = len(blobs)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for i in range(n):
        xi, yi, wi, hi = blobs[i].bbox
        for j in range(i + 1, n):
            xj, yj, wj, hj = blobs[j].bbox
            gap = max(GAP_MIN, GAP_SHARE * max(min(wi, hi), min(wj, hj)))
            if (xi - gap <= xj + wj and xj - gap <= xi + wi
                    and yi - gap <= yj + hj and yj - gap <= yi + hi):
                parent[find(i)] = find(j)
    out: Dict[int, List[int]] = {}
    for i in range(n):
        out.setdefault(find(i), []).append(i)
    return [g for g in out.values() if len(g) > 1]


def _same(m1: BlobMotion, m2: BlobMotion, blob: Blob) -> bool:
    """Whether two motions move blob's centroid within 0.5 px and turn within 0.5 degree."""
    if abs(_wrap(m1.angle - m2.angle)) > math.radians(0.5):
        return False
    a, b = about(m1, blob), about(m2, blob)
    return math.hypot(a.translation[0] - b.translation[0],
                      a.translation[1] - b.translation[1]) <= 0.5


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def group_motions(gray_a: np.ndarray, labels_a: np.ndarray, blobs_a: Sequence[Blob],
                  gray_b: np.ndarray, mask_b: np.ndarray, motions: Sequence[BlobMotion]
                  ) -> List[BlobMotion]:
    """One rigid motion for blobs of a that move as one. Blobs near one another (bounding boxes
    within GAP_SHARE of a side) form a group; each matched member's motion is tried on every
    member, and a member takes it where its mean residual there is no worse than under the
    member's own motion (by JOINT_SLACK at most). The candidate that the most of the group's
    area takes (then: the least residual, the smaller turn) is the object's motion; the members
    taking it become matched (score = the best member's). Returns the motions in the order
    given (the same objects where nothing changed).

    gray_a, gray_b: display gray (H, W) float32 of the two frames; labels_a, blobs_a: frame a's
    blobs; mask_b: frame b's moving mask; motions: :func:`core.track.track_blobs` of them."""
    out = list(motions)
    if len(blobs_a) < 2:
        return out
    by_label = {m.label: k for k, m in enumerate(out)}
    for group in _groups(blobs_a):
        members = [blobs_a[i] for i in group if blobs_a[i].label in by_label]
        mine = [out[by_label[b.label]] for b in members]
        cands: List[BlobMotion] = []
        for m, b in zip(mine, members):
            if m.matched and not any(_same(m, c, b) for c in cands):
                cands.append(m)
        if not cands or (len(cands) == 1 and all(m.matched for m in mine)):
            continue  # nothing to share: every member already moves alike
        pts = []
        for b in members:
            ys, xs = _core(labels_a, b)
            step = max(1, int(math.ceil(len(ys) * len(members) / _SAMPLES)))
            pts.append((ys[::step], xs[::step], float(b.area)))
        own = []
        for (ys, xs, _), m in zip(pts, mine):
            own.append(_mean_residual(gray_a, gray_b, mask_b, m, ys, xs)
                       if m.score > -1 else np.nan)
        weights = np.array([p[2] for p in pts])
        own_a = np.array([_UNKNOWN if not np.isfinite(v) else v for v in own])
        best = None
        for c in cands:
            res = np.array([_mean_residual(gray_a, gray_b, mask_b, about(c, b), ys, xs)
                            for (ys, xs, _), b in zip(pts, members)])
            res = np.where(np.isfinite(res), res, own_a)
            takes = res <= own_a + JOINT_SLACK
            area = float(weights[takes].sum())
            mean = float((weights * res)[takes].sum() / max(area, 1.0))
            key = (-area, mean, abs(c.angle))
            if best is None or key < best[0]:
                best = (key, c, takes)
        _, c, takes = best
        score = max(m.score for m in mine if m.matched)
        for b, m, t in zip(members, mine, takes):
            if not t or (m.matched and _same(m, c, b)):
                continue
            out[by_label[b.label]] = replace(about(c, b), score=score, matched=True)
    return out


def explained_share(gray_a: np.ndarray, labels_a: np.ndarray, blob: Blob, gray_b: np.ndarray,
                    mask_b: np.ndarray, m: BlobMotion) -> float:
    """Share of the blob's pixels (with a known residual) that motion m explains (local
    residual at most EXPLAINED times the local contrast or FLOOR_MAX: a cheap test of whether a
    matched blob may hold another object, lenient with rendering noise and shading)."""
    x0, y0, bw, bh = blob.bbox
    sel = labels_a[y0:y0 + bh, x0:x0 + bw] == blob.label
    ys, xs = np.mgrid[y0:y0 + bh, x0:x0 + bw].astype(np.float64)
    tol = np.maximum(EXPLAINED * local_contrast(gray_a[y0:y0 + bh, x0:x0 + bw], sel),
                     FLOOR_MAX)
    loc = zero_mean_residual(gray_a, gray_b, mask_b, m, xs, ys, sel)
    known = sel & np.isfinite(loc)
    if not known.any():
        return 1.0
    good = (np.nan_to_num(loc, nan=np.inf) <= tol).astype(np.uint8)
    good = cv2.dilate(good, np.ones((WINDOW, WINDOW), np.uint8)).astype(bool)
    return float((good & known).sum()) / float(known.sum())


def fit_merged(gray_a: np.ndarray, labels_a: np.ndarray, blob: Blob, gray_b: np.ndarray,
               mask_b: np.ndarray, blobs_b: Sequence[Blob], candidates: Sequence[BlobMotion],
               own: Optional[BlobMotion] = None, peels: int = PEELS, split: bool = False,
               reach: Optional[float] = None, target: Optional[Target] = None,
               memo: Optional[Dict[bytes, BlobMotion]] = None
               ) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray, List[BlobMotion]]]:
    """Several rigid motions for one blob of a (two objects merged into one silhouette).

    candidates: the trusted rigid motions a -> b (the objects' motions from the frames where
    they were blobs of their own, b's blobs tracked into a and inverted). Each pixel of the blob
    takes the candidate of least local residual. What none explains (local residual over
    EXPLAINED times the local contrast) is fitted with ``own`` (the tracker's best match of the
    whole blob, usually one object's motion), then by tracking its largest part on its own as a
    template (up to PEELS times). Where a trusted candidate explains a pixel, the others do not
    take it (a periodic or flat texture matches several motions). Candidates that explain no
    part worth keeping (under PART_SHARE of the blob) are dropped; pixels still unexplained
    (covered in b, or off-screen there) take the motion of the nearest explained pixel.
    peels: how many motions may be added for the unexplained part (PEELS); split: only a fit
    of two motions or more, one of them a given candidate, counts (objects merged: not one
    non-rigid body that a blob's own pieces explain). reach: how far (pixels, in x and y) a
    part tracked on its own may move (:func:`core.coherence.blob_radius`; None: anywhere);
    target: frame b prepared for the tracker (:class:`core.track.Target`), if at hand.
    memo: a dict the caller keeps for these two frames: the parts tracked on their own are
    remembered there by their pixels (fits of the same blob with other candidates often leave
    the same part unexplained), and each candidate's residuals over the blob (up to
    MEMO_BYTES of them).

    Returns None when under COVER of the blob's pixels is explained; else (choice, explained,
    field, motions) over the blob's bounding box: choice int (h, w) the index into motions of
    each pixel's motion (-1 off the blob), explained bool (h, w) where that motion explains
    the pixel (elsewhere it is the nearest explained pixel's), field float32 (h, w, 2) the
    displacement (position in b minus position in a, pixels); motions the candidates used."""
    x0, y0, bw, bh = blob.bbox
    sel = labels_a[y0:y0 + bh, x0:x0 + bw] == blob.label
    area = int(sel.sum())
    if area == 0:
        return None
    ys, xs = np.mgrid[y0:y0 + bh, x0:x0 + bw].astype(np.float64)
    cands: List[BlobMotion] = []
    zres: List[np.ndarray] = []    # per candidate: its zero-mean local residual
    close: List[np.ndarray] = []   # per candidate: its residual over a 3 x 3 window
    contrast = EXPLAINED * local_contrast(gray_a[y0:y0 + bh, x0:x0 + bw], sel)
    grow = np.ones((WINDOW, WINDOW), np.uint8)

    def plausible(c: Optional[BlobMotion]) -> bool:
        # a half-turn between two frames is taken only from a convincing match (the tracker's
        # rule): a checker or a card looks alike turned by 180 degrees
        return (c is not None and c.score > -1 and abs(_wrap(c.angle)) <= 0.5 * math.pi
                and not any(_same(c, d, blob) for d in cands))

    def add(c: BlobMotion) -> None:
        # a pixel is explained when some window holding it is (so that the windows straddling
        # two objects do not leave their common edge unexplained); between the motions that
        # explain it, the residual over its 3 x 3 neighbourhood decides
        key = ("residuals", blob.label, blob.bbox, c.angle, c.centroid, c.translation)
        got = None if memo is None else memo.get(key)
        if got is None:
            moved = _Moved(gray_a, gray_b, mask_b, c, xs, ys)
            r = _residual_from(moved)
            got = (np.nan_to_num(_zero_mean_from(moved, sel), nan=np.inf),
                   np.nan_to_num(local_residual(r, sel, 3), nan=np.inf))
            if memo is not None:
                _remember(memo, key, got)
        cands.append(c)
        zres.append(got[0])
        close.append(got[1])
    for c in candidates:
        if plausible(c):
            add(c)
    trusted = len(cands)
    least_part = max(MIN_PART, PART_SHARE * area)

    def choose(rows: List[int]) -> Tuple[np.ndarray, np.ndarray]:
        """(index into rows, explained) per pixel; where a trusted row explains a pixel, the
        others do not take it."""
        z = np.stack([zres[k] for k in rows])
        # the noise floor: the footage's own (rendering noise, shading), from what the best
        # motions leave over the blob
        least = z.min(axis=0)[sel]
        least = least[np.isfinite(least)]
        floor = float(np.clip(FLOOR_K * np.median(least), EXPLAINED_FLOOR, FLOOR_MAX)
                      ) if least.size else EXPLAINED_FLOOR
        tol = np.maximum(contrast, floor)
        exp = np.stack([sel & cv2.dilate((v <= tol).astype(np.uint8), grow).astype(bool)
                        for v in z])
        first = [n for n, k in enumerate(rows) if k < trusted]
        if first and len(first) < len(rows):
            sure = exp[first].any(axis=0)
            for n, k in enumerate(rows):
                if k >= trusted:
                    exp[n] &= ~sure
        cost = np.where(exp, np.stack([close[k] for k in rows]), np.inf)
        return np.argmin(cost, axis=0), exp.any(axis=0)

    for peel in range(peels + 1):
        explained = choose(list(range(len(cands))))[1] if cands else np.zeros_like(sel)
        left = sel & ~explained
        if int(left.sum()) < least_part or peel == peels:
            break
        if peel == 0 and plausible(own):
            add(own)
            continue
        part = _largest_part(left, least_part)
        if part is None:
            break
        # the part as a blob of its own (found in the blob's box, placed in the frame)
        sub, pblobs = find_blobs(part)
        pb = max(pblobs, key=lambda b: b.area)
        own_part = sub == pb.label
        pb = replace(pb, centroid=(pb.centroid[0] + x0, pb.centroid[1] + y0),
                     bbox=(pb.bbox[0] + x0, pb.bbox[1] + y0) + tuple(pb.bbox[2:]))
        key = hashlib.blake2b(np.packbits(own_part).tobytes()
                              + repr((blob.bbox, pb.bbox, reach)).encode(),
                              digest_size=16).digest()
        m = None if memo is None else memo.get(("part", key))
        if m is None:
            plabels = np.zeros(labels_a.shape, np.int32)
            plabels[y0:y0 + bh, x0:x0 + bw] = np.where(own_part, pb.label, 0)
            m = track_blobs(gray_a, plabels, [pb], gray_b, mask_b, blobs_b, min_score=0.0,
                            reach=None if reach is None else {pb.label: reach},
                            target=target)[0]
            if memo is not None:
                memo[("part", key)] = m
        if not plausible(m):
            break
        add(m)
    if not cands:
        return None
    rows = list(range(len(cands)))
    ch, ok = choose(rows)
    ok &= sel
    # drop the candidates that explain no part worth keeping, and choose again without them
    counts = np.bincount(ch[ok], minlength=len(rows))
    keep = [k for k in rows if counts[k] >= min(least_part, 0.5 * ok.sum())]
    if not keep:
        return None
    if len(keep) < len(rows):
        rows = keep
        ch, ok = choose(rows)
        ok &= sel
    if float(ok.sum()) < COVER * area:
        return None
    if split and (len(rows) < 2 or not any(k < trusted for k in rows)):
        return None   # not two objects: one, non-rigid (a rolling ball is explained piecewise)
    # the rest (covered in b, or off-screen there) takes the motion of the nearest explained pixel
    rest = sel & ~ok
    if rest.any():
        _, near = cv2.distanceTransformWithLabels((~ok).astype(np.uint8), cv2.DIST_L2, 5,
                                                  labelType=cv2.DIST_LABEL_PIXEL)
        oy, ox = np.nonzero(ok)
        idx = near[rest] - 1
        ch[rest] = ch[oy[idx], ox[idx]]
    used = [cands[k] for k in rows]
    choice = np.where(sel, ch, -1)
    field = np.zeros(sel.shape + (2,), np.float32)
    for k, c in enumerate(used):
        on = choice == k
        if on.any():
            mx, my = moved_to(c, xs[on], ys[on])
            field[on, 0] = mx - xs[on]
            field[on, 1] = my - ys[on]
    return choice, ok, field, used


#: at most this many bytes of candidate residuals are remembered per pair of frames
#: (``fit_merged(..., memo=)``), the oldest dropped first
MEMO_BYTES = 48 << 20


def _remember(memo: dict, key: tuple, arrays: Tuple[np.ndarray, ...]) -> None:
    """Keep ``arrays`` under ``key``, within MEMO_BYTES of arrays in ``memo`` (the oldest
    entries holding arrays dropped first)."""
    memo[key] = arrays
    used = memo.get("bytes", 0) + sum(a.nbytes for a in arrays)
    for old in [k for k in memo if isinstance(memo[k], tuple) and k != key]:
        if used <= MEMO_BYTES:
            break
        used -= sum(a.nbytes for a in memo.pop(old))
    memo["bytes"] = used


def _largest_part(left: np.ndarray, least: float) -> Optional[np.ndarray]:
    """The largest 8-connected part of ``left`` (bool) after a 3x3 opening, None if it has
    fewer than ``least`` pixels."""
    opened = cv2.morphologyEx(left.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    if n <= 1:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[k, cv2.CC_STAT_AREA] < least:
        return None
    return lab == k
