"""The pour's kernel: many spheres in one board at once, colliding with the board, the bins
under it and each other.

Arrays and scalars in, arrays updated in place, SI units. Every sphere is in one of four
modes:

- WAITING: not released yet (its row of ``state`` holds its release state);
- FLYING: in free flight, on its parabola from the state it had at its ``anchor`` step,
  until its ``wake`` step (the hybrid integrator's jump, for one ball among many);
- ACTIVE: stepped by velocity Verlet every time step, with every contact it has;
- ASLEEP: at rest in a pile, held still (see below) until a moving sphere touches it.

A step moves the active spheres in three passes (half kick and drift; forces from the board
(:func:`galton.dem.kernel.board_contacts`), the bins and the other spheres; half kick), over
every core once there are ``PARALLEL_MIN`` of them, then a serial pass decides each active
sphere's next mode. A sphere flies only while nothing can reach it: the time to its next
board contact is found exactly (:func:`galton.dem.events.next_contact_time`), and so is the
time to touch a sleeping sphere (held still, as a spherical pin is: a root of a quartic).
Two spheres touching nothing move on two parabolas under one gravity, so their relative
motion is a straight line: the flight ends a ``cushion`` (a quarter step at the fastest
speed) before they could touch, whether the other flies too or is stepped while touching
nothing (it moves as it would fly; once it touches something it lands the flying spheres
within ``near = 2R + margin`` of it at once), and a pair moving apart sets no end at all. An
active sphere in contact within ``near`` keeps it on the ground, and one farther off lands
it once it comes that near (``margin`` is four steps at the fastest closing speed of two
spheres falling through the board, so no contact begins unseen). A stepped sphere touching nothing
lands a flying one near it only if they would otherwise meet before that flight ends. The
flight is cut short before the sphere has moved ``skin`` from where it took off. Spheres
are kept in a cell list of cells ``2R + 2 skin + margin`` wide (in x and y: the board is one
sphere deep), each at its take-off point while flying, so a sphere that could come within
``near`` of another is always in one of its nine cells; a sphere that falls asleep wakes the
flying ones near it.

Sleeping is the one approximation (off with ``sleep_distance = 0``): a sphere in contact
that has stayed within ``sleep_distance`` of one point for ``sleep_steps`` steps is held at
rest, its contacts kept; an active sphere touching it feels its contact force, and wakes it
if it is moving itself (it has moved ``sleep_distance`` since it last settled). A
latching-spring contact unloads and reloads elastically below its δ_max, so a pile of such
spheres rings for ever at micrometre amplitudes: by speed it would never be at rest, by
distance it is. In a bin its contacts may open and close meanwhile (they ring in and out);
on the board it must stay in contact throughout, and for ten times the e-folding time of
toppling off a pin's top, so that a sphere passing over a pin's top slowly is not held
there. In a bin it sleeps too once it has stayed within a sixteenth of the sleep distance
for a quarter of the sleep time (``FINE``). Without sleeping a pile costs a full step per sphere, as in any DEM code.

Ball-ball contacts use the same laws as the board's surfaces (``_contact``), with the
relative velocity of the contact points, the pair's own history on each side (the two sides
are exact negatives of each other, so momentum is conserved to rounding) and the ``[balls]``
row of the surface table.
"""

import math

import numpy as np
from numba import njit, prange

from .events import _quadratic_roots, first_crossing, next_contact_time, pin_contact_time
from .kernel import N_SLOTS, _contact, _release, board_contacts, board_scalars, surface_rows

WAITING, FLYING, ACTIVE, ASLEEP = 0, 1, 2, 3
#: Board contact slots: the one-ball kernel's six, a divider, the bins' floor.
DIVIDER_SLOT, FLOOR_SLOT = N_SLOTS, N_SLOTS + 1
BOARD_SLOTS = N_SLOTS + 2
#: Ball-ball contacts a sphere can keep at once: equal spheres touch at most 12 others.
BALL_SLOTS = 12
#: Steps a flight can be scheduled ahead (the wake calendar's length).
RING = 1 << 14
#: Fewest active spheres worth the cores: a parallel region costs ~5-20 µs to start, three a
#: step (measured here: at 50 active spheres, two cores were no faster than one).
PARALLEL_MIN = 128

# Columns of the per-sphere integer table.
MODE, ANCHOR, WAKE, QUIET, RELEASED, EXIT_STEP, CELL, CELL_NEXT, CELL_PREV, CAL_NEXT, CAL_PREV, SLOT, PINS, \
    BALLS, TOUCHING, QUIET_FINE = range(16)
N_INTS = 16
#: In a bin a sphere also sleeps once it has stayed within sleep_distance / FINE² for
#: sleep_steps / FINE: the same bound on its acceleration (2 d / T²), FINE times tighter on
#: its speed (see :func:`_settle_count`).
FINE = 4
#: Options of the functions only the CPU runs (the step loop, its passes, flights, wakes).
#: Numba counts the references to every array a function is handed, on entry and exit and
#: in every inlined call, by atomic instructions: sampled with ``perf``, they were 55 % of a
#: pour's time. These functions allocate nothing, so they run without Numba's runtime, which
#: those counts serve (``_nrt=False``, a target option of Numba's CPU target). The
#: functions the GPU's kernels call keep Numba's defaults.
CPU_ONLY = {"cache": True, "_nrt": False}
# Counters of the whole pour.
STEP, N_ACTIVE, NEXT_RELEASE, N_EXITED, LAST_EXIT, N_ASLEEP, N_FLYING, FRAMES, BALL_STEPS = range(9)
N_COUNTERS = 9
# Why :func:`advance` returned.
REACHED_STOP, BUFFER_FULL, SETTLED, CLOGGED = 0, 1, 2, 3


