"""The sample row both integrators write: stress tensor, energies, dissipation, contacts (``engine.SAMPLE_COLUMNS``)."""

from numba import njit

COL_STEP = 0
COL_P_XX = 1
COL_P_YY = 2
COL_P_ZZ = 3
COL_P_YZ = 4
COL_P_XZ = 5
COL_P_XY = 6
COL_KINETIC = 7
COL_ELASTIC = 8
COL_DISSIPATION = 9
COL_CONTACTS = 10
COL_MAX_OVERLAP = 11
N_COLUMNS = 12


@njit(cache=True, inline="always")
def write_sample(row, step, stress_sums, measure, kinetic_energy, elastic_energy, dissipation, n_contacts,
                 max_overlap):
    """Fill one row; ``stress_sums`` = (xx, yy, zz, yz, xz, xy) of kinetic + virial sums (no 1/measure)."""
    row[COL_STEP] = step
    row[COL_P_XX] = stress_sums[0] / measure
    row[COL_P_YY] = stress_sums[1] / measure
    row[COL_P_ZZ] = stress_sums[2] / measure
    row[COL_P_YZ] = stress_sums[3] / measure
    row[COL_P_XZ] = stress_sums[4] / measure
    row[COL_P_XY] = stress_sums[5] / measure
    row[COL_KINETIC] = kinetic_energy
    row[COL_ELASTIC] = elastic_energy
    row[COL_DISSIPATION] = dissipation
    row[COL_CONTACTS] = n_contacts
    row[COL_MAX_OVERLAP] = max_overlap
