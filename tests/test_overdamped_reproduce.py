"""The overdamped presets: their claims (beta, Delta, phi_J, xi) and the pipeline end to end in 2D."""

import json
import math
import subprocess
import sys

import pytest

from jamrheo.reproduce.claims import AGREES, DISAGREES, UNDETERMINED, ClaimInputs, claim_correlation_length
from jamrheo.reproduce.overdamped_claims import OT_BETA, OT_DELTA, OT_PHI_J, evaluate_overdamped_claims
from jamrheo.reproduce.presets import load_preset

#: a 2D overdamped reproduction that runs in seconds: N = 100 disks, two area fractions per branch, two rates
TINY_OT2D = {
    "name": "tiny-ot2d", "models": ["linear"], "dynamics": "overdamped", "dim": 2,
    "phi": [0.80, 0.82, 0.86, 0.88], "rates": [2e-2, 5e-2], "n": 100, "strain": 0.3, "transient": 0.1,
    "checkpoint_seconds": 30, "reproduce": {"purpose": "a test", "analysis": {"bootstrap": 3, "phi_j": 0.8415}},
}


def payload(beta, delta, phi_j, error=0.05):
    exponent = {"model": "linear", "observable": "shear_stress", "a": delta, "a_err": error, "a_sys": error,
                "beta": beta, "beta_err": error, "beta_sys": error, "phi_j_fit": phi_j, "phi_j_fit_err": 0.001,
                "phi_j_fit_sys": 0.001}
    return {"exponents": [exponent, {**exponent, "observable": "pressure_zz"}],
            "olsson_teitel": {"linear": {"beta": beta, "beta_err": error, "beta_sys": 2 * error, "delta": delta,
                                         "delta_err": error, "delta_sys": 2 * error, "beta_difference": 0.0,
                                         "beta_ot_err": error, "beta_hatano_err": error,
                                         "beta_difference_err": math.hypot(error, error),
                                         "beta_difference_sys": error, "delta_difference": 0.0,
                                         "delta_ot_err": error, "a_hatano_err": error,
                                         "delta_difference_err": math.hypot(error, error),
                                         "delta_difference_sys": error}}}


def test_overdamped_claims_agree_with_olsson_teitel_numbers_and_disagree_when_shifted():
    agreeing = evaluate_overdamped_claims(ClaimInputs([], payload(OT_BETA[0], OT_DELTA[0], OT_PHI_J), {}, OT_PHI_J,
                                                      ["linear"]), 2)
    assert [claim.number for claim in agreeing] == [1, 2, 3, 4, 5]
    assert [claim.verdict for claim in agreeing[:3]] == [AGREES] * 3
    assert agreeing[3].verdict == UNDETERMINED  # no xi in an empty table
    ot_beta, ot_delta = agreeing[0].checks[0], agreeing[1].checks[0]  # the OT fit's checks carry its sys
    assert "Olsson–Teitel" in ot_beta.label and (ot_beta.stat, ot_beta.sys) == (0.05, 0.1)
    assert "Olsson–Teitel" in ot_delta.label and (ot_delta.stat, ot_delta.sys) == (0.05, 0.1)
    relation = agreeing[4]  # beta_OT = b - a and Delta_OT = a, as differences against 0
    assert [check.value for check in relation.checks] == [0.0, 0.0] and relation.verdict == AGREES
    inertial_like = evaluate_overdamped_claims(ClaimInputs([], payload(0.7, OT_DELTA[0], 0.80), {}, OT_PHI_J,
                                                           ["linear"]), 2)
    assert inertial_like[0].verdict == DISAGREES and inertial_like[2].verdict == DISAGREES
    # in 3D there is no published Delta: reported, not judged; phi_J against Hatano's window
    three_d = evaluate_overdamped_claims(ClaimInputs([], payload(1.7, 1.0, 0.6465), {}, 0.646, ["linear"]), 3)
    assert three_d[0].verdict == AGREES and three_d[1].verdict == UNDETERMINED and three_d[2].verdict == AGREES


