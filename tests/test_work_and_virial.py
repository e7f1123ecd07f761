"""Work and virial: the SLLOD energy identity, the virial as a strain derivative, Hertz under shear, resume.

Conventions (docs/conventions.md): flow along y, gradient along z, S = -P_yz, peculiar velocities.
"""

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
from jamrheo.run import CHUNK_PARTICLE_STEPS, CORRELATION_MEASUREMENTS, TIMING_FIELDS, load_checkpoint, save_checkpoint

SKIN = 0.1
P_YZ = SAMPLE_COLUMNS.index("p_yz")
KINETIC = SAMPLE_COLUMNS.index("kinetic_energy")
ELASTIC = SAMPLE_COLUMNS.index("elastic_energy")


def jammed_packing(model, n, phi, seed):
    system = bidisperse_system(n, phi, seed)
    relax_overlaps(system, model, dt=0.002, skin=SKIN)
    return system


def copied(system, positions=None):
    return ParticleSystem(
        positions=(system.positions if positions is None else positions).copy(),
        diameters=system.diameters.copy(), masses=system.masses.copy(), box=system.box.copy(),
    )


# --- 1. SLLOD work identity at zeta = 0: E(t) - E(0) = int S gamma V dt --------------------------------------------


def thermal_packing_at_the_sheared_face(model, phi, temperature, dt):
    """A FIRE packing above jamming with thermal velocities, one particle about to cross the top face.

    The packing is shifted along z (a symmetry of the periodic cell at offset 0) so that the particle moving
    fastest upwards sits half a step of ``dt`` below z = Lz/2: it crosses the sheared boundary in the first steps,
    when the Lees–Edwards offset is already non-zero.
    """
    system = jammed_packing(model, n=150, phi=phi, seed=11)
    rng = np.random.default_rng(5)
    velocities = rng.standard_normal(system.positions.shape) * np.sqrt(temperature / system.masses)[:, None]
    velocities -= np.average(velocities, axis=0, weights=system.masses)
    lz = system.box[2]
    fastest = int(np.argmax(velocities[:, 2]))
    system.positions[:, 2] += 0.5 * lz - 0.5 * velocities[fastest, 2] * dt - system.positions[fastest, 2]
    system.positions[:, 2] -= np.floor(system.positions[:, 2] / lz + 0.5) * lz
    return system, velocities


def work_identity_residual(model, system, velocities, rate, dt, duration):
    """E(t) - E(0) - int_0^t S gamma V dt' (trapezoid over every step) from copies of the initial state.

    E = peculiar kinetic + elastic energy. Returns ``(residual, work, boundary_crossings, simulation)``.
    """
    system = copied(system)
    simulation = ShearSimulation(system, model, rate, dt, SKIN, velocities=velocities.copy())
    initial = simulation.observables()
    rows, crossings = [], 0
    for _ in range(round(duration / dt)):
        z_before = system.positions[:, 2].copy()
        rows.append(simulation.advance(1, sample_every=1))
        crossings += int(np.count_nonzero(np.abs(system.positions[:, 2] - z_before) > 0.5 * system.box[2]))
    samples = np.concatenate(rows)
    power = -np.concatenate([[initial["p_yz"]], samples[:, P_YZ]]) * rate * system.volume
    work = dt * (power.sum() - 0.5 * (power[0] + power[-1]))
    energy_change = samples[-1, KINETIC] + samples[-1, ELASTIC] - initial["kinetic_energy"] - initial["elastic_energy"]
    return energy_change - work, work, crossings, simulation


