"""Which pixels' motion a frame's analysis trusts, and what the smear does where it does not.

A moving pixel p's vector v (to a neighbour frame) is trusted as far as the neighbour shows at
p + v what frame i shows at p: the colour distance (:func:`core.segment.colour_distance`, a
fraction of the display range) between frame i at p and the neighbour sampled (bilinear) at
p + v is the match score. Confidence is 1 up to MATCH_TRUSTED times the segmentation
threshold, 0 from twice that, linear between; a pixel whose target lies outside the frame
keeps 1 (an object leaving: nothing to compare).

The fields must also agree with each other (forward-backward consistency): p's forward vector
v to frame i+1 lands at q = p + v, where frame i+1's backward field (towards i) should bring it
back, ``b(q) = -v``. Their disagreement ``e = |v + b(q)|`` (pixels) is trusted fully up to
``tol = sqrt(FB_RELATIVE (|v|^2 + |b(q)|^2) + FB_ABSOLUTE^2)`` and not at all from twice that,
linear between (the tolerance of Sundaram et al. 2010: a fraction of the motion plus a
pixel-level floor); the backward vector of i and frame i-1's forward field are judged alike.
Where q falls outside the frame or outside frame i+1's moving mask, or where the reverse
vector is not borne out itself (frame i+1 at q unlike frame i where it points back: an estimate
gone wrong on that side, which must not discredit a right one), the match score alone judges;
as it does at the pixels whose field is not a displacement to the neighbour (a velocity over a
longer pose interval, with holds). A side's confidence is the lower of its match
and its consistency; a pixel's the lower of its two sides.

A vector whose target lies outside the frame has nothing in the neighbour to compare with: it is
judged by its speed against the frame's other field at the pixel instead (an object leaving or
entering the frame does not suddenly speed up; its direction may turn, as a pendulum's at the
end of its swing): trusted fully while ``|v| <= (1 + OFF_FRAME_SPEEDUP) |v_other| +
OFF_FRAME_SLACK`` and not at all from twice that excess, so a blob matched to a place
off-screen far from where it came from is not trusted. A blob that one side does not bear out
(fewer than TRUSTED_SHARE of its pixels trusted) while the other side does takes that side's
motion mirrored (constant velocity), as for an object that only one neighbour explains.

Where confidence is below 1 the vector is drawn towards the plausible motion of its blob: the
mean of the blob's trusted vectors within LOCAL_RADIUS pixels (a turning or bending body, or
two objects merged into one blob, moves differently in its parts), or the median of all its
trusted vectors where too few are near. A blob of which fewer than TRUSTED_SHARE of the
pixels are trusted (a region that changes without moving, such as flicker or foliage, or one
the estimator lost) is not smeared at all: nothing the neighbours bear out says where it went.
Otherwise
``v' = c v + (1 - c) v_plausible``, so an untrusted pixel smears like the object it belongs to,
never in a long streak of its own nor as a patch pasted far from the object.

Plausibility: a vector much longer than its blob's motion (longer than RADIUS_FACTOR times the
blob's median vector length plus RADIUS_PX) is not trusted either, whatever the colours say
(:func:`radius_confidence`): a flow outlier on a plain patch, a stray match of a limb.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import cv2
import numpy as np

__all__ = ["match_confidence", "consistency_confidence", "off_frame_confidence", "mirror_lost",
           "frame_confidence", "radius_confidence", "limit_field", "limited_fields",
           "MATCH_TRUSTED", "revealed"]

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
#: an untrusted vector is drawn to the mean of the trusted ones within this many pixels ...
LOCAL_RADIUS = 12
#: ... where they make up this share of the square around it (else the blob's median)
LOCAL_SHARE = 0.05
#: forward-backward disagreement trusted fully: this fraction of the squared motion ...
FB_RELATIVE = 0.05
#: ... plus this many pixels (squared), under the root
FB_ABSOLUTE = 2.0
#: a vector leaving the frame may be faster than the other side's by this fraction of it ...
OFF_FRAME_SPEEDUP = 1.0
#: ... plus this many pixels
OFF_FRAME_SLACK = 4.0


def match_confidence(display_a: np.ndarray, display_b: np.ndarray, mask: np.ndarray,
                     field: Optional[np.ndarray], threshold: float,
                     origin: Tuple[int, int] = (0, 0)) -> np.ndarray:
    """Confidence (H, W) float32 in [0, 1] of ``field`` (frame a -> frame b, pixels, x right,
    y down) at the ``mask`` pixels of frame a (1 elsewhere and where the field is None).
    display_a / display_b: :func:`core.segment.display_rgb` of the two frames; threshold:
    the segmentation threshold (display range). origin: (y, x) of a window of frame a that
    display_a, mask and field (and the result) cover, display_b being the whole frame b."""
    from .segment import colour_distance
    mask = np.asarray(mask, bool)
    conf = np.ones(mask.shape, np.float32)
    if field is None or not mask.any():
        return conf
    h, w = np.asarray(display_b).shape[:2]
    oy, ox = origin
    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    fld = np.nan_to_num(np.asarray(field, np.float32)[y0:y1, x0:x1])
    gx, gy = np.meshgrid(np.arange(x0 + ox, x1 + ox, dtype=np.float32),
                         np.arange(y0 + oy, y1 + oy, dtype=np.float32))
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


def _sample_points(image: np.ndarray, x: np.ndarray, y: np.ndarray, row: int = 4096
                   ) -> np.ndarray:
    """``image`` (H, W, C) float32 sampled (bilinear, edges replicated) at the points (x, y)
    (pixels, (n,) float32) -> (n, C). The points go to cv2.remap as rows of ``row`` (a map's
    side must stay under 32767: a 1080p object has more pixels than that)."""
    n = x.size
    pad = (-n) % row
    mx = np.pad(x, (0, pad)).reshape(-1, row)
    my = np.pad(y, (0, pad)).reshape(-1, row)
    out = cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, image.shape[2])[:n]


def consistency_confidence(mask: np.ndarray, field: Optional[np.ndarray],
                           reverse: Optional[np.ndarray], reverse_mask: Optional[np.ndarray],
                           displays: Optional[Tuple[np.ndarray, np.ndarray]] = None,
                           threshold: Optional[float] = None,
                           origin: Tuple[int, int] = (0, 0)) -> np.ndarray:
    """Forward-backward consistency (H, W) float32 in [0, 1] of ``field`` (frame a -> frame b,
    pixels, x right, y down) at the ``mask`` pixels of frame a, against ``reverse`` (frame b ->
    frame a, at b's pixels; ``reverse_mask``: b's moving mask, where it is defined): see the
    module docstring. 1 elsewhere, where a target lies outside the frame or b's mask, and where
    either field is None. origin: (y, x) of a window of frame a that mask and field (and the
    result) cover; reverse, reverse_mask and displays are the whole frames."""
    mask = np.asarray(mask, bool)
    conf = np.ones(mask.shape, np.float32)
    if field is None or reverse is None or reverse_mask is None or not mask.any():
        return conf
    h, w = np.asarray(reverse_mask).shape
    ys, xs = np.nonzero(mask)
    v = np.nan_to_num(np.asarray(field, np.float32)[ys, xs])
    # the reverse field at the nearest pixel to the target: fields jump at blob edges
    qx = np.rint((xs + origin[1]) + v[:, 0]).astype(np.int64)
    qy = np.rint((ys + origin[0]) + v[:, 1]).astype(np.int64)
    inside = (qx >= 0) & (qx < w) & (qy >= 0) & (qy < h)
    qx, qy = np.clip(qx, 0, w - 1), np.clip(qy, 0, h - 1)
    defined = inside & np.asarray(reverse_mask, bool)[qy, qx]
    r = np.nan_to_num(np.asarray(reverse, np.float32)[qy, qx])
    if displays is not None and threshold is not None and defined.any():
        from .segment import colour_distance
        da, db = (np.ascontiguousarray(d, np.float32) for d in displays)
        bx, by = (qx + r[:, 0]).astype(np.float32), (qy + r[:, 1]).astype(np.float32)
        back = _sample_points(da, bx, by)
        d = colour_distance(db[qy, qx][None], back[None])[0]
        defined &= d <= MATCH_TRUSTED * float(threshold)
    e = np.hypot(v[:, 0] + r[:, 0], v[:, 1] + r[:, 1])
    tol = np.sqrt(FB_RELATIVE * ((v ** 2).sum(1) + (r ** 2).sum(1)) + FB_ABSOLUTE ** 2)
    c = np.clip(2.0 - e / tol, 0.0, 1.0).astype(np.float32)
    conf[ys, xs] = np.where(defined, c, np.float32(1.0))
    return conf


def off_frame_confidence(mask: np.ndarray, field: Optional[np.ndarray],
                         other: Optional[np.ndarray], origin: Tuple[int, int] = (0, 0),
                         size: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """Confidence (H, W) float32 in [0, 1] of the ``field`` vectors at ``mask`` pixels whose
    target lies outside the frame (1 at every other pixel): their speed against that of the
    frame's ``other`` field at the same pixel (see the module docstring). All 1 without
    ``other``. origin, size: (y, x) of the window of the frame that the arrays cover and the
    frame's (H, W) (default: the arrays are the whole frame)."""
    mask = np.asarray(mask, bool)
    conf = np.ones(mask.shape, np.float32)
    if field is None or other is None or not mask.any():
        return conf
    h, w = mask.shape if size is None else size
    ys, xs = np.nonzero(mask)
    v = np.nan_to_num(np.asarray(field, np.float32)[ys, xs])
    tx, ty = (xs + origin[1]) + v[:, 0], (ys + origin[0]) + v[:, 1]
    off = (tx < -0.5) | (ty < -0.5) | (tx > w - 0.5) | (ty > h - 0.5)
    if not off.any():
        return conf
    ys, xs, v = ys[off], xs[off], v[off]
    r = np.nan_to_num(np.asarray(other, np.float32)[ys, xs])
    speed, other_speed = np.hypot(v[:, 0], v[:, 1]), np.hypot(r[:, 0], r[:, 1])
    tol = OFF_FRAME_SPEEDUP * other_speed + OFF_FRAME_SLACK
    conf[ys, xs] = np.clip(2.0 - (speed - other_speed) / tol, 0.0, 1.0)
    return conf


