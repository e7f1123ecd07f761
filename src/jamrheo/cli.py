"""Command line: ``jamrheo run ...`` (also ``python -m jamrheo run ...``)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from pydantic import ValidationError

from jamrheo.config import RunConfig, format_validation_error
from jamrheo.engine import SimulationError


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"jamrheo: error: {message}\n")


# flag -> (RunConfig field, type, help)
_RUN_OPTIONS: tuple[tuple[str, str, Any, str], ...] = (
    ("--model", "model", str, "contact law: linear (alpha=1, k=100) or hertz (alpha=1.5, k=1e4)"),
    ("--stiffness", "stiffness", float, "override k [force / d**alpha], > 0"),
    ("--exponent", "exponent", float, "override alpha, >= 1"),
    ("--damping", "damping", float, "pair dashpot zeta [M / time], >= 0 (default 1; inertial dynamics only)"),
    ("--dynamics", "dynamics", str, "inertial (SLLOD, Hatano; default) or overdamped (drag against the affine flow, "
                                    "Olsson-Teitel)"),
    ("--dim", "dim", int, "3 (spheres, default) or 2 (disks in the flow-gradient plane, diameters 1 and 1/1.4)"),
    ("--drag", "drag", float, "zeta_b [force time / d] of overdamped dynamics, > 0 (default 1)"),
    ("--phi", "phi", float, "volume (2D: area) fraction, 0 < phi < 0.74 (2D: < 0.9; default 0.62)"),
    ("--rate", "rate", float, "shear rate gamma [1/time], > 0 (default 1e-3)"),
    ("--strain", "strain", float, "production strain averaged over, > 0 (default 2)"),
    ("--transient", "transient", float, "strain discarded before averaging, >= 0 (default 1)"),
    ("--target-error", "target_error", float,
     "extend production until the relative error of S, P_zz and T is <= this and converged (0 < REL < 1)"),
    ("--max-strain", "max_strain", float, "production strain cap with --target-error, >= --strain (default 4 x)"),
    ("--n", "n", int, "number of particles, >= 2 (default 1000)"),
    ("--seed", "seed", int, "seed of the initial placement, >= 0 (default 1)"),
    ("--dt", "dt", float, "time step [time] (default: smallest binary contact time / 50; overdamped: "
                          "relaxation time drag / k / 20)"),
    ("--dt-rule", "dt_rule", str, "reference (default: --dt throughout) or overlap (production step from the "
                                  "stiffness at twice the largest transient overlap; docs/conventions.md)"),
    ("--skin", "skin", float, "Verlet skin [d] (default 0.1)"),
    ("--sample-every", "sample_every", int, "steps between samples (default: production steps / 20000)"),
    ("--snapshots", "snapshots", int, "configurations written to trajectory.gsd (default 0)"),
    ("--threads", "threads", int, "cores for this point, >= 1 (default: 1 below 2000 particles, else all cores); "
                                  "not part of the point's identity"),
    ("--sort-every", "sort_every", int, "steps between re-orderings of the particles in memory, >= 0 (0: never; "
                                        "default: 2000 from 4000 particles on, else 0); not part of the identity"),
)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="jamrheo", description="Rheology of sheared frictionless granular matter.")
    from jamrheo import __version__  # the one place the version is written (pyproject's build reads it there)

    parser.add_argument("--version", action="version", version=f"jamrheo {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    run = commands.add_parser("run", help="simulate one state point (model, phi, rate)")
    for flag, destination, kind, help_text in _RUN_OPTIONS:
        run.add_argument(flag, dest=destination, type=kind, default=None, help=help_text)
    run.add_argument("--out", type=Path, default=Path("jamrheo-run"), help="output directory (default ./jamrheo-run)")
    run.add_argument("--overwrite", action="store_true", help="replace the results already in --out")
    run.add_argument("--checkpoint-seconds", type=float, default=600.0,
                     help="wall time between checkpoints in --out (default 600); a rerun resumes from the last")
    run.add_argument("--quiet", action="store_true", help="no progress bar")

    step_bias = commands.add_parser("step-bias", help="the time-step error of one state point: its sheared state "
                                                      "branched at several steps (docs/conventions.md)")
    for flag, destination, kind, help_text in _RUN_OPTIONS:
        step_bias.add_argument(flag, dest=destination, type=kind, default=None, help=help_text)
    step_bias.add_argument("--factors", default="0.25,0.5,1,2",
                           help="the branches' steps as multiples of --dt, comma-separated numbers or fractions "
                                "such as 2/3 (default 0.25,0.5,1,2)")
    step_bias.add_argument("--branch-strain", type=float, default=0.01,
                           help="strain each branch runs from the branch point (default 0.01)")
    step_bias.add_argument("--branch-sample-every", type=int, default=None,
                           help="configured steps between the branches' samples; each factor must divide it into "
                                "whole steps (default: the point's --sample-every)")
    step_bias.add_argument("--start-from", type=Path, default=None,
                           help="branch the state of this run checkpoint of the same point (default: the end of "
                                "the point's transient, run first)")
    step_bias.add_argument("--out", type=Path, default=Path("jamrheo-step-bias"),
                           help="output directory (default ./jamrheo-step-bias); a rerun continues there")
    step_bias.add_argument("--checkpoint-seconds", type=float, default=600.0,
                           help="wall time between saves of the transient in --out (default 600); a rerun continues it")
    step_bias.add_argument("--quiet", action="store_true", help="no progress bar")

    sweep = commands.add_parser("sweep", help="run every unfinished state point of a campaign.toml")
    sweep.add_argument("campaign", type=Path, help="the campaign file (see docs/campaigns.md)")
    sweep.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    sweep.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    sweep.add_argument("--retry-failed", action="store_true", help="also rerun points that failed, from scratch")
    sweep.add_argument("--recompute-stale", action="store_true",
                       help="also rerun points computed by another physics version (old results kept aside)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")

    status = commands.add_parser("status", help="done / running / pending / failed points of a campaign.toml")
    status.add_argument("campaign", type=Path)
    status.add_argument("--tables", action="store_true",
                        help="also write runs.csv and results.csv from the points finished so far (a sweep writes "
                             "them only when it ends), to analyze or compare a campaign still running")

    for name, help_text in (("analyze", "fit scaling exponents (exponents.json/.csv), 3D inertial ones by Table I"),
                            ("report", "HTML report with flow curves, collapses and the exponent table")):
        command = commands.add_parser(name, help=help_text)
        command.add_argument("source", type=Path,
                             help="campaign.toml (uses WORKSPACE/results.csv) or a results table (.csv / .parquet)")
        command.add_argument("--out", type=Path, default=None,
                             help="output directory (default: the workspace, or the table's directory)")
        command.add_argument("--phi-j", type=float, default=None,
                             help="jamming density (default: 0.646 for a 3D table, as Hatano; 0.8415 for a 2D one, "
                                  "Olsson and Teitel's)")
        command.add_argument("--fit-phi-j", action="store_true", help="fit phi_J too (starting from --phi-j)")
        command.add_argument("--bootstrap", type=int, default=100, help="bootstrap resamples for errors (default 100)")
        command.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
        command.add_argument("--correction", action="store_true",
                             help="also fit a leading correction to scaling, O = |Phi|^a F(x) (1 + c |Phi|^omega)")
        command.add_argument("--resample", choices=("errors", "points"), default="errors",
                             help="bootstrap: redraw values within their errors (default) or resample state points")
        command.add_argument("--marked", choices=("inflate", "exclude", "keep"), default="inflate",
                             help="points marked unconverged / non-stationary / inconsistent seeds: errors x2 "
                                  "(default), left out, or used as they are")
        command.add_argument("--no-systematics", action="store_true",
                             help="skip the refits that give the systematic errors (windows, rates, phi_J, correction)")

    compare = commands.add_parser("compare", help="do the state points two results tables share agree within "
                                                  "their errors? (a dt, N or strain check; docs/analysis.md)")
    compare.add_argument("first", type=Path, help="campaign.toml or results table A (the reference)")
    compare.add_argument("second", type=Path, help="campaign.toml or results table B")
    compare.add_argument("--labels", default="A,B", help="names of the two, comma-separated (default A,B)")
    compare.add_argument("--out", type=Path, default=None,
                         help="write comparison.csv / .json / .png / .pdf here (default: print only)")

    finite = commands.add_parser("finite-size", help="the same state points at several system sizes: each size against "
                                                     "the largest (docs/analysis.md)")
    finite.add_argument("sources", type=Path, nargs="+",
                        help="campaign.toml files or results tables that differ in N (one table may hold several)")
    finite.add_argument("--out", type=Path, default=None,
                        help="write finite_size.csv / .json / .png / .pdf here (default: print only)")

    window = commands.add_parser("window", help="a results table averaged over part of each production run, from "
                                                "the stored time series (a transient or run-length check)")
    window.add_argument("campaign", type=Path, help="the campaign file")
    window.add_argument("--from", dest="start", type=float, default=0.5,
                        help="start of the window, as a fraction of the production strain (default 0.5)")
    window.add_argument("--to", dest="end", type=float, default=1.0, help="its end (default 1)")
    window.add_argument("--out", type=Path, required=True, help="the table to write (.csv; a .parquet twin too)")

    reproduce = commands.add_parser("reproduce", help="Hatano's paper end to end: sweep, analysis, Figs. 1-5, "
                                                      "Table I, a verdict on every claim (see docs/reproduce.md)")
    reproduce.add_argument("--preset", default=None, help="a preset (see --list) or the path of a preset .toml")
    reproduce.add_argument("--list", action="store_true", help="list the presets: grid, strains, cost, purpose")
    reproduce.add_argument("--print-campaign", action="store_true",
                           help="write the preset as a campaign file to stdout (edit it, then `jamrheo sweep` it)")
    reproduce.add_argument("--out", type=Path, default=None, help="output directory (default ./jamrheo-reproduce-NAME)")
    reproduce.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    reproduce.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    reproduce.add_argument("--models", default=None,
                           help="comma-separated subset of linear,hertz (default: the preset's models)")
    reproduce.add_argument("--retry-failed", action="store_true", help="also rerun points that failed, from scratch")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _run_config(arguments: argparse.Namespace) -> RunConfig | None:
    """The state point the run options name, or None after printing the one-line refusal."""
    given = {field: getattr(arguments, field) for _, field, _, _ in _RUN_OPTIONS}
    try:
        config = RunConfig(**{key: value for key, value in given.items() if value is not None})
    except ValidationError as error:
        print(f"jamrheo: error: {format_validation_error(error)}", file=sys.stderr)
        return None
    from jamrheo.engine import check_threads

    if config.threads is not None:
        try:
            check_threads(config.threads)
        except ValueError as error:
            print(f"jamrheo: error: {error}", file=sys.stderr)
            return None
    return config


def _run(arguments: argparse.Namespace) -> int:
    from jamrheo.run import run_state_point

    config = _run_config(arguments)
    if config is None:
        return 2
    summary_path = arguments.out / "summary.json"
    if summary_path.exists() and not arguments.overwrite:
        print(f"jamrheo: error: --out: {summary_path} exists; pass --overwrite to replace it", file=sys.stderr)
        return 2
    if not arguments.checkpoint_seconds > 0:
        given = arguments.checkpoint_seconds
        print(f"jamrheo: error: --checkpoint-seconds: must be > 0 (got {given})", file=sys.stderr)
        return 2
    if arguments.overwrite:  # nothing of the replaced run may survive next to the new one
        for name in ("checkpoint.h5", "summary.json", "timeseries.h5", "trajectory.gsd"):
            (arguments.out / name).unlink(missing_ok=True)
    try:
        summary = run_state_point(
            config, arguments.out, progress=not arguments.quiet, checkpoint_seconds=arguments.checkpoint_seconds
        )
    except (SimulationError, ValueError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # a failed write (disk full, ENOSPC): the last checkpoint is intact, rerun to resume
        print(f"jamrheo: error: --out: cannot write in {arguments.out} ({error.strerror or error}); the last "
              "checkpoint is intact: free space and run the same command again to resume", file=sys.stderr)
        return 1
    print(
        f"S = {summary['shear_stress']:.6g} ± {summary['shear_stress_err']:.2g}   "
        f"P_zz = {summary['pressure_zz']:.6g} ± {summary['pressure_zz_err']:.2g}   "
        f"T = {summary['temperature']:.4g} ± {summary['temperature_err']:.2g}   "
        f"z = {summary['coordination']:.3f}   "
        f"{summary['steps_per_second']:.0f} steps/s   -> {arguments.out}"
    )
    for warning in _run_warnings(summary):
        print(f"jamrheo: warning: {warning}", file=sys.stderr)
    return 0


def _run_warnings(summary: dict[str, Any]) -> list[str]:
    """What a user must know before trusting a state point's error bars."""
    warnings = []
    if summary["errors_unconverged"]:
        warnings.append(f"errors not converged (series too short for their correlation time): "
                        f"{', '.join(summary['errors_unconverged'])}; run longer (--strain, --target-error)")
    if not summary["stationary"]:
        warnings.append(f"still drifting after the discarded transient: stationary only from strain "
                        f"{summary['transient_detected_strain']:.3g} (--transient {summary['inputs']['transient']:g})")
    if summary["target_met"] is False:
        warnings.append(f"--target-error {summary['inputs']['target_error']:g} not reached by --max-strain "
                        f"(production strain {summary['production_strain']:.3g})")
    return warnings