@njit(cache=True, inline="always")
def _cell_of(x, y, grid):
    """The cell list's cell of a point; ``grid`` is (x0, y0, size, nx, ny)."""
    nx, ny = int(grid[3]), int(grid[4])
    column = min(max(int((x - grid[0]) / grid[2]), 0), nx - 1)
    row = min(max(int((y - grid[1]) / grid[2]), 0), ny - 1)
    return row * nx + column


@njit(cache=True, inline="always")
def _push(i, bucket, heads, ints, next_column, previous_column):
    """Put sphere i first in list ``bucket`` of ``heads``: the cell list and the wake
    calendar are both doubly linked lists through two columns of ``ints``."""
    ints[i, previous_column] = -1
    ints[i, next_column] = heads[bucket]
    if heads[bucket] >= 0:
        ints[heads[bucket], previous_column] = i
    heads[bucket] = i


@njit(cache=True, inline="always")
def _remove(i, bucket, heads, ints, next_column, previous_column):
    """Take sphere i out of list ``bucket`` of ``heads`` (see :func:`_push`)."""
    before, after = ints[i, previous_column], ints[i, next_column]
    if before >= 0:
        ints[before, next_column] = after
    else:
        heads[bucket] = after
    if after >= 0:
        ints[after, previous_column] = before


@njit(cache=True, inline="always")
def _link(i, cell, ints, heads):
    ints[i, CELL] = cell
    _push(i, cell, heads, ints, CELL_NEXT, CELL_PREV)


@njit(cache=True, inline="always")
def _rebin(i, state, ints, heads, grid):
    cell = _cell_of(state[i, 0], state[i, 1], grid)
    if cell != ints[i, CELL]:
        if ints[i, CELL] >= 0:
            _remove(i, ints[i, CELL], heads, ints, CELL_NEXT, CELL_PREV)
        _link(i, cell, ints, heads)


@njit(cache=True, inline="always")
def _cells_around(cell, grid):
    """The rows and columns of the cell list's cells about ``cell`` (itself and its eight
    neighbours, inside the grid), as range bounds (row_low, row_high, column_low, column_high)."""
    columns, rows = int(grid[3]), int(grid[4])
    row, column = cell // columns, cell % columns
    return max(row - 1, 0), min(row + 2, rows), max(column - 1, 0), min(column + 2, columns)


@njit(cache=True)
def _schedule(i, step, ints, calendar):
    ints[i, WAKE] = step
    _push(i, step % RING, calendar, ints, CAL_NEXT, CAL_PREV)


@njit(cache=True)
def _unschedule(i, ints, calendar):
    _remove(i, ints[i, WAKE] % RING, calendar, ints, CAL_NEXT, CAL_PREV)


@njit(cache=True)
def _activate(i, ints, active, counters):
    ints[i, MODE] = ACTIVE
    ints[i, SLOT] = counters[N_ACTIVE]
    active[counters[N_ACTIVE]] = i
    counters[N_ACTIVE] += 1


@njit(cache=True)
def _deactivate(i, ints, active, counters):
    """Take sphere i off the active list (the last one takes its place)."""
    slot = ints[i, SLOT]
    last = active[counters[N_ACTIVE] - 1]
    active[slot] = last
    ints[last, SLOT] = slot
    counters[N_ACTIVE] -= 1
    ints[i, SLOT] = -1


@njit(cache=True, inline="always")
def _position_at(i, step, state, ints, gravity):
    """Where sphere i is at ``step`` (a flying sphere on its parabola), and its velocity."""
    x, y, z, vx, vy, vz = state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5]
    if ints[i, MODE] != FLYING:
        return x, y, z, vx, vy, vz
    t = (step - ints[i, ANCHOR]) * gravity[3]
    return (x + t * (vx + 0.5 * gravity[0] * t), y + t * (vy + 0.5 * gravity[1] * t),
            z + t * (vz + 0.5 * gravity[2] * t), vx + gravity[0] * t, vy + gravity[1] * t, vz + gravity[2] * t)


@njit(cache=True, inline="always")
def _stay(i, ints, rest, quiet, first, near, steps, x, y, z):
    """Sphere i stayed ``near`` its point ``rest[i, first:first + 3]`` for ``steps`` more
    steps: count them in ``ints[i, quiet]``; or it did not: the count restarts from 0, and
    the point is set where it is now, (x, y, z) (m)."""
    if near:
        ints[i, quiet] += steps
    else:
        ints[i, quiet] = 0
        rest[i, first], rest[i, first + 1], rest[i, first + 2] = x, y, z


@njit(cache=True, inline="always")
def _distance2(i, rest, first, x, y, z):
    """Squared distance (m²) from (x, y, z) to sphere i's point ``rest[i, first:first + 3]``."""
    return (x - rest[i, first]) ** 2 + (y - rest[i, first + 1]) ** 2 + (z - rest[i, first + 2]) ** 2


@njit(**CPU_ONLY)
def _land(i, step, state, force, ints, calendar, heads, active, counters, gravity, grid, mass, rest, sleep_distance,
          bin_top):
    """A flying sphere's flight ends at ``step``: its state there, exactly as velocity Verlet
    under gravity alone would give it, in the cell list where it is now; it is stepped from
    the next step on. In a bin, a flight that kept it within ``sleep_distance`` (m) of where
    it is settling counts as time spent there (a hop on a pile), one that took it farther
    sets that point anew."""
    x, y, z, vx, vy, vz = _position_at(i, step, state, ints, gravity)
    if y < bin_top:
        flown = step - ints[i, ANCHOR]  # the steps it flew, the one it lands on the last
        t = flown * gravity[3]
        g = math.sqrt(gravity[0] ** 2 + gravity[1] ** 2 + gravity[2] ** 2)
        bow = 0.125 * g * t * t  # the path bows out at most g t²/8
        for quiet, first, reach in ((QUIET, 0, sleep_distance), (QUIET_FINE, 3, sleep_distance / (FINE * FINE))):
            farthest = math.sqrt(max(_distance2(i, rest, first, state[i, 0], state[i, 1], state[i, 2]),
                                     _distance2(i, rest, first, x, y, z))) + bow
            _stay(i, ints, rest, quiet, first, farthest <= reach, flown, x, y, z)
    state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5] = x, y, z, vx, vy, vz
    _unschedule(i, ints, calendar)
    counters[N_FLYING] -= 1
    force[i, 0], force[i, 1], force[i, 2] = mass * gravity[0], mass * gravity[1], mass * gravity[2]
    force[i, 3] = force[i, 4] = force[i, 5] = 0.0
    _activate(i, ints, active, counters)
    _rebin(i, state, ints, heads, grid)


