"""Campaigns as a user runs them: validation, sweeps, resumption after kill -9, failures, locks, clusters."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from jamrheo.campaign import CampaignConfig, CampaignError, load_campaign, sweep_lock
from jamrheo.run import TIMING_FIELDS

TINY = """
models = ["linear"]
phi = {phi}
rates = [2e-2]
n = 60
strain = 0.3
transient = 0.1
"""

# long enough (several seconds) that a kill lands mid-run, with checkpoints every 0.2 s
RESUMABLE = """
models = ["linear"]
phi = [0.62, 0.64]
rates = [1e-2]
n = 400
strain = 3.0
transient = 0.2
checkpoint_seconds = 0.2
"""


def jamrheo(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "jamrheo", *arguments], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def write_campaign(directory: Path, text: str) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "campaign.toml"
    path.write_text(text)
    return path


def summaries(campaign_path: Path) -> dict[str, dict]:
    campaign = load_campaign(campaign_path)
    found = {}
    for _, job in campaign.jobs():
        summary = Path(job.path) / "summary.json"
        if summary.exists():
            found[job.id] = json.loads(summary.read_text())
    return found


def physics(summary: dict) -> dict:
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def test_every_bad_field_is_reported_by_name_and_nothing_runs(tmp_path):
    path = write_campaign(tmp_path, """
