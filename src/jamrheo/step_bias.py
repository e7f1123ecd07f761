"""The time-step error of one state point measured on one trajectory: a sheared state branched at several steps.

Two independent runs at two steps separate chaotically within a short strain, so the difference of their averages
resolves a step error only down to their statistical errors (5–10% per point near φ_J at N = 500, from hours of
runs). Branches of one state advanced with different steps start on one trajectory. The step seeds a difference
between them, proportional to dt for a first-order scheme (overdamped Euler; SLLOD's splitting is second order in a
smooth force field, and a contact opening or closing within a step lowers that), which chaos then amplifies until
the branches separate. What this measures, per branch against the finest:

- the *early deviation*: the RMS relative deviation over the first EARLY_FRACTION of the coherent stretch, the
  step's error on the trajectory before chaos has amplified it much;
- the *separation strain*, and the largest deviation of each observable before it. The branches stay within
  SEPARATED of each other in S and P_zz up to there, so a step that shifted the mean of S or P_zz by much more than
  that would have shown within about one correlation strain, the time the stresses take to relax to their mean.
  That is a heuristic bound, not a measurement, of the step's effect on the means, and it may fail: at
  overdamped Hertz phi = 0.652, gamma = 1e-3 it bounded the effect at about 2%, and independent runs at 1 and
  at 0.63-0.76 times the step differ by 13%, though whether by the step is open (a run at 0.33 times lands
  between them; docs/results/overdamped-3d-hertz-checks/).

Every branch samples the same instants: the branch point is moved (at the configured step) to a whole number of
sampling intervals of ``sample_every`` configured steps, and a branch at ``factor`` times the step samples every
``sample_every / factor`` of its steps, which must be a whole number. The coherent stretch is the samples before
the first branch's S or P_zz deviates from the finest branch's by more than ``SEPARATED``; beyond it the branches
are independent samples of one flow.

What this does not measure: the shift of a long-time mean by the step (the invariant measure's response), and the
statistics of events rarer than the branch span (large rearrangements). Independent runs compared with ``jamrheo
compare`` test those, to their statistical errors.

Resumable: the transient is saved as ``transient.h5`` (a run checkpoint) every ``checkpoint_seconds`` of wall
time while it runs, the branch point as ``start.h5`` and each finished branch as ``branch-<factor>.h5``, beside
the inputs they belong to (``step_bias_inputs.json``). A second call with the same inputs continues the transient
from its last save (the whole engine state is restored, so on one thread the branch point is bit for bit that of
an uninterrupted call), reads the finished branches and runs only the factors it lacks; other inputs are refused.
Saves fall at the ends of the transient's CHUNKS compiled calls, so one that long (many hours) saves less often.
A run's own checkpoint can also be branched where that run is (``start_from``).

All branches of a check are computed alike: on one thread count and one storage order (``sort_every``), those the
branch point was reached with, recorded in ``step_bias_inputs.json`` and in each branch file. K threads sum the
forces in another order than K' threads do, as another storage order does, and that rounding difference, grown by
chaos, would be read as part of the step's. A resume keeps the recorded way whatever the machine would choose now,
and is refused when it cannot.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from jamrheo import io
from jamrheo.config import RunConfig
from jamrheo.engine import check_sort_every, check_threads, default_sort_every
from jamrheo.run import (
    CheckpointClock,
    CheckpointError,
    available_cores,
    derived_series,
    load_checkpoint,
    refuse_overlap,
    save_checkpoint,
    start_state,
)

#: relative deviation of S or P_zz from the finest branch at which a branch counts as separated from it; the step
#: errors this resolves are 1e-5 to 1e-3, so 1% is chaos (or a step error that large, which the table then shows)
SEPARATED = 0.01
#: the early stretch, as a fraction of the coherent one (at least one sample): at the measured growth, tenfold per
#: strain 0.01-0.02 near phi_J, chaos amplifies the step's error by less than 1.5x over it
EARLY_FRACTION = 0.05
#: observables whose deviation marks a separation: the stresses; T (the velocity variance) responds to the step
#: far more strongly and is reported, not used for it
SEPARATING = ("shear_stress", "pressure_zz")
#: the observables compared between branches (names as in summary.json and results.csv)
COMPARED = ("shear_stress", "pressure_zz", "temperature")
#: the series kept per branch
KEPT = ("time", "strain", *COMPARED, "max_overlap")
#: fewest samples per branch: the deviation's growth must be visible, not one number
MIN_BRANCH_SAMPLES = 10
#: compiled calls per branch or transient (the progress bar's resolution; the samples do not depend on it)
CHUNKS = 50
START_FILE = "start.h5"
#: the transient on its way to the branch point, saved every ``checkpoint_seconds``; removed once ``START_FILE`` is
TRANSIENT_FILE = "transient.h5"
INPUTS_FILE = "step_bias_inputs.json"


class StepBiasError(ValueError):
    """Bad input to ``branch_time_steps``, or an output folder holding another check; the message starts with the
    parameter's name."""


