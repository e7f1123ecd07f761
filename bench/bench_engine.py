"""Steps per second of jamrheo and LAMMPS on the same sheared system, side by side, on 1 and 2 cores.

System: linear model (k = 100, zeta = 1), phi = 0.64, gamma = 1e-3, dt = 0.002, bidisperse d = 1 / 0.7, m = d**3.
Both codes start from the same state (jamrheo's FIRE-relaxed packing pre-sheared at gamma = 1e-3, skin 0.1), run
the same number of steps, and are timed on the steps alone: jamrheo with 1 and K threads
(``ShearSimulation(threads=...)``, ``kernels.threaded``; from N = 4000 on with its default storage order of the
particles, ``sort_every``, each run timed from just after a re-ordering), LAMMPS with 1 and K MPI ranks
(``mpirun -np K lmp``, its "Loop time"), K = 2 by default. The Verlet skin trades pairs listed against
rebuilds, and the two codes rebuild at different costs, so each code is timed at every skin of ``--skins``
(default 0.1 alone) and compared at its own best: the skin of its highest median. The runs alternate,
``--repeats`` times each, and the median of each is printed with the ratios at equal cores, so that a change of
machine load hits all; ``--skins`` with several values also prints every code's median at every skin.

LAMMPS: pair_style granular (normal hooke 100 1, damping velocity, tangential linear_nohistory 0 0),
fix deform yz erate 1e-3 remap v, fix nve, neighbor SKIN bin, neigh_modify every 1 delay 0 check yes; its
default domain decomposition over the ranks. Needs ``pip install 'lammps[mpi]'`` (``pip install '.[bench]'``:
the ``lmp`` and ``mpirun`` it installs next to this interpreter); without it only jamrheo is timed.

    OMP_NUM_THREADS=1 python bench/bench_engine.py            # N = 1000, 8000, 64000; 1 and 2 cores
    OMP_NUM_THREADS=1 python bench/bench_engine.py --sizes 1000 --cores 1
    OMP_NUM_THREADS=1 python bench/bench_engine.py --skins 0.03 0.05 0.1  # each code at its best skin
    OMP_NUM_THREADS=1 python bench/bench_engine.py --out timings.json && python bench/plot_cost.py timings.json
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from jamrheo import ContactModel, ShearSimulation, bidisperse_system, relax_overlaps
from jamrheo.engine import check_skin
from jamrheo.io import positions_in_tilted_box

PHI = 0.64
RATE = 1e-3
DT = 0.002
SKIN = 0.1


def prepared_state(n: int, seed: int, pre_strain: float, threads: int = 1,
                   sort_every: int | None = None) -> ShearSimulation:
    """The benchmark state: relaxed packing sheared by ``pre_strain`` (on ``threads`` threads, with the engine's
    storage order ``sort_every``, default automatic), one thread."""
    model = ContactModel.preset("linear")
    system = bidisperse_system(n, PHI, seed)
    relax_overlaps(system, model, DT, SKIN)
    simulation = ShearSimulation(system, model, RATE, DT, SKIN, threads=threads, sort_every=sort_every)
    simulation.advance(round(pre_strain / (RATE * DT)))
    simulation.threads = 1
    return simulation


def pre_strain_for(n: int) -> float:
    """The strain the benchmark state is pre-sheared by at N = ``n``: 0.5 up to N = 1000, scaled by sqrt(1000 / N)
    above (the one value every bench in this folder prepares its state with)."""
    return 0.5 * min(1.0, 1000 / n) ** 0.5


def advance_past_reordering(simulation: ShearSimulation, sample_every: int = 0) -> None:
    """Warm the caches (and any compilation) and pass the engine's next re-ordering of the particles (from
    N = 4000 on: ShearSimulation.sort_every), which a fresh copy of a state has not had, so that what is timed
    next runs as a run does between two re-orderings."""
    period = simulation.sort_every or 0
    simulation.advance(10 + ((-simulation.step) % period if period else 0), sample_every)


def time_jamrheo(simulation: ShearSimulation, steps: int) -> tuple[float, float]:
    advance_past_reordering(simulation)  # compiled already
    tic = time.perf_counter()
    simulation.advance(steps)
    seconds = time.perf_counter() - tic
    contacts = simulation.observables()["contacts"]
    return steps / seconds, 2.0 * contacts / simulation.system.n


def with_threads(simulation: ShearSimulation, threads: int, skin: float | None = None) -> ShearSimulation:
    """A copy of ``simulation``'s state that advances on ``threads`` threads; with ``skin``, the copy's neighbour
    list is built anew for that skin (as every skin's is, so that none starts with a list aged by the pre-shear).
    Either way the copy keeps ``simulation``'s storage-order period ``sort_every``."""
    if skin is None:
        clone = copy.deepcopy(simulation)
        clone.threads = threads
        return clone
    return ShearSimulation(copy.deepcopy(simulation.system), simulation.model, simulation.shear_rate,
                           simulation.dt, skin, velocities=simulation.peculiar_velocities.copy(),
                           step=simulation.step, threads=threads, sort_every=simulation.sort_every)


def write_lammps_data(path: Path, simulation: ShearSimulation) -> None:
    system = simulation.system
    box = system.box
    offset = simulation.shear_offset
    positions = positions_in_tilted_box(system.positions, box, offset)
    lab = simulation.lab_velocities
    density = 6.0 / math.pi  # m = rho pi d^3 / 6 = d^3
    lines = [
        "jamrheo benchmark state", "", f"{system.n} atoms", "2 atom types", "",
        f"{-box[0] / 2:.17g} {box[0] / 2:.17g} xlo xhi", f"{-box[1] / 2:.17g} {box[1] / 2:.17g} ylo yhi",
        f"{-box[2] / 2:.17g} {box[2] / 2:.17g} zlo zhi", f"0.0 0.0 {offset:.17g} xy xz yz", "", "Atoms # sphere", "",
    ]
    for i in range(system.n):
        kind = 1 if system.diameters[i] == system.diameters.max() else 2
        x, y, z = positions[i]
        lines.append(f"{i + 1} {kind} {system.diameters[i]:.17g} {density:.17g} {x:.17g} {y:.17g} {z:.17g}")
    lines += ["", "Velocities", ""]
    for i in range(system.n):
        vx, vy, vz = lab[i]
        lines.append(f"{i + 1} {vx:.17g} {vy:.17g} {vz:.17g} 0 0 0")
    path.write_text("\n".join(lines) + "\n")


LAMMPS_INPUT = """units lj
atom_style sphere
dimension 3
boundary p p p
comm_modify vel yes
read_data {data}
pair_style granular
pair_coeff * * hooke 100.0 1.0 damping velocity tangential linear_nohistory 0.0 0.0
neighbor {skin} bin
neigh_modify every 1 delay 0 check yes
timestep {dt}
fix shear all deform 1 yz erate {rate} remap v flip yes
fix integrate all nve
compute contacts all contact/atom
compute total_contacts all reduce sum c_contacts
thermo_style custom step c_total_contacts
thermo_modify norm no
thermo 0
run 10
run {steps}
"""


def lammps_executables() -> tuple[str, str] | None:
    here = Path(sys.executable).parent
    lmp, mpirun = here / "lmp", here / "mpirun"
    if lmp.exists() and mpirun.exists():
        return str(lmp), str(mpirun)
    found = shutil.which("lmp"), shutil.which("mpirun")
    return (found[0], found[1]) if found[0] and found[1] else None


def time_lammps(data: Path, steps: int, ranks: int, n: int, skin: float = SKIN) -> tuple[float, float] | None:
    """LAMMPS steps per second on ``ranks`` MPI ranks (its own loop timer) with Verlet skin ``skin`` [d], and its
    coordination number."""
    executables = lammps_executables()
    if executables is None:
        return None
    lmp, mpirun = executables
    script = data.with_name("in.bench")
    script.write_text(LAMMPS_INPUT.format(data=data, skin=skin, dt=DT, rate=RATE, steps=steps))
    log = data.with_name(f"log.{ranks}")
    command = [mpirun, "-np", str(ranks), lmp, "-in", str(script), "-log", str(log), "-screen", "none", "-nocite"]
    subprocess.run(command, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    text = log.read_text()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", text)
    seconds, _, counted = loops[-1]
    final_contacts = re.findall(r"^\s*\d+\s+([0-9.eE+-]+)\s*$", text, flags=re.MULTILINE)
    return int(counted) / float(seconds), float(final_contacts[-1]) / n


def best(medians: dict[float, float]) -> tuple[float, float]:
    """(skin, median steps/s) of the fastest skin."""
    skin = max(medians, key=lambda key: medians[key])
    return skin, medians[skin]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000, 64000])
    parser.add_argument("--cores", type=int, nargs="+", default=[1, 2], help="thread / rank counts to time")
    parser.add_argument("--skins", type=float, nargs="+", default=[SKIN], help="Verlet skins to time [d]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None,
                        help="also write every timing to this JSON file (bench/plot_cost.py draws it)")
    arguments = parser.parse_args()
    skins = sorted(set(arguments.skins))
    if min(skins) <= 0.0:
        parser.error(f"--skins: each skin must be > 0 (got {min(skins)})")
    try:  # refused here, before any timing, rather than by the engine at the smallest size's turn
        check_skin(max(skins), bidisperse_system(min(arguments.sizes), PHI, arguments.seed))
    except ValueError as error:
        parser.error(f"--skins at N = {min(arguments.sizes)}: {error}")
    print(f"linear, phi={PHI}, rate={RATE}, dt={DT}, skins={skins}; medians of {arguments.repeats} alternating runs; "
          f"cores available: {len(os.sched_getaffinity(0))}")
    header = (f"{'N':>7} {'cores':>5} {'steps':>6} {'skin jam':>8} {'jamrheo st/s':>13} {'skin lmp':>8} "
              f"{'LAMMPS st/s':>12} {'ratio':>6} {'z jam':>6} {'z lmp':>6} {'jamrheo ns/(step*N)':>20} "
              f"{'LAMMPS ns/(step*N)':>19}")
    rows = [header]
    by_skin = [f"{'N':>7} {'cores':>5} {'skin':>6} {'jamrheo st/s':>13} {'LAMMPS st/s':>12}"]
    timings: list[dict[str, object]] = []
    for n in arguments.sizes:
        steps = max(200, int(2.0e7 / n))
        base = prepared_state(n, arguments.seed, pre_strain_for(n), threads=max(arguments.cores))
        for cores in arguments.cores:
            with_threads(base, cores).advance(10)  # compile the kernel of each thread count before timing
        runs = [(cores, skin) for cores in arguments.cores for skin in skins]
        jamrheo: dict[tuple[int, float], list[float]] = {run: [] for run in runs}
        lammps: dict[tuple[int, float], list[float]] = {run: [] for run in runs}
        z_jam: dict[tuple[int, float], float] = {}
        z_lmp: dict[tuple[int, float], float] = {}
        with tempfile.TemporaryDirectory() as scratch:
            data = Path(scratch) / "state.data"
            write_lammps_data(data, base)
            for _ in range(arguments.repeats):
                for cores, skin in runs:
                    timed = time_lammps(data, steps, cores, n, skin)
                    if timed is not None:
                        lammps[cores, skin].append(timed[0])
                        z_lmp[cores, skin] = timed[1]
                    # every run starts from the state LAMMPS starts from
                    rate, z_jam[cores, skin] = time_jamrheo(with_threads(base, cores, skin), steps)
                    jamrheo[cores, skin].append(rate)
        for cores in arguments.cores:
            ours_skin, ours = best({skin: statistics.median(jamrheo[cores, skin]) for skin in skins})
            if all(lammps[cores, skin] for skin in skins):
                theirs_skin, theirs = best({skin: statistics.median(lammps[cores, skin]) for skin in skins})
                lammps_text = (f"{theirs_skin:>8.3g} {theirs:>12.0f} {ours / theirs:>6.2f} "
                               f"{z_jam[cores, ours_skin]:>6.2f} {z_lmp[cores, theirs_skin]:>6.2f} "
                               f"{1e9 * cores / (ours * n):>20.1f} {1e9 * cores / (theirs * n):>19.1f}")
            else:
                lammps_text = (f"{'n/a':>8} {'n/a':>12} {'n/a':>6} {z_jam[cores, ours_skin]:>6.2f} {'n/a':>6} "
                               f"{1e9 * cores / (ours * n):>20.1f} {'n/a':>19}")
            row = f"{n:>7} {cores:>5} {steps:>6} {ours_skin:>8.3g} {ours:>13.0f} {lammps_text}"
            rows.append(row)
            print(row, flush=True)
            for skin in skins:
                timings.append({"n": n, "cores": cores, "skin": skin, "steps": steps,
                                "jamrheo_steps_per_second": jamrheo[cores, skin],
                                "lammps_steps_per_second": lammps[cores, skin],
                                "jamrheo_coordination": z_jam[cores, skin],
                                "lammps_coordination": z_lmp.get((cores, skin))})
                timed_lammps = lammps[cores, skin]
                theirs_text = f"{statistics.median(timed_lammps):>12.0f}" if timed_lammps else f"{'n/a':>12}"
                by_skin.append(f"{n:>7} {cores:>5} {skin:>6.3g} {statistics.median(jamrheo[cores, skin]):>13.0f} "
                               f"{theirs_text}")
    print("\nEach code at its best skin:")
    print("\n".join(rows))
    if len(skins) > 1:
        print("\nMedian steps/s at every skin:")
        print("\n".join(by_skin))
    if arguments.out is not None:
        record = {"system": {"model": "linear", "phi": PHI, "rate": RATE, "dt": DT}, "repeats": arguments.repeats,
                  "cores_available": len(os.sched_getaffinity(0)), "timings": timings}
        arguments.out.write_text(json.dumps(record, indent=1) + "\n")
        print(f"-> {arguments.out}")


if __name__ == "__main__":
    main()
