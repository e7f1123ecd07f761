"""The sweep: every unfinished point of a campaign run as a Dask task, longest first, with a progress bar
(one per cluster: a replacement cluster's bar goes on counting from the points settled before).

Faults it survives (tests/test_campaign.py, tests/test_fault_injection.py): a killed worker (its point resumes
from its checkpoint, resubmitted up to MAX_RESUBMITS times beyond Dask's own retries), a duplicate task (the
point's lock and summary are checked again), a local cluster left without any worker (replaced by a new one,
MAX_CLUSTER_REPLACEMENTS times), a lost scheduler (one line, exit 2, a rerun resumes), a point that
fails (recorded, the others go on), a damaged file (reported by name, the point failed, ``--retry-failed``).
"""

from __future__ import annotations

import hashlib
import logging
import os
import socket
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.campaign.locks import RUNNING_LOCK, exclusive_lock, lock_is_held, sweep_lock
from jamrheo.campaign.results import write_results
from jamrheo.campaign.spec import CampaignError, point_cost
from jamrheo.campaign.store import (
    CHECKPOINT,
    FAILURE,
    SUMMARY,
    SUPERSEDED,
    Campaign,
    adopt_legacy_jobs,
    job_state,
    point_statuses,
    read_checkpoint_header,
    read_summary,
    summary_physics_version,
)
from jamrheo.config import PHYSICS_VERSION, RunConfig


def execute_point(
    job_dir: str, config_data: dict[str, Any], checkpoint_seconds: float, cores: int | None = None
) -> dict[str, Any]:
    """Run one state point in ``job_dir`` (the Dask task). Resumes from its checkpoint if there is one.

    ``cores``: the cores the point may use (its threads, ``RunConfig.threads_on``); default
    ``cores_per_task()``.

    Returns ``{"status": "done" | "failed" | "busy", ...}``; a blow-up, an unreadable checkpoint or a failed
    write is recorded in ``failure.json`` and returned, never raised, so the other points go on.
    """
    from jamrheo.run import run_state_point

    directory = Path(job_dir)
    config = RunConfig(**config_data)
    if (directory / SUMMARY).exists():
        return {"status": "done", "steps": 0, "job": directory.name}
    info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
    with exclusive_lock(directory / RUNNING_LOCK, info, wait_seconds=10.0) as taken:
        if not taken:
            return {"status": "busy", "job": directory.name}
        if (directory / SUMMARY).exists():  # finished by another task while this one waited for the lock
            return {"status": "done", "steps": 0, "job": directory.name}
        try:
            summary = run_state_point(config, directory, progress=False, checkpoint_seconds=checkpoint_seconds,
                                      cores=cores if cores is not None else cores_per_task())
        except Exception as error:  # any failure of this point is recorded and kept away from the others
            reason = f"{type(error).__name__}: {error}"
            try:
                io.write_json(directory / FAILURE, {
                    "reason": reason, "traceback": traceback.format_exc(), "time": time.time(), **info,
                })
            except OSError:  # the disk is full or gone: the returned reason still reaches the sweep
                pass
            return {"status": "failed", "reason": reason, "job": directory.name}
    return {"status": "done", "steps": summary["steps"], "job": directory.name}


