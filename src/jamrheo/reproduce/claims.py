"""The claims of Hatano's paper, each checked against our data with a verdict and the numbers behind it.

Every claim is one or more *checks*: a number of ours (value ± stat ± sys) against what the paper says. The
verdict rule (also in docs/reproduce.md):

- **undetermined** when ours could not be computed, has no error or a vanishing one (< 1e-6: the bootstrap never
  moved the fit, which is degenerate, not precise), or its error √(stat² + sys²) exceeds the check's
  *resolution* (``RESOLUTION``: the error beyond which the number cannot tell the paper's value from the
  obvious alternative, e.g. 0.25 for the static exponent, whose two candidates 1.0 and 1.5 are 0.5 apart);
- otherwise **agrees** when |ours − paper| ≤ 2σ with σ = √(stat² + sys² + paper_err²), and **disagrees** when not.

A missing systematic error (an analysis without it) counts as 0 and every such check says so in its reason;
the exception is the relation between the two scaling forms (``claim_scaling_forms``), undetermined without it.
Checks that are not "a number vs a number" (a yield stress exists; φ_J lies in a window; the exponents differ
between the models) follow the same 2σ logic; their docstrings say how. A claim agrees when all its checks
agree, disagrees when any disagrees, and is undetermined otherwise.

Notation: O = |Φ|^a 𝒪±(γ/|Φ|^b), Φ = φ_J − φ; a = y_Φ (y'_Φ, x_Φ for P_zz, T), b = y_Φ/y_γ; y_γ = a/b;
Olsson–Teitel β = b − a (see docs/analysis.md).
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from jamrheo.analysis.analyze import PAPER_TABLE_I
from jamrheo.analysis.collapse import CollapseError, ScalingData, bagnold_slope
from jamrheo.analysis.report import markdown_cell
from jamrheo.analysis.table import scaling_data
from jamrheo.reproduce.static_pressure import StaticExponent

AGREES, DISAGREES, UNDETERMINED = "agrees", "disagrees", "undetermined"
#: Errors (stat ⊕ sys) beyond which a check is undetermined, by kind of check (see the module docstring).
RESOLUTION = {
    "bagnold": 0.5,          # tells 2 (Bagnold) from 1.5 or 1
    "phi_j": 0.003,          # the width of the paper's window 0.645-0.648
    "exponent": 0.3,         # 3x Table I's errors; the two models differ by 0.3-0.7
    "y_gamma": 0.15,         # the two models' y_gamma differ by 0.12-0.15
    "yield_exponent": 0.3,   # as Table I's exponents
    "static_exponent": 0.25,  # tells 1.0 (linear) from 1.5 (Hertz)
    "temperature_slope": 0.3,  # tells 1 (T ∝ γ) from 2 (Bagnold) or 0
    "beta": 0.3,             # tells 0.7 (inertial) from 1.7 (overdamped, Olsson & Teitel)
    "beta_relation": 0.15,   # half of the inertial beta's 0.3: the forms must agree better than beta is judged
}
#: Two-sided tolerance in units of the combined error.
Z_AGREE = 2.0
#: A statistical error below this (relative to max(1, |value|)) means the bootstrap never moved the fit: a degenerate
#: fit (e.g. an exponent stuck where the data cannot constrain it), not a precise one.
DEGENERATE_ERROR = 1e-6
#: y_gamma = a / b as the paper quotes it (S: y_gamma, P_zz: y'_gamma); its error propagated from Table I.
PAPER_Y_GAMMA = {("linear", "shear_stress"): 0.63, ("hertz", "shear_stress"): 0.75,
                 ("linear", "pressure_zz"): 0.57, ("hertz", "pressure_zz"): 0.72}
#: Static pressure P ∝ |Φ|^e of unsheared packings (O'Hern et al.), quoted by the paper: e = α.
PAPER_STATIC_EXPONENT = {"linear": 1.0, "hertz": 1.5}
PAPER_PHI_J_WINDOW = (0.645, 0.648)
#: Yield-stress check: a density "has no yield stress" when S_y + 2σ stays below this fraction of S at its
#: lowest rate (the stress still falls clearly as γ → 0).
NO_YIELD_FRACTION = 0.2
SYMBOL = {"shear_stress": "S", "pressure_zz": "P_zz", "temperature": "T"}
EXPONENT_SYMBOL = {("shear_stress", "a"): "y_Φ", ("shear_stress", "b"): "y_Φ/y_γ",
                   ("pressure_zz", "a"): "y'_Φ", ("pressure_zz", "b"): "y'_Φ/y'_γ",
                   ("temperature", "a"): "x_Φ", ("temperature", "b"): "x_Φ/x_γ"}
MODEL_NAME = {"linear": "linear", "hertz": "Hertz"}


@dataclass(frozen=True)
class Check:
    """One comparison: ours (value ± stat ± sys; sys NaN = not estimated) against the paper's ``expected``."""

    label: str
    value: float
    stat: float
    sys: float
    expected: str
    verdict: str
    reason: str

    @property
    def ours(self) -> str:
        return format_value(self.value, self.stat, self.sys)


@dataclass(frozen=True)
class Claim:
    """A claim of the paper: its statement, how we test it, and the checks."""

    number: int
    title: str
    statement: str
    method: str
    checks: list[Check] = field(default_factory=list)

    @property
    def verdict(self) -> str:
        verdicts = [check.verdict for check in self.checks]
        if DISAGREES in verdicts:
            return DISAGREES
        if verdicts and all(verdict == AGREES for verdict in verdicts):
            return AGREES
        return UNDETERMINED

    @property
    def tally(self) -> str:
        counts = {verdict: sum(check.verdict == verdict for check in self.checks)
                  for verdict in (AGREES, DISAGREES, UNDETERMINED)}
        return ", ".join(f"{count} {verdict}" for verdict, count in counts.items() if count)


def _finite(value: float | None) -> bool:
    return value is not None and isinstance(value, int | float) and math.isfinite(value)


def format_value(value: float, stat: float, sys: float) -> str:
    """"1.234 ± 0.050 (stat) ± 0.100 (sys)"; a missing systematic error is written out as such."""
    if not _finite(value):
        return "not computed"
    text = f"{value:.4g}"
    text += f" ± {stat:.2g} (stat)" if _finite(stat) else " (no error)"
    text += f" ± {sys:.2g} (sys)" if _finite(sys) else " ± n/a (sys not estimated)"
    return text


def _own_error(stat: float, sys: float) -> float:
    return math.hypot(stat, sys if _finite(sys) else 0.0)


