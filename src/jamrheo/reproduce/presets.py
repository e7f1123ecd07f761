"""Presets of ``jamrheo reproduce``: campaign grids shipped inside the package, and what they cost.

A preset is a TOML file in ``jamrheo/reproduce/presets/`` (package data, read with ``importlib.resources``):
the keys of a campaign file (``jamrheo.campaign.CampaignConfig``, see ``docs/campaigns.md``) followed, last,
by a ``[reproduce]`` table with what the reproduction needs beyond the sweep:

- ``purpose``: one line saying what the preset is for;
- ``static_seeds``: seeds of the unsheared FIRE packings of claim 5 (at least 2, for an error bar);
- ``static_phi``: their densities (default: the campaign's densities above phi_J);
- ``[reproduce.analysis]``: fields of ``jamrheo.analysis.analyze.AnalysisOptions`` (``bootstrap``, ``phi_j``, ...).

``campaign_toml`` gives the campaign part as a file that ``jamrheo sweep`` accepts (the comments of a shipped
preset kept). ``estimate_cost`` converts the particle-steps of every point into core-hours with the engine
speed measured on this project's development machine (``NS_PER_PARTICLE_STEP``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from jamrheo.campaign import CampaignConfig, point_cost
from jamrheo.config import (
    OVERLAP_RULE_MAX_GROWTH,
    OVERLAP_RULE_MAX_SHRINK,
    PHI_MAX,
    RunConfig,
    format_validation_error,
)

#: The contact laws a reproduction can run, in the paper's panel order: (a) linear, (b) Hertz.
MODELS = ("linear", "hertz")

#: Hatano's jamming density, the default phi_J of the analysis (Phi = phi_J - phi).
PAPER_PHI_J = 0.646

#: Engine speed in ns per particle-step on one core of this project's 2-core development machine (shared with
#: other work, so +-20% between measurements), measured with
#:     jamrheo run --model MODEL --n 1000 --phi 0.64 --rate 1e-2 --strain 0.05 --transient 0 --quiet
#: as 1e9 / (steps_per_second * N) from summary.json, three repeats each: linear 94, 94 (and 106 with
#: --strain 0.3); hertz 84, 84 (and 104 with --strain 0.3); at N = 500: linear 98-101, hertz 86-88; at
#: gamma = 1e-3 (--strain 0.1 --transient 0.1): 65-110 for both. The README's "Speed" table has 65 for
#: a pre-sheared linear system alone on the machine. The cost per particle-step grows with N (README).
NS_PER_PARTICLE_STEP: dict[str, float] = {"linear": 95.0, "hertz": 85.0}

#: The cost per particle-step at N relative to N = 1000 (one thread: the arrays outgrow the core's caches), from
#: README "Speed" (bench/bench_engine.py, 2026-12-17, the engine with its storage order, linear, one thread):
#: 71.0, 109.7 and 120.4 ns at N = 1000, 8000 and 64000. Interpolated linearly in log N, constant outside.
SIZE_COST_FACTOR: dict[int, float] = {1000: 1.0, 8000: 1.55, 64000: 1.70}

#: Wall seconds of a point outside the integration: placement, FIRE, files (measured as wall - engine time of
#: the runs above: 1.0-1.6 s at N = 500-1000).
POINT_OVERHEAD_SECONDS = 1.5

#: Workers assumed by ``describe_preset`` for the wall-time line: the 2 cores of the development machine.
DEFAULT_WORKERS = 2

_PRESET_PACKAGE = "jamrheo.reproduce"
_PRESET_FOLDER = "presets"
_REPRODUCE_TABLE = "reproduce"


class ReproduceError(ValueError):
    """Bad input to ``jamrheo reproduce``: one line naming the parameter and what is allowed."""


class PresetError(ReproduceError):
    """A preset cannot be found or is invalid; the message names the problem and what is allowed."""


class ReproduceOptions(BaseModel):
    """The ``[reproduce]`` table of a preset (everything that is not the campaign)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    purpose: str = "custom preset"
    static_seeds: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=2)] = [1, 2, 3]
    static_phi: list[Annotated[float, Field(gt=0.0, lt=PHI_MAX, allow_inf_nan=False)]] | None = None
    analysis: dict[str, Any] = {}

    @field_validator("analysis")
    @classmethod
    def _known_analysis_fields(cls, value: dict[str, Any]) -> dict[str, Any]:
        from jamrheo.analysis.analyze import AnalysisOptions

        known = {item.name for item in dataclasses.fields(AnalysisOptions)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"unknown analysis option(s) {unknown}; allowed: {sorted(known)}")
        return value

    def analysis_options(self) -> Any:
        """``AnalysisOptions`` of this preset (phi_J = 0.646, Hatano's, unless the preset sets ``phi_j``)."""
        from jamrheo.analysis.analyze import AnalysisOptions

        return AnalysisOptions(**{"phi_j": PAPER_PHI_J, **self.analysis})


