"""Command line: ``python -m core blur|analyze|vectors|retime ...`` (see docs/cli.md).

Errors are one line on stderr, ``locus: error: ...``, exit code 2; Ctrl-C stops after the frame
in progress ("locus: cancelled", exit 130) and leaves only complete files.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import List, Optional, Sequence, TextIO, Tuple

from fractions import Fraction

from .errors import Cancelled, LocusError, LocusWarning
from .frames_io import COLOURSPACES, IMAGE_EXTS, MOVIE_EXTS, check_output_file, open_sequence
from .movie import CONTAINERS
from .output import Output
from .progress import Progress
from .settings import FILLS, INTERPOLATIONS, EstimateSettings, RenderSettings, parse_shutter

EXIT_BAD_INPUT = 2
EXIT_CANCELLED = 130

#: frame rate taken for image sequences when --fps is not given
DEFAULT_FPS = Fraction(24)
#: longest shutter (seconds) accepted without --force
MAX_SHUTTER = 1.0


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not the usage block
        self.exit(EXIT_BAD_INPUT, f"locus: error: {message} (see --help)\n")


class _Help(argparse.HelpFormatter):
    """--help lists each option's default (those that have one and do not say it already)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if "default" in text or d is None or d is False or d is argparse.SUPPRESS or \
                not action.option_strings:
            return text
        return f"{text} (default {d if not isinstance(d, bool) else 'on'})"


class ProgressBar:
    """Progress on a text stream: a redrawn bar on a terminal, a line per ~2 s (and at the end of
    each stage) otherwise. Shows done/total and frames per second."""

    def __init__(self, stream: TextIO = sys.stderr, quiet: bool = False) -> None:
        self.stream = stream
        self.quiet = quiet
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.stage: Optional[str] = None
        self.t0 = time.monotonic()
        self.last = 0.0
        self.open_line = False
        #: frames in the shot, to say that the plate reads a subsample of them
        self.shot_frames: Optional[int] = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if stage != self.stage:
            self.end_line()
            self.stage, self.t0, self.last = stage, now, 0.0
        if total <= 0 or (done == 0 and not self.tty):
            return
        finished = done >= total
        if not finished and now - self.last < (0.1 if self.tty else 2.0):
            return
        self.last = now
        rate = done / (now - self.t0) if now > self.t0 and done else 0.0
        width = 24
        fill = int(width * done / total)
        text = f"{stage:8s} [{'#' * fill}{'.' * (width - fill)}] {done}/{total}  {rate:5.1f} fps"
        if stage == "plate" and self.shot_frames and total != self.shot_frames:
            text += f"  (median of a subsample of the {self.shot_frames} frames)"
        if self.tty:
            self.stream.write("\r" + text)
            self.open_line = not finished
            if finished:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def end_line(self) -> None:
        if self.open_line:
            self.stream.write("\n")
            self.stream.flush()
            self.open_line = False


def parse_frames(text: str, numbers: Sequence[int]) -> List[int]:
    """'10-40', '12', '1-5,8' (inclusive frame numbers as in the file names) -> 0-based indices.
    A range reaching past the input's first or last frame is refused (LocusError naming the
    valid range); numbers missing inside the numbering (gaps) are skipped."""
    pos = {n: i for i, n in enumerate(numbers)}
    lo, hi = min(numbers), max(numbers)
    out: List[int] = []
    for part in text.replace(" ", "").split(","):
        if not part:
            continue
        try:
            if "-" in part[1:]:
                k = part.index("-", 1)
                a, b = int(part[:k]), int(part[k + 1:])
            else:
                a = b = int(part)
        except ValueError:
            raise LocusError(f"cannot read --frames {text!r}: give numbers like 10-40 or 12") from None
        if b < a:
            raise LocusError(f"--frames {part}: the range ends before it starts")
        if a < lo or b > hi:
            raise LocusError(f"--frames {part} reaches outside the input: its frames are "
                             f"{lo}-{hi}")
        sel = [pos[n] for n in range(a, b + 1) if n in pos] if b - a < 10 ** 6 else \
            [i for n, i in pos.items() if a <= n <= b]
        if not sel:
            raise LocusError(f"--frames {part}: no such frames in the input "
                             f"(frames {lo}-{hi})")
        out += sel
    if not out:
        raise LocusError(f"--frames {text!r} selects no frames")
    return sorted(set(out))