def _sys_note(sys: float) -> str:
    return "" if _finite(sys) else "; sys not estimated, taken as 0"


def _not_measurable(value: float, stat: float, sys: float, resolution: float) -> str | None:
    """The reason a check is undetermined, or None when the number can be judged."""
    if not _finite(value):
        return "could not be computed"
    if not _finite(stat):
        return "no error bar"
    if stat <= DEGENERATE_ERROR * max(1.0, abs(value)):
        return f"statistical error {stat:.1g}: the fit did not move under resampling (degenerate), cannot tell"
    own = _own_error(stat, sys)
    if own > resolution:
        return f"error {own:.2g} exceeds the resolution {resolution:g} of this check: cannot tell"
    return None


def _degenerate_exponent(row: dict[str, Any] | None) -> str | None:
    """Why a number derived from the collapse ``row`` (β = b − a, y_γ = a / b) cannot be judged, or None: one of
    its exponents a, b did not move under resampling. The derived number's own bootstrap error then comes from the
    other exponent alone and states a precision the pinned fit does not have (seen: b pinned, the same to 4
    digits for S, P_zz and T, on a 12-point grid with 2 degrees of freedom)."""
    for exponent in ("a", "b"):
        value, stat = cell(row, exponent), cell(row, f"{exponent}_err")
        if _finite(value) and _finite(stat) and stat <= DEGENERATE_ERROR * max(1.0, abs(value)):
            return (f"{exponent} = {value:.4g} did not move under resampling (a degenerate collapse): a number "
                    "derived from it cannot be judged")
    return None


def from_collapse(label: str, row: dict[str, Any] | None, column: str, paper: float, paper_err: float,
                  resolution: float, expected: str | None = None) -> Check:
    """``compare`` of a number derived from a's and b's collapse (``column`` of ``row``, with ``*_err``, ``*_sys``),
    undetermined when a or b is degenerate (``_degenerate_exponent``)."""
    check = compare(label, cell(row, column), cell(row, f"{column}_err"), cell(row, f"{column}_sys"), paper,
                    paper_err, resolution, expected)
    problem = _degenerate_exponent(row)
    if problem is None or check.verdict == UNDETERMINED:
        return check
    return replace(check, verdict=UNDETERMINED, reason=problem)


def compare(label: str, value: float, stat: float, sys: float, paper: float, paper_err: float,
            resolution: float, expected: str | None = None) -> Check:
    """Ours against a number of the paper: agrees when |ours − paper| ≤ 2√(stat² + sys² + paper_err²)."""
    expected = expected or (f"{paper:.3g} ± {paper_err:.2g}" if paper_err > 0 else f"{paper:.3g}")
    problem = _not_measurable(value, stat, sys, resolution)
    if problem or not (_finite(paper) and _finite(paper_err)):
        return Check(label, value, stat, sys, expected, UNDETERMINED, problem or "nothing to compare with")
    sigma = math.hypot(_own_error(stat, sys), paper_err)
    distance = abs(value - paper)
    verdict = AGREES if distance <= Z_AGREE * sigma else DISAGREES
    reason = (f"|ours − paper| = {distance:.3g} = {distance / sigma:.1f} σ, σ = √(stat² + sys² + paper²) = "
              f"{sigma:.2g}{_sys_note(sys)}")
    return Check(label, value, stat, sys, expected, verdict, reason)


def within(label: str, value: float, stat: float, sys: float, low: float, high: float, resolution: float) -> Check:
    """Ours against an interval of the paper: agrees when [value − 2σ, value + 2σ] meets [low, high]."""
    expected = f"in [{low:g}, {high:g}]"
    problem = _not_measurable(value, stat, sys, resolution)
    if problem:
        return Check(label, value, stat, sys, expected, UNDETERMINED, problem)
    sigma = _own_error(stat, sys)
    gap = max(low - value, value - high, 0.0)
    verdict = AGREES if gap <= Z_AGREE * sigma else DISAGREES
    reason = (f"distance to the interval {gap:.3g} = {gap / sigma:.1f} σ, σ = {sigma:.2g}" if gap > 0
              else "inside the interval") + _sys_note(sys)
    return Check(label, value, stat, sys, expected, verdict, reason)


def nonzero(label: str, value: float, stat: float, sys: float, paper: float, paper_err: float,
            resolution: float) -> Check:
    """A difference the paper finds nonzero (``paper`` ± ``paper_err``, sign included).

    Agrees when ours differs from 0 by more than 2σ with the paper's sign; disagrees when ours is significant
    with the opposite sign, or is consistent with 0 but not with the paper's difference (|ours − paper| >
    2√(σ² + paper_err²)); undetermined otherwise (our errors too large to see the paper's difference).
    """
    expected = f"≠ 0: {paper:+.2g} ± {paper_err:.2g}"
    problem = _not_measurable(value, stat, sys, resolution)
    if problem:
        return Check(label, value, stat, sys, expected, UNDETERMINED, problem)
    sigma = _own_error(stat, sys)
    combined = math.hypot(sigma, paper_err)
    significance = value / sigma if sigma > 0 else math.inf * np.sign(value)
    if abs(significance) > Z_AGREE:
        verdict = AGREES if np.sign(value) == np.sign(paper) else DISAGREES
        reason = f"ours differs from 0 by {abs(significance):.1f} σ (σ = {sigma:.2g})"
    elif abs(value - paper) > Z_AGREE * combined:
        verdict = DISAGREES
        reason = (f"ours is consistent with 0 ({abs(significance):.1f} σ) and {abs(value - paper) / combined:.1f} σ "
                  f"from the paper's difference")
    else:
        verdict = UNDETERMINED
        reason = f"ours is consistent with 0 ({abs(significance):.1f} σ) and with the paper's difference"
    return Check(label, value, stat, sys, expected, verdict, reason + _sys_note(sys))


def undetermined(label: str, expected: str, reason: str) -> Check:
    nan = math.nan
    return Check(label, nan, nan, nan, expected, UNDETERMINED, reason)


# --- numbers from the data -------------------------------------------------------------------------------------------

def power_law_slope(rate: np.ndarray, value: np.ndarray, error: np.ndarray, drop: str | None = None
                    ) -> tuple[float, float, float]:
    """Weighted slope of log O vs log γ, its statistical error (χ²-scaled, ``collapse.bagnold_slope``) and a
    systematic error: the change of the slope when the ``drop`` ("lowest" or "highest") rate is left out (NaN
    with fewer than 3 rates). (NaN, NaN, NaN) with fewer than 2 rates."""
    nan = math.nan
    order = np.argsort(rate)
    rate, value, error = rate[order], value[order], error[order]
    try:
        slope, stat = bagnold_slope(rate, value, error)
    except CollapseError:
        return nan, nan, nan
    sys = nan
    if drop is not None and np.unique(rate).size >= 3:
        keep = slice(1, None) if drop == "lowest" else slice(None, -1)
        sys = abs(slope - bagnold_slope(rate[keep], value[keep], error[keep])[0])
    return slope, stat, sys


