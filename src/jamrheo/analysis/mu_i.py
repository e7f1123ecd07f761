"""mu(I) rheology: the friction coefficient against the inertial (or viscous) number, and the local-rheology fit.

Quantities (units of ``docs/conventions.md``: lengths in large diameters d_large, masses in large-particle
masses M, and the damping zeta; S = -P_yz > 0 the shear stress, P_zz the normal stress along the gradient):

- friction coefficient mu = S / P_zz (dimensionless);
- inertial dynamics (``dynamics="inertial"``, the SLLOD engine of Hatano's paper): the inertial number
  I = gamma d_mean sqrt(rho / P_zz), with d_mean = f d_large + (1 - f) d_small the number-averaged diameter
  (f the number fraction of large particles; 0.85 for jamrheo's 50:50 mixture of d = 1, 0.7) and rho the
  material density of the particles. jamrheo's masses are m = (d / d_large)**3 with m_large = 1, so both
  species have rho = m_large / (pi d_large**3 / 6) = 6 / (pi d_large**3), which is 6/pi for d_large = 1;
- overdamped dynamics (``dynamics="overdamped"``: Olsson & Teitel's massless particles with the reservoir
  damping zeta_b (r_i' - gamma z_i y) = sum_j F_ij, the engine issue 9 adds): the viscous number
  J = zeta_b gamma / P_zz (zeta_b = 1 in jamrheo's units, ``--drag``); the overdamped engine's tables say
  ``inputs.dynamics = "overdamped"``. Massless particles have no inertial number: ``inertial_number`` is NaN for
  them, as ``viscous_number`` is for inertial rows.

In 3D the dimensionless numbers use the 3D stress (force per area); for 2D disks (``--dim 2``) pass the areal
``density`` (mass per area) and the 2D stresses (force per length): I keeps its form.

Errors (gamma, d, rho and zeta_b are exact). S and P_zz are virial averages of the same contacts and fluctuate
together, so the error of mu = S / P_zz needs their covariance. Runs measure it: their summaries hold
``friction``, mu with the error of the ratio of the two series sampled together (``statistics.ratio_average``),
combined over seeds like any observable, and a row that has it takes mu and mu_err from it (``mu_err_method`` =
"time series"). Rows without it (tables of runs from before, other codes' tables) get the error with S and P_zz
taken as uncorrelated, mu sqrt((dS/S)^2 + (dP/P)^2) ("uncorrelated bound"): an upper bound, measured at 2.4-14x
the time-series one near phi_J, under which a reduced chi^2 well below 1 is what to expect. I depends on P_zz
alone: dI / I = dP / (2 P); dJ / J = dP / P.

Local rheology (G. D. R. MiDi, Eur. Phys. J. E 14, 341 (2004); P. Jop, Y. Forterre and O. Pouliquen, Nature
441, 727 (2006), Eq. 2): mu(I) = mu1 + (mu2 - mu1) / (1 + I0 / I), fitted on the flowing branch phi < phi_J by
``scipy.optimize.curve_fit`` with the errors as absolute sigmas; for overdamped data the same form in J, with J0
for I0 (Boyer, Guazzelli and Pouliquen, Phys. Rev. Lett. 107, 188301 (2011) use a related form). The error of
the number (x-axis) is not neglected: S and P_zz shift mu and I together. With m = dmu/mu, q = dP/P (I ∝ P**(-p),
p = 1/2 for I and 1 for J) and t = p I f'(I), the residual mu - f(I) moves by mu m + t q, of variance (effective
variance)

    var = mu_err^2 + t^2 r_P^2 + 2 c t mu_err r_P,
    c = corr(m, q) = (r_S^2 - r_P^2 - (mu_err / mu)^2) / (2 r_P mu_err / mu)

(r_S = dS/S, r_P = dP/P; c follows from var(m) = r_S^2 + r_P^2 - 2 rho r_S r_P with rho the correlation of the
errors of S and P_zz). Under the uncorrelated bound this is mu^2 r_S^2 + (mu - t)^2 r_P^2. c is clipped to
[-1, 1], where a measured mu_err and the separately estimated r_S, r_P disagree (estimation noise), so var stays
>= (mu_err - t r_P)^2 >= 0. The fit uses it after a first pass with t = 0 (the plain error of mu); f' is small
(I f' <= (mu2 - mu1)/4), so one refit suffices.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import OptimizeWarning, curve_fit

from jamrheo.analysis.collapse import (
    MARKED_ERROR_FACTOR,
    MARKED_POLICIES,
    CollapseError,
    FloatArray,
    ScalingData,
)
from jamrheo.analysis.table import (
    check_dynamics,
    combine_runs,
    model_of,
    observable_marks,
    row_dimension,
    row_dynamics,
    scaling_data,
)
from jamrheo.config import DEFAULT_DIAMETERS as DIAMETERS_OF_DIMENSION
from jamrheo.config import RunConfig

#: how a row's mu_err was obtained (the ``mu_err_method`` column): from the run's own time series of S and P_zz, or
#: from the errors of S and P_zz taken as uncorrelated
MEASURED_ERROR = "time series"
BOUND_ERROR = "uncorrelated bound"
#: the table column of each dynamics' dimensionless number, and the power p of I ∝ P_zz**(-p)
NUMBER_COLUMNS = {"inertial": "inertial_number", "overdamped": "viscous_number"}
PRESSURE_POWER = {"inertial": 0.5, "overdamped": 1.0}
SYMBOLS = {"inertial": "I", "overdamped": "J"}
#: jamrheo's defaults, for tables without ``inputs.diameters`` / ``inputs.large_fraction`` (the diameters: the
#: row's dimension's, ``config.DEFAULT_DIAMETERS``; these are the 3D ones, the default of the functions below)
DEFAULT_DIAMETERS: tuple[float, float] = DIAMETERS_OF_DIMENSION[3]
DEFAULT_LARGE_FRACTION: float = RunConfig.model_fields["large_fraction"].default
#: the reservoir damping of the overdamped dynamics in jamrheo's units
ZETA_B = 1.0
#: fewest flowing points of a mu(I) fit: 3 parameters and at least one degree of freedom
MIN_FIT_POINTS = 4


def mean_diameter(diameters: tuple[float, float] = DEFAULT_DIAMETERS,
                  large_fraction: float = DEFAULT_LARGE_FRACTION) -> float:
    """Number-averaged diameter [d_large units]: f d_large + (1 - f) d_small (0.85 for the defaults)."""
    return large_fraction * diameters[0] + (1.0 - large_fraction) * diameters[1]


def material_density(diameters: tuple[float, float] = DEFAULT_DIAMETERS, dimension: int = 3) -> float:
    """Particle material density: 6 / (pi d_large**3) [M / d**3] for spheres (m_large = 1, m = (d / d_large)**3),
    4 / (pi d_large**2) [M / d**2] for disks (m = (d / d_large)**2), so that I = gamma d sqrt(rho / P) is
    dimensionless in both (P per area in 3D, per length in 2D)."""
    if dimension == 2:
        return 4.0 / (math.pi * diameters[0] ** 2)
    return 6.0 / (math.pi * diameters[0] ** 3)


def _system(row: Mapping[str, Any], zeta_b: float | None) -> tuple[int, float]:
    """(dimension, zeta_b) of a table row: ``inputs.dim`` (3 without it) and ``zeta_b`` if given, else the row's
    ``inputs.drag`` (ZETA_B without it)."""
    dimension = row_dimension(row)
    if zeta_b is not None:
        return dimension, zeta_b
    drag = row.get("inputs.drag")
    return dimension, float(drag) if isinstance(drag, int | float) and drag == drag else ZETA_B


def _geometry(row: Mapping[str, Any]) -> tuple[tuple[float, float], float]:
    """(diameters, large_fraction) of a table row, jamrheo's defaults (of its dimension) where the row does not
    say."""
    default = DIAMETERS_OF_DIMENSION.get(row_dimension(row), DEFAULT_DIAMETERS)
    diameters: Any = row.get("inputs.diameters", default)
    if isinstance(diameters, str):
        diameters = json.loads(diameters)
    if isinstance(diameters, float) and diameters != diameters:  # an empty cell
        diameters = default
    fraction = row.get("inputs.large_fraction", DEFAULT_LARGE_FRACTION)
    if not isinstance(fraction, int | float) or fraction != fraction:
        fraction = DEFAULT_LARGE_FRACTION
    return (float(diameters[0]), float(diameters[1])), float(fraction)


def rheology_numbers(
    rate: FloatArray, shear_stress: FloatArray, shear_stress_err: FloatArray, pressure_zz: FloatArray,
    pressure_zz_err: FloatArray, dynamics: str, d_mean: float, density: float, zeta_b: float = ZETA_B,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(mu, mu_err, number, number_err): mu = S / P_zz and I = gamma d_mean sqrt(density / P_zz) (inertial) or
    J = zeta_b gamma / P_zz (overdamped); errors from dS and dP_zz taken as uncorrelated (module docstring)."""
    check_dynamics(dynamics)
    rate, s, ds, p, dp = (np.asarray(a, dtype=np.float64) for a in
                          (rate, shear_stress, shear_stress_err, pressure_zz, pressure_zz_err))
    mu = s / p
    mu_err = np.abs(mu) * np.hypot(ds / s, dp / p)
    if dynamics == "inertial":
        number = rate * d_mean * np.sqrt(density / p)
    else:
        number = zeta_b * rate / p
    number_err = number * PRESSURE_POWER[dynamics] * dp / p
    return mu, mu_err, number, number_err


