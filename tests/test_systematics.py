"""Honest exponent errors: marked points, systematic variants, reduced chi^2, phi_J guards, coverage."""

import math

import numpy as np
import pytest

from jamrheo.analysis.collapse import (
    MARKED_ERROR_FACTOR,
    PHI_J_MIN_DISTANCE,
    CollapseError,
    ScalingData,
    fit_collapse,
    handle_marked,
    is_collapsible,
)
from jamrheo.analysis.systematics import systematic_variants
from synthetic import A_TRUE, B_TRUE, PHI_J, coverage, synthetic_data


def with_marks(data, marked_indices, mark="non-stationary", bias=1.0):
    marks = tuple(mark if i in marked_indices else "" for i in range(data.phi.size))
    value = np.array([v * bias if i in marked_indices else v for i, v in enumerate(data.value)])
    return ScalingData(data.phi, data.rate, value, data.error, data.observable, marks)


def test_marked_points_are_inflated_excluded_or_kept_and_listed():
    base = synthetic_data(seed=21)
    marked = {3, 10, 40}
    data = with_marks(base, marked)
    inflated, listed = handle_marked(data, "inflate")
    assert [(point["phi"], point["rate"]) for point in listed] == [(data.phi[i], data.rate[i]) for i in sorted(marked)]
    assert np.allclose(inflated.error[sorted(marked)], MARKED_ERROR_FACTOR * data.error[sorted(marked)])
    unmarked = [i for i in range(data.phi.size) if i not in marked]
    assert np.array_equal(inflated.error[unmarked], data.error[unmarked])
    excluded, _ = handle_marked(data, "exclude")
    assert excluded.phi.size == data.phi.size - 3 and not excluded.marked.any()
    kept, _ = handle_marked(data, "keep")
    assert kept is data
    with pytest.raises(CollapseError, match="marked"):
        handle_marked(data, "ignore")


def test_excluding_biased_marked_points_recovers_the_exponents():
    """Marked points 40% off (a transient left in): excluded, the fit finds the true exponents."""
    base = synthetic_data(seed=22, relative_error=0.01)
    near = [i for i in range(base.phi.size) if abs(PHI_J - base.phi[i]) < 0.015]
    data = with_marks(base, set(near[::2]), bias=1.4)
    kept = fit_collapse(handle_marked(data, "keep")[0], PHI_J, bootstrap=0)
    excluded = fit_collapse(handle_marked(data, "exclude")[0], PHI_J, bootstrap=0)
    assert abs(excluded.a - A_TRUE) < 0.05 and abs(excluded.b - B_TRUE) < 0.08
    assert kept.chi2_red > 3 * excluded.chi2_red


def test_reduced_chi2_is_one_for_honest_errors_and_four_for_halved_ones():
    """chi2/dof of the best collapse: ~1 with the true error bars, ~4 when the errors claim half the noise.

    With 4+ rates per decade. The master curve is a straight line between bracketing points, so a curved
    scaling function sampled sparsely adds an interpolation error of its own: measured (4 data sets each) with
    7 rates over 3 decades chi2/dof = 1.7 at 3% errors and 86 at 0.3%; with 13 rates 0.97 and 6.6; with 25
    rates 0.94 and 1.3. Sparse rates or tiny errors inflate chi2/dof without any failure of scaling.
    """
    honest = [fit_collapse(synthetic_data(seed=s, n_rates=13), PHI_J, bootstrap=0) for s in range(30, 36)]
    halved = []
    for s in range(30, 36):
        data = synthetic_data(seed=s, n_rates=13)
        halved.append(fit_collapse(data.with_values(data.value, data.error / 2), PHI_J, bootstrap=0))
    assert honest[0].dof == honest[0].n_overlap - 2
    # the chi2/dof of one fit scatters by ~ sqrt(2/dof) ~ 0.1 here (the master-curve estimate adds its own
    # variance, and neighbouring terms share points); over six fits, generous bands
    assert 0.7 < np.mean([fit.chi2_red for fit in honest]) < 1.3
    assert 2.8 < np.mean([fit.chi2_red for fit in halved]) < 5.5


