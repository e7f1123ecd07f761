"""The threaded engine (kernels.threaded): same forces as the serial kernel, deterministic for a thread count,
the same trajectory as one thread until round-off grows, the same statistics; and how the thread count is chosen."""

from __future__ import annotations

import copy

import numba
import numpy as np
import pytest

from jamrheo import ContactModel, ShearSimulation, bidisperse_system, relax_overlaps
from jamrheo.config import THREADED_MIN_PARTICLES, RunConfig
from jamrheo.engine import max_threads
from jamrheo.kernels import contacts, neighbours, threaded

needs_two_cores = pytest.mark.skipif(max_threads() < 2, reason="numba may run only one thread here")


def _sheared_state(n: int = 600, phi: float = 0.66, model_name: str = "linear", dimension: int = 3):
    model = ContactModel.preset(model_name)
    system = bidisperse_system(n, phi, 4, dimension=dimension)
    dt = 0.002 if model_name == "linear" else 0.0005
    relax_overlaps(system, model, dt, 0.1)
    simulation = ShearSimulation(system, model, 1e-2, dt, 0.1)
    simulation.advance(500)
    return simulation


@needs_two_cores
@pytest.mark.parametrize("chunks", [1, 2, 3, 7])
@pytest.mark.parametrize("model_name", ["linear", "hertz"])
def test_threaded_pair_kernel_matches_the_serial_one(chunks: int, model_name: str) -> None:
    simulation = _sheared_state(model_name=model_name)
    system, model = simulation.system, simulation.model
    rng = np.random.default_rng(chunks)
    velocities = simulation.velocities + 0.05 * rng.normal(size=system.positions.shape)
    start, index = neighbours.build_cell_list(system.positions, system.diameters, system.box,
                                              simulation.shear_offset, 0.1)[:2]
    arguments = (system.positions, velocities, system.diameters, system.box, simulation.shear_offset, 1e-2,
                 start, index, model.stiffness, model.exponent, model.exponent_code, model.damping, simulation.dt)
    serial_forces, serial_virial = np.zeros_like(system.positions), np.zeros((3, 3))
    serial = contacts.contact_forces(*arguments, serial_forces, serial_virial, True)
    numba.set_num_threads(2)
    chunk_forces = np.empty((chunks, system.n, 3))
    threaded_forces, threaded_virial = np.zeros_like(system.positions), np.zeros((3, 3))
    result = threaded.contact_forces(*arguments, threaded_forces, threaded_virial, True, chunk_forces)
    scale = np.abs(serial_forces).max()
    # the same terms summed in another order: equal to a few ulps of the largest force
    np.testing.assert_allclose(threaded_forces, serial_forces, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(threaded_virial, serial_virial, rtol=1e-12, atol=1e-12 * np.abs(serial_virial).max())
    assert result[2] == serial[2] and result[3] == serial[3]  # contacts counted and largest overlap: exact
    np.testing.assert_allclose(result[:2], serial[:2], rtol=1e-12)
    assert serial[2] > system.n  # a dense sheared state: the test exercises many contacts


def test_balanced_chunks_split_the_pairs_evenly() -> None:
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 12, size=1001)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    for chunks in (1, 2, 3, 8):
        first = threaded.balanced_chunks(start, chunks)
        assert first[0] == 0 and first[-1] == 1001 and np.all(np.diff(first) >= 0)
        pairs = np.diff(start[first])
        assert pairs.sum() == start[-1]
        assert pairs.max() - pairs.min() <= 2 * counts.max()  # a chunk boundary falls between particles


def _copy(simulation: ShearSimulation, threads: int) -> ShearSimulation:
    clone = copy.deepcopy(simulation)
    clone.threads = threads
    return clone


