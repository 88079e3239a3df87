"""The DEM kernel: one sphere among fixed pins, plates and side walls, many drops in parallel.

Arrays and scalars in, preallocated arrays out, SI units, no Python objects. Integration is
velocity Verlet (kick-drift-kick); contact forces use the half-step velocity. Contacts found
by lattice arithmetic: a sphere between rows n and n + 1 can only touch the pin of row n
nearest to it and that of row n + 1 (two rows have opposite parity, so each parity owns one
contact slot); near a wall with half pins, the row's wall pin stands in for the lattice pin
it replaced. Contact slots: 0, 1 pins (by row parity), 2 back plate, 3 cover plate,
4 left wall, 5 right wall; each keeps δ_max and a tangential spring while it lasts, and
takes its material from the surface table (rows: pins, back plate, cover plate, walls).

Which helpers Numba inlines into the kernel's own code (``inline="always"``) is a matter of
compile time, not speed: the contact force (:func:`_contact`, eight call sites once
:func:`board_contacts` is inlined) and the helpers on scalars alone are compiled once, as
functions of their own, which LLVM still inlines where that pays. Inlined, they made Numba's
passes over :func:`simulate_drop` (inlining, SSA, type inference) take 50 s of a first run's
55 s of compilation here, against 18 s; the drops come out bit for bit the same, as fast.
``board_contacts`` stays inlined: as a call it took 15-30 % longer per step.
"""

import math

import numpy as np
from numba import njit, prange

from ..contact import hertz_viscoelastic, latching_spring, rolling_torque, spring_slider
from .events import next_contact_time

N_SLOTS = 6
#: What a contact slot keeps while its contact lasts: δ_max (m), the tangential spring's
#: three components (m), and which pin it touches (pin slots; -1 for none).
CONTACT_COLUMNS = ("max_overlap", "spring_x", "spring_y", "spring_z", "pin")
N_COLUMNS = len(CONTACT_COLUMNS)
#: Contact laws, as the surface table codes them (column 4).
LATCHING_SPRING, HERTZ_MINDLIN = 0.0, 1.0
#: A pin's id is row * stride + k, a float (exact below 2**53).
_PIN_ID_STRIDE = float(1 << 32)
#: The longest substep of a slide on the back plate, in steps: 320 µs at the default dt.
#: The midpoint rule is exact for a slip that keeps its direction and :data:`SLIDE_TURN`
#: bounds its turn, so the length matters little: a 40 ms slide differs from the stepped
#: one by the same 1-4 x 10⁻⁸ m at 32, 64 and 128 steps, and by up to 7.5 x 10⁻⁸ m at 256.
SLIDE_STEPS = 128
#: Hops along the back plate are collapsed into a slide at once (see :func:`simulate_drop`)
#: where their bounces, left to die out, would matter by less than this (m): they would rise
#: no higher, and the impulse μ m v_z that friction takes from them, given at once, would have
#: moved the ball along the plate by no more over their duration had they given it. 5 µm,
#: 0.1 % of the gap between two pins of a row: hops landing below 3.0 mm/s at e = 0.9 and
#: μ = 0.092 (njit-70), 1.3 mm/s at μ = 0.49, 3.3 mm/s at e = 0.6 and μ = 0.3.
COLLAPSE_SHIFT = 5e-6
#: The most the slip may turn in one substep (rad): the substep's friction is taken along
#: the slip at its middle, so this bounds that error.
SLIDE_TURN = 0.05
#: A roll around a pin, on the back plate or not (see :func:`simulate_drop`), is integrated
#: in substeps only while the friction it needs stays below this fraction of Coulomb's limit
#: at its contacts; beyond, it is stepped.
ROLL_GRIP = 0.8
#: Steps after a roll's substeps end (or could not begin) before it is tried again: a ball
#: sliding round a pin fails the test for thousands of steps running.
ROLL_RETRY = 16
#: The most a substep of a roll may turn the ball about the pin (rad): the 4th-order
#: Runge-Kutta step's error is then far below what the springs' ringing makes (the test's
#: roll follows the rigid sphere's to 7.5e-5 rad over 40 ms, the stepped one to 1.8e-5).
ROLL_TURN = 0.02


@njit(cache=True)
def _contact(slot, overlap, nx, ny, nz, vx, vy, vz, wx, wy, wz, history, k1, surface, radius, inertia,
             dt, fx_sum, fy_sum, fz_sum, tx_sum, ty_sum, tz_sum):
    """Add the force and torque of one touching contact (overlap > 0) to the running sums;
    update its history in place. ``surface`` is the row of the slot's surface in the table
    of :meth:`galton.dem.params.DemParams.surface_table`.

    Returns the new sums (fx, fy, fz, tx, ty, tz) on the sphere (N, N m).
    """
    mu, rolling_viscosity = surface[2], surface[3]
    if surface[4] == HERTZ_MINDLIN:
        # the obstacle is fixed: the overlap grows at minus the sphere's normal velocity
        normal = hertz_viscoelastic(overlap, -(vx * nx + vy * ny + vz * nz), surface[5], surface[7])
        k_t = surface[6] * math.sqrt(overlap)
        history[slot, 0] = max(history[slot, 0], overlap)
    else:
        normal, history[slot, 0] = latching_spring(overlap, history[slot, 0], k1, surface[0])
        k_t = surface[1]
    # Contact point at -R n: its velocity is v + ω × (-R n).
    ux = vx - radius * (wy * nz - wz * ny)
    uy = vy - radius * (wz * nx - wx * nz)
    uz = vz - radius * (wx * ny - wy * nx)
    fx, fy, fz, history[slot, 1], history[slot, 2], history[slot, 3] = spring_slider(
        history[slot, 1], history[slot, 2], history[slot, 3], nx, ny, nz, ux, uy, uz, dt, k_t, mu, normal)
    # Torque of the tangential force applied at -R n: (-R n) × F_t.
    tx = -radius * (ny * fz - nz * fy)
    ty = -radius * (nz * fx - nx * fz)
    tz = -radius * (nx * fy - ny * fx)
    if rolling_viscosity > 0.0:
        rx, ry, rz = rolling_torque(wx, wy, wz, nx, ny, nz, rolling_viscosity, radius, normal, inertia, dt)
        tx += rx
        ty += ry
        tz += rz
    return (fx_sum + normal * nx + fx, fy_sum + normal * ny + fy, fz_sum + normal * nz + fz,
            tx_sum + tx, ty_sum + ty, tz_sum + tz)


@njit(cache=True, inline="always")
def _release(slot, history):
    """Forget a contact's history once it has separated."""
    if history[slot, 0] > 0.0:
        history[slot, 0] = 0.0
        history[slot, 1] = 0.0
        history[slot, 2] = 0.0
        history[slot, 3] = 0.0