def test_phi_j_fit_keeps_away_from_densities_and_keeps_both_branches_collapsible():
    data = synthetic_data(seed=23)  # densities 0.635 and 0.66 bracket phi_J = 0.646
    with pytest.raises(CollapseError, match="within"):
        fit_collapse(data, 0.635 + PHI_J_MIN_DISTANCE / 2, fit_phi_j=True, bootstrap=0)
    # only two densities above phi_J: a phi_J above 0.66 would leave one, and is never accepted
    two_above = data.subset(data.phi < 0.675)
    assert not is_collapsible(two_above, 0.665)
    for start in (0.638, 0.652, 0.657):
        fit = fit_collapse(two_above, start, fit_phi_j=True, bootstrap=0)
        assert np.min(np.abs(two_above.phi - fit.phi_j)) >= PHI_J_MIN_DISTANCE
        assert is_collapsible(two_above, fit.phi_j)
    # and the bootstrap of a fitted phi_J obeys the same guards in every resample
    fit = fit_collapse(two_above, 0.652, fit_phi_j=True, bootstrap=10, seed=2)
    draws = fit.bootstrap[:, 2]
    assert all(np.min(np.abs(two_above.phi - draw)) >= PHI_J_MIN_DISTANCE for draw in draws)


def test_systematic_variants_are_refitted_and_give_the_largest_shift():
    data = with_marks(synthetic_data(seed=24), {5, 6})
    inflated, _ = handle_marked(data, "inflate")
    fit = fit_collapse(inflated, PHI_J, bootstrap=0)
    systematics = systematic_variants(data, fit, PHI_J, fit_phi_j=False, correction=False, marked_policy="inflate")
    names = [variant.name for variant in systematics.variants]
    assert len(names) == 8 and "phi_J fitted" in names and "marked points excluded" in names
    half = next(v for v in systematics.variants if v.name.startswith("|Phi| <= 50%"))
    extrapolated = next(v for v in systematics.variants if v.name.startswith("extrapolated"))
    assert extrapolated.a == pytest.approx(2 * half.a - fit.a) and extrapolated.b == pytest.approx(2 * half.b - fit.b)
    assert "with correction to scaling" in names
    errors = systematics.errors(fit, phi_j_fitted=False)
    counted = [v for v in systematics.variants if v.counted]
    assert counted and all(math.isfinite(v.a) for v in counted)
    assert errors["a_sys"] == pytest.approx(max(abs(v.a - fit.a) for v in counted))
    assert errors["b_sys"] == pytest.approx(max(abs(v.b - fit.b) for v in counted))
    assert math.isnan(errors["phi_j_sys"])
    # the phi_J-fitted variant finds a phi_J; the fixed ones report the fixed value
    fitted = next(v for v in systematics.variants if v.name == "phi_J fitted")
    assert abs(fitted.phi_j - PHI_J) < 0.003
    assert all(v.phi_j == PHI_J for v in systematics.variants[:4] if math.isfinite(v.a))


def test_an_undetermined_correction_to_scaling_does_not_count():
    from dataclasses import replace

    from jamrheo.analysis.systematics import _undetermined_correction

    data = synthetic_data(seed=26)  # |Phi| up to 0.054
    plain = fit_collapse(data, PHI_J, bootstrap=0)
    assert _undetermined_correction(plain, data) == ""
    determined = replace(plain, correction_amplitude=2.0, correction_exponent=1.0)  # <= 11% of the leading term
    assert _undetermined_correction(determined, data) == ""
    at_bound = replace(plain, correction_amplitude=0.1, correction_exponent=4.0)
    assert "bound" in _undetermined_correction(at_bound, data)
    trading = replace(plain, correction_amplitude=-300.0, correction_exponent=1.5)  # 3.8x the leading term
    assert "trade off" in _undetermined_correction(trading, data)


# --- coverage of stat (+) sys on data with corrections to scaling and autocorrelated noise -------------------
# (the tables: ``synthetic.correlated_table``)