def cores_per_task() -> int:
    """The cores of this process divided among the task slots of all Dask workers on its machine (all of them
    outside a worker). A sweep on a local cluster passes its own split (cores / workers) instead."""
    from jamrheo.run import available_cores

    try:
        from distributed import get_client, get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return available_cores()
    slots = max(1, int(worker.state.nthreads))
    try:  # `dask worker --nworkers K` starts K processes per machine: they share its cores
        host = worker.address.rsplit(":", 1)[0]
        workers = get_client().scheduler_info()["workers"]
        slots = max(slots, sum(int(info["nthreads"]) for address, info in workers.items()
                               if address.rsplit(":", 1)[0] == host))
    except Exception:  # the scheduler cannot be asked: count this worker's slots only
        pass
    return max(1, available_cores() // slots)


class SchedulerLost(ConnectionError):
    """The client lost its Dask scheduler in the middle of a sweep (its tasks were cancelled, not failed)."""


@dataclass
class SweepReport:
    ran: int
    done: int
    failed: list[str]
    skipped_failed: int
    results: Path
    skipped_stale: int = 0


def sweep(
    campaign: Campaign,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    recompute_stale: bool = False,
) -> SweepReport:
    """Run every point of ``campaign`` that is not finished, longest first, on Dask; write the results table.

    ``scheduler``: address of an existing Dask scheduler (``tcp://host:port``); default: a
    ``LocalCluster`` of ``workers`` single-threaded processes (default: one per core). ``retry_failed``: rerun
    failed points (and points with an unreadable summary) from scratch. ``recompute_stale``: rerun points computed
    by another physics version, their old results moved to ``superseded/physics-vN/`` in the job's directory.
    Jobs of earlier jamrheo versions are first moved to their resolved state points (``store.adopt_legacy_jobs``).
    """
    from jamrheo.run import available_cores

    root = campaign.root
    with sweep_lock(root):
        adopt_legacy_jobs(campaign)
        todo = []
        skipped_failed = skipped_stale = 0
        for config, job in campaign.jobs():
            directory = Path(job.path)
            state, _ = job_state(directory)
            if state == "done":
                continue
            if state == "stale":
                if not recompute_stale:
                    skipped_stale += 1
                    continue
                _supersede(directory)
            elif state == "failed":
                if not retry_failed:
                    skipped_failed += 1
                    continue
                _set_aside_for_retry(directory)
            elif _checkpoint_is_stale(directory):  # a checkpoint of other physics or rule cannot be continued
                if not recompute_stale:
                    skipped_stale += 1
                    continue
                (directory / CHECKPOINT).unlink()
            todo.append((config, directory))
        todo.sort(key=lambda item: point_cost(item[0]), reverse=True)
        failed: dict[Path, str] = {}  # a failed point's directory -> its line in the report
        if todo:
            # dask's logging config gives some distributed.* loggers levels of their own: quiet each of them
            distributed_logs = [logging.getLogger(name) for name in ("distributed", "distributed.client",
                                                                     "distributed.core", "distributed.comm")]
            log_levels = [log.level for log in distributed_logs]
            try:
                if scheduler is not None:
                    _run_on_scheduler(scheduler, todo, campaign.config.checkpoint_seconds, progress,
                                      distributed_logs, failed)
                else:
                    _run_on_local_clusters(workers or os.cpu_count() or 1, todo,
                                           campaign.config.checkpoint_seconds, progress, available_cores(), failed)
            finally:
                for log, level in zip(distributed_logs, log_levels, strict=True):
                    log.setLevel(level)
        results = write_results(campaign)
    done = sum(1 for status in point_statuses(campaign) if status.state == "done")
    return SweepReport(len(todo), done, list(failed.values()), skipped_failed, results, skipped_stale)


def _run_on_scheduler(
    scheduler: str, todo: list[tuple[RunConfig, Path]], checkpoint_seconds: float,
    progress: bool, distributed_logs: list[logging.Logger], failed: dict[Path, str],
) -> None:
    """Run ``todo`` on an existing scheduler (its workers come and go at the cluster's will: no watch on them)."""
    from dask.distributed import Client

    try:
        client = Client(scheduler, timeout="30s")
    except (OSError, TimeoutError) as error:
        raise CampaignError(f"--scheduler: cannot reach the Dask scheduler at {scheduler} "
                            f"({type(error).__name__}); is it running?") from None
    # a remote scheduler that goes away makes the client log a traceback per reconnection attempt; the sweep
    # reports the loss itself, in one line (SchedulerLost below)
    for log in distributed_logs:
        log.setLevel(logging.CRITICAL)
    try:
        _run_points(client, todo, checkpoint_seconds, progress, None, failed)
    except SchedulerLost:
        raise CampaignError(
            f"lost the connection to the Dask scheduler at {scheduler}: finished points are kept and unfinished "
            "ones resume from their checkpoints; run the same command again"
        ) from None
    finally:
        client.close()


def _run_on_local_clusters(
    n_workers: int, todo: list[tuple[RunConfig, Path]],
    checkpoint_seconds: float, progress: bool, cores: int, failed: dict[Path, str],
) -> None:
    """Run ``todo`` on a local cluster of ``n_workers`` one-thread processes sharing ``cores``; a cluster that has
    had no worker for NO_WORKERS_GRACE_SECONDS is replaced by a new one (MAX_CLUSTER_REPLACEMENTS times at most)
    and the unfinished points go on there from their checkpoints.

    Why: a nanny normally restarts its killed worker, but races in distributed can leave it closed for good
    (dask/distributed#7312, #6426, #8537); seen in this project's fault-injection test on a loaded CI machine,
    where both nannies of a sweep were gone after eight worker kills."""
    from dask.distributed import Client, LocalCluster

    points_in_all = len(todo)
    for replacement in range(MAX_CLUSTER_REPLACEMENTS + 1):
        cluster = LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True,
            # the scheduler serves HTTP even without a dashboard; a free port (":0") keeps two sweeps on one
            # machine from warning about port 8787
            dashboard_address=":0",
            # CRITICAL, not ERROR: on a slow machine a worker whose heartbeat is in flight when the cluster closes
            # logs "Failed to communicate with scheduler during heartbeat" with a traceback (dask/distributed#7105),
            # harmless but read as a crash; the sweep reports every point's outcome (and lost workers) itself
            silence_logs=logging.CRITICAL,
        )
        try:
            client = Client(cluster)
            try:
                # the local workers share this machine's cores
                _run_points(client, todo, checkpoint_seconds, progress, max(1, cores // n_workers), failed,
                            NO_WORKERS_GRACE_SECONDS, points_in_all - len(todo))
                return
            finally:
                client.close()
        except WorkersLost:
            if replacement == MAX_CLUSTER_REPLACEMENTS:
                raise CampaignError(
                    f"the local Dask cluster has had no worker for {NO_WORKERS_GRACE_SECONDS:.0f} s, "
                    f"{MAX_CLUSTER_REPLACEMENTS + 1} clusters in a row (their workers were dropped and not "
                    "replaced): finished points are kept and unfinished ones resume from their checkpoints; run "
                    "the same command again"
                ) from None
        except SchedulerLost:
            raise CampaignError(
                "lost the connection to the Dask scheduler of the local cluster: finished points are kept and "
                "unfinished ones resume from their checkpoints; run the same command again"
            ) from None
        finally:
            _close_quietly(cluster)
        todo = _unfinished(todo, failed)
        if not todo:
            return
        print(f"the local Dask cluster has had no worker for {NO_WORKERS_GRACE_SECONDS:.0f} s: replaced by a new "
              f"one ({replacement + 1} of at most {MAX_CLUSTER_REPLACEMENTS}); {len(todo)} unfinished points go on "
              "from their checkpoints", file=sys.stderr)


def _unfinished(todo: list[tuple[RunConfig, Path]], failed: dict[Path, str]) -> list[tuple[RunConfig, Path]]:
    """The points of ``todo`` still to run after a cluster was lost. A point failed on disk whose outcome never
    reached the sweep (its worker died after writing failure.json) is added to ``failed``; one already in
    ``failed`` is not run again, though it may have left no failure.json (a KilledWorker, a failed write)."""
    remaining = []
    for config, directory in todo:
        if directory in failed:
            continue
        state, detail = job_state(directory)
        if state == "failed":
            failed[directory] = f"{_point_label(config)}: {detail}"
        elif state != "done":
            remaining.append((config, directory))
    return remaining


def _close_quietly(cluster: Any) -> None:
    """Close a local cluster; one whose nannies are broken (the reason for a replacement) may fail to close
    cleanly, which must hide neither the sweep's own outcome nor its next cluster."""
    try:
        cluster.close(timeout=30)
    except Exception as error:
        print(f"(the local Dask cluster did not close cleanly: {type(error).__name__}: {error})",
              file=sys.stderr)


def _point_label(config: RunConfig) -> str:
    """A point as the sweep's messages name it."""
    return f"{config.model} phi={config.phi} rate={config.rate:g} seed={config.seed}"


def _supersede(directory: Path) -> None:
    """Move a stale point's results out of the way (kept, not deleted) so that it is computed again."""
    version = summary_physics_version(read_summary(directory))
    # stale at this physics version: its step came from an earlier form of the overlap rule (job_state)
    target = directory / SUPERSEDED / (f"physics-v{version}" if version != PHYSICS_VERSION else "earlier-dt-rule")
    target.mkdir(parents=True, exist_ok=True)
    for name in (SUMMARY, "timeseries.h5", "trajectory.gsd", CHECKPOINT, FAILURE):
        if (directory / name).exists():
            os.replace(directory / name, target / name)


def _set_aside_for_retry(directory: Path) -> None:
    """Clear a failed point for a rerun from scratch; an unreadable summary is kept under another name."""
    if (directory / SUMMARY).exists():
        os.replace(directory / SUMMARY, directory / f"{SUMMARY}.unreadable-{int(time.time())}")
    (directory / FAILURE).unlink(missing_ok=True)
    (directory / CHECKPOINT).unlink(missing_ok=True)


def _checkpoint_is_stale(directory: Path) -> bool:
    if not (directory / CHECKPOINT).exists():
        return False
    try:
        return read_checkpoint_header(directory / CHECKPOINT).stale
    except io.UNREADABLE_HDF5_ERRORS:  # loading it in the worker fails the point, naming the file
        return False


def task_key(job_directory: Path) -> str:
    """Dask key of a point's task: its job id and its store, so that two campaigns with identical state points
    (same job ids) sharing one scheduler never have their tasks taken for one another."""
    store = hashlib.sha1(str(job_directory.resolve().parent).encode()).hexdigest()[:12]
    return f"jamrheo-point-{store}-{job_directory.name}"


#: How long a sweep on its own local cluster waits with no worker left before it replaces the cluster (a nanny
#: restarts a killed worker in seconds; one that has not come back in a minute is gone for good).
NO_WORKERS_GRACE_SECONDS = 60.0
#: How often a sweep replaces a local cluster that lost every worker before it stops and asks for a rerun.
MAX_CLUSTER_REPLACEMENTS = 3
#: How often the sweep looks at the cluster while no point finishes.
CLUSTER_POLL_SECONDS = 10.0


class WorkersLost(RuntimeError):
    """The sweep's local cluster has had no worker for NO_WORKERS_GRACE_SECONDS."""


#: How often a point whose worker died (Dask's KilledWorker, after its allowed failures) is submitted again:
#: it resumes from its checkpoint, so a resubmission costs at most checkpoint_seconds of work.
MAX_RESUBMITS = 3


def _run_points(
    client: Any, todo: list[tuple[RunConfig, Path]], checkpoint_seconds: float, progress: bool, cores: int | None,
    failed: dict[Path, str], no_workers_grace: float | None = None, points_before: int = 0,
) -> None:
    """Submit every point and collect the outcomes, the failed points added to ``failed`` (directory -> report
    line) as they come, so that they are kept when the run stops early; ``no_workers_grace`` (seconds; None: never)
    stops it with ``WorkersLost`` once the cluster has had no worker for that long while points are still to run.
    ``points_before``: points of the same sweep settled on an earlier cluster, so that the progress bar of a
    replacement cluster goes on from them rather than start again at 0 of what is left."""
    from dask.distributed import KilledWorker, wait
    from distributed.client import FutureCancelledError, FuturesCancelledError
    from tqdm import tqdm

    total_cost = sum(point_cost(config) for config, _ in todo)
    futures: dict[Any, tuple[RunConfig, Path, int]] = {}

    def submit(config: RunConfig, directory: Path, attempt: int, priority: int) -> Any:
        key = task_key(directory) + (f"-resubmit-{attempt}" if attempt else "")
        future = client.submit(execute_point, str(directory), config.model_dump(mode="json"), checkpoint_seconds,
                               cores, key=key, pure=False, priority=priority)
        futures[future] = (config, directory, attempt)
        return future

    for rank, (config, directory) in enumerate(todo):
        submit(config, directory, 0, len(todo) - rank)
    done_cost = 0.0
    start = time.monotonic()
    pending = set(futures)
    workers_seen = time.monotonic()

    def watch_workers() -> None:
        """Raise WorkersLost once the cluster has had no worker for ``no_workers_grace`` seconds."""
        nonlocal workers_seen
        if no_workers_grace is None:
            return
        if client.scheduler_info().get("workers"):
            workers_seen = time.monotonic()
        elif time.monotonic() - workers_seen > no_workers_grace:
            raise WorkersLost

    def finished() -> Any:
        """The next finished future; meanwhile, the watch for a cluster that has lost all its workers."""
        nonlocal pending
        while True:
            try:
                done, pending = wait(pending, timeout=CLUSTER_POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            except FuturesCancelledError:  # handled one by one below; all of them when the scheduler is gone
                if client.status != "running":
                    raise SchedulerLost from None
                done = {future for future in pending if future.done()}
                pending -= done
            if done:
                first, *others = done
                pending |= set(others)
                return first
            watch_workers()

    with tqdm(total=points_before + len(todo), initial=points_before, unit="point", disable=not progress,
              desc="sweep") as bar:
        while pending:
            future = finished()
            config, directory, attempt = futures.pop(future)
            try:
                outcome = future.result(timeout=CLUSTER_POLL_SECONDS)
            except TimeoutError:
                # finished, but its result went with its worker before it was fetched: Dask computes it again
                # (the point is done or resumes from its checkpoint), on a worker that may never come
                futures[future] = (config, directory, attempt)
                pending.add(future)
                watch_workers()
                continue
            except FutureCancelledError:
                if client.status != "running":  # the scheduler is gone: every task is cancelled, none failed
                    raise SchedulerLost from None
                outcome = {"status": "failed", "reason": "its task was cancelled"}
            except KilledWorker as error:  # its worker died too often: not a failure of the point itself
                if attempt < MAX_RESUBMITS:
                    print(f"resubmitted (its worker died; it resumes from its checkpoint): {_point_label(config)}",
                          file=sys.stderr)
                    pending.add(submit(config, directory, attempt + 1, 0))
                    continue
                outcome = {"status": "failed", "reason": f"KilledWorker {MAX_RESUBMITS + 1} times: {error}"}
            except Exception as error:  # the task itself died in another way
                outcome = {"status": "failed", "reason": f"{type(error).__name__}: {error}"}
            if outcome["status"] == "busy":
                print(f"skipped (another process is running it): {_point_label(config)}", file=sys.stderr)
            elif outcome["status"] != "done":
                failed[directory] = f"{_point_label(config)}: {outcome.get('reason', outcome['status'])}"
            done_cost += point_cost(config)
            elapsed = time.monotonic() - start
            remaining = (total_cost - done_cost) / (done_cost / elapsed) if done_cost > 0 else float("nan")
            running = sum(1 for _, directory in todo if lock_is_held(directory / RUNNING_LOCK))
            bar.set_postfix_str(
                f"running {running}, failed {len(failed)}, ETA {remaining / 60:.1f} min at the measured speed"
            )
            bar.update(1)