def add_mu_i_columns(rows: list[dict[str, Any]], dynamics: str | None = None,
                     zeta_b: float | None = None) -> list[dict[str, Any]]:
    """Copies of result rows with ``mu``, ``mu_err``, ``mu_err_method``, ``inertial_number(_err)`` and
    ``viscous_number(_err)``.

    mu and mu_err are the row's ``friction`` and ``friction_err`` where it has them (finite, error > 0), else S / P_zz
    with the uncorrelated bound (module docstring); ``mu_err_method`` says which.

    Per row: its dynamics (``dynamics``, else the row's ``inputs.dynamics``, else inertial) picks the number
    (the other is NaN), its ``inputs.diameters`` / ``inputs.large_fraction`` / ``inputs.dim`` give d_mean and
    rho (jamrheo's defaults without them), ``zeta_b`` (default: the row's ``inputs.drag``, else ZETA_B) the drag
    of J. Rows without positive, finite S and P_zz with errors get NaN.
    """
    out = []
    for row in rows:
        chosen = check_dynamics(dynamics) if dynamics is not None else row_dynamics(row)
        diameters, fraction = _geometry(row)
        dimension, drag = _system(row, zeta_b)
        added: dict[str, Any] = {"mu": math.nan, "mu_err": math.nan, "mu_err_method": "",
                                 "inertial_number": math.nan, "inertial_number_err": math.nan,
                                 "viscous_number": math.nan, "viscous_number_err": math.nan}
        try:
            inputs = [float(row[c]) for c in ("rate", "shear_stress", "shear_stress_err", "pressure_zz",
                                              "pressure_zz_err")]
        except (KeyError, TypeError, ValueError):
            inputs = [math.nan] * 5
        if all(math.isfinite(value) and value > 0 for value in inputs):
            rate, s, ds, p, dp = (np.array([value]) for value in inputs)
            mu, mu_err, number, number_err = rheology_numbers(
                rate, s, ds, p, dp, chosen, mean_diameter(diameters, fraction), material_density(diameters, dimension),
                drag)
            column = NUMBER_COLUMNS[chosen]
            friction, friction_err = _measured_friction([row])
            mu, mu_err, measured = _with_measured(mu, mu_err, friction, friction_err)
            added.update({"mu": float(mu[0]), "mu_err": float(mu_err[0]),
                          "mu_err_method": MEASURED_ERROR if measured[0] else BOUND_ERROR, column: float(number[0]),
                          f"{column}_err": float(number_err[0])})
        out.append({**row, **added})
    return out


