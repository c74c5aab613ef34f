"""Synthetic shots whose motion no 2-D rigid model explains, with analytic true fields: a textured
ball rolling (seen from above, its texture turns inside the moving round silhouette) and a
textured sheet that bends and stretches as it travels.

Images are *linear* float32 RGB (H, W, 3) over a textured backdrop that doubles as the clean
plate. ``true_field(i, j)`` is position in frame j minus position in frame i at frame i's pixels
(pixels, x right, y down), and ``seen(i, j)`` the pixels of the object in frame i that frame j
still shows (a rolling ball hides the points that turn over its far side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Tuple

import cv2
import numpy as np

from core.colour import srgb_to_linear
from synth_motion import colour, texture

W, H = 320, 240


def _solid_noise(seed: int, waves: int = 40, shortest: float = 9.0, longest: float = 40.0
                 ) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """A smooth, non-periodic 3-D texture in [0, 1]: a sum of plane waves of random direction,
    wavelength (px) and phase. Returns f(x, y, z) over arrays."""
    rng = np.random.default_rng(seed)
    dirs = rng.standard_normal((waves, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    lam = np.exp(rng.uniform(math.log(shortest), math.log(longest), waves))
    k = dirs * (2.0 * math.pi / lam)[:, None]
    amp = np.sqrt(lam / longest)
    phase = rng.uniform(0.0, 2.0 * math.pi, waves)

    def f(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        v = np.zeros(np.shape(x), np.float64)
        for (kx, ky, kz), a, p in zip(k, amp, phase):
            v += a * np.sin(kx * x + ky * y + kz * z + p)
        return 0.5 + 0.5 * v / (np.abs(amp).sum() * 0.35)
    return f


def _backdrop(seed: int) -> np.ndarray:
    return colour(texture(H, W, seed, 0.12, 0.42), (1.0, 0.95, 0.9))


@dataclass
class RollingBall:
    """A ball of ``radius`` px seen from straight above (orthographic), rolling right without
    slipping at ``speed`` px/frame: it turns by speed / radius rad/frame about the image's y
    axis, so its centre point moves about twice as far as its silhouette and points turn over
    its leading side out of view."""

    frames: List[np.ndarray]
    plate: np.ndarray
    masks: List[np.ndarray]
    centres: List[Tuple[float, float]]
    radius: float
    turn: float  # rad/frame

    def _points(self, i: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        cx, cy = self.centres[i]
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        px, py = xs - cx, ys - cy
        pz = np.sqrt(np.maximum(self.radius ** 2 - px * px - py * py, 0.0))
        return px, py, pz, xs

    def true_field(self, i: int, j: int) -> np.ndarray:
        px, py, pz, _ = self._points(i)
        a = self.turn * (j - i)
        qx = px * math.cos(a) + pz * math.sin(a)
        dx = self.centres[j][0] + qx - (self.centres[i][0] + px)
        dy = np.full_like(dx, self.centres[j][1] - self.centres[i][1])
        f = np.stack([dx, dy], -1).astype(np.float32)
        f[~self.masks[i]] = 0.0
        return f

    def seen(self, i: int, j: int) -> np.ndarray:
        """Ball pixels of frame i whose surface point frame j shows (facing the camera by more
        than a fifth of the radius: the limb is too foreshortened to be located)."""
        px, py, pz, _ = self._points(i)
        a = self.turn * (j - i)
        qz = -px * math.sin(a) + pz * math.cos(a)
        return self.masks[i] & (qz > 0.2 * self.radius) & (pz > 0.2 * self.radius)


def _checker(cell: float) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """A soft solid checker in [0, 1] of cubes ``cell`` px on a side (Blender's checker
    texture in the object's coordinates, its edges smoothed over about a pixel)."""
    def f(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        k = math.pi / cell
        c = np.sin(k * x) * np.sin(k * y) * np.sin(k * z + 0.5)
        return 0.5 + 0.5 * np.tanh(3.0 * c)
    return f


def rolling_ball(speed: float = 32.0, radius: float = 70.0, n: int = 3, seed: int = 5,
                 checker: bool = False, shading: float = 0.25, rolls: bool = True
                 ) -> RollingBall:
    """A textured ball rolling right ``speed`` px/frame (see :class:`RollingBall`), lit from
    the upper left (its shading moves with the silhouette, not with the texture; ``shading``:
    the share of the brightness the light's angle decides). checker: a solid checker whose
    period is the silhouette's move (:func:`_checker`, cubes of half the speed) instead of
    smooth noise: where the ball faces the camera its texture moves twice the speed, two
    periods, so it looks there as if the ball slid with its silhouette. rolls=False: the ball
    slides without turning (its texture moves with the silhouette)."""
    turn = speed / radius if rolls else 0.0
    tex = _checker(speed / 2.0) if checker else _solid_noise(seed)
    low = 0.6 if checker else 0.3  # the checker's dark cells stay apart from the backdrop
    bg = _backdrop(seed)
    centres = [(30.3 + radius + k * speed, 118.6 + 0.4 * k) for k in range(n)]
    light = np.array([-0.35, -0.45, 0.82])
    light /= np.linalg.norm(light)
    frames, masks = [], []
    ss = 4  # supersampling of the silhouette's edge
    for k, (cx, cy) in enumerate(centres):
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        px, py = xs - cx, ys - cy
        r2 = px * px + py * py
        pz = np.sqrt(np.maximum(radius ** 2 - r2, 0.0))
        a = -turn * k  # body coordinates: the point turned back to frame 0
        bx, bz = px * math.cos(a) + pz * math.sin(a), -px * math.sin(a) + pz * math.cos(a)
        albedo = low + (1.0 - low) * np.clip(tex(bx, py, bz), 0.0, 1.0)
        n_dot_l = (px * light[0] + py * light[1] + pz * light[2]) / radius
        shade = 1.0 - shading + shading * np.clip(n_dot_l, 0.0, 1.0)
        obj = colour((albedo * shade).astype(np.float32), (0.95, 0.85, 0.7))
        off = (np.arange(ss) + 0.5) / ss - 0.5
        cover = np.zeros((H, W), np.float64)
        for ox in off:
            for oy in off:
                cover += ((px + ox) ** 2 + (py + oy) ** 2) <= radius ** 2
        al = (cover / (ss * ss)).astype(np.float32)[..., None]
        srgb = al * obj + (1.0 - al) * bg
        frames.append(srgb_to_linear(srgb))
        masks.append(al[..., 0] > 0.5)
    return RollingBall(frames, srgb_to_linear(bg), masks, centres, radius, turn)


@dataclass
class BendingSheet:
    """A textured sheet of ``size`` (w, h) px whose texture point u (sheet coordinates, centre
    c) is drawn at ``x = p + (s_x (u_x - c_x) + b ((u_y - c_y) / (h / 2))^2, s_y (u_y - c_y))``
    in frame k: it travels by p, stretches by s and bows by b px (a sail, a cloak, a body
    bending), so no rotation + translation fits it."""

    frames: List[np.ndarray]
    plate: np.ndarray
    masks: List[np.ndarray]
    poses: List[Tuple[float, float, float, float, float]]  # px, py, sx, sy, bow
    size: Tuple[int, int]

    def _to_sheet(self, k: int, xs: np.ndarray, ys: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        px, py, sx, sy, bow = self.poses[k]
        w, h = self.size
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        vy = (ys - py) / sy
        vx = (xs - px - bow * (vy / (h / 2.0)) ** 2) / sx
        return vx + cx, vy + cy

    def _to_image(self, k: int, ux: np.ndarray, uy: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        px, py, sx, sy, bow = self.poses[k]
        w, h = self.size
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        vx, vy = ux - cx, uy - cy
        return px + sx * vx + bow * (vy / (h / 2.0)) ** 2, py + sy * vy

    def true_field(self, i: int, j: int) -> np.ndarray:
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        ux, uy = self._to_sheet(i, xs, ys)
        x2, y2 = self._to_image(j, ux, uy)
        f = np.stack([x2 - xs, y2 - ys], -1).astype(np.float32)
        f[~self.masks[i]] = 0.0
        return f

    def seen(self, i: int, j: int) -> np.ndarray:
        return self.masks[i]


def bending_sheet(step: float = 40.0, n: int = 3, seed: int = 7,
                  poses: Optional[List[Tuple[float, float, float, float, float]]] = None
                  ) -> BendingSheet:
    """A 56 x 90 px textured sheet moving right ``step`` px/frame (and a little down) while it
    bows by +-14 px and stretches by +-12 % from frame to frame; or through the given
    ``poses`` (:class:`BendingSheet`: px, py, sx, sy, bow per frame)."""
    size = (56, 90)
    w, h = size
    sheet = colour(texture(h, w, seed + 100, 0.55, 0.98), (0.9, 1.0, 0.8))
    bg = _backdrop(seed)
    if poses is None:
        poses = [(72.4 + k * step, 116.3 + 3.1 * k, 1.0 + 0.12 * (-1) ** k,
                  1.0 - 0.06 * (-1) ** k, 14.0 * (-1) ** k) for k in range(n)]
    n = len(poses)
    shot = BendingSheet([], srgb_to_linear(bg), [], poses, size)
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float32)
    alpha_src = np.zeros((h + 2, w + 2), np.float32)
    alpha_src[1:-1, 1:-1] = 1.0
    sheet_p = cv2.copyMakeBorder(sheet, 1, 1, 1, 1, cv2.BORDER_REPLICATE)
    for k in range(n):
        ux, uy = shot._to_sheet(k, xs, ys)
        mx, my = (ux + 1.0).astype(np.float32), (uy + 1.0).astype(np.float32)
        o = cv2.remap(sheet_p, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        al = cv2.remap(alpha_src, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                       borderValue=0.0)[..., None]
        srgb = al * o + (1.0 - al) * bg
        shot.frames.append(srgb_to_linear(srgb))
        shot.masks.append(al[..., 0] > 0.5)
    return shot


@dataclass
class Walker:
    """A walker made of rigid textured parts (torso, head, two arms, two legs) drawn back to
    front: the torso travels while the limbs swing about shoulders and hips, so the silhouette
    changes shape from frame to frame and no single rigid motion fits it. ``placements[k][p]``
    is the 3x3 map from part p's texture to the image in frame k; ``visible[k]`` the part
    (index, -1 for none) seen at each pixel."""

    frames: List[np.ndarray]
    plate: np.ndarray
    masks: List[np.ndarray]
    placements: List[List[np.ndarray]]
    visible: List[np.ndarray]

    def true_field(self, i: int, j: int) -> np.ndarray:
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        f = np.zeros((H, W, 2), np.float32)
        for p in range(len(self.placements[i])):
            sel = self.visible[i] == p
            m = self.placements[j][p] @ np.linalg.inv(self.placements[i][p])
            f[sel, 0] = (m[0, 0] * xs[sel] + m[0, 1] * ys[sel] + m[0, 2] - xs[sel])
            f[sel, 1] = (m[1, 0] * xs[sel] + m[1, 1] * ys[sel] + m[1, 2] - ys[sel])
        f[~self.masks[i]] = 0.0
        return f

    def seen(self, i: int, j: int) -> np.ndarray:
        """Pixels of frame i whose part frame j shows where the part takes them."""
        ys, xs = np.nonzero(self.masks[i])
        f = self.true_field(i, j)
        tx = np.rint(xs + f[ys, xs, 0]).astype(int)
        ty = np.rint(ys + f[ys, xs, 1]).astype(int)
        ok = (tx >= 0) & (tx < W) & (ty >= 0) & (ty < H)
        out = np.zeros((H, W), bool)
        hit = np.zeros(xs.shape, bool)
        hit[ok] = self.visible[j][ty[ok], tx[ok]] == self.visible[i][ys[ok], xs[ok]]
        out[ys[hit], xs[hit]] = True
        return out & self.masks[i]


def walker(step: float = 30.0, n: int = 3, seed: int = 11) -> Walker:
    """A walker ~120 px tall moving right ``step`` px/frame, bobbing 3 px, legs and arms
    swinging +-0.45 rad about hips and shoulders with a phase step of 1.2 rad/frame (the feet
    move up to ~20 px/frame relative to the body)."""
    bg = _backdrop(seed)
    rng = np.random.default_rng(seed)
    # parts: (w, h) px, pivot in the part (x, y), pivot in the body frame, swing sign, depth
    parts = [("arm_back", (10, 44), (5, 4), (0, 4), -1.0),
             ("leg_back", (12, 52), (6, 4), (-2, 58), 1.0),
             ("torso", (30, 60), (15, 0), (0, 0), 0.0),
             ("head", (22, 22), (11, 22), (0, 0), 0.0),
             ("leg_front", (12, 52), (6, 4), (2, 58), -1.0),
             ("arm_front", (10, 44), (5, 4), (0, 4), 1.0)]
    tints = [(0.7, 0.85, 1.0), (0.75, 0.9, 1.0), (1.0, 0.8, 0.55), (1.0, 0.9, 0.8),
             (0.75, 0.9, 1.0), (0.7, 0.85, 1.0)]
    tex = [colour(texture(hp, wp, int(rng.integers(1000)), 0.55, 0.98), t)
           for (_, (wp, hp), _, _, _), t in zip(parts, tints)]
    frames, masks, placements, visible = [], [], [], []
    for k in range(n):
        body = np.array([[1.0, 0.0, 60.0 + k * step], [0.0, 1.0, 70.0 + 3.0 * math.sin(2.0 * k)],
                         [0.0, 0.0, 1.0]])
        phase = 0.45 * math.sin(1.2 * k + 0.4)
        img = bg.copy()
        vis = np.full((H, W), -1, np.int32)
        cover = np.zeros((H, W), np.float32)
        pl = []
        for p, ((name, (wp, hp), (px, py), (bx, by), sgn), t) in enumerate(zip(parts, tex)):
            ang = sgn * phase
            c, s = math.cos(ang), math.sin(ang)
            # part texture -> body: rotate about the part's pivot, put the pivot at (bx, by)
            local = np.array([[c, -s, bx - (c * px - s * py)], [s, c, by - (s * px + c * py)],
                              [0.0, 0.0, 1.0]])
            a = body @ local
            pl.append(a)
            m23 = a[:2]
            o = cv2.warpAffine(t, m23, (W, H), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
            src = np.zeros((hp + 2, wp + 2), np.float32)
            src[1:-1, 1:-1] = 1.0
            shift = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
            al = cv2.warpAffine(src, (a @ shift)[:2], (W, H), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
            img = al[..., None] * o + (1.0 - al[..., None]) * img
            vis[al > 0.5] = p
            cover = np.maximum(cover, al)
        frames.append(srgb_to_linear(img))
        masks.append(cover > 0.5)
        placements.append(pl)
        visible.append(vis)
    return Walker(frames, srgb_to_linear(bg), masks, placements, visible)
