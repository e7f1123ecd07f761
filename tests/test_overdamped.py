"""Overdamped (Olsson–Teitel) dynamics: exact two-body relaxation, power balance, dt convergence, refusals."""

import itertools
import math

import numpy as np
import pytest

from jamrheo import (
    ContactModel,
    ParticleSystem,
    RunConfig,
    ShearSimulation,
    bidisperse_system,
    relax_overlaps,
    simulate_state_point,
)
from jamrheo.engine import SAMPLE_COLUMNS

DRAG = 1.0
#: a drag other than 1, so that a drag that divides where it should multiply (or is dropped) cannot pass
OTHER_DRAG = 2.5


def two_overlapping_spheres(overlap: float) -> ParticleSystem:
    """Two unit spheres on the z axis, their surfaces overlapping by ``overlap``, in a box too big to matter."""
    gap = 1.0 - overlap
    positions = np.array([[0.0, 0.0, -0.5 * gap], [0.0, 0.0, 0.5 * gap]])
    return ParticleSystem(positions, np.ones(2), np.ones(2), np.full(3, 8.0))


def overlap_history(model: ContactModel, dt: float, steps: int, overlap: float, drag: float = DRAG) -> np.ndarray:
    system = two_overlapping_spheres(overlap)
    simulation = ShearSimulation(system, model.model_copy(update={"damping": 0.0}), 0.0, dt, 0.1,
                                 dynamics="overdamped", drag=drag)
    history = [overlap]
    for _ in range(steps):
        simulation.advance(1)
        history.append(1.0 - (system.positions[1, 2] - system.positions[0, 2]))
    return np.array(history)


@pytest.mark.parametrize("drag", [DRAG, OTHER_DRAG])
def test_linear_two_body_relaxation_is_euler_exact_and_converges_to_the_exponential(drag):
    """Each sphere moves F / drag, so the overlap obeys d delta/dt = -2 k delta / drag: exp(-2 k t / drag); Euler
    gives exactly (1 - a)^n with a = 2 k dt / drag, whose log differs from -a n by -n a^2 / 2 - n a^3 / 3 - ..."""
    model = ContactModel.preset("linear")
    dt, steps, start = 5e-4, 40, 0.02
    history = overlap_history(model, dt, steps, start, drag)
    a = 2.0 * model.stiffness * dt / drag
    n = np.arange(steps + 1)
    np.testing.assert_allclose(history, start * (1.0 - a) ** n, rtol=1e-9)  # rounding of positions ~ 1e-16 / 1e-3
    log_ratio = np.log(history[-1] / (start * math.exp(-a * steps)))
    assert abs(log_ratio + steps * a**2 / 2) <= steps * a**3  # the next term of the series bounds the rest


def test_hertz_two_body_relaxation_converges_first_order_to_the_exact_solution():
    """d delta/dt = -2 k delta^1.5 / drag has delta(t) = (delta0^-1/2 + k t / drag)^-2; Euler's error at a fixed
    time halves when dt halves (first order: the ratio is 2 + O(dt))."""
    model = ContactModel.preset("hertz")
    start, duration = 0.02, 2e-3
    exact = (start**-0.5 + model.stiffness * duration / DRAG) ** -2
    errors = []
    for dt in (2e-5, 1e-5, 5e-6):
        history = overlap_history(model, dt, round(duration / dt), start)
        errors.append(abs(history[-1] - exact) / exact)
    assert errors[0] < 0.05
    for coarse, fine in itertools.pairwise(errors):
        assert coarse / fine == pytest.approx(2.0, rel=0.1)


@pytest.mark.parametrize("dim, phi, drag", [(3, 0.62, DRAG), (2, 0.84, DRAG), (3, 0.62, OTHER_DRAG)])
def test_power_input_balances_the_drag_dissipation(dim, phi, drag):
    """S gamma V = drag sum |c_i|^2 in steady state (c = F / drag, the velocity relative to the affine flow)."""
    config = RunConfig(dynamics="overdamped", dim=dim, n=300, phi=phi, rate=1e-2, strain=3, transient=1, seed=2,
                       drag=drag)
    result = simulate_state_point(config, progress=False)
    summary, series = result.summary, result.timeseries
    assert summary["shear_stress"] > 0.0
    difference = summary["power_input"] - summary["dissipation_rate"]
    assert abs(difference) < 3.0 * math.hypot(summary["power_input_err"], summary["dissipation_rate_err"])
    # "temperature" is the non-affine velocity variance per component, <|c|^2> / dim, with unit masses
    np.testing.assert_allclose(series["dissipation_rate"], drag * 2.0 * series["kinetic_energy"], rtol=1e-14)
    np.testing.assert_allclose(series["temperature"], 2.0 * series["kinetic_energy"] / (dim * config.n), rtol=1e-14)


