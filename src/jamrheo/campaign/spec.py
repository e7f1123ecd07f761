"""The campaign file: ``campaign.toml``'s schema (pydantic), its validation and the state points it spans.

Every key is validated before anything runs, unknown keys included (a typo is refused by name); see
``docs/campaigns.md``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from jamrheo.config import PHI_MAX_2D, RunConfig, check_phi_for_dimension, format_validation_error

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
#: A relative standard error: 0 < target_error < 1 (RunConfig.target_error).
ErrorFraction = Annotated[float, Field(gt=0.0, lt=1.0, allow_inf_nan=False)]


class CampaignError(RuntimeError):
    """A campaign cannot be loaded or run; the message says what to change."""


class RateRange(BaseModel):
    """Log-spaced shear rates ``min * 10**(k / per_decade)`` from ``min`` up to ``max``, never beyond it.

    ``max`` is included when it lies on that grid (``max / min`` a whole power of 10**(1 / per_decade)).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    min: PositiveFloat
    max: PositiveFloat
    per_decade: Annotated[int, Field(ge=1, le=100)] = 4

    @model_validator(mode="after")
    def _ordered(self) -> RateRange:
        if self.max < self.min:
            raise ValueError(f"max ({self.max}) must be >= min ({self.min})")
        return self

    def values(self) -> list[float]:
        decades = math.log10(self.max / self.min)
        count = math.floor(decades * self.per_decade + 1e-9) + 1 if decades > 0 else 1
        # six significant figures keep the values readable; the rounding must not carry one outside [min, max]
        return [min(max(float(f"{self.min * 10 ** (k / self.per_decade):.6g}"), self.min), self.max)
                for k in range(count)]


