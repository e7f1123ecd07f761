"""A campaign's averages over a part of each production run, from the stored time series, without rerunning.

The question behind "is the transient out, and is the run long enough?": S, P_zz and T averaged over the first
and the second half of every production run should agree within their errors (``jamrheo compare``), and the
exponents fitted from the late half alone (``jamrheo analyze``) should not move. ``jamrheo window CAMPAIGN --from
F0 --to F1 --out TABLE`` writes a results table like ``results.csv`` whose observables are the averages over
the production strain fraction [F0, F1] of each run: mean and error from ``statistics.time_average`` (the same
estimator as the run's own summary), "unconverged" marks where that window's error has not converged. The
stationarity check of the whole run is not redone for a window (its ``stationarity.*`` columns are dropped), and
the run's other statistics of its whole production (other averages, blocking errors, correlation strains,
flags) are dropped too: what remains is the run's inputs and metadata, the window's S, P_zz and T with their
errors, blocking errors and correlation strains, and its friction mu = S / P_zz with the error of the ratio of the
window's two series (``run.friction_average``, as in the run's own summary), so that mu(I) from a window has
measured errors rather than the uncorrelated bound. Needs each finished point's ``timeseries.h5`` (a store whose
series were not kept, such as a committed one, has only its summaries).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.mu_i import add_mu_i_columns
from jamrheo.analysis.table import COMBINED, OBSERVABLES, combine_runs
from jamrheo.campaign.results import finished_runs, write_table
from jamrheo.campaign.store import Campaign
from jamrheo.io import UNREADABLE_HDF5_ERRORS
from jamrheo.run import friction_average
from jamrheo.statistics import time_average

TIMESERIES_FILE = "timeseries.h5"
#: Fewest samples a window may hold (the error estimate needs some autocorrelation times of data).
MIN_WINDOW_SAMPLES = 64


#: Columns of a run's summary that describe its whole production (not the window): left out of a windowed row
#: rather than shown beside the window's own statistics.
WHOLE_RUN_FLAGS = frozenset({"stationary", "target_met", "n_samples", "transient_detected_strain", "extensions",
                             "errors_unconverged", "production_strain", "production_steps"})


def _whole_run_statistic(column: str) -> bool:
    """Whether ``column`` is a statistic of the whole production: an average (or its error, blocking error,
    correlation strain) of any summary observable, the stationarity checks, or a run-level flag."""
    if column.startswith("stationarity.") or column in WHOLE_RUN_FLAGS:
        return True
    return any(column == name or column.startswith(f"{name}_") for name in COMBINED)


def production_window(steps: np.ndarray, strains: np.ndarray, production_first_step: int, start: float,
                      end: float) -> np.ndarray:
    """Mask of the samples in the fraction [start, end] of the production strain (0: its first sample, 1: its
    last)."""
    production = steps >= production_first_step
    if not np.any(production):
        return production
    first, last = strains[production][0], strains[production][-1]
    position = (strains - first) / (last - first) if last > first else np.zeros_like(strains)
    return production & (position >= start) & (position <= end)


def _read_series(directory: Path) -> tuple[dict[str, np.ndarray], int]:
    import h5py

    path = directory / TIMESERIES_FILE
    try:
        with h5py.File(path, "r") as handle:
            names = ("step", "strain", *OBSERVABLES)
            return {name: np.asarray(handle[name]) for name in names}, int(handle.attrs["production_first_step"])
    except UNREADABLE_HDF5_ERRORS as error:
        raise CollapseError(f"{path}: damaged or incomplete time series ({type(error).__name__}: {error}); to "
                            "compute that point again, delete its summary.json and run the sweep") from None


def windowed_rows(campaign: Campaign, start: float, end: float) -> tuple[list[dict[str, Any]], int]:
    """Rows of a results table (seeds combined, ``analysis.table.combine_runs``) with S, P_zz and T averaged over
    the production fraction [start, end] of each finished run; and the number of finished runs skipped for want of
    a time series. Each row has ``friction`` and ``friction_err`` of the window, and the ``mu`` and number columns
    of ``results.csv`` from them (``analysis.mu_i.add_mu_i_columns``). Raises ValueError for a window outside
    0 <= start < end <= 1, CollapseError when no run has a time series, a time series is damaged or a window holds
    fewer than MIN_WINDOW_SAMPLES samples."""
    if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end <= 1.0):
        raise ValueError(f"--from, --to: need 0 <= from < to <= 1 (got {start}, {end})")
    rows, skipped = [], 0
    for directory, row in finished_runs(campaign):
        if not (directory / TIMESERIES_FILE).exists():
            skipped += 1
            continue
        series, first_step = _read_series(directory)
        window = production_window(series["step"], series["strain"], first_step, start, end)
        if np.count_nonzero(window) < MIN_WINDOW_SAMPLES:
            raise CollapseError(f"{directory}: the window [{start}, {end}] of its production holds "
                                f"{np.count_nonzero(window)} samples (at least {MIN_WINDOW_SAMPLES}): widen it")
        windowed = {key: value for key, value in row.items() if not _whole_run_statistic(key)}
        strain_per_sample = float(np.median(np.diff(series["strain"][window]))) if np.count_nonzero(window) > 1 else 0.0
        unconverged = []
        for name in OBSERVABLES:
            average = time_average(series[name][window])
            windowed.update({name: average.mean, f"{name}_err": average.error,
                             f"{name}_err_blocking": average.blocking_error,
                             f"{name}_correlation_strain": average.tau * strain_per_sample})
            if not average.converged:
                unconverged.append(name)
        friction = friction_average(series, window)
        windowed.update(friction=friction.mean, friction_err=friction.error)
        if not friction.converged:
            unconverged.append("friction")
        windowed["errors_unconverged"] = json.dumps(unconverged)
        windowed["window"] = json.dumps([start, end])
        windowed["window_samples"] = int(np.count_nonzero(window))
        rows.append(windowed)
    if not rows:
        raise CollapseError(f"{campaign.root}: no finished point has its {TIMESERIES_FILE} (only summaries were "
                            "kept): windows need the time series")
    return add_mu_i_columns(combine_runs(rows)), skipped


def write_windowed_table(campaign: Campaign, start: float, end: float, target: Path) -> tuple[Path, int, int]:
    """``windowed_rows`` written to ``target`` (CSV, and a Parquet twin with pyarrow); returns (target, state points
    written, runs skipped for want of a time series)."""
    rows, skipped = windowed_rows(campaign, start, end)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_table(rows, target, target.with_suffix(".parquet"))
    return target, len(rows), skipped
