"""Stage 5: smear each moving pixel's colour along its locus over the virtual shutter (eq. 5).

Brostow & Essa, sec. 3. Every moving pixel p (``mask`` True, not in ``fg_mask``) with colour c
(linear light, premultiplied alpha when C = 4) is deposited along its locus L(u), u = t / tau in
frames, over the open shutter u in [-u_max, +u_max], u_max = s / (2 tau):

* after-half, u in [0, u_max], along the forward locus; before-half, u in [-u_max, 0], along the
  backward one;
* ``interp='linear'``: L(u) = p + u F(p) for u > 0 and p + |u| B(p) for u < 0;
  ``interp='curved'``: the quadratic through p + B (u = -1), p (u = 0) and p + F (u = 1),
  L(u) = p + u (F - B) / 2 + u^2 (F + B) / 2, so that a rotating pixel follows its arc;
* each pixel receives the source's colour in proportion to the time the source spends over it
  (eq. 5), with bilinear footprints (the splat is the exact transpose of a bilinear warp, so a
  pure translation renders as the time-average of the bilinearly shifted image). Two samplers:
  - straight loci (linear, or curved ones within ``STRAIGHT_TOL`` px of their chord) within
    atan(``COLUMN_MAX_SLOPE``) of an axis: one sample per pixel column (row) crossed, weighted
    by the exact integral of the tent over the path along that major axis (closed form), split
    linearly across the minor axis; 2 taps per pixel of path instead of 4;
  - the others (curved, near-diagonal): uniform time samples (midpoint rule) about
    ``SAMPLE_SPACING`` px of path apart, the count following each pixel's own path length, each
    splatted with 4 bilinear taps;
  both accumulate through ``np.bincount`` over flat indices (moments of the fractional offsets),
  in chunks of ``CHUNK_SAMPLES`` samples over :class:`Sampling` ``threads``, into a colour and an
  occupancy accumulator;
* each half deposits a total weight of 1 per source (times the comet weighting below); the two
  halves are averaged; where the averaged occupancy exceeds 1 the colour is divided by it
  (overlapping deposits normalised) and the occupancy set to 1; the exposure left over is filled
  from the static image: ``out = colour + (1 - occupancy) * fill``;
* comet weighting: the weight of the instant u is ``1 + comet * u / u_max`` (comet in [-1, 1]):
  > 0 brightens the end of the motion (the head), < 0 its start (the tail); the weight averages
  to 1 over the exposure, so the energy deposited is unchanged;
* samples landing off-screen are dropped; nothing is deposited onto ``fg_mask``, whose pixels
  are the frame's.

A frame whose mask is empty returns ``fill`` unchanged, bit for bit.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Dict, Iterator, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .cache import FrameMotion
from .errors import LocusError

if TYPE_CHECKING:
    from .rolling import RollingPart

#: Target path length (pixels) between two consecutive time samples of one source pixel.
SAMPLE_SPACING = 1.0
#: Upper bound on the samples one source pixel may use per half (guards absurd fields).
MAX_SAMPLES_PER_HALF = 4096
#: Samples per chunk: small enough for a chunk's arrays (about 70 bytes per sample) and its
#: window of the accumulators to stay in the L2 cache.
CHUNK_SAMPLES = 65_536
#: A curved locus that departs from its chord by less than this (pixels, u_max^2 |F + B| / 2)
#: over a half is rendered as straight.
STRAIGHT_TOL = 0.05
#: Column/row splatting is used for straight loci within atan(COLUMN_MAX_SLOPE) of an axis
#: (its one tap pair per column is least exact on the diagonals); steeper ones are time-sampled.
COLUMN_MAX_SLOPE = 0.5



@dataclass(frozen=True)
class Sampling:
    """How the splat samples the loci (the result agrees to the sampling error whatever these).

    linear_columns: straight loci are splatted one sample per pixel column/row crossed (exact
        along the major axis, linear across it); False samples them in time like the curved
        ones (bilinear taps).
    threads: worker threads. 1 by default: np.add.at (most of the time) holds the GIL in numpy
        1.26, and on the 2-core benchmark machine 2 threads measured no faster (slower at 540p).
    chunk_samples: samples per chunk (see :data:`CHUNK_SAMPLES`).
    """

    linear_columns: bool = True
    threads: int = 1
    chunk_samples: int = CHUNK_SAMPLES


#: the sampling every caller uses unless it says otherwise
DEFAULT_SAMPLING = Sampling()


@dataclass(frozen=True)
class Exposure:
    """The virtual shutter of one smear.

    shutter_frames: s / tau (> 0). The before-half integrates u in [-s/2tau, 0] along the
        backward locus, the after-half u in [0, s/2tau] along the forward one.
    interp: 'linear' or 'curved'.
    comet: -1..1 weighting bias over the exposure.
    window: (u0, u1) frames, an exposure not centred on the frame instead of the shutter
        (:func:`smear_window_accumulate`; comet must be 0): a frame at another time.
    """

    shutter_frames: float
    interp: str = "linear"
    comet: float = 0.0
    window: Optional[Tuple[float, float]] = None

INTERPOLATIONS = ("linear", "curved")
#: Accumulation type of the deposits. float32 keeps ~7 significant digits per pixel sum
#: (enough for 16-bit output) at half the memory traffic of float64 (the splat is bandwidth-
#: bound); the weights and colours are float32 already.
ACC_DTYPE = np.float32
#: Grids smaller than this have flat indices exact in float32 (else they are built in float64).
_F32_EXACT_INDEX = 2 ** 24


# --------------------------------------------------------------------------------------------
# Locus


def locus_points(p: np.ndarray, forward: Optional[np.ndarray], backward: Optional[np.ndarray],
                 u, interp: str = "linear") -> np.ndarray:
    """Positions L(u) (pixels, x right / y down) of pixels p at frame times u.

    p, forward, backward: arrays (..., 2) broadcastable together; forward / backward may be None
    (mirrored from the other one). u: scalar or array broadcastable to p[..., 0], in frames
    (u > 0 towards frame i+1, u < 0 towards i-1). Returns float64 (..., 2).
    """
    forward, backward = _mirror(forward, backward)
    p = np.asarray(p, dtype=np.float64)
    f = np.asarray(forward, dtype=np.float64)
    b = np.asarray(backward, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)[..., None]
    if interp == "linear":
        return p + np.where(u >= 0.0, u * f, -u * b)
    if interp == "curved":
        return p + u * (f - b) * 0.5 + u * u * (f + b) * 0.5
    raise LocusError(f"smear: interp must be one of {', '.join(INTERPOLATIONS)}, got {interp!r}")


def _mirror(forward, backward):
    if forward is None and backward is None:
        raise LocusError("smear: need a forward or a backward motion field, got neither")
    if backward is None:
        backward = -np.asarray(forward)
    if forward is None:
        forward = -np.asarray(backward)
    return forward, backward


def half_coefficients(f: np.ndarray, b: np.ndarray, interp: str
                      ) -> Tuple[Tuple[np.ndarray, Optional[np.ndarray]],
                                 Tuple[np.ndarray, Optional[np.ndarray]]]:
    """Each half's locus as L = p + t E1 + t^2 E2 with t = |u| in [0, u_max].

    Returns ((E1, E2) after-half, (E1, E2) before-half); E2 is None for the linear locus.
    """
    if interp == "linear":
        return (f, None), (b, None)
    e1 = (f - b) * np.float32(0.5)
    e2 = (f + b) * np.float32(0.5)
    return (e1, e2), (-e1, e2)


def sample_counts(length: np.ndarray, spacing: Optional[float] = None) -> np.ndarray:
    """Samples per half for paths of ``length`` pixels: ceil(length / spacing), at least 1
    (spacing defaults to :data:`SAMPLE_SPACING`).

    Above 16 the count is rounded up onto 8 steps per octave (at most 12.5 % more samples than
    needed) so that pixels group into few distinct counts. Returns int64.
    """
    spacing = SAMPLE_SPACING if spacing is None else float(spacing)
    k = np.ceil(np.asarray(length, dtype=np.float64) / spacing)
    k = np.clip(np.nan_to_num(k, nan=1.0), 1, MAX_SAMPLES_PER_HALF).astype(np.int64)
    big = k > 16
    if big.any():
        kb = k[big]
        step = np.left_shift(1, np.floor(np.log2(kb)).astype(np.int64) - 3)
        k[big] = -(-kb // step) * step
    return np.minimum(k, MAX_SAMPLES_PER_HALF)


# --------------------------------------------------------------------------------------------
# Splatting


class _Grid:
    """Deposit grid: image columns gx0..gx1 and rows gy0..gy1 (may reach the -1 / W+1 pad ring).

    clip: (x_lo, x_hi, y_lo, y_hi) in grid coordinates to clamp sample positions to (anything
    clamped lands in, and is dropped with, the pad ring), or None when no locus leaves it.
    """

    def __init__(self, gx0: int, gx1: int, gy0: int, gy1: int, clip) -> None:
        self.gx0, self.gy0 = gx0, gy0
        self.w = gx1 - gx0 + 1
        self.h = gy1 - gy0 + 1
        self.size = self.w * self.h
        self.clip = clip


def _groups(k: np.ndarray) -> Iterator[Tuple[int, np.ndarray]]:
    """(K, indices of the virtual sources with that count), fewest samples first."""
    order = np.argsort(k, kind="stable")
    ks = k[order]
    cuts = np.flatnonzero(np.diff(ks)) + 1
    starts = np.concatenate(([0], cuts))
    ends = np.concatenate((cuts, [ks.size]))
    for s, e in zip(starts, ends):
        yield int(ks[s]), order[s:e]


def _chunks(k: np.ndarray, limit: int, index: Optional[np.ndarray] = None
            ) -> List[List[Tuple[int, np.ndarray]]]:
    """Split the virtual sources (``index[i]`` has ``k[i]`` samples; index defaults to
    arange) into chunks of whole sample-count groups (or slices of one), each of at most
    ``limit`` samples."""
    chunks: List[List[Tuple[int, np.ndarray]]] = []
    cur: List[Tuple[int, np.ndarray]] = []
    cur_n = 0
    for kk, members in _groups(k):
        if index is not None:
            members = index[members]
        step = max(1, limit // kk)
        for s in range(0, members.size, step):
            part = members[s:s + step]
            if cur and cur_n + part.size * kk > limit:
                chunks.append(cur)
                cur, cur_n = [], 0
            cur.append((kk, part))
            cur_n += part.size * kk
    if cur:
        chunks.append(cur)
    return chunks


def _deposit(px: np.ndarray, py: np.ndarray, e1: np.ndarray, e2: Optional[np.ndarray],
             sgn: np.ndarray, values: np.ndarray, u_max: float, comet: float,
             width: int, height: int, columns: bool = True,
             sampling: Sampling = DEFAULT_SAMPLING) -> Tuple[np.ndarray, _Grid]:
    """Splat all virtual sources (one per source pixel and half) into the deposit grid.

    px, py: (M,) float32 source positions; e1, e2: (M, 2) locus coefficients (e2 may be None);
    sgn: (M,) +1 after-half / -1 before-half (for the comet weight); values: (M, C) colours.
    Each virtual source deposits a total weight of mean(w(u)) / 2 over its half, so that the
    sum of the two halves is their average.
    columns: allow the column/row splat of straight loci (it needs sources on pixel centres;
    off-centre sources are always time-sampled).
    Returns (acc (C + 1, grid.h, grid.w) ACC_DTYPE with occupancy last, grid).
    """
    c = values.shape[1]
    # bounding box of every locus (t in [0, u_max], t^2 in [0, u_max^2])
    ext1 = e1 * np.float32(u_max)
    lo = np.minimum(ext1, 0.0)
    hi = np.maximum(ext1, 0.0)
    if e2 is not None:
        ext2 = e2 * np.float32(u_max * u_max)
        lo += np.minimum(ext2, 0.0)
        hi += np.maximum(ext2, 0.0)
    xmin = float(np.min(px + lo[:, 0])); xmax = float(np.max(px + hi[:, 0]))
    ymin = float(np.min(py + lo[:, 1])); ymax = float(np.max(py + hi[:, 1]))
    del lo, hi
    # positions will be clamped to [-1, W] x [-1, H] (the pad ring), when needed at all
    need_clip = xmin < -1.0 or ymin < -1.0 or xmax > width or ymax > height
    gx0 = max(math.floor(max(xmin, -1.0)) - 1, -1)
    gy0 = max(math.floor(max(ymin, -1.0)) - 1, -1)
    gx1 = min(math.floor(min(xmax, float(width))) + 2, width + 1)
    gy1 = min(math.floor(min(ymax, float(height))) + 2, height + 1)
    clip = (-1.0 - gx0, float(width - gx0), -1.0 - gy0, float(height - gy0)) if need_clip \
        else None
    grid = _Grid(gx0, gx1, gy0, gy1, clip)
    # sources in grid coordinates (exact: integers well below 2**24)
    gpx = px - np.float32(gx0)
    gpy = py - np.float32(gy0)

    # straight loci (linear, or curved ones bending by less than STRAIGHT_TOL px): one sample
    # per pixel column (row) crossed, exact along the major axis; the others: time samples
    d = e1 * np.float32(u_max)
    if e2 is None:
        straight = np.ones(e1.shape[0], bool)
    else:
        bend = e2 * np.float32(u_max * u_max)
        straight = np.hypot(bend[:, 0], bend[:, 1]) <= STRAIGHT_TOL
        d = d + bend  # the chord p -> L(u_max)
        del bend
    if not sampling.linear_columns or not columns:
        straight[:] = False
    todo = []
    geo = None
    sel = np.flatnonzero(straight)
    if sel.size:
        ad = np.abs(d[sel])
        xmajor = ad[:, 0] >= ad[:, 1]
        steep = np.minimum(ad[:, 0], ad[:, 1]) > COLUMN_MAX_SLOPE * np.maximum(ad[:, 0],
                                                                               ad[:, 1])
        steep |= np.maximum(ad[:, 0], ad[:, 1]) > MAX_SAMPLES_PER_HALF - 1  # absurd fields
        if steep.any():  # too diagonal for one tap pair per column: time samples instead
            straight[sel[steep]] = False
            sel, ad, xmajor = sel[~steep], ad[~steep], xmajor[~steep]
        length = np.zeros(e1.shape[0], np.float32)
        length[sel] = np.maximum(ad[:, 0], ad[:, 1])
        ncols = np.minimum(np.ceil(length[sel]), MAX_SAMPLES_PER_HALF).astype(np.int64) + 1
        for kind, part in (("x", xmajor), ("y", ~xmajor)):
            if part.any():
                todo += [(kind, ch)
                         for ch in _chunks(ncols[part], sampling.chunk_samples, sel[part])]
        geo = (d, length)
    sel = np.flatnonzero(~straight)
    if sel.size:
        # time samples: as many as the path length (upper bound of the arc) needs
        length = u_max * np.hypot(e1[sel, 0], e1[sel, 1]).astype(np.float64)
        if e2 is not None:
            length += u_max * u_max * np.hypot(e2[sel, 0], e2[sel, 1])
        todo += [("generic", ch)
                 for ch in _chunks(sample_counts(length), sampling.chunk_samples, sel)]
    workers = max(1, min(int(sampling.threads), len(todo)))

    def work(my_chunks) -> np.ndarray:
        acc = np.zeros((c + 1, grid.size), dtype=ACC_DTYPE)
        for kind, ch in my_chunks:
            if kind == "generic":
                _splat_chunk(ch, gpx, gpy, e1, e2, sgn, values, u_max, comet, grid, acc)
            else:
                _splat_columns(ch, kind == "x", gpx, gpy, geo[0], geo[1], sgn, values, comet,
                               grid, acc)
        return acc

    if workers == 1:
        acc = work(todo)
    else:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            parts = list(pool.map(work, [todo[i::workers] for i in range(workers)]))
        acc = parts[0]
        for p in parts[1:]:
            acc += p
    return acc.reshape(c + 1, grid.h, grid.w), grid


def _splat_chunk(chunk, gpx, gpy, e1, e2, sgn, values, u_max, comet, grid, acc) -> None:
    """Sample the loci of one chunk of groups and add their bilinear splats to ``acc``."""
    c = values.shape[1]
    n = sum(j.size * kk for kk, j in chunk)
    xs = np.empty(n, np.float32)
    ys = np.empty(n, np.float32)
    vals = np.empty((c + 1, n), ACC_DTYPE)  # weight * colour per channel, then weight
    o = 0
    for kk, j in chunk:
        t = ((np.arange(kk, dtype=np.float32) + np.float32(0.5)) * np.float32(u_max / kk))
        seg = slice(o, o + j.size * kk)
        shape = (j.size, kk)
        xv = xs[seg].reshape(shape)
        yv = ys[seg].reshape(shape)
        ej = e1[j]
        np.multiply(ej[:, 0:1], t, out=xv)
        np.multiply(ej[:, 1:2], t, out=yv)
        if e2 is not None:
            t2 = t * t
            ej = e2[j]
            xv += ej[:, 0:1] * t2
            yv += ej[:, 1:2] * t2
        xv += gpx[j, None]
        yv += gpy[j, None]
        wv = vals[c, seg].reshape(shape)
        if comet == 0.0:
            wv[...] = 0.5 / kk
        else:
            # w(u) = 1 + comet * u / u_max with u = sgn * t; halves averaged -> factor 1/2
            slope = (sgn[j] * np.float32(comet / u_max))[:, None]
            np.multiply(slope, t, out=wv)
            wv += 1.0
            wv *= 0.5 / kk
        vj = values[j]
        for ch in range(c):
            np.multiply(wv, vj[:, ch:ch + 1], out=vals[ch, seg].reshape(shape))
        o = seg.stop

    if grid.clip is not None:
        x_lo, x_hi, y_lo, y_hi = grid.clip
        np.clip(xs, x_lo, x_hi, out=xs)
        np.clip(ys, y_lo, y_hi, out=ys)
    x0 = np.floor(xs)
    y0 = np.floor(ys)
    xs -= x0  # xs, ys now hold the fractional offsets fx, fy
    ys -= y0
    if grid.size < _F32_EXACT_INDEX:  # flat index exact in float32
        y0 *= np.float32(grid.w)
        y0 += x0
        idx = y0.astype(np.intp)
    else:
        idx = (y0.astype(np.float64) * grid.w + x0).astype(np.intp)
    del x0, y0
    gw = grid.w
    # bilinear taps (1-fx)(1-fy), fx(1-fy), (1-fx)fy, fx fy on idx, idx+1, idx+w, idx+w+1,
    # added in place (np.add.at: faster than bincount + adding its window, measured)
    w11 = xs * ys
    w10 = xs - w11
    w01 = ys - w11
    w00 = np.float32(1.0) - xs
    w00 -= w01
    taps = [(idx, w00), (idx + 1, w10), (idx + gw, w01), (idx + (gw + 1), w11)]
    del xs, ys
    tmp = np.empty(n, ACC_DTYPE)
    for ch in range(c + 1):
        v = vals[ch]
        a = acc[ch]
        for where, wt in taps:
            np.multiply(v, wt, out=tmp)
            np.add.at(a, where, tmp)


def _tent_cdf_moment(z: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Integrals from -inf to z of tent(x) = max(0, 1 - |x|) and of x tent(x)."""
    z = np.clip(z, -1.0, 1.0)
    z2 = z * z
    neg = z < 0
    cdf = np.where(neg, 0.5 * (1.0 + z) ** 2, 1.0 - 0.5 * (1.0 - z) ** 2)
    mom = np.where(neg, z2 * (0.5 + z / 3.0), z2 * (0.5 - z / 3.0)) - 1.0 / 6.0
    return cdf, mom


