"""A campaign's averages over a part of each production run, from the stored time series, without rerunning.

The question behind "is the transient out, and is the run long enough?": S, P_zz and T averaged over the first
and the second half of every production run should agree within their errors (``jamrheo compare``), and the
exponents fitted from the late half alone (``jamrheo analyze``) should not move. ``jamrheo window CAMPAIGN --from
F0 --to F1 --out TABLE`` writes a results table like ``results.csv`` whose observables are the averages over
the production strain fraction [F0, F1] of each run: mean and error from ``statistics.time_average`` (the same
estimator as the run's own summary), "unconverged" marks where that window's error has not converged. The
stationarity check of the whole run is not redone for a window (its ``stationarity.*`` columns are dropped), and
the other columns are the run's. Needs each finished point's ``timeseries.h5`` (a store whose series were not
kept, such as a committed one, has only its summaries).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.table import COMBINED, OBSERVABLES, combine_runs
from jamrheo.campaign.results import finished_runs, write_table
from jamrheo.campaign.store import Campaign
from jamrheo.statistics import time_average

TIMESERIES_FILE = "timeseries.h5"
#: Fewest samples a window may hold (the error estimate needs some autocorrelation times of data).
MIN_WINDOW_SAMPLES = 64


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

    with h5py.File(directory / TIMESERIES_FILE, "r") as handle:
        names = ("step", "strain", *OBSERVABLES)
        return {name: np.asarray(handle[name]) for name in names}, int(handle.attrs["production_first_step"])


def windowed_rows(campaign: Campaign, start: float, end: float) -> tuple[list[dict[str, Any]], int]:
    """Rows of a results table (seeds combined, ``analysis.table.combine_runs``) with S, P_zz and T averaged over
    the production fraction [start, end] of each finished run; and the number of finished runs skipped for want of
    a time series. Raises ValueError for a window outside 0 <= start < end <= 1, CollapseError when no run has a
    time series or a window holds fewer than MIN_WINDOW_SAMPLES samples."""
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
        # the other averages are the whole production's: left out rather than mixed with the window's
        others = tuple(name for name in COMBINED if name not in OBSERVABLES)
        windowed = {key: value for key, value in row.items()
                    if not key.startswith("stationarity.") and not key.startswith(others)}
        unconverged = []
        for name in OBSERVABLES:
            average = time_average(series[name][window])
            windowed[name], windowed[f"{name}_err"] = average.mean, average.error
            if not average.converged:
                unconverged.append(name)
        windowed["errors_unconverged"] = json.dumps(unconverged)
        windowed["window"] = json.dumps([start, end])
        windowed["window_samples"] = int(np.count_nonzero(window))
        rows.append(windowed)
    if not rows:
        raise CollapseError(f"{campaign.root}: no finished point has its {TIMESERIES_FILE} (only summaries were "
                            "kept): windows need the time series")
    return combine_runs(rows), skipped


def write_windowed_table(campaign: Campaign, start: float, end: float, target: Path) -> tuple[Path, int, int]:
    """``windowed_rows`` written to ``target`` (CSV, and a Parquet twin with pyarrow); returns (target, state points
    written, runs skipped for want of a time series)."""
    rows, skipped = windowed_rows(campaign, start, end)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_table(rows, target, target.with_suffix(".parquet"))
    return target, len(rows), skipped
