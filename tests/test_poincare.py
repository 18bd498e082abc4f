"""Event-accurate local maxima on signals whose maxima are known exactly."""

import numpy as np
import pytest

from jaxosc import maxima_of_samples, step_maximum


@pytest.mark.parametrize("phase", np.linspace(0, 2 * np.pi, 7, endpoint=False))
def test_maxima_of_coarsely_sampled_cosine_are_one(phase):
    w = 1.3
    n_per_period = 16  # coarse: the grid maximum alone would be off by up to 2 %
    h = 2 * np.pi / w / n_per_period
    t = np.arange(0, 10 * 2 * np.pi / w, h)
    u, v, a = np.cos(w * t + phase), -w * np.sin(w * t + phase), -(w**2) * np.cos(w * t + phase)
    index, theta, value = maxima_of_samples(u, v, a, h)
    assert len(value) >= 9
    np.testing.assert_allclose(value, 1.0, atol=1e-6)
    # The located instants are where w t + phase = 2 pi k.
    times = t[index] + theta * h
    residue = np.mod(w * times + phase + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(residue, 0.0, atol=1e-4)
    assert np.max(u) < 1.0 - 1e-4 or phase == 0.0  # the grid alone is not that accurate


def test_minimum_is_not_a_maximum():
    event, _, _ = step_maximum(0.1, -1.0, -0.1, 1.0, -1.0, 0.1, 1.0)
    assert not bool(event)
