import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from galton import MapParams, run_map
from galton.map.model import (BOUNDED, DIFFUSIVE, DRIFTING, classify, diffusive_bound, iterate_map, kick,
                              triangular_map)

A, P = 0.00238125, 0.0079375


@given(st.floats(-3 * A, 3 * A), st.floats(1e-5, 0.03))
def test_kick_is_odd(x, c):
    assert kick(-x, A, c) == pytest.approx(-kick(x, A, c), abs=1e-18)


def test_kick_zero_at_centre_and_outside_contact():
    assert kick(0.0, A, 0.01) == 0.0
    x = np.array([A, -A, 1.5 * A, -7 * A])
    assert np.all(kick(x, A, 0.01) == 0.0)
    assert kick(A / 2, A, 0.01) == pytest.approx(0.01)


@given(st.floats(-0.1, 0.1), st.integers(0, 200))
def test_zero_kick_is_identity(x, n):
    assert triangular_map(x, n, A, 0.0, P) == x


def test_triangular_offset_alternates_by_half_pitch():
    c = 0.001
    # A particle on a pin of even SPEC row n (shifted p/2) gets no kick; a quarter-contact away it does.
    assert triangular_map(P / 2, 2, A, c, P) == P / 2
    assert triangular_map(0.0, 1, A, c, P) == 0.0
    assert triangular_map(P / 2 + A / 2, 2, A, c, P) == pytest.approx(P / 2 + A / 2 + c)
    assert triangular_map(A / 2, 1, A, c, P) == pytest.approx(A / 2 + c)
    assert triangular_map(A / 2, 2, A, c, P) == pytest.approx(A / 2)  # |x - p/2| > a: no pin near


def test_numba_runner_equals_numpy_runner(reference):
    board, c = reference.board, 0.3 * 0.0254
    ds = run_map(board, reference.release, MapParams(c=c, drops=2000), trajectories=True)
    rows = 8  # chaos (|dF/dx| up to 11 per row) amplifies the last bits of sin; compare before it matters
    numpy_path = iterate_map(ds.release_x.values, rows, board.contact_distance, c, board.pin_pitch, board.row_offset)
    assert np.allclose(ds.trajectory.values[:, rows - 1], numpy_path, rtol=0, atol=1e-12)


@pytest.mark.parametrize("threads", [1, 2])
def test_ensemble_identical_across_threads_and_batches(reference, threads):
    import numba

    params = MapParams(c=0.3 * 0.0254, drops=3001, seed=7)
    previous = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        whole = run_map(reference.board, reference.release, params)
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        split = run_map(reference.board, reference.release, params, batch_size=777)
    finally:
        numba.set_num_threads(previous)
    for name in ("release_x", "exit_x", "regime"):
        np.testing.assert_array_equal(whole[name].values, split[name].values)


def test_release_offsets_are_uniform_within_the_offset(reference):
    ds = run_map(reference.board, reference.release, MapParams(c=0.01, drops=20000, seed=3))
    offset = reference.release.offset
    u = (ds.release_x.values + offset) / (2 * offset)
    assert u.min() >= 0 and u.max() < 1
    assert stats.kstest(u, "uniform").pvalue > 1e-3


def test_drifting_orbit_is_classified_drifting(reference):
    b = reference.board
    # A kick of exactly p/2 carries the particle to the same spot of the next (shifted) row:
    # c sin(π d / a) = p / 2 with d = 0.6 a is a stable drifting orbit (slope 1 + cπ/a cos(0.6π) ≈ -0.7).
    d = 0.6 * b.contact_distance
    c = 0.5 * b.pin_pitch / np.sin(0.6 * np.pi)
    x = np.array([d + 1e-5])
    path = [x]
    for row in range(b.rows):
        shift = (row % 2) * 0.5 * b.pin_pitch
        x = x + kick(x - shift - b.pin_pitch * np.round((x - shift) / b.pin_pitch), b.contact_distance, c)
        path.append(x)
    path = np.array(path).T
    assert classify(path, b.pin_pitch, 0.5)[0] == DRIFTING
    assert abs(path[0, -1] - path[0, 0]) > 0.4 * b.rows * b.pin_pitch


def test_quasi_periodic_drift_is_drifting(reference):
    # c = 0.63 in kicks about two pitches every other row, never exactly periodic
    ds = run_map(reference.board, reference.release, MapParams(c=0.63 * 0.0254, drops=500))
    assert np.mean(ds.regime.values == DRIFTING) > 0.95


def test_straight_fall_between_columns_is_bounded(reference):
    b = reference.board
    path = np.full((1, b.rows), b.pin_pitch / 2)  # rectangular lattice, between two columns: no kick ever
    assert iterate_map(path[:, 0], b.rows, b.contact_distance, 0.01, b.pin_pitch, 0.0)[0] == b.pin_pitch / 2
    assert classify(path, b.pin_pitch, 0.0)[0] == BOUNDED


def test_weak_kicks_are_trapped_strong_ones_diffuse(reference):
    weak = run_map(reference.board, reference.release, MapParams(c=0.05 * 0.0254, drops=500))
    strong = run_map(reference.board, reference.release, MapParams(c=0.3 * 0.0254, drops=500))
    assert np.all(weak.regime.values == BOUNDED)
    assert np.mean(strong.regime.values == DIFFUSIVE) > 0.99


def test_diffusive_exit_histogram_is_gaussian(reference):
    ds = run_map(reference.board, reference.release, MapParams(c=0.3 * 0.0254, drops=4000, seed=11))
    r = (ds.exit_x - ds.release_x).values
    n = len(r)
    # Sample skewness and excess kurtosis of a Gaussian have standard errors sqrt(6/n), sqrt(24/n).
    assert abs(stats.skew(r)) < 4 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(r)) < 4 * np.sqrt(24 / n)
    assert stats.normaltest(r).pvalue > 1e-4


def test_diffusive_bound_solves_its_equation():
    c = diffusive_bound(A, P)
    ratio = A / (c * np.pi)
    lhs = (2 * A / np.pi) * np.arccos(-ratio) + 2 * c * np.sqrt(1 - ratio**2)
    assert lhs == pytest.approx(P + 2 * A, rel=1e-10)
    assert c / 0.0254 == pytest.approx(0.2009, abs=1e-3)


def test_map_params_refuse_nonpositive_c():
    from galton.errors import ConfigError

    with pytest.raises(ConfigError, match="map.c"):
        MapParams(c=0.0)