@dataclass(frozen=True)
class MuIData:
    """mu and the dimensionless number of one model at each (phi, gamma), with errors.

    ``relative_s``, ``relative_p``: dS/S and dP_zz/P_zz (for the effective variance of the fit); ``marks``: the
    marks of S, P_zz and (from ``mu_i_data``) the measured friction joined (``analysis.table``), "" for an
    unmarked point; ``measured``: where mu_err was measured (None: nowhere).
    """

    model: str
    dynamics: str
    phi: FloatArray
    rate: FloatArray
    mu: FloatArray
    mu_err: FloatArray
    number: FloatArray
    number_err: FloatArray
    relative_s: FloatArray
    relative_p: FloatArray
    marks: tuple[str, ...] = ()
    measured: NDArray[np.bool_] | None = None

    @property
    def marked_points(self) -> NDArray[np.bool_]:
        """Per point, whether it carries a mark."""
        return np.array([bool(marks) for marks in self.marks]) if self.marks else np.zeros(self.phi.size, bool)

    @property
    def error_correlation(self) -> FloatArray:
        """The correlation of the errors of S and P_zz that mu_err implies where it was measured (clipped to
        [-1, 1]), 0 elsewhere; for the reader: the fit takes what it needs from mu_err, r_S and r_P
        (``effective_variance``)."""
        if self.measured is None:
            return np.zeros_like(self.mu)
        r_s, r_p = self.relative_s, self.relative_p
        with np.errstate(divide="ignore", invalid="ignore"):
            implied = (r_s**2 + r_p**2 - (self.mu_err / self.mu) ** 2) / (2.0 * r_s * r_p)
        return np.where(self.measured & np.isfinite(implied), np.clip(implied, -1.0, 1.0), 0.0)

    @property
    def symbol(self) -> str:
        """I (inertial) or J (overdamped)."""
        return SYMBOLS[self.dynamics]