@dataclass(frozen=True)
class Preset:
    """A loaded preset.

    Attributes:
        name: the preset's name (file stem for shipped presets, ``name`` key for a dict).
        source: where it came from ("package: demo.toml", a path, or "dict").
        campaign: the validated campaign part.
        campaign_text: the campaign part as TOML text (comments of the file kept).
        options: the ``[reproduce]`` table.
    """

    name: str
    source: str
    campaign: CampaignConfig
    campaign_text: str
    options: ReproduceOptions

    def with_models(self, models: Sequence[str]) -> Preset:
        """The same preset restricted (or extended) to ``models``, in the paper's order."""
        ordered = [model for model in MODELS if model in models]
        if ordered == list(self.campaign.models):
            return self
        campaign = self.campaign.model_copy(update={"models": ordered})
        expected = {**_parse(self.campaign_text, self.source), "models": ordered}
        pattern = re.compile(r"^models\s*=.*$", re.MULTILINE)
        text = pattern.sub(f"models = {json.dumps(ordered)}", self.campaign_text, count=1)
        if _parse(text, self.source) != expected:  # the models line was not a simple one-liner
            text = dump_toml(expected)
        return dataclasses.replace(self, campaign=campaign, campaign_text=text)

    @property
    def static_phi(self) -> list[float]:
        """Densities of the unsheared packings: ``static_phi``, else the campaign's densities above phi_J."""
        if self.options.static_phi is not None:
            return sorted(self.options.static_phi)
        phi_j = float(self.options.analysis_options().phi_j)
        return sorted(phi for phi in self.campaign.phi if phi > phi_j)


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = resources.files(_PRESET_PACKAGE) / _PRESET_FOLDER
    return sorted(entry.name.removesuffix(".toml") for entry in folder.iterdir() if entry.name.endswith(".toml"))


def load_preset(spec: str | Path | Mapping[str, Any]) -> Preset:
    """A shipped preset by name, a preset file by path, or a preset given as a dict (campaign keys plus an
    optional ``reproduce`` table). Raises ``PresetError`` naming the problem."""
    if isinstance(spec, Mapping):
        raw = dict(spec)
        return _build(str(raw.get("name", "custom")), "dict", raw, None)
    text_spec = str(spec)
    if text_spec in preset_names():
        resource = resources.files(_PRESET_PACKAGE) / _PRESET_FOLDER / f"{text_spec}.toml"
        return _from_text(text_spec, f"package: {text_spec}.toml", resource.read_text(encoding="utf-8"))
    path = Path(spec)
    if path.suffix == ".toml" and path.is_file():
        return _from_text(path.stem, str(path), path.read_text(encoding="utf-8"))
    raise PresetError(
        f"--preset: unknown preset {text_spec!r}; allowed: {', '.join(preset_names())}, or the path of a preset "
        "file (.toml)"
    )


