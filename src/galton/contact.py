"""Contact force laws as scalar functions: one definition, used by every kernel.

Sign conventions: ``overlap`` δ > 0 when the bodies interpenetrate (m); the unit normal
points from the obstacle into the sphere; forces are on the sphere (N).
"""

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
        length = np.sqrt(sx * sx + sy * sy + sz * sz)
        sx -= along * nx
        sy -= along * ny
        sz -= along * nz
        projected = np.sqrt(sx * sx + sy * sy + sz * sz)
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
    magnitude = np.sqrt(fx * fx + fy * fy + fz * fz)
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


@njit(cache=True, inline="always")
def rolling_torque(wx, wy, wz, nx, ny, nz, mu_roll, radius, normal_force, inertia, dt):
    """Constant-torque rolling resistance: ``μ_r R F_n`` against the rolling part of ω.

    The torque is capped so that one step cannot reverse the rolling (no chatter).

    Returns
    -------
    (float, float, float)
        Torque on the sphere (N m).
    """
    wn = wx * nx + wy * ny + wz * nz
    rx, ry, rz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    rolling = np.sqrt(rx * rx + ry * ry + rz * rz)
    if mu_roll <= 0.0 or rolling == 0.0:
        return 0.0, 0.0, 0.0
    torque = min(mu_roll * radius * normal_force, inertia * rolling / dt)
    return -torque * rx / rolling, -torque * ry / rolling, -torque * rz / rolling
