"""Two results tables side by side: do the state points they share agree within their statistical errors?

The check behind a convergence or robustness claim: the same campaign at another time step, system size, strain
window, seed set or code version (``jamrheo compare A B``). State points are matched on model, dynamics,
dimension, φ and γ (whatever else differs between the tables is what is being tested). For each matched point and
observable O:

    z = (O_B − O_A) / √(σ_A² + σ_B²),        ratio O_B / O_A ± its first-order error,

and over the matched points of one observable χ² = Σ z² with as many degrees of freedom as points, its p-value
(``scipy.stats.chi2.sf``), and the verdict "consistent" when p ≥ CONSISTENCY_P (the threshold
``statistics.SEED_CONSISTENCY_P`` of the seed check). The two runs of a point are independent (distinct
trajectories), so their errors add in quadrature; a point whose error is marked in either table
(unconverged, non-stationary, inconsistent seeds) is flagged, its error used as the table gives it. A shift
common to all points that is smaller than their errors goes unseen point by point; the error-weighted mean ratio
with its error (scaled by √(χ²/dof) of the ratios about it when they scatter beyond their errors) shows it; it
weights the points by their errors, so a few precise points dominate it: the per-point table says which.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo import io
from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.table import OBSERVABLES, model_of, row_dimension, row_dynamics
from jamrheo.statistics import SEED_CONSISTENCY_P

CONSISTENCY_P = SEED_CONSISTENCY_P
#: State points only one table has that the printed comparison names (comparison.json lists them all).
SHOWN_UNMATCHED = 6
#: Significant digits φ and γ are matched to (values written by different codes differ in their last bits).
MATCH_DIGITS = 10


#: A state point as results tables are matched on: (model, dynamics, dimension, φ, γ).
StateKey = tuple[str, str, int, float, float]


def state_key(row: dict[str, Any]) -> StateKey:
    """(model, dynamics, dimension, φ, γ) of a results-table row, φ and γ rounded to MATCH_DIGITS digits.
    Raises CollapseError for a row without phi or rate, or with values that are not numbers."""
    try:
        phi, rate = float(row["phi"]), float(row["rate"])
    except KeyError as missing:
        raise CollapseError(f"a row has no {missing} column") from None
    except (TypeError, ValueError) as error:
        raise CollapseError(f"a row's phi or rate is not a number ({error})") from None
    if not (math.isfinite(phi) and math.isfinite(rate)):  # an empty cell reads as NaN
        raise CollapseError(f"a row's phi or rate is not a number (phi = {phi}, rate = {rate})")
    return (model_of(row), row_dynamics(row), row_dimension(row), float(f"{phi:.{MATCH_DIGITS}g}"),
            float(f"{rate:.{MATCH_DIGITS}g}"))


@dataclass(frozen=True)
class PointComparison:
    """One observable at one state point present in both tables (A, B: the two tables, in that order)."""

    key: StateKey
    observable: str
    value_a: float
    error_a: float
    value_b: float
    error_b: float
    marked: bool

    @property
    def z(self) -> float:
        """(B − A) in units of the combined error: ±inf for a difference with no error, 0 for equal values with none,
        NaN when a value or an error is not a number (the point then stays out of χ², and is counted)."""
        difference = self.value_b - self.value_a
        combined = math.hypot(self.error_a, self.error_b)
        if not (math.isfinite(difference) and math.isfinite(combined)):
            return math.nan
        if combined > 0:
            return difference / combined
        return 0.0 if difference == 0 else math.copysign(math.inf, difference)

    @property
    def ratio(self) -> float:
        return self.value_b / self.value_a if self.value_a != 0 else math.nan

    @property
    def ratio_err(self) -> float:
        """First-order error of B / A: √((σ_B/A)² + (B σ_A/A²)²) (NaN when A = 0)."""
        if self.value_a == 0:
            return math.nan
        return math.hypot(self.error_b / self.value_a, self.value_b * self.error_a / self.value_a ** 2)


@dataclass(frozen=True)
class ObservableVerdict:
    """The matched points of one observable together."""

    observable: str
    points: int
    chi2: float
    p_value: float
    consistent: bool
    mean_ratio: float
    mean_ratio_err: float
    ratio_scatter_chi2: float
    largest_z: float
    marked: int
    left_out: int


@dataclass
class Comparison:
    """Every matched point and observable, the verdict per observable, and the points only one table has."""

    points: list[PointComparison]
    verdicts: list[ObservableVerdict]
    only_a: list[StateKey] = field(default_factory=list)
    only_b: list[StateKey] = field(default_factory=list)


def is_marked(row: dict[str, Any], observable: str) -> bool:
    """Whether a row's ``observable`` carries a mark (unconverged, non-stationary, inconsistent seeds)."""
    marks = row.get(f"{observable}_marks")
    return isinstance(marks, str) and bool(marks.strip())


