"""The Locus benchmark driver: quality against Cycles' motion blur, and speed, in one run.

    .venv/bin/python -m bench.run [--scenes a,b] [--clips a,b] [--no-speed] [--no-flows]
                                  [--no-footage] [--long 300] [--out BENCHMARKS.md]
                                  [--json bench/results.json] [--before bench/results-before.json]

(``make bench``.)  Renders the ground truth first if it is missing (``bench/render_truth.py``,
cached; the derived scenes of ``bench/derived.py`` are made from it), then for every scene and
shutter (0.5 and 1.0 frame) scores every method on the interior frames (those with both
neighbours) against Cycles' motion-blurred truth:

* ``locus``          Locus from the sharp frames alone, default settings (fill 'plate', curved,
                     shadows on);
* ``locus_paper``    the same motion, fill 'paper' (Brostow & Essa's fill);
* ``locus_linear``   the same motion, linear locus;
* ``locus_noshadows`` the same motion, cast shadows smeared like any moving pixel (the paper);
* ``locus_true``     the ceiling: the smear fed the true motion set up like a real analysis's
                     cache (``SceneData.true_motion``: true vectors, true mask with the moving
                     shadows and rims, the true plate and neighbours); ``locus_true_paper``
                     with fill 'paper'; ``locus_true_vm`` the former set-up (vector mask only);
* ``sharp``          the input unchanged;  ``blend``  neighbour frames blended over the shutter;
* ``dis_gather``     DIS optical flow (medium) + plain gather vector blur;
* ``vb_locus``       Blender's compositor Vector Blur node fed Locus's vectors (pseudo-depth
                     from Locus's mask);  ``vb_true`` fed the true vectors and the Depth pass.

Metrics (bench/metrics.py): PSNR and SSIM on the whole frame, PSNR over the motion region (where
the truth differs from the sharp frame), all on sRGB values; end-point error of the motion fields
against the Vector pass; seconds per frame.  Then a sweep of core.flow.FLOW_METHODS by EPE, and
the real-footage clips (``bench/footage.py``) scored by the no-reference checks of
``bench/noref.py`` with a contact sheet each, and the 1080p speed figures of bench/speed.py.
Writes BENCHMARKS.md (with the *before* column from ``--before``) and a JSON of all figures.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import datetime as _dt
import json
import math
import os
import platform
import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from bench import baselines as B  # noqa: E402
from bench import metrics as M  # noqa: E402

from bench import derived as D  # noqa: E402

DATA = ROOT / "bench" / "data"
BEFORE = ROOT / "bench" / "results-before.json"
SHUTTERS = {"blur050": 0.5, "blur100": 1.0}
FPS = 24.0
METHODS = ["locus", "locus_paper", "locus_linear", "locus_noshadows", "locus_true", "locus_true_paper",
           "locus_true_vm", "sharp", "blend", "dis_gather", "vb_locus", "vb_true"]
COMPARE = ["sharp", "blend", "dis_gather", "vb_locus", "vb_true"]
#: the first seven scenes (flat cut-outs brighter than the backdrop), then the failure classes
BASE_SCENES = ["translate", "propeller", "pendulum", "crossing", "enter_exit", "shadow", "static"]
RENDERED = BASE_SCENES + ["hue", "rolling", "rotor", "overlap", "figure", "dark", "thin", "pan",
                          "shake"]
ALL_SCENES = RENDERED + D.NAMES
#: the flow-method sweep and the 12 -> 24 fps retiming run on these only (time)
SWEEP_SCENES = [n for n in BASE_SCENES if n != "static"]
#: the retiming sweep: every rendered motion scene (the derived ones repeat rendered frames)
RETIME_SCENES = [n for n in RENDERED if n != "static"]
#: what each scene tests (printed under the targets; see docs/benchmark.md)
SCENE_NOTES = {
    "translate": "a checkered card translating ~32 px/frame",
    "propeller": "two blades spinning 30 deg/frame about their hub",
    "pendulum": "rod + bob on an arc, up to ~50 px/frame",
    "crossing": "two cards crossing at different depths (occlusion)",
    "enter_exit": "a card entering and leaving through the frame edges",
    "shadow": "a card with a hard cast shadow moving over the backdrop",
    "static": "nothing moves: the output must equal the input",
    "hue": "object and backdrop differ in hue, not luma: a luma-difference segmentation misses it",
    "rolling": "a ball rolling: texture turning inside a round silhouette, moving shadow",
    "rotor": "three identical blades on a hub turning in place 40 deg/frame (symmetry, static silhouette of the hub)",
    "overlap": "two objects whose paths cover the middle in 7 of 10 frames: the temporal median is not clean",
    "figure": "an articulated puppet: limbs and head turning relative to the torso",
    "dark": "a dark low-texture card on a dark backdrop (~10-15 levels apart)",
    "thin": "a 3 px stick, a 2 px wire and thin legs moving faster than their width per frame",
    "pan": "a slow camera pan (~6 px/frame) with a static and a moving card; camera blur in the truth",
    "shake": "a small hand-held camera shake (~3-4 px) with a moving card; camera blur in the truth",
    "noisy": "translate with sensor noise (sigma 2 levels) and flicker (+-4 % exposure) on the input; clean truth",
    "cut": "a shot cut: translate frames 1-5 then propeller frames 4-8 (another backdrop)",
    "twos": "the figure on twos: each pose held two frames; truth = the 12 fps exposure held",
}
#: a pixel differs from the true plate by more than this (sRGB, max over channels): it belongs to
#: the true moving mask even without a motion vector (anti-aliased object edges, moving shadows)
PLATE_TOL = 4.0 / 255.0


def _nanmean(xs) -> float:
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    if not xs:
        return float("nan")
    if any(math.isinf(x) for x in xs):
        finite = [x for x in xs if not math.isinf(x)]
        return float("inf") if not finite else float(np.mean(finite))
    return float(np.mean(xs))


def _pooled_psnr(mses: List[float]) -> float:
    """PSNR of the mean squared error pooled over frames (stable when one frame is perfect)."""
    m = [x for x in mses if x is not None and not math.isnan(x)]
    if not m:
        return float("nan")
    mse = float(np.mean(m))
    return float("inf") if mse <= 0 else 10.0 * math.log10(1.0 / mse)


def _mse(a: np.ndarray, b: np.ndarray, mask: Optional[np.ndarray] = None) -> float:
    d2 = ((a.astype(np.float64) - b.astype(np.float64)) ** 2).mean(axis=2)
    if mask is not None:
        if not mask.any():
            return float("nan")
        d2 = d2[mask]
    return float(d2.mean())


def _enc(lin: np.ndarray) -> np.ndarray:
    """Linear -> sRGB in [0, 1], quantised to 16 bits like a written file."""
    s = M.linear_to_srgb(np.clip(np.asarray(lin, np.float32)[..., :3], 0.0, 1.0))
    return (np.rint(s * 65535.0) / 65535.0).astype(np.float32)


def _beyond_at_analysis():
    try:
        from core.edges import beyond_at_analysis
    except ImportError:     # the engine before core.edges existed (the "before" figures)
        from core.smear import beyond_at_analysis
    return beyond_at_analysis


def nearest_fill(field: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``field`` with every pixel of ``dst`` outside ``src`` given the vector of the nearest
    ``src`` pixel (Euclidean), zero outside ``dst`` ∪ ``src``; (H, W, 2) float32."""
    out = np.where(src[..., None], field, 0.0).astype(np.float32)
    todo = dst & ~src
    if not src.any() or not todo.any():
        return out
    import cv2
    _, labels = cv2.distanceTransformWithLabels((~src).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    ys, xs = np.nonzero(src)        # labels number src's pixels from 1 in raster order
    k = labels[todo] - 1
    out[todo] = field[ys[k], xs[k]]
    return out


#: the Vector pass is pixel-filtered like the image: within this many pixels of a moving
#: object's outline its vectors are coverage-weighted blends with the backdrop's (zero), e.g.
#: ~15-20 px on a 32 px/frame card; see :func:`repair_rims`
RIM = 2


def _max_magnitude(field: np.ndarray, valid: np.ndarray, r: int) -> np.ndarray:
    """Per pixel, the vector of largest length among the ``valid`` pixels of the
    (2r+1)² window around it (zero where there is none)."""
    H, W = valid.shape
    pad = np.pad(np.where(valid[..., None], field, 0.0), ((r, r), (r, r), (0, 0)))
    best = np.zeros_like(field)
    best_n = np.full((H, W), -1.0, np.float32)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            v = pad[dy:dy + H, dx:dx + W]
            n = np.linalg.norm(v, axis=-1)
            take = n > best_n
            best[take] = v[take]
            best_n[take] = n[take]
    return best


def repair_rims(field: np.ndarray, vm: np.ndarray) -> np.ndarray:
    """The object's own vector on the rim of the moving mask ``vm``: rim pixels (within RIM px
    of its outline) take the vector of the nearest interior pixel within 2 RIM px; where there is
    none (parts thinner than the rim) the longest vector in a (2 RIM + 1)² window."""
    import cv2
    out = np.where(vm[..., None], field, 0.0).astype(np.float32)
    k = np.ones((2 * RIM + 1, 2 * RIM + 1), np.uint8)
    inner = cv2.erode(vm.astype(np.uint8), k, borderType=cv2.BORDER_REPLICATE).astype(bool)
    rim = vm & ~inner
    near = np.zeros_like(rim)
    if inner.any() and rim.any():
        dist, labels = cv2.distanceTransformWithLabels((~inner).astype(np.uint8), cv2.DIST_L2, 5,
                                                       labelType=cv2.DIST_LABEL_PIXEL)
        near = rim & (dist <= 2 * RIM)
        ys, xs = np.nonzero(inner)
        idx = labels[near] - 1
        out[near] = field[ys[idx], xs[idx]]
    rest = rim & ~near
    if rest.any():
        out[rest] = _max_magnitude(field, vm, RIM)[rest]
    return out


class SceneData:
    """The rendered (or derived, ``bench/derived.py``) frames of one scene, all in memory."""

    def __init__(self, name: str, root: Optional[Path] = None) -> None:
        self.name = name
        if root is None:
            root = D.materialize(name).parent if name in D.RECIPES else DATA
        self.dir = root / name
        self.paths = sorted((self.dir / "sharp").glob("*.png"))
        if len(self.paths) < 3:
            raise FileNotFoundError(f"scene {name}: no renders in {self.dir}; run bench.render_truth")
        self.numbers = [int(p.stem) for p in self.paths]
        self.sharp_srgb = [M.read_png(p, linear=False) for p in self.paths]
        self.sharp = [M.srgb_to_linear(x) for x in self.sharp_srgb]
        # the input before any perturbation (noise, flicker): what the motion region is cut from
        clean = self.dir / "clean"
        self.clean_srgb = ([M.read_png(clean / p.name, linear=False) for p in self.paths]
                           if clean.is_dir() else self.sharp_srgb)
        self.truth = {sub: [M.read_png(self.dir / sub / f"{n:04d}.png", linear=False)
                            for n in self.numbers] for sub in SHUTTERS}
        self.fwd, self.bwd, self.depth = [], [], []
        for n in self.numbers:
            f, b = M.blender_vectors_to_locus(M.read_exr(self.dir / "vectors" / f"{n:04d}.exr"))
            self.fwd.append(f)
            self.bwd.append(b)
            self.depth.append(M.read_exr(self.dir / "depth" / f"{n:04d}.exr")[..., 0])
        pdir = self.dir / "plate"
        self.plate_srgb: Optional[List[np.ndarray]] = None
        if (pdir / "0001.png").exists():
            self.plate_srgb = [M.read_png(pdir / f"{n:04d}.png" if (pdir / f"{n:04d}.png").exists()
                                          else pdir / "0001.png", linear=False) for n in self.numbers]
        meta = self.dir / "derived.json"
        n = len(self.paths)
        self.true_neighbours = (json.loads(meta.read_text())["true_neighbours"] if meta.exists()
                                else [[i > 0, i + 1 < n] for i in range(n)])
        self._true: Dict[int, object] = {}
        self._fields: Dict[int, tuple] = {}

    def true_mask(self, i: int) -> np.ndarray:
        """Pixels with a true motion vector of at least half a pixel (either side)."""
        return M.moving_truth_mask(self.fwd[i], self.bwd[i])

    def true_fields(self, i: int):
        """(forward, backward) true vectors of frame i on its vector mask, rims repaired
        (:func:`repair_rims`): what a perfect estimate's fields are."""
        if i not in self._fields:
            vm = self.true_mask(i)
            self._fields[i] = (repair_rims(self.fwd[i], vm), repair_rims(self.bwd[i], vm))
        return self._fields[i]

    def plate(self, i: int) -> Optional[np.ndarray]:
        """The true clean plate of frame i (linear), None if it was not rendered."""
        return None if self.plate_srgb is None else M.srgb_to_linear(self.plate_srgb[i])

    def true_motion(self, i: int):
        """Frame i's true motion, set up like the cache of a real analysis (``FrameMotion``):
        mask = pixels with a true vector ∪ pixels that differ from the true plate (the objects'
        anti-aliased edges, their moving shadows), the latter given the vector of the nearest
        pixel with a true vector; the neighbours' true masks (where the true neighbour frame is
        the sequence's neighbour) and the object's extent past the frame edges from them. The
        vectors are :meth:`true_fields` (the Vector pass's rims repaired)."""
        if i in self._true:
            return self._true[i]
        from core.cache import FrameMotion
        vm = self.true_mask(i)
        fw, bw = self.true_fields(i)
        mask = vm
        if self.plate_srgb is not None:
            import cv2
            diff = np.abs(self.clean_srgb[i] - self.plate_srgb[i]).max(axis=2) > PLATE_TOL
            diff = cv2.morphologyEx(diff.astype(np.uint8), cv2.MORPH_OPEN,
                                    np.ones((2, 2), np.uint8)).astype(bool)
            mask = vm | diff
        f = nearest_fill(fw, vm, mask)
        b = nearest_fill(bw, vm, mask)
        ok_prev, ok_next = self.true_neighbours[i]
        m_prev = self._mask_only(i - 1) if ok_prev else None
        m_next = self._mask_only(i + 1) if ok_next else None
        beyond = _beyond_at_analysis()(mask, f, b, m_prev, m_next) if mask.any() else None
        nbm = (m_prev, m_next) if (m_prev is not None or m_next is not None) else None
        self._true[i] = FrameMotion(mask, f, b, beyond=beyond, neighbour_masks=nbm)
        return self._true[i]

    def _mask_only(self, j: int) -> np.ndarray:
        vm = self.true_mask(j)
        if self.plate_srgb is None:
            return vm
        import cv2
        diff = np.abs(self.clean_srgb[j] - self.plate_srgb[j]).max(axis=2) > PLATE_TOL
        return vm | cv2.morphologyEx(diff.astype(np.uint8), cv2.MORPH_OPEN,
                                     np.ones((2, 2), np.uint8)).astype(bool)

    def true_neighbour_frames(self, i: int):
        """((frame, true mask) of i-1, of i+1) for the shadow tracking; None across a cut / hold."""
        tm = self.true_motion(i)
        out = []
        for j, ok, m in zip((i - 1, i + 1), self.true_neighbours[i], tm.neighbour_masks or (None, None)):
            out.append((self.sharp[j], m) if ok and m is not None else None)
        return out[0], out[1]


def run_scene(sd: SceneData, vb: Optional["B.VectorBlurNode"], cache_root: Path,
              log=print, only: Optional[List[str]] = None) -> Dict:
    """Every method of METHODS (or those in ``only``) on the interior frames of ``sd``, both
    shutters; EPE and mask recall of Locus's motion."""
    from core.cache import FrameMotion
    from core.frames_io import open_sequence
    try:
        from core.compose import smear_frame
    except ImportError:     # the engine before core.compose existed (the "before" figures)
        from core.pipeline import smear_frame
    from core.pipeline import analyze, render_frame

    def want(key: str) -> bool:
        return only is None or key in only
    from core.settings import EstimateSettings, RenderSettings

    n = len(sd.paths)
    interior = list(range(1, n - 1))
    seq = open_sequence([str(p) for p in sd.paths])
    est = EstimateSettings()
    t = time.perf_counter()
    cache = analyze(seq, est, cache_root / sd.name)
    t_est = (time.perf_counter() - t) / n
    motion = {i: cache.load(i) for i in range(n)}

    # motion fields: EPE of Locus and of DIS alone on the truly moving pixels (both directions)
    epe_l, epe_d, cover = [], [], []
    t_dis = 0.0
    dis_fields = {}
    for i in interior:
        m = sd.true_mask(i)
        t = time.perf_counter()
        dis_fields[i] = B.dis_fields(sd.sharp, i) if want("dis_gather") else (None, None)
        t_dis += time.perf_counter() - t
        if not m.any():
            continue
        fm = motion[i]
        tf, tb = sd.true_fields(i)
        # a side the cache leaves out (a shot's first or last pose) is the other one mirrored,
        # as the smear and the Vector Blur feed take it
        lf, lb = fm.forward, fm.backward
        lf = lf if lf is not None else (-lb if lb is not None else np.zeros_like(sd.fwd[i]))
        lb = lb if lb is not None else (-lf if fm.forward is not None else np.zeros_like(sd.bwd[i]))
        epe_l.append(0.5 * (M.epe(lf, tf, m) + M.epe(lb, tb, m)))
        df, db = dis_fields[i]
        if df is not None and db is not None:
            epe_d.append(0.5 * (M.epe(df, tf, m) + M.epe(db, tb, m)))
        cover.append(float((fm.mask & m).sum()) / float(m.sum()))
    res: Dict = {"frames": n, "scored_frames": [sd.numbers[i] for i in interior],
                 "epe_locus": _nanmean(epe_l), "epe_dis": _nanmean(epe_d),
                 "mask_recall": _nanmean(cover),
                 "sec_per_frame": {"locus_estimate": t_est, "dis_fields": t_dis / len(interior)},
                 "shutters": {}}

    for sub, s in SHUTTERS.items():
        per: Dict[str, Dict[str, list]] = {k: {"psnr": [], "ssim": [], "mse_r": [], "mse": []}
                                          for k in METHODS}
        secs: Dict[str, float] = {k: 0.0 for k in METHODS}
        maxdiff = 0.0
        region_px = 0
        for i in interior:
            truth = sd.truth[sub][i]
            region = M.motion_region(truth, sd.clean_srgb[i])
            region_px += int(region.sum())
            outs: Dict[str, np.ndarray] = {}

            def timed(key, fn):
                t0 = time.perf_counter()
                outs[key] = fn()
                secs[key] += time.perf_counter() - t0

            base = RenderSettings(shutter=s / FPS, fps=FPS)      # the defaults
            for key, rnd in (("locus", base), ("locus_paper", replace(base, fill="paper")),
                             ("locus_linear", replace(base, interp="linear")),
                             ("locus_noshadows", replace(base, shadows=False))):
                if want(key):
                    timed(key, lambda rnd=rnd: render_frame(seq, cache, i, rnd))
            if want("locus_true"):
                # the ceiling: the true motion, mask, plate and neighbours (SceneData.true_motion)
                true_motion = sd.true_motion(i)
                # Locus's plate of frame i: its shot's, in its view (a moving camera)
                plate = cache.frame_plate(motion[i])
                true_plate = sd.plate(i) if sd.plate_srgb is not None else plate
                nbs = sd.true_neighbour_frames(i)
                for key, fill in (("locus_true", "plate"), ("locus_true_paper", "paper")):
                    rnd = RenderSettings(shutter=s / FPS, fps=FPS, fill=fill)
                    timed(key, lambda rnd=rnd: smear_frame(sd.sharp[i], true_motion, true_plate,
                                                           rnd, None, nbs))
                # the former set-up of the ceiling: vector mask only, Locus's plate, no neighbours
                tm = sd.true_mask(i)
                vm_motion = FrameMotion(tm, np.where(tm[..., None], sd.fwd[i], 0).astype(np.float32),
                                        np.where(tm[..., None], sd.bwd[i], 0).astype(np.float32))
                timed("locus_true_vm", lambda: smear_frame(sd.sharp[i], vm_motion, plate, base))
            for key, fn in (("sharp", B.sharp), ("blend", B.frame_blend)):
                if want(key):
                    timed(key, lambda fn=fn: fn(sd.sharp, i, s))
            df, db = dis_fields[i]
            if want("dis_gather"):
                timed("dis_gather", lambda: B.gather_blur(sd.sharp[i], df, db, s))
            if vb is not None and want("vb_locus"):
                fm = motion[i]
                lf = fm.forward if fm.forward is not None else -fm.backward
                lb = fm.backward if fm.backward is not None else -fm.forward
                timed("vb_locus", lambda: vb.run(sd.paths[i], lf, lb, B.pseudo_depth(fm.mask), s))
                timed("vb_true", lambda: vb.run(sd.paths[i], sd.fwd[i], sd.bwd[i], sd.depth[i], s))
            for key, out in outs.items():
                o = _enc(out)
                per[key]["psnr"].append(M.psnr(o, truth))
                per[key]["ssim"].append(M.ssim(o, truth))
                per[key]["mse"].append(_mse(o, truth))
                per[key]["mse_r"].append(_mse(o, truth, region))
            maxdiff = max(maxdiff, float(np.abs(_enc(outs["locus"]) - sd.sharp_srgb[i]).max()))
        table = {}
        for key in METHODS:
            if not per[key]["psnr"]:
                continue
            table[key] = {"psnr": _pooled_psnr(per[key]["mse"]),
                          "ssim": _nanmean(per[key]["ssim"]),
                          "region_psnr": _pooled_psnr(per[key]["mse_r"]),
                          "sec_per_frame": secs[key] / len(interior)}
        res["shutters"][sub] = {"shutter_frames": s, "methods": table,
                                "region_px_per_frame": region_px / len(interior),
                                "locus_max_abs_diff_to_sharp_8bit": maxdiff * 255.0}
        lr = table["locus"]["region_psnr"]
        log(f"  {sd.name} s={s}: locus region {lr:.2f} dB | " + ", ".join(
            f"{k} {table[k]['region_psnr']:.2f}" for k in COMPARE if k in table))
    return res


def flow_sweep(scenes: List[SceneData], cache_root: Path, log=print) -> Dict:
    """EPE (and shutter-1.0 motion-region PSNR) of Locus with each of core.flow.FLOW_METHODS."""
    from core.flow import FLOW_METHODS
    from core.frames_io import open_sequence
    from core.pipeline import analyze, render_frame
    from core.settings import EstimateSettings, RenderSettings
    out: Dict = {}
    rnd = RenderSettings(shutter=1.0 / FPS, fps=FPS)
    for method in FLOW_METHODS:
        epes, mses, t_total, nf = [], [], 0.0, 0
        for sd in scenes:
            n = len(sd.paths)
            seq = open_sequence([str(p) for p in sd.paths])
            t = time.perf_counter()
            cache = analyze(seq, EstimateSettings(flow=method), cache_root / f"{sd.name}_{method}")
            t_total += time.perf_counter() - t
            nf += n
            for i in range(1, n - 1):
                m = sd.true_mask(i)
                if not m.any():
                    continue
                fm = cache.load(i)
                tf, tb = sd.true_fields(i)
                epes.append(0.5 * (M.epe(fm.forward, tf, m) + M.epe(fm.backward, tb, m)))
                truth = sd.truth["blur100"][i]
                region = M.motion_region(truth, sd.clean_srgb[i])
                mses.append(_mse(_enc(render_frame(seq, cache, i, rnd)), truth, region))
        out[method] = {"epe": _nanmean(epes), "region_psnr_s1": _pooled_psnr(mses),
                       "estimate_sec_per_frame": t_total / max(nf, 1)}
        log(f"  flow {method}: EPE {out[method]['epe']:.2f} px, region PSNR (s=1) "
            f"{out[method]['region_psnr_s1']:.2f} dB, {out[method]['estimate_sec_per_frame']:.2f} s/frame")
    return out


def retime_sweep(scenes: List[SceneData], cache_root: Path, log=print) -> Dict:
    """Retiming on twos: every other sharp frame (1, 3, 5, 7, 9) is the input at 12 fps; the
    shot is rendered at 24 fps (core.retime) and the in-between outputs (frames 2, 4, 6, 8) are
    scored against the Cycles truth of those frames, beside the previous input frame repeated
    (what shooting on twos shows), a linear-light cross-fade of the two input frames and the
    nearer pose's rendition alone (``retime_frame(..., two_sided=False)``)."""
    from core.frames_io import open_sequence
    from core.pipeline import analyze
    from core.retime import output_times, retime_frame
    from core.settings import EstimateSettings, RenderSettings
    out: Dict = {}
    for sd in scenes:
        seq = open_sequence([str(p) for p in sd.paths[0::2]])
        cache = analyze(seq, EstimateSettings(), cache_root / f"{sd.name}_twos")
        res: Dict = {}
        for sub, s in SHUTTERS.items():
            rnd = RenderSettings(shutter=s / FPS, fps=FPS / 2.0)
            per = {k: {"mse_r": [], "mse": []} for k in ("locus", "locus_near", "repeat",
                                                          "crossfade")}
            secs, n_out = 0.0, 0
            for k, t in enumerate(output_times(len(seq), FPS / 2.0, FPS)):
                if k % 2 == 0:
                    continue  # an input frame: scored by the main table
                i = k // 2
                truth = sd.truth[sub][k]
                region = M.motion_region(truth, sd.sharp_srgb[k])
                t0 = time.perf_counter()
                img = retime_frame(seq, cache, t, rnd)
                secs += time.perf_counter() - t0
                n_out += 1
                outs = {"locus": _enc(img),
                        "locus_near": _enc(retime_frame(seq, cache, t, rnd, two_sided=False)),
                        "repeat": sd.sharp_srgb[2 * i],
                        "crossfade": _enc(0.5 * (sd.sharp[2 * i] + sd.sharp[2 * i + 2]))}
                for key, o in outs.items():
                    per[key]["mse"].append(_mse(o, truth))
                    per[key]["mse_r"].append(_mse(o, truth, region) if region.any() else float("nan"))
            res[sub] = {"shutter_frames": s, "frames": n_out,
                        "locus_sec_per_frame": secs / max(n_out, 1),
                        "methods": {key: {"psnr": _pooled_psnr(v["mse"]),
                                          "region_psnr": _pooled_psnr([x for x in v["mse_r"] if x == x])}
                                    for key, v in per.items()}}
            m = res[sub]["methods"]
            log(f"  retime {sd.name} s={s}: locus region {m['locus']['region_psnr']:.2f} dB "
                f"(nearer pose alone {m['locus_near']['region_psnr']:.2f}) | repeat {m['repeat']['region_psnr']:.2f}, crossfade {m['crossfade']['region_psnr']:.2f}")
        out[sd.name] = res
    return out


# --------------------------------------------------------------------------- report

def _machine() -> Dict:
    cpu = platform.processor() or ""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        mem = int(open("/proc/meminfo").readline().split()[1]) / 2 ** 20
    except (OSError, ValueError, IndexError):
        mem = float("nan")
    import cv2
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu": cpu, "cores": os.cpu_count(), "ram_gb": round(mem, 1),
            "os": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__, "load_at_start": load}


