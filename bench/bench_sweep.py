"""Speed-up of a small sweep from 1 to 2 local Dask workers, measured side by side.

    python bench/bench_sweep.py

Eight state points (linear, N = 1000, phi = 0.60 / 0.62, gamma = 1e-2 ... 2.8e-2, strain 3 + 0.2) are run by
``jamrheo.campaign.sweep`` into fresh workspaces, once with one worker and once with two; the wall time
includes starting the LocalCluster, as a user sees it. Goal: >= 1.8x on 2 cores.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from jamrheo.campaign import load_campaign, sweep

CAMPAIGN = """
models = ["linear"]
phi = [0.60, 0.62]
rates = [1e-2, 1.4e-2, 2e-2, 2.8e-2]
n = 1000
strain = 3.0
transient = 0.2
"""


def timed_sweep(workers: int) -> float:
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / "campaign.toml"
        path.write_text(CAMPAIGN)
        tic = time.perf_counter()
        report = sweep(load_campaign(path), workers=workers, progress=False)
        seconds = time.perf_counter() - tic
        assert report.done == 8 and not report.failed
    return seconds


def main() -> None:
    timed_sweep(1)  # warm the numba cache and the page cache
    one = timed_sweep(1)
    two = timed_sweep(2)
    print(f"8 points: 1 worker {one:.1f} s, 2 workers {two:.1f} s, speed-up {one / two:.2f}x")


if __name__ == "__main__":
    main()