@njit(cache=True)
def board_and_bins(x, y, z, vx, vy, vz, wx, wy, wz, board_history, base, board, bins, material, table, dt):
    """Gravity and the forces of the board (:func:`galton.dem.kernel.board_contacts`) and of
    the bins (dividers, floor) on a sphere at (x, y, z) with the half-step velocity; its
    board contacts are rows ``base`` on of ``board_history``. A call of its own: one array
    to reference-count, and compiled once.

    Returns
    -------
    (fx, fy, fz, tx, ty, tz, in_contact, new_pin_contacts)
    """
    mass, k1, inertia = material[0], material[1], material[2]
    radius = board[7]
    fx, fy, fz, tx, ty, tz, in_contact, _, new_pins, _ = board_contacts(
        x, y, z, vx, vy, vz, wx, wy, wz, board, mass * material[3], mass * material[4], mass * material[5], k1, table,
        inertia, dt, board_history, base)
    # The bins: dividers are rounded slabs across the gap, (bins[0], bins[2]) apart from x =
    # bins[1], from the floor bins[3] up to bins[4], of half thickness bins[5].
    spacing, first, count, floor_y, top_y, half_thickness = bins[0], bins[1], int(bins[2]), bins[3], bins[4], bins[5]
    walls = table[3]
    touching_divider = False
    if count > 0 and y < top_y + radius + half_thickness:
        k = min(max(int(math.floor((x - first) / spacing + 0.5)), 0), count - 1)
        dx = x - (first + k * spacing)
        dy = y - min(max(y, floor_y), top_y)
        distance2 = dx * dx + dy * dy
        reach = radius + half_thickness
        if distance2 < reach * reach:
            touching_divider = True
            in_contact = True
            distance = math.sqrt(distance2)
            if board_history[base + DIVIDER_SLOT, 4] != k:
                _release(base + DIVIDER_SLOT, board_history)
                board_history[base + DIVIDER_SLOT, 4] = k
            fx, fy, fz, tx, ty, tz = _contact(base + DIVIDER_SLOT, reach - distance, dx / distance, dy / distance, 0.0,
                                              vx, vy, vz, wx, wy, wz, board_history, k1, walls, radius, inertia, dt,
                                              fx, fy, fz, tx, ty, tz)
    if not touching_divider:
        board_history[base + DIVIDER_SLOT, 4] = -1.0
        _release(base + DIVIDER_SLOT, board_history)
    overlap = floor_y + radius - y
    if overlap > 0.0:
        in_contact = True
        fx, fy, fz, tx, ty, tz = _contact(base + FLOOR_SLOT, overlap, 0.0, 1.0, 0.0, vx, vy, vz, wx, wy, wz,
                                          board_history, k1, walls, radius, inertia, dt, fx, fy, fz, tx, ty, tz)
    else:
        _release(base + FLOOR_SLOT, board_history)
    return fx, fy, fz, tx, ty, tz, in_contact, new_pins


@njit(cache=True, inline="always")
def sphere_forces(i, step, state, board_history, ball_history, partner, ints, heads, board, bins, grid, material,
                  table, balls, dt, near):
    """Force and torque on sphere i at its position, with its half-step velocity (N, N m):
    gravity, the board (pins, plates, side walls), the bins (dividers, floor) and every
    active or sleeping sphere it overlaps. Updates its contacts' histories in place.

    Returns
    -------
    (fx, fy, fz, tx, ty, tz, in_contact, alert, new_pin_contacts, new_ball_contacts)
        ``alert``: a flying sphere is within ``near`` (m) of it, or it touches a sleeping
        one, which the serial pass then wakes (or not).
    """
    x, y, z, vx, vy, vz, wx, wy, wz = (state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5],
                                       state[i, 6], state[i, 7], state[i, 8])
    k1, inertia = material[1], material[2]
    radius = board[7]
    fx, fy, fz, tx, ty, tz, in_contact, new_pins = board_and_bins(x, y, z, vx, vy, vz, wx, wy, wz, board_history,
                                                                  i * BOARD_SLOTS, board, bins, material, table, dt)
    # Other spheres: contact at centre distance 2R; n points from the other sphere to this.
    touched = 0  # bit s: ball slot s touched this step
    new_balls = 0
    alert = False
    diameter = 2.0 * radius
    nx_cells = int(grid[3])
    row_low, row_high, column_low, column_high = _cells_around(ints[i, CELL], grid)
    first_slot = i * BALL_SLOTS
    flight = (material[3], material[4], material[5], dt)  # gravity, and the step's length
    for row in range(row_low, row_high):
        for column in range(column_low, column_high):
            j = heads[row * nx_cells + column]
            while j >= 0:
                mode = ints[j, MODE]
                if j != i and mode == FLYING:
                    px, py, pz, _, _, _ = _position_at(j, step, state, ints, flight)
                    dx, dy, dz = x - px, y - py, z - pz
                    if dx * dx + dy * dy + dz * dz < near * near:
                        alert = True
                elif j != i:
                    dx, dy, dz = x - state[j, 0], y - state[j, 1], z - state[j, 2]
                    distance2 = dx * dx + dy * dy + dz * dz
                    if distance2 < diameter * diameter:
                        in_contact = True
                        if mode == ASLEEP:
                            alert = True
                        slot = -1
                        free = -1
                        for s in range(first_slot, first_slot + BALL_SLOTS):
                            if partner[s] == j:
                                slot = s
                                break
                            if free < 0 and partner[s] < 0:
                                free = s
                        if slot < 0 and free >= 0:
                            slot = free
                            partner[slot] = j
                            for column_ in range(4):
                                ball_history[slot, column_] = 0.0
                            new_balls += 1
                        if slot >= 0:
                            touched |= 1 << (slot - first_slot)
                            distance = math.sqrt(distance2)
                            # contact points' relative velocity: (v_i - v_j) - R (w_i + w_j) x n
                            fx, fy, fz, tx, ty, tz = _contact(
                                slot, diameter - distance, dx / distance, dy / distance, dz / distance,
                                vx - state[j, 3], vy - state[j, 4], vz - state[j, 5],
                                wx + state[j, 6], wy + state[j, 7], wz + state[j, 8], ball_history, k1, balls,
                                radius, inertia, dt, fx, fy, fz, tx, ty, tz)
                j = ints[j, CELL_NEXT]
    for s in range(BALL_SLOTS):
        if partner[first_slot + s] >= 0 and not (touched >> s) & 1:
            partner[first_slot + s] = -1
            for column_ in range(4):
                ball_history[first_slot + s, column_] = 0.0
    return fx, fy, fz, tx, ty, tz, in_contact, alert, new_pins, new_balls


