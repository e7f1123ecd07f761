"""Lees–Edwards minimum image and wrapping (flow y, gradient z)."""

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def minimum_image(dx, dy, dz, box_x, box_y, box_z, shear_offset, inverse_x, inverse_y, inverse_z):
    """Minimum-image separation under Lees–Edwards boundaries.

    Returns ``(dx, dy, dz, image_z)``; ``image_z`` is the number of box heights subtracted from ``dz``.
    ``inverse_*`` are 1 / box lengths (multiplying is cheaper than dividing in the pair loop).
    The image in the layer above (z + Lz) is displaced by ``+shear_offset`` along y, so crossing
    ``image_z`` layers shifts y by ``image_z * shear_offset`` before the plain y wrap.
    """
    image_z = np.floor(dz * inverse_z + 0.5)
    dz -= image_z * box_z
    dy -= image_z * shear_offset
    dy -= np.floor(dy * inverse_y + 0.5) * box_y
    dx -= np.floor(dx * inverse_x + 0.5) * box_x
    return dx, dy, dz, image_z


@njit(cache=True, inline="always")
def wrap_centred(value, length):
    """Map ``value`` into [-length/2, length/2)."""
    return value - np.floor(value / length + 0.5) * length


@njit(cache=True, inline="always")
def shear_offset_at(strain, box):
    """Lees–Edwards offset for accumulated strain ``strain``, wrapped into [-Ly/2, Ly/2)."""
    return wrap_centred(strain * box[2], box[1])


@njit(cache=True)
def wrap_positions(positions, box, shear_offset):
    """Bring every particle back into the primary cell, in place.

    Crossing the top face (z >= Lz/2) re-enters at the bottom displaced by ``-shear_offset`` along y
    (and vice versa). Peculiar velocities are unchanged by the wrap: the jump of the lab velocity by
    -gamma*Lz follows from the change of z in the streaming profile gamma*z.
    """
    box_x, box_y, box_z = box[0], box[1], box[2]
    for i in range(positions.shape[0]):
        image_z = np.floor(positions[i, 2] / box_z + 0.5)
        if image_z != 0.0:
            positions[i, 2] -= image_z * box_z
            positions[i, 1] -= image_z * shear_offset
        positions[i, 1] = wrap_centred(positions[i, 1], box_y)
        positions[i, 0] = wrap_centred(positions[i, 0], box_x)


@njit(cache=True, inline="always")
def drift(positions, displacement, i, cx, cy, cz, dt, shear_rate, affine_mid, offset, box, inverse_box):
    """Move particle ``i`` over ``dt`` at peculiar velocity (cx, cy, cz) in the flow gamma z y_hat, exactly for
    fixed c: r += c dt + gamma (z dt + c_z dt^2 / 2) y_hat; then wrap it into the primary cell (Lees–Edwards).

    ``displacement`` accumulates the motion relative to the affine flow since the last neighbour-list build
    (``affine_mid``: the strain since that build at the middle of the step), for ``list_needs_rebuild``.
    """
    z_old = positions[i, 2]
    x = positions[i, 0] + dt * cx
    y = positions[i, 1] + dt * (cy + shear_rate * z_old) + 0.5 * dt * shear_rate * cz * dt
    z = z_old + dt * cz
    displacement[i, 0] += dt * cx
    displacement[i, 1] += dt * (cy - affine_mid * cz)
    displacement[i, 2] += dt * cz
    image_z = np.floor(z * inverse_box[2] + 0.5)
    if image_z != 0.0:
        z -= image_z * box[2]
        y -= image_z * offset
    positions[i, 0] = x - np.floor(x * inverse_box[0] + 0.5) * box[0]
    positions[i, 1] = y - np.floor(y * inverse_box[1] + 0.5) * box[1]
    positions[i, 2] = z
