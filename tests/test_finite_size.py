"""`jamrheo finite-size`: every system size against the largest, per model (analysis.finite_size)."""

import csv
import json
import math

import numpy as np
import pytest

from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.compare import CONSISTENCY_P
from jamrheo.analysis.finite_size import finite_size, format_finite_size, system_size
from jamrheo.cli import main
from synthetic import RESULT_OBSERVABLES as OBSERVABLES
from synthetic import noisy_results_rows


def table(rng, n, drift_sigmas=None, relative_error=0.03, phis=(0.636, 0.641, 0.651), rates=(1e-3, 1e-2)):
    """One row per (model, phi, rate) at size ``n``: true values independent of N, measured with Gaussian noise at
    the stated error; ``drift_sigmas`` {model: shift in errors} makes that model's values depend on N."""
    return noisy_results_rows(rng, phis, rates, relative_error, drift_sigmas or 0.0, n=n)


def test_every_size_is_set_against_the_largest_with_the_ratio_and_z_of_independent_runs():
    rows_small = [{"model": "linear", "phi": 0.64, "rate": 1e-3, "n": 500, "shear_stress": 0.9,
                   "shear_stress_err": 0.03, "shear_stress_marks": "unconverged"}]
    rows_large = [{"model": "linear", "phi": 0.64, "rate": 1e-3, "inputs.n": 8000, "shear_stress": 1.0,
                   "shear_stress_err": 0.04, "shear_stress_marks": "", "n_seeds": 3}]
    result = finite_size([rows_small, rows_large], observables=("shear_stress",))
    (pair,) = result.pairs
    assert (pair.n, pair.n_ref) == (500, 8000)
    assert (pair.seeds, pair.seeds_ref) == (1, 3)  # a row without n_seeds is one run
    assert " 1/3 " in format_finite_size(result)
    point = pair.comparison
    assert point.ratio == pytest.approx(0.9)
    assert point.ratio_err == pytest.approx(0.9 * math.hypot(0.03 / 0.9, 0.04 / 1.0))
    assert point.z == pytest.approx(-0.1 / 0.05)
    assert point.marked
    (verdict,) = result.verdicts
    assert verdict.system == ("linear", "inertial", 3) and (verdict.n, verdict.n_ref) == (500, 8000)
    assert verdict.verdict.points == 1 and verdict.verdict.marked == 1
    assert verdict.verdict.chi2 == pytest.approx(4.0)


def test_sizes_that_agree_are_consistent_and_a_drift_is_found_in_its_own_model_only():
    rng = np.random.default_rng(3)
    result = finite_size([table(rng, 500), table(rng, 1000), table(rng, 8000)])
    assert {(v.n, v.n_ref) for v in result.verdicts} == {(500, 8000), (1000, 8000)}
    assert len(result.pairs) == 2 * 2 * 6 * 3  # sizes below the largest x models x points x observables
    assert all(v.verdict.p_value > 1e-3 for v in result.verdicts)

    rng = np.random.default_rng(4)
    drifted = finite_size([table(rng, 1000, drift_sigmas={"hertz": 4.0}), table(rng, 8000)])
    by_model = {(v.system[0], v.verdict.observable): v.verdict for v in drifted.verdicts}
    for observable in OBSERVABLES:
        hertz, linear = by_model["hertz", observable], by_model["linear", observable]
        assert not hertz.consistent and hertz.p_value < CONSISTENCY_P
        # the drift of 4 errors of one run is 4 / sqrt(2) combined errors: ratio 1 + 4 * 0.03
        assert hertz.mean_ratio == pytest.approx(1.12, abs=0.04)
        assert linear.consistent and linear.mean_ratio == pytest.approx(1.0, abs=0.04)
    assert "NOT consistent" in format_finite_size(drifted)


def test_points_held_at_one_size_are_listed_and_bad_tables_are_refused_by_name():
    rng = np.random.default_rng(5)
    extra = table(rng, 1000, phis=(0.7,))
    result = finite_size([table(rng, 1000) + extra, table(rng, 8000)])
    assert len(result.single_size) == len(extra)

    with pytest.raises(CollapseError, match="two system sizes"):
        finite_size([table(rng, 1000), table(rng, 1000, phis=(0.7,))])
    with pytest.raises(CollapseError, match=r"second\.csv: a second row"):
        finite_size([("first.csv", table(rng, 1000)), ("second.csv", table(rng, 1000))])
    with pytest.raises(CollapseError, match="no system size"):
        system_size({"model": "linear", "phi": 0.64, "rate": 1e-3, "n": math.nan})
    for not_a_size in (1000.5, 0, -8):
        with pytest.raises(CollapseError, match="not a system size"):
            system_size({"n": not_a_size})
    assert system_size({"n": True, "inputs.n": 8000.0}) == 8000
    no_temperature = [{key: value for key, value in row.items() if not key.startswith("temperature")}
                      for row in table(rng, 8000)]
    with pytest.raises(CollapseError, match="no temperature"):
        finite_size([table(rng, 1000), no_temperature])