def shutter_seconds(text: Optional[str], angle: Optional[float], fps: float) -> Tuple[float, str]:
    """The open-shutter time in seconds from ``--shutter`` ('1/48', '0.02', '0.02s', '180deg',
    '180°') or ``--angle`` degrees (of the frame period 1/fps), and how it was given (for
    messages)."""
    if angle is not None:
        if text is not None:
            raise LocusError("give either --shutter or --angle, not both")
        deg = float(angle)
    else:
        t = (text or "1/48").strip().lower().replace(" ", "")
        deg = None
        for unit in ("degrees", "degree", "deg", "°", "d"):
            if t.endswith(unit) and len(t) > len(unit):
                try:
                    deg = float(t[:-len(unit)])
                except ValueError:
                    raise LocusError(f"cannot read shutter angle {text!r}: give degrees such as "
                                     f"180deg") from None
                break
        if deg is None:
            return parse_shutter(t[:-1] if t.endswith("s") else t), f"{text or '1/48'} s"
    if not deg > 0:
        raise LocusError(f"shutter angle must be > 0 degrees, got {deg:g}")
    return deg / 360.0 / fps, f"{deg:g}°"


def _positive_float(name: str):
    def conv(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}")
    return conv


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="locus", formatter_class=_Help,
                description="Image-based motion blur for stop motion and live action "
                "(Brostow & Essa 2001). Run 'locus COMMAND --help' for a command's options; "
                "docs/cli.md has the details.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def cmd(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help, formatter_class=_Help)

    def est_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--threshold", type=_positive_float("--threshold"), default=None,
                       help="segmentation threshold on the colour distance to the plate, fraction "
                       "of the range in (0, 1) (default: from the footage's noise)")
        q.add_argument("--flow", default="dis", help="refining optical flow method")
        q.add_argument("--plate", help="clean plate image (default: temporal median of the frames)")
        q.add_argument("--min-area", type=int, default=64, help="drop moving specks below this many pixels")
        q.add_argument("--holds", action=argparse.BooleanOptionalAction, default=True,
                       help="find holds (animation on twos, threes; per object) and blur each "
                            "pose at the pose rate (--no-holds: every frame against its "
                            "neighbours)")
        q.add_argument("--camera", action=argparse.BooleanOptionalAction, default=True,
                       help="find shot cuts (each shot analysed on its own, with its own plate) "
                            "and compensate a panning or shaking camera (--no-camera: one shot "
                            "from a locked-off camera)")
        q.add_argument("--frames", help="frame numbers as in the file names, inclusive: 10-40, 12, "
                       "1-5,8 (a movie's frames are 1..n; default all)")
        q.add_argument("--colourspace", choices=COLOURSPACES,
                       help="how to read the frames (default sRGB for 8/16-bit files and movies, "
                            "Linear for EXR)")
        q.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no notes")

    def out_opts(q: argparse.ArgumentParser, add: bool = False) -> None:
        q.add_argument("--overwrite", action="store_true",
                       help="replace an existing output (folder or movie) as a whole, once the new "
                            "one is complete; the motion cache in the folder is kept")
        if add:
            q.add_argument("--add", action="store_true",
                           help="add frames to an existing output folder (e.g. a farm's chunks "
                                "of one shot); refused if it holds a file this run writes")

    def shutter_opts(q: argparse.ArgumentParser, of: str) -> None:
        g = q.add_mutually_exclusive_group()
        g.add_argument("--shutter", default=None,
                       help=f"open-shutter time of {of}: seconds (1/48, 0.02) or an angle of the "
                            f"frame period (180deg) (default 1/48)")
        g.add_argument("--angle", "--shutter-angle", dest="angle", type=_positive_float("--angle"),
                       help="the shutter as an angle in degrees of the frame period: 180 = half "
                            "a frame")
        q.add_argument("--force", action="store_true",
                       help=f"accept a shutter longer than {MAX_SHUTTER:g} s")

    def movie_opts(q: argparse.ArgumentParser) -> None:
        q.add_argument("--codec", choices=("h264", "prores", "ffv1"),
                       help="movie codec (default by the OUTPUT's extension: .mp4 H.264, "
                            ".mov ProRes, .mkv FFV1)")
        q.add_argument("--crf", type=int,
                       help="H.264 quality, 0 (lossless) to 51, lower is better (default 18)")
        q.add_argument("--prores-profile", dest="prores_profile",
                       choices=("proxy", "lt", "standard", "hq", "4444"),
                       help="ProRes profile (default hq; 4444 keeps alpha)")

    out_help = ("output folder of frames (must not be, or overlap, the input folder), or a movie "
                "file (.mp4, .mov, .mkv) written with the input movie's sound")
    b = cmd("blur", "estimate motion and render motion-blurred frames")
    b.add_argument("input", help="folder of frames, pattern (f_%%04d.png, f_####.png), glob or movie")
    b.add_argument("output", help=out_help)
    est_opts(b)
    shutter_opts(b, "each frame")
    b.add_argument("--fps", type=_positive_float("--fps"),
                   help=f"frame rate (default the movie's own; {DEFAULT_FPS} for image sequences)")
    b.add_argument("--interp", choices=INTERPOLATIONS, default=RenderSettings().interp,
                   help="locus shape")
    b.add_argument("--comet", type=_positive_float("--comet"), default=0.0,
                   help="-1..1 exposure bias: > 0 toward the end of the motion, < 0 toward its start")
    b.add_argument("--fill", choices=FILLS, default="plate",
                   help="what fills the exposure the moving pixels leave")
    b.add_argument("--mask", help="foreground mask image or sequence: nothing is smeared onto it")
    b.add_argument("--shadows", action=argparse.BooleanOptionalAction,
                   default=RenderSettings().shadows,
                   help="keep the backdrop under moving cast shadows sharp and blur only their "
                        "darkening (--no-shadows smears them like any moving pixel)")
    b.add_argument("--camera-blur", action=argparse.BooleanOptionalAction,
                   default=RenderSettings().camera_blur,
                   help="where the camera moves, blur what it records: the background by the "
                        "camera's motion, objects by theirs plus the camera's (--no-camera-blur: "
                        "objects by their own motion only, the background kept sharp)")
    b.add_argument("--cache", help="motion cache folder (default OUTPUT/.locus-cache; beside a "
                                   "movie: .NAME.locus-cache)")
    b.add_argument("--format", dest="fmt", help="output image format instead of the input's: png, "
                   "tif, exr, jpg (a movie: name OUTPUT out.mp4 / .mov / .mkv)")
    b.add_argument("--compare", help="also write a before/after PNG of the middle frame")
    movie_opts(b)
    out_opts(b, add=True)

    r = cmd("retime", "render the shot at another frame rate, motion-blurred "
                      "(e.g. shot on twos at 12 fps -> 24 fps)")
    r.add_argument("input", help="folder of frames, pattern, glob or movie")
    r.add_argument("output", help=out_help)
    est_opts(r)
    r.add_argument("--fps", type=_positive_float("--fps"),
                   help="frame rate of the input (default the movie's own; 12 for image "
                        "sequences: a shot on twos)")
    r.add_argument("--to-fps", dest="to_fps", type=_positive_float("--to-fps"), default=24.0,
                   help="frame rate of the output")
    shutter_opts(r, "each output frame")
    r.add_argument("--interp", choices=INTERPOLATIONS, default=RenderSettings().interp,
                   help="locus shape")
    r.add_argument("--fill", choices=FILLS, default="plate",
                   help="what fills the exposure the moving pixels leave")
    r.add_argument("--mask", help="foreground mask image or sequence (of the input frames)")
    r.add_argument("--cache", help="motion cache folder (default OUTPUT/.locus-cache)")
    r.add_argument("--format", dest="fmt", help="output image format instead of the input's: png, "
                   "tif, exr, jpg")
    movie_opts(r)
    out_opts(r)

    a = cmd("analyze", "estimate and cache motion only")
    a.add_argument("input")
    a.add_argument("--cache", required=True, help="motion cache folder")
    est_opts(a)

    v = cmd("vectors", "export the motion fields per frame")
    v.add_argument("input")
    v.add_argument("output", help="folder for vectors_<n>.exr (+ mask_<n>.png, or .npz)")
    est_opts(v)
    v.add_argument("--cache", help="motion cache folder (default OUTPUT/.locus-cache)")
    v.add_argument("--format", dest="vfmt", choices=("blender", "exr", "npz"), default="blender",
                   help="blender: multilayer EXR with the frame as Combined and a Blender Vector "
                        "pass (compositor-ready); exr: forward/backward in Locus's convention, "
                        "4 channels, + mask PNG; npz")
    out_opts(v)
    return p


