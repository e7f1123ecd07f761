"""Independent NumPy reference for Lees–Edwards geometry: explicit enumeration of periodic images.

Nothing here calls jamrheo's kernels. The image of particle j displaced by (a, b, c) box lengths sits at
r_j + a Lx x + b Ly y + c (Lz z + offset y) and moves with the extra velocity c * gamma * Lz y
(the layer above streams faster by gamma Lz).
"""

from __future__ import annotations

import itertools

import numpy as np

IMAGES = np.array(list(itertools.product((-1, 0, 1), repeat=3)), dtype=np.float64)


def image_separations(positions, box, offset, i, j):
    """All 27 candidate vectors r_i - image(r_j) with their layer index c."""
    shifts = IMAGES * box
    shifts[:, 1] += IMAGES[:, 2] * offset
    # the y shift can exceed Ly/2; include the neighbouring y images of every layer too
    extra = []
    for k in (-1, 1):
        more = shifts.copy()
        more[:, 1] += k * box[1]
        extra.append(more)
    all_shifts = np.concatenate([shifts, *extra])
    layers = np.concatenate([IMAGES[:, 2]] * 3)
    return positions[i] - (positions[j] + all_shifts), layers


def pairs_within(positions, diameters, box, offset, skin):
    """Set of (i, j), i < j, whose nearest image is closer than (d_i + d_j)/2 + skin."""
    found = set()
    n = len(positions)
    for i in range(n):
        for j in range(i + 1, n):
            separations, _ = image_separations(positions, box, offset, i, j)
            if np.min(np.linalg.norm(separations, axis=1)) < 0.5 * (diameters[i] + diameters[j]) + skin:
                found.add((i, j))
    return found


def contact_forces(positions, velocities, diameters, box, offset, rate, stiffness, exponent, damping):
    """Forces of the undiscretised pair law (no dashpot switching window) by image enumeration."""
    forces = np.zeros_like(positions)
    n = len(positions)
    for i in range(n):
        for j in range(i + 1, n):
            separations, layers = image_separations(positions, box, offset, i, j)
            distances = np.linalg.norm(separations, axis=1)
            nearest = int(np.argmin(distances))
            overlap = 0.5 * (diameters[i] + diameters[j]) - distances[nearest]
            if overlap <= 0.0:
                continue
            normal = separations[nearest] / distances[nearest]
            relative_velocity = velocities[i] - velocities[j]
            relative_velocity[1] += rate * positions[i, 2] - rate * (positions[j, 2] + layers[nearest] * box[2])
            force = (stiffness * overlap**exponent - damping * normal @ relative_velocity) * normal
            forces[i] += force
            forces[j] -= force
    return forces
