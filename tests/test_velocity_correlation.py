"""Transverse velocity correlation C(Δy) = <c_z(r) c_z(r + Δy ŷ)> and the correlation length ξ (Olsson & Teitel).

The kernel against an image-enumeration reference under Lees–Edwards boundaries, exact lattice fields, uncorrelated
noise, and the block error of ξ on synthetic curves.
"""

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from jamrheo.correlation_length import correlation_bins, correlation_curve, correlation_length
from jamrheo.kernels.velocity_correlation import accumulate_transverse_correlation


def reference_correlation(positions, velocities, box, offset, slab, bin_width, n_bins):
    """Plain-numpy O(N²) sums and counts by enumerating the periodic images (no minimum-image formula).

    For every pair i < j, every image j + (nx Lx, ny Ly + nz offset, nz Lz) is tried; with slab < Lx/2, Lz/2 and
    the |dy| < Ly/2 window at most one image of a pair lies in the tube (asserted). Index 0: self terms.
    """
    n = positions.shape[0]
    i, j = np.triu_indices(n, 1)
    separation = positions[i] - positions[j]
    cz = velocities[:, 2]
    product = cz[i] * cz[j]
    sums = np.zeros(n_bins)
    counts = np.zeros(n_bins)
    sums[0] = np.sum(cz * cz)
    counts[0] = n
    hits = np.zeros(i.size, dtype=np.int64)
    for nx, ny, nz in itertools.product((-1, 0, 1), (-2, -1, 0, 1, 2), (-1, 0, 1)):
        dx = separation[:, 0] - nx * box[0]
        dy = separation[:, 1] - ny * box[1] - nz * offset
        dz = separation[:, 2] - nz * box[2]
        inside = (np.abs(dx) < slab) & (np.abs(dz) < slab) & (np.abs(dy) < 0.5 * box[1])
        hits += inside
        bins = np.floor(np.abs(dy[inside]) / bin_width).astype(np.int64)
        keep = bins < n_bins - 1
        np.add.at(sums, bins[keep] + 1, product[inside][keep])
        np.add.at(counts, bins[keep] + 1, 1.0)
    assert hits.max() <= 1, "a pair has two images in the tube: the reference's assumption fails"
    return sums, counts


def random_sheared_state(rng, n, box, face_fraction=0.3):
    positions = (rng.random((n, 3)) - 0.5) * box
    # put some particles right at the z faces so that many pairs straddle the sheared boundary
    on_face = rng.random(n) < face_fraction
    positions[on_face, 2] = np.where(rng.random(on_face.sum()) < 0.5, -0.5, 0.5 - 1e-9) * box[2]
    velocities = rng.standard_normal((n, 3))
    return positions, velocities


def kernel(positions, velocities, box, offset, slab, bin_width, n_bins):
    sums = np.zeros(n_bins)
    counts = np.zeros(n_bins)
    accumulate_transverse_correlation(positions, velocities, np.asarray(box, dtype=np.float64), offset, slab,
                                      bin_width, sums, counts)
    return sums, counts


# (a) -----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("offset_fraction", [0.0, 0.137, -0.5, 0.5 - 1e-12, 0.41])
def test_kernel_equals_image_enumeration_under_lees_edwards(offset_fraction):
    rng = np.random.default_rng(20071029)
    box = np.array([4.3, 9.0, 5.1])
    offset = offset_fraction * box[1]
    slab, bin_width = 1.1, 0.3
    n_bins = correlation_bins(box[1], bin_width)
    assert n_bins == 16  # 15 pair bins cover [0, 4.5)
    for _ in range(3):
        positions, velocities = random_sheared_state(rng, 400, box)
        sums, counts = kernel(positions, velocities, box, offset, slab, bin_width, n_bins)
        ref_sums, ref_counts = reference_correlation(positions, velocities, box, offset, slab, bin_width, n_bins)
        np.testing.assert_array_equal(counts, ref_counts)
        # measured: counts identical, sums within 7.5e-16 of the largest, >= 18982 pairs per configuration
        np.testing.assert_allclose(sums, ref_sums, rtol=0, atol=1e-12 * np.abs(ref_sums).max())
        assert counts[1:].sum() > 10000
        if offset != 0.0:  # the pairs across the z faces are binned by their sheared image
            assert not np.array_equal(counts, kernel(positions, velocities, box, 0.0, slab, bin_width, n_bins)[1])
        # particles moved to one of their periodic images (x, y + offset, z + Lz ...) are the same configuration
        moved = positions.copy()
        image = rng.integers(-1, 2, size=(positions.shape[0], 3))
        moved += image * box + np.outer(image[:, 2] * offset, [0.0, 1.0, 0.0])
        moved_sums, moved_counts = kernel(moved, velocities, box, offset, slab, bin_width, n_bins)
        np.testing.assert_array_equal(moved_counts, counts)
        np.testing.assert_allclose(moved_sums, sums, rtol=0, atol=1e-12 * np.abs(ref_sums).max())