def hatano_estimates(bootstrap):
    """a, b and beta = b - a of Hatano's fit of one table, with stat and sys, for ``synthetic.coverage``."""
    def estimates(data, trial):
        fit = fit_collapse(data, PHI_J, bootstrap=bootstrap, seed=trial)
        errors = systematic_variants(data, fit, PHI_J, False, False, "inflate").errors(fit, False)
        return (("a", fit.a, A_TRUE, fit.a_err, errors["a_sys"]), ("b", fit.b, B_TRUE, fit.b_err, errors["b_sys"]),
                ("beta", fit.beta, B_TRUE - A_TRUE, fit.beta_err, errors["beta_sys"]))
    return estimates


@pytest.mark.slow
def test_stat_plus_sys_covers_the_truth_at_about_its_nominal_rate():
    """Measured over 50 trials (see docs/analysis.md for the numbers): the statistical error alone
    undercovers (the correction to scaling biases the fit); stat (+) sys covers at about its nominal rate.
    Measured: a 74% (1 sigma) and 96% (2 sigma), b 92% and 100%, beta = b - a 52% and 94%; stat alone a 6%,
    b 48%, beta 2% (1 sigma): beta = b - a undercovers at 1 sigma (52% against 68%), not at 2."""
    measured = coverage(50, hatano_estimates(bootstrap=30))
    print(measured)
    for name in ("a", "b"):
        assert measured[f"{name}1"] >= 0.55  # 68% nominal; binomial scatter of 50 trials ~ 7%
        assert measured[f"{name}2"] >= 0.85  # 95% nominal
    assert measured["beta1"] >= 0.35 and measured["beta2"] >= 0.85  # the Olsson-Teitel fit's test holds beta so


