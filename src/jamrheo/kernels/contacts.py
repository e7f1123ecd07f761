"""Normal contact forces of frictionless spheres, summed over a neighbour list.

Pair law (Hatano's model, damping sign made dissipative): for overlap
``delta = (d_i + d_j)/2 - |r_ij| > 0``,

    F_ij = [k delta**alpha - zeta (n_ij . v_ij)] n_ij,   n_ij = r_ij / |r_ij|,  r_ij = r_i - r_j,

with ``v_ij`` the full relative velocity: peculiar part plus the streaming part ``gamma * dz * y_hat``
of the minimum image. F_ij is the force on i; j gets -F_ij. The force may turn tensile near the end of
a damped contact (as in the analytic spring–dashpot); there is no clamping. The elastic energy of a
contact is ``k delta**(alpha+1) / (alpha+1)`` and its dissipation rate ``zeta (n . v_ij)**2``.

Time discretisation of the dashpot switch. The dashpot jumps from 0 to ``zeta |n . v_ij|`` when a
contact opens or closes, and a force sampled at step times turns such a jump into an impulse error of
up to ``zeta |v_n| dt / 2`` per event: first order in dt, about 1% in the restitution coefficient of two
small spheres at dt = t_c / 50. Each force evaluation stands for the kick window
[t - dt/2, t + dt/2]; the dashpot is therefore weighted by the fraction of that window the pair spends
in contact, estimated from the current overlap and normal speed,

    w = clip(1/2 + delta / (|v_n| dt), 0, 1),

which is 1 for every contact deeper than |v_n| dt / 2 and reduces to the exact model as dt -> 0. This
restores second-order convergence of the collision (measured: restitution error 0.11% at the default dt,
0.03% at dt / 2; ``tests/test_collisions.py``). Only the dashpot is weighted; the spring force is
continuous at delta = 0 and acts only for delta > 0. Contacts (coordination, energy, max overlap) are
pairs with delta > 0; the dissipation rate is the power of the weighted dashpot, so it balances the
power input exactly in steady state.
"""

import numpy as np
from numba import njit, prange

from jamrheo.kernels.geometry import minimum_image
from jamrheo.kernels.specialise import recompile


@njit(cache=True, inline="always")
def overlap_power_linear(delta, exponent):
    return delta


@njit(cache=True, inline="always")
def overlap_power_hertz(delta, exponent):
    return delta * np.sqrt(delta)


@njit(cache=True, inline="always")
def overlap_power_any(delta, exponent):
    return delta**exponent


# The pair law's delta**alpha and whether a sweep records observables, as ``sweep_pairs`` reads them: global names
# that ``compile_sweep_variants`` rebinds for each compiled variant, so that neither is a branch in the loop. With
# both as run-time arguments (and signed neighbour indices; the two changes were measured together) whole steps
# were 1.2x (N = 1000) to 1.3x (N = 8000) slower (bench/profile_engine.py on the code before and after).
overlap_power = overlap_power_any
RECORD_OBSERVABLES = True


