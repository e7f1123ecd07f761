"""Scaling analysis of flow curves: data collapse, exponents with errors, figures and report."""

from jamrheo.analysis.collapse import (
    CollapseError,
    CollapseFit,
    ScalingData,
    bagnold_slope,
    collapse_quality,
    fit_collapse,
    stability_scan,
)

__all__ = [
    "CollapseError", "CollapseFit", "ScalingData", "bagnold_slope", "collapse_quality", "fit_collapse",
    "stability_scan",
]
