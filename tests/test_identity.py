"""State-point identity across code versions: resolved parameters, physics versions, stores of earlier versions."""

import json
from pathlib import Path

import h5py
import pytest

import jamrheo.config
from jamrheo.campaign import load_campaign, point_statuses
from jamrheo.campaign.store import job_state, read_checkpoint_header
from jamrheo.campaign.sweep import _checkpoint_is_stale
from jamrheo.config import PHYSICS_VERSION, RunConfig
from jamrheo.run import TIMING_FIELDS, load_checkpoint, simulate_state_point
from tiny_campaigns import TWO_POINTS, run_cli

CONFIG = RunConfig(n=60, phi=0.6, rate=2e-2, strain=0.3, transient=0.1)


def physics(summary: dict) -> dict:
    return {key: value for key, value in summary.items() if key not in TIMING_FIELDS}


def test_identity_writes_out_every_default_and_is_its_own_resolution():
    identity = CONFIG.identity()
    assert identity["dt"] == CONFIG.default_dt() and identity["skin"] == 0.1
    assert identity["sample_every"] == CONFIG.sampling_interval
    assert (identity["stiffness"], identity["exponent"]) == (100.0, 1.0)
    assert RunConfig(**identity).identity() == identity
    explicit = CONFIG.model_copy(update={"dt": CONFIG.default_dt(), "stiffness": 100.0})
    assert explicit.identity() == identity
    assert explicit.contact_model == CONFIG.contact_model  # preset values written out are still the preset


def checkpoint_of(config: RunConfig, path: Path) -> Path:
    """A checkpoint one chunk before the end (checkpoints after every chunk; the last one is left behind)."""
    simulate_state_point(config, progress=False, checkpoint=path, checkpoint_seconds=0.0)
    assert path.exists()
    return path


def test_a_changed_code_default_is_another_identity_and_its_checkpoint_is_refused(tmp_path, monkeypatch):
    checkpoint = checkpoint_of(CONFIG, tmp_path / "checkpoint.h5")
    before = CONFIG.identity()
    monkeypatch.setattr(jamrheo.config, "STEPS_PER_CONTACT", 40)  # as if a later version changed the default dt
    assert CONFIG.identity() != before and CONFIG.identity()["dt"] == pytest.approx(before["dt"] * 50 / 40)
    with pytest.raises(ValueError, match="other parameters \\(or other code defaults\\)"):
        load_checkpoint(checkpoint, CONFIG)


def test_a_checkpoint_of_another_physics_version_is_refused_with_what_to_do(tmp_path):
    checkpoint = checkpoint_of(CONFIG, tmp_path / "checkpoint.h5")
    header = read_checkpoint_header(checkpoint)
    # where the run stands, in strain: step x dt x rate against the transient and the production
    strain = header.step * CONFIG.time_step * CONFIG.rate
    assert header.progress is not None and header.progress.strain == pytest.approx(strain)
    one_step = CONFIG.time_step * CONFIG.rate  # the production is a whole number of steps
    assert (header.progress.transient, header.progress.production) == pytest.approx((0.1, 0.3), abs=one_step)
    assert header.progress.max_production is None and strain > 0.1  # left one chunk before the end: in production
    assert not header.stale and job_state(tmp_path) == (
        "pending", f"checkpoint at step {header.step}: strain {strain:.3g}: production {strain - 0.1:.3g} of 0.3")
    with h5py.File(checkpoint, "r+") as handle:
        assert int(handle.attrs["physics_version"]) == PHYSICS_VERSION
        assert int(handle.attrs["step"]) == header.step
        handle.attrs["physics_version"] = PHYSICS_VERSION + 1
    with pytest.raises(ValueError, match=f"physics version {PHYSICS_VERSION + 1}.*--recompute-stale"):
        load_checkpoint(checkpoint, CONFIG)
    assert read_checkpoint_header(checkpoint).stale and _checkpoint_is_stale(tmp_path)
    assert job_state(tmp_path) == ("pending", f"checkpoint of physics version {PHYSICS_VERSION + 1} (this is "
                                   f"{PHYSICS_VERSION}): --recompute-stale discards it")
    checkpoint.write_bytes(b"not HDF5")
    assert "is unreadable" in job_state(tmp_path)[1] and not _checkpoint_is_stale(tmp_path)


