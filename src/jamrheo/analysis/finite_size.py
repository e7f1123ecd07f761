"""The finite-size check: the same state points at several system sizes N, from one results table per N.

Hatano works at N = 1000 only; whether Table I survives a larger system is the question (issue #11). Given
results tables of campaigns that differ in N (``jamrheo finite-size A.toml B.toml ...``; one table may hold
several sizes), the state points are matched on model, dynamics, dimension, φ and γ
(``analysis.compare.state_key``), and each observable O at every size is set against the same point at the
largest size the tables hold for it, N_ref:

    ratio O(N) / O(N_ref) ± its first-order error,    z = (O(N) − O(N_ref)) / √(σ(N)² + σ(N_ref)²),

and, per (model, dynamics, dimension), observable and pair of sizes, the χ² of the z over the matched points with
its p-value and the error-weighted mean ratio: the verdict of ``analysis.compare`` (``observable_verdict``), so
that "within errors" means the same here as in a dt or strain-window check. Verdicts are kept apart per model
(and dynamics, dimension) because the contact laws need not drift alike, and a pooled mean would hide opposite
drifts. A ratio below 1 means the smaller system has the smaller value. Runs of one point at two sizes are
independent (distinct systems), so errors add in quadrature. A value or error that is not a finite number (a
failed or empty point) leaves that pair out of the verdict and is counted (``left_out``).
"""

from __future__ import annotations

import math
import numbers
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.compare import (
    CONSISTENCY_P,
    ObservableVerdict,
    PointComparison,
    StateKey,
    csv_number_cells,
    is_marked,
    observable_verdict,
    state_key,
    verdict_text,
)
from jamrheo.analysis.table import OBSERVABLES

#: (model, dynamics, dimension): the verdicts' grouping.
System = tuple[str, str, int]


def system_of(key: StateKey) -> System:
    """The (model, dynamics, dimension) of a state point."""
    return key[0], key[1], key[2]


def system_size(row: dict[str, Any]) -> int:
    """N of a results-table row (its ``n`` or ``inputs.n`` column, a positive whole number); CollapseError
    otherwise."""
    for column in ("n", "inputs.n"):
        value = row.get(column)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            continue  # absent here (read_table gives NaN for an empty cell)
        if value >= 1 and float(value).is_integer():
            return int(float(value))
        raise CollapseError(f"results table: {column} = {value!r} is not a system size (a whole number >= 1)")
    raise CollapseError("results table: a row has no system size (an n or inputs.n column)")


@dataclass(frozen=True)
class SizePair:
    """One observable at one state point, at size ``n`` against the reference size ``n_ref`` (the largest held for
    that point); in ``comparison`` A is the point at ``n_ref`` and B the point at ``n``."""

    n: int
    n_ref: int
    comparison: PointComparison
    #: independent runs (seeds) combined in the value at ``n`` and at ``n_ref`` (a table's ``n_seeds``; 1 without)
    seeds: int = 1
    seeds_ref: int = 1

    @property
    def key(self) -> StateKey:
        return self.comparison.key

    @property
    def system(self) -> System:
        return system_of(self.key)

    @property
    def observable(self) -> str:
        return self.comparison.observable


@dataclass(frozen=True)
class SizeVerdict:
    """χ² verdict of one system's (model, dynamics, dimension) observable between two sizes, over the points both
    hold."""

    system: System
    n: int
    n_ref: int
    verdict: ObservableVerdict


@dataclass(frozen=True)
class FiniteSize:
    """Every pair of a point's size with its reference size, the verdicts, and what could not be compared."""

    pairs: list[SizePair]
    verdicts: list[SizeVerdict]
    #: state points found at one size only
    single_size: list[StateKey]
    #: state points whose reference size is below the largest size of their system (missing at that size)
    below_largest: list[tuple[StateKey, int, int]]


def _by_state_and_size(tables: Sequence[tuple[str, Sequence[dict[str, Any]]]]
                       ) -> dict[StateKey, dict[int, dict[str, Any]]]:
    """{state point: {N: row}} of all tables; CollapseError (naming the table) for a second row of one point
    and size."""
    points: dict[StateKey, dict[int, dict[str, Any]]] = defaultdict(dict)
    for name, rows in tables:
        for row in rows:
            key, n = state_key(row), system_size(row)
            if n in points[key]:
                raise CollapseError(f"{name}: a second row for {key} (model, dynamics, dim, phi, rate) at N = {n}; "
                                    "give tables whose seeds are combined (a campaign's results.csv), one row per "
                                    "point and size")
            points[key][n] = row
    return points


def seeds_of(row: dict[str, Any]) -> int:
    """The seeds combined in a results-table row: its ``n_seeds`` (a combined table), else 1 (one run)."""
    value = row.get("n_seeds")
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 1:
        return 1
    return int(float(value))


def _value_and_error(row: dict[str, Any], observable: str, key: StateKey, n: int) -> tuple[float, float]:
    """The observable and its error as floats (NaN where a cell is empty or not a number)."""
    if observable not in row or f"{observable}_err" not in row:
        raise CollapseError(f"{key} at N = {n}: no {observable} / {observable}_err columns")
    numbers = []
    for column in (observable, f"{observable}_err"):
        try:
            numbers.append(float(row[column]))
        except (TypeError, ValueError):
            numbers.append(math.nan)
    return numbers[0], numbers[1]