@njit(cache=True)
def _contact_free_steps(pin_gap, left_gap, right_gap, back_gap, cover_gap, vx, vy, vz, gravity, dt, max_steps):
    """Steps the sphere provably stays out of contact, under gravity alone.

    Within time T it moves at most ``v T + g T² / 2`` (v its speed, plus one step's gain,
    as a margin), so no contact can start before that reaches the smallest gap (m).
    """
    gap = min(pin_gap, left_gap, right_gap, back_gap, cover_gap)
    if gap <= 0.0:
        return 0
    speed = math.sqrt(vx * vx + vy * vy + vz * vz) + gravity * dt
    reach_time = 2.0 * gap / (speed + math.sqrt(speed * speed + 2.0 * gravity * gap)) if speed + gravity > 0.0 \
        else max_steps * dt
    steps = min(reach_time, max_steps * dt) / dt - 1.0
    return int(steps) if steps > 0.0 else 0


@njit(cache=True)
def _half_kick(vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, half_over_mass, half_over_inertia):
    """Velocities after half a time step of force and torque (velocity Verlet)."""
    return (vx + half_over_mass * fx, vy + half_over_mass * fy, vz + half_over_mass * fz,
            wx + half_over_inertia * tx, wy + half_over_inertia * ty, wz + half_over_inertia * tz)


@njit(cache=True, inline="always")
def _record(history, sample, x, y, z, vx, vy, vz, wx, wy, wz):
    """Write one sample of the state into column ``sample`` of ``history`` (a row per variable)."""
    history[0, sample], history[1, sample], history[2, sample] = x, y, z
    history[3, sample], history[4, sample], history[5, sample] = vx, vy, vz
    history[6, sample], history[7, sample], history[8, sample] = wx, wy, wz


@njit(cache=True, inline="always")
def _fly(steps, dt, x, y, z, vx, vy, vz, wx, wy, wz, ax, ay, az, history, samples, until_sample, steps_per_sample):
    """Advance a free flight by ``steps`` whole time steps on its parabola (exactly what
    velocity Verlet gives under a constant force), recording the samples it passes.

    Returns the new (x, y, z, vx, vy, vz), samples written and steps until the next sample.
    """
    elapsed = 0
    while until_sample < steps - elapsed and samples < history.shape[1]:
        elapsed += until_sample
        t = elapsed * dt
        history[0, samples] = x + t * (vx + 0.5 * ax * t)
        history[1, samples] = y + t * (vy + 0.5 * ay * t)
        history[2, samples] = z + t * (vz + 0.5 * az * t)
        history[3, samples], history[4, samples], history[5, samples] = vx + ax * t, vy + ay * t, vz + az * t
        history[6, samples], history[7, samples], history[8, samples] = wx, wy, wz
        samples += 1
        until_sample = steps_per_sample
    until_sample -= steps - elapsed
    t = steps * dt
    return (x + t * (vx + 0.5 * ax * t), y + t * (vy + 0.5 * ay * t), z + t * (vz + 0.5 * az * t),
            vx + ax * t, vy + ay * t, vz + az * t, samples, until_sample)


@njit(cache=True)
def _slide_rates(vx, vy, wx, wy, gx, gy, friction, spin, rolling, radius):
    """Rates of a sphere sliding on the back plate (normal +z): in-plane gravity (gx, gy)
    (m/s²), Coulomb friction ``friction`` (m/s², μ N / m) against the slip of its contact
    point, whose torque turns the spin at ``spin`` (rad/s², μ N R / I), and viscous rolling
    resistance ``rolling`` (1/s) on the in-plane spin.

    Returns (dvx, dvy, dwx, dwy) (m/s², rad/s²) and the slip speed (m/s).
    """
    ux = vx - radius * wy  # the contact point, at -R z: v + ω × (-R z)
    uy = vy + radius * wx
    slip = math.sqrt(ux * ux + uy * uy)
    ex, ey = (ux / slip, uy / slip) if slip > 0.0 else (0.0, 0.0)
    return gx - friction * ex, gy - friction * ey, -spin * ey - rolling * wx, spin * ex - rolling * wy, slip


@njit(cache=True, inline="always")
def _slides(contacts, z, vz, vx, vy, wx, wy, radius, mass, k1, plate, weight_z, dt, collapse_energy):
    """Whether the sphere is in a sustained slide on the back plate, which
    :func:`simulate_drop` may integrate in substeps, or is hopping along the plate in a
    sequence of bounces it may collapse into one; and the slowest slip that keeps it so.

    A sustained slide: the back plate (a latching spring) is the only contact; the normal
    motion, pressed by the weight's normal part ``weight_z`` (N), is bound (on the K2 line,
    and force-free where the overlap is below δ0, it comes back before the overlap reaches 0
    and the contact's history is lost), so that it lasts until something else is touched
    and its normal force averages the weight; and the contact point slips fast enough that
    the tangential spring sits at the Coulomb limit after every step, whatever it held.
    Hops whose energy along the normal (0 at separation, J) is below ``collapse_energy``
    would matter too little to step (see :data:`COLLAPSE_SHIFT`).

    Returns
    -------
    (float, bool)
        That slowest slip (m/s), or -1 if the sphere does neither; whether it hops.
    """
    if not (contacts[0, 4] < 0.0 and contacts[1, 4] < 0.0 and contacts[3, 0] == 0.0 and contacts[4, 0] == 0.0
            and contacts[5, 0] == 0.0 and plate[4] == LATCHING_SPRING and weight_z > 0.0):
        return -1.0, False
    overlap, max_overlap, k2 = radius - z, contacts[2, 0], plate[0]
    unloaded = max_overlap * (1.0 - k1 / k2)  # δ0, where the K2 line meets zero force
    # The energy of the normal motion on the K2 line (an upper bound of what a contact still
    # loading will have), 0 at separation.
    energy = 0.5 * mass * vz * vz - weight_z * overlap
    if overlap > unloaded:
        energy += 0.5 * k2 * (overlap - unloaded) ** 2
    hops = energy > -0.05 * weight_z * max_overlap  # it could come within 5 % of δ_max of separating
    if hops and energy >= collapse_energy:
        return -1.0, False
    # Along the spring at most its force at δ_max (a reload goes a little past it), 10 % over;
    # a collapsed hop rests at weight_z / K1.
    min_slip = 4.4 * plate[2] * k1 * max(max_overlap, weight_z / k1) / (plate[1] * dt) if plate[1] > 0.0 else 0.0
    ux, uy = vx - radius * wy, vy + radius * wx
    return (min_slip, hops) if ux * ux + uy * uy >= min_slip * min_slip else (-1.0, False)


@njit(cache=True)
def _collapse_speed2(normal_gravity, restitution, mu):
    """The square of the fastest landing (m²/s²) whose hops on a contact pressed at
    ``normal_gravity`` (m/s², > 0) are collapsed (:data:`COLLAPSE_SHIFT`): landing at v, the
    bounces rise v² / (2 g_n) and last 2 v / (g_n (1 - e)) in all (each flight, 2 v / g_n,
    shrinks by e), over which friction's impulse μ m v moves the ball by less than μ v times
    that."""
    speed2 = 2.0 * normal_gravity * COLLAPSE_SHIFT
    if mu > 0.0:
        speed2 = min(speed2, COLLAPSE_SHIFT * normal_gravity * (1.0 - restitution) / (2.0 * mu))
    return speed2


