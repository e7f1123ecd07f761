"""Storage order of the particles along a Z-order (Morton) curve through cells, for the memory locality of the
pair loop.

The pair loop reads the positions and velocities of every listed neighbour j of particle i and adds to j's force.
In the placement's (random) order those j lie anywhere in memory, so from N of some thousands on each read
misses the core's cache; stored along a space-filling curve through cells of about one neighbour range, the
neighbours of i lie near i in memory, and the threaded engine's chunks (contiguous ranges of particles) become
compact regions of the box, so each thread works in a part of memory of its own. Measured in
``bench/bench_particle_order.py`` (docs/conventions.md, "Particle storage order").
"""

import numpy as np
from numba import njit

#: bits of the cell index per axis in the key (3 x 21 bits fit an int64): up to 2**21 cells per axis
_BITS = 21


@njit(cache=True, inline="always")
def _spread_bits(value):
    """The bits of ``value`` (< 2**21) spread to every third bit: b0 -> bit 0, b1 -> bit 3, b2 -> bit 6, ..."""
    spread = 0
    for bit in range(_BITS):
        spread |= ((value >> bit) & 1) << (3 * bit)
    return spread


@njit(cache=True)
def morton_order(positions, box, cell_size):
    """Indices (N,) int64 that sort the particles along a Z-order curve through cells of about ``cell_size`` [d].

    ``positions`` (N, 3) lie in the box of lengths ``box`` (3,), centred on the origin; a coordinate outside it is
    clipped to the nearest cell. Particles in one cell keep their current relative order (a stable sort), so the
    order of an already ordered system is the identity: ordering twice at the same state changes nothing.
    """
    n = positions.shape[0]
    cells = np.empty(3, dtype=np.int64)
    for axis in range(3):
        cells[axis] = min(max(1, int(box[axis] / cell_size)), 2**_BITS)
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        key = 0
        for axis in range(3):
            c = int(np.floor((positions[i, axis] / box[axis] + 0.5) * cells[axis]))
            c = min(max(c, 0), cells[axis] - 1)
            key |= _spread_bits(c) << axis
        keys[i] = key
    return np.argsort(keys, kind="mergesort")