def test_pairs_across_the_sheared_face_are_measured_to_the_shifted_image():
    # i near the top, j near the bottom, same x and y: their image distance is dz = -0.2, dy = -offset
    box = np.array([4.0, 10.0, 6.0])
    offset, slab, bin_width = 2.3, 0.5, 0.5
    positions = np.array([[0.0, 1.0, 2.9], [0.0, 1.0, -2.9]])
    velocities = np.array([[0.0, 0.0, 1.5], [0.0, 0.0, -2.0]])
    n_bins = correlation_bins(box[1], bin_width)
    sums, counts = kernel(positions, velocities, box, offset, slab, bin_width, n_bins)
    expected_bin = 1 + math.floor(offset / bin_width)  # pair bin 4, [2.0, 2.5)
    assert counts[0] == 2 and sums[0] == pytest.approx(1.5**2 + 2.0**2)
    assert counts[expected_bin] == 1 and sums[expected_bin] == pytest.approx(-3.0)
    assert counts[1:].sum() == 1  # not in pair bin 0, where the unsheared image (dy = 0) would have put it
    # the same pair with the offset wrapped by Ly is the same pair (offset is only defined modulo Ly)
    wrapped = kernel(positions, velocities, box, offset - box[1], slab, bin_width, n_bins)
    np.testing.assert_array_equal(wrapped[1], counts)


def test_calls_accumulate_and_2d_needs_no_x_box():
    rng = np.random.default_rng(5)
    box = np.array([1.0, 12.0, 7.0])
    positions, velocities = random_sheared_state(rng, 300, box)
    positions[:, 0] = 0.0  # 2D: every x is 0, the x condition always holds
    n_bins = correlation_bins(box[1], 0.5)
    once = kernel(positions, velocities, box, 3.1, 0.8, 0.5, n_bins)
    sums, counts = once[0].copy(), once[1].copy()
    accumulate_transverse_correlation(positions, velocities, box, 3.1, 0.8, 0.5, sums, counts)
    np.testing.assert_allclose(sums, 2 * once[0], rtol=1e-14)
    np.testing.assert_array_equal(counts, 2 * once[1])
    flat = kernel(positions, velocities, np.array([0.0, 12.0, 7.0]), 3.1, 0.8, 0.5, n_bins)  # Lx = 0: no x wrap
    np.testing.assert_array_equal(flat[1], once[1])
    np.testing.assert_array_equal(flat[0], once[0])
    reference = reference_correlation(positions, velocities, box, 3.1, 0.8, 0.5, n_bins)
    np.testing.assert_array_equal(once[1], reference[1])


# (b) -----------------------------------------------------------------------------------------------------------


def lattice_field(wavelength, amplitude=0.3, phase=0.0, shape=(4, 36, 6)):
    """A simple cubic lattice of spacing 1 (d) with c_z = A cos(2π (y − phase) / λ).

    Coordinates are half-integers, so every separation is an exact integer in floating point: pair bin k of width
    1 holds exactly the pairs at |Δy| = k, its lower edge (no rounding across a bin edge).
    """
    nx, ny, nz = shape
    box = np.array(shape, dtype=np.float64)
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), axis=-1)
    positions = grid.reshape(-1, 3) + 0.5 - 0.5 * box
    velocities = np.zeros_like(positions)
    velocities[:, 2] = amplitude * np.cos(2 * np.pi * (positions[:, 1] - phase) / wavelength)
    return positions, velocities, box


def lattice_curves(wavelength, blocks=((0.3, 0.0), (1.2, 0.37), (0.05, -4.0))):
    """Normalised curves of a few blocks with different amplitudes and phases (the normalised C is the same)."""
    curves = []
    for amplitude, phase in blocks:
        positions, velocities, box = lattice_field(wavelength, amplitude, phase)
        # slab 0.5 keeps only the particles of the same (x, z) column; offset 7 moves no column pair
        sums, counts = kernel(positions, velocities, box, 7.0, 0.5, 1.0, correlation_bins(box[1], 1.0))
        separations, curve = correlation_curve(sums, counts, 1.0)
        curves.append(curve)
    return separations, np.array(curves), box


