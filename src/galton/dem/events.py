"""Exact times of the next contact in free flight, for the event-driven (hybrid) integrator.

Between contacts the sphere's centre follows the parabola ``p(t) = p₀ + v t + g t²/2``. A
plate or a side wall is reached at a root of a quadratic; a pin (the centre coming within
the contact distance a of its axis, or of its centre for a spherical pin) at the first root
of the quartic
``f(t) = |p(t) - c|² - a²``, found exactly: the quartic is split at its critical points
(the roots of the cubic f′, themselves split at the roots of the quadratic f″) into
monotone pieces, and the first piece that reaches f ≤ 0 is bisected. Times are in s from
the state given, lengths in m; every function returns ``inf`` when nothing is reached.
"""

import math

from numba import njit


@njit(cache=True, inline="always")
def _quartic(t, p0, p1, p2, p3, p4):
    return p0 + t * (p1 + t * (p2 + t * (p3 + t * p4)))


@njit(cache=True, inline="always")
def _quadratic_roots(a, b, c):
    """Real roots of ``a t² + b t + c`` (stable form), ascending; (count, r1, r2)."""
    if a == 0.0:
        if b == 0.0:
            return 0, math.inf, math.inf
        return 1, -c / b, math.inf
    discriminant = b * b - 4.0 * a * c
    if discriminant < 0.0:
        return 0, math.inf, math.inf
    q = -0.5 * (b + (math.sqrt(discriminant) if b >= 0.0 else -math.sqrt(discriminant)))
    if q == 0.0:  # b = c = 0: a double root at 0
        return 1, 0.0, math.inf
    r1, r2 = q / a, c / q
    return (2, r1, r2) if r1 <= r2 else (2, r2, r1)


@njit(cache=True)
def _bisect(lo, hi, p0, p1, p2, p3, p4, tolerance):
    """Shrink [lo, hi], across which the polynomial changes sign, to a width ≤ ``tolerance``;
    returns the shrunk (lo, hi)."""
    sign_lo = _quartic(lo, p0, p1, p2, p3, p4) > 0.0
    while hi - lo > tolerance:
        middle = 0.5 * (lo + hi)
        if middle <= lo or middle >= hi:  # the bracket is as narrow as floats allow
            break
        if (_quartic(middle, p0, p1, p2, p3, p4) > 0.0) == sign_lo:
            lo = middle
        else:
            hi = middle
    return lo, hi


@njit(cache=True, inline="always")
def _root_or_start(lo, hi, p0, p1, p2, p3, tolerance):
    """The root of the cubic ``p0 + p1 t + p2 t² + p3 t³`` in [lo, hi], where it is monotone,
    or ``lo`` if it keeps its sign there."""
    if hi > lo and (_quartic(lo, p0, p1, p2, p3, 0.0) > 0.0) != (_quartic(hi, p0, p1, p2, p3, 0.0) > 0.0):
        lo, hi = _bisect(lo, hi, p0, p1, p2, p3, 0.0, tolerance)
        return 0.5 * (lo + hi)
    return lo


@njit(cache=True, inline="always")
def first_crossing(height, speed, acceleration):
    """Earliest t ≥ 0 at which ``height + speed t + acceleration t²/2`` reaches 0 (s).

    Parameters
    ----------
    height : float
        Gap at t = 0 (m); below 0 returns 0, and so does 0 while closing. A gap of exactly 0
        that is opening, or that stays 0 (a ball resting on a plate with no force across it,
        as at θ = 90°), is no contact now.
    speed, acceleration : float
        Its rate of growth (m/s) and that rate's rate (m/s²).
    """
    if height < 0.0 or (height == 0.0 and (speed < 0.0 or (speed == 0.0 and acceleration < 0.0))):
        return 0.0
    count, r1, r2 = _quadratic_roots(0.5 * acceleration, speed, height)
    if count >= 1 and r1 > 0.0:
        return r1
    if count == 2 and r2 > 0.0:
        return r2
    return math.inf