@pytest.mark.parametrize("model_name,phi", [("linear", 0.70), ("hertz", 0.68)])
def test_sllod_work_identity_holds_to_second_order_in_dt(model_name, phi):
    """Without damping the energy changes only by the shear work: dE/dt = S gamma V exactly (SLLOD).

    The discrete residual is then the integrator's error alone and must vanish as dt**2 (Strang splitting, force
    continuous at contact). A packing above jamming keeps its contacts, so that order is clean; the thermal
    vibrations, the affine loading, the contacts across the sheared face and one particle crossing it all enter
    the identity, so it pins the SLLOD coupling, the offset used for each force call and the sign of the virial.
    """
    model = ContactModel.preset(model_name, damping=0.0)
    default_dt = RunConfig(model=model_name).time_step
    rate, duration = 0.01, 2.0  # strain 0.02: the loading stays elastic, few contacts open or close
    system, velocities = thermal_packing_at_the_sheared_face(model, phi, 1e-4, default_dt)
    residuals = []
    for dt in (default_dt, default_dt / 2, default_dt / 4):
        residual, work, crossings, simulation = work_identity_residual(model, system, velocities, rate, dt, duration)
        assert crossings >= 1 and simulation.n_rebuilds > 0  # the sheared face and list rebuilds are exercised
        assert simulation.shear_offset > 0.0
        assert work > 0.0  # the shear loads the packing
        # residual small against the work: a second-order error at 50 steps per contact time is O((omega dt)^2),
        # (pi/50)^2 ~ 4e-3 of the energy exchanged (here the work; the kinetic energy stays below it)
        assert abs(residual) < (math.pi / 50) ** 2 * work
        residuals.append(residual)
    assert residuals[0] * residuals[1] > 0 and residuals[1] * residuals[2] > 0
    order = math.log2(residuals[0] / residuals[2]) / 2
    # second order gives 2; an O(dt) defect (offset of the wrong time, a lost half SLLOD step) gives 1, a
    # dt-independent one (virial sign, kinetic P_yz missing) 0. Contacts opening at random phases of a step scatter a
    # single halving by tens of percent, hence the order over a factor 4 in dt; +-0.5 separates 2 from 1 and 3.
    assert abs(order - 2.0) < 0.5, (residuals, order)


# --- 2. The virial against the strain derivative of the elastic energy ---------------------------------------------

#: Image shifts (a, b, c): r_j + a Lx x + b Ly y + c (Lz z + offset y); |b| = 2 covers |offset| + |y| beyond Ly/2.
IMAGES = np.array(list(itertools.product((-1, 0, 1), (-2, -1, 0, 1, 2), (-1, 0, 1))), dtype=np.float64)


def nearest_images(positions, diameters, box, offset):
    """Overlap (d_i + d_j)/2 - |r_ij| and nearest-image separation r_ij of every pair i < j (plain enumeration)."""
    i, j = np.triu_indices(len(positions), 1)
    separation = positions[i] - positions[j]
    best = np.full(len(i), np.inf)
    nearest = np.zeros_like(separation)
    for a, b, c in IMAGES:
        candidate = separation - np.array([a * box[0], b * box[1] + c * offset, c * box[2]])
        distance = np.linalg.norm(candidate, axis=1)
        closer = distance < best
        best[closer] = distance[closer]
        nearest[closer] = candidate[closer]
    return 0.5 * (diameters[i] + diameters[j]) - best, nearest


def elastic_energy(positions, diameters, box, strain, model):
    """U = sum k delta**(alpha+1) / (alpha+1) with the Lees–Edwards offset strain * Lz."""
    overlap, _ = nearest_images(positions, diameters, box, strain * box[2])
    contact = overlap[overlap > 0.0]
    return float(np.sum(model.stiffness * contact ** (model.exponent + 1.0) / (model.exponent + 1.0))), overlap > 0.0


def affine(positions, strain):
    """y -> y + strain * z (the offset grows by strain * Lz with it)."""
    moved = positions.copy()
    moved[:, 1] += strain * moved[:, 2]
    return moved


