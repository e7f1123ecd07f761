"""What converged errors at every point of `quick` would cost, estimated from its own runs (issue #7).

    python docs/results/quick-checks/low-rate-errors/cost_of_convergence.py

An error counts as converged when its production spans ``statistics.MIN_LENGTH_IN_TAUS`` integrated
autocorrelation times (and its blocking curve has a plateau, which this estimate does not model). From each
point's measured correlation strains (``*_correlation_strain`` of S, P_zz and T in `../../quick/results.csv`)
the production strain a point needs is that many times the slowest of the three; a 3% target (the preset's)
needs production x (relative error / 0.03)^2 by 1/sqrt(n) scaling of the errors, as ``run._needed_factor``
extends. A rerun's cost is the point's ``engine_seconds`` scaled by (transient + new production) / (transient +
old production). The correlation times come from the capped series themselves and are biased low where those
are short, so the costs are lower bounds.

Writes ``cost_of_convergence.csv`` beside this file (one row per point whose S, P_zz or T error is unconverged)
and prints the totals of two ways to converge them:

- converged only: production extended until the errors converge, whatever their size;
- 3% and converged: the preset's target kept, the caps raised to what convergence needs at each rate.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path

from jamrheo.statistics import MIN_LENGTH_IN_TAUS

HERE = Path(__file__).resolve().parent
TABLE = HERE.parents[1] / "quick" / "results.csv"
OUTPUT = HERE / "cost_of_convergence.csv"
OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
TARGET = 0.03


def needs(row: dict[str, str]) -> dict[str, float | str]:
    """One point: the production strain convergence needs, the one a 3% target needs, and the cost of the first."""
    production = float(row["production_strain"])
    converged_strain = max(float(row["inputs.strain"]),
                           MIN_LENGTH_IN_TAUS * max(float(row[f"{name}_correlation_strain"]) for name in OBSERVABLES))
    relative = max(float(row[f"{name}_err"]) / abs(float(row[name])) for name in OBSERVABLES)
    engine = float(row["engine_seconds"])
    transient = float(row["inputs.transient"])
    return {"model": row["model.name"], "phi": float(row["phi"]), "rate": float(row["rate"]),
            "unconverged": " ".join(name for name in OBSERVABLES if name in json.loads(row["errors_unconverged"])),
            "transient": transient, "production_strain": production, "largest_relative_error": relative,
            "strain_converged": converged_strain, "strain_3pct": production * (relative / TARGET) ** 2,
            "engine_seconds": engine, "seconds_per_strain": engine / (transient + production)}


def main() -> None:
    with TABLE.open() as handle:
        table = [needs(row) for row in csv.DictReader(handle)
                 if any(name in json.loads(row["errors_unconverged"]) for name in OBSERVABLES)]
    # the caps of a rerun: at each rate the largest production strain that convergence needs there
    caps = {rate: max(float(point["strain_converged"]) for point in table if point["rate"] == rate)
            for rate in {float(point["rate"]) for point in table}}
    for point in table:
        rate, transient = float(point["rate"]), float(point["transient"])
        per_strain = float(point["seconds_per_strain"])
        converged = float(point["strain_converged"])
        with_target = min(caps[rate], max(converged, float(point["strain_3pct"])))
        point["seconds_converged"] = per_strain * (transient + converged)
        point["seconds_3pct_and_converged"] = per_strain * (transient + with_target)
    with tempfile.NamedTemporaryFile("w", dir=HERE, delete=False, suffix=".tmp", newline="") as handle:
        writer = csv.DictWriter(handle, list(table[0]))
        writer.writeheader()
        writer.writerows({key: f"{value:.4g}" if isinstance(value, float) else value for key, value in point.items()}
                         for point in table)
    os.replace(handle.name, OUTPUT)
    spent = sum(float(point["engine_seconds"]) for point in table) / 3600
    print(f"{len(table)} points with an unconverged S, P_zz or T error; their runs took {spent:.1f} core-h")
    print("caps convergence needs: "
          + ", ".join(f"gamma = {rate:.3g}: {cap:.1f}" for rate, cap in sorted(caps.items())))
    for key, label in (("seconds_converged", "converged only"), ("seconds_3pct_and_converged", "3% and converged")):
        total = sum(float(point[key]) for point in table) / 3600
        print(f"rerun, {label}: {total:.1f} core-h (a lower bound; {total - spent:+.1f} on what they took)")


if __name__ == "__main__":
    main()
