"""Two-body head-on collisions against the exact damped oscillator (linear) and a converged run (Hertz)."""

import numpy as np
import pytest

from collisions import damped_oscillator, head_on_collision
from jamrheo import ContactModel, RunConfig

SMALL_DIAMETER = 0.7
SMALL_MASS = 0.7**3


@pytest.mark.parametrize("speed", [0.1, 1.0])
@pytest.mark.parametrize("diameter,mass", [(SMALL_DIAMETER, SMALL_MASS), (1.0, 1.0)])
def test_linear_collision_matches_damped_oscillator(speed, diameter, mass):
    model = ContactModel.preset("linear")
    dt = RunConfig(model="linear").time_step
    restitution, contact_time = head_on_collision(model, diameter, mass, speed, dt)
    exact_restitution, exact_contact_time = damped_oscillator(model, 0.5 * mass)
    # 0.5% is the accuracy the default dt promises (issue #2); the small pair is the worst case.
    assert restitution == pytest.approx(exact_restitution, rel=5e-3)
    assert contact_time == pytest.approx(exact_contact_time, rel=5e-3)


def test_linear_collision_accuracy_holds_for_every_contact_phase():
    """A contact opens and closes at an arbitrary point inside a step; the bound must hold for all."""
    model = ContactModel.preset("linear")
    dt = RunConfig(model="linear").time_step
    exact_restitution, exact_contact_time = damped_oscillator(model, 0.5 * SMALL_MASS)
    for phase in np.linspace(0.0, 1.0, 16, endpoint=False):
        restitution, contact_time = head_on_collision(model, SMALL_DIAMETER, SMALL_MASS, 1.0, dt, phase)
        assert restitution == pytest.approx(exact_restitution, rel=5e-3), phase
        assert contact_time == pytest.approx(exact_contact_time, rel=5e-3), phase


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_hertz_restitution_matches_converged_reference(speed):
    model = ContactModel.preset("hertz")
    dt = RunConfig(model="hertz").time_step
    reference_fine, _ = head_on_collision(model, SMALL_DIAMETER, SMALL_MASS, speed, dt / 32)
    reference_finer, _ = head_on_collision(model, SMALL_DIAMETER, SMALL_MASS, speed, dt / 64)
    # the reference itself is converged far below the tolerance of the default-dt check
    assert reference_fine == pytest.approx(reference_finer, rel=2e-4)
    restitution, _ = head_on_collision(model, SMALL_DIAMETER, SMALL_MASS, speed, dt)
    assert restitution == pytest.approx(reference_finer, rel=5e-3)


def test_undamped_collision_is_elastic():
    model = ContactModel.preset("linear", damping=0.0)
    dt = RunConfig(model="linear").time_step
    restitution, contact_time = head_on_collision(model, SMALL_DIAMETER, SMALL_MASS, 1.0, dt)
    # velocity Verlet with a force continuous at contact: energy error O(dt^2) ~ (pi/50)^2 / 24
    assert restitution == pytest.approx(1.0, abs=1e-3)
    assert contact_time == pytest.approx(damped_oscillator(model, 0.5 * SMALL_MASS)[1], rel=5e-3)
