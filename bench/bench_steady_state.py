"""Is the benchmark state what campaigns run? Steps per second at bench_engine.py's state against a campaign
point's steady sheared state, side by side, on each thread count.

    OMP_NUM_THREADS=1 python bench/bench_steady_state.py JOB_DIRECTORY [--threads 1 2] [--repeats 5]

JOB_DIRECTORY is a campaign point that holds a checkpoint (``checkpoint.h5`` beside ``signac_statepoint.json``:
any unfinished point of a sweep; a finished point's checkpoint is gone). Three runs alternate ``--repeats`` times
on each thread count, and their medians are printed with their ratios:

- ``bench``: ``bench_engine.prepared_state`` at the checkpoint's N (linear, phi = 0.64, dt = 0.002, freshly
  relaxed and briefly pre-sheared), no samples, as ``bench_engine.py`` times it;
- ``steady``: the checkpoint's state (its phi, rate, dt, skin and storage order), no samples;
- ``steady + samples``: the same with the point's sampling interval, as the campaign advances it (its run adds
  to this the per-chunk Python work of ``run._advance_through`` and the velocity correlation, measured
  ``run.CORRELATION_MEASUREMENTS`` times over the production run).

Each run starts just after one of the engine's re-orderings of the particles (``sort_every``), as in
``bench_engine.py``. Also printed per run: the steps per neighbour-list rebuild, the listed pairs and the
contacts per particle. Timings are on the machine's state of the moment: run it on otherwise idle cores.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from bench_engine import advance_past_reordering, pre_strain_for, prepared_state, with_threads
from jamrheo import ShearSimulation
from jamrheo.config import RunConfig
from jamrheo.run import load_checkpoint


@dataclass
class Timed:
    steps_per_second: float
    steps_per_rebuild: float
    listed_per_particle: float
    contacts_per_particle: float


def time_advance(simulation: ShearSimulation, steps: int, sample_every: int) -> Timed:
    """Advance a copy of ``simulation`` past its next re-ordering (and the compilation), then ``steps`` timed."""
    run = copy.deepcopy(simulation)
    advance_past_reordering(run, sample_every)
    rebuilds = run.n_rebuilds
    tic = time.perf_counter()
    run.advance(steps, sample_every)
    seconds = time.perf_counter() - tic
    rebuilt = run.n_rebuilds - rebuilds
    n = run.system.n
    return Timed(steps / seconds, steps / rebuilt if rebuilt else float("inf"), len(run._index) / n,
                 2.0 * run.observables()["contacts"] / n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("job", type=Path, help="a campaign point's directory holding checkpoint.h5")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=None, help="timed steps per run (default 2e7 / N)")
    arguments = parser.parse_args()
    checkpoint = arguments.job / "checkpoint.h5"
    if not checkpoint.exists():
        parser.error(f"job: {checkpoint} does not exist (a finished point has no checkpoint: pick an unfinished one)")
    config = RunConfig(**json.loads((arguments.job / "signac_statepoint.json").read_text()))
    steady = load_checkpoint(checkpoint, config).simulation
    n = config.n
    fresh = prepared_state(n, seed=1, pre_strain=pre_strain_for(n))
    steps = arguments.steps or max(500, int(2.0e7 / n))
    sample_every = config.sampling_interval
    print(f"N = {n}; steady: {config.model}, phi = {config.phi}, rate = {config.rate}, dt = {steady.dt:.6g}, "
          f"skin = {steady.skin}, strain {steady.strain:.3f}, sampled every {sample_every} steps; bench: "
          f"dt = {fresh.dt}, skin = {fresh.skin}; {steps} steps a run, {arguments.repeats} repeats")
    cases = {"bench": (fresh, 0), "steady": (steady, 0), "steady + samples": (steady, sample_every)}
    for threads in arguments.threads:
        runs: dict[str, list[Timed]] = {name: [] for name in cases}
        copies = {name: (with_threads(state, threads), every) for name, (state, every) in cases.items()}
        for _ in range(arguments.repeats):
            for name, (state, every) in copies.items():
                runs[name].append(time_advance(state, steps, every))
        medians = {name: statistics.median(timed.steps_per_second for timed in timed_runs)
                   for name, timed_runs in runs.items()}
        print(f"\n{threads} thread(s)")
        for name, timed_runs in runs.items():
            last = timed_runs[-1]
            print(f"  {name:17s} {medians[name]:9.0f} steps/s  {1e9 / (medians[name] * n):6.1f} ns/particle-step  "
                  f"{last.steps_per_rebuild:6.0f} steps/rebuild  {last.listed_per_particle:.2f} listed, "
                  f"{last.contacts_per_particle:.2f} contacts per particle  (ratio to bench "
                  f"{medians[name] / medians['bench']:.3f})")


if __name__ == "__main__":
    main()
