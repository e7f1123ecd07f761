"""The ladder of steps at phi = 0.652, gamma = 1e-2 (overdamped Hertz, N = 500): do the long-time means move with dt?

One run per step, 1, 0.66 and 0.33 times the reference step drag / k_eff / 20 (k_eff at delta_ref = 0.01 d), each
with the same strains and seed (dt-*.toml beside this file; ../README.md, "A ladder of steps at gamma = 1e-2").
Explicit Euler is first order, so a step bias of the long-time mean goes as O = O_0 + c dt to leading order. For
S, P_zz, T and xi this writes ``ladder.csv``: per run its mean and stated error (jamrheo's summary: emcee's
integrated autocorrelation time, marked when unconverged) and its ratio to the finest run's; and per observable
``ladder_fit.csv``: chi^2 of "no step effect" (a constant through the runs) with its p-value, and the weighted
straight line in dt with its slope over its error and its intercept O_0 (the dt -> 0 extrapolation), with the
reference step's relative bias c dt_ref / O_0 and its error from the fit's covariance (scipy.optimize.curve_fit
with absolute_sigma: the errors are the runs' own).

Usage, from the repository root (reads each finished run's summary.json):

    python docs/results/overdamped-3d-hertz-checks/step-ladder/ladder.py
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from scipy import optimize, stats

HERE = Path(__file__).resolve().parent
#: the reference step of overdamped Hertz (docs/conventions.md)
REFERENCE_STEP = 1.0 / (1.5e4 * 0.01**0.5 * 20)
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature", "correlation_length")


def finished_runs() -> list[dict]:
    runs = []
    for workspace in sorted(HERE.glob("workspace-dt-*")):
        for summary_path in workspace.glob("workspace/*/summary.json"):
            summary = json.loads(summary_path.read_text())
            dt = float(summary["inputs"]["dt"])
            runs.append({"dt": dt, "factor": dt / REFERENCE_STEP, "summary": summary})
    return sorted(runs, key=lambda run: run["dt"])


def main() -> None:
    runs = finished_runs()
    if len(runs) < 2:
        raise SystemExit(f"{len(runs)} finished run(s) of the ladder: at least two are needed")
    finest = runs[0]["summary"]
    rows = []
    for run in runs:
        summary = run["summary"]
        unconverged = set(summary.get("errors_unconverged", []))
        row = {"dt": run["dt"], "factor": round(run["factor"], 4), "steps": summary.get("steps"),
               "engine_seconds": round(summary.get("engine_seconds", math.nan))}
        for name in OBSERVABLES:
            value, error = float(summary[name]), float(summary[f"{name}_err"])
            ratio = value / float(finest[name])
            ratio_error = ratio * math.hypot(error / value, float(finest[f"{name}_err"]) / float(finest[name]))
            row.update({name: value, f"{name}_err": error, f"{name}_unconverged": name in unconverged,
                        f"{name}_over_finest": ratio,
                        f"{name}_over_finest_err": ratio_error if run is not runs[0] else 0.0})
        rows.append(row)
    fits = []
    dt = np.array([run["dt"] for run in runs])
    for name in OBSERVABLES:
        values = np.array([row[name] for row in rows])
        errors = np.array([row[f"{name}_err"] for row in rows])
        weights = errors**-2
        constant = float(np.sum(weights * values) / np.sum(weights))
        chi2_constant = float(np.sum(((values - constant) / errors) ** 2))
        fit = {"observable": name, "n_runs": len(runs), "weighted_mean": constant,
               "chi2_constant": chi2_constant, "p_constant": float(stats.chi2.sf(chi2_constant, len(runs) - 1))}
        if len(runs) >= 3:
            (intercept, slope), covariance = optimize.curve_fit(lambda x, a, b: a + b * x, dt, values,
                                                                sigma=errors, absolute_sigma=True)
            slope_error = math.sqrt(covariance[1, 1])
            bias = slope * REFERENCE_STEP / intercept
            gradient = np.array([-slope * REFERENCE_STEP / intercept**2, REFERENCE_STEP / intercept])
            fit.update({"intercept": intercept, "intercept_err": math.sqrt(covariance[0, 0]), "slope": slope,
                        "slope_err": slope_error, "slope_over_error": slope / slope_error,
                        "reference_step_bias": bias,
                        "reference_step_bias_err": float(math.sqrt(gradient @ covariance @ gradient))})
        fits.append(fit)
    for path, table in ((HERE / "ladder.csv", rows), (HERE / "ladder_fit.csv", fits)):
        columns = list(dict.fromkeys(key for row in table for key in row))
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows({key: (f"{value:.6g}" if isinstance(value, float) else value)
                              for key, value in row.items()} for row in table)
        print(path.read_text())


if __name__ == "__main__":
    main()