def yield_value(rate: np.ndarray, value: np.ndarray, error: np.ndarray) -> tuple[float, float]:
    """γ → 0 extrapolation of a flow curve by a Herschel–Bulkley fit O = O_y + A γ^n (weighted by the errors,
    A ≥ 0, 0.05 ≤ n ≤ 4, O_y free in sign so that "no yield stress" shows as O_y ≈ 0): (O_y, its error).

    Needs ≥ 3 rates; with exactly 3 the error is the propagated one (no χ² scaling), with more it is scaled by
    √(χ²/dof) when the points scatter beyond their errors. (NaN, NaN) when it cannot be fitted.
    """
    from scipy.optimize import curve_fit

    nan = math.nan
    if np.unique(rate).size < 3:
        return nan, nan
    reference = float(rate.max())

    def herschel_bulkley(gamma: np.ndarray, offset: float, amplitude: float, power: float) -> np.ndarray:
        return offset + amplitude * (gamma / reference) ** power

    start = (0.5 * float(value.min()), float(value.max() - 0.5 * value.min()), 1.0)
    try:
        parameters, covariance = curve_fit(
            herschel_bulkley, rate, value, p0=start, sigma=error, absolute_sigma=True,
            bounds=([-np.inf, 0.0, 0.05], [np.inf, np.inf, 4.0]), maxfev=20000,
        )
    except (RuntimeError, ValueError):
        return nan, nan
    dof = rate.size - 3
    scale = 1.0
    if dof > 0:
        residual = (value - herschel_bulkley(rate, *parameters)) / error
        scale = math.sqrt(max(1.0, float(residual @ residual) / dof))
    variance = float(covariance[0, 0])
    return float(parameters[0]), math.sqrt(variance) * scale if math.isfinite(variance) else nan


@dataclass(frozen=True)
class YieldCurve:
    """γ → 0 extrapolations (``yield_value``) of one observable at every density above φ_J."""

    model: str
    observable: str
    phi: list[float]
    value: list[float]
    error: list[float]
    lowest_rate_value: list[float]


def yield_curve(data: ScalingData, model: str, phi_j: float) -> YieldCurve:
    phis, values, errors, lowest = [], [], [], []
    for phi in np.unique(data.phi[data.phi > phi_j]):
        on = data.phi == phi
        extrapolated, error = yield_value(data.rate[on], data.value[on], data.error[on])
        phis.append(float(phi))
        values.append(extrapolated)
        errors.append(error)
        lowest.append(float(data.value[on][np.argmin(data.rate[on])]))
    return YieldCurve(model, data.observable, phis, values, errors, lowest)


def yield_exponent(curve: YieldCurve, phi_j: float) -> tuple[float, float, float, int]:
    """Exponent of O_y ∝ |Φ|^e over the densities whose O_y is significant (> 2σ): (e, stat, sys, densities).

    stat from the weighted power-law fit; sys = the change of e when the density closest to φ_J (where the
    extrapolation is least reliable) is left out (NaN with fewer than 3 densities)."""
    phi, value, error = (np.array(column) for column in (curve.phi, curve.value, curve.error))
    keep = np.isfinite(value) & np.isfinite(error) & (error > 0) & (value > Z_AGREE * error)
    distance = phi[keep] - phi_j
    slope, stat, sys = power_law_slope(distance, value[keep], error[keep], drop="lowest")
    return slope, stat, sys, int(keep.sum())


# --- the claims ------------------------------------------------------------------------------------------------------

def _data(rows: list[dict[str, Any]], model: str, observable: str) -> ScalingData | None:
    try:
        return scaling_data(rows, model, observable)
    except CollapseError:
        return None


def exponent_row(payload: dict[str, Any] | None, model: str, observable: str) -> dict[str, Any] | None:
    for row in (payload or {}).get("exponents", []):
        if row.get("model") == model and row.get("observable") == observable:
            return dict(row)
    return None


def cell(row: dict[str, Any] | None, key: str) -> float:
    """A number of an exponent row; NaN when the row or the key is missing (older analyses lack ``*_sys``)."""
    value = (row or {}).get(key)
    return float(value) if isinstance(value, int | float) and value is not None else math.nan


def _paper_table_error(model: str, observable: str) -> float:
    a, a_err, b, b_err = PAPER_TABLE_I[(model, observable)]
    return (a / b) * math.hypot(a_err / a, b_err / b)


@dataclass
class ClaimInputs:
    """What the claims are computed from.

    Attributes:
        rows: the results table (``analysis.table.read_table``).
        payload: ``analysis.analyze.analyze_table``'s result, or None when the analysis failed.
        static: the static-pressure fits per model (``static_pressure.fit_static_exponent``).
        phi_j: the φ_J the analysis used.
        models: the models of the reproduction, in the paper's order.
    """

    rows: list[dict[str, Any]]
    payload: dict[str, Any] | None
    static: dict[str, StaticExponent]
    phi_j: float
    models: Sequence[str]


def _claim_bagnold(inputs: ClaimInputs) -> Claim:
    claim = Claim(1, "Bagnold scaling at low density",
                  "At lower densities the shear stress is proportional to γ² (Bagnold); so is the pressure.",
                  "Weighted slope of log O vs log γ over all rates at the lowest density (error χ²-scaled); "
                  "sys: change of the slope when the highest rate is left out. Expected 2.")
    for model in inputs.models:
        for observable in ("shear_stress", "pressure_zz"):
            label = f"{MODEL_NAME[model]}, d log {SYMBOL[observable]} / d log γ"
            data = _data(inputs.rows, model, observable)
            if data is None:
                claim.checks.append(undetermined(label, "2", "no data"))
                continue
            lowest = data.phi == data.phi.min()
            slope, stat, sys = power_law_slope(data.rate[lowest], data.value[lowest], data.error[lowest], "highest")
            claim.checks.append(compare(f"{label} at φ = {data.phi.min():g}", slope, stat, sys, 2.0, 0.0,
                                        RESOLUTION["bagnold"]))
    return claim