def _settings(args) -> EstimateSettings:
    return EstimateSettings(threshold=args.threshold, flow=args.flow,
                            min_blob_area=args.min_area, plate=args.plate,
                            holds=bool(args.holds), camera=bool(args.camera))


def _report_camera(args, seq, est: EstimateSettings, cache_dir) -> None:
    """'locus: shots: 2 cuts found, ...' on stderr (camera on, not -q, and cuts or a moving
    camera found): the cuts (by the frame numbers that start a shot) and where the camera motion
    was compensated."""
    if not est.camera or args.quiet:
        return
    from .cache import MotionCache
    from .camera import describe
    from .pipeline import cache_key
    track = MotionCache(cache_dir, cache_key(seq, est)).load_camera()
    if track is not None and (track.cuts or track.moves()):
        sys.stderr.write(f"locus: shots: {describe(track, seq.numbers)}\n")


def _report_cadence(args, seq, est: EstimateSettings, cache_dir, frames,
                    fps: Optional[float]) -> None:
    """'locus: cadence: on twos: 12 poses/s, frames 1-24' lines on stderr (holds on, not -q)."""
    if not est.holds or args.quiet:
        return
    from .cache import MotionCache
    from .cadence import report
    from .pipeline import cache_key
    cache = MotionCache(cache_dir, cache_key(seq, est))
    for line in report(cache, seq.numbers, seq.indices(frames), fps):
        sys.stderr.write(f"locus: cadence: {line}\n")


