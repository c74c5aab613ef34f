"""Synthetic shots with known rigid motion, for the estimation tests (segment/track/flow/motion).

Every frame is a textured object composited over a textured backdrop with an exactly known
affine placement (cv2.warpAffine, sub-pixel). Images are returned as *linear* float32 RGB, the
backdrop doubles as the clean plate, and the true forward/backward fields are analytic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import cv2
import numpy as np

from core.colour import srgb_to_linear

W, H = 320, 240


def texture(h: int, w: int, seed: int, lo: float, hi: float) -> np.ndarray:
    """Smooth multi-scale noise, sRGB-encoded gray mapped to [lo, hi], float32 (h, w)."""
    rng = np.random.default_rng(seed)
    n = np.zeros((h, w), np.float32)
    for s in (1.5, 4.0, 10.0):
        n += cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), s) * s
    n = (n - n.min()) / max(float(n.max() - n.min()), 1e-6)
    return (lo + (hi - lo) * n).astype(np.float32)


def colour(gray: np.ndarray, tint: Tuple[float, float, float]) -> np.ndarray:
    """sRGB gray (h, w) -> tinted sRGB (h, w, 3)."""
    return np.clip(gray[..., None] * np.float32(tint), 0.0, 1.0).astype(np.float32)


def affine(angle: float, centre_obj: Tuple[float, float], pos: Tuple[float, float]) -> np.ndarray:
    """3x3 map from object-texture coordinates to image coordinates: rotate by angle (clockwise
    positive) about centre_obj, and put centre_obj at pos."""
    c, s = math.cos(angle), math.sin(angle)
    ox, oy = centre_obj
    px, py = pos
    return np.array([[c, -s, px - (c * ox - s * oy)],
                     [s, c, py - (s * ox + c * oy)],
                     [0.0, 0.0, 1.0]])


@dataclass
class Shot:
    """frames: linear float32 (H, W, 3); plate: linear; masks: true bool masks (alpha > 0.5);
    placements: 3x3 object->image maps; angles: object rotation per frame (radians, clockwise)."""

    frames: List[np.ndarray]
    plate: np.ndarray
    masks: List[np.ndarray]
    placements: List[np.ndarray]
    angles: List[float]

    def true_field(self, i: int, j: int) -> np.ndarray:
        """Analytic motion field from frame i to frame j at frame i's pixels (zero off the
        object): position in j minus position in i."""
        m = self.placements[j] @ np.linalg.inv(self.placements[i])
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        nx = m[0, 0] * xs + m[0, 1] * ys + m[0, 2]
        ny = m[1, 0] * xs + m[1, 1] * ys + m[1, 2]
        f = np.stack([nx - xs, ny - ys], axis=-1).astype(np.float32)
        f[~self.masks[i]] = 0.0
        return f

    def true_motion(self, i: int, j: int, point: Tuple[float, float]) -> Tuple[float, Tuple[float, float]]:
        """(rotation, translation of ``point``) from frame i to frame j."""
        m = self.placements[j] @ np.linalg.inv(self.placements[i])
        p = m @ np.array([point[0], point[1], 1.0])
        ang = math.atan2(m[1, 0], m[0, 0])
        return ang, (float(p[0] - point[0]), float(p[1] - point[1]))


def _shot(obj_size: Tuple[int, int], poses: List[Tuple[float, Tuple[float, float]]],
          seed: int = 1, flat: bool = False, alpha_src: np.ndarray = None) -> Shot:
    ow, oh = obj_size
    bg = colour(texture(H, W, seed, 0.12, 0.42), (1.0, 0.95, 0.9))
    if flat:
        obj = np.full((oh, ow, 3), (0.85, 0.8, 0.7), np.float32)
    else:
        obj = colour(texture(oh, ow, seed + 100, 0.62, 0.98), (0.95, 1.0, 0.85))
    if alpha_src is None:
        alpha_src = np.ones((oh, ow), np.float32)
    centre = ((ow - 1) / 2.0, (oh - 1) / 2.0)
    frames, masks, placements, angles = [], [], [], []
    for ang, pos in poses:
        a = affine(ang, centre, pos)
        m23 = a[:2].astype(np.float64)
        o = cv2.warpAffine(obj, m23, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        al = cv2.warpAffine(alpha_src, m23, (W, H), flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)[..., None]
        srgb = al * o + (1.0 - al) * bg
        frames.append(srgb_to_linear(srgb))
        masks.append(al[..., 0] > 0.5)
        placements.append(a)
        angles.append(ang)
    return Shot(frames, srgb_to_linear(bg), masks, placements, angles)


def translating_square(step: Tuple[float, float] = (33.4, 6.7), n: int = 3) -> Shot:
    """A 60x60 textured square translating ``step`` px/frame."""
    start = (80.3, 100.6)
    return _shot((60, 60), [(0.0, (start[0] + k * step[0], start[1] + k * step[1]))
                             for k in range(n)])


def half_turning_block(n: int = 3) -> Shot:
    """A textured 84x48 block turning 180 degrees per frame while translating: its silhouette
    (and orientation theta) look the same either way round, only its texture tells the turn.
    Placed on whole pixels, so that not even anti-aliasing tells the silhouettes apart."""
    start = (90.5, 110.5)
    return _shot((84, 48), [(math.radians(180.0 * k), (start[0] + 31.0 * k, start[1] + 3.0 * k))
                             for k in range(n)], seed=6)


def rotating_bar(step_deg: float = 35.0, n: int = 3, drift: Tuple[float, float] = (4.3, -2.2)
                 ) -> Shot:
    """A 130x34 textured bar rotating ``step_deg`` deg/frame about its centre (plus a small drift)."""
    start = (158.7, 119.4)
    return _shot((130, 34), [(math.radians(10.0 + k * step_deg),
                              (start[0] + k * drift[0], start[1] + k * drift[1]))
                             for k in range(n)], seed=2)


def entering(step: float = 34.6, n: int = 3) -> Shot:
    """A 70x56 textured block entering from the left edge, ``step`` px/frame; in frame 0 less
    than half of it is on screen."""
    start = (-8.2, 131.3)
    return _shot((70, 56), [(0.0, (start[0] + k * step, start[1] + 1.1 * k)) for k in range(n)],
                 seed=3)


def flat_l_shape(step_deg: float = 40.0, n: int = 3) -> Shot:
    """An untextured (flat colour) L-shaped piece, 90x70, turning ``step_deg`` deg/frame about
    its bounding box centre while drifting: only the silhouette can be matched."""
    alpha = np.zeros((70, 90), np.float32)
    alpha[:, :30] = 1.0
    alpha[45:, :] = 1.0
    return _shot((90, 70), [(math.radians(-20.0 + k * step_deg), (150.2 + 9.3 * k, 118.6 - 4.1 * k))
                            for k in range(n)], seed=5, flat=True, alpha_src=alpha)


def parting_pair(n: int = 2) -> Shot:
    """Two textured 56x56 blocks side by side (touching: one blob) in frame 0 that move apart,
    -31.3 and +32.6 px/frame: no single rigid motion explains the merged blob of frame 0.
    ``placements`` holds the left block's; use :meth:`parting_true_field` for the truth."""
    bg = colour(texture(H, W, 8, 0.12, 0.42), (1.0, 0.95, 0.9))
    objs = [colour(texture(56, 56, 120 + k, 0.62, 0.98), (0.95, 1.0, 0.85)) for k in range(2)]
    centre = (27.5, 27.5)
    starts, steps = [(132.0, 118.4), (188.0, 118.4)], [(-31.3, 2.1), (32.6, -1.4)]
    frames, masks, places = [], [], []
    for k in range(n):
        srgb = bg.copy()
        m_all = np.zeros((H, W), bool)
        pl = []
        for o, (sx, sy), (dx, dy) in zip(objs, starts, steps):
            a = affine(0.0, centre, (sx + k * dx, sy + k * dy))
            o_img = cv2.warpAffine(o, a[:2], (W, H), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE)
            al = cv2.warpAffine(np.ones((56, 56), np.float32), a[:2], (W, H),
                                flags=cv2.INTER_LINEAR)[..., None]
            srgb = al * o_img + (1.0 - al) * srgb
            m_all |= al[..., 0] > 0.5
            pl.append(a)
        frames.append(srgb_to_linear(srgb))
        masks.append(m_all)
        places.append(pl)
    shot = Shot(frames, srgb_to_linear(bg), masks, [p[0] for p in places], [0.0] * n)
    shot.parts = places  # type: ignore[attr-defined]
    return shot