@njit(cache=True, inline="always")
def _kick(i, state, force, half_over_mass, half_over_inertia):
    state[i, 3] += half_over_mass * force[i, 0]
    state[i, 4] += half_over_mass * force[i, 1]
    state[i, 5] += half_over_mass * force[i, 2]
    state[i, 6] += half_over_inertia * force[i, 3]
    state[i, 7] += half_over_inertia * force[i, 4]
    state[i, 8] += half_over_inertia * force[i, 5]


@njit(cache=True, inline="always")
def _kick_drift(i, state, force, half_over_mass, half_over_inertia, dt):
    _kick(i, state, force, half_over_mass, half_over_inertia)
    state[i, 0] += dt * state[i, 3]
    state[i, 1] += dt * state[i, 4]
    state[i, 2] += dt * state[i, 5]


@njit(cache=True, inline="always")
def _update_forces(i, step, state, force, board_history, ball_history, partner, ints, heads, board, bins, grid,
                   material, table, balls, dt, near):
    fx, fy, fz, tx, ty, tz, in_contact, alert, new_pins, new_balls = sphere_forces(
        i, step, state, board_history, ball_history, partner, ints, heads, board, bins, grid, material, table, balls,
        dt, near)
    force[i, 0], force[i, 1], force[i, 2], force[i, 3], force[i, 4], force[i, 5] = fx, fy, fz, tx, ty, tz
    ints[i, TOUCHING] = (1 if in_contact else 0) | (2 if alert else 0)
    ints[i, PINS] += new_pins
    ints[i, BALLS] += new_balls


@njit(**CPU_ONLY)
def _wake_sleeper(k, step, state, force, board_history, ball_history, partner, ints, heads, active, counters,
                  geometry, bins, grid, material, surface, balls_surface, dt, near):
    """Sphere k, asleep, moves again from the next step: each contact it keeps with an active
    sphere takes that sphere's side of their history (which went on while k slept)."""
    for s in range(k * BALL_SLOTS, (k + 1) * BALL_SLOTS):
        j = partner[s]
        if j < 0 or ints[j, MODE] != ACTIVE:
            continue
        for t in range(j * BALL_SLOTS, (j + 1) * BALL_SLOTS):
            if partner[t] == k:
                ball_history[s, 0] = ball_history[t, 0]
                ball_history[s, 1] = -ball_history[t, 1]
                ball_history[s, 2] = -ball_history[t, 2]
                ball_history[s, 3] = -ball_history[t, 3]
    counters[N_ASLEEP] -= 1
    ints[k, QUIET] = 1  # settled where it is: it wakes others only once it has moved
    ints[k, QUIET_FINE] = 1
    _activate(k, ints, active, counters)
    forces_of(k, step, state, force, board_history, ball_history, partner, ints, heads, geometry, bins, grid,
              material, surface, balls_surface, dt, near)


@njit(cache=True, inline="always")
def _settle_count(i, state, ints, rest, sleep_distance, bin_top):
    """Count the steps sphere i has stayed within ``sleep_distance`` (m) of one point (QUIET;
    0: it has just moved off it, and that point, ``rest[i, :3]``, is reset). On the board it
    must stay in contact all the while; in a bin (below ``bin_top``, the dividers' top y, m)
    contact may open and close meanwhile: a sphere resting in a pile on latching springs
    rings in and out of contact at micrometres, and none can stay that near one point
    unsupported for long (in a sleep time of 0.02 s a free fall drops 2 mm). On the board a
    sphere can pass the top of a pin that slowly, and held still there it would be a pin for
    the next one.

    In a bin the steps within sleep_distance / FINE² of a second point (``rest[i, 3:]``) are
    counted too (QUIET_FINE): a sphere that stays within d / FINE² for T / FINE moves off at
    an acceleration below 2 d / T², as one within d for T does, and slower than d / (FINE T)
    against d / T; one moving off a sphere's top (e-folding), further than either allows."""
    x, y, z = state[i, 0], state[i, 1], state[i, 2]
    in_bin = y < bin_top
    fine = sleep_distance / (FINE * FINE)
    _stay(i, ints, rest, QUIET, 0, ((ints[i, TOUCHING] & 1) != 0 or in_bin)
          and _distance2(i, rest, 0, x, y, z) <= sleep_distance * sleep_distance, 1, x, y, z)
    _stay(i, ints, rest, QUIET_FINE, 3, in_bin and _distance2(i, rest, 3, x, y, z) <= fine * fine, 1, x, y, z)


