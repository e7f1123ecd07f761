"""``jamrheo reproduce``: preset → campaign → sweep → analysis → static packings → claims → Figs. 1–5 → report.

``plan_reproduction`` checks everything (preset, models, workers, scheduler reachability, the output directory)
and writes nothing; ``run_reproduction`` then does the work; ``reproduce`` is both. Run again on the same
directory, it continues where it stopped: finished points are never rerun (the campaign store guarantees it),
unfinished ones resume from their checkpoints, the static packings come from their cache, and the analysis,
claims, figures and report are redone from the complete table.

The output directory ``DIR`` holds:

- ``campaign.toml``: the preset's campaign (``jamrheo sweep`` / ``status`` accept it); ``workspace/``: its store;
- ``reproduce.json``: the preset, its options and one entry per session (start, wall seconds, points run);
- ``results.csv``: the campaign's results table (a copy of ``workspace/results.csv``);
- ``exponents.json``, ``exponents.csv``: the analysis (``jamrheo.analysis.analyze``);
- ``static_pressure.json``: the FIRE packings of claim 5 (a cache);
- ``claims.json``, ``claims.md``: the claims and their verdicts; ``figures/fig1.png`` … ``fig5.pdf``; ``report.html``.
"""

from __future__ import annotations

import html
import json
import math
import os
import shutil
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import version
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.campaign import (
    RESULTS_CSV,
    SUMMARY,
    SWEEP_LOCK,
    SweepReport,
    adopt_legacy_jobs,
    format_duration,
    job_state,
    load_campaign,
    lock_is_held,
    sweep,
    sweep_lock,
)
from jamrheo.config import RunConfig
from jamrheo.reproduce.claims import Claim, ClaimInputs, claims_html, claims_json, claims_markdown, evaluate_claims
from jamrheo.reproduce.figures import paper_figures
from jamrheo.reproduce.overdamped_claims import evaluate_overdamped_claims
from jamrheo.reproduce.presets import (
    MODELS,
    Preset,
    ReproduceError,
    campaign_toml,
    estimate_cost,
    load_preset,
    point_seconds,
)
from jamrheo.reproduce.static_pressure import StaticExponent, fit_static_exponent, measure_static_pressure

CAMPAIGN_FILE = "campaign.toml"
STATE_FILE = "reproduce.json"
STATE_FORMAT = 1
STATIC_CACHE = "static_pressure.json"
#: seconds to wait for a Dask scheduler before calling it unreachable
SCHEDULER_TIMEOUT = 10.0
#: seconds between two looks at the store by the progress bar
POLL_SECONDS = 2.0
#: seconds between two records of a sitting's elapsed time in ``reproduce.json``, so that a sitting stopped from
#: outside (a killed process, the end of a shell session) still counts in the total wall time, to this resolution
HEARTBEAT_SECONDS = 60.0


@dataclass(frozen=True)
class ReproducePlan:
    """A checked reproduction, nothing written yet (``plan_reproduction``).

    Attributes:
        preset: the preset, restricted to ``models``.
        out_dir: the output directory.
        workers: local worker processes (None: one per core) or None with ``scheduler``.
        scheduler: address of a running Dask scheduler, or None for a local cluster.
        n_workers: workers the ETA assumes (local count, or the scheduler's workers when it was asked).
        retry_failed: rerun failed points from scratch.
        resumed: ``out_dir`` already holds this campaign.
        command: the command line to record (None: "python API").
    """

    preset: Preset
    out_dir: Path
    workers: int | None
    scheduler: str | None
    n_workers: int
    retry_failed: bool
    resumed: bool
    command: str | None = None


@dataclass
class ReproduceResult:
    out_dir: Path
    report: Path
    claims_file: Path
    claims: list[Claim]
    sweep: SweepReport
    analysis_error: str | None
    static_computed: int
    wall_seconds: float
    figures: list[Path] = field(default_factory=list)


