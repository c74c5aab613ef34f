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

from typing import Dict, Sequence

import numpy as np

from .track import BlobMotion, Prior, rotation_matrix

__all__ = ["opposite_prior"]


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