def _yield_checks(curve: YieldCurve, symbol: str) -> list[Check]:
    checks = []
    for phi, value, error, lowest in zip(curve.phi, curve.value, curve.error, curve.lowest_rate_value, strict=True):
        label = f"{MODEL_NAME[curve.model]}, φ = {phi:g}: {symbol}_y = lim γ→0 {symbol}"
        if not (_finite(value) and _finite(error)):
            checks.append(undetermined(label, "> 0", "Herschel–Bulkley fit impossible (needs ≥ 3 rates)"))
        elif value > Z_AGREE * error:
            checks.append(Check(label, value, error, math.nan, "> 0", AGREES,
                                f"{value / error:.1f} σ above 0 (stat only)"))
        elif value + Z_AGREE * error < NO_YIELD_FRACTION * lowest:
            checks.append(Check(label, value, error, math.nan, "> 0", DISAGREES,
                                f"consistent with 0 and below {NO_YIELD_FRACTION:g} × {symbol}(lowest rate) = "
                                f"{NO_YIELD_FRACTION * lowest:.3g} at 2σ (stat only)"))
        else:
            checks.append(Check(label, value, error, math.nan, "> 0", UNDETERMINED,
                                f"only {value / error:.1f} σ above 0, and the error allows a sizeable yield value"))
    return checks


def _claim_yield_and_phi_j(inputs: ClaimInputs, curves: dict[str, YieldCurve]) -> Claim:
    claim = Claim(2, "Dynamic yield stress above φ_J; 0.645 < φ_J < 0.648",
                  "At higher density the shear stress has a nonzero limit as γ → 0 (a dynamic yield stress); the "
                  "threshold φ_J is between 0.645 and 0.648.",
                  "Yield stress: Herschel–Bulkley fit S = S_y + A γ^n at each density above φ_J (≥ 3 rates); agrees "
                  f"when S_y > 2σ, disagrees when S_y + 2σ < {NO_YIELD_FRACTION:g} S(lowest rate). φ_J: the collapse "
                  "with φ_J fitted, per observable, against the window.")
    for model in inputs.models:
        if model in curves:
            claim.checks.extend(_yield_checks(curves[model], "S"))
        else:
            claim.checks.append(undetermined(f"{MODEL_NAME[model]}: S_y", "> 0", "no shear-stress data"))
    options = (inputs.payload or {}).get("options", {})
    for model in inputs.models:
        for observable in ("shear_stress", "pressure_zz", "temperature"):
            row = exponent_row(inputs.payload, model, observable)
            value, stat = cell(row, "phi_j_fit"), cell(row, "phi_j_fit_err")
            if not _finite(value) and options.get("fit_phi_j"):
                value, stat = cell(row, "phi_j"), cell(row, "phi_j_err")
            label = f"{MODEL_NAME[model]}, φ_J fitted from the collapse of {SYMBOL[observable]}"
            if not _finite(value):
                claim.checks.append(undetermined(label, "in [0.645, 0.648]", "φ_J was not fitted by the analysis"))
                continue
            sys = cell(row, "phi_j_fit_sys") if _finite(cell(row, "phi_j_fit")) else cell(row, "phi_j_sys")
            claim.checks.append(within(label, value, stat, sys, *PAPER_PHI_J_WINDOW,
                                       RESOLUTION["phi_j"]))
    return claim


def _claim_table_i(inputs: ClaimInputs) -> Claim:
    claim = Claim(3, "The twelve exponents of Table I",
                  "Table I: y_Φ, y_Φ/y_γ (S), y'_Φ, y'_Φ/y'_γ (P_zz), x_Φ, x_Φ/x_γ (T) for both force models.",
                  "Our collapse exponents a, b (stat: bootstrap; sys: spread over fit windows, φ_J fixed/fitted, "
                  "correction on/off) against Table I, with the combined error.")
    for model in inputs.models:
        for observable in ("shear_stress", "pressure_zz", "temperature"):
            row = exponent_row(inputs.payload, model, observable)
            paper = PAPER_TABLE_I[(model, observable)]
            for index, parameter in enumerate(("a", "b")):
                label = f"{MODEL_NAME[model]}, {EXPONENT_SYMBOL[(observable, parameter)]} ({parameter} of " \
                        f"{SYMBOL[observable]})"
                if row is None:
                    claim.checks.append(undetermined(label, f"{paper[2 * index]:g} ± {paper[2 * index + 1]:g}",
                                                     "not collapsed"))
                    continue
                claim.checks.append(compare(
                    label, cell(row, parameter), cell(row, f"{parameter}_err"), cell(row, f"{parameter}_sys"),
                    paper[2 * index], paper[2 * index + 1], RESOLUTION["exponent"]))
    return claim


def _claim_y_gamma(inputs: ClaimInputs) -> Claim:
    claim = Claim(4, "y_γ ≈ 0.63 / 0.75 and y'_γ ≈ 0.57 / 0.72",
                  "At φ_J, S ∝ γ^y_γ and P_zz ∝ γ^y'_γ with y_γ ≈ 0.63 (linear), 0.75 (Hertz) and y'_γ ≈ 0.57, 0.72.",
                  "From the collapse: y_γ = a/b (bootstrap stat, sys as the exponents). Directly: weighted slopes of "
                  "log O vs log γ over the highest rates at the densities closest to φ_J below and above it, which "
                  "bracket the exponent at φ_J: their midpoint, sys half their difference (⊕ their change when "
                  "the lowest rate of the window is left out). Paper errors propagated from Table I.")
    for model in inputs.models:
        for observable in ("shear_stress", "pressure_zz"):
            paper, paper_err = PAPER_Y_GAMMA[(model, observable)], _paper_table_error(model, observable)
            symbol = "y_γ" if observable == "shear_stress" else "y'_γ"
            row = exponent_row(inputs.payload, model, observable)
            claim.checks.append(from_collapse(
                f"{MODEL_NAME[model]}, {symbol} from the collapse of {SYMBOL[observable]}", row, "y_gamma", paper,
                paper_err, RESOLUTION["y_gamma"]))
            data = _data(inputs.rows, model, observable)
            label = f"{MODEL_NAME[model]}, {symbol} directly: d log {SYMBOL[observable]} / d log γ"
            if data is None:
                claim.checks.append(undetermined(label, f"{paper:g}", "no data"))
                continue
            value, stat, sys, where = direct_exponent(data, inputs.phi_j)
            check = compare(f"{label} next to φ_J", value, stat, sys, paper, paper_err, RESOLUTION["y_gamma"])
            claim.checks.append(Check(check.label, check.value, check.stat, check.sys, check.expected, check.verdict,
                                      f"{check.reason}; {where}"))
    return claim