def _by_state(rows: Sequence[dict[str, Any]], label: str) -> dict[StateKey, dict[str, Any]]:
    table: dict[StateKey, dict[str, Any]] = {}
    for row in rows:
        key = state_key(row)
        if key in table:
            raise CollapseError(f"{label}: two rows for the state point {key} (model, dynamics, dim, phi, rate); "
                                "compare tables whose seeds are combined (a campaign's results.csv)")
        table[key] = row
    return table


def observable_verdict(observable: str, matched: list[PointComparison]) -> ObservableVerdict:
    """χ², p-value, consistency and weighted mean ratio B/A of one observable over matched points (module docstring)."""
    from scipy import stats

    usable = [point for point in matched if not math.isnan(point.z)]
    chi2 = float(sum(point.z ** 2 for point in usable))
    p_value = float(stats.chi2.sf(chi2, len(usable))) if usable else math.nan
    ratios = [(point.ratio, point.ratio_err) for point in usable
              if math.isfinite(point.ratio) and math.isfinite(point.ratio_err) and point.ratio_err > 0]
    mean_ratio = mean_ratio_err = scatter_chi2 = math.nan
    if ratios:
        values = np.array([ratio for ratio, _ in ratios])
        weights = np.array([1.0 / error ** 2 for _, error in ratios])
        mean_ratio = float(np.sum(weights * values) / np.sum(weights))
        mean_ratio_err = float(1.0 / math.sqrt(np.sum(weights)))
        # ratios scattering beyond their errors about the mean (a drift at some points only): the error is
        # scaled by sqrt(chi2/dof), as a weighted mean of inconsistent values should be (PDG practice)
        if len(ratios) > 1:
            scatter_chi2 = float(np.sum(weights * (values - mean_ratio) ** 2) / (len(ratios) - 1))
            mean_ratio_err *= math.sqrt(max(1.0, scatter_chi2))
    largest = max((abs(point.z) for point in usable), default=math.nan)
    return ObservableVerdict(observable, len(usable), chi2, p_value,
                             bool(usable) and not p_value < CONSISTENCY_P, mean_ratio, mean_ratio_err,
                             scatter_chi2, largest, sum(point.marked for point in usable), len(matched) - len(usable))


def compare_tables(rows_a: Sequence[dict[str, Any]], rows_b: Sequence[dict[str, Any]],
                   observables: Sequence[str] = OBSERVABLES) -> Comparison:
    """Compare the state points two results tables share (rows as ``analysis.table.read_table`` returns them).

    Raises CollapseError when a table has two rows of one state point, lacks an observable's columns, or the tables
    share no state point.
    """
    table_a, table_b = _by_state(rows_a, "table A"), _by_state(rows_b, "table B")
    shared = sorted(set(table_a) & set(table_b))
    if not shared:
        raise CollapseError("the two tables share no state point (model, dynamics, dim, phi, rate)")
    points = []
    for observable in observables:
        for key in shared:
            row_a, row_b = table_a[key], table_b[key]
            for label, row in (("table A", row_a), ("table B", row_b)):
                if observable not in row or f"{observable}_err" not in row:
                    raise CollapseError(f"{label}: no {observable} / {observable}_err columns")
            try:
                values = [float(row[name]) for row in (row_a, row_b) for name in (observable, f"{observable}_err")]
            except (TypeError, ValueError):
                raise CollapseError(f"{observable} at {key}: a value or error is not a number") from None
            points.append(PointComparison(key, observable, values[0], values[1], values[2], values[3],
                                          is_marked(row_a, observable) or is_marked(row_b, observable)))
    verdicts = [observable_verdict(observable, [point for point in points if point.observable == observable])
                for observable in observables]
    return Comparison(points, verdicts, sorted(set(table_a) - set(table_b)), sorted(set(table_b) - set(table_a)))


def verdict_text(verdict: ObservableVerdict) -> str:
    """The verdict of one observable as a sentence: χ², p, consistency, weighted mean ratio, marks, left out."""
    return (f"chi2 = {verdict.chi2:.2f} over {verdict.points} points, p = {verdict.p_value:.3g}"
            f" -> {'consistent' if verdict.consistent else 'NOT consistent'} within the statistical errors; "
            f"weighted mean ratio {verdict.mean_ratio:.4f} ± {verdict.mean_ratio_err:.4f} (scatter chi2/dof "
            f"{verdict.ratio_scatter_chi2:.2f}); largest |z| {verdict.largest_z:.2f}; {verdict.marked} marked"
            + (f"; {verdict.left_out} left out (no number)" if verdict.left_out else ""))


