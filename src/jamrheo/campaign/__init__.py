"""Campaigns: sweeps over model x phi x gamma x seed, stored in a signac workspace, run with Dask.

- ``spec``: the campaign file (``campaign.toml``), its schema and the state points it spans.
- ``store``: the signac store, state-point identity and physics version, the state of each job.
- ``locks``: the per-point and per-sweep file locks.
- ``sweep``: the Dask sweep, its task (``execute_point``) and its fault handling.
- ``results``: ``runs.csv`` and ``results.csv`` from the finished points.

See ``docs/campaigns.md``.
"""

from jamrheo.campaign.locks import RUNNING_LOCK, SWEEP_LOCK, exclusive_lock, lock_is_held, sweep_lock
from jamrheo.campaign.results import RESULTS_CSV, RESULTS_PARQUET, RUNS_CSV, RUNS_PARQUET, write_results
from jamrheo.campaign.spec import CampaignConfig, CampaignError, RateRange, point_cost, read_campaign_file
from jamrheo.campaign.store import (
    CHECKPOINT,
    FAILURE,
    SUMMARY,
    Campaign,
    CorruptFile,
    PointStatus,
    adopt_legacy_jobs,
    format_duration,
    job_state,
    load_campaign,
    point_statuses,
)
from jamrheo.campaign.sweep import MAX_RESUBMITS, SchedulerLost, SweepReport, execute_point, sweep, task_key

__all__ = [
    "CHECKPOINT",
    "FAILURE",
    "MAX_RESUBMITS",
    "RESULTS_CSV",
    "RESULTS_PARQUET",
    "RUNNING_LOCK",
    "RUNS_CSV",
    "RUNS_PARQUET",
    "SUMMARY",
    "SWEEP_LOCK",
    "Campaign",
    "CampaignConfig",
    "CampaignError",
    "CorruptFile",
    "PointStatus",
    "RateRange",
    "SchedulerLost",
    "SweepReport",
    "adopt_legacy_jobs",
    "exclusive_lock",
    "execute_point",
    "format_duration",
    "job_state",
    "load_campaign",
    "lock_is_held",
    "point_cost",
    "point_statuses",
    "read_campaign_file",
    "sweep",
    "sweep_lock",
    "task_key",
    "write_results",
]