def _high_rate_slope(data: ScalingData, phi: float) -> tuple[float, float, float]:
    on = np.flatnonzero(data.phi == phi)
    window = on[np.argsort(data.rate[on])][-max(3, math.ceil(on.size / 2)):]
    return power_law_slope(data.rate[window], data.value[window], data.error[window], "lowest")


def direct_exponent(data: ScalingData, phi_j: float) -> tuple[float, float, float, str]:
    """O ∝ γ^y at φ_J read off the flow curves next to it: (y, stat, sys, which densities and their slopes).

    At the density closest to φ_J on each side, the weighted slope of log O vs log γ over its highest rates (the
    upper half, at least 3: at finite |Φ| the lowest rates cross over). At φ_J the exponent lies between the two
    (below φ_J the curve steepens towards Bagnold's 2 as γ falls, above it flattens towards the yield value), so
    y is their midpoint, stat the error of the midpoint and sys half their difference ⊕ the change of the slopes
    when the lowest rate of the windows is left out. With a single branch, that branch's slope alone.
    """
    nan = math.nan
    slopes = []
    for side in (data.phi < phi_j, data.phi > phi_j):
        if side.any():
            closest = float(data.phi[side][np.argmin(np.abs(data.phi[side] - phi_j))])
            slope, stat, window = _high_rate_slope(data, closest)
            if _finite(slope):
                slopes.append((closest, slope, stat, window))
    if not slopes:
        return nan, nan, nan, "no density with >= 2 rates"
    where = "slopes: " + "; ".join(f"φ = {phi:g}: {slope:.3f} ± {stat:.2g}" for phi, slope, stat, _ in slopes)
    values = np.array([slope for _, slope, _, _ in slopes])
    stat = math.sqrt(sum(error**2 for _, _, error, _ in slopes)) / len(slopes)
    windows = [window for _, _, _, window in slopes]
    window_sys = math.sqrt(sum(value**2 for value in windows)) / len(slopes) if all(map(_finite, windows)) else 0.0
    sys = math.hypot(float(np.ptp(values)) / 2.0, window_sys)
    if len(slopes) == 1:
        where += " (one branch only)"
        sys = windows[0]
    return float(values.mean()), stat, sys, where


def _claim_yield_exponents(inputs: ClaimInputs, curves: dict[str, dict[str, YieldCurve]]) -> Claim:
    claim = Claim(5, "Dynamic yield stress ∝ |Φ|^y_Φ, dynamic yield pressure ∝ |Φ|^y'_Φ; static P ∝ |Φ|^α",
                  "S(Φ, γ → 0) ∝ |Φ|^y_Φ and P_zz(Φ, γ → 0) ∝ |Φ|^y'_Φ above φ_J; the dynamic yield pressure is not "
                  "the pressure at zero shear, which goes as |Φ|^1.0 (linear) and |Φ|^1.5 (Hertz).",
                  "Herschel–Bulkley γ → 0 values above φ_J (claim 2), then a weighted power-law fit against |Φ| "
                  "over the densities where they are > 2σ (sys: change when the density closest to φ_J is left out), "
                  "compared with Table I and with our collapse's a. Static: FIRE-relaxed unsheared packings, "
                  "P = tr(virial)/3V, mean over seeds, P ∝ |Φ|^e with φ_J fixed (sys: vs φ_J fitted).")
    for model in inputs.models:
        for observable, symbol in (("shear_stress", "y_Φ"), ("pressure_zz", "y'_Φ")):
            curve = curves.get(observable, {}).get(model)
            label = f"{MODEL_NAME[model]}, {SYMBOL[observable]}_y ∝ |Φ|^e"
            paper, paper_err = PAPER_TABLE_I[(model, observable)][:2]
            if curve is None:
                claim.checks.append(undetermined(label, f"e = {symbol} = {paper:g}", "no data"))
                continue
            exponent, stat, sys, used = yield_exponent(curve, inputs.phi_j)
            label += f" ({used} densities)"
            claim.checks.append(compare(f"{label} vs Table I", exponent, stat, sys, paper, paper_err,
                                        RESOLUTION["yield_exponent"], f"e = {symbol} = {paper:g} ± {paper_err:g}"))
            row = exponent_row(inputs.payload, model, observable)
            ours_a = cell(row, "a")
            ours_err = _own_error(cell(row, "a_err"), cell(row, "a_sys"))
            claim.checks.append(compare(
                f"{label} vs our collapse", exponent, stat, sys, ours_a, ours_err if _finite(ours_err) else 0.0,
                RESOLUTION["yield_exponent"],
                f"e = our {symbol} = {format_value(ours_a, cell(row, 'a_err'), cell(row, 'a_sys'))}"))
    for model in inputs.models:
        fit = inputs.static.get(model)
        paper = PAPER_STATIC_EXPONENT[model]
        label = f"{MODEL_NAME[model]}, static P ∝ |Φ|^e"
        if fit is None:
            claim.checks.append(undetermined(label, f"{paper:g}", "static packings not measured"))
            continue
        claim.checks.append(compare(f"{label} (φ_J = {fit.phi_j:g}, {len(fit.phi)} densities)", fit.exponent,
                                    fit.exponent_err, fit.systematic, paper, 0.0, RESOLUTION["static_exponent"]))
        row = exponent_row(inputs.payload, model, "pressure_zz")
        a, a_err, a_sys = cell(row, "a"), cell(row, "a_err"), cell(row, "a_sys")
        paper_a, paper_a_err = PAPER_TABLE_I[(model, "pressure_zz")][:2]
        claim.checks.append(nonzero(
            f"{MODEL_NAME[model]}, y'_Φ (collapse) − static e", a - fit.exponent, math.hypot(a_err, fit.exponent_err),
            math.hypot(a_sys, fit.systematic) if _finite(a_sys) and _finite(fit.systematic) else math.nan,
            paper_a - paper, paper_a_err, RESOLUTION["yield_exponent"]))
    return claim


