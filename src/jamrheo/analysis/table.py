"""Results tables (``results.csv`` / ``.parquet`` of a campaign, or any table with the same columns).

Required columns: ``phi``, ``rate``, a model column (``model`` or ``inputs.model``), and for each analysed
observable ``O`` in {shear_stress, pressure_zz, temperature} the columns ``O`` and ``O_err``.

Rows of the same state point (model, phi, rate, and N where an ``n`` column exists), i.e. several seeds, are
combined by ``statistics.combine_seeds``: the mean, the larger of the seed-to-seed and the within-run error,
``n_seeds``, and per observable a chi^2 check of the seeds against their own error bars. A campaign's
``results.csv`` is already combined this way (its per-run rows are in ``runs.csv``); combining a combined
table changes nothing.

Marks (why a point's error bar is less trustworthy than it says), per observable, from the columns
``jamrheo run`` writes (tables from elsewhere have none, and no point is marked):
- ``unconverged``: in ``errors_unconverged`` of a seed (the series was too short for its correlation time);
- ``non-stationary``: ``stationarity.O.stationary`` false for a seed (a transient left in the average);
- ``inconsistent seeds``: the seeds' chi^2 has p < statistics.SEED_CONSISTENCY_P.
Optional metadata columns used by the report: ``inputs.n``, ``inputs.strain``, ``inputs.transient``, ``dt``,
``inputs.seed``, ``jamrheo_version``.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import CollapseError, ScalingData
from jamrheo.config import DYNAMICS
from jamrheo.statistics import combine_seeds

OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
MODEL_COLUMNS = ("model", "inputs.model")
#: observables of a run's summary that are combined over seeds (the analysed ones first)
COMBINED = (*OBSERVABLES, "pressure", "coordination", "dissipation_rate", "power_input", "elastic_energy",
            "correlation_length", "friction")
MARK_UNCONVERGED = "unconverged"
MARK_NON_STATIONARY = "non-stationary"
MARK_INCONSISTENT = "inconsistent seeds"
#: where a row says its dynamics and dimension (tables without them are Hatano's: inertial, 3D)
DYNAMICS_COLUMNS = ("inputs.dynamics", "dynamics")
DIMENSION_COLUMNS = ("inputs.dim", "dim")


def read_table(path: Path) -> list[dict[str, Any]]:
    """Rows of a CSV or Parquet table as dicts (numbers parsed where they parse).

    A damaged table (a row with missing or extra fields, as a truncated write leaves, or an unreadable Parquet
    file) is refused with its path and line, never read in part.
    """
    if not path.exists():
        raise CollapseError(f"{path}: no such results table (run `jamrheo sweep` first; for a campaign still "
                            "running, `jamrheo status CAMPAIGN.toml --tables` writes it from the points done)")
    # status --tables, not sweep: it also works while a sweep of the campaign is running (and holds its lock)
    remedy = "rewrite it from the finished points with `jamrheo status CAMPAIGN.toml --tables` (nothing is rerun)"
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            return list(pq.read_table(path).to_pylist())
        except (OSError, pa.ArrowException) as error:
            raise CollapseError(f"{path}: unreadable Parquet table ({error}); {remedy}") from None
    rows = []
    try:
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            for row in reader:
                if None in row or any(value is None for value in row.values()):
                    raise CollapseError(f"{path}: line {reader.line_num} has {len(row) - (None in row)} of "
                                        f"{len(reader.fieldnames or [])} fields (a truncated or damaged table); "
                                        f"{remedy}")
                rows.append({key: _number(value) for key, value in row.items()})
    except (UnicodeDecodeError, csv.Error) as error:
        raise CollapseError(f"{path}: unreadable CSV table ({error}); {remedy}") from None
    return rows


def _number(text: str | None) -> Any:
    if text is None or text == "":
        return math.nan
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def model_of(row: dict[str, Any]) -> str:
    for column in MODEL_COLUMNS:
        value = row.get(column)
        if isinstance(value, str) and value:
            return value
    raise CollapseError(f"results table: a row has no model column ({' or '.join(MODEL_COLUMNS)})")


def _state_point(row: dict[str, Any]) -> tuple[str, float, float, float]:
    size = row.get("n", row.get("inputs.n", math.nan))
    return model_of(row), float(row["phi"]), float(row["rate"]), float(size) if size == size else -1.0


def _seed_marks(row: dict[str, Any], observable: str) -> list[str]:
    """Marks a single run carries for ``observable`` (its own ``O_marks`` when the row is already combined)."""
    if f"{observable}_marks" in row:
        text = row[f"{observable}_marks"]
        return [mark for mark in text.split(";") if mark] if isinstance(text, str) else []
    marks = []
    unconverged = row.get("errors_unconverged")
    if isinstance(unconverged, str) and observable in json.loads(unconverged):
        marks.append(MARK_UNCONVERGED)
    if row.get(f"stationarity.{observable}.stationary") is False:
        marks.append(MARK_NON_STATIONARY)
    return marks


#: columns of one run that a combined row drops: they name the run, not the state point
PER_RUN_COLUMNS = ("inputs.seed", "job_id")
#: columns that say how a run was computed, not which point it is: where the runs differ, a combined row holds the
#: JSON list of each run's value in the order of ``job_ids`` (a mean thread count or a union of records would say
#: nothing)
HOW_COMPUTED_COLUMNS = ("threads", "sort_every", "computed_as")


def _json_value(value: Any) -> Any:
    """One run's value of a HOW_COMPUTED_COLUMNS column as JSON: a JSON text parsed, NaN (no value) as null."""
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            return value
    if isinstance(value, float) and value != value:
        return None
    return value.item() if isinstance(value, np.generic) else value


