import numpy as np
import pytest

import galton
from galton import Board


def test_triangular_rows_alternate_by_half_a_pitch(reference):
    b = reference.board
    pins = b.pin_positions()
    for row in range(4):
        x = pins[pins[:, 0] == row, 1]
        x = x[(x > 0) & (x < b.width)]  # the lattice, without the half pins on the walls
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


def _against_the_left_wall(board):
    """A ball at rest against the left wall, just above the outermost odd-row lattice pin of
    ``board`` (where a pocket holds it if there is one)."""
    radius = 0.5 * board.particle_diameter
    pin_x = board.centre_x + (board.row_pin_range(1)[0] + board.row_offset) * board.pin_pitch
    above = np.sqrt(max(board.contact_distance**2 - (pin_x - radius) ** 2, 0.0))
    state = np.zeros(9)
    state[:3] = radius + 1e-6, -board.row_spacing + above + 2e-4, radius + 1e-6
    return state


def test_wall_pockets_are_found_and_a_width_that_avoids_them_is_one():
    from galton.dem.runner import simulate
    from galton.geometry import pocket_free_width, wall_pockets

    # The reference lattice's outermost odd-row pins stand 1.985 mm from each wall: a 1.19 mm
    # gap (the measured-materials presets move them onto the walls).
    pockets = wall_pockets(galton.load_config("njit-90-reference").board)
    assert not wall_pockets(galton.load_config("njit-90").board)
    assert [(p["wall"], p["parity"]) for p in pockets] == [("left", 1), ("right", 1)]
    assert pockets[0]["distance"] == pytest.approx(1.985e-3, abs=1e-6)
    assert pockets[0]["gap"] == pytest.approx(1.19125e-3, abs=1e-6)

    def rests_against_the_wall(width):
        # A ball let go against the left wall, just above the outermost odd-row pin, on the 70° board.
        config = galton.load_config("njit-70", {"board.width": f"{width!r} m", "board.rows": 6,
                                                "board.wall_pins": False})
        board = config.board
        run = simulate(board, config.dem, _against_the_left_wall(board), time_limit=3.0, histories=False)
        return bool(wall_pockets(board)), not run["exited"][0]

    # the 3 cm board of the issue: reported, and the ball does stay there
    assert rests_against_the_wall(0.03) == (True, True)
    # the width the check proposes: no pocket, and the same ball leaves the board
    width = pocket_free_width(galton.load_config("njit-70", {"board.width": "3 cm", "board.wall_pins": False}).board)
    assert abs(width - 0.03) < 0.0079375
    assert rests_against_the_wall(width) == (False, False)


def test_half_pins_on_the_walls_remove_the_pockets_and_free_the_ball():
    from galton.dem.runner import simulate
    from galton.geometry import wall_pockets

    plain = galton.load_config("njit-70", {"board.width": "3 cm", "board.rows": 6, "board.wall_pins": False}).board
    walled = galton.load_config("njit-70", {"board.width": "3 cm", "board.rows": 6, "board.wall_pins": True})
    board = walled.board
    assert wall_pockets(plain) and not wall_pockets(board)
    # the odd rows' outermost pins (3.09 mm from the walls) moved onto the walls: same count
    assert board.wall_pin_sides(1) == (True, True) and board.wall_pin_sides(0) == (False, False)
    assert board.row_pin_range(1) == (plain.row_pin_range(1)[0] + 1, plain.row_pin_range(1)[1] - 1)
    pins = board.pin_positions()
    assert board.pin_count() == plain.pin_count() == len(pins)
    on_walls = pins[(pins[:, 1] == 0.0) | (pins[:, 1] == board.width)]
    assert len(on_walls) == 2 * 3 and set(on_walls[:, 0]) == {1, 3, 5}
    # the ball that rests in the plain board's pocket leaves the walled board
    run = simulate(board, walled.dem, _against_the_left_wall(plain), time_limit=3.0, histories=False)
    assert run["exited"][0] and run["pin_contacts"][0] >= 1
