import numpy as np
import pytest

from galton import Board


def test_triangular_rows_alternate_by_half_a_pitch(reference):
    b = reference.board
    pins = b.pin_positions()
    for row in range(4):
        x = pins[pins[:, 0] == row, 1]
        frac = np.mod((x - b.centre_x) / b.pin_pitch, 1.0)
        expected = 0.5 * (row % 2)
        assert np.allclose(np.minimum(abs(frac - expected), 1 - abs(frac - expected)), 0, atol=1e-9)
    assert np.any(np.isclose(pins[pins[:, 0] == 0, 1], b.centre_x))
    assert np.all((pins[:, 1] >= 0) & (pins[:, 1] <= b.width))


def test_rectangular_rows_are_aligned(reference):
    b = Board(**{**reference.board.__dict__, "lattice": "rectangular"})
    pins = b.pin_positions()
    assert np.allclose(pins[pins[:, 0] == 0, 1], pins[pins[:, 0] == 1, 1])


def test_rows_are_spaced_by_s(reference):
    b = reference.board
    y = np.unique(reference.board.pin_positions()[:, 2])
    assert np.allclose(np.diff(y), b.row_spacing) and len(y) == b.rows


def test_vertical_board_has_all_gravity_in_plane(reference):
    g = reference.board.gravity()
    assert g == pytest.approx([0, -9.80665, 0], abs=1e-12)