def _same(values: list[Any]) -> bool:
    first = values[0]
    if isinstance(first, float) and first != first:
        return all(isinstance(value, float) and value != value for value in values)
    return all(value == first for value in values)


#: Flags that are bad when true (the others, such as ``stationary`` or ``target_met``, are good when true): a
#: combined row carries the flag if any run does.
BAD_WHEN_TRUE = frozenset({"correlation_length_at_box_limit"})


def _merged(values: list[Any], column: str = "") -> Any:
    """One value for a column that differs between the runs of a state point.

    Flags are combined so that the state point is no better than its worst run (booleans: all true; JSON lists
    such as ``errors_unconverged``: their union); other numbers are averaged (run statistics: steps, wall time,
    correlation strains); anything else becomes the JSON list of the distinct values.
    """
    if column in BAD_WHEN_TRUE:  # a lower bound among the seeds makes the combined value a lower bound
        return any(value is True for value in values)
    if all(isinstance(value, bool) for value in values):
        return all(values)
    if all(isinstance(value, str) and value.startswith("[") for value in values):
        try:
            lists = [json.loads(value) for value in values]
        except ValueError:
            lists = None
        if lists is not None and all(isinstance(items, list) for items in lists):
            return json.dumps(sorted({str(item) for items in lists for item in items}))
    if all(isinstance(value, int | float) and not isinstance(value, bool) for value in values):
        return float(np.mean(values))
    return json.dumps(sorted({str(value) for value in values}))


