"""The finite-size check: the same state points at several system sizes N, from one results table per N.

Hatano works at N = 1000 only; whether Table I survives a larger system is the question (issue #11). Given
results tables of campaigns that differ in N (``jamrheo finite-size A.toml B.toml ...``), the state points are
matched on model, dynamics, dimension, φ and γ (``analysis.compare.state_key``), and each observable O at every
size is set against the same point at the largest size the tables hold for it, N_ref:

    ratio O(N) / O(N_ref) ± its first-order error,    z = (O(N) − O(N_ref)) / √(σ(N)² + σ(N_ref)²),

and, per model, observable and pair of sizes, the χ² of the z over the matched points with its p-value and the
error-weighted mean ratio (per model: the two contact laws need not drift alike, and a pooled mean would hide
opposite drifts): the verdict of ``analysis.compare`` (``observable_verdict``), so that "within errors"
means the same here as in a dt or strain-window check. A ratio below 1 means the smaller system has the smaller
value. Runs of one size and point are independent of the other size's (distinct systems), so errors add in
quadrature.
"""

from __future__ import annotations

import csv
import math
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
    is_marked,
    observable_verdict,
    state_key,
)
from jamrheo.analysis.table import OBSERVABLES

StateKey = tuple[str, str, int, float, float]


def system_size(row: dict[str, Any]) -> int:
    """N of a results-table row (its ``n`` or ``inputs.n`` column); CollapseError without one."""
    for column in ("n", "inputs.n"):
        value = row.get(column)
        if isinstance(value, int | float) and math.isfinite(value) and value > 0:
            return int(value)
    raise CollapseError("results table: a row has no system size (an n or inputs.n column)")


@dataclass(frozen=True)
class SizePair:
    """One observable at one state point, at size ``n`` against the reference size ``n_ref`` (the largest)."""

    n: int
    n_ref: int
    comparison: PointComparison  # A: the point at n_ref, B: at n

    @property
    def key(self) -> StateKey:
        return self.comparison.key

    @property
    def observable(self) -> str:
        return self.comparison.observable


@dataclass(frozen=True)
class SizeVerdict:
    """χ² verdict of one model's observable between two sizes over the points both hold."""

    model: str
    n: int
    n_ref: int
    verdict: ObservableVerdict


@dataclass(frozen=True)
class FiniteSize:
    pairs: list[SizePair]
    verdicts: list[SizeVerdict]
    #: state points found at one size only
    single_size: list[StateKey]


def _by_state_and_size(tables: Sequence[Sequence[dict[str, Any]]]) -> dict[StateKey, dict[int, dict[str, Any]]]:
    points: dict[StateKey, dict[int, dict[str, Any]]] = defaultdict(dict)
    for number, rows in enumerate(tables, start=1):
        for row in rows:
            key, n = state_key(row), system_size(row)
            if n in points[key]:
                raise CollapseError(f"table {number}: a second row for {key} (model, dynamics, dim, phi, rate) at "
                                    f"N = {n}; give tables whose seeds are combined (a campaign's results.csv), "
                                    "one row per point and size")
            points[key][n] = row
    return points


def _value_and_error(row: dict[str, Any], observable: str, key: StateKey, n: int) -> tuple[float, float]:
    if observable not in row or f"{observable}_err" not in row:
        raise CollapseError(f"{key} at N = {n}: no {observable} / {observable}_err columns")
    try:
        return float(row[observable]), float(row[f"{observable}_err"])
    except (TypeError, ValueError):
        raise CollapseError(f"{observable} at {key}, N = {n}: a value or error is not a number") from None


def finite_size(tables: Sequence[Sequence[dict[str, Any]]], observables: Sequence[str] = OBSERVABLES) -> FiniteSize:
    """Each state point held at two or more sizes, every size against the largest (see the module docstring).

    ``tables``: rows as ``analysis.table.read_table`` returns them (any number of tables; a table may hold several
    sizes). Raises CollapseError when a point appears twice at one size, a value is missing, or no point is held at
    two sizes.
    """
    points = _by_state_and_size(tables)
    pairs = []
    for key in sorted(points):
        sizes = points[key]
        if len(sizes) < 2:
            continue
        n_ref = max(sizes)
        for observable in observables:
            reference, reference_err = _value_and_error(sizes[n_ref], observable, key, n_ref)
            for n in sorted(size for size in sizes if size != n_ref):
                value, error = _value_and_error(sizes[n], observable, key, n)
                marked = is_marked(sizes[n_ref], observable) or is_marked(sizes[n], observable)
                pairs.append(SizePair(n, n_ref, PointComparison(key, observable, reference, reference_err, value,
                                                                error, marked)))
    if not pairs:
        raise CollapseError("no state point (model, dynamics, dim, phi, rate) is held at two system sizes")
    verdicts = []
    for model, n, n_ref in sorted({(pair.key[0], pair.n, pair.n_ref) for pair in pairs}):
        for observable in observables:
            matched = [pair.comparison for pair in pairs
                       if (pair.key[0], pair.n, pair.n_ref, pair.observable) == (model, n, n_ref, observable)]
            verdicts.append(SizeVerdict(model, n, n_ref, observable_verdict(observable, matched)))
    single = sorted(key for key, sizes in points.items() if len(sizes) < 2)
    return FiniteSize(pairs, verdicts, single)


