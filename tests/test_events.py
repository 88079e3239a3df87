"""Exact next-contact times of free flight (the hybrid integrator's events), against
analytic cases and a fine brute-force search of random flights."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import galton
from galton.dem.events import first_crossing, next_contact_time, pin_contact_time
from galton.dem.runner import kernel_arguments

TOLERANCE = 1e-9  # s


@pytest.mark.parametrize("height, speed, acceleration, expected", [
    (1.0, -2.0, 0.0, 0.5),                    # straight in
    (1.0, 2.0, 0.0, np.inf),                  # moving away
    (2.0, 0.0, -4.0, 1.0),                    # falling from rest: 2 - 2 t² = 0
    (1.0, 2.0, -2.0, 1.0 + np.sqrt(2.0)),     # up, then back down: 1 + 2 t - t² = 0
    (1.0, -1.0, 4.0, np.inf),                 # turned back before reaching it: 1 - t + 2 t² > 0
    (0.0, -1.0, 0.0, 0.0),                    # touching and closing: contact now
    (-1e-9, 1.0, 0.0, 0.0),                   # overlapping: contact now
    (0.0, 1.0, 0.0, np.inf),                  # touching with no force, leaving: never
])
def test_first_crossing_is_the_first_root_of_the_quadratic(height, speed, acceleration, expected):
    assert first_crossing(height, speed, acceleration) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("miss", [-1e-6, -1e-3, -0.5])
def test_straight_flight_past_a_pin_hits_at_the_analytic_time(miss):
    # centre at (-L, b), velocity (v, 0): contact when (v t - L)² + b² = a², t = (L - sqrt(a² - b²)) / v
    reach, distance, speed = 2e-3, 0.01, 0.3
    offset = reach * (1 + miss)
    expected = (distance - np.sqrt(reach**2 - offset**2)) / speed
    hit = pin_contact_time(-distance, offset, speed, 0.0, 0.0, 0.0, reach, 0.0, 1.0, TOLERANCE)
    assert expected - TOLERANCE <= hit <= expected


@pytest.mark.parametrize("miss", [1e-9, 1e-6, 1e-3])
def test_grazing_flight_that_misses_a_pin_finds_no_contact(miss):
    reach = 2e-3
    assert pin_contact_time(-0.01, reach * (1 + miss), 0.3, 0.0, 0.0, 0.0, reach, 0.0, 1.0, TOLERANCE) == np.inf
    # the same miss along a parabola: thrown up past a pin's side, apex level with its axis
    g, apex_time = 9.8, 0.02
    start_y = -0.5 * g * apex_time**2
    assert pin_contact_time(-reach * (1 + miss), start_y, 0.0, g * apex_time, 0.0, -g, reach, 0.0, 1.0,
                            TOLERANCE) == np.inf


@pytest.mark.parametrize("inside", [1e-9, 5e-4])
def test_parabola_grazing_just_inside_a_pin_is_caught(inside):
    # thrown up beside the pin, 1 nm or 1 µm inside the contact distance: the centre enters
    # the circle a height h = sqrt(a² - x²) below the apex level, at t = t_apex - sqrt(2 h / g)
    reach, g, apex_time = 2e-3, 9.8, 0.02
    x = reach - inside
    expected = apex_time - np.sqrt(2 * np.sqrt(reach**2 - x**2) / g)
    hit = pin_contact_time(-x, -0.5 * g * apex_time**2, 0.0, g * apex_time, 0.0, -g, reach, 0.0, 1.0, TOLERANCE)
    assert expected - 2 * TOLERANCE <= hit <= expected + 1e-12


def _pin_distance(board, points):
    """Distance of each point (..., 3) to the nearest pin: its axis, or its centre if spherical."""
    pins = board.pin_positions()[:, 1:]
    if board.pin_shape == "sphere":
        pins = np.column_stack([pins, np.full(len(pins), board.pin_z)])
        return cKDTree(pins).query(points)[0]
    return cKDTree(pins).query(points[..., :2])[0]


def _brute_force_contact(state, gravity, board, exit_y, t_end, step):
    """First time on a grid of ``step`` at which the sphere touches anything (or exits)."""
    t = np.arange(0.0, t_end, step)
    position = state[:3] + np.outer(t, state[3:6]) + 0.5 * np.outer(t**2, gravity)
    radius = 0.5 * board.particle_diameter
    distance = _pin_distance(board, position)
    touching = ((distance <= board.contact_distance) | (position[:, 2] <= radius)
                | (position[:, 2] >= board.plate_gap - radius) | (position[:, 0] <= radius)
                | (position[:, 0] >= board.width - radius) | (position[:, 1] <= exit_y))
    return t[np.argmax(touching)] if touching.any() else np.inf


def _touching_at(state, gravity, board, exit_y, t):
    x, y, z = state[:3] + state[3:6] * t + 0.5 * gravity * t**2
    radius = 0.5 * board.particle_diameter
    distance = _pin_distance(board, np.array([x, y, z]))
    return (distance <= board.contact_distance or z <= radius or z >= board.plate_gap - radius or x <= radius
            or x >= board.width - radius or y <= exit_y)


@pytest.mark.parametrize("preset, gravity_scale, pins", [("njit-90", 1.0, {}), ("njit-70", 1.0, {}),
                                                         ("njit-90", 0.0, {}),
                                                         ("njit-70", 1.0, {"board.pin_shape": "sphere",
                                                                           "board.pin_z": "1/16 in"}),
                                                         ("njit-70", 1.0, {"board.wall_pins": True,
                                                                           "board.width": "3 cm"})])
def test_next_contact_time_matches_a_fine_search_on_random_flights(preset, gravity_scale, pins):
    config = galton.load_config(preset, {"board.rows": 12, "board.width": "4 cm", **pins})
    board = config.board
    geometry, _, _, exit_y = kernel_arguments(board, config.dem)
    gravity = board.gravity() * gravity_scale
    rng = np.random.default_rng(3)
    radius = 0.5 * board.particle_diameter
    t_end, step = 0.02, 2e-7
    checked = hits = 0
    while checked < 60:
        state = np.concatenate([rng.uniform([radius, -board.height, radius], [board.width - radius, 0.0,
                                                                                 board.plate_gap - radius]),
                                rng.uniform(-0.5, 0.5, 3) * [1, 1, 0.02]])
        if _touching_at(state, gravity, board, exit_y, 0.0):
            continue
        checked += 1
        found = next_contact_time(state, geometry, gravity, exit_y, t_end, TOLERANCE)
        brute = _brute_force_contact(state, gravity, board, exit_y, t_end, step)
        assert found <= brute  # never late
        assert found >= brute - step - TOLERANCE or not np.isfinite(brute)  # nothing missed before it
        if found < t_end:
            hits += 1
            assert _touching_at(state, gravity, board, exit_y, found + TOLERANCE)  # and not early
    assert hits > 30  # most random flights meet something within 20 ms


def test_a_zero_gap_that_opens_or_stays_is_no_contact():
    from galton.dem.events import first_crossing

    assert first_crossing(0.0, -1e-3, 0.0) == 0.0  # closing: contact now
    assert first_crossing(0.0, 0.0, -9.8) == 0.0  # pressed by gravity: contact now
    assert first_crossing(-1e-9, 1.0, 0.0) == 0.0  # overlapping
    assert first_crossing(0.0, 0.0, 0.0) == np.inf  # resting with no force across: never
    assert first_crossing(0.0, 1.0, -9.8) == pytest.approx(2 * 1.0 / 9.8)  # leaving: back when it lands


@pytest.mark.parametrize("preset, pins", [("njit-90", {}), ("njit-70", {}),
                                          ("njit-70", {"board.pin_shape": "sphere", "board.pin_z": "1/16 in"}),
                                          ("njit-70", {"board.wall_pins": True, "board.width": "3 cm"})])
def test_an_imminent_contact_skips_only_searches_that_would_find_no_step_to_jump(preset, pins):
    # Flights starting just clear of a pin, a plate or a wall: wherever the kernel's test says
    # the contact comes within 1.9 steps, the exact search finds it before two whole steps
    # (so the search it skips would have jumped nothing), and a fine search agrees.
    from galton.dem.kernel import IMMINENT_STEPS, board_scalars, contact_within

    config = galton.load_config(preset, {"board.rows": 12, "board.width": "4 cm", **pins})
    board, dt = config.board, config.dem.time_step
    geometry, _, _, exit_y = kernel_arguments(board, config.dem)
    scalars = board_scalars(geometry)
    gravity = board.gravity()
    radius = 0.5 * board.particle_diameter
    pins_at = board.pin_positions()[:, 1:]
    rng = np.random.default_rng(5)
    imminent = 0
    speed = 0.3  # m/s at most in the plane, a tenth of it across the plates
    for _ in range(4000):
        clear = rng.uniform(0, 3 * dt) * speed  # up to three steps of travel from the contact (m)
        if rng.random() < 0.7:  # beside a pin
            pin = pins_at[rng.integers(len(pins_at))]
            angle = rng.uniform(0, 2 * np.pi)
            z = board.pin_z if board.pin_shape == "sphere" else rng.uniform(radius, board.plate_gap - radius)
            position = [pin[0] + (board.contact_distance + clear) * np.cos(angle),
                        pin[1] + (board.contact_distance + clear) * np.sin(angle), z]
        elif rng.random() < 0.5:  # above the back plate
            position = [rng.uniform(radius, board.width - radius), -rng.uniform(0, board.height), radius + clear]
        else:  # beside the left wall
            position = [radius + clear, -rng.uniform(0, board.height), rng.uniform(radius, board.plate_gap - radius)]
        state = np.concatenate([position, rng.uniform(-speed, speed, 3) * [1, 1, 0.1]])
        if _touching_at(state, gravity, board, exit_y, 0.0):
            continue
        found = next_contact_time(state, geometry, gravity, exit_y, 1.0, 0.01 * dt)
        if contact_within(IMMINENT_STEPS * dt, *state, *gravity, scalars, exit_y):
            imminent += 1
            assert found < 2 * dt and int(found / dt) - 1 <= 0
            assert _touching_at(state, gravity, board, exit_y, IMMINENT_STEPS * dt)
    assert imminent > 40  # hundreds on cylinders, 64 on spherical pins