def test_a_format_2_checkpoint_of_unresolved_parameters_still_resumes_bit_for_bit(tmp_path):
    """Checkpoints written before identities (format 2) held the unresolved parameters and no physics version."""
    reference = simulate_state_point(CONFIG, progress=False)
    checkpoint = checkpoint_of(CONFIG, tmp_path / "checkpoint.h5")
    with h5py.File(checkpoint, "r+") as handle:
        handle.attrs["format"] = 2
        handle.attrs["config"] = json.dumps(CONFIG.model_dump(mode="json"), sort_keys=True)
        del handle.attrs["physics_version"]
    resumed = simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    assert physics(resumed.summary) == physics(reference.summary)


def make_legacy(job, drop=("target_error", "max_strain")) -> None:
    """Turn a finished job into what an earlier jamrheo wrote: unresolved state point without the fields added
    since (``drop``), summary inputs likewise, no physics version."""
    config = RunConfig(**job.cached_statepoint)
    legacy = {key: value for key, value in config.model_dump(mode="json").items() if key not in drop}
    legacy.update({"dt": None, "skin": None, "sample_every": None, "stiffness": None, "exponent": None})
    summary_path = Path(job.path) / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary["inputs"] = legacy
    del summary["physics_version"]
    summary_path.write_text(json.dumps(summary))
    job.statepoint = legacy  # signac moves the job to the id of its new state point


