"""Where a step's time goes: the full step vs the pair loop alone vs a neighbour rebuild, same state.

    python bench/profile_engine.py [--n 1000]

Prints, for the benchmark system of bench_engine.py, the cost of one full SLLOD step, of one call of the
contact-force kernel, of one neighbour-list build, and the rebuild frequency, so that the shares of the
pair loop, the rebuilds and the integration (the remainder) can be read off.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench_engine import DT, SKIN, pre_strain_for, prepared_state
from jamrheo.kernels import contacts, neighbours


def seconds_per_call(function, repeats: int) -> float:
    function()
    tic = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - tic) / repeats


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=1000)
    n = parser.parse_args().n
    simulation = prepared_state(n, seed=1, pre_strain=pre_strain_for(n))
    steps = max(200, int(1.0e7 / n))
    rebuilds_before = simulation.n_rebuilds
    tic = time.perf_counter()
    simulation.advance(steps)
    step_seconds = (time.perf_counter() - tic) / steps
    rebuild_interval = steps / max(1, simulation.n_rebuilds - rebuilds_before)
    system = simulation.system
    model = simulation.model
    # the engine's list refers to its storage order of the particles (from N = 4000 on not theirs): profile in it
    positions, velocities = simulation._stored(system.positions), simulation._stored(simulation.velocities)
    diameters = simulation._stored(system.diameters)
    forces = np.zeros_like(system.positions)
    virial = np.zeros((3, 3))

    def pair_loop() -> None:
        contacts.contact_forces(
            positions, velocities, diameters, system.box, simulation.shear_offset,
            simulation.shear_rate, simulation._start, simulation._index, model.stiffness, model.exponent,
            model.exponent_code, model.damping, DT, forces, virial, False,
        )

    def rebuild() -> None:
        neighbours.build_cell_list(positions, diameters, system.box, simulation.shear_offset, SKIN)

    pair_seconds = seconds_per_call(pair_loop, steps)
    rebuild_seconds = seconds_per_call(rebuild, max(20, steps // 50))
    rebuild_share = rebuild_seconds / rebuild_interval
    print(f"N = {n}: {1e6 * step_seconds:.1f} us/step ({1 / step_seconds:.0f} steps/s), "
          f"{len(simulation._index) / n:.2f} listed pairs/particle, rebuild every {rebuild_interval:.0f} steps")
    print(f"  pair loop           {1e6 * pair_seconds:8.1f} us  {100 * pair_seconds / step_seconds:5.1f} %")
    print(f"  neighbour rebuild   {1e6 * rebuild_share:8.1f} us  {100 * rebuild_share / step_seconds:5.1f} %"
          f"   ({1e6 * rebuild_seconds:.0f} us per build)")
    rest = step_seconds - pair_seconds - rebuild_share
    print(f"  integration, rest   {1e6 * rest:8.1f} us  {100 * rest / step_seconds:5.1f} %")


if __name__ == "__main__":
    main()