@dataclass(frozen=True)
class StepBranch:
    """One branch: ``factor`` times the configured step, ``dt`` [time] as ``change_time_step`` set it (factor x
    configured, to rounding), its ``steps``, ``engine_seconds`` [s] and series ``KEPT``: time [time] since the run
    started, strain since the branch point, S = −P_yz and P_zz [force/d²; 2D: force/d], T as in ``derived_series``
    (overdamped: the non-affine velocity variance per component [d²/time²]), the largest overlap [d]."""

    factor: float
    dt: float
    steps: int
    engine_seconds: float
    series: dict[str, NDArray[np.float64]]


@dataclass(frozen=True)
class StepBias:
    """The branches of one state of ``config``, finest first: branched at strain ``start_strain``, each run for
    ``branch_strain`` and sampled every ``sample_every`` configured steps (the same instants in every branch)."""

    config: RunConfig
    start_strain: float
    branch_strain: float
    sample_every: int
    branches: tuple[StepBranch, ...]

    @property
    def finest(self) -> StepBranch:
        """The branch at the smallest factor, which the others are measured against."""
        return self.branches[0]

    @property
    def strain(self) -> NDArray[np.float64]:
        """Strain since the branch point of each sample (the same in every branch)."""
        return self.finest.series["strain"]

    def deviation(self, branch: StepBranch, observable: str) -> NDArray[np.float64]:
        """(x_branch − x_finest) / |mean x_finest| at each sample: signed, dimensionless."""
        finest = self.finest.series[observable]
        return (branch.series[observable] - finest) / abs(float(np.mean(finest)))

    def separation_index(self, branch: StepBranch) -> int | None:
        """The first sample where S or P_zz of ``branch`` deviates from the finest by more than SEPARATED (None:
        never within the span)."""
        beyond = np.zeros(self.strain.size, dtype=bool)
        for name in SEPARATING:
            beyond |= np.abs(self.deviation(branch, name)) > SEPARATED
        first = np.flatnonzero(beyond)
        return int(first[0]) if first.size else None

    @cached_property
    def separations(self) -> tuple[int | None, ...]:
        """``separation_index`` of each branch, in the order of ``branches`` (computed once: the stretches and the
        rows all read them)."""
        return tuple(self.separation_index(branch) for branch in self.branches)

    @property
    def coherent_samples(self) -> int:
        """How many samples, from the branch point on, the deviations are taken over: those before the first
        separation of any branch (all of them if none separates)."""
        return min((index for index in self.separations[1:] if index is not None), default=self.strain.size)

    @property
    def coherent_strain(self) -> float:
        """The strain the coherent stretch reaches (0: a branch separated at the first sample)."""
        count = self.coherent_samples
        return float(self.strain[count - 1]) if count else 0.0

    @property
    def early_samples(self) -> int:
        """The samples of the early stretch: the first EARLY_FRACTION of the coherent ones, at least one (0 when a
        branch separated at the first sample)."""
        coherent = self.coherent_samples
        return max(1, round(EARLY_FRACTION * coherent)) if coherent else 0

    def rows(self) -> list[dict[str, Any]]:
        """One row per branch: ``factor``, ``dt`` [time], ``steps``, ``engine_seconds`` [s], ``separation_strain``
        (strain since the branch point where it separated from the finest; NaN: not within the span), each
        observable's mean over the branch (units as in ``StepBranch``), its RMS relative deviation from the finest
        over the early stretch (``<observable>_early``) and its largest |relative deviation| over the coherent
        stretch (``<observable>_max``); NaN where the stretch is empty. Relative: divided by |mean| of the finest
        branch over its whole span."""
        coherent, early = self.coherent_samples, self.early_samples
        rows = []
        for branch, separation in zip(self.branches, self.separations, strict=True):
            row: dict[str, Any] = {
                "factor": branch.factor, "dt": branch.dt, "steps": branch.steps,
                "engine_seconds": round(branch.engine_seconds, 2),
                "separation_strain": math.nan if separation is None else float(self.strain[separation]),
            }
            for name in COMPARED:
                row[name] = float(np.mean(branch.series[name]))
                deviation = self.deviation(branch, name)
                row[f"{name}_early"] = float(np.sqrt(np.mean(deviation[:early] ** 2))) if early else math.nan
                row[f"{name}_max"] = float(np.max(np.abs(deviation[:coherent]))) if coherent else math.nan
            rows.append(row)
        return rows


