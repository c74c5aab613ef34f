"""Stage 5, one frame: the inputs of a smear put together and the blurred frame composed.

:func:`smear_frame` turns a frame, its cached motion and the clean plate into the blurred frame:
the plate is brought to the frame's exposure, the static image behind the smear is built
(:func:`build_fill`, with the cast shadows of :mod:`core.shadow` taken apart), the smear runs in
premultiplied alpha (:func:`core.smear.smear`) and the result is straight alpha again.
:func:`render_inputs` reads one frame's inputs at a reduced scale for previews. The pipeline,
the scrub preview and the retiming all compose their frames here.

Images are (H, W, C) float32 scene-linear, C = 3 or 4, straight alpha unless a name says
otherwise; masks are (H, W) bool.
"""

from __future__ import annotations

import os
from dataclasses import replace
from typing import Dict, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from .cache import FrameMotion, MotionCache
from .camera import camera_blur, object_field
from .errors import LocusError
from .frames_io import FrameInfo, FrameSequence, PathLike, open_sequence, read_image
from .plate import match_exposure, plate_fill
from .rolling import rolling_parts
from .settings import RenderSettings
from .shadow import shadow_layers
from .smear import Exposure, smear

__all__ = ["premultiply", "unpremultiply", "match_channels", "build_fill", "held_fill",
           "ForegroundMask",
           "foreground_mask", "smear_frame", "resize_to", "render_inputs",
           "Neighbour"]

#: (frame, moving mask) of a neighbour frame, or None where it is unknown
Neighbour = Optional[Tuple[np.ndarray, np.ndarray]]


def premultiply(img: np.ndarray) -> np.ndarray:
    """Straight -> premultiplied alpha (RGB only images are returned as they are)."""
    if img.shape[2] != 4:
        return img
    out = img.copy()
    out[..., :3] *= img[..., 3:4]
    return out


def unpremultiply(img: np.ndarray) -> np.ndarray:
    """Premultiplied -> straight alpha (colour 0 where alpha is 0)."""
    if img.shape[2] != 4:
        return img
    out = img.copy()
    a = img[..., 3:4]
    np.divide(img[..., :3], a, out=out[..., :3], where=a > 1e-8)
    out[..., :3][np.broadcast_to(a <= 1e-8, out[..., :3].shape)] = 0.0
    return out


def match_channels(img: np.ndarray, channels: int) -> np.ndarray:
    """``img`` with ``channels`` (3 or 4) channels: alpha dropped, or an opaque one added."""
    if img.shape[2] == channels:
        return img
    if channels == 4:
        return np.concatenate([img[..., :3], np.ones(img.shape[:2] + (1,), np.float32)], axis=2)
    return img[..., :3]


def build_fill(frame: np.ndarray, plate: Optional[np.ndarray], mask: np.ndarray, fill: str) -> np.ndarray:
    """The static image behind the smear: 'plate' = plate inside the moving mask, frame beyond a
    few pixels outside it, faded between (:func:`core.plate.plate_fill`); 'paper' = frame
    inside the mask, plate elsewhere (Brostow & Essa); 'frame' = the frame."""
    if fill == "frame":
        return frame
    if plate is None:
        raise LocusError(f"fill {fill!r} needs a clean plate, and the motion cache has none")
    plate = match_channels(plate, frame.shape[2])
    if fill not in ("plate", "paper"):
        raise LocusError(f"unknown fill {fill!r}")
    if fill == "plate":
        return plate_fill(frame, plate, mask)
    inside, outside = (plate, frame) if fill == "plate" else (frame, plate)
    out = np.array(outside, dtype=np.float32, copy=True)
    np.copyto(out, inside, where=np.asarray(mask, bool)[..., None])
    return out


def held_fill(frame: np.ndarray, fill: np.ndarray, revealed: np.ndarray) -> np.ndarray:
    """``fill`` brought back to ``frame`` where the neighbour frames hold the frame's colour:
    ``frame + revealed (fill - frame)`` (``FrameMotion.revealed``, 0 where nothing left the
    pixel over the exposure, so no plate shows through an object that stays). ``fill`` is
    edited in place where ``revealed`` < 1 and returned."""
    r = np.asarray(revealed, np.float32)
    sel = r < 1.0
    if sel.any():
        f, w = np.asarray(frame, np.float32)[sel], r[sel][:, None]
        fill[sel] = f + w * (fill[sel] - f)
    return fill


