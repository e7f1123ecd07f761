"""What converged errors at every point of `quick` would cost, estimated from its own runs (issue #7).

    python docs/results/quick-checks/low-rate-errors/cost_of_convergence.py

An error counts as converged when its production spans ``statistics.MIN_LENGTH_IN_TAUS`` integrated
autocorrelation times (and its blocking curve has a plateau, which this estimate does not model). From each
point's measured correlation strains (``*_correlation_strain`` of S, P_zz and T in `../../quick/results.csv`)
the production strain a point needs is that many times the slowest of the three; a 3% target (the preset's)
needs production x (relative error / 0.03)^2 by 1/sqrt(n) scaling of the errors, as ``run._needed_factor``
extends. A rerun's cost is the point's ``engine_seconds`` scaled by (transient + new production) / (transient +
old production). The correlation times come from the capped series themselves, and the estimator reads low on
series only a few correlation times long (``statistics.integrated_autocorrelation_time``), so the costs are
lower bounds, except where a series drifts (φ = 0.58, `../../quick/README.md`), which makes its τ read high.

Writes ``cost_of_convergence.csv`` beside this file (one row per point of the preset) and prints:

- the points with an unconverged S, P_zz or T error, extended alone until their errors converge, whatever
  their size (jamrheo has no such mode: its extension always aims at ``target_error`` too);
- the same points with the preset's 3% target kept and the caps raised to what convergence needs at each rate;
- the whole preset with those caps and its 3% target: the caps enter every point's state point (``RunConfig
  .identity``), so every point reruns; a point that met its target before the old cap reruns identically, one
  that stopped at the old cap converged but above 3% extends towards the new one.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from jamrheo import io
from jamrheo.statistics import MIN_LENGTH_IN_TAUS

HERE = Path(__file__).resolve().parent
TABLE = HERE.parents[1] / "quick" / "results.csv"
OUTPUT = HERE / "cost_of_convergence.csv"
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
TARGET = 0.03


def needs(row: dict[str, str]) -> dict[str, float | str | bool]:
    """One point: the production strain convergence needs, the one a 3% target needs, and its cost per strain."""
    production = float(row["production_strain"])
    unconverged = [name for name in OBSERVABLES if name in json.loads(row["errors_unconverged"])]
    converged_strain = max(float(row["inputs.strain"]), MIN_LENGTH_IN_TAUS * max(
        float(row[f"{name}_correlation_strain"]) for name in OBSERVABLES)) if unconverged else production
    relative = max(float(row[f"{name}_err"]) / abs(float(row[name])) for name in OBSERVABLES)
    engine = float(row["engine_seconds"])
    transient = float(row["inputs.transient"])
    return {"model": row["model.name"], "phi": float(row["phi"]), "rate": float(row["rate"]),
            "unconverged": " ".join(unconverged), "target_met": row["target_met"] == "True",
            "transient": transient, "production_strain": production, "largest_relative_error": relative,
            "strain_converged": converged_strain, "strain_3pct": production * (relative / TARGET) ** 2,
            "engine_seconds": engine, "seconds_per_strain": engine / (transient + production)}


def main() -> None:
    with TABLE.open() as handle:
        table = [needs(row) for row in csv.DictReader(handle)]
    unconverged = [point for point in table if point["unconverged"]]
    # the caps of a rerun: at each rate the largest production strain that convergence needs there
    caps = {rate: max(float(point["strain_converged"]) for point in unconverged if point["rate"] == rate)
            for rate in {float(point["rate"]) for point in table}}
    for point in table:
        rate, transient = float(point["rate"]), float(point["transient"])
        per_strain = float(point["seconds_per_strain"])
        converged = float(point["strain_converged"])
        with_target = (float(point["production_strain"]) if point["target_met"]
                       else min(caps[rate], max(converged, float(point["strain_3pct"]))))
        point["strain_3pct_and_converged"] = with_target
        point["misses_3pct_at_new_cap"] = float(point["strain_3pct"]) > with_target * (1 + 1e-9)
        point["seconds_converged"] = per_strain * (transient + converged)
        point["seconds_3pct_and_converged"] = per_strain * (transient + with_target)
    io.write_csv(OUTPUT, table, list(table[0]), float_format=".4g")
    def hours(points: list[dict[str, float | str | bool]], key: str) -> float:
        return sum(float(point[key]) for point in points) / 3600

    spent, preset = hours(unconverged, "engine_seconds"), hours(table, "engine_seconds")
    print(f"preset: {len(table)} points, {preset:.1f} core-h of engine time; {len(unconverged)} with an "
          f"unconverged S, P_zz or T error, {spent:.1f} core-h of it")
    print("caps convergence needs: "
          + ", ".join(f"gamma = {rate:.3g}: {cap:.1f}" for rate, cap in sorted(caps.items())))
    for key, label in (("seconds_converged", "until converged"), ("seconds_3pct_and_converged", "3% target kept")):
        print(f"those {len(unconverged)} rerun, {label}: {hours(unconverged, key):.1f} core-h")
    missing = sum(bool(point["misses_3pct_at_new_cap"]) for point in unconverged)
    print(f"  of them {missing} still above 3% at the raised caps")
    identical = sum(bool(point["target_met"]) for point in table)
    print(f"whole preset with the raised caps and the 3% target: {hours(table, 'seconds_3pct_and_converged'):.1f} "
          f"core-h ({identical} points rerun identically, having met the target before the old cap; "
          f"{sum(bool(point['misses_3pct_at_new_cap']) for point in table)} still above 3% at the raised caps)")


if __name__ == "__main__":
    main()