@pytest.mark.parametrize("base_strain", [0.0, 0.05])
@pytest.mark.parametrize("model_name", ["linear", "hertz"])
def test_virial_is_the_strain_derivative_of_the_elastic_energy(model_name, base_strain):
    """S_contact = -P_yz,contact = (1/V) dU/d(strain) under affine shear, U from a NumPy pair sum written here."""
    model = ContactModel.preset(model_name, damping=0.0)
    packing = jammed_packing(model, n=150, phi=0.69, seed=21)
    box, diameters, volume = packing.box, packing.diameters, packing.volume
    base = affine(packing.positions, base_strain)
    # the engine's state at that strain (the strain is shear_rate * dt * step; this state is never advanced, and
    # without damping and with zero peculiar velocities the stress is the contact virial alone)
    wrapped = base.copy()
    wrapped[:, 1] -= np.floor(wrapped[:, 1] / box[1] + 0.5) * box[1]
    simulation = ShearSimulation(copied(packing, wrapped), model, base_strain, 1.0, SKIN, step=1)
    assert simulation.strain == base_strain
    observed = simulation.observables()
    stress = -observed["p_yz"]

    energy, in_contact = elastic_energy(base, diameters, box, base_strain, model)
    # a sum of ~600 positive terms in another order: the two agree to ~ n_terms * eps
    assert energy == pytest.approx(observed["elastic_energy"], rel=1e-12)
    assert np.count_nonzero(in_contact) == observed["contacts"]

    # h: no pair may start or stop touching within [-h, h] (a contact switching inside the stencil makes the central
    # difference O(h) for the linear law); the overlap changes at d(delta)/d(strain) = -r_y r_z / |r|
    overlap, separation = nearest_images(base, diameters, box, base_strain * box[2])
    speed = np.abs(separation[:, 1] * separation[:, 2]) / np.linalg.norm(separation, axis=1)
    h = min(1e-4, 0.25 * float(np.min(np.abs(overlap) / np.maximum(speed, 1e-300))))

    def central_difference(step):
        up, touching_up = elastic_energy(affine(base, step), diameters, box, base_strain + step, model)
        down, touching_down = elastic_energy(affine(base, -step), diameters, box, base_strain - step, model)
        assert (touching_up == in_contact).all() and (touching_down == in_contact).all()
        return (up - down) / (2.0 * step * volume)

    coarse, fine = central_difference(h), central_difference(h / 2)
    # U is smooth on [-h, h], so the error of the finer difference is h^2 U'''/24 = (coarse - fine)/3 (Richardson),
    # to a relative O(h^2 / overlap^2); each U carries a rounding of ~eps * sum_ij f_ij r_ij = eps * V tr(P_contact),
    # which the difference over 2 (h/2) V turns into 2 eps tr(P)/h (taken twice)
    truncation = abs(coarse - fine) / 3.0
    trace = observed["p_xx"] + observed["p_yy"] + observed["p_zz"]
    rounding = 4.0 * np.finfo(float).eps * trace / h
    assert abs(fine - stress) <= 2.0 * truncation + rounding, (fine, stress, truncation, rounding, h)
    assert 2.0 * truncation + rounding < 1e-4 * abs(stress)  # the comparison resolves S, not only its order
    if base_strain > 0.0:
        assert stress > 0.0  # the sheared packing resists: S > 0 for a positive strain


# --- 3. The Hertz law under steady shear --------------------------------------------------------------------------


def summary(**parameters):
    return simulate_state_point(RunConfig(**parameters), progress=False).summary


@pytest.mark.parametrize("phi", [0.50, 0.62])
def test_hertz_power_input_balances_dissipation(phi):
    """In steady state S gamma V = D for the Hertz law too (rate x4 of the linear test: its dt is ~4x smaller)."""
    result = summary(model="hertz", n=300, phi=phi, rate=4e-2, strain=3, transient=1, seed=2)
    difference = result["power_input"] - result["dissipation_rate"]
    combined_error = math.hypot(result["power_input_err"], result["dissipation_rate_err"])
    assert result["shear_stress"] > 0.0
    assert abs(difference) < 3.0 * combined_error


@pytest.mark.slow
def test_hertz_shear_stress_converged_in_dt_at_dense_state_point():
    parameters = dict(model="hertz", n=300, phi=0.66, rate=4e-2, strain=5, transient=1, seed=6)
    default = summary(**parameters)
    halved = summary(**parameters, dt=0.5 * RunConfig(**parameters).default_dt())
    combined_error = math.hypot(default["shear_stress_err"], halved["shear_stress_err"])
    assert abs(default["shear_stress"] - halved["shear_stress"]) < 3.0 * combined_error


# --- 4. Chunking and mid-chunk checkpoints do not change a bit -----------------------------------------------------


def sheared_fluid():
    model = ContactModel.preset("linear")  # damped: the dashpot's predictor and switching window are in play
    system = jammed_packing(model, n=120, phi=0.62, seed=8)
    rng = np.random.default_rng(4)
    velocities = 0.2 * rng.standard_normal(system.positions.shape)
    return ShearSimulation(system, model, 0.05, RunConfig(model="linear").time_step, SKIN, velocities=velocities)


