"""The engine's storage order of the particles (kernels.particle_order, ShearSimulation.sort_every): a Z-curve
through cells that changes only where the particles sit in memory. Public arrays stay in the particles' own order,
the trajectory is the unsorted one up to the order of the force sums, the steps per call do not matter, and a
checkpoint continues bit for bit."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from jamrheo import ContactModel, ShearSimulation, bidisperse_system, relax_overlaps
from jamrheo.engine import SORT_CELL, SORT_EVERY_STEPS, SORT_MIN_PARTICLES, default_sort_every, max_threads
from jamrheo.kernels.particle_order import morton_order


def _interleaved_key(cell: tuple[int, int, int]) -> int:
    """The Z-curve key of a cell, written independently of the kernel: bit b of axis a goes to bit 3 b + a."""
    key = 0
    for bit in range(21):
        for axis, value in enumerate(cell):
            key |= ((value >> bit) & 1) << (3 * bit + axis)
    return key


def test_morton_order_sorts_along_the_z_curve_and_is_stable() -> None:
    rng = np.random.default_rng(3)
    box = np.array([9.0, 10.0, 11.0])
    positions = (rng.random((500, 3)) - 0.5) * box
    order = morton_order(positions, box, 1.2)
    assert sorted(order.tolist()) == list(range(500))  # a permutation
    cells = [tuple(int(c) for c in np.clip(np.floor((p / box + 0.5) * (box // 1.2)), 0, box // 1.2 - 1))
             for p in positions[order]]
    keys = [_interleaved_key(cell) for cell in cells]
    assert keys == sorted(keys)
    for k in range(len(order) - 1):  # within a cell: the original order
        if keys[k] == keys[k + 1]:
            assert order[k] < order[k + 1]
    assert len(set(keys)) < len(keys)  # some cells hold several particles: the stability is tested
    # already ordered: the identity, so ordering twice at the same state changes nothing
    assert np.array_equal(morton_order(positions[order], box, 1.2), np.arange(500))


def test_morton_order_clips_outside_the_box_and_handles_disks() -> None:
    box = np.array([1.0, 6.0, 6.0])
    # y below the box: the first y cell; both last particles clip to the last cell (y, z), kept in their order
    positions = np.array([[0.0, -10.0, 0.0], [0.0, 2.9, 2.9], [0.0, 0.0, 0.0], [0.0, 10.0, 10.0]])
    assert morton_order(positions, box, 1.2).tolist() == [0, 2, 1, 3]


def _sheared(n: int = 400, sort_every: int = 0, dimension: int = 3, threads: int = 1) -> ShearSimulation:
    model = ContactModel.preset("linear")
    system = bidisperse_system(n, 0.66 if dimension == 3 else 0.85, 5, dimension=dimension)
    relax_overlaps(system, model, 0.002, 0.1)
    simulation = ShearSimulation(system, model, 1e-2, 0.002, 0.1, sort_every=0)
    simulation.advance(300)  # a sheared state, in the placement's order
    twin = copy.deepcopy(simulation)
    twin.sort_every, twin.threads = sort_every, threads
    return twin


@pytest.mark.parametrize("dimension", [3, 2])
def test_sorted_storage_follows_the_unsorted_trajectory_in_the_particles_order(dimension: int) -> None:
    plain, sorted_ = _sheared(dimension=dimension), _sheared(sort_every=150, dimension=dimension)
    samples_plain = plain.advance(450, sample_every=30)
    samples_sorted = sorted_.advance(450, sample_every=30)
    assert sorted_._order is not None and not np.array_equal(sorted_._order, np.arange(plain.system.n))
    # the same sums in another order: 450 steps later still equal far below any physical difference; a mixed-up
    # array (a mass or diameter of another particle, a list in the wrong labels) shows at the 1e-2 level at once
    np.testing.assert_allclose(sorted_.system.positions, plain.system.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sorted_.velocities, plain.velocities, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sorted_.forces, plain.forces, rtol=0, atol=1e-7 * np.abs(plain.forces).max())
    np.testing.assert_allclose(samples_sorted, samples_plain, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(sorted_.force_on_current_state(), plain.force_on_current_state(), rtol=0,
                               atol=1e-7 * np.abs(plain.forces).max())
    observed, expected = sorted_.observables(), plain.observables()
    for key, value in expected.items():
        assert observed[key] == pytest.approx(value, rel=1e-7, abs=1e-12), key
    assert sorted_.n_rebuilds > plain.n_rebuilds  # each re-ordering rebuilds the list


def test_each_reordering_stores_the_particles_along_the_curve_of_their_current_positions() -> None:
    """Locality, which the trajectory tests cannot see (any permutation gives the same physics)."""
    simulation = _sheared(sort_every=0)
    box = simulation.system.box
    orders = []
    for _ in range(2):
        simulation._reorder()
        orders.append(simulation._order.copy())
        stored = simulation._stored(simulation.system.positions)
        assert np.array_equal(morton_order(stored, box, SORT_CELL), np.arange(simulation.system.n))
        simulation.advance(400)  # the particles move on: the next re-ordering composes a new permutation
    assert not np.array_equal(orders[0], orders[1])


def test_overdamped_dynamics_on_sorted_storage_follows_the_unsorted_trajectory() -> None:
    model = ContactModel.preset("linear", damping=0.0)
    system = bidisperse_system(400, 0.66, 6)
    relax_overlaps(system, model, 0.002, 0.1)
    base = ShearSimulation(system, model, 1e-2, 0.002, 0.1, dynamics="overdamped", sort_every=0)
    base.advance(200)
    plain, sorted_ = copy.deepcopy(base), copy.deepcopy(base)
    sorted_.sort_every = 100
    samples_plain, samples_sorted = plain.advance(300, sample_every=20), sorted_.advance(300, sample_every=20)
    assert sorted_._order is not None
    np.testing.assert_allclose(sorted_.system.positions, plain.system.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(samples_sorted, samples_plain, rtol=1e-7, atol=1e-12)


def test_the_steps_per_call_do_not_change_a_sorted_trajectory() -> None:
    whole, pieces = _sheared(sort_every=100), _sheared(sort_every=100)
    samples_whole = whole.advance(500, sample_every=25)
    # calls that end on a multiple of sort_every, in between, and of zero steps
    samples_pieces = np.concatenate([pieces.advance(steps, sample_every=25) for steps in (100, 0, 37, 163, 200)])
    assert np.array_equal(whole.system.positions, pieces.system.positions)
    assert np.array_equal(whole.velocities, pieces.velocities)
    assert np.array_equal(samples_whole, samples_pieces)
    assert whole.n_rebuilds == pieces.n_rebuilds


def test_a_checkpoint_of_a_sorted_simulation_continues_bit_for_bit() -> None:
    original = _sheared(sort_every=120)
    original.advance(250)
    arrays, scalars = original.checkpoint_state()
    assert "particle_order" in arrays
    np.testing.assert_array_equal(arrays["positions"], original.system.positions)  # the particles' order
    resumed = _sheared(sort_every=120)  # a fresh simulation of the same run, then its saved state
    resumed.restore_state(arrays, scalars)
    continued = original.advance(300, sample_every=20)
    assert np.array_equal(resumed.advance(300, sample_every=20), continued)
    assert np.array_equal(resumed.system.positions, original.system.positions)
    # a state saved in the particles' own order (no particle_order) restores to that order
    unsorted = _sheared()
    arrays, scalars = unsorted.checkpoint_state()
    assert "particle_order" not in arrays
    original.restore_state(arrays, scalars)
    assert original._order is None


@pytest.mark.skipif(max_threads() < 2, reason="numba may run only one thread here")
def test_two_threads_on_sorted_storage_follow_one_thread() -> None:
    one, two = _sheared(sort_every=150), _sheared(sort_every=150, threads=2)
    samples_one, samples_two = one.advance(400, sample_every=20), two.advance(400, sample_every=20)
    np.testing.assert_allclose(two.system.positions, one.system.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(samples_two, samples_one, rtol=1e-7, atol=1e-12)


def test_sort_every_default_and_bad_values() -> None:
    assert default_sort_every(SORT_MIN_PARTICLES - 1) == 0
    assert default_sort_every(SORT_MIN_PARTICLES) == SORT_EVERY_STEPS
    large = bidisperse_system(SORT_MIN_PARTICLES, 0.5, 1)
    assert ShearSimulation(large, ContactModel.preset("linear"), 1e-3, 0.002, 0.1).sort_every == SORT_EVERY_STEPS
    system = bidisperse_system(200, 0.6, 1)
    model = ContactModel.preset("linear")
    assert ShearSimulation(system, model, 1e-3, 0.002, 0.1).sort_every == 0
    for bad in (-1, 2.5):
        with pytest.raises(ValueError, match="sort_every: must be an integer >= 0"):
            ShearSimulation(system, model, 1e-3, 0.002, 0.1, sort_every=bad)  # type: ignore[arg-type]


def test_a_damaged_saved_state_is_refused_before_anything_changes() -> None:
    simulation = _sheared(sort_every=120)
    simulation.advance(150)
    arrays, scalars = simulation.checkpoint_state()
    positions = simulation.system.positions.copy()
    damaged = {**arrays, "neighbour_index": arrays["neighbour_index"].astype(np.int64) + simulation.system.n}
    with pytest.raises(ValueError, match="neighbour list: not a list of 400 particles"):
        simulation.restore_state(damaged, scalars)
    with pytest.raises(ValueError, match="neighbour list"):
        simulation.restore_state({**arrays, "neighbour_start": arrays["neighbour_start"][:-1]}, scalars)
    with pytest.raises(ValueError, match="particle_order: not a permutation of 400"):
        simulation.restore_state({**arrays, "particle_order": np.zeros(400, dtype=np.int64)}, scalars)
    assert np.array_equal(simulation.system.positions, positions)


def test_a_run_with_sorted_storage_resumes_from_its_checkpoint_bit_for_bit(tmp_path, monkeypatch) -> None:
    """The run layer (HDF5 checkpoint format 4 with the storage order), on a system small enough for a test:
    the automatic storage order turned on from N = 1 on, re-ordered every 50 steps."""
    import h5py

    from jamrheo import RunConfig, engine, simulate_state_point
    from jamrheo.run import CHECKPOINT_FORMAT, TIMING_FIELDS

    monkeypatch.setattr(engine, "SORT_MIN_PARTICLES", 1)
    monkeypatch.setattr(engine, "SORT_EVERY_STEPS", 50)
    config = RunConfig(n=60, phi=0.62, rate=2e-2, strain=0.6, transient=0.1, seed=3)
    reference = simulate_state_point(config, progress=False)
    assert reference.summary["sort_every"] == 50
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    with h5py.File(checkpoint, "r") as handle:
        assert int(handle.attrs["format"]) == CHECKPOINT_FORMAT == 4 and "particle_order" in handle["state"]
    resumed = simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    physics = [{key: value for key, value in result.summary.items() if key not in TIMING_FIELDS}
               for result in (resumed, reference)]
    assert physics[0] == physics[1]

    # the same storage order set per point rather than by the automatic rule: the same trajectory
    monkeypatch.undo()
    chosen = simulate_state_point(config.model_copy(update={"sort_every": 50}), progress=False)
    assert chosen.summary["computed_as"] == [{"from_step": 0, "threads": 1, "sort_every": 50}]
    assert {key: value for key, value in chosen.summary.items() if key not in TIMING_FIELDS} == physics[1]


def test_sort_every_is_a_per_point_setting_outside_the_identity(tmp_path, capsys) -> None:
    from jamrheo import RunConfig
    from jamrheo.campaign.spec import CampaignConfig
    from jamrheo.cli import main

    assert RunConfig(sort_every=0).identity() == RunConfig(sort_every=500).identity() == RunConfig().identity()
    campaign = CampaignConfig(models=["linear"], phi=[0.6], rates=[1e-3], n=8000, sort_every=0)
    assert [point.sort_every for point in campaign.state_points()] == [0]
    assert main(["run", "--sort-every", "-1", "--out", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--sort-every" in error and "greater than or equal to 0" in error
    assert not (tmp_path / "run").exists()
