"""What the Verlet skin trades at the benchmark state: pairs listed, steps between rebuilds and speed, per skin.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python bench/skin_scan.py --n 1000 --repeats 7 --skins 0.1 0.05 0.035

Each skin runs from the same pre-sheared state (``bench_engine.prepared_state``), its list rebuilt at that skin
first (2000 steps, untimed), the skins alternating ``--repeats`` times; printed: the median steps per second, the
listed pairs per particle at the end of the last run and the steps per rebuild over it. One thread, jamrheo only
(``bench_engine.py --skins`` sets the two codes side by side).
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

from bench_engine import SKIN, pre_strain_for, prepared_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--skins", type=float, nargs="+", default=[0.1, 0.05, 0.035])
    arguments = parser.parse_args()
    if not all(0.0 < skin <= SKIN for skin in arguments.skins):
        parser.error(f"--skins: each skin must be in (0, {SKIN}] d, the skin the state's list was built with")
    n = arguments.n
    base = prepared_state(n, seed=1, pre_strain=pre_strain_for(n))
    steps = max(200, int(1.0e7 / n))
    rates: dict[float, list[float]] = {skin: [] for skin in arguments.skins}
    listed: dict[float, tuple[float, float]] = {}
    for _ in range(arguments.repeats):
        for skin in arguments.skins:
            simulation = copy.deepcopy(base)
            simulation.skin = skin  # a smaller skin keeps the list valid until the first rebuild, at that skin
            simulation.advance(2000)
            rebuilds = simulation.n_rebuilds
            tic = time.perf_counter()
            simulation.advance(steps)
            rates[skin].append(steps / (time.perf_counter() - tic))
            # the list itself is private to the engine: read here only to count its pairs
            listed[skin] = (len(simulation._index) / n, steps / max(1, simulation.n_rebuilds - rebuilds))
    print(f"N = {n}, {steps} steps per run, medians of {arguments.repeats}")
    for skin in arguments.skins:
        pairs, interval = listed[skin]
        print(f"skin {skin:<6g} {statistics.median(rates[skin]):>8.0f} steps/s   {pairs:.2f} listed pairs per particle"
              f"   {interval:.0f} steps per rebuild")


if __name__ == "__main__":
    main()
