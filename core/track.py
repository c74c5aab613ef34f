"""Stage 3: blob tracking (Brostow & Essa 2001, sec. 2.2, eq. 4).

For each blob of frame a we build renditions of its moving-image pixels rotated about the blob
centroid by ``theta_b - theta_a`` and ``theta_b - theta_a + pi`` for every blob of frame b (theta is
ambiguous by pi), plus the unrotated one, and match each against the moving image of b over the
*whole* frame, including placements that push the template partly off-screen (b's moving image is
read through a virtual zero padding of the template size). Since the moving image is zero away
from b's blobs, only placements that overlap a blob of b can score; the search visits exactly
those (a window around each blob of b, tried with the renditions for that blob), which is the
whole-frame search at a fraction of the cost. Blobs of b whose area is more than 4x off are
skipped (the paper's no-scale-change assumption) unless a blob touches the frame edge. The best
score gives the blob's rotation about its centroid and translation.

Score: eq. 4 with two changes, both measured on the synthetic tests.

* *Off-screen is unknown, not black.* Template pixels that were off-screen in a and image pixels
  off-screen in b count in no sum (plain zero padding treats the screen edge as a dark object
  edge: the entering block then matched the wrong place), and placements with less than
  ``MIN_VISIBLE`` of the template on screen are refused.
* *Silhouette times texture.* The plain NCC of eq. 4 on positive images has a high floor (two
  unrelated smooth textures of mean 0.8 and deviation 0.1 already score ~0.98), which on
  symmetric blobs (squares, bars: theta vs theta + pi) let a 180-degree turn beat the truth; a
  zero-mean NCC over the whole window instead is dominated by the black around the blob, so a
  3 % growth of a big blob (its edge pixels falling off b's mask) sank a true match to 0.48.
  The ranking score is ``sqrt(S) * Z``: S is eq. 4 on the two *masks* (silhouette overlap; for
  an untextured blob, std < ``_TEXTURE_STD``, S is the whole score), Z a zero-mean NCC of the
  *texture* over the pixels both blobs cover (the blob's anti-aliased one-pixel rim left out).
  Texture then decides between renditions of the same silhouette, the silhouette decides for a
  flat blob, and a slightly deformed blob still matches. Near-ties go to the smaller turn
  (``_TURN_PENALTY``: a checkerboard looks the same turned by 180 degrees).
* *The sequence decides near ties.* A blob's predicted motion (a :class:`Prior`, from its
  match on the other side of frame a, :mod:`core.coherence`) is matched as a candidate of its
  own, straight at the finer level (a fine texture such as stripes aliases at the coarse one),
  and candidates far from it are handicapped by up to ``PRIOR_WEIGHT``; among the refined
  candidates within ``_NEAR_TIE`` of the best, the one nearest the prediction wins, else the
  smallest turn (the best rendition with a smaller turn than the coarse winner is always
  refined too): three identical blades turning 40 degrees match their own blade, not the
  neighbouring one turned by 80.
* *Convincing.* The match's ``score`` (see :func:`_judge`) is, for a textured blob, Z times
  the share of the blob landing on b's mask (not S: a patch of plate ghost merged to b's blob
  must not reject a true match), for a flat blob S; it must be at least ``MIN_SCORE``. True
  matches on the tests and the rendered benchmark scenes score 0.9+, a different object ~0.3.

Speed, coarse to fine: the whole-frame search runs on images reduced by a power of two ``f_c``
(up to 8) chosen from the blob size; the best ``_TOP_K`` renditions get a local angle search there
(hill-climb in steps of about one coarse pixel of arc at the blob's radius, which also finds turns
that the moments miss, e.g. of square blobs), then are re-matched at a finer level ``f_f`` (full
resolution unless the template is larger than ``_FINE_MAX_SIDE`` pixels, so 1080p blobs of
hundreds of pixels are matched at 1/4 scale) in a small window, with a finer angle search; the
best finer score wins. Peaks are located to sub-pixel precision by parabolic fits in x, y and angle, and when the finer level is
not full resolution a last translation-only match at full resolution in a +-(f_f/2 + 1) px
window removes the parabola's bias (up to a quarter of a sample at 1/4 scale, i.e. ~1 px).

Cost bounds: a coarse score of at least ``_EARLY`` ends the candidate search (the other
renditions and blobs of b are not tried, only that candidate is refined). A mask of many blobs (a
poor plate: ghosts, slivers) tracks at most ``MAX_TRACKED`` blobs of a, largest first (and, when
there are more than a few, none below ``MIN_SHARE`` of the largest), each against at most
``MAX_PARTNERS`` blobs of b (most alike in area, then nearest); the others come back unmatched
with score -1 (flow only), see :func:`tracked_blobs`. Measured at 1080p on bench.speed's shot
with a 30-frame median plate (~30-40 blobs per frame): tracking cost bounded to ~1.5x the
one-blob case, and the object's EPE is lower than with every blob tracked (slivers are not
"matched" to wrong places). ``reach`` (per blob, how far its centroid may have moved) bounds
the search to those placements.

Cost of one score map: the template terms are zero off the blob's support, so each rendition
is kept cut to the support's bounding box (a walker fills about a tenth of its square window)
and correlated with the part of b's planes its placements see; b's mask under the whole window
(eq. 4's denominator) is a box sum. Frame b's planes at every reduction (:class:`Target`)
depend on b alone and are made once per frame by the caller.

Images: ``image_a`` / ``image_b`` are grayscale float32 (H, W) *frames* (display gray, e.g.
:func:`core.segment.display_gray`); the moving images I_m are formed here by zeroing everything
outside the blob of a (``labels_a``) and outside ``mask_b``.

Conventions: pixels, x right / y down; angles radians, clockwise positive on screen; the motion of a
pixel x of a blob with centroid c is ``R(angle) (x - c) + c + translation``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from .edges import box_touches_edge
from .segment import Blob

__all__ = ["BlobMotion", "Prior", "Target", "track_blobs", "blob_field", "rotation_matrix",
           "tracked_blobs"]

#: least score (silhouette NCC x texture zero-mean NCC) of a convincing match
MIN_SCORE = 0.6
#: a template whose texture (standard deviation of display gray over the blob) is below this is
#: matched by its silhouette alone
_TEXTURE_STD = 0.015
#: least fraction of the template's weight that must land on screen for a placement to count
MIN_VISIBLE = 0.3
#: smallest blob side, in pixels, at the coarse search level
_COARSE_MIN_SIDE = 20
#: largest reduction of the coarse search (a power of two)
_COARSE_MAX_FACTOR = 8
#: largest template side, in pixels, at the fine level
_FINE_MAX_SIDE = 256
#: score handicap per radian of turn: between renditions that match about equally well (a
#: symmetric object, e.g. a checkerboard, looks the same turned by 180 degrees) the smaller
#: turn wins
_TURN_PENALTY = 0.01
#: coarse scores within this of a sure match still get refined at the finer level
_SURE_MARGIN = 0.05
#: more than a quarter turn between two frames is taken only when it matches clearly better
#: (by this much): the silhouette and texture of a card, a checkerboard, a bar look alike turned
#: by 180 degrees, and a half-turn from one exposure to the next is rare (measured: the
#: benchmark's translating card, on twos, matched 0.95 turned by 180 degrees against 0.87 the
#: right way round; the thin scene's 3 px striped stick 0.78 against 0.52, where the tests'
#: half-turning block and 120-degree bar win by 0.5 and more)
_HALF_TURN_PENALTY = 0.3


def _turn_cost(angle: float) -> float:
    """Score handicap of a rendition turned by ``angle`` (radians)."""
    a = abs(angle)
    return _TURN_PENALTY * a + (_HALF_TURN_PENALTY if a > 0.5 * math.pi else 0.0)


#: refined candidates whose ranking (score minus the turn and prior handicaps) lies within this
#: of the best are near ties: the one the sequence confirms, then the smallest turn, wins. Three
#: identical blades turning 40 degrees match the neighbouring blade (turned by 80) as well (0.985
#: against 0.97 on the tests' rotor)
_NEAR_TIE = 0.03
#: a rendition with a smaller turn than the best coarse one is refined as well when its coarse
#: score is within this of the best (coarse scores of identical blades differ by up to ~0.06)
_SMALLER_MARGIN = 0.1
#: score handicap of a candidate far from the motion the neighbouring frames predict (a
#: :class:`Prior`), reached at ``Prior.tolerance``; linear below
PRIOR_WEIGHT = 0.1
#: a prior's tolerance: this many pixels plus PRIOR_SHARE of the predicted motion's reach
PRIOR_PX = 3.0
PRIOR_SHARE = 0.15


@dataclass(frozen=True)
class Prior:
    """The motion of a blob of frame a into b that the neighbouring frames predict (constant
    velocity, the reverse pair): ``angle`` radians clockwise about the blob's centroid,
    ``translation`` (dx, dy) pixels of the centroid; see :mod:`core.coherence`."""

    angle: float
    translation: Tuple[float, float]

    def deviation(self, angle: float, dx: float, dy: float, radius: float) -> float:
        """How far (pixels at the blob's reach ``radius``) a motion lies from the prediction."""
        return (math.hypot(dx - self.translation[0], dy - self.translation[1])
                + radius * abs(_wrap(angle - self.angle)))

    def tolerance(self, radius: float) -> float:
        """Deviation, pixels, at which a candidate counts as unconfirmed."""
        return PRIOR_PX + PRIOR_SHARE * (math.hypot(*self.translation) + radius * abs(self.angle))

    @staticmethod
    def window(f: int) -> int:
        """Half-width, pixels at reduction f, of the search around the predicted placement
        (PRIOR_PX: the prediction is a candidate of its own, not a new search)."""
        return max(1, int(math.ceil(PRIOR_PX / f)))

    def cost(self, angle: float, dx: float, dy: float, radius: float) -> float:
        """Score handicap of a candidate (0 at the prediction, PRIOR_WEIGHT from the tolerance)."""
        dev = self.deviation(angle, dx, dy, radius)
        return PRIOR_WEIGHT * min(1.0, dev / self.tolerance(radius))
#: how many candidate renditions get the local angle search
_TOP_K = 2
#: a blob whose support's elongation (:class:`_Template`) is below this has no orientation its
#: second moments tell (a disc, a square, three identical blades on a hub): its renditions are
#: turned by each of _ROUND_TURNS (radians; the angle search covers the gaps between them)
_ROUND = 0.1
_ROUND_TURNS = tuple(math.radians(a) for a in range(-165, 181, 15))
#: a coarse score this high (of a textured blob: texture correlates only when aligned) is taken
#: as found: the remaining renditions and blobs of b are not tried and only that candidate is
#: refined (the angle search still finds small turns). True matches score ~0.94 at 1/8 scale on
#: bench.speed's 1080p object, its half-turned rendition 0.33.
_EARLY = 0.9
#: cost bounds for masks of many blobs (a poor plate: ghosts, slivers). At most MAX_TRACKED
#: blobs of a are tracked, largest first; when there are more than _FEW blobs, those smaller
#: than MIN_SHARE of the largest are not tracked either. Untracked blobs come back unmatched
#: (score -1): the flow alone moves them. Each blob is tried against at most MAX_PARTNERS blobs
#: of b, the most alike in area first (then the nearest).
MAX_TRACKED = 8
MIN_SHARE = 0.02
_FEW = 4
MAX_PARTNERS = 4


@dataclass
class BlobMotion:
    """Rigid motion of one blob of frame a into frame b.

    label: the blob's label in frame a's label image.
    angle: rotation about the centroid, radians, clockwise positive.
    translation: (dx, dy) pixels of the centroid.
    centroid: (x, y) pixels of the blob in frame a.
    score: silhouette x texture correlation of the best match (0..1; -1 = no placement).
    matched: score >= the threshold; if False the motion is not used (flow alone decides).
    """

    label: int
    angle: float
    translation: Tuple[float, float]
    centroid: Tuple[float, float]
    score: float
    matched: bool


def rotation_matrix(angle: float) -> np.ndarray:
    """2x2 rotation, clockwise positive on screen (x right, y down)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]], dtype=np.float64)


def _wrap(angle: float) -> float:
    """Angle into [-pi, pi)."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a < 0:
        a += 2.0 * math.pi
    return a - math.pi


def _parabola(lo: float, mid: float, hi: float) -> float:
    """Offset in [-0.5, 0.5] of the vertex of the parabola through (-1,lo), (0,mid), (1,hi)."""
    den = lo - 2.0 * mid + hi
    if not np.isfinite(den) or den >= 0:
        return 0.0
    return float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))