@njit(cache=True)
def _ringing_held(k1, k2, mass, tangential_mass, overlap, max_overlap, normal, normal_speed, slip2, restitution, mu):
    """Whether a latching contact's ringing about a roll's steady normal force ``normal``
    (N) may be held through the roll's substeps (as a slide holds the plate's normal
    oscillation): it must matter as little as a collapsed hop (:data:`COLLAPSE_SHIFT`). The
    spring's ringing (force amplitude about ``normal``, from the ``overlap`` and its rate
    ``normal_speed``, m and m/s, on the unloading line of δ_max ``max_overlap``) must lift the
    ball no faster than hops that are collapsed, and the contact point's slip (``slip2``,
    m²/s²) must be one that friction would stop within that shift."""
    ring = math.sqrt((k2 * (overlap - max_overlap * (1.0 - k1 / k2)) - normal) ** 2
                     + k2 * mass * normal_speed * normal_speed)
    return (normal < k1 * max_overlap
            and ring * ring - normal * normal <= k2 * mass * _collapse_speed2(normal / mass, restitution, mu)
            and slip2 * tangential_mass <= 2.0 * COLLAPSE_SHIFT * mu * normal)


@njit(cache=True)
def _pin_of(pin, board):
    """The pin whose id (see :func:`board_contacts`) is ``pin``: its row, its axis (x, y) (m),
    and whether it is of the lattice (not a wall's half pin)."""
    (row_spacing, pitch, row_offset, rows, centre_x, width, plate_gap, radius, reach, k_low_even, k_high_even,
     k_low_odd, k_high_odd, spherical, pin_z, left_wall_pins, right_wall_pins, inverse_spacing, inverse_pitch,
     reach2) = board
    row = int(math.floor(pin / _PIN_ID_STRIDE + 0.5))  # k may be negative
    k = pin - row * _PIN_ID_STRIDE
    slot = row & 1
    k_low, k_high = (k_low_odd, k_high_odd) if slot else (k_low_even, k_high_even)
    lattice = k_low <= k <= k_high
    pin_x = centre_x + (k + slot * row_offset) * pitch if lattice else (0.0 if k < k_low else width)
    return row, pin_x, -row * row_spacing, lattice


@njit(cache=True)
def _roll_rates(angle, speed, axial_speed, spin_n, gx, gy, gz, inverse_distance, inverse_rolling_mass, axial_share,
                radius):
    """Rates of a sphere rolling without slip around a pin at ``angle`` (rad; the
    pin-to-centre direction n = (cos, sin) in the plate's plane), ``speed`` (m/s, along
    t = n turned +90°), under gravity (gx, gy, gz) (m/s²): gravity's tangential part over the
    rolling mass (``inverse_rolling_mass`` = m over it).

    On the back plate as well (``axial_share`` 0), both contacts turn the ball, so
    ω = (-v_y, v_x, v_t) / R and the rolling mass is m + 2 I / R²; the ball stays on the plate.
    On the pin alone, ω_z = v_t / R and ω_t = -v_z / R, the rolling mass is m + I / R², and
    the spin about n, ``spin_n`` (rad/s), free, trades with the motion along the pin's axis,
    ``axial_speed`` (m/s): d(ω·n)/dt = ω·dn/dt = -θ' v_z / R, and friction along the axis
    gives v_z' = g_z + ``axial_share`` (R θ' ω_n - g_z), ``axial_share`` = I / (I + m R²).

    Returns (θ' (rad/s), v_t' (m/s²), v_z' (m/s²), ω_n' (rad/s²))."""
    turn = speed * inverse_distance
    along = (gy * math.cos(angle) - gx * math.sin(angle)) * inverse_rolling_mass
    if axial_share == 0.0:
        return turn, along, 0.0, 0.0
    return turn, along, gz + axial_share * (radius * turn * spin_n - gz), -turn * axial_speed / radius


@njit(cache=True)
def _roll_forces(nx, ny, speed, acceleration, gravity_x, gravity_y, gravity_z, mass, spin_mass, distance, pin_z_force,
                 on_plate):
    """The contact forces (N) on a sphere rolling without slip around a pin (normal (nx, ny)
    from its axis), on the back plate as well or not (``on_plate``), at ``speed`` (m/s) and
    ``acceleration`` (m/s²) along t = (-ny, nx), with the weight (gravity_x, gravity_y,
    gravity_z) (N). ``spin_mass`` is I / R² (kg). The pin's friction along its axis,
    ``pin_z_force`` (N), is the caller's: on the plate the motion does not fix it (the two
    contacts hold the ball between them along z: it is the spring's, held); on the pin alone
    it is m I / (I + m R²) (R θ' ω_n - g_z) (see :func:`_roll_rates`).

    Returns (the pin's normal force, its friction along t, the plate's normal force, its
    friction along t and along n; the plate's are 0 off the plate)."""
    centripetal = speed * speed / distance
    if not on_plate:
        return -(gravity_x * nx + gravity_y * ny) - mass * centripetal, -spin_mass * acceleration, 0.0, 0.0, 0.0
    pin_normal = -(gravity_x * nx + gravity_y * ny) - (mass + spin_mass) * centripetal - pin_z_force
    return (pin_normal, -spin_mass * acceleration, -gravity_z - pin_z_force, -spin_mass * acceleration,
            spin_mass * centripetal + pin_z_force)


@njit(cache=True, inline="always")
def surface_rows(surface):
    """The first four rows of the surface table as a tuple of 8-tuples: read in the step
    loop as values, with none of an array's reference counting."""
    return ((surface[0, 0], surface[0, 1], surface[0, 2], surface[0, 3], surface[0, 4], surface[0, 5], surface[0, 6], surface[0, 7]),
            (surface[1, 0], surface[1, 1], surface[1, 2], surface[1, 3], surface[1, 4], surface[1, 5], surface[1, 6], surface[1, 7]),
            (surface[2, 0], surface[2, 1], surface[2, 2], surface[2, 3], surface[2, 4], surface[2, 5], surface[2, 6], surface[2, 7]),
            (surface[3, 0], surface[3, 1], surface[3, 2], surface[3, 3], surface[3, 4], surface[3, 5], surface[3, 6], surface[3, 7]))


@njit(cache=True, inline="always")
def board_scalars(geometry):
    """The geometry array (see :func:`simulate_drop`) as the tuple :func:`board_contacts`
    reads: its values, typed, with the reciprocals it would otherwise divide by each step."""
    row_spacing, pitch, reach = geometry[0], geometry[1], geometry[8]
    return (row_spacing, pitch, geometry[2], int(geometry[3]), geometry[4], geometry[5], geometry[6], geometry[7],
            reach, geometry[9], geometry[10], geometry[11], geometry[12], not math.isnan(geometry[13]), geometry[13],
            int(geometry[14]), int(geometry[15]), 1.0 / row_spacing, 1.0 / pitch, reach * reach)