models = ["linear", "lj"]
phi = [0.6, 0.8]
rates = [-1e-3]
n = 1
colour = "blue"
""")
    result = jamrheo("sweep", str(path))
    assert result.returncode == 2
    message = result.stderr
    for name in ("models", "phi", "rates", "n", "colour"):
        assert name in message, message
    assert len(message.strip().splitlines()) == 1
    assert not (tmp_path / "workspace").exists()


def test_rate_ranges_and_strain_per_decade():
    config = CampaignConfig(models=["hertz"], phi=[0.6], rates={"min": 1e-4, "max": 1e-2, "per_decade": 2},
                            strain={"1e-4": 2.0, "1e-3": 5.0}, transient=0.5)
    assert config.rate_values() == pytest.approx([1e-4, 3.16228e-4, 1e-3, 3.16228e-3, 1e-2], rel=1e-5)
    strains = [point.strain for point in config.state_points()]
    assert strains == [2.0, 2.0, 5.0, 5.0, 5.0]
    with pytest.raises(ValueError, match="strain: no entry for rates below"):
        CampaignConfig(models=["linear"], phi=[0.6], rates=[1e-5, 1e-3], strain={"1e-4": 2.0})
    # a range whose max is off the grid stops below it, never beyond
    off_grid = CampaignConfig(models=["linear"], phi=[0.6], rates={"min": 1e-4, "max": 2e-2, "per_decade": 3})
    assert max(off_grid.rate_values()) <= 2e-2 and len(off_grid.rate_values()) == 7
    # nor does the rounding to six significant figures carry a value past max (or below min)
    from jamrheo.campaign import RateRange

    assert RateRange(min=1.2345675e-3, max=1.2345675e-3).values() == [1.2345675e-3]


def test_a_per_rate_target_error_sets_each_points_own_and_keeps_the_identity_where_unchanged():
    common = dict(models=["linear"], phi=[0.64], rates=[1e-4, 3e-4, 1e-3, 1e-2], max_strain=10.0, strain=2.0)
    uniform = CampaignConfig(**common, target_error=0.03)
    per_rate = CampaignConfig(**common, target_error={"1e-4": 0.2, "1e-3": 0.03})
    assert [point.target_error for point in per_rate.state_points()] == [0.2, 0.2, 0.03, 0.03]
    same = [a.identity() == b.identity() for a, b in zip(uniform.state_points(), per_rate.state_points(), strict=True)]
    assert same == [False, False, True, True]  # only the loosened rates are new points
    with pytest.raises(ValueError, match="target_error: no entry for rates below"):
        CampaignConfig(**common, target_error={"1e-3": 0.03})
    with pytest.raises(ValueError, match="target_error"):
        CampaignConfig(**common, target_error={"1e-4": 1.5})


def test_task_keys_differ_between_stores_with_identical_state_points(tmp_path):
    from jamrheo.campaign import task_key

    first = task_key(tmp_path / "one" / "workspace" / "abc123")
    second = task_key(tmp_path / "two" / "workspace" / "abc123")
    assert first != second and first.endswith("abc123") and second.endswith("abc123")


def test_a_duplicate_task_does_not_rerun_a_point_finished_while_it_waited(tmp_path):
    import threading

    from jamrheo.campaign import RUNNING_LOCK, exclusive_lock, execute_point

    path = write_campaign(tmp_path, TINY.format(phi="[0.6]"))
    ((config, job),) = load_campaign(path).jobs()
    directory = Path(job.path)
    outcome = {}
    # another task holds the point; this one waits for the lock (up to 10 s) ...
    with exclusive_lock(directory / RUNNING_LOCK, {"pid": 0}) as taken:
        assert taken
        waiting = threading.Thread(
            target=lambda: outcome.update(execute_point(job.path, config.model_dump(mode="json"), 600.0)))
        waiting.start()
        time.sleep(0.5)
        # ... while the other finishes the point
        (directory / "summary.json").write_text('{"finished": "by the other task"}')
    waiting.join(timeout=30)
    assert outcome == {"status": "done", "steps": 0, "job": directory.name}
    assert json.loads((directory / "summary.json").read_text()) == {"finished": "by the other task"}


def test_sweep_writes_results_skips_finished_points_and_runs_only_new_ones(tmp_path):
    path = write_campaign(tmp_path, TINY.format(phi="[0.6, 0.62]"))
    first = jamrheo("sweep", str(path), "--workers", "2", "--quiet")
    assert first.returncode == 0, first.stderr
    assert "ran 2 point(s); 2/2 done" in first.stdout
    results = (tmp_path / "workspace" / "results.csv").read_text().splitlines()
    header = results[0].split(",")
    assert len(results) == 3
    for column in ("job_ids", "n_seeds", "shear_stress", "shear_stress_err", "shear_stress_marks", "pressure_zz",
                   "temperature", "inputs.phi", "mu", "mu_err", "mu_err_method", "friction", "inertial_number"):
        assert column in header
    with open(tmp_path / "workspace" / "results.csv", newline="") as handle:
        for row in csv.DictReader(handle):  # mu from each run's own series of S and P_zz
            assert row["mu_err_method"] == "time series"
            assert (float(row["mu"]), float(row["mu_err"])) == (float(row["friction"]), float(row["friction_err"]))
    runs = (tmp_path / "workspace" / "runs.csv").read_text().splitlines()
    assert len(runs) == 3 and runs[0].startswith("job_id,")
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "workspace" / "results.parquet").num_rows == 2

    before = {job: summary["wall_seconds"] for job, summary in summaries(path).items()}
    again = jamrheo("sweep", str(path), "--quiet")
    assert again.returncode == 0 and "ran 0 point(s)" in again.stdout

    write_campaign(tmp_path, TINY.format(phi="[0.6, 0.62, 0.64]"))
    extended = jamrheo("sweep", str(path), "--workers", "1", "--quiet")
    assert extended.returncode == 0 and "ran 1 point(s); 3/3 done" in extended.stdout
    after = summaries(path)
    assert all(after[job]["wall_seconds"] == wall for job, wall in before.items())  # not recomputed

    status = jamrheo("status", str(path))
    assert "done: 3  stale: 0  running: 0  pending: 0  failed: 0" in status.stdout
    # the store is a signac project that signac's own tools can query
    import signac

    project = signac.get_project(str(tmp_path / "workspace"))
    assert len(project.find_jobs({"phi": 0.64})) == 1


def test_status_tables_writes_the_tables_of_the_points_finished_so_far(tmp_path):
    # A long campaign is analysed or compared before it ends: a sweep writes its tables only at the end
    path = write_campaign(tmp_path, TINY.format(phi="[0.6]"))
    nothing_done = jamrheo("status", str(path), "--tables")
    assert nothing_done.returncode == 1 and "no run of this campaign has finished yet" in nothing_done.stderr
    assert not (tmp_path / "workspace" / "results.csv").exists()
    assert jamrheo("sweep", str(path), "--workers", "1", "--quiet").returncode == 0
    write_campaign(tmp_path, TINY.format(phi="[0.6, 0.62]"))  # a second point, pending
    (tmp_path / "workspace" / "results.csv").unlink()
    assert jamrheo("status", str(path)).returncode == 0 and not (tmp_path / "workspace" / "results.csv").exists()
    status = jamrheo("status", str(path), "--tables")
    assert status.returncode == 0, status.stderr
    assert "(1 of 2 runs done)" in status.stdout
    with open(tmp_path / "workspace" / "results.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(row["phi"]) for row in rows] == [0.6]


def test_writers_of_the_tables_take_turns(tmp_path, monkeypatch):
    # While one process writes the tables (a sweep at its end), another (status --tables) waits for it rather than
    # racing it: the last to write must have read every finished point
    from jamrheo.campaign import results
    from jamrheo.campaign.locks import TABLES_LOCK, exclusive_lock

    campaign = load_campaign(write_campaign(tmp_path, TINY.format(phi="[0.6]")))
    monkeypatch.setattr(results, "TABLES_LOCK_WAIT_SECONDS", 0.2)
    with exclusive_lock(campaign.root / TABLES_LOCK, {"pid": 0}) as taken:
        assert taken
        with pytest.raises(CampaignError, match="being written by another process"):
            results.write_results(campaign)
    assert not (campaign.root / results.RESULTS_CSV).exists()
    results.write_results(campaign)  # the lock released: an empty campaign's tables are written
    assert (campaign.root / results.RESULTS_CSV).exists()


def test_seeds_of_a_state_point_are_combined_into_one_row(tmp_path):
    path = write_campaign(tmp_path, TINY.format(phi="[0.6]") + "seeds = [1, 2, 3]\n")
    result = jamrheo("sweep", str(path), "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stderr
    with open(tmp_path / "workspace" / "runs.csv") as handle:
        runs = list(csv.DictReader(handle))
    with open(tmp_path / "workspace" / "results.csv") as handle:
        (combined,) = list(csv.DictReader(handle))
    assert len(runs) == 3 and combined["n_seeds"] == "3" and json.loads(combined["seeds"]) == [1, 2, 3]
    values = np.array([float(run["shear_stress"]) for run in runs])
    errors = np.array([float(run["shear_stress_err"]) for run in runs])
    assert float(combined["shear_stress"]) == pytest.approx(values.mean())
    scatter = values.std(ddof=1) / np.sqrt(3)
    within = np.sqrt(np.sum(errors**2)) / 3
    assert float(combined["shear_stress_err"]) == pytest.approx(max(scatter, within))
    weighted_mean = np.sum(values / errors**2) / np.sum(1 / errors**2)
    chi2 = np.sum(((values - weighted_mean) / errors) ** 2)
    assert float(combined["shear_stress_chi2"]) == pytest.approx(chi2)
    from scipy.stats import chi2 as chi2_distribution

    assert float(combined["shear_stress_p_value"]) == pytest.approx(chi2_distribution.sf(chi2, 2))
    inconsistent = "inconsistent seeds" in combined["shear_stress_marks"]
    assert inconsistent == (chi2_distribution.sf(chi2, 2) < 0.01)
    assert sorted(json.loads(combined["job_ids"])) == sorted(run["job_id"] for run in runs)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    path = write_campaign(tmp_path_factory.mktemp("reference"), RESUMABLE)
    result = jamrheo("sweep", str(path), "--workers", "2", "--quiet")
    assert result.returncode == 0, result.stderr
    return path


def wait_for(predicate, timeout=180.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = predicate()
        if found:
            return found
        time.sleep(0.05)
    raise AssertionError("timed out waiting")


def assert_same_as_reference(path, reference):
    got, expected = summaries(path), summaries(reference)
    assert got.keys() == expected.keys() and len(got) == 2
    for job in got:
        assert physics(got[job]) == physics(expected[job])  # bit for bit
        with h5py.File(load_campaign(path).root / "workspace" / job / "timeseries.h5") as a, \
                h5py.File(load_campaign(reference).root / "workspace" / job / "timeseries.h5") as b:
            steps = np.asarray(a["step"])
            assert np.all(np.diff(steps) > 0)  # nothing duplicated or lost
            for name in b:
                np.testing.assert_array_equal(a[name], b[name])


def test_kill_9_of_the_whole_sweep_then_resume_is_bit_for_bit(tmp_path, uninterrupted):
    path = write_campaign(tmp_path, RESUMABLE)
    workspace = tmp_path / "workspace" / "workspace"
    process = subprocess.Popen([sys.executable, "-m", "jamrheo", "sweep", str(path), "--workers", "2", "--quiet"],
                               start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: list(workspace.glob("*/checkpoint.h5")))
        time.sleep(0.3)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert len(list(workspace.glob("*/summary.json"))) < 2, "the kill came too late to test anything"
    status = jamrheo("status", str(path))
    assert "running: 0" in status.stdout  # locks died with the processes
    resumed = jamrheo("sweep", str(path), "--workers", "2", "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    assert_same_as_reference(path, uninterrupted)


def test_kill_9_of_a_worker_resumes_its_point(tmp_path, uninterrupted):
    path = write_campaign(tmp_path, RESUMABLE)
    workspace = tmp_path / "workspace" / "workspace"
    process = subprocess.Popen([sys.executable, "-m", "jamrheo", "sweep", str(path), "--workers", "1", "--quiet"],
                               start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        checkpoint = wait_for(lambda: list(workspace.glob("*/checkpoint.h5")))[0]
        lock = json.loads((checkpoint.parent / ".running.lock").read_text())
        os.kill(lock["pid"], signal.SIGKILL)  # the worker process, not the sweep: the nanny restarts it
        stdout, stderr = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 0, stderr
    assert "2/2 done" in stdout
    assert_same_as_reference(path, uninterrupted)


def test_a_point_whose_worker_dies_beyond_dasks_allowed_failures_is_resubmitted(tmp_path, uninterrupted):
    """With allowed-failures = 0 the first kill of a worker makes its task a KilledWorker: the sweep submits the
    point again (it resumes from its checkpoint) instead of counting it as failed."""
    path = write_campaign(tmp_path, RESUMABLE)
    workspace = tmp_path / "workspace" / "workspace"
    environment = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}
    process = subprocess.Popen([sys.executable, "-m", "jamrheo", "sweep", str(path), "--workers", "1", "--quiet"],
                               start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=environment)
    try:
        checkpoint = wait_for(lambda: list(workspace.glob("*/checkpoint.h5")))[0]
        lock = json.loads((checkpoint.parent / ".running.lock").read_text())
        os.kill(lock["pid"], signal.SIGKILL)
        stdout, stderr = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 0, stderr
    assert "resubmitted" in stderr and "2/2 done" in stdout and "0 failed" in stdout
    assert_same_as_reference(path, uninterrupted)


def test_a_point_that_blows_up_fails_alone_and_is_retried_only_when_asked(tmp_path):
    both_models = TINY.format(phi="[0.64]").replace('models = ["linear"]', 'models = ["linear", "hertz"]')
    # dt = 0.05 is ~75 times the Hertz default: the hertz point must blow up, the linear one must not care
    path = write_campaign(tmp_path, both_models + "\n[dt]\nhertz = 0.05\n")
    first = jamrheo("sweep", str(path), "--workers", "2", "--quiet")
    assert first.returncode == 1
    assert "1 failed now" in first.stdout
    status = jamrheo("status", str(path)).stdout
    failed_lines = [line for line in status.splitlines() if line.startswith("failed")]
    assert len(failed_lines) == 1 and "hertz" in failed_lines[0]
    assert "SimulationError" in failed_lines[0] and ("overlap" in failed_lines[0] or "non-finite" in failed_lines[0])
    assert "done: 1" in status

    again = jamrheo("sweep", str(path), "--quiet")
    assert again.returncode == 0 and "ran 0 point(s)" in again.stdout and "not retried" in again.stdout
    retried = jamrheo("sweep", str(path), "--retry-failed", "--quiet")
    assert "ran 1 point(s)" in retried.stdout and retried.returncode == 1


def test_a_second_sweep_on_the_same_campaign_is_refused(tmp_path):
    path = write_campaign(tmp_path, TINY.format(phi="[0.6]"))
    campaign = load_campaign(path)
    campaign.root.mkdir(parents=True)
    with sweep_lock(campaign.root):
        refused = jamrheo("sweep", str(path), "--quiet")
    assert refused.returncode == 2 and "another sweep is running" in refused.stderr
    assert not list(campaign.root.glob("workspace/*/summary.json"))


def _written_address(scheduler_file):
    try:
        return json.loads(scheduler_file.read_text()).get("address")
    except json.JSONDecodeError:  # still being written
        return None


def start_dask_cluster(directory):
    """A scheduler on a port of its own choosing and one worker; the scheduler's address, read from the file it
    writes once it listens (a port probed free and handed over could be taken by a parallel test meanwhile)."""
    scheduler_file = Path(directory) / f"scheduler-{time.monotonic_ns()}.json"
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--scheduler-file", str(scheduler_file), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def written_address():
        assert scheduler.poll() is None, f"the Dask scheduler exited at start (code {scheduler.returncode})"
        return _written_address(scheduler_file) if scheduler_file.exists() else None

    try:
        address = wait_for(written_address, timeout=60)
    except BaseException:
        stop([scheduler])
        raise
    worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return address, [worker, scheduler]


def stop(processes):
    for process in processes:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()


def test_a_lost_scheduler_ends_the_sweep_with_one_line_and_a_rerun_resumes(tmp_path):
    path = write_campaign(tmp_path, RESUMABLE.replace("strain = 3.0", "strain = 15.0"))
    workspace = tmp_path / "workspace" / "workspace"
    address, processes = start_dask_cluster(tmp_path)
    # the client gives up reconnecting after this (30 s by default)
    environment = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "3s"}
    try:
        sweep = subprocess.Popen([sys.executable, "-m", "jamrheo", "sweep", str(path), "--scheduler", address,
                                  "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=environment)
        processes.append(sweep)  # stopped with the cluster, should the test fail before it ends
        wait_for(lambda: list(workspace.glob("*/checkpoint.h5")))
        processes[1].kill()  # the scheduler
        _, stderr = sweep.communicate(timeout=120)
        assert sweep.returncode == 2, stderr[-3000:]
        assert "jamrheo: error: lost the connection to the Dask scheduler" in stderr
        assert "Traceback" not in stderr
        assert not list(workspace.glob("*/failure.json"))  # a lost scheduler is no failure of the points
    finally:
        stop(processes)
    address, processes = start_dask_cluster(tmp_path)
    try:
        again = jamrheo("sweep", str(path), "--scheduler", address, "--quiet")
        assert again.returncode == 0, again.stderr
        assert "2/2 done" in again.stdout
    finally:
        stop(processes)


def test_sweep_on_an_existing_dask_cluster(tmp_path):
    path = write_campaign(tmp_path, TINY.format(phi="[0.6, 0.62]"))
    address, processes = start_dask_cluster(tmp_path)
    try:
        result = jamrheo("sweep", str(path), "--scheduler", address, "--quiet")
        assert result.returncode == 0, result.stderr
        assert "ran 2 point(s); 2/2 done" in result.stdout
    finally:
        stop(processes)