_pending: List[str] = []


def _note(args, text: str) -> None:
    """A note for stderr (not with --quiet), printed once every check has passed."""
    if not args.quiet:
        _pending.append(f"locus: note: {text}")


def _warn(text: str) -> None:
    """A warning for stderr (also with --quiet), printed once every check has passed."""
    _pending.append(f"locus: warning: {text}")


def _flush_notes() -> None:
    for line in _pending:
        sys.stderr.write(line + "\n")
    sys.stderr.flush()
    _pending.clear()


def _frame_rate(args, seq, default: Fraction, flag: str = "--fps") -> Fraction:
    """--fps, else the input movie's own rate, else ``default``; says which was used."""
    from .movie import fps_text, movie_rate
    if args.fps is not None:
        if not args.fps > 0:
            raise LocusError(f"fps must be > 0, got {args.fps:g}")
        fps = Fraction(args.fps).limit_denominator(1_000_000)
        _note(args, f"frame rate {fps_text(fps)} (from {flag})")
        return fps
    if seq.movie is not None:
        fps = movie_rate(seq.movie)
        if fps:
            _note(args, f"frame rate {fps_text(fps)} (from {seq.movie.name}; {flag} to change)")
            return fps
        _note(args, f"{seq.movie.name} does not say its frame rate: taking {fps_text(default)} "
                    f"({flag} to change)")
        return default
    _note(args, f"frame rate {fps_text(default)} (the default for image sequences; {flag} "
                f"to change)")
    return default


def _shutter(args, fps: float) -> float:
    """Seconds from --shutter/--angle at ``fps``: > MAX_SHUTTER refused unless --force, a warning
    when longer than one frame."""
    secs, given = shutter_seconds(args.shutter, args.angle, fps)
    if not secs > 0:
        raise LocusError(f"shutter must be > 0 seconds, got {given}")
    if secs > MAX_SHUTTER and not args.force:
        hint = (f"; for a shutter angle write --shutter {args.shutter}deg or --angle {args.shutter}"
                if args.shutter and args.angle is None and "deg" not in args.shutter else "")
        raise LocusError(f"shutter {_shutter_text(given, secs, fps)} is longer than "
                         f"{MAX_SHUTTER:g} s{hint} (--force to use it)")
    frames = secs * fps
    if frames > 1.0 + 1e-9:
        _warn(f"shutter {_shutter_text(given, secs, fps)} is longer than a frame (1/{fps:g} s): "
              f"the exposures of neighbouring frames overlap")
    return secs


def _shutter_text(given: str, secs: float, fps: float) -> str:
    """'180 s (4320° at 24 fps)' / '720° (0.08333 s at 24 fps)'."""
    if given.endswith("°"):
        return f"{given} ({secs:.4g} s at {fps:g} fps)"
    return f"{given} ({secs * fps * 360:.0f}° at {fps:g} fps)"


