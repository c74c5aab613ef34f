"""Stages 3+4 for one ordered pair of frames: blob tracking, then flow correction.

Pipeline per ordered pair (a, b): blobs of both masks (:func:`core.segment.find_blobs`), rigid
blob tracking by NCC (:func:`core.track.track_blobs`), the per-pixel map V of the blob motions
(:func:`core.track.blob_field`), then the optical-flow correction of V
(:func:`core.flow.refine_field`); blobs no rigid motion explains start their flow from where
their silhouette went (:mod:`core.coarse`). The result is at a's pixels, **position in b minus
position in a**, pixels, x right / y down, zero outside mask_a. Forward fields are
estimate_motion(i, i+1), backward fields estimate_motion(i, i-1).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field, replace
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from .coherence import blob_radius, plausible_motions, plausible_parts
from .errors import LocusError
from .coarse import SmoothStart
from .flow import local_error, refine_field, to_gray8
from .segment import Blob, display_gray, find_blobs
from .settings import EstimateSettings
from .objects import PARTIAL, distinct, explained_share, fit_merged, group_motions, invert
from .track import BlobMotion, Prior, Target, blob_field, track_blobs, tracked_blobs

#: the blob field is extended this many pixels beyond each blob, so that the flow composition
#: V(x + r) can sample it just outside the mask (the field is still zeroed outside mask_a);
#: at least HOLD_RING
GROW = 8
#: margin in pixels around the moving pixels where the residual flow is computed
ROI_MARGIN = 24


@dataclass
class PairMotion:
    """Motion from frame a to frame b, at the pixels of frame a.

    field: (H, W, 2) float32, pixels, position in b minus position in a; zero outside mask_a.
    blobs: per-blob results of the tracker (for reports/debugging): list of
        core.track.BlobMotion.
    unexplained: labels (in a's label image) of tracked blobs that neither a rigid match nor
        the reverse tracking explains: their field is the flow's, started from where their
        silhouette went if it was found in b (a walker, a rolling ball), else from zero
        (typically an object leaving the frame, or vanishing, between a and b).
    rigid: every rigid motion a -> b the pair used (the matched blobs', and those fitted to
        merged blobs), for the neighbouring pairs to try (``estimate_motion(..., carry=)``).
    guessed: bool (H, W) or None: pixels of merged blobs that no motion explains (the part of
        the back object covered in b), given the motion of the nearest explained pixel; where
        the other side explains them, :func:`mirror_unexplained` mirrors it.
    objects: int32 (H, W) or None: a's blob labels with each merged blob split into the
        pixels of each of its motions (new labels above a's), the objects the confidence of
        the frame's vectors judges apart (``core.confidence.limited_fields``).
    partial: labels of matched blobs whose one motion explains under
        :data:`core.objects.PARTIAL` of them (another object may be merged into them: the
        motions of the frame's other pair are then worth trying, ``carry=``).
    started: the labels of ``unexplained`` whose silhouette was found in b (their flow
        started from there: a body no rigid motion explains, not one that left or vanished);
        :func:`mirror_unexplained` keeps their field.
    """

    field: np.ndarray
    blobs: list = field(default_factory=list)
    unexplained: List[int] = field(default_factory=list)
    rigid: list = field(default_factory=list)
    guessed: Optional[np.ndarray] = None
    objects: Optional[np.ndarray] = None
    partial: List[int] = field(default_factory=list)
    started: List[int] = field(default_factory=list)


@dataclass
class FrameData:
    """What estimate_motion derives from one frame and its mask, computed once per frame when
    the frame takes part in several pairs (forward and backward): see :func:`frame_data`.

    gray: (H, W) float32 display gray of the whole frame (0..1).
    gray8: (H, W) uint8 of the same (what the flow runs on; None where not computed yet).
    mask: bool (H, W) moving mask; labels: int32 (H, W) and blobs: core.segment.find_blobs(mask).
    tracks: the tracking of this frame's blobs into other frames (:func:`_track`), by the
    other frame's FrameData (a weak reference) and the tracker's options: a pair's reverse fill
    (b into a) and the reverse pair's own tracking are the same search, done once.
    searches: per other frame (a weak reference), the tracker's placement searches of this
    frame's blobs into it (``track_blobs(..., memo=)``: a tracking with priors repeats only
    what the priors change of the one without) and the parts of merged blobs tracked into it
    (``fit_merged(..., memo=)``).
    target(): the frame prepared for the tracker to search (its blobs' and the other frames').
    """

    gray: np.ndarray
    gray8: Optional[np.ndarray]
    mask: np.ndarray
    labels: np.ndarray
    blobs: List[Blob]
    tracks: Dict[int, List[Tuple[weakref.ref, dict, list]]] = field(default_factory=dict,
                                                              repr=False, compare=False)
    searches: Dict[int, Tuple[weakref.ref, Dict[str, dict]]] = field(
        default_factory=dict, repr=False, compare=False)
    _target: Optional[Target] = field(default=None, repr=False, compare=False)

    def target(self) -> Target:
        """This frame as the tracker searches it (:class:`core.track.Target`), made once."""
        if self._target is None:
            self._target = Target(self.gray, self.mask)
        return self._target


#: how many trackings of a frame into one other frame (with different options: priors or
#: none) are remembered
TRACKS_KEPT = 3


def _track(a: FrameData, b: FrameData, **options) -> list:
    """:func:`core.track.track_blobs` of a's blobs into b (``options``: its keyword arguments;
    None ones are left out), remembered on ``a`` for ``b`` and those options (the last
    TRACKS_KEPT option sets)."""
    options = {k: v for k, v in options.items() if v is not None}
    hits = [e for e in a.tracks.get(id(b), ()) if e[0]() is b]
    for hit in hits:
        if hit[1] == options:
            return list(hit[2])
    motions = track_blobs(a.gray, a.labels, a.blobs, b.gray, b.mask, b.blobs, **options,
                          target=b.target(), memo=_memo(a, b, "placements"))
    a.tracks = {k: v for k, v in a.tracks.items() if v and v[0][0]() is not None}
    a.tracks[id(b)] = hits[-(TRACKS_KEPT - 1):] + [(weakref.ref(b), dict(options), motions)]
    return list(motions)


def _memo(a: FrameData, b: FrameData, name: str) -> dict:
    """The dict ``name`` that ``a`` keeps for searches into ``b`` (:attr:`FrameData.searches`;
    dropped with b)."""
    a.searches = {k: v for k, v in a.searches.items() if v[0]() is not None}
    if id(b) not in a.searches or a.searches[id(b)][0]() is not b:
        a.searches[id(b)] = (weakref.ref(b), {})
    return a.searches[id(b)][1].setdefault(name, {})


def _reach(a: FrameData, mask_b: np.ndarray, priors: Optional[Mapping[int, Prior]] = None
           ) -> Dict[int, float]:
    """Per tracked blob of a, how far its centroid may have moved into b: its plausible radius
    (pixels, :func:`core.coherence.blob_radius`). The tracker searches no farther: a match
    beyond it would not be taken (:func:`core.coherence.plausible_motions`). Blobs without one
    (no prediction, silhouette not found) are searched over the whole frame."""
    chosen = tracked_blobs(a.blobs)
    out = {}
    for blob in a.blobs:
        if blob.label in chosen:
            r = blob_radius(a.labels, blob, mask_b, priors.get(blob.label) if priors else None)
            if r is not None:
                out[blob.label] = float(r)
    return out


def frame_data(frame: np.ndarray, mask: np.ndarray,
                  display: Optional[np.ndarray] = None) -> FrameData:
    """Per-frame data for :func:`estimate_motion` (``prep_a`` / ``prep_b``). frame: (H, W, 3|4)
    float32 linear; mask: bool (H, W); display: optional precomputed
    :func:`core.segment.display_rgb` of the frame (the gray is then its luma)."""
    from .segment import fast_luma
    mask = np.asarray(mask, bool)
    if display is not None:
        gray = fast_luma(display)
        np.minimum(np.maximum(gray, np.float32(0.0), out=gray), np.float32(1.0), out=gray)
    else:
        gray = display_gray(frame)
    if gray.shape != mask.shape:
        raise LocusError(f"frame_data: frame {frame.shape} and mask {mask.shape} differ in size")
    labels, blobs = find_blobs(mask)
    return FrameData(gray, to_gray8(gray), mask, labels, blobs)


def _grow_labels(labels: np.ndarray, radius: int,
                 boxes: Optional[Sequence[Tuple[int, int, int, int]]] = None) -> np.ndarray:
    """Labels grown into the background by ``radius`` px (where blobs meet, the larger label
    wins); blob pixels keep their own label. boxes: the bounding boxes (x, y, w, h, in labels'
    pixels) of every labelled region, if known: the dilation (a maximum over a disc) is then
    worked out around each only, the same labels."""
    if radius <= 0 or labels.max() == 0:
        return labels
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    if boxes is None:
        src = labels.astype(np.float32)  # exact for < 2**24 labels
        grown = cv2.dilate(src, k).astype(np.int32)
        return np.where(labels > 0, labels, grown).astype(np.int32)
    h, w = labels.shape
    grown = np.zeros((h, w), np.int32)
    for x, y, bw, bh in boxes:
        # every pixel within radius of the region, from the labels within radius of those
        x0, y0 = max(x - radius, 0), max(y - radius, 0)
        x1, y1 = min(x + bw + radius, w), min(y + bh + radius, h)
        cx0, cy0 = max(x0 - radius, 0), max(y0 - radius, 0)
        cx1, cy1 = min(x1 + radius, w), min(y1 + radius, h)
        d = cv2.dilate(labels[cy0:cy1, cx0:cx1].astype(np.float32), k)
        dst = grown[y0:y1, x0:x1]
        np.maximum(dst, d[y0 - cy0:y1 - cy0, x0 - cx0:x1 - cx0].astype(np.int32), out=dst)
    return np.where(labels > 0, labels, grown).astype(np.int32)


#: when every blob is matched the background is held (the warped image takes frame a's own
#: pixels) beyond this many pixels from mask_a, so that where the object went in b does not
#: disturb the flow; the ring in between keeps b warped by the extended blob field so that the
#: flow can still correct edges the rigid motion misses (non-rigid growth). Measured with DIS on
#: the benchmark's 3 %-growing object at 960x540 (forward, mean EPE on the object): ring 0 ->
#: 0.49 px, 4 -> 0.14 px, 8 -> 0.10 px; never holding -> 0.16 px (and worse tails).
#: None = never hold. The default of ``estimate_motion(..., hold_ring=)``.
HOLD_RING = 8


def _hold(mask_a: np.ndarray, box: Optional[tuple] = None, ring: Optional[int] = HOLD_RING):
    """Background to hold: beyond ``ring`` px of mask_a (None: nothing held). box: slices
    holding mask_a with a margin of at least ``ring`` (the dilation is then computed there
    only)."""
    if ring is None:
        return None
    if ring <= 0:
        return ~mask_a
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring + 1, 2 * ring + 1))
    if box is None:
        return ~cv2.dilate(mask_a.astype(np.uint8), k).astype(bool)
    out = np.ones(mask_a.shape, bool)
    out[box] = ~cv2.dilate(mask_a[box].astype(np.uint8), k).astype(bool)
    return out


def _roi(mask: Optional[np.ndarray], margin: int, blobs: Optional[list] = None,
         shape: Optional[tuple] = None) -> tuple:
    """(x, y, w, h) bounding box of a mask grown by margin, clipped to the frame; blobs: the
    mask's blobs (their bounding boxes then give it without scanning the mask; mask may then
    be None if shape (H, W) is given)."""
    h, w = mask.shape if shape is None else shape[:2]
    if blobs:
        xa = min(b.bbox[0] for b in blobs)
        ya = min(b.bbox[1] for b in blobs)
        xb = max(b.bbox[0] + b.bbox[2] for b in blobs) - 1
        yb = max(b.bbox[1] + b.bbox[3] for b in blobs) - 1
    else:
        ys, xs = np.nonzero(mask)
        xa, ya, xb, yb = int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())
    x0, y0 = max(int(xa) - margin, 0), max(int(ya) - margin, 0)
    x1, y1 = min(int(xb) + margin + 1, w), min(int(yb) + margin + 1, h)
    return x0, y0, x1 - x0, y1 - y0


#: a blob started from its silhouette's motion keeps the flow from zero instead when that
#: one's photometric error over the blob (:func:`core.flow.local_error`, mean) is below this
#: share of the started one's (clearly better: a merged blob of two objects moving apart).
#: Measured on the benchmark (mean EPE): the overlap scene's merged cards 10.3 px (never) ->
#: 9.3 px (0.7 or 1.0); 1.0 costs the figure 5.42 -> 5.50 px and thin 7.62 -> 7.94 px
PLAIN_BETTER = 0.7

#: share of an unmatched blob that the reverse tracking must explain for the blob to count as
#: explained (then the background is held during the flow correction)
REVERSE_COVER = 0.9

#: least silhouette NCC (:func:`core.coarse.silhouette_shift`) of a round blob's placement in b
#: for it to be tried as a rolling ball
MIN_ROUND_OVERLAP = 0.8


def _reverse_fill(sub: np.ndarray, box: tuple, grown: np.ndarray, unmatched: list,
                  a: FrameData, b: FrameData, rev: Optional[List[BlobMotion]] = None) -> List[int]:
    """Fallback for blobs of a that no rigid motion explains, typically two objects merged into
    one blob in a that are apart in b (they cross): track b's blobs into a, and give each pixel
    x of an unmatched blob the motion of the b-blob whose moved footprint covers it,
    ``V(x) = T^-1(x) - x``. Fills ``sub`` (the flow's start over ``box``, box coordinates like
    ``grown``) in place; returns the labels of the unmatched blobs covered to REVERSE_COVER. a, b: the two frames' gray, mask,
    labels and blobs; rev: the matched motions of b's blobs into a (tracked here if None)."""
    labels_a, labels_b = a.labels, b.labels
    if rev is None:
        rev = _reverse_motions(a, b)
    if not rev:
        return []
    y0, x0 = box[0].start, box[1].start
    todo = np.isin(grown, unmatched)
    done = np.zeros_like(todo)
    ys, xs = np.nonzero(todo)
    px, py = (xs + x0).astype(np.float64), (ys + y0).astype(np.float64)
    hb, wb = labels_b.shape
    for m in rev:
        c, s = np.cos(m.angle), np.sin(m.angle)
        cx, cy = m.centroid
        tx, ty = m.translation
        # position in b of a's pixel under the inverse of b-blob m's motion into a
        ux, uy = px - cx - tx, py - cy - ty
        bx, by = c * ux + s * uy + cx, -s * ux + c * uy + cy
        ix, iy = np.rint(bx).astype(np.int64), np.rint(by).astype(np.int64)
        inside = (ix >= 0) & (ix < wb) & (iy >= 0) & (iy < hb)
        hit = np.zeros_like(inside)
        hit[inside] = labels_b[iy[inside], ix[inside]] == m.label
        hit &= ~done[ys, xs]
        sub[ys[hit], xs[hit], 0] = (bx - px)[hit]
        sub[ys[hit], xs[hit], 1] = (by - py)[hit]
        done[ys[hit], xs[hit]] = True
    la = labels_a[box]
    covered = []
    for lab in unmatched:
        core = la == lab
        if core.any() and float(done[core].mean()) >= REVERSE_COVER:
            covered.append(lab)
    return covered