@njit(cache=True, inline="always")
def _rested(i, state, ints, bin_top, sleep_steps, board_sleep_steps):
    """Whether sphere i, in contact, has stayed put long enough (:func:`_settle_count`) to be
    held still: ``sleep_steps`` in a bin (below ``bin_top``, m), or a FINE-th of them nearer
    still; ``board_sleep_steps`` on the board."""
    if (ints[i, TOUCHING] & 1) == 0:
        return False
    if state[i, 1] < bin_top:
        return ints[i, QUIET] >= sleep_steps or FINE * ints[i, QUIET_FINE] >= sleep_steps
    return ints[i, QUIET] >= board_sleep_steps


@njit(cache=True, inline="always")
def _place_is_clear(i, step, state, ints, heads, grid, gravity, near):
    """Whether no sphere in the cell list is within ``near`` (m) of sphere i's release point."""
    x, y, z = state[i, 0], state[i, 1], state[i, 2]
    nx_cells = int(grid[3])
    row_low, row_high, column_low, column_high = _cells_around(_cell_of(x, y, grid), grid)
    for row in range(row_low, row_high):
        for column in range(column_low, column_high):
            j = heads[row * nx_cells + column]
            while j >= 0:
                px, py, pz, _, _, _ = _position_at(j, step, state, ints, gravity)
                if (x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2 < near * near:
                    return False
                j = ints[j, CELL_NEXT]
    return True


# One ball's share of a step, as the GPU's threads call them (galton.dem.pour_gpu): the same
# functions as the passes above.
@njit(cache=True)
def drift_and_locate(i, state, force, grid, dt, mass, inertia):
    """Half kick and drift of sphere i; returns its new cell."""
    _kick_drift(i, state, force, 0.5 * dt / mass, 0.5 * dt / inertia, dt)
    return _cell_of(state[i, 0], state[i, 1], grid)


@njit(cache=True)
def forces_of(i, step, state, force, board_history, ball_history, partner, ints, heads, geometry, bins, grid, material,
              surface, balls_surface, dt, near):
    """Sphere i's force and torque at its position (:func:`sphere_forces`), into ``force``."""
    board, table, balls = _as_values(geometry, surface, balls_surface)
    _update_forces(i, step, state, force, board_history, ball_history, partner, ints, heads, board, bins, grid,
                   material, table, balls, dt, near)


@njit(cache=True)
def kick_of(i, state, force, dt, mass, inertia):
    """The second half kick of sphere i."""
    _kick(i, state, force, 0.5 * dt / mass, 0.5 * dt / inertia)


@njit(cache=True, inline="always")
def release_due(step, state, force, board_history, ball_history, partner, ints, heads, active, counters, geometry, bins,
                grid, material, surface, balls_surface, dt, near):
    """Release the spheres due at ``step``, in order, each once its place is clear: it joins
    the cell list and the active list, with its force at its release point."""
    gravity = (material[3], material[4], material[5], dt)
    n = state.shape[0]
    while counters[NEXT_RELEASE] < n and ints[counters[NEXT_RELEASE], RELEASED] <= step:
        i = counters[NEXT_RELEASE]
        if not _place_is_clear(i, step, state, ints, heads, grid, gravity, near):
            break
        ints[i, RELEASED] = step
        _link(i, _cell_of(state[i, 0], state[i, 1], grid), ints, heads)
        _activate(i, ints, active, counters)
        forces_of(i, step, state, force, board_history, ball_history, partner, ints, heads, geometry, bins, grid,
                  material, surface, balls_surface, dt, near)
        counters[NEXT_RELEASE] += 1


@njit(cache=True, inline="always")
def _time_to_meet(rx, ry, rz, ux, uy, uz, distance):
    """When (s) two spheres at separation r (m), at the uniform relative velocity u (m/s),
    first come within ``distance`` (m) of each other: 0 if they are within it and closing,
    inf if they never do (a pair moving apart stays apart)."""
    closing = rx * ux + ry * uy + rz * uz
    if closing >= 0.0:
        return math.inf
    gap2 = rx * rx + ry * ry + rz * rz - distance * distance
    if gap2 <= 0.0:
        return 0.0
    count, first, _ = _quadratic_roots(ux * ux + uy * uy + uz * uz, 2.0 * closing, gap2)
    return first if count >= 1 else math.inf


@njit(**CPU_ONLY)
def _flight_time(i, step, state, ints, heads, geometry, bins, grid, gravity, exit_y, dt, margin, cushion, skin,
                 t_end):
    """How long sphere i (active, touching nothing) can fly, s: 0 if it must be stepped.

    On the board, to its next board contact or the exit line; around the dividers' tops, to
    a top or a flank; in a bin, below the tops, to the bin's dividers (or walls) or its floor."""
    x, y, z, vx, vy, vz = state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5]
    radius = geometry[7]
    spacing, first, count, floor_y, top_y, half_thickness = bins[0], bins[1], int(bins[2]), bins[3], bins[4], bins[5]
    # The dividers' rounded tops reach up past the exit line: flights from above end at the
    # band around them, where a top could first be touched.
    caps = top_y + radius + half_thickness + margin
    band_low = top_y - radius - half_thickness
    if y >= caps:
        exit_y = max(exit_y, caps)
    elif y > band_low:
        # Around the dividers' tops: a flight ends where the centre crosses a divider's
        # line x_k ± (R + half thickness): its rounded top lies between the two lines and
        # its flanks are on them, so neither can be touched first (a sphere between the
        # lines is stepped). It ends too at the exit line while above it, and where the
        # bins' inside begins.
        reach = radius + half_thickness
        if count > 0:
            nearest = int(math.floor((x - first) / spacing))
            for k in range(max(nearest, 0), min(nearest + 2, count)):
                dx = x - (first + k * spacing)
                t_end = min(t_end, first_crossing(dx - reach, vx, gravity[0]) if dx > 0.0 else
                            first_crossing(-dx - reach, -vx, -gravity[0]))
        if y <= exit_y:
            exit_y = band_low
    else:
        k = int(math.floor((x - first) / spacing)) if count > 0 else -1  # between dividers k and k + 1
        left = first + k * spacing + half_thickness if k >= 0 else 0.0
        right = first + (k + 1) * spacing - half_thickness if k + 1 < count else geometry[5]
        t_end = min(t_end, first_crossing(x - radius - left, vx, gravity[0]),
                    first_crossing(right - radius - x, -vx, -gravity[0]))
        exit_y = floor_y + radius  # the floor, found as the exit line is
    diameter = 2.0 * radius
    near = diameter + margin
    g = math.sqrt(gravity[0] ** 2 + gravity[1] ** 2 + gravity[2] ** 2)
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    horizon = min(t_end, 2.0 * skin / (speed + math.sqrt(speed * speed + 2.0 * g * skin)))
    nx_cells = int(grid[3])
    row_low, row_high, column_low, column_high = _cells_around(ints[i, CELL], grid)
    sleepers = False
    # A pair flies apart or together on two parabolas under the same gravity: their relative
    # motion is uniform, and the flight ends where they would come within ``close``, a
    # cushion short of touching. A flying sphere is such a partner, and so is an active one
    # touching nothing: it moves as it would fly until it touches something, and then, in
    # contact and within near, it lands this one at once, before its own path has bent (a
    # sleeper woken by a touch moves off a little sooner: the cushion covers that step).
    # An active one in contact within near keeps this one on the ground. Other active
    # spheres land this one once they come within near (none can outrun margin in a step).
    close = diameter + cushion
    for row in range(row_low, row_high):
        for column in range(column_low, column_high):
            j = heads[row * nx_cells + column]
            while j >= 0:
                if j != i:
                    mode = ints[j, MODE]
                    px, py, pz, ux, uy, uz = _position_at(j, step, state, ints, gravity)
                    rx, ry, rz = x - px, y - py, z - pz
                    distance2 = rx * rx + ry * ry + rz * rz
                    if mode == ASLEEP:
                        if distance2 < diameter * diameter:
                            return 0.0
                        sleepers = True
                    elif distance2 < near * near and (distance2 < diameter * diameter or ints[j, TOUCHING] & 1
                                                      and mode == ACTIVE):
                        return 0.0
                    elif mode == FLYING or distance2 < near * near:
                        meet = _time_to_meet(rx, ry, rz, vx - ux, vy - uy, vz - uz, close)
                        if meet == 0.0:
                            return 0.0
                        horizon = min(horizon, meet)
                j = ints[j, CELL_NEXT]
    # Sleeping spheres are held still, as pins are: the time to touch one is a root of a
    # quartic, found exactly where the gap could be closed within the horizon at all.
    for row in range(row_low, row_high if sleepers and horizon > 2.0 * dt else row_low):
        for column in range(column_low, column_high):
            j = heads[row * nx_cells + column]
            while j >= 0:
                if ints[j, MODE] == ASLEEP:
                    rx, ry, rz = x - state[j, 0], y - state[j, 1], z - state[j, 2]
                    gap = math.sqrt(rx * rx + ry * ry + rz * rz) - diameter
                    if 2.0 * gap / (speed + math.sqrt(speed * speed + 2.0 * g * gap)) < horizon:
                        horizon = min(horizon, pin_contact_time(rx, ry, vx, vy, gravity[0], gravity[1], diameter, 0.0,
                                                                horizon, 0.01 * dt, rz, vz, gravity[2]))
                j = ints[j, CELL_NEXT]
    if horizon <= 2.0 * dt:
        return 0.0
    return next_contact_time((x, y, z, vx, vy, vz), geometry, (gravity[0], gravity[1], gravity[2]), exit_y, horizon,
                             0.01 * dt)


