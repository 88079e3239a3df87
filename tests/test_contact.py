import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from galton.contact import (effective_radius, hertz_constants, hertz_viscoelastic, latching_spring, rolling_torque, spring_slider,
                            sticking_tangential_stiffness, viscoelastic_damping, viscoelastic_restitution)

K1, E = 1000.0, 0.6
K2 = K1 / E**2


def test_loading_follows_k1_and_tracks_the_maximum():
    force, max_overlap = latching_spring(1e-3, 0.0, K1, K2)
    assert force == pytest.approx(K1 * 1e-3) and max_overlap == 1e-3
    force, max_overlap = latching_spring(2e-3, 1e-3, K1, K2)
    assert force == pytest.approx(K1 * 2e-3) and max_overlap == 2e-3


def test_unloading_follows_k2_to_zero_at_delta0():
    d_max = 2e-3
    delta0 = d_max * (1 - K1 / K2)
    force, kept = latching_spring(1.5e-3, d_max, K1, K2)
    assert force == pytest.approx(K2 * (1.5e-3 - delta0)) and kept == d_max
    assert latching_spring(delta0, d_max, K1, K2)[0] == pytest.approx(0.0, abs=1e-12)


@given(st.floats(0.0, 1.0), st.floats(1e-6, 1e-2))
def test_never_attractive_and_never_above_the_loading_line(fraction, d_max):
    force, _ = latching_spring(fraction * d_max, d_max, K1, K2)
    assert 0.0 <= force <= K1 * fraction * d_max * (1 + 1e-12)


def test_reloading_climbs_the_k2_line_back_to_k1():
    d_max = 1e-3
    down, _ = latching_spring(0.8e-3, d_max, K1, K2)
    up, kept = latching_spring(0.9e-3, d_max, K1, K2)
    assert up - down == pytest.approx(K2 * 0.1e-3) and kept == d_max
    assert latching_spring(d_max, d_max, K1, K2)[0] == pytest.approx(K1 * d_max)


def test_separation_forgets_the_contact():
    assert latching_spring(-1e-6, 1e-3, K1, K2) == (0.0, 0.0)


def test_quasistatic_cycle_returns_e_squared_of_the_energy():
    d_max = 1e-3
    stored = 0.5 * K1 * d_max**2
    delta0 = d_max * (1 - K1 / K2)
    returned = 0.5 * K2 * (d_max - delta0) ** 2
    grid = np.linspace(delta0, d_max, 20001)
    numeric = np.trapezoid([latching_spring(d, d_max, K1, K2)[0] for d in grid], grid)
    assert numeric == pytest.approx(returned, rel=1e-6)
    assert returned / stored == pytest.approx(E**2)


def test_spring_slider_sticks_below_the_coulomb_limit():
    fx, fy, fz, sx, sy, sz = spring_slider(0.0, 0.0, 0.0, 0, 0, 1.0, 1e-3, 0.0, 0.0, 1e-3, 100.0, 0.5, 10.0)
    assert (sx, sy, sz) == pytest.approx((1e-6, 0.0, 0.0))
    assert (fx, fy, fz) == pytest.approx((-1e-4, 0.0, 0.0))


def test_spring_slider_slides_at_mu_fn():
    fx, fy, fz, sx, _, _ = spring_slider(0.0, 0.0, 0.0, 0, 0, 1.0, 10.0, 0.0, 0.0, 1e-3, 1e4, 0.3, 2.0)
    assert np.hypot(fx, fy) == pytest.approx(0.3 * 2.0) and fx < 0
    assert -1e4 * sx == pytest.approx(fx)


def test_spring_slider_ignores_normal_slip_and_keeps_tangent():
    fx, fy, fz, sx, sy, sz = spring_slider(0.0, 0.0, 1e-6, 0, 0, 1.0, 0.0, 0.0, 5.0, 1e-3, 100.0, 1.0, 10.0)
    # a spring left along the new normal is turned away from it, and normal velocity adds nothing
    assert fz == 0.0 and sz == 0.0


def test_spring_turned_with_the_normal_keeps_its_length():
    # The normal turned by 30° under a stored stretch (a curved pin): the spring is turned into
    # the new tangent plane whole, not shortened by the projection.
    tilt = np.deg2rad(30.0)
    stretch = 1e-6 * np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    fx, fy, fz, sx, sy, sz = spring_slider(*stretch, 0, 0, 1.0, 0.0, 0.0, 0.0, 1e-3, 100.0, 1.0, 10.0)
    assert (sx, sy, sz) == pytest.approx((1e-6, 0.0, 0.0), rel=1e-12, abs=1e-18)
    assert (fx, fy, fz) == pytest.approx((-1e-4, 0.0, 0.0), rel=1e-12, abs=1e-16)


def test_zero_friction_gives_zero_force():
    assert spring_slider(1e-6, 0, 0, 0, 0, 1.0, 1.0, 0, 0, 1e-3, 100.0, 0.0, 10.0)[:3] == (0.0, 0.0, 0.0)


