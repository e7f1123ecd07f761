"""Figures (matplotlib only here): flow curves and data collapses, as in Hatano's Figs. 1–5."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from jamrheo.analysis.collapse import ScalingData

LABELS = {"shear_stress": "S", "pressure_zz": "$P_{zz}$", "temperature": "T"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colours(phis: np.ndarray) -> dict[float, Any]:
    plt = _pyplot()
    cmap = plt.get_cmap("viridis")
    span = max(float(np.ptp(phis)), 1e-12)
    return {float(phi): cmap((phi - phis.min()) / span) for phi in phis}


def flow_curves(datasets: dict[str, ScalingData], observable: str, target: Path) -> list[Path]:
    """One log–log panel per model: the observable vs gamma at each phi, with error bars."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(datasets), figsize=(5.0 * len(datasets), 4.0), squeeze=False)
    for axis, (model, data) in zip(axes[0], datasets.items(), strict=True):
        phis = np.unique(data.phi)
        colours = _colours(phis)
        for phi in phis:
            on = data.phi == phi
            order = np.argsort(data.rate[on])
            axis.errorbar(data.rate[on][order], data.value[on][order], yerr=data.error[on][order], marker="o",
                          markersize=3, capsize=2, color=colours[float(phi)], label=f"φ = {phi:g}")
        axis.set(xscale="log", yscale="log", xlabel="shear rate γ", ylabel=LABELS.get(observable, observable),
                 title=f"{model}")
        axis.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    return _save(figure, target)


def collapse(datasets: dict[str, ScalingData], fits: dict[str, Any], observable: str, target: Path) -> list[Path]:
    """Scaled data O/|Φ|^a vs γ/|Φ|^b per model, with the Bagnold γ² guide (and γ¹ for T above φ_J)."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, len(datasets), figsize=(5.0 * len(datasets), 4.0), squeeze=False)
    for axis, (model, data) in zip(axes[0], datasets.items(), strict=True):
        fit = fits.get(model)
        if fit is None:
            axis.set_title(f"{model}: not collapsed")
            continue
        distance = fit["phi_j"] - data.phi
        keep = distance != 0
        x = data.rate[keep] / np.abs(distance[keep]) ** fit["b"]
        y = data.value[keep] / np.abs(distance[keep]) ** fit["a"]
        dy = data.error[keep] / np.abs(distance[keep]) ** fit["a"]
        phis = data.phi[keep]
        colours = _colours(np.unique(phis))
        for phi in np.unique(phis):
            on = phis == phi
            below = fit["phi_j"] > phi
            order = np.argsort(x[on])
            axis.errorbar(x[on][order], y[on][order], yerr=dy[on][order], marker="o" if below else "s",
                          markersize=3, capsize=1.5, color=colours[float(phi)],
                          markerfacecolor=colours[float(phi)] if below else "none", linestyle="none",
                          label=f"φ = {phi:g}")
        below_branch = distance[keep] > 0
        if below_branch.any():
            anchor = np.argmin(np.where(below_branch, x, np.inf))
            guide = np.logspace(np.log10(x.min()), np.log10(x.max()), 20)
            axis.plot(guide, y[anchor] * (guide / x[anchor]) ** 2, "k-", lw=0.8, label="∝ γ² (Bagnold)")
        if observable == "temperature" and (~below_branch).any():
            anchor = np.argmin(np.where(~below_branch, x, np.inf))
            guide = np.logspace(np.log10(x.min()), np.log10(x.max()), 20)
            axis.plot(guide, y[anchor] * (guide / x[anchor]), "k:", lw=0.8, label="∝ γ")
        label = LABELS.get(observable, observable)
        axis.set(xscale="log", yscale="log", xlabel=f"γ / |Φ|^{fit['b']:.2f}",
                 ylabel=f"{label} / |Φ|^{fit['a']:.2f}",
                 title=f"{model}: a = {fit['a']:.2f}, b = {fit['b']:.2f}, φ_J = {fit['phi_j']:.4g}")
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
        with io.atomic_path(path) as temporary:
            figure.savefig(temporary, format=suffix[1:], dpi=130)
        written.append(path)
    plt.close(figure)
    return written