def sweep_pairs(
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
    damping,
    dt,
    chunk_forces,
    chunk_first,
    chunk_observables,
):
    """The pair loop, by chunks of particles: chunk c sums the pairs (i, j > i) of the particles
    i in [chunk_first[c], chunk_first[c + 1]) into its own force array ``chunk_forces[c]`` (N, 3), which it
    overwrites, and (when RECORD_OBSERVABLES) its own row ``chunk_observables[c]`` (``OBSERVABLE_COLUMNS``).

    Source only, never called as it stands: ``compile_sweep_variants`` compiles it once per contact law
    (``overlap_power``) and per whether observables are recorded, for both engines. Compiled without ``parallel``,
    ``prange`` is ``range`` and one chunk whose force array is the caller's is the serial kernel
    (``contact_forces``); ``kernels.threaded`` compiles it with ``parallel=True``, one chunk per thread, and sums
    the chunks' arrays in a fixed order.
    """
    n = positions.shape[0]
    box_x, box_y, box_z = box[0], box[1], box[2]
    inverse_x, inverse_y, inverse_z = 1.0 / box_x, 1.0 / box_y, 1.0 / box_z
    # Largest |n . v_ij| dt / 2 any pair can have: pairs farther apart than this can't be in the
    # dashpot's switching window (see module docstring), so they are skipped on distance alone.
    max_speed2 = 0.0
    for i in range(n):
        speed2 = velocities[i, 0] ** 2 + velocities[i, 1] ** 2 + velocities[i, 2] ** 2
        if speed2 > max_speed2:
            max_speed2 = speed2
    window_bound = 0.5 * dt * (2.0 * np.sqrt(max_speed2) + abs(shear_rate) * 2.0 * diameters.max())
    if damping == 0.0:
        window_bound = 0.0
    for chunk in prange(chunk_forces.shape[0]):
        forces = chunk_forces[chunk]
        forces[:, :] = 0.0
        v_xx = v_yy = v_zz = v_xy = v_xz = v_yz = 0.0
        energy = 0.0
        dissipation = 0.0
        n_contacts = 0
        max_overlap = 0.0
        for i in range(chunk_first[chunk], chunk_first[chunk + 1]):
            xi = positions[i, 0]
            yi = positions[i, 1]
            zi = positions[i, 2]
            ui = velocities[i, 0]
            vi = velocities[i, 1]
            wi = velocities[i, 2]
            radius_i = 0.5 * diameters[i]
            fxi = fyi = fzi = 0.0
            for slot in range(neighbour_start[i], neighbour_start[i + 1]):
                j = neighbour_index[slot]
                dx, dy, dz, _ = minimum_image(
                    xi - positions[j, 0], yi - positions[j, 1], zi - positions[j, 2],
                    box_x, box_y, box_z, shear_offset, inverse_x, inverse_y, inverse_z,
                )
                contact = radius_i + 0.5 * diameters[j]
                r2 = dx * dx + dy * dy + dz * dz
                reach = contact + window_bound
                if r2 >= reach * reach:
                    continue
                r = np.sqrt(r2)
                delta = contact - r
                inv_r = 1.0 / r
                nx = dx * inv_r
                ny = dy * inv_r
                nz = dz * inv_r
                normal_velocity = (
                    nx * (ui - velocities[j, 0])
                    + ny * (vi - velocities[j, 1] + shear_rate * dz)
                    + nz * (wi - velocities[j, 2])
                )
                half_window = 0.5 * dt * abs(normal_velocity)
                if delta >= half_window:
                    weight = 1.0
                elif delta <= -half_window:
                    continue
                else:
                    weight = 0.5 + 0.5 * delta / half_window
                elastic = stiffness * overlap_power(delta, exponent) if delta > 0.0 else 0.0
                dashpot = damping * weight * normal_velocity
                f = elastic - dashpot
                fx = f * nx
                fy = f * ny
                fz = f * nz
                fxi += fx
                fyi += fy
                fzi += fz
                forces[j, 0] -= fx
                forces[j, 1] -= fy
                forces[j, 2] -= fz
                if RECORD_OBSERVABLES:
                    v_xx += dx * fx
                    v_yy += dy * fy
                    v_zz += dz * fz
                    v_xy += dx * fy
                    v_xz += dx * fz
                    v_yz += dy * fz
                    dissipation += dashpot * normal_velocity
                    if delta > 0.0:
                        energy += elastic * delta / (exponent + 1.0)
                        n_contacts += 1
                        if delta > max_overlap:
                            max_overlap = delta
            forces[i, 0] += fxi
            forces[i, 1] += fyi
            forces[i, 2] += fzi
        if RECORD_OBSERVABLES:
            row = chunk_observables[chunk]
            row[0] = v_xx
            row[1] = v_yy
            row[2] = v_zz
            row[3] = v_xy
            row[4] = v_xz
            row[5] = v_yz
            row[6] = energy
            row[7] = dissipation
            row[8] = n_contacts
            row[9] = max_overlap


# Columns of a chunk's observables row: virial xx yy zz xy xz yz, elastic energy, dissipation rate,
# contacts, largest overlap.
OBSERVABLE_COLUMNS = 10

# ``ContactModel.exponent_code`` -> the overlap power of that law.
_OVERLAP_POWERS = {0: overlap_power_linear, 1: overlap_power_hertz, 2: overlap_power_any}