def format_finite_size(result: FiniteSize) -> str:
    """One line per point, observable and size, then the verdicts."""
    lines = [f"{'model':<7} {'dyn':<10} {'dim':>3} {'phi':>7} {'rate':>9} {'observable':<13} {'N':>6} {'N_ref':>6} "
             f"{'O(N)':>22} {'O(N_ref)':>22} {'O(N)/O(N_ref)':>17} {'z':>6}"]
    for pair in result.pairs:
        point = pair.comparison
        model, dynamics, dimension, phi, rate = point.key
        lines.append(
            f"{model:<7} {dynamics:<10} {dimension:>3} {phi:>7.4g} {rate:>9.3g} {point.observable:<13} {pair.n:>6} "
            f"{pair.n_ref:>6} {point.value_b:>11.4g} ± {point.error_b:<8.2g} {point.value_a:>11.4g} ± "
            f"{point.error_a:<8.2g} {point.ratio:>7.4f} ± {point.ratio_err:<7.4f} {point.z:>+6.2f}"
            + (" marked" if point.marked else ""))
    lines.append("")
    for size_verdict in result.verdicts:
        verdict = size_verdict.verdict
        lines.append(
            f"{size_verdict.model} {verdict.observable}, N = {size_verdict.n} against N = {size_verdict.n_ref}: "
            f"chi2 = {verdict.chi2:.2f} over {verdict.points} points, p = {verdict.p_value:.3g} -> "
            f"{'consistent' if verdict.consistent else 'NOT consistent'} within the statistical errors; weighted "
            f"mean ratio {verdict.mean_ratio:.4f} ± {verdict.mean_ratio_err:.4f}; largest |z| {verdict.largest_z:.2f}"
            f"; {verdict.marked} marked")
    if result.single_size:
        lines.append(f"{len(result.single_size)} state points are held at one size only (finite_size.json lists them)")
    return "\n".join(lines)


CSV_COLUMNS = ("model", "dynamics", "dim", "phi", "rate", "observable", "n", "n_ref", "value", "error",
               "value_ref", "error_ref", "ratio", "ratio_err", "z", "marked")


def write_finite_size(result: FiniteSize, out_dir: Path) -> list[Path]:
    """``finite_size.csv`` (one row per point, observable and size), ``finite_size.json`` (the verdicts, the points
    held at one size) and ``finite_size.png`` / ``.pdf`` (``finite_size_figure``) in ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "finite_size.csv"
    with io.atomic_path(csv_path) as temporary, open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for pair in result.pairs:
            point = pair.comparison
            writer.writerow([*point.key, point.observable, pair.n, pair.n_ref, repr(point.value_b),
                             repr(point.error_b), repr(point.value_a), repr(point.error_a), repr(point.ratio),
                             repr(point.ratio_err), repr(point.z), point.marked])
    json_path = out_dir / "finite_size.json"
    io.write_json(json_path, {
        "consistency_p": CONSISTENCY_P,
        "verdicts": [{"model": size_verdict.model, "n": size_verdict.n, "n_ref": size_verdict.n_ref,
                      **vars(size_verdict.verdict)} for size_verdict in result.verdicts],
        "single_size": [list(key) for key in result.single_size],
    })
    return [csv_path, json_path, *finite_size_figure(result, out_dir / "finite_size")]


def finite_size_figure(result: FiniteSize, target: Path) -> list[Path]:
    """O(N) / O(N_ref) with its error against N (log axis), a row per model and a column per observable; a colour
    per φ, a marker per γ, open symbols for marked points, a line through each point's sizes (N_ref at ratio 1)."""
    from jamrheo.analysis.plots import _pyplot, _save

    plt = _pyplot()
    models = sorted({pair.key[0] for pair in result.pairs})
    observables = list(dict.fromkeys(pair.observable for pair in result.pairs))
    figure, axes = plt.subplots(len(models), len(observables), figsize=(4.4 * len(observables), 3.6 * len(models)),
                                squeeze=False)
    phis = sorted({pair.key[3] for pair in result.pairs})
    rates = sorted({pair.key[4] for pair in result.pairs})
    cmap = plt.get_cmap("viridis")
    colours = {phi: cmap(0.9 * k / max(1, len(phis) - 1)) for k, phi in enumerate(phis)}
    markers = dict(zip(rates, "osD^v<>ph", strict=False))
    for row, model in enumerate(models):
        for column, observable in enumerate(observables):
            axis = axes[row][column]
            series: dict[StateKey, list[SizePair]] = defaultdict(list)
            for pair in result.pairs:
                if pair.key[0] == model and pair.observable == observable:
                    series[pair.key].append(pair)
            for key, members in sorted(series.items()):
                phi, rate = key[3], key[4]
                colour = colours[phi]
                sizes = [pair.n for pair in members] + [members[0].n_ref]
                ratios = [pair.comparison.ratio for pair in members] + [1.0]
                axis.plot(sizes, ratios, color=colour, lw=0.8, alpha=0.6)
                for pair in members:
                    axis.errorbar(pair.n, pair.comparison.ratio, yerr=pair.comparison.ratio_err,
                                  fmt=markers.get(rate, "x"), color=colour, capsize=2,
                                  markerfacecolor="none" if pair.comparison.marked else colour,
                                  label=f"φ = {phi:g}, γ = {rate:.3g}")
                axis.plot(members[0].n_ref, 1.0, markers.get(rate, "x"), color=colour, markerfacecolor="white")
            axis.axhline(1.0, color="grey", lw=0.8)
            axis.set_xscale("log")
            axis.set_xlabel("N")
            axis.set_ylabel(f"{observable}: O(N) / O(N_ref)")
            titles = [f"N = {v.n}: χ² p = {v.verdict.p_value:.2g}, mean {v.verdict.mean_ratio:.3f} ± "
                      f"{v.verdict.mean_ratio_err:.3f}" for v in result.verdicts
                      if (v.model, v.verdict.observable) == (model, observable) and v.verdict.points]
            axis.set_title(f"{model}; " + "; ".join(titles), fontsize=7)
            if column == 0:
                axis.legend(fontsize=6)
    figure.tight_layout()
    return _save(figure, target)