def test_viscous_rolling_torque_opposes_rolling_in_proportion_and_cannot_reverse_it():
    radius, normal_force, inertia, dt = 1e-3, 1.0, 1e-9, 1e-6
    tx, ty, tz = rolling_torque(0.0, 10.0, 3.0, 0, 0, 1.0, 0.05, radius, normal_force, inertia, dt)
    assert tx == 0.0 and tz == 0.0  # spin about the normal is not rolling
    assert ty == pytest.approx(-0.05 * radius**2 * normal_force * 10.0)  # η R² N ω
    slow = rolling_torque(0.0, 1.0, 0.0, 0, 0, 1.0, 0.05, radius, normal_force, inertia, dt)[1]
    assert slow == pytest.approx(ty / 10.0)  # vanishes with the rolling speed: no static hold
    huge = rolling_torque(0.0, 10.0, 0.0, 0, 0, 1.0, 1e9, radius, normal_force, inertia, dt)[1]
    assert abs(huge) * dt / inertia == pytest.approx(10.0)  # stops the rolling in one step, no more
    assert rolling_torque(0.0, 10.0, 0.0, 0, 0, 1.0, 0.0, radius, normal_force, inertia, dt) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("restitution", [0.3, 0.6, 0.9, 1.0])
@pytest.mark.parametrize("beta0", [-0.9, -0.3, 0.0, 0.4, 0.8])
def test_tangential_stiffness_gives_beta0_over_the_contact_time(restitution, beta0):
    mass, k1 = 1.3e-4, 5e5
    k_t = sticking_tangential_stiffness(mass, k1, restitution, beta0)
    contact_time = 0.5 * np.pi * np.sqrt(mass / k1) * (1 + restitution)
    # u(t) = u0 cos(ω_t t) with the tangential mass 2m/7 of a solid sphere
    assert -np.cos(np.sqrt(k_t / (2 * mass / 7)) * contact_time) == pytest.approx(beta0, abs=1e-12)
    assert sticking_tangential_stiffness(mass, k1, restitution, -1.0) == 0.0


def test_hertz_force_is_elastic_without_damping_and_never_attractive():
    assert hertz_viscoelastic(1e-6, 0.3, 5e9, 0.0) == pytest.approx(5e9 * 1e-9, rel=1e-12)
    assert hertz_viscoelastic(1e-6, 0.3, 5e9, 1e-7) > 5e9 * 1e-9  # damping resists loading
    assert hertz_viscoelastic(1e-6, -1.0, 5e9, 1e-5) == 0.0  # a fast recovery pulls nothing
    assert hertz_viscoelastic(-1e-9, 1.0, 5e9, 1e-7) == 0.0


def test_viscoelastic_restitution_against_its_small_damping_limit_and_an_independent_solver():
    from scipy.integrate import solve_ivp
    from scipy.special import beta as beta_function

    # First order in b: 1 - e = W, the energy the dashpot takes along the elastic path,
    # 3 (5/4)^{3/5} (2/5) B(3/5, 3/2) b = 1.7302 b (Schwager & Poeschel 1998's 1.15344 x 3/2).
    slope = 3 * 1.25**0.6 * 0.4 * beta_function(0.6, 1.5)
    assert slope == pytest.approx(1.5 * 1.15344, rel=1e-4)
    assert (1 - viscoelastic_restitution(1e-4)) / 1e-4 == pytest.approx(slope, rel=1e-3)
    for b in (0.02, 0.1, 0.5):
        def force(_, y):
            return [y[1], -np.sqrt(max(y[0], 0.0)) * (y[0] + 1.5 * b * y[1])]

        def ends(_, y):
            return y[0] + 1.5 * b * y[1] if y[1] < 0 else 1.0
        ends.terminal, ends.direction = True, -1
        solution = solve_ivp(force, (0, 20), [0.0, 1.0], events=ends, rtol=1e-11, atol=1e-13)
        assert viscoelastic_restitution(b) == pytest.approx(-solution.y_events[0][0][1], abs=1e-6)


def test_viscoelastic_damping_inverts_the_restitution():
    mass, k_hertz = 1.3e-4, 5.6e9
    damping = viscoelastic_damping(mass, k_hertz, 0.9, 1.0)
    for speed in (0.01, 1.0):
        b = damping * (k_hertz / mass) ** 0.4 * speed**0.2
        assert (viscoelastic_restitution(b) > 0.95) if speed < 1 else viscoelastic_restitution(b) == \
            pytest.approx(0.9, abs=1e-5)
    assert viscoelastic_damping(mass, k_hertz, 1.0, 1.0) == 0.0


def test_hertz_constants_of_a_sphere_on_a_plane_a_crossed_cylinder_and_a_sphere():
    radius, modulus, poisson = 1.5e-3, 200e9, 0.3
    assert effective_radius(radius) == radius
    k_plane, c_plane = hertz_constants(radius, modulus, poisson, modulus, poisson)
    effective_modulus = modulus / (2 * (1 - poisson**2))
    assert k_plane == pytest.approx(4 / 3 * effective_modulus * np.sqrt(radius), rel=1e-12)
    # Mindlin: k_t / k_n = C sqrt(δ) / (dF/dδ) = 2 (1 - ν) / (2 - ν) for like materials
    assert c_plane / (1.5 * k_plane) == pytest.approx(2 * (1 - poisson) / (2 - poisson), rel=1e-12)
    relative = 1 / (1 / radius + 1 / 0.8e-3)
    assert effective_radius(radius, 0.8e-3, "sphere") == pytest.approx(relative, rel=1e-12)
    assert effective_radius(radius, 0.8e-3, "cylinder") == pytest.approx(np.sqrt(relative * radius), rel=1e-12)