def _measured_friction(rows: list[dict[str, Any]]) -> tuple[FloatArray, FloatArray]:
    """(friction, friction_err) of each row, NaN where a row has no such column."""
    def value(row: dict[str, Any], column: str) -> float:
        try:
            return float(row.get(column, math.nan))
        except (TypeError, ValueError):
            return math.nan

    return (np.array([value(row, "friction") for row in rows]),
            np.array([value(row, "friction_err") for row in rows]))


def _with_measured(mu: FloatArray, mu_err: FloatArray, friction: FloatArray,
                   friction_err: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """mu and mu_err, the measured ones where there are (finite, error > 0), and where they were taken."""
    measured = np.isfinite(friction) & np.isfinite(friction_err) & (friction_err > 0)
    return np.where(measured, friction, mu), np.where(measured, friction_err, mu_err), measured


def mu_i_from_scaling(data_s: ScalingData, data_p: ScalingData, model: str, dynamics: str = "inertial",
                      d_mean: float | None = None, density: float | None = None,
                      zeta_b: float = ZETA_B,
                      friction: tuple[FloatArray, FloatArray] | None = None) -> MuIData:
    """MuIData from the shear stress and P_zz of the same state points (e.g. after ``collapse.handle_marked``).

    ``d_mean``, ``density``: default ``mean_diameter()`` = 0.85 and ``material_density()`` = 6/pi. ``friction``:
    the measured (mu, mu_err) of the same points, NaN where there is none (``add_mu_i_columns``); without it, or
    where NaN, mu_err is the uncorrelated bound.
    """
    check_dynamics(dynamics)
    if not (np.array_equal(data_s.phi, data_p.phi) and np.array_equal(data_s.rate, data_p.rate)):
        raise CollapseError(f"mu(I), {model}: S and P_zz are not given at the same (phi, gamma) in the same order")
    d_mean = mean_diameter() if d_mean is None else d_mean
    density = material_density() if density is None else density
    mu, mu_err, number, number_err = rheology_numbers(
        data_s.rate, data_s.value, data_s.error, data_p.value, data_p.error, dynamics, d_mean, density, zeta_b)
    measured = np.zeros(mu.shape, dtype=bool)
    if friction is not None:
        if any(np.shape(values) != mu.shape for values in friction):
            raise CollapseError(f"mu(I), {model}: friction is not given at the points of S and P_zz "
                                f"({[np.shape(values) for values in friction]} for {mu.shape})")
        mu, mu_err, measured = _with_measured(mu, mu_err, *friction)
    marks = _joined_marks(data_s.phi.size, data_s.marks, data_p.marks)
    return MuIData(model, dynamics, data_s.phi, data_s.rate, mu, mu_err, number, number_err,
                   data_s.error / data_s.value, data_p.error / data_p.value, marks, measured)


def _joined_marks(size: int, *marks: tuple[str, ...]) -> tuple[str, ...]:
    """Per point, the union of the ";"-joined marks of several observables (() when none is marked anywhere)."""
    given = [point_marks for point_marks in marks if point_marks]
    if any(len(point_marks) != size for point_marks in given):
        raise CollapseError(f"mu(I): marks given for {[len(point_marks) for point_marks in given]} points, not {size}")
    if not given:
        return ()
    return tuple(";".join(sorted({mark for point in points for mark in point.split(";") if mark}))
                 for points in zip(*given, strict=True))


def _unique(values: list[Any], what: str, model: str) -> Any:
    distinct = {json.dumps(value) for value in values}
    if len(distinct) > 1:
        raise CollapseError(f"mu(I), {model}: the rows differ in {what} ({sorted(distinct)}); one system at a time")
    return values[0]


def mu_i_data(rows: list[dict[str, Any]], model: str, dynamics: str | None = None,
              zeta_b: float | None = None) -> MuIData:
    """MuIData of one model of a results table (seeds combined as ``table.scaling_data`` combines them).

    ``dynamics``: "inertial" or "overdamped"; None: the table's ``inputs.dynamics`` (inertial without it).
    d_mean and rho from the rows' ``inputs.diameters``, ``inputs.large_fraction`` and ``inputs.dim``, zeta_b
    (default) from their ``inputs.drag`` (one value of each per model).
    """
    chosen = [row for row in rows if model_of(row) == model]
    if not chosen:
        raise CollapseError(f"results table: no rows for model {model!r}")
    table_dynamics = _unique([row_dynamics(row) for row in chosen], "dynamics", model)
    dynamics = check_dynamics(dynamics) if dynamics is not None else table_dynamics
    diameters, fraction = _unique([_geometry(row) for row in chosen], "diameters or large_fraction", model)
    dimension, drag = _unique([_system(row, zeta_b) for row in chosen], "dim or drag", model)
    # the model's runs combined once, sorted by (phi, rate); scaling_data passes combined rows through in that order
    combined = combine_runs(chosen)
    shear, pressure = (scaling_data(combined, model, observable) for observable in ("shear_stress", "pressure_zz"))
    data = mu_i_from_scaling(shear, pressure, model, dynamics, mean_diameter(tuple(diameters), fraction),
                             material_density(tuple(diameters), int(dimension)), float(drag),
                             _measured_friction(combined))
    marks = _joined_marks(data.phi.size, data.marks, observable_marks(combined, "friction"))
    return replace(data, marks=marks)


def local_rheology(number: FloatArray, mu1: float, mu2: float, i0: float) -> FloatArray:
    """mu(I) = mu1 + (mu2 - mu1) / (1 + I0 / I) (Jop, Forterre, Pouliquen 2006); the same in J with J0."""
    return mu1 + (mu2 - mu1) / (1.0 + i0 / np.asarray(number, dtype=np.float64))


@dataclass
class MuIFit:
    """Fit of mu(I) = mu1 + (mu2 - mu1) / (1 + I0 / I) on the flowing branch (``i0``: J0 for overdamped data).

    Errors are the standard errors of ``curve_fit`` with absolute sigmas (I0's from that of ln I0, the fitted
    parameter); ``chi2``: sum of squared residuals over their (effective) variances, ``dof`` = n_points - 3;
    ``n_measured``: how many of the points have a measured mu_err (the others the uncorrelated bound, under which
    chi2 comes out low); ``n_marked``: how many flowing points are marked, and ``marked_policy`` how they
    entered.
    """

    model: str
    dynamics: str
    phi_j: float
    mu1: float
    mu1_err: float
    mu2: float
    mu2_err: float
    i0: float
    i0_err: float
    chi2: float
    n_points: int
    number_range: tuple[float, float]
    x_errors: bool
    covariance: FloatArray
    n_measured: int = 0
    n_marked: int = 0
    marked_policy: str = "inflate"

    @property
    def dof(self) -> int:
        return self.n_points - 3

    @property
    def chi2_red(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def __call__(self, number: FloatArray) -> FloatArray:
        return local_rheology(number, self.mu1, self.mu2, self.i0)

    def as_row(self) -> dict[str, Any]:
        return {"model": self.model, "dynamics": self.dynamics, "phi_j": self.phi_j, "mu1": self.mu1,
                "mu1_err": self.mu1_err, "mu2": self.mu2, "mu2_err": self.mu2_err, "i0": self.i0,
                "i0_err": self.i0_err, "chi2_red": self.chi2_red, "dof": self.dof, "n_points": self.n_points,
                "number_min": self.number_range[0], "number_max": self.number_range[1],
                "n_measured_errors": self.n_measured, "n_marked": self.n_marked,
                "marked_policy": self.marked_policy}


#: |ln I0| beyond which the fit has left any physical range (I0 outside 1e-43 ... 1e43): held there, so that
#: the optimiser's trial steps cannot overflow exp()
LOG_I0_BOUND = 100.0


def _model(number: FloatArray, mu1: float, mu2: float, log_i0: float) -> FloatArray:
    return local_rheology(number, mu1, mu2, math.exp(min(max(log_i0, -LOG_I0_BOUND), LOG_I0_BOUND)))


def _curve_fit(x: FloatArray, y: FloatArray, sigma: FloatArray, start: FloatArray,
               model: str) -> tuple[FloatArray, FloatArray]:
    with warnings.catch_warnings():
        warnings.simplefilter("error", OptimizeWarning)
        try:
            parameters, covariance = curve_fit(_model, x, y, p0=start, sigma=sigma, absolute_sigma=True,
                                               maxfev=20000)
        except (RuntimeError, OptimizeWarning, ValueError) as error:
            raise CollapseError(f"mu(I) fit, {model}: {error}") from error
    if not np.all(np.isfinite(covariance)):
        raise CollapseError(f"mu(I) fit, {model}: mu1, mu2, I0 are not determined by these points (the range of "
                            "the number is too narrow to see both plateaus)")
    return parameters, covariance


def effective_variance(relative_mu: FloatArray, relative_s: FloatArray, relative_p: FloatArray,
                       relative_slope: FloatArray) -> FloatArray:
    """Variance of the residual mu - f(I) over mu^2 (module docstring): relative_mu = mu_err / mu, relative_s/p =
    dS/S and dP/P, relative_slope = p I f'(I) / mu; c = corr(dmu/mu, dP/P) clipped to [-1, 1]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (relative_s**2 - relative_p**2 - relative_mu**2) / (2.0 * relative_p * relative_mu)
    c = np.clip(np.nan_to_num(c, nan=0.0), -1.0, 1.0)
    return relative_mu**2 + (relative_slope * relative_p) ** 2 + 2.0 * c * relative_slope * relative_mu * relative_p


def fit_mu_i(data: MuIData, phi_j: float = 0.646, x_errors: bool = True, marked: str = "inflate") -> MuIFit:
    """Fit the local rheology to the flowing points (phi < phi_J) of ``data``, with errors (module docstring).

    ``x_errors``: include the error of the number through the effective variance (default); False fits with
    the error of mu alone. ``marked``: how marked points (unconverged, non-stationary or inconsistent seeds in S,
    P_zz or mu) enter, as in the collapse (``collapse.handle_marked``): "inflate" multiplies their errors (of mu,
    S and P_zz) by MARKED_ERROR_FACTOR, "exclude" drops them, "keep" uses them as they are. Raises CollapseError
    with fewer than MIN_FIT_POINTS points to fit or fewer than 3 distinct numbers, or when curve_fit does not
    converge or leaves a parameter undetermined.
    """
    if marked not in MARKED_POLICIES:
        raise CollapseError(f"marked: must be one of {', '.join(MARKED_POLICIES)} (got {marked!r})")
    is_marked = data.marked_points
    flowing = data.phi < phi_j
    n_marked = int(np.count_nonzero(is_marked & flowing))
    if marked == "exclude":
        flowing &= ~is_marked
    factor = np.where(is_marked & (marked == "inflate"), MARKED_ERROR_FACTOR, 1.0)[flowing]
    x, y = data.number[flowing], data.mu[flowing]
    mu_err = data.mu_err[flowing] * factor
    relative_s, relative_p = data.relative_s[flowing] * factor, data.relative_p[flowing] * factor
    distinct = np.unique(x).size
    if x.size < MIN_FIT_POINTS or distinct < 3:
        which = "unmarked points" if marked == "exclude" else "points"
        raise CollapseError(
            f"mu(I) fit, {data.model}: need >= {MIN_FIT_POINTS} {which} with >= 3 distinct {data.symbol} on the "
            f"flowing branch phi < phi_J = {phi_j:g} (have {x.size} points, {distinct} distinct); mu1, mu2 and "
            f"{data.symbol}0 are not determined by fewer")
    halfway = x[np.argmin(np.abs(y - 0.5 * (y.min() + y.max())))]  # I0: where mu is halfway from mu1 to mu2
    start = np.array([y.min(), y.max(), math.log(halfway)])
    sigma = mu_err
    parameters, covariance = _curve_fit(x, y, sigma, start, data.model)
    if x_errors:
        mu1, mu2, i0 = parameters[0], parameters[1], math.exp(parameters[2])
        slope_term = PRESSURE_POWER[data.dynamics] * (mu2 - mu1) * i0 * x / (x + i0) ** 2  # p I f'(I)
        variance = effective_variance(mu_err / np.abs(y), relative_s, relative_p, slope_term / np.abs(y)) * y**2
        sigma = np.where(variance > 0.0, np.sqrt(np.maximum(variance, 0.0)), mu_err)
        parameters, covariance = _curve_fit(x, y, sigma, parameters, data.model)
    errors = np.sqrt(np.diag(covariance))
    i0 = math.exp(parameters[2])
    chi2 = float(np.sum(((y - _model(x, *parameters)) / sigma) ** 2))
    return MuIFit(
        model=data.model, dynamics=data.dynamics, phi_j=phi_j, mu1=float(parameters[0]), mu1_err=float(errors[0]),
        mu2=float(parameters[1]), mu2_err=float(errors[1]), i0=i0, i0_err=i0 * float(errors[2]), chi2=chi2,
        n_points=int(x.size), number_range=(float(x.min()), float(x.max())), x_errors=x_errors,
        covariance=covariance,
        n_measured=int(np.count_nonzero(data.measured[flowing])) if data.measured is not None else 0,
        n_marked=n_marked, marked_policy=marked,
    )
