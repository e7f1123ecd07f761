"""``jamrheo analyze``: exponents of every observable and model, next to Hatano's Table I where it applies.

Table I is for 3D inertial dynamics: rows of another system (overdamped dynamics, 2D) get no reference values
(the ``paper_*`` columns are NaN), and their low-density slope is judged against Newtonian flow (S ∝ γ) rather
than Bagnold's S ∝ γ².
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.analysis.collapse import (
    CollapseError,
    CollapseFit,
    ScalingData,
    bagnold_slope,
    fit_collapse,
    handle_marked,
)
from jamrheo.analysis.mu_i import fit_mu_i, mu_i_data
from jamrheo.analysis.olsson_teitel import (
    fit_olsson_teitel,
    olsson_teitel_relation,
    olsson_teitel_systematics,
    relation_systematics,
    variant_rows,
)
from jamrheo.analysis.systematics import systematic_variants
from jamrheo.analysis.table import (
    OBSERVABLES,
    combine_runs,
    model_system,
    models_in,
    read_table,
    row_dimension,
    scaling_data,
)
from jamrheo.config import PHI_MAX, PHI_MAX_2D
from jamrheo.statistics import in_combined_sigmas

#: Hatano, Table I: (a, a_err, b, b_err) with a = y_Phi (or y'_Phi, x_Phi) and b = y_Phi / y_gamma (etc.).
PAPER_TABLE_I: dict[tuple[str, str], tuple[float, float, float, float]] = {
    ("linear", "shear_stress"): (1.2, 0.1, 1.9, 0.1),
    ("linear", "pressure_zz"): (1.2, 0.1, 2.1, 0.2),
    ("linear", "temperature"): (2.5, 0.2, 1.9, 0.2),
    ("hertz", "shear_stress"): (1.8, 0.1, 2.4, 0.1),
    ("hertz", "pressure_zz"): (1.8, 0.1, 2.4, 0.1),
    ("hertz", "temperature"): (3.2, 0.2, 2.4, 0.2),
}
#: the system Table I was measured in: (dynamics, dimension)
TABLE_I_SYSTEM = ("inertial", 3)
#: d log S / d log γ of the flowing branch at low density: Bagnold's γ² for inertial grains, Newtonian γ¹ for
#: overdamped ones (the damping sets the only time scale)
LOW_DENSITY_SLOPE = {"inertial": (2.0, "Bagnold"), "overdamped": (1.0, "Newtonian")}
CSV_COLUMNS = (
    "observable", "model", "a", "a_err", "b", "b_err", "a_sys", "b_sys", "phi_j", "phi_j_err", "phi_j_sys",
    "chi2_red", "dof", "quality", "n_points", "n_marked", "marked_policy",
    "y_gamma", "y_gamma_err", "y_gamma_sys", "beta", "beta_err", "beta_sys",
    "phi_j_fit", "phi_j_fit_err", "phi_j_fit_sys", "correction_c", "correction_c_err", "correction_omega",
    "correction_omega_err", "paper_a", "paper_a_err", "paper_b", "paper_b_err", "a_vs_paper_sigma",
    "b_vs_paper_sigma", "dynamics", "dim",
)


#: the jamming density assumed unless one is given, per dimension: Hatano's 0.646 for the 3D spheres (1 : 0.7),
#: Olsson and Teitel's rho_c = 0.8415 for the 2D disks (1 : 1.4)
DEFAULT_PHI_J = {3: 0.646, 2: 0.8415}
#: the packing limit a jamming density must lie below, per dimension (RunConfig's bound on phi)
PHI_J_LIMIT = {3: PHI_MAX, 2: PHI_MAX_2D}


def default_phi_j(table: Path) -> float:
    """DEFAULT_PHI_J of the dimension of ``table``'s rows (the 3D one for a table of several dimensions)."""
    return rows_default_phi_j(read_table(table))


def rows_default_phi_j(rows: list[dict[str, Any]]) -> float:
    """DEFAULT_PHI_J of the dimension of ``rows`` (the 3D one for rows of several dimensions)."""
    dimensions = {row_dimension(row) for row in rows}
    return DEFAULT_PHI_J.get(dimensions.pop(), DEFAULT_PHI_J[3]) if len(dimensions) == 1 else DEFAULT_PHI_J[3]