def parse_models(models: str | Sequence[str] | None) -> list[str] | None:
    """``"linear,hertz"`` or a list → the models in the paper's order; ReproduceError naming a bad one."""
    if models is None:
        return None
    names = [name.strip() for name in (models.split(",") if isinstance(models, str) else models)]
    names = [name for name in names if name]
    unknown = [name for name in names if name not in MODELS]
    if unknown or not names:
        got = ", ".join(repr(name) for name in unknown) if unknown else "nothing"
        raise ReproduceError(f"--models: unknown model {got}; allowed: {', '.join(MODELS)} (comma-separated)")
    return [model for model in MODELS if model in names]


def _scheduler_workers(address: str, timeout: float) -> int:
    """Connect to the scheduler (ReproduceError when it cannot be reached) and count its workers."""
    from dask.distributed import Client

    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as error:  # OSError, TimeoutError, ValueError (bad address): all mean "cannot use it"
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ReproduceError(f"--scheduler: cannot reach {address} within {timeout:g} s ({reason})") from None
    try:
        return len(client.scheduler_info().get("workers", {}))
    finally:
        client.close()


def _campaign_differences(existing: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    return sorted(key for key in set(existing) | set(wanted) if existing.get(key) != wanted.get(key))


def _check_out_dir(out_dir: Path, preset: Preset) -> tuple[Preset, bool]:
    """The preset to run in ``out_dir`` (models extended if it already holds a subset) and whether it resumes."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ReproduceError(f"--out: {out_dir} exists and is not a directory")
    campaign_file = out_dir / CAMPAIGN_FILE
    if not campaign_file.exists():
        if out_dir.exists() and any(out_dir.iterdir()):
            raise ReproduceError(f"--out: {out_dir} is not empty and holds no {CAMPAIGN_FILE}; choose a new or "
                                 "empty directory")
        return preset, False
    try:
        existing = tomllib.loads(campaign_file.read_text())
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ReproduceError(f"--out: {campaign_file} is not a readable campaign file ({error})") from None
    wanted = tomllib.loads(preset.campaign_text)
    differences = _campaign_differences(existing, wanted)
    if differences == ["models"]:
        had = list(existing.get("models", []))
        if set(had) <= set(wanted["models"]):
            return preset, True  # more models than before: an extension, the finished points stay
        raise ReproduceError(f"--models: {out_dir} holds this campaign with models {', '.join(had)}; pass --models "
                             f"{','.join(had)} (or more) to continue it")
    if differences:
        raise ReproduceError(f"--out: {campaign_file} holds another campaign (it differs in {', '.join(differences)}); "
                             "choose another --out, or remove that directory")
    return preset, True


def plan_reproduction(
    preset: str | Path | dict[str, Any] | Preset,
    out_dir: Path | str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    models: str | Sequence[str] | None = None,
    retry_failed: bool = False,
    scheduler_timeout: float = SCHEDULER_TIMEOUT,
    command: str | None = None,
) -> ReproducePlan:
    """Check a reproduction without writing anything; ReproduceError (one line naming the problem) when it is bad.

    ``preset``: a shipped preset's name, a preset file, a dict (campaign keys + ``reproduce`` table) or a
    ``Preset``. ``models``: a subset of linear, hertz ("linear,hertz" or a list); default the preset's.
    ``workers`` (>= 1) and ``scheduler`` (tcp://HOST:PORT, checked reachable) exclude each other.
    """
    loaded = preset if isinstance(preset, Preset) else load_preset(preset)
    chosen = parse_models(models)
    if chosen is not None:
        loaded = loaded.with_models(chosen)
    if workers is not None and scheduler is not None:
        raise ReproduceError("--workers: give either --workers (a local cluster) or --scheduler, not both")
    if workers is not None and workers < 1:
        raise ReproduceError(f"--workers: must be >= 1 (got {workers})")
    directory = Path(out_dir) if out_dir is not None else Path(f"jamrheo-reproduce-{loaded.name}")
    loaded, resumed = _check_out_dir(directory, loaded)
    workspace = (directory / loaded.campaign.workspace).resolve()
    if lock_is_held(workspace / SWEEP_LOCK):
        raise ReproduceError(f"--out: another sweep is running on {directory} (it holds {workspace / SWEEP_LOCK})")
    if scheduler is not None:
        n_workers = max(1, _scheduler_workers(scheduler, scheduler_timeout))
    else:
        n_workers = workers or os.cpu_count() or 1
    return ReproducePlan(loaded, directory, workers, scheduler, n_workers, retry_failed, resumed, command)


# --- progress --------------------------------------------------------------------------------------------------------

class _Progress:
    """One bar for the whole reproduction: points done / total of the campaign, running and failed points, and an
    ETA from the cost model (``presets.point_seconds``, upper bound), calibrated by the wall time of the finished
    points (ratio of their ``wall_seconds`` to their estimate). Polls the store from a thread, so it works with a
    local cluster and a remote one alike."""

    def __init__(self, points: list[tuple[RunConfig, Path]], workers: int, label: str, enabled: bool,
                 heartbeat: Callable[[], None] | None = None) -> None:
        from tqdm import tqdm

        self._heartbeat = heartbeat
        self._points = points
        self._workers = workers
        self._estimate = {directory: point_seconds(config)[1] for config, directory in points}
        self._done: set[Path] = set()
        self._measured: list[tuple[float, float]] = []  # (wall seconds, estimate) of finished points
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._scan()
        self._bar = tqdm(total=len(points), initial=len(self._done), desc=label, unit="point", disable=not enabled,
                         bar_format="{desc}: {n_fmt}/{total_fmt} points |{bar}| {elapsed} elapsed{postfix}",
                         file=sys.stderr)
        self._postfix()

    def _scan(self) -> tuple[int, int]:
        running = failed = 0
        for _, directory in self._points:
            if directory in self._done:
                continue
            state, _ = job_state(directory)
            if state == "done":
                self._done.add(directory)
                try:
                    wall = float(json.loads((directory / SUMMARY).read_text()).get("wall_seconds", math.nan))
                except (OSError, ValueError):
                    wall = math.nan
                if math.isfinite(wall):
                    self._measured.append((wall, self._estimate[directory]))
            elif state == "running":
                running += 1
            elif state == "failed":
                failed += 1
        return running, failed

    def _postfix(self, running: int = 0, failed: int = 0) -> None:
        remaining = [self._estimate[directory] for _, directory in self._points if directory not in self._done]
        calibration = 1.0
        basis = "cost model"
        if self._measured:
            calibration = sum(wall for wall, _ in self._measured) / sum(estimate for _, estimate in self._measured)
            basis = f"cost model x {calibration:.2f} from {len(self._measured)} finished"
        eta = max(sum(remaining) / self._workers, max(remaining, default=0.0)) * calibration
        self._bar.set_postfix_str(f"running {running}, failed {failed}, ETA {format_duration(eta)} ({basis})",
                                  refresh=False)

    def refresh(self) -> None:
        with self._lock:
            before = len(self._done)
            running, failed = self._scan()
            self._postfix(running, failed)
            self._bar.update(len(self._done) - before)

    def _loop(self) -> None:
        last_heartbeat = time.monotonic()
        while not self._stop.wait(POLL_SECONDS):
            self.refresh()
            if self._heartbeat is not None and time.monotonic() - last_heartbeat >= HEARTBEAT_SECONDS:
                self._heartbeat()
                last_heartbeat = time.monotonic()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="jamrheo-reproduce-progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.refresh()

    def stage(self, text: str) -> None:
        with self._lock:
            self._bar.set_postfix_str(text)

    def close(self) -> None:
        self._bar.close()


# --- analysis and report ---------------------------------------------------------------------------------------------

def _static_section(fits: dict[str, StaticExponent], n: int, seeds: Sequence[int]) -> str:
    if not fits:
        return "<p>No static packings (no density above φ<sub>J</sub>).</p>"
    rows = []
    for model, fit in fits.items():
        values = "; ".join(f"φ = {phi:g}: {value:.4g} ± {error:.2g}"
                           for phi, value, error in zip(fit.phi, fit.pressure, fit.pressure_err, strict=True))
        rows.append(f"<tr><td>{html.escape(model)}</td><td>{fit.exponent:.3f} ± {fit.exponent_err:.3f}</td>"
                    f"<td>{fit.exponent_free:.3f} ± {fit.exponent_free_err:.3f} (φ<sub>J</sub> = {fit.phi_j_free:.4f})"
                    f"</td><td>{html.escape(values)}</td></tr>")
    return (f"<p>Unsheared packings, FIRE-relaxed from the random placements of <code>jamrheo run</code> (N = {n}, "
            f"seeds {', '.join(map(str, seeds))}); P = tr(virial)/3V, mean ± standard error over seeds; "
            f"fit P ∝ |Φ|<sup>e</sup> over the densities above φ<sub>J</sub>.</p>"
            "<table id='static'><tr><th>model</th><th>e (φ<sub>J</sub> fixed)</th><th>e (φ<sub>J</sub> fitted)</th>"
            f"<th>P per density</th></tr>{''.join(rows)}</table>")


def _list_section(title: str, items: Sequence[str]) -> str:
    if not items:
        return ""
    return f"<h3>{html.escape(title)}</h3><ul>" + "".join(f"<li>{html.escape(item)}</li>" for item in items) + "</ul>"


def _marked_items(payload: dict[str, Any] | None) -> list[str]:
    """The points the analysis marked (unconverged, non-stationary, inconsistent seeds) and what it did with them."""
    items = []
    for key, entry in ((payload or {}).get("marked") or {}).items():
        points = entry.get("points", []) if isinstance(entry, dict) else []
        if points:
            shown = "; ".join(", ".join(f"{name} {value}" for name, value in point.items()) if isinstance(point, dict)
                              else str(point) for point in points[:12])
            more = f"; … {len(points) - 12} more" if len(points) > 12 else ""
            items.append(f"{key}: {len(points)} point(s), policy {entry.get('policy', '?')}: {shown}{more}")
    return items


def analyze_and_report(
    out_dir: Path,
    table: Path,
    preset: Preset,
    session: dict[str, Any] | None = None,
    stage: Callable[[str], None] = lambda text: None,
) -> tuple[list[Claim], Path, str | None, int, list[Path]]:
    """Everything after the sweep, from the results ``table``: analysis, static packings, claims, Figs. 1–5,
    ``claims.md``, ``claims.json`` and ``report.html`` in ``out_dir``.

    Returns (claims, report path, the analysis error or None, static packings computed now, figure files).
    ``session``: what to say about the run in the report (points, wall time); ``stage``: progress messages.
    """
    from jamrheo.analysis.analyze import analyze_table
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.analysis.report import (
        embedded_figure,
        exponent_markdown,
        exponent_table,
        html_page,
        metadata_table,
        notation_html,
        notation_text,
    )
    from jamrheo.analysis.table import read_table

    campaign = preset.campaign
    options = preset.options.analysis_options()
    stage("analysis")
    try:
        rows = read_table(table)
    except CollapseError:
        rows = []
    payload: dict[str, Any] | None
    analysis_error = None
    try:
        payload = analyze_table(table, out_dir, options)
    except CollapseError as error:
        payload, analysis_error = None, str(error)
    overdamped = campaign.dynamics == "overdamped"
    static: dict[str, StaticExponent] = {}
    computed = 0
    static_phi = preset.static_phi
    if static_phi and not overdamped:  # the static pressure is a claim of Hatano's inertial 3D paper only
        stage("static packings")
        packings, computed = measure_static_pressure(campaign.models, static_phi, campaign.n,
                                                     preset.options.static_seeds, out_dir / STATIC_CACHE)
        static = {model: fit_static_exponent(packings, model, options.phi_j) for model in campaign.models}
    stage("claims and figures")
    inputs = ClaimInputs(rows, payload, static, options.phi_j, campaign.models)
    claims = evaluate_overdamped_claims(inputs, campaign.dim) if overdamped else evaluate_claims(inputs)
    figures = paper_figures(rows, payload, campaign.models, out_dir / "figures", campaign.dynamics)
    beyond = _rheology_figures(rows, campaign, options.phi_j, out_dir / "figures", options.marked)
    session = session or {}
    summary = (f"Preset <b>{html.escape(preset.name)}</b> ({html.escape(preset.source)}): "
               f"{html.escape(preset.options.purpose)}. "
               + " ".join(f"{html.escape(key)}: {html.escape(str(value))}." for key, value in session.items()))
    verdicts = "".join(f"<tr><td>{claim.number}</td><td>{html.escape(claim.title)}</td>"
                       f"<td class='{claim.verdict}'>{claim.verdict}</td><td>{html.escape(claim.tally)}</td></tr>"
                       for claim in claims)
    has_sys = any("a_sys" in row for row in (payload or {}).get("exponents", []))
    sys_note = "" if has_sys else ("<p><b>Systematic errors: not in this analysis</b> (shown as n/a; the verdicts "
                                   "then use the statistical error alone and say so).</p>")
    cost = estimate_cost(campaign)
    exponent_rows = (payload or {}).get("exponents", [])
    # Table I is Hatano's 3D inertial measurement: beside another dynamics' exponents it would read as a target
    exponents_heading = ("Exponents of Hatano's scaling form (Table I, 3D inertial, not compared)" if overdamped
                         else "Table I: exponents, ours beside the paper's")
    title = (f"{campaign.dim}D overdamped dynamics: Hatano's β claim and Olsson–Teitel's exponents" if overdamped else
             "Reproduction of T. Hatano, “Scaling properties of granular rheology near the jamming transition”")
    body = f"""<h1>{html.escape(title)}</h1>
<p>{summary}</p>
<h2>Claims</h2>
<table id='claims-summary'><tr><th>#</th><th>claim</th><th>verdict</th><th>checks</th></tr>{verdicts}</table>
<h2>{exponents_heading}</h2>
{notation_html(exponent_rows)}{sys_note}
{exponent_table(exponent_rows) if payload else "<p>No exponents: " + html.escape(analysis_error or "") + "</p>"}
{_list_section("Not collapsed", (payload or {}).get("errors", []))}
{_list_section("Marked points (excluded or with inflated errors)", _marked_items(payload))}
<h2>Every check of the claims</h2>
{claims_html(claims)}
<h2>Figures</h2>
{"".join(embedded_figure(figure.png, figure.spec.title, figure.spec.caption) for figure in figures)}
<h2>Beyond the paper: μ(I) and the correlation length</h2>
{"".join(embedded_figure(png, title, caption) for png, title, caption in beyond) or "<p>No μ(I) or ξ data.</p>"}
{"" if overdamped else "<h2>Static pressure (claim 5)</h2>" + _static_section(static, campaign.n,
                                                                              preset.options.static_seeds)}
<h2>Run metadata</h2>
{metadata_table(rows, table, (payload or {}).get("options", vars(options)), {
        "preset": f"{preset.name} ({preset.source})", "campaign file": str(out_dir / CAMPAIGN_FILE),
        "estimated cost": f"{cost.core_hours[0]:.2f}-{cost.core_hours[1]:.2f} core-hours ({cost.points} points)",
    })}"""
    stage("report")
    heading = "Overdamped claims" if overdamped else "Claims of Hatano's paper"
    header = (f"# {heading}: preset `{preset.name}`\n\n"
              + "".join(f"- {key}: {value}\n" for key, value in session.items()))
    table_i = (f"\n## {exponents_heading}\n\n" + notation_text(exponent_rows) + "\n\n"
               + exponent_markdown(exponent_rows) if payload else "")
    with io.atomic_path(out_dir / "claims.md") as temporary:
        temporary.write_text(claims_markdown(claims, header, table_i))
    io.write_json(out_dir / "claims.json", {"preset": preset.name, "claims": io.json_safe(claims_json(claims))})
    # the report last: where it exists, the claims files beside it are of the same analysis
    report = out_dir / "report.html"
    with io.atomic_path(report) as temporary:
        temporary.write_text(html_page(f"jamrheo reproduce {preset.name}", body))
    drawn = [path for figure in figures for path in (figure.png, figure.pdf)]
    drawn += [path for png, _, _ in beyond for path in (png, png.with_suffix(".pdf"))]
    return claims, report, analysis_error, computed, drawn


def _rheology_figures(rows: list[dict[str, Any]], campaign: Any, phi_j: float, figures_dir: Path,
                      marked: str = "inflate") -> list[tuple[Path, str, str]]:
    """The μ(I) (overdamped: μ(J)), ξ(γ) and ξ(|Φ|) figures: (png, title, caption) of those that have data; the
    μ(I) fit treats marked points as the analysis does (``marked``)."""
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.analysis.mu_i import MuIFit, fit_mu_i, mu_i_data
    from jamrheo.analysis.rheology_plots import correlation_length_figure, mu_i_figure

    drawn = []
    models = list(campaign.models)
    try:
        datasets = {model: mu_i_data(rows, model, campaign.dynamics) for model in models}
    except CollapseError:
        datasets = {}
    if datasets:
        fits: dict[str, MuIFit | None] = {}
        for model, data in datasets.items():
            try:
                fits[model] = fit_mu_i(data, phi_j, marked=marked)
            except CollapseError:
                fits[model] = None
        png = mu_i_figure(datasets, fits, figures_dir / "mu_i", phi_j, panel_labels=True)[0]
        number = "J = ζ_b γ/P_zz" if campaign.dynamics == "overdamped" else "I = γ d̄ √(ρ/P_zz)"
        drawn.append((png, "μ(I): friction coefficient against the dimensionless rate",
                      f"μ = S/P_zz against {number}; the local rheology μ₁ + (μ₂ − μ₁)/(1 + I₀/I) fitted on the "
                      "flowing branch φ < φ_J (docs/analysis.md)."))
    xi = correlation_length_figure(rows, models, figures_dir / "correlation_length", panel_labels=True)
    if xi is not None:
        drawn.append((xi[0], "Correlation length ξ against γ",
                      "ξ from the minimum of the transverse velocity correlation C(Δy) (the correlation-length "
                      "claim); open symbols: no minimum before L/2 (ξ ≥ L/2); dotted: L/2; dashed: Hatano's "
                      "γ^−0.25."))
    xi_density = correlation_length_figure(rows, models, figures_dir / "correlation_length_density",
                                           panel_labels=True, against="density", phi_j=phi_j)
    if xi_density is not None:
        drawn.append((xi_density[0], "Correlation length ξ against |Φ| below φ_J",
                      f"ξ against |Φ| = φ_J − φ (φ_J = {phi_j:g}), one curve per γ; open symbols: no minimum "
                      "before L/2; dotted: L/2; dashed: the |Φ|^−0.5 Hatano derives from his exponents."))
    return drawn


# --- the command -----------------------------------------------------------------------------------------------------

def _load_state(out_dir: Path) -> dict[str, Any]:
    path = out_dir / STATE_FILE
    if path.exists():
        try:
            state = json.loads(path.read_text())
            if state.get("format") == STATE_FORMAT:
                return dict(state)
        except (OSError, ValueError):
            pass
    return {"format": STATE_FORMAT, "sessions": []}


def sweep_wall_time(sessions: list[dict[str, Any]]) -> str:
    """The sweep wall time of the last sitting and of all of them, saying which sittings' times are incomplete.

    A sitting stopped from outside keeps the elapsed time of its last heartbeat (``HEARTBEAT_SECONDS``), so its
    share is low by up to that much; sittings from before the heartbeat existed, stopped that way, recorded nothing.
    A sitting interrupted by Ctrl-C (KeyboardInterrupt) records its time to the end.
    """
    last = float(sessions[-1].get("sweep_wall_seconds", 0.0))
    total = sum(float(entry.get("sweep_wall_seconds", 0.0)) for entry in sessions)
    unrecorded = sum("sweep_wall_seconds" not in entry for entry in sessions)
    interrupted = sum(bool(entry.get("interrupted")) for entry in sessions)
    stopped = sum(bool(entry.get("stopped_early")) and not entry.get("interrupted") for entry in sessions)
    text = f"{format_duration(last)} this session, {format_duration(total)} in all ({len(sessions)} session(s)"
    if interrupted:
        text += f"; {interrupted} interrupted (Ctrl-C), counted in full"
    if stopped:
        text += f"; {stopped} stopped from outside, counted to their last record"
    if unrecorded:
        text += f"; {unrecorded} stopped before any record, not counted: the total is a lower bound"
    return text + ")"


def run_reproduction(plan: ReproducePlan, progress: bool = True) -> ReproduceResult:
    """Write the campaign, sweep it, analyse, measure the static packings, judge the claims, draw and report."""
    started = time.monotonic()
    out_dir = plan.out_dir
    preset = plan.preset
    out_dir.mkdir(parents=True, exist_ok=True)
    campaign_file = out_dir / CAMPAIGN_FILE
    text = campaign_toml(preset)
    if not campaign_file.exists() or tomllib.loads(campaign_file.read_text()) != tomllib.loads(text):
        with io.atomic_path(campaign_file) as temporary:
            temporary.write_text(text)
    state = _load_state(out_dir)
    session: dict[str, Any] = {"started": datetime.now(UTC).isoformat(timespec="seconds"),
                               "command": plan.command or "python API", "jamrheo": version("jamrheo")}
    state.update({"preset": preset.name, "source": preset.source, "options": preset.options.model_dump(mode="json")})
    state["sessions"].append(session)
    io.write_json(out_dir / STATE_FILE, state)

    campaign = load_campaign(campaign_file)
    with sweep_lock(campaign.root):  # the progress bar follows the jobs' directories: move legacy jobs first
        adopt_legacy_jobs(campaign)
    points = [(config, Path(job.path)) for config, job in campaign.jobs()]

    def record_elapsed(interrupted: bool = False) -> None:
        session["sweep_wall_seconds"] = round(time.monotonic() - started, 1)
        session["stopped_early"] = True  # until the sweep ends, below
        if interrupted:
            session["interrupted"] = True
        try:
            io.write_json(out_dir / STATE_FILE, state)
        except OSError:  # a full disk, say: the sweep's own writes will say so; this record waits for the next beat
            pass

    bar = _Progress(points, plan.n_workers, f"reproduce {preset.name}", progress, heartbeat=record_elapsed)
    try:
        bar.start()
        try:
            report = sweep(campaign, plan.scheduler, plan.workers, plan.retry_failed, progress=False)
        except KeyboardInterrupt:  # Ctrl-C: the sitting's time is known to the end, unlike a kill from outside
            record_elapsed(interrupted=True)  # first: a second Ctrl-C while the progress thread stops loses nothing
            raise
        finally:
            bar.stop()
        shutil.copyfile(report.results, out_dir / RESULTS_CSV)
        total = len(points)
        wall = time.monotonic() - started
        session.update({"points_run": report.ran, "points_done": report.done, "points_total": total,
                        "failed_now": len(report.failed), "sweep_wall_seconds": round(wall, 1),
                        "stopped_early": False})
        io.write_json(out_dir / STATE_FILE, state)  # the sweep's time is final before the analysis starts
        described = {"points done": f"{report.done} of {total}", "failed in this session": len(report.failed),
                     "sweep wall time": sweep_wall_time(state["sessions"]),
                     "command": session["command"], "jamrheo": session["jamrheo"]}
        claims, report_path, analysis_error, computed, figures = analyze_and_report(
            out_dir, out_dir / RESULTS_CSV, preset, described, bar.stage)
    finally:
        bar.close()
    session["wall_seconds"] = round(time.monotonic() - started, 1)
    session["analysis_error"] = analysis_error
    io.write_json(out_dir / STATE_FILE, state)
    return ReproduceResult(out_dir, report_path, out_dir / "claims.md", claims, report, analysis_error, computed,
                           session["wall_seconds"], figures)


def reproduce(preset: str | Path | dict[str, Any] | Preset, out_dir: Path | str | None = None,
              progress: bool = True, **options: Any) -> ReproduceResult:
    """``plan_reproduction(preset, out_dir, **options)`` (workers, scheduler, models, retry_failed, ...) then
    ``run_reproduction`` (the API of ``jamrheo reproduce``)."""
    return run_reproduction(plan_reproduction(preset, out_dir, **options), progress)
