"""The motion cache, between the analysis (stages 1-4) and the smear (stage 5).

Each analysed frame's moving mask (with its cast shadows marked) and forward / backward fields are stored on disk so that a new
shutter, interpolation, comet weighting or fill re-renders without re-estimating motion. A cache
is named by a *key* (the frames' signature + the estimation settings' key): data saved under one
key is never loaded under another. See docs/motion-cache.md for the layout.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

from .cadence import FrameCadence
from .errors import LocusError
from .files import write_bytes_atomic

#: the layout and meaning of the cached motion: raised whenever the estimator would cache
#: different motion for the same frames and settings, so that older caches re-estimate
CACHE_VERSION = 12
MANIFEST = "locus-cache.json"
#: ``FrameMotion.revealed`` is stored this many pixels around the mask (the plate fill's
#: feather and a shadow's soft edge lie within it)
REVEALED_RING = 3
#: name of the motion cache folder inside an output folder when no cache folder is given
DEFAULT_FOLDER = ".locus-cache"


def revealed_region(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``mask`` grown by REVEALED_RING pixels (square), where
    ``FrameMotion.revealed`` is kept."""
    m = np.asarray(mask, bool)
    if not m.any():
        return m.copy()
    side = 2 * REVEALED_RING + 1
    return cv2.dilate(m.astype(np.uint8), np.ones((side, side), np.uint8)) > 0


def default_cache_dir(output: "str | os.PathLike[str]") -> Path:
    """The motion cache folder used for ``output`` when none is given: ``<output>/.locus-cache``."""
    return Path(output) / DEFAULT_FOLDER


