"""Error bars of time averages of correlated samples by blocking (reblocking) analysis.

Method: H. Flyvbjerg and H. G. Petersen, J. Chem. Phys. 91, 461 (1989): pairwise block averaging,
with the standard error estimated at each level; the level is chosen by the criterion of
M. Wolff / Lee, Needs et al. (R. M. Lee, G. J. Conduit, N. Nemec, P. Lopez Rios, N. D. Drummond,
Phys. Rev. E 83, 066706 (2011)): the smallest block size B with B**3 > 2 n (SE_B / SE_1)**4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class BlockingEstimate:
    """Mean of a correlated series and its standard error.

    Attributes:
        mean: sample mean.
        error: standard error of the mean at the chosen blocking level.
        block_size: samples per block at that level.
        n_blocks: blocks at that level.
        converged: False when no level met the criterion (the series is too short compared with its
            correlation time; ``error`` is then the largest estimate over levels with >= 4 blocks and is
            likely an underestimate).
    """

    mean: float
    error: float
    block_size: int
    n_blocks: int
    converged: bool


def blocking_levels(series: ArrayLike) -> list[tuple[int, int, float]]:
    """(block size, number of blocks, standard error) at each pairwise-blocking level."""
    data = np.asarray(series, dtype=np.float64)
    levels = []
    block_size = 1
    while data.size >= 2:
        error = float(np.std(data, ddof=1) / np.sqrt(data.size))
        levels.append((block_size, int(data.size), error))
        usable = data.size - data.size % 2
        data = 0.5 * (data[:usable:2] + data[1:usable:2])
        block_size *= 2
    return levels


def blocking_estimate(series: ArrayLike) -> BlockingEstimate:
    """Mean and blocking standard error of ``series`` (1-D, at least 2 finite samples)."""
    data = np.asarray(series, dtype=np.float64)
    if data.ndim != 1 or data.size < 2:
        raise ValueError(f"series: need a 1-D series of at least 2 samples (got shape {data.shape})")
    if not np.all(np.isfinite(data)):
        raise ValueError("series: contains NaN or inf")
    mean = float(np.mean(data))
    levels = blocking_levels(data)
    first_error = levels[0][2]
    if first_error == 0.0:
        return BlockingEstimate(mean, 0.0, 1, data.size, True)
    for block_size, n_blocks, error in levels:
        if block_size**3 > 2.0 * data.size * (error / first_error) ** 4 and n_blocks >= 4:
            return BlockingEstimate(mean, error, block_size, n_blocks, True)
    candidates = [level for level in levels if level[1] >= 4] or levels
    block_size, n_blocks, error = max(candidates, key=lambda level: level[2])
    return BlockingEstimate(mean, error, block_size, n_blocks, False)