def _movie_target(args) -> bool:
    """Whether OUTPUT is a movie (by its extension, or --codec / a movie --format asked)."""
    ext = Path(args.output).suffix.lower()
    fmt = (getattr(args, "fmt", None) or "").lower().lstrip(".")
    movie_fmt = bool(fmt) and "." + fmt in CONTAINERS
    if ext in MOVIE_EXTS:
        if fmt and not movie_fmt:
            raise LocusError(f"--format {fmt} writes image files, but OUTPUT {args.output} is a "
                             f"movie name; give a folder for {fmt} frames")
        if movie_fmt and "." + fmt != ext:
            raise LocusError(f"--format {fmt} and OUTPUT {args.output} disagree")
        return True
    if movie_fmt or args.codec:
        what = f"--format {fmt}" if movie_fmt else f"--codec {args.codec}"
        example = Path(args.output).with_suffix("." + fmt if movie_fmt else
                                                {"prores": ".mov", "ffv1": ".mkv"}.get(args.codec, ".mp4"))
        raise LocusError(f"{what} writes a movie: name OUTPUT as a movie file, e.g. {example}")
    for flag in ("crf", "prores_profile"):
        if getattr(args, flag, None) is not None:
            raise LocusError(f"--{flag.replace('_', '-')} is for movie output; OUTPUT "
                             f"{args.output} is a folder")
    return False


def _encode_settings(args):
    from .movie import EncodeSettings, codec_for
    enc = EncodeSettings(codec_for(args.output, args.codec), args.crf, args.prores_profile)
    enc.validate()
    return enc


def _write_movie(args, seq, frames: List[Path], idx: Optional[List[int]], fps: Fraction,
                 colourspace: str, enc, progress: Progress, whole_span: bool = False) -> None:
    """Encode ``frames`` into args.output with the input movie's audio for the frames ``idx``
    (all when ``whole_span``)."""
    from .movie import AudioSource, probe, write_movie
    audio = source = None
    if seq.movie is not None:
        source = probe(seq.movie)
        if source.audio:
            src_fps = source.fps or fps
            if not whole_span and src_fps != fps:
                _warn(f"the sound keeps {seq.movie.name}'s own timing ({float(src_fps):g} fps), "
                      f"the frames are written at {float(fps):g} fps: they drift apart")
            if whole_span or idx is None:
                audio = AudioSource(seq.movie)
            elif idx == list(range(idx[0], idx[-1] + 1)):
                start = Fraction(idx[0]) / src_fps
                end = Fraction(idx[-1] + 1) / src_fps
                audio = AudioSource(seq.movie, float(start),
                                    None if idx[-1] == len(seq) - 1 else float(end))
            else:
                _warn(f"--frames {args.frames} is not one run of frames: {args.output} is "
                      f"written without sound")
            if audio is not None:
                streams = ", ".join(f"{a.codec} {a.channels} ch {a.sample_rate} Hz"
                                    for a in source.audio)
                _note(args, f"sound copied from {seq.movie.name} ({streams})")
    _flush_notes()
    write_movie(frames, args.output, fps, enc, colourspace, audio, source, progress)