def test_b_minus_a_of_a_collapse_whose_b_did_not_move_under_resampling_is_not_judged():
    """Seen on overdamped-3d-hertz's 12 points: b pinned (b_err 0), and b − a called 6σ from 1.7 on a's error."""
    pinned = payload(0.44, 1.4, 0.6465)
    for row in pinned["exponents"]:
        row.update(b=1.84, b_err=0.0, b_sys=0.04)
    hatano = evaluate_overdamped_claims(ClaimInputs([], pinned, {}, 0.646, ["linear"]), 3)[0].checks[1]
    assert "b − a" in hatano.label and hatano.verdict == UNDETERMINED and "b = 1.84 did not move" in hatano.reason
    moving = payload(0.44, 1.4, 0.6465)
    for row in moving["exponents"]:
        row.update(b=1.84, b_err=0.03, b_sys=0.04)
    judged = evaluate_overdamped_claims(ClaimInputs([], moving, {}, 0.646, ["linear"]), 3)[0].checks[1]
    assert judged.verdict == DISAGREES


def xi_rows(rate_exponent, density_exponent, phi_j=0.646, error=0.02):
    """xi = 0.05 gamma^rate_exponent |Phi|^density_exponent exactly below phi_J, with relative error bars ``error``
    (interior minima): the slopes are exact, so the verdicts test the routing of the numbers, not the noise."""
    rows = []
    for phi in (0.60, 0.62, 0.63, 0.64, 0.645):
        for rate in (1e-4, 1e-3, 1e-2):
            xi = 0.05 * rate**rate_exponent * (phi_j - phi) ** density_exponent
            rows.append({"model": "linear", "phi": phi, "rate": rate, "correlation_length_at_box_limit": False,
                         "correlation_length": xi,
                         "correlation_length_err": error * xi})
    return rows


def test_correlation_length_claim_reads_both_slopes():
    good = claim_correlation_length(ClaimInputs(xi_rows(-0.25, -0.5), None, {}, 0.646, ["linear"]), 9)
    assert [check.verdict for check in good.checks] == [AGREES, AGREES], [check.reason for check in good.checks]
    assert good.checks[0].value == pytest.approx(-0.25, abs=0.05) and good.checks[1].value == pytest.approx(-0.5,
                                                                                                           abs=0.05)
    bad = claim_correlation_length(ClaimInputs(xi_rows(-0.6, -1.2), None, {}, 0.646, ["linear"]), 9)
    assert [check.verdict for check in bad.checks] == [DISAGREES, DISAGREES]
    limited = [{**row, "correlation_length_at_box_limit": True} for row in xi_rows(-0.25, -0.5)]
    box_bound = claim_correlation_length(ClaimInputs(limited, None, {}, 0.646, ["linear"]), 9)
    assert all(check.verdict == UNDETERMINED for check in box_bound.checks)
    assert "box limit" in box_bound.checks[0].reason


def test_a_slope_the_box_may_censor_is_undetermined_and_the_density_slope_takes_a_rate_with_xi():
    rows = xi_rows(-0.6, -1.2)  # both slopes far from Hatano's
    half = 1.03 * max(row["correlation_length"] for row in rows)  # the largest xi (0.645, 1e-4) within 2 sigma
    for row in rows:
        row["correlation_length_box_half"] = half
        if row["rate"] == 1e-4 and row["phi"] <= 0.63:
            row["correlation_length"] = math.nan  # as for points run before xi was measured
    claim = claim_correlation_length(ClaimInputs(rows, None, {}, 0.646, ["linear"]), 9)
    rate_check, density_check = claim.checks
    assert rate_check.verdict == UNDETERMINED and "within 2σ of the box limit" in rate_check.reason
    assert rate_check.value == pytest.approx(-0.6, abs=0.05)  # the slope of the rest is still shown
    # 1e-4 has xi at only two densities below phi_J: the next rate, where no point nears L/2, is judged
    assert "γ = 0.001" in density_check.label and density_check.verdict == DISAGREES
    assert density_check.value == pytest.approx(-1.2, abs=0.05)
    # a check undetermined for its error still says that the box bounds it
    noisy = [{**row, "correlation_length_err": 0.5 * row["correlation_length"]} for row in rows]
    noisy_check = claim_correlation_length(ClaimInputs(noisy, None, {}, 0.646, ["linear"]), 9).checks[0]
    assert noisy_check.verdict == UNDETERMINED and "exceeds the resolution" in noisy_check.reason
    assert "of the box limit L/2" in noisy_check.reason
    # no rate with xi at three densities below phi_J: the |Phi| slope is not judged from two
    sparse = [row for row in rows if not (row["phi"] <= 0.63 and row["rate"] > 1e-4)]
    sparse_check = claim_correlation_length(ClaimInputs(sparse, None, {}, 0.646, ["linear"]), 9).checks[1]
    assert sparse_check.verdict == UNDETERMINED and "no rate has a ξ at 3 densities" in sparse_check.reason


