"""Steady shear: power balance, Bagnold scaling at low density, time-step convergence."""

import math

import pytest

from jamrheo import RunConfig, simulate_state_point


def summary(**parameters):
    return simulate_state_point(RunConfig(**parameters), progress=False).summary


@pytest.mark.parametrize("phi", [0.50, 0.62])
def test_power_input_balances_dissipation(phi):
    """In steady state S gamma V = D: the work of the shear is dissipated by the dashpots."""
    result = summary(n=300, phi=phi, rate=1e-2, strain=3, transient=1, seed=2)
    difference = result["power_input"] - result["dissipation_rate"]
    combined_error = math.hypot(result["power_input_err"], result["dissipation_rate_err"])
    assert result["shear_stress"] > 0.0
    assert abs(difference) < 3.0 * combined_error


def test_bagnold_scaling_at_low_density():
    """At phi = 0.5, far below jamming, S is proportional to gamma**2 (Bagnold)."""
    slow = summary(n=300, phi=0.50, rate=1e-2, strain=3, transient=1, seed=4)
    fast = summary(n=300, phi=0.50, rate=4e-2, strain=3, transient=1, seed=4)
    slope = math.log(fast["shear_stress"] / slow["shear_stress"]) / math.log(4.0)
    slope_error = math.hypot(
        slow["shear_stress_err"] / slow["shear_stress"], fast["shear_stress_err"] / fast["shear_stress"]
    ) / math.log(4.0)
    assert abs(slope - 2.0) < 3.0 * slope_error + 0.05  # 0.05: soft-sphere correction ~ gamma sqrt(m/k)
    temperature_slope = math.log(fast["temperature"] / slow["temperature"]) / math.log(4.0)
    assert temperature_slope == pytest.approx(2.0, abs=0.2)


@pytest.mark.slow
def test_shear_stress_converged_in_dt_at_dense_state_point():
    parameters = dict(n=500, phi=0.66, rate=1e-2, strain=5, transient=1, seed=6)
    default = summary(**parameters)
    halved = summary(**parameters, dt=0.5 * RunConfig(**parameters).default_dt())
    combined_error = math.hypot(default["shear_stress_err"], halved["shear_stress_err"])
    assert abs(default["shear_stress"] - halved["shear_stress"]) < 3.0 * combined_error
