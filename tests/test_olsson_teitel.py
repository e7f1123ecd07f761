"""The Olsson–Teitel form fitted directly: known exponents recovered, the relation to Hatano's fit, refusals."""

import math

import numpy as np
import pytest

from jamrheo.analysis import CollapseError, ScalingData, fit_collapse
from jamrheo.analysis.olsson_teitel import (
    OBSERVABLE,
    fit_olsson_teitel,
    local_slopes,
    olsson_teitel_data,
    olsson_teitel_relation,
    olsson_teitel_systematics,
    relation_systematics,
    variant_rows,
)
from jamrheo.analysis.systematics import Systematics, Variant, systematic_variants
from synthetic import A_TRUE, B_TRUE, PHI_J, coverage, synthetic_data


def test_change_of_variables_propagates_the_error_of_s_through_the_local_slope():
    # exact power laws S = c gamma^s at four densities: gamma/S has the relative error (dS/S) / s
    phi = np.repeat([0.60, 0.62, 0.67, 0.69], 4)
    rate = np.tile(np.logspace(-4, -1, 4), 4)
    power = np.where(phi < PHI_J, 2.0, 0.5)
    value = rate**power
    data = ScalingData(phi, rate, value, 0.02 * value, "shear_stress", marks=("unconverged",) + ("",) * 15)
    slope, slope_err = local_slopes(data)
    assert slope == pytest.approx(power)
    assert np.all(slope_err > 0)
    transform = olsson_teitel_data(data)
    assert transform.excluded == []
    assert transform.data.observable == OBSERVABLE
    assert transform.data.rate == pytest.approx(value)  # the control variable is S
    assert transform.data.value == pytest.approx(rate / value)
    assert transform.data.error / transform.data.value == pytest.approx(0.02 / power)
    assert transform.data.marks[0] == "unconverged"


def test_plateau_and_single_rate_points_are_left_out_and_listed():
    phi = np.array([0.60, 0.60, 0.60, 0.68, 0.68, 0.68, 0.69, 0.69, 0.70])
    rate = np.array([1e-4, 1e-3, 1e-2, 1e-4, 1e-3, 1e-2, 1e-4, 1e-3, 1e-3])
    value = np.array([1e-8, 1e-6, 1e-4, 1.0, 1.0001, 2.0, 1.0, 0.5, 2.0])
    transform = olsson_teitel_data(ScalingData(phi, rate, value, 0.01 * value, "shear_stress"))
    reasons = {(item["phi"], item["rate"]): item["reason"] for item in transform.excluded}
    assert set(reasons) == {(0.68, 1e-4), (0.69, 1e-4), (0.69, 1e-3), (0.70, 1e-3)}
    assert "plateau" in reasons[(0.68, 1e-4)] and "single rate" in reasons[(0.70, 1e-3)]
    assert "does not increase" in reasons[(0.69, 1e-3)]
    assert transform.kept.tolist() == [0, 1, 2, 4, 5]


@pytest.mark.parametrize("b_true", [B_TRUE, 2.9])  # beta = 0.7 (Hatano, inertial) and 1.7 (overdamped-like)
def test_fit_recovers_beta_and_delta_of_hatano_form_data(b_true):
    data = synthetic_data(seed=3, b=b_true)
    fit = fit_olsson_teitel(data, phi_j=PHI_J, bootstrap=20, seed=1)
    assert abs(fit.beta - (b_true - A_TRUE)) < 3 * fit.beta_err
    assert abs(fit.delta - A_TRUE) < 3 * fit.delta_err
    assert 0 < fit.beta_err < 0.1 and 0 < fit.delta_err < 0.1
    assert 0.5 < fit.collapse.chi2_red < 4  # consistent with the errors (up to the interpolation error)
    assert all(item["phi"] > PHI_J for item in fit.excluded)  # only plateau points above phi_J are left out
    assert fit.collapse.n_points + len(fit.excluded) == fit.n_source_points == data.phi.size
    row = fit.as_row()
    assert row["beta"] == fit.beta and row["n_excluded"] == len(fit.excluded)


def test_relation_to_hatano_fit_holds_within_the_combined_error():
    data = synthetic_data(seed=2)
    hatano = fit_collapse(data, phi_j=PHI_J, bootstrap=20, seed=1)
    ot = fit_olsson_teitel(data, phi_j=PHI_J, bootstrap=20, seed=1, start=(hatano.beta, hatano.a))
    relation = olsson_teitel_relation(ot, hatano)
    assert relation["beta_difference"] == pytest.approx(ot.beta - (hatano.b - hatano.a))
    assert relation["delta_difference"] == pytest.approx(ot.delta - hatano.a)
    combined = math.hypot(ot.beta_err, hatano.beta_err)
    assert relation["beta_difference_err"] == pytest.approx(combined)
    assert relation["delta_difference_err"] == pytest.approx(math.hypot(ot.delta_err, hatano.a_err))
    assert relation["beta_difference_sigma"] == pytest.approx(relation["beta_difference"] / combined)
    assert abs(relation["beta_difference_sigma"]) < 3 and abs(relation["delta_difference_sigma"]) < 3


