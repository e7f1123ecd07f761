"""The Olsson–Teitel scaling form of the shear stress, fitted directly, and its relation to Hatano's.

P. Olsson and S. Teitel, Phys. Rev. Lett. 99, 178001 (2007), Eq. (2); Hatano, Eq. (8):

    gamma / S = |Phi|**beta f_pm(S / |Phi|**Delta),    Phi = phi_J - phi,

with S the shear stress and gamma the shear rate (any consistent units: the exponents are unit-free; jamrheo's
are d = M = zeta = 1, ``docs/conventions.md``). Rewritten as S = |Phi|**Delta g(gamma / |Phi|**(Delta + beta))
(Hatano, Eq. 9) it is Hatano's form of S with a = Delta and b = Delta + beta: the two forms are one hypothesis,
and beta = b - a, Delta = a must hold between the two fits of the same data (``olsson_teitel_relation``). They
differ in the axes of the collapse: OT's control variable is S (x = log S - Delta log|Phi|) and its observable
gamma / S (y = log(gamma/S) - beta log|Phi|), so the Houdayer–Hartmann quality measures the deviations from the
master curve along another direction, with other points bracketing each point, and the fit is a check of the
collapse as well as the comparison with Olsson & Teitel's published exponents.

Change of variables. The fit is ``collapse.fit_collapse`` itself (Houdayer–Hartmann quality, Nelder–Mead,
bootstrap) on a ``ScalingData`` whose ``rate`` field holds S and whose ``value`` field holds gamma / S: its
exponents (a, b) are (beta, Delta). The rate is exact; only S carries an error, and it enters both axes, fully
anti-correlated: a shift eps of log S moves a point by (+eps, -eps) in (x, y). The quality counts vertical
deviations only, so the x-error is propagated into y through the local slope of the master curve: the
point's vertical distance from the curve changes by -(1 + dY/dx) eps, and with s = d log S / d log gamma at
fixed phi (the local slope of the flow curve) 1 + dY/dx = 1/s exactly, so the error of y is

    dy = (dS / S) / (s ln 10)        (x-error set to zero, its effect carried by y),

the error of log gamma that would move the point along its own flow curve as far as dS does. To first order
in the errors the residuals divided by their errors are then those of Hatano's fit of the same points: the two
fits weigh the data alike. s is estimated from the data, per density, as the slope of log S vs log gamma
between the neighbouring rates (one-sided at the ends), with the error ``slope_err`` that dS gives it.

Points left out. Where s is not resolved (s <= max(min_slope, 2 slope_err)) the point sits on a vertical piece
of OT's master curve — the dynamic yield-stress plateau above phi_J, S nearly independent of gamma — where a
vertical distance from the curve measures nothing (it is dominated by the curvature over the x-error), and
where S does not increase with gamma, gamma / S is not a function of S; densities with a single rate have no
slope. Those points are left out of the OT fit and listed (``OlssonTeitelFit.excluded``); their information
(the plateau height, which fixes a = Delta in Hatano's fit) is the direction OT's axes cannot weigh. Measured
on the synthetic data of the tests (a = 1.2, b = 1.9, 3% errors, 7 rates over 3 decades, 10 data sets):
8–10 of 56 points left out, all on plateaus above phi_J; beta within 1.5 sigma and Delta within 1.1 sigma of
the truth in 10 of 10, chi2_red 1.4–2.5 (Hatano's fit of the same data: 1.8 on average; the excess over 1 is
the interpolation error of the straight-line master curve, ``docs/analysis.md``); with b = 2.9 (beta = 1.7, as
for overdamped dynamics) 0–2 points left out, both exponents within 1.9 sigma, chi2_red 0.8–1.7. Neglecting
the x-error instead (dy = dS / (S ln 10)) gave chi2_red 120–190 and Delta many sigma off: the plateau points'
tiny x-errors become huge vertical ones.

Errors. Statistical, from ``fit_collapse``'s bootstrap: with ``resample="errors"`` it redraws every gamma / S
within dy at fixed S, which to first order is the same as redrawing S (the part of a shift of S along the flow
curve changes no residual). Systematic, from the variants of ``analysis.systematics`` (|Phi| windows, the
largest rates dropped, phi_J fixed or fitted, a correction to scaling, the other marked-point policy), the
same as for Hatano's collapse: ``olsson_teitel_systematics`` chooses each variant's state points in the S data
— so "the largest rates" are the largest gamma, not the largest S, which is what the rate axis would hold after
the change of variables — and only then changes the variables (local slopes and left-out points recomputed
within the variant) and fits. The correction-to-scaling variant multiplies gamma / S by (1 + c |Phi|^omega).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from jamrheo.analysis.collapse import LN10, CollapseError, CollapseFit, FloatArray, ScalingData, fit_collapse
from jamrheo.analysis.systematics import CORRECTION_TOGGLES, Systematics, largest_shift, systematic_variants
from jamrheo.statistics import in_combined_sigmas

#: The observable name of the transformed data (``OlssonTeitelFit.data``).
OBSERVABLE = "gamma_over_shear_stress"
#: Points with a local slope d log S / d log gamma at or below this are left out (see the module docstring).
#: 0.05: the error of log(gamma/S) is then at most 20 times that of log S; flatter points are on the plateau.
MIN_SLOPE = 0.05
#: ... and so are points whose slope is within this many of its own errors of zero (slope not resolved).
SLOPE_RESOLUTION = 2.0


def local_slopes(data: ScalingData) -> tuple[FloatArray, FloatArray]:
    """d log O / d log gamma at fixed phi at every point, and its standard error from the error bars.

    Per density, with the rates sorted: the chord slope between the neighbouring rates (between the point and
    its one neighbour at the first and the last rate); the error assumes independent errors of the points. NaN
    for a density with a single rate (or two points at one rate).
    """
    slope = np.full(data.phi.size, math.nan)
    slope_err = np.full(data.phi.size, math.nan)
    log_rate = np.log10(data.rate)
    log_value = np.log10(data.value)
    log_err = data.error / (data.value * LN10)
    for phi in np.unique(data.phi):
        curve = np.flatnonzero(data.phi == phi)
        curve = curve[np.argsort(data.rate[curve], kind="stable")]
        if curve.size < 2:
            continue
        low = curve[np.maximum(np.arange(curve.size) - 1, 0)]
        high = curve[np.minimum(np.arange(curve.size) + 1, curve.size - 1)]
        span = log_rate[high] - log_rate[low]
        with np.errstate(divide="ignore", invalid="ignore"):
            slope[curve] = np.where(span > 0, (log_value[high] - log_value[low]) / span, math.nan)
            slope_err[curve] = np.where(span > 0, np.hypot(log_err[high], log_err[low]) / span, math.nan)
    return slope, slope_err


@dataclass
class OlssonTeitelTransform:
    """S data in OT's variables: ``data`` (rate = S, value = gamma / S, propagated error), and what was left out.

    ``kept``: the indices, in the S data, of the points in ``data``; ``slope``: the local slope of every S point;
    ``excluded``: the points left out, each with phi, rate, its local slope and why.
    """

    data: ScalingData
    kept: np.ndarray
    slope: FloatArray
    excluded: list[dict[str, object]] = field(default_factory=list)


def olsson_teitel_data(data_s: ScalingData, min_slope: float = MIN_SLOPE) -> OlssonTeitelTransform:
    """The change of variables of the module docstring: S data into (S, gamma / S) with the error dy.

    ``data_s``: the shear stress (after the marked-point policy, ``collapse.handle_marked``, if one applies:
    its errors are propagated as they are). Marks travel with the points.
    """
    if not min_slope > 0:
        raise CollapseError(f"min_slope: must be > 0 (got {min_slope!r})")
    slope, slope_err = local_slopes(data_s)
    resolved = np.isfinite(slope) & (slope > np.maximum(min_slope, SLOPE_RESOLUTION * np.nan_to_num(slope_err)))
    excluded: list[dict[str, object]] = []
    for i in np.flatnonzero(~resolved):
        if not math.isfinite(slope[i]):
            reason = "a single rate at this density: no local slope"
        elif slope[i] <= 0:
            reason = "S does not increase with gamma here: gamma/S is not a function of S"
        else:
            reason = "flow curve flat within its errors (yield-stress plateau): vertical on OT's axes"
        excluded.append({"phi": float(data_s.phi[i]), "rate": float(data_s.rate[i]), "slope": float(slope[i]),
                         "reason": reason})
    kept = np.flatnonzero(resolved)
    ratio = data_s.rate / data_s.value
    # relative error of gamma/S: (dS/S) / s, i.e. dy = (dS/S) / (s ln 10); the x-error is carried by y
    relative = data_s.error / data_s.value / np.where(resolved, slope, 1.0)
    transformed = ScalingData(data_s.phi, data_s.value, ratio, ratio * relative, OBSERVABLE, data_s.marks).subset(kept)
    return OlssonTeitelTransform(transformed, kept, slope, excluded)


@dataclass
class OlssonTeitelFit:
    """Olsson–Teitel exponents of gamma / S = |Phi|**beta f(S / |Phi|**Delta), with bootstrap errors.

    ``collapse``: the fit of the transformed data (its a = beta, b = Delta; quality, chi2_red and dof as for
    any collapse, over the points kept); ``data``: those data (rate = S, value = gamma / S), e.g. for a collapse
    figure; ``source_observable``: the observable transformed (the shear stress); ``excluded``: points left out.
    """

    collapse: CollapseFit
    data: ScalingData
    source_observable: str
    n_source_points: int
    excluded: list[dict[str, object]] = field(default_factory=list)

    @property
    def beta(self) -> float:
        return self.collapse.a

    @property
    def beta_err(self) -> float:
        return self.collapse.a_err

    @property
    def delta(self) -> float:
        return self.collapse.b

    @property
    def delta_err(self) -> float:
        return self.collapse.b_err

    @property
    def phi_j(self) -> float:
        return self.collapse.phi_j

    def as_row(self) -> dict[str, object]:
        """Flat numbers for a table or JSON: beta, beta_err, delta, delta_err, phi_j(_err), chi2_red, dof, ...,
        and the correction to scaling of gamma / S (``correction_c``, ``correction_omega``; None without one)."""
        fit = self.collapse
        return {
            "beta": fit.a, "beta_err": fit.a_err, "delta": fit.b, "delta_err": fit.b_err, "phi_j": fit.phi_j,
            "phi_j_err": fit.phi_j_err if fit.phi_j_err is not None else math.nan, "chi2_red": fit.chi2_red,
            "dof": fit.dof, "quality": fit.quality, "n_points": fit.n_points, "n_excluded": len(self.excluded),
            "correction_c": fit.correction_amplitude, "correction_omega": fit.correction_exponent,
        }


def fit_olsson_teitel(
    data_s: ScalingData,
    phi_j: float = 0.646,
    bootstrap: int = 100,
    seed: int = 0,
    fit_phi_j: bool = False,
    start: tuple[float, float] | None = None,
    resample: str = "errors",
    min_slope: float = MIN_SLOPE,
    correction: bool = False,
) -> OlssonTeitelFit:
    """Fit beta and Delta of gamma / S = |Phi|**beta f_pm(S / |Phi|**Delta) to the shear-stress data ``data_s``.

    The change of variables and the points left out: module docstring. Works for any dynamics and dimension
    (inertial, overdamped; 2D, 3D): only the flow curves S(phi, gamma) enter. ``phi_j``, ``fit_phi_j``,
    ``bootstrap``, ``seed``, ``resample``, ``correction`` (gamma / S times 1 + c |Phi|^omega): as for
    ``fit_collapse``; ``start``: (beta, Delta) to start from,
    e.g. (b - a, a) of Hatano's fit (default: the best point of ``fit_collapse``'s coarse grid). Raises
    CollapseError when, after the points with unresolved slopes are left out, a branch lacks 2 densities with
    2 rates each.
    """
    transform = olsson_teitel_data(data_s, min_slope)
    try:
        fit = fit_collapse(transform.data, phi_j, fit_phi_j, bootstrap, seed, start=start, resample=resample,
                           correction=correction)
    except CollapseError as error:
        raise CollapseError(
            f"Olsson-Teitel form of {data_s.observable} ({len(transform.excluded)} of {data_s.phi.size} points left "
            f"out for unresolved local slopes d log S / d log gamma <= {min_slope:g}): {error}") from error
    return OlssonTeitelFit(fit, transform.data, data_s.observable, int(data_s.phi.size), transform.excluded)


def olsson_teitel_refit(data_s: ScalingData, phi_j: float, fit_phi_j: bool, start: tuple[float, float],
                        correction: bool, min_slope: float = MIN_SLOPE) -> CollapseFit:
    """One systematic variant of the OT fit (``analysis.systematics.Refit``): the variant's S points changed to
    OT's variables, then ``fit_collapse`` without bootstrap; its a = beta, b = Delta."""
    transform = olsson_teitel_data(data_s, min_slope)
    return fit_collapse(transform.data, phi_j, fit_phi_j, bootstrap=0, start=start, correction=correction)


