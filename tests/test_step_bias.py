"""The step error measured on branches of one state (``jamrheo.step_bias``): first order for overdamped Euler,
the branch point is the run's own state, resumable, and bad input refused in one line."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from jamrheo import RunConfig, simulate_state_point
from jamrheo import run as run_module
from jamrheo import step_bias as step_bias_module
from jamrheo.cli import main
from jamrheo.run import available_cores
from jamrheo.step_bias import StepBiasError, branch_time_steps, write_step_bias

# a dense overdamped linear packing, every particle in contact: N = 100, 10,010 transient steps at the default
# dt = 5e-4 (not a whole number of sampling intervals: the branch point moves on to 10,040), branches of 400
# configured steps sampled every 40
DENSE = {"dynamics": "overdamped", "model": "linear", "n": 100, "phi": 0.70, "rate": 1e-2, "transient": 0.05005,
         "strain": 0.2, "seed": 3}
SPAN, EVERY = 0.002, 40


@pytest.fixture(scope="module")
def branches(tmp_path_factory):
    out = tmp_path_factory.mktemp("step-bias")
    config = RunConfig(**DENSE)
    return config, out, branch_time_steps(config, [0.25, 0.5, 1.0, 2.0], SPAN, out, EVERY, progress=False)


def test_the_deviations_from_the_finest_branch_are_first_order_in_the_step(branches):
    """Euler's error at a fixed time is C dt + O(dt^2), so a branch at f dt deviates from the finest (f0 dt) by
    C (f - f0) dt: early deviations in the ratio (f - f0) / (f' - f0). The O(dt) relative correction is of the
    order of dt / (drag / k_eff) / 2 = 1/40 at this step, so 15% bounds it with room."""
    _, _, result = branches
    rows = {row["factor"]: row for row in result.rows()}
    assert result.coherent_samples == result.strain.size  # no branch separates within the span
    assert result.early_samples == 1  # 5% of 10 samples, rounded, at least one
    for name in ("shear_stress", "pressure_zz"):
        for column in (f"{name}_early", f"{name}_max"):
            unit = rows[1.0][column]
            assert unit > 1e-10  # far above the rounding of the positions
            np.testing.assert_allclose(rows[2.0][column] / unit, (2.0 - 0.25) / (1.0 - 0.25), rtol=0.15)
            np.testing.assert_allclose(rows[0.5][column] / unit, (0.5 - 0.25) / (1.0 - 0.25), rtol=0.15)


def _synthetic(deviations: dict[float, list[float]]):
    """A StepBias whose branches' S and P_zz deviate from the finest (S = P_zz = T = 1) by the given relative
    amounts at samples 1..n (strain 0.001 apart)."""
    from jamrheo.step_bias import StepBias, StepBranch

    n = len(next(iter(deviations.values())))
    strain = 0.001 * np.arange(1, n + 1)

    def branch(factor, deviation):
        values = 1.0 + np.asarray(deviation, float)
        return StepBranch(factor, factor, n, 0.0, {"time": strain, "strain": strain, "shear_stress": values,
                                                    "pressure_zz": values, "temperature": values,
                                                    "max_overlap": np.zeros(n)})

    return StepBias(RunConfig(**DENSE), 0.0, 0.001 * n, 1,
                    (branch(0.5, np.zeros(n)), *(branch(f, d) for f, d in deviations.items())))


def test_the_coherent_stretch_ends_at_the_first_separation_of_any_branch():
    """Branch 1 separates at its 25th sample (|dev| > 1%), branch 2 at its 21st: the coherent stretch is the first
    20 samples, its early part the first 1 (5% of 20); branch 1's max there is its 20th deviation."""
    ramp = list(np.linspace(0.0, 0.009, 24))
    result = _synthetic({1.0: ramp + [0.5] * 16, 2.0: ramp[:20] + [0.03] * 20})
    rows = {row["factor"]: row for row in result.rows()}
    assert result.coherent_samples == 20 and result.early_samples == 1
    assert result.coherent_strain == pytest.approx(0.020)
    assert rows[1.0]["separation_strain"] == pytest.approx(0.025)
    assert rows[2.0]["separation_strain"] == pytest.approx(0.021)
    assert math.isnan(rows[0.5]["separation_strain"])
    assert rows[1.0]["shear_stress_max"] == pytest.approx(ramp[19])
    assert rows[1.0]["shear_stress_early"] == pytest.approx(0.0, abs=1e-15)


def test_a_separation_at_the_first_sample_leaves_no_stretch_and_says_so():
    result = _synthetic({1.0: [0.05] * 10})
    row = result.rows()[1]
    assert result.coherent_samples == 0 and result.coherent_strain == 0.0
    assert row["separation_strain"] == pytest.approx(0.001)
    assert math.isnan(row["shear_stress_early"]) and math.isnan(row["shear_stress_max"])


def test_every_branch_samples_the_same_instants_from_the_branch_point(branches):
    """The branch point is moved on to a whole number of sampling intervals (10,040 steps), so that a branch at
    f dt, sampling every 40 / f of its steps, samples at the same times as every other."""
    config, _, result = branches
    assert result.start_strain == pytest.approx(10_040 * config.time_step * DENSE["rate"], rel=1e-12)
    interval = EVERY * config.time_step
    expected = 10_040 * config.time_step + interval * np.arange(1, SPAN / (DENSE["rate"] * interval) + 0.5)
    for branch in result.branches:
        np.testing.assert_allclose(branch.series["time"], expected, rtol=1e-12)
        assert branch.steps == round(SPAN / (DENSE["rate"] * branch.dt))


def test_the_unit_branch_continues_the_run_of_the_same_point(branches):
    """The branch point is the end of the point's own transient: at factor 1 the branch is the run's production
    (to the rounding of the renumbered step, dt' = strain / (rate steps))."""
    config, _, result = branches
    run = simulate_state_point(config.model_copy(update={"sample_every": EVERY}), progress=False)
    unit = next(branch for branch in result.branches if branch.factor == 1.0)
    after = run.timeseries["strain"] > result.start_strain * (1 + 1e-9)
    count = unit.series["shear_stress"].size
    np.testing.assert_allclose(run.timeseries["time"][after][:count], unit.series["time"], rtol=1e-12)
    np.testing.assert_allclose(unit.series["shear_stress"], run.timeseries["shear_stress"][after][:count],
                               rtol=1e-9)


def test_a_rerun_reads_the_finished_branches_and_runs_only_new_factors(branches, monkeypatch):
    config, out, result = branches
    advanced = []
    original = step_bias_module._advance_branch

    def counting(simulation, config, factor, *rest):
        advanced.append(factor)
        return original(simulation, config, factor, *rest)

    monkeypatch.setattr(step_bias_module, "_advance_branch", counting)
    again = branch_time_steps(config, [0.25, 0.5, 1.0, 1.25, 2.0], SPAN, out, EVERY, progress=False)
    assert advanced == [1.25]
    assert [row for row in again.rows() if row["factor"] != 1.25] == result.rows()


class Interrupted(Exception):
    """Stands for the end of a sitting (a killed process) in the middle of the transient."""


def test_an_interrupted_transient_continues_from_its_save_to_the_same_branch_point(branches, tmp_path, monkeypatch):
    """The transient is saved while it runs; a second call continues it from the save, and on one thread the
    branch point and the branches are bit for bit those of an uninterrupted call."""
    config, _, uninterrupted = branches
    out = tmp_path / "out"
    saved_steps = []
    # the transient's saves go through run.CheckpointClock, which looks save_checkpoint up in jamrheo.run
    original = run_module.save_checkpoint

    def saving_then_killed(path, config, state):
        original(path, config, state)
        if path.name == step_bias_module.TRANSIENT_FILE:
            saved_steps.append(state.simulation.step)
            if len(saved_steps) == 3:
                raise Interrupted

    with monkeypatch.context() as patch:
        patch.setattr(run_module, "save_checkpoint", saving_then_killed)
        with pytest.raises(Interrupted):
            branch_time_steps(config, [0.5, 1.0], SPAN, out, EVERY, progress=False, checkpoint_seconds=1e-9)
    assert (out / "transient.h5").exists() and not (out / "start.h5").exists()
    assert 0 < saved_steps[-1] < config.transient_steps
    damaged = tmp_path / "damaged"
    shutil.copytree(out, damaged)
    (damaged / "transient.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    with pytest.raises(StepBiasError, match=r"^out: its transient.h5 cannot be resumed .*delete it"):
        branch_time_steps(config, [0.5, 1.0], SPAN, damaged, EVERY, progress=False)

    started = []
    original_start = step_bias_module.start_state
    monkeypatch.setattr(step_bias_module, "start_state", lambda *a: started.append(1) or original_start(*a))
    resumed = branch_time_steps(config, [0.5, 1.0], SPAN, out, EVERY, progress=False)
    assert not started  # continued from the save, not from the start
    assert not (out / "transient.h5").exists() and (out / "start.h5").exists()
    assert resumed.start_strain == uninterrupted.start_strain
    for factor in (0.5, 1.0):
        mine = next(branch for branch in resumed.branches if branch.factor == factor)
        theirs = next(branch for branch in uninterrupted.branches if branch.factor == factor)
        for name in ("shear_stress", "pressure_zz", "temperature"):
            np.testing.assert_array_equal(mine.series[name], theirs.series[name])


def test_a_transient_save_without_its_inputs_is_refused(tmp_path):
    config = RunConfig(**DENSE)
    out = tmp_path / "out"
    out.mkdir()
    (out / "step_bias_inputs.json").write_text("{}")
    with pytest.raises(StepBiasError, match="holds a step-bias check of other inputs"):
        branch_time_steps(config, [0.5, 1.0], SPAN, out, EVERY, progress=False)
    (out / "step_bias_inputs.json").unlink()
    (out / "transient.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    with pytest.raises(StepBiasError, match="holds step-bias files of no recorded inputs"):
        branch_time_steps(config, [0.5, 1.0], SPAN, out, EVERY, progress=False)
    with pytest.raises(StepBiasError, match="checkpoint_seconds: must be a wall time > 0"):
        branch_time_steps(config, [0.5, 1.0], SPAN, tmp_path / "other", EVERY, progress=False, checkpoint_seconds=0)


def test_the_files_hold_the_table_and_the_figure(branches, tmp_path):
    _, _, result = branches
    csv_path, json_path, figure_path = write_step_bias(result, tmp_path)
    written = json.loads(json_path.read_text())
    assert [row["factor"] for row in written["branches"]] == [0.25, 0.5, 1.0, 2.0]
    assert written["coherent_strain"] == pytest.approx(SPAN)
    assert csv_path.read_text().splitlines()[0].startswith("factor,dt,steps")
    assert figure_path.stat().st_size > 1000


@pytest.mark.parametrize(("factors", "span", "message"), [
    ([1.0], SPAN, "factors: give at least two"),
    ([1.0, -0.5], SPAN, "factors: each must be a number > 0"),
    ([1.0, 0.3], SPAN, "factors: 0.3 does not divide"),
    ([1.0, 1.0000000001], SPAN, "factors: must differ"),
    ([1.0, 0.5], 0.0, "branch_strain: must be a strain > 0"),
    ([1.0, 0.5], 0.001, "branch_strain: gives 5 samples per branch"),
])
def test_bad_input_is_refused_before_anything_is_written(factors, span, message, tmp_path):
    with pytest.raises(StepBiasError, match=message):
        branch_time_steps(RunConfig(**DENSE), factors, span, tmp_path / "out", EVERY, progress=False)
    assert not (tmp_path / "out").exists()


def test_other_inputs_and_runs_that_cannot_be_branched_are_refused(branches, tmp_path):
    config, out, _ = branches
    with pytest.raises(StepBiasError, match=r"out: .* holds a step-bias check of other inputs"):
        branch_time_steps(config.model_copy(update={"seed": 4}), [0.5, 1.0], SPAN, out, EVERY, progress=False)
    with pytest.raises(StepBiasError, match=r"out: .* holds a step-bias check of other inputs"):
        branch_time_steps(config, [0.5, 1.0], 2 * SPAN, out, EVERY, progress=False)
    with pytest.raises(StepBiasError, match="dt_rule: the branches set their own steps"):
        branch_time_steps(config.model_copy(update={"dt_rule": "overlap"}), [0.5, 1.0], SPAN, tmp_path, EVERY,
                          progress=False)
    with pytest.raises(StepBiasError, match="transient: the branch point is the end of the transient"):
        branch_time_steps(config.model_copy(update={"transient": 0.0}), [0.5, 1.0], SPAN, tmp_path, EVERY,
                          progress=False)
    with pytest.raises(StepBiasError, match=r"start_from: .* is not a file"):
        branch_time_steps(config, [0.5, 1.0], SPAN, tmp_path / "a", EVERY, start_from=tmp_path / "none.h5",
                          progress=False)
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "branch-1.h5").write_bytes(b"")
    with pytest.raises(StepBiasError, match=r"out: .* holds step-bias files of no recorded inputs"):
        branch_time_steps(config, [0.5, 1.0], SPAN, stray, EVERY, progress=False)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["stray"]


def test_a_run_checkpoint_is_branched_where_that_run_is(tmp_path, monkeypatch):
    """``start_from``: the checkpoint a run of the same point left mid-transient (here one written by hand at step
    4,990, not a whole number of sampling intervals) is moved on to the next whole sampling interval (5,000) and
    branched there, saving no transient of its own on the way."""
    from jamrheo.run import save_checkpoint, start_state

    assert 4_990 % EVERY != 0 and 5_000 % EVERY == 0
    config = RunConfig(**DENSE)
    state = start_state(config)
    state.simulation.advance(4_990)
    save_checkpoint(tmp_path / "checkpoint.h5", config, state)
    saved: list[Path] = []

    def record_save(path, *args, **kwargs):
        saved.append(Path(path))
        return save_checkpoint(path, *args, **kwargs)

    monkeypatch.setattr(run_module, "save_checkpoint", record_save)
    # a save due after every chunk of the move to step 5,000: a branch from a run's own checkpoint has no transient
    # of its own to save (the transient file is deleted at the end either way, so the saves are what is checked)
    result = branch_time_steps(config, [0.5, 1.0], SPAN, tmp_path / "out", EVERY,
                               start_from=tmp_path / "checkpoint.h5", progress=False, checkpoint_seconds=1e-9)
    assert step_bias_module.TRANSIENT_FILE not in [path.name for path in saved]
    assert result.start_strain == pytest.approx(5_000 * config.time_step * DENSE["rate"], rel=1e-12)
    with pytest.raises(StepBiasError, match="start_from: not a checkpoint of this state point"):
        branch_time_steps(config.model_copy(update={"seed": 9}), [0.5, 1.0], SPAN, tmp_path / "other", EVERY,
                          start_from=tmp_path / "checkpoint.h5", progress=False)


@pytest.mark.skipif(available_cores() < 2, reason="needs 2 cores that numba may use")
def test_a_resume_computes_new_branches_as_the_branch_point_was_computed(tmp_path, monkeypatch):
    """Branches on K threads and on 1 differ in their rounding: a branch added later runs on the thread count and
    storage order the folder records, whatever the machine would choose now; a resume that cannot, or a finished
    branch computed otherwise, is refused before any branch is computed."""
    import h5py

    out = tmp_path / "out"
    threaded = RunConfig(**DENSE, threads=2)
    branch_time_steps(threaded, [0.5, 1.0], SPAN, out, EVERY, progress=False)
    recorded = json.loads((out / "step_bias_inputs.json").read_text())["computed_as"]
    assert recorded == {"threads": 2, "sort_every": 0}  # the storage order is off below 4000 particles
    # left out, the thread count below 2000 particles would be 1
    branch_time_steps(RunConfig(**DENSE), [0.5, 1.0, 2.0], SPAN, out, EVERY, progress=False)
    with h5py.File(out / "branch-2.h5", "r") as handle:
        assert (int(handle.attrs["threads"]), int(handle.attrs["sort_every"])) == (2, 0)

    def refused(config, message, factors=(0.25, 0.5, 1.0)):
        with pytest.raises(StepBiasError, match=message):
            branch_time_steps(config, list(factors), SPAN, out, EVERY, progress=False)
        assert not (out / "branch-0.25.h5").exists()

    refused(RunConfig(**DENSE, threads=1),
            r"^threads: the check in .* computes its branches on 2 thread\(s\) with sort_every 0 .* give threads 2")
    refused(RunConfig(**DENSE, sort_every=100), r"^sort_every: .* give sort_every 0")
    with monkeypatch.context() as patch:
        patch.setattr(step_bias_module, "available_cores", lambda: 1)
        refused(RunConfig(**DENSE), r"^threads: .* and this process may use 1 .* resume where 2 are")
    # a folder from before the way was recorded: its finished branches' thread count is kept, and a new branch is
    # stored with the storage order the configuration gives
    inputs = out / "step_bias_inputs.json"
    inputs.write_text(json.dumps({key: value for key, value in json.loads(inputs.read_text()).items()
                                  if key != "computed_as"}))
    for path in out.glob("branch-*.h5"):
        with h5py.File(path, "r+") as handle:
            del handle.attrs["sort_every"]
    refused(RunConfig(**DENSE, threads=1), r"^threads: .* on 2 thread\(s\) with sort_every 0")
    branch_time_steps(RunConfig(**DENSE), [0.5, 1.0, 2.0, 4.0], SPAN, out, EVERY, progress=False)
    with h5py.File(out / "branch-4.h5", "r") as handle:
        assert (int(handle.attrs["threads"]), int(handle.attrs["sort_every"])) == (2, 0)
    # a finished branch computed another way (left by a resume before the way was kept) is refused, not mixed in
    with h5py.File(out / "branch-1.h5", "r+") as handle:
        handle.attrs["threads"] = 1
    refused(threaded, r"^threads: .*branch-1.h5 ran on 1 thread\(s\), the check in its folder on 2 thread\(s\)")


def test_the_command_prints_the_table_and_refuses_bad_factors_in_one_line(tmp_path, capsys):
    arguments = ["step-bias", "--dynamics", "overdamped", "--model", "linear", "--n", "100", "--phi", "0.7",
                 "--rate", "1e-2", "--transient", "0.01", "--strain", "0.2", "--sample-every", "40",
                 "--branch-strain", "0.002", "--quiet", "--out", str(tmp_path / "cli")]
    assert main([*arguments, "--factors", "1/2,1"]) == 0
    printed = capsys.readouterr().out
    assert "branched at strain 0.01" in printed and "step_bias.csv" in printed
    assert main([*arguments, "--factors", "half,1"]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0
    assert main([*arguments, "--factors", "0.3,1"]) == 2
    message = capsys.readouterr().err
    assert message.startswith("jamrheo: error: --factors: 0.3 does not divide") and "--branch-sample-every" in message
    assert main([*arguments, "--factors", "0.5,1", "--branch-strain", "0.0004"]) == 2
    assert capsys.readouterr().err.startswith("jamrheo: error: --branch-strain: gives 2 samples")
    assert main([*arguments, "--factors", "0.5,1", "--checkpoint-seconds", "0"]) == 2
    assert capsys.readouterr().err.startswith("jamrheo: error: --checkpoint-seconds: must be a wall time > 0")
    # a branch that blows up is a failed run (exit 1), not a damaged file
    blown = [*arguments[:-1], str(tmp_path / "blown")]
    assert main([*blown, "--factors", "1,40"]) == 1
    message = capsys.readouterr().err
    assert message.startswith("jamrheo: run failed:") and "unreadable" not in message
    # a damaged branch file is named, with what to do
    (tmp_path / "cli" / "branch-1.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    assert main([*arguments, "--factors", "1/2,1"]) == 2
    message = capsys.readouterr().err
    assert message.startswith(f"jamrheo: error: --out: {tmp_path / 'cli' / 'branch-1.h5'} is unreadable")
    assert "delete it to compute that branch again" in message and message.count("\n") == 1
