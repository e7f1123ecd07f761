"""`jamrheo compare`: matched state points of two results tables, z-scores, chi^2 verdicts (analysis.compare)."""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.compare import CONSISTENCY_P, compare_tables, state_key, write_comparison
from synthetic import noisy_results_rows


def table(rng, shift_sigmas=0.0, relative_error=0.03, phis=(0.62, 0.63, 0.641, 0.651, 0.66), rates=(1e-3, 1e-2)):
    """One row per (model, phi, rate): true values 1 + phi + rate, measured with Gaussian noise at the stated
    error, shifted by ``shift_sigmas`` errors."""
    return noisy_results_rows(rng, phis, rates, relative_error, shift_sigmas)


def test_independent_measurements_of_the_same_points_are_consistent_and_chi2_is_calibrated():
    rng = np.random.default_rng(1)
    p_values = []
    for _ in range(200):
        comparison = compare_tables(table(rng), table(rng))
        p_values += [verdict.p_value for verdict in comparison.verdicts]
    # under the null hypothesis the p-values are uniform: the combined error is right, chi^2 has the right dof
    assert stats.kstest(p_values, "uniform").pvalue > 1e-3
    assert np.mean(np.array(p_values) < CONSISTENCY_P) < 3 * CONSISTENCY_P


def test_a_shift_of_a_few_errors_is_found_and_measured():
    rng = np.random.default_rng(2)
    comparison = compare_tables(table(rng), table(rng, shift_sigmas=3.0))
    for verdict in comparison.verdicts:
        assert not verdict.consistent and verdict.points == 20
        # B = A + 3 sigma on average, sigma = 3% of the value: the ratio is ~1.09
        assert verdict.mean_ratio == pytest.approx(1.09, abs=4 * verdict.mean_ratio_err)
    point = comparison.points[0]
    assert point.z == pytest.approx((point.value_b - point.value_a) / math.hypot(point.error_a, point.error_b))


def test_matching_ignores_last_bits_and_reports_what_only_one_table_has():
    rng = np.random.default_rng(3)
    rows_a = table(rng)
    rows_b = [dict(row, phi=row["phi"] + 1e-15) for row in table(rng)[:-2]]  # written by another code
    rows_b[0]["shear_stress_marks"] = "unconverged"
    comparison = compare_tables(rows_a, rows_b)
    assert len(comparison.only_a) == 2 and not comparison.only_b
    assert comparison.verdicts[0].points == 18 and comparison.verdicts[0].marked == 1


def test_bad_tables_are_refused():
    rng = np.random.default_rng(4)
    rows = table(rng)
    with pytest.raises(CollapseError, match="two rows for the state point"):
        compare_tables(rows + rows[:1], rows)
    with pytest.raises(CollapseError, match="share no state point"):
        compare_tables(rows, table(rng, phis=(0.7,)))
    with pytest.raises(CollapseError, match="no temperature"):
        compare_tables(rows, [{key: value for key, value in row.items() if not key.startswith("temp")}
                              for row in rows])


def write_csv(path, rows):
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_the_command_prints_writes_and_refuses_in_one_line(tmp_path):
    rng = np.random.default_rng(5)
    write_csv(tmp_path / "a.csv", table(rng))
    write_csv(tmp_path / "b.csv", table(rng, shift_sigmas=4.0))
    command = [sys.executable, "-m", "jamrheo", "compare", str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]
    result = subprocess.run([*command, "--labels", "dt,2dt", "--out", str(tmp_path / "out")], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr
    assert "shear_stress: chi2 =" in result.stdout and "NOT consistent" in result.stdout
    saved = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert saved["labels"] == ["dt", "2dt"] and all(not verdict["consistent"] for verdict in saved["verdicts"])
    with (tmp_path / "out" / "comparison.csv").open() as handle:
        assert sum(1 for _ in handle) == 1 + 3 * 20
    assert (tmp_path / "out" / "comparison.png").read_bytes().startswith(b"\x89PNG")
    bad = subprocess.run([*command, "--labels", "only-one"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--labels" in bad.stderr


def test_points_without_errors_or_numbers_are_flagged_not_dropped_silently(tmp_path):
    rng = np.random.default_rng(6)
    rows_a, rows_b = table(rng), table(rng)
    rows_a[0]["shear_stress_err"] = rows_b[0]["shear_stress_err"] = 0.0  # a real difference with no error
    rows_a[1]["shear_stress"] = rows_b[1]["shear_stress"] = 5.0
    rows_a[1]["shear_stress_err"] = rows_b[1]["shear_stress_err"] = 0.0  # equal, no error
    rows_b[2]["shear_stress"] = float("nan")
    comparison = compare_tables(rows_a, rows_b)
    stress = {point.key: point for point in comparison.points if point.observable == "shear_stress"}
    first, second, third = (stress[state_key(row)] for row in rows_a[:3])
    assert math.isinf(first.z) and second.z == 0.0 and math.isnan(third.z)
    verdict = comparison.verdicts[0]
    assert verdict.left_out == 1 and verdict.points == 19 and not verdict.consistent and math.isinf(verdict.chi2)
    # the files hold no NaN or Infinity tokens (invalid JSON): null in comparison.json, empty cells in the CSV
    write_comparison(comparison, tmp_path)

    def refuse(token):
        raise AssertionError(f"{token} in comparison.json")

    saved = json.loads((tmp_path / "comparison.json").read_text(), parse_constant=refuse)
    assert saved["verdicts"][0]["chi2"] is None and saved["verdicts"][0]["left_out"] == 1
    with (tmp_path / "comparison.csv").open(newline="") as handle:
        saved_rows = {(row["model"], float(row["phi"]), float(row["rate"])): row for row in csv.DictReader(handle)
                      if row["observable"] == "shear_stress"}
    first_row, second_row, third_row = (saved_rows[point.key[0], point.key[3], point.key[4]]
                                        for point in (first, second, third))
    assert float(first_row["value_b"]) == first.value_b and second_row["z"] == "0.0"
    assert third_row["value_b"] == third_row["z"] == "" and float(third_row["value_a"]) == third.value_a
    # a shift at a few precise points only: the weighted mean ratio's error grows with the scatter
    rows_c = [dict(row) for row in rows_a]
    for row in rows_c[:3]:
        row["pressure_zz"] *= 1.5
    pressure = compare_tables(table(np.random.default_rng(7)), rows_c).verdicts[1]
    assert pressure.ratio_scatter_chi2 > 1.0
    with pytest.raises(CollapseError, match="no 'phi' column"):
        compare_tables([{key: value for key, value in row.items() if key != "phi"} for row in rows_a], rows_b)
