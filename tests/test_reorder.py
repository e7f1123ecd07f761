"""Spatial re-sorting of the particles changes the order of rows, never the physics."""

import numpy as np
import pytest

from jamrheo import (
    ContactModel,
    RunConfig,
    ShearSimulation,
    bidisperse_system,
    engine,
    relax_overlaps,
    simulate_state_point,
)
from jamrheo.run import TIMING_FIELDS


def sheared(reorder_every):
    model = ContactModel.preset("linear")
    system = bidisperse_system(300, 0.64, seed=2)
    relax_overlaps(system, model, 0.002, 0.1)
    rng = np.random.default_rng(1)
    velocities = 0.02 * rng.standard_normal(system.positions.shape)
    return ShearSimulation(system, model, 0.02, 0.002, 0.1, velocities=velocities, reorder_every=reorder_every)


def test_resorted_run_follows_the_same_trajectory():
    plain, resorted = sheared(0), sheared(50)
    original_diameters = plain.system.diameters.copy()
    plain_samples = plain.advance(400, sample_every=100)
    resorted_samples = resorted.advance(400, sample_every=100)
    assert sorted(resorted.particle_ids.tolist()) == list(range(300))
    assert not np.array_equal(resorted.particle_ids, np.arange(300))  # it did re-sort
    np.testing.assert_array_equal(resorted.in_original_order(resorted.system.diameters), original_diameters)
    # the same trajectory up to the rounding of a different summation order (400 steps: no chaos yet)
    np.testing.assert_allclose(resorted.in_original_order(resorted.system.positions), plain.system.positions,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(resorted_samples, plain_samples, rtol=1e-8, atol=1e-12)


def test_resume_with_resorting_is_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "REORDER_MIN_PARTICLES", 10)
    monkeypatch.setattr(engine, "REORDER_INTERVAL", 700)
    config = RunConfig(n=60, phi=0.62, rate=2e-2, strain=0.6, transient=0.1, snapshots=2, seed=5)
    checkpoint = tmp_path / "checkpoint.h5"
    reference = simulate_state_point(config, progress=False)
    simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    resumed = simulate_state_point(config, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    drop = TIMING_FIELDS
    assert {k: v for k, v in resumed.summary.items() if k not in drop} == \
        {k: v for k, v in reference.summary.items() if k not in drop}
    # frames and species come back in the original particle order
    np.testing.assert_array_equal(resumed.diameters, reference.diameters)
    assert resumed.diameters[0] == pytest.approx(1.0) and resumed.diameters[-1] == pytest.approx(0.7)
    for mine, theirs in zip(resumed.frames, reference.frames, strict=True):
        np.testing.assert_array_equal(mine["positions"], theirs["positions"])
