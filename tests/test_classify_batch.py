"""The batch classifier gives, trajectory by trajectory, the labels of `classify_motion`."""

import numpy as np
import pytest

from jaxosc import classify_motion, classify_motions


def _records(rng, p=120):
    t = np.arange(p)
    rows, lles = [], []
    # periodic of period 1, 2 and 3 (exact repetition), with and without an exponent
    for k in (1, 2, 3):
        base = rng.normal(size=(k, 4))
        rows.append(base[t % k])
        lles.append(-0.05)
        rows.append(base[t % k])
        lles.append(np.nan)
    # at rest (velocities tiny), once with a positive exponent (an unstable rest state)
    rest = np.zeros((p, 4))
    rest[:, 0::2] = 0.3
    rest[:, 1::2] = 1e-5 * rng.normal(size=(p, 2))
    rows += [rest, rest]
    lles += [np.nan, 0.02]
    # a closed curve (quasi-periodic without an exponent), a noisy cloud (undetermined)
    phase = 2 * np.pi * 0.1234567 * t
    rows.append(np.stack([np.cos(phase), np.sin(phase), 0.5 * np.cos(phase), 0.2 + 0 * t], -1))
    lles.append(np.nan)
    rows.append(rng.normal(size=(p, 4)))
    lles.append(np.nan)
    # exponents inside and outside the neutral band on a non-repeating record
    for lam in (0.0, -0.01, 0.1):
        rows.append(rng.normal(size=(p, 4)))
        lles.append(lam)
    # a non-finite record
    bad = rng.normal(size=(p, 4))
    bad[7, 2] = np.nan
    rows.append(bad)
    lles.append(np.nan)
    return np.stack(rows), np.array(lles)


def test_batch_labels_equal_one_by_one():
    strobe, lle = _records(np.random.default_rng(3))
    one = [
        classify_motion(s, None if not np.isfinite(v) else v)
        for s, v in zip(strobe, lle, strict=True)
    ]
    assert classify_motions(strobe, lle) == one
    assert {m for m, _ in one} == {
        "periodic",
        "rest",
        "quasi-periodic",
        "chaotic",
        "undetermined",
        "diverged",
    }
    assert classify_motions(strobe) == [classify_motion(s) for s in strobe]
    opts = dict(periodic_tol=1e-2, tail=0.3, chaos_tol=0.05)
    assert classify_motions(strobe, lle, **opts) == [
        classify_motion(s, None if not np.isfinite(v) else v, **opts)
        for s, v in zip(strobe, lle, strict=True)
    ]
    # other systems: the velocity columns are named
    two = strobe[:, :, :2]
    assert classify_motions(two, lle, velocities=(1,)) == [
        classify_motion(s, None if not np.isfinite(v) else v, velocities=(1,))
        for s, v in zip(two, lle, strict=True)
    ]


def test_batch_classifier_rejects_bad_shapes_and_options():
    with pytest.raises(ValueError, match="shape"):
        classify_motions(np.zeros((3, 10, 3)))
    with pytest.raises(ValueError, match="shape"):
        classify_motions(np.zeros((3, 1, 4)))
    with pytest.raises(ValueError, match="unknown classification option"):
        classify_motions(np.zeros((3, 10, 4)), rest=1)


def test_batched_dimension_equals_one_record_at_a_time():
    from jaxosc import strobe_dimension
    from jaxosc.analyses._classify import _strobe_dimensions

    rng = np.random.default_rng(5)
    t = np.arange(300)
    curve = np.stack([np.cos(0.37 * t), np.sin(0.37 * t), np.cos(0.74 * t), 0 * t], -1)
    records = np.stack([curve, rng.normal(size=(300, 4)), np.ones((300, 4)), curve + 1e-3])
    records[3, 5, 0] = np.inf
    many = _strobe_dimensions(records, batch=3)  # two batches
    one = [strobe_dimension(r) for r in records]
    np.testing.assert_array_equal(many, one)
    assert 0.8 < many[0] < 1.5 and many[1] > 2.5 and many[2] == 0.0 and np.isnan(many[3])