def _f(x, nd=2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.{nd}f}"


def _d(a, b) -> str:
    if any(v is None or math.isnan(v) for v in (a, b)):
        return "–"
    if math.isinf(a) and math.isinf(b):
        return "0"
    if math.isinf(a) or math.isinf(b):
        return "+∞" if math.isinf(a) else "−∞"
    return f"{a - b:+.2f}"


TARGETS = [(">= blend", "blend", False), ("> DIS+gather", "dis_gather", True),
           (">= VB(Locus vec)", "vb_locus", False), (">= VB(true vec)", "vb_true", False)]


def verdicts(results: Dict) -> Dict[str, Dict[str, object]]:
    """The targets per scene and shutter: motion-region PSNR of Locus (default settings, and the
    linear locus) >= frame blending, > DIS + gather, >= Vector Blur fed Locus's vectors, >= Vector
    Blur fed the true vectors; the static scene: output identical to the input."""
    out = {}
    for name, r in results["scenes"].items():
        for sub, sr in r["shutters"].items():
            t = sr["methods"]
            key = f"{name} s={sr['shutter_frames']}"
            if name == "static":
                md = sr["locus_max_abs_diff_to_sharp_8bit"]
                out[key] = {"identical (max |diff| <= 1/255)": md <= 1.0 + 1e-6}
                continue
            for variant, label in (("locus", ""), ("locus_linear", " [linear]")):
                lr = t[variant]["region_psnr"]
                v = {}
                for text, k, strict in TARGETS:
                    if k in t:
                        v[text] = lr > t[k]["region_psnr"] if strict else lr >= t[k]["region_psnr"]
                out[key + label] = v
    return out