def format_comparison(comparison: Comparison, labels: tuple[str, str] = ("A", "B")) -> str:
    """The comparison as text: one line per point and observable, then the verdict per observable."""
    a, b = labels
    lines = [f"{'model':<7} {'dyn':<10} {'dim':>3} {'phi':>7} {'rate':>9} {'observable':<13} {a:>22} {b:>22} "
             f"{'ratio B/A':>16} {'z':>6}"]
    for point in comparison.points:
        model, dynamics, dimension, phi, rate = point.key
        lines.append(
            f"{model:<7} {dynamics:<10} {dimension:>3} {phi:>7.4g} {rate:>9.3g} {point.observable:<13} "
            f"{point.value_a:>11.4g} ± {point.error_a:<8.2g} {point.value_b:>11.4g} ± {point.error_b:<8.2g} "
            f"{point.ratio:>7.4f} ± {point.ratio_err:<6.4f} {point.z:>+6.2f}" + (" marked" if point.marked else ""))
    lines.append("")
    for verdict in comparison.verdicts:
        lines.append(f"{verdict.observable}: {verdict_text(verdict)}")
    for name, keys in ((f"only in {a}", comparison.only_a), (f"only in {b}", comparison.only_b)):
        if keys:
            shown = ", ".join(f"{key[0]} phi={key[3]:g} rate={key[4]:g}" for key in keys[:SHOWN_UNMATCHED])
            more = f", ... ({len(keys) - SHOWN_UNMATCHED} more; all in comparison.json)" if len(
                keys) > SHOWN_UNMATCHED else ""
            lines.append(f"{name}: {len(keys)} state points: {shown}{more}")
    return "\n".join(lines)


def csv_number_cells(numbers: Sequence[float]) -> list[str]:
    """Numbers as CSV cells: ``repr`` (round-trips exactly), an empty cell for NaN or infinity."""
    return [repr(number) if math.isfinite(number) else "" for number in numbers]


CSV_COLUMNS = ("model", "dynamics", "dim", "phi", "rate", "observable", "value_a", "error_a", "value_b", "error_b",
               "ratio", "ratio_err", "z", "marked")


def write_comparison(comparison: Comparison, out_dir: Path, labels: tuple[str, str] = ("A", "B")) -> list[Path]:
    """``comparison.csv`` (one row per point and observable; empty cells for non-numbers), ``comparison.json``
    (the verdicts; null for non-numbers) and
    ``comparison.png`` / ``.pdf`` (B/A against φ, one panel per observable) in ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "comparison.csv"
    rows = []
    for point in comparison.points:
        numbers = (point.value_a, point.error_a, point.value_b, point.error_b, point.ratio, point.ratio_err, point.z)
        rows.append(dict(zip(CSV_COLUMNS, [*point.key, point.observable, *csv_number_cells(numbers), point.marked],
                             strict=True)))
    io.write_csv(csv_path, rows, CSV_COLUMNS)
    json_path = out_dir / "comparison.json"
    io.write_json(json_path, io.json_safe({"labels": list(labels), "consistency_p": CONSISTENCY_P,
                                           "verdicts": [vars(verdict) for verdict in comparison.verdicts],
                                           "only_a": comparison.only_a, "only_b": comparison.only_b}))
    return [csv_path, json_path, *comparison_figure(comparison, out_dir / "comparison", labels)]


def comparison_figure(comparison: Comparison, target: Path, labels: tuple[str, str] = ("A", "B")) -> list[Path]:
    """B/A with its error against φ, one panel per observable; a colour per rate, a marker per model, open
    symbols for marked points; the χ² verdict in each panel's title."""
    from jamrheo.analysis.plots import _pyplot, _save

    plt = _pyplot()
    observables = [verdict.observable for verdict in comparison.verdicts]
    figure, axes = plt.subplots(1, len(observables), figsize=(4.6 * len(observables), 3.9), squeeze=False)
    rates = sorted({point.key[4] for point in comparison.points})
    cmap = plt.get_cmap("plasma")
    colours = {rate: cmap(0.85 * k / max(1, len(rates) - 1)) for k, rate in enumerate(rates)}
    markers = {"linear": "o", "hertz": "s"}
    for axis, verdict in zip(axes[0], comparison.verdicts, strict=True):
        seen = set()
        for point in (p for p in comparison.points if p.observable == verdict.observable):
            model, _, _, phi, rate = point.key
            label = f"{model}, γ = {rate:.3g}"
            colour = colours[rate]
            axis.errorbar(phi, point.ratio, yerr=point.ratio_err, fmt=markers.get(model, "^"), color=colour,
                          markerfacecolor="none" if point.marked else colour, capsize=2,
                          label=None if label in seen else label)
            seen.add(label)
        axis.axhline(1.0, color="grey", lw=0.8)
        axis.set_xlabel("φ")
        axis.set_ylabel(f"{verdict.observable}: {labels[1]} / {labels[0]}")
        axis.set_title(f"χ² = {verdict.chi2:.1f} / {verdict.points}, p = {verdict.p_value:.2g}", fontsize=9)
    axes[0][0].legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, target)