def test_relation_systematics_pair_the_refits_by_name_and_take_the_largest_shift():
    """Only refits counted and fitted in both forms enter (uncounted in either, unfitted, in one form only, or the
    correction toggle: left out); each gives its own beta_OT - (b - a) and Delta_OT - a."""
    nominal = {"beta_difference": 0.02, "delta_difference": -0.01}
    nan = math.nan
    ot = Systematics([Variant("window", 1.75, 1.25, 0.646, 1.0, 30),          # beta, Delta
                      Variant("rates", 1.60, 1.20, 0.646, 1.0, 25),
                      Variant("correction", 2.50, 1.00, 0.646, 1.0, 30, counted=False, note="omega at bound"),
                      Variant("marked", nan, nan, nan, nan, 4, counted=False, note="too little data left"),
                      Variant("only in OT", 9.0, 9.0, 0.646, 1.0, 30),
                      Variant("phi_J fitted", 5.0, 5.0, 0.64, 1.0, 30),
                      Variant("with correction to scaling", 7.0, 7.0, 0.646, 1.0, 30)])
    hatano = Systematics([Variant("window", 1.20, 2.90, 0.646, 1.0, 30),      # a, b: b - a = 1.70
                          Variant("rates", 1.25, 2.95, 0.646, 1.0, 25),       # b - a = 1.70
                          Variant("correction", 1.0, 2.0, 0.646, 1.0, 30),
                          Variant("marked", 1.2, 2.9, 0.646, 1.0, 28),
                          Variant("phi_J fitted", 1.2, 2.9, 0.62, 1.0, 30, counted=False, note="at a bound"),
                          # counted in both, yet not paired: the forms' corrections are different models
                          Variant("with correction to scaling", 1.0, 2.0, 0.646, 1.0, 30)])
    result = relation_systematics(nominal, ot, hatano)
    assert result["relation_variants"] == 2
    # window: 1.75 - 1.70 = 0.05 (shift 0.03); rates: 1.60 - 1.70 = -0.10 (shift 0.12)
    assert result["beta_difference_sys"] == pytest.approx(0.12)
    # window: 1.25 - 1.20 = 0.05 (shift 0.06); rates: 1.20 - 1.25 = -0.05 (shift 0.04)
    assert result["delta_difference_sys"] == pytest.approx(0.06)
    none = relation_systematics(nominal, ot, Systematics([]))
    assert none["relation_variants"] == 0 and math.isnan(none["beta_difference_sys"])


def test_with_a_correction_both_forms_refits_carry_the_same_names():
    """analyze fits both forms with --correction's setting, so their refits pair by name in relation_systematics."""
    data = synthetic_data(seed=4)
    hatano = fit_collapse(data, phi_j=PHI_J, bootstrap=0, correction=True)
    ot = fit_olsson_teitel(data, phi_j=PHI_J, bootstrap=0, start=(hatano.beta, hatano.a), correction=True)
    assert ot.as_row()["correction_omega"] is not None
    _, ot_variants = olsson_teitel_systematics(data, ot, PHI_J, False, "inflate", correction=True)
    hatano_variants = systematic_variants(data, hatano, PHI_J, False, True, "inflate")
    names = [variant.name for variant in ot_variants.variants]
    assert names == [variant.name for variant in hatano_variants.variants]
    assert "without correction to scaling" in names
    relation = relation_systematics(olsson_teitel_relation(ot, hatano), ot_variants, hatano_variants)
    paired = [v for v in ot_variants.variants if v.counted and v.name != "without correction to scaling"]
    assert 0 < relation["relation_variants"] <= len(paired)


def test_relation_refuses_fits_of_different_data():
    data = synthetic_data(seed=2)
    ot = fit_olsson_teitel(data, phi_j=PHI_J, bootstrap=0)
    pressure = fit_collapse(ScalingData(data.phi, data.rate, data.value, data.error, "pressure_zz"), PHI_J,
                            bootstrap=0)
    with pytest.raises(CollapseError, match="same shear stress"):
        olsson_teitel_relation(ot, pressure)
    with pytest.raises(CollapseError, match="phi_J differs"):
        olsson_teitel_relation(ot, fit_collapse(data, phi_j=0.65, bootstrap=0))
    relation = olsson_teitel_relation(ot, fit_collapse(data, phi_j=PHI_J, bootstrap=0))
    assert math.isnan(relation["beta_difference_sigma"])  # no bootstrap: no error to divide by


