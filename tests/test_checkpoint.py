"""A run resumed from its checkpoint ends exactly where an uninterrupted run ends."""

import pytest

from jamrheo import RunConfig, simulate_state_point
from jamrheo.engine import max_threads
from jamrheo.run import TIMING_FIELDS, CheckpointClock, load_checkpoint, start_state

CONFIG = RunConfig(n=60, phi=0.62, rate=2e-2, strain=0.6, transient=0.1, snapshots=2, seed=3)


def physics(summary):
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def test_resume_from_checkpoint_is_bit_for_bit(tmp_path):
    checkpoint = tmp_path / "checkpoint.h5"
    reference = simulate_state_point(CONFIG, progress=False)
    # checkpoint after every chunk; the file left behind is the state one chunk before the end
    simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    saved_step = load_checkpoint(checkpoint, CONFIG).simulation.step
    assert 0 < saved_step < reference.summary["steps"]
    saved = load_checkpoint(checkpoint, CONFIG)
    resumed = simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert physics(resumed.summary) == physics(reference.summary)
    # the wall time of a resumed run counts its earlier sitting too (engine time is part of wall time)
    assert saved.earlier_wall_seconds >= saved.engine_seconds > 0.0
    assert resumed.summary["wall_seconds"] >= saved.earlier_wall_seconds + (
        resumed.summary["engine_seconds"] - saved.engine_seconds)
    assert len(resumed.frames) == len(reference.frames) == 2
    for mine, theirs in zip(resumed.frames, reference.frames, strict=True):
        assert (mine["positions"] == theirs["positions"]).all() and mine["step"] == theirs["step"]


def test_the_checkpoint_clock_is_due_after_its_interval_and_restarts_on_a_save(tmp_path):
    """The save rule simulate_state_point and step_bias share: never due without a file, due once its interval has
    passed since its start or its last save, and the file it writes resumes."""
    never = CheckpointClock(None, 0.0)
    assert not never.due()
    with pytest.raises(ValueError, match=r"^path: "):
        never.save(CONFIG, start_state(CONFIG))
    hourly = CheckpointClock(tmp_path / "hourly.h5", 3600.0)
    assert not hourly.due()
    hourly.last -= 3600.0
    assert hourly.due()
    state = start_state(CONFIG)
    hourly.save(CONFIG, state)
    assert not hourly.due()
    assert load_checkpoint(tmp_path / "hourly.h5", CONFIG).simulation.step == state.simulation.step == 0


def test_checkpoint_of_other_parameters_is_refused(tmp_path):
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    other = CONFIG.model_copy(update={"rate": 3e-2})
    with pytest.raises(ValueError, match="other parameters"):
        simulate_state_point(other, progress=False, checkpoint=checkpoint)


@pytest.mark.skipif(max_threads() < 2, reason="numba allows one thread here")
def test_a_resumed_run_records_how_each_stretch_of_steps_was_computed(tmp_path):
    """Threads and storage order are outside a point's identity, so a checkpoint resumes on another thread count;
    the summary then says from which step the trajectory ran on which (a bit-for-bit rerun needs it)."""
    import h5py

    checkpoint = tmp_path / "checkpoint.h5"
    reference = simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    assert reference.summary["computed_as"] == [{"from_step": 0, "threads": 1, "sort_every": 0}]
    saved_step = load_checkpoint(checkpoint, CONFIG).simulation.step
    two_threads = CONFIG.model_copy(update={"threads": 2})
    resumed = simulate_state_point(two_threads, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert resumed.summary["computed_as"] == [{"from_step": 0, "threads": 1, "sort_every": 0},
                                              {"from_step": saved_step, "threads": 2, "sort_every": 0}]
    # a checkpoint of the code before the record: its steps are marked unknown, not claimed for this sitting's count
    simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    with h5py.File(checkpoint, "a") as handle:
        del handle.attrs["computed_as"]
    older = simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert older.summary["computed_as"] == [{"from_step": 0, "threads": None, "sort_every": None},
                                            {"from_step": saved_step, "threads": 1, "sort_every": 0}]
