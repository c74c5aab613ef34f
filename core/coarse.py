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

Conventions: pixels, x right / y down; the displacement points from the blob in a to where it
is in b.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import cv2
import numpy as np

from .segment import Blob

__all__ = ["SilhouetteShift", "silhouette_shift", "MIN_OVERLAP"]

#: least silhouette NCC of a placement that counts as the blob found in b
MIN_OVERLAP = 0.5
#: placements are searched within this many times the blob's longer side (plus SEARCH_PAD px)
#: of its position in a
SEARCH = 1.0
SEARCH_PAD = 32
#: longest blob side, in pixels, of the reduced masks the match runs on
MAX_SIDE = 64


@dataclass
class SilhouetteShift:
    """translation: (dx, dy) pixels from the blob in a to its best placement in b;
    score: the silhouette NCC there (0..1)."""

    translation: Tuple[float, float]
    score: float


def _parabola(lo: float, mid: float, hi: float) -> float:
    den = lo - 2.0 * mid + hi
    if not np.isfinite(den) or den >= 0:
        return 0.0
    return float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))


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
    area = np.zeros((y1 - y0, x1 - x0), np.float32)
    area[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0] = sub_b
    tpl = (labels_a[by:by + bh, bx:bx + bw] == blob.label).astype(np.float32)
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
    _, val, _, (ix, iy) = cv2.minMaxLoc(res)
    if val <= 0.0:
        return None
    fx = _parabola(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1]) if 0 < ix < res.shape[1] - 1 else 0.0
    fy = _parabola(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix]) if 0 < iy < res.shape[0] - 1 else 0.0
    # template top-left at (ix + fx, iy + fy) reduced px of the area, whose origin is (x0, y0)
    dx = x0 + (ix + fx) * f - bx
    dy = y0 + (iy + fy) * f - by
    return SilhouetteShift((float(dx), float(dy)), float(min(val, 1.0)))