def _parse(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise PresetError(f"--preset: {source}: not valid TOML: {error}") from None


def _from_text(name: str, source: str, text: str) -> Preset:
    raw = _parse(text, source)
    # the campaign part is the text before the [reproduce] table, which must come last (comments survive)
    match = re.search(rf"^\[{_REPRODUCE_TABLE}(\]|\.)", text, re.MULTILINE)
    campaign_text = text[: match.start()].rstrip() + "\n" if match else text
    return _build(name, source, raw, campaign_text)


def _build(name: str, source: str, raw: dict[str, Any], campaign_text: str | None) -> Preset:
    options_raw = raw.pop(_REPRODUCE_TABLE, {})
    try:
        campaign = CampaignConfig(**raw)
        campaign.state_points()
        options = ReproduceOptions(**options_raw)
    except ValidationError as error:
        raise PresetError(f"--preset: {source}: {format_validation_error(error, flags=False)}") from None
    except TypeError as error:  # e.g. a [reproduce] that is not a table
        raise PresetError(f"--preset: {source}: {error}") from None
    if campaign.dim == 2 and campaign.dynamics == "inertial":
        # the inertial claims, static packings and Table I are Hatano's, for 3D spheres; the 2D claims are
        # Olsson and Teitel's, for overdamped disks
        raise PresetError(f"--preset: {source}: dim = 2 needs dynamics = \"overdamped\" (the 2D claims are Olsson "
                          "and Teitel's, for overdamped disks; Hatano's inertial claims are for 3D spheres); "
                          "run 2D inertial campaigns with jamrheo sweep and jamrheo analyze")
    if campaign_text is None or _parse(campaign_text, source) != raw:
        campaign_text = dump_toml(raw)
    return Preset(name, source, campaign, campaign_text, options)


def campaign_toml(preset: Preset) -> str:
    """The campaign part of ``preset`` as a campaign file (``jamrheo sweep`` accepts it)."""
    header = f"# jamrheo reproduce preset {preset.name!r} ({preset.source}): {preset.options.purpose}\n"
    return header + preset.campaign_text


# --- a small TOML writer for the types a campaign has (strings, numbers, booleans, lists, tables) --------------------

def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise PresetError(f"--preset: {value!r} cannot be written to TOML")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise PresetError(f"--preset: cannot write {type(value).__name__} {value!r} to TOML")


def dump_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """TOML text of ``data``: scalars and lists first, then one ``[table]`` per nested mapping (None dropped)."""
    lines = [f"{json.dumps(key) if not re.fullmatch(r'[A-Za-z0-9_-]+', key) else key} = {_toml_value(value)}"
             for key, value in data.items() if value is not None and not isinstance(value, Mapping)]
    for key, value in data.items():
        if isinstance(value, Mapping) and value:
            name = f"{prefix}{json.dumps(key) if not re.fullmatch(r'[A-Za-z0-9_-]+', key) else key}"
            lines.append(f"\n[{name}]")
            lines.append(dump_toml(value, prefix=f"{name}.").rstrip("\n"))
    return "\n".join(line for line in lines if line) + "\n"


# --- cost ------------------------------------------------------------------------------------------------------------

def point_particle_steps(config: RunConfig) -> tuple[float, float]:
    """Particle-steps of a point, (fewest, most): transient + production at ``strain``, and transient +
    production at the cap ``max_strain`` when the point extends towards a target error (``campaign.point_cost``)."""
    fewest = (config.transient_steps + config.production_steps) * config.n
    return float(fewest), float(point_cost(config))


def size_cost_factor(n: int) -> float:
    """``SIZE_COST_FACTOR`` at ``n`` particles: its table interpolated linearly in log N, constant outside."""
    sizes = sorted(SIZE_COST_FACTOR)
    factors = [SIZE_COST_FACTOR[size] for size in sizes]
    return float(np.interp(np.log(n), np.log(sizes), factors))


def point_seconds(config: RunConfig) -> tuple[float, float]:
    """Estimated core-seconds of a point on this machine, (fewest, most), from ``NS_PER_PARTICLE_STEP`` and
    ``size_cost_factor``."""
    speed = NS_PER_PARTICLE_STEP[config.model] * size_cost_factor(config.n) * 1e-9
    fewest, most = point_particle_steps(config)
    return POINT_OVERHEAD_SECONDS + fewest * speed, POINT_OVERHEAD_SECONDS + most * speed


@dataclass(frozen=True)
class CostEstimate:
    """Estimated cost of a campaign on one core of this machine (core-hours; fewest and most, see
    ``point_particle_steps``), per model and in total."""

    points: int
    core_hours: tuple[float, float]
    core_hours_by_model: dict[str, tuple[float, float]]

    def wall_hours(self, workers: int) -> tuple[float, float]:
        """Wall hours with ``workers`` cores, assuming they stay busy (longest points start first)."""
        return self.core_hours[0] / workers, self.core_hours[1] / workers


def estimate_cost(campaign: CampaignConfig) -> CostEstimate:
    by_model: dict[str, list[float]] = {}
    for config in campaign.state_points():
        fewest, most = point_seconds(config)
        entry = by_model.setdefault(config.model, [0.0, 0.0])
        entry[0] += fewest / 3600.0
        entry[1] += most / 3600.0
    total = (sum(entry[0] for entry in by_model.values()), sum(entry[1] for entry in by_model.values()))
    return CostEstimate(len(campaign.state_points()), total,
                        {model: (entry[0], entry[1]) for model, entry in by_model.items()})


def _schedule_text(schedule: Any) -> str:
    if schedule is None:
        return "-"
    if isinstance(schedule, Mapping):
        edges = sorted(schedule.items(), key=lambda item: float(item[0]))
        return ", ".join(f"{float(edge):g}: {value:g}" for edge, value in edges) + "  (from that rate up)"
    return f"{float(schedule):g}"


def _hours_text(hours: tuple[float, float]) -> str:
    low, high = hours
    def one(value: float) -> str:
        return f"{value * 60:.0f} min" if value < 1.0 else f"{value:.1f} h"
    return one(high) if math.isclose(low, high, rel_tol=0.05) else f"{one(low)} - {one(high)}"


def describe_preset(preset: Preset, workers: int = DEFAULT_WORKERS) -> str:
    """Several lines: the grid, seeds, N, strains, estimated core-hours on this machine and the purpose."""
    campaign = preset.campaign
    phi_j = float(preset.options.analysis_options().phi_j)
    below = [phi for phi in campaign.phi if phi < phi_j]
    above = [phi for phi in campaign.phi if phi > phi_j]
    cost = estimate_cost(campaign)
    by_model = ", ".join(f"{model} {low:.3g}-{high:.3g}" for model, (low, high) in cost.core_hours_by_model.items())
    rates = campaign.rate_values()
    lines = [
        f"{preset.name}: {preset.options.purpose}",
        f"  models     {', '.join(campaign.models)}",
        f"  phi        {', '.join(f'{phi:g}' for phi in campaign.phi)}  ({len(below)} below, {len(above)} above "
        f"phi_J = {phi_j:g})",
        f"  rates      {len(rates)} from {min(rates):g} to {max(rates):g}: "
        f"{', '.join(f'{rate:.3g}' for rate in rates)}",
        f"  seeds      {', '.join(str(seed) for seed in campaign.seeds)}    N = {campaign.n}",
        f"  transient  {_schedule_text(campaign.transient)}",
        f"  strain     {_schedule_text(campaign.strain)}",
    ]
    if getattr(campaign, "target_error", None) is not None:
        lines.append(f"  max strain {_schedule_text(getattr(campaign, 'max_strain', None))}  (production extended "
                     f"until the relative error of S, P_zz, T <= {_schedule_text(campaign.target_error)})")
    if campaign.dt_rule == "overlap":
        lines.append("  time step  dt_rule overlap: each point's production step from its transient's overlaps "
                     f"(1/{OVERLAP_RULE_MAX_SHRINK:g}-{OVERLAP_RULE_MAX_GROWTH:g}x the configured step); the cost "
                     "counts the configured step")
    static = (f"static packings: {len(preset.static_phi)} phi x {len(preset.options.static_seeds)} seeds per model"
              if campaign.dynamics == "inertial" else "no static packings (a claim of the inertial paper)")
    dynamics = "" if campaign.dynamics == "inertial" and campaign.dim == 3 else f"; {campaign.dim}D {campaign.dynamics}"
    lines += [
        f"  points     {cost.points}; {static}{dynamics}",
        f"  cost       {cost.core_hours[0]:.3g}-{cost.core_hours[1]:.3g} core-hours on this machine ({by_model}); "
        f"{_hours_text(cost.wall_hours(workers))} wall on {workers} cores",
    ]
    return "\n".join(lines)
