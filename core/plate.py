"""Stage 1: the clean plate (the static background), or a plate image the user gives.

The plate is estimated per pixel from an evenly spaced subsample of at most ``max_frames``
frames, over the samples where the pixel shows the background. A first segmentation, from the
samples alone, finds the *still* samples (:func:`still_samples`): those that show what the
previous or the next sample shows there (the colour distance, averaged over a 5 x 5 window,
within a few sigma of the shot's noise), outside what a sample's moving region encloses. The
backdrop, wherever two samples in a row show it, is still; a moving object's texture and
outline are not, nor is the backdrop beside its edge. The plate is the temporal median where
at least half the samples lie within the noise tolerance of it (``tol``, a colour distance,
:func:`core.segment.colour_distance`) and one of them is still; elsewhere (two objects whose paths
overlap, each there in part of the shot, leave a mixture at the median) the background is the
value seen still most often (the still sample with the most still samples within ``tol``; between
equals, the one with the most samples of all), and the plate is the median of the still
samples within ``tol`` of it. Where that value is seen in fewer than half the samples the plate
is uncertain; where no sample is still (the backdrop hidden all the time, or seen once: nothing
tells it from an object there) it is filled in from the plate around (``cv2.inpaint``), not
taken from an object, so the objects passing there still differ from it; when that is more
than a third of the frame (nothing stays the same twice: a flicker the still test does not
bear), the most frequent value of all the samples instead. A :class:`core.errors.LocusWarning`
names the uncertain share and the share filled in. Samples are stacked in the files' own
encoding and dtype (uint8 / uint16 / float32): a per-channel median over an odd number of
samples is one of them (even: the lower middle one), so taking it before the (monotonic) sRGB
decoding gives exactly the median in linear light. The stack never exceeds ``memory_budget``
bytes: fewer frames are used first (down to 15), then the image is processed in bands of rows,
reading the subsample once per band (and STILL_HALO rows either side for the still test).
Memory therefore does not grow with the sequence length.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Dict, List, Optional, Sequence

import cv2
import numpy as np

from .errors import LocusError, LocusWarning
from .frames_io import FrameInfo, FrameSequence, decode_samples, read_image
from .progress import Progress, as_progress

MIN_FRAMES = 15


def plate_frames(n: int, frames: Optional[Sequence[int]] = None, max_frames: int = 61) -> List[int]:
    """The evenly spaced, odd-sized (when more than 2) subsample of frame indices to use."""
    cand = sorted(set(int(i) for i in frames)) if frames is not None else list(range(n))
    if not cand:
        raise LocusError("no frames to build the clean plate from")
    k = max(1, min(int(max_frames), len(cand)))
    if k > 2 and k % 2 == 0:
        k -= 1
    pick = np.unique(np.round(np.linspace(0, len(cand) - 1, k)).astype(int))
    return [cand[i] for i in pick]


#: the plate's tolerance (colour distance, fraction of the display range) is at least this
PLATE_TOL_FLOOR = 0.03
#: a sample is still where its colour distance to the same pixel of a neighbouring sample,
#: averaged over a STILL_BOX x STILL_BOX window, is within the still tolerance
#: (:func:`still_tolerance`): the backdrop, seen in both, not a moving object's texture
STILL_BOX = 5
#: the still tolerance is STILL_SIGMAS times the shot's noise (the window's mean distance of two
#: samples of the same backdrop is about 1.3 sigma), at least STILL_FLOOR
STILL_SIGMAS = 3.0
STILL_FLOOR = 0.01
#: a sample's moving region has gaps up to this size (px) closed, and what it encloses filled
#: (an object's plain interior moves with it although its colour stays)
STILL_CLOSE = 5
#: rows a band of the plate reads beyond its own so that the window and the closing see there
#: what they would on the whole frame
STILL_HALO = STILL_BOX // 2 + STILL_CLOSE // 2
#: where no sample is still the plate is filled in from around (cv2.inpaint, Telea's method,
#: this radius in px) ...
INPAINT_RADIUS = 5
#: ... when such pixels are at most this share of the frame (more: nothing in the shot stays
#: the same for two samples, e.g. it flickers; the plate there is the most frequent value)
MAX_FILL = 1.0 / 3.0
#: pixels per chunk of the background search
_CHUNK = 32768


def clean_plate(seq: FrameSequence, frames: Optional[Sequence[int]] = None, max_frames: int = 61,
                memory_budget: int = 512 * 2 ** 20, progress: Optional[Progress] = None,
                keep_alpha: bool = False, tol: Optional[float] = None,
                stats: Optional[Dict[str, float]] = None,
                noise: Optional[float] = None) -> np.ndarray:
    """The background of ``seq`` (0-based ``frames``, default all), (H, W, 3) float32 linear:
    the temporal median over the samples where each pixel shows the background (see the module
    docstring).

    keep_alpha: return (H, W, 4) with the plate's alpha when the frames have alpha (used by the
    pipeline to fill RGBA frames). progress: update('plate', done, total) per frame read.
    noise: the shot's noise (per-channel standard deviation, display range; default: measured,
    :func:`shot_noise`, unless ``tol`` is given: then the noise that tolerance is made for).
    tol: colour distance within which two samples are the same background (default:
    :func:`plate_tolerance` of the noise). stats: if given, receives 'uncertain' (share of the
    frame's pixels that show their background, still, in fewer than half the samples),
    'filled' (share filled in from around: no sample still) and 'searched' (share where the
    median was not the still samples' majority value).
    """
    if noise is None:
        noise = (shot_noise(seq, frames=frames) if tol is None
                 else float(tol) / PLATE_TOL_SIGMAS)
    if tol is None:
        tol = plate_tolerance(noise)
    still_tol = still_tolerance(noise)
    prog = as_progress(progress)
    info = seq.info
    idx = plate_frames(len(seq), frames, max_frames)
    h, w = info.height, info.width
    file_ch = 1 if info.channels == 1 else (4 if info.channels == 4 else 3)
    use_ch = file_ch if (keep_alpha or file_ch != 4) else 3
    itemsize = {"uint8": 1, "uint16": 2}.get(info.dtype, 4)
    row_bytes = w * use_ch * itemsize
    frame_bytes = h * row_bytes
    budget = max(int(memory_budget), row_bytes * 4)
    if len(idx) * frame_bytes > budget:
        fit = budget // max(frame_bytes, 1)
        if fit >= min(MIN_FRAMES, len(idx)):
            idx = plate_frames(len(seq), idx, min(len(idx), max(int(fit), 1)))
    k = len(idx)
    band = max(1, min(h, budget // max(k * row_bytes, 1)))
    if band < h:          # bands read STILL_HALO rows more on each side
        band = max(1, band - 2 * STILL_HALO)
    n_bands = math.ceil(h / band)
    total = k * n_bands
    out_raw = None
    done = 0
    searched = uncertain = 0
    unseen = np.zeros((h, w), bool)
    prog.update("plate", 0, total)
    for b in range(n_bands):
        r0, r1 = b * band, min(h, (b + 1) * band)
        # the rows around the band that the still test reaches
        h0, h1 = (max(0, r0 - STILL_HALO), min(h, r1 + STILL_HALO)) if n_bands > 1 else (r0, r1)
        stack = None
        for j, i in enumerate(idx):
            raw = seq.read_raw(i)
            if raw.ndim == 2:
                raw = raw[..., None]
            raw = raw[h0:h1, :, :use_ch]
            if stack is None:
                stack = np.empty((k,) + raw.shape, raw.dtype)
            stack[j] = raw
            del raw
            done += 1
            prog.update("plate", done, total)
        still = still_samples(stack, info, still_tol)[:, r0 - h0:r1 - h0]
        stack = stack[:, r0 - h0:r1 - h0]
        med, n_s, n_u, band_unseen = _background(stack, info, float(tol), still)
        del still
        searched += n_s
        uncertain += n_u
        if band_unseen is not None:
            unseen[r0:r1] = band_unseen
        if out_raw is None:
            out_raw = np.empty((h, w, med.shape[2]), med.dtype)
        out_raw[r0:r1] = med
        del stack
    n_unseen = int(unseen.sum())
    filled = 0 < n_unseen <= MAX_FILL * h * w
    if filled:
        out_raw = _fill_in(out_raw, unseen)
    share = uncertain / float(h * w)
    if stats is not None:
        stats["uncertain"] = share
        stats["filled"] = n_unseen / float(h * w) if filled else 0.0
        stats["searched"] = searched / float(h * w)
    if uncertain:
        how = (f"; where no sample shows it still ({100.0 * n_unseen / (h * w):.1f} % of the "
               f"frame) it is filled in from the plate around" if filled else "")
        warnings.warn(f"clean plate of {seq.source}: {100.0 * share:.1f} % of the frame shows "
                      f"the backdrop in fewer than half of the {k} frames sampled (covered by "
                      f"moving objects most of the time); the plate there is the most frequent "
                      f"value of the samples where nothing moves{how}, and may be wrong: give "
                      f"a plate shot without them (--plate)", LocusWarning, stacklevel=2)
    plate = decode_samples(out_raw if out_raw.shape[2] != 1 else out_raw[..., 0], info)
    if not keep_alpha and plate.shape[2] == 4:
        plate = plate[..., :3]
    return np.ascontiguousarray(plate, np.float32)


#: the plate's tolerance is this many times the shot's noise (at least PLATE_TOL_FLOOR)
PLATE_TOL_SIGMAS = 3.5


def plate_tolerance(noise: float) -> float:
    """Colour distance within which two samples of a pixel are the same background, for the
    shot's noise (per-channel standard deviation, display range): the distance of two noisy
    samples stays under 3.3 sigma with probability 0.999; at least PLATE_TOL_FLOOR."""
    return float(max(PLATE_TOL_FLOOR, PLATE_TOL_SIGMAS * float(noise)))


def still_tolerance(noise: float) -> float:
    """The window-averaged colour distance (:func:`still_samples`) within which two samples of
    a pixel show the same still backdrop, for the shot's noise (per-channel standard
    deviation, display range): STILL_SIGMAS sigma, at least STILL_FLOOR."""
    return float(max(STILL_FLOOR, STILL_SIGMAS * float(noise)))


def _display(raw: np.ndarray, info: FrameInfo) -> np.ndarray:
    """(k, P, C) file samples -> (k, P, 3) float32 display-referred values in [0, 1]."""
    k, n, c = raw.shape
    if info.colourspace == "sRGB" and raw.dtype in (np.uint8, np.uint16):
        scale = np.float32(1.0 / (255.0 if raw.dtype == np.uint8 else 65535.0))
        col = raw[..., :3] if c >= 3 else np.repeat(raw[..., :1], 3, axis=2)
        return col.astype(np.float32) * scale
    from .segment import display_rgb
    lin = decode_samples(raw.reshape(k * n, 1, c) if c != 1 else raw.reshape(k * n, 1), info)
    return display_rgb(lin).reshape(k, n, 3)


def still_samples(stack: np.ndarray, info: FrameInfo, still_tol: float) -> np.ndarray:
    """bool (k, rows, W): the samples of a (k, rows, W, C) stack (the subsample's frames in
    order, in the files' encoding) that show the still backdrop: the colour distance
    (:func:`core.segment.colour_distance` of the display values) to the same pixel of the
    previous or the next sample, averaged over a STILL_BOX window, is within ``still_tol``
    (:func:`still_tolerance`), outside what the sample's moving region (the rest) encloses once
    its gaps up to STILL_CLOSE px are closed. The backdrop, wherever two samples in a row show
    it, is still; a moving object is not (its texture moves; its plain interior is enclosed by
    its moving outline), nor the backdrop next to its edge. All True for fewer than 3 samples.
    The enclosing is found within the stack's rows (in bands of a frame: a region reaching
    past the band is not enclosed)."""
    k, rows, w = stack.shape[:3]
    out = np.zeros((k, rows, w), bool)
    if k < 3:
        out[:] = True
        return out

    def disp(j: int) -> np.ndarray:
        return _display(stack[j].reshape(1, rows * w, stack.shape[3]), info)[0]

    a = disp(0)
    for j in range(k - 1):
        b = disp(j + 1)
        d = np.sqrt(((a - b) ** 2).mean(axis=1)).reshape(rows, w)
        same = cv2.blur(d, (STILL_BOX, STILL_BOX), borderType=cv2.BORDER_REPLICATE) <= still_tol
        out[j] |= same
        out[j + 1] |= same
        a = b
    close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (STILL_CLOSE, STILL_CLOSE))
    for j in range(k):
        moving = cv2.morphologyEx((~out[j]).astype(np.uint8), cv2.MORPH_CLOSE, close,
                                  borderType=cv2.BORDER_REPLICATE)
        out[j] = ~_fill_holes(moving.astype(bool))
    return out


def _fill_holes(m: np.ndarray) -> np.ndarray:
    """bool (H, W): ``m`` with every region of False it encloses (one not reaching the image
    border) set True."""
    h, w = m.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = m
    cv2.floodFill(pad, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 2)
    return pad[1:-1, 1:-1] != 2


def _background(stack: np.ndarray, info: FrameInfo, tol: float,
                still: Optional[np.ndarray] = None):
    """Plate samples (rows, W, C) in the stack's dtype from a (k, rows, W, C) stack, the counts
    of pixels searched for their most frequent value and of uncertain ones, and bool (rows, W)
    where no sample is still (None for fewer than 3 samples). still: bool (k, rows, W), the
    samples that may show the background (:func:`still_samples`; all if not given): the median
    is the plate where at least half the samples lie within ``tol`` of it, one of them still;
    elsewhere the value seen still most often (the most frequent of all where none is still)."""
    med = _median(stack)
    k = stack.shape[0]
    if k < 3:
        return med, 0, 0, None
    need = (k + 1) // 2
    flat = stack.reshape(k, -1, stack.shape[3])
    mflat = med.reshape(-1, stack.shape[3])
    ok_all = (np.ones((k, flat.shape[1]), bool) if still is None
              else np.asarray(still, bool).reshape(k, -1))
    unseen = np.zeros(flat.shape[1], bool)
    tol2 = np.float32(3.0 * tol * tol)  # on the sum of squares over the 3 channels
    n_s = n_u = 0
    for p0 in range(0, flat.shape[1], _CHUNK):
        raw = flat[:, p0:p0 + _CHUNK]
        ok = ok_all[:, p0:p0 + _CHUNK]
        d = _display(raw, info)
        dm = _display(mflat[None, p0:p0 + _CHUNK], info)[0]
        at_med = ((d - dm) ** 2).sum(axis=2) <= tol2
        sus = np.flatnonzero((at_med.sum(axis=0) < need) | ~(at_med & ok).any(axis=0))
        if sus.size == 0:
            continue
        n_s += sus.size
        ds = d[:, sus]                                     # (k, S, 3)
        vs = ok[:, sus]
        none = ~vs.any(axis=0)
        unseen[p0 + sus[none]] = True
        vs = vs | none[None]       # no sample still: the most frequent value of them all
        # the still value seen still most often; between those, the one seen most often
        counts = np.empty((k, sus.size), np.int32)
        for j in range(k):
            same = ((ds - ds[j]) ** 2).sum(axis=2) <= tol2
            counts[j] = (same & vs).sum(axis=0) * (k + 1) + same.sum(axis=0)
        counts[~vs] = -1
        best = counts.argmax(axis=0)
        ref = ds[best, np.arange(sus.size)]                # (S, 3) the most frequent value
        near = ((ds - ref) ** 2).sum(axis=2) <= tol2        # (k, S) the samples that show it
        n_u += int(((near.sum(axis=0) < need) | none).sum())
        bg = near & vs
        # the per-channel lower median of the background samples, in the file's dtype: the
        # other samples are sorted past them
        rs = raw[:, sus]
        top = np.iinfo(rs.dtype).max if np.issubdtype(rs.dtype, np.integer) else np.inf
        vals = np.sort(np.where(bg[..., None], rs, np.array(top, rs.dtype)), axis=0)
        nb = bg.sum(axis=0)
        pick = ((nb - 1) // 2)[None, :, None]
        mflat[p0 + sus] = np.take_along_axis(vals, np.broadcast_to(pick, (1,) + vals.shape[1:]),
                                             axis=0)[0]
    return med, n_s, n_u, unseen.reshape(stack.shape[1:3])


def _fill_in(raw: np.ndarray, where: np.ndarray) -> np.ndarray:
    """(H, W, C) plate samples in the files' dtype with the pixels ``where`` (bool (H, W))
    filled in from around them (``cv2.inpaint``, Telea, INPAINT_RADIUS px)."""
    m = where.astype(np.uint8)
    if raw.dtype == np.uint8 and raw.shape[2] in (1, 3):
        out = cv2.inpaint(np.ascontiguousarray(raw), m, INPAINT_RADIUS, cv2.INPAINT_TELEA)
        return out.reshape(raw.shape)
    out = np.empty_like(raw)
    for c in range(raw.shape[2]):
        ch = cv2.inpaint(np.ascontiguousarray(raw[..., c], np.float32), m, INPAINT_RADIUS,
                         cv2.INPAINT_TELEA)
        if np.issubdtype(raw.dtype, np.integer):
            lim = np.iinfo(raw.dtype)
            ch = np.clip(np.rint(ch), lim.min, lim.max)
        out[..., c] = ch.astype(raw.dtype)
    return out


def _median(stack: np.ndarray) -> np.ndarray:
    """Per-pixel median over axis 0 in the stack's dtype (odd k: an exact sample; even k: the
    lower middle one, so integer samples stay integers)."""
    k = stack.shape[0]
    if k == 1:
        return stack[0].copy()
    mid = (k - 1) // 2
    out = np.empty(stack.shape[1:], stack.dtype)
    # partition band by band of rows, time axis last (contiguous), to keep the copy small
    rows = stack.shape[1]
    step = max(1, (8 * 2 ** 20) // max(1, stack[:, :1].nbytes))
    for r in range(0, rows, step):
        part = stack[:, r:r + step].reshape(k, -1).T.copy()
        part.partition(mid, axis=1)
        out[r:r + step] = part[:, mid].reshape(out[r:r + step].shape)
    return out


#: consecutive frame pairs read to estimate the shot's noise
NOISE_PAIRS = 4
#: pixels of each frame the noise is measured on (at least): the frames are subsampled every
#: max(core.segment.NOISE_STEP, sqrt(pixels / NOISE_PIXELS)) pixels both ways before encoding,
#: so a 4K shot costs what a 1080p one does (a per-pixel statistic: the step does not bias it)
NOISE_PIXELS = 2 ** 18


def shot_noise(seq: FrameSequence, plate: Optional[np.ndarray] = None,
               pairs: int = NOISE_PAIRS, frames: Optional[Sequence[int]] = None) -> float:
    """The shot's noise (per-channel standard deviation, fraction of the display range) from
    ``pairs`` evenly spaced pairs of consecutive frames (:func:`core.segment.noise_sigma`;
    with the plate, (H, W, 3|4) linear, the moving pixels are told apart better). 0 for a
    single frame. frames: the 0-based frames to take the pairs from (a shot; default all)."""
    from .segment import NOISE_STEP, display_rgb, noise_sigma
    fr = sorted(set(int(i) for i in frames)) if frames is not None else list(range(len(seq)))
    cand = [j for j in fr[:-1] if j + 1 in set(fr)]
    if not cand:
        return 0.0
    starts = sorted(set(cand[int(round(x))] for x in np.linspace(0, len(cand) - 1,
                                                                  min(int(pairs), len(cand)))))
    s = max(NOISE_STEP, int(round(math.sqrt(seq.info.width * seq.info.height / NOISE_PIXELS))))
    got = []
    for j in starts:
        a = display_rgb(seq.read(j)[::s, ::s, :3])
        b = display_rgb(seq.read(j + 1)[::s, ::s, :3])
        got.append((a, b))
    pdisp = (None if plate is None
             else display_rgb(np.asarray(plate, np.float32)[::s, ::s, :3]))
    return noise_sigma(got, pdisp, step=1)


def load_plate(path: "str | os.PathLike[str]", info: FrameInfo,
               colourspace: Optional[str] = None) -> np.ndarray:
    """A user-given clean plate as (H, W, 3|4) float32 linear (colour space from its own file
    type unless given); LocusError naming it if it is missing, unreadable or not the frames' size."""
    if not os.path.isfile(os.fspath(path)):
        raise LocusError(f"plate file not found: {path}")
    img, pinfo = read_image(path, colourspace)
    if (pinfo.width, pinfo.height) != (info.width, info.height):
        raise LocusError(f"plate {path} is {pinfo.width}x{pinfo.height}, the frames are "
                         f"{info.width}x{info.height}")
    return img