def _coarse_motions(labels: List[int], a: FrameData, mask_b: np.ndarray, gray_b: np.ndarray
                    ) -> List[Tuple[BlobMotion, Optional[SmoothStart]]]:
    """Where the flow of the blobs ``labels`` (that no rigid motion explains) starts: the
    translation of their silhouette (:func:`core.coarse.silhouette_shift`, at least
    MIN_OVERLAP; blobs not found in b are left out), and, where it explains the blob better
    than that translation (lower mean gray difference to b sampled where it points), the
    smooth field fitted to the blob's texture matches (:func:`core.coarse.texture_start`;
    None where there is none or it does no better)."""
    from .coarse import MIN_OVERLAP, silhouette_shift, texture_start
    out = []
    for blob in a.blobs:
        if blob.label not in labels:
            continue
        s = silhouette_shift(a.labels, blob, mask_b)
        if s is None or s.score < MIN_OVERLAP:
            continue
        m = BlobMotion(blob.label, 0.0, s.translation, blob.centroid, s.score, True)
        smooth = texture_start(a.gray, gray_b, a.labels, blob, mask_b, s.translation)
        start = None
        if smooth is not None:
            bx, by, bw, bh = blob.bbox
            ys, xs = np.mgrid[by:by + bh, bx:bx + bw].astype(np.float32)
            inside = a.labels[by:by + bh, bx:bx + bw] == blob.label
            field = smooth.at(xs, ys)
            flat = np.empty_like(field)
            flat[...] = s.translation

            def err(v: np.ndarray) -> float:
                got = cv2.remap(gray_b, xs + v[..., 0], ys + v[..., 1], cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
                return float(np.abs(got - a.gray[by:by + bh, bx:bx + bw])[inside].mean())
            if err(field) < err(flat):
                start = smooth
        out.append((m, start))
    return out


def _extend(grown: np.ndarray, moves: List[BlobMotion], blobs: List[Blob],
            mask_b: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Labels (box coordinates) grown further where b's mask, taken back to a by a blob's
    motion, lies outside the grown blobs (a limb that moved further than the body's motion
    says), and that moved-back mask. moves: motions in box coordinates; blobs: a's blobs (their
    boxes bound where b's mask counts for each); mask_b: b's mask in the box. Where a pixel of
    frame a lands in b under ``T(x) = R (x - c) + c + t`` inside b's mask, T's blob may reach it
    (grown by GROW); pixels already labelled keep their label."""
    bh, bw = grown.shape
    ext = grown.copy()
    back_all = np.zeros((bh, bw), bool)
    src = np.ascontiguousarray(mask_b, np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * GROW + 1, 2 * GROW + 1))
    boxes = {b.label: b.bbox for b in blobs}
    for m in moves:
        if m.label not in boxes:
            continue
        c, s = np.cos(m.angle), np.sin(m.angle)
        cx, cy = m.centroid
        tx, ty = m.translation
        # only b's mask around the blob's own box counts (not other objects'): the rest is
        # worked out in that window only
        x, y, w, h = boxes[m.label]
        wy0, wx0 = max(y - 2 * GROW, 0), max(x - 2 * GROW, 0)
        wy1, wx1 = min(max(y + h + 2 * GROW, 0), bh), min(max(x + w + 2 * GROW, 0), bw)
        if wy1 <= wy0 or wx1 <= wx0:
            continue
        # back(x) = mask_b(T(x)), T(x) = R x + (c + t - R c); warped over the whole box (the
        # nearest-pixel warp of the window alone rounds a few edge pixels otherwise)
        mat = np.float32([[c, -s, cx + tx - (c * cx - s * cy)],
                          [s, c, cy + ty - (s * cx + c * cy)]])
        back = cv2.warpAffine(src, mat, (bw, bh), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=0)[wy0:wy1, wx0:wx1]
        if not back.any():
            continue
        # the dilation spreads GROW px beyond the window at most: worked out there
        gy0, gx0 = max(wy0 - GROW, 0), max(wx0 - GROW, 0)
        gy1, gx1 = min(wy1 + GROW, bh), min(wx1 + GROW, bw)
        pad = np.zeros((gy1 - gy0, gx1 - gx0), np.uint8)
        pad[wy0 - gy0:wy1 - gy0, wx0 - gx0:wx1 - gx0] = back
        sub = ext[gy0:gy1, gx0:gx1]
        near = cv2.dilate(pad, k).astype(bool) & (sub == 0)
        sub[near] = m.label
        back_all[wy0:wy1, wx0:wx1] |= back > 0
    return ext, back_all


def _reverse_motions(a: FrameData, b: FrameData) -> List[BlobMotion]:
    """The matched rigid motions of b's blobs into a (b -> a)."""
    return [m for m in plausible_motions(_track(b, a, reach=_reach(b, a.mask)), b.labels,
                                         b.blobs, a.mask)
            if m.matched]


def _merged_fill(sub_init: np.ndarray, box: tuple, grown: np.ndarray,
                 motions: List[BlobMotion], a: FrameData, b: FrameData, unmatched: Sequence[int],
                 rev: List[BlobMotion], carry: Sequence[BlobMotion], used: list,
                 guessed: np.ndarray, splits: list) -> List[int]:
    """Several rigid motions for blobs of a that one does not explain: objects merged into one
    blob (:func:`core.objects.fit_merged`). An unmatched blob is tried with the motions
    ``carry`` (a -> b, from the neighbouring pairs), b's blobs tracked into a (``rev``,
    inverted), then the tracker's own best match of it; a matched blob with a carried motion
    of another object inside its box (two objects merged, the tracker matching the larger) with
    its own match and those, and only a fit of two motions or more counts (it is then marked
    unmatched in ``motions``: its one rigid motion is not the blob's). Fills ``sub_init`` (the
    flow's start over ``box``, box coordinates like ``grown``) in place on each fitted blob and
    its grown ring (the ring takes the motion of the nearest blob pixel); appends the motions
    used to ``used``, marks the pixels no motion explains in ``guessed`` (bool, ``box``'s
    shape) and appends to ``splits`` each fitted blob's ``(bbox, choice, first label)``: its
    pixels of motion k take the new label ``first + k`` (:func:`_split_objects`); returns the
    labels fitted."""
    y0, x0 = box[0].start, box[1].start
    inverted = [invert(m) for m in rev]
    fitted = []
    next_label = None
    for k, m in enumerate(motions):
        blob = next((bl for bl in a.blobs if bl.label == m.label), None)
        if blob is None:
            continue
        if m.label in unmatched:
            # one motion alone is a non-rigid body's (left to the flow's smooth start); its
            # parts are searched within the blob's plausible radius (plausible_parts below)
            fit = fit_merged(a.gray, a.labels, blob, b.gray, b.mask, b.blobs,
                             list(carry) + inverted, m, split=True,
                             reach=blob_radius(a.labels, blob, b.mask), target=b.target(),
                             memo=_memo(a, b, "parts"))
        elif m.matched and carry:
            bx, by, bw, bh = blob.bbox
            others = [c for c in carry if bx <= c.centroid[0] < bx + bw
                      and by <= c.centroid[1] < by + bh and distinct(c, m, blob)]
            if not others:
                continue
            fit = fit_merged(a.gray, a.labels, blob, b.gray, b.mask, b.blobs, [m] + others,
                             peels=0, split=True, memo=_memo(a, b, "parts"))
            if fit is not None:
                motions[k] = replace(m, matched=False)
        else:
            continue
        if fit is None:
            continue
        choice, ok, fld, fitted_motions = fit
        if not plausible_parts(a.labels, blob, b.mask, fitted_motions):
            motions[k] = m   # a part fitted far from where the blob's silhouette went
            continue
        used += fitted_motions
        bx, by, bw, bh = blob.bbox
        guessed[by - y0:by - y0 + bh, bx - x0:bx - x0 + bw] |= (choice >= 0) & ~ok
        if next_label is None:
            next_label = int(a.labels.max()) + 1
        splits.append((blob.bbox, choice, next_label))
        next_label += len(fitted_motions)
        # the blob's grown ring (box coordinates), inside the blob's box grown by GROW
        gx0, gy0 = max(bx - x0 - GROW, 0), max(by - y0 - GROW, 0)
        gx1 = min(bx - x0 + bw + GROW, grown.shape[1])
        gy1 = min(by - y0 + bh + GROW, grown.shape[0])
        region = grown[gy0:gy1, gx0:gx1] == m.label
        inside = np.zeros_like(region)
        sub_sel = a.labels[by:by + bh, bx:bx + bw] == m.label
        iy0, ix0 = by - y0 - gy0, bx - x0 - gx0
        inside[iy0:iy0 + bh, ix0:ix0 + bw] = sub_sel
        big = np.zeros(region.shape + (2,), np.float32)
        big[iy0:iy0 + bh, ix0:ix0 + bw][sub_sel] = fld[sub_sel]
        ring = region & ~inside
        if ring.any():
            _, near = cv2.distanceTransformWithLabels((~inside).astype(np.uint8), cv2.DIST_L2,
                                                      5, labelType=cv2.DIST_LABEL_PIXEL)
            oy, ox = np.nonzero(inside)
            idx = near[ring] - 1
            big[ring] = big[oy[idx], ox[idx]]
        dst = sub_init[gy0:gy1, gx0:gx1]
        dst[region] = big[region]
        fitted.append(m.label)
    return fitted


def _fill_starts(init: np.ndarray, box: tuple, grown: np.ndarray, matched: List[BlobMotion],
                 starts: List[Tuple[BlobMotion, Optional[SmoothStart]]], blobs: List[Blob],
                 mask_b: np.ndarray) -> np.ndarray:
    """The start of the flow beyond the blobs' grown pixels, and of the started blobs: every
    blob's motion (``matched``: rigid, box coordinates; and the started blobs' translations)
    reaches where b's mask lands when taken back by it (:func:`_extend`); a started blob's
    pixels that nothing filled take its smooth start, or its translation. Fills ``init`` in
    place; returns the moved-back mask of b (box coordinates)."""
    y0, x0 = box[0].start, box[1].start
    moves = matched + [replace(m, centroid=(m.centroid[0] - x0, m.centroid[1] - y0))
                       for m, _ in starts]
    boxed = [replace(b, bbox=(b.bbox[0] - x0, b.bbox[1] - y0) + tuple(b.bbox[2:])) for b in blobs]
    ext, back = _extend(grown, moves, boxed, mask_b[box])
    sub = init[box]
    wider = ext != grown
    sub[wider] = blob_field(np.where(wider, ext, 0), moves)[wider]
    for m, start in starts:
        fill = (ext == m.label) & ~sub.any(axis=-1)
        if start is None:
            sub[fill] = m.translation
        else:
            fy, fx = np.nonzero(fill)
            sub[fy, fx] = start.at(fx + np.float32(x0), fy + np.float32(y0))
    return back


def _prefer_plain(init: np.ndarray, plain: np.ndarray, a8: np.ndarray, b8: np.ndarray,
                  roi: tuple, labels_a: np.ndarray, started: set) -> None:
    """A started blob takes the flow from zero (``plain``) instead of its started flow
    (``init``) when that one matches b clearly better over the blob's pixels (mean
    :func:`core.flow.local_error` below PLAIN_BETTER of the started one's). roi: (x, y, w, h)
    holding the started blobs (:func:`_started_roi`). In place."""
    x, y, rw, rh = roi
    win = (slice(y, y + rh), slice(x, x + rw))
    e_plain, e_start = local_error(a8, b8, plain, win), local_error(a8, b8, init, win)
    la = labels_a[win]
    sub, alt = init[win], plain[win]
    for lab in started:
        sel = la == lab
        if sel.any() and float(e_plain[sel].mean()) < PLAIN_BETTER * float(e_start[sel].mean()):
            sub[sel] = alt[sel]


def _roll_balls(init: np.ndarray, a: FrameData, gray_b: np.ndarray, a8: np.ndarray,
                b8: np.ndarray, mask_b: np.ndarray, grown: np.ndarray, box: tuple,
                method: str) -> List[int]:
    """Round blobs tried as balls rolling without slipping (:class:`core.coarse.RollingStart`,
    from where the silhouette went): the flow is run again from that start, and the blob takes
    it where its texture then matches b clearly better than under the field it has
    (:func:`core.coarse.contrast_error` on the ball's face below ROLL_BETTER of the current
    one's). A periodic texture (a checker turned by about one period) looks as it did when the
    ball slides with its silhouette; the turning texture is what the physics of a ball on its
    support says, and the contrast-normalised error tells it from the slide where the shading
    (which stays with the light) does not. init: the refined field (in place); grown: a's labels
    grown by GROW in box coordinates. Returns the labels that took the rolling field."""
    from .coarse import (FACE, FLOW_SIGMA, ROLL_BETTER, RollingStart, contrast_error,
                         contrast_gray8, round_silhouette, silhouette_shift)
    h, w = init.shape[:2]
    y0, x0 = box[0].start, box[1].start
    rolled = []
    for blob in a.blobs:
        disc = round_silhouette(a.labels, blob)
        if disc is None:
            continue
        s = silhouette_shift(a.labels, blob, mask_b)
        if s is None or s.score < MIN_ROUND_OVERLAP or math.hypot(*s.translation) < 2.0:
            continue
        roll = RollingStart(disc[0], disc[1], s.translation)
        near = grown == blob.label
        ys, xs = np.nonzero(near)
        start = init.copy()
        start[ys + y0, xs + x0] = roll.at(xs + np.float32(x0), ys + np.float32(y0))
        bx, by, bw, bh = blob.bbox
        tx, ty = s.translation
        rx0, ry0 = int(min(bx, bx + tx)) - ROI_MARGIN, int(min(by, by + ty)) - ROI_MARGIN
        rx1 = int(math.ceil(max(bx + bw, bx + bw + tx))) + ROI_MARGIN
        ry1 = int(math.ceil(max(by + bh, by + bh + ty))) + ROI_MARGIN
        rx0, ry0, rx1, ry1 = max(rx0, 0), max(ry0, 0), min(rx1, w), min(ry1, h)
        # the flow runs on the texture's contrast alone (the shading stays with the light)
        pad = int(3 * FLOW_SIGMA) + 2
        cx0, cy0 = max(rx0 - pad, 0), max(ry0 - pad, 0)
        crop = (slice(cy0, min(ry1 + pad, h)), slice(cx0, min(rx1 + pad, w)))
        na, nb = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
        na[crop], nb[crop] = contrast_gray8(a.gray[crop]), contrast_gray8(gray_b[crop])
        alt = refine_field(na, nb, start, method, roi=(rx0, ry0, rx1 - rx0, ry1 - ry0),
                           keep_better=False)
        win = (slice(by, by + bh), slice(bx, bx + bw))
        gy, gx = np.mgrid[by:by + bh, bx:bx + bw].astype(np.float32)
        face = (a.labels[win] == blob.label) & (
            np.hypot(gx - disc[0][0], gy - disc[0][1]) < FACE * disc[1])
        if not face.any():
            continue

        def err(v: np.ndarray) -> float:
            sub = v[win]
            wb = cv2.remap(gray_b, gx + sub[..., 0], gy + sub[..., 1], cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
            return contrast_error(a.gray[win], wb, face)
        if err(alt) < ROLL_BETTER * err(init):
            init[ys + y0, xs + x0] = alt[ys + y0, xs + x0]
            rolled.append(blob.label)
    return rolled


def _started_roi(blobs: List[Blob], coarse: List[BlobMotion], shape: tuple) -> tuple:
    """(x, y, w, h): the boxes of the started blobs and of where their silhouettes went,
    grown by ROI_MARGIN and clipped to the frame (where their flow from zero is computed)."""
    shift = {m.label: m.translation for m in coarse}
    xa = ya = float("inf")
    xb = yb = float("-inf")
    for b in blobs:
        if b.label not in shift:
            continue
        x, y, bw, bh = b.bbox
        tx, ty = shift[b.label]
        xa, ya = min(xa, x, x + tx), min(ya, y, y + ty)
        xb, yb = max(xb, x + bw, x + bw + tx), max(yb, y + bh, y + bh + ty)
    x0, y0 = max(int(xa) - ROI_MARGIN, 0), max(int(ya) - ROI_MARGIN, 0)
    x1 = min(int(math.ceil(xb)) + ROI_MARGIN, shape[1])
    y1 = min(int(math.ceil(yb)) + ROI_MARGIN, shape[0])
    return x0, y0, x1 - x0, y1 - y0


@dataclass(eq=False)
class TrackedPair:
    """The first stage of :func:`estimate_motion` for one ordered pair (what the priors act
    on): the blobs of a tracked into b, implausible matches dropped, the parts of one object
    sharing one motion (``motions``), and the blob field they give in ``box``
    (``start``, box coordinates, a little beyond each blob). What follows depends on these
    motions and the carried ones only (:func:`explain_pair`), so two estimates whose priors
    lead to the same ``motions`` give the same result. ``empty``: mask_a has no pixel (the
    pair's motion is zero)."""

    settings: EstimateSettings
    a: FrameData
    b: FrameData
    box: Tuple[slice, slice]
    motions: List[BlobMotion]
    grown: np.ndarray
    start: np.ndarray
    hold_ring: Optional[int] = HOLD_RING
    empty: bool = False

    def key(self) -> tuple:
        """What the rest of the estimate depends on besides the carried motions: the motions
        (exactly, by their repr)."""
        return tuple(repr(m) for m in self.motions)


@dataclass(eq=False)
class ExplainedPair:
    """The second stage of :func:`estimate_motion`: which blobs the rigid motions (own,
    carried, reverse) explain, before the flow. ``blobs``, ``unexplained``, ``rigid``,
    ``partial`` are :class:`PairMotion`'s, ``guessed`` its over ``tracked.box`` (box
    coordinates), ``objects`` what makes its: the fitted blobs' (bbox, choice, first label)
    (:func:`_split_objects`; None where nothing was fitted); ``init`` the start of the flow
    over ``tracked.box`` (box coordinates), used up by :func:`finish_pair`. Only finished
    estimates are made into full-frame planes."""

    tracked: TrackedPair
    init: Optional[np.ndarray]
    blobs: list
    unexplained: List[int]
    rigid: list
    guessed: Optional[np.ndarray]
    objects: Optional[list]
    partial: List[int]


def track_pair(frame_a: np.ndarray, mask_a: np.ndarray, frame_b: np.ndarray,
               mask_b: np.ndarray, settings: EstimateSettings, *,
               prep_a: Optional[FrameData] = None,
               prep_b: Optional[FrameData] = None,
               hold_ring: Optional[int] = HOLD_RING,
               priors: Optional[Mapping[int, Prior]] = None) -> TrackedPair:
    """The tracking stage of :func:`estimate_motion` (its arguments but ``carry``)."""
    settings.validate()
    mask_a = np.asarray(mask_a, bool)
    mask_b = np.asarray(mask_b, bool)
    h, w = mask_a.shape
    if frame_a.shape[:2] != (h, w) or frame_b.shape[:2] != (h, w) or mask_b.shape != (h, w):
        raise LocusError(f"estimate_motion: frames and masks differ in size "
                         f"({frame_a.shape}, {frame_b.shape}, {mask_a.shape}, {mask_b.shape})")
    if not mask_a.any():
        none = np.zeros((0, 0), np.int32)
        fd = FrameData(np.zeros((h, w), np.float32), None, mask_a, none, [])
        return TrackedPair(settings, fd, fd, (slice(0, 0), slice(0, 0)), [], none,
                           np.zeros((0, 0, 2), np.float32), hold_ring, True)
    for prep in (prep_a, prep_b):
        if prep is not None and prep.gray.shape != (h, w):
            raise LocusError(f"estimate_motion: prepared frame is {prep.gray.shape}, "
                             f"frames are {(h, w)}")
    labels_a, blobs_a = (prep_a.labels, prep_a.blobs) if prep_a is not None else find_blobs(mask_a)
    labels_b, blobs_b = (prep_b.labels, prep_b.blobs) if prep_b is not None else find_blobs(mask_b)
    # everything below happens inside the box around both masks (+ margins)
    x0, y0, bw, bh = _roi(None, ROI_MARGIN + GROW + 8, list(blobs_a) + list(blobs_b), (h, w))
    box = (slice(y0, y0 + bh), slice(x0, x0 + bw))

    def side(frame: np.ndarray, prep: Optional[FrameData]):
        if prep is not None:
            return prep.gray, prep.gray8
        gray = np.zeros((h, w), np.float32)
        gray[box] = display_gray(frame[box])
        return gray, None

    gray_a, g8_a = side(frame_a, prep_a)
    gray_b, g8_b = side(frame_b, prep_b)
    # the prepared frames (with their remembered tracking), else this pair's own
    fa = prep_a if prep_a is not None else FrameData(gray_a, g8_a, mask_a, labels_a, blobs_a)
    fb = prep_b if prep_b is not None else FrameData(gray_b, g8_b, mask_b, labels_b, blobs_b)
    if fa.mask is not mask_a and not np.array_equal(fa.mask, mask_a):
        fa = FrameData(gray_a, g8_a, mask_a, labels_a, blobs_a)
    if fb.mask is not mask_b and not np.array_equal(fb.mask, mask_b):
        fb = FrameData(gray_b, g8_b, mask_b, labels_b, blobs_b)
    motions = _track(fa, fb, priors=priors, reach=_reach(fa, mask_b, priors))
    # a match that moves a blob much farther than its prediction or its silhouette says (a
    # walker matched to another walker) is not taken
    motions = plausible_motions(motions, labels_a, blobs_a, mask_b, priors)
    # blobs that move as one (parts of one object) share one rigid motion
    motions = group_motions(gray_a, labels_a, blobs_a, gray_b, mask_b, motions)
    # V in box coordinates (centroids shifted), a little beyond each blob
    local = [replace(m, centroid=(m.centroid[0] - x0, m.centroid[1] - y0)) for m in motions]
    grown = _grow_labels(labels_a[box], GROW,
                         [(bl.bbox[0] - x0, bl.bbox[1] - y0) + tuple(bl.bbox[2:])
                          for bl in blobs_a])
    return TrackedPair(settings, fa, fb, box, motions, grown, blob_field(grown, local), hold_ring)


def explain_pair(t: TrackedPair, carry: Sequence[BlobMotion] = ()) -> ExplainedPair:
    """The stage of :func:`estimate_motion` after the tracking, before the flow: merged
    blobs fitted with several motions (``carry`` among them), the reverse fill."""
    fa, fb, box = t.a, t.b, t.box
    if t.empty:
        return ExplainedPair(t, None, [], [], [], None, None, [])
    labels_a, blobs_a, blobs_b = fa.labels, fa.blobs, fb.blobs
    motions = list(t.motions)
    sub = t.start.copy()     # the flow's start over the box (box coordinates)
    grown = t.grown
    # blobs the tracker left out (too many, too small: a poor plate's slivers) get no reverse
    # fill; they are the flow's alone, so the background is not held then (the flow must see
    # where they went in b). Measured on bench.speed's shot with the 30-frame median plate
    # (~40 blobs, forward EPE on the object): holding 4.0 px, not holding 1.15 px.
    tracked = tracked_blobs(blobs_a)
    unmatched = [m.label for m in motions if not m.matched and m.label in tracked]
    fitted: List[BlobMotion] = []
    guessed = np.zeros(grown.shape, bool)
    rev = _reverse_motions(fa, fb) if unmatched and blobs_b else []
    # merged blobs: several motions, each pixel the one that explains it
    splits: list = []
    covered = _merged_fill(sub, box, grown, motions, fa, fb, unmatched, rev, carry, fitted,
                           guessed, splits)
    rest = [lab for lab in unmatched if lab not in covered]
    if rest and rev:
        covered += _reverse_fill(sub, box, grown, rest, fa, fb, rev)
    unexplained = [lab for lab in unmatched if lab not in covered]
    rigid = [m for m in motions if m.matched] + fitted
    by_label = {bl.label: bl for bl in blobs_a}
    partial = [m.label for m in motions if m.matched and m.label not in covered
               and explained_share(fa.gray, labels_a, by_label[m.label], fb.gray, fb.mask, m)
               < PARTIAL]
    return ExplainedPair(t, sub, motions, unexplained, rigid, guessed if fitted else None,
                         splits if fitted else None, partial)


def _split_objects(labels: np.ndarray, splits: list) -> np.ndarray:
    """A copy of a's blob labels with each fitted blob split into its motions' pixels
    (``_merged_fill``'s ``splits``: (bbox, choice, first label))."""
    objects = labels.copy()
    for (bx, by, bw, bh), choice, first in splits:
        sub = objects[by:by + bh, bx:bx + bw]
        on = choice >= 0
        sub[on] = first + choice[on]
    return objects


def finish_pair(e: ExplainedPair) -> PairMotion:
    """The last stage of :func:`estimate_motion`: the flow correction of ``e.init`` (used up:
    call once per :class:`ExplainedPair`)."""
    t = e.tracked
    fa, fb, box, settings = t.a, t.b, t.box, t.settings
    h, w = fa.mask.shape
    field_out = np.zeros((h, w, 2), np.float32)
    if t.empty:
        return PairMotion(field_out, [])
    if e.init is None:
        raise LocusError("finish_pair: this estimate was finished already")
    init = np.zeros((h, w, 2), np.float32)
    init[box], e.init = e.init, None
    mask_a, mask_b, labels_a, blobs_a = fa.mask, fb.mask, fa.labels, fa.blobs
    gray_a, gray_b, g8_a, g8_b = fa.gray, fb.gray, fa.gray8, fb.gray8
    y0, x0 = box[0].start, box[1].start
    bh, bw = box[0].stop - y0, box[1].stop - x0
    local = [replace(m, centroid=(m.centroid[0] - x0, m.centroid[1] - y0)) for m in t.motions]
    unexplained, motions, grown = e.unexplained, t.motions, t.grown
    tracked = tracked_blobs(blobs_a)
    # what no rigid motion explains starts the flow from where its silhouette went; every
    # blob's flow may reach where b's mask lands when taken back by the blob's motion
    starts = (_coarse_motions(unexplained, fa, mask_b, gray_b)
              if unexplained and fb.blobs and settings.flow != "none" else [])
    coarse = [m for m, _ in starts]
    started = {m.label for m in coarse}
    explained = all(lab in started for lab in unexplained)
    if len(tracked) < len(blobs_a):
        explained = False
    plain = init.copy() if starts else None  # no start: the flow from zero, as a fallback
    back = (_fill_starts(init, box, grown, [m for m in local if m.matched], starts, blobs_a,
                         mask_b) if settings.flow != "none" and motions else None)
    if settings.flow != "none":
        if motions and explained:
            near = mask_a.copy()
            near[box] |= back
            roi = _roi(near, ROI_MARGIN)
            hold = _hold(near, box, t.hold_ring)
        else:
            roi = (x0, y0, bw, bh)
            hold = None
        a8 = to_gray8(gray_a) if g8_a is None else g8_a
        b8 = to_gray8(gray_b) if g8_b is None else g8_b
        init = refine_field(a8, b8, init, settings.flow, roi=roi, hold=hold)
        if plain is not None:
            # a start from one motion misleads the flow where the blob holds several (two
            # objects merged): the flow from zero may do better there
            sroi = _started_roi(blobs_a, coarse, (h, w))
            plain = refine_field(a8, b8, plain, settings.flow, roi=sroi)
            _prefer_plain(init, plain, a8, b8, sroi, labels_a, started)
        # a round blob may be a ball rolling: its texture turns inside the silhouette
        _roll_balls(init, fa, gray_b, a8, b8, mask_b, grown, box, settings.flow)
    field_out[box] = np.where(mask_a[box][..., None], init[box], np.float32(0.0))
    guessed = None
    if e.guessed is not None:
        guessed = np.zeros((h, w), bool)
        guessed[box] = e.guessed
    objects = None if e.objects is None else _split_objects(labels_a, e.objects)
    return PairMotion(field_out, e.blobs, e.unexplained, e.rigid, guessed, objects,
                      e.partial, sorted(started))


def estimate_motion(frame_a: np.ndarray, mask_a: np.ndarray, frame_b: np.ndarray,
                    mask_b: np.ndarray, settings: EstimateSettings, *,
                    prep_a: Optional[FrameData] = None,
                    prep_b: Optional[FrameData] = None,
                    hold_ring: Optional[int] = HOLD_RING,
                    priors: Optional[Mapping[int, Prior]] = None,
                    carry: Sequence[BlobMotion] = ()) -> PairMotion:
    """Track the blobs of a into b (rotation + translation by NCC over b's moving image within
    each blob's plausible radius, the whole of it where that is not known, off-screen positions
    included), build the per-pixel field V, warp, and refine it with
    the optical flow ``settings.flow``. frame_*: (H, W, 3|4) float32 linear RGB(A); mask_*: bool
    (H, W), where the object is in each frame.

    Blobs without a convincing match (two objects merged into one blob, say) are explained from
    the other side when possible: b's blobs are tracked into a and each such pixel takes the
    inverse motion of the b-blob whose moved footprint covers it. What is still unexplained (a
    walker, cloth, a rolling ball) starts its flow from where its silhouette went, or from a
    smooth field fitted to its texture's matches (:mod:`core.coarse`), and keeps the flow from
    zero instead where that one matches b clearly better (PLAIN_BETTER); a blob not found in b
    gets V = 0 and is left to the flow alone (the flow is then computed over the box around
    both masks, without holding the background). Only the box
    around both masks is converted to gray and flowed, so the cost follows the moving area.
    Returns a :class:`PairMotion` whose field is zero outside mask_a.

    prep_a / prep_b: optional :func:`frame_data` results of (frame_a, mask_a) / (frame_b,
    mask_b), so that a frame's gray and blobs are computed once for its forward and backward
    pairs (the frames and masks are then not re-read). hold_ring: when every blob is
    explained, the background beyond this many pixels of mask_a is held during the flow
    correction (None: never; see :data:`HOLD_RING`). priors: per label of a, the motion the
    neighbouring frames predict (:func:`core.coherence.opposite_prior`), for the tracker to prefer
    between candidates of similar score.
    carry: rigid motions a -> b worked out for the neighbouring pairs (:func:`core.objects.carry`),
    tried on blobs that no single motion explains: an object's motion from the frames where it
    was a blob of its own, while it is merged with another.
    """
    return finish_pair(explain_pair(track_pair(frame_a, mask_a, frame_b, mask_b, settings,
                                               prep_a=prep_a, prep_b=prep_b,
                                               hold_ring=hold_ring, priors=priors), carry))


def gray8_of(prep: FrameData) -> np.ndarray:
    """The frame's 8-bit display gray (computed from its gray where not yet)."""
    return to_gray8(prep.gray) if prep.gray8 is None else prep.gray8


def side_error(a8: np.ndarray, b8: np.ndarray, box: Tuple[slice, slice], sel: np.ndarray,
               vectors: np.ndarray) -> float:
    """Mean absolute difference of 8-bit gray between frame a at the pixels ``sel`` (bool, of
    ``box``'s shape) and frame b sampled (bilinear) where ``vectors`` ((N, 2) pixels, a -> b,
    in the order of ``np.nonzero(sel)``) point."""
    ys, xs = box
    gy, gx = np.mgrid[ys, xs].astype(np.float32)
    gx[sel] += vectors[:, 0]
    gy[sel] += vectors[:, 1]
    wb = cv2.remap(b8, gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return float(cv2.absdiff(np.ascontiguousarray(a8[box]), wb)[sel].mean())


#: keeps_own(forward, label, box, sel, own, mirrored) -> bool: whether a started blob keeps its
#: own vectors (N, 2) on ``sel`` (of ``box``) rather than the other side's mirrored ones
Judge = Callable[[bool, int, Tuple[slice, slice], np.ndarray, np.ndarray, np.ndarray], bool]


def mirror_unexplained(forward: Optional[PairMotion], backward: Optional[PairMotion],
                       labels: np.ndarray, keeps_own: Optional[Judge] = None) -> None:
    """Constant velocity where one side of a frame has no explanation: a blob that is
    unexplained towards i+1 but explained towards i-1 (an object leaving the frame, or
    vanishing, after frame i) takes forward = -backward on its pixels, and the other way round
    (an object entering, or appearing, at frame i). The same rule as the first and last frames
    of a shot, where one side does not exist. labels: frame i's blob labels (shared by both
    pairs). Where the other side's blob was matched rigidly (rotation R about its centroid c,
    translation t: T(x) = R (x - c) + c + t), the blob takes the mirrored motion
    ``R^-1 (x - c) + c - t - x`` (the centroid goes on at the same velocity, the blob goes on
    turning at the same rate); otherwise ``-field``. Pixels of a merged blob that no motion
    explains on one side (``PairMotion.guessed``) and the other side does take ``-field`` of
    the other side too. A blob whose silhouette was found on its side (``PairMotion.started``:
    a body no rigid motion explains, which did not leave) keeps its own field where
    ``keeps_own`` says so (it explains the target frame at least as well as the mirrored one:
    the body changed speed or direction; see :func:`side_error`), always when ``keeps_own`` is
    None. Edits the fields in place."""
    if forward is None or backward is None:
        return
    for src, dst in ((backward, forward), (forward, backward)):
        if dst.guessed is not None:
            sel = dst.guessed & ~np.isin(labels, list(src.unexplained))
            if src.guessed is not None:
                sel &= ~src.guessed
            dst.field[sel] = -src.field[sel]
    for src, dst in ((backward, forward), (forward, backward)):
        rigid = {m.label: m for m in src.blobs if m.matched}
        for lab in set(dst.unexplained) - set(src.unexplained):
            sel = labels == lab
            ys, xs = np.nonzero(sel)
            if ys.size == 0:
                continue
            box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
            inside = sel[box]
            m = rigid.get(lab)
            if m is None:
                mirrored_v = -src.field[box][inside]
            else:
                # the mirrored rigid motion: angle -a, translation -t about the same centroid,
                # built on the blob's bounding box only
                cx, cy = m.centroid
                mirrored = replace(m, angle=-m.angle, centroid=(cx - xs.min(), cy - ys.min()),
                                   translation=(-m.translation[0], -m.translation[1]))
                mirrored_v = blob_field(labels[box], [mirrored])[inside]
            sub = dst.field[box]
            if lab in dst.started and (keeps_own is None or keeps_own(
                    dst is forward, lab, box, inside, sub[inside], mirrored_v)):
                continue
            sub[inside] = mirrored_v

