"""Clean plate: temporal median, exact on 8/16-bit files, bounded reads and memory."""

import numpy as np
import pytest

from core.errors import LocusError
from core.frames_io import open_sequence, read_image
from core.plate import STILL_HALO, clean_plate, load_plate, plate_frames
from synth import quantize, texture, translating_square, write_frames


def test_median_recovers_the_background_exactly(tmp_path):
    s = translating_square(n=7, velocity=(24.0, 0.0))   # each pixel covered in <= 2 of 7 frames
    write_frames(tmp_path / "f", s.frames)
    seq = open_sequence(tmp_path / "f")
    plate = clean_plate(seq)
    assert plate.shape == (128, 192, 3) and plate.dtype == np.float32
    assert np.array_equal(plate, quantize(s.plate))


def test_16bit_median_is_exact(tmp_path):
    s = translating_square(n=5, velocity=(40.0, 0.0))
    write_frames(tmp_path / "f", s.frames, dtype="uint16")
    plate = clean_plate(open_sequence(tmp_path / "f"))
    assert np.array_equal(plate, quantize(s.plate, "uint16"))


def _long(tmp_path, n):
    frames = [texture(12, 16, i % 7) for i in range(n)]
    write_frames(tmp_path / f"long{n}", frames)
    return open_sequence(tmp_path / f"long{n}")


def test_reads_a_bounded_subsample(tmp_path):
    long = _long(tmp_path, 150)
    short = _long(tmp_path, 40)
    for seq in (long, short):
        seq.reads = 0
        clean_plate(seq, max_frames=15, tol=0.03)   # (tol given: no noise measurement)
        assert seq.reads == 15
    assert plate_frames(150, None, 15)[0] == 0 and plate_frames(150, None, 15)[-1] == 149


def test_memory_budget_bands_give_the_same_plate(tmp_path):
    # a textured card sliding down over a textured backdrop: the still test reaches across
    # the bands' edges (STILL_HALO rows read on each side)
    bg = texture(40, 16, 0)
    card = texture(40, 16, 1, 0.6, 1.0)
    frames = []
    for i in range(21):
        f = bg.copy()
        f[2 * i // 3:2 * i // 3 + 12] = card[:12]
        frames.append(f)
    write_frames(tmp_path / "tall", frames)
    tall = open_sequence(tmp_path / "tall")
    full = clean_plate(tall, tol=0.03)
    assert np.array_equal(full[30:], quantize(bg)[30:])     # rows the card never reaches
    tall.reads = 0
    row_bytes = 16 * 3
    # 4 rows per band and the STILL_HALO rows either side, all 21 frames: 10 bands
    banded = clean_plate(tall, memory_budget=21 * row_bytes * (4 + 2 * STILL_HALO), tol=0.03)
    assert np.array_equal(full, banded)
    assert tall.reads == 21 * 10
    seq = _long(tmp_path, 21)
    # a budget too small for the full subsample drops frames rather than re-reading for ever
    seq.reads = 0
    clean_plate(seq, memory_budget=16 * 12 * 3 * 16, tol=0.03)
    assert seq.reads <= 21


def test_frames_subset_and_alpha(tmp_path):
    rgba = [np.concatenate([texture(10, 10, i), np.full((10, 10, 1), 0.5, np.float32)], 2)
            for i in range(5)]
    write_frames(tmp_path / "a", rgba)
    seq = open_sequence(tmp_path / "a")
    p3 = clean_plate(seq, frames=[0, 1, 2])
    p4 = clean_plate(seq, keep_alpha=True)
    assert p3.shape == (10, 10, 3) and p4.shape == (10, 10, 4)
    np.testing.assert_allclose(p4[..., 3], 128 / 255.0, atol=1e-6)


def test_load_plate(tmp_path):
    s = translating_square(n=3)
    write_frames(tmp_path / "f", s.frames)
    write_frames(tmp_path / "p", [s.plate], prefix="plate")
    write_frames(tmp_path / "small", [s.plate[:64]], prefix="plate")
    info = open_sequence(tmp_path / "f").info
    p = load_plate(tmp_path / "p" / "plate0001.png", info)
    assert np.array_equal(p, read_image(tmp_path / "p" / "plate0001.png")[0])
    with pytest.raises(LocusError, match=r"plate0001.png is 192x64"):
        load_plate(tmp_path / "small" / "plate0001.png", info)
    with pytest.raises(LocusError, match="not found"):
        load_plate(tmp_path / "nope.png", info)


def test_plate_fill_with_the_whole_frame_moving():
    """A mask over every pixel leaves no ring to feather: the fill is the plate itself."""
    from core.plate import plate_fill
    rng = np.random.default_rng(3)
    frame = rng.random((12, 16, 3), dtype=np.float32)
    plate = rng.random((12, 16, 3), dtype=np.float32)
    out = plate_fill(frame, plate, np.ones((12, 16), bool))
    np.testing.assert_array_equal(out, plate)
