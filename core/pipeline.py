"""Orchestration: frames -> plate -> masks -> motion fields (cached) -> smear -> frames.

This module only sequences the stages: ``analyze`` estimates and caches motion (stages 1-4 and
the frame-edge extents, :mod:`core.edges`), ``render`` smears from the cache (stage 5,
:func:`core.compose.smear_frame`), ``render_frame`` gives one (optionally reduced) frame for
previews, ``blur`` does both after validating everything. All frame indices here are 0-based
positions in the sequence (the CLI converts frame numbers).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from .cache import FrameMotion, MotionCache, default_cache_dir
from .cadence import mask_box
from .coherence import implausible_sides, opposite_prior
from .compose import ForegroundMask, foreground_mask, match_channels, render_inputs, smear_frame
from .edges import beyond_at_analysis
from .errors import Cancelled, LocusError
from .files import top_missing
from .frames_io import (FrameSequence, PathLike, check_output_location, file_digest,
                        open_sequence, write_image)
from .motion import (ExplainedPair, PairMotion, TrackedPair, explain_pair, finish_pair,
                     frame_data, gray8_of, mirror_unexplained, side_error, track_pair)
from .objects import carried, carry, invert, news, scaled
from .turning import turning_parts
from .plate import load_plate, match_exposure, shot_noise
from .shadow import separate_shadows, track_shadows
from .progress import Progress, as_progress
from .segment import auto_threshold, display_rgb, segment_frame
from .shots import ShotPlates, clip_camera
from .settings import EstimateSettings, RenderSettings

__all__ = ["analyze", "render", "render_frame", "blur", "validate_job", "cache_key",
           "removed_on_error"]


# --------------------------------------------------------------------------------------------
# cache key
# --------------------------------------------------------------------------------------------

def cache_key(seq: FrameSequence, est: EstimateSettings) -> str:
    """Motion cache key, from content only: the frames' :meth:`FrameSequence.content_key`, the
    estimation settings without the plate's path, and the user plate file's content digest. A
    moved project, or farm chunks reaching the frames and a shared cache through different
    paths, find the same cache; editing a frame or the plate gives a new key."""
    plate = f"plate:{file_digest(est.plate)}" if est.plate else "median"
    k = replace(est, plate=None).key()
    frames = seq.content_key()
    h = hashlib.sha1(f"{frames}|{k}|{plate}".encode()).hexdigest()[:8]
    return f"{frames}{k}{h}"


# --------------------------------------------------------------------------------------------
# analyze / render
# --------------------------------------------------------------------------------------------

def segmentation_threshold(seq: FrameSequence, est: EstimateSettings, cache: MotionCache,
                           shot: int = 0, frames: Optional[Sequence[int]] = None) -> float:
    """The user's threshold, or the one derived from shot ``shot``'s noise (its ``frames``;
    measured once, :func:`core.plate.shot_noise`, and cached)."""
    if est.threshold is not None:
        return float(est.threshold)
    noise = cache.load_noise(shot)
    if noise is None:
        noise = shot_noise(seq, frames=frames)
        cache.save_noise(noise, shot)
    return auto_threshold(noise)


def analyze(seq: FrameSequence, est: EstimateSettings, cache_dir: PathLike,
            frames: Optional[Sequence[int]] = None,
            progress: Optional[Progress] = None) -> MotionCache:
    """Estimate and cache the mask and forward/backward fields of ``frames`` (0-based, default
    all). Frames already cached under the same key are skipped; only a frame and its two
    neighbours are in memory at a time. progress: update('plate', ...) then ('analyze', done, total)."""
    est.validate()
    idx = seq.indices(frames)
    prog = as_progress(progress)
    root = Path(os.path.abspath(os.fspath(cache_dir)))
    if root.exists() and root.resolve() in seq.input_folders():
        raise LocusError(f"motion cache {cache_dir} is the input folder; choose another folder")
    cache = MotionCache(cache_dir, cache_key(seq, est))
    todo = [i for i in idx if not cache.has(i)]
    if not todo:
        prog.update("analyze", 0, 0)
        return cache
    # the clip's shots and camera: a pair across a cut is never estimated (a shot's first and
    # last frames are treated like the ends of a sequence), each shot has its own plate, a
    # moving shot's brought to each frame's view
    shots = ShotPlates(seq, clip_camera(seq, cache, bool(est.camera), progress), cache,
                       est.plate, progress)
    shots.shot_plate(shots.shot_index(todo[0]))
    prog.update("analyze", 0, len(todo))
    thresholds: Dict[int, float] = {}

    def threshold_of(j: int) -> float:
        k = shots.shot_index(j)
        if k not in thresholds:
            thresholds[k] = segmentation_threshold(seq, est, cache, k,
                                                   list(shots.track.shots[k].frames()))
        return thresholds[k]

    noises: Dict[int, Optional[float]] = {}

    def noise_of(j: int) -> Optional[float]:
        """Shot j's noise when the threshold is derived from it (with the user's own: None)."""
        k = shots.shot_index(j)
        if k not in noises:
            threshold_of(j)    # measures and caches it
            noises[k] = None if est.threshold is not None else cache.load_noise(k)
        return noises[k]
    window: Dict[int, Tuple[np.ndarray, np.ndarray, object]] = {}   # (gray, mask, FrameData)
    shadows: Dict[int, Tuple[np.ndarray, np.ndarray]] = {}   # (shadow, its layer) of window's frames
    displays: Dict[int, Tuple[np.ndarray, np.ndarray]] = {}
    frame_disp: Dict[int, np.ndarray] = {}

    def plate_of(j: int) -> Tuple[np.ndarray, np.ndarray]:
        """(plate RGB, its display encoding) in frame j's pixels; a locked-off shot's once."""
        cam = shots.camera(j)
        key = j if cam.moving else -1 - cam.shot
        if key not in displays:
            if len(displays) > 3:
                displays.clear()
            p = np.ascontiguousarray(shots.plate(j)[..., :3])
            displays[key] = (p, display_rgb(p))  # encoded once, not per frame
        return displays[key]

    def get(j: int) -> Tuple[np.ndarray, np.ndarray, object]:
        if j not in window:
            rgb = np.ascontiguousarray(seq.read(j)[..., :3])
            disp = frame_disp[j] = display_rgb(rgb)
            plate_rgb, plate_disp = plate_of(j)
            m = np.asarray(segment_frame(rgb, plate_rgb, threshold_of(j),
                                         min_area=int(est.min_blob_area), frame_display=disp,
                                         plate_display=plate_disp, noise=noise_of(j)), bool)
            # cast shadows apart: an object is tracked without the shadow it touches (core.shadow)
            if m.any():
                obj, sh, dark = separate_shadows(rgb, match_exposure(plate_rgb, rgb, m), m,
                                                 int(est.min_blob_area))
            else:
                obj, sh, dark = m, m, None
            shadows[j] = (sh, dark)
            # the frame's gray and blobs, shared by its forward and backward pairs; the RGB is
            # not kept (nothing after the segmentation reads it: the estimates read the
            # FrameData), the gray stands in for it (its (H, W) shape)
            prep = frame_data(rgb, obj, disp)
            window[j] = (prep.gray, obj, prep)
        return window[j]

    # Objects merged into one blob at frame i are fitted with the objects' motions from the
    # neighbouring pairs (core.objects): frame i's pair to the other side, mirrored, and the
    # pair i-1 -> i, carried on or inverted. Those pairs are taken as explained with the
    # motions of their own neighbouring estimates made without such motions ("raw"), so that
    # an object's motion found while the blobs were apart reaches a pair two frames on (a
    # merged blob matched as one object at i -> i+1 is fitted with what i -> i-1 found from
    # i-1 -> i). They are made when frame i needs them, so that frame i's analysis depends on
    # the frames it reads and not on which frames were analysed before it.
    # Each estimate goes through core.motion's three stages, each done once for what it
    # depends on: the tracking per (pair, priors); what follows per (pair, the tracked
    # motions, the carried ones), so priors that do not change the tracking share it; the
    # flow only for the estimates a frame keeps (a raw one superseded by its re-estimate with
    # carried motions, or wanted for its rigid motions only, is never flowed). The results
    # are shared, never edited in place.
    tracked: Dict[tuple, TrackedPair] = {}
    explained: Dict[tuple, ExplainedPair] = {}
    finished: Dict[tuple, PairMotion] = {}
    final: Dict[Tuple[int, int], PairMotion] = {}
    settled: Dict[Tuple[int, int], list] = {}  # (i, j) -> its rigid motions, with raw carries
    objects_of: Dict[int, np.ndarray] = {}    # frame -> its blob labels, merged blobs split

    def explain(i: int, j: int, priors: Optional[dict], cands: Sequence = ()
                ) -> Tuple[ExplainedPair, tuple]:
        """The pair i -> j tracked with ``priors`` and explained with the carried motions
        ``cands`` (before the flow), and the key of the estimate it gives."""
        tk = (i, j, None if not priors else tuple(sorted((k, repr(v))
                                                          for k, v in priors.items())))
        t = tracked.get(tk)
        if t is None:
            fa, ma, pa = get(i)
            fb, mb, pb = get(j)
            t = tracked[tk] = track_pair(fa, ma, fb, mb, est, prep_a=pa, prep_b=pb,
                                         priors=priors)
        ek = (i, j, t.key(), tuple(repr(m) for m in cands))
        if ek not in explained:
            explained[ek] = explain_pair(t, cands)
        return explained[ek], ek

    def finish(e: ExplainedPair, ek: tuple) -> PairMotion:
        """The estimate (with the flow) of an explained pair, once."""
        if ek not in finished:
            finished[ek] = finish_pair(e)   # its field is zero outside frame i's mask
        return finished[ek]

    def forget(lo: int, hi: int) -> None:
        """Drop the estimates of pairs with a frame outside lo..hi (no longer in memory)."""
        for memo in (tracked, explained, finished):
            for key in [k for k in memo if min(k[:2]) < lo or max(k[:2]) > hi]:
                del memo[key]

    def raw_pair(i: int, j: int) -> ExplainedPair:
        return explain(i, j, None)[0]

    def needs_carry(e: ExplainedPair) -> bool:
        return bool(e.unexplained or e.partial or e.guessed is not None)

    def carried_from(i: int, j: int, rigid: Callable[[int, int], list]) -> list:
        """Motions for the pair i -> j from the pairs i -> k (k on the other side) and
        i-1 -> i, whose rigid motions ``rigid(a, b)`` gives."""
        out = []
        k = 2 * i - j
        if 0 <= k < len(seq) and shots.same_shot(i, k):
            out += carry({(i, k): rigid(i, k)}, i, j)
        if i >= 1 and shots.same_shot(i - 1, i) and get(i - 1)[1].any():
            before = rigid(i - 1, i)
            out += ([scaled(invert(m), i - j) for m in before] if j < i
                    else [scaled(carried(m), j - i) for m in before])
        return out

    def settled_rigid(i: int, j: int) -> list:
        """The rigid motions of the pair i -> j (no priors), explained with the motions of
        the raw pairs around it (a pure function of the frames, kept for the next frames)."""
        if (i, j) not in settled:
            e = raw_pair(i, j)
            if needs_carry(e):
                cands = carried_from(i, j, lambda a, b: raw_pair(a, b).rigid)
                if news(cands, e.rigid):
                    e = explain(i, j, None, cands)[0]
            if len(settled) >= 8:
                del settled[next(iter(settled))]
            settled[(i, j)] = e.rigid
        return settled[(i, j)]

    def carried_into(i: int, j: int) -> list:
        """Motions for the pair i -> j from the settled pairs i -> k (k on the other side)
        and i-1 -> i."""
        return carried_from(i, j, settled_rigid)

    used: Dict[Tuple[int, int], np.ndarray] = {}   # each pair's field as frame i's analysis had it

    def pair(i: int, j: int, priors: Optional[dict] = None) -> Optional[PairMotion]:
        if not shots.same_shot(i, j):
            return None
        ma = get(i)[1]
        if not ma.any():
            return PairMotion(np.zeros(ma.shape + (2,), np.float32))
        if (i, j) in final:
            return final[(i, j)]
        for key in [key for key in final if key[0] != i]:
            del final[key]
        e, ek = explain(i, j, priors)
        if needs_carry(e):
            cands = carried_into(i, j)
            if news(cands, e.rigid):
                e, ek = explain(i, j, priors, cands)
        pm = final[(i, j)] = finish(e, ek)
        if (i, j) not in used:
            used[(i, j)] = pm.field   # as estimated, before mirroring (never edited in place)
        if pm.objects is not None and i not in objects_of:
            if len(objects_of) >= 4:
                del objects_of[next(iter(objects_of))]
            objects_of[i] = pm.objects   # frame i's merged blobs split into their objects
        return pm

    def fld(pm: Optional[PairMotion]) -> Optional[np.ndarray]:
        return None if pm is None else np.asarray(pm.field, np.float32)

    def forward_pair(i: int) -> Optional[PairMotion]:
        """Frame i's motion to i+1 as its own analysis on ones estimates it: chosen with the
        motion its backward pair predicts (core.coherence)."""
        bwd = pair(i, i - 1) if i > 0 else None
        return pair(i, i + 1, opposite_prior(bwd.blobs) if bwd is not None else None)

    def reverse(i: int, j: int, field: Optional[np.ndarray]
                ) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(field, mask) of frame j (= i +- 1) towards frame i as frame j's analysis estimates
        it, for the consistency check of frame i's ``field`` towards j, and the pixels it is
        checked at: those where ``field`` is the estimator's displacement to j (not a velocity
        over a longer pose interval, nor a mirrored side)."""
        if field is None or not (0 <= j < len(seq)) or not shots.same_shot(i, j):
            return None
        own = used.get((i, j))
        if own is None:
            return None
        if (j, i) not in used:
            if j > i:
                pair(j, i)        # frame j's backward (its analysis estimates it first)
            else:
                forward_pair(j)
        rev = used.get((j, i))
        if rev is None:
            return None
        # compared on the box around frame i's moving pixels (the only ones checked)
        at = np.zeros(own.shape[:2], bool)
        box = mask_box(get(i)[1])
        if box is not None:
            at[box] = (np.abs(np.asarray(field, np.float32)[box] - own[box]) <= 1e-3).all(axis=2)
        return rev, get(j)[1], at

    def trusted(i: int, m: FrameMotion) -> FrameMotion:
        # the confidence of vectors to frames i-1 / i+1 (core.confidence), and the fields
        # limited by it, for the objects on ones (the others' vectors point to other poses)
        if not m.mask.any():
            return m
        from .confidence import limited_fields
        prep = get(i)[2]
        judged, labels = m.mask, prep.labels
        cad = m.cadence
        if cad is not None:
            if cad.held or len(cad.objects) != len(prep.blobs):
                return m
            ones = np.zeros(int(labels.max()) + 1, bool)
            for blob, run in zip(prep.blobs, cad.objects):
                ones[blob.label] = run == 1
            judged = m.mask & ones[labels]
            if not judged.any():
                return m
            labels = np.where(judged, labels, 0)
        split = objects_of.pop(i, None)
        if split is not None:
            # each object of a merged blob has its own plausible motion
            labels = np.where(labels > 0, split, 0)
        nxt = frame_disp.get(i + 1) if m.forward is not None else None
        prv = frame_disp.get(i - 1) if m.backward is not None else None
        f, b, conf = limited_fields(frame_disp[i], judged, labels, m.forward, nxt, m.backward,
                                    prv, threshold_of(i),
                                    next_backward=(reverse(i, i + 1, m.forward)
                                                   if nxt is not None else None),
                                    prev_forward=(reverse(i, i - 1, m.backward)
                                                  if prv is not None else None))
        return replace(m, forward=f, backward=b, confidence=conf)

    def with_turning(i: int, m: FrameMotion) -> FrameMotion:
        # the parts of a turning object that the mask misses (a hub turning in place), for
        # frames on ones in a locked-off shot (core.turning)
        cad = m.cadence
        on_ones = cad is None or (not cad.held and cad.on_ones)
        if (m.forward is None or m.backward is None or not m.mask.any() or not on_ones
                or (m.camera is not None and m.camera.moving)
                or not (shots.same_shot(i, i + 1) and shots.same_shot(i, i - 1))):
            return m
        prep = get(i)[2]
        found = turning_parts(gray8_of(prep), gray8_of(get(i + 1)[2]), gray8_of(get(i - 1)[2]),
                              m.mask, prep.labels, prep.blobs, m.forward, m.backward)
        if found is None:
            return m
        mask, f, b = found
        conf = m.confidence
        if conf is not None:
            conf = np.where(mask & ~m.mask, np.float32(1.0), conf).astype(np.float32)
        return replace(m, mask=mask, forward=f, backward=b, confidence=conf)

    def with_shadows(i: int, m: FrameMotion, own: bool = False) -> FrameMotion:
        # frame i's shadows back into its mask, each region tracked on its own into the
        # neighbour frames (across a hold it moves with its caster: the neighbours repeat a pose).
        # own: m's fields and confidence are frame i's alone (else they are copied first: the
        # frames of a hold share theirs)
        get(i)
        sh, dark = shadows[i]
        if not sh.any():
            return replace(m, shadow=sh, neighbour_masks=None)
        cad = m.cadence
        on_ones = cad is None or cad.on_ones

        def layer(j: int, fld: Optional[np.ndarray]) -> Optional[np.ndarray]:
            if fld is None or not on_ones or not shots.same_shot(i, j):
                return None
            get(j)
            return shadows[j][1]
        f, b = track_shadows(sh, dark, m.mask, m.forward, m.backward,
                             layer(i + 1, m.forward), layer(i - 1, m.backward))
        out = []
        for fld, sfld in ((m.forward, f), (m.backward, b)):
            if fld is not None and sfld is not None:
                fld = np.array(fld, np.float32, copy=not own)
                fld[sh] = sfld[sh]
            out.append(fld)
        conf = m.confidence
        if conf is not None:
            conf = np.array(conf, np.float32, copy=not own)
            conf[sh] = 1.0
        return replace(m, mask=m.mask | sh, forward=out[0], backward=out[1], shadow=sh,
                       confidence=conf, neighbour_masks=None)

    def with_revealed(i: int, m: FrameMotion) -> FrameMotion:
        # where the neighbour frames hold frame i's colour nothing left it over the exposure:
        # the plate must not show there (core.confidence.revealed). With holds, against every
        # frame up to the longest hold (or pose interval) of the frame's objects each way, so
        # that both frames of a hold see the same poses around them (the same picture).
        if not m.mask.any():
            return m
        from .cache import revealed_region
        from .cadence import MAX_HOLD
        from .confidence import revealed
        from .segment import NOISE_K
        cam = m.camera if m.camera is not None and m.camera.moving else None
        reach = 1
        cad = m.cadence
        if cad is not None:
            runs = [r for r in (cad.run[1], *cad.objects) if r <= MAX_HOLD]
            reach = max([1, *runs, *(int(round(v)) for v in cad.intervals)])
            reach = min(reach, MAX_HOLD)
        # both sides: at a shot's first or last pose the smear mirrors the one side it has,
        # which says nothing of the other (with holds, every frame of that pose alike)
        lo, hi = i, i
        if cad is not None:
            first = shots.track.shot_of(i).start
            lo, hi = first + cad.run[0], first + cad.run[0] + cad.run[1] - 1
        if not (0 <= lo - 1 and hi + 1 < len(seq) and shots.same_shot(i, lo - 1)
                and shots.same_shot(i, hi + 1)):
            return m
        sides = []
        for j in [i + d for d in range(-reach, reach + 1) if d]:
            if 0 <= j < len(seq) and shots.same_shot(i, j):
                g = None
                if cam is not None:   # frame i's pixels to frame j's, through the canvas
                    gi, gj = shots.track.to_canvas(i), shots.track.to_canvas(j)
                    g = np.linalg.inv(gj) @ gi
                # a frame the analysis does not hold is only read (not segmented nor kept)
                disp = frame_disp.get(j)
                if disp is None:
                    disp = display_rgb(np.ascontiguousarray(seq.read(j)[..., :3]))
                sides.append((disp, g))
        noise = noise_of(i)
        if noise is None:
            noise = threshold_of(i) / NOISE_K
        # the plate as the frame's smear sees it (brought to its exposure)
        from .colour import srgb_to_linear
        plate_rgb, plate_disp = plate_of(i)
        matched = match_exposure(plate_rgb, srgb_to_linear(frame_disp[i]), m.mask)
        if matched is not plate_rgb:   # another exposure: encoded again (else plate_of's)
            plate_disp = display_rgb(matched)
        return replace(m, revealed=revealed(frame_disp[i], sides, noise,
                                            revealed_region(m.mask), plate_disp))

    poses: Dict[int, object] = {}   # with holds: each shot's, on its own frames

    def shot_camera(shot, k: int, j: int) -> np.ndarray:
        """The camera from the shot's frame k's pixels to its frame j's (shot-relative)."""
        return np.linalg.inv(shot.to_canvas[j]) @ shot.to_canvas[k]

    def shot_poses(i: int) -> Tuple[object, int]:
        """(the hold analysis of frame i's shot, the shot's first frame)."""
        from .cadence import pose_frame_motion
        shot = shots.track.shot_of(i)
        a = shot.start
        if a not in poses:
            poses.clear()
            poses[a] = pose_frame_motion(len(shot), lambda j: get(a + j),
                                         lambda k, j, pri=None: pair(a + k, a + j, pri),
                                         int(est.min_blob_area),
                                         None if shot.static else
                                         lambda k, j: shot_camera(shot, k, j))
        return poses[a], a

    for done, i in enumerate(todo, 1):
        prog.check()
        if est.holds:
            pf, a = shot_poses(i)
            lo, hi = (a + k for k in pf.keep(i - a))
            if done == 1 or todo[done - 2] != i - 1:
                lo = min(lo, i - 2)   # frame i-1's own analysis (its forward) is not known
        else:
            lo, hi = i - 1, i + 1
        for j in [j for j in window if j < lo or j > hi]:
            del window[j]
            frame_disp.pop(j, None)
            shadows.pop(j, None)
        for key in [k for k in used if min(k) < lo or max(k) > hi]:
            del used[key]
        forget(lo, hi)
        if est.holds:
            pm = replace(pf(i - a), camera=shots.camera(i))
            tm = with_turning(i, trusted(i, pm))   # new fields when limited or turned, else shared
            cache.save(i, with_revealed(i, with_shadows(i, tm, own=tm is not pm)))
            prog.update("analyze", done, len(todo))
            continue
        _, mask, prep = get(i)
        # backward first: the forward is chosen with the motion it predicts (core.coherence)
        bwd = pair(i, i - 1)
        fwd = pair(i, i + 1, opposite_prior(bwd.blobs) if bwd is not None else None)
        # the estimates are kept for the neighbours' analyses: edited here on copies
        fwd, bwd = (None if pm is None else replace(pm, field=pm.field.copy(),
                                                    unexplained=list(pm.unexplained),
                                                    started=list(pm.started))
                    for pm in (fwd, bwd))

        def keeps_own(forward: bool, lab: int, box, sel, own, mirrored) -> bool:
            # a blob keeps its own field where it explains its neighbour as well
            a8, b8 = gray8_of(prep), gray8_of(get(i + 1 if forward else i - 1)[2])
            return side_error(a8, b8, box, sel, own) <= side_error(a8, b8, box, sel, mirrored)
        implausible_sides(fwd, bwd, prep.labels, prep.blobs,
                          (get(i + 1)[1], get(i - 1)[1]) if fwd is not None and bwd is not None
                          else None, keeps_own)
        mirror_unexplained(fwd, bwd, prep.labels, keeps_own)
        f, b = fld(fwd), fld(bwd)
        # the neighbours' masks are in the window already (their pairs were estimated)
        m_prev = get(i - 1)[1] if shots.same_shot(i, i - 1) and mask.any() else None
        m_next = get(i + 1)[1] if shots.same_shot(i, i + 1) and mask.any() else None
        beyond = beyond_at_analysis(mask, f, b, m_prev, m_next)  # None off the frame edge
        nbm = (m_prev, m_next) if (m_prev is not None or m_next is not None) else None
        cache.save(i, with_revealed(i, with_shadows(i, with_turning(i, trusted(
            i, FrameMotion(mask, f, b, beyond, nbm, camera=shots.camera(i)))))))
        prog.update("analyze", done, len(todo))
    return cache


