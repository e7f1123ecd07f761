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
