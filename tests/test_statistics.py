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


def test_autocorrelation_error_recovers_the_exact_error_and_flags_short_series():
    from jamrheo.statistics import time_average

    rho = 0.99
    n = 2**15  # ~160 correlation times (tau = (1 + rho) / (1 - rho) = 199 samples)
    exact = np.sqrt((1.0 + rho) / (1.0 - rho) / n)
    averages = [time_average(ar1_series(n, rho, seed)) for seed in range(8)]
    assert all(average.converged for average in averages)
    # emcee's tau scatters by ~ sqrt(2 M / n) ~ 15 % at this length (M ~ 5 tau window); the mean of 8 is tighter
    assert np.mean([average.error for average in averages]) == pytest.approx(exact, rel=0.15)
    assert np.mean([average.tau for average in averages]) == pytest.approx(199.0, rel=0.15)
    # a series only ~10 correlation times long: marked, and its error is not the largest blocking level
    short = time_average(ar1_series(2000, rho, seed=3))
    assert not short.converged
    assert short.error == pytest.approx(np.std(ar1_series(2000, rho, seed=3), ddof=1) * np.sqrt(short.tau / 2000))


def drifting_series(n, rho, seed, drift_length, amplitude):
    """AR(1) (unit variance) plus an exponential relaxation of the given amplitude and 1/e length."""
    return ar1_series(n, rho, seed) + amplitude * np.exp(-np.arange(n) / drift_length)


def test_stationarity_detector_finds_a_known_drift_and_passes_stationary_series():
    from jamrheo.statistics import detect_stationarity

    n, rho = 40_000, 0.95  # tau = 39 samples
    # relaxation over 3000 samples with amplitude 20 sigma: stationary (to < 1 sigma / 1000) from ~ 3000 ln 20000
    drift = drifting_series(n, rho, seed=1, drift_length=3000.0, amplitude=20.0)
    discarded_too_little = detect_stationarity(drift, discarded=1000)
    assert not discarded_too_little.stationary
    assert 6000 < discarded_too_little.start < 35_000
    assert detect_stationarity(drift, discarded=32_000).stationary
    # stationary series: never flagged, whatever the detector's noisy start says
    flags = [detect_stationarity(ar1_series(n, rho, seed), discarded=2000).stationary for seed in range(10)]
    assert all(flags)


def test_seeds_are_combined_with_the_larger_error_and_a_chi2_check():
    from jamrheo.statistics import combine_seeds

    rng = np.random.default_rng(5)
    agreeing = combine_seeds(1.0 + 0.01 * rng.standard_normal(6), np.full(6, 0.01))
    assert agreeing.n_seeds == 6 and agreeing.dof == 5 and agreeing.consistent
    assert agreeing.error == max(agreeing.scatter_error, agreeing.within_error)
    assert agreeing.within_error == pytest.approx(0.01 / np.sqrt(6))
    # two seeds 20 sigma apart (e.g. one jammed, one flowing): flagged, error from their scatter
    disagreeing = combine_seeds([1.0, 1.2], [0.01, 0.01])
    assert not disagreeing.consistent and disagreeing.p_value < 1e-10
    assert disagreeing.error == pytest.approx(0.1)
    single = combine_seeds([2.0], [0.1])
    assert single.n_seeds == 1 and single.error == 0.1 and single.consistent and np.isnan(single.chi2)
    with pytest.raises(ValueError, match="means, errors"):
        combine_seeds([1.0, np.nan], [0.1, 0.1])


def test_chi2_of_seeds_is_calibrated_on_consistent_seeds():
    from jamrheo.statistics import combine_seeds

    rng = np.random.default_rng(11)
    flagged = [not combine_seeds(rng.standard_normal(4), np.ones(4)).consistent for _ in range(2000)]
    # p < 0.01 by construction in 1% of consistent sets: 20 +- 4.5 of 2000
    assert 5 <= sum(flagged) <= 40


def test_chi2_of_seeds_is_calibrated_with_unequal_errors():
    from jamrheo.statistics import combine_seeds

    rng = np.random.default_rng(12)
    for sigmas in ([0.1, 1.0], [0.2, 1.0, 1.0, 1.0]):
        sigmas = np.array(sigmas)
        flagged = [not combine_seeds(rng.standard_normal(sigmas.size) * sigmas, sigmas).consistent
                   for _ in range(2000)]
        assert 5 <= sum(flagged) <= 40  # 1% of consistent sets: 20 +- 4.5


