"""Motion classification and the stroboscopic correlation dimension on sets of known structure."""

import numpy as np
import pytest

from jaxosc import classify_motion, detect_period, strobe_dimension


def embed(x, y):
    """Points of a plane set placed in the 4-D state space (a tilted plane)."""
    return np.stack([x, 0.5 * y, y, 0.3 * x - 0.2 * y], axis=-1)


def rotation_curve(n, rho=(np.sqrt(5) - 1) / 2):
    """Orbit of an irrational rotation on a closed curve: the section of a quasi-periodic torus."""
    theta = 2 * np.pi * rho * np.arange(n)
    return embed(0.6 * np.cos(theta) + 0.1 * np.cos(2 * theta), 0.4 * np.sin(theta))


def henon(n, a=1.4, b=0.3):
    x, y = 0.1, 0.1
    out = np.empty((n + 100, 2))
    for i in range(n + 100):
        x, y = 1 - a * x * x + y, b * x
        out[i] = x, y
    return out[100:]


def test_dimension_of_known_sets():
    assert strobe_dimension(np.tile([0.3, 0.1, -0.2, 0.5], (500, 1))) == 0.0
    assert strobe_dimension(rotation_curve(2000)) == pytest.approx(1.0, abs=0.1)
    rng = np.random.default_rng(0)
    square = rng.uniform(-1, 1, (2000, 2))
    assert strobe_dimension(embed(*square.T)) == pytest.approx(2.0, abs=0.25)
    # Hénon attractor: correlation dimension 1.21 (Grassberger & Procaccia 1983)
    h = henon(2000)
    assert strobe_dimension(embed(h[:, 0], h[:, 1])) == pytest.approx(1.21, abs=0.1)


def test_detect_period_batch_and_single():
    cycle = np.array([[0.1, 0.2, 0.3, 0.4], [-0.5, 0.1, 0.0, 0.2], [0.7, -0.3, 0.1, 0.0]])
    period3 = np.tile(cycle, (20, 1))
    fixed = np.tile(cycle[:1], (60, 1))
    qp = rotation_curve(60)
    batch = np.stack([period3, fixed, qp])
    np.testing.assert_array_equal(detect_period(batch), [3, 1, 0])
    assert detect_period(period3) == 3
    # a transient decaying onto the cycle: only the tail counts
    decaying = period3 + np.exp(-0.5 * np.arange(60))[:, None]
    assert detect_period(decaying, tail=0.5) == 3
    assert detect_period(decaying, tail=1.0) == 0


def test_classify_rules():
    cycle = np.array([[0.1, 0.2, 0.3, 0.4], [-0.5, 0.1, 0.0, 0.2]])
    assert classify_motion(np.tile(cycle, (30, 1)), -0.03) == ("periodic", 2)
    assert classify_motion(np.tile(cycle, (30, 1))) == ("periodic", 2)
    rest = np.tile([0.01, 1e-5, -0.02, 2e-5], (40, 1))
    assert classify_motion(rest, -0.1) == ("rest", None)
    qp = rotation_curve(600)
    assert classify_motion(qp, 2e-4) == ("quasi-periodic", None)
    assert classify_motion(qp) == ("quasi-periodic", None)  # closed curve, no exponent needed
    # the curve decides over an exponent that says otherwise
    assert classify_motion(qp, 0.03) == ("quasi-periodic", None)
    assert classify_motion(qp, -0.01) == ("quasi-periodic", None)
    rng = np.random.default_rng(1)
    cloud = rng.uniform(-1, 1, (600, 4))
    # neither a finite set nor a closed curve: only a converged exponent decides
    assert classify_motion(cloud) == ("undetermined", None)
    assert classify_motion(cloud, 0.05) == ("chaotic", None)
    assert classify_motion(cloud, -0.01) == ("periodic", None)  # contracting, period unresolved
    assert classify_motion(cloud, 2e-4) == ("quasi-periodic", None)
    # the thresholds are options
    assert classify_motion(cloud, 2e-4, chaos_tol=1e-4) == ("chaotic", None)
    assert classify_motion(cloud, -0.01, neutral_tol=0.02) == ("quasi-periodic", None)
    # an unconverged exponent decides nothing
    assert classify_motion(cloud, 0.05, lle_error=0.03) == ("undetermined", None)
    assert classify_motion(cloud, 0.05, lle_error=0.02) == ("chaotic", None)
    assert classify_motion(cloud, 0.05, lle_error=np.nan) == ("undetermined", None)
    assert classify_motion(cloud, 2e-4, lle_error=5e-4) == ("quasi-periodic", None)
    assert classify_motion(cloud, 2e-4, lle_error=5e-3) == ("undetermined", None)
    assert classify_motion(cloud, 0.05, lle_error=0.03, lle_rtol=0.7) == ("chaotic", None)
    bad = np.tile(cycle, (30, 1))
    bad[5, 0] = np.nan
    assert classify_motion(bad) == ("diverged", None)
    with pytest.raises(ValueError, match="unknown classification option"):
        classify_motion(qp, 0.0, chaos=1.0)
    with pytest.raises(ValueError, match="shape"):
        classify_motion(np.zeros((5, 3)))


def test_a_finite_set_is_periodic_whatever_the_exponent():
    # A sequence that repeats sits on a periodic orbit, unstable where lambda_1 > 0 (a
    # trajectory on an unstable cycle or at the unstable rest state); the exponent decides only
    # where the points do not.
    cycle = np.tile([[0.1, 0.2, 0.3, 0.4]], (30, 1))
    assert classify_motion(cycle, 0.02) == ("periodic", 1)
    assert classify_motion(np.zeros((30, 4)), 0.05) == ("rest", None)
