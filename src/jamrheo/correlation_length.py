"""The correlation length ξ from the transverse velocity correlation along the flow, Olsson & Teitel's way.

P. Olsson and S. Teitel, Phys. Rev. Lett. 99, 178001 (2007): g(x) = <v_y(x0, y0) v_y(x0 + x, y0)>, the
correlation of the gradient component of the (peculiar) velocity between points separated along the flow, turns
negative and has a minimum at x = ξ; they *define* the correlation length by the position of that minimum
(the eddy size: particles a distance ξ apart along the flow move in opposite gradient directions) and scale it
as ξ ~ |φ − φ_J|^(−ν). In jamrheo's axes (flow y, gradient z, ``docs/conventions.md``) this is
C(Δy) = <c_z(r) c_z(r + Δy ŷ)>, accumulated by ``jamrheo.kernels.velocity_correlation`` in units of d (lengths)
and (d ζ/M)² (C); the normalised curve C/C(0) is dimensionless and ξ is in d.

Why the minimum and not an exponential fit: C is not a decaying exponential (it changes sign, and the anti-
correlated lobe is the physics), and the minimum is the definition whose exponent ν Olsson & Teitel report; a
fitted decay length would be another quantity with its own model dependence. Why C normalised by C(0) = <c_z²>:
the position of the minimum does not depend on the normalisation, but the normalised curves of blocks (or runs)
with different temperatures can be averaged and compared with each other and with the paper's figure.

In a periodic box C(Δy) = C(Ly − Δy), so C is stationary at Ly/2 whatever the physics: a minimum that is not
reached before Ly/2 says ξ ≥ Ly/2 (the box is too short), and is reported as such (``at_box_limit``), never as
a measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def correlation_bins(box_y: float, bin_width: float) -> int:
    """Length of the ``sums``/``counts`` arrays of the kernel for pair bins covering |Δy| < Ly/2.

    One entry for the self terms (index 0) plus ceil((Ly/2) / ``bin_width``) pair bins; a ratio within 1e-9 of
    an integer counts as that integer (so w = Ly/(2 n) gives exactly n pair bins, not n + 1).
    """
    if not (box_y > 0 and bin_width > 0):
        raise ValueError(f"box_y and bin_width must be positive, got {box_y}, {bin_width}")
    ratio = 0.5 * box_y / bin_width
    nearest = round(ratio)
    n_pair_bins = nearest if abs(ratio - nearest) <= 1e-9 * max(1.0, ratio) else math.ceil(ratio)
    return int(n_pair_bins) + 1


def correlation_curve(sums: ArrayLike, counts: ArrayLike, bin_width: float) -> tuple[FloatArray, FloatArray]:
    """Separations and the normalised correlation C(Δy)/C(0) from the kernel's accumulated ``sums`` and ``counts``.

    Layout (``kernels.velocity_correlation.accumulate_transverse_correlation``): index 0 holds the self terms,
    C(0) = <c_z²> at separation exactly 0; index b + 1 the pairs with b w <= |Δy| < (b + 1) w, placed at the
    bin centre (b + ½) w, w = ``bin_width`` (in d). The centre is where the mean separation of the pairs in a
    bin lies for a smooth density of pairs; for a lattice commensurate with the bins it is not (all its pairs
    sit on the lower edge, half a bin below: the resolution that ``correlation_length``'s error floor stands
    for). Empty pair bins give NaN. Returns ``(separations, curve)``, ``curve[0] == 1``.
    """
    sums_array = np.asarray(sums, dtype=np.float64)
    counts_array = np.asarray(counts, dtype=np.float64)
    if sums_array.ndim != 1 or sums_array.shape != counts_array.shape or sums_array.size < 2:
        raise ValueError("sums and counts must be 1D arrays of the same length >= 2 (self bin + pair bins)")
    if not bin_width > 0:
        raise ValueError(f"bin_width must be positive, got {bin_width}")
    if not (counts_array[0] > 0 and sums_array[0] > 0):
        raise ValueError("no self terms (counts[0] == 0) or C(0) = <c_z^2> == 0: nothing to normalise by")
    separations = np.empty(sums_array.size)
    separations[0] = 0.0
    separations[1:] = (np.arange(sums_array.size - 1) + 0.5) * bin_width
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts_array > 0, sums_array / np.where(counts_array > 0, counts_array, 1.0), np.nan)
    return separations, mean / mean[0]


#: Resamples of the bootstrap over blocks in ``correlation_length``.
BOOTSTRAP_RESAMPLES = 200


@dataclass(frozen=True)
class CorrelationLength:
    """ξ from the minimum of the block-averaged normalised correlation curve.

    Attributes:
        xi: position of the minimum (d). With ``at_box_limit`` it is the end of the measured range (Ly/2 for
            bins sized by ``correlation_bins``) and only a lower bound: ξ >= that.
        xi_err: standard error of xi: the larger of the scatter of the blocks' own minimum positions,
            std(ddof=1)/sqrt(n_blocks), and the bootstrap over blocks, and at least half a bin width (the
            resolution of the binning).
        minimum_value: the value of C/C(0) at the minimum (of the parabola's vertex; the last bin's value at the
            box limit).
        at_box_limit: the curve has no interior minimum before Ly/2 (the minimum is in the last bin(s)).
        n_blocks: number of blocks averaged.
    """

    xi: float
    xi_err: float
    minimum_value: float
    at_box_limit: bool
    n_blocks: int


def _minimum(curve: FloatArray, separations: FloatArray, bin_width: float, edge_bins: int) -> tuple[float, float,
                                                                                                   bool]:
    """(position, value, at_box_limit) of the minimum of one curve sampled at equally spaced ``separations``.

    The lowest bin and its two neighbours define a parabola whose vertex is the sub-bin estimate: it removes the
    bias of reading the minimum off a bin centre (up to ±w/2) for a smooth minimum, needs no model of the curve
    away from the minimum, and stays within ±w/2 of the lowest bin (the lowest of three points). A minimum in
    the first pair bin has no left neighbour on the pair curve (the self term at 0 is not one) and is reported
    at that bin's centre (the first *filled* pair bin, after any leading empty ones).
    """
    n = curve.size
    lowest = int(np.argmin(curve))
    end = float(separations[-1] + 0.5 * bin_width)
    if lowest >= n - edge_bins:
        return end, float(curve[-1]), True
    if lowest == 0:
        return float(separations[0]), float(curve[0]), False
    left, middle, right = curve[lowest - 1], curve[lowest], curve[lowest + 1]
    curvature = left - 2.0 * middle + right
    if curvature <= 0.0:  # three equal values: the minimum is flat, keep the bin centre
        return float(separations[lowest]), float(middle), False
    shift = 0.5 * (left - right) / curvature
    position = float(separations[lowest] + shift * bin_width)
    value = float(middle - 0.125 * (left - right) ** 2 / curvature)
    return position, value, False


def correlation_length(curves_per_block: ArrayLike, separations: ArrayLike, *, edge_bins: int = 1
                       ) -> CorrelationLength:
    """ξ, its error and whether the box limits it, from normalised curves of independent blocks.

    ``curves_per_block`` (n_blocks, n_bins): C/C(0) of each block (``correlation_curve`` of the sums accumulated
    over that block), on the ``separations`` of ``correlation_curve`` (the self bin at 0 may be included; only the
    pair bins, separations > 0, are searched). Leading empty pair bins (NaN: in a dense packing no two particles
    of a thin tube are closer than about a diameter along y) are skipped. The blocks must be long enough to be
    independent (several correlation times of the velocity field apart), as for any block error.

    - ``xi``: the minimum of the block-averaged curve (equal weights: the blocks are equally long), located by the
      parabola through the lowest bin and its neighbours (``_minimum``). Averaging first and locating the minimum
      once is the estimator with the least noise: the minimum of a noisy curve is biased towards the noise's
      lowest excursions, and less so the less noise.
    - ``xi_err``: the larger of std(ddof=1) / sqrt(n_blocks) of the blocks' own minimum positions (the same
      estimator on each block; a block whose minimum is at the box limit enters at the end of the range) and the
      standard deviation of ``xi`` over BOOTSTRAP_RESAMPLES resamples of the blocks, and at least half a bin
      width: with separations known only to the bin, the position is not resolved better than ±w/2 however many
      blocks (a lattice commensurate with the bins is off by exactly w/2, see ``correlation_curve``). While the
      minimum of a single block is located by its lowest three bins (noise small against the curvature of C
      over a bin, or the whole curve moving from block to block) the block scatter is the standard error of
      ``xi``; when independent noise in each bin makes the blocks' minima wander over many bins (a flat, noisy
      minimum) it underestimates, the more the more blocks (the minimum of a noisy flat curve scatters like the
      noise's square root, not linearly: measured 0.59, 0.50, 0.35 of the true scatter with 4, 16, 64 blocks),
      and the bootstrap, which repeats the estimator on the averaged curve, does not
      (``tests/test_velocity_correlation.py``). With little independent noise the floor usually dominates and
      is conservative: on a smooth, well averaged curve the three-point vertex is far better than w/2 (5e-4 of
      a bin on a noiseless cosine in the tests).
    - ``at_box_limit``: the lowest bin is among the last ``edge_bins`` pair bins (default: the last one, the
      curve still falling where the range ends). C(Δy) = C(Ly − Δy), so the curve is flat at Ly/2 by symmetry:
      a minimum there is no interior minimum and ``xi`` is then only a lower bound (the end of the range, Ly/2
      for bins sized by ``correlation_bins``), ``minimum_value`` the last bin's value.

    Raises ``ValueError`` for fewer than 2 blocks (no scatter), unequally spaced pair bins, an empty bin after
    the first filled one, or fewer than 3 filled pair bins.
    """
    curves = np.asarray(curves_per_block, dtype=np.float64)
    separations_array = np.asarray(separations, dtype=np.float64)
    if curves.ndim != 2 or separations_array.ndim != 1 or curves.shape[1] != separations_array.size:
        raise ValueError("curves_per_block must be (n_blocks, n_bins) on separations of length n_bins")
    n_blocks = curves.shape[0]
    if n_blocks < 2:
        raise ValueError("at least 2 independent blocks are needed for an error of xi")
    if edge_bins < 1:
        raise ValueError(f"edge_bins must be >= 1, got {edge_bins}")
    pair = separations_array > 0
    pair_separations = separations_array[pair]
    pair_curves = curves[:, pair]
    if pair_separations.size < 3:
        raise ValueError("need at least 3 pair bins")
    steps = np.diff(pair_separations)
    bin_width = float(steps[0])
    if not (bin_width > 0 and np.allclose(steps, bin_width, rtol=1e-9, atol=0.0)):
        raise ValueError("the pair separations must be equally spaced and increasing")

    # leading empty bins (no pair that close along y within the tube: excluded volume) are left out; an empty bin
    # after the first filled one is refused (bins too fine for the data)
    finite = np.all(np.isfinite(pair_curves), axis=0)
    if not finite.any():
        raise ValueError("every pair bin is empty in some block")
    first = int(np.argmax(finite))
    if not finite[first:].all():
        raise ValueError("an empty (non-finite) pair bin after the first filled one: bins too fine for the data?")
    if pair_separations.size - first < 3:
        raise ValueError("need at least 3 filled pair bins")
    pair_separations = pair_separations[first:]
    pair_curves = pair_curves[:, first:]

    mean_curve = pair_curves.mean(axis=0)
    xi, minimum_value, at_box_limit = _minimum(mean_curve, pair_separations, bin_width, edge_bins)
    block_positions = np.array(
        [_minimum(curve, pair_separations, bin_width, edge_bins)[0] for curve in pair_curves]
    )
    scatter_error = float(np.std(block_positions, ddof=1) / math.sqrt(n_blocks))
    # the bootstrap over blocks repeats the estimator itself (average the resampled blocks, locate the minimum once),
    # so it also covers the flat, noisy minimum where the blocks' own minima understate the error; seeded, so
    # that the error is a deterministic function of the data
    rng = np.random.default_rng(0)
    resampled = [
        _minimum(pair_curves[rng.integers(0, n_blocks, n_blocks)].mean(axis=0), pair_separations, bin_width,
                 edge_bins)[0]
        for _ in range(BOOTSTRAP_RESAMPLES)
    ]
    bootstrap_error = float(np.std(resampled, ddof=1))
    return CorrelationLength(
        xi=xi,
        xi_err=max(scatter_error, bootstrap_error, 0.5 * bin_width),
        minimum_value=minimum_value,
        at_box_limit=at_box_limit,
        n_blocks=n_blocks,
    )
