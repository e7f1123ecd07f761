"""mu(I) rheology: the numbers and their errors, the local-rheology fit on synthetic tables, refusals, figure."""

import math
from dataclasses import replace

import numpy as np
import pytest

from jamrheo.analysis import CollapseError, ScalingData
from jamrheo.analysis.mu_i import (
    MuIData,
    add_mu_i_columns,
    fit_mu_i,
    local_rheology,
    material_density,
    mean_diameter,
    mu_i_data,
    mu_i_from_scaling,
)
from jamrheo.analysis.rheology_plots import mu_i_figure

PHI_J = 0.646
MU1, MU2, I0 = 0.1, 0.45, 0.02
RHO = 6.0 / math.pi
D_MEAN = 0.85


def synthetic_rows(seed, relative_error=0.02, dynamics=None, n_numbers=6):
    """A results table obeying mu(I) exactly below phi_J (I0 = J0 for overdamped), with independent noise on
    S and P_zz; above phi_J an arbitrary mu the fit must ignore."""
    rng = np.random.default_rng(seed)
    rows = []
    for k, phi in enumerate((0.58, 0.60, 0.62, 0.63, 0.66, 0.68)):
        pressure = 1e-3 * (1.0 + 20.0 * (phi - 0.58))
        for number in np.logspace(-3.5, -0.5, n_numbers) * (1.0 + 0.15 * k):
            mu = local_rheology(np.array([number]), MU1, MU2, I0)[0] if phi < PHI_J else 0.3
            if dynamics == "overdamped":
                rate = number * pressure  # J = zeta_b gamma / P, zeta_b = 1
            else:
                rate = number * math.sqrt(pressure / RHO) / D_MEAN
            noisy_p = pressure * (1.0 + relative_error * rng.standard_normal())
            noisy_s = mu * pressure * (1.0 + relative_error * rng.standard_normal())
            row = {"model": "linear", "phi": phi, "rate": rate, "shear_stress": noisy_s,
                   "shear_stress_err": relative_error * mu * pressure, "pressure_zz": noisy_p,
                   "pressure_zz_err": relative_error * pressure, "inputs.diameters": "[1.0, 0.7]",
                   "inputs.large_fraction": 0.5}
            if dynamics is not None:
                row["inputs.dynamics"] = dynamics
            rows.append(row)
    return rows


def test_conventions_of_the_inertial_number():
    assert mean_diameter() == pytest.approx(0.85)
    assert material_density() == pytest.approx(6.0 / math.pi)  # m_large = 1 for d_large = 1
    assert mean_diameter((1.0, 0.5), 0.25) == pytest.approx(0.625)


def test_columns_for_both_dynamics_with_propagated_errors():
    row = {"model": "linear", "phi": 0.6, "rate": 1e-3, "shear_stress": 0.02, "shear_stress_err": 0.0004,
           "pressure_zz": 0.1, "pressure_zz_err": 0.003}
    inertial, overdamped, missing, other_size = add_mu_i_columns(
        [row, {**row, "inputs.dynamics": "overdamped"}, {**row, "shear_stress": math.nan},
         {**row, "inputs.diameters": "[1.0, 0.5]", "inputs.large_fraction": 0.25}])
    assert inertial["mu"] == pytest.approx(0.2)
    assert inertial["mu_err"] == pytest.approx(0.2 * math.hypot(0.02, 0.03))  # S and P_zz taken as uncorrelated
    assert inertial["inertial_number"] == pytest.approx(1e-3 * 0.85 * math.sqrt(RHO / 0.1))
    assert inertial["inertial_number_err"] == pytest.approx(inertial["inertial_number"] * 0.5 * 0.03)
    assert math.isnan(inertial["viscous_number"])
    assert overdamped["viscous_number"] == pytest.approx(1e-3 / 0.1)
    assert overdamped["viscous_number_err"] == pytest.approx(1e-2 * 0.03)
    assert math.isnan(overdamped["inertial_number"]) and overdamped["mu"] == pytest.approx(0.2)
    assert math.isnan(missing["mu"]) and math.isnan(missing["inertial_number"])
    assert other_size["inertial_number"] == pytest.approx(inertial["inertial_number"] * 0.625 / 0.85)
    assert "mu" not in row  # copies, the input rows are left alone
    forced = add_mu_i_columns([row], dynamics="overdamped")[0]
    assert forced["viscous_number"] == pytest.approx(1e-2)