def _splat_columns(chunk, xmajor: bool, gpx, gpy, d, length, sgn, values, comet, grid,
                   acc) -> None:
    """Splat straight loci, one sample per pixel column (x-major) or row (y-major) crossed.

    A half's locus is the segment p -> p + d (d = u_max E1), of major-axis length L. Its
    time-average deposit on major-axis pixel j (0..ceil L from p) is, exactly, the integral of
    the bilinear tent over the segment: w_j = (1/L) * int_0^L tent(j - x) dx (w_j = 1/L inside);
    it is placed at the minor coordinate the segment has at the tent-weighted centroid x_c(j)
    and split between the two nearest minor-axis pixels (linear interpolation). This is the
    bilinear splat of eq. 5 integrated exactly along the major axis, with half the taps of
    point samples; the comet weight, linear in time, is exact at x_c too.
    """
    c = values.shape[1]
    n = sum(j.size * kk for kk, j in chunk)
    major = np.empty(n, np.float32)
    minor = np.empty(n, np.float32)
    vals = np.empty((c + 1, n), ACC_DTYPE)
    ma, mi = (0, 1) if xmajor else (1, 0)
    gp = (gpx, gpy)
    o = 0
    for kk, j in chunk:
        seg = slice(o, o + j.size * kk)
        shape = (j.size, kk)
        lj = length[j].astype(np.float64)
        static = lj < 1e-6
        inv_l = 1.0 / np.where(static, 1.0, lj)
        dj = d[j]
        step = np.sign(dj[:, ma])
        slope = (dj[:, mi] * inv_l).astype(np.float32)  # minor px per major px
        cols = np.arange(kk, dtype=np.float32)
        mj = major[seg].reshape(shape)
        np.multiply(step[:, None], cols, out=mj)
        mj += gp[ma][j, None]
        nj = minor[seg].reshape(shape)
        np.multiply(slope[:, None], cols, out=nj)
        nj += gp[mi][j, None]
        wv = vals[c, seg].reshape(shape)
        wv[...] = (0.5 * inv_l)[:, None]
        if comet != 0.0:
            cfac = (comet * sgn[j] * inv_l)[:, None]
            wv *= 1.0 + cfac * cols
        # the first and last two columns only partly hold the tent: exact weights, centroids
        ends = sorted({0, max(kk - 2, 0), kk - 1})
        if kk >= 3:  # L > 1: closed forms; r = ceil(L) - L in [0, 1)
            r = (kk - 1) - lj
            r2 = r * r
            mass = np.empty((j.size, 3))
            xc = np.empty((j.size, 3))
            mass[:, 0] = 0.5
            xc[:, 0] = 1.0 / 3.0
            mass[:, 1] = 1.0 - 0.5 * r2
            rm = r - 1.0
            xc[:, 1] = (kk - 2) + (rm * rm * (0.5 + rm / 3.0) - 1.0 / 6.0) / mass[:, 1]
            mass[:, 2] = 0.5 * (1.0 - r) ** 2
            xc[:, 2] = (kk - 1) - (1.0 + 2.0 * r) / 3.0
        else:
            jj = np.asarray(ends, np.float64)[None, :]
            c_hi, m_hi = _tent_cdf_moment(jj)
            c_lo, m_lo = _tent_cdf_moment(jj - lj[:, None])
            mass = c_hi - c_lo
            xc = jj - (m_hi - m_lo) / np.where(mass > 1e-12, mass, 1.0)
        w_end = 0.5 * mass * inv_l[:, None]
        if comet != 0.0:
            w_end *= 1.0 + cfac * xc
        pn = gp[mi][j]
        for q, e in enumerate(ends):
            wv[:, e] = w_end[:, q]
            nj[:, e] = slope * xc[:, q].astype(np.float32) + pn
        if static.any():  # no motion: all of the weight on the source pixel
            wv[static] = 0.0
            wv[static, 0] = 0.5
            nj[static] = pn[static, None]
        vj = values[j]
        for ch in range(c):
            np.multiply(wv, vj[:, ch:ch + 1], out=vals[ch, seg].reshape(shape))
        o = seg.stop

    if grid.clip is not None:
        lo_hi = grid.clip
        np.clip(major, lo_hi[2 * ma], lo_hi[2 * ma + 1], out=major)
        np.clip(minor, lo_hi[2 * mi], lo_hi[2 * mi + 1], out=minor)
    n0 = np.floor(minor)
    minor -= n0  # fractional minor offset
    rows, cols_ = (n0, major) if xmajor else (major, n0)  # flat index = row * w + col
    if grid.size < _F32_EXACT_INDEX:
        rows *= np.float32(grid.w)
        rows += cols_
        flat = rows
    else:
        flat = rows.astype(np.float64) * grid.w + cols_
    off = grid.w if xmajor else 1  # the second tap: one row down (x-major) or one column right
    idx = flat.astype(np.intp)
    idx2 = idx + off
    del flat, rows, cols_, n0, major
    tmp = np.empty(n, ACC_DTYPE)
    for ch in range(c + 1):
        v = vals[ch]
        a = acc[ch]
        # the two taps, added in place (np.add.at: faster than bincount + adding its window)
        np.multiply(v, minor, out=tmp)
        np.add.at(a, idx2, tmp)
        np.subtract(v, tmp, out=tmp)
        np.add.at(a, idx, tmp)