def olsson_teitel_systematics(
    raw_s: ScalingData, ot_fit: OlssonTeitelFit, phi_j_start: float, fit_phi_j: bool, marked_policy: str,
    min_slope: float = MIN_SLOPE, correction: bool = False,
) -> tuple[dict[str, float], Systematics]:
    """Systematic errors of beta, Delta (and phi_J, where fitted) of ``ot_fit``: the largest shift over the variants.

    ``raw_s``: the shear stress before the marked-point policy ``marked_policy`` (``ot_fit`` is the fit of
    ``handle_marked(raw_s, marked_policy)``, with ``min_slope``); ``phi_j_start``: the phi_J held in the
    variants that fix it (with ``fit_phi_j``, the "phi_J fixed at the start" one; ``analyze`` passes the
    starting phi_J of Hatano's fit, so that both forms' variants hold the same value). ``correction``: whether
    ``ot_fit`` has a correction to scaling (``fit_olsson_teitel(..., correction=)``); the variant that toggles
    it counts under the rules of ``analysis.systematics``.
    Returns {beta_sys, delta_sys, phi_j_sys} (NaN where no variant could be fitted; phi_j_sys NaN unless phi_J
    is fitted) and the variants themselves (their a, b are beta, Delta: ``variant_rows`` names them so).
    """
    variants = systematic_variants(raw_s, ot_fit.collapse, phi_j_start, fit_phi_j, correction, marked_policy,
                                   refit=partial(olsson_teitel_refit, min_slope=min_slope))
    errors = variants.errors(ot_fit.collapse, phi_j_fitted=fit_phi_j)
    return {"beta_sys": errors["a_sys"], "delta_sys": errors["b_sys"], "phi_j_sys": errors["phi_j_sys"]}, variants


