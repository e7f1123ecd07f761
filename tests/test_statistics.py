"""Blocking analysis against series whose standard error of the mean is known exactly."""

import numpy as np
import pytest

from jamrheo import blocking_estimate


def ar1_series(n, rho, seed):
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(n) * np.sqrt(1.0 - rho**2)
    series = np.empty(n)
    series[0] = rng.standard_normal()
    for t in range(1, n):
        series[t] = rho * series[t - 1] + noise[t]
    return series


@pytest.mark.parametrize("rho", [0.0, 0.9, 0.99])
def test_blocking_recovers_the_error_of_correlated_data(rho):
    n = 2**17
    exact = np.sqrt((1.0 + rho) / (1.0 - rho) / n)  # AR(1) with unit variance, large-n limit
    estimates = [blocking_estimate(ar1_series(n, rho, seed)) for seed in range(8)]
    assert all(estimate.converged for estimate in estimates)
    errors = np.array([estimate.error for estimate in estimates])
    # the blocking error itself scatters by ~ 1/sqrt(2 n_blocks) ~ 10-20 %; its mean over 8 series is tighter
    assert np.mean(errors) == pytest.approx(exact, rel=0.15)
    # and the true means scatter as the error says (chi^2 with 8 degrees of freedom, generous bound)
    z = np.array([estimate.mean for estimate in estimates]) / exact
    assert np.mean(z**2) < 3.0


def test_naive_error_would_be_too_small():
    series = ar1_series(2**15, 0.95, seed=1)
    naive = np.std(series, ddof=1) / np.sqrt(series.size)
    assert blocking_estimate(series).error > 3.0 * naive


@pytest.mark.parametrize("bad", [[1.0], [[1.0, 2.0]], [1.0, np.nan, 2.0]])
def test_bad_series_is_rejected(bad):
    with pytest.raises(ValueError, match="series"):
        blocking_estimate(bad)
