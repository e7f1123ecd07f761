"""Figures (matplotlib only here): flow curves and data collapses, as in Hatano's Figs. 1–5.

One panel per model, in the order of the ``datasets`` mapping (the paper's: (a) linear, (b) Hertz), with error
bars; one colour per φ, the same in every panel (viridis over all densities shown); open symbols above φ_J in
the collapses. Axis labels are the paper's symbols: γ (shear rate), S (shear stress), P_zz (normal stress),
T (kinetic temperature), Φ = φ_J − φ.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import ScalingData

#: the observables as mathtext symbols (axis labels)
SYMBOLS = {"shear_stress": "S", "pressure_zz": "P_{zz}", "temperature": "T"}
MODEL_TITLES = {"linear": "linear force", "hertz": "Hertzian force"}
#: Guide lines of the collapses: (power of γ, branch it is anchored on, line style, label).
BAGNOLD_GUIDE = (2.0, "below", "-", "∝ γ² (Bagnold)")
LINEAR_GUIDE = (1.0, "above", ":", "∝ γ")
#: overdamped flow below φ_J is Newtonian: S, P_zz ∝ γ, and the non-affine velocities c = F / ζ_b ∝ γ, so T ∝ γ²
NEWTONIAN_GUIDE = (1.0, "below", "-", "∝ γ (Newtonian)")
NEWTONIAN_TEMPERATURE_GUIDE = (2.0, "below", "-", "∝ γ² (Newtonian: c ∝ γ)")
Guide = tuple[float, str, str, str]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colours(phis: np.ndarray) -> dict[float, Any]:
    plt = _pyplot()
    cmap = plt.get_cmap("viridis")
    phis = np.unique(phis)
    span = max(float(np.ptp(phis)), 1e-12)
    return {float(phi): cmap(0.92 * (phi - phis.min()) / span) for phi in phis}


def _panels(datasets: Mapping[str, ScalingData]) -> tuple[Any, Any, dict[float, Any]]:
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(datasets), figsize=(5.0 * len(datasets), 4.2), squeeze=False)
    colours = _colours(np.concatenate([data.phi for data in datasets.values()]))
    return figure, axes[0], colours


def _title(index: int, model: str, panel_labels: bool, detail: str = "") -> str:
    name = MODEL_TITLES.get(model, model) if panel_labels else model
    prefix = f"({'abcdefghijklmnopqrstuvwxyz'[index]}) " if panel_labels else ""
    return f"{prefix}{name}{': ' + detail if detail else ''}"


def default_guides(observable: str, dynamics: str = "inertial") -> tuple[Guide, ...]:
    """Inertial: γ² (Bagnold) on the branch below φ_J, for T also γ¹ above φ_J (Hatano's Figs. 2, 4, 5).
    Overdamped: the Newtonian branch below φ_J, γ¹ for the stresses and γ² for T (no claim above φ_J)."""
    if dynamics == "overdamped":
        return (NEWTONIAN_TEMPERATURE_GUIDE,) if observable == "temperature" else (NEWTONIAN_GUIDE,)
    return (BAGNOLD_GUIDE, LINEAR_GUIDE) if observable == "temperature" else (BAGNOLD_GUIDE,)


def flow_curves(datasets: Mapping[str, ScalingData], observable: str, target: Path,
                panel_labels: bool = False) -> list[Path]:
    """One log–log panel per model: the observable vs γ at each φ, with error bars (Figs. 1, 3).

    ``panel_labels``: titles "(a) linear force", "(b) Hertzian force" as in the paper, else the model name.
    """
    figure, axes, colours = _panels(datasets)
    symbol = SYMBOLS.get(observable, observable)
    for index, (axis, (model, data)) in enumerate(zip(axes, datasets.items(), strict=True)):
        for phi in np.unique(data.phi):
            on = data.phi == phi
            order = np.argsort(data.rate[on])
            axis.errorbar(data.rate[on][order], data.value[on][order], yerr=data.error[on][order], marker="o",
                          markersize=3, capsize=2, color=colours[float(phi)], label=f"φ = {phi:g}")
        axis.set(xscale="log", yscale="log", xlabel=r"shear rate $\gamma$", ylabel=f"${symbol}$",
                 title=_title(index, model, panel_labels))
        axis.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    return _save(figure, target)


def collapse(datasets: Mapping[str, ScalingData], fits: Mapping[str, Any], observable: str, target: Path,
             guides: Sequence[Guide] | None = None, panel_labels: bool = False) -> list[Path]:
    """Scaled data O/|Φ|^a vs γ/|Φ|^b per model (``fits[model]`` holds a, b, phi_j), with guide lines
    (default ``default_guides``: γ² below φ_J, and γ above φ_J for T); open symbols above φ_J."""
    figure, axes, colours = _panels(datasets)
    guides = default_guides(observable) if guides is None else guides
    symbol = SYMBOLS.get(observable, observable)
    for index, (axis, (model, data)) in enumerate(zip(axes, datasets.items(), strict=True)):
        fit = fits.get(model)
        if fit is None:
            axis.set_title(_title(index, model, panel_labels, "not collapsed"))
            axis.set_axis_off()
            continue
        distance = fit["phi_j"] - data.phi
        keep = distance != 0
        x = data.rate[keep] / np.abs(distance[keep]) ** fit["b"]
        y = data.value[keep] / np.abs(distance[keep]) ** fit["a"]
        dy = data.error[keep] / np.abs(distance[keep]) ** fit["a"]
        phis = data.phi[keep]
        for phi in np.unique(phis):
            on = phis == phi
            below = fit["phi_j"] > phi
            order = np.argsort(x[on])
            axis.errorbar(x[on][order], y[on][order], yerr=dy[on][order], marker="o" if below else "s",
                          markersize=3, capsize=1.5, color=colours[float(phi)],
                          markerfacecolor=colours[float(phi)] if below else "none", linestyle="none",
                          label=f"φ = {phi:g}")
        below_branch = distance[keep] > 0
        for power, branch, style, label in guides:
            on_branch = below_branch if branch == "below" else ~below_branch
            if on_branch.any():
                anchor = np.argmin(np.where(on_branch, x, np.inf))
                guide = np.logspace(np.log10(x.min()), np.log10(x.max()), 20)
                axis.plot(guide, y[anchor] * (guide / x[anchor]) ** power, color="k", linestyle=style, lw=0.8,
                          label=label)
        axis.set(xscale="log", yscale="log", xlabel=rf"$\gamma/|\Phi|^{{{fit['b']:.2f}}}$",
                 ylabel=rf"${symbol}/|\Phi|^{{{fit['a']:.2f}}}$",
                 title=_title(index, model, panel_labels,
                              rf"$a$ = {fit['a']:.2f}, $b$ = {fit['b']:.2f}, $\phi_J$ = {fit['phi_j']:.4g}"))
        axis.set_ylim(y.min() / 3, y.max() * 3)
        axis.legend(fontsize=6, ncol=2)
    figure.tight_layout()
    return _save(figure, target)


def _save(figure: Any, target: Path) -> list[Path]:
    from jamrheo import io

    plt = _pyplot()
    written = []
    for suffix in (".png", ".pdf"):
        path = target.with_suffix(suffix)
        # no creation date in the PDF: the same data give the same bytes, so a reanalysis leaves a committed
        # figure unchanged unless its content changed
        metadata = {"CreationDate": None} if suffix == ".pdf" else None
        with io.atomic_path(path) as temporary:
            figure.savefig(temporary, format=suffix[1:], dpi=130, metadata=metadata)
        written.append(path)
    plt.close(figure)
    return written
