"""Shots and camera at analysis: each shot of a clip gets its own clean plate, and a shot filmed
by a moving camera is segmented against its plate brought to each frame's view.

:func:`clip_camera` gives the clip's :class:`core.camera.CameraTrack` (estimated once, kept in
the motion cache) after :func:`core.camera.check_limits`. :class:`ShotPlates` gives, per frame,
the plate in that frame's pixels: a locked-off shot's temporal median (the shot's frames only,
exactly as if the shot were analysed alone), or for a moving shot the median of its frames
warped into the shot's canvas (:func:`canvas_plate`), warped back to the frame.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np

from .camera import CameraTrack, FrameCamera, Shot, check_limits, track_camera, warp_to_frame
from .errors import LocusError
from .frames_io import FrameSequence
from .plate import clean_plate, load_plate, plate_frames, plate_tolerance, shot_noise
from .progress import Progress

__all__ = ["clip_camera", "canvas_plate", "ShotPlates", "locked_off"]

#: frames a moving shot's canvas plate is the median of (at most)
CANVAS_FRAMES = 21


def locked_off(n: int, size: Tuple[int, int]) -> CameraTrack:
    """The track of a clip taken as one locked-off shot (no estimation)."""
    return CameraTrack(n, size, [None] * max(0, n - 1), [], [Shot(0, n, True, (n - 1) // 2)])


def clip_camera(seq: FrameSequence, cache, enabled: bool = True,
                progress: Optional[Progress] = None) -> CameraTrack:
    """The clip's camera and shots: loaded from ``cache`` (a MotionCache) or estimated (every
    frame read once, reduced) and saved there; ``enabled`` False takes the clip as one
    locked-off shot. LocusError (one line) if a shot's camera does more than Locus compensates."""
    size = (seq.info.width, seq.info.height)
    if not enabled:
        return locked_off(len(seq), size)
    track = cache.load_camera()
    if track is None or track.n != len(seq) or track.size != size:
        track = track_camera(len(seq), seq.read, size, progress)
        cache.save_camera(track)
    check_limits(track, str(seq.source), seq.numbers)
    return track


