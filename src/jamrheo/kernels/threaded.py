"""The threaded engine: the same kernels compiled with ``parallel=True``, for one state point on several cores.

Nothing here is a second copy of a kernel. The integrators (``sllod.advance``, ``overdamped.advance``) and the
pair loop (``contacts.sweep_pairs``) are written once with ``prange`` marking their loops over particles or
chunks; compiled as they stand ``prange`` is ``range`` (the one-thread engine, bit for bit the serial code),
and this module compiles the very same Python functions a second time with ``parallel=True``
(``kernels.specialise.recompile``):

- per-particle loops (kick, drift, the kinetic sums) are split over the threads;
- the pair loop runs one chunk of particles per thread, chunks cut where the half neighbour list has equal
  numbers of listed pairs; a pair (i, j) adds its force to both particles, so each chunk writes into its own
  (N, 3) force array and the arrays are summed in chunk order afterwards (per-thread buffers rather than a
  full neighbour list, which would evaluate every pair twice, or atomics, which numba lacks).

Chunk boundaries and summation order depend only on the number of threads (the chunk count, which the engine
sets equal to the thread count it gives ``numba.set_num_threads``), so a run on K threads is deterministic for
that K; runs on different K differ in the last bits of the forces (the order of a sum), then diverge as any chaotic
trajectory does, and agree within statistical error (``tests/test_threads.py``).
"""

import numpy as np
from numba import njit, prange

from jamrheo.kernels import contacts, overdamped, sllod
from jamrheo.kernels.specialise import recompile

_sweep_threaded = recompile(contacts.select_sweep, "select_sweep_threaded",
                            **contacts.compile_sweep_variants(True, "_threaded"))


@njit(cache=True)
def balanced_chunks(neighbour_start, n_chunks):
    """Boundaries ``first`` (n_chunks + 1,) of particle chunks holding about equal numbers of listed pairs."""
    n = neighbour_start.shape[0] - 1
    total = neighbour_start[n]
    first = np.empty(n_chunks + 1, dtype=np.int64)
    first[0] = 0
    for c in range(1, n_chunks):
        first[c] = max(first[c - 1], np.searchsorted(neighbour_start, (total * c) // n_chunks))
    first[n_chunks] = n
    return first


@njit(cache=True, parallel=True)
def contact_forces(
    positions,
    velocities,
    diameters,
    box,
    shear_offset,
    shear_rate,
    neighbour_start,
    neighbour_index,
    stiffness,
    exponent,
    exponent_code,
    damping,
    dt,
    forces,
    virial,
    want_observables,
    chunk_forces,
):
    """``contacts.contact_forces`` by ``chunk_forces.shape[0]`` chunks (one per thread; ``chunk_forces`` is the
    (chunks, N, 3) scratch of the chunks' forces): same arguments otherwise, same results up to the order of the
    sums. The thread count is the caller's ``numba.set_num_threads``; the chunk count is passed rather than read
    inside, since numba cannot cache a kernel that calls ``numba.get_num_threads``."""
    n = positions.shape[0]
    n_chunks = chunk_forces.shape[0]
    first = balanced_chunks(neighbour_start, n_chunks)
    chunk_observables = np.zeros((n_chunks, contacts.OBSERVABLE_COLUMNS))
    _sweep_threaded(
        exponent_code, want_observables, positions, velocities, diameters, box, shear_offset, shear_rate,
        neighbour_start, neighbour_index, stiffness, exponent, damping, dt, chunk_forces, first, chunk_observables,
    )
    for i in prange(n):
        fx = fy = fz = 0.0
        for c in range(n_chunks):
            fx += chunk_forces[c, i, 0]
            fy += chunk_forces[c, i, 1]
            fz += chunk_forces[c, i, 2]
        forces[i, 0] = fx
        forces[i, 1] = fy
        forces[i, 2] = fz
    total = np.zeros(contacts.OBSERVABLE_COLUMNS)
    for c in range(n_chunks):
        for column in range(contacts.OBSERVABLE_COLUMNS - 1):
            total[column] += chunk_observables[c, column]
        total[-1] = max(total[-1], chunk_observables[c, -1])
    return contacts.unpack_observables(total, virial, want_observables)


# The integrators call the pair kernel by the global name ``pair_forces``; their twins call the threaded one.
# (Not a function argument: numba's cache cannot save the index of a kernel typed on a dispatcher argument
# once another process has written to it, "ReferenceError: underlying object has vanished", seen in a sweep.)
sllod_advance = recompile(sllod.advance, "sllod_advance_threaded", parallel=True, pair_forces=contact_forces)
overdamped_advance = recompile(overdamped.advance, "overdamped_advance_threaded", parallel=True,
                               pair_forces=contact_forces)
