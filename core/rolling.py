"""Round bodies whose texture turns inside their outline (a ball rolling, a globe spinning
about an axis in the image plane), as the smear needs them.

A rolling ball's silhouette moves by its translation t while the point facing the camera
moves about 2 t, and its texture turns away at the limbs; its shading stays where the light
is, that is with the silhouette. Smeared along its pixels' own motion alone, such a body is
drawn beyond where its outline ever is (a halo of its colour over the backdrop at both ends)
and its shading is dragged along with the texture. :func:`rolling_parts` finds these parts
of a frame's moving mask: round (:func:`core.coarse.round_silhouette`), their silhouette
found in the neighbour frames' masks (:func:`core.coarse.silhouette_shift`), and the middle
of their face moving clearly unlike the silhouette. :func:`bands` splits such a part's colour
into the shading (a gaussian mean over the part) and the texture around it; the smear
(:func:`core.smear.smear`) moves the shading and the part's exposure with the silhouette, the
texture with the pixels' motion.

Conventions: pixels, x right / y down; a translation points from frame i to the neighbour
frame, as the motion fields do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .coarse import FACE, round_silhouette, silhouette_shift
from .segment import Blob

__all__ = ["RollingPart", "rolling_parts", "bands", "MIN_SILHOUETTE_NCC", "MIN_TURN",
           "TURN_SHARE", "SHADING_SIGMA"]

#: least NCC of the silhouette's placement in a neighbour's mask
MIN_SILHOUETTE_NCC = 0.8
#: the face's mean motion must differ from the silhouette's by at least MIN_TURN px and
#: TURN_SHARE of the silhouette's move (a slide's differs by its estimate's noise only)
MIN_TURN = 2.0
TURN_SHARE = 0.25
#: parts whose box is longer than ROUND_ASPECT times its width, or which fill outside
#: ROUND_FILL of it (a disc: pi/4), are not round
ROUND_ASPECT = 1.3
ROUND_FILL = (0.5, 0.95)
#: the shading band: a gaussian of SHADING_SIGMA times the radius over the part (a lit
#: sphere's shading changes over its radius; a texture that shows it turns is finer)
SHADING_SIGMA = 1.0 / 6.0


@dataclass(frozen=True)
class RollingPart:
    """A connected part of the moving mask whose texture turns inside its round outline.

    mask: (H, W) bool, the part. radius: px. forward / backward: the silhouette's
    translation (dx, dy) px towards frame i+1 / i-1 (one side mirrored where the frame has
    one neighbour)."""

    mask: np.ndarray
    radius: float
    forward: Tuple[float, float]
    backward: Tuple[float, float]

    def fields(self) -> Tuple[np.ndarray, np.ndarray]:
        """(forward, backward) (H, W, 2) float32: the translations on the part, 0 elsewhere."""
        out = []
        for t in (self.forward, self.backward):
            f = np.zeros(self.mask.shape + (2,), np.float32)
            f[self.mask] = np.asarray(t, np.float32)
            out.append(f)
        return out[0], out[1]


def rolling_parts(mask: np.ndarray, forward: Optional[np.ndarray],
                  backward: Optional[np.ndarray],
                  neighbour_masks: Callable[[], Optional[Sequence[Optional[np.ndarray]]]]
                  ) -> List[RollingPart]:
    """The parts of ``mask`` that are round bodies turning inside their outline.

    A connected part qualifies when it is round, its silhouette is placed in the neighbour
    frames' moving masks (``neighbour_masks()`` = (mask of i-1, mask of i+1), each None
    where unknown, or None; called only if the mask has a round part) with an NCC of at least MIN_SILHOUETTE_NCC, and on every side found the mean
    field over its face (within core.coarse.FACE of the radius from its centre) differs from
    the silhouette's translation by at least max(MIN_TURN, TURN_SHARE |t|) px. The fields
    are the frame's motion towards i+1 / i-1 (None where missing). On ones only: the fields
    must be displacements to the neighbour frames (not pose velocities over holds)."""
    if mask is None or not np.any(mask):
        return []
    m = np.asarray(mask, bool)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(m.astype(np.uint8),
                                                               connectivity=8)
    out: List[RollingPart] = []
    nbm: Optional[list] = None
    for j in range(1, n):
        bw, bh, area = int(stats[j, 2]), int(stats[j, 3]), int(stats[j, 4])
        # a disc fills pi/4 of its square box: far from that the part is not round (a cheap
        # test before round_silhouette's)
        if max(bw, bh) > ROUND_ASPECT * min(bw, bh) or not (
                ROUND_FILL[0] * bw * bh <= area <= ROUND_FILL[1] * bw * bh):
            continue
        blob = Blob(j, int(stats[j, 4]), (float(cents[j][0]), float(cents[j][1])), 0.0,
                    tuple(int(v) for v in stats[j, :4]))
        disc = round_silhouette(labels, blob)
        if disc is None:
            continue
        (cx, cy), radius = disc
        bx, by, bw, bh = blob.bbox
        win = (slice(by, by + bh), slice(bx, bx + bw))
        gy, gx = np.mgrid[by:by + bh, bx:bx + bw]
        face = (labels[win] == j) & (np.hypot(gx - cx, gy - cy) < FACE * radius)
        if not face.any():
            continue
        if nbm is None:
            nbm = list(neighbour_masks() or (None, None))
        prev_mask, next_mask = nbm
        sides = {}
        for key, field, nb in (("forward", forward, next_mask), ("backward", backward,
                                                                  prev_mask)):
            if field is None or nb is None:
                continue
            s = silhouette_shift(labels, blob, np.asarray(nb, bool))
            if s is None or s.score < MIN_SILHOUETTE_NCC:
                sides = {}
                break
            t = np.asarray(s.translation, np.float64)
            mean = np.nan_to_num(np.asarray(field)[win][face].astype(np.float64)).mean(axis=0)
            if float(np.hypot(*(mean - t))) < max(MIN_TURN, TURN_SHARE * float(np.hypot(*t))):
                sides = {}
                break
            sides[key] = (float(t[0]), float(t[1]))
        if not sides:
            continue
        fwd = sides.get("forward")
        bwd = sides.get("backward")
        fwd = fwd if fwd is not None else (-bwd[0], -bwd[1])
        bwd = bwd if bwd is not None else (-fwd[0], -fwd[1])
        out.append(RollingPart(labels == j, float(radius), fwd, bwd))
    return out


def bands(frame: np.ndarray, part: RollingPart) -> Tuple[np.ndarray, np.ndarray]:
    """(shading, texture) of ``frame`` ((H, W, C) float32) over ``part``: the shading is the
    gaussian mean (sigma SHADING_SIGMA of the radius) of the part's own pixels, the texture
    the frame minus it; both 0 outside the part, their sum the frame on it."""
    sel = part.mask
    sigma = max(1.0, SHADING_SIGMA * part.radius)
    r = int(math.ceil(3 * sigma))
    ys, xs = np.nonzero(sel)
    h, w = sel.shape
    y0, y1 = max(0, ys.min() - r), min(h, ys.max() + r + 1)
    x0, x1 = max(0, xs.min() - r), min(w, xs.max() + r + 1)
    win = (slice(y0, y1), slice(x0, x1))
    s = sel[win]
    wgt = cv2.GaussianBlur(s.astype(np.float32), (0, 0), sigma)
    img = np.where(s[..., None], frame[win], 0.0).astype(np.float32)
    low = cv2.GaussianBlur(img, (0, 0), sigma)
    if low.ndim == 2:
        low = low[..., None]
    low = low / np.maximum(wgt, 1e-6)[..., None]
    shading = np.zeros(frame.shape, np.float32)
    texture = np.zeros(frame.shape, np.float32)
    shading[win][s] = low[s]
    texture[win][s] = frame[win][s] - low[s]
    return shading, texture
