"""Contact force laws as scalar functions: one definition, used by every kernel.

Sign conventions: ``overlap`` δ > 0 when the bodies interpenetrate (m); the unit normal
points from the obstacle into the sphere; forces are on the sphere (N).
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def latching_spring(overlap, max_overlap, k_load, k_unload):
    """Walton & Braun's partially latching spring: normal force and updated δ_max.

    Loading follows ``K1 δ`` while δ reaches a new maximum; below δ_max the force follows
    the unloading line ``K2 (δ - δ0)`` with ``δ0 = δ_max (1 - K1/K2)``, back up to the K1
    line on re-loading; it is never attractive. A binary collision then has restitution
    ``e = sqrt(K1 / K2)`` whatever the impact speed.

    Parameters
    ----------
    overlap : float
        Current overlap δ (m); δ ≤ 0 means no contact.
    max_overlap : float
        Largest overlap of this contact so far (m); 0 for a new contact.
    k_load, k_unload : float
        K1 and K2 = K1 / e² (N/m).

    Returns
    -------
    (float, float)
        Normal force magnitude (N, ≥ 0) and the new δ_max (m; 0 once separated).
    """
    if overlap <= 0.0:
        return 0.0, 0.0
    if overlap >= max_overlap:
        return k_load * overlap, overlap
    force = k_unload * (overlap - max_overlap * (1.0 - k_load / k_unload))
    return (force if force > 0.0 else 0.0), max_overlap


@njit(cache=True, inline="always")
def spring_slider(sx, sy, sz, nx, ny, nz, ux, uy, uz, dt, k_t, mu, normal_force):
    """Coulomb friction with a tangential spring and contact history (Cundall & Strack).

    The stored spring s is turned into the current tangent plane (keeping its length),
    stretched by the tangential slip ``u dt``, and, where ``k_t |s|`` would exceed
    ``μ F_n``, cut back to the Coulomb limit (sliding).

    Parameters
    ----------
    sx, sy, sz : float
        Tangential spring stretch carried by this contact (m).
    nx, ny, nz : float
        Unit contact normal, into the sphere.
    ux, uy, uz : float
        Velocity of the sphere's contact point (m/s); only its tangential part counts.
    dt : float
        Time step (s).
    k_t : float
        Tangential stiffness (N/m).
    mu : float
        Friction coefficient.
    normal_force : float
        Normal force magnitude (N).

    Returns
    -------
    tuple of 6 floats
        Tangential force on the sphere (fx, fy, fz) (N) and the new spring (sx, sy, sz) (m).
    """
    along = sx * nx + sy * ny + sz * nz
    if along != 0.0:  # the normal turned (a curved pin): turn the spring with it
        length = math.sqrt(sx * sx + sy * sy + sz * sz)
        sx -= along * nx
        sy -= along * ny
        sz -= along * nz
        projected = math.sqrt(sx * sx + sy * sy + sz * sz)
        if projected > 0.0:
            scale = length / projected
            sx *= scale
            sy *= scale
            sz *= scale
    un = ux * nx + uy * ny + uz * nz
    sx += (ux - un * nx) * dt
    sy += (uy - un * ny) * dt
    sz += (uz - un * nz) * dt
    fx, fy, fz = -k_t * sx, -k_t * sy, -k_t * sz
    magnitude = math.sqrt(fx * fx + fy * fy + fz * fz)
    limit = mu * normal_force
    if magnitude > limit:
        scale = limit / magnitude
        fx *= scale
        fy *= scale
        fz *= scale
        sx *= scale
        sy *= scale
        sz *= scale
    return fx, fy, fz, sx, sy, sz


def sticking_tangential_stiffness(mass, stiffness, restitution, tangential_restitution):
    """Tangential spring stiffness k_t (N/m) that gives a sphere the tangential restitution β₀.

    While a contact sticks, the contact point's tangential velocity u obeys
    ``m_t du/dt = -k_t s`` with ``ds/dt = u``, where ``m_t = m / (1 + m R² / I) = 2 m / 7``
    for a solid sphere on a fixed obstacle: u oscillates as ``u₀ cos(ω_t t)`` with
    ``ω_t = sqrt(k_t / m_t)``. The latching spring keeps the contact for
    ``t_contact = (π/2) sqrt(m / K1) (1 + e)`` (half a period on K1, half on K2 = K1/e²), so
    the sticking-regime tangential restitution ``β₀ = -u(t_contact)/u₀ = -cos(ω_t t_contact)``
    (Walton's sign: -1 smooth, +1 fully reversed). Inverted on its first branch:

        k_t = m_t (arccos(-β₀) / t_contact)²

    The tangential spring is undamped, so sticking stores and returns energy and only Coulomb
    slip dissipates, as in the measured three-regime behaviour (Walton 1993; Foerster et al.
    1994). Schwager, Becker & Pöschel (2008) give the same closed form for the Cundall-Strack
    model in the sticking limit.

    Parameters
    ----------
    mass : float
        Sphere mass m (kg).
    stiffness : float
        Normal loading stiffness K1 (N/m).
    restitution : float
        Normal restitution e of the surface, in (0, 1].
    tangential_restitution : float
        β₀ in [-1, 1]; -1 gives k_t = 0 (no tangential spring: a smooth surface).

    Returns
    -------
    float
        k_t (N/m).

    Examples
    --------
    >>> k_t = sticking_tangential_stiffness(1e-4, 5e5, 0.6, -np.cos(0.8 * np.pi))
    >>> print(round(k_t / 5e5, 12))  # the sphere's equal-period spring, 2/7 K1
    0.285714285714
    """
    contact_time = 0.5 * np.pi * np.sqrt(mass / stiffness) * (1.0 + restitution)
    tangential_mass = mass * 2.0 / 7.0
    return tangential_mass * (np.arccos(-tangential_restitution) / contact_time) ** 2


@njit(cache=True, inline="always")
def rolling_torque(wx, wy, wz, nx, ny, nz, rolling_viscosity, radius, normal_force, inertia, dt):
    """Viscous rolling resistance: a torque ``η R² F_n ω_roll`` against the rolling part of ω.

    The resistance of a viscoelastic sphere rolling on a surface grows with the rolling speed
    ``v = R |ω_roll|`` (Brilliantov & Pöschel 1998; Ai et al. 2011's model type B): the
    rolling-friction coefficient is ``μ_r = η v``, the torque ``μ_r R F_n``. It vanishes at
    rest, so it slows a ball but can never hold one balanced on a pin top or on a slope, as a
    constant torque ``μ_r R F_n`` does for tilts below arctan μ_r. The torque is capped so that
    one step cannot reverse the rolling (no chatter).

    Parameters
    ----------
    wx, wy, wz : float
        Angular velocity of the sphere (rad/s).
    nx, ny, nz : float
        Unit contact normal.
    rolling_viscosity : float
        η (s/m): rolling-friction coefficient per unit rolling speed; 0 turns it off.
    radius : float
        Sphere radius R (m).
    normal_force : float
        Normal force magnitude F_n (N).
    inertia : float
        Moment of inertia of the sphere (kg m²).
    dt : float
        Time step (s).

    Returns
    -------
    (float, float, float)
        Torque on the sphere (N m).
    """
    if rolling_viscosity <= 0.0:
        return 0.0, 0.0, 0.0
    wn = wx * nx + wy * ny + wz * nz
    rx, ry, rz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    coefficient = min(rolling_viscosity * radius * radius * normal_force, inertia / dt)
    return -coefficient * rx, -coefficient * ry, -coefficient * rz


@njit(cache=True, inline="always")
def hertz_viscoelastic(overlap, overlap_rate, k_hertz, damping):
    """Hertz's elastic force with the viscoelastic damping of Kuwabara & Kono (1987) and
    Brilliantov, Spahn, Hertzsch & Pöschel (1996):

        F_n = K δ^{3/2} + (3/2) A K δ^{1/2} dδ/dt,    K = (4/3) E* sqrt(R*),

    never attractive (the contact ends when the force reaches zero, before the bodies
    separate, as Schwager & Pöschel 2008 discuss). The restitution falls with the impact
    speed v, 1 - e ∝ A (K/m)^{2/5} v^{1/5} at small damping (see
    :func:`viscoelastic_restitution`).

    Parameters
    ----------
    overlap : float
        δ (m); δ ≤ 0 means no contact.
    overlap_rate : float
        dδ/dt (m/s), positive while approaching.
    k_hertz : float
        K (N/m^{3/2}).
    damping : float
        A (s), the dissipative time constant of the material pair.

    Returns
    -------
    float
        Normal force magnitude (N, ≥ 0).
    """
    if overlap <= 0.0:
        return 0.0
    root = math.sqrt(overlap)
    force = k_hertz * root * (overlap + 1.5 * damping * overlap_rate)
    return force if force > 0.0 else 0.0


@njit(cache=True)
def viscoelastic_restitution(damping_number, step=1e-4):
    """Restitution e of a viscoelastic Hertz impact, from the one number it depends on.

    Scaled with δ = L ξ, t = (L / v) s, L = (m v² / K)^{2/5}, the law of
    :func:`hertz_viscoelastic` reads ``ξ'' = -ξ^{1/2} (ξ + (3/2) b ξ')`` with ξ(0) = 0,
    ξ'(0) = 1 and ``b = A (K/m)^{2/5} v^{1/5}``; the contact ends when the force vanishes,
    and e = -ξ' then. Integrated by fourth-order Runge-Kutta (error ~ step⁴).

    Parameters
    ----------
    damping_number : float
        b ≥ 0 (dimensionless).

    Returns
    -------
    float
        e in (0, 1]; 1 for b = 0.
    """
    xi, rate = 0.0, 1.0
    b = damping_number
    while True:
        k1x, k1v = rate, -math.sqrt(max(xi, 0.0)) * (xi + 1.5 * b * rate)
        x2, v2 = xi + 0.5 * step * k1x, rate + 0.5 * step * k1v
        k2x, k2v = v2, -math.sqrt(max(x2, 0.0)) * (x2 + 1.5 * b * v2)
        x3, v3 = xi + 0.5 * step * k2x, rate + 0.5 * step * k2v
        k3x, k3v = v3, -math.sqrt(max(x3, 0.0)) * (x3 + 1.5 * b * v3)
        x4, v4 = xi + step * k3x, rate + step * k3v
        k4x, k4v = v4, -math.sqrt(max(x4, 0.0)) * (x4 + 1.5 * b * v4)
        new_xi = xi + step / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        new_rate = rate + step / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        # the force ∝ ξ + (3/2) b ξ' changes sign: interpolate ξ' at its zero
        before, after = xi + 1.5 * b * rate, new_xi + 1.5 * b * new_rate
        if new_rate < 0.0 and (after <= 0.0 or new_xi <= 0.0):
            if after <= 0.0 and before > after:
                fraction = before / (before - after)
            else:
                fraction = xi / (xi - new_xi) if xi > new_xi else 1.0
            return -(rate + fraction * (new_rate - rate))
        xi, rate = new_xi, new_rate


def viscoelastic_damping(mass, k_hertz, restitution, speed):
    """A (s) that gives a viscoelastic Hertz contact the restitution e at impact speed v.

    Inverts :func:`viscoelastic_restitution` by bisection on b, then
    ``A = b / ((K/m)^{2/5} v^{1/5})``.

    Parameters
    ----------
    mass : float
        Sphere mass (kg) (the obstacle is fixed).
    k_hertz : float
        K (N/m^{3/2}).
    restitution : float
        e at ``speed``, in (0, 1].
    speed : float
        Impact speed v (m/s) at which e holds.

    Returns
    -------
    float
        A (s); 0 for e = 1.
    """
    if restitution >= 1.0:
        return 0.0
    low, high = 0.0, 1.0
    while viscoelastic_restitution(high, 1e-3) > restitution:
        high *= 2.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        if viscoelastic_restitution(middle, 1e-3) > restitution:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high) / ((k_hertz / mass) ** 0.4 * speed**0.2)


def hertz_contact_time(mass, k_hertz, speed):
    """Duration (s) of an elastic Hertz impact at speed v on a fixed obstacle (Hertz 1882):

        t_H = 2 (5/4)^{2/5} I (m² / (K² v))^{1/5},   I = ∫₀¹ (1 - u^{5/2})^{-1/2} du = (2/5) B(2/5, 1/2),

    i.e. 3.2181 (m²/(K² v))^{1/5}, the familiar 2.87 (m²/(R* E*² v))^{1/5}.
    """
    integral = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)
    return 2.0 * 1.25**0.4 * integral * (mass**2 / (k_hertz**2 * speed)) ** 0.2


def effective_radius(sphere_radius, obstacle_radius=np.inf, obstacle="plane"):
    """Hertz's effective radius R* (m) of a sphere of radius R on a fixed obstacle.

    A plane: R. A sphere of radius r: R r / (R + r). A cylinder of radius r whose axis lies
    in the contact plane: the contact is elliptical, with principal relative radii
    R_x = (1/R + 1/r)^{-1} and R_y = R, and R* = sqrt(R_x R_y), their geometric mean
    (Johnson 1985, §4.2, the equivalent-sphere approximation).
    """
    if obstacle == "plane":
        return sphere_radius
    across = 1.0 / (1.0 / sphere_radius + 1.0 / obstacle_radius)
    return across if obstacle == "sphere" else np.sqrt(across * sphere_radius)


def hertz_constants(radius, sphere_modulus, sphere_poisson, obstacle_modulus, obstacle_poisson):
    """K (N/m^{3/2}) of Hertz's force and the coefficient C (N/m^{3/2}) of Mindlin's
    tangential stiffness k_t = C sqrt(δ), for effective radius R* (:func:`effective_radius`).

    E* = ((1 - ν₁²)/E₁ + (1 - ν₂²)/E₂)^{-1}, G* = ((2 - ν₁)/G₁ + (2 - ν₂)/G₂)^{-1} with
    G = E / 2(1 + ν); K = (4/3) E* sqrt(R*), C = 8 G* sqrt(R*) (Mindlin 1949, as LIGGGHTS and
    EDEM use it).

    Returns
    -------
    (float, float)
        K and C.
    """
    modulus = 1.0 / ((1 - sphere_poisson**2) / sphere_modulus + (1 - obstacle_poisson**2) / obstacle_modulus)
    shear = [e / (2.0 * (1.0 + nu)) for e, nu in ((sphere_modulus, sphere_poisson),
                                                  (obstacle_modulus, obstacle_poisson))]
    shear_modulus = 1.0 / ((2 - sphere_poisson) / shear[0] + (2 - obstacle_poisson) / shear[1])
    root = np.sqrt(radius)
    return 4.0 / 3.0 * modulus * root, 8.0 * shear_modulus * root