def _claim_model_dependence(inputs: ClaimInputs) -> Claim:
    claim = Claim(6, "The exponents depend on the force model",
                  "The exponents are not universal: they differ between the linear and the Hertzian force model.",
                  "Hertz minus linear for each exponent, error √(σ_H² + σ_L²) with σ = stat ⊕ sys; against Table I's "
                  "differences (agrees when ours is > 2σ from 0 with the paper's sign).")
    if not {"linear", "hertz"} <= set(inputs.models):
        claim.checks.append(undetermined("Hertz − linear", "≠ 0", "needs both models"))
        return claim
    for observable in ("shear_stress", "pressure_zz", "temperature"):
        hertz, linear = (exponent_row(inputs.payload, model, observable) for model in ("hertz", "linear"))
        for index, parameter in enumerate(("a", "b")):
            paper_h, paper_l = PAPER_TABLE_I[("hertz", observable)], PAPER_TABLE_I[("linear", observable)]
            paper = paper_h[2 * index] - paper_l[2 * index]
            paper_err = math.hypot(paper_h[2 * index + 1], paper_l[2 * index + 1])
            label = f"Hertz − linear, {EXPONENT_SYMBOL[(observable, parameter)]}"
            stats = [cell(row, f"{parameter}_err") for row in (hertz, linear)]
            systematics = [cell(row, f"{parameter}_sys") for row in (hertz, linear)]
            claim.checks.append(nonzero(
                label, cell(hertz, parameter) - cell(linear, parameter), math.hypot(*stats),
                math.hypot(*systematics) if all(_finite(value) for value in systematics) else math.nan,
                paper, paper_err, RESOLUTION["exponent"]))
    return claim


def _claim_temperature(inputs: ClaimInputs) -> Claim:
    claim = Claim(7, "T ∝ γ above φ_J",
                  "Above the jamming density the kinetic temperature is proportional to γ (dotted lines of Fig. 5).",
                  "At each density above φ_J, the weighted slope of log T vs log γ over its three lowest rates; "
                  "combined over the densities by inverse-variance weighting (error χ²-scaled). Expected 1.")
    for model in inputs.models:
        label = f"{MODEL_NAME[model]}, d log T / d log γ above φ_J, lowest rates"
        data = _data(inputs.rows, model, "temperature")
        if data is None:
            claim.checks.append(undetermined(label, "1", "no data"))
            continue
        slopes, errors, parts = [], [], []
        for phi in np.unique(data.phi[data.phi > inputs.phi_j]):
            on = np.flatnonzero(data.phi == phi)
            lowest = on[np.argsort(data.rate[on])][:3]
            slope, stat, _ = power_law_slope(data.rate[lowest], data.value[lowest], data.error[lowest])
            if _finite(slope) and _finite(stat) and stat > 0:
                slopes.append(slope)
                errors.append(stat)
                parts.append(f"φ = {phi:g}: {slope:.2f} ± {stat:.2f}")
        if not slopes:
            claim.checks.append(undetermined(label, "1", "no density above φ_J with ≥ 2 rates"))
            continue
        weights = 1.0 / np.array(errors) ** 2
        mean = float(np.sum(weights * np.array(slopes)) / weights.sum())
        error = math.sqrt(1.0 / weights.sum())
        if len(slopes) > 1:
            chi2 = float(np.sum(weights * (np.array(slopes) - mean) ** 2)) / (len(slopes) - 1)
            error *= math.sqrt(max(1.0, chi2))
        check = compare(label, mean, error, math.nan, 1.0, 0.0, RESOLUTION["temperature_slope"])
        claim.checks.append(Check(check.label, check.value, check.stat, check.sys, check.expected, check.verdict,
                                  f"{check.reason}; per density: {'; '.join(parts)}"))
    return claim


def beta_checks(inputs: ClaimInputs, model: str, paper: float, paper_err: float, resolution: float,
                expected: str) -> list[Check]:
    """β of ``model`` against ``paper`` ± ``paper_err`` from both scaling forms: the Olsson–Teitel fit
    γ/S = |Φ|^β f(S/|Φ|^Δ) and β = b − a of Hatano's collapse of S, each with stat and sys."""
    ot = (inputs.payload or {}).get("olsson_teitel", {}).get(model)
    row = exponent_row(inputs.payload, model, "shear_stress")
    name = MODEL_NAME[model]
    return [
        compare(f"{name}, β of the Olsson–Teitel fit", cell(ot, "beta"), cell(ot, "beta_err"), cell(ot, "beta_sys"),
                paper, paper_err, resolution, expected),
        from_collapse(f"{name}, β = b − a of the collapse of S", row, "beta", paper, paper_err, resolution, expected),
    ]


#: the relation's differences: (prefix of ``*_difference``, ``*_difference_err`` and ``*_difference_sys`` in the
#: payload's olsson_teitel entry, the label's symbol, the expectation shown)
_RELATION_TERMS = (
    ("beta", "β_OT − (b − a)", "0 (β = b − a)"),
    ("delta", "Δ_OT − a", "0 (Δ = a)"),
)


def claim_scaling_forms(inputs: ClaimInputs, number: int) -> Claim:
    """The two scaling forms are one hypothesis: β_OT = b − a and Δ_OT = a between the Olsson–Teitel fit and
    Hatano's collapse of the same S (issue #9's check of the relation).

    Each difference against 0 (resolution ``RESOLUTION["beta_relation"]``). Its stat is √(stat_OT² +
    stat_Hatano²), the fits taken as independent; its sys the largest shift of the difference over the refits
    both forms share (``relation_systematics``), which carries what the forms' different weighting of the same
    points adds (on exact-scaling synthetic data the difference reached 2.2 stat σ: docs/analysis.md). Without
    that sys a difference is undetermined, not judged on stat alone.
    """
    claim = Claim(number, "One scaling hypothesis in two forms: β_OT = b − a and Δ_OT = a",
                  "Hatano's S = |Φ|^a F(γ/|Φ|^b), rewritten as Olsson and Teitel's γ/S = |Φ|^β f(S/|Φ|^Δ), gives "
                  "β = b − a and Δ = a (the paper's Eq. 8 and its discussion).",
                  "Both forms fitted to the same S: the differences β_OT − (b − a) and Δ_OT − a against 0 (stat of "
                  "both fits combined, sys the largest shift over the refits both forms share).")
    for model in inputs.models:
        ot = (inputs.payload or {}).get("olsson_teitel", {}).get(model)
        for key, symbol, expected in _RELATION_TERMS:
            label = f"{MODEL_NAME[model]}, {symbol}"
            difference, difference_sys = cell(ot, f"{key}_difference"), cell(ot, f"{key}_difference_sys")
            stat = cell(ot, f"{key}_difference_err")
            if _finite(difference) and not _finite(difference_sys):
                claim.checks.append(Check(label, difference, stat, difference_sys, expected, UNDETERMINED,
                                          "no systematic error of the difference (systematics off, or no refit "
                                          "fitted in both forms): the forms weigh the points differently, so the "
                                          "statistical error alone would judge it too strictly"))
            else:
                claim.checks.append(compare(label, difference, stat, difference_sys, 0.0, 0.0,
                                            RESOLUTION["beta_relation"], expected))
    return claim