@njit(cache=True)
def _row_pin(row, across, x, z, dy, board):
    """The pin of row ``row`` (within the board's rows) nearest the sphere at (x, z) (m),
    ``across`` = (x - centre_x) / pitch and ``dy`` its height above the row's line (m): a
    lattice pin, a half pin on a wall, or none. Returns (candidate, lattice, k, dx, dz,
    distance2): whether there is one, whether it is of the lattice, its index k (a float;
    k_low - 1 and k_high + 1 for the walls' half pins), the offsets from its axis (m) and
    the squared distance to it (m²)."""
    (row_spacing, pitch, row_offset, rows, centre_x, width, plate_gap, radius, reach, k_low_even, k_high_even,
     k_low_odd, k_high_odd, spherical, pin_z, left_wall_pins, right_wall_pins, inverse_spacing, inverse_pitch,
     reach2) = board
    slot = row & 1
    shift = slot * row_offset
    k = math.floor(across - shift + 0.5)  # nearest pin of the row, as a float
    k_low, k_high = (k_low_odd, k_high_odd) if slot else (k_low_even, k_high_even)
    candidate, lattice, pin_x = True, True, 0.0
    if k_low <= k <= k_high:
        pin_x = centre_x + (k + shift) * pitch
    elif k < k_low and (left_wall_pins >> slot) & 1:  # the half pin on the left wall
        pin_x, k, lattice = 0.0, k_low - 1.0, False
    elif k > k_high and (right_wall_pins >> slot) & 1:
        pin_x, k, lattice = width, k_high + 1.0, False
    else:
        candidate = False
    dx = x - pin_x
    dz = z - pin_z if spherical else 0.0
    return candidate, lattice, k, dx, dz, dx * dx + dy * dy + dz * dz


#: A free flight whose parabola is in contact (or past the exit line) this many steps on
#: starts no event search: its contact comes before two whole steps, so the search would
#: find no step to jump (so did half of njit-90's searches, which took a quarter of its
#: kernel's time).
IMMINENT_STEPS = 1.9
#: The depth (m) by which that contact must be certain, far above rounding: the test never
#: skips a search that would have jumped.
IMMINENT_DEPTH = 1e-12


@njit(cache=True, inline="always")
def contact_within(t, x, y, z, vx, vy, vz, ax, ay, az, board, exit_y):
    """Whether the sphere's free flight from (x, y, z) (m) at (vx, vy, vz) (m/s) under
    (ax, ay, az) (m/s²), in contact with nothing now, is surely in contact with a pin, a
    plate or a side wall, or below ``exit_y`` (m), at time ``t`` (s): then the first event
    of :func:`galton.dem.events.next_contact_time` comes before ``t``."""
    (row_spacing, pitch, row_offset, rows, centre_x, width, plate_gap, radius, reach, k_low_even, k_high_even,
     k_low_odd, k_high_odd, spherical, pin_z, left_wall_pins, right_wall_pins, inverse_spacing, inverse_pitch,
     reach2) = board
    px = x + t * (vx + 0.5 * ax * t)
    py = y + t * (vy + 0.5 * ay * t)
    pz = z + t * (vz + 0.5 * az * t)
    depth = IMMINENT_DEPTH
    if (pz - radius < -depth or pz + radius - plate_gap > depth or px - radius < -depth
            or px + radius - width > depth or py - exit_y < -depth):
        return True
    above = int(math.floor(-py * inverse_spacing))
    across = (px - centre_x) * inverse_pitch
    for row in range(above, above + 2):
        if 0 <= row < rows:
            candidate, lattice, k, dx, dz, distance2 = _row_pin(row, across, px, pz, py + row * row_spacing, board)
            if candidate and distance2 < (reach - depth) ** 2:
                return True
    return False


@njit(cache=True, inline="always")
def board_contacts(x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y, gravity_z, k1, surface, inertia,
                   dt, contacts, base=0):
    """Gravity plus the forces and torques of every pin, plate and side wall the sphere
    touches, at position (x, y, z) (m) with the half-step velocity (m/s, rad/s); each
    touching contact's history (rows ``base`` to ``base + 5`` of ``contacts``, see
    :data:`CONTACT_COLUMNS`) is updated in place and each separated one forgotten. The one-ball kernel and the pour's
    kernel (:mod:`galton.dem.pour_kernel`) both call it.

    Parameters
    ----------
    board : tuple
        :func:`board_scalars` of the kernel's geometry array (unpacked once per drop, not per step).
    gravity_x, gravity_y, gravity_z : float
        The weight m g in board coordinates (N).
    k1 : float
        Loading stiffness K1 (N/m).
    surface : tuple
        :func:`surface_rows` of the surface table (rows: pins, back plate, cover plate, walls).
    inertia, dt : float
        Moment of inertia (kg m²), time step (s).

    Returns
    -------
    (fx, fy, fz, tx, ty, tz, in_contact, nearest2, new_pin_contacts, new_wall_contacts)
        Force (N) and torque (N m); whether anything touches; the squared distance (m²)
        to the nearest pin that could be near (the fixed step's contact-free bound); the
        pin and wall contacts that began.
    """
    (row_spacing, pitch, row_offset, rows, centre_x, width, plate_gap, radius, reach, k_low_even, k_high_even,
     k_low_odd, k_high_odd, spherical, pin_z, left_wall_pins, right_wall_pins, inverse_spacing, inverse_pitch,
     reach2) = board
    pin_contacts = 0
    wall_contacts = 0
    fx, fy, fz = gravity_x, gravity_y, gravity_z
    tx = ty = tz = 0.0
    above = int(math.floor(-y * inverse_spacing))
    across = (x - centre_x) * inverse_pitch
    # Squared distance to the nearest pin that could be near: rows other than these two
    # are at least a row spacing away vertically.
    above_y = -above * row_spacing
    nearest2 = min(above_y + row_spacing - y, y - above_y + 2.0 * row_spacing) ** 2
    in_contact = False
    for row in range(above, above + 2):
        slot = row & 1
        touching = False
        dy = y + row * row_spacing
        row_nearest2 = math.inf  # no pins above the first row or below the last
        if 0 <= row < rows:
            row_nearest2 = dy * dy  # no pin of this row can be nearer than its line
            candidate, lattice, k, dx, dz, distance2 = _row_pin(row, across, x, z, dy, board)
            if candidate:
                if lattice:  # the row's nearest pin (a wall pin need not be: keep the row line)
                    row_nearest2 = distance2
                if distance2 < reach2:
                    touching = True
                    in_contact = True
                    distance = math.sqrt(distance2)
                    this_pin = row * _PIN_ID_STRIDE + k
                    if contacts[base + slot, 4] != this_pin:
                        _release(base + slot, contacts)
                        contacts[base + slot, 4] = this_pin
                        pin_contacts += 1
                    fx, fy, fz, tx, ty, tz = _contact(
                        base + slot, reach - distance, dx / distance, dy / distance, dz / distance, vx, vy, vz, wx, wy, wz,
                        contacts, k1, surface[0], radius, inertia, dt, fx, fy, fz, tx, ty, tz)
        if not touching:
            contacts[base + slot, 4] = -1.0
            _release(base + slot, contacts)
        nearest2 = min(nearest2, row_nearest2)
    # Plates (slots 2, 3: normals +z, -z) and side walls (4, 5: normals +x, -x); slot s
    # reads surface row min(s - 1, 3): back plate, cover plate, walls.
    for slot in range(2, N_SLOTS):
        if slot == 2:
            overlap, nx, nz = radius - z, 0.0, 1.0
        elif slot == 3:
            overlap, nx, nz = z + radius - plate_gap, 0.0, -1.0
        elif slot == 4:
            overlap, nx, nz = radius - x, 1.0, 0.0
        else:
            overlap, nx, nz = x + radius - width, -1.0, 0.0
        if overlap > 0.0:
            in_contact = True
            if slot >= 4 and contacts[base + slot, 0] == 0.0:  # a wall contact begins
                wall_contacts += 1
            fx, fy, fz, tx, ty, tz = _contact(base + slot, overlap, nx, 0.0, nz, vx, vy, vz, wx, wy, wz, contacts, k1,
                                              surface[min(slot - 1, 3)], radius, inertia, dt, fx, fy, fz, tx, ty, tz)
        else:
            _release(base + slot, contacts)
    return fx, fy, fz, tx, ty, tz, in_contact, nearest2, pin_contacts, wall_contacts


