"""One state point, start to finish: placement, FIRE, transient shear, production, averages, files.

A run that is given an output directory checkpoints there (``checkpoint.h5``, atomically, every
``checkpoint_seconds`` of wall time) and, started again with the same parameters, continues from the last
checkpoint. Chunking the run differently does not change a single bit of the trajectory (the kernel state
between calls is entirely in the checkpointed arrays), so a resumed run ends with the same summary as an
uninterrupted one, timing fields aside.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from jamrheo import io
from jamrheo.config import MIN_PRODUCTION_SAMPLES, PHYSICS_VERSION, UNRECORDED_PHYSICS_VERSION, RunConfig
from jamrheo.correlation_length import correlation_bins, correlation_curve, correlation_length
from jamrheo.engine import (
    SAMPLE_COLUMNS,
    ParticleSystem,
    RelaxationResult,
    ShearSimulation,
    SimulationError,
    bidisperse_system,
    check_threads,
    max_threads,
    relax_overlaps,
)
from jamrheo.kernels.velocity_correlation import accumulate_transverse_correlation
from jamrheo.statistics import TimeAverage, detect_stationarity, ratio_average, time_average
from jamrheo.time_step import OverlapTimeStep, exceeded_fraction, overlap_time_step, production_config, rule_changed

#: Particle-steps per compiled call: about a second of work, so the bar moves and checkpoints are timely.
CHUNK_PARTICLE_STEPS = 5_000_000
CHECKPOINT_NAME = io.CHECKPOINT_FILE
#: Format 3 keys a checkpoint by the run's resolved identity and records the physics version; format 2 (the
#: unresolved parameters, physics version 1) is still read. Format 4 may hold the engine's storage order
#: (``particle_order``, to which its neighbour list refers): code that reads only 2 and 3 would misread it, so it
#: refuses format 4; formats 2 and 3 have no such order (the particles' own).
CHECKPOINT_FORMAT = 4
READABLE_CHECKPOINT_FORMATS = (2, 3, 4)
#: The transverse velocity correlation C(dy) (``kernels.velocity_correlation``) is accumulated this many times
#: over a production run of ``strain`` (at the same interval through an extension), in blocks of
#: CORRELATION_BLOCK measurements (a tenth of the production strain per block), pairs in a tube of half-width
#: CORRELATION_TUBE [d], binned in bins of about CORRELATION_BIN [d]: the width is Ly/2 over a whole number of
#: bins, so that the last bin ends at Ly/2 and a minimum at the box limit is reported as ξ >= Ly/2 exactly.
CORRELATION_MEASUREMENTS = 400
CORRELATION_BLOCK = 40
CORRELATION_TUBE = 0.5
CORRELATION_BIN = 0.25
#: Summary fields that measure the machine, not the physics (they differ between identical runs).
TIMING_FIELDS = frozenset({"wall_seconds", "engine_seconds", "steps_per_second"})


@dataclass
class StatePointResult:
    """Averages (``summary``), sampled series, species arrays and GSD frames of one state point."""

    summary: dict[str, Any]
    timeseries: dict[str, NDArray[np.float64]]
    diameters: NDArray[np.float64]
    masses: NDArray[np.float64]
    frames: list[dict[str, Any]]


def derived_series(
    samples: NDArray[np.float64], n: int, volume: float, rate: float, dimension: int = 3
) -> dict[str, NDArray]:
    """Observables per sample from the raw sample table (columns SAMPLE_COLUMNS).

    ``volume`` is the volume (2D: the area) the stresses are per. ``temperature`` is 2 KE / (dimension N): the
    kinetic temperature of inertial dynamics, and for overdamped dynamics (massless) the non-affine velocity
    variance per component <|c|^2> / dimension [d^2/time^2] (the kernel's KE has unit masses there).
    """
    raw = {name: samples[:, column] for column, name in enumerate(SAMPLE_COLUMNS)}
    shear_stress = -raw["p_yz"]
    diagonal = raw["p_yy"] + raw["p_zz"] + (raw["p_xx"] if dimension == 3 else 0.0)
    return {
        **raw,
        "shear_stress": shear_stress,
        "pressure_zz": raw["p_zz"],
        "pressure": diagonal / dimension,
        "temperature": 2.0 * raw["kinetic_energy"] / (dimension * n),
        "coordination": 2.0 * raw["contacts"] / n,
        "power_input": shear_stress * rate * volume,
    }


AVERAGED = (
    "shear_stress", "pressure_zz", "pressure", "temperature", "coordination",
    "dissipation_rate", "power_input", "elastic_energy",
)
#: The observables of Hatano's scaling analysis: their errors set the run length (``target_error``) and their
#: series are checked for stationarity.
TARGET_OBSERVABLES = ("shear_stress", "pressure_zz", "temperature")
#: Bounds on the factor by which one extension lengthens the production run: at least enough to change the
#: error visibly, at most enough that the next check comes before a long overshoot of the target.
MIN_EXTENSION_FACTOR = 1.25
MAX_EXTENSION_FACTOR = 4.0


def friction_average(series: Mapping[str, NDArray], samples: NDArray[np.bool_]) -> TimeAverage:
    """The friction mu = S / P_zz (S = -p_yz) over the ``samples`` a mask selects from a run's ``series`` (named as
    in ``timeseries.h5``), its error that of the ratio of two series sampled together (``statistics.ratio_average``:
    their covariance included). One definition for a run's summary and for a strain window of it."""
    return ratio_average(series["shear_stress"][samples], series["pressure_zz"][samples])