@pytest.mark.parametrize("dynamics", [None, "overdamped"])
def test_fit_recovers_the_local_rheology_within_its_errors(dynamics):
    data = mu_i_data(synthetic_rows(seed=1, dynamics=dynamics), "linear")
    assert data.dynamics == (dynamics or "inertial") and data.symbol == ("J" if dynamics else "I")
    fit = fit_mu_i(data, phi_j=PHI_J)
    assert fit.n_points == 24 and fit.dof == 21  # the 12 points above phi_J are left out
    for value, error, true in ((fit.mu1, fit.mu1_err, MU1), (fit.mu2, fit.mu2_err, MU2), (fit.i0, fit.i0_err, I0)):
        assert 0 < error < 0.3 * true
        assert abs(value - true) < 3 * error
    assert 0.3 < fit.chi2_red < 2.5
    assert fit(np.array([fit.i0]))[0] == pytest.approx(0.5 * (fit.mu1 + fit.mu2))
    assert fit.as_row()["dof"] == 21


def correlated_rows(seed, correlation=0.9, relative_error=0.03):
    """synthetic_rows' mu(I) with the noise of S and P_zz correlated as a run's are, and the measured friction
    (its error that of S / P_zz with that correlation: mu r sqrt(2 (1 - correlation)))."""
    rng = np.random.default_rng(seed)
    rows = []
    for row in synthetic_rows(seed, relative_error=relative_error):
        shared, own = rng.standard_normal(2)
        pressure = row["pressure_zz_err"] / relative_error
        mu = row["shear_stress_err"] / row["pressure_zz_err"]
        noisy_p = pressure * (1.0 + relative_error * shared)
        noisy_s = mu * pressure * (1.0 + relative_error * (correlation * shared
                                                            + math.sqrt(1.0 - correlation**2) * own))
        rows.append({**row, "shear_stress": noisy_s, "pressure_zz": noisy_p, "friction": noisy_s / noisy_p,
                     "friction_err": mu * relative_error * math.sqrt(2.0 * (1.0 - correlation))})
    return rows


def test_a_measured_friction_error_is_taken_and_its_fit_is_calibrated():
    """Rows with ``friction`` (a run's mu with the covariance of S and P_zz in its error) give mu and mu_err from it
    (mu_err_method "time series"); rows without it keep the uncorrelated bound. On correlated noise the fit with
    the measured errors has calibrated pulls and a reduced chi^2 near 1, where the bound's is far below 1."""
    rows = correlated_rows(seed=5)
    rows = [rows[k] for k in np.random.default_rng(5).permutation(len(rows))]  # mu_i_data must align them itself
    measured, bound = add_mu_i_columns([rows[0], {k: v for k, v in rows[0].items() if k != "friction"}])
    assert (measured["mu"], measured["mu_err"]) == (rows[0]["friction"], rows[0]["friction_err"])
    assert (measured["mu_err_method"], bound["mu_err_method"]) == ("time series", "uncorrelated bound")
    assert bound["mu_err"] > 2.0 * measured["mu_err"]
    data = mu_i_data(rows, "linear")
    # the relative errors are taken against the noisy values (3% noise), which moves the implied rho by ~0.02
    assert data.error_correlation is not None and np.allclose(data.error_correlation, 0.9, atol=0.03)
    by_point = {(row["phi"], row["rate"]): row for row in rows}
    assert [by_point[key]["friction"] for key in zip(data.phi, data.rate, strict=True)] == list(data.mu)
    # a table of which only some rows have it: the others get the bound and no correlation
    mixed = mu_i_data([row if row["phi"] != 0.6 else {k: v for k, v in row.items() if not k.startswith("friction")}
                       for row in rows], "linear")
    assert mixed.measured is not None and np.array_equal(mixed.measured, data.phi != 0.6)
    assert mixed.error_correlation is not None and np.all(mixed.error_correlation[data.phi == 0.6] == 0.0)
    assert np.all(mixed.mu_err[data.phi == 0.6] > 2.0 * data.mu_err[data.phi == 0.6])
    assert fit_mu_i(mixed, phi_j=PHI_J).as_row()["n_measured_errors"] == 18
    pulls, chi2_measured, chi2_bound = [], [], []
    for seed in range(30):
        rows = correlated_rows(seed=200 + seed)
        fit = fit_mu_i(mu_i_data(rows, "linear"), phi_j=PHI_J)
        pulls.append([(fit.mu1 - MU1) / fit.mu1_err, (fit.mu2 - MU2) / fit.mu2_err, (fit.i0 - I0) / fit.i0_err])
        chi2_measured.append(fit.chi2_red)
        without = [{k: v for k, v in row.items() if not k.startswith("friction")} for row in rows]
        chi2_bound.append(fit_mu_i(mu_i_data(without, "linear"), phi_j=PHI_J).chi2_red)
    mean_square = np.mean(np.square(pulls), axis=0)
    assert np.all((mean_square > 0.4) & (mean_square < 2.0)), mean_square
    # 30 fits of 21 dof: the mean reduced chi^2 is 1 within ~0.06 (1 sigma); the bound inflates mu_err
    # sqrt(1 / (1 - 0.9)) = 3.2x, so chi^2 10x
    assert 0.8 < np.mean(chi2_measured) < 1.25
    assert np.mean(chi2_bound) < 0.4