def _to_level(x: float, f: int) -> float:
    """Full-resolution pixel coordinate -> coordinate at reduction f (INTER_AREA blocks)."""
    return (x + 0.5) / f - 0.5


_RIM = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))


class _Rendition:
    """A template at one level and angle, with what the score needs: the blob's support
    ``sup``, the known part of the window ``known``, the texture weights ``core`` (the support
    without its one-pixel rim) and the core's mean-free values times the weights. All but
    ``known`` are zero off the support, so they are kept cut to the support's bounding box
    ``box`` = (x, y, w, h) inside the n x n window (a walker fills a tenth of its square
    window: the correlations cost that much less); ``known`` is None when it is one over the
    whole window (the template on screen: its correlation is then a box sum)."""

    def __init__(self, tpl: np.ndarray, known: Optional[np.ndarray], sup: np.ndarray, n: int,
                 at: Tuple[int, int] = (0, 0)):
        """tpl, sup: the blob's gray and support cut to a box at ``at`` = (x, y) inside the
        n x n window, zero around the support within the box (one pixel at least, unless the
        box meets the window's edge); known: n x n, or None where it is one everywhere."""
        # at reduced levels (and after rotation) pixels are fractions of blob: the value of the
        # blob at a pixel is tpl / sup, weighed by the (fractional) support
        value = np.where(sup > 1e-3, tpl / np.maximum(sup, 1e-3), 0.0)
        # the blob's one-pixel rim mixes object and background (anti-aliasing) differently in
        # every frame: it counts for the silhouette only
        core = cv2.erode(sup, _RIM)
        if core.sum() < 0.5 * sup.sum():
            core = sup
        core = core.astype(np.float32)
        sc = float(core.sum())
        mean = float((core * value).sum()) / sc if sc > 0 else 0.0
        t = np.where(core > 0, value - mean, 0.0).astype(np.float32)
        self.n = n
        sup = sup.astype(np.float32)
        ct2 = (core * t * t).astype(np.float32)
        bx, by, bw, bh = cv2.boundingRect((sup != 0).astype(np.uint8))
        if bw == 0 or bh == 0:
            bx, by, bw, bh = 0, 0, 1, 1
        self.box = (bx + at[0], by + at[1], bw, bh)
        cut = (slice(by, by + bh), slice(bx, bx + bw))
        self.sup = np.ascontiguousarray(sup[cut])
        if known is not None and float(known.min()) >= 1.0 - 1e-6:
            known = None
        self.known = None if known is None else known.astype(np.float32)
        self.core = np.ascontiguousarray(core[cut])
        self.ct = np.ascontiguousarray((core * t).astype(np.float32)[cut])
        self.ct2 = np.ascontiguousarray(ct2[cut])
        self.sum_sup = float(sup.sum())
        self.sum_core = sc
        var = float(ct2.astype(np.float64).sum()) / sc if sc > 0 else 0.0
        self.textured = math.sqrt(max(var, 0.0)) >= _TEXTURE_STD
        self.empty = self.sum_sup < 1.0 or sc <= 0