def _run(args, progress: Progress, bar: "ProgressBar") -> int:
    from . import pipeline
    est = _settings(args)
    est.validate()
    movie_out = False
    if args.command in ("blur", "retime"):
        movie_out = _movie_target(args)
        enc = _encode_settings(args) if movie_out else None
        if movie_out:
            from .movie import require_av
            require_av()
    seq = open_sequence(args.input, args.colourspace)
    _the_heap().frames_of(seq.info.width, seq.info.height)
    bar.shot_frames = len(seq)
    if movie_out:
        from .movie import check_frame_size
        check_frame_size(enc.codec, seq.info.width, seq.info.height)
    gaps = seq.gaps()
    if gaps:
        shown = ", ".join(map(str, gaps[:5])) + (" ..." if len(gaps) > 5 else "")
        sys.stderr.write(f"locus: note: no frame {shown} in {seq.source}; the frames around "
                         f"the gap are taken as consecutive\n")
    frames = parse_frames(args.frames, seq.numbers) if args.frames else None
    if args.command == "analyze":
        if est.plate:
            from .plate import load_plate
            load_plate(est.plate, seq.info)
        with pipeline.removed_on_error(args.cache):
            pipeline.analyze(seq, est, args.cache, frames, progress)
        _report_camera(args, seq, est, args.cache)
        _report_cadence(args, seq, est, args.cache, frames, None)
        return 0
    if args.command == "blur":
        fps = _frame_rate(args, seq, DEFAULT_FPS)
        rnd = RenderSettings(shutter=_shutter(args, float(fps)), fps=float(fps),
                             interp=args.interp, comet=args.comet, fill=args.fill,
                             mask=args.mask, shadows=bool(args.shadows),
                             camera_blur=bool(args.camera_blur))
        rnd.validate()
    if args.command == "retime":
        if args.frames:
            raise LocusError("retime works on the whole shot: --frames is not supported")
        for flag, value in (("--fps", args.fps), ("--to-fps", args.to_fps)):
            if value is not None and not value > 0:
                raise LocusError(f"{flag} must be > 0, got {value:g}")
        fps = _frame_rate(args, seq, Fraction(12))
        rnd = RenderSettings(shutter=_shutter(args, float(args.to_fps)), fps=float(fps),
                             interp=args.interp, fill=args.fill, mask=args.mask, shadows=False)
        rnd.validate()
    out = Output(args.output, movie=movie_out, overwrite=args.overwrite,
                 add=bool(getattr(args, "add", False)))
    out.check(seq, (args.plate, getattr(args, "mask", None)))
    if args.command == "vectors":
        pipeline.validate_job(seq, out.frames_dir, est, RenderSettings(), frames)
        cache_dir = out.cache_dir(args.cache)
        _flush_notes()
        try:
            with pipeline.removed_on_error(out.frames_dir, cache_dir):
                cache = pipeline.analyze(seq, est, cache_dir, frames, progress)
                if args.vfmt == "blender":
                    from .vectors_exr import export_blender_vectors
                    export_blender_vectors(seq, cache, out.frames_dir, frames, progress)
                else:
                    from .export import export_motion_files
                    export_motion_files(seq, cache, out.frames_dir, frames, args.vfmt, progress)
            out.commit()
        except BaseException:
            out.discard()
            raise
        return 0
    fmt = None if movie_out else args.fmt
    if args.command == "retime":
        from .retime import output_times, retime
        pipeline.validate_job(seq, out.frames_dir, est, rnd, None, fmt)
        output_times(len(seq), float(fps), args.to_fps)  # checks the rates and the frame count
        cache_dir = out.cache_dir(args.cache)
        _flush_notes()
        try:
            with pipeline.removed_on_error(out.frames_dir, cache_dir):
                cache = pipeline.analyze(seq, est, cache_dir, None, progress)
                written = retime(seq, cache, args.to_fps, rnd, out.frames_dir, fmt, progress)
                _report_camera(args, seq, est, cache_dir)
                _report_cadence(args, seq, est, cache_dir, None, float(fps))
                if movie_out:
                    _write_movie(args, seq, written, None, Fraction(args.to_fps).limit_denominator(1_000_000),
                                 seq.info.colourspace, enc, progress, whole_span=True)
            out.commit()
        except BaseException:
            out.discard()
            raise
        return 0
    # blur
    idx = pipeline.validate_job(seq, out.frames_dir, est, rnd, frames, fmt)
    ext = seq.output_info(fmt).ext
    out.check_clash([seq.output_name(i, ext) for i in idx])
    if args.compare:
        check_output_file(args.compare, seq)
        if Path(args.compare).suffix.lower() not in (".png", ".jpg", ".jpeg", ".tif", ".tiff"):
            raise LocusError(f"--compare {args.compare}: give a .png (or .jpg/.tif) file name")
        if Path(args.compare).exists() and not args.overwrite:
            raise LocusError(f"--compare {args.compare} exists; --overwrite replaces it")
    cache_dir = out.cache_dir(args.cache)
    _flush_notes()
    try:
        written = pipeline.blur(seq, out.frames_dir, est, rnd, frames=idx,
                                cache_dir=cache_dir, progress=progress, fmt=fmt)
        _report_camera(args, seq, est, cache_dir)
        _report_cadence(args, seq, est, cache_dir, idx, float(fps))
        if args.compare:
            mid = len(idx) // 2
            from .frames_io import read_image
            after, _ = read_image(written[mid], seq.info.colourspace if not fmt else None)
            from .export import write_compare
            write_compare(args.compare, seq.read(idx[mid]), after)
        if movie_out:
            _write_movie(args, seq, written, idx, fps, seq.info.colourspace, enc, progress)
        out.commit()
    except BaseException:
        out.discard()
        raise
    return 0


