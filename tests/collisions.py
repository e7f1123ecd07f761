"""Two-body head-on collision measured from a step-by-step trajectory (shared by the collision tests)."""

from __future__ import annotations

import math

import numpy as np

from jamrheo import ContactModel, ParticleSystem, ShearSimulation


def head_on_collision(
    model: ContactModel, diameter: float, mass: float, speed: float, dt: float, phase: float = 0.5
):
    """Two equal spheres approaching along x at relative speed ``speed``; no shear.

    ``phase`` in [0, 1) places the first touch at that fraction of a time step.

    Returns ``(restitution, contact_time)``: the ratio of separating to approaching relative speed and
    the time between the two zero crossings of the gap |r_ij| - d, each crossing located by linear
    interpolation between steps (the gap is linear in t before contact, so the start is exact; at the
    end its curvature errs by ~ zeta dt^2 / m, far below the tolerances used).
    """
    gap0 = (2.0 + phase) * speed * dt
    positions = np.array([[-0.5 * (diameter + gap0), 0.0, 0.0], [0.5 * (diameter + gap0), 0.0, 0.0]])
    system = ParticleSystem(
        positions=positions, diameters=np.full(2, diameter), masses=np.full(2, mass), box=np.full(3, 20.0)
    )
    velocities = np.array([[0.5 * speed, 0.0, 0.0], [-0.5 * speed, 0.0, 0.0]])
    simulation = ShearSimulation(system, model, 0.0, dt, skin=0.5 * diameter, velocities=velocities)
    times = [0.0]
    gaps = [gap0]
    crossings = []
    max_steps = int(50 * math.pi * math.sqrt(mass / model.stiffness) / dt) + 1000
    for _ in range(max_steps):
        simulation.advance(1)
        gap = system.positions[1, 0] - system.positions[0, 0] - diameter
        time = simulation.step * dt
        if (gap < 0.0) != (gaps[-1] < 0.0):
            fraction = gaps[-1] / (gaps[-1] - gap)
            crossings.append(times[-1] + fraction * dt)
        times.append(time)
        gaps.append(gap)
        if len(crossings) == 2 and gap > 0.0:
            break
    assert len(crossings) == 2, "the spheres did not separate"
    relative_speed = simulation.peculiar_velocities[1, 0] - simulation.peculiar_velocities[0, 0]
    return relative_speed / speed, crossings[1] - crossings[0]


def damped_oscillator(model: ContactModel, reduced_mass: float) -> tuple[float, float]:
    """Exact restitution and contact time of m x'' = -k x - zeta x' (linear law, underdamped)."""
    decay = model.damping / (2.0 * reduced_mass)
    frequency = math.sqrt(model.stiffness / reduced_mass - decay**2)
    contact_time = math.pi / frequency
    return math.exp(-decay * contact_time), contact_time
