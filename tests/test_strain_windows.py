"""`jamrheo window`: a campaign's averages over part of each production run, from its stored time series."""

import csv
from pathlib import Path

import h5py
import numpy as np
import pytest

from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.strain_windows import production_window, windowed_rows
from jamrheo.campaign import load_campaign
from jamrheo.io import read_timeseries
from jamrheo.statistics import ratio_average, time_average
from tiny_campaigns import TWO_POINTS, run_cli


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    path = tmp_path_factory.mktemp("window") / "campaign.toml"
    path.write_text(TWO_POINTS)
    assert run_cli("sweep", str(path), "--workers", "1", "--quiet").returncode == 0
    return load_campaign(path)


def test_the_whole_window_is_the_summary_and_halves_are_the_halves(campaign):
    whole, skipped = windowed_rows(campaign, 0.0, 1.0)
    assert skipped == 0 and len(whole) == 2
    with (campaign.root / "results.csv").open() as handle:
        results = {float(row["phi"]): row for row in csv.DictReader(handle)}
    for row in whole:
        # the window [0, 1] is the production run: the same estimator on the same samples
        for name in ("shear_stress", "pressure_zz", "temperature", "friction"):
            assert row[name] == pytest.approx(float(results[row["phi"]][name]), rel=1e-12)
            assert row[f"{name}_err"] == pytest.approx(float(results[row["phi"]][f"{name}_err"]), rel=1e-12)
            if name == "friction":
                continue
            # the window's own blocking error, recomputed (over [0, 1]: the run's)
            assert row[f"{name}_err_blocking"] == pytest.approx(
                float(results[row["phi"]][f"{name}_err_blocking"]), rel=1e-12)
        # whole-production statistics that a window would mix with its own are not carried over
        for column in ("pressure", "pressure_err", "coordination", "dissipation_rate_err", "stationary",
                       "target_met", "n_samples"):
            assert column not in row, column
        assert not any(key.startswith("stationarity.") for key in row)
        assert row["inputs.n"] == 60 and row["window_samples"] > 0
    late, _ = windowed_rows(campaign, 0.5, 1.0)
    for config, job in campaign.jobs():
        directory = Path(job.path)
        series = read_timeseries(directory / "timeseries.h5")
        with h5py.File(directory / "timeseries.h5", "r") as handle:
            first = int(handle.attrs["production_first_step"])
        window = production_window(series["step"], series["strain"], first, 0.5, 1.0)
        production = series["step"] >= first
        assert 0.45 < np.count_nonzero(window) / np.count_nonzero(production) < 0.55
        expected = time_average(series["shear_stress"][window]).mean
        (row,) = [row for row in late if row["phi"] == config.phi]
        assert row["shear_stress"] == pytest.approx(expected, rel=1e-12)
        # mu of the window: the ratio of the window's own series, with the error of the ratio (its covariance in)
        friction = ratio_average(series["shear_stress"][window], series["pressure_zz"][window])
        assert row["friction"] == pytest.approx(friction.mean, rel=1e-12)
        assert row["friction_err"] == pytest.approx(friction.error, rel=1e-12)
        assert row["mu"] == row["friction"] and row["mu_err_method"] == "time series"


def test_bad_windows_and_missing_series_are_refused(campaign, tmp_path):
    with pytest.raises(ValueError, match="--from, --to"):
        windowed_rows(campaign, 0.6, 0.4)
    with pytest.raises(CollapseError, match="samples"):
        windowed_rows(campaign, 0.0, 1e-4)
    result = run_cli("window", str(campaign.root.parent / "campaign.toml"), "--from", "1.5", "--out",
                     str(tmp_path / "w.csv"))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "--from" in result.stderr
    result = run_cli("window", str(campaign.root.parent / "campaign.toml"), "--out", str(tmp_path / "late.csv"))
    assert result.returncode == 0, result.stderr
    assert "2 state points" in result.stdout and (tmp_path / "late.csv").exists()