def test_the_error_of_a_ratio_of_correlated_series_is_what_repeated_runs_scatter():
    """mean(a) / mean(b) of two series that fluctuate together (as S and P_zz do): ratio_average's error matches
    the scatter of the ratio over independent series, and is far below the error of the two means propagated as
    if independent. Tolerance: 40 trials estimate the scatter to ~11% (1 sigma), the mean error to a few %."""
    from jamrheo.statistics import ratio_average, time_average

    ratio, relative, n = 0.2, 0.3, 20000
    estimates, errors, independent = [], [], []
    for seed in range(40):
        shared = ar1_series(n, 0.95, seed)  # the common fluctuation of the contact network
        own = ar1_series(n, 0.95, 1000 + seed)
        b = 1.0 + relative * shared
        a = ratio * (1.0 + relative * (0.95 * shared + np.sqrt(1.0 - 0.95**2) * own))
        average = ratio_average(a, b)
        estimates.append(average.mean)
        errors.append(average.error)
        mean_a, mean_b = time_average(a), time_average(b)
        independent.append(average.mean * np.hypot(mean_a.error / mean_a.mean, mean_b.error / mean_b.mean))
    scatter = np.std(estimates, ddof=1)
    assert np.mean(estimates) == pytest.approx(ratio, abs=3 * scatter / np.sqrt(40))
    assert np.mean(errors) == pytest.approx(scatter, rel=0.3)
    assert np.mean(independent) > 3.0 * np.mean(errors)  # sqrt(2 / (2 (1 - 0.95))) = 4.5x here


def test_a_ratio_over_a_series_without_a_positive_mean_has_no_error():
    from jamrheo.statistics import ratio_average

    assert np.isnan(ratio_average(np.ones(10), np.zeros(10)).error)
    with pytest.raises(ValueError, match="differ in shape"):
        ratio_average(np.ones(10), np.ones(9))


def test_the_weighted_mean_of_hand_worked_measurements():
    """0 +- 1 and 3 +- 2: weights 1 and 1/4, mean 0.75 / 1.25 = 0.6, error 1.25^-1/2, chi^2 = 0.6^2 + 1.2^2 = 1.8."""
    from scipy.stats import chi2

    from jamrheo.statistics import weighted_mean

    combined = weighted_mean([0.0, 3.0], [1.0, 2.0])
    assert combined.mean == pytest.approx(0.6, rel=1e-14)
    assert combined.error == pytest.approx(1.25**-0.5, rel=1e-14)
    assert combined.chi2 == pytest.approx(1.8, rel=1e-14) and combined.dof == 1
    assert combined.p_value == pytest.approx(chi2.sf(1.8, 1), rel=1e-12)
    single = weighted_mean([5.0], [0.5])
    assert (single.mean, single.error, single.chi2, single.dof) == (5.0, 0.5, 0.0, 0) and np.isnan(single.p_value)
    for values, errors in (([1.0, 2.0], [1.0, 0.0]), ([1.0, np.nan], [1.0, 1.0]), ([1.0], [1.0, 1.0]), ([], [])):
        with pytest.raises(ValueError, match=r"^values, errors: "):
            weighted_mean(values, errors)


def test_weighable_is_the_guard_of_the_weighted_mean_and_the_step_line():
    """What the scripts ask before weighting must be exactly what weighted_mean accepts: finite values, finite
    errors > 0 (a NaN xi, an infinite or zero error each fail it)."""
    from jamrheo.statistics import step_line, weighable, weighted_mean

    assert weighable([1.0, 2.0], [0.1, 0.2]) and weighable(np.array([3.0]), np.array([1e-3]))
    for values, errors in (([1.0, np.nan], [0.1, 0.1]), ([1.0, 2.0], [0.1, np.nan]), ([1.0, 2.0], [0.1, np.inf]),
                           ([np.inf, 2.0], [0.1, 0.1]), ([1.0, 2.0], [0.1, 0.0]), ([1.0, 2.0], [0.1, -0.1])):
        assert not weighable(values, errors)
        with pytest.raises(ValueError, match=r"^values, errors: must be finite"):
            weighted_mean(values, errors)
        with pytest.raises(ValueError, match=r"^steps, values, errors: must be finite"):
            step_line([1.0, 2.0, 3.0], [*values, 1.5], [*errors, 0.1], reference_step=3.0)


def test_the_weighted_mean_test_rejects_consistent_measurements_at_its_stated_rate():
    """Five Gaussian measurements of one value with unequal known errors, 4000 times: the error is the scatter of
    the mean and p < 0.05 comes up 5% of the time (binomial sd 0.34%, so 4 sd is 1.4%)."""
    from jamrheo.statistics import weighted_mean

    rng = np.random.default_rng(11)
    errors = np.array([0.1, 0.3, 0.5, 1.0, 2.0])
    draws = [weighted_mean(2.0 + errors * rng.standard_normal(5), errors) for _ in range(4000)]
    means = np.array([draw.mean for draw in draws])
    assert np.std(means, ddof=1) == pytest.approx(draws[0].error, rel=4 * 2**-0.5 / np.sqrt(4000))
    assert np.mean([draw.p_value < 0.05 for draw in draws]) == pytest.approx(0.05, abs=0.014)


