"""Python face of the compiled engine: particle systems, FIRE relaxation, SLLOD shear.

All arrays are float64, positions (N, 3) in a box centred on the origin, velocities *peculiar*
(lab velocity minus the streaming velocity gamma * z * y_hat). See docs/conventions.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

from jamrheo.config import DEFAULT_DIAMETERS, DYNAMICS, ContactModel, box_lengths, minimum_image_lengths
from jamrheo.kernels import STATUS_OK
from jamrheo.kernels import contacts as _contacts
from jamrheo.kernels import fire as _fire
from jamrheo.kernels import geometry as _geometry
from jamrheo.kernels import neighbours as _neighbours
from jamrheo.kernels import overdamped as _overdamped
from jamrheo.kernels import particle_order as _particle_order
from jamrheo.kernels import samples as _samples
from jamrheo.kernels import sllod as _sllod
from jamrheo.kernels import threaded as _threaded

FloatArray = NDArray[np.float64]


class SimulationError(RuntimeError):
    """The integration became unphysical (non-finite numbers, runaway overlap)."""


@dataclass
class ParticleSystem:
    """Spheres (3D) or disks (2D) in a periodic box.

    A 2D system lives in the y-z plane (flow y, gradient z) with every x = 0, so that the 3D kernels run it
    unchanged (as HOOMD-blue runs 2D systems in its 3D code with z = 0): its x forces and velocities stay
    zero, its x box length (1 d) is never used, and its stresses are per area.

    Attributes:
        positions: (N, 3) [d], inside [-L/2, L/2) per axis (x = 0 in 2D).
        diameters: (N,) [d].
        masses: (N,) [M].
        box: (3,) box lengths Lx, Ly, Lz [d].
        dimension: 3, or 2 for disks in the y-z plane.
    """

    positions: FloatArray
    diameters: FloatArray
    masses: FloatArray
    box: FloatArray
    dimension: int = 3

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    @property
    def volume(self) -> float:
        """Volume Lx Ly Lz [d^3] in 3D, area Ly Lz [d^2] in 2D: what stresses are per."""
        return float(np.prod(self.box)) if self.dimension == 3 else float(self.box[1] * self.box[2])

    @property
    def volume_fraction(self) -> float:
        """Volume fraction (pi/6) sum d^3 / V in 3D, area fraction (pi/4) sum d^2 / A in 2D."""
        if self.dimension == 3:
            return float(math.pi / 6.0 * np.sum(self.diameters**3) / self.volume)
        return float(math.pi / 4.0 * np.sum(self.diameters**2) / self.volume)


def bidisperse_system(
    n: int,
    phi: float,
    seed: int,
    diameters: tuple[float, float] | None = None,
    large_fraction: float = 0.5,
    box_aspect: tuple[float, float, float] = (1.0, 1.0, 1.0),
    dimension: int = 3,
) -> ParticleSystem:
    """Random (overlapping) placement of a bidisperse mixture at volume (2D: area) fraction ``phi``.

    ``diameters`` [d]: (large, small); by default the dimension's own mixture (``config.DEFAULT_DIAMETERS``:
    Hatano's 1 : 0.7 spheres, Olsson–Teitel's 1.4 : 1 disks). The first ``round(large_fraction * n)``
    particles are large; masses are (d / d_large)**dimension, so the large mass is 1. The box has the shape
    ``box_aspect`` (2D: its y and z entries) and the volume (area) that gives exactly ``phi``. Deterministic for
    a given ``seed`` (numpy's PCG64); in 2D the x coordinates are 0.
    """
    if dimension not in DEFAULT_DIAMETERS:
        raise ValueError(f"dimension: must be 2 or 3 (got {dimension})")
    diameters = DEFAULT_DIAMETERS[dimension] if diameters is None else diameters
    n_large = round(large_fraction * n)
    particle_diameters = np.full(n, diameters[1])
    particle_diameters[:n_large] = diameters[0]
    masses = (particle_diameters / diameters[0]) ** dimension
    box = np.array(box_lengths(n, phi, diameters, large_fraction, box_aspect, dimension))
    rng = np.random.default_rng(seed)
    positions = (rng.random((n, 3)) - 0.5) * box
    if dimension == 2:
        positions[:, 0] = 0.0
    return ParticleSystem(positions=positions, diameters=particle_diameters, masses=masses, box=box,
                          dimension=dimension)


@dataclass
class RelaxationResult:
    iterations: int
    max_force: float
    elastic_energy: float
    converged: bool


def relax_overlaps(
    system: ParticleSystem,
    model: ContactModel,
    dt: float,
    skin: float,
    force_tolerance: float | None = None,
    max_iterations: int = 200_000,
) -> RelaxationResult:
    """FIRE-minimise the elastic energy of ``system`` in place (no damping, no shear).

    ``force_tolerance`` [force] defaults to 1e-9 k d**alpha: far below the contact forces of any
    sheared state, so the minimum is reached for practical purposes.
    """
    tolerance = force_tolerance if force_tolerance is not None else 1e-9 * model.stiffness
    iterations, max_force, energy, status = _fire.minimise(
        system.positions, system.masses, system.diameters, system.box, 0.0, skin,
        model.stiffness, model.exponent, model.exponent_code, dt, 10.0 * dt, tolerance, max_iterations,
    )
    if status != STATUS_OK or not np.all(np.isfinite(system.positions)):
        raise SimulationError("FIRE relaxation produced non-finite positions")
    return RelaxationResult(int(iterations), float(max_force), float(energy), bool(max_force < tolerance))


def neighbour_list(
    positions: FloatArray, diameters: FloatArray, box: FloatArray, shear_offset: float, skin: float,
    brute_force: bool = False,
) -> tuple[NDArray[np.int64], NDArray[np.uint32]]:
    """Half Verlet list (CSR ``start``, ``index``) of pairs closer than (d_i + d_j)/2 + skin."""
    builder = _neighbours.build_brute_force if brute_force else _neighbours.build_cell_list
    start, index, status = builder(positions, diameters, box, shear_offset, skin)
    if status != STATUS_OK:
        raise SimulationError("neighbour search met non-finite positions")
    return start, index


SAMPLE_COLUMNS = (
    "step", "p_xx", "p_yy", "p_zz", "p_yz", "p_xz", "p_xy",
    "kinetic_energy", "elastic_energy", "dissipation_rate", "contacts", "max_overlap",
)


#: steps between two re-orderings of the particles in memory (``ShearSimulation.sort_every``), when on
SORT_EVERY_STEPS = 2000
#: fewest particles for which the automatic ``sort_every`` orders them: below, the arrays fit the core's cache
SORT_MIN_PARTICLES = 4000
#: cell size [d] of the storage order's Z-curve: about one neighbour range
SORT_CELL = 1.2


def default_sort_every(n: int) -> int:
    """The automatic ``ShearSimulation.sort_every`` for ``n`` particles: ``SORT_EVERY_STEPS`` from
    ``SORT_MIN_PARTICLES`` on, else 0 (never)."""
    return SORT_EVERY_STEPS if n >= SORT_MIN_PARTICLES else 0


def max_threads() -> int:
    """The most threads numba may run here: NUMBA_NUM_THREADS (default: the machine's cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def check_sort_every(sort_every: int) -> None:
    """Refuse a negative ``sort_every`` (ValueError naming it and the allowed range)."""
    if not (isinstance(sort_every, int | np.integer) and sort_every >= 0):
        raise ValueError(f"sort_every: must be an integer >= 0 (steps between re-orderings; 0: never) "
                         f"(got {sort_every!r})")


def check_threads(threads: int) -> None:
    """Refuse a thread count outside 1 .. ``max_threads()`` (ValueError naming ``threads`` and the range)."""
    if not 1 <= threads <= max_threads():
        raise ValueError(f"threads: must be between 1 and {max_threads()} (the cores numba may use here; "
                         f"NUMBA_NUM_THREADS) (got {threads})")


def check_skin(skin: float, system: ParticleSystem) -> None:
    """Refuse a Verlet skin that is not a positive number, or so large that a pair within the list's reach
    (largest diameter + skin) has more than one minimum image (ValueError naming ``skin`` and its range)."""
    if not (math.isfinite(skin) and skin > 0.0):
        raise ValueError(f"skin: must be a number > 0 [d] (got {skin})")
    # RunConfig's rule, here for callers that build a simulation directly
    largest_diameter = float(np.max(system.diameters))
    shortest, smallest_allowed = minimum_image_lengths(list(system.box), system.dimension, largest_diameter, skin)
    if shortest < smallest_allowed:
        raise ValueError(f"skin: must be at most L/2 - d_max = {0.5 * shortest - largest_diameter:.4g} d (shortest box "
                         f"length L = {shortest:.4g} d) for a unique minimum image (got {skin})")


@dataclass
class ShearSimulation:
    """Shear of a particle system under Lees–Edwards boundaries: SLLOD (inertial) or overdamped dynamics.

    ``dynamics="inertial"``: SLLOD with the pair law's dashpot (``kernels.sllod``). ``"overdamped"``: massless
    particles with a drag ``drag`` = ζ_b against the affine flow and no pair dashpot (``kernels.overdamped``;
    the model's damping must be 0). The two share the contact, neighbour-list and geometry kernels.

    Attributes:
        system: particles (positions are updated in place).
        model: contact law.
        shear_rate: gamma [1/time] >= 0; strain = gamma * dt * step.
        dt: time step [time].
        skin: Verlet skin [d], > 0 and at most L/2 - max(d) for the shortest box length L (``check_skin``).
        velocities: peculiar velocities [d/time]; inertial: zero unless given; overdamped: F / ζ_b, always.
        step: global step index of the current state (strain = gamma * dt * step; ``change_time_step``
            renumbers it).
        dynamics: "inertial" or "overdamped".
        drag: ζ_b [force time / d] of the overdamped dynamics.
        threads: cores for this one simulation (``kernels.threaded``); 1 is the serial engine, bit for bit
            deterministic; K > 1 is deterministic for that K and agrees with 1 within statistical error.
        sort_every: every this many steps (at global steps that are multiples of it) the engine re-orders the
            particles in its memory along a Z-curve through cells (``kernels.particle_order``) and rebuilds the
            neighbour list; 0 never; None (default) ``default_sort_every(N)``. Only the engine's storage changes:
            every attribute here stays in the particles' own order. It changes the order of the force sums and
            the list's rebuild times, so trajectories with other ``sort_every`` differ in the last bits, then as
            any chaotic trajectory does; the results agree within statistical error. Deterministic for a given
            value, whatever the steps per ``advance`` call.
    """

    system: ParticleSystem
    model: ContactModel
    shear_rate: float
    dt: float
    skin: float
    velocities: FloatArray | None = None
    step: int = 0
    dynamics: str = "inertial"
    drag: float = 1.0
    threads: int = 1
    sort_every: int | None = None
    forces: FloatArray = field(init=False)
    n_rebuilds: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"dynamics: must be one of {', '.join(DYNAMICS)} (got {self.dynamics!r})")
        if self.dynamics == "overdamped" and self.model.damping != 0.0:
            raise ValueError("model: overdamped dynamics has no pair dashpot; give a model with damping 0 "
                             f"(got {self.model.damping}); the drag is ζ_b = drag")
        check_threads(self.threads)
        check_skin(self.skin, self.system)
        if self.sort_every is None:
            self.sort_every = default_sort_every(self.system.n)
        check_sort_every(self.sort_every)
        # storage slot -> particle of the engine's memory order; None: the particles' own order. The neighbour
        # list and the displacements are kept in storage order, everything public in the particles' order.
        self._order: NDArray[np.int64] | None = None
        if self.velocities is None:
            self.velocities = np.zeros_like(self.system.positions)
        self._displacement = np.zeros_like(self.system.positions)
        self.forces = np.zeros_like(self.system.positions)
        self._rebuild()
        self._compute_forces()
        if self.dynamics == "overdamped":
            self.velocities[:] = self.forces / self.drag

    @property
    def strain(self) -> float:
        return self.shear_rate * self.dt * self.step

    @property
    def shear_offset(self) -> float:
        """Lees–Edwards offset [d] of the image above, in [-Ly/2, Ly/2)."""
        return float(_geometry.shear_offset_at(self.strain, self.system.box))

    @property
    def peculiar_velocities(self) -> FloatArray:
        assert self.velocities is not None
        return self.velocities

    @property
    def lab_velocities(self) -> FloatArray:
        """Lab-frame velocities: peculiar + gamma z y_hat."""
        lab = self.peculiar_velocities.copy()
        lab[:, 1] += self.shear_rate * self.system.positions[:, 2]
        return lab

    def _stored(self, array: NDArray) -> NDArray:
        """A per-particle array in the engine's storage order (the array itself when that is the particles')."""
        return array if self._order is None else array[self._order]

    def _unstore(self, stored: NDArray, array: NDArray) -> None:
        """Write ``stored`` (storage order) into ``array`` (the particles' order)."""
        if self._order is None:
            if stored is not array:
                array[:] = stored
        else:
            array[self._order] = stored

    def _rebuild(self) -> None:
        self._start, self._index = neighbour_list(
            self._stored(self.system.positions), self._stored(self.system.diameters), self.system.box,
            self.shear_offset, self.skin,
        )
        self._displacement[:] = 0.0
        self._strain_at_build = self.strain

    def _reorder(self) -> None:
        """Store the particles along the Z-curve of their current positions and rebuild the list; nothing when
        they are so stored already (the sort is stable), so a second call at the same state changes nothing."""
        permutation = _particle_order.morton_order(self._stored(self.system.positions), self.system.box,
                                                   SORT_CELL)
        if np.array_equal(permutation, np.arange(self.system.n)):
            return
        self._order = permutation if self._order is None else self._order[permutation]
        self._rebuild()
        self.n_rebuilds += 1

    def _evaluate(
        self, forces: FloatArray, virial: FloatArray, switching_window: bool
    ) -> tuple[float, float, int, float]:
        stored_forces = self._stored(forces)
        result = _contacts.contact_forces(
            self._stored(self.system.positions), self._stored(self.peculiar_velocities),
            self._stored(self.system.diameters), self.system.box, self.shear_offset, self.shear_rate, self._start,
            self._index, self.model.stiffness, self.model.exponent, self.model.exponent_code, self.model.damping,
            self.dt if switching_window else 0.0, stored_forces, virial, True,
        )
        self._unstore(stored_forces, forces)
        return result

    def _compute_forces(self) -> None:
        self._evaluate(self.forces, np.zeros((3, 3)), switching_window=True)

    def force_on_current_state(self, switching_window: bool = False) -> FloatArray:
        """Contact forces [force] at the current positions and peculiar velocities.

        With ``switching_window=False`` the dashpot is the undiscretised step at delta = 0 (the exact
        pair law); the integrator itself uses the window (see ``jamrheo.kernels.contacts``).
        """
        forces = np.zeros_like(self.forces)
        self._evaluate(forces, np.zeros((3, 3)), switching_window)
        return forces

    def advance(self, n_steps: int, sample_every: int = 0) -> FloatArray:
        """Advance ``n_steps`` in compiled calls (one, or one per stretch between two re-orderings of the
        particles, ``sort_every``); return the samples taken (rows of SAMPLE_COLUMNS).

        A sample is taken after every step whose global index is a multiple of ``sample_every``
        (0: none). Stresses are per volume [force/d**2] (2D: per area [force/d]), energies total
        [M d**2/time**2]; overdamped: no kinetic stress, "kinetic energy" (1/2) sum |c|^2 with unit masses.
        """
        if n_steps < 0:
            raise ValueError(f"n_steps: must be >= 0 (got {n_steps})")
        check_threads(self.threads)
        assert self.sort_every is not None  # set in __post_init__
        check_sort_every(self.sort_every)
        period = self.sort_every
        pieces = []
        remaining = n_steps
        while remaining > 0:
            piece = remaining
            if period > 0:
                if self.step % period == 0:
                    self._reorder()
                piece = min(remaining, period - self.step % period)
            pieces.append(self._advance_compiled(piece, sample_every))
            remaining -= piece
        if len(pieces) == 1:
            return pieces[0]
        return np.concatenate(pieces) if pieces else np.zeros((0, _samples.N_COLUMNS))

    def _advance_compiled(self, n_steps: int, sample_every: int) -> FloatArray:
        """``advance`` of ``n_steps`` in one compiled call, in the engine's storage order."""
        capacity = 0
        if sample_every > 0:
            capacity = (self.step + n_steps) // sample_every - self.step // sample_every
        samples = np.zeros((capacity, _samples.N_COLUMNS))
        every = sample_every if sample_every > 0 else n_steps + self.step + 1
        system, model = self.system, self.model
        if self.threads == 1:
            sllod_advance, overdamped_advance = _sllod.advance, _overdamped.advance
            chunk_forces = np.empty((1, 0, 3))
        else:
            numba.set_num_threads(self.threads)
            sllod_advance, overdamped_advance = _threaded.sllod_advance, _threaded.overdamped_advance
            chunk_forces = np.empty((self.threads, system.n, 3))
        positions, velocities = self._stored(system.positions), self._stored(self.peculiar_velocities)
        forces, diameters = self._stored(self.forces), self._stored(system.diameters)
        if self.dynamics == "inertial":
            outcome = sllod_advance(
                positions, velocities, forces, self._stored(system.masses), diameters, system.box,
                self.shear_rate, self.dt, self.step, n_steps, every, samples, self._start, self._index,
                self._displacement, self._strain_at_build, self.skin, model.stiffness, model.exponent,
                model.exponent_code, model.damping, system.volume, chunk_forces,
            )
        else:
            outcome = overdamped_advance(
                positions, velocities, forces, diameters, system.box, self.shear_rate, self.dt, self.step,
                n_steps, every, samples, self._start, self._index, self._displacement, self._strain_at_build,
                self.skin, model.stiffness, model.exponent, model.exponent_code, self.drag, system.volume,
                chunk_forces,
            )
        self._unstore(positions, system.positions)
        self._unstore(velocities, self.peculiar_velocities)
        self._unstore(forces, self.forces)
        start, index, strain_at_build, rebuilds, n_samples, steps_done, status = outcome
        self._start, self._index, self._strain_at_build = start, index, float(strain_at_build)
        self.n_rebuilds += int(rebuilds)
        self.step += int(steps_done)
        if status != STATUS_OK:
            raise SimulationError(
                f"integration became non-finite at step {self.step} (strain {self.strain:.6g}); "
                "reduce --dt or check the parameters"
            )
        return samples[:n_samples]

    def change_time_step(self, wanted_dt: float) -> float:
        """Continue with the step closest to ``wanted_dt`` [time] that keeps the strain continuous; returns it.

        The strain (and with it the Lees–Edwards offset) is gamma * dt * step, computed from the step count so that
        it never accumulates rounding; so the step is set to dt = strain / (gamma * m) with m = round(strain /
        (gamma * wanted_dt)) and ``step`` renumbered to m: the strain is unchanged to rounding (dt differs from
        ``wanted_dt`` by a relative 1 / (2 m) at most). The forces held are those of the current state (their
        dashpot switching window is the old step's: a difference confined to pairs touching at this step).
        """
        if not (math.isfinite(wanted_dt) and wanted_dt > 0.0):
            raise ValueError(f"wanted_dt: must be a positive number (got {wanted_dt})")
        strain = self.strain
        if self.shear_rate == 0.0 or strain == 0.0:
            self.dt = float(wanted_dt)
            return self.dt
        steps = max(1, round(strain / (self.shear_rate * wanted_dt)))
        self.dt = strain / (self.shear_rate * steps)
        self.step = steps
        return self.dt

    def checkpoint_state(self) -> tuple[dict[str, NDArray], dict[str, float | int]]:
        """Everything needed to continue bit for bit: arrays (copies) and scalars.

        Positions, velocities and forces are in the particles' order; the displacements and the neighbour list
        in the engine's storage order, ``particle_order`` (storage slot -> particle; absent while the particles
        are stored in their own order).
        """
        arrays: dict[str, NDArray] = {
            "positions": self.system.positions.copy(), "velocities": self.peculiar_velocities.copy(),
            "forces": self.forces.copy(), "displacement": self._displacement.copy(),
            "neighbour_start": self._start.copy(), "neighbour_index": self._index.copy(),
        }
        if self._order is not None:
            arrays["particle_order"] = self._order.copy()
        scalars: dict[str, float | int] = {
            "step": self.step, "strain_at_build": self._strain_at_build, "n_rebuilds": self.n_rebuilds,
        }
        return arrays, scalars

    def restore_state(self, arrays: dict[str, NDArray], scalars: dict[str, float | int]) -> None:
        """Inverse of ``checkpoint_state``: continue exactly where that state was taken (ValueError, and nothing
        changed, for a neighbour list or storage order that does not fit this system)."""
        n = self.system.n
        start, index = np.asarray(arrays["neighbour_start"]), np.asarray(arrays["neighbour_index"])
        # the kernels index with these unchecked: a damaged state must stop here, not read out of bounds
        if (start.shape != (n + 1,) or start[0] != 0 or np.any(np.diff(start) < 0) or start[-1] != index.size
                or (index.size and not 0 <= index.min() <= index.max() < n)):
            raise ValueError(f"neighbour list: not a list of {n} particles (starts {start.shape}, "
                             f"{index.size} indices)")
        order = arrays.get("particle_order")
        if order is not None and not np.array_equal(np.sort(order), np.arange(n)):
            raise ValueError(f"particle_order: not a permutation of {n} particles")
        self.system.positions[:] = arrays["positions"]
        self.peculiar_velocities[:] = arrays["velocities"]
        self.forces[:] = arrays["forces"]
        self._displacement[:] = arrays["displacement"]
        self._start = np.ascontiguousarray(start, dtype=np.int64)
        self._index = np.ascontiguousarray(index, dtype=np.uint32)
        self._order = None if order is None else np.ascontiguousarray(order, dtype=np.int64)
        self.step = int(scalars["step"])
        self._strain_at_build = float(scalars["strain_at_build"])
        self.n_rebuilds = int(scalars["n_rebuilds"])

    def observables(self) -> dict[str, float]:
        """Instantaneous stress tensor [force/d^2], energies [M d^2/time^2] and contacts, exact pair law."""
        virial = np.zeros((3, 3))
        energy, dissipation, n_contacts, max_overlap = self._evaluate(
            np.zeros_like(self.forces), virial, switching_window=False
        )
        c = self.peculiar_velocities
        inertial = self.dynamics == "inertial"
        kinetic = np.einsum("i,ia,ib->ab", self.system.masses if inertial else np.ones(self.system.n), c, c)
        stress = ((kinetic if inertial else 0.0) + virial) / self.system.volume
        if not inertial:
            dissipation = float(self.drag * np.sum(c * c))
        return {
            "p_xx": float(stress[0, 0]), "p_yy": float(stress[1, 1]), "p_zz": float(stress[2, 2]),
            "p_yz": float(stress[1, 2]), "kinetic_energy": float(0.5 * np.trace(kinetic)),
            "elastic_energy": float(energy), "dissipation_rate": float(dissipation),
            "contacts": float(n_contacts), "max_overlap": float(max_overlap),
        }