def summarise(series: dict[str, NDArray], production: NDArray[np.bool_], config: RunConfig) -> dict[str, Any]:
    """Averages with errors over the production samples, and the stationarity check of the whole run.

    Besides the series' means: ``friction``, mu = S / P_zz, with the error of the ratio from the two series sampled
    together (``statistics.ratio_average``: their covariance included), which ``analysis.mu_i`` takes for mu.

    ``series`` holds every sample of the run (transient included, as in ``timeseries.h5``), ``production``
    marks the samples averaged over.
    """
    summary: dict[str, Any] = {}
    unconverged = []
    strain_per_sample = config.sampling_interval * config.time_step * config.rate
    for name in AVERAGED:
        average = time_average(series[name][production])
        summary[name] = average.mean
        summary[f"{name}_err"] = average.error
        if name in TARGET_OBSERVABLES:
            summary[f"{name}_err_blocking"] = average.blocking_error
            summary[f"{name}_correlation_strain"] = average.tau * strain_per_sample
        if not average.converged:
            unconverged.append(name)
    friction = friction_average(series, production)
    summary.update(friction=friction.mean, friction_err=friction.error)
    if not friction.converged:
        unconverged.append("friction")
    summary["elastic_energy_per_particle"] = summary["elastic_energy"] / config.n
    summary["errors_unconverged"] = unconverged
    summary["max_overlap"] = float(np.max(series["max_overlap"][production]))
    discarded = int(np.argmax(production))
    checks = {}
    for name in TARGET_OBSERVABLES:
        check = detect_stationarity(series[name], discarded)
        checks[name] = {
            "detected_strain": float(series["strain"][check.start]),
            "tolerance_strain": check.tolerance * strain_per_sample,
            "shift_sigmas": check.shift,
            "stationary": check.stationary,
        }
    summary["stationarity"] = checks
    summary["transient_detected_strain"] = max(check["detected_strain"] for check in checks.values())
    summary["stationary"] = all(check["stationary"] for check in checks.values())
    return summary


def _needed_factor(mean: float, error: float, converged: bool, target: float) -> float:
    """How much longer a run must get for an observable to reach ``target``: (relative error / target)**2 by
    1/sqrt(n) scaling, at least 2 while its error has not converged; <= 1 means the target is met."""
    relative = error / abs(mean) if mean != 0 else math.inf
    needed = (relative / target) ** 2
    return needed if converged else max(needed, 2.0)


def extended_production_steps(
    samples: NDArray[np.float64], config: RunConfig, volume: float, production_steps: int
) -> int | None:
    """Production steps to run to next, or None when the target error is met (or the cap reached).

    Deterministic in the samples, so a resumed run extends exactly as an uninterrupted one. The factor is
    the one that 1/sqrt(n) scaling of the errors predicts, (error / target)**2, at least doubled while an
    error has not converged, bounded by MIN/MAX_EXTENSION_FACTOR and by ``config.max_production_steps``.
    """
    cap = config.max_production_steps
    if config.target_error is None or production_steps >= cap:
        return None
    series = derived_series(samples, config.n, volume, config.rate, config.dim)
    production = series["step"] > config.transient_steps
    factor = 1.0
    for name in TARGET_OBSERVABLES:
        average = time_average(series[name][production])
        factor = max(factor, _needed_factor(average.mean, average.error, average.converged, config.target_error))
    if factor <= 1.0:
        return None
    factor = min(max(factor, MIN_EXTENSION_FACTOR), MAX_EXTENSION_FACTOR)
    return min(cap, math.ceil(production_steps * factor))


