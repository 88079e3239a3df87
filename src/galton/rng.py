"""Counter-based random numbers: drop i of seed S always gets the same numbers.

A stream is a pure function of (seed, drop, counter), so an ensemble is identical whatever
the thread count, the batch split or the machine that ran each part. The mixer is
SplitMix64 (Steele, Lea & Flood 2014), applied twice to combine the keys.
"""

import numpy as np
from numba import njit

#: Seeds are non-negative and below 2**63 (they pass through int64 kernel arguments).
MAX_SEED = 2**63 - 1

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always")
def _splitmix64(z):
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform(seed, drop, counter):
    """A uniform float in [0, 1) determined by (seed, drop, counter), all non-negative ints."""
    key = _splitmix64(np.uint64(seed) ^ _splitmix64(np.uint64(drop) * np.uint64(2654435761) + np.uint64(counter)))
    return (key >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def release_offsets(seed, first_drop, n_drops, half_width, out):
    """Fill ``out[i]`` with the uniform offset in [-half_width, half_width) of drop first_drop + i."""
    for i in range(n_drops):
        out[i] = half_width * (2.0 * uniform(seed, first_drop + i, 0) - 1.0)
    return out


#: Counters of a drop's stream: 0 is the horizontal offset (shared with the map model); the
#: DEM's release draws z and the spin from the next ones, so adding them changed no offset.
Z_COUNTER, SPIN_COUNTERS = 1, (2, 3, 4)


@njit(cache=True)
def uniform_draws(seed, first_drop, n_drops, counter, out):
    """Fill ``out[i]`` with the uniform [0, 1) number ``counter`` of drop first_drop + i."""
    for i in range(n_drops):
        out[i] = uniform(seed, first_drop + i, counter)
    return out
