"""Validated run parameters: the one place where user input is checked.

Units: lengths in large-particle diameters d, masses in large-particle masses M, and the damping
coefficient zeta = 1, so time is in units of M / zeta (see docs/conventions.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

#: Contact-law presets of Hatano's paper: exponent alpha and stiffness k of F = k delta**alpha.
MODEL_PRESETS: dict[str, dict[str, float]] = {
    "linear": {"exponent": 1.0, "stiffness": 100.0},
    "hertz": {"exponent": 1.5, "stiffness": 1.0e4},
}

#: Version of the physics behind a trajectory. Two runs of equal ``RunConfig.identity()`` and equal physics version
#: give the same trajectory bit for bit; bump it with any change that alters the trajectory of a resolved state
#: point (a kernel, the integrator, the placement, FIRE, the sampling), and say why in CHANGELOG.md. Not part of
#: it: how the engine spreads the work (the thread count, the particles' storage order ``sort_every``), which
#: reorders floating-point sums, so that runs differing only there agree within statistical error, not bit for
#: bit, and a point resumed with another thread count or storage order continues another such trajectory
#: (docs/campaigns.md, "Identity"). Recorded in
#: every checkpoint and summary: a checkpoint of another version is refused, a result of another version is
#: reported as stale and kept out of the results tables (docs/campaigns.md, "Identity"). A change of the overlap
#: time-step rule (``time_step.step_for_observed_overlap``) needs no bump: the points it touches are found from
#: their recorded overlap (``time_step.rule_changed``).
PHYSICS_VERSION = 1
#: The physics version of files written before versions were recorded (summaries, checkpoints of format 2).
UNRECORDED_PHYSICS_VERSION = 1

#: Upper bound of the volume fraction for random initial placement followed by FIRE relaxation.
PHI_MAX = 0.74
#: The same for disks (area fraction): 2D bidisperse disks jam near 0.84.
PHI_MAX_2D = 0.90

#: Steps per smallest binary contact time in the default time step.
STEPS_PER_CONTACT = 50

#: Overlap (units of d) at which the stiffness of a nonlinear law is linearised for the default dt.
REFERENCE_OVERLAP = 0.01
#: dt_rule "overlap" (``jamrheo.time_step``): the overlap the production step is set from, in units of the largest
#: overlap seen in the transient's second half; and the bounds of the production step, from 1/MAX_SHRINK to
#: MAX_GROWTH times the configured (transient) step.
OVERLAP_SAFETY = 2.0
OVERLAP_RULE_MAX_GROWTH = 4.0
OVERLAP_RULE_MAX_SHRINK = 4.0
#: Fewest transient samples the overlap rule measures from.
OVERLAP_RULE_MIN_SAMPLES = 2

#: Default production cap, in units of ``strain``, of a run with a target error and no ``max_strain``.
DEFAULT_MAX_STRAIN_FACTOR = 4.0
#: Fewest production samples a run may have: its error, autocorrelation time and stationarity check need them.
MIN_PRODUCTION_SAMPLES = 8


#: Steps per single-contact relaxation time drag / k_eff in the default time step of overdamped dynamics.
STEPS_PER_RELAXATION = 20
#: Below this many particles one thread per state point is the better use of the cores (measured: at N = 1000 two
#: threads run no faster than one, at N = 2000 1.4x faster; bench/bench_engine.py).
THREADED_MIN_PARTICLES = 2000

#: The two dynamics: Hatano's inertial SLLOD and Olsson–Teitel's overdamped reservoir dissipation.
DYNAMICS = ("inertial", "overdamped")
#: Diameters of the two species [d]: Hatano's 3D mixture (ratio 1 : 0.7) and Olsson–Teitel's 2D one (1.4 : 1).
DEFAULT_DIAMETERS = {3: (1.0, 0.7), 2: (1.0, 1.0 / 1.4)}

#: The x length [d] of a 2D box: the disks lie in the y-z plane at x = 0, and this length is never used.
PLANE_THICKNESS = 1.0


def check_phi_for_dimension(phi: float, dimension: int) -> float:
    """``phi`` if it is below the packing limit of spheres (dim 3: PHI_MAX) or disks (dim 2: PHI_MAX_2D)."""
    if dimension == 3 and phi >= PHI_MAX:
        raise ValueError(f"must be less than {PHI_MAX} for spheres (dim 3; up to {PHI_MAX_2D} for disks, dim 2)")
    return phi


def minimum_image_lengths(
    lengths: Sequence[float], dimension: int, largest_diameter: float, skin: float
) -> tuple[float, float]:
    """(shortest periodic box length L, smallest L allowed) [d]: every pair within the neighbour list's reach
    (largest diameter + skin) has one minimum image when L >= 2 (largest diameter + skin). A 2D box has no x
    extent to speak of. The one rule of ``RunConfig`` and ``engine.check_skin``."""
    shortest = float(min(lengths if dimension == 3 else lengths[1:]))
    return shortest, 2.0 * (largest_diameter + skin)


def box_lengths(
    n: int, phi: float, diameters: tuple[float, float], large_fraction: float, box_aspect: tuple[float, float, float],
    dimension: int = 3,
) -> tuple[float, float, float]:
    """Box lengths [d] of ``n`` bidisperse particles (the first round(large_fraction n) large) at volume fraction
    phi (3D spheres) or area fraction phi (2D disks in the y-z plane: Lx = PLANE_THICKNESS, Ly Lz from the y and z
    entries of ``box_aspect``)."""
    n_large = round(large_fraction * n)
    if dimension == 2:
        solid = math.pi / 4.0 * (n_large * diameters[0] ** 2 + (n - n_large) * diameters[1] ** 2)
        scale = (solid / phi / (box_aspect[1] * box_aspect[2])) ** 0.5
        return (PLANE_THICKNESS, box_aspect[1] * scale, box_aspect[2] * scale)
    solid = math.pi / 6.0 * (n_large * diameters[0] ** 3 + (n - n_large) * diameters[1] ** 3)
    scale = (solid / phi / math.prod(box_aspect)) ** (1.0 / 3.0)
    return (box_aspect[0] * scale, box_aspect[1] * scale, box_aspect[2] * scale)


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


class ContactModel(BaseModel):
    """Normal contact law F = [k delta**alpha - zeta (n . v_ij)] n.

    Attributes:
        name: preset name ("linear", "hertz") or "custom".
        exponent: alpha >= 1 (dimensionless).
        stiffness: k > 0, in units of force / d**alpha (M d**(1-alpha) / time**2).
        damping: zeta >= 0, in units of M / time (zeta = 1 defines the time unit).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = "linear"
    exponent: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] = 1.0
    stiffness: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 100.0
    damping: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 1.0

    @classmethod
    def preset(cls, name: str, damping: float = 1.0) -> ContactModel:
        """The paper's linear (alpha = 1, k = 100) or Hertz (alpha = 1.5, k = 1e4) law."""
        if name not in MODEL_PRESETS:
            raise ValueError(f"model: unknown model {name!r}; allowed: {', '.join(MODEL_PRESETS)}")
        return cls(name=name, damping=damping, **MODEL_PRESETS[name])

    @property
    def exponent_code(self) -> int:
        """0 for alpha = 1, 1 for alpha = 1.5 (fast paths in the kernel), 2 otherwise."""
        if self.exponent == 1.0:
            return 0
        if self.exponent == 1.5:
            return 1
        return 2

    def contact_time(self, reduced_mass: float, overlap: float = REFERENCE_OVERLAP) -> float:
        """Undamped binary contact time pi * sqrt(m_eff / k_eff) (units of time).

        k_eff = alpha k overlap**(alpha - 1) is the stiffness linearised at ``overlap``; for the linear law
        this is exact and independent of ``overlap``. The damped contact lasts longer, so this is a bound.
        """
        effective_stiffness = self.exponent * self.stiffness * overlap ** (self.exponent - 1.0)
        return math.pi * math.sqrt(reduced_mass / effective_stiffness)


