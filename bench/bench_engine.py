"""Steps per second of jamrheo and LAMMPS on the same sheared system, side by side, one core.

System: linear model (k = 100, zeta = 1), phi = 0.64, gamma = 1e-3, dt = 0.002, skin = 0.1, bidisperse
d = 1 / 0.7, m = d**3. Both codes start from the same state (jamrheo's FIRE-relaxed packing pre-sheared
at gamma = 1e-3), run the same number of steps, and are timed on the steps alone.

LAMMPS: pair_style granular (normal hooke 100 1, damping velocity, tangential linear_nohistory 0 0),
fix deform yz erate 1e-3 remap v, fix nve, neighbor 0.1 bin, neigh_modify every 1 delay 0 check yes.
Needs ``pip install 'lammps[mpi]'`` (``pip install '.[bench]'``); without it only jamrheo is timed.

    OMP_NUM_THREADS=1 python bench/bench_engine.py            # N = 1000, 8000, 64000
    OMP_NUM_THREADS=1 python bench/bench_engine.py --sizes 1000
"""

from __future__ import annotations

import argparse
import ctypes
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from jamrheo import ContactModel, ShearSimulation, bidisperse_system, relax_overlaps
from jamrheo.io import positions_in_tilted_box

PHI = 0.64
RATE = 1e-3
DT = 0.002
SKIN = 0.1


def prepared_state(n: int, seed: int, pre_strain: float) -> ShearSimulation:
    model = ContactModel.preset("linear")
    system = bidisperse_system(n, PHI, seed)
    relax_overlaps(system, model, DT, SKIN)
    simulation = ShearSimulation(system, model, RATE, DT, SKIN)
    simulation.advance(round(pre_strain / (RATE * DT)))
    return simulation


def time_jamrheo(simulation: ShearSimulation, steps: int) -> tuple[float, float]:
    simulation.advance(10)  # compiled already; warm caches
    tic = time.perf_counter()
    simulation.advance(steps)
    seconds = time.perf_counter() - tic
    contacts = simulation.observables()["contacts"]
    return steps / seconds, 2.0 * contacts / simulation.system.n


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


def time_lammps(simulation: ShearSimulation, steps: int) -> tuple[float, float] | None:
    # the mpich wheel puts libmpi.so.12 in <prefix>/lib, which the loader does not search by itself
    for library in sorted(Path(sys.prefix, "lib").glob("libmpi.so.*")):
        ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
        break
    try:
        from lammps import lammps
    except ImportError:
        return None
    with tempfile.TemporaryDirectory() as scratch:
        data = Path(scratch) / "state.data"
        write_lammps_data(data, simulation)
        lmp = lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
        for command in [
            "units lj", "atom_style sphere", "dimension 3", "boundary p p p", "comm_modify vel yes",
            f"read_data {data}",
            "pair_style granular",
            "pair_coeff * * hooke 100.0 1.0 damping velocity tangential linear_nohistory 0.0 0.0",
            f"neighbor {SKIN} bin", "neigh_modify every 1 delay 0 check yes",
            f"timestep {DT}",
            f"fix shear all deform 1 yz erate {RATE} remap v flip yes",
            "fix integrate all nve",
            "compute contacts all contact/atom", "compute total_contacts all reduce sum c_contacts",
            "thermo 0",
            "run 10",
        ]:
            lmp.command(command)
        tic = time.perf_counter()
        lmp.command(f"run {steps}")
        seconds = time.perf_counter() - tic
        coordination = lmp.extract_compute("total_contacts", 0, 0) / simulation.system.n
        lmp.close()
    return steps / seconds, coordination


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000, 64000])
    parser.add_argument("--seed", type=int, default=1)
    arguments = parser.parse_args()
    print(f"one core (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}); linear, phi={PHI}, "
          f"rate={RATE}, dt={DT}, skin={SKIN}")
    print(f"{'N':>7} {'pre-strain':>10} {'steps':>7} {'jamrheo st/s':>13} {'LAMMPS st/s':>12} "
          f"{'ratio':>6} {'z jam':>6} {'z lmp':>6} {'jamrheo ns/(step*N)':>20}")
    for n in arguments.sizes:
        pre_strain = 0.5 * min(1.0, 1000 / n) ** 0.5
        steps = max(200, int(2.0e7 / n))
        simulation = prepared_state(n, arguments.seed, pre_strain)
        lammps_rate = time_lammps(simulation, steps)
        jamrheo_rate, jamrheo_z = time_jamrheo(simulation, steps)
        if lammps_rate is None:
            lammps_text = f"{'n/a':>12} {'n/a':>6} {'':>6} {'n/a':>6}"
        else:
            lammps_text = (f"{lammps_rate[0]:>12.0f} {jamrheo_rate / lammps_rate[0]:>6.2f} "
                           f"{jamrheo_z:>6.2f} {lammps_rate[1]:>6.2f}")
        print(f"{n:>7} {pre_strain:>10.3f} {steps:>7} {jamrheo_rate:>13.0f} {lammps_text} "
              f"{1e9 / (jamrheo_rate * n):>20.1f}", flush=True)


if __name__ == "__main__":
    main()