class _Template:
    """A blob of frame a cut out in a square window centred on its centroid: the gray image
    inside the blob (zero elsewhere), the blob's support, and ``known`` = 1 where the window lies
    on frame a's screen (off-screen template pixels are unknown, not black)."""

    def __init__(self, image_a: np.ndarray, labels_a: np.ndarray, blob: Blob, multiple: int):
        h, w = labels_a.shape
        cx, cy = blob.centroid
        bx, by, bw, bh = blob.bbox
        corners = np.array([[bx - 0.5, by - 0.5], [bx + bw - 0.5, by - 0.5],
                            [bx - 0.5, by + bh - 0.5], [bx + bw - 0.5, by + bh - 0.5]])
        rad = float(np.max(np.hypot(corners[:, 0] - cx, corners[:, 1] - cy)))
        r = int(math.ceil(rad)) + 2
        size = 2 * r + 1
        size += (-size) % multiple  # a multiple of every level's factor
        ox, oy = int(round(cx)) - r, int(round(cy)) - r
        self.origin = (ox, oy)
        self.size = size
        self.radius = max(rad, 1.0)
        self.center = (cx - ox, cy - oy)  # centroid inside the template, full resolution
        tpl = np.zeros((size, size), np.float32)
        known = np.zeros((size, size), np.float32)
        sup = np.zeros((size, size), np.float32)
        x0, y0 = max(ox, 0), max(oy, 0)
        x1, y1 = min(ox + size, w), min(oy + size, h)
        if x1 > x0 and y1 > y0:
            inside = labels_a[y0:y1, x0:x1] == blob.label
            dst = (slice(y0 - oy, y1 - oy), slice(x0 - ox, x1 - ox))
            known[dst] = 1.0
            sup[dst] = inside
            tpl[dst] = np.where(inside, image_a[y0:y1, x0:x1], 0.0)
        self.edge = not bool(known.all())
        mom = cv2.moments(sup, binaryImage=True)
        spread = mom["mu20"] + mom["mu02"]
        #: the support's elongation: 0 for a shape whose second moments give no orientation
        #: (a disc, a square, three blades on a hub), 1 for a line
        self.elongation = (math.hypot(mom["mu20"] - mom["mu02"], 2.0 * mom["mu11"]) / spread
                           if spread > 0 else 0.0)
        self._levels = {1: (tpl, known, sup)}
        self._rot: dict = {}

    def level(self, f: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        if f not in self._levels:
            n = self.size // f
            self._levels[f] = tuple(cv2.resize(a, (n, n), interpolation=cv2.INTER_AREA)
                                    for a in self._levels[1])
        return self._levels[f]

    def _support_box(self, f: int) -> Tuple[int, int, int, int]:
        """(x, y, w, h) of the support's bounding box at reduction f."""
        key = ("box", f)
        if key not in self._levels:
            sup = self.level(f)[2]
            self._levels[key] = cv2.boundingRect((sup != 0).astype(np.uint8))
        return self._levels[key]

    def rotated(self, angle: float, f: int) -> _Rendition:
        """The rendition at reduction f rotated about the blob centroid by angle (clockwise
        positive). Only the box around the (rotated) support is resampled."""
        key = (f, round(angle, 9))
        if key not in self._rot:
            tpl, known, sup = self.level(f)
            n = tpl.shape[0]
            bx, by, bw, bh = self._support_box(f)
            if angle != 0.0:
                c = (_to_level(self.center[0], f), _to_level(self.center[1], f))
                m = cv2.getRotationMatrix2D(c, -math.degrees(angle), 1.0)
                # where the support's box lands (bilinear reach and the erosion's margin: 2 px)
                xs = np.array([bx - 1, bx + bw, bx - 1, bx + bw], np.float64)
                ys = np.array([by - 1, by - 1, by + bh, by + bh], np.float64)
                px = m[0, 0] * xs + m[0, 1] * ys + m[0, 2]
                py = m[1, 0] * xs + m[1, 1] * ys + m[1, 2]
                x0 = max(int(math.floor(px.min())) - 1, 0)
                y0 = max(int(math.floor(py.min())) - 1, 0)
                x1 = min(int(math.ceil(px.max())) + 2, n)
                y1 = min(int(math.ceil(py.max())) + 2, n)
                x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
                mc = m.copy()
                mc[0, 2] -= x0
                mc[1, 2] -= y0

                def rot(a: np.ndarray, mat: np.ndarray, size: Tuple[int, int], border: float
                        ) -> np.ndarray:
                    return cv2.warpAffine(a, mat, size, flags=cv2.INTER_LINEAR,
                                          borderMode=cv2.BORDER_CONSTANT, borderValue=border)
                tpl = rot(tpl, mc, (x1 - x0, y1 - y0), 0.0)
                sup = rot(sup, mc, (x1 - x0, y1 - y0), 0.0)
                known = rot(known, m, (n, n), 0.0) if self.edge else None
            else:
                x0, y0 = max(bx - 1, 0), max(by - 1, 0)
                x1, y1 = min(bx + bw + 1, n), min(by + bh + 1, n)
                x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
                tpl, sup = tpl[y0:y1, x0:x1], sup[y0:y1, x0:x1]
                known = known if self.edge else None
            if len(self._rot) > 64:
                self._rot.clear()
            self._rot[key] = _Rendition(tpl, known, sup, n, (x0, y0))
        return self._rot[key]


def _central(tp: "_Template", angle: float, half: int) -> Tuple["_Rendition", int, int]:
    """Full-resolution rendition of the central (2 half + 1)^2 window of a template, rotated by
    angle about the blob centroid, and the window's offset (ix, iy) inside the template.
    Content rotated in from outside the window is unknown."""
    tpl, known, sup = tp.level(1)
    cx, cy = tp.center
    ix = min(max(int(round(cx)) - half, 0), tp.size - (2 * half + 1))
    iy = min(max(int(round(cy)) - half, 0), tp.size - (2 * half + 1))
    sl = (slice(iy, iy + 2 * half + 1), slice(ix, ix + 2 * half + 1))
    parts = [a[sl] for a in (tpl, known, sup)]
    if angle != 0.0:
        n = 2 * half + 1
        m = cv2.getRotationMatrix2D((cx - ix, cy - iy), -math.degrees(angle), 1.0)
        parts = [cv2.warpAffine(a, m, (n, n), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0.0) for a in parts]
    return _Rendition(parts[0], parts[1], parts[2], 2 * half + 1), ix, iy


class _Level:
    """Frame b's moving image, moving mask and on-screen indicator at one reduction, read
    through a virtual zero padding of ``pad`` pixels on every side, so that templates may be
    placed partly off-screen. Positions are template top-left corners in padded coordinates."""

    def __init__(self, img: np.ndarray, msk: np.ndarray,
                 vis: Tuple[np.ndarray, np.ndarray], pad: int):
        self.planes = (img, msk)
        self.vis = vis   # (rows, columns): on-screen share, separable
        self.pad = pad
        self.shape = (img.shape[0] + 2 * pad, img.shape[1] + 2 * pad)

    def crop(self, x0: int, y0: int, x1: int, y1: int
             ) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray], np.ndarray, int, int]:
        """(image, mask, on-screen, image^2/mask, x0, y0) of the padded region [x0, x1) x
        [y0, y1), clipped to the padded frame; zero off-screen. on-screen is None where the
        whole region is on screen (one everywhere)."""
        x0, y0 = max(int(x0), 0), max(int(y0), 0)
        x1, y1 = min(int(x1), self.shape[1]), min(int(y1), self.shape[0])
        p = self.pad
        ih, iw = self.planes[0].shape
        ux0, uy0 = max(x0 - p, 0), max(y0 - p, 0)
        ux1, uy1 = min(x1 - p, iw), min(y1 - p, ih)
        inside = (ux0 == x0 - p and uy0 == y0 - p and ux1 == x1 - p and uy1 == y1 - p)
        out = []
        for plane in self.planes:
            if inside:
                a = plane[uy0:uy1, ux0:ux1]    # a view: nothing to pad
            else:
                a = np.zeros((y1 - y0, x1 - x0), np.float32)
                if ux1 > ux0 and uy1 > uy0:
                    a[uy0 + p - y0:uy1 + p - y0, ux0 + p - x0:ux1 + p - x0] = \
                        plane[uy0:uy1, ux0:ux1]
            out.append(a)
        img, msk = out
        vy, vx = (np.zeros(y1 - y0, np.float32), np.zeros(x1 - x0, np.float32))
        if ux1 > ux0 and uy1 > uy0:
            vy[uy0 + p - y0:uy1 + p - y0] = self.vis[0][uy0:uy1]
            vx[ux0 + p - x0:ux1 + p - x0] = self.vis[1][ux0:ux1]
        vis = None if vy.min() >= 1.0 and vx.min() >= 1.0 else np.outer(vy, vx)
        # at reduced levels the mask is fractional: b's value at a pixel is img / msk with
        # weight msk, so the weighted sum of squares needs img^2 / msk (computed on the crop
        # only: most of a level is never visited)
        sq = np.where(msk > 1e-3, img * img / np.maximum(msk, 1e-3), 0.0).astype(np.float32)
        return img, msk, vis, sq, x0, y0