@njit(**CPU_ONLY)
def _drift_range(first, stop, active, state, force, dt, mass, inertia):
    half_over_mass, half_over_inertia = 0.5 * dt / mass, 0.5 * dt / inertia
    for a in range(first, stop):
        _kick_drift(active[a], state, force, half_over_mass, half_over_inertia, dt)


@njit(**CPU_ONLY)
def _forces_range(first, stop, active, step, state, force, board_history, ball_history, partner, ints, heads, geometry,
                  bins, grid, material, surface, balls_surface, dt, near):
    board, table, balls = _as_values(geometry, surface, balls_surface)
    for a in range(first, stop):
        _update_forces(active[a], step, state, force, board_history, ball_history, partner, ints, heads, board, bins,
                       grid, material, table, balls, dt, near)


@njit(**CPU_ONLY)
def _kick_range(first, stop, active, state, force, dt, mass, inertia):
    half_over_mass, half_over_inertia = 0.5 * dt / mass, 0.5 * dt / inertia
    for a in range(first, stop):
        _kick(active[a], state, force, half_over_mass, half_over_inertia)


@njit(parallel=True, nogil=True, **CPU_ONLY)
def _move_in_parallel(count, threads, active, step, state, force, board_history, ball_history, partner, ints, heads,
                      geometry, bins, grid, material, surface, balls_surface, dt, near):
    """One velocity-Verlet step of the active spheres over every core (half kick and drift,
    the forces at the new positions, the second half kick): each pass a few large blocks of
    spheres, each block one call (with Numba's runtime a call's arrays were reference-counted,
    shared by the threads: per sphere, that cost more than the sphere's forces; see
    :data:`CPU_ONLY`). The cell list is updated between, on one core."""
    blocks = 4 * threads
    size = (count + blocks - 1) // blocks
    mass, inertia = material[0], material[2]
    for b in prange(blocks):
        _drift_range(b * size, min(count, (b + 1) * size), active, state, force, dt, mass, inertia)
    for a in range(count):
        _rebin(active[a], state, ints, heads, grid)
    for b in prange(blocks):
        _forces_range(b * size, min(count, (b + 1) * size), active, step, state, force, board_history, ball_history,
                      partner, ints, heads, geometry, bins, grid, material, surface, balls_surface, dt, near)
    for b in prange(blocks):
        _kick_range(b * size, min(count, (b + 1) * size), active, state, force, dt, mass, inertia)