@dataclass
class FrameMotion:
    """One frame's motion.

    mask: (H, W) bool moving pixels of this frame.
    forward: (H, W, 2) float32 pixels to frame index+1 (None for the last frame).
    backward: (H, W, 2) float32 pixels to frame index-1 (None for the first frame).
    Both fields are zero outside ``mask`` (only the mask pixels are stored).
    beyond: how far the moving object extends past each frame edge (pixels; see
        :func:`core.edges.beyond_at_analysis`), worked out from the neighbour frames when
        the frame was analysed; None when its mask does not touch the edge.
    """

    mask: np.ndarray
    forward: Optional[np.ndarray]
    backward: Optional[np.ndarray]
    beyond: Optional[Dict[str, np.ndarray]] = None
    #: the moving masks of frames index-1 and index+1 as this frame's analysis found them (None
    #: for a side that does not exist), so that what a render needs of the neighbours (the
    #: shadow tracking) does not depend on whether they are cached too (a chunk of the shot)
    neighbour_masks: Optional[tuple] = None
    #: what the hold detection found at this frame (``core.cadence.FrameCadence``), None when
    #: it was not run (``EstimateSettings.holds`` off)
    cadence: Optional[object] = None
    #: the frame's shot and camera (``core.camera.FrameCamera``; None: one locked-off shot).
    #: With a moving camera, forward / backward are the whole motion on screen.
    camera: Optional[object] = None
    #: (H, W) float32 in [0, 1]: how far the analysis trusts each moving pixel's motion
    #: (:mod:`core.confidence`; the fields are already limited by it), 1 outside the mask;
    #: None if not known. Stored to 1/255.
    confidence: Optional[np.ndarray] = None
    #: (H, W) bool: the pixels of ``mask`` that are a cast shadow (``core.shadow``), found at
    #: analysis; ``forward`` / ``backward`` hold the shadow's own motion there (each region
    #: tracked on its own) and the objects' motion elsewhere. None: not looked for (a motion
    #: made elsewhere); all False: the analysis found none.
    shadow: Optional[np.ndarray] = None
    #: a zero-argument callable giving the moving objects (the mask without cast shadows) of
    #: frames index-1 and index+1, each None where not known, read when asked
    #: (:meth:`MotionCache.load` sets it from the neighbours' entries of the same shot, see
    #: :meth:`MotionCache.load_mask`); None: not offered. ``neighbour_masks`` comes first.
    neighbour_source: Optional[Callable[[], tuple]] = None
    #: (H, W) float32 in [0, 1]: how far the static image behind the smear may be the clean
    #: plate at each pixel (``core.confidence.revealed``): 0 where frame i's colour is held in
    #: its neighbour frames within the noise (nothing left that pixel: its static image is the
    #: frame), 1 where it changes or is not known. Kept on the mask and REVEALED_RING pixels
    #: around it (1 beyond), stored to 1/255; None if not worked out.
    revealed: Optional[np.ndarray] = None

    def neighbours(self) -> Optional[tuple]:
        """(moving mask of index-1, of index+1) as far as known (``neighbour_masks``, else
        ``neighbour_source``), None if neither side is."""
        nbm = self.neighbour_masks
        if nbm is None and self.neighbour_source is not None:
            nbm = self.neighbour_source()
        return nbm if nbm is not None and any(m is not None for m in nbm) else None

    def resized(self, size: Tuple[int, int]) -> "FrameMotion":
        """This motion at ``size`` = (w, h) pixels: masks and fields by nearest, vectors and
        edge extents scaled to the new pixels."""
        w, h = size
        H, W = self.mask.shape
        sx, sy = w / W, h / H
        mask = cv2.resize(self.mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0

        def fld(f: Optional[np.ndarray]) -> Optional[np.ndarray]:
            if f is None:
                return None
            r = cv2.resize(f, (w, h), interpolation=cv2.INTER_NEAREST)
            r[..., 0] *= sx
            r[..., 1] *= sy
            r[~mask] = 0.0
            return r

        beyond = None
        if self.beyond:  # along-edge samples by nearest, depths in the new pixels
            beyond = {}
            for side, ext in self.beyond.items():
                n_new, s_out = (h, sx) if side in ("left", "right") else (w, sy)
                idx = np.minimum((np.arange(n_new) / (n_new / float(len(ext)))).astype(int),
                                 len(ext) - 1)
                beyond[side] = (np.asarray(ext, np.float32)[idx] * np.float32(s_out))
        nbm = None
        if self.neighbour_masks:
            nbm = tuple(None if m is None else
                        cv2.resize(m.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
                        for m in self.neighbour_masks)
        cam = self.camera.scaled(sx, sy) if self.camera is not None else None
        conf = None
        if self.confidence is not None:
            conf = cv2.resize(np.asarray(self.confidence, np.float32), (w, h),
                              interpolation=cv2.INTER_NEAREST)
        shadow = None
        if self.shadow is not None:
            shadow = (cv2.resize(np.asarray(self.shadow, np.uint8), (w, h),
                                 interpolation=cv2.INTER_NEAREST) > 0) & mask
        src = None
        if self.neighbour_source is not None:
            def src(inner=self.neighbour_source) -> tuple:
                return tuple(None if m is None else
                             cv2.resize(m.astype(np.uint8), (w, h),
                                        interpolation=cv2.INTER_NEAREST) > 0
                             for m in inner())
        rev = None
        if self.revealed is not None:
            rev = cv2.resize(np.asarray(self.revealed, np.float32), (w, h),
                             interpolation=cv2.INTER_NEAREST)
        return FrameMotion(mask, fld(self.forward), fld(self.backward), beyond, nbm,
                           self.cadence, cam, conf, shadow, src, rev)


def _atomic_save_npz(path: Path, **arrays) -> None:
    """``np.savez`` of ``arrays`` to ``path``, atomically (see core.files)."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    try:
        write_bytes_atomic(path, buf.getbuffer())
    except LocusError as exc:
        raise LocusError(f"motion cache: {exc}") from None


class MotionCache:
    """Per-frame motion on disk under ``root/<key>/``.

    root: the cache folder (created). key: names the data; opening a root with a new key removes
    the entries of other keys there (they are stale: the frames or estimation settings changed).
    stats: counts 'hits' / 'misses' (from :meth:`has`), 'saves', 'loads', 'plate_hits',
    'plate_saves', so callers and tests can see the cache at work.
    """

    def __init__(self, root: "str | os.PathLike[str]", key: str) -> None:
        if not key or any(c in key for c in "/\\:. "):
            raise LocusError(f"bad motion cache key {key!r}")
        self.root = Path(root)
        self.key = key
        self.dir = self.root / key
        self._plate: Optional[tuple] = None   # (shot, plate) last read
        self.stats = {"hits": 0, "misses": 0, "saves": 0, "loads": 0,
                      "plate_hits": 0, "plate_saves": 0}
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            self._invalidate_others()
            self.dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise LocusError(f"cannot create motion cache {self.root}: {exc.strerror or exc}") from None
        manifest = self.dir / MANIFEST
        if manifest.exists():
            try:
                meta = json.loads(manifest.read_text())
                ok = meta.get("key") == key and meta.get("version") == CACHE_VERSION
            except (OSError, ValueError):
                ok = False
            if not ok:
                self.clear()
        if not manifest.exists():
            write_bytes_atomic(manifest, json.dumps({"key": key, "version": CACHE_VERSION}).encode())

    def _invalidate_others(self) -> None:
        """Remove sibling entries written under other keys (identified by their manifest)."""
        for d in self.root.iterdir():
            if d.name == self.key or not d.is_dir() or not (d / MANIFEST).is_file():
                continue
            shutil.rmtree(d, ignore_errors=True)

    def clear(self) -> None:
        """Drop every entry of this key."""
        self._plate = None
        for f in self.dir.glob("*.npz"):
            try:
                f.unlink()
            except OSError:
                pass

    def _path(self, index: int) -> Path:
        return self.dir / f"frame_{int(index):06d}.npz"

    def has(self, index: int) -> bool:
        """Whether frame ``index`` (0-based position) is cached under this key."""
        found = self._path(index).is_file()
        self.stats["hits" if found else "misses"] += 1
        return found

    def require(self, seq, indices: Sequence[int]) -> None:
        """LocusError naming the first of ``indices`` (0-based positions in ``seq``, whose
        ``numbers`` give the frame numbers) that is not cached under this key."""
        for i in indices:
            if not self.has(i):
                raise LocusError(f"frame {seq.numbers[i]} is not analysed in the motion cache "
                                 f"{self.root}; run analyze first")

    def complete(self, n: int) -> bool:
        """Whether all frames 0..n-1 are cached (does not count in stats)."""
        return all(self._path(i).is_file() for i in range(n))

    def save(self, index: int, motion: FrameMotion) -> None:
        """Store ``motion`` atomically: the mask bit-packed, the vectors only at mask pixels."""
        mask = np.asarray(motion.mask, bool)
        h, w = mask.shape
        flat = mask.ravel()
        arrays = {"shape": np.array([h, w], np.int64), "mask": np.packbits(flat)}
        for name, fld in (("forward", motion.forward), ("backward", motion.backward)):
            if fld is None:
                continue
            fld = np.asarray(fld, np.float32)
            if fld.shape != (h, w, 2):
                raise LocusError(f"{name} field of frame {index} has shape {fld.shape}, expected {(h, w, 2)}")
            arrays[name] = fld.reshape(-1, 2)[flat]
        for side, ext in (motion.beyond or {}).items():
            arrays[f"beyond_{side}"] = np.asarray(ext, np.float32)
        for name, nm in zip(("mask_prev", "mask_next"), motion.neighbour_masks or (None, None)):
            if nm is not None:
                arrays[name] = np.packbits(np.asarray(nm, bool).ravel())
        if motion.cadence is not None:
            arrays["cadence"] = motion.cadence.to_array()
        cam = motion.camera
        if cam is not None:
            arrays["camera_shot"] = np.array(int(cam.shot), np.int64)
            for name in ("to_canvas", "to_next", "to_prev"):
                if getattr(cam, name) is not None:
                    arrays[f"camera_{name}"] = np.asarray(getattr(cam, name), np.float64)
        if motion.confidence is not None:
            conf = np.asarray(motion.confidence, np.float32).ravel()[flat]
            arrays["confidence"] = np.rint(np.clip(conf, 0.0, 1.0) * 255.0).astype(np.uint8)
        if motion.shadow is not None:   # at the mask's pixels, bit-packed
            arrays["shadow"] = np.packbits(np.asarray(motion.shadow, bool).ravel()[flat])
        if motion.revealed is not None:   # on the mask and the ring around it
            ring = revealed_region(mask).ravel()
            rev = np.asarray(motion.revealed, np.float32).ravel()[ring]
            arrays["revealed"] = np.rint(np.clip(rev, 0.0, 1.0) * 255.0).astype(np.uint8)
        _atomic_save_npz(self._path(index), **arrays)
        self.stats["saves"] += 1

    def load(self, index: int) -> FrameMotion:
        """The cached motion of frame ``index``; LocusError if absent or damaged."""
        path = self._path(index)
        try:
            with np.load(path) as z:
                h, w = (int(v) for v in z["shape"])
                flat = np.unpackbits(z["mask"], count=h * w).astype(bool)
                fields = {}
                for name in ("forward", "backward"):
                    if name in z.files:
                        full = np.zeros((h * w, 2), np.float32)
                        full[flat] = z[name]
                        fields[name] = full.reshape(h, w, 2)
                    else:
                        fields[name] = None
                beyond = {f[len("beyond_"):]: z[f] for f in z.files if f.startswith("beyond_")}
                nbm = tuple(np.unpackbits(z[k], count=h * w).astype(bool).reshape(h, w)
                            if k in z.files else None for k in ("mask_prev", "mask_next"))
                cad = FrameCadence.from_array(z["cadence"]) if "cadence" in z.files else None
                cam = None
                if "camera_shot" in z.files:
                    from .camera import FrameCamera
                    cam = FrameCamera(int(z["camera_shot"]), *(
                        z[f"camera_{k}"] if f"camera_{k}" in z.files else None
                        for k in ("to_canvas", "to_next", "to_prev")))
                conf = None
                if "confidence" in z.files:
                    conf = np.ones(h * w, np.float32)
                    conf[flat] = z["confidence"].astype(np.float32) / np.float32(255.0)
                    conf = conf.reshape(h, w)
                shadow = None
                if "shadow" in z.files:
                    shadow = np.zeros(h * w, bool)
                    shadow[flat] = np.unpackbits(z["shadow"], count=int(flat.sum())).astype(bool)
                    shadow = shadow.reshape(h, w)
                rev = None
                if "revealed" in z.files:
                    ring = revealed_region(flat.reshape(h, w)).ravel()
                    rev = np.ones(h * w, np.float32)
                    rev[ring] = z["revealed"].astype(np.float32) / np.float32(255.0)
                    rev = rev.reshape(h, w)
        except FileNotFoundError:
            raise LocusError(f"frame index {index} is not in the motion cache {self.root}; run analyze first") from None
        except (OSError, ValueError, KeyError) as exc:
            raise LocusError(f"motion cache entry {path} is damaged ({exc}); delete {self.root} and analyze again") from None
        self.stats["loads"] += 1
        shot = None if cam is None else int(cam.shot)
        return FrameMotion(flat.reshape(h, w), fields["forward"], fields["backward"],
                           beyond or None, nbm if any(m is not None for m in nbm) else None, cad,
                           cam, conf, shadow,
                           lambda: (self.load_mask(index - 1, shot, (h, w)),
                                    self.load_mask(index + 1, shot, (h, w))), rev)

    def load_mask(self, index: int, shot: Optional[int] = None,
                  shape: Optional[Tuple[int, int]] = None) -> Optional[np.ndarray]:
        """Only the moving objects of frame ``index``: its moving mask without the cast
        shadows ((H, W) bool; it reads those and the camera's shot of the entry), None if the frame is not cached, its entry is damaged, it
        belongs to another shot than ``shot`` (None: a single locked-off shot) or its size is
        not ``shape``."""
        if index < 0:
            return None
        try:
            with np.load(self._path(index)) as z:
                h, w = (int(v) for v in z["shape"])
                other = int(z["camera_shot"]) if "camera_shot" in z.files else None
                if other != shot or (shape is not None and (h, w) != tuple(shape)):
                    return None
                flat = np.unpackbits(z["mask"], count=h * w).astype(bool)
                if "shadow" in z.files:
                    on = np.flatnonzero(flat)
                    flat[on[np.unpackbits(z["shadow"], count=on.size).astype(bool)]] = False
                return flat.reshape(h, w)
        except (OSError, ValueError, KeyError):
            return None

    def load_cadence(self, index: int) -> Optional[FrameCadence]:
        """Only the hold detection's finding of frame ``index`` (None if not cached or found
        without it); reads that one array of the entry."""
        try:
            with np.load(self._path(index)) as z:
                return FrameCadence.from_array(z["cadence"]) if "cadence" in z.files else None
        except (OSError, ValueError, KeyError):
            return None

    def _plate_path(self, shot: int) -> Path:
        return self.dir / ("plate.npz" if int(shot) == 0 else f"plate_shot{int(shot):03d}.npz")

    def save_plate(self, plate: np.ndarray, shot: int = 0) -> None:
        """Store the clean plate of shot ``shot`` ((H, W, 3|4) float32 linear; a moving shot's
        in its canvas's pixels, see core.shots)."""
        plate = np.asarray(plate, np.float32)
        _atomic_save_npz(self._plate_path(shot), plate=plate)
        self._plate = (int(shot), plate)
        self.stats["plate_saves"] += 1

    def save_noise(self, noise: float, shot: int = 0) -> None:
        """Store the shot's noise (standard deviation, fraction of the display range;
        :func:`core.plate.shot_noise`), which the automatic threshold is derived from."""
        _atomic_save_npz(self._noise_path(shot), noise=np.float64(noise))

    def _noise_path(self, shot: int) -> Path:
        return self.dir / ("noise.npz" if int(shot) == 0 else f"noise_shot{int(shot):03d}.npz")

    def load_noise(self, shot: int = 0) -> Optional[float]:
        """The cached noise of shot ``shot``, or None."""
        try:
            with np.load(self._noise_path(shot)) as z:
                return float(z["noise"])
        except (OSError, ValueError, KeyError):
            return None

    def load_plate(self, shot: int = 0) -> Optional[np.ndarray]:
        """The cached plate of shot ``shot``, or None (the last one read is kept in memory)."""
        if self._plate is not None and self._plate[0] == int(shot):
            self.stats["plate_hits"] += 1
            return self._plate[1]
        path = self._plate_path(shot)
        if not path.is_file():
            return None
        try:
            with np.load(path) as z:
                plate = z["plate"]
        except (OSError, ValueError, KeyError):
            return None
        self.stats["plate_hits"] += 1
        self._plate = (int(shot), plate)
        return plate

    def frame_plate(self, motion: FrameMotion) -> Optional[np.ndarray]:
        """The clean plate a frame is rendered with, in the frame's pixels: its shot's plate,
        brought to the frame's view when the camera moves (None when there is none)."""
        cam = motion.camera
        plate = self.load_plate(cam.shot if cam is not None else 0)
        if plate is None or cam is None or cam.to_canvas is None:
            return plate
        from .camera import warp_to_frame
        import cv2
        h, w = motion.mask.shape
        return warp_to_frame(plate, cam.to_canvas, (w, h), cv2.INTER_CUBIC)

    def save_camera(self, track) -> None:
        """Store the clip's camera (a ``core.camera.CameraTrack``)."""
        from .camera import track_arrays
        _atomic_save_npz(self.dir / "camera.npz", **track_arrays(track))

    def load_camera(self):
        """The cached ``core.camera.CameraTrack``, or None."""
        path = self.dir / "camera.npz"
        if not path.is_file():
            return None
        from .camera import track_from_arrays
        try:
            with np.load(path) as z:
                return track_from_arrays({k: z[k] for k in z.files})
        except (OSError, ValueError, KeyError):
            return None

    def __repr__(self) -> str:
        return f"MotionCache({str(self.root)!r}, key={self.key!r})"