@dataclass
class ComputedStretch:
    """From ``from_step`` on (until the next record) the trajectory ran on ``threads`` threads with storage order
    ``sort_every`` (``ShearSimulation``); both None for steps saved by a checkpoint that did not keep them.

    ``from_step`` counts in the run's step numbering: under ``dt_rule = "overlap"`` the steps before the switch are
    renumbered to the production step (``_switch_time_step``), so a record opened in the transient holds its step
    in the new count, rounded to a whole step."""

    from_step: int
    threads: int | None
    sort_every: int | None


@dataclass
class _Progress:
    """What a run has produced so far; all of it goes into a checkpoint."""

    simulation: ShearSimulation
    relaxation: RelaxationResult
    production_steps: int
    chunks: list[NDArray[np.float64]] = field(default_factory=list)
    frames: list[dict[str, Any]] = field(default_factory=list)
    engine_seconds: float = 0.0
    extensions: int = 0
    correlation: _CorrelationBlocks | None = None
    #: dt_rule "overlap", once the transient is done: the measured overlap scale and the (renumbered) step of the
    #: switch, where production starts
    overlap_step: OverlapTimeStep | None = None
    switch_step: int | None = None
    #: wall time [s] of the earlier sittings of a resumed run, and when this sitting started (time.perf_counter)
    earlier_wall_seconds: float = 0.0
    sitting_start: float = field(default_factory=time.perf_counter)
    #: how the trajectory was computed, one record per stretch of steps run alike. Threads and storage order are
    #: not part of a point's identity, but a bit-for-bit rerun needs them.
    computed_as: list[ComputedStretch] = field(default_factory=list)

    def record_computation(self) -> None:
        """Open a record for the steps from now on when the thread count or storage order differs from the last."""
        current = ComputedStretch(self.simulation.step, self.simulation.threads, self.simulation.sort_every)
        last = self.computed_as[-1] if self.computed_as else None
        if last is None or (last.threads, last.sort_every) != (current.threads, current.sort_every):
            self.computed_as.append(current)

    @property
    def wall_seconds(self) -> float:
        """Wall time of the run so far, every sitting included."""
        return self.earlier_wall_seconds + time.perf_counter() - self.sitting_start

    def phase(self, config: RunConfig) -> RunConfig:
        """The configuration the run is in now: ``config`` until the step changes, then its production form."""
        if self.switch_step is None:
            return config
        return production_config(config, self.simulation.dt, self.switch_step)


@dataclass
class _CorrelationBlocks:
    """Sums and counts of the transverse velocity correlation, one row per block of CORRELATION_BLOCK
    measurements (the last row may be incomplete)."""

    n_bins: int
    bin_width: float
    sums: NDArray[np.float64]
    counts: NDArray[np.float64]
    measurements: int = 0

    @classmethod
    def empty(cls, box_y: float) -> _CorrelationBlocks:
        bin_width = 0.5 * box_y / math.ceil(0.5 * box_y / CORRELATION_BIN)
        n_bins = correlation_bins(box_y, bin_width)
        return cls(n_bins, bin_width, np.zeros((0, n_bins)), np.zeros((0, n_bins)))

    def add(self, simulation: ShearSimulation) -> None:
        block = self.measurements // CORRELATION_BLOCK
        if block == self.sums.shape[0]:
            self.sums = np.vstack([self.sums, np.zeros(self.n_bins)])
            self.counts = np.vstack([self.counts, np.zeros(self.n_bins)])
        system = simulation.system
        accumulate_transverse_correlation(system.positions, simulation.peculiar_velocities, system.box,
                                          simulation.shear_offset, CORRELATION_TUBE, self.bin_width,
                                          self.sums[block], self.counts[block])
        self.measurements += 1

    def summary(self, box_y: float) -> dict[str, Any]:
        """xi from the complete blocks (NaN with the reason when there are fewer than two, or no minimum)."""
        complete = self.measurements // CORRELATION_BLOCK
        result: dict[str, Any] = {"correlation_blocks": complete, "correlation_length_box_half": 0.5 * box_y,
                                  "correlation_measurements": self.measurements}
        try:
            curves = [correlation_curve(self.sums[k], self.counts[k], self.bin_width) for k in range(complete)]
            if not curves:
                raise ValueError("no complete block of measurements")
            estimate = correlation_length([curve for _, curve in curves], curves[0][0])
        except ValueError as error:
            return {**result, "correlation_length": math.nan, "correlation_length_err": math.nan,
                    "correlation_length_at_box_limit": None, "correlation_minimum": math.nan,
                    "correlation_length_note": str(error)}
        return {**result, "correlation_length": estimate.xi, "correlation_length_err": estimate.xi_err,
                "correlation_length_at_box_limit": estimate.at_box_limit,
                "correlation_minimum": estimate.minimum_value}


