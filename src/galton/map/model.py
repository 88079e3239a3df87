"""The discrete nonlinear map model (SPEC §3): one horizontal position, one step per row.

Near a pin the particle is kicked sideways by the contact function

    p_c(x) = c sin(π x / a)   if |x| < a,   else 0,

with x its position relative to the pin centre, ``a`` the contact distance and ``c`` the
kick amplitude (a length). Positions here are relative to the board's centre line, in
metres. Row r (r = 0 the first row met) has pins at ``m p + (r mod 2) * row_offset * p``,
so row 0 has a pin on the centre line (it is row n = r + 1 of the SPEC's G(x, n)).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..errors import ConfigError
from ..rng import MAX_SEED, uniform

#: Regime codes stored in ensemble data, with their names.
DIFFUSIVE, BOUNDED, DRIFTING = 0, 1, 2
REGIMES = ("diffusive", "periodic_bounded", "drifting")

#: Rows at the end of a trajectory examined for periodicity.
CLASSIFY_WINDOW = 48
#: Two positions count as one lattice-equivalent point when closer than this fraction of p.
PERIOD_TOLERANCE = 1e-6
#: A trajectory whose net displacement is this fraction of its path length is drifting.
DRIFT_STRAIGHTNESS = 0.8


def check_kick(c, board, key="map.c"):
    """Refuse a kick amplitude ``c`` (m) wider than the board: one kick would throw every drop
    off it in one row, and the exit histogram would need more bins than drops could fill."""
    if c > board.width:
        raise ConfigError(key, f"{c:g} m", f"a kick wider than the board ({board.width * 100:.4g} cm) throws every "
                          "drop off it in one row; the reference study's c is 0.015-0.9 in")


@dataclass(frozen=True)
class MapParams:
    """Map-model settings.

    Attributes
    ----------
    c : float
        Kick amplitude (m); the reference study swept 0.015 in to 0.9 in.
    drops : int
        Number of drops in an ensemble.
    seed : int
        Seed of the per-drop random streams (non-negative).
    """

    c: float
    drops: int = 10000
    seed: int = 0

    def __post_init__(self):
        if not np.isfinite(self.c) or self.c <= 0:
            raise ConfigError("map.c", f"{self.c:g} m", "the kick amplitude must be positive")
        if int(self.drops) != self.drops or self.drops < 1:
            raise ConfigError("map.drops", self.drops, "must be a positive whole number")
        if int(self.seed) != self.seed or not 0 <= self.seed <= MAX_SEED:
            raise ConfigError("map.seed", self.seed, "must be a whole number from 0 to 2**63 - 1")


def kick(x_rel, a, c):
    """The contact function p_c: sideways kick of a particle at ``x_rel`` from a pin centre.

    Parameters
    ----------
    x_rel : array_like
        Position relative to the pin centre (m).
    a : float
        Contact distance, pin radius plus particle radius (m).
    c : float
        Kick amplitude (m).

    Returns
    -------
    ndarray
        ``c sin(π x / a)`` where ``|x| < a``, else 0 (m). Odd in x; 0 at the centre.

    Examples
    --------
    >>> float(kick(0.5, 1.0, 0.2))
    0.2
    """
    x_rel = np.asarray(x_rel, dtype=float)
    return np.where(np.abs(x_rel) < a, c * np.sin(np.pi * x_rel / a), 0.0)


def rectangular_map(x, a, c, pitch):
    """F(x) = x + Σ_m p_c(x - m p): one row of a rectangular lattice (m in, m out)."""
    x = np.asarray(x, dtype=float)
    return x + kick(x - pitch * np.round(x / pitch), a, c)


def triangular_map(x, n, a, c, pitch):
    """G(x, n) = x + Σ_m p_c(x - p (m + (1 + (-1)^n) / 4)), as written in SPEC §3.

    Even n has its pins shifted by p/2. Board row r is ``n = r + 1`` here.
    """
    x = np.asarray(x, dtype=float)
    shift = pitch * (1 + (-1) ** n) / 4
    return x + kick(x - shift - pitch * np.round((x - shift) / pitch), a, c)


def iterate_map(x0, rows, a, c, pitch, row_offset):
    """Plain-NumPy ensemble iteration (the baseline the Numba runner is measured against).

    Parameters
    ----------
    x0 : ndarray, shape (drops,)
        Release positions relative to the centre line (m).
    rows : int
        Rows to traverse.
    a, c, pitch : float
        Contact distance, kick amplitude and in-row pitch (m).
    row_offset : float
        Odd-row shift as a fraction of the pitch (1/2 triangular, 0 rectangular).

    Returns
    -------
    ndarray, shape (drops,)
        Exit positions (m).
    """
    x = np.array(x0, dtype=float)
    for row in range(rows):
        shift = (row % 2) * row_offset * pitch
        x = x + kick(x - shift - pitch * np.round((x - shift) / pitch), a, c)
    return x


#: Taylor coefficients of sin up to x^21: on [-π/2, π/2] the truncation error is below
#: 3e-16, so this equals libm's sin to rounding, but unlike a libm call it vectorises.
_SIN_TAYLOR = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(11))


@njit(cache=True, inline="always")
def _sin_half_turn(angle):
    """sin(angle) for angle in [-π, π], as a polynomial the compiler can vectorise."""
    if angle > 0.5 * np.pi:
        angle = np.pi - angle
    elif angle < -0.5 * np.pi:
        angle = -np.pi - angle
    angle2 = angle * angle
    total = _SIN_TAYLOR[10]
    for k in range(9, -1, -1):
        total = total * angle2 + _SIN_TAYLOR[k]
    return total * angle


@njit(cache=True, inline="always")
def _map_step(x, shift, a, c, pitch):
    """One row: kick from the nearest pin of a row whose pins sit at shift + m p."""
    rel = x - shift - pitch * math.floor((x - shift) / pitch + 0.5)
    kick_x = c * _sin_half_turn(np.pi * rel / a)
    return x + (kick_x if abs(rel) < a else 0.0)


@njit(cache=True)
def classify_tail(tail, pitch, row_offset):
    """Classify a trajectory from its last positions.

    A trajectory is periodic when, for some period q, every position equals the one q rows
    earlier plus one fixed lattice translation T (a multiple of p, plus p/2 for odd q on a
    triangular lattice): T = 0 is a bounded orbit, T != 0 a drifting one. A trajectory with
    no period that never moves a whole pitch within the window is trapped between pins
    (bounded, though chaotic); one whose net displacement is at least 80 % of the distance
    it travelled moves ballistically (drifting, though not exactly periodic); anything else
    is diffusive.

    Parameters
    ----------
    tail : ndarray, shape (L,)
        Positions after L consecutive rows (m).
    pitch, row_offset : float
        Lattice pitch (m) and odd-row shift (fraction of p).

    Returns
    -------
    int
        ``DIFFUSIVE`` (0), ``BOUNDED`` (1) or ``DRIFTING`` (2).
    """
    n = tail.shape[0]
    tol = PERIOD_TOLERANCE * pitch
    for q in range(1, n // 3 + 1):
        shift = (q & 1) * row_offset * pitch
        translation = tail[q] - tail[0]
        residue = translation - shift
        if abs(residue - pitch * math.floor(residue / pitch + 0.5)) > tol:
            continue
        periodic = True
        for j in range(q + 1, n):
            if abs(tail[j] - tail[j - q] - translation) > tol:
                periodic = False
                break
        if periodic:
            return BOUNDED if abs(translation) <= tol else DRIFTING
    low = high = tail[0]
    for j in range(1, n):  # a loop rather than tail.min(): CUDA device code has no array reductions
        low, high = min(low, tail[j]), max(high, tail[j])
    if high - low < pitch:
        return BOUNDED
    travel = 0.0
    for j in range(1, n):
        travel += abs(tail[j] - tail[j - 1])
    if abs(tail[n - 1] - tail[0]) >= DRIFT_STRAIGHTNESS * travel:
        return DRIFTING
    return DIFFUSIVE


@njit(parallel=True, cache=True, nogil=True)
def run_map_kernel(seed, first_drop, offset, rows, a, c, pitch, row_offset,
                   release_x, exit_x, regime, trajectories):
    """Iterate drops ``first_drop ... first_drop + len(exit_x) - 1`` through ``rows`` rows.

    Writes, per drop i: ``release_x[i]`` (m, uniform in [-offset, offset) from the drop's own
    stream), ``exit_x[i]`` (m), ``regime[i]`` (code) and, when ``trajectories`` has shape
    (drops, rows), the position after every row; pass shape (0, 0) to keep none.
    Drops advance in blocks, row by row, so the inner loop over drops vectorises; each drop
    still sees exactly the same arithmetic, whatever its block or thread.
    """
    n_drops = exit_x.shape[0]
    keep = trajectories.shape[0] == n_drops and trajectories.shape[1] == rows
    window = min(rows, CLASSIFY_WINDOW)
    first_tail_row = rows - window
    block_size = 512
    for block in prange((n_drops + block_size - 1) // block_size):
        low = block * block_size
        count = min(n_drops, low + block_size) - low
        x = np.empty(count)
        tail = np.empty((count, window))
        for i in range(count):
            x[i] = offset * (2.0 * uniform(seed, first_drop + low + i, 0) - 1.0)
            release_x[low + i] = x[i]
        for row in range(rows):
            shift = (row & 1) * row_offset * pitch
            for i in range(count):
                x[i] = _map_step(x[i], shift, a, c, pitch)
            if row >= first_tail_row:
                for i in range(count):
                    tail[i, row - first_tail_row] = x[i]
            if keep:
                for i in range(count):
                    trajectories[low + i, row] = x[i]
        for i in range(count):
            exit_x[low + i] = x[i]
            regime[low + i] = classify_tail(tail[i], pitch, row_offset)


def diffusive_bound(a, pitch):
    """Smallest c (m) for which one kick can reach past a neighbouring pin (SPEC §3).

    Solves ``(2a/π) arccos(-a/(cπ)) + 2c sqrt(1 - (a/(cπ))²) = p + 2a`` for c ≥ a/π,
    the smallest c at which the left side (the reach of one kick) is defined.

    Parameters
    ----------
    a : float
        Contact distance (m).
    pitch : float
        In-row pin pitch (m).

    Returns
    -------
    float
        The bound on c (m).
    """

    def excess(c):
        ratio = min(1.0, a / (c * np.pi))
        return (2 * a / np.pi) * np.arccos(-ratio) + 2 * c * np.sqrt(1 - ratio**2) - (pitch + 2 * a)

    c_low = a / np.pi
    c_grid = c_low * np.geomspace(1.0, 1e4, 4001)
    values = np.array([excess(c) for c in c_grid])
    first = int(np.argmax(values >= 0))
    if values[first] < 0:
        raise ValueError("no c satisfies the diffusive bound on this board")
    if first == 0:
        return c_low
    from scipy.optimize import brentq

    return brentq(excess, c_grid[first - 1], c_grid[first], xtol=1e-15, rtol=1e-13)


def classify(trajectories, pitch, row_offset):
    """Classify each row-by-row trajectory (shape (drops, rows), m) by :func:`classify_tail`.

    Returns an int8 array of regime codes, shape (drops,).
    """
    trajectories = np.asarray(trajectories, dtype=float)
    window = min(trajectories.shape[1], CLASSIFY_WINDOW)
    return np.array([classify_tail(np.ascontiguousarray(t[-window:]), pitch, row_offset) for t in trajectories],
                    dtype=np.int8)