@njit(cache=True, inline="always")
def _end_substep(substep, step, until_sample, samples, pin_contacts, wall_contacts, steps_per_sample, x, y, z, vx,
                 vy, vz, wx, wy, wz, board, gravity_x, gravity_y, gravity_z, k1, table, inertia, dt, contacts, history):
    """The end of a slide's or a roll's substep of ``substep`` steps, at the state reached:
    the steps counted, the forces there (:func:`board_contacts`, each contact's history
    updated, the contacts it begins counted), and the sample recorded where the substep
    ended on the sample grid.

    Returns (step, until_sample, samples, pin_contacts, wall_contacts, fx, fy, fz, tx, ty,
    tz, in_contact, nearest2)."""
    step += substep
    until_sample -= substep
    fx, fy, fz, tx, ty, tz, in_contact, nearest2, new_pins, new_walls = board_contacts(
        x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y, gravity_z, k1, table, inertia, dt, contacts)
    if until_sample == 0 and samples < history.shape[1]:
        _record(history, samples, x, y, z, vx, vy, vz, wx, wy, wz)
        samples += 1
        until_sample = steps_per_sample
    return (step, until_sample, samples, pin_contacts + new_pins, wall_contacts + new_walls, fx, fy, fz, tx, ty, tz,
            in_contact, nearest2)