def test_the_effective_variance_is_mu_err_at_zero_slope_the_bound_formula_without_correlation_and_never_negative():
    """var(mu - f(I)) / mu^2 = m^2 + (t r_P)^2 + 2 c t m r_P with m = mu_err / mu and c = corr(dmu/mu, dP/P): the
    plain error of mu at t = 0; mu^2 r_S^2 + (mu - t)^2 r_P^2 under the uncorrelated bound; the direct formula in
    rho for a consistent rho; and >= (m - t r_P)^2 where a measured mu_err and r_S, r_P disagree (c clipped)."""
    from jamrheo.analysis.mu_i import effective_variance

    r_s, r_p, t = np.array([0.03, 0.02, 0.04]), np.array([0.02, 0.04, 0.04]), np.array([0.1, 0.25, 0.3])
    bound = np.hypot(r_s, r_p)
    assert effective_variance(bound, r_s, r_p, 0.0 * t) == pytest.approx(bound**2)
    assert effective_variance(bound, r_s, r_p, t) == pytest.approx(r_s**2 + (1.0 - t) ** 2 * r_p**2)
    rho = 0.8
    measured = np.sqrt(r_s**2 + r_p**2 - 2.0 * rho * r_s * r_p)
    direct = r_s**2 + (1.0 - t) ** 2 * r_p**2 - 2.0 * rho * (1.0 - t) * r_s * r_p
    assert effective_variance(measured, r_s, r_p, t) == pytest.approx(direct)
    # mu_err below what |r_S - r_P| allows, as estimation noise can make it: c clipped, var still >= (m - t r_P)^2
    tight = 0.5 * np.abs(r_s - r_p) + 1e-4
    clipped = effective_variance(tight, r_s, r_p, t)
    assert np.all(clipped >= (tight - t * r_p) ** 2 - 1e-15) and np.all(clipped > 0)


def test_a_measured_error_outside_the_uncorrelated_range_still_fits():
    """dS/S = 2 dP/P with mu_err = 0.45 mu dP/P, below the least mu |r_S - r_P| = mu dP/P (rho = 1.2, clipped at
    1): the fit runs and its errors are finite."""
    rows = correlated_rows(seed=7)
    data = mu_i_data([{**row, "shear_stress_err": 2.0 * row["shear_stress_err"]} for row in rows], "linear")
    assert data.error_correlation is not None and np.all(data.error_correlation == 1.0)
    fit = fit_mu_i(data, phi_j=PHI_J)
    assert np.all(np.isfinite([fit.mu1_err, fit.mu2_err, fit.i0_err])) and fit.mu1_err > 0


def test_marked_points_enter_the_fit_as_they_enter_the_collapse():
    """A point whose friction (or S, P_zz) error did not converge is marked, and --marked decides how it enters the
    mu(I) fit: inflate (errors doubled, default), exclude, keep (as the unmarked table)."""
    rows = correlated_rows(seed=9)
    marked_rows = [{**row, "errors_unconverged": '["friction"]'} if row["phi"] == 0.6 else row for row in rows]
    data = mu_i_data(marked_rows, "linear")
    assert [bool(marks) for marks in data.marks] == list(data.phi == 0.6)
    assert {marks for marks, phi in zip(data.marks, data.phi, strict=True) if phi == 0.6} == {"unconverged"}
    # S's marks join the friction's
    both = mu_i_data([{**row, "stationarity.shear_stress.stationary": False} if row["phi"] == 0.6 else row
                      for row in marked_rows], "linear")
    assert {marks for marks in both.marks if marks} == {"non-stationary;unconverged"}
    values = lambda fit: (fit.mu1, fit.mu2, fit.i0, fit.chi2)  # noqa: E731
    plain = fit_mu_i(mu_i_data(rows, "linear"), phi_j=PHI_J)
    assert values(fit_mu_i(data, phi_j=PHI_J, marked="keep")) == values(plain)
    # inflate: the fit of the same points with mu_err, dS/S and dP/P doubled at the marked ones
    factor = np.where(data.phi == 0.6, 2.0, 1.0)
    doubled = replace(data, marks=(), mu_err=data.mu_err * factor, relative_s=data.relative_s * factor,
                      relative_p=data.relative_p * factor)
    inflate = fit_mu_i(data, phi_j=PHI_J)
    assert values(inflate) == pytest.approx(values(fit_mu_i(doubled, phi_j=PHI_J)), rel=1e-9)
    assert (inflate.n_marked, inflate.marked_policy, inflate.n_points) == (6, "inflate", 24)
    # exclude: the fit of the table without them
    exclude = fit_mu_i(data, phi_j=PHI_J, marked="exclude")
    without = fit_mu_i(mu_i_data([row for row in rows if row["phi"] != 0.6], "linear"), phi_j=PHI_J)
    assert values(exclude) == pytest.approx(values(without), rel=1e-9)
    assert (exclude.n_points, exclude.as_row()["n_marked"]) == (18, 6)
    with pytest.raises(CollapseError, match="marked: must be one of inflate, exclude, keep"):
        fit_mu_i(data, phi_j=PHI_J, marked="drop")