def variant_rows(systematics: Systematics) -> list[dict[str, object]]:
    """The OT variants as rows for a table or JSON, with their exponents named beta and Delta, not a and b."""
    names = {"a": "beta", "b": "delta"}
    return [{names.get(key, key): value for key, value in vars(variant).items()} for variant in systematics.variants]


def relation_systematics(relation: dict[str, float], ot_variants: Systematics,
                         hatano_variants: Systematics) -> dict[str, float]:
    """Systematic errors of the differences of ``olsson_teitel_relation``, from the refits both forms share.

    The two forms' refits carry the same names (``olsson_teitel_systematics`` and ``systematic_variants`` make
    the same choices of |Phi| window, rates, phi_J and marked points, when both nominal fits are made with the
    same options, as ``analyze`` makes them). For each refit counted and fitted in both, the difference
    beta_ot - (b - a) (and Delta_ot - a) is recomputed; ``beta_difference_sys`` and ``delta_difference_sys`` are
    the largest shifts of those from the nominal differences, the same definition as every other *_sys. So a
    difference that the analysis choices move more than its statistical error is not read as a failure of
    beta = b - a. ``relation_variants``: how many refits entered (NaN sys where none did).

    The refit that toggles the correction to scaling is left out: the two forms' corrections are different
    models (Hatano's divides S by 1 + c |Phi|^omega; the same factor on OT's gamma / S leaves S / |Phi|^Delta,
    the other axis, uncorrected), so that refit's difference measures the mismatch of the corrections, not the
    relation. For the same reason an analysis with ``--correction`` compares two differently corrected nominal
    fits: read the relation from one without it.
    """
    hatano = {v.name: v for v in hatano_variants.variants
              if v.counted and math.isfinite(v.a) and math.isfinite(v.b) and v.name not in CORRECTION_TOGGLES.values()}
    beta_differences: list[float] = []
    delta_differences: list[float] = []
    for ot in ot_variants.variants:
        partner = hatano.get(ot.name)
        if partner is None or not (ot.counted and math.isfinite(ot.a) and math.isfinite(ot.b)):
            continue
        # Variant.a / .b hold beta / Delta for the Olsson-Teitel form, a / b for Hatano's
        beta_differences.append(ot.a - (partner.b - partner.a))
        delta_differences.append(ot.b - partner.a)
    return {
        "beta_difference_sys": largest_shift(relation["beta_difference"], beta_differences),
        "delta_difference_sys": largest_shift(relation["delta_difference"], delta_differences),
        "relation_variants": len(beta_differences),
    }