def _trusted_share(lab: np.ndarray, c: np.ndarray, n: int) -> np.ndarray:
    """(n,) share of each label's pixels at TRUSTED_LEVEL or more; lab, c: (m,) label and
    confidence of the moving pixels."""
    total = np.bincount(lab, minlength=n)
    good = np.bincount(lab, weights=(c >= TRUSTED_LEVEL), minlength=n)
    return good / np.maximum(total, 1)


def _moving(labels: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(ys, xs, their labels (int64), label count) of the moving pixels (labels > 0)."""
    ys, xs = np.nonzero(labels > 0)
    lab = labels[ys, xs].astype(np.int64)
    return ys, xs, lab, (int(lab.max()) + 1 if lab.size else 1)


def mirror_lost(forward: np.ndarray, backward: np.ndarray, cf: np.ndarray, cb: np.ndarray,
                labels: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(forward, backward, cf, cb) with each blob that one side does not bear out (under
    TRUSTED_SHARE of its pixels trusted) and the other does given the other side's vectors
    mirrored and their confidence (new arrays)."""
    forward, backward = np.array(forward, np.float32), np.array(backward, np.float32)
    cf, cb = np.array(cf, np.float32), np.array(cb, np.float32)
    ys, xs, lab, n = _moving(np.asarray(labels))
    if n <= 1:
        return forward, backward, cf, cb
    ok_f = _trusted_share(lab, cf[ys, xs], n) >= TRUSTED_SHARE
    ok_b = _trusted_share(lab, cb[ys, xs], n) >= TRUSTED_SHARE
    for lost, kept, c_lost, c_kept, which in ((forward, backward, cf, cb, ~ok_f & ok_b),
                                              (backward, forward, cb, cf, ~ok_b & ok_f)):
        sel = which[lab]
        py, px = ys[sel], xs[sel]
        lost[py, px] = -kept[py, px]
        c_lost[py, px] = c_kept[py, px]
    return forward, backward, cf, cb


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
    ys, xs, lab, n = _moving(np.asarray(labels))
    if ys.size == 0:
        return conf
    lost = (_trusted_share(lab, conf[ys, xs], n) < TRUSTED_SHARE)[lab]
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
    ys, xs, lab, n = _moving(labels)
    c0 = conf[ys, xs]
    doubt = c0 < 1.0
    if not doubt.any():
        return out
    # as blob_confidence: a blob with too few trusted pixels is lost (0)
    lost = _trusted_share(lab, c0, n) < TRUSTED_SHARE
    c = np.where(lost[lab], np.float32(0.0), c0)
    order = np.argsort(lab, kind="stable")
    starts = np.searchsorted(lab[order], np.arange(n + 1))
    h, w = labels.shape
    r = LOCAL_RADIUS
    k = (2 * r + 1, 2 * r + 1)
    for b in np.unique(lab[doubt]):
        idx = order[starts[b]:starts[b + 1]]
        by, bx, cb = ys[idx], xs[idx], c[idx]
        v = out[by, bx]
        trusted = cb >= TRUSTED_LEVEL
        sel = cb < 1.0
        if not trusted.any():
            plausible = np.zeros((int(sel.sum()), 2), np.float32)
        else:
            # the mean of the trusted vectors within LOCAL_RADIUS of each doubted pixel, on the
            # blob's box (grown by the radius); the blob's median where too few are near
            y0, x0 = max(int(by.min()) - r, 0), max(int(bx.min()) - r, 0)
            y1, x1 = min(int(by.max()) + r + 1, h), min(int(bx.max()) + r + 1, w)
            wt = np.zeros((y1 - y0, x1 - x0), np.float32)
            vt = np.zeros((y1 - y0, x1 - x0, 2), np.float32)
            wt[by[trusted] - y0, bx[trusted] - x0] = 1.0
            vt[by[trusted] - y0, bx[trusted] - x0] = v[trusted]
            num = cv2.boxFilter(vt, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
            den = cv2.boxFilter(wt, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
            sy, sx = by[sel] - y0, bx[sel] - x0
            d = den[sy, sx]
            plausible = np.empty((int(sel.sum()), 2), np.float32)
            plausible[:] = np.median(v[trusted], axis=0)
            near = d >= LOCAL_SHARE * k[0] * k[1]
            plausible[near] = num[sy[near], sx[near]] / d[near][:, None]
        wgt = cb[sel][:, None]
        out[by[sel], bx[sel]] = wgt * v[sel] + (1.0 - wgt) * plausible
    return out


def _window(mask: np.ndarray, labels: np.ndarray) -> Optional[Tuple[slice, slice]]:
    """The box around the mask and the labelled pixels, grown by LOCAL_RADIUS + 1 (so that
    :func:`limit_field`'s neighbourhoods inside it are those of the whole frame); None when
    both are empty."""
    rows = np.flatnonzero(mask.any(axis=1) | labels.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0) | labels.any(axis=0))
    h, w = mask.shape
    g = LOCAL_RADIUS + 1
    return (slice(max(int(rows[0]) - g, 0), min(int(rows[-1]) + g + 1, h)),
            slice(max(int(cols[0]) - g, 0), min(int(cols[-1]) + g + 1, w)))


def limited_fields(display: np.ndarray, mask: np.ndarray, labels: np.ndarray,
                   forward: Optional[np.ndarray], next_display: Optional[np.ndarray],
                   backward: Optional[np.ndarray], prev_display: Optional[np.ndarray],
                   threshold: float, *,
                   next_backward: Optional[Tuple[np.ndarray, np.ndarray]] = None,
                   prev_forward: Optional[Tuple[np.ndarray, np.ndarray]] = None
                   ) -> Tuple[Optional[np.ndarray], Optional[np.ndarray], np.ndarray]:
    """(forward, backward, confidence) of a frame: each field limited by its own
    :func:`match_confidence` and, where given, its :func:`consistency_confidence`
    (:func:`limit_field`), and the lower of the two sides (what the cache keeps).
    next_backward / prev_forward: (field, moving mask) of frame i+1 towards i / of frame i-1
    towards i, optionally with a third item, the (H, W) bool pixels of frame i to check.
    Works on the box around the moving pixels (the fields are unchanged and the confidence 1
    outside it); returns new arrays."""
    mask = np.asarray(mask, bool)
    labels = np.asarray(labels)
    conf = np.ones(mask.shape, np.float32)
    win = _window(mask, labels)
    outs = [None if f is None else np.array(f, np.float32, copy=True) for f in (forward, backward)]
    if win is None:
        return outs[0], outs[1], conf
    org = (win[0].start, win[1].start)
    m, lab = mask[win], labels[win]
    fwd = None if forward is None else np.asarray(forward, np.float32)[win]
    bwd = None if backward is None else np.asarray(backward, np.float32)[win]
    disp = np.asarray(display)[win]
    ones = np.ones(m.shape, np.float32)
    cf = (match_confidence(disp, next_display, m, fwd, threshold, org)
          if next_display is not None else ones.copy())
    cb = (match_confidence(disp, prev_display, m, bwd, threshold, org)
          if prev_display is not None else ones.copy())
    cf = np.minimum(cf, radius_confidence(fwd, lab))
    cb = np.minimum(cb, radius_confidence(bwd, lab))
    for c, fld, other, nd in ((cf, fwd, next_backward, next_display),
                              (cb, bwd, prev_forward, prev_display)):
        if other is not None:
            at = m & (np.asarray(other[2], bool)[win] if len(other) > 2 else True)
            np.minimum(c, consistency_confidence(
                at, fld, other[0], other[1],
                displays=(display, nd) if nd is not None else None, threshold=threshold,
                origin=org), out=c)
    if fwd is not None and bwd is not None:
        cf = np.minimum(cf, off_frame_confidence(m, fwd, bwd, org, mask.shape))
        cb = np.minimum(cb, off_frame_confidence(m, bwd, fwd, org, mask.shape))
        fwd, bwd, cf, cb = mirror_lost(fwd, bwd, cf, cb, np.where(m, lab, 0))
    for out, fld, c in zip(outs, (fwd, bwd), (cf, cb)):
        if out is not None:
            out[win] = limit_field(fld, c, lab)
    conf[win] = np.minimum(blob_confidence(cf, lab), blob_confidence(cb, lab))
    return outs[0], outs[1], conf


#: a pixel whose colour stays within this many standard deviations of the footage's noise of
#: frame i's in its neighbour frames is held (the colour distance of two noisy samples of one
#: colour exceeds 4 sigma with probability ~3e-5) ...
HELD_K = 4.0
#: ... or within this much (display range: 8-bit quantisation, noise-free renders) ...
HELD_FLOOR = 2.0 / 255.0
#: ... and changes from HELD_SPAN times that (linear between)
HELD_SPAN = 2.0


def revealed(display: np.ndarray, neighbours: Sequence[Tuple[np.ndarray, Optional[np.ndarray]]],
             noise: float, where: np.ndarray,
             plate_display: Optional[np.ndarray] = None) -> np.ndarray:
    """(H, W) float32 in [0, 1]: how far the clean plate may show behind the smear at each
    pixel of ``where`` (1 elsewhere). A pixel whose colour the neighbour frames hold
    (:func:`core.segment.colour_distance` to frame i's at most ``t = max(HELD_K noise,
    HELD_FLOOR)`` in each) is one nothing left over the exposure: 0 (the static image there is
    the frame); from HELD_SPAN t on, 1; linear between. ``display``: frame i's
    :func:`core.segment.display_rgb`; ``neighbours``: (display of frame i-1 or i+1, the
    homography from frame i's pixels to its pixels or None for a still camera), at least one;
    noise: standard deviation of the footage's noise (display range). A neighbour pixel the
    camera brings from outside its frame says nothing (1). ``plate_display``: the clean plate
    (display-encoded, in frame i's view and exposure): where it agrees with the frame within the
    same tolerance either may fill, and the plate (a median: less noisy) is kept (1), the
    frame replacing it as far as they differ beyond that."""
    from .segment import colour_distance
    where = np.asarray(where, bool)
    out = np.ones(where.shape, np.float32)
    if not where.any() or not neighbours:
        return out
    ys, xs = np.nonzero(where)
    box = (slice(int(ys.min()), int(ys.max()) + 1), slice(int(xs.min()), int(xs.max()) + 1))
    h, w = where.shape
    t0 = max(HELD_K * float(noise), HELD_FLOOR)
    t1 = HELD_SPAN * t0
    cur = np.ascontiguousarray(np.asarray(display, np.float32)[box][..., :3])
    worst = np.zeros(cur.shape[:2], np.float32)
    for other, g in neighbours:
        other = np.asarray(other, np.float32)[..., :3]
        if g is None:
            d = colour_distance(cur, np.ascontiguousarray(other[box]))
        else:
            # frame i's pixel x seen in the neighbour at g x (the box's origin shifted in)
            x0, y0 = box[1].start, box[0].start
            shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
            m = np.asarray(g, np.float64) @ shift
            size = (cur.shape[1], cur.shape[0])
            warped = cv2.warpPerspective(np.ascontiguousarray(other), m, size,
                                         flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                         borderMode=cv2.BORDER_CONSTANT, borderValue=(-1, -1, -1))
            d = colour_distance(cur, warped)
            d[(warped < 0).any(axis=2)] = np.inf
        np.maximum(worst, d, out=worst)
    r = np.clip((worst - np.float32(t0)) / np.float32(t1 - t0), 0.0, 1.0).astype(np.float32)
    if plate_display is not None:
        dp = colour_distance(cur, np.ascontiguousarray(
            np.asarray(plate_display, np.float32)[box][..., :3]))
        differs = np.clip((dp - np.float32(t0)) / np.float32(t1 - t0), 0.0, 1.0)
        r = (1.0 - (1.0 - r) * differs).astype(np.float32)
    out[box] = np.where(where[box], r, np.float32(1.0))
    return out
