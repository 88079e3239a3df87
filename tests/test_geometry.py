import numpy as np
import pytest

import galton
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


def test_wall_pockets_are_found_and_a_width_that_avoids_them_is_one():
    from galton.dem.runner import simulate
    from galton.geometry import pocket_free_width, wall_pockets

    # The presets' outermost odd-row pins stand 1.985 mm from each wall: a 1.19 mm gap.
    pockets = wall_pockets(galton.load_config("njit-90").board)
    assert [(p["wall"], p["parity"]) for p in pockets] == [("left", 1), ("right", 1)]
    assert pockets[0]["distance"] == pytest.approx(1.985e-3, abs=1e-6)
    assert pockets[0]["gap"] == pytest.approx(1.19125e-3, abs=1e-6)

    def rests_against_the_wall(width):
        # A ball let go against the left wall, just above the outermost odd-row pin, on the 70° board.
        config = galton.load_config("njit-70", {"board.width": f"{width!r} m", "board.rows": 6})
        board = config.board
        radius = 0.5 * board.particle_diameter
        pin_x = board.centre_x + (board.row_pin_range(1)[0] + board.row_offset) * board.pin_pitch
        above = np.sqrt(max(board.contact_distance**2 - (pin_x - radius) ** 2, 0.0))
        state = np.zeros(9)
        state[:3] = radius + 1e-6, -board.row_spacing + above + 2e-4, radius + 1e-6
        run = simulate(board, config.dem, state, time_limit=3.0, histories=False)
        return bool(wall_pockets(board)), not run["exited"][0]

    # the 3 cm board of the issue: reported, and the ball does stay there
    assert rests_against_the_wall(0.03) == (True, True)
    # the width the check proposes: no pocket, and the same ball leaves the board
    width = pocket_free_width(galton.load_config("njit-70", {"board.width": "3 cm"}).board)
    assert abs(width - 0.03) < 0.0079375
    assert rests_against_the_wall(width) == (False, False)
