"""Temporal coherence: the motion of a blob that its other side predicts (smooth motion).

Frame i's blobs are tracked into frame i-1 first and then into frame i+1 (core.pipeline,
core.cadence): the forward match is chosen with the motion the backward one predicts under
constant velocity. The same map of the plane that took the blob from i-1 to i takes it on from i
to i+1: ``S^-1`` for the blob's backward motion ``S(x) = R (x - c) + c + t``, i.e. angle ``-a``
and translation ``-R^-1 t`` about the same centroid (a blade turning about a hub keeps turning
about the hub, its centroid does not run off along the chord). The tracker
(:func:`core.track.track_blobs`, ``priors=``) tries the prediction as a candidate of its own and,
between candidates of similar score, keeps the one nearest the prediction; with no prediction
(a shot's first frame, a blob the backward pair did not match) the smallest turn. Three identical
blades on a hub turning 40 degrees a frame then match their own blade, not the neighbouring one
turned by 80, and a striped blade is not slid along its stripes by one period.

Only frame i's own pairs take part, so a frame's motion does not depend on which frames were
analysed before it (a chunk of a shot gives the same fields as the whole shot). The forward
field of i and the backward field of i+1 agree because both are chosen by the same rule.

Conventions: pixels, x right / y down; angles radians, clockwise positive; a BlobMotion's
translation is its centroid's.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .edges import box_touches_edge
from .segment import Blob
from .track import BlobMotion, Prior, rotation_matrix

__all__ = ["opposite_prior", "plausible_radius", "blob_radius", "plausible_motions",
           "plausible_parts", "implausible_sides"]


def opposite_prior(opposite: Sequence[BlobMotion]) -> Dict[int, Prior]:
    """Per label of frame a, the constant-velocity prediction of its motion into b from its
    matched motion S into the frame on the other side: the map ``S^-1``."""
    out: Dict[int, Prior] = {}
    for m in opposite:
        if not m.matched:
            continue
        t = rotation_matrix(-m.angle) @ np.array(m.translation, np.float64)
        out[m.label] = Prior(-m.angle, (-float(t[0]), -float(t[1])))
    return out


#: a rigid match is plausible when its centroid moves at most PLAUSIBLE_FACTOR times as far as
#: the neighbours (the prediction) or the silhouette (where the blob's mask lies best on the other
#: frame's) say, plus PLAUSIBLE_PX pixels. Measured on the walkers clip: wrong matches to another
#: walker move 110-290 px where walkers move at most ~14 px a frame.
PLAUSIBLE_FACTOR = 2.0
PLAUSIBLE_PX = 16.0
#: a blob's median vector at least this long (pixels) counts as moving
MOVING_PX = 2.0


def plausible_radius(prior: Optional[Prior], shift: Optional[Tuple[float, float]]
                     ) -> Optional[float]:
    """How far (pixels) a blob's centroid may plausibly move: PLAUSIBLE_FACTOR times the
    longer of the predicted move and the silhouette's, plus PLAUSIBLE_PX; None (no bound) when
    neither is known."""
    support = [math.hypot(*p) for p in ((prior.translation if prior else None), shift)
               if p is not None]
    if not support:
        return None
    return PLAUSIBLE_FACTOR * max(support, default=0.0) + PLAUSIBLE_PX


def blob_radius(labels_a: np.ndarray, blob: Blob, mask_b: np.ndarray,
                prior: Optional[Prior] = None) -> Optional[float]:
    """:func:`plausible_radius` of a blob of a moving into b: from its prediction and its
    silhouette shift (:func:`core.coarse.silhouette_shift`, where it overlaps b's mask by at
    least MIN_OVERLAP and the blob is not cut by the frame edge: an entering or leaving blob
    is not where its silhouette says)."""
    return plausible_radius(prior, _silhouette(labels_a, blob, mask_b))


def _silhouette(labels_a: np.ndarray, blob: Blob, mask_b: np.ndarray, edge_ok: bool = False
                ) -> Optional[Tuple[float, float]]:
    """The blob's silhouette shift into b (pixels) where it overlaps b's mask by at least
    MIN_OVERLAP; None there and, unless ``edge_ok``, for a blob cut by the frame edge."""
    from .coarse import MIN_OVERLAP, silhouette_shift
    s = (None if not edge_ok and box_touches_edge(blob.bbox, labels_a.shape)
         else silhouette_shift(labels_a, blob, mask_b))
    return s.translation if s is not None and s.score >= MIN_OVERLAP else None


def _silhouette_reach(labels_a: np.ndarray, blob: Blob, mask_b: np.ndarray) -> float:
    """:func:`plausible_radius` of the blob's silhouette shift into b, also for a blob cut by
    the frame edge (a pendulum hung from it: the neighbour's mask is cut alike); 0 where the
    silhouette is not found. Only used to confirm a long move, never to reject one."""
    shift = _silhouette(labels_a, blob, mask_b, edge_ok=True)
    return 0.0 if shift is None else float(plausible_radius(None, shift))


def plausible_parts(labels_a: np.ndarray, blob: Blob, mask_b: np.ndarray,
                    fitted: Sequence[BlobMotion]) -> bool:
    """Whether the motions ``fitted`` to the parts of one blob (core.objects.fit_merged) all
    stay within the blob's :func:`blob_radius` (a walker's leg tracked on its own as a
    template otherwise finds the other walker's)."""
    reach = blob_radius(labels_a, blob, mask_b)
    return reach is None or all(math.hypot(*m.translation) <= reach for m in fitted)


def plausible_motions(motions: Sequence[BlobMotion], labels_a: np.ndarray,
                      blobs_a: Sequence[Blob], mask_b: np.ndarray,
                      priors: Optional[Mapping[int, Prior]] = None) -> List[BlobMotion]:
    """``motions`` (rigid matches of a's blobs into b) with those that move a blob farther
    than its :func:`blob_radius` set unmatched with score -1 (no placement: nothing downstream
    takes the match up again). A blob that resembles another one far away (a walker among
    walkers) is then left to the reverse tracking and the flow, not pasted there."""
    by_label = {b.label: b for b in blobs_a}
    out = []
    for m in motions:
        blob = by_label.get(m.label)
        if m.matched and blob is not None:
            r = blob_radius(labels_a, blob, mask_b, priors.get(m.label) if priors else None)
            if r is not None and math.hypot(*m.translation) > r:
                m = replace(m, matched=False, score=-1.0)   # as if no placement were found
        out.append(m)
    return out


def implausible_sides(forward, backward, labels: np.ndarray, blobs: Sequence[Blob],
                      masks: Optional[Tuple[Optional[np.ndarray], Optional[np.ndarray]]] = None,
                      judge=None) -> None:
    """Smooth motion across frame i: a blob whose field towards one neighbour is much longer
    than towards the other (its median vector longer than PLAUSIBLE_FACTOR times the other's
    plus PLAUSIBLE_PX; with the shorter one still, under MOVING_PX, only where the
    neighbours' masks are given and the silhouette does not show the long move: a stop or a hold
    shows it, a wrong match does not) is taken as unexplained on the longer side, so that
    :func:`core.motion.mirror_unexplained` gives it the other side's motion mirrored (constant
    velocity) instead of a match to something else far away. forward / backward:
    core.motion.PairMotion of frame i (or None); labels, blobs: frame i's
    (:func:`core.segment.find_blobs`). masks: (next frame's, previous frame's) moving masks,
    optional: a longer side that the blob's silhouette supports (its :func:`blob_radius` into
    that neighbour reaches it: a pendulum speeding up through the bottom of its swing, a ball
    dropped) is a real change of speed and is kept, where it also explains that neighbour at
    least as well as the other side mirrored (``judge(forward, label, box, sel, long, mirrored)
    -> bool``, :data:`core.motion.Judge`, when given: a stray match that the silhouette of
    something else happens to support does not). Edits their ``unexplained`` lists in place."""
    if forward is None or backward is None:
        return
    for blob in blobs:
        x, y, w, h = blob.bbox
        sel = labels[y:y + h, x:x + w] == blob.label
        if not sel.any():
            continue
        f, b = (float(np.median(np.hypot(*np.moveaxis(pm.field[y:y + h, x:x + w][sel], -1, 0))))
                for pm in (forward, backward))
        for pm, other, long_, short, m_side in (
                (forward, backward, f, b, masks[0] if masks else None),
                (backward, forward, b, f, masks[1] if masks else None)):
            if (long_ > PLAUSIBLE_FACTOR * short + PLAUSIBLE_PX
                    and (short >= MOVING_PX or m_side is not None)
                    and (blob.label not in pm.unexplained or blob.label in pm.started)):
                # a still side (a stop, a hold) is believed only where the silhouette shows
                # the long move
                if m_side is not None and long_ <= _silhouette_reach(labels, blob, m_side):
                    box = (slice(y, y + h), slice(x, x + w))
                    if judge is None or judge(pm is forward, blob.label, box, sel,
                                              pm.field[box][sel], -other.field[box][sel]):
                        continue        # the silhouette went that far: a real change of speed
                if blob.label in pm.started:
                    pm.started.remove(blob.label)
                else:
                    pm.unexplained.append(blob.label)
