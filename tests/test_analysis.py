"""Scaling analysis: recovery of known exponents, quality vs phi_J, degenerate input, analyze and report."""

import base64
import csv
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from jamrheo.analysis import CollapseError, ScalingData, bagnold_slope, collapse_quality, fit_collapse
from synthetic import A_TRUE, B_TRUE, PHI_J, synthetic_data

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_fit_recovers_known_exponents_within_its_errors():
    fit = fit_collapse(synthetic_data(seed=3), phi_j=PHI_J, bootstrap=30, seed=1)
    # 3 sigma: a single trial; the calibration of the errors over many trials is the slow test below
    assert abs(fit.a - A_TRUE) < 3 * fit.a_err
    assert abs(fit.b - B_TRUE) < 3 * fit.b_err
    assert 0 < fit.a_err < 0.2 and 0 < fit.b_err < 0.3  # errors small enough to mean something
    assert fit.y_gamma == pytest.approx(fit.a / fit.b)
    assert fit.beta == pytest.approx(fit.b - fit.a)


def test_wrong_phi_j_gives_a_worse_collapse():
    data = synthetic_data(seed=4)
    right = fit_collapse(data, phi_j=PHI_J, bootstrap=0)
    for wrong in (PHI_J - 0.006, PHI_J + 0.006):
        assert fit_collapse(data, phi_j=wrong, bootstrap=0).quality > 2 * right.quality
    assert collapse_quality(data, A_TRUE, B_TRUE, PHI_J)[0] < collapse_quality(data, A_TRUE + 0.5, B_TRUE, PHI_J)[0]


def test_fitted_phi_j_is_recovered():
    fit = fit_collapse(synthetic_data(seed=5), phi_j=0.643, fit_phi_j=True, bootstrap=10)
    assert fit.phi_j_err is not None and fit.phi_j_err > 0
    assert abs(fit.phi_j - PHI_J) < max(3 * fit.phi_j_err, 5e-4)


@pytest.mark.slow
def test_reported_errors_are_calibrated_over_50_trials():
    """Over 50 noisy data sets the true exponents fall within 2 sigma >= 90% of the time, and within
    1 sigma in 50-90% (68% expected; the band allows for the binomial scatter of 50 trials)."""
    z_a, z_b = [], []
    for trial in range(50):
        fit = fit_collapse(synthetic_data(seed=1000 + trial), phi_j=PHI_J, bootstrap=40, seed=trial)
        z_a.append(abs(fit.a - A_TRUE) / fit.a_err)
        z_b.append(abs(fit.b - B_TRUE) / fit.b_err)
    for z in (np.array(z_a), np.array(z_b)):
        assert np.mean(z < 2) >= 0.9
        assert 0.5 <= np.mean(z < 1) <= 0.9


def test_bagnold_slope_of_a_pure_power_law():
    rate = np.logspace(-4, -2, 5)
    slope, error = bagnold_slope(rate, 3.0 * rate**2, 0.01 * 3.0 * rate**2)
    assert slope == pytest.approx(2.0, abs=1e-9) and error > 0


def data_from(phi, rate, value, error=None):
    value = np.asarray(value, dtype=float)
    return ScalingData(np.asarray(phi, float), np.asarray(rate, float), value,
                       np.full(value.shape, 0.01) if error is None else np.asarray(error, float), "shear_stress")


@pytest.mark.parametrize(
    "phi,rate,value,match",
    [
        ([0.6, 0.6, 0.6], [1e-3, 1e-2, 1e-1], [1.0, 2.0, 3.0], "need >= 2 densities"),
        ([0.60, 0.60, 0.62, 0.62], [1e-3, 1e-2] * 2, [1.0, 2.0, 1.5, 2.5], "above phi_J"),
        ([0.6, 0.7], [1e-3, np.nan], [1.0, 2.0], "rate: NaN"),
        ([0.6, 0.7], [1e-3, 1e-3], [1.0, -2.0], "must be > 0"),
    ],
)
def test_degenerate_input_is_refused(phi, rate, value, match):
    with pytest.raises(CollapseError, match=match):
        fit_collapse(data_from(phi, rate, value), phi_j=0.646, bootstrap=0)


