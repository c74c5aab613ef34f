"""Which pixels' motion a frame's analysis trusts, and what the smear does where it does not.

A moving pixel p's vector v (to a neighbour frame) is trusted as far as the neighbour shows at
p + v what frame i shows at p: the colour distance (:func:`core.segment.colour_distance`, a
fraction of the display range) between frame i at p and the neighbour sampled (bilinear) at
p + v is the match score. Confidence is 1 up to MATCH_TRUSTED times the segmentation
threshold, 0 from twice that, linear between; a pixel whose target lies outside the frame
keeps 1 (an object leaving: nothing to compare). A pixel's confidence is the lower of its two
sides.

Where confidence is below 1 the vector is drawn towards the plausible motion of its blob (the
median vector of the blob's trusted pixels). A blob of which fewer than TRUSTED_SHARE of the
pixels are trusted (a region that changes without moving, such as flicker or foliage, or one
the estimator lost) is not smeared at all: nothing the neighbours bear out says where it went.
Otherwise
``v' = c v + (1 - c) v_blob``, so an untrusted pixel smears like the object it belongs to,
never in a long streak of its own nor as a patch pasted far from the object.

Plausibility: a vector much longer than its blob's motion (longer than RADIUS_FACTOR times the
blob's median vector length plus RADIUS_PX) is not trusted either, whatever the colours say
(:func:`radius_confidence`): a flow outlier on a plain patch, a stray match of a limb.
"""

from __future__ import annotations

from typing import Optional, Tuple

import cv2
import numpy as np

__all__ = ["match_confidence", "frame_confidence", "radius_confidence", "limit_field",
           "limited_fields", "MATCH_TRUSTED"]

#: a match within this many segmentation thresholds is trusted fully (0 at twice as many)
MATCH_TRUSTED = 1.0
#: a blob's plausible motion is the median of its trusted pixels when at least this share of
#: them is trusted (else none)
TRUSTED_SHARE = 0.1
#: confidence at or above this counts as trusted for the blob's median
TRUSTED_LEVEL = 0.9
#: a vector longer than RADIUS_FACTOR x its blob's median length + RADIUS_PX pixels is not
#: trusted (the tip of a bar turning about its centre moves twice the median)
RADIUS_FACTOR = 3.0
RADIUS_PX = 16.0


def match_confidence(display_a: np.ndarray, display_b: np.ndarray, mask: np.ndarray,
                     field: Optional[np.ndarray], threshold: float) -> np.ndarray:
    """Confidence (H, W) float32 in [0, 1] of ``field`` (frame a -> frame b, pixels, x right,
    y down) at the ``mask`` pixels of frame a (1 elsewhere and where the field is None).
    display_a / display_b: :func:`core.segment.display_rgb` of the two frames; threshold:
    the segmentation threshold (display range)."""
    from .segment import colour_distance
    mask = np.asarray(mask, bool)
    conf = np.ones(mask.shape, np.float32)
    if field is None or not mask.any():
        return conf
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    fld = np.nan_to_num(np.asarray(field, np.float32)[y0:y1, x0:x1])
    gx, gy = np.meshgrid(np.arange(x0, x1, dtype=np.float32), np.arange(y0, y1, dtype=np.float32))
    tx, ty = gx + fld[..., 0], gy + fld[..., 1]
    warped = cv2.remap(np.ascontiguousarray(display_b, np.float32), tx, ty, cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE)
    d = colour_distance(np.ascontiguousarray(display_a[y0:y1, x0:x1], np.float32), warped)
    t = np.float32(MATCH_TRUSTED * float(threshold))
    c = np.clip(2.0 - d / t, 0.0, 1.0).astype(np.float32)
    outside = (tx < -0.5) | (ty < -0.5) | (tx > w - 0.5) | (ty > h - 0.5)
    c[outside] = 1.0
    sub = mask[y0:y1, x0:x1]
    conf[y0:y1, x0:x1] = np.where(sub, c, 1.0)
    return conf


def radius_confidence(field: Optional[np.ndarray], labels: np.ndarray) -> np.ndarray:
    """(H, W) float32: 0 where a moving pixel's vector (``field``, pixels) is longer than
    RADIUS_FACTOR times its blob's median vector length plus RADIUS_PX, 1 elsewhere.
    labels: int (H, W) blob labels (0 = not moving)."""
    labels = np.asarray(labels)
    conf = np.ones(labels.shape, np.float32)
    if field is None or not labels.any():
        return conf
    ys, xs = np.nonzero(labels)
    box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    lab = labels[box]
    length = np.hypot(field[box][..., 0], field[box][..., 1])
    sub = conf[box]
    for k in np.unique(lab[lab > 0]):
        sel = lab == k
        v = length[sel]
        limit = RADIUS_FACTOR * float(np.median(v)) + RADIUS_PX
        if float(v.max()) > limit:
            sub[sel] = np.where(v > limit, np.float32(0.0), np.float32(1.0))
    return conf