@njit(cache=True)
def pin_contact_time(dx, dy, vx, vy, ax, ay, reach, t_start, t_end, tolerance, dz=0.0, vz=0.0, az=0.0):
    """Earliest t in [t_start, t_end] at which ``|(dx, dy, dz) + v t + a t²/2| ≤ reach``.

    Parameters
    ----------
    dx, dy : float
        The sphere's centre relative to the pin's axis at t = 0 (m).
    vx, vy, ax, ay : float
        Its velocity (m/s) and acceleration (m/s²) in the board's plane.
    reach : float
        Contact distance a (m).
    t_start, t_end : float
        The window searched (s).
    tolerance : float
        Width of the final bracket (s).
    dz, vz, az : float
        For a spherical pin, the same across the plates (m, m/s, m/s²); 0 for a cylinder,
        whose axis runs across them.

    Returns
    -------
    float
        A time at most ``tolerance`` before contact, at which there is none yet (s); inf if
        the window holds no contact; ``t_start`` if it starts in contact.
    """
    p0 = dx * dx + dy * dy + dz * dz - reach * reach
    p1 = 2.0 * (dx * vx + dy * vy + dz * vz)
    p2 = vx * vx + vy * vy + vz * vz + dx * ax + dy * ay + dz * az
    p3 = vx * ax + vy * ay + vz * az
    p4 = 0.25 * (ax * ax + ay * ay + az * az)
    if _quartic(t_start, p0, p1, p2, p3, p4) <= 0.0:
        return t_start
    # f' = p1 + 2 p2 t + 3 p3 t² + 4 p4 t³ is monotone between the roots of f'' = 2 p2 + 6 p3 t + 12 p4 t²
    # (clamped into the window, which keeps them in order); each piece holds at most one root of f'.
    count, s1, s2 = _quadratic_roots(12.0 * p4, 6.0 * p3, 2.0 * p2)
    s1 = min(max(s1, t_start), t_end) if count >= 1 else t_start
    s2 = min(max(s2, t_start), t_end) if count == 2 else s1
    d1, d2, d3 = 2.0 * p2, 3.0 * p3, 4.0 * p4
    c1 = _root_or_start(t_start, s1, p1, d1, d2, d3, tolerance)
    c2 = _root_or_start(s1, s2, p1, d1, d2, d3, tolerance)
    c3 = _root_or_start(s2, t_end, p1, d1, d2, d3, tolerance)
    # f is monotone between consecutive critical points: the first piece ending at f ≤ 0 holds the contact.
    lo = t_start
    for hi in (c1, c2, c3, t_end):
        if hi > lo and _quartic(hi, p0, p1, p2, p3, p4) <= 0.0:
            lo, hi = _bisect(lo, hi, p0, p1, p2, p3, p4, tolerance)
            return lo
        lo = max(lo, hi)
    return math.inf