def write_synthetic_table(path, **extra_columns):
    """Exact-scaling S, P_zz and T of both models; ``extra_columns``: the same value in every row."""
    columns = {}
    for model, (a, b) in {"linear": (1.2, 1.9), "hertz": (1.8, 2.4)}.items():
        for observable, shift in {"shear_stress": 0.0, "pressure_zz": 0.1, "temperature": 1.3}.items():
            data = synthetic_data(seed=11, a=a + shift, b=b)
            for i in range(data.phi.size):
                row = columns.setdefault((model, data.phi[i], data.rate[i]),
                                         {"model": model, "phi": data.phi[i], "rate": data.rate[i],
                                          **extra_columns})
                row[observable] = data.value[i]
                row[f"{observable}_err"] = data.error[i]
    write_rows(path, list(columns.values()))


def write_rows(path, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def jamrheo(*arguments):
    return subprocess.run([sys.executable, "-m", "jamrheo", *arguments], capture_output=True, text=True, timeout=900)


def test_analyze_and_report_on_any_results_table(tmp_path):
    table = tmp_path / "results.csv"
    write_synthetic_table(table)
    result = jamrheo("report", str(table), "--bootstrap", "5")
    assert result.returncode == 0, result.stderr
    assert "dev: (ours - Table I)" in result.stdout  # a table without a dynamics column is Hatano's system
    exponents = json.loads((tmp_path / "exponents.json").read_text())
    assert {(row["model"], row["observable"]) for row in exponents["exponents"]} == {
        (model, observable) for model in ("linear", "hertz") for observable in ("shear_stress", "pressure_zz",
                                                                                 "temperature")}
    linear_s = next(row for row in exponents["exponents"] if row["model"] == "linear"
                    and row["observable"] == "shear_stress")
    assert linear_s["paper_a"] == 1.2 and linear_s["paper_b"] == 1.9
    with open(tmp_path / "exponents.csv") as handle:
        header = next(csv.reader(handle))
    for column in ("observable", "model", "a", "a_err", "b", "b_err", "phi_j", "quality", "n_points"):
        assert column in header

    page = (tmp_path / "report.html").read_text()
    embedded = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert len(embedded) == 6  # flow curve and collapse of S, P_zz, T
    for blob in embedded:
        assert base64.b64decode(blob).startswith(PNG_MAGIC)
    import matplotlib.image

    for name in ("flow", "collapse"):
        for observable in ("shear_stress", "pressure_zz", "temperature"):
            png = tmp_path / "figures" / f"{name}_{observable}.png"
            assert png.read_bytes().startswith(PNG_MAGIC)
            assert matplotlib.image.imread(png).shape[0] > 100  # decodes as an image
            assert (tmp_path / "figures" / f"{name}_{observable}.pdf").read_bytes().startswith(b"%PDF")
    assert "version of numpy" in page and "Bagnold" in page and "a, Table I" in page


def test_an_overdamped_table_is_not_compared_with_table_i_nor_with_bagnold(tmp_path):
    # Table I and Bagnold's gamma^2 are Hatano's 3D inertial results: beside overdamped exponents they would read
    # as targets. The overdamped flowing branch is Newtonian (S ∝ gamma, T ∝ gamma^2).
    from jamrheo.analysis import plots
    from jamrheo.reproduce.figures import FIGURES_OF_DYNAMICS

    table = tmp_path / "results.csv"
    write_synthetic_table(table, **{"inputs.dynamics": "overdamped"})
    result = jamrheo("report", str(table), "--bootstrap", "5")
    assert result.returncode == 0, result.stderr
    assert "Table I (3D inertial) is not compared" in result.stdout and "dev:" not in result.stdout
    assert "(Newtonian: 1)" in result.stdout and "Bagnold" not in result.stdout
    exponents = json.loads((tmp_path / "exponents.json").read_text())
    assert all(row["paper_a"] is None and row["a_vs_paper_sigma"] is None for row in exponents["exponents"])
    assert {check["expected_slope"] for check in exponents["bagnold"].values()} == {1.0}
    page = (tmp_path / "report.html").read_text()
    assert "a, Table I" not in page and "not compared" in page and "Newtonian: 1" in page
    # the collapse figures' guides: gamma^1 for the stresses, gamma^2 for T, on the flowing branch only
    assert plots.default_guides("shear_stress", "overdamped") == (plots.NEWTONIAN_GUIDE,)
    assert [guide[:2] for guide in plots.default_guides("temperature", "overdamped")] == [(2.0, "below")]
    overdamped = {spec.number: spec for spec in FIGURES_OF_DYNAMICS["overdamped"]}
    assert [guide[0] for guide in overdamped[2].guides] == [1.0] and "Bagnold" not in overdamped[2].caption
    assert [guide[0] for guide in overdamped[5].guides] == [2.0] and "kinetic temperature" in overdamped[5].caption
    assert [spec.number for spec in FIGURES_OF_DYNAMICS["inertial"]] == sorted(overdamped) == [1, 2, 3, 4, 5]
    # the same table said to be inertial is compared with both
    write_synthetic_table(table, **{"inputs.dynamics": "inertial"})
    inertial = jamrheo("analyze", str(table), "--bootstrap", "3")
    assert inertial.returncode == 0 and "dev:" in inertial.stdout and "(Bagnold: 2)" in inertial.stdout


def recorded_guides(monkeypatch):
    """Wrap plots.collapse in a recorder of the guides each call draws (observable -> guides)."""
    from jamrheo.analysis import plots

    seen = {}
    draw = plots.collapse

    def record(datasets, fits, observable, target, guides=None, panel_labels=False):
        seen[observable] = plots.default_guides(observable) if guides is None else tuple(guides)
        return draw(datasets, fits, observable, target, guides=guides, panel_labels=panel_labels)

    monkeypatch.setattr(plots, "collapse", record)
    return seen


@pytest.mark.parametrize("dynamics, dim", [("overdamped", 3), ("overdamped", 2), ("inertial", 2)])
def test_the_figures_get_the_guides_of_their_dynamics_and_only_3d_inertial_meets_table_i(tmp_path, monkeypatch,
                                                                                         dynamics, dim):
    from jamrheo.analysis import plots
    from jamrheo.analysis.analyze import AnalysisOptions, analyze_table, compared_with_table_i
    from jamrheo.analysis.report import notation_text
    from jamrheo.reproduce.figures import paper_figures

    table = tmp_path / "results.csv"
    write_synthetic_table(table, **{"inputs.dynamics": dynamics, "inputs.dim": dim})
    # the synthetic data jam at PHI_J whatever dimension they are labelled with
    payload = analyze_table(table, tmp_path, AnalysisOptions(PHI_J, bootstrap=0, systematics=False, phi_j_fit=False))
    assert all(math.isnan(row["paper_a"]) and (row["dynamics"], row["dim"]) == (dynamics, dim)
               for row in payload["exponents"])
    assert not compared_with_table_i(payload["exponents"])
    assert "not compared" in notation_text(payload["exponents"]) and "Table I" not in notation_text([])
    # Bagnold's gamma^2 holds for inertial grains in any dimension; overdamped flow is Newtonian
    expected = {observable: plots.default_guides(observable, dynamics) for observable in ("shear_stress",
                                                                                         "pressure_zz", "temperature")}
    assert (expected["shear_stress"][0][0] == 2.0) == (dynamics == "inertial")
    seen = recorded_guides(monkeypatch)
    from jamrheo.analysis.report import write_report

    write_report(table, payload, tmp_path / "report")
    assert seen == expected
    seen.clear()
    from jamrheo.analysis.table import read_table

    rows = read_table(table)
    paper_figures(rows, payload, ["linear", "hertz"], tmp_path / "figures", dynamics)
    # the paper's figures draw the same lines (power, branch), in the paper's styles (Fig. 4's dashed)
    assert {key: [guide[:2] for guide in value] for key, value in seen.items()} == {
        key: [guide[:2] for guide in value] for key, value in expected.items()}


def test_a_model_whose_rows_mix_dynamics_is_reported_and_the_others_are_analysed(tmp_path):
    from jamrheo.analysis.analyze import AnalysisOptions, analyze_table

    table = tmp_path / "results.csv"
    write_synthetic_table(table)
    with open(table, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for index, row in enumerate(rows):
        row["inputs.dynamics"] = "overdamped" if row["model"] == "hertz" and index % 2 else "inertial"
    write_rows(table, rows)
    payload = analyze_table(table, tmp_path, AnalysisOptions(bootstrap=0, systematics=False, phi_j_fit=False))
    assert {row["model"] for row in payload["exponents"]} == {"linear"}
    assert any(error.startswith("hertz: ") and "one dynamics and dimension" in error for error in payload["errors"])


def test_a_2d_table_is_collapsed_about_the_2d_jamming_density_unless_told_otherwise(tmp_path):
    """Without --phi-j (from the CLI, or AnalysisOptions' default in the API) a 2D table is analysed about Olsson
    and Teitel's rho_c = 0.8415 (Hatano's 0.646 would put every disk density on one branch); a jamming density
    beyond the packing limit of the table's dimension is refused in one line naming --phi-j."""
    from jamrheo.analysis.analyze import DEFAULT_PHI_J, AnalysisOptions, analyze_table, default_phi_j

    disks, spheres = tmp_path / "disks" / "results.csv", tmp_path / "spheres" / "results.csv"
    disks.parent.mkdir()
    spheres.parent.mkdir()
    write_synthetic_table(spheres)
    with open(spheres, newline="") as handle:
        rows = list(csv.DictReader(handle))
    shift = DEFAULT_PHI_J[2] - PHI_J  # the synthetic data jam at PHI_J
    write_rows(disks, [{**row, "phi": float(row["phi"]) + shift, "inputs.dim": 2, "inputs.dynamics": "overdamped"}
                       for row in rows])
    assert (default_phi_j(disks), default_phi_j(spheres)) == (0.8415, 0.646)
    result = jamrheo("analyze", str(disks), "--bootstrap", "0", "--no-systematics")
    assert result.returncode == 0, result.stderr
    fitted = {(row["model"], row["observable"]): row for row in json.loads(
        (disks.parent / "exponents.json").read_text())["exponents"]}
    linear = fitted[("linear", "shear_stress")]
    assert linear["phi_j"] == pytest.approx(0.8415)
    assert (linear["a"], linear["b"]) == (pytest.approx(1.2, abs=0.1), pytest.approx(1.9, abs=0.2))
    from_api = analyze_table(disks, tmp_path / "api", AnalysisOptions(bootstrap=0, systematics=False, phi_j_fit=False))
    assert [row["phi_j"] for row in from_api["exponents"]] == pytest.approx([0.8415] * len(from_api["exponents"]))
    assert from_api["options"]["phi_j"] == 0.8415  # the payload records the density used, not the None asked for
    options = AnalysisOptions(phi_j=0.8, bootstrap=0, systematics=False, phi_j_fit=False)
    with pytest.raises(CollapseError, match=r"^--phi-j: must be in \(0, 0.74\) for spheres \(dim 3\) \(got 0.8\)"):
        analyze_table(spheres, tmp_path / "out", options)
    options.phi_j = 0.95
    with pytest.raises(CollapseError, match=r"^--phi-j: must be in \(0, 0.9\) for disks \(dim 2\)"):
        analyze_table(disks, tmp_path / "out", options)
    assert not (tmp_path / "out").exists()


def test_analyze_refuses_a_table_that_cannot_be_collapsed(tmp_path):
    table = tmp_path / "results.csv"
    table.write_text("model,phi,rate,shear_stress,shear_stress_err\nlinear,0.6,0.001,1.0,0.1\n")
    result = jamrheo("analyze", str(table))
    assert result.returncode == 2
    assert "need >= 2 densities" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_analyze_a_campaign_end_to_end(tmp_path):
    """Sweep a tiny real campaign, then analyze it by its campaign file: the whole chain runs."""
    campaign = tmp_path / "campaign.toml"
    campaign.write_text("""
models = ["linear"]
phi = [0.60, 0.62, 0.67, 0.70]
rates = [2e-2, 5e-2]
n = 60
strain = 0.3
transient = 0.1
""")
    assert jamrheo("sweep", str(campaign), "--workers", "2", "--quiet").returncode == 0
    result = jamrheo("analyze", str(campaign), "--bootstrap", "3")
    assert result.returncode == 0, result.stderr
    exponents = json.loads((tmp_path / "workspace" / "exponents.json").read_text())
    assert exponents["exponents"] and all(row["n_points"] == 8 for row in exponents["exponents"])


def test_stability_scan_refits_windows_and_marks_empty_ones():
    from jamrheo.analysis import stability_scan

    data = synthetic_data(seed=6)
    rows = stability_scan(data, PHI_J, windows=(1.0, 0.5, 0.01), rate_cuts=(0,), start=(A_TRUE, B_TRUE))
    full, half, empty = rows
    assert full["n_points"] == data.phi.size and half["n_points"] < full["n_points"]
    # exact scaling data: every window that can be fitted gives the true exponents within noise (3% values)
    for row in (full, half):
        assert row["a"] == pytest.approx(A_TRUE, abs=0.15) and row["b"] == pytest.approx(B_TRUE, abs=0.25)
    assert np.isnan(empty["a"]) and np.isnan(empty["b"])


def test_correction_to_scaling_is_fitted_when_the_data_need_it():
    """Data with a real correction (1 + 3 |Phi|): the plain fit is pulled away, the corrected one is not."""
    base = synthetic_data(seed=8, relative_error=0.01)
    factor = 1.0 + 3.0 * np.abs(PHI_J - base.phi)
    data = ScalingData(base.phi, base.rate, base.value * factor, base.error * factor, base.observable)
    plain = fit_collapse(data, PHI_J, bootstrap=0)
    with_correction = fit_collapse(data, PHI_J, bootstrap=8, correction=True)
    assert with_correction.quality < plain.quality
    assert abs(with_correction.a - A_TRUE) < abs(plain.a - A_TRUE)
    assert abs(with_correction.a - A_TRUE) < 3 * with_correction.a_err + 0.02
    assert with_correction.correction_amplitude is not None and with_correction.correction_amplitude > 0


def test_a_figure_drawn_again_from_the_same_data_has_the_same_bytes(tmp_path):
    # a reanalysis must not change a committed figure whose content did not change (the PDF carries no date)
    import time

    from jamrheo.analysis import plots

    datasets = {"linear": synthetic_data(seed=2)}
    first = [path.read_bytes() for path in plots.flow_curves(datasets, "shear_stress", tmp_path / "first")]
    time.sleep(1.1)  # past the one-second resolution of a PDF date
    second = [path.read_bytes() for path in plots.flow_curves(datasets, "shear_stress", tmp_path / "second")]
    assert first[1].startswith(b"%PDF") and first == second


def test_the_report_metadata_names_the_seeds_of_a_results_table_and_of_a_runs_table(tmp_path):
    # A results table combines seeds into one row per state point and lists them in "seeds" (a JSON list); a
    # runs table has one "inputs.seed" per row. Reading only the latter printed "n/a" for every results table.
    from jamrheo.analysis.report import metadata_table

    combined = [{"seeds": "[1, 3]"}, {"seeds": "[2]"}, {"seeds": "[1]"}]
    runs = [{"inputs.seed": 4.0}, {"inputs.seed": 2.0}, {"inputs.seed": float("nan")}]
    assert "<th>seeds</th><td>1, 2, 3</td>" in metadata_table(combined, tmp_path / "results.csv", {})
    assert "<th>seeds</th><td>2, 4</td>" in metadata_table(runs, tmp_path / "runs.csv", {})
    assert "<th>seeds</th><td>n/a</td>" in metadata_table([{}], tmp_path / "results.csv", {})