@pytest.mark.slow
def test_overdamped_shear_stress_converges_in_dt():
    """S at the default dt and at dt / 2 agree within their statistical errors plus the first-order term."""
    parameters = dict(dynamics="overdamped", n=300, phi=0.66, rate=1e-2, strain=4, transient=1, seed=6)
    default = simulate_state_point(RunConfig(**parameters), progress=False).summary
    finer = simulate_state_point(RunConfig(**parameters, dt=default["dt"] / 2), progress=False).summary
    combined = math.hypot(default["shear_stress_err"], finer["shear_stress_err"])
    assert abs(default["shear_stress"] - finer["shear_stress"]) < 3.0 * combined


def test_bad_combinations_are_refused_by_name():
    with pytest.raises(ValueError, match="damping: the pair dashpot of inertial dynamics"):
        RunConfig(dynamics="overdamped", damping=0.5)
    with pytest.raises(ValueError, match="drag: the reservoir drag of overdamped dynamics"):
        RunConfig(drag=2.0)
    with pytest.raises(ValueError, match="snapshots: GSD trajectories are written for 3D"):
        RunConfig(dim=2, phi=0.8, snapshots=2, n=200)
    with pytest.raises(ValueError, match="box_aspect: a 2D box"):
        RunConfig(dim=2, phi=0.8, box_aspect=(2.0, 1.0, 1.0), n=200)
    with pytest.raises(ValueError, match=r"less than 0\.74 for spheres"):
        RunConfig(phi=0.8)
    overdamped = RunConfig(dynamics="overdamped")
    assert overdamped.contact_model.damping == 0.0 and overdamped.identity()["drag"] == 1.0
    assert RunConfig(**overdamped.identity()).identity() == overdamped.identity()
    with pytest.raises(ValueError, match="no pair dashpot"):
        ShearSimulation(two_overlapping_spheres(0.01), ContactModel.preset("linear"), 0.0, 1e-3, 0.1,
                        dynamics="overdamped")


def packing(dim: int, n: int = 150, seed: int = 3):
    """A dense packing above phi_J: spheres at phi = 0.70, or Olsson-Teitel's disks at phi = 0.86."""
    if dim == 2:
        return bidisperse_system(n, 0.86, seed, dimension=2)
    return bidisperse_system(n, 0.70, seed)


@pytest.mark.parametrize("model_name, duration, dim, drag", [("linear", 0.2, 3, DRAG), ("hertz", 0.02, 3, DRAG),
                                                             ("linear", 0.2, 2, DRAG), ("linear", 0.5, 3, OTHER_DRAG)])
def test_energy_identity_holds_to_first_order_in_dt(model_name, duration, dim, drag):
    """dU/dt = S gamma V - drag sum |c|^2 for overdamped shear (the elastic energy changes by the work of the shear
    minus what the drag dissipates). Euler makes an O(dt^2) error per step, so the residual
    U(t) - U(0) - int (S gamma V - D) dt (trapezoid over every step) halves with dt: measured ratios 2.00-2.01."""
    column = {name: index for index, name in enumerate(SAMPLE_COLUMNS)}
    model = ContactModel.preset(model_name, damping=0.0)
    rate = 0.05
    base = RunConfig(model=model_name, dynamics="overdamped", drag=drag).time_step
    relaxation_step = RunConfig(model=model_name, dynamics="overdamped").time_step  # the same packing at any drag
    residuals = []
    for refinement in (1, 2, 4):
        dt = base / refinement
        system = packing(dim)
        relax_overlaps(system, model, relaxation_step, 0.1)
        simulation = ShearSimulation(system, model, rate, dt, 0.1, dynamics="overdamped", drag=drag)
        first = simulation.observables()
        samples = simulation.advance(round(duration / dt), 1)
        net_power = np.concatenate([
            [-first["p_yz"] * rate * system.volume - first["dissipation_rate"]],
            -samples[:, column["p_yz"]] * rate * system.volume - samples[:, column["dissipation_rate"]],
        ])
        change = samples[-1, column["elastic_energy"]] - first["elastic_energy"]
        residuals.append(change - np.trapezoid(net_power, dx=dt))
        assert abs(change) > 1e3 * abs(residuals[-1])  # the identity is tested on a real change of U
        # pair forces cancel, so the drag-weighted non-affine velocities sum to 0 up to rounding
        non_affine = simulation.peculiar_velocities
        assert np.all(np.abs(non_affine.sum(axis=0)) < 1e-12 * np.abs(non_affine).sum())
        if dim == 2:
            assert np.all(system.positions[:, 0] == 0.0)
    assert residuals[0] * residuals[1] > 0 and residuals[1] * residuals[2] > 0
    for coarse, fine in itertools.pairwise(residuals):
        assert coarse / fine == pytest.approx(2.0, rel=0.1)  # first order: 2 + O(dt)
