"""2D disks (the y-z plane, x = 0) through the 3D kernels: neighbour lists, area fraction, conservation, shear."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference
from jamrheo import ContactModel, RunConfig, ShearSimulation, bidisperse_system, neighbour_list, simulate_state_point
from jamrheo.config import PLANE_THICKNESS

SKIN = 0.1


@st.composite
def sheared_planes(draw, thin_x_3d=False):
    """Disks in a sheared y-z plane (x = 0), or with ``thin_x_3d`` spheres in a box narrower than three cells
    along x (which the cell list searches as one cell)."""
    n = draw(st.integers(min_value=2, max_value=150))
    box = np.array([PLANE_THICKNESS, *[draw(st.floats(min_value=3.4, max_value=12.0)) for _ in range(2)]])
    if thin_x_3d:
        box[0] = draw(st.floats(min_value=2.2, max_value=3.29))
    offset = draw(st.floats(-0.5, 0.5)) * box[1]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    positions = (rng.random((n, 3)) - 0.5) * box
    if not thin_x_3d:
        positions[:, 0] = 0.0
    on_face = rng.random(n) < 0.3
    positions[on_face, 2] = np.where(rng.random(on_face.sum()) < 0.5, -0.5, 0.5 - 1e-9) * box[2]
    diameters = np.where(rng.random(n) < 0.5, 1.0, 1.0 / 1.4)
    return positions, diameters, box, offset


def assert_cell_list_equals_brute_force(positions, diameters, box, offset):
    start, index = neighbour_list(positions, diameters, box, offset, SKIN)
    pairs = [(i, int(j)) for i in range(len(start) - 1) for j in index[start[i]:start[i + 1]]]
    assert len(pairs) == len(set(pairs))
    assert set(pairs) == reference.pairs_within(positions, diameters, box, offset, SKIN)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheared_planes())
def test_2d_cell_list_equals_brute_force_under_lees_edwards(case):
    assert_cell_list_equals_brute_force(*case)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheared_planes(thin_x_3d=True))
def test_3d_box_thinner_than_three_cells_along_x_is_searched_as_one_cell(case):
    assert_cell_list_equals_brute_force(*case)


def test_2d_placement_has_the_area_fraction_and_olsson_teitel_species():
    system = bidisperse_system(500, 0.84, 3, dimension=2)
    assert system.volume_fraction == pytest.approx(0.84, rel=1e-12)
    assert system.volume == pytest.approx(system.box[1] * system.box[2], rel=1e-15)
    assert np.all(system.positions[:, 0] == 0.0)
    assert set(np.round(system.diameters, 12)) == {1.0, round(1 / 1.4, 12)}
    assert np.allclose(system.masses[system.diameters < 1], (1 / 1.4) ** 2)  # disks: m ~ d^2
    # the species are the dimension's own by default (1 : 0.7 for spheres), and only 2 and 3 exist
    assert set(np.round(bidisperse_system(20, 0.6, 3).diameters, 12)) == {1.0, 0.7}
    with pytest.raises(ValueError, match="dimension: must be 2 or 3"):
        bidisperse_system(20, 0.6, 3, dimension=1)


def test_2d_inertial_shear_keeps_x_zero_and_conserves_momentum():
    model = ContactModel.preset("linear")
    system = bidisperse_system(200, 0.86, 5, dimension=2)
    rng = np.random.default_rng(1)
    velocities = 0.05 * rng.standard_normal(system.positions.shape)
    velocities[:, 0] = 0.0
    velocities -= np.average(velocities, axis=0, weights=system.masses)
    simulation = ShearSimulation(system, model, 0.02, 0.002, SKIN, velocities=velocities)
    scale = np.sum(system.masses[:, None] * np.abs(velocities))
    simulation.advance(4000)
    assert simulation.n_rebuilds > 0
    assert np.all(system.positions[:, 0] == 0.0) and np.all(simulation.peculiar_velocities[:, 0] == 0.0)
    # pairwise forces cancel up to rounding, ~ sqrt(steps) eps sum |m v| (as in tests/test_conservation.py)
    assert np.all(np.abs(system.masses @ simulation.peculiar_velocities) < 1e-11 * scale)


def test_2d_steady_shear_balances_power_and_its_temperature_counts_two_components():
    config = RunConfig(dim=2, n=300, phi=0.80, rate=2e-2, strain=3, transient=1, seed=2)
    result = simulate_state_point(config, progress=False)
    summary = result.summary
    difference = summary["power_input"] - summary["dissipation_rate"]
    assert summary["shear_stress"] > 0.0
    assert abs(difference) < 3.0 * math.hypot(summary["power_input_err"], summary["dissipation_rate_err"])
    series = result.timeseries
    np.testing.assert_allclose(series["temperature"], series["kinetic_energy"] / config.n, rtol=1e-14)
    np.testing.assert_allclose(series["pressure"], (series["p_yy"] + series["p_zz"]) / 2, rtol=1e-14)
    assert np.all(series["p_xx"] == 0.0)  # nothing acts along x
    # the transverse velocity correlation is accumulated over the production run, in 10 blocks of 40 measurements
    assert summary["correlation_blocks"] == 10 and series["transverse_correlation_sums"].shape[0] == 10
    assert summary["correlation_length_box_half"] == pytest.approx(result.summary["box"][1] / 2)
    assert math.isfinite(summary["correlation_length"]) and summary["correlation_length_err"] > 0