def finite_size(tables: Sequence[Sequence[dict[str, Any]] | tuple[str, Sequence[dict[str, Any]]]],
                observables: Sequence[str] = OBSERVABLES) -> FiniteSize:
    """Each state point held at two or more sizes, every size against the largest (see the module docstring).

    ``tables``: rows as ``analysis.table.read_table`` returns them, each bare or as (name, rows) so that errors
    name it (any number of tables; a table may hold several sizes). Raises CollapseError when a point appears
    twice at one size, a column is missing, or no point is held at two sizes.
    """
    named = [table if isinstance(table, tuple) else (f"table {number}", table)
             for number, table in enumerate(tables, start=1)]
    points = _by_state_and_size(named)
    largest_of_system: dict[System, int] = defaultdict(int)
    for key, sizes in points.items():
        largest_of_system[system_of(key)] = max(largest_of_system[system_of(key)], max(sizes))
    pairs = []
    below_largest = []
    for key in sorted(points):
        sizes = points[key]
        if len(sizes) < 2:
            continue
        n_ref = max(sizes)
        largest = largest_of_system[system_of(key)]
        if n_ref < largest:
            below_largest.append((key, n_ref, largest))
        for observable in observables:
            reference, reference_err = _value_and_error(sizes[n_ref], observable, key, n_ref)
            for n in sorted(size for size in sizes if size != n_ref):
                value, error = _value_and_error(sizes[n], observable, key, n)
                marked = is_marked(sizes[n_ref], observable) or is_marked(sizes[n], observable)
                pairs.append(SizePair(n, n_ref, PointComparison(key, observable, reference, reference_err, value,
                                                                error, marked),
                                      seeds_of(sizes[n]), seeds_of(sizes[n_ref])))
    if not pairs:
        raise CollapseError("no state point (model, dynamics, dim, phi, rate) is held at two system sizes")
    verdicts = []
    for system, n, n_ref in sorted({(pair.system, pair.n, pair.n_ref) for pair in pairs}):
        for observable in observables:
            matched = [pair.comparison for pair in pairs
                       if (pair.system, pair.n, pair.n_ref, pair.observable) == (system, n, n_ref, observable)]
            verdicts.append(SizeVerdict(system, n, n_ref, observable_verdict(observable, matched)))
    single = sorted(key for key, sizes in points.items() if len(sizes) < 2)
    return FiniteSize(pairs, verdicts, single, below_largest)


def _system_text(system: System) -> str:
    model, dynamics, dimension = system
    return model if (dynamics, dimension) == ("inertial", 3) else f"{model} {dynamics} {dimension}D"


def format_finite_size(result: FiniteSize) -> str:
    """One line per point, observable and size (seeds: those combined at N / at N_ref), then the verdicts and what
    was not compared."""
    lines = [f"{'model':<7} {'dyn':<10} {'dim':>3} {'phi':>7} {'rate':>9} {'observable':<13} {'N':>6} {'N_ref':>6} "
             f"{'seeds':>5} {'O(N)':>22} {'O(N_ref)':>22} {'O(N)/O(N_ref)':>17} {'z':>6}"]
    for pair in result.pairs:
        point = pair.comparison
        model, dynamics, dimension, phi, rate = point.key
        seeds = f"{pair.seeds}/{pair.seeds_ref}"
        lines.append(
            f"{model:<7} {dynamics:<10} {dimension:>3} {phi:>7.4g} {rate:>9.3g} {point.observable:<13} {pair.n:>6} "
            f"{pair.n_ref:>6} {seeds:>5} {point.value_b:>11.4g} ± {point.error_b:<8.2g} {point.value_a:>11.4g} ± "
            f"{point.error_a:<8.2g} {point.ratio:>7.4f} ± {point.ratio_err:<7.4f} {point.z:>+6.2f}"
            + (" marked" if point.marked else ""))
    lines.append("")
    for size_verdict in result.verdicts:
        verdict = size_verdict.verdict
        heading = (f"{_system_text(size_verdict.system)} {verdict.observable}, N = {size_verdict.n} against "
                   f"N = {size_verdict.n_ref}: ")
        if verdict.points:
            lines.append(heading + verdict_text(verdict))
        else:
            lines.append(heading + "no point with numbers at both sizes"
                         + (f"; {verdict.left_out} left out (no number)" if verdict.left_out else ""))
    for key, n_ref, largest in result.below_largest:
        lines.append(f"{key[0]} phi={key[3]:g} rate={key[4]:g}: not held at N = {largest}, set against N = {n_ref}")
    if result.single_size:
        lines.append(f"{len(result.single_size)} state points are held at one size only (finite_size.json lists them)")
    return "\n".join(lines)


CSV_COLUMNS = ("model", "dynamics", "dim", "phi", "rate", "observable", "n", "n_ref", "value", "error",
               "value_ref", "error_ref", "ratio", "ratio_err", "z", "marked", "n_seeds", "n_seeds_ref")


