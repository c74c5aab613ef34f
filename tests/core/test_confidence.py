"""Confidence: the analysis knows which vectors the neighbour frames bear out, and where it
does not the smear stays with the object (no streak, no patch pasted far away)."""

from __future__ import annotations

import numpy as np

from core.cache import FrameMotion
from core.confidence import limited_fields, match_confidence
from core.segment import display_rgb
from core.smear import Exposure, smear
from synth import texture

H, W = 100, 220
V = 10.0


def _pair():
    """A textured card over a textured backdrop, moving V px right between two frames; the
    true forward field, and one with a wrong 12 x 12 patch (60 px instead of 10)."""
    bg = texture(H, W, 1, 0.05, 0.25)
    card = texture(40, 50, 2, 0.3, 0.9)
    a, b = bg.copy(), bg.copy()
    a[30:70, 40:90] = card
    b[30:70, 40 + int(V):90 + int(V)] = card
    mask = np.zeros((H, W), bool)
    mask[30:70, 40:90] = True
    true = np.zeros((H, W, 2), np.float32)
    true[mask] = (V, 0.0)
    wrong = true.copy()
    wrong[44:56, 60:72] = (60.0, 0.0)
    labels = mask.astype(np.int32)
    return a, b, bg, mask, labels, true, wrong


def test_wrong_vectors_get_no_confidence_and_right_ones_full():
    a, b, bg, mask, labels, true, wrong = _pair()
    da, db = display_rgb(a), display_rgb(b)
    c_true = match_confidence(da, db, mask, true, 0.078)
    c_wrong = match_confidence(da, db, mask, wrong, 0.078)
    assert c_true[mask].min() == 1.0
    patch = np.zeros_like(mask)
    patch[44:56, 60:72] = True
    assert np.median(c_wrong[patch]) == 0.0
    assert (c_wrong[mask & ~patch] == 1.0).all()


def test_untrusted_vectors_smear_with_their_object_not_far_away():
    a, b, bg, mask, labels, true, wrong = _pair()
    da, db = display_rgb(a), display_rgb(b)
    f, back, conf = limited_fields(da, mask, labels, wrong, db, -true, None, 0.078)
    assert np.abs(f[mask] - true[mask]).max() < 2.0          # drawn to the card's motion
    assert np.array_equal(back, -true)                       # no neighbour: left alone
    shutter = 1.0
    ref = smear(a, FrameMotion(mask, true, -true), bg, Exposure(shutter))
    bad = smear(a, FrameMotion(mask, wrong, -true), bg, Exposure(shutter))
    out = smear(a, FrameMotion(mask, f, back), bg, Exposure(shutter))
    # the wrong patch streaks 30 px along, past the card's own smear (x < 96); limited, nothing
    # lands there
    far = np.zeros((H, W), bool)
    far[44:56, 97:102] = True
    assert np.abs(bad - ref)[far].max() > 0.03
    assert np.abs(out - ref)[far].max() < 0.003
    assert np.abs(out - ref).max() < 0.1


def _flat_pair():
    """A flat-coloured card moving V px right over a textured backdrop, and a forward field
    with a 12 x 12 patch 20 px too long: its targets still land on the card in frame b, so the
    colours match, but frame b's backward field there points 10 px back, not 30."""
    bg = texture(H, W, 1, 0.05, 0.25)
    a, b = bg.copy(), bg.copy()
    a[30:70, 40:90] = 0.7
    b[30:70, 40 + int(V):90 + int(V)] = 0.7
    mask_a = np.zeros((H, W), bool)
    mask_a[30:70, 40:90] = True
    mask_b = np.zeros((H, W), bool)
    mask_b[30:70, 40 + int(V):90 + int(V)] = True
    true = np.zeros((H, W, 2), np.float32)
    true[mask_a] = (V, 0.0)
    wrong = true.copy()
    wrong[44:56, 45:57] = (V + 20.0, 0.0)
    back_b = np.zeros((H, W, 2), np.float32)
    back_b[mask_b] = (-V, 0.0)
    return a, b, mask_a, mask_b, true, wrong, back_b


