"""Hatano's Figs. 1–5 from our data: panel (a) linear force, (b) Hertzian force; PNG and PDF.

Fig. 1 S vs γ; Fig. 2 collapse of S with γ² (Bagnold) lines; Fig. 3 P_zz vs γ; Fig. 4 collapse of P_zz with γ²
lines (dashed, as in the paper); Fig. 5 collapse of T with γ² (solid) and γ (dotted) lines. Error bars are the
time-series errors of the runs (seeds combined); one colour per φ across panels; open symbols above φ_J.
For overdamped dynamics (issue #9) the same five figures carry the guides of its Newtonian flow below φ_J
(S, P_zz ∝ γ; T ∝ γ²) instead of Bagnold's, and no T ∝ γ line above φ_J (a claim of the inertial paper).
The drawing is ``jamrheo.analysis.plots``; this module only lays out the paper's figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from jamrheo.analysis import plots
from jamrheo.analysis.collapse import CollapseError, ScalingData
from jamrheo.analysis.table import scaling_data


@dataclass(frozen=True)
class FigureSpec:
    """One of the paper's figures: ``kind`` "flow" (O vs γ) or "collapse"; guide lines of a collapse."""

    number: int
    kind: str
    observable: str
    title: str
    caption: str
    guides: tuple[plots.Guide, ...] = ()


PAPER_FIGURES = (
    FigureSpec(1, "flow", "shear_stress", "Fig. 1: shear stress vs shear rate",
               "The shear-rate dependence of the shear stress S at several densities. (a) Linear force model. "
               "(b) Hertzian force model."),
    FigureSpec(2, "collapse", "shear_stress", "Fig. 2: collapse of the shear stress",
               "Collapse of the data of Fig. 1 with S = |Φ|^a 𝒮±(γ/|Φ|^b), a = y_Φ, b = y_Φ/y_γ (our fitted "
               "exponents and φ_J). The solid lines are ∝ γ² (Bagnold). (a) Linear. (b) Hertz.",
               (plots.BAGNOLD_GUIDE,)),
    FigureSpec(3, "flow", "pressure_zz", "Fig. 3: normal stress vs shear rate",
               "The shear-rate dependence of the pressure (the normal stress P_zz) at several densities. "
               "(a) Linear. (b) Hertz."),
    FigureSpec(4, "collapse", "pressure_zz", "Fig. 4: collapse of the normal stress",
               "Collapse of the data of Fig. 3 with P_zz = |Φ|^a 𝒫±(γ/|Φ|^b), a = y'_Φ, b = y'_Φ/y'_γ. The dashed "
               "lines are ∝ γ² (Bagnold). (a) Linear. (b) Hertz.",
               ((2.0, "below", "--", "∝ γ² (Bagnold)"),)),
    FigureSpec(5, "collapse", "temperature", "Fig. 5: collapse of the kinetic temperature",
               "Collapse of the kinetic temperature T = ⟨m δv²⟩/3 with T = |Φ|^a 𝒯±(γ/|Φ|^b), a = x_Φ, "
               "b = x_Φ/x_γ. Solid lines ∝ γ² (Bagnold), dotted lines ∝ γ (T ∝ γ above φ_J). (a) Linear. (b) Hertz.",
               (plots.BAGNOLD_GUIDE, plots.LINEAR_GUIDE)),
)


#: Figs. 1–5 of overdamped data: the collapses' guides and captions of Newtonian flow (plots.default_guides)
OVERDAMPED_FIGURES = (
    PAPER_FIGURES[0],
    replace(PAPER_FIGURES[1], guides=plots.default_guides("shear_stress", "overdamped"),
            caption="Collapse of the data of Fig. 1 with S = |Φ|^a 𝒮±(γ/|Φ|^b), a = y_Φ, b = y_Φ/y_γ (our fitted "
                    "exponents and φ_J). The solid lines are ∝ γ: overdamped flow below φ_J is Newtonian. "
                    "(a) Linear. (b) Hertz."),
    PAPER_FIGURES[2],
    replace(PAPER_FIGURES[3], guides=plots.default_guides("pressure_zz", "overdamped"),
            caption="Collapse of the data of Fig. 3 with P_zz = |Φ|^a 𝒫±(γ/|Φ|^b), a = y'_Φ, b = y'_Φ/y'_γ. The "
                    "solid lines are ∝ γ (Newtonian). (a) Linear. (b) Hertz."),
    replace(PAPER_FIGURES[4], title="Fig. 5: collapse of the non-affine velocity fluctuations",
            guides=plots.default_guides("temperature", "overdamped"),
            caption="Collapse of T = (1/N) Σ |c_i|² / dim, the non-affine velocity fluctuations of massless "
                    "particles (not a kinetic temperature; docs/conventions.md), with T = |Φ|^a 𝒯±(γ/|Φ|^b). Solid "
                    "lines ∝ γ² (Newtonian flow: c ∝ γ). (a) Linear. (b) Hertz."),
)
FIGURES_OF_DYNAMICS = {"inertial": PAPER_FIGURES, "overdamped": OVERDAMPED_FIGURES}


@dataclass(frozen=True)
class PaperFigure:
    spec: FigureSpec
    png: Path
    pdf: Path


def _datasets(rows: list[dict[str, Any]], models: Sequence[str], observable: str) -> dict[str, ScalingData]:
    datasets = {}
    for model in models:
        try:
            datasets[model] = scaling_data(rows, model, observable)
        except CollapseError:
            continue
    return datasets


def paper_figures(rows: list[dict[str, Any]], payload: dict[str, Any] | None, models: Sequence[str],
                  figures_dir: Path, dynamics: str = "inertial") -> list[PaperFigure]:
    """Draw Figs. 1–5 into ``figures_dir`` (``fig1.png``, ``fig1.pdf``, ...), with the guides of ``dynamics``
    ("inertial" or "overdamped"). A figure whose observable has no data is skipped; a collapse panel without a fit
    (the analysis failed for it) says "not collapsed"."""
    fits: dict[str, dict[str, Any]] = {}
    for row in (payload or {}).get("exponents", []):
        fits.setdefault(row["observable"], {})[row["model"]] = row
    drawn = []
    for spec in FIGURES_OF_DYNAMICS[dynamics]:
        datasets = _datasets(rows, models, spec.observable)
        if not datasets:
            continue
        target = figures_dir / f"fig{spec.number}"
        if spec.kind == "flow":
            png, pdf = plots.flow_curves(datasets, spec.observable, target, panel_labels=True)
        else:
            png, pdf = plots.collapse(datasets, fits.get(spec.observable, {}), spec.observable, target,
                                      guides=spec.guides, panel_labels=True)
        drawn.append(PaperFigure(spec, png, pdf))
    return drawn