def test_analyze_reports_stat_and_sys_marked_points_and_combines_seeds(tmp_path):
    import csv
    import json

    from jamrheo.analysis.analyze import AnalysisOptions, analyze_table, format_table

    data = synthetic_data(seed=25)
    rows = []
    for i in range(data.phi.size):
        for seed in (1, 2):
            noise = 1.0 + 0.03 * np.random.default_rng(100 * i + seed).standard_normal()
            row = {"model": "linear", "phi": data.phi[i], "rate": data.rate[i], "inputs.seed": seed,
                   "errors_unconverged": json.dumps(["shear_stress"] if i == 7 else []),
                   "stationarity.shear_stress.stationary": i != 9}
            for observable in ("shear_stress", "pressure_zz", "temperature"):
                row[observable] = data.value[i] * noise
                row[f"{observable}_err"] = data.error[i] * math.sqrt(2)
            rows.append(row)
    table = tmp_path / "results.csv"
    with open(table, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    payload = analyze_table(table, tmp_path, AnalysisOptions(bootstrap=8))
    shear = next(row for row in payload["exponents"] if row["observable"] == "shear_stress")
    assert shear["n_points"] == data.phi.size  # two seeds per point combined into one
    assert shear["n_marked"] == 2
    listed = payload["marked"]["linear/shear_stress"]["points"]
    marks = {(point["phi"], point["rate"]): point["marks"] for point in listed}
    assert marks == {(data.phi[7], data.rate[7]): "unconverged", (data.phi[9], data.rate[9]): "non-stationary"}
    assert payload["marked"]["linear/pressure_zz"]["points"] == []
    for key in ("a_sys", "b_sys", "chi2_red", "dof", "phi_j_fit", "phi_j_fit_err", "a_vs_paper_sigma"):
        assert math.isfinite(shear[key]), key
    assert shear["a_vs_paper_sigma"] == pytest.approx(
        (shear["a"] - 1.2) / math.sqrt(shear["a_err"] ** 2 + shear["a_sys"] ** 2 + 0.1**2))
    with open(tmp_path / "exponents.csv") as handle:
        header = next(csv.reader(handle))
    assert header[:6] == ["observable", "model", "a", "a_err", "b", "b_err"]
    assert {"a_sys", "b_sys", "phi_j_sys", "chi2_red", "dof", "n_marked"} <= set(header)
    # the Olsson-Teitel fit of the same S, its refits paired with Hatano's by name: the relation has its own sys
    ot = payload["olsson_teitel"]["linear"]
    shared = {variant["name"] for variant in ot["systematics"] if variant["counted"]} & {
        variant["name"] for variant in payload["systematics"]["linear/shear_stress"] if variant["counted"]}
    assert ot["relation_variants"] >= 5 and ot["relation_variants"] <= len(shared)
    assert math.isfinite(ot["beta_difference_sys"]) and ot["beta_difference_sys"] > 0
    assert math.isfinite(ot["delta_difference_sys"])
    text = format_table(payload)
    assert "± stat ± sys" in text and "marked (inflate) linear/shear_stress" in text
    assert "difference sys" in text


def test_combined_rows_take_the_worst_flag_and_refuse_runs_of_other_inputs():
    import json

    from jamrheo.analysis.table import combine_runs

    def run(seed, stationary, unconverged, dt=0.0026, value=1.0):
        return {"model": "linear", "phi": 0.62, "rate": 1e-3, "n": 100, "inputs.seed": seed, "inputs.dt": dt,
                "job_id": f"job{seed}", "stationary": stationary, "stationarity.shear_stress.stationary": stationary,
                "errors_unconverged": json.dumps(unconverged), "steps": 100.0 * seed,
                "shear_stress": value, "shear_stress_err": 0.1,
                "elastic_energy": 2.0 * seed, "elastic_energy_err": 0.1, "elastic_energy_per_particle": 0.02 * seed}

    (row,) = combine_runs([run(1, True, []), run(2, False, ["shear_stress"]), run(3, True, ["temperature"])])
    assert row["stationary"] is False and row["stationarity.shear_stress.stationary"] is False
    assert json.loads(row["errors_unconverged"]) == ["shear_stress", "temperature"]
    assert row["shear_stress_marks"] == "non-stationary;unconverged"
    assert row["steps"] == 200.0 and row["n_seeds"] == 3 and json.loads(row["seeds"]) == [1, 2, 3]
    assert "inputs.seed" not in row and "job_id" not in row and json.loads(row["job_ids"]) == ["job1", "job2", "job3"]
    assert row["elastic_energy_per_particle"] == pytest.approx(row["elastic_energy"] / 100)
    # combining a combined table changes nothing
    assert combine_runs([row]) == [row]
    # how each run was computed is kept run by run where the runs differ, not averaged or pooled
    computed = [{**run(seed, True, []), "threads": threads, "sort_every": 0,
                 "computed_as": json.dumps([{"from_step": 0, "threads": threads, "sort_every": 0}])}
                for seed, threads in ((1, 1), (2, 2))]
    computed.append(run(3, True, []))  # a summary from before the records
    (mixed,) = combine_runs(computed)
    assert json.loads(mixed["threads"]) == [1, 2, None] and json.loads(mixed["sort_every"]) == [0, 0, None]
    assert json.loads(mixed["computed_as"]) == [[{"from_step": 0, "threads": 1, "sort_every": 0}],
                                                [{"from_step": 0, "threads": 2, "sort_every": 0}], None]
    (alike,) = combine_runs([computed[0], {**computed[1], "threads": 1, "computed_as": computed[0]["computed_as"]}])
    assert alike["threads"] == 1 and alike["computed_as"] == computed[0]["computed_as"]
    with pytest.raises(CollapseError, match=r"differ in inputs.dt"):
        combine_runs([run(1, True, []), run(2, True, [], dt=0.001)])
    # a seed from before the friction column beside one with it (a resumed campaign): the point's friction is
    # NaN, not the other seed's value as if it were the mean of both, and the other observables combine as ever
    older, newer = run(1, True, []), {**run(2, True, [], value=3.0), "friction": 0.1, "friction_err": 0.01}
    (partial,) = combine_runs([older, newer])
    assert math.isnan(partial["friction"]) and math.isnan(partial["friction_err"])
    assert partial["shear_stress"] == pytest.approx(2.0) and partial["n_seeds"] == 2