def combine_runs(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per state point, its runs (seeds) combined.

    A column equal in all runs is kept; one that differs is merged (``_merged``: flags to the worst run, numbers
    averaged); the observables are combined by ``statistics.combine_seeds``. Runs of one (model, phi, rate, N)
    that differ in any other input (``inputs.*`` but the seed: dt, strain, stiffness, ...) are not seeds of one
    state point: CollapseError names the input. Adds ``n_seeds``, ``seeds`` and ``job_ids`` (JSON lists, where
    the rows have ``inputs.seed``, ``job_id``) and per combined observable ``O``: ``O``, ``O_err``,
    ``O_err_scatter``, ``O_err_within``, ``O_chi2``, ``O_p_value`` and ``O_marks`` (";"-separated marks, empty
    when none). An observable missing from a run's row (a summary older than it, e.g. ``friction``) or not finite
    there is NaN for its state point. Rows are sorted by (model, phi, rate).
    """
    grouped: dict[tuple[str, float, float, float], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        grouped[_state_point(row)].append(row)
    combined = []
    for key in sorted(grouped):
        runs = grouped[key]
        if len(runs) == 1 and "n_seeds" in runs[0]:
            combined.append(runs[0])
            continue
        columns = list(dict.fromkeys(column for run in runs for column in run))
        row = {}
        for column in columns:
            if column in PER_RUN_COLUMNS:
                continue
            column_values = [run.get(column, math.nan) for run in runs]
            if _same(column_values):
                row[column] = column_values[0]
            elif column in HOW_COMPUTED_COLUMNS:
                row[column] = json.dumps([_json_value(value) for value in column_values])
            elif column.startswith("inputs."):
                raise CollapseError(
                    f"results table: the runs of {key[0]} phi = {key[1]:g}, rate = {key[2]:g} differ in {column} "
                    f"({sorted({str(value) for value in column_values})}): they are not seeds of one state point")
            else:
                row[column] = _merged(column_values, column)
        row["n_seeds"] = sum(int(run.get("n_seeds", 1)) for run in runs)
        if any("job_id" in run for run in runs):
            row["job_ids"] = json.dumps([run["job_id"] for run in runs if "job_id" in run])
        seeds = [run["inputs.seed"] for run in runs if "inputs.seed" in run]
        if seeds:
            row["seeds"] = json.dumps(sorted(int(seed) for seed in seeds if seed == seed))
        for observable in COMBINED:
            if observable not in row or f"{observable}_err" not in row:
                continue
            # a run from before an observable existed (friction, correlation_length) lacks it: NaN, so the
            # state point's combined value is NaN rather than a mean of some of its seeds
            values = np.array([float(run.get(observable, math.nan)) for run in runs])
            errors = np.array([float(run.get(f"{observable}_err", math.nan)) for run in runs])
            marks = sorted({mark for run in runs for mark in _seed_marks(run, observable)})
            if not (np.all(np.isfinite(values)) and np.all(np.isfinite(errors)) and np.all(errors >= 0)):
                row.update({observable: math.nan, f"{observable}_err": math.nan})
                continue
            seeds_combined = combine_seeds(values, errors)
            if not seeds_combined.consistent:
                marks.append(MARK_INCONSISTENT)
            row.update({
                observable: seeds_combined.mean, f"{observable}_err": seeds_combined.error,
                f"{observable}_err_scatter": seeds_combined.scatter_error,
                f"{observable}_err_within": seeds_combined.within_error,
                f"{observable}_chi2": seeds_combined.chi2, f"{observable}_p_value": seeds_combined.p_value,
                f"{observable}_marks": ";".join(marks),
            })
        if "elastic_energy_per_particle" in row and "elastic_energy" in row and key[3] > 0:
            row["elastic_energy_per_particle"] = row["elastic_energy"] / key[3]
        combined.append(row)
    return combined


def observable_marks(rows: list[dict[str, Any]], observable: str) -> tuple[str, ...]:
    """The marks of ``observable`` at each row (";"-joined, "" for none): a combined row's own ``O_marks``, a single
    run's from its convergence and stationarity records."""
    return tuple(";".join(_seed_marks(row, observable)) for row in rows)


def scaling_data(rows: list[dict[str, Any]], model: str, observable: str) -> ScalingData:
    """The (phi, rate, value, error, marks) of one observable and model, seeds combined."""
    if not rows:
        raise CollapseError("results table: no rows")
    for column in ("phi", "rate", observable, f"{observable}_err"):
        if column not in rows[0]:
            raise CollapseError(f"results table: missing column {column!r}")
    chosen = combine_runs([row for row in rows if model_of(row) == model])
    if not chosen:
        raise CollapseError(f"results table: no rows for model {model!r}")
    sizes = {_state_point(row)[3] for row in chosen}
    if len(sizes) > 1:
        raise CollapseError(f"results table: model {model!r} has several system sizes {sorted(sizes)}; "
                            "collapse one N at a time")
    marks = observable_marks(chosen, observable)
    return ScalingData(
        np.array([float(row["phi"]) for row in chosen]), np.array([float(row["rate"]) for row in chosen]),
        np.array([float(row[observable]) for row in chosen]),
        np.array([float(row[f"{observable}_err"]) for row in chosen]), observable, marks,
    )


def check_dynamics(dynamics: str) -> str:
    if dynamics not in DYNAMICS:
        raise CollapseError(f"dynamics: must be one of {', '.join(DYNAMICS)} (got {dynamics!r})")
    return dynamics


def row_dynamics(row: Mapping[str, Any]) -> str:
    """The dynamics of a table row, "inertial" or "overdamped" ("inertial" for a table without the column)."""
    for column in DYNAMICS_COLUMNS:
        value = row.get(column)
        if isinstance(value, str) and value:
            return check_dynamics(value)
    return "inertial"


def row_dimension(row: Mapping[str, Any]) -> int:
    """The dimension of a table row (3 for a table without the column or with an empty cell); CollapseError for
    a value that is not a whole number."""
    for column in DIMENSION_COLUMNS:
        value = row.get(column)
        if value is None or (isinstance(value, float) and value != value) or value == "":
            continue
        try:
            dimension = float(value)
        except (TypeError, ValueError):
            raise CollapseError(f"a row's {column} is not a number ({value!r})") from None
        if dimension != int(dimension):
            raise CollapseError(f"a row's {column} is not a whole number ({value!r})")
        return int(dimension)
    return 3


def model_system(rows: list[dict[str, Any]], model: str) -> tuple[str, int]:
    """(dynamics, dimension) of one model's rows; CollapseError when the rows mix systems or there are none."""
    systems = {(row_dynamics(row), row_dimension(row)) for row in rows if model_of(row) == model}
    if len(systems) != 1:
        found = ", ".join(f"{dynamics} {dim}D" for dynamics, dim in sorted(systems)) or "no rows"
        raise CollapseError(f"results table: model {model!r} needs one dynamics and dimension (found {found})")
    return systems.pop()


def models_in(rows: list[dict[str, Any]]) -> list[str]:
    return sorted({model_of(row) for row in rows})