def _checked_factors(factors: Sequence[float], sample_every: int) -> list[float]:
    values = [float(factor) for factor in factors]
    if len(values) < 2:
        raise StepBiasError(f"factors: give at least two step factors to compare (got {values})")
    if any(not (math.isfinite(factor) and factor > 0.0) for factor in values):
        raise StepBiasError(f"factors: each must be a number > 0 (got {values})")
    if len({f"{factor:.6g}" for factor in values}) < len(values):
        raise StepBiasError(f"factors: must differ in their first 6 digits (got {values})")
    for factor in values:
        every = sample_every / factor
        if abs(every - round(every)) > 1e-9 * every or round(every) < 1:
            raise StepBiasError(
                f"factors: {factor:g} does not divide the sampling interval of {sample_every} configured steps "
                f"into whole steps; use factors f with {sample_every} / f a whole number, or another "
                "sample_every"
            )
    return sorted(values)


def _branch_file(out: Path, factor: float) -> Path:
    return out / f"branch-{factor:.6g}.h5"


@dataclass(frozen=True)
class BranchComputation:
    """How every branch of a check is computed: ``threads`` and storage order ``sort_every`` (``ShearSimulation``);
    ``sort_every`` None as read from a branch file written before it was recorded."""

    threads: int
    sort_every: int | None

    def describe(self) -> str:
        order = "" if self.sort_every is None else f" with sort_every {self.sort_every}"
        return f"{self.threads} thread(s){order}"


def _save_branch(path: Path, branch: StepBranch, start_step: int, computation: BranchComputation) -> None:
    import h5py

    with io.atomic_path(path) as temporary, h5py.File(temporary, "w") as handle:
        for name, values in branch.series.items():
            handle.create_dataset(name, data=values, compression="gzip", shuffle=True)
        handle.attrs.update({"factor": branch.factor, "dt": branch.dt, "steps": branch.steps,
                             "engine_seconds": branch.engine_seconds, "start_step": start_step,
                             "threads": computation.threads, "sort_every": computation.sort_every})


def _computation_in(handle: Any) -> BranchComputation:
    """The BranchComputation an open branch file records."""
    sort_every = int(handle.attrs["sort_every"]) if "sort_every" in handle.attrs else None
    return BranchComputation(int(handle.attrs["threads"]), sort_every)


