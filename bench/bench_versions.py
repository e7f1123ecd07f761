"""The 3D inertial engine of this tree against an earlier commit, side by side in one run (before/after a change).

Each version runs in its own subprocess with ``PYTHONPATH`` pointing at its source (the earlier commit is checked
out into a temporary git worktree; both use this interpreter's numpy and numba), on the state and steps of
``bench_engine.py`` (linear model, phi = 0.64, gamma = 1e-3, dt = 0.002, skin = 0.1, pre-sheared). The versions
alternate, ``--repeats`` times each, so that a change of machine load hits both; printed: the median steps per
second and nanoseconds per particle-step of each, their ratio, and whether every run of both versions ended in the
same state bit for bit (a SHA-256 of the final positions and velocities; a change that claims to leave the
trajectories alone must print "yes").

``--cold-compile`` also times, per version, the first ``advance`` of the linear and the Hertz law on 1 and on 2
threads (N = 200) in a fresh process with an empty ``NUMBA_CACHE_DIR``: what a user waits for on a fresh install.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python bench/bench_versions.py --baseline 29d7cab --sizes 1000 8000
    python bench/bench_versions.py --baseline 230d6c2 --sizes 1000 --cold-compile
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

# the public API both versions have (bench_engine.py's prepared_state and time_jamrheo, without its imports)
TIMING = """
import hashlib, json, sys, time
from jamrheo import ContactModel, ShearSimulation, bidisperse_system, relax_overlaps
n, steps = int(sys.argv[1]), int(sys.argv[2])
model = ContactModel.preset("linear")
system = bidisperse_system(n, 0.64, 1)
relax_overlaps(system, model, 0.002, 0.1)
simulation = ShearSimulation(system, model, 1e-3, 0.002, 0.1)
simulation.advance(round(0.05 / (1e-3 * 0.002)))
simulation.advance(10)
tic = time.perf_counter()
simulation.advance(steps)
rate = steps / (time.perf_counter() - tic)
state = hashlib.sha256(system.positions.tobytes() + simulation.velocities.tobytes()).hexdigest()
print(json.dumps({"steps_per_second": rate, "state_sha256": state}))
"""

# the first advance of each law on 1 and 2 threads compiles the serial and the threaded engine for it
COLD_COMPILE = """
import json, time
tic = time.perf_counter()
from jamrheo import ContactModel, ShearSimulation, bidisperse_system
imported = time.perf_counter()
for law in ("linear", "hertz"):
    for threads in (1, 2):
        simulation = ShearSimulation(bidisperse_system(200, 0.64, 1), ContactModel.preset(law), 1e-3, 0.002, 0.1,
                                     threads=threads)
        simulation.advance(10)
print(json.dumps({"import_seconds": imported - tic, "compile_seconds": time.perf_counter() - imported}))
"""


def run_snippet(source: Path, snippet: str, *arguments: str, **environment: str) -> dict[str, Any]:
    """Run ``snippet`` in a fresh interpreter importing jamrheo from ``source``; its last line of output, as JSON."""
    output = subprocess.run([sys.executable, "-c", snippet, *arguments],
                            env={**os.environ, "PYTHONPATH": str(source), **environment}, check=True,
                            capture_output=True, text=True).stdout
    result: dict[str, Any] = json.loads(output.strip().splitlines()[-1])
    return result


def measure(source: Path, n: int, steps: int) -> tuple[float, str]:
    """Steps per second of ``steps`` steps at N = ``n``, and the hash of the state they end in."""
    result = run_snippet(source, TIMING, str(n), str(steps))
    return float(result["steps_per_second"]), str(result["state_sha256"])


def cold_compile(source: Path) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as cache:
        return {key: float(value) for key, value in run_snippet(source, COLD_COMPILE, NUMBA_CACHE_DIR=cache).items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="git commit (or ref) to compare this tree against")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--particle-steps", type=float, default=2e8, help="work per timing (default 2e8)")
    parser.add_argument("--cold-compile", action="store_true",
                        help="also time each version's cold compile (empty NUMBA_CACHE_DIR), --repeats times")
    arguments = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        baseline = Path(scratch) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline), arguments.baseline],
                       check=True, capture_output=True)
        try:
            sources = {"baseline": baseline / "src", "this tree": ROOT / "src"}
            if arguments.cold_compile:
                compiles: dict[str, list[dict[str, float]]] = {name: [] for name in sources}
                for _ in range(arguments.repeats):
                    for name, source in sources.items():
                        compiles[name].append(cold_compile(source))
                for name, runs in compiles.items():
                    seconds = ", ".join(f"{run['compile_seconds']:.1f}" for run in runs)
                    compile_median = statistics.median(run["compile_seconds"] for run in runs)
                    import_median = statistics.median(run["import_seconds"] for run in runs)
                    print(f"cold compile, {name}: {compile_median:.1f} s median (runs {seconds}; "
                          f"import {import_median:.1f} s)")
            for source in sources.values():  # compile (and cache) each version's kernels before any timing
                measure(source, 1000, 10)
            print(f"{'N':>7} {'baseline steps/s':>17} {'this tree steps/s':>18} {'ns/particle-step':>18} "
                  f"{'this / baseline':>15} {'same state':>10}")
            for n in arguments.sizes:
                steps = max(100, int(arguments.particle_steps / n))
                rates: dict[str, list[float]] = {name: [] for name in sources}
                states: set[str] = set()
                for _ in range(arguments.repeats):
                    for name, source in sources.items():
                        rate, state = measure(source, n, steps)
                        rates[name].append(rate)
                        states.add(state)
                before, after = (statistics.median(rates[name]) for name in sources)
                print(f"{n:>7} {before:>17.1f} {after:>18.1f} {1e9 / (before * n):>8.1f} /{1e9 / (after * n):>8.1f} "
                      f"{after / before:>15.3f} {'yes' if len(states) == 1 else 'no':>10}")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(baseline)], check=False,
                           capture_output=True)


if __name__ == "__main__":
    main()