def parting_true_field(shot: Shot, i: int, j: int) -> np.ndarray:
    """True field of :func:`parting_pair` from frame i to j (zero off the blocks)."""
    f = np.zeros((H, W, 2), np.float32)
    for k in range(2):
        a_i, a_j = shot.parts[i][k], shot.parts[j][k]  # type: ignore[attr-defined]
        al = cv2.warpAffine(np.ones((56, 56), np.float32), a_i[:2], (W, H),
                            flags=cv2.INTER_LINEAR) > 0.5
        d = (a_j @ np.linalg.inv(a_i))[:2, 2]
        f[al] = d
    return f


def static_shot(n: int = 3, noise: float = 2.0 / 255.0) -> Shot:
    """No motion: the backdrop with a little sensor noise (well under the threshold)."""
    rng = np.random.default_rng(7)
    bg = colour(texture(H, W, 4, 0.12, 0.8), (1.0, 0.95, 0.9))
    frames = [srgb_to_linear(np.clip(bg + rng.uniform(-noise, noise, bg.shape).astype(np.float32),
                                     0, 1)) for _ in range(n)]
    eye = np.eye(3)
    return Shot(frames, srgb_to_linear(bg), [np.zeros((H, W), bool)] * n, [eye] * n, [0.0] * n)


#: radius (px) of the rotor's turning hub
HUB_RADIUS = 26