@contextmanager
def _opened_branch_file(path: Path) -> Iterator[Any]:
    """``path`` open for reading; a damaged file is a StepBiasError naming it."""
    import h5py

    try:
        with h5py.File(path, "r") as handle:
            yield handle
    except StepBiasError:
        raise
    except io.UNREADABLE_HDF5_ERRORS as error:
        raise StepBiasError(f"out: {path} is unreadable ({type(error).__name__}: {error}); delete it to compute "
                            "that branch again") from None


def _branch_computation_of(path: Path) -> BranchComputation:
    with _opened_branch_file(path) as handle:
        return _computation_in(handle)


def _load_branch(path: Path, start_step: int, factor: float, computation: BranchComputation) -> StepBranch:
    """The finished branch in ``path``; StepBiasError when it is not the branch at ``factor`` of the branch point at
    ``start_step`` computed as ``computation``."""
    with _opened_branch_file(path) as handle:
        stored = _computation_in(handle)
        if stored.threads != computation.threads or stored.sort_every not in (None, computation.sort_every):
            raise StepBiasError(f"threads: {path} ran on {stored.describe()}, the check in its folder on "
                                f"{computation.describe()}: one trajectory needs one way of computing; empty the "
                                "folder")
        if not math.isclose(float(handle.attrs["factor"]), factor, rel_tol=1e-9):
            raise StepBiasError(f"factors: {path} holds the branch at {float(handle.attrs['factor']):.10g} x the "
                                f"step, not {factor:.10g}; give that factor or another folder")
        if int(handle.attrs["start_step"]) != start_step:
            raise StepBiasError(f"out: {path} was branched at step {int(handle.attrs['start_step'])}, "
                                f"{START_FILE} beside it is at step {start_step}; empty the folder")
        return StepBranch(float(handle.attrs["factor"]), float(handle.attrs["dt"]), int(handle.attrs["steps"]),
                          float(handle.attrs["engine_seconds"]), {name: handle[name][()] for name in KEPT})


def _advance_branch(start: Any, config: RunConfig, factor: float, samples: int, sample_every: int,
                    bar: tqdm) -> StepBranch:
    """A copy of ``start`` (a ShearSimulation at a whole number of sampling intervals) run at ``factor`` times the
    configured step for ``samples`` sampling intervals."""
    branch = copy.deepcopy(start)
    start_time = branch.dt * branch.step
    dt = branch.change_time_step(factor * config.time_step)
    every = round(sample_every / factor)
    steps = samples * every
    chunks, engine_seconds, done = [], 0.0, 0
    for stop in (np.linspace(0, samples, CHUNKS + 1).round().astype(int)[1:] * every):
        if stop == done:
            continue
        tic = time.perf_counter()
        chunk = branch.advance(int(stop) - done, every)
        engine_seconds += time.perf_counter() - tic
        refuse_overlap(chunk, config, f"in the branch at {factor:g} x the step: drop that factor")
        chunks.append(chunk)
        bar.update(int(stop) - done)
        done = int(stop)
    table = np.concatenate(chunks)
    series = derived_series(table, config.n, branch.system.volume, config.rate, config.dim)
    series["time"] = table[:, 0] * dt
    series["strain"] = (series["time"] - start_time) * config.rate
    return StepBranch(factor, dt, steps, engine_seconds, {name: np.asarray(series[name], float) for name in KEPT})


