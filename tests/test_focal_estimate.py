"""core.skeleton.focal_estimate.curve_minimum: the bone-length cost curve's minimum, and when it is not
one (the vertex's standard error over MAX_VERTEX_LOG_SE)."""

import numpy as np
import pytest

from core.skeleton.focal_estimate import GRID_SIZE, MAX_VERTEX_LOG_SE, curve_minimum, vertex_log_se

CANDIDATES = 960.0 * np.geomspace(0.4, 4.0, GRID_SIZE)


def test_vertex_standard_error_of_an_exact_parabola_is_zero():
    x = np.linspace(-1.0, 1.0, 9)
    a, vertex, error = vertex_log_se(x, 3.0 * (x - 0.2) ** 2 + 1.0)
    assert a == pytest.approx(3.0)
    assert vertex == pytest.approx(0.2)
    assert error == pytest.approx(0.0, abs=1e-9)


def test_a_clear_minimum_is_found_within_five_percent():
    """A valley at 850 px (log cost 2 (log f - log 850)^2) with seeded noise of 0.05 in log
    cost: reliable, within 5 %."""
    rng = np.random.default_rng(3)
    costs = np.exp(2.0 * np.log(CANDIDATES / 850.0) ** 2 + 2.0
                   + rng.normal(0.0, 0.05, GRID_SIZE))
    focal, reliable, error = curve_minimum(CANDIDATES, costs)
    assert reliable
    assert error < MAX_VERTEX_LOG_SE
    assert focal == pytest.approx(850.0, rel=0.05)


def test_a_noisy_curve_that_bends_upwards_is_refused():
    """A shallow bend (0.1 (log f - log 850)^2) under seeded noise of 0.5 in log cost, as the
    renders' curves are: the fitted parabola opens upwards with its vertex inside the range, but
    its standard error is over the limit, so no estimate."""
    rng = np.random.default_rng(7)
    x = np.log(CANDIDATES)
    costs = np.exp(0.1 * (x - np.log(850.0)) ** 2 + rng.normal(0.0, 0.5, GRID_SIZE))
    a, vertex, error = vertex_log_se(x, np.log(costs))
    assert a > 0 and x.min() < vertex < x.max()
    focal, reliable, error = curve_minimum(CANDIDATES, costs)
    assert error > MAX_VERTEX_LOG_SE
    assert not reliable


def test_a_curve_without_a_minimum_is_refused():
    costs = np.exp(-np.log(CANDIDATES))
    _focal, reliable, _error = curve_minimum(CANDIDATES, costs)
    assert not reliable
