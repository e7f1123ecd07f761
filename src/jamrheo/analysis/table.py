"""Results tables (``results.csv`` / ``.parquet`` of a campaign, or any table with the same columns).

Required columns: ``phi``, ``rate``, a model column (``model`` or ``inputs.model``), and for each analysed
observable ``O`` in {shear_stress, pressure_zz, temperature} the columns ``O`` and ``O_err``. Rows of the
same (model, phi, rate), e.g. several seeds, are combined into their mean with error
sqrt(sum err**2) / n. Optional metadata columns used by the report: ``inputs.n``, ``inputs.strain``,
``inputs.transient``, ``dt``, ``inputs.seed``, ``jamrheo_version``.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import CollapseError, ScalingData

OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
MODEL_COLUMNS = ("model", "inputs.model")


def read_table(path: Path) -> list[dict[str, Any]]:
    """Rows of a CSV or Parquet table as dicts (numbers parsed where they parse)."""
    if not path.exists():
        raise CollapseError(f"{path}: no such results table (run `jamrheo sweep` first)")
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_table(path).to_pylist())
    with open(path, newline="") as handle:
        return [{key: _number(value) for key, value in row.items()} for row in csv.DictReader(handle)]


def _number(text: str | None) -> Any:
    if text is None or text == "":
        return math.nan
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


def scaling_data(rows: list[dict[str, Any]], model: str, observable: str) -> ScalingData:
    """The (phi, rate, value, error) of one observable and model, seeds combined."""
    if not rows:
        raise CollapseError("results table: no rows")
    for column in ("phi", "rate", observable, f"{observable}_err"):
        if column not in rows[0]:
            raise CollapseError(f"results table: missing column {column!r}")
    grouped: dict[tuple[float, float], list[tuple[float, float]]] = defaultdict(list)
    for row in rows:
        if model_of(row) == model:
            grouped[(float(row["phi"]), float(row["rate"]))].append(
                (float(row[observable]), float(row[f"{observable}_err"]))
            )
    if not grouped:
        raise CollapseError(f"results table: no rows for model {model!r}")
    keys = sorted(grouped)
    values = [np.mean([v for v, _ in grouped[key]]) for key in keys]
    errors = [math.sqrt(sum(e * e for _, e in grouped[key])) / len(grouped[key]) for key in keys]
    return ScalingData(np.array([k[0] for k in keys]), np.array([k[1] for k in keys]),
                       np.array(values), np.array(errors), observable)


def models_in(rows: list[dict[str, Any]]) -> list[str]:
    return sorted({model_of(row) for row in rows})