@njit(cache=True)
def simulate_drop(initial, geometry, material, surface, dt, steps_per_sample, max_steps, exit_y, skip_free_flight,
                  hybrid, slide, history, contacts, final):
    """Integrate one drop from ``initial`` until it exits below ``exit_y`` or ``max_steps``.

    It allocates nothing (the caller hands it scratch and output arrays), so the CPU kernel
    and the GPU kernel (:mod:`galton.dem.gpu`, one thread per drop) both call it.

    Parameters
    ----------
    initial : ndarray, shape (9,)
        Start state (see :data:`galton.state.STATE`).
    geometry : ndarray, shape (16,)
        Row spacing, pitch, row offset (fraction of p), rows, centre x, width, plate gap,
        particle radius, contact distance a (all m but rows), the lowest and highest
        lattice pin index k of even and of odd rows, the z of spherical pins' centres (m;
        NaN for cylinders, the default), and which row parities have a half pin on the
        left and on the right wall (bit 0 even rows, bit 1 odd).
    material : ndarray, shape (6,)
        Mass (kg), K1 (N/m), moment of inertia (kg m²), gravity (3, m/s²).
    surface : ndarray, shape (4, 8)
        Per surface (pins, back plate, cover plate, walls): K2 (N/m), k_t (N/m), μ,
        rolling viscosity η (s/m), the contact law (:data:`LATCHING_SPRING` or
        :data:`HERTZ_MINDLIN`), and for Hertz-Mindlin K (N/m^{3/2}), Mindlin's C (N/m^{3/2};
        k_t = C sqrt(δ)) and the viscoelastic damping A (s).
    dt : float
        Time step (s).
    steps_per_sample, max_steps : int
        Steps between samples; most steps of the drop.
    exit_y : float
        The drop has left the board when its centre is below this y (m).
    skip_free_flight : bool
        Skip the contact search while a bound proves no contact can begin (see
        :func:`_contact_free_steps`); the forces, hence the results, are bit-for-bit those
        of a search at every step.
    hybrid : bool
        Event-driven free flight: whenever the sphere touches nothing, jump along its
        parabola to the last whole step before the next contact, found exactly
        (:func:`galton.dem.events.next_contact_time`), instead of stepping there. Contacts
        are integrated step by step as in the fixed-step kernel, and time stays on its grid
        of steps (samples and residence times are whole steps), so the two differ only by
        rounding, which the chaotic flight then amplifies.
    slide : bool
        With ``hybrid``: a sustained slide on the back plate (:func:`_slides`: the plate the
        only contact, its normal oscillation unable to lift off, the contact point slipping)
        is integrated in substeps of up to :data:`SLIDE_STEPS` steps, as Coulomb sliding
        under the mean normal force (the weight's normal part), until anything else could
        be touched within one (:func:`_contact_free_steps`) or the slip slows; the normal
        oscillation's phase is held meanwhile. Hops along the plate too low and short to
        matter (:data:`COLLAPSE_SHIFT`) are collapsed into such a slide first. And a roll
        around a pin on the back plate (touching those two alone), without slip at either:
        a motion on the circle about the pin's axis, ω = (-v_y, v_x, v_t) / R, under
        gravity's tangential part over the rolling mass m + 2 I / R² (:func:`_roll_rates`),
        in 4th-order Runge-Kutta substeps while the friction it needs stays within
        :data:`ROLL_GRIP` of Coulomb's limit at both contacts (:func:`_roll_forces`) and
        nothing else is within reach; the springs' ringing about the roll's forces, normal
        and tangential, is held meanwhile, if it is as small as a collapsed hop. On a tilted
        board the ball spends most of its stepped time so. On a vertical board, where no
        weight presses the ball into a plate, the same for a roll on a pin alone, with the
        rolling mass m + I / R² and the spin about the pin-to-centre line traded with the
        motion along the pin's axis (:func:`_roll_rates`).
    history : ndarray, shape (9, max_samples), float32
        A row per variable of :data:`galton.state.STATE` (so a stored variable's chunk is
        copied out of it row by row), filled with the state at t = 0, s dt, 2 s dt, ... up
        to the end of the drop, NaN after it.
    contacts : ndarray, shape (6, 5)
        Scratch: each contact slot's history (:data:`CONTACT_COLUMNS`).
    final : ndarray, shape (9,)
        Receives the final state.

    Returns
    -------
    (int, int, int, int, bool)
        Steps taken, samples written, pin contacts, side-wall contacts, whether it exited.
    """
    width, plate_gap, radius, reach = geometry[5], geometry[6], geometry[7], geometry[8]
    board = board_scalars(geometry)
    table = surface_rows(surface)
    mass, k1, inertia = material[0], material[1], material[2]
    gravity_x, gravity_y, gravity_z = mass * material[3], mass * material[4], mass * material[5]
    half_over_mass, half_over_inertia = 0.5 * dt / mass, 0.5 * dt / inertia
    gravity = math.sqrt(material[3] ** 2 + material[4] ** 2 + material[5] ** 2)
    # A slide's constants (see _slides, _slide_rates): the weight pressing on the back plate,
    # the accelerations its Coulomb friction and rolling resistance give.
    plate = table[1]
    weight_z = -gravity_z
    sliding_friction = plate[2] * weight_z if plate[1] > 0.0 else 0.0  # N; k_t = 0: a smooth plate
    slide_friction = sliding_friction / mass
    slide_spin = sliding_friction * radius / inertia
    slide_rolling = min(plate[3] * radius * radius * weight_z, inertia / dt) / inertia if plate[3] > 0.0 else 0.0
    in_plane_gravity = math.sqrt(material[3] ** 2 + material[4] ** 2)
    slip_growth = in_plane_gravity + slide_friction + slide_spin * radius  # bounds |du/dt| (but rolling)
    # The hops on the back plate that are collapsed (COLLAPSE_SHIFT).
    restitution = math.sqrt(k1 / plate[0])
    collapse_energy = 0.5 * mass * _collapse_speed2(weight_z / mass, restitution,
                                                    plate[2] if plate[1] > 0.0 else 0.0) if weight_z > 0.0 else 0.0
    # A roll's constants (see `slide` above).
    pins = table[0]
    pin_k2, pin_k_t, pin_mu = pins[0], pins[1], pins[2]
    plate_k2, plate_k_t, plate_mu = plate[0], plate[1], plate[2]
    row_spacing, pitch, centre_x, rows, inverse_pitch = board[0], board[1], board[4], board[3], board[18]
    spin_mass = inertia / (radius * radius)
    inverse_rolling_mass = 1.0 / (1.0 + 2.0 * spin_mass / mass)
    tangential_mass = mass / (1.0 + mass / spin_mass)
    pin_restitution = math.sqrt(k1 / pin_k2)
    alone_inverse_rolling_mass = 1.0 / (1.0 + spin_mass / mass)
    axial_share = tangential_mass / mass
    pin_ready = slide and math.isnan(geometry[13]) and pins[4] == LATCHING_SPRING and pin_k_t > 0.0 and pins[3] == 0.0
    roll_ready = pin_ready and weight_z > 0.0 and plate[4] == LATCHING_SPRING and plate_k_t > 0.0 and plate[3] == 0.0
    # On the pin alone only where no weight presses the ball into a plate: on a tilted board a
    # ball off the plate beside a pin is between two hops, back on the plate within milliseconds.
    pin_roll_ready = pin_ready and material[5] == 0.0

    x, y, z, vx, vy, vz, wx, wy, wz = (initial[0], initial[1], initial[2], initial[3], initial[4], initial[5],
                                       initial[6], initial[7], initial[8])
    for slot in range(N_SLOTS):
        for column in range(4):
            contacts[slot, column] = 0.0
        contacts[slot, 4] = -1.0
    max_samples = history.shape[1]
    samples = 0
    step = 0
    until_sample = 0
    pin_contacts = 0
    wall_contacts = 0
    exited = False
    fx = fy = fz = tx = ty = tz = 0.0
    first = True
    free_steps = 0
    roll_wait = 0
    while True:
        if until_sample == 0 and samples < max_samples:
            _record(history, samples, x, y, z, vx, vy, vz, wx, wy, wz)
            samples += 1
            until_sample = steps_per_sample
        if not first:
            if y < exit_y:
                exited = True
                break
            if step >= max_steps:
                break
            vx, vy, vz, wx, wy, wz = _half_kick(vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, half_over_mass,
                                                half_over_inertia)
            x += dt * vx
            y += dt * vy
            z += dt * vz
            if free_steps > 0:
                # Proven contact-free: the force is gravity alone, exactly what a search would find.
                free_steps -= 1
                vx, vy, vz, wx, wy, wz = _half_kick(vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, half_over_mass,
                                                    half_over_inertia)
                step += 1
                until_sample -= 1
                continue
        # Forces at the new position, with the half-step velocity.
        fx, fy, fz, tx, ty, tz, in_contact, nearest2, new_pins, new_walls = board_contacts(
            x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y, gravity_z, k1, table, inertia, dt, contacts)
        pin_contacts += new_pins
        wall_contacts += new_walls
        if skip_free_flight and not hybrid and not in_contact:
            free_steps = _contact_free_steps(math.sqrt(nearest2) - reach, x - radius, width - radius - x, z - radius,
                                             plate_gap - radius - z, vx, vy, vz, gravity, dt, max_steps)
        if first:
            first = False
            continue
        vx, vy, vz, wx, wy, wz = _half_kick(vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, half_over_mass,
                                            half_over_inertia)
        step += 1
        until_sample -= 1
        if hybrid and not in_contact and step < max_steps and not contact_within(
                IMMINENT_STEPS * dt, x, y, z, vx, vy, vz, material[3], material[4], material[5], board, exit_y):
            free_time = next_contact_time((x, y, z, vx, vy, vz), geometry, (material[3], material[4], material[5]),
                                          exit_y, (max_steps - step) * dt, 0.01 * dt)
            jump = int(free_time / dt) - 1  # whole steps that surely end before the contact
            if jump > 0:
                x, y, z, vx, vy, vz, samples, until_sample = _fly(
                    jump, dt, x, y, z, vx, vy, vz, wx, wy, wz, material[3], material[4], material[5], history,
                    samples, until_sample, steps_per_sample)
                step += jump
        elif slide and in_contact:
            min_slip, hops = _slides(contacts, z, vz, vx, vy, wx, wy, radius, mass, k1, plate, weight_z, dt,
                                     collapse_energy)
            if hops:
                # Collapse the hops: the sphere comes to rest on the plate's loading spring now,
                # and friction takes at once the impulse μ m v_z its remaining bounces would
                # have given beyond the weight's (the normal momentum they remove).
                z = radius - weight_z / k1
                contacts[2, 0] = weight_z / k1
                impulse = -slide_friction / weight_z * mass * vz  # (μ m (-v_z)) / m, m/s
                ux, uy = vx - radius * wy, vy + radius * wx
                slip = math.sqrt(ux * ux + uy * uy)
                if slip > 0.0:
                    ex, ey = ux / slip, uy / slip
                    vx -= impulse * ex
                    vy -= impulse * ey
                    wx -= impulse * mass * radius / inertia * ey
                    wy += impulse * mass * radius / inertia * ex
                vz = 0.0
                fx, fy, fz, tx, ty, tz, in_contact, nearest2, new_pins, new_walls = board_contacts(
                    x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y, gravity_z, k1, table, inertia, dt,
                    contacts)
            # Substeps end on the sample grid, recorded or not: a drop is the same either way.
            # A step that ended on it leaves its sample to the loop's top: no slide now.
            sliding = min_slip >= 0.0 and step % steps_per_sample != 0
            while sliding:
                substep = min(SLIDE_STEPS, max_steps - step, _contact_free_steps(
                    math.sqrt(nearest2) - reach, x - radius, width - radius - x, y - exit_y, math.inf, vx, vy, 0.0,
                    in_plane_gravity + slide_friction, dt, max_steps))
                substep = min(substep, steps_per_sample - step % steps_per_sample)
                ax, ay, alpha_x, alpha_y, slip = _slide_rates(vx, vy, wx, wy, material[3], material[4], slide_friction,
                                                              slide_spin, slide_rolling, radius)
                if slide_friction > 0.0:
                    turn_rate = slip_growth + slide_rolling * radius * math.sqrt(wx * wx + wy * wy)
                    substep = min(substep, int(SLIDE_TURN * slip / (turn_rate * dt)))
                if substep < 2:
                    break
                h = substep * dt
                # Midpoint rule: the rates at the half-way state carry the whole substep.
                ax, ay, alpha_x, alpha_y, slip = _slide_rates(
                    vx + 0.5 * h * ax, vy + 0.5 * h * ay, wx + 0.5 * h * alpha_x, wy + 0.5 * h * alpha_y, material[3],
                    material[4], slide_friction, slide_spin, slide_rolling, radius)
                end_vx, end_vy, end_wx, end_wy = vx + h * ax, vy + h * ay, wx + h * alpha_x, wy + h * alpha_y
                end_ux, end_uy = end_vx - radius * end_wy, end_vy + radius * end_wx
                if slip < min_slip or end_ux * end_ux + end_uy * end_uy < min_slip * min_slip:
                    break  # the slip could stop within it: step
                x += 0.5 * h * (vx + end_vx)
                y += 0.5 * h * (vy + end_vy)
                vx, vy, wx, wy = end_vx, end_vy, end_wx, end_wy
                (step, until_sample, samples, pin_contacts, wall_contacts, fx, fy, fz, tx, ty, tz, in_contact,
                 nearest2) = _end_substep(substep, step, until_sample, samples, pin_contacts, wall_contacts,
                                          steps_per_sample, x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y,
                                          gravity_z, k1, table, inertia, dt, contacts, history)
                if y < exit_y or step >= max_steps:
                    break
            roll_wait -= 1
            on_plate = contacts[2, 0] > 0.0
            rolling = (roll_wait <= 0 and (roll_ready if on_plate else pin_roll_ready) and min_slip < 0.0
                       and not hops and (contacts[0, 4] >= 0.0) != (contacts[1, 4] >= 0.0)
                       and contacts[3, 0] == 0.0 and contacts[4, 0] == 0.0 and contacts[5, 0] == 0.0
                       and step % steps_per_sample != 0)
            if rolling:
                pin_slot = 0 if contacts[0, 4] >= 0.0 else 1
                pin_row, pin_x, pin_y, rolling = _pin_of(contacts[pin_slot, 4], board)  # a lattice pin: its
                # neighbours in the row are a pitch away
                roll_wait = ROLL_RETRY
                rolling_mass = inverse_rolling_mass if on_plate else alone_inverse_rolling_mass
                share = 0.0 if on_plate else axial_share
            while rolling:
                # The state as a roll without slip (speed along t) and what rings about it, held.
                dx, dy = x - pin_x, y - pin_y
                distance = math.sqrt(dx * dx + dy * dy)
                inverse_distance = 1.0 / distance
                nx, ny = dx * inverse_distance, dy * inverse_distance
                tan_x, tan_y = -ny, nx
                speed = vx * tan_x + vy * tan_y
                spin_n = wx * nx + wy * ny
                spring_z = contacts[pin_slot, 3]
                acceleration = (material[3] * tan_x + material[4] * tan_y) * rolling_mass
                pin_z_force = (-pin_k_t * spring_z if on_plate else
                               tangential_mass * (radius * speed * inverse_distance * spin_n - material[5]))
                pin_normal, pin_t, plate_normal, plate_force_t, plate_force_n = _roll_forces(
                    nx, ny, speed, acceleration, gravity_x, gravity_y, gravity_z, mass, spin_mass, distance,
                    pin_z_force, on_plate)
                pin_grip = math.sqrt(pin_t * pin_t + pin_z_force * pin_z_force)
                plate_grip = math.sqrt(plate_force_t * plate_force_t + plate_force_n * plate_force_n)
                if not (pin_normal > 0.0 and pin_grip <= ROLL_GRIP * pin_mu * pin_normal
                        and (not on_plate or plate_grip <= ROLL_GRIP * plate_mu * plate_normal)):
                    break  # the roll needs more friction than is sure (or the ball leaves the pin)
                radial_speed = vx * nx + vy * ny
                # The spin less the roll's: on the plate ω = (-v_y, v_x, v_t) / R; on the pin
                # alone ω_t = -v_z / R and ω_n is the roll's own.
                spin_t = ((wx + speed * tan_y / radius) * tan_x + (wy - speed * tan_x / radius) * tan_y if on_plate
                          else wx * tan_x + wy * tan_y + vz / radius)
                spin_n_held = (wx + speed * tan_y / radius) * nx + (wy - speed * tan_x / radius) * ny
                spin_z = wz - speed / radius
                spring_t = contacts[pin_slot, 1] * tan_x + contacts[pin_slot, 2] * tan_y
                spring_n = contacts[pin_slot, 1] * nx + contacts[pin_slot, 2] * ny
                plate_t = contacts[2, 1] * tan_x + contacts[2, 2] * tan_y
                plate_n = contacts[2, 1] * nx + contacts[2, 2] * ny
                # What rings about the roll is held through its substeps, at each contact.
                pin_overlap, pin_max = reach - distance, contacts[pin_slot, 0]
                slip_t, slip_z = speed - radius * wz, vz - radius * (wx * ny - wy * nx)
                if not _ringing_held(k1, pin_k2, mass, tangential_mass, pin_overlap, pin_max, pin_normal,
                                     radial_speed, slip_t * slip_t + slip_z * slip_z, pin_restitution, pin_mu):
                    break
                slip_x, slip_y = vx - radius * wy, vy + radius * wx
                if on_plate and not _ringing_held(k1, plate_k2, mass, tangential_mass, radius - z, contacts[2, 0],
                                                  plate_normal, vz, slip_x * slip_x + slip_y * slip_y, restitution,
                                                  plate_mu):
                    break
                # Nothing else within reach over the substep: the other rows' nearest pins, the
                # row's next pins (a pitch away), the walls (their half pins), the exit line, and
                # off the plate the plates.
                other_gap = pitch - 2.0 * reach
                across = (x - centre_x) * inverse_pitch
                for row in (pin_row - 1, pin_row + 1):
                    if 0 <= row < rows:
                        candidate, lattice, k, ddx, ddz, distance2 = _row_pin(row, across, x, z,
                                                                            y + row * row_spacing, board)
                        if candidate:
                            other_gap = min(other_gap, math.sqrt(distance2) - reach)
                bound = in_plane_gravity + 2.0 * speed * speed * inverse_distance
                if not on_plate:
                    other_gap = min(other_gap, z - radius, plate_gap - radius - z)
                    bound += 2.0 * (abs(material[5]) + radius * abs(speed * inverse_distance * spin_n))
                substep = min(SLIDE_STEPS, max_steps - step, steps_per_sample - step % steps_per_sample,
                              _contact_free_steps(other_gap, x - reach, width - reach - x, y - exit_y, math.inf, vx, vy,
                                                  0.0 if on_plate else vz, bound, dt, max_steps))
                if speed != 0.0:
                    substep = min(substep, int(ROLL_TURN * distance / (abs(speed) * dt)))
                if substep < 2:
                    break
                h = substep * dt
                angle = math.atan2(ny, nx)
                gx, gy, gz = material[3], material[4], material[5]
                rate_a1, rate_u1, rate_z1, rate_n1 = _roll_rates(angle, speed, vz, spin_n, gx, gy, gz, inverse_distance,
                                                                 rolling_mass, share, radius)
                speed2, vz2 = speed + 0.5 * h * rate_u1, vz + 0.5 * h * rate_z1
                rate_a2, rate_u2, rate_z2, rate_n2 = _roll_rates(
                    angle + 0.5 * h * rate_a1, speed2, vz2, spin_n + 0.5 * h * rate_n1, gx, gy, gz, inverse_distance,
                    rolling_mass, share, radius)
                speed3, vz3 = speed + 0.5 * h * rate_u2, vz + 0.5 * h * rate_z2
                rate_a3, rate_u3, rate_z3, rate_n3 = _roll_rates(
                    angle + 0.5 * h * rate_a2, speed3, vz3, spin_n + 0.5 * h * rate_n2, gx, gy, gz, inverse_distance,
                    rolling_mass, share, radius)
                speed4, vz4 = speed + h * rate_u3, vz + h * rate_z3
                rate_a4, rate_u4, rate_z4, rate_n4 = _roll_rates(
                    angle + h * rate_a3, speed4, vz4, spin_n + h * rate_n3, gx, gy, gz, inverse_distance,
                    rolling_mass, share, radius)
                end_angle = angle + h / 6.0 * (rate_a1 + 2.0 * rate_a2 + 2.0 * rate_a3 + rate_a4)
                end_speed = speed + h / 6.0 * (rate_u1 + 2.0 * rate_u2 + 2.0 * rate_u3 + rate_u4)
                end_vz = vz + h / 6.0 * (rate_z1 + 2.0 * rate_z2 + 2.0 * rate_z3 + rate_z4)
                end_spin_n = spin_n + h / 6.0 * (rate_n1 + 2.0 * rate_n2 + 2.0 * rate_n3 + rate_n4)
                end_nx, end_ny = math.cos(end_angle), math.sin(end_angle)
                end_tan_x, end_tan_y = -end_ny, end_nx
                end_acceleration = _roll_rates(end_angle, end_speed, end_vz, end_spin_n, gx, gy, gz, inverse_distance,
                                               rolling_mass, share, radius)[1]
                end_pin_z_force = (pin_z_force if on_plate else
                                   tangential_mass * (radius * end_speed * inverse_distance * end_spin_n - gz))
                end_pin_normal, end_pin_t, end_plate_normal, end_plate_force_t, end_plate_force_n = _roll_forces(
                    end_nx, end_ny, end_speed, end_acceleration, gravity_x, gravity_y, gravity_z, mass, spin_mass,
                    distance, end_pin_z_force, on_plate)
                end_overlap = pin_overlap + (end_pin_normal - pin_normal) / pin_k2
                if not (end_overlap < pin_max and end_pin_normal > 0.0 and end_pin_normal < k1 * pin_max
                        and math.sqrt(end_pin_t * end_pin_t + end_pin_z_force * end_pin_z_force)
                        <= ROLL_GRIP * pin_mu * end_pin_normal
                        and (not on_plate or math.sqrt(end_plate_force_t * end_plate_force_t
                                                       + end_plate_force_n * end_plate_force_n)
                             <= ROLL_GRIP * plate_mu * plate_normal)):
                    break  # the grip could fail within it: step
                end_distance = reach - end_overlap
                x, y = pin_x + end_distance * end_nx, pin_y + end_distance * end_ny
                vx, vy = end_speed * end_tan_x + radial_speed * end_nx, end_speed * end_tan_y + radial_speed * end_ny
                if on_plate:
                    wx = -end_speed * end_tan_y / radius + spin_t * end_tan_x + spin_n_held * end_nx
                    wy = end_speed * end_tan_x / radius + spin_t * end_tan_y + spin_n_held * end_ny
                else:
                    z += h / 6.0 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
                    vz = end_vz
                    wx = (spin_t - end_vz / radius) * end_tan_x + end_spin_n * end_nx
                    wy = (spin_t - end_vz / radius) * end_tan_y + end_spin_n * end_ny
                    contacts[pin_slot, 3] = spring_z - (end_pin_z_force - pin_z_force) / pin_k_t
                wz = end_speed / radius + spin_z
                spring_t -= (end_pin_t - pin_t) / pin_k_t
                contacts[pin_slot, 1] = spring_t * end_tan_x + spring_n * end_nx
                contacts[pin_slot, 2] = spring_t * end_tan_y + spring_n * end_ny
                if on_plate:
                    plate_t -= (end_plate_force_t - plate_force_t) / plate_k_t
                    plate_n -= (end_plate_force_n - plate_force_n) / plate_k_t
                    contacts[2, 1] = plate_t * end_tan_x + plate_n * end_nx
                    contacts[2, 2] = plate_t * end_tan_y + plate_n * end_ny
                (step, until_sample, samples, pin_contacts, wall_contacts, fx, fy, fz, tx, ty, tz, in_contact,
                 nearest2) = _end_substep(substep, step, until_sample, samples, pin_contacts, wall_contacts,
                                          steps_per_sample, x, y, z, vx, vy, vz, wx, wy, wz, board, gravity_x, gravity_y,
                                          gravity_z, k1, table, inertia, dt, contacts, history)
                if y < exit_y or step >= max_steps:
                    break
    final[0], final[1], final[2], final[3], final[4], final[5] = x, y, z, vx, vy, vz
    final[6], final[7], final[8] = wx, wy, wz
    for k in range(9):
        for sample in range(samples, max_samples):
            history[k, sample] = math.nan
    return step, samples, pin_contacts, wall_contacts, exited


