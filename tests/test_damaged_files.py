"""Damaged files and failed writes: a clear line naming the file and what to do, never a traceback, never a crash
of the whole sweep; a failed write (disk full) leaves the previous file intact."""

import errno
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

import jamrheo.io
from jamrheo.campaign import load_campaign
from jamrheo.config import RunConfig
from jamrheo.run import load_checkpoint, save_checkpoint, simulate_state_point
from tiny_campaigns import TWO_POINTS, run_cli


def assert_no_traceback(result) -> None:
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout, result.stderr


@pytest.fixture
def finished_campaign(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    assert run_cli("sweep", str(path), "--workers", "1", "--quiet").returncode == 0
    return path


def test_a_truncated_summary_fails_its_point_by_name_and_retry_failed_recomputes_it(finished_campaign):
    campaign = load_campaign(finished_campaign)
    (_, damaged), _ = campaign.jobs()
    summary = Path(damaged.path) / "summary.json"
    text = summary.read_text()
    summary.write_text(text[: len(text) // 2])

    status = run_cli("status", str(finished_campaign))
    assert_no_traceback(status)
    line = next(line for line in status.stdout.splitlines() if damaged.id in line)
    assert line.startswith("failed") and str(summary) in line and "--retry-failed" in line
    skipped = run_cli("sweep", str(finished_campaign), "--workers", "1", "--quiet")
    assert_no_traceback(skipped)
    assert "ran 0 point(s); 1/2 done" in skipped.stdout and "not retried" in skipped.stdout
    assert damaged.id not in (campaign.root / "runs.csv").read_text()  # a damaged summary never reaches a table

    retried = run_cli("sweep", str(finished_campaign), "--workers", "1", "--quiet", "--retry-failed")
    assert retried.returncode == 0 and "ran 1 point(s); 2/2 done" in retried.stdout
    assert json.loads(summary.read_text())["shear_stress"] == json.loads(text)["shear_stress"]
    assert list(Path(damaged.path).glob("summary.json.unreadable-*"))  # kept for inspection, not deleted


def test_a_truncated_checkpoint_fails_only_its_point_and_retry_failed_starts_it_again(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    (_, damaged), _ = load_campaign(path).jobs()
    checkpoint = Path(damaged.path) / "checkpoint.h5"
    checkpoint.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)  # an HDF5 signature and nothing after it

    status = run_cli("status", str(path))
    assert_no_traceback(status)
    assert f"{checkpoint} is unreadable" in status.stdout
    first = run_cli("sweep", str(path), "--workers", "2", "--quiet")
    assert_no_traceback(first)
    assert first.returncode == 1 and "1/2 done" in first.stdout and "1 failed now" in first.stdout
    failed = next(line for line in first.stdout.splitlines() if "failed:" in line)
    assert "corrupt or truncated checkpoint" in failed and str(checkpoint) in failed and "--retry-failed" in failed
    retried = run_cli("sweep", str(path), "--workers", "1", "--quiet", "--retry-failed")
    assert retried.returncode == 0 and "2/2 done" in retried.stdout


def test_a_damaged_failure_record_or_state_point_file_is_named(finished_campaign):
    campaign = load_campaign(finished_campaign)
    (_, first), (_, second) = campaign.jobs()
    (Path(first.path) / "summary.json").unlink()
    (Path(first.path) / "failure.json").write_text("{not json")
    status = run_cli("status", str(finished_campaign))
    assert_no_traceback(status)
    assert f"{Path(first.path) / 'failure.json'} is unreadable" in status.stdout

    (Path(second.path) / "signac_statepoint.json").write_text("{truncated")
    broken = run_cli("status", str(finished_campaign))
    assert_no_traceback(broken)
    assert broken.returncode == 2 and second.path in broken.stderr and "delete that directory" in broken.stderr
    assert len(broken.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("content", [b"models = [\"linear\"\nphi = ", b"\xff\xfe\x00garbage\x00"])
def test_a_damaged_campaign_file_is_one_line_naming_it(tmp_path, content):
    path = tmp_path / "campaign.toml"
    path.write_bytes(content)
    for command in ("sweep", "status"):
        result = run_cli(command, str(path))
        assert_no_traceback(result)
        assert result.returncode == 2 and str(path) in result.stderr and "not valid TOML" in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "workspace").exists()


def test_a_truncated_results_table_is_refused_with_its_line(finished_campaign):
    results = load_campaign(finished_campaign).root / "results.csv"
    text = results.read_text()
    results.write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])  # half of the last row
    result = run_cli("analyze", str(results))
    assert_no_traceback(result)
    assert result.returncode == 2 and str(results) in result.stderr and "line 3" in result.stderr
    assert "truncated or damaged" in result.stderr


def test_a_damaged_time_series_is_one_line_from_window(finished_campaign, tmp_path):
    (_, damaged), _ = load_campaign(finished_campaign).jobs()
    series = Path(damaged.path) / "timeseries.h5"
    series.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    result = run_cli("window", str(finished_campaign), "--out", str(tmp_path / "late.csv"))
    assert_no_traceback(result)
    assert result.returncode == 2 and str(series) in result.stderr and "delete its summary.json" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "late.csv").exists()