#: the plate fill fades into the frame over this many pixels outside the moving mask ...
FILL_FEATHER = 3
#: ... where the two differ by less than this colour distance (display range; the fade falls
#: to nothing at it), so that a static pixel changes by at most a quarter of it
FILL_FEATHER_LIMIT = 0.05


def plate_fill(frame: np.ndarray, plate: np.ndarray, mask: np.ndarray,
               feather: int = FILL_FEATHER) -> np.ndarray:
    """The static image behind the smear for the 'plate' fill: the plate inside the moving
    mask, the frame beyond ``feather`` pixels outside it, a linear blend between (weight of the
    plate 1 - d / (feather + 1) at a distance of d pixels, times 1 - D / FILL_FEATHER_LIMIT
    for a colour distance D between them), so that where the plate and the frame's own
    backdrop differ a little (noise, a residual flicker) no seam shows at the mask edge, and a
    static pixel unlike the plate is left alone. frame, plate: (H, W, C) float32 alike; mask:
    bool (H, W). Returns a new array."""
    m = np.asarray(mask, bool)
    out = np.array(frame, dtype=np.float32, copy=True)
    if not m.any():
        return out
    if feather <= 0:
        np.copyto(out, plate, where=m[..., None])
        return out
    dist = cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    wgt = np.clip(1.0 - dist / np.float32(feather + 1), 0.0, 1.0).astype(np.float32)
    near = wgt > 0.0
    near &= ~m
    p = np.asarray(plate, np.float32)
    np.copyto(out, p, where=m[..., None])
    from .segment import colour_distance, display_rgb
    fn, pn = out[near][None], p[near][None]   # (1, n, C): the ring's pixels as one image row
    d = colour_distance(display_rgb(fn), display_rgb(pn))[0]
    wgt_n = wgt[near] * np.clip(1.0 - d / np.float32(FILL_FEATHER_LIMIT), 0.0, 1.0)
    out[near] = fn[0] + wgt_n[:, None] * (pn[0] - fn[0])
    return out