def check_phi_j(phi_j: float, rows: list[dict[str, Any]]) -> None:
    """CollapseError naming --phi-j unless 0 < phi_j < the packing limit of every dimension in ``rows``."""
    for dimension in sorted({row_dimension(row) for row in rows}, reverse=True):
        limit = PHI_J_LIMIT.get(dimension, PHI_MAX)
        if not 0.0 < phi_j < limit:
            what = "spheres (dim 3)" if dimension == 3 else f"disks (dim {dimension})"
            raise CollapseError(f"--phi-j: must be in (0, {limit}) for {what} (got {phi_j})")


@dataclass
class AnalysisOptions:
    """Choices of ``analyze_table``.

    Attributes:
        phi_j: jamming density (held fixed, or the start of its fit with ``fit_phi_j``); None (the default)
            takes DEFAULT_PHI_J of the table's dimension: 0.646 for spheres, 0.8415 for disks.
        fit_phi_j: fit phi_J with the exponents in the nominal fit.
        bootstrap, seed, resample: bootstrap resamples, their seed, and what is resampled (``fit_collapse``).
        systematics: refit the variants of ``analysis.systematics`` for the systematic errors.
        correction: fit the leading correction to scaling in the nominal fit.
        marked: how marked points enter ("inflate", "exclude", "keep"; ``collapse.handle_marked``).
        phi_j_fit: with a fixed phi_J, also fit phi_J (with bootstrap and window systematics) and report it as
            ``phi_j_fit``: the jamming density each observable prefers.
    """

    phi_j: float | None = None
    fit_phi_j: bool = False
    bootstrap: int = 100
    seed: int = 0
    systematics: bool = True
    resample: str = "errors"
    correction: bool = False
    marked: str = "inflate"
    phi_j_fit: bool = True


def _or_nan(value: float | None) -> float:
    return math.nan if value is None else value


def table_i_reference(model: str, observable: str, system: tuple[str, int]) -> tuple[float, float, float, float]:
    """Table I's (a, a_err, b, b_err) of ``model`` and ``observable``; NaNs for another system than Hatano's
    (``system``: the rows' (dynamics, dimension)) or an observable it does not list."""
    if system != TABLE_I_SYSTEM:
        return (math.nan,) * 4
    return PAPER_TABLE_I.get((model, observable), (math.nan,) * 4)


def _row(model: str, fit: CollapseFit, systematic: dict[str, float], system: tuple[str, int]) -> dict[str, Any]:
    paper = table_i_reference(model, fit.observable, system)
    return {
        "observable": fit.observable, "model": model, "a": fit.a, "a_err": fit.a_err, "b": fit.b, "b_err": fit.b_err,
        "a_sys": systematic.get("a_sys", math.nan), "b_sys": systematic.get("b_sys", math.nan),
        "phi_j": fit.phi_j, "phi_j_err": fit.phi_j_err if fit.phi_j_err is not None else math.nan,
        "phi_j_sys": systematic.get("phi_j_sys", math.nan),
        "chi2_red": fit.chi2_red, "dof": fit.dof, "quality": fit.quality, "n_points": fit.n_points,
        "y_gamma": fit.y_gamma, "y_gamma_err": fit.y_gamma_err, "y_gamma_sys": systematic.get("y_gamma_sys", math.nan),
        "beta": fit.beta, "beta_err": fit.beta_err, "beta_sys": systematic.get("beta_sys", math.nan),
        "correction_c": _or_nan(fit.correction_amplitude), "correction_c_err": _or_nan(fit.correction_amplitude_err),
        "correction_omega": _or_nan(fit.correction_exponent),
        "correction_omega_err": _or_nan(fit.correction_exponent_err),
        "paper_a": paper[0], "paper_a_err": paper[1], "paper_b": paper[2], "paper_b_err": paper[3],
        "a_vs_paper_sigma": in_combined_sigmas(fit.a - paper[0], fit.a_err, systematic.get("a_sys", math.nan),
                                               paper[1]),
        "b_vs_paper_sigma": in_combined_sigmas(fit.b - paper[2], fit.b_err, systematic.get("b_sys", math.nan),
                                               paper[3]),
        "dynamics": system[0], "dim": system[1],
    }


