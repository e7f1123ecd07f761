"""A campaign's signac store: one job per state point, found by the point's identity, and the state of each job.

Identity. A point's signac state point is ``RunConfig.identity()``: every parameter resolved (dt, skin,
sampling interval, stiffness and exponent written out), so that a change of a code default gives other jobs
instead of silently resuming old checkpoints under new physics. The physics version
(``config.PHYSICS_VERSION``) is not part of the identity but is recorded in every checkpoint and summary: a
point computed by another physics version is ``stale``: ``status`` shows it, the results tables leave it out,
and ``sweep --recompute-stale`` computes it again.

Jobs written by earlier versions of jamrheo (state points with unresolved defaults, or without a field added
since) are found again: a job whose state point is not in resolved form is matched by the identity of what it
holds (its summary: the dt, skin and sampling interval it recorded; its checkpoint: the configuration stored
in it; an empty job: its state point with today's defaults), and ``adopt_legacy_jobs`` (run by ``sweep``
under its lock) moves it to its resolved state point. A legacy job that matches no point is left alone.

Files of a job: ``checkpoint.h5`` while it runs, then ``timeseries.h5`` and ``summary.json`` (present = done),
or ``failure.json`` (failed, with the reason); ``.running.lock`` while a process runs it.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError

from jamrheo import io
from jamrheo.campaign.locks import RUNNING_LOCK, lock_is_held
from jamrheo.campaign.spec import CampaignConfig, CampaignError, read_campaign_file
from jamrheo.config import PHYSICS_VERSION, UNRECORDED_PHYSICS_VERSION, RunConfig

SUMMARY = io.SUMMARY_FILE
FAILURE = "failure.json"
CHECKPOINT = io.CHECKPOINT_FILE
#: Stale results (of another physics version, or of an earlier overlap time-step rule) go here, in the job's
#: directory, when ``--recompute-stale`` reruns a point.
SUPERSEDED = "superseded"


class CorruptFile(CampaignError):
    """A file of the store cannot be read; the message names it and says what to do."""


def read_json(path: Path, remedy: str) -> dict[str, Any]:
    """``path`` parsed as a JSON object, or ``CorruptFile`` naming it and the ``remedy``."""
    try:
        payload = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise CorruptFile(f"{path}: unreadable ({type(error).__name__}: {error}); {remedy}") from None
    if not isinstance(payload, dict):
        raise CorruptFile(f"{path}: not a JSON object; {remedy}")
    return payload


SUMMARY_REMEDY = "run the sweep with --retry-failed to compute the point again (or delete the file)"


def read_summary(directory: Path) -> dict[str, Any]:
    return read_json(directory / SUMMARY, SUMMARY_REMEDY)


def summary_physics_version(summary: dict[str, Any]) -> int:
    """The physics version of a summary; summaries written before versions were recorded are version 1."""
    return int(summary.get("physics_version", UNRECORDED_PHYSICS_VERSION))


#: Inputs that a resolved summary holds and an unresolved one (written before identities) may lack.
RECORDED_RESOLUTION = ("dt", "skin", "sample_every")


def summary_identity(summary: dict[str, Any]) -> dict[str, Any]:
    """The identity of the run a summary describes: its ``inputs`` when they were written resolved; else (summaries
    of earlier versions hold the unresolved inputs, so today's defaults must not be used for them) the inputs with
    the dt, skin and sampling interval the run recorded. Resolved inputs come first because the recorded values can
    be the production's rather than the inputs' (``dt_rule = "overlap"``)."""
    inputs = summary["inputs"]
    if all(inputs.get(key) is not None for key in RECORDED_RESOLUTION):
        return RunConfig(**inputs).identity()
    recorded = {key: summary[key] for key in RECORDED_RESOLUTION}
    return RunConfig(**{**summary["inputs"], **recorded}).identity()


def checkpoint_identity(path: Path) -> tuple[dict[str, Any], int]:
    """The identity and physics version a checkpoint was written for (format 2, before identities, held the
    unresolved inputs and was written by physics version 1)."""
    import h5py

    with h5py.File(path, "r") as handle:
        stored = json.loads(handle.attrs["config"])
        version = int(handle.attrs.get("physics_version", UNRECORDED_PHYSICS_VERSION))
    return RunConfig(**stored).identity(), version


#: Why a result or checkpoint of this physics version is stale all the same (``time_step.rule_changed``).
RULE_CHANGED = ("its production step came from an earlier form of the overlap time-step rule (dt_rule = overlap; "
                "CHANGELOG)")


def summary_rule_changed(summary: dict[str, Any]) -> bool:
    """Whether an overlap-rule run's recorded step is not the one today's rule sets from its recorded overlap
    (False when the summary lacks what it takes to tell: a damaged summary is reported where it is read)."""
    if summary.get("inputs", {}).get("dt_rule") != "overlap" or "dt_overlap_observed" not in summary:
        return False
    from jamrheo.time_step import OverlapTimeStep, rule_changed

    try:
        taken = OverlapTimeStep(float(summary["dt_overlap_observed"]), float(summary["dt_overlap_set"]),
                                float(summary["dt"]), bool(summary["dt_capped"]))
        return rule_changed(RunConfig(**summary_identity(summary)), taken, 0.5 / int(summary["transient_steps"]))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):  # pydantic's ValidationError is a ValueError
        return False


@dataclass(frozen=True)
class StrainProgress:
    """How far a run has come, in strain: ``strain`` so far, of a ``transient`` and a production of
    ``production`` (the current target, extensions included), which ``target_error`` may extend up to
    ``max_production`` (None: no extension)."""

    strain: float
    transient: float
    production: float
    max_production: float | None

    def describe(self) -> str:
        """E.g. "strain 1.97: production 0.97 of 1.5 (extensible to 2.5)"; in the transient, its share and then the
        production to come."""
        extensible = self.max_production is not None and self.max_production > self.production * (1 + 1e-9)
        production = f"{self.production:.3g}" + (f" (extensible to {self.max_production:g})" if extensible else "")
        if self.strain < self.transient:
            return (f"strain {self.strain:.3g}: transient {self.strain:.3g} of {self.transient:g}, then production "
                    f"{production}")
        # an overlap-rule run switches at the transient's end to within a step: none of that shows as production
        done = self.strain - self.transient if self.strain - self.transient > 1e-6 * self.production else 0.0
        return f"strain {self.strain:.3g}: production {done:.3g} of {production}"


def _strain_progress(attributes: dict[str, Any]) -> StrainProgress | None:
    """From a checkpoint's attributes: the step times the step it is counted in (the production step once an
    overlap-rule run has switched, ``production_dt``) times the rate."""
    try:
        config = json.loads(attributes["config"])
        step = float(attributes.get("production_dt", config["dt"]))
        rate = float(config["rate"])
        max_strain = config.get("max_strain")
        return StrainProgress(strain=int(attributes["step"]) * step * rate, transient=float(config["transient"]),
                              production=int(attributes["production_steps"]) * step * rate,
                              max_production=None if max_strain is None else float(max_strain))
    except (KeyError, TypeError, ValueError, OverflowError):
        return None


@dataclass(frozen=True)
class CheckpointHeader:
    """What ``status`` and ``sweep`` need of a checkpoint, read in one opening of the file."""

    step: int
    physics_version: int
    #: the step count is in production's step numbering (the run passed its overlap-rule switch)
    production_numbering: bool
    #: it holds an overlap-rule step that today's rule would not set (``time_step.rule_changed``)
    rule_changed: bool
    #: where the run stands, in strain (None where the checkpoint's configuration cannot be read)
    progress: StrainProgress | None = None

    @property
    def stale(self) -> bool:
        """It cannot be continued: other physics, or an earlier overlap rule."""
        return self.physics_version != PHYSICS_VERSION or self.rule_changed


def read_checkpoint_header(path: Path) -> CheckpointHeader:
    """The header of a checkpoint; one of ``io.UNREADABLE_HDF5_ERRORS`` for an unreadable one, or one
    without a readable step or physics version (loading it then fails the point with the reason). A stored
    overlap step or configuration that cannot be read back counts as no rule change: loading reports it."""
    import h5py

    from jamrheo.time_step import OverlapTimeStep, rule_changed

    with h5py.File(path, "r") as handle:
        attributes = dict(handle.attrs)
    changed = False
    if "overlap_step" in attributes:
        try:
            taken = OverlapTimeStep(**json.loads(attributes["overlap_step"]))
            changed = rule_changed(RunConfig(**json.loads(attributes["config"])), taken)
        except (KeyError, TypeError, ValueError):  # pydantic's ValidationError is a ValueError
            changed = False
    return CheckpointHeader(step=int(attributes["step"]),
                            physics_version=int(attributes.get("physics_version", UNRECORDED_PHYSICS_VERSION)),
                            production_numbering="production_dt" in attributes, rule_changed=changed,
                            progress=_strain_progress(attributes))


def _identity_key(identity: dict[str, Any]) -> str:
    return json.dumps(identity, sort_keys=True)


def _held_identity(job: Any) -> dict[str, Any] | None:
    """What a job of a legacy state point holds, as an identity; None when it cannot be told."""
    directory = Path(job.path)
    try:
        if (directory / SUMMARY).exists():
            return summary_identity(read_summary(directory))
        if (directory / CHECKPOINT).exists():
            return checkpoint_identity(directory / CHECKPOINT)[0]
        return RunConfig(**job.cached_statepoint).identity()
    except io.UNREADABLE_HDF5_ERRORS:  # CampaignError is a RuntimeError, pydantic's ValidationError a ValueError
        return None


class _QuietSignac:
    """signac logs a damaged state point file before raising; the store reports it in one line of its own."""

    def __enter__(self) -> None:
        self.logger = logging.getLogger("signac")
        self.level = self.logger.level
        self.logger.setLevel(logging.CRITICAL)

    def __exit__(self, *_: object) -> None:
        self.logger.setLevel(self.level)


def _legacy_jobs(project: Any) -> dict[str, Any]:
    """Jobs whose state point is not a resolved identity, keyed by the identity of what they hold."""
    from signac.errors import JobsCorruptedError

    found = {}
    for job in project:
        try:
            with _QuietSignac():
                statepoint = dict(job.cached_statepoint)
        except (JobsCorruptedError, OSError, ValueError):  # reported by ``jobs`` if it is one of the campaign's
            continue
        try:
            canonical = RunConfig(**statepoint).identity() == statepoint
        except (ValidationError, TypeError):
            canonical = False
        if not canonical:
            held = _held_identity(job)
            if held is not None:
                found[_identity_key(held)] = job
    return found


@dataclass
class Campaign:
    """A loaded campaign: its file, validated contents and signac store."""

    path: Path
    config: CampaignConfig

    @property
    def root(self) -> Path:
        return (self.path.parent / self.config.workspace).resolve()

    def project(self) -> Any:
        import signac

        self.root.mkdir(parents=True, exist_ok=True)
        try:
            return signac.init_project(str(self.root))
        except Exception as error:  # signac raises several types for a damaged project file
            raise CampaignError(f"{self.root}: the signac store cannot be opened ({type(error).__name__}: "
                                f"{error}); repair or remove its signac.rc / .signac folder") from None

    def jobs(self) -> list[tuple[RunConfig, Any]]:
        """(resolved config, signac job) of every point, a legacy job standing in for a point it matches."""
        from signac.errors import JobsCorruptedError

        project = self.project()
        legacy = _legacy_jobs(project)
        pairs = []
        for point in self.config.state_points():
            resolved = point.resolved()
            identity = point.identity()
            job = project.open_job(identity)
            stand_in = legacy.get(_identity_key(identity))
            if stand_in is not None and not _holds_anything(Path(job.path)):
                pairs.append((resolved, stand_in))
            else:
                try:
                    with _QuietSignac():
                        pairs.append((resolved, job.init()))
                except (JobsCorruptedError, OSError, ValueError) as error:
                    raise CorruptFile(f"{job.path}: its signac state point file is damaged ({type(error).__name__}); "
                                      "delete that directory (the point is computed again)") from None
        return pairs


def _holds_anything(directory: Path) -> bool:
    return any((directory / name).exists() for name in (SUMMARY, CHECKPOINT, FAILURE))


def adopt_legacy_jobs(campaign: Campaign) -> int:
    """Move every legacy job that matches a point of ``campaign`` to the point's resolved state point; returns how
    many moved. Run under the sweep lock; a job whose ``.running.lock`` is held (a task of an earlier sweep still
    running on a cluster) is left where it is until a later sweep."""
    import shutil

    project = campaign.project()
    legacy = _legacy_jobs(project)
    moved = 0
    for point in campaign.config.state_points():
        identity = point.identity()
        job = legacy.get(_identity_key(identity))
        if job is None or lock_is_held(Path(job.path) / RUNNING_LOCK):  # a task still writes there: not now
            continue
        target = project.open_job(identity)
        if Path(target.path).exists():
            if _holds_anything(Path(target.path)):
                continue  # both hold work: keep the resolved one, leave the legacy job for the user to inspect
            shutil.rmtree(target.path)
        job.statepoint = identity  # signac's reset: moves the directory to the new id, keys not in identity dropped
        moved += 1
    return moved


def load_campaign(path: Path | str) -> Campaign:
    """Read and validate ``campaign.toml``; every bad field is reported by name."""
    path = Path(path)
    return Campaign(path, read_campaign_file(path))


PointState = Literal["done", "stale", "running", "pending", "failed"]


@dataclass
class PointStatus:
    """``state``: done (a summary of this physics version), stale (a summary of another physics version),
    running, pending (maybe with a checkpoint), failed (its failure, or an unreadable file, in ``detail``)."""

    job_id: str
    config: RunConfig
    state: PointState
    detail: str


def job_state(directory: Path) -> tuple[PointState, str]:
    """The state of one job directory and a one-line detail; never raises for a damaged file."""
    if (directory / SUMMARY).exists():
        try:
            summary = read_summary(directory)
            version = summary_physics_version(summary)
        except CorruptFile as error:
            return "failed", str(error)
        if version != PHYSICS_VERSION:
            return "stale", (f"computed by physics version {version}, this is {PHYSICS_VERSION}: left out of the "
                             "results; sweep --recompute-stale computes it again")
        if summary_rule_changed(summary):
            return "stale", f"{RULE_CHANGED}: left out of the results; sweep --recompute-stale computes it again"
        return "done", ""
    if lock_is_held(directory / RUNNING_LOCK):
        return "running", _running_detail(directory)
    if (directory / FAILURE).exists():
        try:
            return "failed", str(read_json(directory / FAILURE, "")["reason"])
        except (CorruptFile, KeyError):
            return "failed", f"{directory / FAILURE} is unreadable; --retry-failed reruns the point"
    if (directory / CHECKPOINT).exists():
        return "pending", _checkpoint_detail(directory / CHECKPOINT)
    return "pending", ""


def point_statuses(campaign: Campaign) -> list[PointStatus]:
    return [PointStatus(job.id, config, *job_state(Path(job.path))) for config, job in campaign.jobs()]


def _running_detail(directory: Path) -> str:
    """Who runs the point and, from its last checkpoint, how far it has come and how long ago that was saved."""
    try:
        info = json.loads((directory / RUNNING_LOCK).read_text())
        who = f"pid {info['pid']} on {info['host']}"
    except (OSError, ValueError, KeyError):
        who = ""
    checkpoint = directory / CHECKPOINT
    try:
        header = read_checkpoint_header(checkpoint)
        age = time.time() - checkpoint.stat().st_mtime
    except io.UNREADABLE_HDF5_ERRORS:  # none yet, replaced meanwhile, or damaged
        return who
    if header.progress is None:
        return who
    saved = f"checkpoint {format_duration(max(age, 0.0))} ago"  # a file time a little ahead of this clock reads 0 s
    return "; ".join(part for part in (who, f"{header.progress.describe()}, {saved}") if part)


def format_duration(seconds: float) -> str:
    """A duration for people: seconds below 90 s, minutes below 90 min, else hours; "?" when not finite."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _checkpoint_detail(path: Path) -> str:
    try:
        header = read_checkpoint_header(path)
    except io.UNREADABLE_HDF5_ERRORS:
        return f"{path} is unreadable: the sweep will fail the point; --retry-failed starts it again from scratch"
    if header.physics_version != PHYSICS_VERSION:
        return (f"checkpoint of physics version {header.physics_version} (this is {PHYSICS_VERSION}): "
                "--recompute-stale discards it")
    if header.rule_changed:
        return f"checkpoint whose {RULE_CHANGED.removeprefix('its ')}: --recompute-stale discards it"
    numbering = " (in production's step numbering)" if header.production_numbering else ""
    progress = f": {header.progress.describe()}" if header.progress is not None else ""
    return f"checkpoint at step {header.step}{numbering}{progress}"
