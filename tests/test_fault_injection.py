"""Fault injection: a sweep of 100 tiny points whose workers are SIGKILLed at random times ends with every point
done exactly once and bit-identical to an uninterrupted sweep.

"Exactly once" is enforced by the store, not only observed: ``run_state_point`` never replaces a summary
(``io.atomic_path(replace=False)``), so a point finished twice would fail with FileExistsError and show up as a
failure of the sweep.

Two sweeps of 100 points and the worker restarts take a minute or two, so the test is marked slow; ``.ci/run``
runs it (``pytest -m slow -n 0 tests/test_fault_injection.py``).
"""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from jamrheo.campaign import load_campaign
from jamrheo.run import TIMING_FIELDS

# 10 densities x 10 rates, N = 60: each point a fraction of a second, checkpointed every 0.1 s, so that a kill
# lands mid-run and the killed point resumes from a checkpoint
HUNDRED_POINTS = """
models = ["linear"]
phi = [0.55, 0.56, 0.57, 0.58, 0.59, 0.60, 0.61, 0.62, 0.63, 0.64]
rates = {min = 1e-2, max = 7.5e-2, per_decade = 11}
n = 60
strain = 1.0
transient = 0.2
checkpoint_seconds = 0.1
"""
KILLS = 8


def sweep_command(path: Path) -> list[str]:
    return [sys.executable, "-m", "jamrheo", "sweep", str(path), "--workers", "2", "--quiet"]


def physics(summary: dict) -> dict:
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def kill_workers_at_random_times(process: subprocess.Popen, workspace: Path, rng: random.Random) -> tuple[int, int]:
    """SIGKILL the worker running some point (its pid is in the point's lock), KILLS times at most, at random
    intervals, while the sweep runs; returns (kills that landed, kills of a point that had a checkpoint: its rerun
    must resume from it). Every other kill goes to a point with a checkpoint when one is running: the points are
    short and the fast ones never write one, so kills at random alone exercised no resume in one CI run (2b8437d)."""
    landed = with_checkpoint = 0
    while landed < KILLS and process.poll() is None:
        time.sleep(rng.uniform(0.3, 2.0))
        running = {}
        for lock in workspace.glob("*/.running.lock"):
            try:
                running[json.loads(lock.read_text())["pid"]] = lock.parent
            except (OSError, ValueError, KeyError):  # a lock being written, or released and empty
                continue
        if not running:
            continue
        checkpointed = sorted(pid for pid, directory in running.items() if (directory / "checkpoint.h5").exists())
        pid = rng.choice(checkpointed if checkpointed and landed % 2 == 0 else sorted(running))
        had_checkpoint = (running[pid] / "checkpoint.h5").exists()
        try:
            os.kill(pid, signal.SIGKILL)
            landed += 1
            with_checkpoint += had_checkpoint
        except ProcessLookupError:  # that point finished and its worker moved on or was replaced
            continue
    return landed, with_checkpoint


@pytest.mark.slow
def test_random_sigkills_of_workers_leave_every_point_done_once_and_bit_identical(tmp_path):
    reference_path = tmp_path / "reference" / "campaign.toml"
    killed_path = tmp_path / "killed" / "campaign.toml"
    for path in (reference_path, killed_path):
        path.parent.mkdir()
        path.write_text(HUNDRED_POINTS)
    assert len(load_campaign(reference_path).config.state_points()) == 100

    reference = subprocess.run(sweep_command(reference_path), capture_output=True, text=True, timeout=900)
    assert reference.returncode == 0, reference.stderr

    workspace = killed_path.parent / "workspace" / "workspace"
    process = subprocess.Popen(sweep_command(killed_path), start_new_session=True, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        landed, with_checkpoint = kill_workers_at_random_times(process, workspace, random.Random(20261213))
        stdout, stderr = process.communicate(timeout=900)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert landed >= KILLS // 2, f"only {landed} kills landed: the test exercised too little"
    assert with_checkpoint >= 1, "no killed point had a checkpoint: no resume was exercised"
    # every point finished, none failed (a second completion of a point would fail: summaries are never replaced)
    assert process.returncode == 0, stderr
    assert "100/100 done" in stdout and "0 failed now" in stdout, stdout

    expected = {job.id: Path(job.path) for _, job in load_campaign(reference_path).jobs()}
    got = {job.id: Path(job.path) for _, job in load_campaign(killed_path).jobs()}
    assert got.keys() == expected.keys()
    for job_id, directory in got.items():
        assert not (directory / "checkpoint.h5").exists() and not (directory / "failure.json").exists()
        summary = json.loads((directory / "summary.json").read_text())
        assert physics(summary) == physics(json.loads((expected[job_id] / "summary.json").read_text()))
        with h5py.File(directory / "timeseries.h5") as a, h5py.File(expected[job_id] / "timeseries.h5") as b:
            assert np.all(np.diff(np.asarray(a["step"])) > 0)  # nothing duplicated or lost at a resume
            assert set(a) == set(b)
            for name in b:
                np.testing.assert_array_equal(a[name], b[name])