def test_vectors_the_reverse_field_contradicts_are_not_trusted():
    from core.confidence import consistency_confidence
    a, b, mask_a, mask_b, true, wrong, back_b = _flat_pair()
    patch = np.zeros_like(mask_a)
    patch[44:56, 45:57] = True
    # the colours bear the wrong patch out (flat card): the match score alone trusts it
    assert match_confidence(display_rgb(a), display_rgb(b), mask_a, wrong, 0.078)[patch].min() == 1.0
    c_true = consistency_confidence(mask_a, true, back_b, mask_b)
    c_wrong = consistency_confidence(mask_a, wrong, back_b, mask_b)
    assert c_true[mask_a].min() == 1.0
    assert c_wrong[patch].max() == 0.0
    assert (c_wrong[mask_a & ~patch] == 1.0).all()
    # a target off frame b's mask (nothing to compare) and a missing reverse field: trusted
    off = true.copy()
    off[mask_a] = (V, 40.0)
    assert consistency_confidence(mask_a, off, back_b, mask_b).min() == 1.0
    assert consistency_confidence(mask_a, wrong, None, None).min() == 1.0


def test_inconsistent_vectors_smear_with_their_object():
    a, b, mask_a, mask_b, true, wrong, back_b = _flat_pair()
    da, db = display_rgb(a), display_rgb(b)
    labels = mask_a.astype(np.int32)
    f0, _, _ = limited_fields(da, mask_a, labels, wrong, db, -true, None, 0.078)
    f, back, conf = limited_fields(da, mask_a, labels, wrong, db, -true, None, 0.078,
                                   next_backward=(back_b, mask_b))
    patch = np.zeros_like(mask_a)
    patch[44:56, 45:57] = True
    assert np.abs(f0[patch] - wrong[patch]).max() == 0.0     # the match score alone: kept
    assert np.abs(f[mask_a] - true[mask_a]).max() < 1e-4     # drawn to the card's motion
    assert conf[patch].max() == 0.0 and conf[mask_a & ~patch].min() == 1.0


def test_a_match_off_screen_is_judged_by_the_other_side():
    """A card near the right edge moving V px right, its forward field matched 300 px away
    (off-screen, nothing in frame b to compare): not trusted, since its backward field says
    it came V px from the left; the forward takes the backward mirrored. A card really
    leaving at its own speed stays trusted."""
    from core.confidence import off_frame_confidence
    bg = texture(H, W, 1, 0.05, 0.25)
    a, b, prev = bg.copy(), bg.copy(), bg.copy()
    card = texture(40, 40, 2, 0.3, 0.9)
    a[30:70, 160:200] = card
    prev[30:70, 160 - int(V):200 - int(V)] = card
    b[30:70, 160 + int(V):200 + int(V)] = card
    mask = np.zeros((H, W), bool)
    mask[30:70, 160:200] = True
    labels = mask.astype(np.int32)
    true = np.zeros((H, W, 2), np.float32)
    true[mask] = (V, 0.0)
    far = true.copy()
    far[mask] = (300.0, 0.0)
    assert off_frame_confidence(mask, far, -true)[mask].max() == 0.0
    leaving = true.copy()
    leaving[mask] = (45.0, 0.0)   # the whole card off-screen at its own speed (45 vs 45)
    assert off_frame_confidence(mask, leaving, -leaving)[mask].min() == 1.0
    f, back, conf = limited_fields(display_rgb(a), mask, labels, far, display_rgb(b), -true,
                                   display_rgb(prev), 0.078)
    assert np.abs(f[mask] - true[mask]).max() < 1e-4
    assert np.array_equal(back[mask], -true[mask])



def test_consistency_of_an_object_larger_than_a_remap_row():
    """An object of more than 32767 pixels (a 1080p close-up; cv2.remap takes maps under 32767
    a side) is judged like a small one: where frame b's backward field undoes the forward move
    it is trusted, where it contradicts it not."""
    from core.confidence import consistency_confidence
    h, w = 300, 400
    rng = np.random.default_rng(3)
    da = rng.random((h, w, 3), dtype=np.float32)
    db = np.roll(da, 4, axis=1)                       # b shows a moved 4 px to the right
    mask = np.zeros((h, w), bool)
    mask[20:280, 20:360] = True                       # 88 400 pixels
    fwd = np.zeros((h, w, 2), np.float32)
    fwd[mask] = (4.0, 0.0)
    mask_b = np.roll(mask, 4, axis=1)
    rev = np.zeros((h, w, 2), np.float32)
    rev[mask_b] = (-4.0, 0.0)
    rev[100:140, 104:144] = (-30.0, 0.0)              # contradicts (and is not borne out)
    conf = consistency_confidence(mask, fwd, rev, mask_b, displays=(da, db), threshold=0.08)
    assert float(conf[mask][:1000].min()) == 1.0
    assert float(conf[150:250, 200:300].min()) == 1.0