@njit(cache=True)
def next_pin_contact_time(x, y, vx, vy, ax, ay, geometry, t_end, tolerance, z=0.0, vz=0.0, az=0.0):
    """Earliest time before ``t_end`` at which the sphere comes within reach of any pin.

    The flight is cut into windows in which the centre moves at most one row spacing; the
    pins near each window's bounding box (grown by the contact distance) are each solved
    exactly with :func:`pin_contact_time`, and the first window holding a contact answers.

    Parameters
    ----------
    x, y, vx, vy, ax, ay : float
        Centre (m), velocity (m/s) and acceleration (m/s²) in the board's plane.
    geometry : ndarray, shape (16,)
        The kernel's geometry array (see :func:`galton.dem.kernel.simulate_drop`).
    t_end : float
        Horizon (s), finite.
    tolerance : float
        Accuracy of the time (s): the time returned is at most this much early, never late.
    z, vz, az : float
        The same across the plates; they matter only for spherical pins.

    Returns
    -------
    float
        The contact time (s), or inf if there is none before ``t_end``.
    """
    row_spacing, pitch, row_offset, rows, centre_x = (geometry[0], geometry[1], geometry[2], int(geometry[3]),
                                                      geometry[4])
    reach = geometry[8]
    k_low_even, k_high_even, k_low_odd, k_high_odd = geometry[9], geometry[10], geometry[11], geometry[12]
    width, left_wall_pins, right_wall_pins = geometry[5], int(geometry[14]), int(geometry[15])
    spherical = not math.isnan(geometry[13])
    dz = z - geometry[13] if spherical else 0.0
    vz, az = (vz, az) if spherical else (0.0, 0.0)
    acceleration = math.sqrt(ax * ax + ay * ay)
    t = 0.0
    while t < t_end:
        speed = math.sqrt((vx + ax * t) ** 2 + (vy + ay * t) ** 2)
        span = 2.0 * row_spacing / (speed + math.sqrt(speed * speed + 2.0 * acceleration * row_spacing)) \
            if speed + acceleration > 0.0 else t_end
        t_next = min(t + span, t_end)
        x_low, x_high = _range_of_parabola(x, vx, ax, t, t_next)
        y_low, y_high = _range_of_parabola(y, vy, ay, t, t_next)
        first_row = max(int(math.ceil(-(y_high + reach) / row_spacing)), 0)
        last_row = min(int(math.floor(-(y_low - reach) / row_spacing)), rows - 1)
        best = math.inf
        for row in range(first_row, last_row + 1):
            shift = (row & 1) * row_offset
            k_low, k_high = (k_low_odd, k_high_odd) if row & 1 else (k_low_even, k_high_even)
            k_first = max(math.ceil((x_low - reach - centre_x) / pitch - shift), k_low)
            k_last = min(math.floor((x_high + reach - centre_x) / pitch - shift), k_high)
            k = k_first
            while k <= k_last:
                hit = pin_contact_time(x - (centre_x + (k + shift) * pitch), y + row * row_spacing, vx, vy, ax, ay,
                                       reach, t, min(t_next, best), tolerance, dz, vz, az)
                best = min(best, hit)
                k += 1.0
            # the half pins on the walls, where the flight comes within reach of a wall
            parity = row & 1
            near_left = ((left_wall_pins >> parity) & 1) == 1 and x_low - reach <= 0.0
            near_right = ((right_wall_pins >> parity) & 1) == 1 and x_high + reach >= width
            for wall_x, near in ((0.0, near_left), (width, near_right)):
                if near:
                    hit = pin_contact_time(x - wall_x, y + row * row_spacing, vx, vy, ax, ay, reach, t,
                                           min(t_next, best), tolerance, dz, vz, az)
                    best = min(best, hit)
        if best < math.inf:
            return best
        t = t_next
    return math.inf


@njit(cache=True, inline="always")
def _range_of_parabola(start, speed, acceleration, t0, t1):
    """Lowest and highest value of ``start + speed t + acceleration t²/2`` over [t0, t1]."""
    a = start + t0 * (speed + 0.5 * acceleration * t0)
    b = start + t1 * (speed + 0.5 * acceleration * t1)
    low, high = min(a, b), max(a, b)
    if acceleration != 0.0:
        vertex = -speed / acceleration
        if t0 < vertex < t1:
            c = start + vertex * (speed + 0.5 * acceleration * vertex)
            low, high = min(low, c), max(high, c)
    return low, high


@njit(cache=True)
def next_contact_time(state, geometry, acceleration, exit_y, t_end, tolerance):
    """Earliest time at which a sphere in free flight touches a pin, a plate or a side wall,
    or its centre falls below ``exit_y`` (s); ``t_end`` if none comes before it.

    Parameters
    ----------
    state : sequence of 6 floats
        x, y, z (m), vx, vy, vz (m/s), with no contact at t = 0.
    geometry : ndarray, shape (16,)
        The kernel's geometry array.
    acceleration : sequence of 3 floats
        Gravity in board coordinates (m/s²).
    exit_y : float
        The exit line (m).
    t_end : float
        Horizon (s), finite.
    tolerance : float
        Accuracy (s); a time returned is early by at most this, never late.
    """
    x, y, z, vx, vy, vz = state[0], state[1], state[2], state[3], state[4], state[5]
    ax, ay, az = acceleration[0], acceleration[1], acceleration[2]
    width, plate_gap, radius = geometry[5], geometry[6], geometry[7]
    t_end = min(t_end,
                first_crossing(z - radius, vz, az),                  # back plate
                first_crossing(plate_gap - radius - z, -vz, -az),    # cover plate
                first_crossing(x - radius, vx, ax),                  # left wall
                first_crossing(width - radius - x, -vx, -ax),        # right wall
                first_crossing(y - exit_y, vy, ay))                  # the exit line
    return min(t_end, next_pin_contact_time(x, y, vx, vy, ax, ay, geometry, t_end, tolerance, z, vz, az))
