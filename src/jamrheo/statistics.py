"""Statistics of time series: blocking errors, autocorrelation times, stationarity, seed combination.

Seed combination: ``combine_seeds``. Stationarity: ``detect_stationarity`` (pymbar). Errors of series too short for a
blocking plateau: ``time_average`` falls back to the integrated autocorrelation time (emcee).

Blocking: H. Flyvbjerg and H. G. Petersen, J. Chem. Phys. 91, 461 (1989): pairwise block averaging,
with the standard error estimated at each level; the level is chosen by the criterion of
M. Wolff / Lee, Needs et al. (R. M. Lee, G. J. Conduit, N. Nemec, P. Lopez Rios, N. D. Drummond,
Phys. Rev. E 83, 066706 (2011)): the smallest block size B with B**3 > 2 n (SE_B / SE_1)**4.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class BlockingEstimate:
    """Mean of a correlated series and its standard error.

    Attributes:
        mean: sample mean.
        error: standard error of the mean at the chosen blocking level.
        block_size: samples per block at that level.
        n_blocks: blocks at that level.
        converged: False when no level met the criterion (the series is too short compared with its
            correlation time; ``error`` is then the largest estimate over levels with >= 4 blocks and is
            likely an underestimate).
    """

    mean: float
    error: float
    block_size: int
    n_blocks: int
    converged: bool


def blocking_levels(series: ArrayLike) -> list[tuple[int, int, float]]:
    """(block size, number of blocks, standard error) at each pairwise-blocking level."""
    data = np.asarray(series, dtype=np.float64)
    levels = []
    block_size = 1
    while data.size >= 2:
        error = float(np.std(data, ddof=1) / np.sqrt(data.size))
        levels.append((block_size, int(data.size), error))
        usable = data.size - data.size % 2
        data = 0.5 * (data[:usable:2] + data[1:usable:2])
        block_size *= 2
    return levels


def blocking_estimate(series: ArrayLike) -> BlockingEstimate:
    """Mean and blocking standard error of ``series`` (1-D, at least 2 finite samples)."""
    data = np.asarray(series, dtype=np.float64)
    if data.ndim != 1 or data.size < 2:
        raise ValueError(f"series: need a 1-D series of at least 2 samples (got shape {data.shape})")
    if not np.all(np.isfinite(data)):
        raise ValueError("series: contains NaN or inf")
    mean = float(np.mean(data))
    levels = blocking_levels(data)
    first_error = levels[0][2]
    if first_error == 0.0:
        return BlockingEstimate(mean, 0.0, 1, data.size, True)
    for block_size, n_blocks, error in levels:
        if block_size**3 > 2.0 * data.size * (error / first_error) ** 4 and n_blocks >= 4:
            return BlockingEstimate(mean, error, block_size, n_blocks, True)
    candidates = [level for level in levels if level[1] >= 4] or levels
    block_size, n_blocks, error = max(candidates, key=lambda level: level[2])
    return BlockingEstimate(mean, error, block_size, n_blocks, False)


#: Relative tolerance of the stationarity flag: the detected start of the stationary part may lie this
#: fraction of the production run (or STATIONARITY_TAUS integrated autocorrelation times, if more) past the
#: discarded transient before a point is flagged. Measured with pymbar on stationary AR(1) series (20 series of
#: 1000 coarse-grained samples each): for a series 100 correlation times long the detected start scattered up to
#: 10% into the series, for 1000 correlation times up to 3% (one outlier at 21%): the detector is noisy, and a
#: tolerance keeps stationary points from being flagged while a real drift (a transient of several correlation
#: times) still is.
STATIONARITY_FRACTION = 0.05
STATIONARITY_TAUS = 3.0
#: ... and the samples before the detected start must differ from those after it by this many standard errors.
STATIONARITY_SIGMAS = 3.0
#: Samples the series is block-averaged to before the stationarity detector (which is O(n^2) in them).
STATIONARITY_SAMPLES = 1000
# pymbar logs a banner about JAX and a caution on its import; neither concerns the use made of it here
logging.getLogger("pymbar").setLevel(logging.ERROR)

#: A set of seeds is flagged as inconsistent when their chi^2 about the mean has a p-value below this.
SEED_CONSISTENCY_P = 0.01


def integrated_autocorrelation_time(series: ArrayLike) -> float:
    """Integrated autocorrelation time tau (in samples; 1 for uncorrelated data) of a 1-D series.

    Uses ``emcee.autocorr.integrated_time`` (D. Foreman-Mackey et al.): the FFT autocorrelation summed with
    Sokal's automatic window (c = 5), a well-tested estimator that, unlike the blocking curve, returns a
    number even for a series only a few correlation times long. There it is an underestimate too; the
    caller marks such points. The length check of emcee is done by the caller (``tol=0`` here).
    """
    from emcee.autocorr import integrated_time

    data = np.asarray(series, dtype=np.float64)
    if np.ptp(data) == 0.0:
        return 1.0
    return float(max(1.0, integrated_time(data, c=5, tol=0, quiet=True)[0]))


#: A series counts as long enough for its error when it spans at least this many autocorrelation times
#: (emcee's own default reliability threshold, ``tol=50``) and the blocking curve reaches a plateau.
MIN_LENGTH_IN_TAUS = 50.0


@dataclass(frozen=True)
class TimeAverage:
    """Mean of a correlated series, its standard error, and whether that error can be trusted.

    Attributes:
        mean: sample mean.
        error: standard error of the mean, sigma sqrt(tau / n) (see ``time_average``).
        tau: integrated autocorrelation time in samples (1 for uncorrelated samples).
        n_samples: length of the series.
        blocking_error: the blocking estimate (Flyvbjerg–Petersen, Lee et al. level), for comparison.
        converged: the blocking curve reached a plateau and n >= MIN_LENGTH_IN_TAUS tau. When False the
            series is too short compared with its correlation time and ``error`` is likely an underestimate:
            the point is to be marked (``errors_unconverged`` in summary.json).
    """

    mean: float
    error: float
    tau: float
    n_samples: int
    blocking_error: float
    converged: bool


def time_average(series: ArrayLike) -> TimeAverage:
    """Mean and standard error of a correlated series (1-D, >= 2 finite samples).

    The error is sigma sqrt(tau / n) with tau from ``integrated_autocorrelation_time``; the blocking
    analysis serves as the convergence test. Why not the blocking error itself: measured on AR(1) series of
    100 correlation times (rho = 0.99, n = 20000, 40 series), both are unbiased on average but the blocking
    error scattered down to 0.40 of the exact one and the autocorrelation error only to 0.72; and without a
    plateau the largest blocking level is an underestimate of unknown size.
    """
    blocking = blocking_estimate(series)
    data = np.asarray(series, dtype=np.float64)
    tau = integrated_autocorrelation_time(data)
    error = float(np.std(data, ddof=1) * np.sqrt(tau / data.size))
    converged = blocking.converged and data.size >= MIN_LENGTH_IN_TAUS * tau
    return TimeAverage(blocking.mean, error, tau, data.size, blocking.error, converged)


def ratio_average(numerator: ArrayLike, denominator: ArrayLike) -> TimeAverage:
    """The ratio of the means of two correlated series sampled together, mean(a) / mean(b), with its error.

    The error is that of the mean of the linearised series (a_t - r b_t) / mean(b), r = mean(a) / mean(b) (the
    delta method applied sample by sample): its fluctuations carry the covariance of a and b at every lag, which
    the errors of the two means alone cannot. Estimated by ``time_average`` (so ``tau``, ``blocking_error`` and
    ``converged`` are those of the linearised series). Why it matters: the shear stress and P_zz are virial sums
    over the same contacts and fluctuate together (measured correlation 0.7-0.95 near phi_J), so propagating their
    two errors as independent overstates the error of mu = S / P_zz 2.4-14x (docs/analysis.md, mu(I)). Error NaN
    when mean(b) is not positive.
    """
    a = np.asarray(numerator, dtype=np.float64)
    b = np.asarray(denominator, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"series: numerator and denominator differ in shape ({a.shape}, {b.shape})")
    scale = float(np.mean(b))
    if not scale > 0.0:
        return TimeAverage(math.nan, math.nan, math.nan, a.size, math.nan, False)
    ratio = float(np.mean(a)) / scale
    linearised = time_average((a - ratio * b) / scale)
    return TimeAverage(ratio, linearised.error, linearised.tau, linearised.n_samples, linearised.blocking_error,
                       linearised.converged)


@dataclass(frozen=True)
class StationarityCheck:
    """Where a series (transient included) becomes stationary, against where the run started averaging.

    Attributes:
        start: first stationary sample detected (index into the full series).
        discarded: first sample that the run averaged over (end of the discarded transient).
        tolerance: how far past ``discarded`` ``start`` may lie before it counts.
        shift: for ``start`` beyond the tolerance, the difference of the means of the averaged samples before
            and after ``start`` in units of its standard error (0 otherwise).
        stationary: False when the averaged samples still contain a transient: ``start`` lies more than
            ``tolerance`` past ``discarded`` *and* the samples before ``start`` differ from the rest by more
            than STATIONARITY_SIGMAS standard errors.
    """

    start: int
    discarded: int
    tolerance: int
    shift: float
    stationary: bool


def _segment_error(std: float, tau: float, length: int) -> float:
    """Standard error of the mean of ``length`` consecutive samples of a series with std and tau."""
    return std * math.sqrt(min(1.0, tau / length))


def detect_stationarity(series: ArrayLike, discarded: int) -> StationarityCheck:
    """Detect the end of the transient of ``series`` (the whole run) and compare it with ``discarded``.

    Detector: ``pymbar.timeseries.detect_equilibration`` (J. D. Chodera, J. Chem. Theory Comput. 12, 1799
    (2016)): the start t0 that maximises the number of effectively independent samples (n - t0) / g(t0).
    Chosen over MSER because it is a maintained implementation, needs no batch size, and accounts for the
    correlation of the samples, so a slow drift is not mistaken for noise. The series is block-averaged to
    at most STATIONARITY_SAMPLES values first (the detector is quadratic in its length); the resolution of
    ``start`` is one block.

    On a stationary series only a few tens of correlation times long the detector is noisy (measured: on
    N = 200 sheared spheres, 40 correlation times of P_zz, it put t0 at 70% of the run), so a detected start
    past the transient counts only when it is also significant: the mean of the averaged samples before it
    differs from the mean after it by more than STATIONARITY_SIGMAS standard errors.
    """
    from pymbar.timeseries import detect_equilibration

    data = np.asarray(series, dtype=np.float64)
    if data.ndim != 1 or data.size < 8 or not 0 <= discarded <= data.size - 4:
        raise ValueError(f"series: need a 1-D series of >= 8 samples and 0 <= discarded <= length - 4 "
                         f"(got shape {data.shape}, discarded {discarded})")
    block = max(1, data.size // STATIONARITY_SAMPLES)
    blocks = data[: data.size - data.size % block].reshape(-1, block).mean(axis=1)
    start_block, _, _ = detect_equilibration(blocks)
    start = int(start_block) * block
    # the tolerance uses the correlation time of the part the detector calls stationary (a drift inflates the
    # correlation time of the whole); the significance uses the larger of the two, because a stationary part
    # of only a few correlation times underestimates its own tau, and with it the error of its mean
    stationary_part = data[min(start, data.size - 4):]
    tau = integrated_autocorrelation_time(stationary_part)
    tolerance = int(max(STATIONARITY_FRACTION * (data.size - discarded), STATIONARITY_TAUS * tau, block))
    shift = 0.0
    if start > discarded + tolerance:
        before = data[discarded:start]
        std = float(np.std(stationary_part, ddof=1))
        tau = max(tau, integrated_autocorrelation_time(data[discarded:]))
        error = math.hypot(_segment_error(std, tau, before.size), _segment_error(std, tau, stationary_part.size))
        shift = abs(float(before.mean() - stationary_part.mean())) / error if error > 0 else math.inf
    return StationarityCheck(start, discarded, tolerance, shift, not shift > STATIONARITY_SIGMAS)


def in_combined_sigmas(difference: float, *errors: float) -> float:
    """``difference`` / sqrt(sum of errors^2): a difference in units of its combined error.

    NaN when an error is unknown (not finite) or all are zero: a comparison that leaves out an unknown error
    (e.g. a systematic one that was not computed) would overstate the disagreement.
    """
    if not all(math.isfinite(error) for error in errors):
        return math.nan
    total = math.sqrt(sum(error * error for error in errors))
    return difference / total if total > 0 else math.nan


@dataclass(frozen=True)
class SeedCombination:
    """Several independent runs (seeds) of one state point combined.

    Attributes:
        mean: unweighted mean over seeds (weights 1/err^2 would favour the seeds whose errors came out small).
        error: standard error of the mean: the larger of the seed-to-seed scatter, std / sqrt(n), and the
            propagated within-run errors, sqrt(sum err^2) / n. The scatter alone, from a few seeds, is itself
            uncertain (one degree of freedom for two seeds) and can come out much too small by chance.
        scatter_error, within_error: the two estimates.
        n_seeds: runs combined.
        chi2, dof, p_value: chi^2 = sum ((x_i - m_w) / err_i)^2 about the 1/err^2-weighted mean m_w, with
            n - 1 degrees of freedom, and its upper-tail probability (about the unweighted mean the statistic
            is not chi^2(n - 1) when the errors differ: measured, errors (0.1, 1) flag 60% of consistent pairs at
            p < 0.01); NaN for one seed or a zero error.
        consistent: False when p_value < SEED_CONSISTENCY_P (the seeds disagree beyond their error bars:
            non-stationary runs, underestimated time-series errors, or different states, e.g. a jammed and a
            flowing one).
    """

    mean: float
    error: float
    scatter_error: float
    within_error: float
    n_seeds: int
    chi2: float
    dof: int
    p_value: float
    consistent: bool


@dataclass(frozen=True)
class WeightedMean:
    """Independent measurements of one quantity combined with weights 1/err^2.

    Attributes:
        mean: sum(w x) / sum(w), w = 1 / err^2.
        error: its standard error, sum(w)^(-1/2), right when the stated errors are.
        chi2, dof, p_value: chi^2 = sum ((x_i - mean) / err_i)^2 with n - 1 degrees of freedom and its upper-tail
            probability (``scipy.stats.chi2.sf``): small when the measurements scatter beyond their errors. For a
            single measurement chi2 = 0, dof = 0 and p_value NaN (nothing to test).
    """

    mean: float
    error: float
    chi2: float
    dof: int
    p_value: float


def weighable(values: ArrayLike, errors: ArrayLike) -> bool:
    """Whether measurements can enter a 1/err^2 weighting (``weighted_mean``, ``step_line``): every value finite,
    every error finite and > 0. A caller holding a run without a usable value (xi of a run with too few
    correlation blocks is NaN, run.py) asks this first and reports NaN rather than stop."""
    x = np.asarray(values, dtype=np.float64)
    sigma = np.asarray(errors, dtype=np.float64)
    return bool(np.all(np.isfinite(x)) and np.all(np.isfinite(sigma)) and np.all(sigma > 0))


def weighted_mean(values: ArrayLike, errors: ArrayLike) -> WeightedMean:
    """The 1/err^2-weighted mean of independent ``values`` with standard errors ``errors`` (positive), and the
    chi^2 test of their consistency; see ``WeightedMean``."""
    from scipy.stats import chi2 as chi2_distribution

    x = np.asarray(values, dtype=np.float64)
    sigma = np.asarray(errors, dtype=np.float64)
    if x.ndim != 1 or x.shape != sigma.shape or x.size < 1:
        raise ValueError(f"values, errors: need two 1-D arrays of one length >= 1 (got {x.shape}, {sigma.shape})")
    if not weighable(x, sigma):
        raise ValueError("values, errors: must be finite, errors > 0")
    weights = sigma**-2.0
    mean = float(np.sum(weights * x) / np.sum(weights))
    error = float(np.sum(weights) ** -0.5)
    if x.size == 1:  # no scatter to test (and no rounding of the mean to call chi^2)
        return WeightedMean(mean, float(sigma[0]), 0.0, 0, math.nan)
    chi2 = float(np.sum(((x - mean) / sigma) ** 2))
    return WeightedMean(mean, error, chi2, x.size - 1, float(chi2_distribution.sf(chi2, x.size - 1)))


@dataclass(frozen=True)
class StepLine:
    """A long-time mean measured at several time steps, fitted as O(dt) = intercept + slope dt.

    Explicit Euler is first order, so to leading order a step bias of a long-time mean is linear in dt; the
    intercept is the dt -> 0 extrapolation. The errors are the fit's covariance with the stated errors taken as
    absolute (not rescaled by chi^2), right when the stated errors are.

    Attributes:
        intercept, intercept_err: O at dt -> 0 (units of O).
        slope, slope_err: dO/dt (units of O per unit time).
        chi2, dof, p_value: chi^2 of the runs about the line, n - 2 degrees of freedom, and its upper-tail
            probability (``scipy.stats.chi2.sf``): small when the runs fit no straight line within their errors.
        reference_bias, reference_bias_err: slope reference_step / intercept, the relative bias of a run at
            ``reference_step`` (for an O with a positive intercept, positive: that step reads O high), with its
            error from the covariance to first order; meaningless where the intercept is near 0.
    """

    intercept: float
    intercept_err: float
    slope: float
    slope_err: float
    chi2: float
    dof: int
    p_value: float
    reference_bias: float
    reference_bias_err: float


def step_line(steps: ArrayLike, values: ArrayLike, errors: ArrayLike, reference_step: float) -> StepLine:
    """The weighted straight line in dt through runs of one state point at ``steps`` (time units) with means
    ``values`` and standard errors ``errors`` (positive); at least three runs at two or more steps. Weighted least
    squares by ``numpy.polyfit`` (weights 1/err, ``cov="unscaled"``: the covariance of absolute errors)."""
    from scipy.stats import chi2 as chi2_distribution

    dt = np.asarray(steps, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    sigma = np.asarray(errors, dtype=np.float64)
    if dt.ndim != 1 or x.shape != dt.shape or sigma.shape != dt.shape or dt.size < 3 or np.unique(dt).size < 2:
        raise ValueError(f"steps, values, errors: need three 1-D arrays of one length >= 3 with two or more distinct "
                         f"steps (got {dt.shape}, {x.shape}, {sigma.shape})")
    if not (weighable(x, sigma) and np.all(np.isfinite(dt)) and np.all(dt > 0)):
        raise ValueError("steps, values, errors: must be finite, steps > 0 and errors > 0")
    if not (math.isfinite(reference_step) and reference_step > 0):
        raise ValueError(f"reference_step: must be finite and > 0 (got {reference_step})")
    (slope, intercept), covariance = np.polyfit(dt, x, 1, w=1.0 / sigma, cov="unscaled")
    chi2 = float(np.sum(((x - intercept - slope * dt) / sigma) ** 2))
    dof = dt.size - 2
    # d(bias)/d(slope, intercept) for bias = slope reference_step / intercept (polyfit's order: slope first)
    gradient = np.array([reference_step / intercept, -slope * reference_step / intercept**2])
    return StepLine(float(intercept), float(math.sqrt(covariance[1, 1])), float(slope),
                    float(math.sqrt(covariance[0, 0])), chi2, dof, float(chi2_distribution.sf(chi2, dof)),
                    float(slope * reference_step / intercept), float(math.sqrt(gradient @ covariance @ gradient)))


def combine_seeds(means: ArrayLike, errors: ArrayLike) -> SeedCombination:
    """Combine the means and standard errors of independent runs of one state point."""
    values = np.asarray(means, dtype=np.float64)
    sigmas = np.asarray(errors, dtype=np.float64)
    if values.ndim != 1 or values.shape != sigmas.shape or values.size < 1:
        raise ValueError(f"means, errors: need two 1-D arrays of one length >= 1 (got {values.shape}, {sigmas.shape})")
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(sigmas)) and np.all(sigmas >= 0)):
        raise ValueError("means, errors: must be finite, errors >= 0")
    n = values.size
    mean = float(values.mean())
    within = float(np.sqrt(np.sum(sigmas**2)) / n)
    if n == 1:
        return SeedCombination(mean, within, math.nan, within, 1, math.nan, 0, math.nan, True)
    scatter = float(values.std(ddof=1) / math.sqrt(n))
    if np.all(sigmas > 0):
        weighted = weighted_mean(values, sigmas)
        chi2, p_value = weighted.chi2, weighted.p_value
    else:
        chi2, p_value = math.nan, math.nan
    consistent = not p_value < SEED_CONSISTENCY_P
    return SeedCombination(mean, max(scatter, within), scatter, within, n, chi2, n - 1, p_value, consistent)