def write_finite_size(result: FiniteSize, out_dir: Path) -> list[Path]:
    """``finite_size.csv`` (one row per point, observable and size; empty cells for non-numbers),
    ``finite_size.json`` (the verdicts, the points held at one size, those set against a smaller reference) and
    ``finite_size.png`` / ``.pdf`` (``finite_size_figure``) in ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "finite_size.csv"
    rows = []
    for pair in result.pairs:
        point = pair.comparison
        numbers = (point.value_b, point.error_b, point.value_a, point.error_a, point.ratio, point.ratio_err, point.z)
        rows.append(dict(zip(CSV_COLUMNS, [*point.key, point.observable, pair.n, pair.n_ref,
                                           *csv_number_cells(numbers), point.marked, pair.seeds, pair.seeds_ref],
                             strict=True)))
    io.write_csv(csv_path, rows, CSV_COLUMNS)
    json_path = out_dir / "finite_size.json"
    verdicts = []
    for size_verdict in result.verdicts:
        model, dynamics, dimension = size_verdict.system
        verdicts.append({"model": model, "dynamics": dynamics, "dim": dimension, "n": size_verdict.n,
                         "n_ref": size_verdict.n_ref, **vars(size_verdict.verdict)})
    io.write_json(json_path, io.json_safe({
        "consistency_p": CONSISTENCY_P,
        "verdicts": verdicts,
        "single_size": [list(key) for key in result.single_size],
        "below_largest": [{"point": list(key), "n_ref": n_ref, "largest": largest}
                          for key, n_ref, largest in result.below_largest],
    }))
    return [csv_path, json_path, *finite_size_figure(result, out_dir / "finite_size")]


def finite_size_figure(result: FiniteSize, target: Path) -> list[Path]:
    """O(N) / O(N_ref) with its error against N (log axis), a row per (model, dynamics, dimension) and a column per
    observable; a colour per φ, a marker per γ, open symbols for marked points, a line through each point's sizes
    ending at its reference (a black cross at ratio 1); each panel's title holds its verdicts, one line each."""
    from matplotlib import ticker

    from jamrheo.analysis.plots import _pyplot, _save

    plt = _pyplot()
    systems = sorted({pair.system for pair in result.pairs})
    observables = list(dict.fromkeys(pair.observable for pair in result.pairs))
    figure, axes = plt.subplots(len(systems), len(observables),
                                figsize=(4.4 * len(observables), 3.6 * len(systems)), squeeze=False)
    phis = sorted({pair.key[3] for pair in result.pairs})
    rates = sorted({pair.key[4] for pair in result.pairs})
    cmap = plt.get_cmap("viridis")
    colours = {phi: cmap(0.9 * k / max(1, len(phis) - 1)) for k, phi in enumerate(phis)}
    markers = dict(zip(rates, "osD^v<>ph", strict=False))
    for row, system in enumerate(systems):
        for column, observable in enumerate(observables):
            axis = axes[row][column]
            series: dict[StateKey, list[SizePair]] = defaultdict(list)
            for pair in result.pairs:
                if pair.system == system and pair.observable == observable:
                    series[pair.key].append(pair)
            for key, members in sorted(series.items()):
                phi, rate = key[3], key[4]
                colour = colours[phi]
                sizes = [pair.n for pair in members] + [members[0].n_ref]
                ratios = [pair.comparison.ratio for pair in members] + [1.0]
                axis.plot(sizes, ratios, color=colour, lw=0.8, alpha=0.6, label=f"φ = {phi:g}, γ = {rate:.3g}")
                for pair in members:
                    axis.errorbar(pair.n, pair.comparison.ratio, yerr=pair.comparison.ratio_err,
                                  fmt=markers.get(rate, "x"), color=colour, capsize=2,
                                  markerfacecolor="none" if pair.comparison.marked else colour)
                axis.plot(members[0].n_ref, 1.0, "+", color="black", markersize=8)
            axis.axhline(1.0, color="grey", lw=0.8)
            axis.set_xscale("log")
            # ticks at the sizes run, not at every power of ten's multiples, which overprint one another
            sizes_run = sorted({pair.n for pair in result.pairs} | {pair.n_ref for pair in result.pairs})
            axis.set_xticks(sizes_run, [str(size) for size in sizes_run])
            axis.xaxis.set_minor_locator(ticker.NullLocator())
            axis.set_xlabel("N")
            axis.set_ylabel(f"{observable}: O(N) / O(N_ref)")
            titles = [f"N = {v.n} → {v.n_ref}: χ² p = {v.verdict.p_value:.2g}, mean {v.verdict.mean_ratio:.3f} ± "
                      f"{v.verdict.mean_ratio_err:.3f}" for v in result.verdicts
                      if (v.system, v.verdict.observable) == (system, observable) and v.verdict.points]
            axis.set_title("\n".join([_system_text(system), *titles]), fontsize=7)  # a line each: they fit
            if column == 0:
                axis.legend(fontsize=6)
    figure.tight_layout()
    return _save(figure, target)