class Target:
    """Frame b as :func:`track_blobs` searches it: its moving image (display gray, zero outside
    its moving mask), mask and on-screen indicator at reductions by powers of two (up to
    ``_COARSE_MAX_FACTOR``), built on demand. It depends on frame b alone, so a frame tracked
    into from several blobs or frames is prepared once (``track_blobs(..., target=)``).
    image_b: (H, W) float32 display gray; mask_b: bool (H, W)."""

    def __init__(self, image_b: np.ndarray, mask_b: np.ndarray):
        image_b = np.asarray(image_b, np.float32)
        mask_b = np.asarray(mask_b, bool)
        h, w = image_b.shape
        self.shape = (h, w)
        mult = _COARSE_MAX_FACTOR
        eh, ew = (-h) % mult, (-w) % mult

        def grow(a: np.ndarray) -> np.ndarray:
            if eh == 0 and ew == 0:
                return a
            return cv2.copyMakeBorder(a, 0, eh, 0, ew, cv2.BORDER_CONSTANT, value=0.0)
        moving = np.where(mask_b, image_b, np.float32(0.0)).astype(np.float32)
        self._planes = {1: (grow(moving), grow(mask_b.astype(np.float32)))}
        self.any = bool(mask_b.any())

    def planes(self, f: int) -> Tuple[np.ndarray, np.ndarray, Tuple[np.ndarray, np.ndarray]]:
        """(moving image, mask, on-screen) at reduction f (INTER_AREA blocks of f x f); the
        on-screen share as its rows' and columns' factors (a product: the screen is a box)."""
        if f not in self._planes:
            base = self._planes[1]
            size = (base[0].shape[1] // f, base[0].shape[0] // f)
            self._planes[f] = tuple(cv2.resize(a, size, interpolation=cv2.INTER_AREA)
                                    for a in base)
        h, w = self.shape
        # the share of each f-block on screen: 1 inside, a fraction in a last partial block
        vy = np.clip((h - np.arange(self._planes[f][0].shape[0]) * f) / f, 0.0, 1.0)
        vx = np.clip((w - np.arange(self._planes[f][0].shape[1]) * f) / f, 0.0, 1.0)
        return self._planes[f] + ((vy.astype(np.float32), vx.astype(np.float32)),)


class _Search:
    """A :class:`Target` read through a virtual zero padding of ``pad`` full-resolution pixels
    (a multiple of every factor), one :class:`_Level` per reduction."""

    def __init__(self, target: Target, pad: int):
        self.target = target
        self.pad = pad
        self._levels: dict = {}

    def level(self, f: int) -> _Level:
        if f not in self._levels:
            self._levels[f] = _Level(*self.target.planes(f), self.pad // f)
        return self._levels[f]


def _ncc(level: _Level, rd: _Rendition, x0: int, y0: int, x1: int,
         y1: int, parts: bool = False):
    """Score map of a rendition for the placements inside the padded region [x0, x1) x
    [y0, y1), over what is known on both sides (on screen in a for the template, on screen in b
    for the image). Returns (score map, x0, y0 of the clipped region); refused placements -1.

    score = S * max(Z, 0) for a textured blob, S for a flat one, where
      S = sum(M_b sup) / sqrt(sum_{on screen} sup * sum(M_b known))  -- eq. 4 on the masks
          (silhouette overlap, 1 when the silhouettes coincide);
      Z = zero-mean NCC of the template's core and b's moving image over core ∩ M_b
          (texture; pixels the object of b does not cover are left out rather than counted as
          black, so a little deformation at the edges costs little).
    """
    n = rd.n
    # the region must hold the template at least once
    x1, y1 = max(x1, x0 + n), max(y1, y0 + n)
    if x1 > level.shape[1]:
        x0, x1 = level.shape[1] - (x1 - x0), level.shape[1]
    if y1 > level.shape[0]:
        y0, y1 = level.shape[0] - (y1 - y0), level.shape[0]
    img, msk, vis, sq, x0, y0 = level.crop(x0, y0, x1, y1)
    ph, pw = img.shape[0] - n + 1, img.shape[1] - n + 1   # placements
    bx, by, bw, bh = rd.box

    def corr(a: np.ndarray, t: np.ndarray) -> np.ndarray:
        # t is cut to the support's box: the image part its placements see
        sub = a[by:by + ph - 1 + bh, bx:bx + pw - 1 + bw]
        return cv2.matchTemplate(sub, t, cv2.TM_CCORR).astype(np.float64)

    # silhouette
    on = rd.sum_sup if vis is None else corr(vis, rd.sup)
    ov = corr(msk, rd.sup)
    if rd.known is None:
        # b's mask under the whole n x n window: a box sum
        s = cv2.integral(msk, sdepth=cv2.CV_64F)
        mb = s[n:, n:] - s[:-n, n:] - s[n:, :-n] + s[:-n, :-n]
        mb[mb < 1e-6] = 0.0   # rounding of the sums where b's mask is empty
    else:
        mb = cv2.matchTemplate(msk, rd.known, cv2.TM_CCORR).astype(np.float64)
    ok = np.asarray(on) >= MIN_VISIBLE * rd.sum_sup
    sil = np.clip(ov / np.sqrt(np.maximum(on * mb, 1e-12)), 0.0, 1.0)
    z = None
    if rd.textured:
        cnt = corr(msk, rd.core)
        st = corr(msk, rd.ct)
        stt = corr(msk, rd.ct2)
        sti = corr(img, rd.ct)
        si = corr(img, rd.core)
        sii = corr(sq, rd.core)
        enough = cnt > 0.2 * rd.sum_core
        cnt = np.where(enough, cnt, 1.0)
        cov = sti - st * si / cnt
        vt = stt - st * st / cnt
        vi = sii - si * si / cnt
        den = np.sqrt(np.maximum(vt, 0.0) * np.maximum(vi, 0.0))
        tiny = 1e-9 * rd.sum_core
        z = np.clip(np.where(enough & (den > tiny), cov / np.maximum(den, tiny), 0.0), 0.0, 1.0)
    valid = ok & (mb > 0)
    if parts:
        # share of the template's (on-screen) core that lands on b's mask
        on_core = rd.sum_core if vis is None else corr(vis, rd.core)
        cover = np.clip(corr(msk, rd.core) / np.maximum(on_core, 1e-9), 0.0, 1.0)
        return sil, z, cover, valid
    score = sil if z is None else np.sqrt(sil) * z
    res = np.where(valid, score, -1.0)
    return res.astype(np.float32), x0, y0


def _judge(level: _Level, rd: _Rendition, px: float, py: float) -> float:
    """How convincing the placement nearest (px, py) is (-1 if refused): for a textured blob
    the texture correlation Z times the share of the blob that lands on b's mask, for a flat
    one the silhouette overlap S. The extent of b's mask around the blob does not count for a
    textured blob, so that segmentation differences between the frames (a patch of plate ghost
    merged to the blob) do not reject a true match, while a different object (partial cover,
    chance texture correlation) is rejected."""
    x, y = int(round(px)), int(round(py))
    sil, z, cover, valid = _ncc(level, rd, x, y, x + rd.n, y + rd.n, parts=True)
    if not bool(np.asarray(valid).ravel()[0]):
        return -1.0
    if z is None:
        return float(np.asarray(sil).ravel()[0])
    return float(np.asarray(z).ravel()[0] * np.asarray(cover).ravel()[0])


def _peak(res: np.ndarray) -> Tuple[float, float, float]:
    """(x, y, value) of the maximum of a score map, sub-pixel by separable parabolic fits."""
    res = np.ascontiguousarray(res, np.float32)
    cv2.patchNaNs(res, -1.0)  # in place (res is the caller's fresh score map); no inf occurs
    _, val, _, (ix, iy) = cv2.minMaxLoc(res)
    fx = fy = 0.0
    if 0 < ix < res.shape[1] - 1:
        fx = _parabola(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1])
    if 0 < iy < res.shape[0] - 1:
        fy = _parabola(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix])
    return ix + fx, iy + fy, float(val)


