"""The campaign's tables, ``runs.csv`` and ``results.csv`` (and Parquet twins), from its finished points."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.campaign.locks import TABLES_LOCK, TABLES_LOCK_WAIT_SECONDS, exclusive_lock
from jamrheo.campaign.spec import CampaignError
from jamrheo.campaign.store import Campaign, job_state, read_summary, summary_identity, summary_physics_version

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
RUNS_CSV = "runs.csv"
RUNS_PARQUET = "runs.parquet"


def _flatten(prefix: str, value: Any, row: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, inner in value.items():
            _flatten(f"{prefix}.{key}" if prefix else key, inner, row)
    elif isinstance(value, list | tuple):
        row[prefix] = json.dumps(value)
    else:
        row[prefix] = value


def write_table(rows: list[dict[str, Any]], csv_path: Path, parquet_path: Path) -> None:
    """``rows`` as CSV (columns sorted, job ids first) and, with pyarrow, as Parquet."""
    first = [column for column in ("job_id", "job_ids") if any(column in row for row in rows)]
    columns = first + sorted({key for row in rows for key in row} - set(first))
    io.write_csv(csv_path, rows, columns)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    with io.atomic_path(parquet_path) as temporary:
        pq.write_table(pa.Table.from_pylist([{key: row.get(key) for key in columns} for row in rows]), str(temporary))


def finished_runs(campaign: Campaign) -> Iterator[tuple[Path, dict[str, Any]]]:
    """(job directory, row of ``runs.csv``) of every finished run of this physics version: the summary flattened
    (nested keys joined with dots, lists as JSON), its ``inputs`` resolved, plus ``job_id``."""
    for _, job in campaign.jobs():
        directory = Path(job.path)
        if job_state(directory)[0] != "done":  # stale (other physics) and unreadable summaries stay out
            continue
        summary = read_summary(directory)
        summary["inputs"] = summary_identity(summary)  # summaries of earlier versions hold unresolved inputs
        summary.setdefault("physics_version", summary_physics_version(summary))
        row: dict[str, Any] = {"job_id": job.id}
        _flatten("", summary, row)
        yield directory, row


def write_results(campaign: Campaign) -> Path:
    """The campaign's tables from its finished points; returns the path of ``results.csv``.

    - ``runs.csv`` (and ``runs.parquet`` with pyarrow): one row per finished run (seed) of this physics version
      (``jamrheo status`` lists the stale ones). Columns are the ``summary.json`` keys, nested ones joined with dots
      (``inputs.phi``; ``inputs`` are the resolved parameters), lists as JSON, plus ``job_id``.
    - ``results.csv`` (and ``.parquet``): one row per state point (model, phi, rate), its seeds combined by
      ``analysis.table.combine_runs``: ``n_seeds``, ``seeds``, and per observable the mean, the error
      (the larger of the seed scatter and the within-run errors), the chi^2 of the seeds and the marks; and
      ``mu`` = S/P_zz with the inertial number ``inertial_number`` = gamma d_mean sqrt(rho / P_zz) (and their
      errors; ``analysis.mu_i``).
    """
    from jamrheo.analysis.mu_i import add_mu_i_columns
    from jamrheo.analysis.table import combine_runs

    # Writers (a sweep at its end, ``jamrheo status --tables`` at any time) take turns over the whole read and write:
    # atomic files alone would let one that read fewer finished points write last, leaving a partial table behind.
    lock = campaign.root / TABLES_LOCK
    with exclusive_lock(lock, {"pid": os.getpid(), "started": time.time()}, TABLES_LOCK_WAIT_SECONDS) as taken:
        if not taken:
            raise CampaignError(f"the tables of this campaign are being written by another process (it holds "
                                f"{lock}) for more than {TABLES_LOCK_WAIT_SECONDS:.0f} s; try again")
        rows = [row for _, row in finished_runs(campaign)]
        write_table(rows, campaign.root / RUNS_CSV, campaign.root / RUNS_PARQUET)
        combined = add_mu_i_columns(combine_runs(rows))
        target = campaign.root / RESULTS_CSV
        write_table(combined, target, campaign.root / RESULTS_PARQUET)
    return target


