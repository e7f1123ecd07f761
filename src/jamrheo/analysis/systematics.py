"""Systematic errors of collapse exponents: how far they move under analysis choices one could defend.

The bootstrap error of a collapse (``fit_collapse``) is statistical only: it says how much the exponents
would scatter if the runs were repeated, *for this analysis*. Effective exponents also move with the choices
of the analysis, and near a critical point those shifts (corrections to scaling, finite N, a wrong phi_J)
are usually larger than the noise. The variants refitted here are the ones the statistics issue names:

- the |Phi| window shrunk to 75% and 50% of its range (closer to phi_J, where corrections are smaller), and
  the exponents extrapolated to a vanishing window from the full and the half one, linearly (the shift a
  correction to scaling c |Phi| makes is proportional to the window);
- the largest one and two shear rates dropped (further into the scaling regime);
- phi_J fitted instead of fixed, or fixed at the starting value instead of fitted;
- the leading correction to scaling (1 + c |Phi|^omega) switched on, or off;
- the marked points (unconverged, non-stationary, inconsistent seeds) excluded instead of inflated, or the
  other way round.

The systematic error of an exponent is the largest shift of a variant from the nominal fit, max |a_v - a|:
a deliberately conservative choice (the spread, not its root mean square), since the variants are few and
not a random sample. Variants that cannot be fitted (too little data left) are reported with NaN and do not
count; nor does a correction-to-scaling fit that the data do not determine (its exponent omega at a bound of
its range, or a "correction" larger than MAX_CORRECTION times the leading term somewhere in the data: then
c |Phi|^omega trades with |Phi|^a and a can run anywhere — measured on the demo preset, a = -2.3 for Hertz S).
Shifts include the statistical noise of the smaller data sets, so sys is not free of stat; the combined error
sqrt(stat^2 + sys^2) is what comparisons with other work use.

The variants select and re-weigh state points (phi, gamma); what is fitted to them is the ``refit`` argument of
``systematic_variants``: Hatano's collapse by default, or another form of the same data (the Olsson–Teitel form,
``olsson_teitel.olsson_teitel_refit``, which changes the variables only after the points are chosen, so that
"the largest rates dropped" means the largest gamma in every form).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from jamrheo.analysis.collapse import (
    CollapseError,
    CollapseFit,
    ScalingData,
    fit_collapse,
    handle_marked,
    window_mask,
)

#: (fraction of the |Phi| range kept, number of largest rates dropped)
WINDOW_VARIANTS = ((0.75, 0), (0.5, 0), (1.0, 1), (1.0, 2))
#: Largest |c| |Phi|^omega over the data for which a fitted correction still counts as a correction.
MAX_CORRECTION = 0.5
#: The range of omega searched by the fit (``collapse._minimise``); a fit at its edge is not determined.
OMEGA_BOUNDS = (0.1, 4.0)


#: Fits one variant's data without bootstrap: (data, phi_j, fit_phi_j, start, correction) -> fit, with phi_J held
#: at (or started from) phi_j and the exponents started from ``start``.
Refit = Callable[[ScalingData, float, bool, tuple[float, float], bool], CollapseFit]


def hatano_refit(data: ScalingData, phi_j: float, fit_phi_j: bool, start: tuple[float, float],
                 correction: bool) -> CollapseFit:
    """A variant of Hatano's collapse O = |Phi|^a F(gamma/|Phi|^b): ``fit_collapse`` without bootstrap."""
    return fit_collapse(data, phi_j, fit_phi_j, bootstrap=0, start=start, correction=correction)


def largest_shift(nominal: float, values: list[float]) -> float:
    """The largest |value - nominal| over the finite ``values`` (a systematic error), NaN when there is none."""
    shifts = [abs(value - nominal) for value in values if math.isfinite(value)]
    return max(shifts) if shifts else math.nan


#: the name of the refit that toggles the correction to scaling, by whether the nominal fit has one
CORRECTION_TOGGLES = {False: "with correction to scaling", True: "without correction to scaling"}


@dataclass
class Variant:
    """One refit: its exponents, and whether it counts towards the systematic error (``note``: why not).

    ``a``, ``b``: the exponents of the refitted form (Hatano's a, b; for the Olsson–Teitel form beta, Delta);
    ``n_points``: the points fitted, or the points the variant had where it could not be fitted.
    """

    name: str
    a: float
    b: float
    phi_j: float
    chi2_red: float
    n_points: int
    counted: bool = True
    note: str = ""