class ForegroundMask:
    """The user's foreground mask (nothing is smeared onto it): one image for the whole shot, or
    a sequence (folder / pattern / list) aligned with the input by frame number or else position.
    A pixel is foreground where any colour channel is nonzero (the alpha channel when colour is
    black everywhere). Sizes are checked on creation (LocusError naming the file)."""

    def __init__(self, spec: Union[PathLike, Sequence[PathLike]], seq: FrameSequence) -> None:
        self.spec = spec
        self.seq = seq
        self._single: Optional[np.ndarray] = None
        self._mseq: Optional[FrameSequence] = None
        self._map: Dict[int, int] = {}
        is_file = not isinstance(spec, (list, tuple)) and os.path.isfile(os.fspath(spec))
        if is_file:
            img, info = read_image(spec, "Non-Color")
            self._check(info, os.fspath(spec))
            self._single = self._to_bool(img)
            return
        try:
            mseq = open_sequence(spec, "Non-Color")
        except LocusError as exc:
            raise LocusError(f"foreground mask: {exc}") from None
        self._check(mseq.info, mseq.source)
        if set(seq.numbers) <= set(mseq.numbers):
            self._map = {i: mseq.numbers.index(n) for i, n in enumerate(seq.numbers)}
        elif len(mseq) == len(seq):
            self._map = {i: i for i in range(len(seq))}
        else:
            raise LocusError(f"foreground mask {mseq.source} has {len(mseq)} frames, the input has "
                             f"{len(seq)} (and their frame numbers differ)")
        self._mseq = mseq

    def _check(self, info: FrameInfo, name: str) -> None:
        if (info.width, info.height) != (self.seq.info.width, self.seq.info.height):
            raise LocusError(f"foreground mask {name} is {info.width}x{info.height}, the frames are "
                             f"{self.seq.info.width}x{self.seq.info.height}")

    @staticmethod
    def _to_bool(img: np.ndarray) -> np.ndarray:
        col = img[..., :3].max(axis=2) > 0.0
        if not col.any() and img.shape[2] == 4:
            return img[..., 3] > 0.0
        return col

    def get(self, index: int) -> np.ndarray:
        """(H, W) bool foreground of frame ``index``."""
        if self._single is not None:
            return self._single
        assert self._mseq is not None
        return self._to_bool(self._mseq.read(self._map[index]))


def foreground_mask(rnd: RenderSettings, seq: FrameSequence) -> Optional[ForegroundMask]:
    """The foreground mask ``rnd.mask`` names for ``seq``, or None without one."""
    return ForegroundMask(rnd.mask, seq) if rnd.mask else None