def test_cosine_over_the_box_has_its_minimum_at_the_box_limit():
    separations, curves, box = lattice_curves(wavelength=36.0)
    q = 2 * np.pi / box[1]
    assert separations.size == 19 and separations[1] == 0.5 and separations[-1] == 17.5
    # pair bin 0 is empty (no two column mates closer than 1); pair bin k holds |Δy| = k exactly: each pair gives
    # A²/2 [cos(qk) + cos(q(y_i + y_j))] and the second term sums to 0 over the 36 sites, as does cos(2qy) in C(0)
    assert np.isnan(curves[:, 1]).all()
    k = np.arange(1, 18)
    np.testing.assert_allclose(curves[:, 2:], np.broadcast_to(np.cos(q * k), (3, 17)), rtol=0, atol=1e-12)
    # against the bin centre (k + ½) the binned curve is off by at most q w/2 (|d cos(qr)/dr| <= q, w = 1)
    deviation = np.abs(curves[:, 2:] - np.cos(q * separations[2:])).max()
    assert deviation <= q * 0.5
    assert deviation > 0.99 * q * 0.5  # and nearly attained where the slope is largest (0.08716 of 0.08727)
    result = correlation_length(curves, separations)
    assert result.at_box_limit
    assert result.xi == 18.0 == box[1] / 2  # only a lower bound: xi >= Ly/2
    assert result.minimum_value == pytest.approx(np.cos(q * 17), abs=1e-12)


def test_cosine_of_a_third_of_the_box_has_an_interior_minimum_at_half_its_wavelength():
    wavelength = 12.0
    separations, curves, _ = lattice_curves(wavelength)
    result = correlation_length(curves, separations)
    assert not result.at_box_limit
    # the lowest bin is k = 6 (|Δy| = λ/2) with equal neighbours, so the parabola puts the minimum at that bin's
    # centre, 6.5: the lattice pairs sit on the lower bin edge, a bias of exactly w/2 = 0.5, the resolution the
    # error floor stands for
    assert abs(result.xi - wavelength / 2) <= 0.5 + 1e-12
    assert result.xi == pytest.approx(6.5, abs=1e-12)
    assert result.minimum_value == pytest.approx(-1.0, abs=1e-12)
    assert result.xi_err == 0.5  # identical normalised curves: no scatter, the floor
    assert result.n_blocks == 3


def test_parabola_locates_a_smooth_minimum_between_bin_centres():
    # a smooth curve sampled at bin centres (what a disordered packing gives), its minimum off-centre at 4.07
    bin_width, xi_true = 0.25, 4.07
    separations = np.concatenate([[0.0], (np.arange(40) + 0.5) * bin_width])
    curve = np.cos(np.pi * separations / xi_true)
    result = correlation_length(np.array([curve, curve]), separations)
    assert abs(result.xi - xi_true) < 0.01 * bin_width  # measured 5.5e-4 bins; the bin centre is 0.22 bins off
    assert result.minimum_value == pytest.approx(-1.0, abs=1e-4)  # measured -0.999992


# (c) -----------------------------------------------------------------------------------------------------------


def test_uncorrelated_velocities_give_no_correlation_within_the_standard_error():
    # c_z iid with zero mean and variance σ² = 1. In a bin with M pairs the products c_i c_j have mean 0 and
    # variance σ⁴, and any two different pairs are uncorrelated (E[c_i² c_j c_k] = 0 for j != k), so the bin
    # mean has standard error σ²/√M and z = C √M is ~N(0, 1), independently in every bin.
    rng = np.random.default_rng(178001)
    box = np.array([6.0, 24.0, 6.0])
    slab, bin_width = 1.0, 0.5
    n_bins = correlation_bins(box[1], bin_width)
    sums = np.zeros(n_bins)
    counts = np.zeros(n_bins)
    for _ in range(4):
        positions, _ = random_sheared_state(rng, 1500, box, face_fraction=0.0)
        velocities = rng.standard_normal(positions.shape)
        accumulate_transverse_correlation(positions, velocities, box, 5.5, slab, bin_width, sums, counts)
    mean = sums[1:] / counts[1:]
    z = mean * np.sqrt(counts[1:])
    assert counts[1:].min() > 15000  # measured 20659 to 21082 pairs per bin
    # C(0) = σ² within 4 standard errors of a mean of c² (Var c² = 2σ⁴): measured 1.0154, 0.84 of one
    assert sums[0] / counts[0] == pytest.approx(1.0, abs=4 * math.sqrt(2 / counts[0]))
    assert np.abs(z).max() < 4.0  # 24 bins: P(max |z| > 4) = 0.15%; measured 2.28
    dof = z.size
    # mean z² is chi²/dof with 24 dof: inside its 0.1% and 99.9% quantiles (0.34, 2.13); measured 1.13
    assert stats.chi2.ppf(0.001, dof) / dof < np.mean(z**2) < stats.chi2.ppf(0.999, dof) / dof
    separations, curve = correlation_curve(sums, counts, bin_width)
    np.testing.assert_allclose(curve[1:] * sums[0] / counts[0], mean, rtol=1e-12)  # C / C(0)
    np.testing.assert_allclose(separations[1:], (np.arange(24) + 0.5) * bin_width)


