"""The runs of phi = 0.652, gamma = 1e-3 (overdamped Hertz, N = 500) against each other and against their errors.

The runs of this point (three at the reference step, three under the overlap rule, one at 0.66x and the 0.33x
runs, each at its own step throughout) do not all agree within the errors they state (../README.md, top; written
first for the four runs of "Independent runs" there). Is each stated error what other estimators of the same
series give? If part of the variance of a run's mean sat in a mode slower than its error estimator sees, but
within the run, estimators with another reach would show it (none sees a mode slower than the run itself). For
S, P_zz and T over each run's production this prints the stated error (sigma sqrt(tau / n), tau from emcee's
integrated_time with Sokal's window c = 5: jamrheo.statistics), and beside it, as ratios to it:

- ``pymbar``: sigma sqrt(g / n) with g the statistical inefficiency of pymbar.timeseries (Chodera's estimator,
  which sums the autocorrelation function up to its first zero crossing instead of a window in tau);
- ``batch 5``, ``batch 10``: the standard error of the means of 5 or 10 equal consecutive batches (batch means:
  they see every mode up to the batch length, but each has only 4 or 9 degrees of freedom, so a ratio
  scatters by about 35% or 24% for one run);
- ``blocking``: the blocking estimate (Flyvbjerg-Petersen) at its last level, jamrheo's convergence test.

It also writes the comparison between the runs (``between_runs.csv``): per observable, ξ included, the weighted
mean, chi^2 about it with its p-value, and the runs' standard deviation over their mean stated error, of all the
runs, of the reference-step runs alone, of the overlap-rule runs alone, of every run at 0.63-0.76x the
reference step (the rule's and small-step's) and of the 0.33x runs (tiny-step's, not pooled with the 0.63-0.76x
ones; each group once there are two); and each other run, and the weighted means of the overlap-rule, 0.63-0.76x
and 0.33x groups, against the reference runs' mean (``against_reference.csv``: ratio and z); each 0.33x run (and
their weighted mean once there are two) against the 0.63-0.76x group's (``against_smaller_step.csv``); and the
weighted straight line O = O_0 + c dt through every run at its production step (``step_line.csv``, with chi^2 and
the reference step's bias c dt_ref / O_0; jamrheo.statistics.step_line).

Usage, from the repository root (reads the committed timeseries.h5 and summary.json of each finished run, writes
the CSV files beside this file and prints them):

    python docs/results/overdamped-3d-hertz-checks/replicas/within_run_errors.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from pymbar import timeseries

from jamrheo import io
from jamrheo.statistics import blocking_estimate, integrated_autocorrelation_time, step_line, weighable, weighted_mean

HERE = Path(__file__).resolve().parent
#: where the finished runs of the point are, and how each is named: seed 1 at the reference step (time-step/),
#: seed 1 under the overlap rule (the preset's; independent of the first after its switch at strain 1, since the
#: two differ by 1% in S at strain 1.08: ../README.md), seeds 2 and 3 at the reference
#: step (replicas/) and under the overlap rule (../overlap-replicas/), seed 4 at the rule's step throughout
#: (../small-step/), seeds 5 and 6 at 0.33x the reference step throughout (../tiny-step/)
WORKSPACES = {
    "time-step": HERE.parent / "time-step" / "workspace" / "workspace",
    "preset": HERE.parents[1] / "overdamped-3d-hertz" / "workspace" / "workspace",
    "replicas": HERE / "workspace" / "workspace",
    "overlap-replicas": HERE.parent / "overlap-replicas" / "workspace" / "workspace",
    "small-step": HERE.parent / "small-step" / "workspace" / "workspace",
    "tiny-step": HERE.parent / "tiny-step" / "workspace" / "workspace",
}
#: the reference step of overdamped Hertz, drag / k_eff / 20 with k_eff linearised at delta_ref = 0.01 d
#: (docs/conventions.md); a reference-rule run with a smaller ``dt`` is named by its fixed step instead
REFERENCE_STEP = 1.0 / (1.5e4 * 0.01**0.5 * 20)
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature", "correlation_length")
#: the production series the within-run estimates read, one group per run (committed; the stores' timeseries.h5
#: are not)
PRODUCTION_FILE = HERE / "production_series.h5"
SERIES = OBSERVABLES[:3]


def finished_runs() -> list[tuple[str, Path]]:
    """(label, job folder) of every finished run of phi = 0.652, gamma = 1e-3 (N = 500, overdamped Hertz)."""
    found = []
    for place, workspace in WORKSPACES.items():
        for job in sorted(workspace.iterdir()) if workspace.is_dir() else []:
            point = json.loads((job / "signac_statepoint.json").read_text())
            if point.get("phi") != 0.652 or point.get("rate") != 1e-3 or not (job / "summary.json").exists():
                continue
            if point.get("dt_rule") == "overlap":
                rule = "overlap rule"
            elif point["dt"] < 0.99 * REFERENCE_STEP:
                rule = f"fixed step {point['dt']:.3g}"
            else:
                rule = "reference step"
            found.append((f"seed {point['seed']}, {rule} ({place})", job))
    return found


def between_runs(summaries: dict[str, dict[str, float]], group: str) -> list[dict[str, Any]]:
    """Per observable: the error-weighted mean of the runs, chi^2 about it and its p-value (runs - 1 degrees of
    freedom, scipy), and the runs' standard deviation over their mean stated error."""
    rows = []
    for name in OBSERVABLES:
        values = np.array([summary[name] for summary in summaries.values()])
        errors = np.array([summary[f"{name}_err"] for summary in summaries.values()])
        if not (values.size > 1 and weighable(values, errors)):
            # a run with too few correlation blocks has xi NaN (run.py): its row says so rather than stop the script.
            # On purpose one such run blanks its group's xi (a mean over some of a group's runs would be another
            # group), and a group of one run has no scatter to test (its run is read alone in against())
            rows.append({"runs": group, "observable": name, "n_runs": values.size,
                         **dict.fromkeys(("weighted_mean", "weighted_mean_err", "chi2", "p_value",
                                          "scatter_over_error"), float("nan"))})
            continue
        combined = weighted_mean(values, errors)
        rows.append({"runs": group, "observable": name, "n_runs": values.size, "weighted_mean": combined.mean,
                     "weighted_mean_err": combined.error, "chi2": combined.chi2, "p_value": combined.p_value,
                     "scatter_over_error": float(values.std(ddof=1) / errors.mean())})
    return rows


