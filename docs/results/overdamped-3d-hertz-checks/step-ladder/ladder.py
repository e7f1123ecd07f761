"""A ladder of steps: do the long-time means of one state point move with dt?

By default the ladder beside this file, phi = 0.652, gamma = 1e-2 (overdamped Hertz, N = 500): runs at 1, 0.66
and 0.33 times the reference step drag / k_eff / 20 (k_eff at delta_ref = 0.01 d), seeds 1-3, each with the same
strains (dt-*.toml beside this file; ../README.md, "A ladder of steps at gamma = 1e-2"). ``--folder`` and
``--reference-step`` read another ladder laid out alike (its campaigns' workspaces ``workspace-dt-*``), e.g.
the overdamped linear one of ../../overdamped-3d-checks/step-ladder/.
Explicit Euler is first order, so a step bias of a long-time mean goes as O = O_0 + c dt to leading order. For S,
P_zz, T and xi this writes

- ``ladder_runs.csv``: each run's mean and stated error (its summary: emcee's integrated autocorrelation time;
  ``*_unconverged`` where the run marked it);
- ``ladder.csv``: per step, the error-weighted mean over its seeds, chi^2 of the seeds about it (p-value), and its
  ratio to the finest step's mean with z = (mean - finest) / sqrt(err^2 + err_finest^2);
- ``ladder_paired.csv``: per step and observable, each seed's run over the same seed's run at the finest step,
  and the mean of those ratios with its standard error from their scatter over the seeds (n - 1 degrees of
  freedom; Student's t for the two-sided p of "ratio 1"). Runs of one seed share their placement, and at this
  density the seeds' means differ by more than their stated errors, so the paired ratios remove a seed's lasting
  offset that the per-step means carry;
- ``ladder_fit.csv``: per observable, chi^2 of "no step effect" (one constant through every run) with its
  p-value, and the weighted straight line in dt through every run (jamrheo.statistics.step_line: the errors are
  the runs' own), its slope over its error, its intercept O_0 (the dt -> 0
  extrapolation) and the reference step's relative bias c dt_ref / O_0 with its error from the fit's covariance.

Usage, from the repository root (reads each finished run's summary.json, writes the tables into the folder):

    python docs/results/overdamped-3d-hertz-checks/step-ladder/ladder.py
    python docs/results/overdamped-3d-hertz-checks/step-ladder/ladder.py \
        --folder docs/results/overdamped-3d-checks/step-ladder --reference-step 5e-4
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from jamrheo import io
from jamrheo.statistics import WeightedMean, step_line, weighable, weighted_mean

HERE = Path(__file__).resolve().parent
#: the reference step of overdamped Hertz (docs/conventions.md), the default ladder's
HERTZ_REFERENCE_STEP = 1.0 / (1.5e4 * 0.01**0.5 * 20)
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature", "correlation_length")


def finished_runs(folder: Path, reference_step: float) -> list[dict[str, Any]]:
    runs = []
    for summary_path in folder.glob("workspace-dt-*/workspace/*/summary.json"):
        summary = json.loads(summary_path.read_text())
        unconverged = set(summary.get("errors_unconverged", []))
        row: dict[str, Any] = {"dt": float(summary["inputs"]["dt"]), "seed": summary["inputs"]["seed"]}
        row["factor"] = round(row["dt"] / reference_step, 4)
        row.update({"steps": summary.get("steps"), "engine_seconds": round(summary.get("engine_seconds", math.nan))})
        for name in OBSERVABLES:
            row.update({name: float(summary[name]), f"{name}_err": float(summary[f"{name}_err"]),
                        f"{name}_unconverged": name in unconverged})
        runs.append(row)
    return sorted(runs, key=lambda run: (run["dt"], run["seed"]))


def weighted_or_nan(values: Any, errors: Any) -> WeightedMean:
    """``weighted_mean``, or NaN throughout where a run has no usable value or error (xi is NaN for a run with too
    few correlation blocks, run.py): that observable's rows say so instead of stopping the script."""
    if not weighable(values, errors):
        return WeightedMean(math.nan, math.nan, math.nan, len(values) - 1, math.nan)
    return weighted_mean(values, errors)