def hdf5_runtime_error(*_, **__):
    # h5py raises RuntimeError for the HDF5 errors it does not map to OSError (about 4 in 10 random corruptions
    # of a file's first 4 KiB here: io.UNREADABLE_HDF5_ERRORS)
    raise RuntimeError("Unable to get attribute (wrong B-tree signature)")


def test_a_checkpoint_that_h5py_reads_with_a_runtime_error_is_a_named_checkpoint_error(tmp_path, monkeypatch):
    import h5py

    from jamrheo.campaign.store import _held_identity, job_state
    from jamrheo.campaign.sweep import _checkpoint_is_stale
    from jamrheo.run import CheckpointError

    config = RunConfig(n=60, phi=0.6, rate=2e-2, strain=0.3, transient=0.1)
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    (tmp_path / "summary.json").unlink(missing_ok=True)
    monkeypatch.setattr(h5py, "File", hdf5_runtime_error)
    with pytest.raises(CheckpointError, match=r"corrupt or truncated checkpoint \(RuntimeError") as raised:
        load_checkpoint(checkpoint, config)
    assert str(checkpoint) in str(raised.value)
    assert _checkpoint_is_stale(tmp_path) is False  # the sweep submits it and the worker fails it by name
    state, detail = job_state(tmp_path)
    assert state == "pending" and f"{checkpoint} is unreadable" in detail
    # a legacy job's identity, read from its checkpoint, is unknown rather than a traceback in every command
    assert _held_identity(SimpleNamespace(path=str(tmp_path), cached_statepoint={})) is None


def test_an_error_in_rebuilding_a_readable_checkpoint_is_not_called_a_damaged_file(tmp_path, monkeypatch):
    """--retry-failed, which a damaged checkpoint's message offers, deletes it: an error of the code that
    rebuilds the run from a readable file must surface as itself."""
    import jamrheo.run

    config = RunConfig(n=60, phi=0.6, rate=2e-2, strain=0.3, transient=0.1)
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)

    def broken(*_):
        raise ValueError("a bug in the rebuild")

    monkeypatch.setattr(jamrheo.run, "_shear", broken)
    with pytest.raises(ValueError, match="a bug in the rebuild") as raised:
        load_checkpoint(checkpoint, config)
    assert not isinstance(raised.value, jamrheo.run.CheckpointError)


def no_space_left(*_):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_checkpoint_write_that_fails_with_enospc_leaves_the_previous_checkpoint_intact(tmp_path, monkeypatch):
    config = RunConfig(n=60, phi=0.6, rate=2e-2, strain=0.3, transient=0.1)
    checkpoint = tmp_path / "checkpoint.h5"
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    previous = checkpoint.read_bytes()
    state = load_checkpoint(checkpoint, config)
    state.simulation.advance(100, config.sampling_interval)  # a later state, to be saved over the previous one

    monkeypatch.setattr(jamrheo.io.os, "fsync", no_space_left)  # the disk fills while the new file is flushed
    with pytest.raises(OSError) as raised:
        save_checkpoint(checkpoint, config, state)
    assert raised.value.errno == errno.ENOSPC
    assert checkpoint.read_bytes() == previous
    assert sorted(path.name for path in tmp_path.iterdir()) == ["checkpoint.h5"]  # no temporary file left
    monkeypatch.undo()
    assert load_checkpoint(checkpoint, config).simulation.step == state.simulation.step - 100


def test_a_summary_is_never_replaced(tmp_path):
    target = tmp_path / "summary.json"
    jamrheo.io.write_json(target, {"run": 1}, replace=False)
    with pytest.raises(FileExistsError):
        jamrheo.io.write_json(target, {"run": 2}, replace=False)
    assert json.loads(target.read_text()) == {"run": 1}
    assert sorted(path.name for path in tmp_path.iterdir()) == ["summary.json"]
