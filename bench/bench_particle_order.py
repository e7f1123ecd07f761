"""Does the order of the particles in memory matter? The engine with its storage order along a Z-curve
(``ShearSimulation.sort_every``, ``kernels.particle_order``) against the placement's order, side by side in one
run, on ``--threads`` threads (default one).

Both variants start from the same pre-sheared state (``bench_engine.prepared_state`` with the placement's order
kept) and run the same steps in alternating chunks, so that a change of machine load hits both; printed: the
median nanoseconds per particle-step of each and their ratio. The sorted variant re-orders every ``--every``
steps (the engine's default, ``SORT_EVERY_STEPS``); its first re-ordering is inside the timing.

    OMP_NUM_THREADS=1 python bench/bench_particle_order.py --sizes 1000 8000 64000
    python bench/bench_particle_order.py --sizes 8000 64000 --threads 2
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_engine import pre_strain_for, prepared_state, with_threads
from jamrheo import ShearSimulation
from jamrheo.engine import SORT_EVERY_STEPS


def variant(base: ShearSimulation, sort_every: int, threads: int) -> ShearSimulation:
    simulation = with_threads(base, threads)
    simulation.sort_every = sort_every
    return simulation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000])
    parser.add_argument("--every", type=int, default=SORT_EVERY_STEPS, help="steps between re-orderings")
    parser.add_argument("--chunks", type=int, default=6)
    parser.add_argument("--threads", type=int, default=1, help="threads of both variants (default 1)")
    arguments = parser.parse_args()
    print(f"{'N':>7} {'threads':>7} {'placed ns':>10} {'sorted ns':>10} {'sorted/placed':>14}")
    for n in arguments.sizes:
        base = prepared_state(n, seed=1, pre_strain=pre_strain_for(n), sort_every=0)
        variants = {"placed": variant(base, 0, arguments.threads),
                    "sorted": variant(base, arguments.every, arguments.threads)}
        steps = max(arguments.every, int(2e7 / n) // arguments.every * arguments.every)
        for simulation in variants.values():
            simulation.advance(10)  # compiled, caches warm
        timings: dict[str, list[float]] = {name: [] for name in variants}
        for _ in range(arguments.chunks):
            for name, simulation in variants.items():
                tic = time.perf_counter()
                simulation.advance(steps)
                timings[name].append(1e9 * (time.perf_counter() - tic) / (steps * n))
        placed, sorted_ = (statistics.median(timings[name]) for name in variants)
        print(f"{n:>7} {arguments.threads:>7} {placed:>10.1f} {sorted_:>10.1f} {sorted_ / placed:>14.2f}", flush=True)


if __name__ == "__main__":
    main()
