"""Parts of a turning rigid object that the moving mask misses: a hub turning in place.

A part whose silhouette does not change while its texture turns (the hub of a rotor, a wheel
turning on its axle) is in every frame at the same place, so the temporal median puts it in the
clean plate and the segmentation leaves it out; the blobs around it (the blades) turn about it.
Where two or more blobs of frame i share one rigid motion that turns (both ways: the same
similarity transform fitted to their forward fields, and to their backward fields), the pixels
between them (the convex hull of the group, not in the mask) are tested with that motion: a
pixel moves with the object where the motion explains both neighbours (the local gray
difference to frames i+1 and i-1 sampled where it points, box-filtered over ``WINDOW`` px) is
below ``EXPLAINS`` of no motion's, and no motion's is at least ``MIN_CHANGE`` levels (the
pixel changes at all: a flat or still patch says nothing). The region found is closed (the turn's
centre, which moves too little to tell, is surrounded by it) and takes the object's motion.

Conventions: pixels, x right / y down; fields point from frame i to the neighbour (forward: to
i+1, backward: to i-1), as in :mod:`core.motion`. Locked-off shots only (no motion = the
background's).
"""

from __future__ import annotations

import math
from typing import List, Optional, Tuple

import cv2
import numpy as np

from .segment import Blob

__all__ = ["turning_parts", "MIN_TURN", "EXPLAINS"]

#: least turn (radians per frame) of a group's motion for the test to run
MIN_TURN = 0.05
#: blobs share a motion when the similarities fitted to their fields differ by at most this
#: many radians and SAME_SHIFT px (the transforms' translations, in frame coordinates)
SAME_TURN = 0.03
SAME_SHIFT = 4.0
#: a pixel moves with the object where the motion's local error is below this share of no
#: motion's, towards both neighbours
EXPLAINS = 0.7
#: box (px) of the local gray difference
WINDOW = 7
#: least local gray difference (8-bit levels) to a neighbour under no motion for a pixel to
#: count as changing at all (below it the image says nothing: a flat or still patch)
MIN_CHANGE = 2.0
#: candidates are at least RIM px from the mask; parts found are at least MIN_PART px
RIM = 2
MIN_PART = 30
#: least pixels of a blob for a fit, least share of them the fit explains (within FIT_PX)
MIN_FIT = 20
#: most pixels of a blob the fit uses (an even subsample of a larger blob)
MAX_FIT_POINTS = 3000
MIN_INLIERS = 0.7
FIT_PX = 2.0

Similarity = np.ndarray  # 2x3 float64: x' = A x + t


def _fit(field: np.ndarray, ys: np.ndarray, xs: np.ndarray) -> Optional[Similarity]:
    """The similarity (rotation, uniform scale, shift) taking the pixels (xs, ys) to where
    ``field`` puts them (RANSAC), None if it explains under MIN_INLIERS of them."""
    if ys.size < MIN_FIT:
        return None
    if ys.size > MAX_FIT_POINTS:
        # an even subsample: the fit's cost follows the points, a big blob's answer does not
        step = -(-ys.size // MAX_FIT_POINTS)
        ys, xs = ys[::step], xs[::step]
    src = np.stack([xs, ys], 1).astype(np.float32)
    dst = src + field[ys, xs]
    m, inl = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC,
                                         ransacReprojThreshold=FIT_PX)
    if m is None or inl is None or float(inl.mean()) < MIN_INLIERS:
        return None
    return m


def _turn(m: Similarity) -> float:
    return math.atan2(m[1, 0], m[0, 0])


def _same(m1: Similarity, m2: Similarity) -> bool:
    return (abs(_turn(m1) - _turn(m2)) <= SAME_TURN
            and float(np.abs(m1[:, 2] - m2[:, 2]).max()) <= SAME_SHIFT)