def test_the_step_line_of_hand_worked_runs():
    """Runs on O = 2 + 0.5 dt at dt = 1, 2, 3 with unit errors: chi^2 = 0; var(slope) = 1 / sum (dt - 2)^2 = 1/2,
    var(intercept) = sum dt^2 / (n sum (dt - 2)^2) = 14/6; at reference step 1 the bias is 0.5 / 2 = 0.25, with
    d(bias) = (d slope) / 2 - 0.5 (d intercept) / 4 and cov(slope, intercept) = -mean(dt) var(slope) = -1."""
    from jamrheo.statistics import step_line

    line = step_line([1.0, 2.0, 3.0], [2.5, 3.0, 3.5], [1.0, 1.0, 1.0], reference_step=1.0)
    assert (line.intercept, line.slope) == pytest.approx((2.0, 0.5), rel=1e-12)
    assert line.slope_err == pytest.approx(0.5**0.5, rel=1e-12)
    assert line.intercept_err == pytest.approx((14 / 6) ** 0.5, rel=1e-12)
    assert line.chi2 == pytest.approx(0.0, abs=1e-20) and line.dof == 1 and line.p_value == pytest.approx(1.0)
    assert line.reference_bias == pytest.approx(0.25, rel=1e-12)
    bias_variance = 0.25 * 0.5 + (0.5 / 4) ** 2 * 14 / 6 - 2 * 0.5 * (0.5 / 4) * (-1.0)
    assert line.reference_bias_err == pytest.approx(bias_variance**0.5, rel=1e-12)
    bad_inputs = (([1.0, 1.0, 1.0], [1.0, 2.0, 3.0], [1.0, 1.0, 1.0]), ([1.0, 2.0], [1.0, 2.0], [1.0, 1.0]),
                  ([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [1.0, 0.0, 1.0]), ([1.0, 2.0, 3.0], [1.0, np.nan, 3.0], [1.0] * 3),
                  ([0.0, 2.0, 3.0], [1.0, 2.0, 3.0], [1.0] * 3), ([1.0, 2.0, np.inf], [1.0, 2.0, 3.0], [1.0] * 3))
    for steps, values, errors in bad_inputs:
        with pytest.raises(ValueError, match=r"^steps, values, errors: "):
            step_line(steps, values, errors, reference_step=1.0)
    with pytest.raises(ValueError, match=r"^reference_step: "):
        step_line([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [1.0] * 3, reference_step=0.0)


def test_the_step_line_errors_are_the_scatter_of_its_fits():
    """Six Gaussian runs with a 10% bias at the largest step (two seeds at each of three steps, unequal errors),
    4000 times: the stated errors of slope and bias are the fits' scatter (relative sd of an sd from 4000 draws,
    2^-1/2 / sqrt(4000), taken 4 times), the bias is unbiased to its error over 4000 draws (and 10^-3 for the
    second order of a ratio), and p < 0.05 comes up 5% of the time (binomial sd 0.34%; 4 sd 1.4%). The bias is a
    ratio, linear only to first order, so the errors are kept small (1-2% of O)."""
    from jamrheo.statistics import step_line

    rng = np.random.default_rng(12)
    steps = np.array([1.0, 1.0, 2.0, 2.0, 3.0, 3.0])
    errors = np.array([0.01, 0.02, 0.01, 0.015, 0.02, 0.01])
    truth = 1.0 + (0.1 / 3.0) * steps
    fits = [step_line(steps, truth + errors * rng.standard_normal(6), errors, reference_step=3.0) for _ in range(4000)]
    tolerance = 4 * 2**-0.5 / np.sqrt(4000)
    assert np.std([fit.slope for fit in fits], ddof=1) == pytest.approx(fits[0].slope_err, rel=tolerance)
    assert np.std([fit.intercept for fit in fits], ddof=1) == pytest.approx(fits[0].intercept_err, rel=tolerance)
    bias_errors = np.array([fit.reference_bias_err for fit in fits])
    assert np.std([fit.reference_bias for fit in fits], ddof=1) == pytest.approx(bias_errors.mean(), rel=tolerance)
    assert np.mean([fit.reference_bias for fit in fits]) == pytest.approx(
        0.1, abs=4 * bias_errors.mean() / np.sqrt(4000) + 1e-3)
    assert np.mean([fit.p_value < 0.05 for fit in fits]) == pytest.approx(0.05, abs=0.014)
