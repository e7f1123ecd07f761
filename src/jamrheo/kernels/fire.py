"""FIRE energy minimisation (Bitzek et al., PRL 97, 170201 (2006)) with the contact force kernel.

Used to remove the overlaps of a random placement before shearing. Zero damping and zero shear rate,
so the forces are conservative; the neighbour list is maintained inside the compiled loop.
"""

import numpy as np
from numba import njit

from jamrheo.kernels import STATUS_OK
from jamrheo.kernels.contacts import contact_forces
from jamrheo.kernels.geometry import wrap_positions
from jamrheo.kernels.neighbours import build_cell_list

FIRE_N_MIN = 5
FIRE_GROW = 1.1
FIRE_SHRINK = 0.5
FIRE_ALPHA_START = 0.1
FIRE_ALPHA_DECAY = 0.99


@njit(cache=True)
def minimise(
    positions,
    masses,
    diameters,
    box,
    shear_offset,
    skin,
    stiffness,
    exponent,
    exponent_code,
    dt_start,
    dt_max,
    force_tolerance,
    max_iterations,
):
    """Relax ``positions`` in place until max_i |F_i| < force_tolerance.

    Returns ``(iterations, max_force, elastic_energy, status)``.
    """
    n = positions.shape[0]
    velocities = np.zeros_like(positions)
    forces = np.zeros_like(positions)
    displacement = np.zeros_like(positions)
    virial = np.zeros((3, 3))
    inverse_masses = 1.0 / masses
    start, index, status = build_cell_list(positions, diameters, box, shear_offset, skin)
    if status != STATUS_OK:
        return 0, np.inf, np.inf, status
    dt = dt_start
    alpha = FIRE_ALPHA_START
    steps_downhill = 0
    max_force = np.inf
    energy = 0.0
    for iteration in range(max_iterations):
        energy, _, _, _ = contact_forces(
            positions, velocities, diameters, box, shear_offset, 0.0, start, index,
            stiffness, exponent, exponent_code, 0.0, dt, forces, virial, True,
        )
        power = 0.0
        v_norm2 = 0.0
        f_norm2 = 0.0
        max_f2 = 0.0
        for i in range(n):
            f2 = forces[i, 0] ** 2 + forces[i, 1] ** 2 + forces[i, 2] ** 2
            if f2 > max_f2:
                max_f2 = f2
            f_norm2 += f2
            v_norm2 += velocities[i, 0] ** 2 + velocities[i, 1] ** 2 + velocities[i, 2] ** 2
            power += forces[i, 0] * velocities[i, 0] + forces[i, 1] * velocities[i, 1] + forces[i, 2] * velocities[i, 2]
        max_force = np.sqrt(max_f2)
        if max_force < force_tolerance:
            return iteration, max_force, energy, STATUS_OK
        if power > 0.0:
            mix = alpha * np.sqrt(v_norm2 / f_norm2) if f_norm2 > 0.0 else 0.0
            for i in range(n):
                for a in range(3):
                    velocities[i, a] = (1.0 - alpha) * velocities[i, a] + mix * forces[i, a]
            steps_downhill += 1
            if steps_downhill > FIRE_N_MIN:
                dt = min(dt * FIRE_GROW, dt_max)
                alpha *= FIRE_ALPHA_DECAY
        else:
            velocities[:, :] = 0.0
            dt *= FIRE_SHRINK
            alpha = FIRE_ALPHA_START
            steps_downhill = 0
        # semi-implicit Euler step, as in FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020))
        max_d2 = 0.0
        for i in range(n):
            for a in range(3):
                velocities[i, a] += dt * forces[i, a] * inverse_masses[i]
                step_a = dt * velocities[i, a]
                positions[i, a] += step_a
                displacement[i, a] += step_a
            d2 = displacement[i, 0] ** 2 + displacement[i, 1] ** 2 + displacement[i, 2] ** 2
            if d2 > max_d2:
                max_d2 = d2
        if 2.0 * np.sqrt(max_d2) >= skin:
            wrap_positions(positions, box, shear_offset)
            start, index, status = build_cell_list(positions, diameters, box, shear_offset, skin)
            if status != STATUS_OK:
                return iteration, max_force, energy, status
            displacement[:, :] = 0.0
    wrap_positions(positions, box, shear_offset)
    return max_iterations, max_force, energy, STATUS_OK