def _best(level: _Level, rendition: _Rendition, x0: int, y0: int,
          x1: int, y1: int) -> Tuple[float, float, float]:
    """Best placement (x, y, score), sub-pixel, of a rendition in a padded region."""
    res, ox, oy = _ncc(level, rendition, x0, y0, x1, y1)
    x, y, v = _peak(res)
    return ox + x, oy + y, v


def _match_window(level: _Level, rendition: _Rendition, px: float,
                  py: float, r: int) -> Tuple[float, float, float]:
    """Match a rendition with its top-left near (px, py) (level padded coordinates) within +-r
    pixels. Returns (x, y, score) of the sub-pixel peak."""
    n = rendition.n
    x0, y0 = int(round(px)) - r, int(round(py)) - r
    return _best(level, rendition, x0, y0, x0 + n + 2 * r, y0 + n + 2 * r)


def _reach_window(to_full: Tuple[float, float], reach: float, f: int, n: int
                  ) -> Tuple[int, int, int, int]:
    """Padded region (level f) holding every placement of an n-px template whose centroid
    translation lies within +-``reach`` pixels in x and y (``to_full``: the full-resolution
    padded placement of zero translation), a level pixel of margin around it."""
    x0 = int(math.floor((to_full[0] - reach) / f)) - 1
    y0 = int(math.floor((to_full[1] - reach) / f)) - 1
    x1 = int(math.ceil((to_full[0] + reach) / f)) + 2
    y1 = int(math.ceil((to_full[1] + reach) / f)) + 2
    return x0, y0, x1 + n, y1 + n


