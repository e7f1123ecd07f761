"""The 3D inertial engine of this tree against an earlier commit, side by side in one run (before/after a change).

Each version runs in its own subprocess with ``PYTHONPATH`` pointing at its source (the earlier commit is checked
out into a temporary git worktree; both use this interpreter's numpy and numba), on the state and steps of
``bench_engine.py`` (linear model, phi = 0.64, gamma = 1e-3, dt = 0.002, skin = 0.1, pre-sheared). The versions
alternate, ``--repeats`` times each, so that a change of machine load hits both; printed: the median steps per
second and nanoseconds per particle-step of each, and their ratio.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python bench/bench_versions.py --baseline 29d7cab --sizes 1000 8000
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

ROOT = Path(__file__).resolve().parents[1]

# the public API both versions have (bench_engine.py's prepared_state and time_jamrheo, without its imports)
TIMING = """
import json, sys, time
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
print(json.dumps({"steps_per_second": steps / (time.perf_counter() - tic)}))
"""


def measure(source: Path, n: int, steps: int) -> float:
    environment = {**os.environ, "PYTHONPATH": str(source)}
    output = subprocess.run([sys.executable, "-c", TIMING, str(n), str(steps)], env=environment, check=True,
                            capture_output=True, text=True).stdout
    return float(json.loads(output.strip().splitlines()[-1])["steps_per_second"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="git commit (or ref) to compare this tree against")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--particle-steps", type=float, default=2e8, help="work per timing (default 2e8)")
    arguments = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        baseline = Path(scratch) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline), arguments.baseline],
                       check=True, capture_output=True)
        try:
            sources = {"baseline": baseline / "src", "this tree": ROOT / "src"}
            for source in sources.values():  # compile (and cache) each version's kernels before any timing
                measure(source, 1000, 10)
            print(f"{'N':>7} {'baseline steps/s':>17} {'this tree steps/s':>18} {'ns/particle-step':>18} "
                  f"{'this / baseline':>15}")
            for n in arguments.sizes:
                steps = max(100, int(arguments.particle_steps / n))
                rates: dict[str, list[float]] = {name: [] for name in sources}
                for _ in range(arguments.repeats):
                    for name, source in sources.items():
                        rates[name].append(measure(source, n, steps))
                before, after = (statistics.median(rates[name]) for name in sources)
                print(f"{n:>7} {before:>17.1f} {after:>18.1f} {1e9 / (before * n):>8.1f} /{1e9 / (after * n):>8.1f} "
                      f"{after / before:>15.3f}")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(baseline)], check=False,
                           capture_output=True)


if __name__ == "__main__":
    main()
