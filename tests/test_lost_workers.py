"""A sweep whose own local cluster has lost every worker replaces the cluster and goes on, and stops with one line
when the replacements lose theirs too (seen: nannies gone for good after repeated worker kills on a loaded CI
machine, and a scheduler that dropped both workers after missed heartbeats)."""

from __future__ import annotations

import importlib
import time
from pathlib import Path

import dask.distributed
import pytest

from jamrheo import io
from jamrheo.campaign import load_campaign, sweep
from jamrheo.campaign.spec import CampaignError
from jamrheo.campaign.store import FAILURE
from tiny_campaigns import TWO_POINTS

# the module, not the function of the same name that jamrheo.campaign exports
sweep_module = importlib.import_module("jamrheo.campaign.sweep")


def clusters_whose_first_ones_have_no_worker(monkeypatch, empty: int | None) -> list[int]:
    """Make the sweep's LocalCluster: the first ``empty`` clusters (all if None) without a worker, the others with
    one in-process worker; returns the list of worker counts of the clusters made, filled as they are made."""
    real_cluster = dask.distributed.LocalCluster
    made: list[int] = []

    def cluster(**options):
        n_workers = 0 if empty is None or len(made) < empty else 1
        made.append(n_workers)
        return real_cluster(**{**options, "n_workers": n_workers, "processes": False})

    monkeypatch.setattr(dask.distributed, "LocalCluster", cluster)
    monkeypatch.setattr(sweep_module, "NO_WORKERS_GRACE_SECONDS", 1.0)
    monkeypatch.setattr(sweep_module, "CLUSTER_POLL_SECONDS", 0.2)
    return made


def test_a_cluster_that_lost_every_worker_is_replaced_and_the_sweep_finishes(tmp_path, monkeypatch, capsys) -> None:
    made = clusters_whose_first_ones_have_no_worker(monkeypatch, empty=2)
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    report = sweep(load_campaign(path), progress=False)
    assert made == [0, 0, 1]
    assert report.done == 2 and not report.failed
    assert len(list((tmp_path / "workspace").glob("workspace/*/summary.json"))) == 2
    messages = capsys.readouterr().err
    assert "replaced by a new one (1 of at most 3); 2 unfinished points" in messages
    assert "replaced by a new one (2 of at most 3)" in messages


def test_a_sweep_whose_clusters_keep_no_worker_stops_and_says_how_to_resume(tmp_path, monkeypatch) -> None:
    made = clusters_whose_first_ones_have_no_worker(monkeypatch, empty=None)
    monkeypatch.setattr(sweep_module, "MAX_CLUSTER_REPLACEMENTS", 1)
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    started = time.monotonic()
    with pytest.raises(CampaignError, match=r"no worker for 1 s, 2 clusters in a row.*run the same command again"):
        sweep(load_campaign(path), progress=False)
    assert time.monotonic() - started < 60
    assert made == [0, 0]
    assert not list((tmp_path / "workspace").glob("workspace/*/summary.json"))


def test_a_failure_seen_before_a_replacement_is_reported_once_and_not_run_again(tmp_path, monkeypatch,
                                                                               capsys) -> None:
    """The first point fails (its failure.json written, as execute_point does), then the worker running the second
    one closes: the new cluster runs the second point only, and the first is one failure in the report, whether
    its answer reached the sweep before the worker went (``failed``) or went with it (found on disk). The progress
    bar of the new cluster goes on from the first cluster's count, to 2 of 2 points, not 1 of 1."""
    made = clusters_whose_first_ones_have_no_worker(monkeypatch, empty=0)
    real_execute = sweep_module.execute_point
    log = tmp_path / "calls.txt"  # Dask pickles the task function by value: its calls are counted on disk

    def execute_point(job_dir, *arguments):
        with log.open("a") as calls:
            calls.write(job_dir + "\n")
        count = len(log.read_text().splitlines())
        if count == 1:
            io.write_json(Path(job_dir) / FAILURE, {"reason": "injected failure"})
            return {"status": "failed", "reason": "injected failure"}
        if count == 2:  # the worker of the first cluster goes away before it runs the point: no answer comes
            worker = dask.distributed.get_worker()
            worker.loop.add_callback(worker.close)
            time.sleep(5)
            return {"status": "busy"}
        return real_execute(job_dir, *arguments)

    monkeypatch.setattr(sweep_module, "execute_point", execute_point)
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    report = sweep(load_campaign(path), workers=1, progress=True)
    bars = capsys.readouterr().err
    assert "| 2/2 [" in bars and "/1 [" not in bars
    calls = log.read_text().splitlines()
    assert made == [1, 1]
    assert len(calls) == 3 and calls[2] == calls[1] != calls[0]
    assert report.done == 1 and len(report.failed) == 1 and "injected failure" in report.failed[0]
    summaries = list((tmp_path / "workspace").glob("workspace/*/summary.json"))
    assert [summary.parent for summary in summaries] == [Path(calls[1])]