def test_advance_in_pieces_is_bit_identical_to_one_call():
    pieces = [7, 13, 101, 0, 1, 250, 3, 509, 116]
    sample_every = 5  # most piece boundaries fall between two samples
    whole = sheared_fluid()
    reference = whole.advance(sum(pieces), sample_every)
    split = sheared_fluid()
    samples = np.concatenate([split.advance(k, sample_every) for k in pieces])
    assert split.step == whole.step == sum(pieces)
    assert whole.n_rebuilds > 5  # rebuilds fall inside pieces and next to their boundaries
    assert split.n_rebuilds == whole.n_rebuilds
    assert len(reference) == sum(pieces) // sample_every
    assert np.array_equal(samples, reference)
    mine, theirs = split.checkpoint_state(), whole.checkpoint_state()
    assert mine[1] == theirs[1]
    for key, array in theirs[0].items():
        assert np.array_equal(mine[0][key], array), key


CONFIG = RunConfig(n=60, phi=0.62, rate=2e-2, strain=0.6, transient=0.1, snapshots=2, seed=3, sample_every=7)


def test_resume_from_a_mid_chunk_checkpoint_is_bit_for_bit(tmp_path):
    """A checkpoint taken at a step that is neither a chunk boundary nor a sampling step resumes exactly."""
    checkpoint = tmp_path / "checkpoint.h5"
    reference = simulate_state_point(CONFIG, progress=False)
    # a real run killed after its first snapshot: it checkpoints at every stop (chunk ends, correlation
    # measurements, snapshots), the last one before the kill is left
    snapshot_step = CONFIG.transient_steps + round(CONFIG.production_steps / CONFIG.snapshots)
    original_advance = ShearSimulation.advance

    def killed_after_first_snapshot(self, n_steps, sample_every=0):
        if self.step > snapshot_step:
            raise KeyboardInterrupt
        return original_advance(self, n_steps, sample_every)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(ShearSimulation, "advance", killed_after_first_snapshot)
        with pytest.raises(KeyboardInterrupt):
            simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=0.0)
    state = load_checkpoint(checkpoint, CONFIG)
    assert len(state.frames) == 1
    # go on by an odd number of steps that ends before the next stop (the next correlation measurement), so that
    # the checkpoint below lies where simulate_state_point itself never stops
    every = max(1, CONFIG.production_steps // CORRELATION_MEASUREMENTS)
    next_stop = CONFIG.transient_steps + ((state.simulation.step - CONFIG.transient_steps) // every + 1) * every
    odd = 13
    assert state.simulation.step + odd < next_stop
    state.chunks.append(state.simulation.advance(odd, CONFIG.sampling_interval))
    saved_step = state.simulation.step
    chunk = max(10, min(5000, CHUNK_PARTICLE_STEPS // CONFIG.n))  # as simulate_state_point chunks
    assert saved_step % CONFIG.sampling_interval != 0 and saved_step % chunk != 0 and saved_step % every != 0
    assert saved_step < reference.summary["steps"]
    save_checkpoint(checkpoint, CONFIG, state)
    assert load_checkpoint(checkpoint, CONFIG).simulation.step == saved_step

    resumed = simulate_state_point(CONFIG, progress=False, checkpoint=checkpoint, checkpoint_seconds=1e9)
    physics = {key: value for key, value in reference.summary.items() if key not in TIMING_FIELDS}
    assert {key: value for key, value in resumed.summary.items() if key not in TIMING_FIELDS} == physics
    assert resumed.timeseries.keys() == reference.timeseries.keys()
    for key, series in reference.timeseries.items():
        assert np.array_equal(resumed.timeseries[key], series), key
    assert len(resumed.frames) == len(reference.frames) == 2
    for mine, theirs in zip(resumed.frames, reference.frames, strict=True):
        assert mine["step"] == theirs["step"]
        assert np.array_equal(mine["positions"], theirs["positions"])
        assert np.array_equal(mine["lab_velocities"], theirs["lab_velocities"])
