"""Invariants: energy without damping or shear, momentum always."""

import numpy as np
import pytest

from jamrheo import ContactModel, RunConfig, ShearSimulation, bidisperse_system, relax_overlaps

SKIN = 0.1


def jammed_packing(model, n=200, phi=0.70, seed=11, dim=3):
    """Spheres at ``phi``, or with ``dim`` = 2 Olsson-Teitel's disks (1 : 1.4) at ``phi`` + 0.16 in the y-z plane
    (as far above their jamming point, 0.84, as ``phi`` is above the spheres' 0.646)."""
    if dim == 2:
        system = bidisperse_system(n, phi + 0.16, seed, dimension=2)
    else:
        system = bidisperse_system(n, phi, seed)
    relax_overlaps(system, model, dt=0.002, skin=SKIN)
    return system


@pytest.mark.parametrize("model_name, dim", [("linear", 3), ("hertz", 3), ("linear", 2)])
def test_energy_is_conserved_without_damping_or_shear(model_name, dim):
    model = ContactModel.preset(model_name, damping=0.0)
    system = jammed_packing(model, dim=dim)
    rng = np.random.default_rng(5)
    velocities = rng.standard_normal(system.positions.shape) * 0.05 / np.sqrt(system.masses)[:, None]
    if dim == 2:
        velocities[:, 0] = 0.0
    velocities -= np.average(velocities, axis=0, weights=system.masses)
    dt = RunConfig(model=model_name).time_step
    simulation = ShearSimulation(system, model, 0.0, dt, SKIN, velocities=velocities)

    def total_energy():
        observed = simulation.observables()
        return observed["kinetic_energy"] + observed["elastic_energy"]

    initial = total_energy()
    energies = []
    for _ in range(20):
        simulation.advance(500)
        energies.append(total_energy())
    assert simulation.step == 10_000
    assert simulation.n_rebuilds > 0  # the test must cross neighbour-list rebuilds
    if dim == 2:
        assert np.all(system.positions[:, 0] == 0.0) and np.all(simulation.peculiar_velocities[:, 0] == 0.0)
    # issue #2: relative drift below 1e-4 over 1e4 steps
    assert abs(energies[-1] - initial) / initial < 1e-4
    assert np.max(np.abs(np.array(energies) - initial)) / initial < 1e-4


@pytest.mark.parametrize("rate", [0.0, 0.05])
def test_momentum_is_conserved(rate):
    model = ContactModel.preset("linear")
    system = jammed_packing(model, phi=0.66)
    rng = np.random.default_rng(9)
    velocities = 0.1 * rng.standard_normal(system.positions.shape)
    velocities -= np.average(velocities, axis=0, weights=system.masses)
    simulation = ShearSimulation(system, model, rate, 0.002, SKIN, velocities=velocities)
    scale = np.sum(system.masses[:, None] * np.abs(velocities))

    def momentum():
        return system.masses @ simulation.peculiar_velocities

    simulation.advance(5000)
    assert simulation.n_rebuilds > 0
    # pairwise forces cancel exactly only up to rounding: ~ sqrt(steps) * eps * (sum |m v|)
    assert np.all(np.abs(momentum()) < 1e-11 * scale)