def write_csv(path, rows):
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_the_command_writes_the_table_verdicts_and_figure_and_refuses_one_source(tmp_path, capsys):
    rng = np.random.default_rng(6)
    small, large = tmp_path / "n1000.csv", tmp_path / "n8000.csv"
    write_csv(small, table(rng, 1000))
    write_csv(large, [{**row, "n_seeds": 3} for row in table(rng, 8000)])
    out = tmp_path / "finite"
    assert main(["finite-size", str(small), str(large), "--out", str(out)]) == 0
    assert "N = 1000 against N = 8000" in capsys.readouterr().out
    with open(out / "finite_size.csv", newline="") as handle:
        written = list(csv.DictReader(handle))
    assert len(written) == 2 * 6 * 3 and {(row["n"], row["n_ref"]) for row in written} == {("1000", "8000")}
    assert {(row["n_seeds"], row["n_seeds_ref"]) for row in written} == {("1", "3")}
    first = written[0]
    value, value_ref = float(first["value"]), float(first["value_ref"])
    assert float(first["ratio"]) == pytest.approx(value / value_ref)
    assert float(first["z"]) == pytest.approx(
        (value - value_ref) / math.hypot(float(first["error"]), float(first["error_ref"])))
    record = json.loads((out / "finite_size.json").read_text())
    assert {(verdict["model"], verdict["n"], verdict["n_ref"]) for verdict in record["verdicts"]} == {
        ("linear", 1000, 8000), ("hertz", 1000, 8000)}
    assert record["single_size"] == [] and record["below_largest"] == []
    assert (out / "finite_size.png").stat().st_size > 0 and (out / "finite_size.pdf").stat().st_size > 0

    assert main(["finite-size", str(small)]) == 2
    assert "two system sizes" in capsys.readouterr().err
    assert main(["finite-size", str(small), str(tmp_path / "missing.csv")]) == 2
    assert "no such results table" in capsys.readouterr().err


def test_one_table_may_hold_several_sizes_and_each_point_has_its_own_reference():
    rng = np.random.default_rng(7)
    rows = table(rng, 500) + table(rng, 1000) + table(rng, 8000, phis=(0.636, 0.641))
    result = finite_size([rows])
    references = {pair.key[3]: pair.n_ref for pair in result.pairs}
    assert references == {0.636: 8000, 0.641: 8000, 0.651: 1000}
    # the point missing at N = 8000 is set against N = 1000, and said so
    assert {(key[0], key[3], n_ref, largest) for key, n_ref, largest in result.below_largest} == {
        ("linear", 0.651, 1000, 8000), ("hertz", 0.651, 1000, 8000)}
    assert "not held at N = 8000, set against N = 1000" in format_finite_size(result)
    assert {(v.n, v.n_ref) for v in result.verdicts} == {(500, 8000), (1000, 8000), (500, 1000)}


def test_a_point_without_a_number_is_left_out_and_counted_not_fatal():
    rng = np.random.default_rng(8)
    small, large = table(rng, 1000, phis=(0.641,), rates=(1e-3,)), table(rng, 8000, phis=(0.641,), rates=(1e-3,))
    linear_small = next(row for row in small if row["model"] == "linear")
    linear_small["shear_stress"] = math.nan  # a failed point: read_table gives NaN for an empty cell
    result = finite_size([small, large])
    verdict = next(v.verdict for v in result.verdicts
                   if v.system[0] == "linear" and v.verdict.observable == "shear_stress")
    assert verdict.points == 0 and verdict.left_out == 1
    text = format_finite_size(result)
    assert "linear shear_stress, N = 1000 against N = 8000: no point with numbers at both sizes; 1 left out" in text
    hertz = next(v.verdict for v in result.verdicts
                 if v.system[0] == "hertz" and v.verdict.observable == "shear_stress")
    assert hertz.points == 1 and hertz.left_out == 0
