"""The motion cache: exact round trip, compact storage, keys that invalidate, atomic saves."""

import numpy as np
import pytest

from core.cache import FrameMotion, MotionCache
from core.errors import LocusError


def _motion(h=40, w=50, seed=0, fwd=True, bwd=True):
    rng = np.random.default_rng(seed)
    mask = np.zeros((h, w), bool)
    mask[10:20, 5:25] = True
    def f():
        v = rng.normal(0, 20, (h, w, 2)).astype(np.float32)
        v[~mask] = 0.0
        return v
    return FrameMotion(mask, f() if fwd else None, f() if bwd else None)


def test_round_trip_is_exact(tmp_path):
    c = MotionCache(tmp_path / "c", "k1")
    m0, m1 = _motion(seed=0, bwd=False), _motion(seed=1, fwd=False)
    c.save(0, m0)
    c.save(5, m1)
    assert c.has(0) and c.has(5) and not c.has(1)
    a, b = c.load(0), c.load(5)
    assert a.mask.dtype == bool and np.array_equal(a.mask, m0.mask)
    assert a.forward.dtype == np.float32 and np.array_equal(a.forward, m0.forward)
    assert a.backward is None and b.forward is None
    assert np.array_equal(b.backward, m1.backward)
    assert c.stats["saves"] == 2 and c.stats["loads"] == 2
    assert c.stats["hits"] == 2 and c.stats["misses"] == 1


def test_storage_is_compact(tmp_path):
    c = MotionCache(tmp_path, "k")
    m = _motion(200, 200)
    c.save(0, m)
    size = (c.dir / "frame_000000.npz").stat().st_size
    full = m.forward.nbytes + m.backward.nbytes + m.mask.nbytes
    assert size < full / 20   # 200 of 40000 pixels move


def test_other_key_never_loads_stale_data(tmp_path):
    c = MotionCache(tmp_path, "aaaa")
    c.save(0, _motion())
    c.save_plate(np.ones((40, 50, 3), np.float32))
    again = MotionCache(tmp_path, "aaaa")
    assert again.has(0) and again.load_plate() is not None
    other = MotionCache(tmp_path, "bbbb")
    assert not other.has(0) and other.load_plate() is None
    # the stale entries are gone, so switching back recomputes too
    assert not MotionCache(tmp_path, "aaaa").has(0)


def test_saves_are_atomic_and_files_are_named(tmp_path):
    c = MotionCache(tmp_path, "k")
    for i in range(3):
        c.save(i, _motion(seed=i))
    names = sorted(p.name for p in c.dir.iterdir())
    assert names == ["frame_000000.npz", "frame_000001.npz", "frame_000002.npz", "locus-cache.json"]
    assert c.complete(3) and not c.complete(4)


def test_damaged_and_missing_entries_raise(tmp_path):
    c = MotionCache(tmp_path, "k")
    with pytest.raises(LocusError, match="not in the motion cache"):
        c.load(3)
    c.save(0, _motion())
    (c.dir / "frame_000000.npz").write_bytes(b"garbage")
    with pytest.raises(LocusError, match="damaged"):
        c.load(0)


def test_wrong_field_shape_is_refused(tmp_path):
    c = MotionCache(tmp_path, "k")
    m = _motion()
    with pytest.raises(LocusError, match="shape"):
        c.save(0, FrameMotion(m.mask, m.forward[:10], None))


def test_plate_round_trip(tmp_path):
    c = MotionCache(tmp_path, "k")
    assert c.load_plate() is None
    p = np.random.default_rng(0).random((8, 9, 4)).astype(np.float32)
    c.save_plate(p)
    assert np.array_equal(MotionCache(tmp_path, "k").load_plate(), p)


def test_neighbours_are_the_adjacent_entries_objects_of_the_same_shot(tmp_path):
    from dataclasses import replace
    from core.camera import FrameCamera
    c = MotionCache(tmp_path, "k")
    m = _motion()
    shadow = np.zeros_like(m.mask)
    shadow[10:20, 20:25] = True          # the last 5 columns of the mask are a cast shadow
    c.save(0, replace(m, shadow=shadow))
    c.save(1, m)
    nb = c.load(1).neighbours()
    assert nb[1] is None                 # frame 2 is not cached
    assert np.array_equal(nb[0], m.mask & ~shadow)
    assert c.load(0).neighbours()[1] is not None and c.load(0).neighbours()[0] is None
    # entries of another shot are not neighbours; the resized motion resizes them
    eye = np.eye(3)
    c.save(2, replace(m, camera=FrameCamera(1, eye, eye, eye)))
    assert c.load(1).neighbours()[1] is None
    small = c.load(1).resized((25, 20)).neighbours()
    assert small[0].shape == (20, 25)