def rotor(n: int = 6, step_deg: float = -40.0, hub: Tuple[float, float] = (160.0, 120.0),
          radius: float = 62.0, seed: int = 11, turning_hub: bool = False) -> Shot:
    """Three identical textured 64x22 blades on a flat hub (part of the backdrop, so each
    blade is a blob of its own) turning in place ``step_deg`` deg/frame about ``hub``: a blade
    turned by ``step_deg`` looks the same as its neighbour turned by ``step_deg + 120``.
    ``placements`` holds blade 0's; ``parts[k][b]`` blade b's in frame k; the angles are
    blade 0's. turning_hub: the hub is a textured disc (radius ``HUB_RADIUS``) turning with the
    blades: its silhouette never moves, so a temporal median keeps it in the plate;
    ``hub_placements[k]`` is its map in frame k (the blades' turn about ``hub``)."""
    bg = colour(texture(H, W, seed, 0.12, 0.42), (1.0, 0.95, 0.9))
    hub_px = (int(round(hub[0])), int(round(hub[1])))
    if not turning_hub:
        cv2.circle(bg, hub_px, 26, (0.5, 0.5, 0.55), -1, cv2.LINE_AA)
    size = 2 * HUB_RADIUS + 8
    hub_tex = colour(texture(size, size, seed + 200, 0.55, 0.98), (1.0, 0.9, 0.75))
    hub_alpha = np.zeros((size, size), np.float32)
    cv2.circle(hub_alpha, (size // 2, size // 2), HUB_RADIUS, 1.0, -1, cv2.LINE_AA)
    hub_places = []
    blade = colour(texture(22, 64, seed + 100, 0.62, 0.98), (0.95, 1.0, 0.85))
    centre = (31.5, 10.5)
    frames, masks, places, angles = [], [], [], []
    for k in range(n):
        srgb = bg.copy()
        m_all = np.zeros((H, W), bool)
        pl = []
        if turning_hub:
            ha = affine(math.radians(10.0 + k * step_deg), (size // 2, size // 2), hub)
            o = cv2.warpAffine(hub_tex, ha[:2], (W, H), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
            al = cv2.warpAffine(hub_alpha, ha[:2], (W, H), flags=cv2.INTER_LINEAR)[..., None]
            srgb = al * o + (1.0 - al) * srgb
            hub_places.append(ha)
        for b in range(3):
            ang = math.radians(10.0 + k * step_deg + 120.0 * b)
            a = affine(ang, centre, (hub[0] + radius * math.cos(ang), hub[1] + radius * math.sin(ang)))
            o = cv2.warpAffine(blade, a[:2], (W, H), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
            al = cv2.warpAffine(np.ones((22, 64), np.float32), a[:2], (W, H),
                                flags=cv2.INTER_LINEAR)[..., None]
            srgb = al * o + (1.0 - al) * srgb
            m_all |= al[..., 0] > 0.5
            pl.append(a)
        frames.append(srgb_to_linear(srgb))
        masks.append(m_all)
        places.append(pl)
        angles.append(math.radians(10.0 + k * step_deg))
    shot = Shot(frames, srgb_to_linear(bg), masks, [p[0] for p in places], angles)
    shot.parts = places  # type: ignore[attr-defined]
    shot.hub_placements = hub_places  # type: ignore[attr-defined]
    return shot


def parts_true_field(shot: Shot, i: int, j: int, size: Tuple[int, int]) -> np.ndarray:
    """True field from frame i to j of a shot of several rigid parts (``shot.parts``, each an
    object of ``size`` (w, h) px), zero off them."""
    ow, oh = size
    f = np.zeros((H, W, 2), np.float32)
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
    for a_i, a_j in zip(shot.parts[i], shot.parts[j]):  # type: ignore[attr-defined]
        on = cv2.warpAffine(np.ones((oh, ow), np.float32), a_i[:2], (W, H),
                            flags=cv2.INTER_LINEAR) > 0.5
        m = a_j @ np.linalg.inv(a_i)
        f[on, 0] = (m[0, 0] * xs + m[0, 1] * ys + m[0, 2] - xs)[on]
        f[on, 1] = (m[1, 0] * xs + m[1, 1] * ys + m[1, 2] - ys)[on]
    return f


@dataclass
class Layered:
    """Textured rigid objects over a backdrop, drawn back to front (the last in front).
    frames: linear float32 (H, W, 3); plate: linear; masks[i][k]: where object k is *seen* in
    frame i (bool, alpha > 0.5, minus what the objects in front cover); placements[i][k]: object
    k's 3x3 object->image map in frame i."""

    frames: List[np.ndarray]
    plate: np.ndarray
    masks: List[List[np.ndarray]]
    placements: List[List[np.ndarray]]

    def true_field(self, i: int, j: int, k: int) -> np.ndarray:
        """Object k's analytic motion from frame i to frame j at frame i's pixels (everywhere)."""
        m = self.placements[j][k] @ np.linalg.inv(self.placements[i][k])
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
        return np.stack([m[0, 0] * xs + m[0, 1] * ys + m[0, 2] - xs,
                         m[1, 0] * xs + m[1, 1] * ys + m[1, 2] - ys], axis=-1).astype(np.float32)


def layered(sizes: List[Tuple[int, int]], poses: List[List[Tuple[float, Tuple[float, float]]]],
            seed: int = 30, flat: Optional[List[bool]] = None,
            disc: Optional[List[bool]] = None) -> Layered:
    """Objects of ``sizes`` (w, h) at ``poses[i][k]`` = (angle, centre position) in frame i,
    each with its own texture (or a flat colour where ``flat[k]``; an ellipse filling its box
    where ``disc[k]``), the later ones in front."""
    bg = colour(texture(H, W, seed, 0.12, 0.42), (1.0, 0.95, 0.9))
    tints = [(0.95, 1.0, 0.85), (1.0, 0.85, 0.95), (0.85, 0.95, 1.0)]
    objs = [np.full((h, w, 3), (0.85, 0.8, 0.7), np.float32) if flat and flat[k]
            else colour(texture(h, w, seed + 1 + k, 0.55, 0.98), tint)
            for k, ((w, h), tint) in enumerate(zip(sizes, tints))]
    alphas = []
    for k, (w, h) in enumerate(sizes):
        al = np.ones((h, w), np.float32)
        if disc and disc[k]:
            yy, xx = np.mgrid[0:h, 0:w]
            al = ((((xx - (w - 1) / 2.0) / (w / 2.0)) ** 2 + ((yy - (h - 1) / 2.0) / (h / 2.0)) ** 2)
                  <= 1.0).astype(np.float32)
            al = cv2.GaussianBlur(al, (0, 0), 0.7)
        alphas.append(al)
    frames, masks, places = [], [], []
    for pose in poses:
        srgb = bg.copy()
        seen, pl = [], []
        for (w, h), o, alpha, (ang, pos) in zip(sizes, objs, alphas, pose):
            a = affine(ang, ((w - 1) / 2.0, (h - 1) / 2.0), pos)
            img = cv2.warpAffine(o, a[:2], (W, H), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REPLICATE)
            al = cv2.warpAffine(alpha, a[:2], (W, H), flags=cv2.INTER_LINEAR)[..., None]
            srgb = al * img + (1.0 - al) * srgb
            m = al[..., 0] > 0.5
            seen = [s & ~m for s in seen] + [m]
            pl.append(a)
        frames.append(srgb_to_linear(srgb))
        masks.append(seen)
        places.append(pl)
    return Layered(frames, srgb_to_linear(bg), masks, places)


def crossing_pair(n: int = 9) -> Layered:
    """Two textured cards crossing in opposite directions at different depths: the back one
    (84x56) moves +15.3 px/frame, the front one (72x60) -14.2 px/frame and 1.1 px down, their
    rows overlapping by about 30 px; they are apart in the first and last frames and one merged
    silhouette in frames 2-4 (the front card covering part of the back one)."""
    back = [(0.0, (95.0 + 15.3 * k, 104.0)) for k in range(n)]
    front = [(0.0, (230.0 - 14.2 * k, 140.0 + 1.1 * k)) for k in range(n)]
    return layered([(84, 56), (72, 60)], [[b, f] for b, f in zip(back, front)])


def blade_and_cap(n: int = 3, step_deg: float = 24.0) -> Layered:
    """One rigid object seen as two blobs: a textured blade (80x24) and, across a 14 px gap
    the plate shows, a flat round cap (26 px across: no texture, and a silhouette that does not
    tell its turn), both turning ``step_deg`` deg/frame about a pivot at (150.4, 120.3) that
    drifts (3.1, -1.7) px/frame."""
    poses = []
    for k in range(n):
        ang = math.radians(15.0 + step_deg * k)
        hx, hy = 150.4 + 3.1 * k, 120.3 - 1.7 * k
        c, s = math.cos(ang), math.sin(ang)
        poses.append([(ang, (hx + c * r, hy + s * r)) for r in (0.0, 67.0)])
    return layered([(80, 24), (26, 26)], poses, seed=40, flat=[False, True], disc=[False, True])


def walkers(n: int = 6, step: float = 15.0, gap: float = 110.0, seed: int = 21) -> Shot:
    """Two alike walker-like figures (the same texture; a 26x44 body on two 10x40 legs that
    swing +-15 degrees about the hips, in opposite phase) walking right ``step`` px/frame, one
    ``gap`` px behind the other: each deforms from frame to frame and looks like the other one
    far away. ``placements`` holds the front body's; the true motion of every pixel is about
    ``step`` px right (the legs' swing adds at most ~9 px)."""
    bg = colour(texture(H, W, seed, 0.12, 0.42), (1.0, 0.95, 0.9))
    tex = colour(texture(48, 48, seed + 100, 0.55, 0.95), (0.95, 1.0, 0.85))
    # (size, offset from the hip, swing phase, where in the texture): the legs are different
    # parts of the cloth, the two figures the same
    parts = [((26, 44), (0.0, -22.0), 0.0, (0, 0)), ((10, 40), (-7.0, 20.0), 1.0, (4, 27)),
             ((10, 40), (7.0, 20.0), -1.0, (6, 37))]
    frames, masks, places = [], [], []
    for k in range(n):
        srgb = bg.copy()
        m_all = np.zeros((H, W), bool)
        for w0 in (0.0, -gap):
            hip = (70.0 + w0 + gap + step * k, 118.0)
            for (pw, ph), (ox, oy), phase, (ty, tx) in parts:
                swing = math.radians(15.0) * phase * math.sin(0.9 * k)
                src = np.ascontiguousarray(tex[ty:ty + ph, tx:tx + pw])
                if phase == 0.0:
                    a = affine(0.0, ((pw - 1) / 2, (ph - 1) / 2), (hip[0] + ox, hip[1] + oy))
                else:  # a leg hangs from the hip and swings about it
                    a = affine(swing, ((pw - 1) / 2, 0.0), (hip[0] + ox, hip[1]))
                o = cv2.warpAffine(src, a[:2], (W, H), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE)
                al = cv2.warpAffine(np.ones((ph, pw), np.float32), a[:2], (W, H),
                                    flags=cv2.INTER_LINEAR)[..., None]
                srgb = al * o + (1.0 - al) * srgb
                m_all |= al[..., 0] > 0.5
        frames.append(srgb_to_linear(srgb))
        masks.append(m_all)
        places.append(affine(0.0, (12.5, 21.5), (70.0 + gap + step * k, 96.0)))
    return Shot(frames, srgb_to_linear(bg), masks, places, [0.0] * n)