@needs_two_cores
def test_two_threads_are_deterministic_and_follow_one_thread_until_round_off_grows() -> None:
    base = _sheared_state()
    runs = {label: _copy(base, threads) for label, threads in (("one", 1), ("two", 2), ("two again", 2))}
    samples = {label: run.advance(400, sample_every=20) for label, run in runs.items()}
    assert np.array_equal(runs["two"].system.positions, runs["two again"].system.positions)
    assert np.array_equal(samples["two"], samples["two again"])
    # 400 steps after a last-bit difference in the forces the trajectories still agree closely; a wrong force
    # (a missed pair, a chunk summed twice) would show at the first step at the 1e-2 level
    np.testing.assert_allclose(runs["two"].system.positions, runs["one"].system.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(samples["two"], samples["one"], rtol=1e-7, atol=1e-12)
    assert runs["two"].n_rebuilds == runs["one"].n_rebuilds


@needs_two_cores
def test_threaded_overdamped_2d_follows_one_thread() -> None:
    model = ContactModel.preset("linear", damping=0.0)
    system = bidisperse_system(500, 0.85, 2, dimension=2)
    relax_overlaps(system, model, 0.002, 0.1)
    base = ShearSimulation(system, model, 1e-3, 0.002, 0.1, dynamics="overdamped")
    base.advance(200)
    one, two = _copy(base, 1), _copy(base, 2)
    samples_one, samples_two = one.advance(300, sample_every=30), two.advance(300, sample_every=30)
    np.testing.assert_allclose(two.system.positions, one.system.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(samples_two, samples_one, rtol=1e-7, atol=1e-12)
    assert np.all(two.system.positions[:, 0] == 0.0)  # disks stay in the plane


def test_thread_count_is_checked() -> None:
    model = ContactModel.preset("linear")
    system = bidisperse_system(50, 0.5, 1)
    with pytest.raises(ValueError, match="threads: must be between 1 and"):
        ShearSimulation(system, model, 1e-3, 0.002, 0.1, threads=max_threads() + 1)
    with pytest.raises(ValueError, match="threads"):
        RunConfig(threads=0)


def test_threads_are_chosen_by_size_and_are_not_part_of_the_identity() -> None:
    small, large = RunConfig(n=THREADED_MIN_PARTICLES - 1), RunConfig(n=THREADED_MIN_PARTICLES)
    assert small.threads_on(8) == 1 and large.threads_on(8) == 8 and large.threads_on(1) == 1
    assert RunConfig(n=500, threads=3).threads_on(8) == 3
    assert RunConfig(threads=2).identity() == RunConfig().identity()
    assert "threads" not in RunConfig(threads=2).identity()


def test_cli_refuses_a_bad_thread_count(tmp_path, capsys) -> None:
    from jamrheo.cli import main

    for bad in ("0", str(max_threads() + 1)):
        assert main(["run", "--threads", bad, "--out", str(tmp_path / "run")]) == 2
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and "threads" in error
        assert not (tmp_path / "run").exists()


@needs_two_cores
def test_two_threads_give_the_statistics_of_one() -> None:
    """Whole state points on 1 and 2 threads (trajectories that part after round-off grows): S, P_zz and T agree
    within their measured errors (4 combined standard errors)."""
    from jamrheo.run import simulate_state_point

    base = {"n": 600, "phi": 0.62, "rate": 1e-2, "strain": 3.0, "transient": 1.0, "seed": 2}
    one = simulate_state_point(RunConfig(**base, threads=1), progress=False).summary
    two = simulate_state_point(RunConfig(**base, threads=2), progress=False).summary
    assert one["threads"] == 1 and two["threads"] == 2
    assert one["shear_stress"] != two["shear_stress"]  # the two runs did part: the comparison is statistical
    for name in ("shear_stress", "pressure_zz", "temperature"):
        combined = np.hypot(one[f"{name}_err"], two[f"{name}_err"])
        assert abs(one[name] - two[name]) < 4.0 * combined, (name, one[name], two[name], combined)


def test_a_task_outside_a_dask_worker_has_all_the_cores() -> None:
    from jamrheo.campaign.sweep import cores_per_task
    from jamrheo.run import available_cores

    assert cores_per_task() == available_cores() >= 1


def test_tasks_of_workers_on_one_machine_share_its_cores() -> None:
    from dask.distributed import Client, LocalCluster

    from jamrheo.campaign.sweep import cores_per_task
    from jamrheo.run import available_cores

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        assert client.submit(cores_per_task, pure=False).result() == max(1, available_cores() // 2)
