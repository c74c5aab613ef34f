"""Scrub preview: blurred frames at preview resolution from the motion cache, fast to redo.

Stepping to a frame reads and shrinks its inputs once; they stay in a small in-memory LRU, so
moving the shutter, comet or interpolation slider on a frame already seen only re-runs the smear.
While a frame is shown, the inputs of the frame the user is likely to step to next (the next one
in the direction of the last step) are prepared on a background thread, so that stepping through
a shot costs about one smear per frame.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Dict, Optional, Tuple

import numpy as np

from .cache import FrameMotion, MotionCache
from .frames_io import FrameSequence
from .compose import render_inputs, resize_to, smear_frame
from .settings import RenderSettings


class PreviewRenderer:
    """Renders frames of ``seq`` from ``cache`` at a reduced ``scale`` (0 < scale <= 1).

    capacity: how many frames' prepared inputs are kept (each ~ 4 images at preview size).
    prefetch: prepare the likely next frame in the background (see the module docstring).
    """

    def __init__(self, seq: FrameSequence, cache: MotionCache, capacity: int = 8,
                 prefetch: bool = True) -> None:
        self.seq = seq
        self.cache = cache
        self.capacity = max(1, int(capacity))
        self.prefetch = bool(prefetch)
        self._inputs: "OrderedDict[tuple, Tuple[np.ndarray, FrameMotion, Optional[np.ndarray]]]" = OrderedDict()
        self._plates: dict = {}
        self._plate_lock = threading.Lock()
        self._pending: Dict[tuple, Future] = {}
        self._pool: Optional[ThreadPoolExecutor] = None
        self._last: Optional[int] = None
        self.stats = {"prepared": 0, "reused": 0, "prefetched": 0}

    def _plate(self, scale: float) -> Optional[np.ndarray]:
        """The plate at ``scale`` shared by every frame (one locked-off shot), else None (each
        frame's plate is its shot's, in its view: prepared with the frame)."""
        with self._plate_lock:
            if scale not in self._plates:
                track = self.cache.load_camera()
                if track is not None and (track.cuts or track.moves()):
                    self._plates[scale] = None
                else:
                    plate = self.cache.load_plate()
                    self._plates[scale] = resize_to(plate, scale) if plate is not None and scale != 1.0 else plate
            return self._plates[scale]

    def _prepare(self, index: int, rnd: RenderSettings, scale: float):
        plate = self._plate(scale) if rnd.fill != "frame" or rnd.shadows else None
        frame, motion, plate, fgm = render_inputs(self.seq, self.cache, index, rnd, scale,
                                                  plate=plate)
        return frame, motion, fgm, plate

    def _take_pending(self, key: tuple):
        """The background-prepared inputs of ``key`` (waiting for them), or None (not
        prefetched, or it failed: the caller then prepares them itself and sees the error)."""
        fut = self._pending.pop(key, None)
        if fut is None:
            return None
        try:
            got = fut.result()
        except Exception:  # noqa: BLE001 - re-done in the foreground, which reports it
            return None
        self.stats["prefetched"] += 1
        return got

    def _schedule(self, index: int, rnd: RenderSettings, scale: float) -> None:
        """Prepare the frame after ``index`` in the direction of the last step (both ways
        after a jump) in the background."""
        last, self._last = self._last, index
        step = 0 if last is None else index - last
        targets = [index + 1] if step == 1 else [index - 1] if step == -1 else [index + 1, index - 1]
        for j in targets:
            key = (j, float(scale), rnd.mask)
            if not 0 <= j < len(self.seq) or key in self._inputs or key in self._pending:
                continue
            if not self.cache.has(j):
                continue
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="locus-preview")
            self._pending[key] = self._pool.submit(self._prepare, j, rnd, float(scale))
        # keep only what the next steps can use
        for key in [k for k in self._pending if abs(k[0] - index) > 2]:
            self._pending.pop(key).cancel()

    def render(self, index: int, rnd: RenderSettings, scale: float = 0.5) -> np.ndarray:
        """Frame ``index`` (0-based) blurred with ``rnd`` at ``scale``: (h, w, C) float32 linear,
        straight alpha; the same pixels as ``core.pipeline.render_frame(..., scale)``."""
        rnd.validate()
        key = (int(index), float(scale), rnd.mask)
        got = self._inputs.get(key)
        if got is None:
            got = self._take_pending(key)
            if got is None:
                got = self._prepare(index, rnd, float(scale))
            self._inputs[key] = got
            while len(self._inputs) > self.capacity:
                self._inputs.popitem(last=False)
            self.stats["prepared"] += 1
        else:
            self._inputs.move_to_end(key)
            self.stats["reused"] += 1
        frame, motion, fgm, plate = got
        if plate is None and (rnd.fill != "frame" or rnd.shadows):   # prepared without one
            plate = self.cache.frame_plate(motion)
            if plate is not None and scale != 1.0:
                plate = resize_to(plate, float(scale))
        if self.prefetch:
            self._schedule(int(index), rnd, float(scale))
        # the cast shadows and their motion come with the cached motion
        return smear_frame(frame, motion, plate, rnd, fgm)

    def wait(self) -> None:
        """Let the background preparation finish (or drop what has not started)."""
        for fut in list(self._pending.values()):
            fut.cancel()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._pending.clear()

    def clear(self) -> None:
        """Forget the prepared inputs (call when the cache or the frames change)."""
        self.wait()
        self._inputs.clear()
        with self._plate_lock:
            self._plates.clear()
        self._last = None
