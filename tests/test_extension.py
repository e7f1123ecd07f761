"""Production extended until the errors reach a target: it resumes, never restarts, and stops at the cap."""

import numpy as np
import pytest
from pydantic import ValidationError

from jamrheo import RunConfig, simulate_state_point
from jamrheo.run import TIMING_FIELDS, load_checkpoint
from jamrheo.statistics import ratio_average

BASE = dict(n=60, phi=0.62, rate=2e-2, strain=0.3, transient=0.1, seed=3, sample_every=20)


def physics(summary):
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def test_extension_continues_the_same_trajectory_and_stops_at_the_cap():
    plain = simulate_state_point(RunConfig(**BASE), progress=False)
    extended = simulate_state_point(RunConfig(**BASE, target_error=1e-4, max_strain=0.9), progress=False)
    # an unreachable target: extended to the cap, marked as not met
    assert extended.summary["extensions"] >= 1 and extended.summary["target_met"] is False
    assert extended.summary["production_strain"] == pytest.approx(0.9, rel=1e-3)
    assert extended.summary["steps"] == extended.summary["transient_steps"] + extended.summary["production_steps"]
    # the first part of the extended run is the plain run, sample for sample: it resumed, it did not restart
    first = plain.timeseries["step"].size
    for name in ("step", "shear_stress", "pressure_zz", "temperature"):
        assert np.array_equal(extended.timeseries[name][:first], plain.timeseries[name])
    assert plain.summary["target_met"] is None and plain.summary["extensions"] == 0


def test_a_reachable_target_stops_early_and_is_met():
    # correlation strains here are ~0.1-0.3, so convergence (>= 50 correlation times) needs a strain of ~10
    config = RunConfig(**BASE, target_error=0.2, max_strain=40.0)
    result = simulate_state_point(config, progress=False)
    summary = result.summary
    assert summary["target_met"] is True and summary["extensions"] >= 1
    assert summary["production_strain"] < 40.0
    for name in ("shear_stress", "pressure_zz", "temperature"):
        assert summary[f"{name}_err"] <= 0.2 * summary[name]
        assert name not in summary["errors_unconverged"]
    # mu = S / P_zz of the same production samples, its error from their covariance (statistics.ratio_average)
    production = result.timeseries["step"] > config.transient_steps
    friction = ratio_average(result.timeseries["shear_stress"][production],
                             result.timeseries["pressure_zz"][production])
    assert summary["friction"] == pytest.approx(summary["shear_stress"] / summary["pressure_zz"], rel=1e-12)
    assert (summary["friction"], summary["friction_err"]) == (friction.mean, friction.error)


def test_resume_in_the_middle_of_an_extension_is_bit_for_bit(tmp_path):
    config = RunConfig(**BASE, target_error=1e-4, max_strain=0.9)
    reference = simulate_state_point(config, progress=False)
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    saved = load_checkpoint(checkpoint, config)
    # the checkpoint left behind lies inside the last extension, past the initial production run
    assert saved.extensions >= 1 and saved.simulation.step > config.transient_steps + config.production_steps
    resumed = simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert physics(resumed.summary) == physics(reference.summary)


@pytest.mark.parametrize(("fields", "match"), [
    ({"max_strain": 1.0}, "only meaningful with target_error"),
    ({"target_error": 0.1, "max_strain": 0.1}, "must be >= strain"),
    ({"target_error": 1.5}, "target_error"),
    ({"target_error": 0.0}, "target_error"),
])
def test_bad_extension_parameters_are_refused(fields, match):
    with pytest.raises(ValidationError, match=match):
        RunConfig(**{**BASE, **fields})
