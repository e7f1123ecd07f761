"""Figures of the mu(I) rheology and of the correlation length (matplotlib only here, with the helpers and
conventions of ``analysis.plots``).

One panel per model, in the order of the ``datasets`` mapping; one colour per φ (the colours of ``plots``),
filled symbols on the flowing branch φ < φ_J, open ones above; error bars on both axes; the fitted local
rheology over the range of the flowing points it was fitted to, dashed beyond.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.mu_i import MuIData, MuIFit
from jamrheo.analysis.plots import _colours, _pyplot, _save, _title

#: axis labels of the dimensionless numbers (mathtext)
NUMBER_LABELS = {
    "inertial": r"inertial number $I = \gamma\,\bar d\,\sqrt{\rho/P_{zz}}$",
    "overdamped": r"viscous number $J = \zeta_b\,\gamma/P_{zz}$",
}


def mu_i_figure(datasets: Mapping[str, MuIData], fits: Mapping[str, MuIFit | None], target: Path,
                phi_j: float = 0.646, panel_labels: bool = False) -> list[Path]:
    """μ = S/P_zz against I (or J) per model, with the fit of ``fits[model]`` (None or absent: no curve).

    ``phi_j`` separates the filled (flowing) from the open symbols where a model has no fit (a fit's own φ_J
    otherwise); a cross marks the marked points (``MuIData.marks``), with how the fit took them. Writes ``target``
    as PNG and PDF; returns the two paths.
    """
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(datasets), figsize=(5.0 * len(datasets), 4.2), squeeze=False)
    colours = _colours(np.concatenate([data.phi for data in datasets.values()]))
    for index, (axis, (model, data)) in enumerate(zip(axes[0], datasets.items(), strict=True)):
        fit = fits.get(model)
        threshold = fit.phi_j if fit is not None else phi_j
        for phi in np.unique(data.phi):
            on = data.phi == phi
            order = np.argsort(data.number[on])
            flowing = phi < threshold
            axis.errorbar(data.number[on][order], data.mu[on][order], xerr=data.number_err[on][order],
                          yerr=data.mu_err[on][order], marker="o" if flowing else "s", markersize=3, capsize=1.5,
                          color=colours[float(phi)], markerfacecolor=colours[float(phi)] if flowing else "none",
                          linestyle="none", label=f"φ = {phi:g}")
        marked = data.marked_points
        if marked.any():
            how = {"inflate": "errors x2 in the fit", "exclude": "left out of the fit", "keep": "fitted as they are"}
            axis.plot(data.number[marked], data.mu[marked], linestyle="none", marker="x", markersize=4, color="k",
                      label="marked" + (f" ({how[fit.marked_policy]})" if fit is not None else ""))
        detail = "no fit"
        if fit is not None:
            low, high = fit.number_range
            inside = np.logspace(np.log10(low), np.log10(high), 100)
            span = np.logspace(np.log10(data.number.min()), np.log10(data.number.max()), 200)
            axis.plot(span, fit(span), color="k", lw=0.8, linestyle="--")
            axis.plot(inside, fit(inside), color="k", lw=1.2, label=rf"$\mu({data.symbol})$ fit, $\phi<\phi_J$")
            detail = (rf"$\mu_1$ = {fit.mu1:.3f}, $\mu_2$ = {fit.mu2:.3f}, ${data.symbol}_0$ = {fit.i0:.2g}, "
                      rf"$\chi^2$/dof = {fit.chi2_red:.2g}")
        axis.set(xscale="log", xlabel=NUMBER_LABELS[data.dynamics], ylabel=r"$\mu = S/P_{zz}$",
                 title=_title(index, model, panel_labels, detail))
        axis.title.set_fontsize(9)
        axis.legend(fontsize=6, ncol=2)
    figure.tight_layout()
    return _save(figure, target)


#: the guides' slopes: Hatano's xi ~ gamma^-0.25 (from earlier work) and xi ~ |Phi|^-0.5 (derived from his
#: exponents), the statements ``reproduce.claims`` judges (XI_RATE_EXPONENT, XI_DENSITY_EXPONENT)
GUIDE_EXPONENTS = {"rate": -0.25, "density": -0.5}


def correlation_length_figure(rows: list[dict[str, Any]], models: list[str], target: Path,
                              panel_labels: bool = False, against: str = "rate",
                              phi_j: float = 0.646) -> list[Path] | None:
    """ξ per model against γ (``against`` = "rate": one colour per φ, a γ^−0.25 guide, Hatano's statement) or
    against |Φ| = φ_J − φ below φ_J (``against`` = "density": one colour per γ, a |Φ|^−0.5 guide, the slope
    Hatano derives). ``rows``: a results table with seeds combined (one row per state point). Filled: an
    interior minimum of C; open: no minimum before L/2, ξ only a lower bound; the box limit L/2 dotted. Writes
    ``target`` as PNG and PDF and returns the paths; None when no row has a ξ (runs made before it was measured)
    or, against |Φ|, none lies below ``phi_j``."""
    from jamrheo.analysis.table import model_of

    if against not in ("rate", "density"):
        raise ValueError(f"against: 'rate' or 'density', not {against!r}")
    by_rate = against == "rate"
    with_xi = [row for row in rows if np.isfinite(float(row.get("correlation_length", np.nan)))
               and (by_rate or float(row["phi"]) < phi_j)]
    if not with_xi:
        return None

    def abscissa(row: dict[str, Any]) -> float:
        return float(row["rate"]) if by_rate else phi_j - float(row["phi"])

    def group(row: dict[str, Any]) -> float:  # the curves: one per phi against gamma, one per gamma against |Phi|
        return float(row["phi"]) if by_rate else float(np.log10(float(row["rate"])))

    plt = _pyplot()
    from matplotlib.ticker import NullFormatter  # after _pyplot, which chooses the backend

    figure, axes = plt.subplots(1, len(models), figsize=(5.0 * len(models), 4.2), squeeze=False)
    colours = _colours(np.array([group(row) for row in with_xi]))
    exponent = GUIDE_EXPONENTS[against]
    guide_label = rf"$\gamma^{{{exponent:g}}}$" if by_rate else rf"$|\Phi|^{{{exponent:g}}}$"
    for index, (axis, model) in enumerate(zip(axes[0], models, strict=True)):
        chosen = [row for row in with_xi if model_of(row) == model]
        for key in sorted({group(row) for row in chosen}):
            points = sorted((row for row in chosen if group(row) == key), key=abscissa)
            x = np.array([abscissa(row) for row in points])
            xi = np.array([float(row["correlation_length"]) for row in points])
            error = np.array([float(row.get("correlation_length_err", np.nan)) for row in points])
            interior = np.array([row.get("correlation_length_at_box_limit") is False for row in points])
            colour = colours[key]
            label = f"φ = {key:g}" if by_rate else f"γ = {10**key:.3g}"
            axis.errorbar(x[interior], xi[interior], yerr=error[interior], marker="o", markersize=3, capsize=1.5,
                          color=colour, linestyle="-", lw=0.6, label=label)
            axis.plot(x[~interior], xi[~interior], marker="^", markersize=4, markerfacecolor="none",
                      color=colour, linestyle="none")
        halves = [float(row["correlation_length_box_half"]) for row in chosen if "correlation_length_box_half" in row]
        if halves:
            axis.axhline(float(np.median(halves)), color="grey", lw=0.8, linestyle=":", label="L/2")
        if chosen:
            span = np.array([abscissa(row) for row in chosen])
            guide = np.logspace(np.log10(span.min()), np.log10(span.max()), 20)
            anchor = float(np.nanmedian([float(row["correlation_length"]) for row in chosen]))
            axis.plot(guide, anchor * (guide / np.sqrt(span.min() * span.max())) ** exponent, color="k", lw=0.8,
                      linestyle="--", label=guide_label)
        x_label = r"shear rate $\gamma$" if by_rate else rf"$|\Phi| = \phi_J - \phi$ ($\phi_J$ = {phi_j:g})"
        axis.set(xscale="log", yscale="log", xlabel=x_label, ylabel=r"correlation length $\xi$",
                 title=_title(index, model, panel_labels, "open: no minimum before L/2"))
        if chosen and math.floor(math.log10(span.max())) >= math.ceil(math.log10(span.min())):
            # a power of ten on the axis labels it; the minor labels of a decade or two would overlap
            axis.xaxis.set_minor_formatter(NullFormatter())
        axis.title.set_fontsize(9)
        if chosen:  # an empty panel has nothing to list (and legend() would warn)
            axis.legend(fontsize=6, ncol=2)
    figure.tight_layout()
    return _save(figure, target)