def _sweep(arguments: argparse.Namespace) -> int:
    from jamrheo.campaign import CampaignError, load_campaign, sweep

    if arguments.workers is not None and arguments.workers < 1:
        print(f"jamrheo: error: --workers: must be >= 1 (got {arguments.workers})", file=sys.stderr)
        return 2
    try:
        campaign = load_campaign(arguments.campaign)
        report = sweep(campaign, arguments.scheduler, arguments.workers, arguments.retry_failed,
                       progress=not arguments.quiet, recompute_stale=arguments.recompute_stale)
    except CampaignError as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    total = len(campaign.config.state_points())
    print(f"ran {report.ran} point(s); {report.done}/{total} done; {len(report.failed)} failed now"
          + (f"; {report.skipped_failed} failed earlier, not retried (--retry-failed)" if report.skipped_failed else "")
          + (f"; {report.skipped_stale} of another physics version, left out of the results (--recompute-stale)"
             if report.skipped_stale else "")
          + f"; results: {report.results}")
    for line in report.failed:
        print(f"  failed: {line}")
    return 1 if report.failed else 0


def _status(arguments: argparse.Namespace) -> int:
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.campaign import CampaignError, load_campaign, point_statuses
    from jamrheo.campaign.results import write_results

    try:
        campaign = load_campaign(arguments.campaign)
        statuses = point_statuses(campaign)
    except CampaignError as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    print(f"{'state':<8} {'model':<7} {'phi':>7} {'rate':>9} {'seed':>5}  {'job':<32}  detail")
    for status in statuses:
        config = status.config
        print(f"{status.state:<8} {config.model:<7} {config.phi:>7.4g} {config.rate:>9.3g} {config.seed:>5}  "
              f"{status.job_id:<32}  {status.detail}")
    counts = {state: sum(1 for status in statuses if status.state == state)
              for state in ("done", "stale", "running", "pending", "failed")}
    print("  ".join(f"{state}: {count}" for state, count in counts.items()))
    if not arguments.tables:
        return 0
    if counts["done"] == 0:
        stale = (f"; its {counts['stale']} finished run(s) are stale (another physics version: sweep "
                 "--recompute-stale)") if counts["stale"] else ""
        print(f"jamrheo: error: --tables: no run of this campaign has finished yet{stale}; no table written",
              file=sys.stderr)
        return 1
    # no sweep lock, so that a running campaign can be looked at: write_results takes the tables' own lock, so a
    # sweep ending meanwhile writes its complete tables after this, or reads every point after this has written
    try:
        table = write_results(campaign)
    except (CampaignError, CollapseError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    print(f"-> {table} ({counts['done']} of {len(statuses)} runs done)")
    return 0


def _results_table(source: Path) -> tuple[Path, Path]:
    """(results table, its directory) of a campaign.toml (WORKSPACE/results.csv) or of a table path."""
    from jamrheo.campaign import RESULTS_CSV, load_campaign

    if source.suffix == ".toml":
        root = load_campaign(source).root
        return root / RESULTS_CSV, root
    return source, source.parent


def _analysis_paths(arguments: argparse.Namespace) -> tuple[Path, Path]:
    table, directory = _results_table(arguments.source)
    return table, arguments.out or directory


def _compare(arguments: argparse.Namespace) -> int:
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.analysis.compare import compare_tables, format_comparison, write_comparison
    from jamrheo.analysis.table import read_table
    from jamrheo.campaign import CampaignError

    labels = tuple(label.strip() for label in arguments.labels.split(","))
    if len(labels) != 2 or not all(labels):
        print(f"jamrheo: error: --labels: two names, comma-separated (got {arguments.labels!r})", file=sys.stderr)
        return 2
    try:
        first, second = (read_table(_results_table(source)[0]) for source in (arguments.first, arguments.second))
        comparison = compare_tables(first, second)
    except (CampaignError, CollapseError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    print(format_comparison(comparison, (labels[0], labels[1])))
    if arguments.out is not None:
        written = write_comparison(comparison, arguments.out, (labels[0], labels[1]))
        print("-> " + ", ".join(str(path) for path in written))
    return 0


def _finite_size(arguments: argparse.Namespace) -> int:
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.analysis.finite_size import finite_size, format_finite_size, write_finite_size
    from jamrheo.analysis.table import read_table
    from jamrheo.campaign import CampaignError

    try:
        tables = [_results_table(source)[0] for source in arguments.sources]
        result = finite_size([(str(table), read_table(table)) for table in tables])
    except (CampaignError, CollapseError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    print(format_finite_size(result))
    if arguments.out is not None:
        written = write_finite_size(result, arguments.out)
        print("-> " + ", ".join(str(path) for path in written))
    return 0


def _analyze(arguments: argparse.Namespace, with_report: bool) -> int:
    from jamrheo.analysis.analyze import AnalysisOptions, analyze_table, format_table
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.campaign import CampaignError

    if arguments.bootstrap < 0:
        print(f"jamrheo: error: --bootstrap: must be >= 0 (got {arguments.bootstrap})", file=sys.stderr)
        return 2
    try:
        table, out = _analysis_paths(arguments)
        options = AnalysisOptions(arguments.phi_j, arguments.fit_phi_j, arguments.bootstrap, arguments.seed,
                                  systematics=not arguments.no_systematics, resample=arguments.resample,
                                  correction=arguments.correction, marked=arguments.marked)
        payload = analyze_table(table, out, options)
    except (CampaignError, CollapseError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    print(format_table(payload))
    print(f"-> {out / 'exponents.json'}, {out / 'exponents.csv'}")
    if with_report:
        from jamrheo.analysis.report import write_report

        print(f"-> {write_report(table, payload, out)}")
    return 0


#: StepBiasError names API parameters; the command's flags for them
_STEP_BIAS_FLAGS = {"factors": "--factors", "branch_strain": "--branch-strain", "out": "--out",
                    "start_from": "--start-from", "sample_every": "--branch-sample-every", "dt_rule": "--dt-rule",
                    "transient": "--transient", "checkpoint_seconds": "--checkpoint-seconds"}


def _step_bias(arguments: argparse.Namespace) -> int:
    from fractions import Fraction

    from jamrheo.step_bias import COMPARED, StepBiasError, branch_time_steps, write_step_bias

    config = _run_config(arguments)
    if config is None:
        return 2
    try:
        factors = [float(Fraction(text.strip())) for text in arguments.factors.split(",")]
    except (ValueError, ZeroDivisionError):
        print(f"jamrheo: error: --factors: comma-separated numbers or fractions > 0 (got {arguments.factors!r})",
              file=sys.stderr)
        return 2
    try:
        result = branch_time_steps(config, factors, arguments.branch_strain, arguments.out,
                                   arguments.branch_sample_every, arguments.start_from, progress=not arguments.quiet,
                                   checkpoint_seconds=arguments.checkpoint_seconds)
    except StepBiasError as error:
        parameter, _, rest = str(error).partition(":")
        rest = rest.replace("sample_every", _STEP_BIAS_FLAGS["sample_every"])
        message = f"{_STEP_BIAS_FLAGS.get(parameter, parameter)}:{rest}"
        print(f"jamrheo: error: {message}", file=sys.stderr)
        return 2
    except SimulationError as error:
        print(f"jamrheo: run failed: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # --out cannot be written (its damaged files are StepBiasErrors naming them)
        print(f"jamrheo: error: --out: {error}", file=sys.stderr)
        return 2
    paths = write_step_bias(result, arguments.out)
    print(f"branched at strain {result.start_strain:.4g}; coherent stretch (S, P_zz within 1% of the finest) to "
          f"strain {result.coherent_strain:.3g}. Relative deviation from {result.finest.factor:g} dt: RMS over the "
          f"first {result.early_samples} samples (early), largest over the coherent stretch (max):")
    print("  factor  dt          " + "  ".join(f"{name + ' early, max':>34}" for name in COMPARED) + "  separated at")
    for row in result.rows():
        cells = "  ".join(f"{row[name]:>11.5g} {row[name + '_early']:>10.2e} {row[name + '_max']:>10.2e}"
                          for name in COMPARED)
        separated = "-" if math.isnan(row["separation_strain"]) else f"{row['separation_strain']:.3g}"
        print(f"  {row['factor']:<6g}  {row['dt']:<10.4g}  {cells}  {separated}")
    print("-> " + ", ".join(str(path) for path in paths))
    return 0


def _window(arguments: argparse.Namespace) -> int:
    from jamrheo.analysis.collapse import CollapseError
    from jamrheo.analysis.strain_windows import write_windowed_table
    from jamrheo.campaign import CampaignError, load_campaign

    try:
        target, points, skipped = write_windowed_table(load_campaign(arguments.campaign), arguments.start,
                                                       arguments.end, arguments.out)
    except (CampaignError, CollapseError, ValueError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    note = f"; {skipped} finished runs without a time series left out" if skipped else ""
    print(f"-> {target}: {points} state points, production fraction [{arguments.start:g}, {arguments.end:g}]{note}")
    return 0


def _reproduce(arguments: argparse.Namespace) -> int:
    from jamrheo.campaign import CampaignError
    from jamrheo.reproduce import (
        ReproduceError,
        campaign_toml,
        describe_preset,
        load_preset,
        plan_reproduction,
        preset_names,
        run_reproduction,
    )
    from jamrheo.reproduce.pipeline import parse_models

    try:
        if arguments.list:
            print("\n\n".join(describe_preset(load_preset(name)) for name in preset_names()))
            return 0
        if arguments.preset is None:
            raise ReproduceError(f"--preset: required (one of {', '.join(preset_names())}, or a preset file); "
                                 "or --list")
        if arguments.print_campaign:
            preset = load_preset(arguments.preset)
            models = parse_models(arguments.models)
            print(campaign_toml(preset.with_models(models) if models else preset), end="")
            return 0
        plan = plan_reproduction(arguments.preset, arguments.out, arguments.workers, arguments.scheduler,
                                 arguments.models, arguments.retry_failed, command=" ".join(["jamrheo", *sys.argv[1:]]))
        result = run_reproduction(plan, progress=not arguments.quiet)
    except (ReproduceError, CampaignError) as error:
        print(f"jamrheo: error: {error}", file=sys.stderr)
        return 2
    for claim in result.claims:
        print(f"claim {claim.number}: {claim.verdict:<12} {claim.title} ({claim.tally})")
    if result.analysis_error:
        print(f"analysis failed: {result.analysis_error}")
    print(f"{result.sweep.done} points done, {result.sweep.ran} run now, {len(result.sweep.failed)} failed now; "
          f"{result.wall_seconds:.0f} s")
    for line in result.sweep.failed:
        print(f"  failed: {line}")
    print(f"-> {result.report}, {result.claims_file}")
    return 1 if result.sweep.failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    arguments = build_parser().parse_args(argv)
    if arguments.command == "run":
        return _run(arguments)
    if arguments.command == "sweep":
        return _sweep(arguments)
    if arguments.command == "status":
        return _status(arguments)
    if arguments.command in ("analyze", "report"):
        return _analyze(arguments, with_report=arguments.command == "report")
    if arguments.command == "compare":
        return _compare(arguments)
    if arguments.command == "finite-size":
        return _finite_size(arguments)
    if arguments.command == "window":
        return _window(arguments)
    if arguments.command == "step-bias":
        return _step_bias(arguments)
    if arguments.command == "reproduce":
        return _reproduce(arguments)
    raise AssertionError(f"unhandled command {arguments.command}")


if __name__ == "__main__":
    sys.exit(main())
