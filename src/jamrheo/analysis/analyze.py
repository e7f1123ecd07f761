"""``jamrheo analyze``: exponents of every observable and model, next to Hatano's Table I."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo import io
from jamrheo.analysis.collapse import CollapseError, CollapseFit, bagnold_slope, fit_collapse, stability_scan
from jamrheo.analysis.table import OBSERVABLES, models_in, read_table, scaling_data

#: Hatano, Table I: (a, a_err, b, b_err) with a = y_Phi (or y'_Phi, x_Phi) and b = y_Phi / y_gamma (etc.).
PAPER_TABLE_I: dict[tuple[str, str], tuple[float, float, float, float]] = {
    ("linear", "shear_stress"): (1.2, 0.1, 1.9, 0.1),
    ("linear", "pressure_zz"): (1.2, 0.1, 2.1, 0.2),
    ("linear", "temperature"): (2.5, 0.2, 1.9, 0.2),
    ("hertz", "shear_stress"): (1.8, 0.1, 2.4, 0.1),
    ("hertz", "pressure_zz"): (1.8, 0.1, 2.4, 0.1),
    ("hertz", "temperature"): (3.2, 0.2, 2.4, 0.2),
}
CSV_COLUMNS = (
    "observable", "model", "a", "a_err", "b", "b_err", "phi_j", "phi_j_err", "quality", "n_points",
    "y_gamma", "y_gamma_err", "beta", "beta_err", "correction_c", "correction_c_err", "correction_omega",
    "correction_omega_err", "paper_a", "paper_a_err", "paper_b", "paper_b_err",
)


@dataclass
class AnalysisOptions:
    phi_j: float = 0.646
    fit_phi_j: bool = False
    bootstrap: int = 100
    seed: int = 0
    stability: bool = True
    resample: str = "errors"
    correction: bool = False


def _or_nan(value: float | None) -> float:
    return math.nan if value is None else value


def _row(model: str, fit: CollapseFit) -> dict[str, Any]:
    paper = PAPER_TABLE_I.get((model, fit.observable), (math.nan,) * 4)
    return {
        "observable": fit.observable, "model": model, "a": fit.a, "a_err": fit.a_err, "b": fit.b, "b_err": fit.b_err,
        "phi_j": fit.phi_j, "phi_j_err": fit.phi_j_err if fit.phi_j_err is not None else math.nan,
        "quality": fit.quality, "n_points": fit.n_points, "y_gamma": fit.y_gamma, "y_gamma_err": fit.y_gamma_err,
        "beta": fit.beta, "beta_err": fit.beta_err,
        "correction_c": _or_nan(fit.correction_amplitude), "correction_c_err": _or_nan(fit.correction_amplitude_err),
        "correction_omega": _or_nan(fit.correction_exponent),
        "correction_omega_err": _or_nan(fit.correction_exponent_err),
        "paper_a": paper[0], "paper_a_err": paper[1], "paper_b": paper[2], "paper_b_err": paper[3],
    }


def analyze_table(table: Path, out_dir: Path, options: AnalysisOptions) -> dict[str, Any]:
    """Fit every (model, observable) of ``table``; write ``exponents.json`` and ``exponents.csv`` to ``out_dir``.

    A (model, observable) that cannot be collapsed is reported under ``errors`` with the reason.
    """
    rows = read_table(table)
    results: list[dict[str, Any]] = []
    errors: list[str] = []
    stability: dict[str, list[dict[str, float]]] = {}
    bagnold: dict[str, dict[str, float]] = {}
    for model in models_in(rows):
        for observable in OBSERVABLES:
            try:
                data = scaling_data(rows, model, observable)
                fit = fit_collapse(data, options.phi_j, options.fit_phi_j, options.bootstrap, options.seed,
                                   resample=options.resample, correction=options.correction)
            except CollapseError as error:
                errors.append(f"{model} {observable}: {error}")
                continue
            results.append(_row(model, fit))
            if options.stability:
                stability[f"{model}/{observable}"] = stability_scan(data, fit.phi_j, start=(fit.a, fit.b))
            if observable == "shear_stress":
                lowest = data.phi == data.phi.min()
                try:
                    slope, slope_err = bagnold_slope(data.rate[lowest], data.value[lowest], data.error[lowest])
                    bagnold[model] = {"phi": float(data.phi.min()), "slope": slope, "slope_err": slope_err}
                except CollapseError as error:
                    errors.append(f"{model} Bagnold: {error}")
    if not results:
        raise CollapseError("no observable could be collapsed: " + "; ".join(errors))
    payload = {
        "table": str(table), "options": vars(options), "exponents": results, "stability": stability,
        "bagnold": bagnold, "errors": errors,
        "notation": "O = |Phi|^a F(gamma/|Phi|^b), Phi = phi_J - phi; a = y_Phi, b = y_Phi/y_gamma; "
                    "y_gamma = a/b; Olsson-Teitel beta = b - a; quality: Houdayer-Hartmann S (~1 is ideal)",
    }
    io.write_json(out_dir / "exponents.json", _finite_or_none(payload))
    with io.atomic_path(out_dir / "exponents.csv") as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        writer.writerows(results)
    return payload


def _finite_or_none(value: Any) -> Any:
    """JSON has no NaN: write null instead."""
    if isinstance(value, dict):
        return {key: _finite_or_none(inner) for key, inner in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(inner) for inner in value]
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return None
    return value


def format_table(payload: dict[str, Any]) -> str:
    """Our exponents beside Hatano's Table I, as plain text."""
    lines = [f"{'observable':<13} {'model':<7} {'a (this work)':>16} {'a (Table I)':>12} {'b (this work)':>16} "
             f"{'b (Table I)':>12} {'quality':>8} {'points':>6}"]
    for row in payload["exponents"]:
        def with_error(value: float, error: float | None) -> str:
            return f"{value:.3f} ± {error:.3f}" if error is not None and math.isfinite(error) else f"{value:.3f}"

        lines.append(
            f"{row['observable']:<13} {row['model']:<7} {with_error(row['a'], row['a_err']):>16} "
            f"{with_error(row['paper_a'], row['paper_a_err']):>12} {with_error(row['b'], row['b_err']):>16} "
            f"{with_error(row['paper_b'], row['paper_b_err']):>12} {row['quality']:>8.2f} {row['n_points']:>6}"
        )
    for model, check in payload["bagnold"].items():
        lines.append(f"Bagnold check, {model}, phi = {check['phi']:g}: d log S / d log gamma = "
                     f"{check['slope']:.3f} ± {check['slope_err']:.3f} (Bagnold: 2)")
    lines += [f"not collapsed: {error}" for error in payload["errors"]]
    return "\n".join(lines)