def render(seq: FrameSequence, cache: MotionCache, rnd: RenderSettings, out_dir: PathLike,
           frames: Optional[Sequence[int]] = None, progress: Optional[Progress] = None,
           fmt: Optional[str] = None) -> List[Path]:
    """Smear ``frames`` (0-based, default all) from ``cache`` and write them to ``out_dir`` with
    the input's names, format and bit depth (``fmt`` such as 'exr' overrides the format). Every
    file is written atomically: a Cancelled mid-way leaves only complete files.
    progress: update('render', done, total). Returns the written paths."""
    rnd.validate()
    check_output_location(out_dir, seq)
    idx = seq.indices(frames)
    cache.require(seq, idx)
    info = seq.output_info(fmt)
    need_plate = rnd.fill != "frame" or rnd.shadows
    fg = foreground_mask(rnd, seq)
    prog = as_progress(progress)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: List[Path] = []
    prog.update("render", 0, len(idx))
    # I/O overlaps the smear (file decoding and encoding release the GIL, the smear's
    # accumulation holds it): one thread reads ahead (every read goes through it, so a movie is
    # read by one thread only), one writes behind; at most one frame of each is in flight.
    reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="locus-read")
    writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="locus-write")
    ahead: Dict[int, Future] = {}
    pending: Optional[Future] = None

    def load(j: int) -> Tuple[np.ndarray, FrameMotion]:
        return seq.read(j), cache.load(j)

    try:
        for done, i in enumerate(idx, 1):
            prog.check()
            frame, motion = (ahead.pop(i, None) or reader.submit(load, i)).result()
            if done < len(idx) and idx[done] not in ahead:
                ahead[idx[done]] = reader.submit(load, idx[done])
            plate = cache.frame_plate(motion) if need_plate else None   # its shot's, in its view
            # the cast shadows and their motion come with the cached motion
            res = smear_frame(frame, motion, plate, rnd, fg.get(i) if fg else None)
            if pending is not None:
                written.append(pending.result())
                prog.update("render", done - 1, len(idx))
            prog.check()  # cancelled in that report: this frame is not written
            path = out / seq.output_name(i, info.ext)
            pending = writer.submit(lambda p=path, r=res: (write_image(p, r, info), p)[1])
        if pending is not None:
            written.append(pending.result())
            pending = None
            prog.update("render", len(idx), len(idx))
    finally:
        # a cancel or an error: the frame being written is finished (atomically) or not there
        for fut in ahead.values():
            fut.cancel()
        reader.shutdown(wait=True)
        writer.shutdown(wait=True)
    return written