#: sample every this many pixels (both ways) of the static background to measure a frame's
#: exposure against the plate
EXPOSURE_STEP = 7
#: gains closer to 1 than this are left alone (the plate is used as it is)
EXPOSURE_TOL = 0.002
#: plate values below this (linear) are too dark to measure a gain on
EXPOSURE_FLOOR = 0.02


def exposure_gain(frame: np.ndarray, plate: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per-channel gain (3,) that brings the plate to this frame's exposure: the median of
    frame / plate over a subsample of the static pixels (outside the dilated moving mask).
    Stop-motion frames flicker (each exposure a little brighter or darker); the revealed
    background a smear fills in from the plate must match the frame it is put into. 1 where
    nothing can be measured. frame, plate: (H, W, 3|4) float32 linear; mask: bool (H, W)."""
    s = EXPOSURE_STEP
    f = np.asarray(frame, np.float32)[::s, ::s, :3]
    p = np.asarray(plate, np.float32)[::s, ::s, :3]
    m = np.asarray(mask, bool)
    # the moving mask (subsampled) grown by a sample: its soft rim is not background
    grown = m[::s, ::s]
    if grown.any():
        grown = cv2.dilate(grown.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    gains = np.ones(3, np.float32)
    for c in range(3):
        pc, fc = p[..., c], f[..., c]
        ok = ~grown & (pc > EXPOSURE_FLOOR) & np.isfinite(fc)
        if ok.sum() >= 64:
            gains[c] = float(np.median(fc[ok] / pc[ok]))
    return gains


def match_exposure(plate: np.ndarray, frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The plate scaled (colour channels) by :func:`exposure_gain`, or the plate itself when the
    frame's exposure matches it to EXPOSURE_TOL."""
    g = exposure_gain(frame, plate, mask)
    if np.all(np.abs(g - 1.0) <= EXPOSURE_TOL):
        return plate
    out = np.array(plate, np.float32, copy=True)
    out[..., :3] *= g
    return out