def _all_samples(chunks: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    return np.concatenate(chunks) if chunks else np.zeros((0, len(SAMPLE_COLUMNS)))


class CheckpointError(ValueError):
    """A checkpoint cannot be resumed (unreadable, of other parameters or of another physics version)."""


def _placed_system(config: RunConfig) -> ParticleSystem:
    return bidisperse_system(
        config.n, config.phi, config.seed, config.diameters, config.large_fraction, config.box_aspect, config.dim
    )


def _shear(config: RunConfig, system: ParticleSystem) -> ShearSimulation:
    return ShearSimulation(system, config.contact_model, config.rate, config.time_step, config.skin_length,
                           dynamics=config.dynamics, drag=config.drag_coefficient or 1.0,
                           sort_every=config.sort_every)


def start_state(config: RunConfig) -> _Progress:
    """The state a run of ``config`` starts its transient from: particles placed for its seed, their overlaps
    relaxed (FIRE), the shear simulation at step 0 with the configured step."""
    system = _placed_system(config)
    relaxation = relax_overlaps(system, config.contact_model, config.time_step, config.skin_length)
    return _Progress(_shear(config, system), relaxation, config.production_steps,
                     correlation=_CorrelationBlocks.empty(float(system.box[1])))


def save_checkpoint(path: Path, config: RunConfig, progress: _Progress) -> None:
    """Write the complete run state to ``path`` atomically (HDF5)."""
    import h5py

    arrays, scalars = progress.simulation.checkpoint_state()
    samples = _all_samples(progress.chunks)
    with io.atomic_path(path) as temporary, h5py.File(temporary, "w") as handle:
        handle.attrs["format"] = CHECKPOINT_FORMAT
        handle.attrs["config"] = json.dumps(config.identity(), sort_keys=True)
        handle.attrs["physics_version"] = PHYSICS_VERSION
        handle.attrs["engine_seconds"] = progress.engine_seconds
        handle.attrs["wall_seconds"] = progress.wall_seconds
        handle.attrs["production_steps"] = progress.production_steps
        handle.attrs["extensions"] = progress.extensions
        handle.attrs["relaxation"] = json.dumps(vars(progress.relaxation))
        handle.attrs["computed_as"] = json.dumps([asdict(record) for record in progress.computed_as])
        if progress.overlap_step is not None and progress.switch_step is not None:
            handle.attrs["production_dt"] = progress.simulation.dt
            handle.attrs["switch_step"] = progress.switch_step
            handle.attrs["overlap_step"] = json.dumps(vars(progress.overlap_step))
        for key, scalar in scalars.items():
            handle.attrs[key] = scalar
        for key, array in arrays.items():
            handle.create_dataset(f"state/{key}", data=array)
        handle.create_dataset("samples", data=samples)
        if progress.correlation is not None:
            handle.create_dataset("correlation/sums", data=progress.correlation.sums)
            handle.create_dataset("correlation/counts", data=progress.correlation.counts)
            handle.attrs["correlation_measurements"] = progress.correlation.measurements
        for k, frame in enumerate(progress.frames):
            group = handle.create_group(f"frames/{k:06d}")
            for key, value in frame.items():
                if isinstance(value, np.ndarray):
                    group.create_dataset(key, data=value)
                else:
                    group.attrs[key] = value


#: what a refused run checkpoint's message tells its user to do
RUN_CHECKPOINT_REMEDY = "pass --overwrite (jamrheo run) or --retry-failed (jamrheo sweep) to start the point again"


def load_checkpoint(path: Path, config: RunConfig, remedy: str = RUN_CHECKPOINT_REMEDY) -> _Progress:
    """Rebuild the run state saved by ``save_checkpoint``; refuse (``CheckpointError``, naming the file and, by
    ``remedy``, what to do) a checkpoint that is unreadable, of other resolved parameters or of another physics
    version."""
    # only the file's reading is guarded: an error of the code that rebuilds the run from what was read is no
    # damaged file, and --retry-failed, which the message offers, deletes the checkpoint
    try:
        saved = _read_checkpoint(path, config, remedy)
    except CheckpointError:
        raise
    except io.UNREADABLE_HDF5_ERRORS as error:
        raise CheckpointError(f"{path}: corrupt or truncated checkpoint ({type(error).__name__}: {error}); "
                              f"{remedy}") from None
    return _rebuilt_run(saved, config, path, remedy)


@dataclass
class _SavedRun:
    """What a checkpoint holds, read back (``save_checkpoint``'s fields)."""

    arrays: dict[str, NDArray]
    scalars: dict[str, float | int]
    samples: NDArray[np.float64]
    correlation: tuple[NDArray, NDArray, int] | None
    frames: list[dict[str, Any]]
    relaxation: RelaxationResult
    engine_seconds: float
    earlier_wall_seconds: float
    production_steps: int
    extensions: int
    computed_as: list[ComputedStretch]
    overlap_step: OverlapTimeStep | None
    switch_step: int | None
    production_dt: float | None


def _rebuilt_run(saved: _SavedRun, config: RunConfig, path: Path, remedy: str) -> _Progress:
    simulation = _shear(config, _placed_system(config))
    if saved.production_dt is not None:
        simulation.dt = saved.production_dt
    try:
        simulation.restore_state(saved.arrays, saved.scalars)
    except ValueError as error:  # arrays that cannot be this run's state (restore_state checks them)
        raise CheckpointError(f"{path}: corrupt checkpoint ({error}); {remedy}") from None
    chunks = [saved.samples] if saved.samples.size else []
    # a checkpoint written before the correlation was measured resumes with it measured from then on
    correlation = _CorrelationBlocks.empty(float(simulation.system.box[1]))
    if saved.correlation is not None:
        correlation = _CorrelationBlocks(correlation.n_bins, correlation.bin_width, *saved.correlation)
    return _Progress(simulation, saved.relaxation, saved.production_steps, chunks, saved.frames,
                     saved.engine_seconds, saved.extensions, correlation, saved.overlap_step, saved.switch_step,
                     saved.earlier_wall_seconds, computed_as=saved.computed_as)


def _read_checkpoint(path: Path, config: RunConfig, remedy: str) -> _SavedRun:
    import h5py

    with h5py.File(path, "r") as handle:
        written_format = int(handle.attrs["format"])
        if written_format not in READABLE_CHECKPOINT_FORMATS:
            raise CheckpointError(f"{path} was written by another version of jamrheo (checkpoint format "
                                  f"{written_format}, this one reads {READABLE_CHECKPOINT_FORMATS}); {remedy}")
        physics_version = int(handle.attrs.get("physics_version", UNRECORDED_PHYSICS_VERSION))
        if physics_version != PHYSICS_VERSION:
            raise CheckpointError(f"{path} was written by physics version {physics_version}, this is "
                                  f"{PHYSICS_VERSION}: its trajectory cannot be continued with other physics; "
                                  f"{remedy} (jamrheo sweep --recompute-stale)")
        # format 2 stored the unresolved parameters: resolving them now is right, as no default has changed
        # within physics version 1
        if RunConfig(**json.loads(handle.attrs["config"])).identity() != config.identity():
            raise CheckpointError(f"{path} belongs to a run with other parameters (or other code defaults); "
                                  f"{remedy}")
        arrays = {key: np.asarray(value) for key, value in handle["state"].items()}
        scalars: dict[str, float | int] = {
            "step": int(handle.attrs["step"]), "strain_at_build": float(handle.attrs["strain_at_build"]),
            "n_rebuilds": int(handle.attrs["n_rebuilds"]),
        }
        samples = np.asarray(handle["samples"])
        correlation_saved = None
        if "correlation" in handle:
            correlation_saved = (np.asarray(handle["correlation/sums"]), np.asarray(handle["correlation/counts"]),
                                 int(handle.attrs["correlation_measurements"]))
        frames = []
        for name in sorted(handle.get("frames", {})):
            group = handle["frames"][name]
            frame: dict[str, Any] = {key: np.asarray(value) for key, value in group.items()}
            frame.update({key: value.item() if hasattr(value, "item") else value for key, value in group.attrs.items()})
            frames.append(frame)
        relaxation = RelaxationResult(**json.loads(handle.attrs["relaxation"]))
        engine_seconds = float(handle.attrs["engine_seconds"])
        # checkpoints written before wall time was kept: their engine time is a lower bound of it
        earlier_wall_seconds = float(handle.attrs.get("wall_seconds", engine_seconds))
        production_steps = int(handle.attrs["production_steps"])
        extensions = int(handle.attrs["extensions"])
        # checkpoints written before it was kept: how their steps were computed is not known
        # (a later version may add to a record: the fields known here are read)
        computed_as = [ComputedStretch(int(record["from_step"]), record["threads"], record["sort_every"])
                       for record in json.loads(handle.attrs["computed_as"])] if (
            "computed_as" in handle.attrs) else [ComputedStretch(0, None, None)]
        overlap_step, switch_step, production_dt = None, None, None
        if "production_dt" in handle.attrs:
            overlap_step = OverlapTimeStep(**json.loads(handle.attrs["overlap_step"]))
            if rule_changed(config, overlap_step):
                raise CheckpointError(f"{path}: its production step came from an earlier form of the overlap "
                                      f"time-step rule (CHANGELOG); {remedy} (jamrheo sweep --recompute-stale)")
            switch_step = int(handle.attrs["switch_step"])
            production_dt = float(handle.attrs["production_dt"])
    return _SavedRun(arrays, scalars, samples, correlation_saved, frames, relaxation, engine_seconds,
                     earlier_wall_seconds, production_steps, extensions, computed_as, overlap_step, switch_step,
                     production_dt)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), capped by numba's thread limit (NUMBA_NUM_THREADS)."""
    return max(1, min(len(os.sched_getaffinity(0)), max_threads()))