def against(summary: dict[str, float], reference: list[dict[str, Any]], label: str,
            column: str = "over_reference_mean") -> list[dict[str, Any]]:
    """Per observable: one run over the weighted mean of ``reference`` (rows of ``between_runs``) in ``column``,
    with the error of the ratio and z = (run - mean) / sqrt(err_run^2 + err_mean^2)."""
    rows = []
    for row in reference:
        name, mean, mean_err = row["observable"], row["weighted_mean"], row["weighted_mean_err"]
        value, error = summary[name], summary[f"{name}_err"]
        ratio = value / mean
        rows.append({"run": label, "observable": name, column: ratio,
                     f"{column}_err": ratio * float(np.hypot(error / value, mean_err / mean)),
                     "z": (value - mean) / float(np.hypot(error, mean_err))})
    return rows


def group_mean(rows: list[dict[str, Any]]) -> dict[str, float]:
    """A group's weighted means (rows of ``between_runs``) as a summary of one run, for ``against``."""
    return {key: row[column] for row in rows
            for key, column in ((row["observable"], "weighted_mean"),
                                (f"{row['observable']}_err", "weighted_mean_err"))}


def lines_in_step(summaries: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Per observable: the weighted line O = O_0 + c dt through every run at its production step
    (``jamrheo.statistics.step_line``), with the reference step's relative bias c dt_ref / O_0."""
    rows = []
    dt = [summary["dt"] for summary in summaries.values()]
    for name in OBSERVABLES:
        values = [summary[name] for summary in summaries.values()]
        errors = [summary[f"{name}_err"] for summary in summaries.values()]
        if not weighable(values, errors):
            continue  # xi of a run with too few correlation blocks (between_runs says so)
        line = step_line(dt, values, errors, REFERENCE_STEP)
        rows.append({"observable": name, "n_runs": len(dt), "intercept": line.intercept,
                     "intercept_err": line.intercept_err, "slope": line.slope, "slope_err": line.slope_err,
                     "chi2_line": line.chi2, "dof": line.dof,
                     "p_line": line.p_value, "reference_step_bias": line.reference_bias,
                     "reference_step_bias_err": line.reference_bias_err})
    return rows


def same_series(first: dict[str, dict[str, np.ndarray]], second: dict[str, dict[str, np.ndarray]]) -> bool:
    return first.keys() == second.keys() and all(
        first[label].keys() == second[label].keys()
        and all(np.array_equal(first[label][name], second[label][name]) for name in first[label])
        for label in first)


def production_series(runs: list[tuple[str, Path]]) -> dict[str, dict[str, np.ndarray]]:
    """S, P_zz and T over each run's production: from the runs' timeseries.h5 where they are (the stores keep
    them out of git), saved then to PRODUCTION_FILE (committed) when they differ from it; else from it."""
    saved: dict[str, dict[str, np.ndarray]] = {}
    if PRODUCTION_FILE.exists():
        with h5py.File(PRODUCTION_FILE, "r") as handle:
            saved = {label: {name: group[name][()] for name in SERIES} for label, group in handle.items()}
    kept = {label: dict(series) for label, series in saved.items()}
    found = False
    for label, job in runs:
        if not (job / "timeseries.h5").exists():
            continue
        found = True
        summary = json.loads((job / "summary.json").read_text())
        with h5py.File(job / "timeseries.h5", "r") as handle:
            # the production is the run's last n_samples samples (the transient's come first)
            kept[label] = {name: handle[name][()][-int(summary["n_samples"]):] for name in SERIES}
    if found and not same_series(kept, saved):
        with io.atomic_path(PRODUCTION_FILE) as temporary, h5py.File(temporary, "w") as handle:
            for label, series in kept.items():
                group = handle.create_group(label)
                for name, values in series.items():
                    group.create_dataset(name, data=values, compression="gzip", shuffle=True)
    return kept


def batch_error(values: np.ndarray, batches: int) -> float:
    length = values.size // batches
    means = values[: length * batches].reshape(batches, length).mean(axis=1)
    return float(means.std(ddof=1) / np.sqrt(batches))


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    io.write_csv(path, rows, list(rows[0]), float_format=".4g")
    print(path.read_text())


def main() -> int:
    runs = finished_runs()
    if len(runs) < 2:
        print("fewer than two finished runs found", file=sys.stderr)
        return 1
    within = []
    productions = production_series(runs)
    for label, job in runs:
        summary = json.loads((job / "summary.json").read_text())
        if label not in productions:
            continue
        for name, values in productions[label].items():
            tau = integrated_autocorrelation_time(values)
            stated = float(values.std(ddof=1) * np.sqrt(tau / values.size))
            inefficiency = float(timeseries.statistical_inefficiency(values))
            within.append({
                "run": label, "observable": name, "mean": float(values.mean()), "stated_error": stated,
                "summary_error": summary[f"{name}_err"], "n_over_tau": values.size / tau,
                "pymbar": float(values.std(ddof=1) * np.sqrt(inefficiency / values.size)) / stated,
                "batch_5": batch_error(values, 5) / stated, "batch_10": batch_error(values, 10) / stated,
                "blocking": blocking_estimate(values).error / stated,
            })
    write_csv(HERE / "within_run_errors.csv", within)
    summaries = {label: json.loads((job / "summary.json").read_text()) for label, job in runs}
    reference = {label: summary for label, summary in summaries.items() if "reference step" in label}
    reference_rows = between_runs(reference, "reference step")
    rule = {label: summary for label, summary in summaries.items() if "overlap rule" in label}
    rule_rows = between_runs(rule, "overlap rule") if len(rule) > 1 else []
    # every run at 0.63-0.76x the reference step: the rule's and small-step's (tiny-step's 0.33x is compared with
    # them, not pooled)
    smaller = {label: summary for label, summary in summaries.items()
               if label not in reference and "(tiny-step)" not in label}
    smaller_rows = between_runs(smaller, "smaller step") if len(smaller) > 1 else []
    finest = {label: summary for label, summary in summaries.items() if "(tiny-step)" in label}
    finest_rows = between_runs(finest, "0.33x step") if len(finest) > 1 else []
    write_csv(HERE / "between_runs.csv",
              between_runs(summaries, "all") + reference_rows + rule_rows + smaller_rows + finest_rows)
    compared = [row for label, summary in summaries.items() if label not in reference
                for row in against(summary, reference_rows, label)]
    for group, rows in (("overlap rule", rule_rows), ("smaller step", smaller_rows), ("0.33x step", finest_rows)):
        if rows:  # the group's weighted mean against the reference runs'
            compared += against(group_mean(rows), reference_rows,
                                f"{group}: weighted mean of {rows[0]['n_runs']} runs")
    write_csv(HERE / "against_reference.csv", compared)
    # the 0.33x runs against the 0.63-0.76x group: a first-order step bias would put them lower still
    against_smaller = [row for label, summary in finest.items()
                       for row in against(summary, smaller_rows, label, "over_smaller_step_mean")]
    if finest_rows:
        against_smaller += against(group_mean(finest_rows), smaller_rows,
                                   f"0.33x step: weighted mean of {len(finest)} runs", "over_smaller_step_mean")
    if against_smaller and smaller_rows:
        write_csv(HERE / "against_smaller_step.csv", against_smaller)
    if len({summary["dt"] for summary in summaries.values()}) > 1:
        write_csv(HERE / "step_line.csv", lines_in_step(summaries))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
