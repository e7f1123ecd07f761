"""Neighbour lists and forces under Lees–Edwards shift against the image-enumeration reference."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reference
from jamrheo import ContactModel, ShearSimulation, bidisperse_system, neighbour_list, relax_overlaps
from jamrheo.kernels import contacts, threaded
from jamrheo.kernels.specialise import recompile

SKIN = 0.1


def listed_pairs(start, index):
    pairs = [(i, int(j)) for i in range(len(start) - 1) for j in index[start[i]:start[i + 1]]]
    return pairs


@st.composite
def sheared_boxes(draw):
    n = draw(st.integers(min_value=2, max_value=120))
    box = np.array([draw(st.floats(min_value=3.4, max_value=7.0)) for _ in range(3)])
    # offsets far from 0 and close to +-Ly/2 are where image bookkeeping usually breaks
    kind = draw(st.sampled_from(["zero", "half", "uniform", "tiny"]))
    if kind == "zero":
        offset = 0.0
    elif kind == "half":
        offset = draw(st.sampled_from([-0.5, 0.5 - 1e-12])) * box[1] + draw(st.floats(-1e-6, 1e-6))
    elif kind == "tiny":
        offset = draw(st.floats(-1e-9, 1e-9))
    else:
        offset = draw(st.floats(-0.5, 0.5)) * box[1]
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    positions = (rng.random((n, 3)) - 0.5) * box
    # push some particles onto the z faces so that pairs straddle the sheared boundary
    on_face = rng.random(n) < 0.3
    positions[on_face, 2] = np.where(rng.random(on_face.sum()) < 0.5, -0.5, 0.5 - 1e-9) * box[2]
    diameters = np.where(rng.random(n) < 0.5, 1.0, 0.7)
    return positions, diameters, box, offset


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sheared_boxes())
def test_cell_list_equals_brute_force_under_lees_edwards(case):
    positions, diameters, box, offset = case
    start, index = neighbour_list(positions, diameters, box, offset, SKIN)
    pairs = listed_pairs(start, index)
    assert len(pairs) == len(set(pairs)), "a pair is listed twice"
    assert all(i < j for i, j in pairs)
    assert set(pairs) == reference.pairs_within(positions, diameters, box, offset, SKIN)
    brute_start, brute_index = neighbour_list(positions, diameters, box, offset, SKIN, brute_force=True)
    assert set(listed_pairs(brute_start, brute_index)) == set(pairs)


def dense_shear(rate=0.05, n=150, phi=0.66, seed=3, dim=3):
    """A fast shear of a dense packing: spheres, or with ``dim`` = 2 Olsson-Teitel's disks at ``phi`` + 0.2 (the
    same distance above their jamming point) in the y-z plane."""
    model = ContactModel.preset("linear")
    if dim == 2:
        system = bidisperse_system(n, phi + 0.2, seed, dimension=2)
    else:
        system = bidisperse_system(n, phi, seed)
    relax_overlaps(system, model, dt=0.002, skin=SKIN)
    rng = np.random.default_rng(seed)
    velocities = 0.05 * rng.standard_normal(system.positions.shape)
    if dim == 2:
        velocities[:, 0] = 0.0
    velocities -= velocities.mean(axis=0)
    # these tests read the engine's list beside the public arrays: keep the particles' own storage order
    return ShearSimulation(system, model, rate, dt=0.002, skin=SKIN, velocities=velocities, sort_every=0), model


@pytest.mark.parametrize("dim", [3, 2])
def test_list_stays_complete_and_forces_match_reference_during_shear(dim):
    """At random times of a fast shear the list still holds every contact and the forces are exact.

    This checks the image offset and the velocity jump gamma * Lz across the sheared boundary: a sign
    error in either changes the dashpot force of every pair straddling it by zeta * gamma * Lz. In 2D the
    same kernels run disks with x = 0 in a box one plane thick.
    """
    simulation, model = dense_shear(dim=dim)
    rng = np.random.default_rng(7)
    system = simulation.system
    for _ in range(6):
        simulation.advance(int(rng.integers(50, 400)))
        offset = simulation.shear_offset
        touching = reference.pairs_within(system.positions, system.diameters, system.box, offset, 0.0)
        listed = set(listed_pairs(simulation._start, simulation._index))
        assert touching <= listed
        expected = reference.contact_forces(
            system.positions, simulation.peculiar_velocities, system.diameters, system.box, offset,
            simulation.shear_rate, model.stiffness, model.exponent, model.damping,
        )
        computed = simulation.force_on_current_state()
        # same formula, different summation order: rounding only
        np.testing.assert_allclose(computed, expected, rtol=0, atol=1e-11 * np.abs(expected).max())
    assert abs(simulation.shear_offset) > 0.0 and simulation.n_rebuilds > 0
    if dim == 2:
        assert np.all(system.positions[:, 0] == 0.0)


@pytest.mark.parametrize("exponent, stiffness", [(1.0, 100.0), (1.5, 1.0e4), (1.25, 1.0e3)])
def test_every_compiled_pair_law_matches_reference(exponent, stiffness):
    """The pair loop is compiled once per law (alpha = 1, 3/2, any: ``contacts.compile_sweep_variants``) and per
    whether it records observables; each variant gives the reference forces, and recording does not change them."""
    simulation, _ = dense_shear()
    simulation.advance(300)
    model = ContactModel(name="custom", exponent=exponent, stiffness=stiffness)
    system = simulation.system
    offset = simulation.shear_offset
    expected = reference.contact_forces(
        system.positions, simulation.peculiar_velocities, system.diameters, system.box, offset,
        simulation.shear_rate, model.stiffness, model.exponent, model.damping,
    )
    computed, results = {}, {}
    for observed in (False, True):
        forces, virial = np.zeros_like(system.positions), np.full((3, 3), np.nan)
        results[observed] = contacts.contact_forces(
            system.positions, simulation.peculiar_velocities, system.diameters, system.box, offset,
            simulation.shear_rate, simulation._start, simulation._index, model.stiffness, model.exponent,
            model.exponent_code, model.damping, 0.0, forces, virial, observed,
        )
        computed[observed] = forces
        np.testing.assert_allclose(forces, expected, rtol=0, atol=1e-11 * np.abs(expected).max())
        if not observed:
            assert np.isnan(virial).all() and results[False] == (0.0, 0.0, 0, 0.0)  # nothing recorded
    np.testing.assert_array_equal(computed[False], computed[True])
    assert results[True][2] > 0 and np.isfinite(virial).all() and np.abs(virial).max() > 0.0


def test_each_sweep_variant_is_compiled_with_its_own_law_and_flag():
    """Equal forces cannot show a variant that fell back to the generic law: check the bindings themselves."""
    laws = {"0": contacts.overlap_power_linear, "1": contacts.overlap_power_hertz, "2": contacts.overlap_power_any}
    for engine_sweep in (contacts._sweep_serial, threaded._sweep_threaded):
        dispatched = engine_sweep.py_func.__globals__
        names = [name for name in engine_sweep.py_func.__code__.co_names if name.startswith("sweep_")]
        assert len(names) == 6
        for name in names:
            _, code, what = name.split("_")
            variant_globals = dispatched[name].py_func.__globals__
            assert variant_globals["overlap_power"] is laws[code]
            assert variant_globals["RECORD_OBSERVABLES"] is (what == "observed")


def test_recompile_refuses_a_binding_the_source_does_not_use():
    with pytest.raises(ValueError, match="RECORD_OBSERVABLE"):
        recompile(contacts.sweep_pairs, "never_compiled", RECORD_OBSERVABLE=False)


def test_recompile_keeps_the_kernels_own_compile_options():
    """A twin of an ``inline="always"`` kernel is inlined too (its options are not reset to njit's defaults)."""
    twin = recompile(contacts.overlap_power_hertz, "overlap_power_hertz_twin_never_called", parallel=False)
    assert twin.targetoptions["inline"] == "always" == contacts.overlap_power_hertz.targetoptions["inline"]
    assert twin.targetoptions["parallel"] is False and threaded.sllod_advance.targetoptions["parallel"] is True


@pytest.mark.parametrize("dimension", [3, 2])
def test_the_engine_refuses_a_skin_beyond_the_unique_minimum_image(dimension):
    """A pair within the list's reach (largest diameter + skin) must have one minimum image: skin <= L/2 - d_max."""
    system = bidisperse_system(60, 0.5, 1, dimension=dimension)
    model = ContactModel.preset("linear")
    shortest = system.box.min() if dimension == 3 else system.box[1:].min()
    largest_allowed = 0.5 * shortest - 1.0
    ShearSimulation(system, model, 1e-3, 0.002, 0.99 * largest_allowed)
    with pytest.raises(ValueError, match=r"skin: must be at most L/2 - d_max"):
        ShearSimulation(system, model, 1e-3, 0.002, 1.01 * largest_allowed)
    for bad in (0.0, -0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"skin: must be a number > 0"):
            ShearSimulation(system, model, 1e-3, 0.002, bad)