def smear_frame(frame: np.ndarray, motion: FrameMotion, plate: Optional[np.ndarray],
                rnd: RenderSettings, fg_mask: Optional[np.ndarray] = None,
                neighbours=None, window: Optional[Tuple[float, float]] = None, *,
                match_exposure_to_frame: bool = True) -> np.ndarray:
    """One blurred frame ((H,W,C) float32 linear, straight alpha) from its cached motion.

    neighbours: with ``rnd.shadows`` and a motion whose cast shadows the analysis did not find
    (``motion.shadow`` None: made from true vectors, say) only: ((frame, mask) of i-1,
    (frame, mask) of i+1), each None where unknown, or a zero-argument callable returning
    them, called only if the frame has a shadow: its shadows are found and tracked into them
    (:func:`core.shadow.shadow_layers`). A cached motion carries its shadows and their motion.
    The object's extent past the frame edges comes with the motion (``motion.beyond``).
    window: (u0, u1) frames, an exposure not centred on the frame (:mod:`core.retime`);
    cast shadows are then smeared like any moving pixel and comet weighting is not applied.
    match_exposure_to_frame: bring the clean plate to the frame's exposure before it fills the
    smear (flicker between stop-motion exposures; :func:`core.plate.match_exposure`).
    A moving camera (``motion.camera``): with ``rnd.camera_blur`` the static image behind the
    smear is blurred by the camera's motion over the exposure (:func:`core.camera.camera_blur`)
    and the objects smear by their motion on screen; without it, by their own motion only
    (:func:`core.camera.object_field`) over the sharp frame."""
    mask = motion.mask
    cam = motion.camera if motion.camera is not None and motion.camera.moving else None
    blur_camera = cam is not None and rnd.camera_blur
    if not mask.any():
        if blur_camera:   # the camera's own blur of the whole (static) frame
            return unpremultiply(camera_blur(premultiply(frame), cam, rnd.shutter_frames,
                                             rnd.interp, window))
        return frame.copy()
    if cam is not None and not rnd.camera_blur:   # objects by their own motion only
        motion = replace(motion, forward=object_field(motion.forward, mask, cam.to_next),
                         backward=object_field(motion.backward, mask, cam.to_prev))
    if plate is not None and match_exposure_to_frame:
        plate = match_exposure(match_channels(plate, frame.shape[2]), frame, mask)
    layers = None
    if rnd.shadows and window is None:
        if plate is None:
            raise LocusError("shadows need a clean plate, and the motion cache has none")
        layers = shadow_layers(frame, plate, motion, rnd, fg_mask, neighbours)
    if layers is None:
        fill = build_fill(frame, plate, mask, rnd.fill)
    else:
        # the texture outside the shadow is smeared; the plate under the shadow's soft edge and
        # the smeared attenuation make the static image
        mask, att, under = layers
        fill = np.array(build_fill(frame, plate, mask, rnd.fill), np.float32, copy=True)
        fill[under] = match_channels(np.asarray(plate, np.float32), frame.shape[2])[under]
        fill[..., :3] *= att[..., None]
    if motion.revealed is not None and fill is not frame:
        fill = held_fill(frame, fill, motion.revealed)
    pfill = premultiply(fill)
    if blur_camera:   # the static image behind the smear as the moving camera records it
        pfill = camera_blur(pfill, cam, rnd.shutter_frames, rnd.interp, window)
    exposure = Exposure(rnd.shutter_frames, rnd.interp,
                        float(rnd.comet) if window is None else 0.0, window)
    # round bodies turning inside their outline: found where the fields are displacements to
    # the neighbour frames, whose masks the analysis kept (on ones, a locked-off camera)
    cad = motion.cadence
    rolling = (rolling_parts(mask, motion.forward, motion.backward, motion.neighbours)
               if cam is None and (cad is None or cad.on_ones) else [])
    out = smear(premultiply(frame),
                FrameMotion(mask, motion.forward, motion.backward, motion.beyond), pfill,
                exposure, fg_mask,
                overwrite_fill=pfill is not frame,  # a fill built here is ours to reuse
                rolling=rolling)
    return unpremultiply(np.asarray(out, np.float32))


def resize_to(img: np.ndarray, scale: float) -> np.ndarray:
    """``img`` resized by ``scale`` (area filter, in whatever light it is in)."""
    H, W = img.shape[:2]
    size = (max(1, int(round(W * scale))), max(1, int(round(H * scale))))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def render_inputs(seq: FrameSequence, cache: MotionCache, index: int, rnd: RenderSettings,
                  scale: float = 1.0, frame: Optional[np.ndarray] = None,
                  plate: Optional[np.ndarray] = None) -> Tuple[np.ndarray, FrameMotion,
                                                              Optional[np.ndarray],
                                                              Optional[np.ndarray]]:
    """The inputs of one smear at ``scale`` times the resolution: (frame, motion, plate,
    foreground), frame/plate resized by area, mask/fields/foreground by nearest, vectors scaled.
    ``frame``: the full-size frame if the caller already holds it (saves the read);
    ``plate``: the plate already at the target size (saves loading and resizing it)."""
    if not 0 < float(scale) <= 1.0:
        raise LocusError(f"preview scale must be in (0, 1], got {scale}")
    (index,) = seq.indices([index])
    cache.require(seq, [index])
    frame = seq.read(index) if frame is None else np.asarray(frame, np.float32)
    motion = cache.load(index)
    if plate is None and (rnd.fill != "frame" or rnd.shadows):
        plate = cache.frame_plate(motion)   # its shot's, in its view
        if plate is not None and scale != 1.0:
            plate = resize_to(plate, scale)
    fg = foreground_mask(rnd, seq)
    fgm = fg.get(index) if fg else None
    if scale != 1.0:
        frame = resize_to(frame, scale)
        h, w = frame.shape[:2]
        if fgm is not None:
            fgm = cv2.resize(fgm.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
        motion = motion.resized((w, h))
    return frame, motion, plate, fgm