@dataclass
class Systematics:
    """Variant fits and the systematic errors they give (NaN where no variant could be fitted)."""

    variants: list[Variant] = field(default_factory=list)

    def errors(self, fit: CollapseFit, phi_j_fitted: bool) -> dict[str, float]:
        """a_sys, b_sys, y_gamma_sys, beta_sys, and phi_j_sys (NaN unless phi_J is fitted).

        y_gamma_sys and beta_sys are of Hatano's a / b and b - a: for another form (``refit``) only a_sys,
        b_sys and phi_j_sys mean anything (``olsson_teitel_systematics`` keeps those).
        """
        usable = [v for v in self.variants if v.counted and math.isfinite(v.a) and math.isfinite(v.b)]
        result = {
            "a_sys": largest_shift(fit.a, [v.a for v in usable]),
            "b_sys": largest_shift(fit.b, [v.b for v in usable]),
            "y_gamma_sys": largest_shift(fit.y_gamma, [v.a / v.b for v in usable]),
            "beta_sys": largest_shift(fit.beta, [v.b - v.a for v in usable]),
            "phi_j_sys": math.nan,
        }
        if phi_j_fitted:
            # only variants that fit phi_J say how well phi_J is determined
            fitted = [v.phi_j for v in usable if not v.name.startswith("phi_J fixed")]
            result["phi_j_sys"] = largest_shift(fit.phi_j, fitted)
        return result


def _undetermined_correction(fit: CollapseFit, data: ScalingData) -> str:
    """Why a fitted correction to scaling is not determined by the data ("" if it is, or there is none)."""
    if fit.correction_amplitude is None or fit.correction_exponent is None:
        return ""
    omega = fit.correction_exponent
    if min(abs(omega - bound) for bound in OMEGA_BOUNDS) < 1e-3:
        return f"correction exponent at the bound of its range (omega = {omega:.3g}): not determined"
    largest = abs(fit.correction_amplitude) * float(np.max(np.abs(fit.phi_j - data.phi))) ** omega
    if largest > MAX_CORRECTION:
        return f"the correction reaches {largest:.2g} of the leading term: not a correction, a and c trade off"
    return ""


def _variant(name: str, fit: CollapseFit | None, data: ScalingData) -> Variant:
    if fit is None or not math.isfinite(fit.quality):
        return Variant(name, math.nan, math.nan, math.nan, math.nan, data.phi.size, False, "too little data left")
    note = _undetermined_correction(fit, data)
    # the points fitted, which a form with its own exclusions (Olsson-Teitel's plateau points) has fewer of
    return Variant(name, fit.a, fit.b, fit.phi_j, fit.chi2_red, fit.n_points, not note, note)


def systematic_variants(
    raw: ScalingData,
    fit: CollapseFit,
    phi_j_start: float,
    fit_phi_j: bool,
    correction: bool,
    marked_policy: str,
    toggles: bool = True,
    refit: Refit = hatano_refit,
) -> Systematics:
    """Refit ``raw`` (before the marked-point policy) under each variant of the module docstring.

    ``fit`` is the nominal fit of ``handle_marked(raw, marked_policy)`` by ``refit``'s form (its a and b are
    that form's exponents; the variants start from them); ``phi_j_start`` the phi_J it started from (and was
    held at, unless ``fit_phi_j``). ``toggles=False`` skips the phi_J, correction and marks variants (windows
    and rates only).
    """
    data, _ = handle_marked(raw, marked_policy)
    start = (fit.a, fit.b)
    systematics = Systematics()
    for window, cut in WINDOW_VARIANTS:
        subset = data.subset(window_mask(data, fit.phi_j, window, cut))
        try:
            windowed = refit(subset, fit.phi_j, fit_phi_j, start, correction)
        except CollapseError:
            windowed = None
        name = f"|Phi| <= {window:.0%} of its range" if cut == 0 else f"{cut} largest rate(s) dropped"
        systematics.variants.append(_variant(name, windowed, subset))
    half = systematics.variants[WINDOW_VARIANTS.index((0.5, 0))]
    if half.counted:
        # a correction to scaling linear in |Phi| moves an effective exponent in proportion to the window, so the
        # fit over the full and the half window extrapolate to |Phi| -> 0 at 2 x (half) - (full)
        systematics.variants.append(Variant(
            "extrapolated to |Phi| -> 0 (linear in the window)", 2 * half.a - fit.a, 2 * half.b - fit.b,
            2 * half.phi_j - fit.phi_j, math.nan, half.n_points))
    if not toggles:
        return systematics

    def toggled(name: str, target: ScalingData, phi_free: bool, with_correction: bool) -> None:
        # a refit of phi_J starts from the nominal fitted value; a fixed phi_J is the starting one
        phi_j = fit.phi_j if phi_free and fit_phi_j else phi_j_start
        try:
            variant = refit(target, phi_j, phi_free, start, with_correction)
        except CollapseError:
            variant = None
        systematics.variants.append(_variant(name, variant, target))

    toggled("phi_J fixed at the start" if fit_phi_j else "phi_J fitted", data, not fit_phi_j, correction)
    toggled(CORRECTION_TOGGLES[correction], data, fit_phi_j, not correction)
    if np.any(raw.marked):
        other_policy = "inflate" if marked_policy == "exclude" else "exclude"
        other, _ = handle_marked(raw, other_policy)
        toggled(f"marked points {other_policy}d", other, fit_phi_j, correction)
    return systematics