def test_jobs_of_an_earlier_version_are_found_again_then_adopted_by_the_sweep(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    assert run_cli("sweep", str(path), "--workers", "1", "--quiet").returncode == 0
    campaign = load_campaign(path)
    resolved_ids = sorted(job.id for _, job in campaign.jobs())
    before = {job.id: json.loads((Path(job.path) / "summary.json").read_text()) for _, job in campaign.jobs()}
    results_before = (campaign.root / "results.csv").read_text()
    for _, job in campaign.jobs():
        make_legacy(job)
    legacy_ids = sorted(job.id for job in campaign.project())
    assert not set(legacy_ids) & set(resolved_ids)

    # found in place (status never moves anything) ...
    statuses = point_statuses(campaign)
    assert [status.state for status in statuses] == ["done", "done"]
    assert sorted(status.job_id for status in statuses) == legacy_ids
    # ... then moved to their resolved state points by the sweep, which reruns nothing
    again = run_cli("sweep", str(path), "--workers", "1", "--quiet")
    assert again.returncode == 0 and "ran 0 point(s); 2/2 done" in again.stdout, again.stdout + again.stderr
    assert sorted(job.id for job in campaign.project()) == resolved_ids
    for _, job in campaign.jobs():
        summary = json.loads((Path(job.path) / "summary.json").read_text())
        assert summary["shear_stress"] == before[job.id]["shear_stress"]
    # the results table is the same as before, the legacy inputs resolved from what the runs recorded
    assert (campaign.root / "results.csv").read_text() == results_before


def test_points_of_another_physics_version_are_stale_kept_out_and_recomputed_on_request(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS)
    assert run_cli("sweep", str(path), "--workers", "1", "--quiet").returncode == 0
    campaign = load_campaign(path)
    (_, old), (_, current) = campaign.jobs()
    summary_path = Path(old.path) / "summary.json"
    original = json.loads(summary_path.read_text())
    summary_path.write_text(json.dumps({**original, "physics_version": PHYSICS_VERSION + 1}))

    status = run_cli("status", str(path)).stdout
    assert "done: 1  stale: 1" in status and f"computed by physics version {PHYSICS_VERSION + 1}" in status
    kept = run_cli("sweep", str(path), "--workers", "1", "--quiet")
    assert kept.returncode == 0 and "ran 0 point(s)" in kept.stdout and "--recompute-stale" in kept.stdout
    runs = (campaign.root / "runs.csv").read_text()
    assert current.id in runs and old.id not in runs  # the stale point is not mixed into the tables

    recomputed = run_cli("sweep", str(path), "--workers", "1", "--quiet", "--recompute-stale")
    assert recomputed.returncode == 0 and "ran 1 point(s); 2/2 done" in recomputed.stdout
    superseded = Path(old.path) / "superseded" / f"physics-v{PHYSICS_VERSION + 1}" / "summary.json"
    assert json.loads(superseded.read_text())["physics_version"] == PHYSICS_VERSION + 1
    recomputed_summary = json.loads(summary_path.read_text())
    assert recomputed_summary["physics_version"] == PHYSICS_VERSION
    assert physics(recomputed_summary) == physics(original)  # the same physics, computed again
    assert old.id in (campaign.root / "runs.csv").read_text()


def test_a_legacy_job_with_a_format_2_checkpoint_is_adopted_and_resumed_bit_for_bit(tmp_path):
    """The path the quick reproduction took: a job of an earlier version (unresolved state point) holding a format-2
    checkpoint is matched by its checkpoint, moved to its resolved state point by the sweep and resumed."""
    path = tmp_path / "campaign.toml"
    path.write_text(TWO_POINTS.replace("phi = [0.6, 0.62]", "phi = [0.6]"))
    campaign = load_campaign(path)
    ((config, job),) = campaign.jobs()
    reference = simulate_state_point(config, progress=False)
    checkpoint = checkpoint_of(config, Path(job.path) / "checkpoint.h5")
    unresolved = RunConfig(**{key: value for key, value in config.model_dump().items()
                              if key not in ("dt", "skin", "sample_every", "stiffness", "exponent", "drag")})
    legacy = {key: value for key, value in unresolved.model_dump(mode="json").items()
              if key not in ("dynamics", "dim", "drag", "target_error", "max_strain")}  # fields added since
    with h5py.File(checkpoint, "r+") as handle:
        handle.attrs["format"] = 2
        handle.attrs["config"] = json.dumps(legacy, sort_keys=True)
        del handle.attrs["physics_version"]
    resolved_id = job.id
    job.statepoint = legacy
    assert job.id != resolved_id and [status.job_id for status in point_statuses(campaign)] == [job.id]

    swept = run_cli("sweep", str(path), "--workers", "1", "--quiet")
    assert swept.returncode == 0 and "ran 1 point(s); 1/1 done" in swept.stdout, swept.stdout + swept.stderr
    ((_, adopted),) = campaign.jobs()
    assert adopted.id == resolved_id and sorted(job.id for job in campaign.project()) == [resolved_id]
    summary = json.loads((Path(adopted.path) / "summary.json").read_text())
    expected = json.loads(json.dumps(physics(reference.summary)))  # through JSON, as the file went
    assert physics(summary) == expected


def test_status_says_how_far_a_running_point_has_come_and_when_it_last_saved(tmp_path):
    """A running point's detail: who runs it, its strain against the transient and the production to come (from
    its last checkpoint) and that checkpoint's age."""
    import re

    from jamrheo.campaign.locks import RUNNING_LOCK, exclusive_lock

    checkpoint = checkpoint_of(CONFIG, tmp_path / "checkpoint.h5")
    in_transient = int(0.05 / (CONFIG.time_step * CONFIG.rate))  # strain 0.05 of the transient 0.1
    with h5py.File(checkpoint, "r+") as handle:
        handle.attrs["step"] = in_transient
    with exclusive_lock(tmp_path / RUNNING_LOCK, {"pid": 4242, "host": "node7"}) as taken:
        assert taken
        state, detail = job_state(tmp_path)
    assert state == "running"
    assert re.fullmatch(r"pid 4242 on node7; strain 0\.05: transient 0\.05 of 0\.1, then production 0\.3, "
                        r"checkpoint \d+ s ago", detail), detail


def test_strain_progress_reads_in_words():
    from jamrheo.campaign.store import StrainProgress

    assert StrainProgress(1.97, 1.0, 1.5, 2.5).describe() == "strain 1.97: production 0.97 of 1.5 (extensible to 2.5)"
    assert StrainProgress(2.6, 1.0, 2.5, 2.5).describe() == "strain 2.6: production 1.6 of 2.5"  # at the cap
    # a switch to the production step a fraction of a step past the transient's end is no production yet
    assert StrainProgress(1.0 + 1e-9, 1.0, 1.5, None).describe() == "strain 1: production 0 of 1.5"
