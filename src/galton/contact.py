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