def _quiet_opencv() -> None:
    """Keep OpenCV's own warnings (e.g. on a truncated file) off stderr: errors are ours."""
    try:
        import cv2
        cv2.setLogLevel(2)   # 2 = errors only
    except Exception:  # pragma: no cover - an OpenCV without setLogLevel
        pass


#: at frames of at least this many pixels (3840x2160 is 8.3 million) arrays of MMAP_THRESHOLD
#: bytes or more are mapped from the system one by one and given back when freed
MMAP_MIN_PIXELS = 4_000_000
MMAP_THRESHOLD = 1 << 20


class _Heap:
    """The command line's own process memory (Linux, glibc; elsewhere nothing is done).

    numpy's advice to back large arrays with transparent huge pages is switched off: each
    fresh array is faulted in when first written, and on this (virtual) machine the huge-page
    faults doubled that system time. After each analysed or rendered frame the memory freed in
    the heap goes back to the system (``malloc_trim``). At frames of MMAP_MIN_PIXELS or more
    glibc also maps every allocation of MMAP_THRESHOLD bytes or more on its own, so a freed
    frame-sized array goes back at once: the peak is lower (3840x2160, 6 frames: 3923 MiB with
    the trim alone, 3641 MiB with both) for the page faults of every new array (there 75 s of
    system time on 6 frames, so smaller frames do without it: 1920x1080, 8 frames, peak 921
    instead of 820 MiB, 2.0 instead of 9.6 s of system time)."""

    def __init__(self) -> None:
        self.libc = None
        self.mapped = False
        self._last: Optional[Tuple[str, int]] = None
        if not sys.platform.startswith("linux"):
            return
        try:
            import numpy as np
            np.core.multiarray._set_madvise_hugepage(False)
        except AttributeError:  # pragma: no cover - a numpy without the switch
            pass
        try:
            import ctypes
            libc = ctypes.CDLL("libc.so.6")
            libc.malloc_trim, libc.mallopt   # glibc's
            self.libc = libc
        except (OSError, AttributeError):  # pragma: no cover - not glibc
            self.libc = None

    def frames_of(self, width: int, height: int) -> bool:
        """Set up for frames of width x height pixels; True when large arrays are mapped on
        their own (see the class docstring)."""
        if self.libc is not None and not self.mapped and width * height >= MMAP_MIN_PIXELS:
            M_MMAP_THRESHOLD = -3
            self.mapped = bool(self.libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD))
        return self.mapped

    def progress(self, stage: str, done: int) -> None:
        """A progress report: the heap's free memory goes back after each frame analysed or
        rendered."""
        if self.libc is None or stage not in ("analyze", "render") or done <= 0:
            return
        if self._last != (stage, done):
            self._last = (stage, done)
            self.libc.malloc_trim(0)


_heap: Optional[_Heap] = None


def _the_heap() -> _Heap:
    global _heap
    if _heap is None:
        _heap = _Heap()
    return _heap


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point; returns the exit code (0 ok, 2 bad input, 130 cancelled)."""
    args = build_parser().parse_args(argv)
    _pending.clear()
    _quiet_opencv()
    heap = _the_heap()
    bar = ProgressBar(sys.stderr, quiet=args.quiet)

    def report(stage: str, done: int, total: int) -> None:
        bar(stage, done, total)
        heap.progress(stage, done)
    progress = Progress(report)
    previous = None

    def on_sigint(signum, frame):  # first Ctrl-C: stop after the current frame; second: now
        if progress.cancelled:
            raise KeyboardInterrupt
        progress.cancel()

    try:
        previous = signal.signal(signal.SIGINT, on_sigint)
    except ValueError:  # not the main thread
        previous = None
    def on_warning(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, LocusWarning):  # the engine's warnings, in the CLI's own form
            bar.end_line()
            sys.stderr.write(f"locus: warning: {' '.join(str(message).split())}\n")
        else:
            shown(message, category, filename, lineno, file, line)

    shown = warnings.showwarning
    warnings.showwarning = on_warning
    try:
        return _run(args, progress, bar)
    except Cancelled:
        bar.end_line()
        sys.stderr.write("locus: cancelled\n")
        return EXIT_CANCELLED
    except KeyboardInterrupt:
        bar.end_line()
        sys.stderr.write("locus: cancelled\n")
        return EXIT_CANCELLED
    except LocusError as exc:
        bar.end_line()
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"locus: error: {msg}\n")
        return EXIT_BAD_INPUT
    finally:
        warnings.showwarning = shown
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        sys.stderr.flush()