def _before_locus(before: Optional[Dict], name: str, sub: str, key: str = "locus"):
    try:
        return before["scenes"][name]["shutters"][sub]["methods"][key]["region_psnr"]
    except (KeyError, TypeError):
        return None


def write_report(results: Dict, path: Path, command: str, before: Optional[Dict] = None) -> str:
    """BENCHMARKS.md from the figures; ``before``: the figures of the engine before the
    estimation changes (bench/results-before.json), printed beside Locus's."""
    L: List[str] = []
    mach = results["machine"]
    L.append("# Locus benchmarks\n")
    L.append(f"Produced by `{command}` on {results['date']} (took {results['seconds']:.0f} s).\n")
    L.append(f"Machine: {mach['cpu']}, {mach['cores']} cores, {mach['ram_gb']} GB RAM, {mach['os']}; "
             f"Python {mach['python']}, numpy {mach['numpy']}, OpenCV {mach['opencv']}, "
             f"Blender {results['truth'].get('blender', '?')}. Load average at start "
             f"{', '.join(f'{x:.1f}' for x in mach['load_at_start'])} (the cores are shared, so "
             f"times are noisy; ratios to DIS are measured in the same run).\n")
    L.append("Method: see [docs/benchmark.md](docs/benchmark.md). Ground truth = Cycles CPU renders "
             "(320×180, 10 frames a scene; scored on the 8 interior frames), motion blur position "
             "Center, shutter 0.5 and 1.0 frame; all image metrics on sRGB values; "
             "**region** = PSNR over the pixels where the truth differs from the sharp frame.\n")
    # seed agreement
    L.append("## Ground truth\n")
    L.append("| scene | seed-agreement PSNR sharp (dB) | seed-agreement PSNR shutter 1.0 (dB) | render s/frame (sharp, 0.5, 1.0) |")
    L.append("|---|---|---|---|")
    for name, e in results["truth"]["scenes"].items():
        sp = e.get("seconds_per_frame", {})
        L.append(f"| {name} | {_f(e['seed_psnr_db'].get('sharp'))} | {_f(e['seed_psnr_db'].get('blur100'))} | "
                 f"{_f(sp.get('sharp'), 1)}, {_f(sp.get('blur050'), 1)}, {_f(sp.get('blur100'), 1)} |")
    for name, tests in results["truth"].get("derived", {}).items():
        L.append(f"| {name} | made from the renders (bench/derived.py): {tests} | | |")
    L.append("")
    # headline: Locus vs each baseline, region PSNR
    bl = f" ({before['date']})" if before else ""
    L.append("## Motion-region PSNR (dB): Locus and its difference to each baseline\n")
    L.append("*before* = Locus with the engine before the estimation changes"
             f"{bl} (bench/results-before.json); *ceiling* = the smear fed the true vectors, the "
             "true moving mask, the true plate and the true neighbours (docs/benchmark.md).\n")
    L.append("| scene | shutter | Locus | before | Δ sharp | Δ blend | Δ DIS+gather | Δ VB(Locus vec) | Δ VB(true vec) | ceiling | Locus − ceiling | Locus fill=paper |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results["scenes"].items():
        for sub, sr in r["shutters"].items():
            t = sr["methods"]
            lr = t["locus"]["region_psnr"]
            if name == "static" or math.isnan(lr):
                L.append(f"| {name} | {_f(sr['shutter_frames'], 1)} | no motion region; whole-frame PSNR "
                         f"{_f(t['locus']['psnr'])} dB (sharp {_f(t['sharp']['psnr'])}), max abs diff to the "
                         f"input {sr['locus_max_abs_diff_to_sharp_8bit']:.3f}/255 | | | | | | | | | |")
                continue
            row = [name, _f(sr["shutter_frames"], 1), _f(lr), _f(_before_locus(before, name, sub))]
            for k in COMPARE:
                row.append(_d(lr, t[k]["region_psnr"]) if k in t else "–")
            row.append(_f(t["locus_true"]["region_psnr"]))
            row.append(_d(lr, t["locus_true"]["region_psnr"]))
            row.append(_f(t["locus_paper"]["region_psnr"]))
            L.append("| " + " | ".join(row) + " |")
    L.append("")
    # full table
    L.append("## All methods: PSNR / SSIM / region PSNR / seconds per frame\n")
    L.append("| scene | s | method | PSNR | SSIM | region PSNR | s/frame |")
    L.append("|---|---|---|---|---|---|---|")
    for name, r in results["scenes"].items():
        for sub, sr in r["shutters"].items():
            for k, m in sr["methods"].items():
                L.append(f"| {name} | {_f(sr['shutter_frames'], 1)} | {k} | {_f(m['psnr'])} | "
                         f"{_f(m['ssim'], 4)} | {_f(m['region_psnr'])} | {_f(m['sec_per_frame'], 3)} |")
    L.append("")
    L.append("Locus s/frame for `locus*` rows is the render from the motion cache only; estimation "
             "is below.  `vb_*` times include Blender's file I/O.\n")
    # motion
    L.append("## Motion fields: end-point error against the Vector pass (px, truly moving pixels, "
             "mean of forward and backward)\n")
    L.append("| scene | Locus EPE | DIS alone EPE | Locus mask recall | Locus estimation s/frame | DIS fwd+bwd s/frame |")
    L.append("|---|---|---|---|---|---|")
    for name, r in results["scenes"].items():
        L.append(f"| {name} | {_f(r['epe_locus'])} | {_f(r['epe_dis'])} | {_f(r['mask_recall'])} | "
                 f"{_f(r['sec_per_frame']['locus_estimate'], 3)} | {_f(r['sec_per_frame']['dis_fields'], 3)} |")
    L.append("")
    if results.get("flows"):
        L.append("## Refining flow methods (core.flow.FLOW_METHODS), all motion scenes\n")
        L.append("| flow | mean EPE (px) | region PSNR s=1.0 (dB) | estimation s/frame |")
        L.append("|---|---|---|---|")
        for k, v in results["flows"].items():
            L.append(f"| {k} | {_f(v['epe'])} | {_f(v['region_psnr_s1'])} | {_f(v['estimate_sec_per_frame'], 3)} |")
        best = min(results["flows"], key=lambda k: results["flows"][k]["epe"])
        L.append(f"\nBest by EPE: **{best}**.\n")
    rt = results.get("retime")
    if rt:
        L.append("## Retiming on twos: 12 → 24 fps (`core.retime`, the paper's open problem)\n")
        L.append("Input: every other sharp frame (1, 3, 5, 7, 9) at 12 fps; output: 24 fps with the "
                 "shutter given in 24-fps frames; scored on the in-between outputs (frames 2, 4, 6, 8) "
                 "against Cycles' motion-blurred renders of those frames. *repeat* = the previous "
                 "input frame shown again (what shooting on twos gives); *cross-fade* = the two "
                 "input frames mixed 50/50 in linear light; *nearer pose alone* = Locus's "
                 "rendition from the nearer pose only (the farther pose's joins where the two "
                 "agree).\n")
        L.append("| scene | shutter | Locus region PSNR | nearer pose alone | repeat | cross-fade | Locus − cross-fade | Locus whole-frame PSNR | Locus s/frame |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        for name, res in rt.items():
            for sub, r in res.items():
                m = r["methods"]
                near = m.get("locus_near", {}).get("region_psnr")
                L.append(f"| {name} | {_f(r['shutter_frames'], 1)} | {_f(m['locus']['region_psnr'])} | "
                         f"{_f(near)} | "
                         f"{_f(m['repeat']['region_psnr'])} | {_f(m['crossfade']['region_psnr'])} | "
                         f"{_d(m['locus']['region_psnr'], m['crossfade']['region_psnr'])} | "
                         f"{_f(m['locus']['psnr'])} | {_f(r['locus_sec_per_frame'], 3)} |")
        L.append("")
    fills = results.get("fill_summary")
    if fills:
        L.append("## Fill: 'plate' vs 'paper' (mean motion-region PSNR over the motion scenes, dB)\n")
        L.append("| | fill=plate | fill=paper | plate − paper |")
        L.append("|---|---|---|---|")
        for k, v in fills.items():
            L.append(f"| {k} | {_f(v['plate'])} | {_f(v['paper'])} | {_d(v['plate'], v['paper'])} |")
        L.append("")
    moving = [n for n in results["scenes"] if n != "static"]
    if moving:
        L.append("## Locus shape: 'linear' vs 'curved' (motion-region PSNR, dB; same cached motion)\n")
        L.append("| scene | s | linear | curved | curved − linear |")
        L.append("|---|---|---|---|---|")
        for name in moving:
            for sub, sr in results["scenes"][name]["shutters"].items():
                t = sr["methods"]
                a, b = t["locus_linear"]["region_psnr"], t["locus"]["region_psnr"]
                L.append(f"| {name} | {_f(sr['shutter_frames'], 1)} | {_f(a)} | {_f(b)} | {_d(b, a)} |")
        L.append("")
        L.append("## Cast shadows: smeared like any moving pixel (the paper) vs `core.shadow` "
                 "(motion-region PSNR, dB; same cached motion)\n")
        L.append("| scene | s | shadows off | shadows on (default) | on − off |")
        L.append("|---|---|---|---|---|")
        for name in moving:
            for sub, sr in results["scenes"][name]["shutters"].items():
                t = sr["methods"]
                if "locus_noshadows" not in t:
                    continue
                a, b = t["locus_noshadows"]["region_psnr"], t["locus"]["region_psnr"]
                L.append(f"| {name} | {_f(sr['shutter_frames'], 1)} | {_f(a)} | {_f(b)} | {_d(b, a)} |")
        L.append("")
    sp = results.get("speed")
    if sp:
        L.append(f"## Speed at {sp['size']} (synthetic: textured object, {sp['object_area'] * 100:.0f} % "
                 f"of the frame, {sp['object_speed_px']:.0f} px/frame)\n")
        if sp.get("measured"):
            L.append(f"(Measured in an earlier run on {sp['measured']}, taken over with `--speed-from`.)\n")
        L.append("| what | seconds per frame | ratio to DIS medium (fwd+bwd, per frame) | issue 2 target |")
        L.append("|---|---|---|---|")
        L.append(f"| DIS medium, one call | {_f(sp['dis_s_per_call'], 3)} | – | – |")
        L.append(f"| DIS medium, forward + backward | {_f(sp['dis_s_per_frame'], 3)} | 1.00 | – |")
        L.append(f"| Locus estimation | {_f(sp['estimate_s_per_frame'], 3)} | {_f(sp['estimate_over_dis_frame'])} | ≤ 1 s |")
        if "estimate_seq_s_per_frame" in sp:
            L.append(f"| Locus estimation, the timed frames in one `analyze` call (in order, as `locus blur` does) | {_f(sp['estimate_seq_s_per_frame'], 3)} | {_f(sp['estimate_seq_over_dis_frame'])} | – |")
        L.append(f"| Locus render (s = τ/2), one frame from the cache (`render_frame`: read + smear) | {_f(sp['render_s_per_frame'], 3)} | {_f(sp['render_over_dis_frame'])} | ≤ 0.5 s |")
        if "render_seq_s_per_frame" in sp:
            L.append(f"| Locus render job (s = τ/2): `core.pipeline.render` of the timed frames to PNG files (read + smear + write, I/O overlapped) | {_f(sp['render_seq_s_per_frame'], 3)} | {_f(sp['render_seq_over_dis_frame'])} | ≤ 0.5 s |")
        L.append(f"| Locus preview re-render 960×540 (slider move, `core.preview`) | {_f(sp['preview_s_per_frame'], 3)} | {_f(sp['preview_over_dis_frame'])} | ≤ 0.1 s (issue 3: ≤ 0.15 s) |")
        if "preview_step_s_per_frame" in sp:
            if "preview_cold_s_per_frame" in sp:
                L.append(f"| Locus preview, stepping frame after frame 960×540 (each frame new; the next one prepared in the background, {sp['preview_step_frames']} steps) | {_f(sp['preview_step_s_per_frame'], 3)} | {_f(sp['preview_step_s_per_frame'] / sp['dis_s_per_frame'])} | ≤ 0.15 s (issue 3) |")
                L.append(f"| Locus preview of a frame jumped to 960×540 (cold: read + shrink + smear) | {_f(sp['preview_cold_s_per_frame'], 3)} | {_f(sp['preview_cold_s_per_frame'] / sp['dis_s_per_frame'])} | – |")
            else:
                L.append(f"| Locus preview of a new frame 960×540 (read + shrink + smear) | {_f(sp['preview_step_s_per_frame'], 3)} | {_f(sp['preview_step_s_per_frame'] / sp['dis_s_per_frame'])} | – |")
        if "median_plate_s" in sp:
            L.append(f"| temporal-median clean plate of {sp['frames']} frames (once per shot) | {_f(sp['median_plate_s'], 3)} | – | – |")
        if sp.get("estimate_includes_plate"):
            L.append("\n(Only one estimation call fitted in the time budget: it includes building the plate.)")
        else:
            calls = sp.get("estimate_call_s")
            per = (" Per call (frame index: s): " + ", ".join(f"{k}: {v:.2f}" for k, v in calls.items())
                   + "; the end frames have one neighbour only.") if calls else ""
            plate = (" with the backdrop given as the clean plate (`--plate`: the temporal median cannot "
                     "be clean on this shot, whose object covers the middle of the frame in more than "
                     "half the frames)") if "median_plate_s" in sp else ""
            L.append(f"\nEstimation per frame{plate} = mean over the timed frames that have both neighbours, "
                     f"excluding the first call ({sp['estimate_first_call_s']:.2f} s).{per}")
        if "blur_run" in sp:
            br, rr, dr = sp["blur_run"], sp["render_run"], sp["dis_run"]
            L.append("")
            L.append(f"Peak memory (peak RSS), {sp['long_frames']}-frame {sp['size']} sequence:\n")
            L.append("| process | peak RSS (MB) | ratio to DIS | seconds | finished |")
            L.append("|---|---|---|---|---|")
            L.append(f"| `python -m core blur` (analyze + render) | {br['peak_rss_mb']:.0f} | "
                     f"{br['peak_rss_mb'] / dr['peak_rss_mb']:.2f} | {br['seconds']:.0f} | "
                     f"{'yes' if br['finished'] else 'no: stopped at the time budget after %s frames analysed' % br['done']} |")
            L.append(f"| `core.pipeline.render` from a cache (known motion) | {rr['peak_rss_mb']:.0f} | "
                     f"{rr['peak_rss_mb'] / dr['peak_rss_mb']:.2f} | {rr['seconds']:.0f} | "
                     f"{'yes' if rr['finished'] else 'no: %s frames written' % rr['done']} |")
            L.append(f"| DIS medium streaming forward + backward | {dr['peak_rss_mb']:.0f} | 1.00 | "
                     f"{dr['seconds']:.0f} | {'yes' if dr['finished'] else 'no'} |")
            L.append("\nTarget (issue 2): ≤ 2 GB whatever the length.")
        L.append("")
    re_ = (sp or {}).get("real")
    if re_:
        L.extend(_real_speed_section(re_, sp.get("measured")))
    fo = results.get("footage")
    if fo:
        L.append("## Real footage (no ground truth; bench/footage.py, bench/noref.py)\n")
        L.append("Locus with default settings, shutter 0.5 frame, beside a gather blur along DIS flow "
                 "of the same shutter; figures over the interior frames (8-bit levels). *static "
                 "damage* = share of the pixels static in the input (within max(3 × noise, 2) levels "
                 "of both neighbours) changed by more than 8 levels (should be ~0); *ghosts* = share "
                 "of the frame changed by more than 8 levels farther than the plausible motion "
                 "radius (99th percentile of the DIS motion + 4 px) from any moving pixel; *flicker* "
                 "= frames whose mean change jumps against both neighbours; *blur ratio* = gradient "
                 "energy along the motion direction, output over input (1 = no blur); *blur vs DIS* "
                 "= (1 − ratio) / (1 − DIS's ratio). Contact sheets: input | Locus | |difference| × 4.\n")
        L.append("| clip | frames, size | noise | static damage Locus (before) | DIS+gather | ghosts Locus (before) | DIS+gather | flicker frames Locus | blur ratio Locus (before) | DIS+gather | blur vs DIS | estimate s/frame | sheet |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for clip, r in fo.items():
            lo, dg = r["methods"]["locus"], r["methods"]["dis_gather"]
            bo = ((before or {}).get("footage") or {}).get(clip, {}).get("methods", {}).get("locus", {})
            link = "–"
            if r.get("sheet"):
                link = f"[sheet]({os.path.relpath(ROOT / r['sheet'], path.parent.resolve())})"

            def pct(x):
                return "–" if x is None else f"{x * 100:.2f} %"
            L.append(f"| {clip} ({r.get('shows', '')}) | {r['frames']}, {r['size'][0]}×{r['size'][1]} | "
                     f"{_f(r['noise_levels'])} | {pct(lo['static_damage'])} ({pct(bo.get('static_damage'))}) | "
                     f"{pct(dg['static_damage'])} | {pct(lo['ghost_fraction'])} ({pct(bo.get('ghost_fraction'))}) | "
                     f"{pct(dg['ghost_fraction'])} | {', '.join(map(str, lo['flicker_frames'])) or 'none'} | "
                     f"{_f(lo['blur_ratio'], 3)} ({_f(bo.get('blur_ratio'), 3)}) | {_f(dg['blur_ratio'], 3)} | "
                     f"{_f(lo.get('blur_vs_dis'))} | {_f(r['sec_per_frame']['locus_estimate'], 2)} | {link} |")
        L.append("")
    L.append("## Targets\n")
    L.append("Per scene and shutter, Locus's motion-region PSNR with the default settings (and with "
             "the linear locus): ≥ frame blending, > DIS + gather, ≥ Vector Blur fed Locus's vectors, "
             "≥ Vector Blur fed the true vectors; the static scene must come out identical. Failing "
             "rows stay; what each scene tests is in the last column (and docs/benchmark.md).\n")
    ver = verdicts(results)
    heads = [t[0] for t in TARGETS]
    L.append("| scene | s | " + " | ".join(heads) + " | failing [linear] | scene tests |")
    L.append("|---|---|" + "---|" * len(heads) + "---|---|")
    n_ok = n_all = 0
    for key, v in ver.items():
        if key.endswith("[linear]"):
            continue
        name, s_txt = key.split(" s=")
        lin = ver.get(key + " [linear]", {})
        n_all += len(v)
        n_ok += sum(bool(x) for x in v.values())
        if name == "static":
            cells = [("yes" if all(v.values()) else "**no**") + " (identical)"] + ["" for _ in heads[1:]]
        else:
            cells = [("yes" if v[h] else "**no**") if h in v else "–" for h in heads]
        lf = ", ".join(k for k, ok in lin.items() if not ok) or "–"
        L.append(f"| {name} | {s_txt} | " + " | ".join(cells) + f" | {lf} | {SCENE_NOTES.get(name, '')} |")
    L.append(f"\n{n_ok} of {n_all} targets met (default settings).\n")
    if re_ and re_.get("verdicts"):
        L.append(f"Speed on real content (issue 16; {re_['clip']} upscaled to {re_['size']}, "
                 "4K at 3840×2160; figures in the real-content speed section):\n")
        L.append("| target | holds | measured |")
        L.append("|---|---|---|")
        got = {"end to end ≤ 1.5 s/frame": _f(re_.get("end_to_end_s_per_frame"), 2) + " s/frame",
               "end to end ≤ 1.5× DIS+gather": _f(re_.get("end_to_end_over_dis_gather")) + "×",
               "render ≤ 0.5 s/frame": _f(re_.get("render_s_per_frame"), 2) + " s/frame",
               "estimation ≤ 1.5 s/frame": _f(re_.get("estimate_s_per_frame"), 2) + " s/frame",
               "preview re-render at 960×540 ≤ 0.1 s": _f(re_.get("preview_s_per_frame"), 3) + " s",
               "4K peak RSS ≤ 4 GB": ", ".join(f"{r['peak_rss_mb']:.0f} MB ({r['frames']} frames)"
                                               for r in re_.get("k4", [])) or "–"}
        held = 0
        for k, v in re_["verdicts"].items():
            cell = "not measured" if v is None else ("yes" if v else "**no**")
            held += bool(v)
            L.append(f"| {k} | {cell} | {got.get(k, '–')} |")
        L.append(f"\n{held} of {len(re_['verdicts'])} speed targets met.\n")
    text = "\n".join(L) + "\n"
    path.write_text(text)
    return text


def _real_speed_section(re_: Dict, measured: Optional[str]) -> List[str]:
    """The real-content speed section (bench/speed_real.py figures)."""
    L = [f"## Speed on real content at {re_['size']} ({re_['clip']}: {re_['shows']}; its "
         f"{re_['source_size']} frames cropped to 16:9 and upscaled, {re_['frames']} frames)\n"]
    if measured:
        L.append(f"(Measured in an earlier run on {measured}, taken over with `--speed-from`.)\n")
    if "load_average_start" in re_:
        L.append(f"Load average (1 min) {re_['load_average_start']:.1f} at the start, "
                 f"{re_.get('load_average_end', float('nan')):.1f} at the end: on a shared "
                 "2-core machine the ratios to DIS (same run) are the steadier figures.\n")
    dis = re_["dis_s_per_frame"]
    L.append("| what | seconds per frame | ratio to DIS medium (fwd+bwd) | target (issue 16) |")
    L.append("|---|---|---|---|")
    L.append(f"| DIS medium, forward + backward | {_f(dis, 3)} | 1.00 | – |")
    L.append(f"| DIS + gather blur (read, DIS both ways, 48-sample gather, write) | "
             f"{_f(re_['dis_gather_s_per_frame'], 3)} | {_f(re_['dis_gather_s_per_frame'] / dis)} | – |")
    if "end_to_end_s_per_frame" in re_:
        L.append(f"| Locus end to end (`locus blur`: camera, plate, analysis, render, I/O) | "
                 f"{_f(re_['end_to_end_s_per_frame'], 3)} | {_f(re_['end_to_end_over_dis'])} | "
                 f"≤ 1.5 s and ≤ 1.5× DIS+gather ({_f(re_['end_to_end_over_dis_gather'])}×) |")
        L.append(f"| Locus estimation (everything `analyze` does, per frame) | "
                 f"{_f(re_['estimate_s_per_frame'], 3)} | {_f(re_['estimate_over_dis'])} | ≤ 1.5 s |")
        L.append(f"| Locus render, one frame from the cache (`render_frame`: read + smear) | "
                 f"{_f(re_['render_s_per_frame'], 3)} | {_f(re_['render_over_dis'])} | ≤ 0.5 s |")
        if "preview_s_per_frame" in re_:
            L.append(f"| Locus preview re-render at 960×540 (`PreviewRenderer`, a shutter slider "
                     f"move on a frame shown: the smear only; CPU "
                     f"{_f(re_.get('preview_cpu_s_per_frame'), 3)} s) | {_f(re_['preview_s_per_frame'], 3)} | "
                     f"{_f(re_['preview_s_per_frame'] / dis)} | ≤ 0.1 s |")
        L.append(f"| Locus render job (`render`: read + smear + write) | "
                 f"{_f(re_['render_job_s_per_frame'], 3)} | {_f(re_['render_job_over_dis'])} | – |")
        L.append(f"\n`locus blur` peak RSS at 1080p: {re_['blur_run']['peak_rss_mb']:.0f} MB.")
    else:
        L.append("\n`locus blur` did not finish within its time budget.")
    if re_.get("k4"):
        L.append("\n3840×2160 (the same clip upscaled, played back and forth to the length), "
                 "`locus blur`:\n")
        L.append("| frames | peak RSS (MB) | end to end s/frame | estimation s/frame | render job s/frame | finished |")
        L.append("|---|---|---|---|---|---|")
        for r in re_["k4"]:
            L.append(f"| {r['frames']} | {r['peak_rss_mb']:.0f} | {_f(r.get('s_per_frame'), 2)} | "
                     f"{_f(r.get('estimate_s_per_frame'), 2)} | {_f(r.get('render_job_s_per_frame'), 2)} | "
                     f"{'yes' if r['finished'] else 'no: %s frames analysed' % r['analysed']} |")
        L.append("\nTarget (issue 16): ≤ 4 GB at any length (flat with length).")
    L.append("")
    return L


def _load_before(path: str) -> Optional[Dict]:
    p = Path(path) if path else None
    return json.loads(p.read_text()) if p is not None and p.exists() else None


def _default_sheets(out: Path) -> Path:
    """Contact sheets go to docs/footage/ for the repository's BENCHMARKS.md, else beside ``out``."""
    if out.resolve() == (ROOT / "BENCHMARKS.md").resolve():
        return ROOT / "docs" / "footage"
    return out.with_name(out.stem + "_footage")


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description="Locus benchmark: quality vs Cycles, and speed")
    ap.add_argument("--scenes", default="", help="comma-separated scenes (default: all)")
    ap.add_argument("--no-speed", action="store_true", help="skip the 1080p speed/memory part")
    ap.add_argument("--no-flows", action="store_true", help="skip the flow-method sweep")
    ap.add_argument("--no-vecblur", action="store_true", help="skip Blender's Vector Blur node")
    ap.add_argument("--no-retime", action="store_true", help="skip the retiming (12 -> 24 fps) part")
    ap.add_argument("--no-footage", action="store_true", help="skip the real-footage clips")
    ap.add_argument("--no-render", action="store_true", help="use the ground truth as it is "
                    "(render nothing that is missing)")
    ap.add_argument("--locus-only", action="store_true", help="only Locus's own figures, JSON "
                    "only (no report): what bench/before.py records")
    ap.add_argument("--clips", default="", help="comma-separated footage clips (default: all)")
    ap.add_argument("--sheets", default="", help="folder for the footage contact sheets (default: "
                    "docs/footage beside BENCHMARKS.md, else <out>_footage/)")
    ap.add_argument("--before", default=str(BEFORE), help="figures of the engine before the "
                    "estimation changes, printed as the 'before' column ('' = none)")
    ap.add_argument("--long", type=int, default=300, help="frames of the peak-memory run (0 = skip)")
    ap.add_argument("--speed-frames", type=int, default=6)
    ap.add_argument("--est-budget", type=float, default=240.0,
                    help="seconds for the 1080p estimation timing (default 240)")
    ap.add_argument("--long-budget", type=float, default=900.0,
                    help="seconds for each 300-frame memory run (default 900)")
    ap.add_argument("--real-frames", type=int, default=10,
                    help="frames of the real-content 1080p speed shot (0 = skip it and 4K)")
    ap.add_argument("--k4", default="12,36", help="lengths (frames) of the 4K memory runs ('' = skip)")
    ap.add_argument("--speed-from", help="take the speed figures from an earlier results JSON "
                    "(labelled with its date) instead of measuring them")
    ap.add_argument("--report-from", help="only rewrite the report from an earlier results JSON")
    ap.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    ap.add_argument("--json", default=str(ROOT / "bench" / "results.json"))
    args = ap.parse_args(argv)
    command = ".venv/bin/python -m bench.run" + ("" if argv is None and len(sys.argv) <= 1 else
                                                 " " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:])))
    if args.report_from:
        old = json.loads(Path(args.report_from).read_text())
        print(write_report(old, Path(args.out), old.get("command", command), _load_before(args.before)))
        return 0
    t_start = time.time()
    from bench import render_truth
    names = [s for s in args.scenes.split(",") if s] or list(ALL_SCENES)
    unknown = [n for n in names if n not in ALL_SCENES]
    if unknown:
        raise SystemExit(f"unknown scene(s) {', '.join(unknown)}; choose from {', '.join(ALL_SCENES)}")
    rendered = [n for n in RENDERED if n in names or any(n in D.sources_of(d) for d in names
                                                         if d in D.RECIPES)]
    # renders what is missing or stale (a scene's source or the render settings changed)
    if not args.no_render:
        render_truth.main(["--scenes", ",".join(rendered)])
    man = render_truth.load_manifest()
    results: Dict = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                     "machine": _machine(), "truth": {"blender": man.get("blender"),
                                                      "render": man.get("render"),
                                                      "scenes": {n: man["scenes"][n] for n in rendered
                                                                 if n in man["scenes"]},
                                                      "derived": {n: D.RECIPES[n]["tests"] for n in names
                                                                  if n in D.RECIPES}},
                     "scenes": {}}
    vb = None if args.no_vecblur else B.VectorBlurNode()
    tmp = Path(tempfile.mkdtemp(prefix="locus_bench_"))
    try:
        scenes = []
        for name in names:
            print(f"bench: scene {name}", flush=True)
            sd = SceneData(name)
            scenes.append(sd)
            results["scenes"][name] = run_scene(sd, vb, tmp,
                                                only=["locus"] if args.locus_only else None)
        moving = [n for n in names if n != "static"]
        if moving and not args.locus_only:
            fs = {}
            for sub, s in SHUTTERS.items():
                for est, pk, qk in (("estimated motion", "locus", "locus_paper"),
                                    ("true vectors", "locus_true", "locus_true_paper")):
                    e = fs.setdefault(f"{est}, s={s}", {})
                    e["plate"] = _nanmean([results["scenes"][n]["shutters"][sub]["methods"][pk]["region_psnr"] for n in moving])
                    e["paper"] = _nanmean([results["scenes"][n]["shutters"][sub]["methods"][qk]["region_psnr"] for n in moving])
            results["fill_summary"] = fs
        sweep = [s for s in scenes if s.name in SWEEP_SCENES]
        if not args.no_flows and sweep:
            print("bench: flow methods", flush=True)
            results["flows"] = flow_sweep(sweep, tmp)
        retimed = [s for s in scenes if s.name in RETIME_SCENES]
        if not args.no_retime and retimed:
            print("bench: retiming on twos (12 -> 24 fps)", flush=True)
            results["retime"] = retime_sweep(retimed, tmp)
        clips = [c for c in args.clips.split(",") if c] if args.clips else None
        if not args.no_footage:
            from bench import footage, footage_run
            print("bench: real footage", flush=True)
            sheets = Path(args.sheets) if args.sheets else _default_sheets(Path(args.out))
            results["footage"] = {}
            for clip, folder in footage.fetch(clips).items():
                res = footage_run.run_clip(clip, folder, tmp / f"footage_{clip}", sheets / f"{clip}.jpg")
                res["shows"] = footage.CLIPS[clip].shows
                if res.get("sheet"):
                    res["sheet"] = os.path.relpath(res["sheet"], ROOT)
                results["footage"][clip] = res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if vb is not None:
            vb.close()
    if args.speed_from:
        old = json.loads(Path(args.speed_from).read_text())
        if old.get("speed"):
            results["speed"] = dict(old["speed"], measured=old.get("date"))
    elif not args.no_speed:
        from bench import speed
        print("bench: speed at 1920x1080", flush=True)
        results["speed"] = speed.measure(args.speed_frames, args.long, args.est_budget,
                                         args.long_budget, real=args.real_frames > 0,
                                         real_frames=args.real_frames,
                                         k4=tuple(int(x) for x in args.k4.split(",") if x))
    results["seconds"] = time.time() - t_start
    results["command"] = command
    Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    if args.locus_only:
        return 0
    text = write_report(results, Path(args.out), command, _load_before(args.before))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