def _branch_point(config: RunConfig, start_from: Path | None, sample_every: int, computation: BranchComputation,
                  transient: Path, checkpoint_seconds: float, before_save: Callable[[], None], progress: bool) -> Any:
    """The run state to branch: ``start_from``'s, or that at the end of ``config``'s transient (continued from
    ``transient`` where an earlier call saved it, and saved there every ``checkpoint_seconds``, ``before_save``
    called first); moved on at the configured step to the next whole number of sampling intervals, so that every
    branch samples the same instants."""
    if start_from is not None:
        if not start_from.is_file():
            raise StepBiasError(f"start_from: {start_from} is not a file")
        try:
            state = load_checkpoint(start_from, config, "give a checkpoint of a run of this state point")
        except CheckpointError as error:
            raise StepBiasError(f"start_from: not a checkpoint of this state point ({error})") from None
        origin = state.simulation.step
        stop = -(-origin // sample_every) * sample_every
    else:
        state = _transient_state(config, transient)
        origin = 0
        stop = -(-config.transient_steps // sample_every) * sample_every
    simulation = state.simulation
    _compute_as(simulation, computation)
    state.record_computation()
    # the stops of the whole stretch from its origin: a resumed transient ends where an uninterrupted one does
    stops = np.linspace(origin, stop, CHUNKS + 1).round().astype(int)[1:]
    clock = CheckpointClock(transient if start_from is None else None, checkpoint_seconds)
    with tqdm(total=stop - origin, initial=simulation.step - origin, unit="step", disable=not progress,
              desc="to the branch point") as bar:
        for chunk_stop in stops:
            done = simulation.step
            if chunk_stop <= done:
                continue
            refuse_overlap(simulation.advance(int(chunk_stop) - done, sample_every), config, "before the branch point")
            bar.update(int(chunk_stop) - done)
            if chunk_stop < stop and clock.due():
                before_save()
                clock.save(config, state)
    return state


def _transient_state(config: RunConfig, transient: Path) -> Any:
    """The transient's saved state in ``transient``, else the state a run of ``config`` starts from."""
    if not transient.exists():
        return start_state(config)
    try:
        return load_checkpoint(transient, config, "delete it to run the transient again")
    except CheckpointError as error:
        raise StepBiasError(f"out: its {TRANSIENT_FILE} cannot be resumed ({error})") from None


def _compute_as(simulation: Any, computation: BranchComputation) -> None:
    simulation.threads = computation.threads
    if computation.sort_every is not None:
        simulation.sort_every = computation.sort_every


def _configured_sort_every(config: RunConfig) -> int:
    """The storage order a simulation of ``config`` gets (``ShearSimulation``'s default when it sets none)."""
    return config.sort_every if config.sort_every is not None else default_sort_every(config.n)


def _new_computation(config: RunConfig) -> BranchComputation:
    """As a run of ``config`` would compute here: one thread below 2000 particles (bit for bit deterministic), else
    all cores; the configured or the automatic storage order."""
    threads = config.threads_on(available_cores())
    try:
        check_threads(threads)
        if config.sort_every is not None:
            check_sort_every(config.sort_every)
    except ValueError as error:
        raise StepBiasError(str(error)) from None
    return BranchComputation(threads, _configured_sort_every(config))


def _kept_computation(config: RunConfig, recorded: dict[str, Any] | None, out: Path) -> BranchComputation:
    """The way the check in ``out`` computes its branches: the one ``step_bias_inputs.json`` records, else (a
    folder from before it was recorded) a finished branch's, else a new one. StepBiasError when ``config`` asks for
    another, or this machine cannot run its thread count."""
    finished = sorted(out.glob("branch-*.h5"))
    if recorded is not None:
        kept = BranchComputation(int(recorded["threads"]), recorded["sort_every"])
    elif finished:
        kept = _branch_computation_of(finished[0])
    else:
        return _new_computation(config)
    if kept.sort_every is None:  # branch files from before it was kept ran with the order their config gave
        kept = BranchComputation(kept.threads, _configured_sort_every(config))
    source = f"the check in {out} computes its branches on {kept.describe()} (one trajectory needs one way)"
    if config.threads is not None and config.threads != kept.threads:
        raise StepBiasError(f"threads: {source}; give threads {kept.threads}, or leave it out, or empty the folder")
    if config.sort_every is not None and config.sort_every != kept.sort_every:
        raise StepBiasError(f"sort_every: {source}; give sort_every {kept.sort_every}, or leave it out, or empty "
                            "the folder")
    if kept.threads > available_cores():
        raise StepBiasError(f"threads: {source}, and this process may use {available_cores()} (its cores, capped by "
                            f"NUMBA_NUM_THREADS); resume where {kept.threads} are, or empty the folder")
    return kept


def branch_time_steps(
    config: RunConfig, factors: Sequence[float], branch_strain: float, out: Path, sample_every: int | None = None,
    start_from: Path | None = None, progress: bool = True, checkpoint_seconds: float = 600.0,
) -> StepBias:
    """Branch one sheared state of ``config`` into runs at ``factors`` times its configured step.

    The branch point: the state of ``start_from`` (a checkpoint of a run of ``config``, wherever that run is; with
    ``dt_rule = "reference"``, as ``config`` must have),
    else the end of ``config``'s transient, run here at the configured step; either moved on to the next whole
    number of sampling intervals. The transient is saved every ``checkpoint_seconds`` of wall time [s] and a
    later call continues it. Each branch runs ``branch_strain`` (rounded to whole sampling intervals, at
    least MIN_BRANCH_SAMPLES) and samples every ``sample_every`` configured steps (default
    ``config.sampling_interval``). Files under ``out``: see the module docstring.

    Raises ``StepBiasError`` for bad input or an ``out`` of another check (nothing written), ``SimulationError``
    when the transient or a branch blows up.
    """
    if not (math.isfinite(branch_strain) and branch_strain > 0.0):
        raise StepBiasError(f"branch_strain: must be a strain > 0 (got {branch_strain})")
    if not checkpoint_seconds > 0.0:
        raise StepBiasError(f"checkpoint_seconds: must be a wall time > 0 [s] (got {checkpoint_seconds})")
    if config.dt_rule != "reference":
        raise StepBiasError("dt_rule: the branches set their own steps; give dt_rule 'reference'")
    if start_from is None and config.transient <= 0.0:
        raise StepBiasError("transient: the branch point is the end of the transient and must be a sheared state; "
                            "give transient > 0 or start_from")
    if sample_every is not None and (not isinstance(sample_every, int | np.integer) or sample_every < 1):
        raise StepBiasError(f"sample_every: must be a whole number >= 1 of configured steps (got {sample_every})")
    every = config.sampling_interval if sample_every is None else int(sample_every)
    ordered = _checked_factors(factors, every)
    samples = round(branch_strain / (config.rate * config.time_step * every))
    if samples < MIN_BRANCH_SAMPLES:
        raise StepBiasError(f"branch_strain: gives {samples} samples per branch at {every} configured steps "
                            f"between samples; at least {MIN_BRANCH_SAMPLES} needed: lengthen it or sample more "
                            "often (sample_every)")
    # through JSON, so that it compares equal to the copy read back (tuples become lists)
    inputs = json.loads(json.dumps({
        "config": config.identity(), "branch_strain": branch_strain, "sample_every": every,
        "start_from": None if start_from is None else str(start_from.resolve()),
    }))
    inputs_path, start_path, transient_path = out / INPUTS_FILE, out / START_FILE, out / TRANSIENT_FILE
    recorded: dict[str, Any] | None = None
    if inputs_path.exists():
        on_disk = json.loads(inputs_path.read_text())
        # how the branches are computed is no input: a resume keeps it (folders written before it was kept lack it)
        recorded = on_disk.pop("computed_as", None)
        if on_disk != inputs:
            raise StepBiasError(f"out: {out} holds a step-bias check of other inputs (its {INPUTS_FILE}); choose "
                                "another folder or empty it")
    elif start_path.exists() or transient_path.exists() or any(out.glob("branch-*.h5")):
        raise StepBiasError(f"out: {out} holds step-bias files of no recorded inputs; choose another folder")
    computation = _kept_computation(config, recorded, out)
    if start_path.exists():
        try:
            state = load_checkpoint(start_path, config, "empty the folder to start the check again")
        except CheckpointError as error:
            raise StepBiasError(f"out: its {START_FILE} cannot be resumed ({error})") from None
        transient_path.unlink(missing_ok=True)  # left by a process that ended between saving start.h5 and this
        _compute_as(state.simulation, computation)
    else:
        def record_inputs() -> None:  # before the first file of the check, so that each belongs to its inputs
            if not inputs_path.exists():
                io.write_json(inputs_path, {**inputs, "computed_as": asdict(computation)})

        state = _branch_point(config, start_from, every, computation, transient_path, checkpoint_seconds,
                              record_inputs, progress)
        record_inputs()
        save_checkpoint(start_path, config, state)
        transient_path.unlink(missing_ok=True)
    start = state.simulation
    # every finished branch is checked before any new one is computed
    finished = {factor: _load_branch(_branch_file(out, factor), start.step, factor, computation)
                for factor in ordered if _branch_file(out, factor).exists()}
    # counted in each branch's own steps, whose speed is the same at every factor (so the ETA is right)
    total = sum(samples * round(every / factor) for factor in ordered if factor not in finished)
    branches = []
    with tqdm(total=total, unit="step", disable=not progress, desc="branches") as bar:
        for factor in ordered:
            branch = finished.get(factor)
            if branch is None:
                branch = _advance_branch(start, config, factor, samples, every, bar)
                _save_branch(_branch_file(out, factor), branch, start.step, computation)
            branches.append(branch)
    reference = branches[0].series["time"]
    for branch in branches[1:]:  # the instants are the same by construction: a failure here is a bug
        if branch.series["time"].shape != reference.shape or not np.allclose(branch.series["time"], reference,
                                                                               rtol=1e-9, atol=0.0):
            raise AssertionError(f"the branch at {branch.factor:g} x the step sampled other instants")
    return StepBias(config, start.strain, branch_strain, every, tuple(branches))


def write_step_bias(result: StepBias, out: Path) -> tuple[Path, Path, Path]:
    """``step_bias.csv`` (``StepBias.rows``), ``step_bias.json`` (those rows with the configuration, branch point
    and coherent stretch) and ``step_bias.png`` (|deviation of S| from the finest branch against strain), each
    written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.rows()
    csv_path, json_path, figure_path = out / "step_bias.csv", out / "step_bias.json", out / "step_bias.png"
    io.write_csv(csv_path, rows, list(rows[0]))
    io.write_json(json_path, io.json_safe({
        "config": result.config.identity(), "start_strain": result.start_strain,
        "branch_strain": result.branch_strain, "sample_every": result.sample_every,
        "coherent_strain": result.coherent_strain, "separated": SEPARATED, "branches": rows,
    }))
    figure, axes = plt.subplots(figsize=(5.5, 4.0))
    for branch in result.branches[1:]:
        deviation = np.abs(result.deviation(branch, "shear_stress"))
        axes.semilogy(result.strain, np.maximum(deviation, 1e-12), label=f"{branch.factor:g} dt")
    axes.axhline(SEPARATED, color="grey", linestyle=":", label="separated")
    axes.axvline(result.coherent_strain, color="grey", linestyle="--", linewidth=0.8, label="coherent stretch")
    axes.set_xlabel("strain since the branch point")
    axes.set_ylabel(f"|S − S({result.finest.factor:g} dt)| / ⟨S⟩")
    axes.legend(fontsize="small")
    figure.tight_layout()
    with io.atomic_path(figure_path) as temporary:
        figure.savefig(temporary, format="png", dpi=120)
    plt.close(figure)
    return csv_path, json_path, figure_path