def _claim_beta(inputs: ClaimInputs) -> Claim:
    claim = Claim(8, "Olsson–Teitel β = y_Φ/y_γ − y_Φ ≈ 0.7",
                  "Written in the Olsson–Teitel form, γ/S = |Φ|^β f(S/|Φ|^Δ) with Δ = y_Φ and β = b − a ≈ 0.7 here "
                  "(inertial dynamics), against 1.7 for overdamped dynamics.",
                  "β from the Olsson–Teitel fit of S and β = b − a of Hatano's collapse of S (bootstrap stat, sys "
                  "as the exponents; the relation between the two is claim 10). The paper states 0.7 for the "
                  "linear model; the Hertz value is Table I's b − a.")
    for model in inputs.models:
        a, a_err, b, b_err = PAPER_TABLE_I[(model, "shear_stress")]
        paper = 0.7 if model == "linear" else b - a
        expected = f"{paper:.2g} ± {math.hypot(a_err, b_err):.2g}" + (" (Table I's b − a)" if model == "hertz" else "")
        claim.checks.extend(beta_checks(inputs, model, paper, math.hypot(a_err, b_err), RESOLUTION["beta"],
                                        expected))
    return claim


#: Hatano's statements on xi: xi ~ gamma^-0.25 (from earlier work) and xi ~ |Phi|^-0.5 (derived from his
#: exponents); neither is measured in the paper. Largest error of a slope that can be judged: 0.1, so that a
#: flat xi (slope 0) cannot agree with -0.25.
XI_RATE_EXPONENT = -0.25
XI_DENSITY_EXPONENT = -0.5
XI_SLOPE_RESOLUTION = 0.1


def _xi_points(rows: Sequence[dict[str, Any]], model: str) -> list[dict[str, Any]]:
    from jamrheo.analysis.table import model_of

    return [row for row in rows if model_of(row) == model and math.isfinite(float(row.get("correlation_length",
                                                                                         math.nan)))]


def _interior(row: dict[str, Any]) -> bool:
    """ξ is an interior minimum (not the box limit, where it is only a lower bound L/2)."""
    return row.get("correlation_length_at_box_limit") is False


#: A point whose ξ lies within this many of its errors of L/2 may be set by the box: C's minimum cannot lie beyond
#: L/2, so there the measured ξ is censored (the verdict rule's 2σ).
XI_BOX_SIGMAS = 2.0
#: Densities below φ_J with a measured ξ that the |Φ| slope needs (a slope, its χ²-scaled error and the shift
#: when the lowest |Φ| is dropped).
XI_MIN_DENSITIES = 3


def _box_half(row: dict[str, Any]) -> float:
    """L/2 of the run's box along the flow (``correlation_length_box_half``), NaN where the table lacks it."""
    return float(row.get("correlation_length_box_half", math.nan))


def _box_bounded(row: dict[str, Any]) -> bool:
    """ξ at the box limit, or within XI_BOX_SIGMAS errors of it (L/2, ``_box_half``)."""
    if not _interior(row):
        return True
    half = _box_half(row)
    reach = float(row["correlation_length"]) + XI_BOX_SIGMAS * float(row.get("correlation_length_err", 0.0))
    return math.isfinite(half) and reach >= half


def _xi_slope_check(label: str, rows: list[dict[str, Any]], abscissa: np.ndarray, paper: float, expected: str,
                    note: str) -> Check:
    """The slope of log ξ over the interior points of ``rows`` (``abscissa``: γ or |Φ| of every row) against
    ``paper``; undetermined when any of ``rows`` is bounded by the box, whatever the slope of the rest: C's minimum
    cannot lie beyond L/2, so near it ξ may be the box's and not the flow's, and which way that moves the slope
    depends on where along the abscissa those points lie (conservative: a slope far from the paper's is then not
    called a disagreement either)."""
    interior = np.array([_interior(row) for row in rows], dtype=bool)
    values = np.array([float(row["correlation_length"]) for row in rows])
    errors = np.array([float(row["correlation_length_err"]) for row in rows])
    slope, stat, sys = power_law_slope(abscissa[interior], values[interior], errors[interior], "lowest")
    check = compare(label, slope, stat, sys, paper, 0.0, XI_SLOPE_RESOLUTION, expected)
    bounded = [row for row in rows if _box_bounded(row)]
    if not bounded:
        return Check(label, check.value, check.stat, check.sys, expected, check.verdict, check.reason + note)
    halves = sorted({round(half, 3) for half in map(_box_half, bounded) if math.isfinite(half)})
    half = "" if not halves else f" = {halves[0]:g}" if len(halves) == 1 else f" = {halves[0]:g}–{halves[-1]:g}"
    box = f"{len(bounded)} of {len(rows)} points here at or within {XI_BOX_SIGMAS:g}σ of the box limit L/2{half}"
    if check.verdict == UNDETERMINED:
        return Check(label, check.value, check.stat, check.sys, expected, UNDETERMINED,
                     f"{check.reason}; {box}{note}")
    return Check(label, check.value, check.stat, check.sys, expected, UNDETERMINED,
                 f"{box}: ξ there may be the box's, not the flow's; cannot tell (as measured: {check.reason}){note}")


def _xi_density_rate(points: list[dict[str, Any]], phi_j: float) -> float | None:
    """The lowest rate with a ξ at XI_MIN_DENSITIES distinct densities below φ_J (points run before ξ was
    measured have none), or None when no rate has as many."""
    for rate in sorted({float(row["rate"]) for row in points}):
        densities = {float(row["phi"]) for row in points if float(row["rate"]) == rate and float(row["phi"]) < phi_j}
        if len(densities) >= XI_MIN_DENSITIES:
            return rate
    return None


