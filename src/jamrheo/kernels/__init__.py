"""Compiled kernels: plain arrays in, arrays out, status flags out, no validation inside.

Everything here is ``numba.njit(cache=True)``. Callers (``jamrheo.engine``) validate input once at the
boundary; the kernels trust their arguments. Conventions (see ``docs/conventions.md``): box centred on the
origin, flow along y, velocity gradient along z, Lees–Edwards offset ``shear_offset`` is the y-displacement
of the periodic image above (z + Lz) relative to the primary cell, in [-Ly/2, Ly/2).
"""

# Status bit flags returned by the integrators (combine with |).
STATUS_OK = 0
STATUS_NONFINITE = 1  # a position or velocity became NaN/inf
STATUS_LIST_OVERFLOW = 2  # the neighbour search met non-finite positions and built no list