def test_fit_errors_are_calibrated_over_trials():
    pulls = []
    for seed in range(30):
        fit = fit_mu_i(mu_i_data(synthetic_rows(seed=100 + seed), "linear"), phi_j=PHI_J)
        pulls.append([(fit.mu1 - MU1) / fit.mu1_err, (fit.mu2 - MU2) / fit.mu2_err, (fit.i0 - I0) / fit.i0_err])
    mean_square = np.mean(np.square(pulls), axis=0)
    assert np.all((mean_square > 0.4) & (mean_square < 2.0)), mean_square


def test_too_few_or_degenerate_points_are_refused():
    rows = synthetic_rows(seed=2)
    data = mu_i_data(rows, "linear")
    few = [row for row in rows if row["phi"] > PHI_J or (row["phi"] == 0.58 and row["rate"] < 2e-4)]
    with pytest.raises(CollapseError, match=r"need >= 4 points .* phi < phi_J = 0.646 \(have 3 points"):
        fit_mu_i(mu_i_data(few, "linear"), phi_j=PHI_J)
    with pytest.raises(CollapseError, match="have 0 points"):
        fit_mu_i(data, phi_j=0.5)
    with pytest.raises(CollapseError, match="dynamics: must be one of inertial, overdamped"):
        mu_i_data(rows, "linear", dynamics="brownian")
    with pytest.raises(CollapseError, match="no rows for model"):
        mu_i_data(rows, "hertz")
    mixed = [{**row, "inputs.diameters": "[1.0, 0.5]"} if row["phi"] == 0.6 else row for row in rows]
    with pytest.raises(CollapseError, match="differ in diameters"):
        mu_i_data(mixed, "linear")
    s = ScalingData(np.array([0.6, 0.6]), np.array([1e-3, 1e-2]), np.ones(2), np.ones(2), "shear_stress")
    p = ScalingData(np.array([0.6, 0.61]), np.array([1e-3, 1e-2]), np.ones(2), np.ones(2), "pressure_zz")
    with pytest.raises(CollapseError, match="same"):
        mu_i_from_scaling(s, p, "linear")


def test_figure_is_written_as_png_and_pdf(tmp_path):
    data = mu_i_data(synthetic_rows(seed=3), "linear")
    overdamped = mu_i_data(synthetic_rows(seed=3, dynamics="overdamped"), "linear")
    assert isinstance(overdamped, MuIData)
    paths = mu_i_figure({"linear": data, "linear, overdamped": overdamped},
                        {"linear": fit_mu_i(data, phi_j=PHI_J)}, tmp_path / "mu_i")
    assert [path.suffix for path in paths] == [".png", ".pdf"]
    assert paths[0].read_bytes().startswith(b"\x89PNG\r\n\x1a\n") and paths[1].read_bytes().startswith(b"%PDF")
    marked = mu_i_data([{**row, "errors_unconverged": '["friction"]'} if row["phi"] == 0.6 else row
                        for row in correlated_rows(seed=3)], "linear")
    crossed = mu_i_figure({"linear": marked}, {"linear": fit_mu_i(marked, phi_j=PHI_J)}, tmp_path / "marked")
    assert crossed[0].read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_disks_use_the_areal_density_and_j_the_rows_drag():
    """2D: rho = 4/(pi d^2) (masses ~ d^2, P per length), so I stays dimensionless; J = zeta_b gamma / P_zz with
    the zeta_b the rows were run with."""
    from jamrheo.analysis.mu_i import add_mu_i_columns, material_density

    assert material_density((1.0, 1 / 1.4), 2) == pytest.approx(4 / math.pi)
    row = {"rate": 1e-3, "shear_stress": 2e-3, "shear_stress_err": 1e-4, "pressure_zz": 4e-2,
           "pressure_zz_err": 1e-3, "inputs.dim": 2, "inputs.diameters": "[1.0, 0.7142857142857143]"}
    (inertial,) = add_mu_i_columns([row])
    d_mean = 0.5 * (1 + 1 / 1.4)
    assert inertial["inertial_number"] == pytest.approx(1e-3 * d_mean * math.sqrt(4 / math.pi / 4e-2), rel=1e-12)
    (overdamped,) = add_mu_i_columns([{**row, "inputs.dynamics": "overdamped", "inputs.drag": 2.5}])
    assert overdamped["viscous_number"] == pytest.approx(2.5 * 1e-3 / 4e-2, rel=1e-12)
