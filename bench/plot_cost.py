"""Cost per particle-step against N of jamrheo and LAMMPS, from the JSON files of ``bench_engine.py --out``.

    python bench/plot_cost.py timings.json [more.json ...] --out cost_per_particle_step

Plots core-nanoseconds per particle-step, cores / (steps per second * N), of each code at its best skin (the skin
of its highest median, as ``bench_engine.py`` compares them), one line per code and core count, the spread of the
repeats as error bars (smallest to largest); writes PNG and PDF. Several files add sizes (each file's sizes should
come from one run, so that one machine load hits both codes).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def best_timings(records: list[dict]) -> dict[tuple[str, int], list[tuple[int, float, float, float]]]:
    """{(code, cores): [(N, median, fastest, slowest) core-ns per particle-step, at that code's best skin]}."""
    by_point: dict[tuple[str, int, int], list[tuple[float, list[float]]]] = {}
    for record in records:
        for timing in record["timings"]:
            for code in ("jamrheo", "lammps"):
                rates = timing[f"{code}_steps_per_second"]
                if rates:
                    key = (code, timing["cores"], timing["n"])
                    by_point.setdefault(key, []).append((statistics.median(rates), rates))
    series: dict[tuple[str, int], list[tuple[int, float, float, float]]] = {}
    for (code, cores, n), candidates in sorted(by_point.items()):
        _, rates = max(candidates, key=lambda candidate: candidate[0])
        costs = [1e9 * cores / (rate * n) for rate in rates]
        series.setdefault((code, cores), []).append((n, statistics.median(costs), min(costs), max(costs)))
    return series


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("timings", type=Path, nargs="+", help="JSON files written by bench_engine.py --out")
    parser.add_argument("--out", type=Path, default=Path("cost_per_particle_step"), help="figure path, no suffix")
    arguments = parser.parse_args()
    records = [json.loads(path.read_text()) for path in arguments.timings]
    series = best_timings(records)
    figure, axis = plt.subplots(figsize=(5.2, 3.8))
    styles = {"jamrheo": "o-", "lammps": "s--"}
    for (code, cores), points in sorted(series.items()):
        sizes = [point[0] for point in points]
        medians = [point[1] for point in points]
        spread = [[point[1] - point[2] for point in points], [point[3] - point[1] for point in points]]
        label = f"{'jamrheo' if code == 'jamrheo' else 'LAMMPS'}, {cores} {'thread' if code == 'jamrheo' else 'rank'}"
        axis.errorbar(sizes, medians, yerr=spread, fmt=styles[code], capsize=2,
                      label=label + ("s" if cores > 1 else ""))
    axis.set_xscale("log")
    axis.set_xlabel("N")
    axis.set_ylabel("core-ns per particle-step")
    axis.set_ylim(bottom=0)
    axis.legend(fontsize=8)
    axis.set_title("linear, φ = 0.64, γ = 10⁻³, dt = 0.002; each code at its best skin", fontsize=8)
    figure.tight_layout()
    for suffix in (".png", ".pdf"):
        figure.savefig(arguments.out.with_suffix(suffix), dpi=130)
    print(f"-> {arguments.out.with_suffix('.png')}, {arguments.out.with_suffix('.pdf')}")


if __name__ == "__main__":
    main()