@njit(cache=True)
def _as_values(geometry, surface, balls_surface):
    """The board, the surface table and the ball-ball row as tuples of values (read in the
    step loop with no array's reference counting; made here, outside the parallel function,
    whose array analysis trips over them inlined)."""
    balls = (balls_surface[0], balls_surface[1], balls_surface[2], balls_surface[3], balls_surface[4],
             balls_surface[5], balls_surface[6], balls_surface[7])
    return board_scalars(geometry), surface_rows(surface), balls


@njit(nogil=True, **CPU_ONLY)
def advance(state, force, board_history, ball_history, partner, ints, exit_x, rest, heads, calendar, active, counters,
            scratch, frames, geometry, bins, grid, material, surface, balls_surface, settings, stop_step):
    """Advance a pour, from ``counters[STEP]`` until ``stop_step``, the frame buffer is
    full, every sphere is released, out of the board and asleep, or the board clogs.

    Parameters
    ----------
    state : ndarray, shape (n, 9)
        Per sphere: x, y, z (m), v (m/s), ω (rad/s); a waiting sphere's release state, a
        flying one's at its anchor step.
    force : ndarray, shape (n, 6)
        Each active sphere's force (N) and torque (N m) at its last step.
    board_history : ndarray, shape (n BOARD_SLOTS, N_COLUMNS)
        Sphere i's board contacts in rows i BOARD_SLOTS on (the one-ball kernel's slots, a
        divider, the floor).
    ball_history, partner : ndarray, shapes (n BALL_SLOTS, 4), (n BALL_SLOTS,) int64
        Sphere i's ball-ball contacts in rows i BALL_SLOTS on: δ_max and spring (m), and the
        other sphere (-1: none). (Flat, so that no row is a view: a view's reference count,
        shared by every thread, cost more than the contact itself.)
    ints : ndarray, shape (n, N_INTS) int64
        Mode, steps (anchor, wake, quiet, release, exit), cell and calendar links, contacts.
    exit_x : ndarray, shape (n,)
        x where each sphere crossed the exit line (m).
    rest : ndarray, shape (n, 3)
        Where each active sphere in contact has stayed near since (m), for sleeping.
    heads, calendar, active, counters : ndarray of int64
        The cell list's heads, the wake calendar (RING), the active list, the pour's counters.
    scratch : ndarray, shape (n,) int64
        Room for a copy of the active list.
    frames : ndarray, shape (k, n, 3) float32
        Receives a frame of every sphere's position every ``settings[5]`` steps (NaN: not
        released) from ``counters[FRAMES] % k``; the call returns when it is full.
    geometry, material, surface
        As for :func:`galton.dem.kernel.simulate_drop`; ``surface`` has the four board rows.
    bins : ndarray, shape (6,)
        Divider spacing, first divider x, divider count, floor y, divider top y, divider
        half thickness (m).
    grid : ndarray, shape (5,)
        The cell list: x0, y0, cell size (m), columns, rows.
    balls_surface : ndarray, shape (8,)
        The ball-ball row of the surface table.
    settings : ndarray, shape (12,)
        dt (s), exit y (m), margin (m), skin (m), sleep distance (m), steps per frame, steps
        to fall asleep in a bin, clog steps, threads for the parallel passes, steps to fall
        asleep on the board, the cushion short of contact where a pair's flight ends (m),
        then unused.

    Returns
    -------
    int
        REACHED_STOP, BUFFER_FULL, SETTLED or CLOGGED.
    """
    n = state.shape[0]
    dt, exit_y, margin, skin, sleep_distance = settings[0], settings[1], settings[2], settings[3], settings[4]
    steps_per_frame, sleep_steps, clog_steps = int(settings[5]), int(settings[6]), int(settings[7])
    board_sleep_steps, cushion = int(settings[9]), settings[10]
    threads = int(settings[8])
    mass, inertia = material[0], material[2]
    gravity = (material[3], material[4], material[5], dt)
    radius = geometry[7]
    near = 2.0 * radius + margin
    nx_cells = int(grid[3])
    t_end = (RING - 2) * dt
    step = counters[STEP]
    while step < stop_step:
        if counters[N_ACTIVE] == 0:
            # Nothing to step: on to the step before the next landing, release or frame.
            target = stop_step
            if counters[NEXT_RELEASE] < n:
                target = min(target, max(ints[counters[NEXT_RELEASE], RELEASED], step + 1))
            target = min(target, (step // steps_per_frame + 1) * steps_per_frame)
            if counters[N_FLYING] > 0:
                for ahead in range(1, RING):
                    if calendar[(step + ahead) % RING] >= 0:
                        target = min(target, step + ahead)
                        break
            step = max(step, target - 1)
        step += 1
        count = counters[N_ACTIVE]
        counters[BALL_STEPS] += count
        if count >= PARALLEL_MIN:
            _move_in_parallel(count, threads, active, step, state, force, board_history, ball_history, partner, ints,
                              heads, geometry, bins, grid, material, surface, balls_surface, dt, near)
        elif count > 0:
            # one call of each pass per step, not per sphere: a call's arrays are reference-counted
            _drift_range(0, count, active, state, force, dt, mass, inertia)
            for a in range(count):
                _rebin(active[a], state, ints, heads, grid)
            _forces_range(0, count, active, step, state, force, board_history, ball_history, partner, ints, heads,
                          geometry, bins, grid, material, surface, balls_surface, dt, near)
            _kick_range(0, count, active, state, force, dt, mass, inertia)
        # Each active sphere's next mode, in the list's order (the same in every run).
        for a in range(count):
            scratch[a] = active[a]
        for a in range(count):
            i = scratch[a]
            if ints[i, MODE] != ACTIVE:
                continue
            x, y = state[i, 0], state[i, 1]
            if ints[i, EXIT_STEP] < 0 and y < exit_y:
                ints[i, EXIT_STEP] = step
                exit_x[i] = x
                counters[N_EXITED] += 1
                counters[LAST_EXIT] = step
            _settle_count(i, state, ints, rest, sleep_distance, bins[4])
            touching = ints[i, TOUCHING] & 1
            if not touching:
                # first whether it can fly: then the flying spheres near it fly on
                flight = _flight_time(i, step, state, ints, heads, geometry, bins, grid, gravity, exit_y, dt, margin,
                                      cushion, skin, t_end)
                jump = int(flight / dt) - 1  # whole steps that surely end before anything is reached
                if jump >= 2:
                    _deactivate(i, ints, active, counters)
                    ints[i, MODE] = FLYING
                    ints[i, ANCHOR] = step
                    _schedule(i, step + jump, ints, calendar)
                    counters[N_FLYING] += 1
                    continue
            moving = ints[i, QUIET] == 0
            row_low, row_high, column_low, column_high = _cells_around(ints[i, CELL], grid)
            alerted = ints[i, TOUCHING] & 2
            for row in range(row_low, row_high if alerted else row_low):
                for column in range(column_low, column_high):
                    j = heads[row * nx_cells + column]
                    while j >= 0:
                        following = ints[j, CELL_NEXT]
                        mode = ints[j, MODE]
                        if mode == FLYING or (mode == ASLEEP and moving):
                            px, py, pz, ux, uy, uz = _position_at(j, step, state, ints, gravity)
                            dx, dy, dz = x - px, y - py, state[i, 2] - pz
                            distance2 = dx * dx + dy * dy + dz * dz
                            # touching nothing, this one moves on a parabola for now: a flight
                            # near it ends in time unless they would meet before its end
                            if mode == FLYING and distance2 < near * near and (
                                    touching or _time_to_meet(dx, dy, dz, state[i, 3] - ux, state[i, 4] - uy,
                                                              state[i, 5] - uz, 2.0 * radius + cushion)
                                    < (ints[j, WAKE] - step + 1) * dt):
                                _land(j, step, state, force, ints, calendar, heads, active, counters, gravity, grid,
                                      mass, rest, sleep_distance, bins[4])
                            elif mode == ASLEEP and distance2 < 4.0 * radius * radius:
                                _wake_sleeper(j, step, state, force, board_history, ball_history, partner, ints,
                                              heads, active, counters, geometry, bins, grid, material, surface,
                                              balls_surface, dt, near)
                        j = following
            if sleep_distance > 0.0 and _rested(i, state, ints, bins[4], sleep_steps, board_sleep_steps):
                for k in range(3, 9):
                    state[i, k] = 0.0
                _deactivate(i, ints, active, counters)
                ints[i, MODE] = ASLEEP
                counters[N_ASLEEP] += 1
                # flying spheres that could reach it wake: asleep, it looks out for nothing
                for row in range(row_low, row_high):
                    for column in range(column_low, column_high):
                        j = heads[row * nx_cells + column]
                        while j >= 0:
                            following = ints[j, CELL_NEXT]
                            if ints[j, MODE] == FLYING:
                                _land(j, step, state, force, ints, calendar, heads, active, counters, gravity, grid,
                                      mass, rest, sleep_distance, bins[4])
                            j = following
        # Flights that end now.
        j = calendar[step % RING]
        while j >= 0:
            following = ints[j, CAL_NEXT]
            if ints[j, WAKE] == step:
                _land(j, step, state, force, ints, calendar, heads, active, counters, gravity, grid, mass, rest,
                      sleep_distance, bins[4])
            j = following
        release_due(step, state, force, board_history, ball_history, partner, ints, heads, active, counters, geometry,
                    bins, grid, material, surface, balls_surface, dt, near)
        if step % steps_per_frame == 0:
            frame = counters[FRAMES] % frames.shape[0]
            for i in range(n):
                if ints[i, MODE] == WAITING:
                    frames[frame, i, 0] = frames[frame, i, 1] = frames[frame, i, 2] = np.nan
                else:
                    px, py, pz, _, _, _ = _position_at(i, step, state, ints, gravity)
                    frames[frame, i, 0], frames[frame, i, 1], frames[frame, i, 2] = px, py, pz
            counters[FRAMES] += 1
            if counters[FRAMES] % frames.shape[0] == 0:
                counters[STEP] = step
                return BUFFER_FULL
        released = counters[NEXT_RELEASE]
        if released == n and counters[N_EXITED] == n and counters[N_ACTIVE] == 0 and counters[N_FLYING] == 0:
            counters[STEP] = step
            return SETTLED
        # Clogged: balls on the board, and none has left for clog_steps (counted from the
        # first release, before any has had time to cross)
        in_board = released - counters[N_EXITED]
        if in_board > 0 and step - max(counters[LAST_EXIT], ints[0, RELEASED]) > clog_steps:
            counters[STEP] = step
            return CLOGGED
    counters[STEP] = step
    return REACHED_STOP