def per_step(runs: list[dict[str, Any]], reference_step: float) -> list[dict[str, Any]]:
    steps = sorted({run["dt"] for run in runs})
    means: dict[float, dict[str, WeightedMean]] = {}
    for dt in steps:
        chosen = [run for run in runs if run["dt"] == dt]
        means[dt] = {name: weighted_or_nan([run[name] for run in chosen], [run[f"{name}_err"] for run in chosen])
                     for name in OBSERVABLES}
    rows = []
    finest = means[steps[0]]
    for dt in steps:
        row: dict[str, Any] = {"dt": dt, "factor": round(dt / reference_step, 4),
                               "seeds": " ".join(str(run["seed"]) for run in runs if run["dt"] == dt)}
        for name in OBSERVABLES:
            combined = means[dt][name]
            mean, error, chi2, p_value = combined.mean, combined.error, combined.chi2, combined.p_value
            base, base_error = finest[name].mean, finest[name].error
            row.update({name: mean, f"{name}_err": error, f"{name}_seeds_chi2": chi2, f"{name}_seeds_p": p_value,
                        f"{name}_over_finest": mean / base,
                        f"{name}_over_finest_err": mean / base * math.hypot(error / mean, base_error / base)
                        if dt != steps[0] else 0.0,
                        f"{name}_z": (mean - base) / math.hypot(error, base_error) if dt != steps[0] else 0.0})
        rows.append(row)
    return rows


def paired(runs: list[dict[str, Any]], reference_step: float) -> list[dict[str, Any]]:
    steps = sorted({run["dt"] for run in runs})
    finest = {run["seed"]: run for run in runs if run["dt"] == steps[0]}
    rows = []
    for dt in steps[1:]:
        pairs = [(run, finest[run["seed"]]) for run in runs if run["dt"] == dt and run["seed"] in finest]
        if not pairs:
            continue
        for name in OBSERVABLES:
            ratios = np.array([run[name] / base[name] for run, base in pairs])
            stated = np.array([ratio * math.hypot(run[f"{name}_err"] / run[name], base[f"{name}_err"] / base[name])
                               for ratio, (run, base) in zip(ratios, pairs, strict=True)])
            row: dict[str, Any] = {"dt": dt, "factor": round(dt / reference_step, 4), "observable": name,
                                   "seeds": " ".join(str(run["seed"]) for run, _ in pairs),
                                   "ratios": " ".join(f"{ratio:.4f}" for ratio in ratios),
                                   "mean_ratio": float(ratios.mean()),
                                   "mean_stated_error": float(np.sqrt(np.sum(stated**2)) / ratios.size)}
            if ratios.size > 1:
                error = float(ratios.std(ddof=1) / math.sqrt(ratios.size))
                t = (row["mean_ratio"] - 1.0) / error
                row.update({"mean_ratio_err": error, "t": t,
                            "p_ratio_1": float(2 * stats.t.sf(abs(t), ratios.size - 1))})
            rows.append(row)
    return rows


def fits(runs: list[dict[str, Any]], reference_step: float) -> list[dict[str, Any]]:
    dt = np.array([run["dt"] for run in runs])
    rows = []
    for name in OBSERVABLES:
        values = np.array([run[name] for run in runs])
        errors = np.array([run[f"{name}_err"] for run in runs])
        constant_fit = weighted_or_nan(values, errors)
        constant, constant_error = constant_fit.mean, constant_fit.error
        chi2, p_value = constant_fit.chi2, constant_fit.p_value
        row: dict[str, Any] = {"observable": name, "n_runs": len(runs), "n_steps": len(set(dt)),
                               "weighted_mean": constant, "weighted_mean_err": constant_error,
                               "chi2_constant": chi2, "p_constant": p_value}
        if len(set(dt)) >= 2 and len(runs) >= 3 and math.isfinite(constant):
            line = step_line(dt, values, errors, reference_step)
            row.update({"intercept": line.intercept, "intercept_err": line.intercept_err, "slope": line.slope,
                        "slope_err": line.slope_err, "slope_over_error": line.slope / line.slope_err,
                        "chi2_line": line.chi2, "p_line": line.p_value, "reference_step_bias": line.reference_bias,
                        "reference_step_bias_err": line.reference_bias_err})
        rows.append(row)
    return rows


def write(path: Path, table: list[dict[str, Any]]) -> None:
    io.write_csv(path, table, float_format=".6g")
    print(path.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, default=HERE, help="the ladder's folder (default: this script's)")
    parser.add_argument("--reference-step", type=float, default=HERTZ_REFERENCE_STEP,
                        help="the step the factors are relative to (default: overdamped Hertz's)")
    arguments = parser.parse_args()
    folder, reference_step = arguments.folder.resolve(), arguments.reference_step
    if not reference_step > 0:
        raise SystemExit(f"--reference-step: must be > 0 (got {reference_step})")
    runs = finished_runs(folder, reference_step)
    if len({run["dt"] for run in runs}) < 2:
        raise SystemExit(f"{len(runs)} finished run(s) of the ladder in {folder}, at fewer than two steps: "
                         "nothing to compare")
    write(folder / "ladder_runs.csv", runs)
    write(folder / "ladder.csv", per_step(runs, reference_step))
    write(folder / "ladder_paired.csv", paired(runs, reference_step))
    write(folder / "ladder_fit.csv", fits(runs, reference_step))


if __name__ == "__main__":
    main()
