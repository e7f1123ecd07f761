"""The production time step of a state point from its own overlap scale (``dt_rule = "overlap"``).

The default step (``RunConfig.default_dt``) is set by the stiffness k_eff = α k δ_ref^(α−1) linearised at the
reference overlap δ_ref = 0.01 d: inertial dynamics takes t_c / STEPS_PER_CONTACT with the contact time t_c =
π √(m_eff / k_eff) of two small particles, overdamped dynamics the relaxation time ζ_b / k_eff over
STEPS_PER_RELAXATION. For the linear law k_eff does not depend on the overlap; for Hertz (α = 3/2) it grows as
δ^(1/2), so t_c ∝ δ^(−1/4) and ζ_b / k_eff ∝ δ^(−1/2): near φ_J, where the overlaps are a tenth of δ_ref or less,
the default resolves a contact with far more steps than it needs, and in dense states (δ > δ_ref) with fewer.

The rule: shear the transient with the configured step; take the largest per-sample maximum overlap over its
second half, δ_obs (the first half still carries the start-up); linearise at δ_set = OVERLAP_SAFETY δ_obs, so a
contact that overlaps twice as far as any seen still has STEPS_PER_CONTACT steps per linearised contact time
(overdamped: STEPS_PER_RELAXATION per relaxation time, and the explicit Euler step stays as far inside its
stability bound as the default's); and run the production (and its extensions) with that step, bounded to between
1 / OVERLAP_RULE_MAX_SHRINK and OVERLAP_RULE_MAX_GROWTH times the configured step (``jamrheo.config``). The
transient's samples are deterministic for a seed on one thread (on K threads, for that K), so the rule is too.
Whether production overlaps exceed δ_set is recorded (``dt_overlap_exceeded_fraction``). A transient with no
contact in its second half's samples (a dilute gas) gets the upper bound under Hertz and the default step under
the linear law, whose contact time does not depend on the overlap.

Changing the step mid-run is exact for the integrator: a step is a map of (r, c, F) to (r, c, F), and the next one
may use another dt. The Lees–Edwards offset follows from the strain, which must stay continuous:
``ShearSimulation.change_time_step`` picks the step closest to the wanted one that makes the current strain a
whole number of new steps, and renumbers the steps (see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from jamrheo.config import (
    OVERLAP_RULE_MAX_GROWTH,
    OVERLAP_RULE_MAX_SHRINK,
    OVERLAP_RULE_MIN_SAMPLES,
    OVERLAP_SAFETY,
    RunConfig,
)


@dataclass(frozen=True)
class OverlapTimeStep:
    """The measured overlap scale and the step it gives.

    Attributes:
        observed_overlap: largest per-sample maximum overlap δ_obs [d] over the second half of the transient.
        set_overlap: δ_set = OVERLAP_SAFETY δ_obs [d], where the stiffness is linearised.
        dt: the production time step [time] wanted (``change_time_step`` then adjusts it by a relative 1 / (2 m)
            at most, m the transient's length in new steps).
        capped: whether a bound (OVERLAP_RULE_MAX_GROWTH or _MAX_SHRINK) set it.
    """

    observed_overlap: float
    set_overlap: float
    dt: float
    capped: bool


def overlap_time_step(config: RunConfig, transient_max_overlaps: NDArray[np.float64]) -> OverlapTimeStep:
    """The production step of ``config`` (``dt_rule = "overlap"``) from the per-sample maximum overlaps [d] of its
    transient, in the order sampled. Raises ValueError when the transient has fewer than two samples."""
    if transient_max_overlaps.size < OVERLAP_RULE_MIN_SAMPLES:
        raise ValueError("transient: the overlap time step needs at least two transient samples; lengthen "
                         "transient or lower sample_every")
    second_half = transient_max_overlaps[transient_max_overlaps.size // 2:]
    return step_for_observed_overlap(config, float(np.max(second_half)))


def step_for_observed_overlap(config: RunConfig, observed: float) -> OverlapTimeStep:
    """The production step of ``config`` when the largest transient overlap observed is ``observed`` [d]."""
    configured = config.time_step
    ceiling = OVERLAP_RULE_MAX_GROWTH * configured
    floor = configured / OVERLAP_RULE_MAX_SHRINK
    # no contact in the second half: a dilute gas, whose collisions fall between samples. Under Hertz their
    # overlaps are not known and the cap is the only bound; the linear law's step does not depend on them.
    if observed <= 0.0 and config.contact_model.exponent != 1.0:
        return OverlapTimeStep(observed, 0.0, ceiling, True)
    set_overlap = OVERLAP_SAFETY * observed
    wanted = config.time_step_at_overlap(set_overlap)
    bounded = min(max(wanted, floor), ceiling)
    return OverlapTimeStep(observed, set_overlap, bounded, bounded != wanted)


def rule_changed(config: RunConfig, taken: OverlapTimeStep, adjustment: float = 0.0) -> bool:
    """Whether today's rule, given the overlap ``taken`` was set from, sets another production step than the run
    took: another δ_set or cap, or a step further from ``taken.dt`` than the relative ``adjustment``.

    ``adjustment``: 0 for the wanted step a checkpoint keeps; 1 / (2 m) for the step a summary records, which
    ``change_time_step`` adjusted (m: the transient's length in new steps). Such a run was computed by an earlier
    form of the rule: its result is stale and its checkpoint cannot be continued, as for another physics version,
    but only the points the change touches are (``campaign.store.job_state``).
    """
    today = step_for_observed_overlap(config, taken.observed_overlap)
    return (today.set_overlap != taken.set_overlap or today.capped != taken.capped
            or abs(taken.dt / today.dt - 1.0) > adjustment + 1e-12)


def production_config(config: RunConfig, dt: float, switch_step: int) -> RunConfig:
    """The configuration the production phase runs by: ``config`` with step ``dt`` under the reference rule, its
    transient ending at the renumbered step ``switch_step``. The production length, sampling interval, extensions
    and caps then follow from the new step as in any run.

    The transient strain is set half a step short of the switch, (switch_step - 1/2) gamma dt, so that
    ``transient_steps`` (a ceiling of strain / (gamma dt)) is ``switch_step`` whatever the rounding: at the strain
    itself a quotient one ulp above a whole number of 10^7 steps would round up to one step more."""
    transient = (switch_step - 0.5) * config.rate * dt
    return config.model_copy(update={"dt": dt, "transient": transient, "dt_rule": "reference"})


def exceeded_fraction(production_max_overlaps: NDArray[np.float64], set_overlap: float) -> float:
    """Fraction of production samples whose maximum overlap exceeds δ_set (NaN without samples)."""
    if production_max_overlaps.size == 0 or not math.isfinite(set_overlap) or set_overlap <= 0.0:
        return math.nan
    return float(np.mean(production_max_overlaps > set_overlap))