# --------------------------------------------------------------------------------------------
# Sources, accumulation and composition


def _edge_continuation(xs: np.ndarray, ys: np.ndarray, f: np.ndarray, b: np.ndarray,
                       vals: np.ndarray, w: int, h: int, u_max: float, interp: str,
                       beyond: Optional[Dict[str, np.ndarray]] = None):
    """Add the off-screen continuation of moving pixels on the frame's edge.

    A moving pixel in the first or last column (row) is taken to continue beyond the edge (an
    object entering or leaving the frame is cut by it, not ending there): copies of it, with
    its colour and motion, are placed 1..R px outside, R = how far its locus reaches in a half
    (rounded up), so that the part of the object outside the frame smears in as the camera
    would have seen it. Copies whose locus cannot reach the frame add nothing (their deposits
    are dropped with the pad ring). xs, ys: (N,) float32 source positions (pixels); f, b: (N, 2)
    forward / backward vectors; vals: (N, C). beyond: how far the object really extends past
    each edge (see :func:`core.edges.beyond_at_analysis`): R is capped by it. Returns the arrays with
    the copies appended.
    """
    e1 = np.abs(f - b) * np.float32(0.5 * u_max)
    e2 = np.abs(f + b) * np.float32(0.5 * u_max * u_max)
    if interp == "linear":
        reach = np.maximum(np.abs(f), np.abs(b)) * np.float32(u_max)
    else:
        reach = e1 + e2
    extra = []
    for side, axis, edge, out in (("left", 0, 0, -1.0), ("right", 0, w - 1, 1.0),
                                  ("top", 1, 0, -1.0), ("bottom", 1, h - 1, 1.0)):
        pos = xs if axis == 0 else ys
        on = np.flatnonzero(pos == edge)
        if on.size == 0:
            continue
        r = np.minimum(np.ceil(reach[on, axis]), MAX_SAMPLES_PER_HALF)
        ext = None if beyond is None else beyond.get(side)
        if ext is not None:  # along the edge: the row (left/right) or column (top/bottom)
            along = (ys if axis == 0 else xs)[on].astype(np.int64)
            r = np.minimum(r, np.ceil(ext[along]))
        r = r.astype(np.int64)
        keep = r > 0
        on, r = on[keep], r[keep]
        if on.size == 0:
            continue
        src = np.repeat(on, r)
        # 1..r for each source: position in the run minus the run's start
        starts = np.cumsum(r) - r
        step = (np.arange(src.size) - np.repeat(starts, r) + 1).astype(np.float32)
        cx, cy = xs[src].copy(), ys[src].copy()
        (cx if axis == 0 else cy)[:] += np.float32(out) * step
        extra.append((cx, cy, src))
    if not extra:
        return xs, ys, f, b, vals
    src = np.concatenate([e[2] for e in extra])
    return (np.concatenate([xs] + [e[0] for e in extra]),
            np.concatenate([ys] + [e[1] for e in extra]),
            np.concatenate((f, f[src])), np.concatenate((b, b[src])),
            np.concatenate((vals, vals[src])))


