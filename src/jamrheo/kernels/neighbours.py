"""Verlet neighbour lists under Lees–Edwards boundaries: cell-list build and brute-force reference.

Lists are half lists in CSR form: the neighbours j > i of particle i are
``neighbour_index[neighbour_start[i]:neighbour_start[i + 1]]``. A pair is listed when its
minimum-image distance is below ``(d_i + d_j)/2 + skin``. Only indices are stored, never image
shifts: the force kernel recomputes the minimum image at every call, so wrapping a particle across
the sheared boundary between rebuilds cannot corrupt the list. The indices are unsigned (uint32): numba wraps
every signed index for negative values, which the pair loop would pay at each listed pair.
"""

import numpy as np
from numba import njit

from jamrheo.kernels import STATUS_LIST_OVERFLOW, STATUS_OK
from jamrheo.kernels.geometry import minimum_image, wrap_centred


@njit(cache=True)
def _grow(buffer, count):
    if count < buffer.shape[0]:
        return buffer
    bigger = np.empty(2 * buffer.shape[0], dtype=buffer.dtype)
    bigger[:count] = buffer[:count]
    return bigger


@njit(cache=True, inline="always")
def _within_list_range(positions, diameters, box, shear_offset, skin, i, j):
    dx, dy, dz, _ = minimum_image(
        positions[i, 0] - positions[j, 0],
        positions[i, 1] - positions[j, 1],
        positions[i, 2] - positions[j, 2],
        box[0],
        box[1],
        box[2],
        shear_offset,
        1.0 / box[0],
        1.0 / box[1],
        1.0 / box[2],
    )
    reach = 0.5 * (diameters[i] + diameters[j]) + skin
    return dx * dx + dy * dy + dz * dz < reach * reach


@njit(cache=True)
def build_brute_force(positions, diameters, box, shear_offset, skin):
    """O(N^2) reference list (also used when the box is narrower than three cells)."""
    n = positions.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    index = np.empty(max(16, 16 * n), dtype=np.uint32)
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if _within_list_range(positions, diameters, box, shear_offset, skin, i, j):
                index = _grow(index, count)
                index[count] = j
                count += 1
        start[i + 1] = count
    return start, index[:count].copy(), STATUS_OK


@njit(cache=True, inline="always")
def _cell_coordinate(value, length, n_cells):
    c = int(np.floor((value / length + 0.5) * n_cells))
    if c < 0:
        c = 0
    elif c >= n_cells:
        c = n_cells - 1
    return c


@njit(cache=True)
def build_cell_list(positions, diameters, box, shear_offset, skin):
    """O(N) list from a cell grid whose cells are at least ``max(d) + skin`` wide.

    Across the z faces the layer of cells on the other side is searched around the y cell of
    ``y -+ shear_offset`` (the sheared image), so no Lees–Edwards pair is missed whatever the offset.
    Needs at least three cells along y and z (else each neighbour cell would be visited twice); below
    that it falls back to the brute-force search. Along x (the neutral direction) fewer than three cells
    become one cell searched alone, which finds every pair within reach when the minimum image along x is
    unique (Lx >= 2 (max(d) + skin), which ``RunConfig`` and ``ShearSimulation`` enforce in 3D), and is how a
    2D system (all x = 0) gets a cell list.
    """
    n = positions.shape[0]
    reach_max = diameters.max() + skin
    ncx = int(np.floor(box[0] / reach_max))
    ncy = int(np.floor(box[1] / reach_max))
    ncz = int(np.floor(box[2] / reach_max))
    if ncy < 3 or ncz < 3:
        return build_brute_force(positions, diameters, box, shear_offset, skin)
    x_steps = 3
    if ncx < 3:
        ncx = 1
        x_steps = 1

    for i in range(n):
        for a in range(3):
            if not np.isfinite(positions[i, a]):
                return np.zeros(n + 1, dtype=np.int64), np.empty(0, dtype=np.uint32), STATUS_LIST_OVERFLOW

    n_cells = ncx * ncy * ncz
    cell_of = np.empty(n, dtype=np.int64)
    cell_count = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        cx = _cell_coordinate(positions[i, 0], box[0], ncx)
        cy = _cell_coordinate(positions[i, 1], box[1], ncy)
        cz = _cell_coordinate(positions[i, 2], box[2], ncz)
        c = (cz * ncy + cy) * ncx + cx
        cell_of[i] = c
        cell_count[c + 1] += 1
    cell_start = np.cumsum(cell_count)
    fill = cell_start[:-1].copy()
    members = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        members[fill[c]] = i
        fill[c] += 1

    start = np.zeros(n + 1, dtype=np.int64)
    index = np.empty(max(16, 16 * n), dtype=np.uint32)
    count = 0
    for i in range(n):
        cx = _cell_coordinate(positions[i, 0], box[0], ncx)
        cz = _cell_coordinate(positions[i, 2], box[2], ncz)
        for step_z in range(-1, 2):
            nz = cz + step_z
            y_search = positions[i, 1]
            if nz < 0:
                # the layer at the top, seen from below, is displaced by -offset: j sits near y + offset
                nz += ncz
                y_search = wrap_centred(y_search + shear_offset, box[1])
            elif nz >= ncz:
                nz -= ncz
                y_search = wrap_centred(y_search - shear_offset, box[1])
            cy = _cell_coordinate(y_search, box[1], ncy)
            for step_y in range(-1, 2):
                ny = (cy + step_y) % ncy
                for step_x in range(-(x_steps // 2), x_steps // 2 + 1):
                    nx = (cx + step_x) % ncx
                    c = (nz * ncy + ny) * ncx + nx
                    for slot in range(cell_start[c], cell_start[c + 1]):
                        j = members[slot]
                        if j <= i:
                            continue
                        if _within_list_range(positions, diameters, box, shear_offset, skin, i, j):
                            index = _grow(index, count)
                            index[count] = j
                            count += 1
        start[i + 1] = count
    return start, index[:count].copy(), STATUS_OK


@njit(cache=True)
def list_needs_rebuild(displacement, strain_since_build, reach_max_diameter, skin):
    """True once a pair outside the list range may have come into contact.

    ``displacement`` is each particle's motion relative to the affine flow since the build
    (s = r - strain z y_hat). A pair's separation then changed by at most
    |ds_i| + |ds_j| + |strain| * |z_ij|, and |z_ij| < max diameter for a touching pair.
    """
    max2 = 0.0
    for i in range(displacement.shape[0]):
        d2 = displacement[i, 0] ** 2 + displacement[i, 1] ** 2 + displacement[i, 2] ** 2
        if d2 > max2:
            max2 = d2
    return 2.0 * np.sqrt(max2) + abs(strain_since_build) * reach_max_diameter >= skin


@njit(cache=True, inline="always")
def refresh_list(positions, diameters, box, shear_offset, skin, displacement, strain, strain_at_build,
                 reach_max_diameter, neighbour_start, neighbour_index):
    """The integrators' list maintenance: rebuild when ``list_needs_rebuild`` says so (resetting ``displacement``).

    Returns ``(neighbour_start, neighbour_index, strain_at_build, rebuilt, status)``; on a failed build the status
    is not STATUS_OK and the caller stops.
    """
    if not list_needs_rebuild(displacement, strain - strain_at_build, reach_max_diameter, skin):
        return neighbour_start, neighbour_index, strain_at_build, False, STATUS_OK
    start, index, status = build_cell_list(positions, diameters, box, shear_offset, skin)
    if status != STATUS_OK:
        return start, index, strain_at_build, False, status
    displacement[:, :] = 0.0
    return start, index, strain, True, STATUS_OK
