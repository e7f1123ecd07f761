"""One state point, start to finish: placement, FIRE, transient shear, production, averages, files."""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from jamrheo import io
from jamrheo.config import RunConfig
from jamrheo.engine import SAMPLE_COLUMNS, ShearSimulation, bidisperse_system, relax_overlaps
from jamrheo.statistics import blocking_estimate

#: Steps per compiled call: long enough that Python overhead is negligible, short enough for a live bar.
CHUNK_STEPS = 5000


@dataclass
class StatePointResult:
    """Averages (``summary``), sampled series, species arrays and GSD frames of one state point."""

    summary: dict[str, Any]
    timeseries: dict[str, NDArray[np.float64]]
    diameters: NDArray[np.float64]
    masses: NDArray[np.float64]
    frames: list[dict[str, Any]]


def derived_series(samples: NDArray[np.float64], n: int, volume: float, rate: float) -> dict[str, NDArray]:
    """Observables per sample from the raw sample table (columns SAMPLE_COLUMNS)."""
    raw = {name: samples[:, column] for column, name in enumerate(SAMPLE_COLUMNS)}
    shear_stress = -raw["p_yz"]
    return {
        **raw,
        "shear_stress": shear_stress,
        "pressure_zz": raw["p_zz"],
        "pressure": (raw["p_xx"] + raw["p_yy"] + raw["p_zz"]) / 3.0,
        "temperature": 2.0 * raw["kinetic_energy"] / (3.0 * n),
        "coordination": 2.0 * raw["contacts"] / n,
        "power_input": shear_stress * rate * volume,
    }


AVERAGED = (
    "shear_stress", "pressure_zz", "pressure", "temperature", "coordination",
    "dissipation_rate", "power_input", "elastic_energy",
)


def summarise(series: dict[str, NDArray], config: RunConfig) -> dict[str, Any]:
    summary: dict[str, Any] = {}
    unconverged = []
    for name in AVERAGED:
        estimate = blocking_estimate(series[name])
        summary[name] = estimate.mean
        summary[f"{name}_err"] = estimate.error
        if not estimate.converged:
            unconverged.append(name)
    summary["elastic_energy_per_particle"] = summary["elastic_energy"] / config.n
    summary["errors_unconverged"] = unconverged
    summary["max_overlap"] = float(np.max(series["max_overlap"]))
    return summary


def simulate_state_point(config: RunConfig, progress: bool = True) -> StatePointResult:
    """Run ``config`` in memory, writing nothing."""
    wall_start = time.perf_counter()
    model = config.contact_model
    dt = config.time_step
    skin = config.skin_length
    system = bidisperse_system(
        config.n, config.phi, config.seed, config.diameters, config.large_fraction, config.box_aspect
    )
    relaxation = relax_overlaps(system, model, dt, skin)
    simulation = ShearSimulation(system, model, config.rate, dt, skin)

    transient_steps = config.transient_steps
    production_steps = config.production_steps
    total_steps = transient_steps + production_steps
    sample_every = config.sampling_interval
    snapshot_steps = [
        transient_steps + round((k + 1) * production_steps / config.snapshots) for k in range(config.snapshots)
    ]
    stops = sorted(set(range(CHUNK_STEPS, total_steps, CHUNK_STEPS)) | set(snapshot_steps) | {total_steps})
    stops = [stop for stop in stops if 0 < stop <= total_steps]

    chunks = []
    frames: list[dict[str, Any]] = []
    engine_seconds = 0.0
    with tqdm(total=total_steps, unit="step", disable=not progress, desc=f"phi={config.phi} rate={config.rate:g}",
              mininterval=1.0, smoothing=0.1) as bar:
        for stop in stops:
            n_steps = stop - simulation.step
            tic = time.perf_counter()
            chunks.append(simulation.advance(n_steps, sample_every))
            engine_seconds += time.perf_counter() - tic
            bar.update(n_steps)
            if stop in snapshot_steps:
                frames.append({
                    "step": simulation.step, "positions": system.positions.copy(),
                    "lab_velocities": simulation.lab_velocities, "box": system.box.copy(),
                    "shear_offset": simulation.shear_offset, "strain": simulation.strain,
                })
    samples = np.concatenate(chunks) if chunks else np.zeros((0, len(SAMPLE_COLUMNS)))
    series = derived_series(samples, config.n, system.volume, config.rate)
    series["time"] = series["step"] * dt
    series["strain"] = series["step"] * dt * config.rate
    production = series["step"] > transient_steps
    if np.count_nonzero(production) < 2:
        raise ValueError(
            f"--strain: the production run gives {np.count_nonzero(production)} samples; "
            "increase --strain or decrease --sample-every"
        )
    summary = summarise({name: values[production] for name, values in series.items()}, config)
    summary.update({
        "inputs": config.model_dump(mode="json"),
        "model": model.model_dump(mode="json"),
        "dt": dt,
        "skin": skin,
        "box": system.box.tolist(),
        "volume": system.volume,
        "rate": config.rate,
        "phi": config.phi,
        "n": config.n,
        "steps": int(simulation.step),
        "transient_steps": transient_steps,
        "production_steps": production_steps,
        "sample_every": sample_every,
        "n_samples": int(np.count_nonzero(production)),
        "neighbour_rebuilds": simulation.n_rebuilds,
        "fire_iterations": relaxation.iterations,
        "fire_converged": relaxation.converged,
        "wall_seconds": time.perf_counter() - wall_start,
        "engine_seconds": engine_seconds,
        "steps_per_second": simulation.step / engine_seconds if engine_seconds > 0 else float("nan"),
        "jamrheo_version": version("jamrheo"),
    })
    return StatePointResult(summary, series, system.diameters.copy(), system.masses.copy(), frames)


def run_state_point(config: RunConfig, out_dir: Path | str, progress: bool = True) -> dict[str, Any]:
    """Run ``config`` and write ``summary.json``, ``timeseries.h5`` (and ``trajectory.gsd``) to ``out_dir``.

    Nothing is written until the run has finished; each file appears atomically.
    """
    out = Path(out_dir)
    result = simulate_state_point(config, progress=progress)
    io.write_timeseries(
        out / "timeseries.h5", result.timeseries,
        {"production_first_step": result.summary["transient_steps"] + 1, "config": result.summary["inputs"],
         "volume": result.summary["volume"], "conventions": "flow y, gradient z, S = -P_yz, peculiar velocities"},
    )
    if result.frames:
        io.write_gsd(out / "trajectory.gsd", result.frames, result.diameters, result.masses)
    io.write_json(out / "summary.json", result.summary)
    return result.summary

