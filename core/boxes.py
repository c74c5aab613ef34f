"""Work in boxes around the clusters of a sparse mask instead of over the whole frame.

A computation whose answer at a pixel depends only on the pixels within a known reach of it (a
box filter, a few steps of a morphology) gives the same answer at the mask's pixels when it is
run on a box that holds each of them with that reach around it. On real footage the moving
pixels are a few percent of a 1080p frame, spread over tens of small regions: their bounding
boxes, each grown by the reach, are a small part of the frame and of the bounding box of all of
them. Boxes are (row slice, column slice) in pixels, y down, x right.
"""

from __future__ import annotations

from typing import List, Optional, Tuple

import cv2
import numpy as np

__all__ = ["MAX_BOXES", "cluster_boxes"]


#: at most this many boxes are worked on one by one (:func:`cluster_boxes`); more, or boxes
#: that cover more than half of their bounding box, are worked on as that one box
MAX_BOXES = 64


def cluster_boxes(where: np.ndarray, margin: int
                  ) -> List[Tuple[Tuple[slice, slice], Optional[np.ndarray]]]:
    """Boxes to work on instead of the whole frame, for a computation whose answer at a pixel
    of ``where`` depends only on the pixels within ``margin`` of it: ((row slice, column
    slice), the cluster's pixels in the box (bool) or None for all of it), one per cluster of
    ``where`` (pixels within 2 ``margin`` + 1 px of each other, Chebyshev), each box that
    cluster's bounding box grown by ``margin`` px and cut to the frame (where it meets the
    frame's edge, a computation that reflects at the edge sees the frame's own border). Two
    clusters are more than 2 ``margin`` + 1 px apart, so each pixel's neighbourhood lies in its
    own box and meets no other cluster. Empty when ``where`` has no pixel."""
    wu = np.ascontiguousarray(where, dtype=np.uint8) if where.dtype != np.uint8 else where
    x, y, w, h = cv2.boundingRect(wu)
    if w == 0:
        return []
    H, W = wu.shape
    m = int(margin)
    # the clusters, found on the bounding box (grown by the margin) only
    x0, y0, x1, y1 = max(x - m, 0), max(y - m, 0), min(x + w + m, W), min(y + h + m, H)
    whole = ((slice(y0, y1), slice(x0, x1)), None)
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * m + 1, 2 * m + 1))
    grown = cv2.dilate(wu[y0:y1, x0:x1], k)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(grown, connectivity=8,
                                                           ltype=cv2.CV_32S)
    if n - 1 > MAX_BOXES or n <= 2:
        return [whole]
    area = int(stats[1:, cv2.CC_STAT_WIDTH].astype(np.int64) @ stats[1:, cv2.CC_STAT_HEIGHT])
    if 2 * area > (x1 - x0) * (y1 - y0):
        return [whole]
    out = []
    for lab in range(1, n):
        bx, by, bw, bh = (int(v) for v in stats[lab, :4])
        box = (slice(y0 + by, y0 + by + bh), slice(x0 + bx, x0 + bx + bw))
        out.append((box, labels[by:by + bh, bx:bx + bw] == lab))
    return out
