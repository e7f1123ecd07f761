"""A kernel's Python source compiled again under another name, with some of its global names bound to other objects.

How the engine gets its variants without a second copy of any kernel: the threaded engine (``parallel=True``,
``kernels.threaded``) and the pair loop per contact law and per whether it records observables
(``kernels.contacts.compile_sweep_variants``). numba freezes a global's value when it compiles, so a rebound
constant removes the branches on it; a rebound kernel is called in the original's place (and inlined there when it
is declared ``inline="always"``, as the overlap powers are). Each variant is cached under its own name.
"""

import types

from numba import njit


def recompile(kernel, name, *, parallel=False, **rebound):
    """``kernel`` (a numba dispatcher or a plain function) compiled with ``cache=True`` (and ``parallel``) under the
    cache name ``name``, its global names in ``rebound`` bound to the given objects.

    Each distinct binding needs its own ``name``: numba's cache knows a function by its name and source, not by the
    values of its globals. A name in ``rebound`` that the source does not use is refused (a misspelt binding would
    otherwise compile the default silently). The other globals are those of the kernel's module as they stand when
    this is called, so call it after the module has defined what the kernel uses. A dispatcher's own compile
    options (``inline``, ``fastmath``, ``boundscheck``, ...) carry over to the twin, ``parallel`` is the one given
    here and ``cache`` always on; ``locals`` typing (a dispatcher attribute of its own) does not carry over.
    """
    source = getattr(kernel, "py_func", kernel)
    unused = sorted(set(rebound) - set(source.__code__.co_names))
    if unused:
        raise ValueError(f"rebound: {source.__name__} uses no global named {', '.join(unused)}")
    namespace = {**source.__globals__, **rebound}
    twin = types.FunctionType(source.__code__, namespace, name, source.__defaults__, source.__closure__)
    twin.__qualname__ = name
    twin.__doc__ = source.__doc__
    options = {key: value for key, value in getattr(kernel, "targetoptions", {}).items() if key != "nopython"}
    return njit(**{**options, "cache": True, "parallel": parallel})(twin)
