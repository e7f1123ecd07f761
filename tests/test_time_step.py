"""The production time step from the state point's own overlap scale (``dt_rule = "overlap"``, jamrheo.time_step)."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from jamrheo import RunConfig, simulate_state_point
from jamrheo.campaign.spec import CampaignConfig
from jamrheo.campaign.store import summary_identity
from jamrheo.config import OVERLAP_RULE_MAX_GROWTH, OVERLAP_RULE_MAX_SHRINK, OVERLAP_SAFETY, REFERENCE_OVERLAP
from jamrheo.engine import ShearSimulation, bidisperse_system
from jamrheo.run import TIMING_FIELDS, load_checkpoint
from jamrheo.time_step import overlap_time_step, production_config

# Hertz just below phi_J at a high rate: overlaps of a few 1e-3 d, a few seconds per run
HERTZ = dict(model="hertz", n=200, phi=0.64, rate=1e-2, transient=0.2, strain=0.4, seed=3, dt_rule="overlap")


def physics(summary):
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def killed_at_the_switch(config, checkpoint, monkeypatch):
    """Run ``config`` until it is killed right at the end of its transient: it leaves a checkpoint from inside the
    transient, before the change of step."""
    import jamrheo.run as run_module

    def killed(*_args):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(run_module, "_switch_time_step", killed)
        with pytest.raises(KeyboardInterrupt):
            simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)


@pytest.fixture(scope="module")
def hertz_pair():
    reference = simulate_state_point(RunConfig(**{**HERTZ, "dt_rule": "reference"}), progress=False)
    overlap = simulate_state_point(RunConfig(**HERTZ), progress=False)
    return reference, overlap


def test_change_of_step_keeps_the_strain_and_the_lees_edwards_offset():
    config = RunConfig(**HERTZ)
    system = bidisperse_system(config.n, config.phi, config.seed)
    simulation = ShearSimulation(system, config.contact_model, config.rate, config.time_step, config.skin_length)
    simulation.advance(777)
    strain, offset = simulation.strain, simulation.shear_offset
    wanted = 1.37 * config.time_step
    used = simulation.change_time_step(wanted)
    # the strain is a whole number of new steps: unchanged to rounding, the step within 1 / (2 m) of the wanted one
    assert simulation.strain == pytest.approx(strain, rel=4e-16)
    assert simulation.shear_offset == pytest.approx(offset, abs=1e-12)
    assert abs(used / wanted - 1.0) <= 0.5 / simulation.step
    assert simulation.step == round(strain / (config.rate * wanted))
    with pytest.raises(ValueError, match="wanted_dt"):
        simulation.change_time_step(-1.0)


def test_the_step_follows_the_hertz_contact_time_at_twice_the_largest_transient_overlap(hertz_pair):
    reference, overlap = hertz_pair
    summary = overlap.summary
    observed = summary["dt_overlap_observed"]
    assert 0.0 < observed < REFERENCE_OVERLAP  # just below phi_J: softer contacts than the reference assumes
    assert summary["dt_overlap_set"] == OVERLAP_SAFETY * observed
    # t_c is proportional to k_eff**-1/2 = (delta**1/2)**-1/2 for Hertz
    expected = reference.summary["dt"] * (REFERENCE_OVERLAP / summary["dt_overlap_set"]) ** 0.25
    # (the strain at the switch a whole number of new steps: within 1 / (2 m) of the wanted step)
    assert abs(summary["dt"] / expected - 1.0) <= 0.5 / summary["transient_steps"]
    assert summary["dt"] > summary["transient_dt"]
    assert summary["transient_dt"] == reference.summary["dt"] and summary["dt_capped"] is False
    assert 0.0 <= summary["dt_overlap_exceeded_fraction"] < 0.05
    # the series runs on without a jump in strain, and the production covers the strain asked for
    strain = overlap.timeseries["strain"]
    assert np.all(np.diff(strain) > 0.0)
    first = int(np.argmax(overlap.timeseries["step"] > summary["transient_steps"]))
    assert strain[first - 1] == pytest.approx(HERTZ["transient"], abs=2 * config_step_strain(reference))
    assert summary["production_strain"] == pytest.approx(HERTZ["strain"], rel=1e-4)
    # fewer steps for the same strains
    assert summary["steps"] < reference.summary["steps"]


def config_step_strain(result):
    return result.summary["dt"] * result.summary["rate"]


def test_the_rule_agrees_with_the_reference_step_within_the_statistical_errors(hertz_pair):
    reference, overlap = hertz_pair
    for name in ("shear_stress", "pressure_zz", "temperature"):
        ours, theirs = overlap.summary, reference.summary
        combined = math.hypot(ours[f"{name}_err"], theirs[f"{name}_err"])
        assert abs(ours[name] - theirs[name]) < 4.0 * combined, name


def test_the_linear_law_keeps_its_step_and_a_dilute_hertz_gas_is_capped():
    # the linear contact time does not depend on the overlap
    linear = RunConfig(**{**HERTZ, "model": "linear"})
    assert overlap_time_step(linear, np.array([0.001, 0.002, 0.03])).dt == pytest.approx(linear.time_step, rel=1e-12)
    # ... nor in a gas with no contact in the samples, whose collisions still last t_c
    linear_gas = overlap_time_step(linear, np.zeros(10))
    assert linear_gas.dt == pytest.approx(linear.time_step, rel=1e-12) and not linear_gas.capped
    for dynamics in ("inertial", "overdamped"):
        gas = RunConfig(**{**HERTZ, "model": "linear", "dynamics": dynamics, "phi": 0.05})
        assert overlap_time_step(gas, np.zeros(4)).dt == pytest.approx(gas.default_dt(), rel=1e-12)
    hertz = RunConfig(**HERTZ)
    no_contacts = overlap_time_step(hertz, np.zeros(10))
    assert no_contacts.capped and no_contacts.dt == OVERLAP_RULE_MAX_GROWTH * hertz.time_step
    dense = overlap_time_step(hertz, np.array([0.0, 0.0, 0.04, 0.05]))  # only the second half counts
    assert dense.observed_overlap == 0.05 and dense.dt < hertz.time_step  # a dense state gets a smaller step
    assert not dense.capped
    # a law stiffening faster than Hertz (alpha = 3: t_c ~ 1/delta) at large overlaps meets the lower bound
    steep = RunConfig(**{**HERTZ, "exponent": 3.0})
    blown = overlap_time_step(steep, np.array([0.3, 0.3]))
    assert blown.capped and blown.dt == steep.time_step / OVERLAP_RULE_MAX_SHRINK
    with pytest.raises(ValueError, match="transient"):
        overlap_time_step(hertz, np.array([0.001]))


def test_resume_before_and_after_the_change_of_step_is_bit_for_bit(tmp_path, hertz_pair, monkeypatch):
    _, uninterrupted = hertz_pair
    config = RunConfig(**HERTZ)
    checkpoint = tmp_path / "checkpoint.h5"
    killed_at_the_switch(config, checkpoint, monkeypatch)
    saved = load_checkpoint(checkpoint, config)
    assert saved.switch_step is None and 0 < saved.simulation.step < config.transient_steps
    resumed = simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    assert physics(resumed.summary) == physics(uninterrupted.summary)
    # the checkpoint that run left lies in the production, at the new step
    saved = load_checkpoint(checkpoint, config)
    assert saved.switch_step == uninterrupted.summary["transient_steps"]
    assert saved.simulation.dt == uninterrupted.summary["dt"]
    again = simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert physics(again.summary) == physics(uninterrupted.summary)


def test_identity_and_bad_input():
    # the default rule stays out of the identity (stores written before it existed keep their points) ...
    assert "dt_rule" not in RunConfig(**{**HERTZ, "dt_rule": "reference"}).identity()
    # ... and the overlap rule makes another point
    assert RunConfig(**HERTZ).identity()["dt_rule"] == "overlap"
    campaign = CampaignConfig(models=["linear", "hertz"], phi=[0.64], rates=[1e-2], transient=0.2, strain=0.4,
                              n=200, dt_rule="overlap")
    assert [point.dt_rule for point in campaign.state_points()] == ["overlap", "overlap"]
    with pytest.raises(ValidationError, match="needs transient > 0"):
        RunConfig(**{**HERTZ, "transient": 0.0})
    with pytest.raises(ValidationError, match="dt_rule"):
        RunConfig(**{**HERTZ, "dt_rule": "adaptive"})
    # a production step up to 4x longer must still leave enough samples
    with pytest.raises(ValidationError, match="may give only"):
        RunConfig(**{**HERTZ, "sample_every": 2000})
    with pytest.raises(ValidationError, match="transient samples"):
        RunConfig(**{**HERTZ, "transient": 0.001, "sample_every": 200})


def test_production_starts_at_the_switch_step_whatever_the_rounding():
    # strain / (gamma dt) of a whole number m of steps can come out one ulp above m: with 10^7 steps and more a
    # plain ceiling would then start production one step late
    config = RunConfig(**{**HERTZ, "rate": 1e-5, "transient": 1.0, "strain": 1.0})
    rng = np.random.default_rng(5)
    for m in rng.integers(10**6, 10**9, size=2000):
        dt = float(rng.uniform(0.5, 2.0)) * config.time_step
        assert production_config(config, dt, int(m)).transient_steps == m


def test_overlap_runs_keep_their_inputs_in_the_results_table(hertz_pair):
    # the summary's dt and sample_every are the production's; the point's identity must remain its inputs'
    _, overlap = hertz_pair
    assert summary_identity(overlap.summary) == RunConfig(**HERTZ).identity()
    assert overlap.summary["inputs"]["dt"] == overlap.summary["transient_dt"] != overlap.summary["dt"]


def test_extensions_and_a_capped_dilute_run_under_the_rule():
    extended = simulate_state_point(RunConfig(**HERTZ, target_error=1e-4, max_strain=0.6), progress=False).summary
    assert extended["extensions"] >= 1 and extended["production_strain"] == pytest.approx(0.6, rel=1e-4)
    assert extended["steps"] == (RunConfig(**HERTZ).transient_steps + extended["production_steps"])
    # a dilute gas: binary collisions of overlap ~1e-4 d, a step more than twice the reference one
    dilute = simulate_state_point(RunConfig(**{**HERTZ, "phi": 0.05, "n": 100}), progress=False).summary
    assert 2.0 * dilute["transient_dt"] < dilute["dt"] <= OVERLAP_RULE_MAX_GROWTH * dilute["transient_dt"]
    assert dilute["production_strain"] == pytest.approx(HERTZ["strain"], rel=1e-4)
    assert 0.0 <= dilute["dt_overlap_exceeded_fraction"] <= 0.05


def test_overdamped_dynamics_takes_the_relaxation_time_at_the_measured_overlap():
    # Hertz disks just below their phi_J: the step drag / k_eff grows as delta**-1/2 from the reference overlap
    base = dict(model="hertz", dynamics="overdamped", dim=2, n=128, phi=0.83, rate=1e-2, transient=0.1, strain=0.2,
                seed=2)
    reference = simulate_state_point(RunConfig(**base), progress=False).summary
    overlap = simulate_state_point(RunConfig(**base, dt_rule="overlap"), progress=False).summary
    expected = reference["dt"] * (REFERENCE_OVERLAP / overlap["dt_overlap_set"]) ** 0.5
    assert abs(overlap["dt"] / expected - 1.0) <= 0.5 / overlap["transient_steps"]
    assert overlap["dt"] > reference["dt"] and overlap["steps"] < reference["steps"]
    for name in ("shear_stress", "pressure_zz"):
        combined = math.hypot(overlap[f"{name}_err"], reference[f"{name}_err"])
        assert abs(overlap[name] - reference[name]) < 4.0 * combined, name


def test_results_and_checkpoints_of_an_earlier_form_of_the_rule_are_stale(tmp_path, hertz_pair):
    """A change of the rule touches some points only: those whose recorded step today's rule, given their recorded
    overlap, would not set are stale (left out of the tables, rerun by --recompute-stale); the others stay done."""
    import json

    import h5py

    from jamrheo import io
    from jamrheo.campaign.store import job_state, read_checkpoint_header, summary_rule_changed
    from jamrheo.campaign.sweep import _checkpoint_is_stale
    from jamrheo.run import CheckpointError
    from jamrheo.time_step import OverlapTimeStep, rule_changed, step_for_observed_overlap

    reference, overlap = hertz_pair
    assert not summary_rule_changed(overlap.summary) and not summary_rule_changed(reference.summary)
    done, stale = tmp_path / "done", tmp_path / "stale"
    done.mkdir()
    io.write_json(done / "summary.json", overlap.summary)
    assert job_state(done) == ("done", "")
    # the same point as a rule that set twice the step would have left it
    stale.mkdir()
    io.write_json(stale / "summary.json", {**overlap.summary, "dt": 2.0 * overlap.summary["dt"]})
    state, detail = job_state(stale)
    assert state == "stale" and "earlier form of the overlap time-step rule" in detail
    # the change of this version: a linear gas (no contact sampled) got the 4x cap, now the default step
    gas = RunConfig(**{**HERTZ, "model": "linear", "phi": 0.05})
    assert rule_changed(gas, OverlapTimeStep(0.0, 0.0, OVERLAP_RULE_MAX_GROWTH * gas.time_step, True))
    assert not rule_changed(gas, step_for_observed_overlap(gas, 0.0))
    # a checkpoint past the switch, its step set by the earlier rule: refused, and discarded by --recompute-stale
    config = RunConfig(**HERTZ)
    checkpoint = tmp_path / "job" / "checkpoint.h5"
    checkpoint.parent.mkdir()
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    assert load_checkpoint(checkpoint, config).switch_step is not None
    assert not read_checkpoint_header(checkpoint).rule_changed
    assert " (in production's step numbering): strain " in job_state(checkpoint.parent)[1]
    # counted in the production step after the switch, the header's strain is the run's own
    progress = read_checkpoint_header(checkpoint).progress
    assert progress is not None
    assert progress.strain == pytest.approx(load_checkpoint(checkpoint, config).simulation.strain, rel=1e-9)
    assert progress.production == pytest.approx(config.strain, rel=1e-3)
    with h5py.File(checkpoint, "a") as handle:
        taken = json.loads(handle.attrs["overlap_step"])
        handle.attrs["overlap_step"] = json.dumps({**taken, "dt": 2.0 * taken["dt"]})
    assert read_checkpoint_header(checkpoint).rule_changed and _checkpoint_is_stale(checkpoint.parent)
    assert "--recompute-stale discards it" in job_state(checkpoint.parent)[1]
    with pytest.raises(CheckpointError, match="earlier form of the overlap time-step rule"):
        load_checkpoint(checkpoint, config)


def test_records_of_how_the_transient_was_computed_are_renumbered_at_the_switch(tmp_path, monkeypatch):
    """A run stopped in its transient and resumed with another storage order: the record opened there is moved to
    the production's step count with the samples."""
    config = RunConfig(**HERTZ)
    checkpoint = tmp_path / "checkpoint.h5"
    killed_at_the_switch(config, checkpoint, monkeypatch)
    saved_step = load_checkpoint(checkpoint, config).simulation.step
    resumed = simulate_state_point(config.model_copy(update={"sort_every": 50}), progress=False,
                                   checkpoint=checkpoint, checkpoint_seconds=1e9).summary
    ratio = resumed["transient_steps"] / config.transient_steps
    assert ratio != 1.0
    assert resumed["computed_as"] == [{"from_step": 0, "threads": 1, "sort_every": 0},
                                      {"from_step": round(saved_step * ratio), "threads": 1, "sort_every": 50}]