def _within(region: Tuple[int, int, int, int], bound: Optional[Tuple[int, int, int, int]],
            n: int) -> Optional[Tuple[int, int, int, int]]:
    """A search region clipped to ``bound`` (both padded regions of n-px placements at one
    level); None when no placement is left."""
    if bound is None:
        return region
    x0, y0 = max(region[0], bound[0]), max(region[1], bound[1])
    x1, y1 = min(region[2], bound[2]), min(region[3], bound[3])
    if x1 - x0 <= n or y1 - y0 <= n:
        return None
    return x0, y0, x1, y1


def _blob_window(level: _Level, bb: Blob, f: int, n: int) -> Tuple[int, int, int, int]:
    """Padded region holding every placement of an n-px template (level f) that overlaps blob
    bb of frame b: placements elsewhere see only zeros of the moving image and cannot match."""
    bx, by, bw, bh = bb.bbox
    ux0, uy0 = bx // f - 1, by // f - 1
    ux1, uy1 = -(-(bx + bw) // f) + 1, -(-(by + bh) // f) + 1
    p = level.pad
    return ux0 - n + p, uy0 - n + p, ux1 + n + p, uy1 + n + p


#: blobs of b whose area differs from the blob of a by more than this factor are not tried
#: (the paper's assumption (a): no significant change of scale), unless one of the two touches
#: the frame edge (entering, leaving) or nothing else is left
_AREA_RATIO = 4.0


#: log area ratio of blobs of b that count as equally alike to the blob of a
_ALIKE = 0.25


def _partners(blob: Blob, blobs_b: Sequence[Blob], shape: Tuple[int, int]) -> List[Blob]:
    """The blobs of b that blob (of a) may have become (at most MAX_PARTNERS, the most alike
    in area first, by steps of ``_ALIKE`` in log area, then the nearest)."""
    edge_a = box_touches_edge(blob.bbox, shape)
    keep = [bb for bb in blobs_b
            if edge_a or box_touches_edge(bb.bbox, shape)
            or 1.0 / _AREA_RATIO <= bb.area / max(blob.area, 1) <= _AREA_RATIO]
    keep = keep or list(blobs_b)
    if len(keep) > 1:
        cx, cy = blob.centroid

        def rank(bb: Blob) -> Tuple[float, float]:
            # areas within ~30 % count as alike (anti-aliasing alone changes identical blades'
            # areas by a few per cent), then the nearest first: the smallest move is tried first
            alike = math.floor(abs(math.log(max(bb.area, 1) / max(blob.area, 1))) / _ALIKE)
            return alike, math.hypot(bb.centroid[0] - cx, bb.centroid[1] - cy)
        keep = sorted(keep, key=rank)[:MAX_PARTNERS]
    return keep


def tracked_blobs(blobs: Sequence[Blob]) -> set:
    """Labels of the blobs that :func:`track_blobs` tracks (the rest come back unmatched with
    score -1, left to the flow): at most MAX_TRACKED, largest first, and when there are more
    than a few, none smaller than MIN_SHARE of the largest."""
    if not blobs:
        return set()
    order = sorted(blobs, key=lambda b: -b.area)[:MAX_TRACKED]
    if len(blobs) > _FEW:
        least = MIN_SHARE * order[0].area
        order = [b for b in order if b.area >= least]
    return {b.label for b in order}


def _factors(blob: Blob, size: int) -> Tuple[int, int]:
    """(coarse, fine) reductions for a blob whose template side is ``size`` px."""
    side = min(blob.bbox[2], blob.bbox[3])
    fc = 1
    while fc * 2 <= _COARSE_MAX_FACTOR and side / (fc * 2) >= _COARSE_MIN_SIDE:
        fc *= 2
    ff = 1
    while ff < fc and size / ff > _FINE_MAX_SIDE:
        ff *= 2
    return fc, ff


#: match(level f, angle, px, py, r) -> (x, y, score): a rendition of the blob matched in a
#: window (:func:`_match_window`)
Matcher = Callable[[int, float, float, float, int], Tuple[float, float, float]]


def _climb(match: Matcher, f: int, ang: float, px: float, py: float, v: float,
           step: float, max_steps: int = 8) -> Tuple[float, float, float, float]:
    """Local angle search at level f around (ang, px, py) (level coordinates): hill-climb in
    steps of ``step`` radians re-matching in a +-2 px window, then a parabolic fit."""
    cache = {0: (px, py, v)}

    def at(k: int) -> Tuple[float, float, float]:
        if k not in cache:
            cache[k] = match(f, ang + k * step, px, py, 2)
        return cache[k]

    k = 0
    for _ in range(max_steps):
        lo, mid, hi = at(k - 1)[2], at(k)[2], at(k + 1)[2]
        if mid >= lo and mid >= hi:
            break
        k = k - 1 if lo > hi else k + 1
    off = _parabola(at(k - 1)[2], at(k)[2], at(k + 1)[2])
    x, y, val = at(k)
    best = (ang + k * step, x, y, val)
    if abs(off) > 1e-3:
        a2 = ang + (k + off) * step
        x2, y2, v2 = match(f, a2, x, y, 2)
        if v2 >= val:
            best = (a2, x2, y2, v2)
    return best


def _choose(refined: Sequence[Tuple[float, float, float, float]], handicap,
            prior: Optional[Prior], to_full: Tuple[float, float], f: int,
            radius: float) -> Tuple[float, float, float, float]:
    """The refined candidate (angle, x, y, score at level f) to keep: among the near ties of
    the best ranking (score minus ``handicap``), the one nearest the prior (to a pixel), else
    the smallest turn."""
    rank = [c[3] - handicap(c) for c in refined]
    top = max(rank)
    ties = [c for c, r in zip(refined, rank) if r >= top - _NEAR_TIE]
    if prior is not None:
        return min(ties, key=lambda c: (round(prior.deviation(
            c[0], c[1] * f - to_full[0], c[2] * f - to_full[1], radius)), -c[3]))
    return min(ties, key=lambda c: (round(abs(_wrap(c[0])), 2), -c[3]))


def track_blobs(image_a: np.ndarray, labels_a: np.ndarray, blobs_a: Sequence[Blob],
                image_b: np.ndarray, mask_b: np.ndarray, blobs_b: Sequence[Blob],
                min_score: float = MIN_SCORE,
                priors: Optional[Mapping[int, Prior]] = None,
                reach: Optional[Mapping[int, float]] = None,
                target: Optional[Target] = None,
                memo: Optional[Dict[tuple, tuple]] = None) -> List[BlobMotion]:
    """Rigid motion (rotation about the centroid + translation) of each blob of a into b.

    image_a, image_b: grayscale float32 (H, W) frames (display gray, 0..1); the moving images are
        image_a inside each blob of ``labels_a`` and image_b inside ``mask_b``, zero elsewhere.
    labels_a, blobs_a: :func:`core.segment.find_blobs` of frame a's mask.
    mask_b, blobs_b: frame b's moving mask (bool) and its blobs (their orientations give the
        rotation candidates).
    min_score: least score of a convincing match.
    priors: per label of a, the motion the neighbouring frames predict (:class:`Prior`): it is
        tried as a candidate of its own, and between candidates of similar score the one near
        it wins (then the smallest turn).
    reach: per label of a, how far (pixels, in x and in y) its centroid may have moved: only
        those placements are searched (a match beyond the blob's plausible radius,
        :func:`core.coherence.blob_radius`, is not taken anyway); labels without one, and
        None, are searched over the whole frame.
    target: ``Target(image_b, mask_b)`` made beforehand (frame b prepared once for all the
        blobs and frames tracked into it); it must be of these image_b and mask_b.
    memo: a dict kept by the caller for these frames and blobs (the same image_a, labels_a,
        blobs_a, image_b, mask_b): every placement search is remembered there, so tracking
        them again with other priors or reaches repeats only the searches that differ.
    Returns one :class:`BlobMotion` per blob of a, in the same order.
    """
    image_a = np.asarray(image_a, np.float32)
    image_b = np.asarray(image_b, np.float32)
    out: List[BlobMotion] = []
    if not blobs_a:
        return out
    if target is None or target.shape != image_b.shape:
        target = Target(image_b, mask_b)
    mult = _COARSE_MAX_FACTOR
    chosen = tracked_blobs(blobs_a)
    templates = [_Template(image_a, labels_a, blob, mult) if blob.label in chosen else None
                 for blob in blobs_a]
    pad = max(t.size for t in templates if t is not None)
    pad += (-pad) % mult
    search = _Search(target, pad)
    has_b = target.any

    for blob, tp in zip(blobs_a, templates):
        fail = BlobMotion(blob.label, 0.0, (0.0, 0.0), blob.centroid, -1.0, False)
        if not has_b or tp is None:
            out.append(fail)
            continue
        fc, ff = _factors(blob, tp.size)
        known = (blob.label, blob.bbox, pad)

        def remembered(key: tuple, compute: Callable[[], tuple]) -> tuple:
            """compute(), remembered in ``memo`` under the blob and ``key``."""
            if memo is None:
                return compute()
            key = known + key
            if key not in memo:
                memo[key] = compute()
            return memo[key]

        def match(f: int, ang: float, px: float, py: float, r: int,
                  tp: _Template = tp) -> Tuple[float, float, float]:
            return remembered(("window", f, ang, px, py, r), lambda: _match_window(
                search.level(f), tp.rotated(ang, f), px, py, r))

        def coarse(ang: float, region: Tuple[int, int, int, int], tp: _Template = tp,
                   fc: int = fc, lc: _Level = search.level(fc)
                   ) -> Optional[Tuple[float, float, float, bool]]:
            rend = tp.rotated(ang, fc)
            if rend.empty:
                return None
            return _best(lc, rend, *region) + (rend.textured,)

        # coarse search: for every blob of b, the renditions rotated to its orientation (both
        # ways round, theta being defined mod pi) and the unrotated one, over every placement
        # that overlaps that blob (elsewhere b's moving image is zero), off-screen included
        lc = search.level(fc)
        n = tp.size // fc
        to_full = (pad + tp.origin[0], pad + tp.origin[1])
        r = reach.get(blob.label) if reach else None
        bound = None if r is None else _reach_window(to_full, r, fc, n)
        windows = {}
        for bb in blobs_b:
            region = _within(_blob_window(lc, bb, fc, n), bound, n)
            if region is not None:
                windows[bb.label] = region
        found = []
        sure = False
        for bb in _partners(blob, [bb for bb in blobs_b if bb.label in windows],
                            labels_a.shape):
            d = _wrap(bb.theta - blob.theta)
            angles = [0.0]
            turns = [d, _wrap(d + math.pi)]
            if tp.elongation < _ROUND:
                # no orientation to go by: every turn, smallest first
                turns = sorted(turns + [_wrap(a) for a in _ROUND_TURNS], key=abs)
            for a in turns:
                if all(abs(_wrap(a - c)) > math.radians(0.5) for c in angles):
                    angles.append(a)
            region = windows[bb.label]
            for ang in angles:
                got = remembered(("coarse", fc, ang, region),
                                 lambda ang=ang, region=region: coarse(ang, region))
                if got is None:
                    continue
                x, y, v, textured = got
                found.append((v, ang, x, y))
                if v >= _EARLY and textured:  # a flat blob's silhouette is too lenient
                    sure = True
                    break
            if sure:
                break
        prior = priors.get(blob.label) if priors else None

        def handicap(ang: float, x: float, y: float, f: int) -> float:
            """Turn and prior handicap of a placement (x, y) at level f."""
            h = _turn_cost(ang)
            if prior is not None:
                h += prior.cost(ang, x * f - to_full[0], y * f - to_full[1], tp.radius)
            return h

        prior_at = None
        if prior is not None:
            # the predicted motion, matched at the coarse level within PRIOR_PX of its placement
            px = (prior.translation[0] + to_full[0]) / fc
            py = (prior.translation[1] + to_full[1]) / fc
            inside = (0 <= px <= lc.shape[1] - n and 0 <= py <= lc.shape[0] - n)
            if not inside:
                prior = None  # predicted beyond the padded frame: nothing to try there
            elif not remembered(("empty", fc, prior.angle),
                                lambda: (tp.rotated(prior.angle, fc).empty,))[0]:
                x, y, v = match(fc, prior.angle, px, py, prior.window(fc))
                prior_at = (v, prior.angle, x, y)
                found.append(prior_at)
        if not found:
            out.append(fail)
            continue
        found.sort(key=lambda c: -(c[0] - handicap(c[1], c[2], c[3], fc)))
        step_c = min(math.radians(2.0), fc / tp.radius)
        step_f = min(math.radians(1.0), ff / tp.radius)
        k = fc // ff
        lf = search.level(ff)
        refined: List[Tuple[float, float, float, float]] = []
        picked: List[Tuple[float, float, float]] = []
        # a sure coarse match is refined alone unless another rendition scored close to it (a
        # checkerboard turned by 180 degrees looks alike at the coarse level: the finer one tells)
        close = len(found) > 1 and found[1][0] > found[0][0] - _SURE_MARGIN
        top_k = 1 if sure and not close else _TOP_K
        # also refined: the prediction if it is convincing at all, and the best rendition with
        # a smaller turn than the first if it scored nearly as well (three identical blades:
        # the neighbouring blade's rendition may come out a little better at this level)
        todo = list(found[:top_k])
        if prior_at is not None and prior_at not in todo:
            todo.append(prior_at)
        turn0 = abs(_wrap(found[0][1]))
        smaller = [c for c in found if abs(_wrap(c[1])) < turn0 - math.radians(5.0)
                   and c[0] >= found[0][0] - _SMALLER_MARGIN]
        if smaller and smaller[0] not in todo:
            todo.append(smaller[0])
        for cand in todo:
            v, ang, x, y = cand
            if cand is not prior_at and any(
                    abs(_wrap(ang - a)) < math.radians(0.5) and abs(x - px) < 2 and abs(y - py) < 2
                    for a, px, py in picked):
                continue  # the same rendition found again near another blob of b
            picked.append((ang, x, y))
            # local angle search at the coarse level, then re-match at the finer level (in a
            # small window) with a finer angle search; the finer score decides. The prediction
            # skips the coarse search (a fine texture, e.g. stripes, aliases at the coarse
            # level: the true placement may score low there and drift)
            if cand is prior_at and ff != fc:
                x, y, v = match(ff, ang, (prior.translation[0] + to_full[0]) / ff,
                                (prior.translation[1] + to_full[1]) / ff, prior.window(ff))
                ang, x, y, v = _climb(match, ff, ang, x, y, v, step_f)
            elif ff != fc:
                ang, x, y, v = _climb(match, fc, ang, x, y, v, step_c)
                x, y, v = match(ff, ang, x * k, y * k, k + 1)
                ang, x, y, v = _climb(match, ff, ang, x, y, v, step_f)
            else:
                ang, x, y, v = _climb(match, fc, ang, x, y, v, step_c)
                ang, x, y, v = _climb(match, fc, ang, x, y, v, step_c / 4.0)
            refined.append((ang, x, y, v))
        ang, x, y, v = _choose(refined, lambda c: handicap(c[0], c[1], c[2], ff),
                               prior, to_full, ff, tp.radius)
        # judged at the finer level: full resolution is too strict under deformation
        score = remembered(("judge", ff, ang, x, y),
                           lambda: (_judge(lf, tp.rotated(ang, ff), x, y),))[0]
        x, y = x * ff, y * ff
        if ff > 1:
            # last fraction of a pixel: the score peak of a textured blob is about one pixel
            # wide at any level, so a parabola through samples ff px apart is biased (up to a
            # quarter sample); one small full-resolution match at the final angle removes that
            # (kept only if its peak lies inside the window, i.e. it is a real maximum)
            # (on the central part of the blob only, at most _FINE_MAX_SIDE px across: cheap)
            r = ff // 2 + 1
            half = _FINE_MAX_SIDE // 2

            def last(ang: float = ang, x: float = x, y: float = y, r: int = r,
                     tp: _Template = tp) -> Tuple[float, float]:
                if 2 * half + 1 < tp.size:
                    rd, ix, iy = _central(tp, ang, half)
                else:
                    rd, ix, iy = tp.rotated(ang, 1), 0, 0
                x1, y1, _ = _match_window(search.level(1), rd, x + ix, y + iy, r)
                return x1 - ix, y1 - iy
            x1, y1 = remembered(("last", ang, x, y, r), last)
            if abs(x1 - x) < r and abs(y1 - y) < r:
                x, y = x1, y1
        dx = x - pad - tp.origin[0]
        dy = y - pad - tp.origin[1]
        out.append(BlobMotion(blob.label, float(_wrap(ang)), (float(dx), float(dy)),
                              blob.centroid, float(score), bool(score >= min_score)))
    return out


def blob_field(labels: np.ndarray, motions: Sequence[BlobMotion],
               shape: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """Per-pixel vector map V of the blob motions: for a pixel x of a matched blob with centroid
    c, rotation R and translation t, ``V(x) = R (x - c) + c + t - x``; zero elsewhere (background
    and unmatched blobs). labels: int (H, W) label image of frame a (``shape`` is accepted for
    the architecture's signature and must match it). Returns float32 (H, W, 2)."""
    labels = np.asarray(labels)
    h, w = labels.shape
    if shape is not None and tuple(shape[:2]) != (h, w):
        raise ValueError(f"blob_field: labels are {w}x{h}, shape says {shape}")
    n = int(labels.max()) + 1 if labels.size else 1
    # per-label parameters of V(x) = A (x - c) + t with A = R - I; zero rows = no motion
    par = np.zeros((max(n, 1), 6), np.float32)  # a00 a01 a10 a11 (as c-1, -s, s, c-1), bx, by
    for m in motions:
        if not m.matched or not (0 < m.label < n):
            continue
        c, s = math.cos(m.angle), math.sin(m.angle)
        cx, cy = m.centroid
        tx, ty = m.translation
        # V = (c-1)(x-cx) - s (y-cy) + tx ; s (x-cx) + (c-1)(y-cy) + ty
        par[m.label] = (c - 1.0, -s, s, c - 1.0,
                        tx - (c - 1.0) * cx + s * cy, ty - s * cx - (c - 1.0) * cy)
    field = np.zeros((h, w, 2), np.float32)
    moving = par.any(axis=1)
    if not moving.any():
        return field
    # only the pixels of matched blobs (a fraction of the frame) are computed
    flat = labels.ravel()
    at = np.flatnonzero(moving[flat])
    p = par[flat[at]]
    ys, xs = np.divmod(at, w)
    xs, ys = xs.astype(np.float32), ys.astype(np.float32)
    out = field.reshape(-1, 2)
    out[at, 0] = p[:, 0] * xs + p[:, 1] * ys + p[:, 4]
    out[at, 1] = p[:, 2] * xs + p[:, 3] * ys + p[:, 5]
    return field