class RunConfig(BaseModel):
    """One state point: contact model, density, shear rate and run length.

    Attributes (units in brackets):
        model: "linear" or "hertz" preset; ``stiffness`` / ``exponent`` override the preset.
        damping: zeta [M / time], >= 0: the pair dashpot of inertial dynamics.
        dynamics: "inertial" (SLLOD, masses, pair dashpot; Hatano) or "overdamped" (massless particles with a
            drag ``drag`` against the affine flow and no pair dashpot; Olsson and Teitel); docs/conventions.md.
        dim: 3 (spheres) or 2 (disks in the y-z plane; default diameters 1 and 1/1.4, Olsson–Teitel's).
        drag: ζ_b [force time / d] of overdamped dynamics, > 0, default 1; only with dynamics "overdamped".
        phi: volume fraction (pi/6) sum d_i**3 / V, 0 < phi < 0.74 (2D: area fraction (pi/4) sum d_i**2 / A,
            0 < phi < 0.9).
        rate: shear rate gamma [1 / time], > 0; flow along y, gradient along z.
        strain: production strain averaged over, > 0 (the minimum when ``target_error`` is set).
        target_error: if set, production is extended beyond ``strain`` until the relative standard error of
            S, P_zz and T is at most this (0 < target_error < 1) and every one of their errors has converged
            (see ``statistics.time_average``), or until ``max_strain``.
        max_strain: cap of the production strain when extending; default DEFAULT_MAX_STRAIN_FACTOR x
            ``strain``; only with ``target_error``.
        transient: strain sheared first and discarded, >= 0.
        n: number of particles, >= 2.
        seed: seed of the random initial placement, >= 0.
        dt: time step [time]; default: smallest binary contact time / 50 (inertial) or the single-contact
            relaxation time drag / k_eff / 20 (overdamped); see ``default_dt``. With ``dt_rule = "overlap"``
            the step of the transient only.
        dt_rule: "reference" (default): ``dt`` throughout. "overlap" (transient > 0): the production runs with
            the step of ``default_dt`` linearised at twice the largest overlap seen in the second half of the
            transient instead of at REFERENCE_OVERLAP (``jamrheo.time_step``); for the linear law this is the
            default step.
        skin: Verlet skin [d]; default 0.1.
        sample_every: steps between samples; default: production steps / 20000, at least 1.
        snapshots: configurations written to ``trajectory.gsd``, evenly over the production run of ``strain``
            (not over an extension beyond it).
        diameters: the two diameters [d] (default DEFAULT_DIAMETERS[dim]); large_fraction: number fraction of
        the first. Masses follow m = (d / d_large)**dim [M] (inertial dynamics only).
        box_aspect: Lx : Ly : Lz (cubic by default; 2D uses Ly : Lz).
        max_overlap: overlap [d] beyond which the run is stopped as blown up (default 0.35, half the
            small diameter).
        threads: cores the point runs on (the threaded engine, ``jamrheo.kernels.threaded``); default: chosen
            by ``threads_on`` from N and the cores the point has. Not part of the point's identity: results on K
            threads agree with one thread within statistical error, one thread is bit-for-bit deterministic.
        sort_every: steps between re-orderings of the particles in memory (``ShearSimulation.sort_every``; 0:
            never); default ``engine.default_sort_every(n)``, on from 4000 particles. Not part of the point's
            identity, like ``threads``: it reorders sums only; 0 gives the trajectories of code before the storage
            order.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: Literal["linear", "hertz"] = "linear"
    dynamics: Literal["inertial", "overdamped"] = "inertial"
    dim: Literal[2, 3] = 3
    drag: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    stiffness: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    exponent: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] | None = None
    damping: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 1.0
    phi: Annotated[float, Field(gt=0.0, lt=PHI_MAX_2D, allow_inf_nan=False)] = 0.62
    rate: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 1.0e-3
    strain: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 2.0
    target_error: Annotated[float, Field(gt=0.0, lt=1.0, allow_inf_nan=False)] | None = None
    max_strain: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    transient: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 1.0
    n: Annotated[int, Field(ge=2)] = 1000
    seed: Annotated[int, Field(ge=0)] = 1
    dt: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    dt_rule: Literal["reference", "overlap"] = "reference"
    skin: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] | None = None
    sample_every: Annotated[int, Field(ge=1)] | None = None
    snapshots: Annotated[int, Field(ge=0)] = 0
    diameters: tuple[
        Annotated[float, Field(gt=0.0, allow_inf_nan=False)], Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
    ] = (1.0, 0.7)
    large_fraction: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] = 0.5
    max_overlap: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 0.35
    threads: Annotated[int, Field(ge=1)] | None = None
    sort_every: Annotated[int, Field(ge=0)] | None = None
    box_aspect: tuple[
        Annotated[float, Field(gt=0.0, allow_inf_nan=False)],
        Annotated[float, Field(gt=0.0, allow_inf_nan=False)],
        Annotated[float, Field(gt=0.0, allow_inf_nan=False)],
    ] = (1.0, 1.0, 1.0)

    @field_validator("phi")
    @classmethod
    def _phi_for_dimension(cls, phi: float, info: ValidationInfo) -> float:
        return check_phi_for_dimension(phi, info.data.get("dim", 3))

    @model_validator(mode="before")
    @classmethod
    def _diameters_for_dimension(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("diameters") is None and data.get("dim", 3) in DEFAULT_DIAMETERS:
            data = {**data, "diameters": DEFAULT_DIAMETERS[data.get("dim", 3)]}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> RunConfig:
        if self.dynamics == "overdamped" and "damping" in self.model_fields_set and self.damping != 0.0:
            raise ValueError("damping: the pair dashpot of inertial dynamics; overdamped dynamics has none, its "
                             "dissipation is the drag against the affine flow: give drag (zeta_b) instead")
        if self.dynamics == "inertial" and self.drag is not None:
            raise ValueError("drag: the reservoir drag of overdamped dynamics; inertial dynamics dissipates through "
                             "the pair dashpot (damping): drop drag or set dynamics to overdamped")
        if self.dt_rule == "overlap":
            if self.transient <= 0.0:
                raise ValueError("dt_rule: 'overlap' measures the overlaps during the transient: needs transient > 0")
            if self.transient_steps // self.sampling_interval < OVERLAP_RULE_MIN_SAMPLES:
                raise ValueError(f"transient: dt_rule 'overlap' needs at least {OVERLAP_RULE_MIN_SAMPLES} transient "
                                 "samples to measure the overlaps from: lengthen transient or lower sample_every")
            # the production step may be up to OVERLAP_RULE_MAX_GROWTH times longer: fewer samples
            fewest = int(self.production_steps / OVERLAP_RULE_MAX_GROWTH) // self.sampling_interval
            if fewest < MIN_PRODUCTION_SAMPLES:
                raise ValueError(f"strain: with dt_rule 'overlap' the production run may give only {fewest} samples "
                                 f"(at least {MIN_PRODUCTION_SAMPLES} needed): increase strain or decrease "
                                 "sample_every")
        if self.dim == 2 and self.snapshots > 0:
            raise ValueError("snapshots: GSD trajectories are written for 3D systems only (dim = 3)")
        if self.dim == 2 and self.box_aspect[0] != 1.0:
            raise ValueError("box_aspect: a 2D box (dim = 2) uses only its y and z entries (Ly : Lz); leave x at 1")
        if self.diameters[0] < self.diameters[1]:
            raise ValueError("diameters: the first (large) diameter must be >= the second")
        if self.max_strain is not None:
            if self.target_error is None:
                raise ValueError("max_strain: only meaningful with target_error (else production ends at strain)")
            if self.max_strain < self.strain:
                raise ValueError(f"max_strain: must be >= strain = {self.strain} (got {self.max_strain})")
        samples = self.production_steps // self.sampling_interval
        if samples < MIN_PRODUCTION_SAMPLES:
            raise ValueError(f"strain: the production run gives {samples} samples (at least {MIN_PRODUCTION_SAMPLES} "
                             "needed): increase strain or decrease sample_every")
        # the minimum image of a pair within the neighbour cutoff (<= largest diameter + skin) must be unique
        lengths = box_lengths(self.n, self.phi, self.diameters, self.large_fraction, self.box_aspect, self.dim)
        shortest, smallest_allowed = minimum_image_lengths(lengths, self.dim, self.diameters[0], self.skin_length)
        if shortest < smallest_allowed:
            raise ValueError(
                f"n: the box is {shortest:.3g} d across at n = {self.n}, phi = {self.phi}; it must be at least "
                f"2 (largest diameter + skin) = {smallest_allowed:.3g} d for the minimum image: use more particles"
            )
        return self

    @property
    def contact_model(self) -> ContactModel:
        """The pair law; overdamped dynamics has no pair dashpot (damping 0)."""
        base = ContactModel.preset(self.model, damping=self.damping if self.dynamics == "inertial" else 0.0)
        overrides = {key: value for key, value in (("stiffness", self.stiffness), ("exponent", self.exponent))
                     if value is not None and value != getattr(base, key)}
        if overrides:
            return base.model_copy(update={"name": "custom", **overrides})
        return base

    def resolved(self) -> RunConfig:
        """The same run with every value the code would fill in written out: ``dt``, ``skin``, ``sample_every``,
        ``stiffness``, ``exponent``, ``drag`` (overdamped), ``damping`` (0 for overdamped) and ``max_strain`` (with
        ``target_error``). Two configs run the same trajectory (at one PHYSICS_VERSION, on the same number of
        threads and storage order) exactly when their resolved forms, less ``threads`` and ``sort_every``
        (``identity``), are equal, whatever a code default is changed to later."""
        contact = self.contact_model
        return self.model_copy(update={
            "dt": self.time_step, "skin": self.skin_length, "sample_every": self.sampling_interval,
            "stiffness": contact.stiffness, "exponent": contact.exponent, "drag": self.drag_coefficient,
            "damping": contact.damping,
            "max_strain": self.max_production_strain if self.target_error is not None else None,
        })

    def identity(self) -> dict[str, Any]:
        """The resolved parameters as a JSON-ready dict: a campaign's signac state point, a checkpoint's key.

        ``threads`` and ``sort_every`` are left out: they say how the point is computed, not which point it is (the
        summary records them). ``dt_rule`` is left out at its default, so that the identities of points stored
        before it existed hold."""
        excluded = {"threads", "sort_every"} | ({"dt_rule"} if self.dt_rule == "reference" else set())
        return self.resolved().model_dump(mode="json", exclude=excluded)

    def threads_on(self, cores: int) -> int:
        """Threads for this point when ``cores`` cores are its own: ``threads`` if given, else 1 below
        THREADED_MIN_PARTICLES particles (where the threaded engine gains nothing: bench/bench_engine.py) and
        ``cores`` above."""
        if self.threads is not None:
            return self.threads
        return 1 if self.n < THREADED_MIN_PARTICLES else max(1, cores)

    @property
    def drag_coefficient(self) -> float | None:
        """ζ_b of overdamped dynamics (default 1); None for inertial dynamics."""
        if self.dynamics == "inertial":
            return None
        return self.drag if self.drag is not None else 1.0

    @property
    def masses(self) -> tuple[float, float]:
        return (1.0, (self.diameters[1] / self.diameters[0]) ** self.dim)

    def default_dt(self) -> float:
        """Inertial: smallest binary contact time (two small particles) / STEPS_PER_CONTACT. Overdamped: the
        time drag / k_eff (one particle against a fixed contact; a free pair relaxes twice as fast; k_eff linearised
        at REFERENCE_OVERLAP) / STEPS_PER_RELAXATION.
        Explicit Euler needs dt lambda_max < 2, and Gershgorin bounds lambda_max <= 2 z k_eff / drag for z contacts
        of a particle, so this dt is stable below z = STEPS_PER_RELAXATION contacts of stiffness k_eff;
        tests/test_overdamped.py checks the convergence in dt. For Hertz, k_eff grows as delta^1/2: at delta = 0.05 d
        the bound falls to z < 9, and an instability beyond it is caught by the overlap guard, not prevented."""
        return self.time_step_at_overlap(REFERENCE_OVERLAP)

    def time_step_at_overlap(self, overlap: float) -> float:
        """The step ``default_dt`` would be with the stiffness linearised at ``overlap`` [d] instead of
        REFERENCE_OVERLAP (``dt_rule = "overlap"``, ``jamrheo.time_step``); independent of it for the linear law."""
        contact = self.contact_model
        if self.dynamics == "overdamped":
            stiffness = contact.exponent * contact.stiffness * overlap ** (contact.exponent - 1.0)
            return float(self.drag_coefficient or 1.0) / stiffness / STEPS_PER_RELAXATION
        reduced_mass = 0.5 * self.masses[1]
        return contact.contact_time(reduced_mass, overlap) / STEPS_PER_CONTACT

    @property
    def time_step(self) -> float:
        return self.dt if self.dt is not None else self.default_dt()

    @property
    def skin_length(self) -> float:
        return self.skin if self.skin is not None else 0.1 * self.diameters[0]

    def steps_for_strain(self, strain: float) -> int:
        return math.ceil(strain / (self.rate * self.time_step) - 1e-9)

    @property
    def production_steps(self) -> int:
        return self.steps_for_strain(self.strain)

    @property
    def max_production_strain(self) -> float:
        """Production strain at most: ``max_strain`` (or DEFAULT_MAX_STRAIN_FACTOR x ``strain``) with
        ``target_error``, else ``strain``."""
        if self.target_error is None:
            return self.strain
        return self.max_strain if self.max_strain is not None else DEFAULT_MAX_STRAIN_FACTOR * self.strain

    @property
    def max_production_steps(self) -> int:
        """Production steps at most (``max_production_strain``)."""
        if self.target_error is None:
            return self.production_steps
        return self.steps_for_strain(self.max_production_strain)

    @property
    def transient_steps(self) -> int:
        return self.steps_for_strain(self.transient) if self.transient > 0 else 0

    @property
    def sampling_interval(self) -> int:
        if self.sample_every is not None:
            return self.sample_every
        return max(1, self.production_steps // 20000)


def format_validation_error(error: ValidationError, flags: bool = True) -> str:
    """All problems on one line, each naming the parameter (as its CLI flag) and what is allowed.

    The alternatives of a union field (``rates``: a list or a range table) are merged into one entry.
    """
    merged: dict[str, list[str]] = {}
    inputs: dict[str, Any] = {}
    for item in error.errors():
        # pydantic names union branches like "list[constrained-float]"; they are not parameter names
        parts = [str(part) for part in item["loc"] if not isinstance(part, int) and "[" not in str(part)]
        location = ".".join(parts)
        message = item["msg"].removeprefix("Value error, ")
        merged.setdefault(location, [])
        if message not in merged[location]:
            merged[location].append(message)
        inputs.setdefault(location, item.get("input"))
    entries = []
    for location, messages in merged.items():
        text = " or ".join(messages)
        if not location:
            entries.append(text)
            continue
        name = f"--{location.replace('_', '-')}" if flags else location
        entries.append(f"{name}: {text} (got {inputs[location]!r})")
    return "; ".join(entries)