def canvas_plate(seq: FrameSequence, shot: Shot, keep_alpha: bool = True,
                 max_frames: int = CANVAS_FRAMES, memory_budget: int = 256 * 2 ** 20,
                 progress: Optional[Progress] = None) -> np.ndarray:
    """The clean plate of a moving shot in its canvas's pixels, (ch, cw, C) float32 linear:
    per canvas pixel, the median of the shot's frames (an even subsample, its reference frame
    always in) that see it, warped bicubically; canvas pixels no frame sees take the reference
    frame's edge. progress: update('plate', done, total)."""
    picks = sorted(set(plate_frames(len(seq), list(shot.frames()), max_frames)) | {shot.reference})
    cw, ch = shot.canvas
    channels = 4 if (keep_alpha and seq.info.channels == 4) else 3
    frames: List[np.ndarray] = []
    total = len(picks) + 1
    for k, i in enumerate(picks):
        if progress is not None:
            progress.update("plate", k, total)
        frames.append(np.asarray(seq.read(i)[..., :channels], np.float16))
    h, w = frames[0].shape[:2]
    band = max(1, min(ch, memory_budget // max(1, len(picks) * cw * channels * 4)))
    out = np.empty((ch, cw, channels), np.float32)
    ones = np.ones((h, w), np.float32)
    for r0 in range(0, ch, band):
        r1 = min(ch, r0 + band)
        shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -r0], [0.0, 0.0, 1.0]])
        stack = np.empty((len(picks), r1 - r0, cw, channels), np.float32)
        for j, i in enumerate(picks):
            g = shift @ shot.to_canvas[i - shot.start]
            img = cv2.warpPerspective(frames[j].astype(np.float32), g, (cw, r1 - r0),
                                      flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
            seen = cv2.warpPerspective(ones, g, (cw, r1 - r0), flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0.999
            stack[j] = img.reshape(stack.shape[1:])
            stack[j][~seen] = np.nan
        seen_any = np.isfinite(stack[:, :, :, 0]).any(axis=0)
        with np.errstate(all="ignore"):
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                med = np.nanmedian(stack, axis=0)
        if not seen_any.all():
            g = shift @ shot.to_canvas[shot.reference - shot.start]
            ref = cv2.warpPerspective(frames[picks.index(shot.reference)].astype(np.float32), g,
                                      (cw, r1 - r0), flags=cv2.INTER_CUBIC,
                                      borderMode=cv2.BORDER_REPLICATE).reshape(med.shape)
            med[~seen_any] = ref[~seen_any]
        out[r0:r1] = med
    if progress is not None:
        progress.update("plate", total, total)
    return out


def _channels(img: np.ndarray, channels: int) -> np.ndarray:
    """``img`` with 3 or 4 channels (alpha 1 added, or dropped)."""
    if img.shape[2] == channels:
        return img
    if channels == 4:
        return np.concatenate([img[..., :3], np.ones(img.shape[:2] + (1,), np.float32)], axis=2)
    return img[..., :3]


class ShotPlates:
    """The clean plate of each frame of a clip, in the frame's own pixels, built and cached per
    shot (``cache``: a MotionCache; a shot's plate is saved there once, in its canvas's pixels
    for a moving shot). ``user_plate``: a plate file given for the whole clip (a locked-off
    camera only)."""

    def __init__(self, seq: FrameSequence, track: CameraTrack, cache,
                 user_plate: Optional[str] = None, progress: Optional[Progress] = None) -> None:
        self.seq, self.track, self.cache = seq, track, cache
        self.user_plate = user_plate
        self.progress = progress
        self._shot: Optional[int] = None
        self._plate: Optional[np.ndarray] = None
        if user_plate and track.moves():
            s = next(s for s in track.shots if not s.static)
            raise LocusError(f"a clean plate ({user_plate}) needs a locked-off camera, and the "
                             f"camera moves in frames {seq.numbers[s.start]}-"
                             f"{seq.numbers[s.stop - 1]} of {seq.source}; give no plate")

    def shot_index(self, i: int) -> int:
        return self.track.shots.index(self.track.shot_of(i))

    def same_shot(self, i: int, j: int) -> bool:
        """Whether frames i and j (0-based) are in one shot."""
        return 0 <= j < self.track.n and self.track.shot_of(i) is self.track.shot_of(j)

    def camera(self, i: int) -> FrameCamera:
        """Frame i's camera, as cached with its motion."""
        return FrameCamera(self.shot_index(i), self.track.to_canvas(i), self.track.to_next(i),
                           self.track.to_prev(i))

    def shot_plate(self, k: int) -> np.ndarray:
        """Shot k's plate (the canvas's pixels for a moving shot), loaded or built and saved."""
        if self._shot == k and self._plate is not None:
            return self._plate
        plate = self.cache.load_plate(k)
        if plate is None:
            s = self.track.shots[k]
            channels = 4 if self.seq.info.channels == 4 else 3
            if self.user_plate:
                plate = load_plate(self.user_plate, self.seq.info)
            elif s.static:
                # the shot's noise, measured once: the plate's tolerance and (from the cache)
                # the segmentation threshold
                noise = self.cache.load_noise(k)
                if noise is None:
                    noise = shot_noise(self.seq, frames=list(s.frames()))
                    self.cache.save_noise(noise, k)
                plate = clean_plate(self.seq, frames=list(s.frames()), progress=self.progress,
                                    keep_alpha=True, tol=plate_tolerance(noise), noise=noise)
            else:
                plate = canvas_plate(self.seq, s, progress=self.progress)
            plate = _channels(plate, channels)
            self.cache.save_plate(plate, k)
        self._shot, self._plate = k, plate
        return plate

    def plate(self, i: int) -> np.ndarray:
        """Frame i's plate in its own pixels, (H, W, 3|4) float32 linear."""
        k = self.shot_index(i)
        plate = self.shot_plate(k)
        g = self.track.to_canvas(i)
        if g is None:
            return plate
        return warp_to_frame(plate, g, self.track.size, cv2.INTER_CUBIC)