def turning_parts(gray8: np.ndarray, gray8_next: np.ndarray, gray8_prev: np.ndarray,
                  mask: np.ndarray, labels: np.ndarray, blobs: List[Blob],
                  forward: np.ndarray, backward: np.ndarray
                  ) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(mask, forward, backward) with the missed parts of turning objects added (new arrays),
    or None when there are none. gray8*: uint8 display gray of frames i, i+1, i-1; mask,
    labels, blobs: frame i's moving mask and its blobs (:func:`core.segment.find_blobs`);
    forward / backward: frame i's fields (H, W, 2) float32."""
    h, w = mask.shape
    fits = []
    for b in blobs:
        x, y, bw, bh = b.bbox
        ys, xs = np.nonzero(labels[y:y + bh, x:x + bw] == b.label)
        ys, xs = ys + y, xs + x
        mf, mb = _fit(forward, ys, xs), _fit(backward, ys, xs)
        if mf is not None and mb is not None and abs(_turn(mf)) >= MIN_TURN:
            fits.append((b, mf, mb, ys, xs))
    added = np.zeros((h, w), bool)
    out_f, out_b = forward, backward
    used = set()
    for k, (b, mf, mb, _, _) in enumerate(fits):
        if k in used:
            continue
        group = [q for q in range(len(fits)) if q not in used
                 and _same(fits[q][1], mf) and _same(fits[q][2], mb)]
        used.update(group)
        if len(group) < 2:
            continue
        pts = np.concatenate([np.stack([fits[q][4], fits[q][3]], 1) for q in group])
        hull = cv2.convexHull(pts.astype(np.int32))
        x0, y0, bw, bh = cv2.boundingRect(hull)
        x0, y0 = max(x0 - 1, 0), max(y0 - 1, 0)
        x1, y1 = min(x0 + bw + 2, w), min(y0 + bh + 2, h)
        box = (slice(y0, y1), slice(x0, x1))
        inside = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(inside, hull - np.int32([x0, y0]), 1)
        # the mask's anti-aliased rim (moving already, partly the background) is left out
        near = cv2.dilate(mask[box].astype(np.uint8), np.ones((2 * RIM + 1, 2 * RIM + 1), np.uint8))
        cand = (inside > 0) & (near == 0)
        if not cand.any():
            continue
        gy, gx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        a8 = np.ascontiguousarray(gray8[box])

        def err(b8: np.ndarray, m: Optional[Similarity]) -> np.ndarray:
            if m is None:
                wb = np.ascontiguousarray(b8[box])
            else:
                mx = (m[0, 0] * gx + m[0, 1] * gy + m[0, 2]).astype(np.float32)
                my = (m[1, 0] * gx + m[1, 1] * gy + m[1, 2]).astype(np.float32)
                wb = cv2.remap(b8, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            return cv2.boxFilter(cv2.absdiff(a8, wb).astype(np.float32), -1, (WINDOW, WINDOW))
        still_n, still_p = err(gray8_next, None), err(gray8_prev, None)
        ok = (cand & (err(gray8_next, mf) < EXPLAINS * still_n) & (still_n > MIN_CHANGE)
              & (err(gray8_prev, mb) < EXPLAINS * still_p) & (still_p > MIN_CHANGE))
        if not ok.any():
            continue
        # closed, and its holes filled (the turn's centre barely moves), with the group's blobs
        grp = np.isin(labels[box], [fits[q][0].label for q in group])
        reg = cv2.morphologyEx((ok | grp).astype(np.uint8), cv2.MORPH_CLOSE,
                               cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
        outside = np.pad(reg, 1).copy()
        cv2.floodFill(outside, None, (0, 0), 2)
        reg = (reg > 0) | (outside[1:-1, 1:-1] == 0)
        n, comp, stats, _ = cv2.connectedComponentsWithStats((reg & cand).astype(np.uint8))
        new = np.isin(comp, [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= MIN_PART])
        if not new.any():
            continue
        if out_f is forward:
            out_f, out_b = forward.copy(), backward.copy()
        ys, xs = np.nonzero(new)
        px, py = gx[ys, xs], gy[ys, xs]
        for fld, m in ((out_f, mf), (out_b, mb)):
            sub = fld[box]
            sub[ys, xs, 0] = m[0, 0] * px + m[0, 1] * py + m[0, 2] - px
            sub[ys, xs, 1] = m[1, 0] * px + m[1, 1] * py + m[1, 2] - py
        added[box] |= new
    if not added.any():
        return None
    return mask | added, out_f, out_b