def compile_sweep_variants(parallel, suffix):
    """The compiled variants of ``sweep_pairs`` keyed as ``select_sweep`` names them (``sweep_<code>_<what>``: the
    exponent code 0, 1, 2 and ``forces`` or ``observed``), each under the cache name
    ``sweep_pairs_<code>_<what><suffix>``; with ``parallel`` the threaded engine's."""
    return {
        f"sweep_{code}_{what}": recompile(sweep_pairs, f"sweep_pairs_{code}_{what}{suffix}", parallel=parallel,
                                          overlap_power=power, RECORD_OBSERVABLES=what == "observed")
        for code, power in _OVERLAP_POWERS.items()
        for what in ("forces", "observed")
    }


def select_sweep(
    exponent_code, want_observables, positions, velocities, diameters, box, shear_offset, shear_rate,
    neighbour_start, neighbour_index, stiffness, exponent, damping, dt, chunk_forces, chunk_first, chunk_observables,
):
    """Run the ``sweep_pairs`` variant of this contact law and observables flag (compiled by ``recompile`` with the
    names ``sweep_<code>_<what>`` bound to ``compile_sweep_variants``' kernels; this plain function is never called)."""
    arguments = (positions, velocities, diameters, box, shear_offset, shear_rate, neighbour_start, neighbour_index,
                 stiffness, exponent, damping, dt, chunk_forces, chunk_first, chunk_observables)
    if exponent_code == 0:
        if want_observables:
            sweep_0_observed(*arguments)  # noqa: F821 (bound by recompile)
        else:
            sweep_0_forces(*arguments)  # noqa: F821
    elif exponent_code == 1:
        if want_observables:
            sweep_1_observed(*arguments)  # noqa: F821
        else:
            sweep_1_forces(*arguments)  # noqa: F821
    elif want_observables:
        sweep_2_observed(*arguments)  # noqa: F821
    else:
        sweep_2_forces(*arguments)  # noqa: F821


_sweep_serial = recompile(select_sweep, "select_sweep_serial", **compile_sweep_variants(False, "_serial"))


@njit(cache=True, inline="always")
def unpack_observables(row, virial, want_observables):
    """Write a (summed) observables row into ``virial`` (3, 3); return
    ``(energy, dissipation, contacts, max_overlap)``."""
    if not want_observables:
        return 0.0, 0.0, 0, 0.0
    virial[0, 0] = row[0]
    virial[1, 1] = row[1]
    virial[2, 2] = row[2]
    virial[0, 1] = virial[1, 0] = row[3]
    virial[0, 2] = virial[2, 0] = row[4]
    virial[1, 2] = virial[2, 1] = row[5]
    return row[6], row[7], int(row[8]), row[9]


@njit(cache=True)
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
    chunk_forces=None,
):
    """Overwrite ``forces`` (N, 3) with the contact forces; return contact observables (one thread).

    ``velocities`` are peculiar velocities and ``dt`` the time step (for the dashpot switching
    window). ``exponent_code`` is ``ContactModel.exponent_code`` (0: alpha = 1, 1: alpha = 3/2, 2: any alpha,
    ``exponent``), which picks the compiled pair loop. When ``want_observables`` is true, ``virial`` (3, 3) is
    overwritten with sum_{i<j} r_ij,a F_ij,b (no 1/V) and the returned tuple
    ``(elastic_energy, dissipation_rate, n_contacts, max_overlap)`` is filled; otherwise those are zero
    and ``virial`` is untouched. ``chunk_forces`` is not used: it is the threaded kernel's scratch
    (``kernels.threaded.contact_forces``, otherwise the same arguments and meaning), accepted so that the
    integrators call either kernel alike.
    """
    n = positions.shape[0]
    chunk_first = np.empty(2, dtype=np.int64)
    chunk_first[0] = 0
    chunk_first[1] = n
    observables = np.zeros((1, OBSERVABLE_COLUMNS))
    _sweep_serial(
        exponent_code, want_observables, positions, velocities, diameters, box, shear_offset, shear_rate,
        neighbour_start, neighbour_index, stiffness, exponent, damping, dt, forces[np.newaxis], chunk_first,
        observables,
    )
    return unpack_observables(observables[0], virial, want_observables)