@njit(parallel=True, cache=True, nogil=True)
def simulate_drops(initial, geometry, material, surface, dt, steps_per_sample, max_steps, exit_y, skip_free_flight,
                   hybrid, slide, history, final_state, steps, samples, pin_contacts, wall_contacts, exited):
    """Run drops ``initial[i]`` in parallel; each fills row i of every output array.

    Outputs: ``history`` (n, 9, max_samples) float32 (a row per variable of
    :data:`galton.state.STATE`); ``final_state`` (n, 9); ``steps``, ``samples``,
    ``pin_contacts``, ``wall_contacts`` (n,) int64; ``exited`` (n,) bool. A drop's result
    depends on its initial state alone, never on the thread or the batch that ran it.
    """
    for i in prange(initial.shape[0]):
        contacts = np.empty((N_SLOTS, N_COLUMNS))
        n_steps, n_samples, n_pins, n_walls, out = simulate_drop(initial[i], geometry, material, surface, dt,
                                                                 steps_per_sample, max_steps, exit_y, skip_free_flight,
                                                                 hybrid, slide, history[i], contacts,
                                                                 final_state[i])
        steps[i] = n_steps
        samples[i] = n_samples
        pin_contacts[i] = n_pins
        wall_contacts[i] = n_walls
        exited[i] = out