def _fitted_phi_j(raw: ScalingData, data: ScalingData, fit: CollapseFit, phi_j: float,
                  options: AnalysisOptions) -> dict[str, float]:
    """phi_J as this observable prefers it: the nominal fit's if it fitted phi_J, else a fit of its own."""
    if options.fit_phi_j:
        return {"phi_j_fit": fit.phi_j, "phi_j_fit_err": _or_nan(fit.phi_j_err)}
    if not options.phi_j_fit:
        return {}
    try:
        free = fit_collapse(data, phi_j, True, options.bootstrap, options.seed, start=(fit.a, fit.b),
                            resample=options.resample, correction=options.correction)
    except CollapseError:
        return {"phi_j_fit": math.nan, "phi_j_fit_err": math.nan, "phi_j_fit_sys": math.nan}
    result = {"phi_j_fit": free.phi_j, "phi_j_fit_err": _or_nan(free.phi_j_err)}
    if options.systematics:
        variants = systematic_variants(raw, free, phi_j, True, options.correction, options.marked,
                                       toggles=False)
        result["phi_j_fit_sys"] = variants.errors(free, phi_j_fitted=True)["phi_j_sys"]
    return result


def analyze_table(table: Path, out_dir: Path, options: AnalysisOptions) -> dict[str, Any]:
    """Fit every (model, observable) of ``table``; write ``exponents.json`` and ``exponents.csv`` to ``out_dir``.

    Per (model, observable): the nominal fit with bootstrap (statistical) errors, the systematic errors from
    the variants of ``analysis.systematics``, phi_J as the observable prefers it, the marked points and how
    they were handled. A (model, observable) that cannot be collapsed is reported under ``errors`` with the
    reason.
    """
    rows = combine_runs(read_table(table))  # once here; scaling_data passes combined rows through
    phi_j = rows_default_phi_j(rows) if options.phi_j is None else options.phi_j
    check_phi_j(phi_j, rows)
    results: list[dict[str, Any]] = []
    errors: list[str] = []
    systematics: dict[str, list[dict[str, Any]]] = {}
    marked: dict[str, dict[str, Any]] = {}
    bagnold: dict[str, dict[str, Any]] = {}
    olsson_teitel: dict[str, dict[str, Any]] = {}
    mu_i: dict[str, dict[str, Any]] = {}
    for model in models_in(rows):
        try:
            system = model_system(rows, model)
        except CollapseError as error:
            errors.append(f"{model}: {error}")
            continue
        try:
            mu_i[model] = fit_mu_i(mu_i_data(rows, model), phi_j, marked=options.marked).as_row()
        except CollapseError as error:
            errors.append(f"{model} mu(I): {error}")
        for observable in OBSERVABLES:
            key = f"{model}/{observable}"
            try:
                raw = scaling_data(rows, model, observable)
                data, listed = handle_marked(raw, options.marked)
                fit = fit_collapse(data, phi_j, options.fit_phi_j, options.bootstrap, options.seed,
                                   resample=options.resample, correction=options.correction)
            except CollapseError as error:
                errors.append(f"{model} {observable}: {error}")
                continue
            systematic: dict[str, float] = {}
            if options.systematics:
                variants = systematic_variants(raw, fit, phi_j, options.fit_phi_j, options.correction,
                                               options.marked)
                systematic = variants.errors(fit, phi_j_fitted=options.fit_phi_j)
                systematics[key] = [vars(variant) for variant in variants.variants]
            row = _row(model, fit, systematic, system)
            row.update(_fitted_phi_j(raw, data, fit, phi_j, options))
            row.update({"n_marked": len(listed), "marked_policy": options.marked})
            results.append(row)
            marked[key] = {"policy": options.marked, "points": listed}
            if observable == "shear_stress":
                try:
                    # the same options as Hatano's fit, so that the two forms' refits pair by name (with
                    # --correction each form corrects its own value axis: not one model, relation_systematics)
                    ot = fit_olsson_teitel(data, fit.phi_j, options.bootstrap, options.seed,
                                           fit_phi_j=options.fit_phi_j, start=(fit.beta, fit.a),
                                           resample=options.resample, correction=options.correction)
                    olsson_teitel[model] = {**ot.as_row(), **olsson_teitel_relation(ot, fit),
                                            "excluded": ot.excluded}
                    if options.systematics:
                        # "phi_J fixed at the start" holds the same phi_J in both forms' variants
                        ot_errors, ot_variants = olsson_teitel_systematics(raw, ot, phi_j,
                                                                           options.fit_phi_j, options.marked,
                                                                           correction=options.correction)
                        olsson_teitel[model].update(ot_errors)
                        olsson_teitel[model].update(relation_systematics(olsson_teitel[model], ot_variants,
                                                                         variants))
                        olsson_teitel[model]["systematics"] = variant_rows(ot_variants)
                except CollapseError as error:
                    errors.append(f"{model} Olsson-Teitel: {error}")
                lowest = raw.phi == raw.phi.min()
                try:
                    slope, slope_err = bagnold_slope(raw.rate[lowest], raw.value[lowest], raw.error[lowest])
                    expected, regime = LOW_DENSITY_SLOPE[system[0]]
                    bagnold[model] = {"phi": float(raw.phi.min()), "slope": slope, "slope_err": slope_err,
                                      "expected_slope": expected, "regime": regime}
                except CollapseError as error:
                    errors.append(f"{model} low-density slope: {error}")
    if not results:
        raise CollapseError("no observable could be collapsed: " + "; ".join(errors))
    payload = {
        "table": str(table), "options": vars(replace(options, phi_j=phi_j)), "exponents": results,
        "systematics": systematics,
        "marked": marked, "bagnold": bagnold, "olsson_teitel": olsson_teitel, "mu_i": mu_i, "errors": errors,
        "notation": "O = |Phi|^a F(gamma/|Phi|^b), Phi = phi_J - phi; a = y_Phi, b = y_Phi/y_gamma; "
                    "y_gamma = a/b; Olsson-Teitel beta = b - a; *_err: statistical (bootstrap), *_sys: "
                    "systematic (largest shift over the analysis variants); chi2_red: the Houdayer-Hartmann "
                    "quality as a reduced chi^2 with dof degrees of freedom (1: consistent with the error bars); "
                    "*_vs_paper_sigma: (ours - Table I) / sqrt(stat^2 + sys^2 + paper_err^2), NaN for a system "
                    "other than Table I's (3D inertial); bagnold: the slope d log S / d log gamma at the lowest "
                    "phi and the flowing regime's (Bagnold 2 inertial, Newtonian 1 overdamped)",
    }
    io.write_json(out_dir / "exponents.json", io.json_safe(payload))
    io.write_csv(out_dir / "exponents.csv", results, CSV_COLUMNS)
    return payload


