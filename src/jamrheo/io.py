"""Output files, each written to a temporary name in the same directory and renamed into place.

- ``summary.json``: inputs and averaged observables; an undefined value (an error that could not be estimated, a
  correlation length without a minimum) is ``NaN``, Python's extension of JSON, which Python, pandas and
  ``read_table`` read back as such. The outputs for other tools (``exponents.json``, ``claims.json``, the
  comparisons) write null instead (``json_safe``).
- ``timeseries.h5``: one dataset per sampled observable (HDF5, h5py).
- ``trajectory.gsd``: configurations (gsd, HOOMD schema) that OVITO and freud open directly.
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: Names of a run's files in its output directory (``jamrheo run --out``, or a campaign job's directory).
CHECKPOINT_FILE = "checkpoint.h5"
SUMMARY_FILE = "summary.json"
#: What reading a damaged HDF5 file (a checkpoint, a time series) raises. h5py maps the HDF5 errors it knows to
#: OSError (or KeyError for a missing object) and the rest to RuntimeError: of 400 random corruptions of the first
#: 4 KiB of a small file here, 58% raised OSError and 41% RuntimeError. A missing or ill-typed attribute read back
#: raises KeyError, TypeError or ValueError.
UNREADABLE_HDF5_ERRORS: tuple[type[Exception], ...] = (OSError, KeyError, TypeError, ValueError, RuntimeError)


def _read_umask() -> int:
    """The process's umask. POSIX can read it only by setting it, so this is done once, at import: set from a
    thread later (``reproduce``'s progress heartbeat writes files), the moment of umask 0 could give any file
    another thread creates then the mode 0666."""
    umask = os.umask(0)
    os.umask(umask)
    return umask


_UMASK = _read_umask()


@contextmanager
def atomic_path(target: Path, replace: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` only if the block succeeds.

    The file is flushed to disk (fsync) before the rename and the directory after it, so that a crash or power
    loss leaves either the old ``target`` or the complete new one; a failed write (disk full: ENOSPC) raises
    and leaves the old ``target`` untouched. ``replace=False``: never replace an existing ``target``
    (``FileExistsError``; the check and the rename are one atomic ``link``).
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    temporary_path = Path(temporary)
    os.chmod(temporary_path, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the usual file mode
    try:
        yield temporary_path
        _fsync(temporary_path)
        if replace:
            os.replace(temporary_path, target)
        else:
            os.link(temporary_path, target)
        _fsync(target.parent)
    finally:
        if temporary_path.exists():
            temporary_path.unlink()


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinity, in nested dicts, lists and tuples too, replaced by None (null).

    JSON has no NaN or infinity: ``json.dumps`` would write the invalid tokens ``NaN`` / ``Infinity``, which strict
    readers such as ``jq`` or JavaScript refuse. The outputs meant for other tools pass through this."""
    if isinstance(value, dict):
        return {key: json_safe(inner) for key, inner in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(inner) for inner in value]
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return None
    return value


def write_json(target: Path, payload: Mapping[str, Any], replace: bool = True) -> None:
    with atomic_path(target, replace) as temporary:
        temporary.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")


def write_csv(target: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
              float_format: str | None = None) -> None:
    """``rows`` as a CSV table with a header, written atomically (``atomic_path``).

    ``columns``: the header, in order; by default every key of the rows, in the order first seen. A row without a
    column leaves its cell empty; a key not in ``columns`` raises ValueError. ``float_format``: a format spec
    (``".4g"``) applied to every float cell, so that a table read by people shows the digits its errors justify;
    by default floats are written as ``repr`` writes them (round-trip exact)."""
    header = list(columns) if columns is not None else list(dict.fromkeys(key for row in rows for key in row))

    def cell(value: Any) -> Any:
        return format(value, float_format) if float_format is not None and isinstance(value, float) else value

    with atomic_path(target) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=header)
        writer.writeheader()
        writer.writerows({key: cell(value) for key, value in row.items()} for row in rows)


def write_timeseries(
    target: Path, columns: Mapping[str, NDArray[np.float64]], attributes: Mapping[str, Any]
) -> None:
    """One 1-D dataset per column; ``attributes`` (JSON-encoded when not scalar) on the root group."""
    import h5py

    with atomic_path(target) as temporary:
        with h5py.File(temporary, "w") as handle:
            for name, values in columns.items():
                handle.create_dataset(name, data=values, compression="gzip", shuffle=True)
            for key, value in attributes.items():
                handle.attrs[key] = value if isinstance(value, int | float | str) else json.dumps(value)


def read_timeseries(path: Path) -> dict[str, NDArray[np.float64]]:
    import h5py

    with h5py.File(path, "r") as handle:
        return {name: np.asarray(handle[name]) for name in handle}


def gsd_box(box: NDArray[np.float64], shear_offset: float) -> list[float]:
    """HOOMD box [Lx, Ly, Lz, xy, xz, yz]: the Lees–Edwards offset is the tilt yz = offset / Lz."""
    return [float(box[0]), float(box[1]), float(box[2]), 0.0, 0.0, float(shear_offset / box[2])]


def positions_in_tilted_box(
    positions: NDArray[np.float64], box: NDArray[np.float64], shear_offset: float
) -> NDArray[np.float64]:
    """Shift y by multiples of Ly so each particle lies inside the HOOMD parallelepiped with tilt yz."""
    tilt = shear_offset / box[2]
    shifted = positions.copy()
    sheared_y = positions[:, 1] - tilt * positions[:, 2]
    shifted[:, 1] -= np.floor(sheared_y / box[1] + 0.5) * box[1]
    return shifted


def write_gsd(
    target: Path,
    frames: Sequence[Mapping[str, Any]],
    diameters: NDArray[np.float64],
    masses: NDArray[np.float64],
) -> None:
    """Frames: dicts with ``step``, ``positions``, ``lab_velocities``, ``box``, ``shear_offset``, ``strain``.

    Type 'A' is the large species, 'B' the small one. ``particles/velocity`` holds lab-frame velocities;
    ``log/jamrheo/strain`` and ``log/jamrheo/shear_offset`` record the shear state.
    """
    import gsd.hoomd

    large = diameters == diameters.max()
    typeid = np.where(large, 0, 1).astype(np.uint32)
    with atomic_path(target) as temporary:
        with gsd.hoomd.open(name=str(temporary), mode="w") as trajectory:
            for frame_data in frames:
                frame = gsd.hoomd.Frame()
                frame.configuration.step = int(frame_data["step"])
                frame.configuration.dimensions = 3
                frame.configuration.box = gsd_box(frame_data["box"], frame_data["shear_offset"])
                frame.particles.N = int(diameters.size)
                frame.particles.types = ["A", "B"]
                frame.particles.typeid = typeid
                frame.particles.diameter = diameters.astype(np.float32)
                frame.particles.mass = masses.astype(np.float32)
                frame.particles.position = positions_in_tilted_box(
                    frame_data["positions"], frame_data["box"], frame_data["shear_offset"]
                ).astype(np.float32)
                frame.particles.velocity = np.asarray(frame_data["lab_velocities"], dtype=np.float32)
                frame.log["jamrheo/strain"] = np.array([frame_data["strain"]], dtype=np.float64)
                frame.log["jamrheo/shear_offset"] = np.array([frame_data["shear_offset"]], dtype=np.float64)
                trajectory.append(frame)