def test_the_xi_figures_guides_are_the_slopes_the_claims_judge():
    from jamrheo.analysis.rheology_plots import GUIDE_EXPONENTS
    from jamrheo.reproduce.claims import XI_DENSITY_EXPONENT, XI_RATE_EXPONENT

    assert GUIDE_EXPONENTS == {"rate": XI_RATE_EXPONENT, "density": XI_DENSITY_EXPONENT}


def test_shipped_overdamped_presets_are_what_the_issue_asks():
    three_d, two_d = load_preset("overdamped-3d"), load_preset("ot2d")
    assert (three_d.campaign.dynamics, three_d.campaign.dim) == ("overdamped", 3)
    assert (two_d.campaign.dynamics, two_d.campaign.dim) == ("overdamped", 2)
    assert two_d.options.analysis_options().phi_j == OT_PHI_J
    below = [phi for phi in two_d.campaign.phi if phi < OT_PHI_J]
    assert len(below) >= 4 and len(two_d.campaign.phi) - len(below) >= 4
    # xi for both laws and both dynamics: overdamped Hertz has a preset of its own, on the overlap time step
    hertz = load_preset("overdamped-3d-hertz").campaign
    assert (hertz.models, hertz.dynamics, hertz.dim, hertz.dt_rule) == (["hertz"], "overdamped", 3, "overlap")
    assert {config.dt_rule for config in hertz.state_points()} == {"overlap"}
    assert min(hertz.phi) < 0.646 < max(hertz.phi)


def test_2d_overdamped_reproduction_end_to_end(tmp_path):
    from jamrheo.reproduce.presets import dump_toml

    preset_file = tmp_path / "tiny-ot2d.toml"
    preset_file.write_text(dump_toml(TINY_OT2D))
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "jamrheo", "reproduce", "--preset", str(preset_file), "--out",
                             str(out), "--workers", "2", "--quiet"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert [claim["number"] for claim in claims] == [1, 2, 3, 4, 5]
    assert "Overdamped claims" in (out / "claims.md").read_text()
    assert not (out / "static_pressure.json").exists()  # a claim of the inertial paper only
    report = (out / "report.html").read_text()
    assert "2D overdamped dynamics" in report and "Static pressure" not in report
    assert "a, Table I" not in report and "3D inertial, not compared" in report  # Table I is Hatano's inertial
    assert "Beyond the paper: μ(I) and the correlation length" in report
    # μ(J) here (viscous number), ξ against γ and against |Φ| below φ_J
    for name in ("mu_i", "correlation_length", "correlation_length_density"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / "figures" / f"{name}.pdf").exists()
        assert f"{name}.png" in report
    rows = (out / "results.csv").read_text().splitlines()
    assert "correlation_length" in rows[0] and len(rows) == 1 + 8
    analysis = json.loads((out / "exponents.json").read_text())
    ot = analysis["olsson_teitel"].get("linear")  # eight points of a tiny run may leave OT's fit too few
    assert (ot is not None and math.isfinite(ot["beta"])) or any("Olsson-Teitel" in e for e in analysis["errors"])
    if ot is not None:  # its systematic refits are reported beside the statistical error, and the relation's
        assert {"beta_sys", "delta_sys", "phi_j_sys", "systematics", "beta_difference_sys",
                "relation_variants"} <= set(ot) and ot["systematics"]


def test_a_seed_at_the_box_limit_makes_the_combined_xi_a_lower_bound():
    from jamrheo.analysis.table import combine_runs

    runs = [{"model": "linear", "phi": 0.64, "rate": 1e-3, "n": 500, "inputs.seed": seed, "job_id": str(seed),
             "correlation_length": xi, "correlation_length_err": 0.2, "correlation_length_at_box_limit": limit,
             "stationary": True}
            for seed, xi, limit in ((1, 3.0, False), (2, 4.1, True))]
    (combined,) = combine_runs(runs)
    assert combined["correlation_length_at_box_limit"] is True  # any seed's lower bound, not all()
    assert combined["stationary"] is True  # flags that are good when true still take all()