def frame_confidence(display: np.ndarray, mask: np.ndarray, forward: Optional[np.ndarray],
                     next_display: Optional[np.ndarray], backward: Optional[np.ndarray],
                     prev_display: Optional[np.ndarray], threshold: float) -> np.ndarray:
    """A frame's confidence (H, W) float32: the lower of its forward and backward
    :func:`match_confidence` (a side without a field or neighbour counts 1)."""
    conf = np.ones(np.asarray(mask).shape, np.float32)
    for fld, other in ((forward, next_display), (backward, prev_display)):
        if fld is not None and other is not None:
            np.minimum(conf, match_confidence(display, other, mask, fld, threshold), out=conf)
    return conf


def blob_confidence(conf: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``conf`` with every pixel of a blob that has fewer than TRUSTED_SHARE of its pixels at
    TRUSTED_LEVEL or more set to 0 (a new array). Counts over the moving pixels only."""
    conf = np.array(conf, np.float32, copy=True)
    labels = np.asarray(labels)
    ys, xs = np.nonzero(labels > 0)
    if ys.size == 0:
        return conf
    lab = labels[ys, xs].astype(np.int64)
    n = int(lab.max()) + 1
    total = np.bincount(lab, minlength=n)
    good = np.bincount(lab, weights=(conf[ys, xs] >= TRUSTED_LEVEL), minlength=n)
    lost = (good < TRUSTED_SHARE * total)[lab]
    conf[ys[lost], xs[lost]] = 0.0
    return conf


def limit_field(field: Optional[np.ndarray], conf: np.ndarray, labels: np.ndarray
                ) -> Optional[np.ndarray]:
    """``field`` with each moving pixel's vector drawn towards its blob's plausible motion as
    its confidence falls (see the module docstring). labels: int (H, W) blob labels (0 = not
    moving). Returns a new array (or None for None); unchanged where confidence is 1.
    Works on the moving pixels only, grouped by label (never a whole-frame pass per blob)."""
    if field is None:
        return None
    out = np.array(field, np.float32, copy=True)
    conf = np.asarray(conf, np.float32)
    labels = np.asarray(labels)
    ys, xs = np.nonzero(labels > 0)
    c0 = conf[ys, xs]
    doubt = c0 < 1.0
    if not doubt.any():
        return out
    lab = labels[ys, xs].astype(np.int64)
    n = int(lab.max()) + 1
    # blob_confidence on the moving pixels: a blob with too few trusted pixels is lost (0)
    total = np.bincount(lab, minlength=n)
    good = np.bincount(lab, weights=(c0 >= TRUSTED_LEVEL), minlength=n)
    lost = good < TRUSTED_SHARE * total
    c = np.where(lost[lab], np.float32(0.0), c0)
    order = np.argsort(lab, kind="stable")
    starts = np.searchsorted(lab[order], np.arange(n + 1))
    for b in np.unique(lab[doubt]):
        idx = order[starts[b]:starts[b + 1]]
        cb = c[idx]
        v = out[ys[idx], xs[idx]]
        trusted = cb >= TRUSTED_LEVEL
        plausible = (np.median(v[trusted], axis=0).astype(np.float32) if trusted.any()
                     else np.zeros(2, np.float32))
        sel = cb < 1.0
        w = cb[sel][:, None]
        out[ys[idx[sel]], xs[idx[sel]]] = w * v[sel] + (1.0 - w) * plausible
    return out


def limited_fields(display: np.ndarray, mask: np.ndarray, labels: np.ndarray,
                   forward: Optional[np.ndarray], next_display: Optional[np.ndarray],
                   backward: Optional[np.ndarray], prev_display: Optional[np.ndarray],
                   threshold: float) -> Tuple[Optional[np.ndarray], Optional[np.ndarray],
                                              np.ndarray]:
    """(forward, backward, confidence) of a frame: each field limited by its own
    :func:`match_confidence` (:func:`limit_field`), and the lower of the two (what the cache
    keeps, :func:`frame_confidence`)."""
    ones = np.ones(np.asarray(mask).shape, np.float32)
    cf = (match_confidence(display, next_display, mask, forward, threshold)
          if next_display is not None else ones)
    cb = (match_confidence(display, prev_display, mask, backward, threshold)
          if prev_display is not None else ones)
    cf = np.minimum(cf, radius_confidence(forward, labels))
    cb = np.minimum(cb, radius_confidence(backward, labels))
    return (limit_field(forward, cf, labels), limit_field(backward, cb, labels),
            np.minimum(blob_confidence(cf, labels), blob_confidence(cb, labels)))