class CampaignConfig(BaseModel):
    """The contents of ``campaign.toml``.

    ``strain``, ``transient``, ``max_strain`` and ``target_error`` are either one number for all rates or a
    table from the lower edge of a rate range to the value used from that rate up (``{"1e-5" = 2, "1e-3" = 5}``:
    2 for 1e-5 <= gamma < 1e-3, 5 above). ``target_error`` and ``max_strain`` extend production as in
    ``RunConfig``; a per-rate ``target_error`` lets low rates, where a tight error costs most, aim only at a
    looser one (a point keeps its identity, and so its finished run, if its rate's value is unchanged).
    ``dt`` maps a model name to a time step overriding the default; ``dt_rule`` is ``RunConfig.dt_rule`` for
    every point. ``dynamics``, ``dim`` and
    ``drag`` are those of ``RunConfig`` (inertial 3D by default), for every point of the campaign. ``threads``:
    cores per point (``RunConfig.threads``; default: chosen per point from N and the cores each point has).
    ``sort_every``: ``RunConfig.sort_every`` for every point (default: from N).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "campaign"
    workspace: str = "workspace"
    models: Annotated[list[Literal["linear", "hertz"]], Field(min_length=1)]
    dynamics: Literal["inertial", "overdamped"] = "inertial"
    dim: Literal[2, 3] = 3
    drag: PositiveFloat | None = None
    phi: Annotated[list[Annotated[float, Field(gt=0.0, lt=PHI_MAX_2D, allow_inf_nan=False)]], Field(min_length=1)]
    rates: Annotated[list[PositiveFloat], Field(min_length=1)] | RateRange
    seeds: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)] = [1]
    n: Annotated[int, Field(ge=2)] = 1000
    strain: PositiveFloat | dict[str, PositiveFloat] = 5.0
    target_error: ErrorFraction | dict[str, ErrorFraction] | None = None
    max_strain: PositiveFloat | dict[str, PositiveFloat] | None = None
    transient: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] | dict[str, PositiveFloat] = 1.0
    dt: dict[Literal["linear", "hertz"], PositiveFloat] = {}
    dt_rule: Literal["reference", "overlap"] = "reference"
    skin: PositiveFloat | None = None
    snapshots: Annotated[int, Field(ge=0)] = 0
    threads: Annotated[int, Field(ge=1)] | None = None
    sort_every: Annotated[int, Field(ge=0)] | None = None
    checkpoint_seconds: PositiveFloat = 600.0

    @field_validator("phi")
    @classmethod
    def _phi_for_dimension(cls, phi: list[float], info: ValidationInfo) -> list[float]:
        for value in phi:
            check_phi_for_dimension(value, info.data.get("dim", 3))
        return phi

    @model_validator(mode="after")
    def _schedules_cover_rates(self) -> CampaignConfig:
        for field_name in ("strain", "transient", "max_strain", "target_error"):
            schedule = getattr(self, field_name)
            if isinstance(schedule, dict):
                edges = _schedule_edges(field_name, schedule)
                lowest = min(edges)
                uncovered = [rate for rate in self.rate_values() if rate < lowest]
                if uncovered:
                    raise ValueError(
                        f"{field_name}: no entry for rates below {lowest:g} (rates {uncovered}); "
                        f"add a key <= {min(uncovered):g}"
                    )
        return self

    def rate_values(self) -> list[float]:
        return self.rates.values() if isinstance(self.rates, RateRange) else list(self.rates)

    def _for_rate(self, field_name: str, rate: float) -> float:
        schedule = getattr(self, field_name)
        if not isinstance(schedule, dict):
            return float(schedule)
        edges = _schedule_edges(field_name, schedule)
        return edges[max(edge for edge in edges if edge <= rate)]

    def state_points(self) -> list[RunConfig]:
        points = []
        capped = self.max_strain is not None
        targeted = self.target_error is not None
        for model in self.models:
            for phi in self.phi:
                for rate in self.rate_values():
                    for seed in self.seeds:
                        points.append(RunConfig(
                            model=model, dynamics=self.dynamics, dim=self.dim, drag=self.drag,
                            phi=phi, rate=rate, seed=seed, n=self.n,
                            strain=self._for_rate("strain", rate), transient=self._for_rate("transient", rate),
                            target_error=self._for_rate("target_error", rate) if targeted else None,
                            max_strain=self._for_rate("max_strain", rate) if capped else None,
                            dt=self.dt.get(model), dt_rule=self.dt_rule, skin=self.skin, snapshots=self.snapshots,
                            threads=self.threads, sort_every=self.sort_every,
                        ))
        return points


def _schedule_edges(field_name: str, schedule: dict[str, float]) -> dict[float, float]:
    edges = {}
    for key, value in schedule.items():
        try:
            edge = float(key)
        except ValueError:
            raise ValueError(f"{field_name}: key {key!r} is not a shear rate") from None
        if not edge > 0:
            raise ValueError(f"{field_name}: key {key!r} must be a positive shear rate")
        edges[edge] = value
    if not edges:
        raise ValueError(f"{field_name}: the table is empty")
    return edges


def read_campaign_file(path: Path) -> CampaignConfig:
    """Read and validate ``campaign.toml``; every bad field is reported by name, an unreadable file by its path."""
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise CampaignError(f"{path}: not valid TOML ({error}); fix or rewrite the file "
                            "(`jamrheo reproduce --preset NAME --print-campaign` writes a preset's)") from None
    except OSError as error:
        raise CampaignError(f"{path}: cannot be read ({error.strerror})") from None
    try:
        config = CampaignConfig(**raw)
        config.state_points()
    except ValidationError as error:
        raise CampaignError(f"{path}: {format_validation_error(error, flags=False)}") from None
    return config


def point_cost(config: RunConfig) -> float:
    """Particle-steps of a point at most: (transient + strain) / (gamma dt) * N, the strain being ``max_strain``
    for a point that extends towards a target error; what its wall time scales with, and what orders the sweep
    (longest first, so the points that may extend most start first). At the configured step: a point under
    ``dt_rule = "overlap"`` runs its production with 1/4 to 4 times that (``jamrheo.time_step``)."""
    return (config.transient_steps + config.max_production_steps) * config.n
