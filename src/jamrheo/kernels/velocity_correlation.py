"""Transverse velocity correlation along the flow direction, C(Δy) = <c_z(r) c_z(r + Δy ŷ)>.

This is Olsson & Teitel's g(x) (P. Olsson and S. Teitel, Phys. Rev. Lett. 99, 178001 (2007)) in jamrheo's axes:
their flow direction x is our y, their gradient direction y is our z, so the correlated component is the
gradient component c_z of the peculiar velocity and the separation runs along the flow. The correlation length
ξ is read off the position of the minimum of C (``jamrheo.correlation_length``).
"""

import numpy as np
from numba import njit

from jamrheo.kernels.geometry import minimum_image


@njit(cache=True, inline="always")
def _add_pair(positions, velocities, i, j, box, shear_offset, inverse_x, inverse_y, inverse_z, slab_half_width,
              inverse_bin, sums, counts):
    """Bin the pair (i, j) if it lies in the tube: |dx|, |dz| < slab_half_width and |dy| < Ly/2."""
    dx, dy, dz, _ = minimum_image(
        positions[i, 0] - positions[j, 0],
        positions[i, 1] - positions[j, 1],
        positions[i, 2] - positions[j, 2],
        box[0],
        box[1],
        box[2],
        shear_offset,
        inverse_x,
        inverse_y,
        inverse_z,
    )
    if abs(dz) >= slab_half_width or abs(dx) >= slab_half_width:
        return
    separation = abs(dy)
    if separation >= 0.5 * box[1]:
        return
    bin_index = int(np.floor(separation * inverse_bin))
    if bin_index < sums.shape[0] - 1:
        sums[bin_index + 1] += velocities[i, 2] * velocities[j, 2]
        counts[bin_index + 1] += 1.0


@njit(cache=True)
def accumulate_transverse_correlation(positions, velocities, box, shear_offset, slab_half_width, bin_width, sums,
                                      counts):
    """Add one configuration's pair products c_z,i c_z,j, binned in |Δy|, to ``sums`` and ``counts`` (in place).

    Units and convention (``docs/conventions.md``): lengths (positions, box, ``shear_offset``,
    ``slab_half_width``, ``bin_width``) in large diameters d, velocities in d per time unit (d ζ/M), so ``sums``
    is in (d ζ/M)² and ``counts`` is a number of terms. ``positions`` (N, 3) float64 in the box centred on the
    origin, ``box`` = (Lx, Ly, Lz); flow along y, gradient along z. ``velocities`` (N, 3) are the *peculiar*
    velocities c (``ShearSimulation.velocities``); only c_z (column 2) enters. ``shear_offset`` is the
    Lees–Edwards offset: the image at z + Lz is displaced by +offset along y. The separation of a pair is the
    Lees–Edwards minimum image (``geometry.minimum_image``), so a pair across the sheared z face is measured to
    the shifted image.

    Which pairs: every pair i < j with |dz| < ``slab_half_width`` and |dx| < ``slab_half_width`` (a square tube
    along y around each particle; in 2D all x are 0 and the x condition always holds; pass Lx = 0 or any
    positive Lx there, Lx <= 0 means no x wrap) and |dy| < Ly/2, the largest separation along y that is
    unambiguous in a periodic box (C(Δy) = C(Ly − Δy) by periodicity). ``slab_half_width`` must be below Lz/2
    and Lx/2, else one pair would have more than one image in the tube.

    Layout of ``sums`` and ``counts`` (length n_pair_bins + 1, float64; bin 0 handled explicitly):

    - index 0: the self terms i == j, so ``sums[0] / counts[0]`` = <c_z²> = C(0) exactly (``counts[0]`` += N).
      They are kept out of the pair bins because a particle with itself is a delta at Δy = 0, not the limit
      Δy -> 0 of the pair curve; mixing them with the closest pairs would bias the normalisation C(0).
    - index b + 1: the pairs with b = floor(|dy| / ``bin_width``), b = 0 … n_pair_bins − 1, i.e. the pair bin
      [b w, (b + 1) w), w = ``bin_width``. Size the arrays with n_pair_bins = ceil((Ly/2) / w) to cover
      |dy| < Ly/2; with fewer bins the larger separations are dropped. Choose w dividing Ly/2 so that the
      last bin is not a partial one (its centre would otherwise not be (b + ½) w).

    Each unordered pair is counted once (C is even in Δy). Calls accumulate: sum several snapshots into one
    pair of arrays, then normalise (``jamrheo.correlation_length.correlation_curve``).

    Cost: the particles are sorted by z (O(N log N)) and each one is compared only with those within
    ``slab_half_width`` of it along z, wrapping across the z faces: O(N · N_slab) with
    N_slab ≈ 2 N ``slab_half_width`` / Lz the number of particles in a slab, i.e. O(N²) times the slab
    fraction 2 ``slab_half_width`` / Lz. No cell list: the tube along y spans the whole box, and the call is
    meant for every few hundred steps only. Memory O(N).
    """
    n = positions.shape[0]
    box_z = box[2]
    inverse_x = 1.0 / box[0] if box[0] > 0.0 else 0.0  # Lx <= 0 (2D): no x wrap, dx stays as it is
    inverse_y = 1.0 / box[1]
    inverse_z = 1.0 / box_z
    inverse_bin = 1.0 / bin_width

    for i in range(n):
        sums[0] += velocities[i, 2] * velocities[i, 2]
    counts[0] += n

    # z wrapped into [-Lz/2, Lz/2) for the sort only; the separations themselves come from minimum_image on the
    # raw positions. The scan reaches a little beyond slab_half_width so that it finds every pair the exact
    # test in _add_pair accepts, whatever the rounding of the two computations of dz.
    z_wrapped = np.empty(n)
    for i in range(n):
        z_wrapped[i] = positions[i, 2] - np.floor(positions[i, 2] * inverse_z + 0.5) * box_z
    order = np.argsort(z_wrapped)
    z_sorted = z_wrapped[order]
    reach = slab_half_width * (1.0 + 1e-12) + 1e-12 * box_z

    for a in range(n):
        # partners b > a in sorted order: those within reach above (no wrap), then those more than Lz - reach
        # above (across the z faces, scanned down from the top); the two ranges are disjoint for reach < Lz/2
        i = order[a]
        b = a + 1
        while b < n and z_sorted[b] - z_sorted[a] < reach:
            _add_pair(positions, velocities, i, order[b], box, shear_offset, inverse_x, inverse_y, inverse_z,
                      slab_half_width, inverse_bin, sums, counts)
            b += 1
        b_direct_end = b
        b = n - 1
        while b >= b_direct_end and z_sorted[b] - z_sorted[a] > box_z - reach:
            _add_pair(positions, velocities, i, order[b], box, shear_offset, inverse_x, inverse_y, inverse_z,
                      slab_half_width, inverse_bin, sums, counts)
            b -= 1