def test_degenerate_input_is_refused():
    data = synthetic_data(seed=1)
    with pytest.raises(CollapseError, match=r"Olsson-Teitel.*densities"):
        fit_olsson_teitel(data.subset(data.phi < PHI_J), phi_j=PHI_J, bootstrap=0)  # one branch only
    flat = data.with_values(np.where(data.phi > PHI_J, 1.0, data.value), np.where(data.phi > PHI_J, 0.01,
                                                                                   data.error))
    with pytest.raises(CollapseError, match="unresolved local slopes"):  # every point above phi_J on a plateau
        fit_olsson_teitel(flat, phi_j=PHI_J, bootstrap=0)
    with pytest.raises(CollapseError, match="min_slope"):
        olsson_teitel_data(data, min_slope=0.0)


def test_systematics_choose_each_variants_points_by_gamma_before_the_change_of_variables():
    data = synthetic_data(seed=5, b=2.9)  # beta = 1.7, as for overdamped dynamics
    ot = fit_olsson_teitel(data, phi_j=PHI_J, bootstrap=0)
    errors, systematics = olsson_teitel_systematics(data, ot, PHI_J, fit_phi_j=False, marked_policy="inflate")
    variants = {variant.name: variant for variant in systematics.variants}
    assert set(variants) == {"|Phi| <= 75% of its range", "|Phi| <= 50% of its range", "1 largest rate(s) dropped",
                             "2 largest rate(s) dropped", "extrapolated to |Phi| -> 0 (linear in the window)",
                             "phi_J fitted", "with correction to scaling"}  # no marked points: no marks variant
    for cut in (1, 2):
        # the largest gamma dropped from the S data, then the variant's own plateau points left out; dropping the
        # largest S after the change of variables would remove other points
        kept = data.subset(data.rate < np.unique(data.rate)[-cut])
        assert variants[f"{cut} largest rate(s) dropped"].n_points == olsson_teitel_data(kept).data.phi.size
    counted = [variant for variant in systematics.variants if variant.counted]
    assert len(counted) >= 5
    assert errors["beta_sys"] == pytest.approx(max(abs(variant.a - ot.beta) for variant in counted))
    assert errors["delta_sys"] == pytest.approx(max(abs(variant.b - ot.delta) for variant in counted))
    assert math.isnan(errors["phi_j_sys"])
    assert abs(variants["phi_J fitted"].phi_j - PHI_J) < 0.003
    rows = variant_rows(systematics)  # as exponents.json holds them: beta and delta, not Hatano's a and b
    assert rows[0]["beta"] == systematics.variants[0].a and rows[0]["delta"] == systematics.variants[0].b
    assert "a" not in rows[0] and rows[0]["name"] == systematics.variants[0].name


@pytest.mark.slow
def test_stat_plus_sys_of_the_ot_fit_covers_the_truth_as_hatanos_fit_does():
    """The 50 tables of the coverage test of ``test_systematics`` (a correction to scaling 1 + 2|Phi|, AR(1) noise).
    Measured (docs/analysis.md): stat alone covers beta = 0.7 in 0% (1 sigma), Delta = 1.2 in 14%; stat (+) sys
    covers beta in 48% (1 sigma) and 92% (2 sigma), Delta in 70% and 94%; Hatano's fit of the same tables covers
    b - a in 52% and 94%."""
    def estimates(data, trial):
        ot = fit_olsson_teitel(data, PHI_J, bootstrap=30, seed=trial)
        errors, _ = olsson_teitel_systematics(data, ot, PHI_J, False, "inflate")
        return (("beta", ot.beta, B_TRUE - A_TRUE, ot.beta_err, errors["beta_sys"]),
                ("delta", ot.delta, A_TRUE, ot.delta_err, errors["delta_sys"]))

    measured = coverage(50, estimates)
    print(measured)
    assert measured["beta1_stat"] <= 0.2  # the bias of the correction is many stat errors: sys is needed
    assert measured["beta1"] >= 0.35  # 68% nominal; Hatano's b - a: 52%; binomial scatter of 50 ~ 7%
    assert measured["delta1"] >= 0.55  # as for Hatano's a (74%)
    for name in ("beta", "delta"):
        assert measured[f"{name}2"] >= 0.85  # 95% nominal