def simulate_state_point(
    config: RunConfig,
    progress: bool = True,
    checkpoint: Path | None = None,
    checkpoint_seconds: float = 600.0,
    cores: int | None = None,
) -> StatePointResult:
    """Run ``config`` in memory; with ``checkpoint``, save there every ``checkpoint_seconds`` and resume from it.

    ``cores``: the cores this point may use (default ``available_cores()``); its thread count is
    ``config.threads_on(cores)``.

    Raises ``SimulationError`` when the run blows up (non-finite numbers, or an overlap above
    ``config.max_overlap``).
    """
    wall_start = time.perf_counter()
    threads = config.threads_on(cores if cores is not None else available_cores())
    check_threads(threads)
    if checkpoint is not None and checkpoint.exists():
        state = load_checkpoint(checkpoint, config)
    else:
        state = start_state(config)
    state.sitting_start = wall_start
    simulation = state.simulation
    simulation.threads = threads
    state.record_computation()
    system = simulation.system
    correlation = state.correlation if state.correlation is not None else _CorrelationBlocks.empty(float(system.box[1]))
    state.correlation = correlation
    clock = CheckpointClock(checkpoint, checkpoint_seconds)
    phase = state.phase(config)

    with tqdm(total=phase.transient_steps + state.production_steps, initial=simulation.step, unit="step",
              disable=not progress, desc=f"phi={config.phi} rate={config.rate:g}", mininterval=1.0,
              smoothing=0.1) as bar:
        if config.dt_rule == "overlap" and state.switch_step is None:
            _advance_through(_chunk_stops(config, config.transient_steps), config, state, bar, clock)
            _switch_time_step(config, state)
            phase = state.phase(config)
            bar.reset(total=phase.transient_steps + state.production_steps)
            bar.update(simulation.step)
        transient_steps = phase.transient_steps
        sample_every = phase.sampling_interval
        snapshot_steps = {transient_steps + round((k + 1) * phase.production_steps / phase.snapshots)
                          for k in range(phase.snapshots)}
        correlation_every = max(1, phase.production_steps // CORRELATION_MEASUREMENTS)
        while True:
            total_steps = transient_steps + state.production_steps
            correlation_steps = set(range(transient_steps + correlation_every, total_steps + 1, correlation_every))
            stops = sorted(stop for stop in set(_chunk_stops(phase, total_steps)) | snapshot_steps | correlation_steps
                           if stop <= total_steps)
            _advance_through(stops, config, state, bar, clock, correlation_steps, snapshot_steps)
            state.chunks = [_all_samples(state.chunks)]
            extended = extended_production_steps(state.chunks[0], phase, system.volume, state.production_steps)
            if extended is None:
                break
            state.production_steps = extended
            state.extensions += 1
            bar.total = transient_steps + extended
            bar.refresh()
    dt = phase.time_step

    samples = _all_samples(state.chunks)
    series = derived_series(samples, config.n, system.volume, config.rate, config.dim)
    series["time"] = series["step"] * dt
    series["strain"] = series["step"] * dt * config.rate
    production = series["step"] > transient_steps
    if np.count_nonzero(production) < MIN_PRODUCTION_SAMPLES:  # RunConfig refuses such runs; a guard only
        raise ValueError(
            f"--strain: the production run gives {np.count_nonzero(production)} samples (at least "
            f"{MIN_PRODUCTION_SAMPLES} needed); increase --strain or decrease --sample-every"
        )
    model = config.contact_model
    production_steps = state.production_steps
    summary = summarise(series, production, phase)
    summary.update(correlation.summary(float(system.box[1])))
    # steps taken: the renumbering at a change of step (``change_time_step``) replaced the transient's count
    steps_taken = int(simulation.step)
    if state.switch_step is not None:
        steps_taken += config.transient_steps - transient_steps
    if state.overlap_step is not None:
        summary.update({
            "dt_rule": config.dt_rule, "transient_dt": config.time_step,
            "dt_overlap_observed": state.overlap_step.observed_overlap,
            "dt_overlap_set": state.overlap_step.set_overlap, "dt_capped": state.overlap_step.capped,
            "dt_overlap_exceeded_fraction": exceeded_fraction(series["max_overlap"][production],
                                                              state.overlap_step.set_overlap),
        })
    series["transverse_correlation_sums"] = correlation.sums
    series["transverse_correlation_counts"] = correlation.counts
    series["transverse_correlation_separations"] = correlation_curve(correlation.sums.sum(axis=0),
                                                                     np.maximum(correlation.counts.sum(axis=0), 1.0),
                                                                     correlation.bin_width)[0]
    summary.update({
        "inputs": config.identity(),
        "physics_version": PHYSICS_VERSION,
        "model": model.model_dump(mode="json"),
        "dt": dt,
        "skin": config.skin_length,
        "box": system.box.tolist(),
        "volume": system.volume,
        "rate": config.rate,
        "phi": config.phi,
        "n": config.n,
        "steps": steps_taken,
        "transient_steps": transient_steps,
        "production_steps": production_steps,
        "production_strain": production_steps * dt * config.rate,
        "extensions": state.extensions,
        "target_met": _target_met(summary, config),
        "sample_every": sample_every,
        "n_samples": int(np.count_nonzero(production)),
        "neighbour_rebuilds": simulation.n_rebuilds,
        "threads": simulation.threads,
        "sort_every": simulation.sort_every,
        "computed_as": [asdict(record) for record in state.computed_as],
        "fire_iterations": state.relaxation.iterations,
        "fire_converged": state.relaxation.converged,
        "wall_seconds": state.wall_seconds,
        "engine_seconds": state.engine_seconds,
        "steps_per_second": steps_taken / state.engine_seconds if state.engine_seconds > 0 else float("nan"),
        "jamrheo_version": version("jamrheo"),
    })
    return StatePointResult(summary, series, system.diameters.copy(), system.masses.copy(), state.frames)


@dataclass
class CheckpointClock:
    """When a running point saves its state to ``path``: ``due`` once ``every_seconds`` of wall time [s] have passed
    since the clock's creation or its last ``save`` (never, with ``path`` None); the caller asks, and saves.
    ``simulate_state_point`` and ``jamrheo.step_bias`` share it so that both save on one rule (neither saves at the end
    of its stretch: what follows decides)."""

    path: Path | None
    every_seconds: float
    last: float = field(default_factory=time.monotonic)

    def due(self) -> bool:
        """Whether the time since the last save (or the clock's start) has reached ``every_seconds``."""
        return self.path is not None and time.monotonic() - self.last >= self.every_seconds

    def save(self, config: RunConfig, state: _Progress) -> None:
        """Write ``state`` of the run of ``config`` to ``path`` (``save_checkpoint``) and restart the clock."""
        if self.path is None:
            raise ValueError("path: this clock has no checkpoint file to save to")
        save_checkpoint(self.path, config, state)
        self.last = time.monotonic()


def _chunk_stops(config: RunConfig, total_steps: int) -> list[int]:
    """Ends of the compiled calls up to ``total_steps``: about CHUNK_PARTICLE_STEPS particle-steps each."""
    chunk = max(10, min(5000, CHUNK_PARTICLE_STEPS // config.n))
    return sorted(set(range(chunk, total_steps, chunk)) | {total_steps})


def refuse_overlap(samples: NDArray[np.float64], config: RunConfig, where: str) -> None:
    """Stop a run (``SimulationError``) whose samples (rows of SAMPLE_COLUMNS) hold an overlap above
    ``config.max_overlap`` [d]; ``where`` ends the message. Non-finite numbers the engine refuses itself."""
    worst_overlap = samples[:, SAMPLE_COLUMNS.index("max_overlap")].max() if samples.size else 0.0
    if worst_overlap > config.max_overlap:
        raise SimulationError(f"overlap {worst_overlap:.3g} d exceeds the safe limit {config.max_overlap} d {where}")


def _advance_through(
    stops: list[int], config: RunConfig, state: _Progress, bar: tqdm, clock: CheckpointClock,
    correlation_steps: set[int] | None = None, snapshot_steps: set[int] | None = None,
) -> None:
    """Advance ``state`` of the run of ``config`` to each stop beyond its step, in compiled calls, up to the last
    stop; measure the velocity correlation at ``correlation_steps``, keep frames at ``snapshot_steps``, stop on a
    blow-up and checkpoint when ``clock`` says so (not at the last stop: the caller decides what follows)."""
    simulation, system = state.simulation, state.simulation.system
    phase = state.phase(config)
    correlation_steps = correlation_steps or set()
    snapshot_steps = snapshot_steps or set()
    last = stops[-1]
    for stop in (stop for stop in stops if simulation.step < stop <= last):
        n_steps = stop - simulation.step
        tic = time.perf_counter()
        new_samples = simulation.advance(n_steps, phase.sampling_interval)
        state.engine_seconds += time.perf_counter() - tic
        state.chunks.append(new_samples)
        bar.update(n_steps)
        refuse_overlap(new_samples, config, f"at strain {simulation.strain:.4g}: reduce --dt or --rate")
        if stop in correlation_steps and state.correlation is not None:
            state.correlation.add(simulation)
        if stop in snapshot_steps:
            state.frames.append({
                "step": simulation.step, "positions": system.positions.copy(),
                "lab_velocities": simulation.lab_velocities, "box": system.box.copy(),
                "shear_offset": simulation.shear_offset, "strain": simulation.strain,
            })
        if stop < last and clock.due():
            clock.save(config, state)


def _switch_time_step(config: RunConfig, state: _Progress) -> None:
    """At the end of the transient of a ``dt_rule = "overlap"`` run: measure the overlap scale, change the step
    (``ShearSimulation.change_time_step``), renumber the transient's samples to the new count and size the
    production by the new step."""
    simulation = state.simulation
    samples = _all_samples(state.chunks)
    overlap_step = overlap_time_step(config, samples[:, SAMPLE_COLUMNS.index("max_overlap")])
    old_steps = simulation.step
    simulation.change_time_step(overlap_step.dt)
    # the last transient sample must land on the new count exactly, so that it stays out of production
    samples[:, 0] = np.minimum(samples[:, 0] * (simulation.step / old_steps), simulation.step)
    state.chunks = [samples]
    for record in state.computed_as:
        record.from_step = min(round(record.from_step * (simulation.step / old_steps)), simulation.step)
    state.overlap_step, state.switch_step = overlap_step, simulation.step
    state.production_steps = state.phase(config).production_steps


def _target_met(summary: dict[str, Any], config: RunConfig) -> bool | None:
    """Whether S, P_zz and T reached ``target_error`` with converged errors (None without a target)."""
    if config.target_error is None:
        return None
    return all(
        _needed_factor(summary[name], summary[f"{name}_err"], name not in summary["errors_unconverged"],
                       config.target_error) <= 1.0
        for name in TARGET_OBSERVABLES
    )


def run_state_point(
    config: RunConfig, out_dir: Path | str, progress: bool = True, checkpoint_seconds: float = 600.0,
    cores: int | None = None,
) -> dict[str, Any]:
    """Run ``config`` and write ``summary.json``, ``timeseries.h5`` (and ``trajectory.gsd``) to ``out_dir``.

    Resumable: ``out_dir/checkpoint.h5`` is written every ``checkpoint_seconds`` and picked up by the
    next call with the same parameters; it is removed once the results are written. Each result file
    appears atomically, ``summary.json`` last, so its presence means the point is complete; an existing
    ``summary.json`` is never replaced (``FileExistsError``): a point is finished once. ``cores``: as for
    ``simulate_state_point``.
    """
    out = Path(out_dir)
    checkpoint = out / CHECKPOINT_NAME
    result = simulate_state_point(config, progress, checkpoint, checkpoint_seconds, cores)
    io.write_timeseries(
        out / "timeseries.h5", result.timeseries,
        {"production_first_step": result.summary["transient_steps"] + 1, "config": result.summary["inputs"],
         "volume": result.summary["volume"], "conventions": "flow y, gradient z, S = -P_yz, peculiar velocities"},
    )
    if result.frames:
        io.write_gsd(out / "trajectory.gsd", result.frames, result.diameters, result.masses)
    io.write_json(out / io.SUMMARY_FILE, result.summary, replace=False)
    checkpoint.unlink(missing_ok=True)
    return result.summary