# (d) -----------------------------------------------------------------------------------------------------------


def shallow_minimum(separation, xi):
    """(1 − 2r/ξ) exp(−2r/ξ): 1 at 0, negative lobe with its minimum −e⁻² at r = ξ, back to 0 (the shape of g)."""
    return (1 - 2 * separation / xi) * np.exp(-2 * separation / xi)


def synthetic_xi(rng, repetitions, n_blocks, bin_width, shape_scatter, noise):
    """ξ and its reported error over repetitions of n_blocks synthetic block curves (range 10 d, true ξ 4 d)."""
    separations = np.concatenate([[0.0], (np.arange(round(10.0 / bin_width)) + 0.5) * bin_width])
    xi = np.empty(repetitions)
    error = np.empty(repetitions)
    for r in range(repetitions):
        block_xi = 4.0 + shape_scatter * rng.standard_normal((n_blocks, 1))
        curves = shallow_minimum(separations, block_xi) + noise * rng.standard_normal((n_blocks, separations.size))
        curves[:, 0] = 1.0
        result = correlation_length(curves, separations)
        assert not result.at_box_limit
        xi[r], error[r] = result.xi, result.xi_err
    return xi, error


def test_block_error_of_xi_matches_its_scatter_when_the_curve_moves_from_block_to_block():
    # the realistic case: the whole curve, and with it its minimum, fluctuates between blocks (here ξ of a block
    # scatters by 0.8 d), on top of small independent noise in each bin. 300 repetitions of 16 blocks, seed fixed.
    xi, error = synthetic_xi(np.random.default_rng(7), 300, 16, 0.1, shape_scatter=0.8, noise=0.001)
    actual = xi.std(ddof=1)
    reported = np.median(error)
    assert reported > 2 * 0.05  # the scatter term, not the floor w/2 = 0.05, is what is tested
    assert 0.5 < reported / actual < 2.0  # measured: reported 0.206, actual 0.206, ratio 1.00
    assert abs(xi.mean() - 4.0) < 3 * actual / math.sqrt(xi.size)  # measured 4.020 (3 se: 0.036)


def test_error_of_xi_matches_its_scatter_for_a_flat_minimum_in_bin_noise():
    # with independent noise in every bin (σ = 0.01 of C(0) against a minimum of depth 0.135 and curvature
    # 0.034 / d²) each block's minimum wanders over many bins and std/√n_blocks alone comes out at about half the
    # true scatter of ξ with 16 blocks; the bootstrap over blocks, which the error also takes, does not.
    xi, error = synthetic_xi(np.random.default_rng(11), 300, 16, 0.1, shape_scatter=0.0, noise=0.01)
    ratio = np.median(error) / xi.std(ddof=1)
    assert 0.7 < ratio < 1.5  # measured 0.98 (reported 0.194, actual 0.198)


# refusals ------------------------------------------------------------------------------------------------------


def test_refusals():
    separations = np.concatenate([[0.0], (np.arange(10) + 0.5) * 0.5])
    curve = np.cos(separations)
    with pytest.raises(ValueError, match="at least 2"):
        correlation_length(curve[None, :], separations)
    holey = np.array([curve, curve])
    holey[:, 5] = np.nan
    with pytest.raises(ValueError, match="empty"):
        correlation_length(holey, separations)
    with pytest.raises(ValueError, match="equally spaced"):
        correlation_length(np.array([curve, curve]), separations**2)
    with pytest.raises(ValueError, match="self terms"):
        correlation_curve(np.zeros(5), np.zeros(5), 0.5)
    assert correlation_bins(10.0, 0.5) == 11 and correlation_bins(10.0, 0.3) == 18