def compared_with_table_i(rows: list[dict[str, Any]]) -> bool:
    """Whether the exponent ``rows`` are set beside Table I: some row is of Table I's system (3D inertial). A row
    of a payload written before the rows said their system counts by whether it holds a Table I value."""
    def of_table_i_system(row: dict[str, Any]) -> bool:
        if "dynamics" in row:
            return (row["dynamics"], row.get("dim", 3)) == TABLE_I_SYSTEM
        value = row.get("paper_a")
        return isinstance(value, int | float) and math.isfinite(value)

    return any(of_table_i_system(row) for row in rows)


def low_density_regime(check: dict[str, Any]) -> str:
    """"Bagnold: 2" or "Newtonian: 1", the slope a ``bagnold`` entry is judged against (Bagnold for a payload
    written before the entry said)."""
    return f"{check.get('regime', 'Bagnold')}: {check.get('expected_slope', 2.0):g}"


def format_table(payload: dict[str, Any]) -> str:
    """Our exponents (± stat ± sys) as plain text, beside Hatano's Table I for 3D inertial rows."""

    def number(value: float | None, *errors: float | None, digits: int = 3) -> str:
        if value is None or not math.isfinite(value):
            return "–"
        shown = [f"{error:.{digits}f}" for error in errors if error is not None and math.isfinite(error)]
        return " ± ".join([f"{value:.{digits}f}", *shown])

    with_table_i = compared_with_table_i(payload["exponents"])

    def deviation(row: dict[str, Any], name: str) -> str:
        value = row.get(f"{name}_vs_paper_sigma")
        return f"{value:+.1f}σ" if value is not None and math.isfinite(value) else "–"

    def reference(row: dict[str, Any], name: str) -> str:
        return (f" {number(row[f'paper_{name}'], row[f'paper_{name}_err']):>12} {deviation(row, name):>6}"
                if with_table_i else "")

    table_i_header = f" {'Table I':>12} {'dev':>6}" if with_table_i else ""
    lines = [f"{'observable':<13} {'model':<7} {'a ± stat ± sys':>22}{table_i_header} "
             f"{'b ± stat ± sys':>22}{table_i_header} {'chi2/dof':>12} {'marked':>7}"]
    for row in payload["exponents"]:
        chi2 = f"{number(row['chi2_red'])} ({row['dof']})"
        lines.append(
            f"{row['observable']:<13} {row['model']:<7} {number(row['a'], row['a_err'], row.get('a_sys')):>22}"
            f"{reference(row, 'a')} {number(row['b'], row['b_err'], row.get('b_sys')):>22}{reference(row, 'b')} "
            f"{chi2:>12} {row.get('n_marked', 0):>3}/{row['n_points']:<3}"
        )
    lines.append("dev: (ours - Table I) / sqrt(stat² + sys² + Table I error²)" if with_table_i else
                 "Table I (3D inertial) is not compared: these rows are another system")
    for row in payload["exponents"]:
        if row.get("phi_j_fit") is not None and math.isfinite(row["phi_j_fit"]):
            lines.append(f"phi_J preferred by {row['model']} {row['observable']}: "
                         f"{number(row['phi_j_fit'], row.get('phi_j_fit_err'), row.get('phi_j_fit_sys'), digits=4)}")
    for key, entry in payload.get("marked", {}).items():
        if entry["points"]:
            points = ", ".join(f"phi={point['phi']:g} rate={point['rate']:g} ({point['marks']})"
                               for point in entry["points"])
            lines.append(f"marked ({entry['policy']}) {key}: {points}")
    for model, ot in payload.get("olsson_teitel", {}).items():
        lines.append(f"Olsson-Teitel form, {model}: beta = {number(ot['beta'], ot['beta_err'], ot.get('beta_sys'))} "
                     f"(Hatano's b - a = {number(ot['beta_hatano'], ot['beta_hatano_err'])}, "
                     f"{ot['beta_difference_sigma']:+.1f}σ stat, difference sys "
                     f"{number(ot.get('beta_difference_sys'))}), "
                     f"Delta = {number(ot['delta'], ot['delta_err'], ot.get('delta_sys'))} "
                     f"(a = {number(ot['a_hatano'], ot['a_hatano_err'])}, {ot['delta_difference_sigma']:+.1f}σ stat, "
                     f"difference sys {number(ot.get('delta_difference_sys'))}), "
                     f"chi2/dof {number(ot['chi2_red'])} ({ot['dof']})")
    for model, fit in payload.get("mu_i", {}).items():
        symbol = "J" if fit.get("dynamics") == "overdamped" else "I"
        lines.append(f"mu({symbol}), {model}: mu1 = {number(fit['mu1'], fit['mu1_err'])}, mu2 = "
                     f"{number(fit['mu2'], fit['mu2_err'])}, {symbol}0 = {number(fit['i0'], fit['i0_err'])}, "
                     f"chi2/dof {number(fit['chi2_red'])} ({fit['dof']}); {fit.get('n_marked', 0)} marked "
                     f"({fit.get('marked_policy', 'keep')})")
    for model, check in payload["bagnold"].items():
        lines.append(f"low-density slope, {model}, phi = {check['phi']:g}: d log S / d log gamma = "
                     f"{check['slope']:.3f} ± {check['slope_err']:.3f} ({low_density_regime(check)})")
    lines += [f"not collapsed: {error}" for error in payload["errors"]]
    return "\n".join(lines)