def claim_correlation_length(inputs: ClaimInputs, number: int) -> Claim:
    """ξ ∝ γ^−0.25 at the density closest to φ_J, and ξ ∝ |Φ|^−0.5 below φ_J at the lowest rate with a ξ at
    XI_MIN_DENSITIES densities; a slope with a point near the box limit is undetermined (``_xi_slope_check``)."""
    claim = Claim(number, "ξ ∝ γ^−0.25 and ξ ∝ |Φ|^−0.5",
                  "Hatano takes ξ ∝ γ^−0.25 from earlier work and derives ξ ∝ |Φ|^−0.5 from his exponents; "
                  "neither is measured in the paper.",
                  "ξ of every run: the minimum of the transverse velocity correlation C(Δy) (Olsson–Teitel's g(x)). "
                  "Slope of log ξ vs log γ at the density closest to φ_J, and of log ξ vs log |Φ| over the "
                  "densities below φ_J at the lowest rate with ξ at 3 of them; points whose C has no interior "
                  "minimum before L/2 (ξ ≥ L/2, a lower bound) are left out and counted, and a slope with any point "
                  "at or within 2σ of L/2 is undetermined (the box, not the flow, may set ξ there).")
    for model in inputs.models:
        points = _xi_points(inputs.rows, model)
        name = MODEL_NAME[model]
        if not points:
            claim.checks.append(undetermined(f"{name}, ξ vs γ", "slope −0.25", "no ξ in the results table"))
            continue
        limited = sum(not _interior(row) for row in points)
        note = f"; {limited} of {len(points)} points at the box limit L/2 left out" if limited else ""
        closest = min({float(row["phi"]) for row in points}, key=lambda phi: abs(phi - inputs.phi_j))
        near = [row for row in points if float(row["phi"]) == closest]
        claim.checks.append(_xi_slope_check(f"{name}, ξ vs γ at φ = {closest:g}", near,
                                            np.array([float(row["rate"]) for row in near]), XI_RATE_EXPONENT,
                                            "slope −0.25", note))
        rate = _xi_density_rate(points, inputs.phi_j)
        if rate is None:
            claim.checks.append(undetermined(f"{name}, ξ vs |Φ|", "slope −0.5", f"no rate has a ξ at "
                                             f"{XI_MIN_DENSITIES} densities below φ_J{note}"))
            continue
        below = [row for row in points if float(row["rate"]) == rate and float(row["phi"]) < inputs.phi_j]
        claim.checks.append(_xi_slope_check(f"{name}, ξ vs |Φ| at γ = {rate:g}", below,
                                            np.array([inputs.phi_j - float(row["phi"]) for row in below]),
                                            XI_DENSITY_EXPONENT, "slope −0.5", note))
    return claim


def evaluate_claims(inputs: ClaimInputs) -> list[Claim]:
    """The eight claims of the paper, in its order, the correlation length (claim 9, the paper's last) and the
    relation between the two scaling forms (claim 10, implied by the paper's Eq. 8)."""
    curves: dict[str, dict[str, YieldCurve]] = {}
    for observable in ("shear_stress", "pressure_zz"):
        for model in inputs.models:
            data = _data(inputs.rows, model, observable)
            if data is not None:
                curves.setdefault(observable, {})[model] = yield_curve(data, model, inputs.phi_j)
    builders: list[Callable[[], Claim]] = [
        lambda: _claim_bagnold(inputs),
        lambda: _claim_yield_and_phi_j(inputs, curves.get("shear_stress", {})),
        lambda: _claim_table_i(inputs),
        lambda: _claim_y_gamma(inputs),
        lambda: _claim_yield_exponents(inputs, curves),
        lambda: _claim_model_dependence(inputs),
        lambda: _claim_temperature(inputs),
        lambda: _claim_beta(inputs),
        lambda: claim_correlation_length(inputs, 9),
        lambda: claim_scaling_forms(inputs, 10),
    ]
    return [build() for build in builders]


# --- output ----------------------------------------------------------------------------------------------------------

VERDICT_RULE = (
    "Verdict of a check: undetermined when ours could not be computed, its error vanishes (a degenerate fit) or its "
    "error √(stat² + sys²) exceeds the check's resolution; otherwise agrees when |ours − paper| ≤ 2σ, "
    "σ = √(stat² + sys² + paper_err²), and "
    "disagrees when not (a missing sys counts as 0, and the check says so). A claim agrees when all its checks "
    "agree, disagrees when any disagrees, and is undetermined otherwise. Details: docs/reproduce.md."
)


def claims_json(claims: Sequence[Claim]) -> list[dict[str, Any]]:
    return [{**{key: value for key, value in asdict(claim).items() if key != "checks"},
             "verdict": claim.verdict, "tally": claim.tally,
             "checks": [{**asdict(check), "ours": check.ours} for check in claim.checks]} for claim in claims]


def claims_markdown(claims: Sequence[Claim], header: str = "", after_summary: str = "") -> str:
    """``claims.md``: a summary table of the verdicts, ``after_summary`` (Markdown, e.g. the exponent table), then
    every claim with its checks."""
    lines = [header.rstrip(), "", "| # | claim | verdict | checks |", "|---|---|---|---|"] if header else [
        "| # | claim | verdict | checks |", "|---|---|---|---|"]
    lines += [f"| {claim.number} | {markdown_cell(claim.title)} | **{claim.verdict}** | {claim.tally} |"
              for claim in claims]
    lines += ["", VERDICT_RULE, ""]
    if after_summary:
        lines += [after_summary.rstrip(), ""]
    for claim in claims:
        lines += [f"## {claim.number}. {claim.title}: {claim.verdict}", "", f"Paper: {claim.statement}", "",
                  f"How: {claim.method}", "", "| check | ours | paper | verdict | why |", "|---|---|---|---|---|"]
        lines += [f"| {markdown_cell(check.label)} | {markdown_cell(check.ours)} | {markdown_cell(check.expected)} "
                  f"| {check.verdict} | {markdown_cell(check.reason)} |" for check in claim.checks]
        lines.append("")
    return "\n".join(lines) + "\n"


def claims_html(claims: Sequence[Claim]) -> str:
    """The claims table of the HTML report (``<table id="claims">``), one row per check."""
    escape = html.escape
    rows = []
    for claim in claims:
        for index, check in enumerate(claim.checks):
            first = (f"<td rowspan='{len(claim.checks)}'>{claim.number}</td><td rowspan='{len(claim.checks)}'>"
                     f"<b>{escape(claim.title)}</b><br><span class='files'>{escape(claim.statement)}</span></td>"
                     f"<td rowspan='{len(claim.checks)}' class='{claim.verdict}'>{claim.verdict}<br>"
                     f"<span class='files'>{escape(claim.tally)}</span></td>") if index == 0 else ""
            rows.append(f"<tr>{first}<td>{escape(check.label)}</td><td>{escape(check.ours)}</td>"
                        f"<td>{escape(check.expected)}</td><td class='{check.verdict}'>{check.verdict}</td>"
                        f"<td>{escape(check.reason)}</td></tr>")
    return ("<table id='claims'><tr><th>#</th><th>claim</th><th>verdict</th><th>check</th><th>ours</th>"
            "<th>paper</th><th>verdict</th><th>why</th></tr>" + "".join(rows) + "</table>"
            f"<p class='files'>{escape(VERDICT_RULE)}</p>")