def _check(name: str, arr: Optional[np.ndarray], shape: tuple) -> Optional[np.ndarray]:
    if arr is None:
        return None
    arr = np.asarray(arr)
    if arr.shape != shape:
        raise LocusError(f"smear: {name} has shape {arr.shape}, expected {shape}")
    return arr


def _sources(frame: np.ndarray, mask: np.ndarray, forward: Optional[np.ndarray],
             backward: Optional[np.ndarray], interp: str, u_reach: float,
             fg_mask: Optional[np.ndarray], beyond: Optional[Dict[str, np.ndarray]],
             edge_continuation: bool = True):
    """The checked inputs of a smear and its sources: (colour, occ) zero images, the foreground
    (or None) and the moving pixels' positions xs, ys (float32), vectors f, b ((N, 2), a missing
    side mirrored, NaN/inf as no motion) and colours vals (N, C), with the off-screen
    continuation (see :func:`_edge_continuation`, reach over |u| <= ``u_reach``); N may be 0."""
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] not in (3, 4):
        raise LocusError(f"smear: frame must be (H, W, 3|4), got shape {frame.shape}")
    h, w, c = frame.shape
    mask = _check("mask", mask, (h, w)).astype(bool, copy=False)
    fg = _check("fg_mask", fg_mask, (h, w))
    forward = _check("forward field", forward, (h, w, 2))
    backward = _check("backward field", backward, (h, w, 2))
    if interp not in INTERPOLATIONS:
        raise LocusError(f"smear: interp must be one of {', '.join(INTERPOLATIONS)}, "
                         f"got {interp!r}")
    colour = np.zeros((h, w, c), np.float32)
    occ = np.zeros((h, w), np.float32)
    src = mask if fg is None else (mask & ~fg.astype(bool, copy=False))
    ys, xs = np.nonzero(src)
    if ys.size == 0:
        empty = np.zeros((0, 2), np.float32)
        return colour, occ, fg, xs, ys, empty, empty, np.zeros((0, c), np.float32)
    forward, backward = _mirror(forward, backward)
    # a NaN/inf vector would poison the accumulators: treat it as no motion
    f = np.nan_to_num(forward[ys, xs].astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    b = np.nan_to_num(backward[ys, xs].astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    vals = frame[ys, xs].astype(np.float32)
    xs, ys = xs.astype(np.float32), ys.astype(np.float32)
    if edge_continuation:
        xs, ys, f, b, vals = _edge_continuation(xs, ys, f, b, vals, w, h, u_reach, interp, beyond)
    return colour, occ, fg, xs, ys, f, b, vals


def _finish(colour: np.ndarray, occ: np.ndarray, fg: Optional[np.ndarray]):
    np.maximum(occ, 0.0, out=occ)  # rounding can leave -1e-17 where nothing landed
    if fg is not None:
        colour[fg] = 0.0
        occ[fg] = 0.0
    return colour, occ


def smear_accumulate(frame: np.ndarray, mask: np.ndarray, forward: Optional[np.ndarray],
                     backward: Optional[np.ndarray], shutter_frames: float,
                     interp: str = "linear", comet: float = 0.0,
                     fg_mask: Optional[np.ndarray] = None,
                     beyond: Optional[Dict[str, np.ndarray]] = None, *,
                     edge_continuation: bool = True, sampling: Sampling = DEFAULT_SAMPLING
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """The averaged halves before normalisation and fill: (colour (H, W, C), occupancy (H, W)).

    Both float32; colour is the sum over sources of colour * time fraction, occupancy the
    time fraction (1 where a pixel is covered by moving sources for the whole exposure).
    Nothing is deposited onto ``fg_mask`` (zero there). Arguments as :func:`smear`.
    """
    if not (float(shutter_frames) > 0.0) or not math.isfinite(float(shutter_frames)):
        raise LocusError(f"smear: shutter_frames must be > 0, got {shutter_frames}")
    comet = float(comet)
    if not (-1.0 <= comet <= 1.0):
        raise LocusError(f"smear: comet must be in [-1, 1], got {comet}")
    u_max = 0.5 * float(shutter_frames)
    colour, occ, fg, xs, ys, f, b, vals = _sources(frame, mask, forward, backward, interp,
                                                   u_max, fg_mask, beyond, edge_continuation)
    n = ys.size
    if n == 0:
        return colour, occ
    (a1, a2), (b1, b2) = half_coefficients(f, b, interp)
    e1 = np.concatenate((a1, b1))
    e2 = None if a2 is None else np.concatenate((a2, b2))
    sgn = np.concatenate((np.ones(n, np.float32), -np.ones(n, np.float32)))
    h, w = occ.shape
    acc, grid = _deposit(np.tile(xs, 2), np.tile(ys, 2), e1, e2, sgn, np.tile(vals, (2, 1)),
                         u_max, comet, w, h, sampling=sampling)
    _paste(acc, grid, colour, occ)  # the grid's on-screen part
    return _finish(colour, occ, fg)


def _paste(acc: np.ndarray, grid: _Grid, colour: np.ndarray, occ: np.ndarray,
           factor: float = 1.0) -> None:
    """Add the on-screen part of a deposit grid (times ``factor``) into colour / occupancy."""
    h, w, c = colour.shape
    x_lo, y_lo = max(grid.gx0, 0), max(grid.gy0, 0)
    x_hi, y_hi = min(grid.gx0 + grid.w, w), min(grid.gy0 + grid.h, h)
    if x_hi > x_lo and y_hi > y_lo:
        sub = acc[:, y_lo - grid.gy0:y_hi - grid.gy0, x_lo - grid.gx0:x_hi - grid.gx0]
        if factor != 1.0:
            sub = sub * np.float32(factor)
        colour[y_lo:y_hi, x_lo:x_hi] += np.moveaxis(sub[:c], 0, -1)
        occ[y_lo:y_hi, x_lo:x_hi] += sub[c]


def smear_window_accumulate(frame: np.ndarray, mask: np.ndarray,
                            forward: Optional[np.ndarray], backward: Optional[np.ndarray],
                            u0: float, u1: float, interp: str = "linear",
                            fg_mask: Optional[np.ndarray] = None,
                            beyond: Optional[Dict[str, np.ndarray]] = None, *,
                            edge_continuation: bool = True,
                            sampling: Sampling = DEFAULT_SAMPLING
                            ) -> Tuple[np.ndarray, np.ndarray]:
    """Like :func:`smear_accumulate` for an exposure u in [u0, u1] (frames, relative to this
    frame's time, u0 < u1; it need not contain 0): the time-average over the window of each
    moving pixel's position along its locus (forward locus for u > 0, backward for u < 0).
    Used to render a frame at a time between two input frames (:mod:`core.retime`). No comet
    weighting. Returns (colour (H, W, C), occupancy (H, W)) float32, total weight 1 per source.
    """
    u0, u1 = float(u0), float(u1)
    if not (math.isfinite(u0) and math.isfinite(u1) and u1 > u0):
        raise LocusError(f"smear: the exposure window must have u0 < u1, got [{u0}, {u1}]")
    colour, occ, fg, xs, ys, f, b, vals = _sources(frame, mask, forward, backward, interp,
                                                   max(abs(u0), abs(u1)), fg_mask, beyond,
                                                   edge_continuation)
    n = ys.size
    if n == 0:
        return colour, occ
    h, w = occ.shape
    (a1, a2), (b1, b2) = half_coefficients(f, b, interp)
    # the part of the window after the frame runs along the forward locus (t = u), the part
    # before along the backward one (t = -u); a part [ta, tb] is the locus from t = ta on:
    # p' = L(ta), E1' = E1 + 2 ta E2
    for (e1, e2), ta, tb, sign in (((a1, a2), max(u0, 0.0), u1, 1.0),
                                   ((b1, b2), max(-u1, 0.0), -u0, -1.0)):
        if tb <= ta:
            continue
        px, py = xs, ys
        if ta > 0.0:
            shift = e1 * np.float32(ta)
            if e2 is not None:
                shift = shift + e2 * np.float32(ta * ta)
                e1 = e1 + e2 * np.float32(2.0 * ta)
            px, py = xs + shift[:, 0], ys + shift[:, 1]
        acc, grid = _deposit(px, py, e1, e2, np.full(n, sign, np.float32), vals, tb - ta, 0.0,
                             w, h, columns=ta == 0.0, sampling=sampling)
        # _deposit gives each source a total weight of 1/2; this part's share is its length
        _paste(acc, grid, colour, occ, 2.0 * (tb - ta) / (u1 - u0))
    return _finish(colour, occ, fg)


#: below this occupancy the object's colour at a pixel is taken partly from the frame itself
SOLID_EPS = 0.25
#: time samples of the coverage: COVERAGE_DENSITY per pixel of the longest path, at least 8,
#: at most COVERAGE_SAMPLES_MAX; a shortfall under one sample's share (1/count) is sampling error
COVERAGE_DENSITY = 1.5
COVERAGE_SAMPLES_MAX = 64


def coverage_samples(longest: float) -> int:
    """Time samples of :func:`object_coverage` for a longest path of ``longest`` pixels."""
    return int(min(COVERAGE_SAMPLES_MAX, max(8, math.ceil(COVERAGE_DENSITY * longest))))


def object_coverage(mask: np.ndarray, forward: Optional[np.ndarray],
                    backward: Optional[np.ndarray], u0: float, u1: float,
                    interp: str = "linear", comet: float = 0.0,
                    beyond: Optional[Dict[str, np.ndarray]] = None,
                    where: Optional[np.ndarray] = None,
                    edge_continuation: bool = True) -> np.ndarray:
    """Fraction of the exposure u in [u0, u1] (frames) during which the moving object covers
    each pixel p of ``mask``: the mean over time samples of the mask (bilinear, continued past
    the frame edge) at p - (L(u) - p), the point of the object that reaches p at time u when
    the motion about p is p's own; each instant weighted like the deposits (comet weighting
    ``1 + comet u / u1`` for a centred exposure). Past the frame edge the mask's edge pixels
    continue as far as ``beyond`` says (:func:`beyond_from_neighbours`; None or inf: as far as
    the loci reach). where: the pixels to compute (default the mask; within it). (H, W)
    float32, 0 elsewhere."""
    mask = np.asarray(mask, bool)
    h, w = mask.shape
    out = np.zeros((h, w), np.float32)
    sel = mask if where is None else (mask & np.asarray(where, bool))
    ys, xs = np.nonzero(sel)
    if ys.size == 0:
        return out
    forward, backward = _mirror(forward, backward)
    longest = _longest(mask, forward, backward, u0, u1, interp)
    out[ys, xs] = _coverage_at(mask, forward, backward, ys, xs, u0, u1, interp, comet, beyond,
                               edge_continuation, longest)
    return out


def _coverage_at(mask: np.ndarray, forward: np.ndarray, backward: np.ndarray, ys: np.ndarray,
                 xs: np.ndarray, u0: float, u1: float, interp: str, comet: float,
                 beyond: Optional[Dict[str, np.ndarray]], edge_continuation: bool,
                 longest: float) -> np.ndarray:
    """:func:`object_coverage` at the pixels (ys, xs) only, float32 (n,); forward and
    backward both given (:func:`_mirror`), ``longest`` their :func:`_longest`."""
    f = np.nan_to_num(np.asarray(forward, np.float32)[ys, xs]).astype(np.float64)
    b = np.nan_to_num(np.asarray(backward, np.float32)[ys, xs]).astype(np.float64)
    k = coverage_samples(longest)
    pad = int(math.ceil(longest)) + 2
    src = _continued_mask(mask, pad, beyond, edge_continuation)
    hp, wp = src.shape
    flat = src.ravel()
    px, py = xs.astype(np.float64) + pad, ys.astype(np.float64) + pad
    acc = np.zeros(ys.size, np.float64)
    for u in u0 + (np.arange(k) + 0.5) * (u1 - u0) / k:
        if interp == "curved":
            d = u * (f - b) * 0.5 + u * u * (f + b) * 0.5
        else:
            d = (f if u >= 0 else b) * abs(u)
        qx = np.clip(px - d[:, 0], 0.0, wp - 1.000001)
        qy = np.clip(py - d[:, 1], 0.0, hp - 1.000001)
        x0 = np.floor(qx)
        y0 = np.floor(qy)
        fx, fy = qx - x0, qy - y0
        i0 = y0.astype(np.intp) * wp + x0.astype(np.intp)
        cov = ((flat[i0] * (1.0 - fx) + flat[i0 + 1] * fx) * (1.0 - fy)
               + (flat[i0 + wp] * (1.0 - fx) + flat[i0 + wp + 1] * fx) * fy)
        if comet:
            cov *= 1.0 + comet * u / u1
        acc += cov
    return (acc / k).astype(np.float32)


def _longest(mask: np.ndarray, forward: np.ndarray, backward: np.ndarray, u0: float,
             u1: float, interp: str) -> float:
    """Upper bound (pixels) of a mask pixel's displacement over the exposure."""
    m = np.asarray(mask, bool)
    if not m.any():
        return 0.0
    vmax = float(max(np.abs(np.nan_to_num(forward[m])).max(),
                     np.abs(np.nan_to_num(backward[m])).max()))
    return max(abs(u0), abs(u1)) * vmax * (2.0 if interp == "curved" else 1.0) * math.sqrt(2.0)


def _continued_mask(mask: np.ndarray, pad: int, beyond: Optional[Dict[str, np.ndarray]],
                    edge_continuation: bool = True) -> np.ndarray:
    """float32 (H + 2 pad, W + 2 pad) mask with each edge pixel repeated outwards, as deep as
    ``beyond`` says for its side (all of ``pad`` where it is None or inf)."""
    h, w = mask.shape
    out = cv2.copyMakeBorder(mask.astype(np.float32), pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    if not edge_continuation:
        beyond = {k: np.zeros(h if k in ("left", "right") else w, np.float32)
                  for k in ("left", "right", "top", "bottom")}
    if beyond:
        depth = np.arange(1, pad + 1, dtype=np.float32)
        for side, ext in beyond.items():
            ext = np.asarray(ext, np.float32)
            cut = depth[None, :] > np.where(np.isfinite(ext), ext, np.float32(pad))[:, None]
            if side == "left":
                out[pad:pad + h, :pad][cut[:, ::-1]] = 0.0
            elif side == "right":
                out[pad:pad + h, pad + w:][cut] = 0.0
            elif side == "top":
                out[:pad, pad:pad + w][cut.T[::-1]] = 0.0
            elif side == "bottom":
                out[pad + h:, pad:pad + w][cut.T] = 0.0
    return out


def solid_interior(colour: np.ndarray, occ: np.ndarray, frame: np.ndarray, mask: np.ndarray,
                   forward: Optional[np.ndarray], backward: Optional[np.ndarray],
                   u0: float, u1: float, interp: str, comet: float = 0.0,
                   beyond: Optional[Dict[str, np.ndarray]] = None,
                   edge_continuation: bool = True) -> None:
    """Raise the occupancy of the mask pixels to the object's coverage of them
    (:func:`object_coverage`) where the deposits fall short, with the object's colour (the
    mean of what was deposited there; the frame's own colour where that is under SOLID_EPS):
    the fill (the plate) shows only for the time the object has really left. In place."""
    m = np.asarray(mask, bool)
    if not m.any():
        return
    # only where the deposits leave time over can they fall short (computed at those pixels)
    ys, xs = np.nonzero(m & (occ < np.float32(1.0 - 1e-4)))
    if ys.size == 0:
        return
    fwd, bwd = _mirror(forward, backward)
    longest = _longest(m, fwd, bwd, u0, u1, interp)
    cov = _coverage_at(m, fwd, bwd, ys, xs, u0, u1, interp, comet, beyond, edge_continuation,
                       longest)
    # where the object's edge passes during the exposure (coverage under 1), the part of the
    # shortfall beyond the coverage's own sampling error (one sample's share)
    tol = np.float32(1.0 / coverage_samples(longest))
    cov = np.where(cov < np.float32(1.0 - 1e-4), cov - tol, cov)
    short = cov - occ[ys, xs]
    keep = short > 0.0
    if not keep.any():
        return
    ys, xs, short, cov = ys[keep], xs[keep], short[keep], cov[keep]
    o = occ[ys, xs][:, None]
    eps = np.float32(SOLID_EPS)
    own = (colour[ys, xs] + np.maximum(eps - o, 0.0) * frame[ys, xs]) / np.maximum(o, eps)
    colour[ys, xs] += short[:, None] * own
    occ[ys, xs] = cov


def compose(colour: np.ndarray, occ: np.ndarray, fill: np.ndarray,
            out: Optional[np.ndarray] = None) -> np.ndarray:
    """The exposure: deposits (normalised where they overlap, occupancy > 1) plus the fill for
    the time left over, ``colour + (1 - occ) * fill``. out: the array to write (default a copy
    of fill). Returns (H, W, C) float32."""
    out = np.array(fill, dtype=np.float32, copy=True) if out is None else out
    win = _touched_window(occ)
    if win is not None:
        o = occ[win][..., None]
        col = colour[win]
        over = o > 1.0
        if over.any():  # overlapping deposits: normalise colour by occupancy, occupancy = 1
            col /= np.maximum(o, np.float32(1.0))
            np.minimum(o, np.float32(1.0), out=o)
        # exact where nothing landed: 0 + (1 - 0) * fill == fill
        out[win] = col + (np.float32(1.0) - o) * out[win]
    return out


def _touched_window(occ: np.ndarray):
    """Slices of the bounding box of the pixels with occupancy > 0, or None."""
    rows = np.flatnonzero(occ.max(axis=1) > 0.0)
    if rows.size == 0:
        return None
    cols = np.flatnonzero(occ[rows[0]:rows[-1] + 1].max(axis=0) > 0.0)
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def _smear_rolling(frame: np.ndarray, rolling: Sequence["RollingPart"],
                   forward: Optional[np.ndarray], backward: Optional[np.ndarray], accumulate,
                   colour: np.ndarray, occ: np.ndarray) -> None:
    """Add the deposits of the turning parts to (colour, occ), in place: the shading band
    (:func:`core.rolling.bands`) smeared along the silhouette's translation gives the
    exposure and the shading; the texture band, smeared along the pixels' own motion, is
    scaled to that exposure where it spreads further (a texture that turns away at the
    limbs is not seen beyond the outline)."""
    from .rolling import bands
    shade = np.zeros(frame.shape, np.float32)
    tex = np.zeros(frame.shape, np.float32)
    tf = np.zeros(frame.shape[:2] + (2,), np.float32)
    tb = np.zeros_like(tf)
    union = np.zeros(frame.shape[:2], bool)
    for part in rolling:
        lo, hi = bands(frame, part)
        shade += lo
        tex += hi
        pf, pb = part.fields()
        tf += pf
        tb += pb
        union |= part.mask
    c_lo, o_lo = accumulate(shade, union, tf, tb)
    c_hi, o_hi = accumulate(tex, union, forward, backward)
    k = np.where(o_hi > o_lo, o_lo / np.maximum(o_hi, np.float32(1e-6)), np.float32(1.0))
    colour += c_lo + c_hi * k[..., None].astype(np.float32)
    occ += o_lo


def smear(frame: np.ndarray, motion: FrameMotion, fill: np.ndarray, exposure: Exposure,
          fg_mask: Optional[np.ndarray] = None, *, overwrite_fill: bool = False,
          edge_continuation: bool = True, sampling: Sampling = DEFAULT_SAMPLING,
          solid: bool = True, rolling: Sequence["RollingPart"] = ()) -> np.ndarray:
    """Render the motion-blurred frame, all in linear light.

    frame: (H, W, C) float32 linear, C = 3 or 4 (RGBA premultiplied).
    motion: ``mask`` (H, W) bool, the moving pixels of this frame (only these are smeared);
        ``forward`` / ``backward`` (H, W, 2) float32 pixels to frame i+1 / i-1 (see
        docs/architecture.md), None where that neighbour does not exist (first/last frame):
        the other side is mirrored; ``beyond``: how far the object extends past each frame edge
        (:func:`core.edges.beyond_at_analysis`), None = as far as each edge pixel's locus
        reaches. ``neighbour_masks`` is not used here.
    fill: (H, W, C) float32 linear, the static image that fills the exposure left over
        (1 - occupancy) at each pixel; the caller builds it from the fill setting.
    exposure: the shutter, locus interpolation, comet weighting and window (:class:`Exposure`).
    fg_mask: (H, W) bool foreground; nothing is deposited there and its pixels are kept as frame.
    overwrite_fill: the result may be written into ``fill`` (a float32 array the caller no longer
        needs; saves a full-frame copy).
    edge_continuation: moving pixels on the frame's edge continue beyond it (see
        :func:`_edge_continuation`): an object entering or leaving the frame smears in from
        outside, as a camera would see it.
    sampling: how the loci are sampled (:class:`Sampling`).
    solid: inside the mask, exposure the deposits leave short while the object still covers
        the pixel takes the object's colour, not the fill (:func:`solid_interior`).
    rolling: round parts of the mask whose texture turns inside their outline
        (:func:`core.rolling.rolling_parts`): their shading and their exposure move with the
        silhouette, their texture with the pixels' motion (:func:`_smear_rolling`).
    Returns (H, W, C) float32 linear.
    """
    mask, forward, backward, beyond = motion.mask, motion.forward, motion.backward, motion.beyond
    shutter_frames, interp, comet, window = (exposure.shutter_frames, exposure.interp,
                                             exposure.comet, exposure.window)
    frame = np.asarray(frame)
    fill = np.asarray(fill)
    if fill.shape != frame.shape:
        raise LocusError(f"smear: fill has shape {fill.shape}, expected {frame.shape}")
    if window is not None and float(comet) != 0.0:
        raise LocusError("smear: comet weighting is not offered for a shifted exposure window")

    def accumulate(img, m, f, b):
        if window is None:
            return smear_accumulate(img, m, f, b, shutter_frames, interp, comet, fg_mask,
                                    beyond, edge_continuation=edge_continuation,
                                    sampling=sampling)
        return smear_window_accumulate(img, m, f, b, window[0], window[1], interp, fg_mask,
                                       beyond, edge_continuation=edge_continuation,
                                       sampling=sampling)
    rest = mask
    if rolling:
        turning = np.zeros(np.shape(mask), bool)
        for part in rolling:
            turning |= part.mask
        turning &= np.asarray(mask, bool)
        rest = np.asarray(mask, bool) & ~turning
    colour, occ = accumulate(frame, rest, forward, backward)
    if window is None:
        u0, u1 = -0.5 * float(shutter_frames), 0.5 * float(shutter_frames)
    else:
        u0, u1 = float(window[0]), float(window[1])
    if solid and (forward is not None or backward is not None):
        src = np.asarray(rest, bool)
        if fg_mask is not None:
            src = src & ~np.asarray(fg_mask, bool)
        solid_interior(colour, occ, frame, src, forward, backward, u0, u1, interp,
                       float(comet) if window is None else 0.0, beyond, edge_continuation)
    if rolling:
        _smear_rolling(frame, rolling, forward, backward, accumulate, colour, occ)
    own = overwrite_fill and fill.dtype == np.float32 and fill.flags.writeable
    out = compose(colour, occ, fill, fill if own else None)
    if fg_mask is not None:
        fg = np.asarray(fg_mask, dtype=bool)
        out[fg] = frame[fg]
    return out