def render_frame(seq: FrameSequence, cache: MotionCache, index: int, rnd: RenderSettings,
                 scale: float = 1.0, frame: Optional[np.ndarray] = None) -> np.ndarray:
    """Frame ``index`` blurred from the cache, at ``scale`` times the resolution (see
    :func:`core.compose.render_inputs`). Returns (h, w, C) float32 linear, straight alpha."""
    rnd.validate()
    frame, motion, plate, fgm = render_inputs(seq, cache, index, rnd, scale, frame)
    return smear_frame(frame, motion, plate, rnd, fgm)


# --------------------------------------------------------------------------------------------
# one call
# --------------------------------------------------------------------------------------------

def validate_job(seq: FrameSequence, output: PathLike, est: EstimateSettings,
                 rnd: RenderSettings, frames: Optional[Sequence[int]] = None,
                 fmt: Optional[str] = None) -> List[int]:
    """Every check ``blur`` makes before it writes anything; returns the 0-based indices."""
    est.validate()
    rnd.validate()
    seq.output_info(fmt)
    check_output_location(output, seq)
    idx = seq.indices(frames)
    if est.plate:
        load_plate(est.plate, seq.info)
    if rnd.mask:
        ForegroundMask(rnd.mask, seq)
    return idx


def blur(source, output: PathLike, est: EstimateSettings, rnd: RenderSettings,
         frames: Optional[Sequence[int]] = None, cache_dir: Optional[PathLike] = None,
         plate: Optional[PathLike] = None, progress: Optional[Progress] = None,
         fmt: Optional[str] = None) -> List[Path]:
    """Analyze + render ``source`` (anything :func:`open_sequence` takes, or a FrameSequence)
    into the folder ``output``. Parameters, the output location, frame sizes, the plate and the
    foreground mask are all checked before anything is written; if a frame turns out unreadable
    later, the folders this call created are removed again. cache_dir defaults to
    ``<output>/.locus-cache``; ``plate`` (a file) overrides ``est.plate``."""
    if plate is not None:
        est = replace(est, plate=os.fspath(plate))
    est.validate()
    rnd.validate()
    seq = source if isinstance(source, FrameSequence) else open_sequence(source)
    out = Path(output)
    idx = validate_job(seq, out, est, rnd, frames, fmt)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir(out)
    with removed_on_error(out, cdir):
        cache = analyze(seq, est, cdir, idx, progress)
        return render(seq, cache, rnd, out, idx, progress, fmt)


@contextlib.contextmanager
def removed_on_error(*paths: PathLike) -> Iterator[None]:
    """Remove the folders among ``paths`` (their highest new ancestor) that did not exist
    before, if the block raises a LocusError other than Cancelled: bad input writes nothing."""
    created = [p for p in (top_missing(Path(q)) for q in paths) if p is not None]
    try:
        yield
    except Cancelled:
        raise
    except LocusError:
        for p in created:
            shutil.rmtree(p, ignore_errors=True)
        raise