def olsson_teitel_relation(ot_fit: OlssonTeitelFit, hatano_fit: CollapseFit) -> dict[str, float]:
    """beta = b - a and Delta = a between OT's fit and Hatano's fit of the same shear stress.

    Returns beta_ot(_err), beta_hatano (= b - a) and its bootstrap error, delta_ot(_err), a_hatano(_err), and the
    differences ``beta_difference`` = beta_ot - (b - a), ``delta_difference`` = Delta_ot - a, their combined
    statistical error sqrt(err_ot^2 + err_hatano^2) (``*_difference_err``) and each in units of it (``*_sigma``;
    NaN without bootstrap errors).
    The combined error treats the two fits as independent. They fit the same points, so their noise is
    correlated and partly cancels in the difference, but they weigh the points differently (other bracketing
    points, the plateau points left out of OT's fit), which adds a difference of its own. Measured on synthetic
    data with exact scaling (10 sets each, 3% errors): |sigma| <= 1.1 for beta = 0.7 (a = 1.2, b = 1.9) and
    <= 2.2 for beta = 1.7 (a = 1.2, b = 2.9). Raises CollapseError when the two fits are of different
    observables, or at different phi_J with phi_J fixed in both.
    """
    if ot_fit.source_observable != hatano_fit.observable:
        raise CollapseError(f"Olsson-Teitel relation: the OT fit is of {ot_fit.source_observable!r}, Hatano's fit "
                            f"of {hatano_fit.observable!r}; compare fits of the same shear stress")
    fixed = ot_fit.collapse.phi_j_err is None and hatano_fit.phi_j_err is None
    if fixed and abs(ot_fit.phi_j - hatano_fit.phi_j) > 1e-12:
        raise CollapseError(f"Olsson-Teitel relation: phi_J differs (OT {ot_fit.phi_j:g}, Hatano "
                            f"{hatano_fit.phi_j:g}) with phi_J fixed; fix both at one value or fit it in both")
    beta_difference = ot_fit.beta - hatano_fit.beta
    delta_difference = ot_fit.delta - hatano_fit.a
    return {
        "beta_ot": ot_fit.beta, "beta_ot_err": ot_fit.beta_err,
        "beta_hatano": hatano_fit.beta, "beta_hatano_err": hatano_fit.beta_err,
        "delta_ot": ot_fit.delta, "delta_ot_err": ot_fit.delta_err,
        "a_hatano": hatano_fit.a, "a_hatano_err": hatano_fit.a_err,
        "beta_difference": beta_difference,
        "beta_difference_err": math.hypot(ot_fit.beta_err, hatano_fit.beta_err),
        "beta_difference_sigma": in_combined_sigmas(beta_difference, ot_fit.beta_err, hatano_fit.beta_err),
        "delta_difference": delta_difference,
        "delta_difference_err": math.hypot(ot_fit.delta_err, hatano_fit.a_err),
        "delta_difference_sigma": in_combined_sigmas(delta_difference, ot_fit.delta_err, hatano_fit.a_err),
    }
