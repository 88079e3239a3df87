"""DEM physics, tested in layers: single collisions, conservation, analytic limits,
dt convergence, symmetry, and reproducibility across threads and batches."""

import dataclasses

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial import cKDTree

import galton
from galton.dem.params import SURFACES
from conftest import interrupt_the_first_batch
from galton.dem.runner import RunInterrupted, initial_states, run_dem, simulate

SPEEDS = [0.05, 0.3, 1.0, 3.0]
INTEGRATORS = ["fixed", "hybrid"]


def _dem(preset="njit-90", dem=None, **surface):
    """DEM parameters of a preset with ``surface`` keys (e.g. ``friction=0``) set on every
    surface and ``dem`` overrides ({"dem.key": value}) applied."""
    overrides = {f"{name}.{key}": value for name in SURFACES for key, value in surface.items()}
    return galton.load_config(preset, {**overrides, **(dem or {})}).dem


@pytest.fixture(scope="module")
def frictionless():
    return _dem(friction=0.0)


def _head_on(board, params, speed, target, integrator="fixed"):
    """A sphere flying at ``speed`` into the row-0 centre pin (``"pin"``) or the back plate."""
    state = np.zeros(9)
    if target == "pin":
        state[:3] = board.centre_x - board.contact_distance - 1e-4, 0.0, 0.5 * board.plate_gap
        state[3] = speed
        gap = 1e-4
    elif target == "plate":  # a lattice hole, far from every pin: between two row-0 pins and one of row 1
        state[:3] = board.centre_x + 0.5 * board.pin_pitch, -board.row_spacing / 3, 0.5 * board.plate_gap
        state[5] = -speed
        gap = 0.5 * board.plate_gap - 0.5 * board.particle_diameter
    elif target == "wall":  # the left wall, level with row 0, whose first pin is far from the wall
        gap = 1e-4
        state[:3] = 0.5 * board.particle_diameter + gap, 0.0, 0.5 * board.plate_gap
        state[3] = -speed
    else:  # the right wall, the same way
        gap = 1e-4
        state[:3] = board.width - 0.5 * board.particle_diameter - gap, 0.0, 0.5 * board.plate_gap
        state[3] = speed
    # long enough to touch, bounce and leave; too short to reach anything else
    limit = gap / speed + 2 * params.collision_time
    run = simulate(board, params, state, gravity=np.zeros(3), time_limit=limit, histories=False,
                   integrator=integrator)
    assert run["pin_contacts"][0] == (target == "pin")  # it met what it was aimed at, and nothing else
    assert run["wall_contacts"][0] == (target in ("wall", "right-wall"))  # each wall's collisions are counted
    final = run["final_state"][0]
    return {"pin": -final[3], "plate": final[5], "wall": final[3], "right-wall": -final[3]}[target] / speed


#: Three surfaces, three restitutions: each impact must show its own surface's e.
MIXED = {"pins.restitution": 0.9, "back_plate.restitution": 0.7, "walls.restitution": 0.5}


@pytest.mark.parametrize("target, surface", [("pin", "pins"), ("plate", "back_plate"), ("wall", "walls"),
                                             ("right-wall", "walls")])
@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_single_impact_restitution_is_that_surfaces_sqrt_k1_over_k2(reference, speed, target, surface, integrator):
    params = _dem(friction=0.0, dem=MIXED)
    expected = np.sqrt(params.stiffness / params.surface_table()[SURFACES.index(surface), 0])
    assert expected == pytest.approx(MIXED[f"{surface}.restitution"])
    assert _head_on(reference.board, params, speed, target, integrator) == pytest.approx(expected, rel=0.01)


def test_restitution_is_independent_of_stiffness(reference):
    soft = _dem(friction=0.0, dem={"dem.stiffness": "2e4 N/m", "pins.restitution": 0.8})
    assert _head_on(reference.board, soft, 0.5, "pin") == pytest.approx(0.8, rel=0.01)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_plate_material_leaves_pin_impacts_unchanged(reference, integrator):
    board, params = reference.board, reference.dem
    other = _dem(dem={"back_plate.restitution": 0.5, "back_plate.friction": 0.1,
                      "back_plate.tangential_restitution": -0.5, "back_plate.rolling_viscosity": "2 s/m"})
    same = (_oblique(board, params, "pin", 0.5, integrator=integrator),
            _oblique(board, other, "pin", 0.5, integrator=integrator))
    assert same[0] == same[1]  # bit for bit
    assert _oblique(board, params, "plate", 0.5, integrator=integrator) != \
        _oblique(board, other, "plate", 0.5, integrator=integrator)


def _oblique(board, params, target, psi, normal_speed=0.1, integrator=None):
    """Tangential restitution β = -u'/u of the contact point and normal restitution of one
    impact on ``target`` at ψ = u/v_n (no spin before), with gravity off."""
    radius = 0.5 * board.particle_diameter
    gap = 1e-6  # short flights: even at large ψ it slips less than 0.1 mm, far from anything else
    state = np.zeros(9)
    if target == "pin":  # head-on into the row-0 centre pin, slipping along the pin's axis z
        state[:3] = board.centre_x - board.contact_distance - gap, 0.0, 0.5 * board.plate_gap
        state[3], state[5] = normal_speed, psi * normal_speed
    elif target == "plate":  # onto the back plate in a lattice hole, slipping along x
        state[:3] = board.centre_x + 0.5 * board.pin_pitch, -board.row_spacing / 3, radius + gap
        state[5], state[3] = -normal_speed, psi * normal_speed
    else:  # into the left wall level with row 0, slipping along y
        state[:3] = radius + gap, 0.0, 0.5 * board.plate_gap
        state[3], state[4] = -normal_speed, psi * normal_speed
    contact_time = 0.5 * (1 + params.surfaces[{"pin": "pins", "plate": "back_plate", "wall": "walls"}[target]]
                          .restitution) * params.collision_time
    run = simulate(board, params, state, gravity=np.zeros(3), time_limit=gap / normal_speed + 1.1 * contact_time,
                   histories=False, integrator=integrator)
    assert run["pin_contacts"][0] == (target == "pin")
    v, w = run["final_state"][0, 3:6], run["final_state"][0, 6:9]
    normal = {"pin": np.array([-1.0, 0, 0]), "plate": np.array([0, 0, 1.0]), "wall": np.array([1.0, 0, 0])}[target]
    tangent = {"pin": 2, "plate": 0, "wall": 1}[target]
    contact_velocity = v + np.cross(w, -radius * normal)  # of the sphere's point at -R n
    return -contact_velocity[tangent] / (psi * normal_speed), v @ normal / normal_speed


def _walton(material, psi):
    """Walton's oblique-impact model: β = β₀ while sticking, else the Coulomb sliding line
    β = -1 + μ (1 + e)(1 + 1/κ)/ψ with κ = 2/5 for a solid sphere."""
    return min(material.tangential_restitution, -1 + 3.5 * material.friction * (1 + material.restitution) / psi)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("target, surface", [("pin", "pins"), ("plate", "back_plate"), ("wall", "walls")])
def test_oblique_impacts_follow_the_three_regimes(reference, target, surface, integrator):
    params = reference.dem
    material = params.surfaces[surface]
    # Sliding throughout starts where the spring meets the Coulomb limit at once, μ K1 / k_t < ψ.
    sliding = params.stiffness * material.friction / params.tangential_stiffness(surface)
    # Sticking (ψ → 0, here ψ far below that threshold, as the sticking regime needs): β → β₀,
    # to first order in dt; the latching spring's e is untouched.
    sticking = sliding / 160
    fine = _dem(dem={"dem.steps_per_collision": 160})
    beta, e = _oblique(reference.board, fine, target, sticking, integrator=integrator)
    assert beta == pytest.approx(material.tangential_restitution, abs=0.01)
    assert e == pytest.approx(material.restitution, rel=2e-3)
    coarse = _oblique(reference.board, params, target, sticking, integrator=integrator)[0]
    coarse_error = coarse - material.tangential_restitution
    assert abs(beta - material.tangential_restitution) < abs(coarse_error) / 4  # converging in dt
    # Sliding throughout (and the slip never stops, β < 0): exactly the Coulomb line.
    for psi in (1.2 * sliding, 2 * sliding, 3 * sliding):
        assert _walton(material, psi) < 0
        beta = _oblique(reference.board, params, target, psi, integrator=integrator)[0]
        assert beta == pytest.approx(_walton(material, psi), abs=2e-3)
    # In between, partial slip: β falls from β₀ towards the sliding line as ψ grows, never above either.
    psis = np.linspace(0.05, sliding, 12)
    betas = np.array([_oblique(reference.board, fine, target, psi, integrator=integrator)[0] for psi in psis])
    assert np.all(np.diff(betas) < 1e-3)
    assert np.all(betas <= np.array([_walton(material, psi) for psi in psis]) + 0.01)
    assert betas[-1] < material.tangential_restitution - 0.1  # slip matters there


def _free_samples(board, history):
    """Samples at which the sphere touches nothing (contact springs hold no energy)."""
    radius = 0.5 * board.particle_diameter
    distance, _ = cKDTree(board.pin_positions()[:, 1:]).query(history[:, :2])
    return ((distance > board.contact_distance) & (history[:, 2] > radius) & (history[:, 2] < board.plate_gap - radius)
            & (history[:, 0] > radius) & (history[:, 0] < board.width - radius))


def _energy(params, board, history):
    """Kinetic + potential energy of each sample (J)."""
    inertia = 0.4 * params.mass * (0.5 * board.particle_diameter) ** 2
    return (0.5 * params.mass * (history[:, 3:6] ** 2).sum(1) + 0.5 * inertia * (history[:, 6:9] ** 2).sum(1)
            - params.mass * history[:, :3] @ board.gravity())


def _energy_drift(board, release, steps_per_collision, integrator="fixed"):
    """Largest spread of kinetic + potential energy, over contact-free samples of 4 bouncy
    3 s runs at e = 1, μ = 0, in units of m g∥ H."""
    params = _dem(restitution=1.0, friction=0.0, dem={"dem.steps_per_collision": steps_per_collision})
    run = simulate(board, params, initial_states(board, release, 0, 0, 4), time_limit=3.0, integrator=integrator)
    drifts = []
    for i in range(4):
        history = run["history"][i, : run["samples"][i]].astype(float)
        energy = _energy(params, board, history)
        free = _free_samples(board, history)
        assert run["pin_contacts"][i] > 100 and free.sum() > 2000  # a long, bouncy run
        drifts.append(np.ptp(energy[free]))
    return max(drifts) / (params.mass * board.in_plane_gravity() * board.height)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_elastic_frictionless_run_conserves_energy(reference, integrator):
    # Each contact starts between two steps: a first-order impulse error of random sign,
    # so the energy wanders a little and converges as dt shrinks.
    coarse = _energy_drift(reference.board, reference.release, 20, integrator)
    fine = _energy_drift(reference.board, reference.release, 160, integrator)
    assert coarse < 2e-2
    assert fine < coarse / 4


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_free_flight_conserves_energy_to_rounding(reference, integrator):
    # Thrown up above the board at 1 m/s: 0.2 s of flight before the first pin. The flight is
    # a parabola for both integrators (Verlet is exact under a constant force; the hybrid
    # jumps along it), so the energy holds to the float32 rounding of the samples.
    board = reference.board
    params = _dem(restitution=1.0, friction=0.0)
    start = initial_states(board, reference.release, 0, 0, 1)
    start[0, 4] = 1.0
    run = simulate(board, params, start, time_limit=0.15, integrator=integrator)
    assert run["pin_contacts"][0] == 0 and run["samples"][0] == 151
    energy = _energy(params, board, run["history"][0].astype(float))
    assert np.ptp(energy) < 1e-6 * params.mass * board.in_plane_gravity() * board.height
    final = run["final_state"][0]
    t = run["steps"][0] * params.time_step
    assert final[1] == pytest.approx(start[0, 1] + t - 0.5 * board.in_plane_gravity() * t**2, abs=1e-12)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_free_fall_matches_the_analytic_parabola(reference, integrator):
    board, params = reference.board, reference.dem
    release = dataclasses.replace(reference.release, height=0.02)
    start = initial_states(board, release, 0, 0, 1)
    run = simulate(board, params, start, time_limit=0.05, integrator=integrator)
    history = run["history"][0].astype(float)
    t = np.arange(len(history)) * params.sample_interval
    g = board.in_plane_gravity()
    airborne = t < np.sqrt(2 * release.height / g) - params.sample_interval
    assert airborne.sum() > 40
    assert np.allclose(history[airborne, 1], start[0, 1] - 0.5 * g * t[airborne] ** 2, rtol=0, atol=1e-7)
    assert np.allclose(history[airborne, 4], -g * t[airborne], rtol=1e-6, atol=1e-6)
    assert np.all(history[airborne, 0] == np.float32(start[0, 0]))


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_tilted_board_presses_on_the_back_plate(integrator):
    config = galton.load_config("njit-70")
    release = dataclasses.replace(config.release, height=0.005, z="back-plate", spin=0.0)
    start = initial_states(config.board, release, 0, 0, 1)
    history = simulate(config.board, config.dem, start, time_limit=0.02,
                       integrator=integrator)["history"][0].astype(float)
    # before the first pin, the plate carries m g cos θ: overlap oscillates about its static value
    static = config.dem.mass * 9.80665 * np.cos(np.radians(70)) / config.dem.stiffness
    overlap = 0.5 * config.board.particle_diameter - history[:, 2]
    assert np.all(overlap >= -1e-12) and np.all(overlap <= 2.5 * static)
    # Rolling without slip would need μ ≥ (2/7) tan θ = 0.78 > 0.3: the ball slides and spins up,
    # a = g (sin θ - μ cos θ) and dω/dt = 5 μ g cos θ / (2 R).
    g, theta, mu = 9.80665, np.radians(70), config.dem.back_plate.friction
    radius = 0.5 * config.board.particle_diameter
    t = np.arange(len(history)) * config.dem.sample_interval
    assert np.allclose(history[:, 4], -g * (np.sin(theta) - mu * np.cos(theta)) * t, rtol=1e-3, atol=1e-5)
    spin = 5 * mu * g * np.cos(theta) / (2 * radius) * t
    assert np.allclose(np.abs(history[:, 6]), spin, rtol=1e-2, atol=0.05)  # F_n oscillates on the plate spring


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("rolling_viscosity", [0.0, 5.0])
def test_ball_rolls_down_the_back_plate_at_five_sevenths_g(rolling_viscosity, integrator):
    # With μ = 2 > (2/7) tan θ + (5/7) η v the ball rolls without slipping. The viscous rolling torque
    # η R² N ω gives dv/dt = (5/7) g (sin θ - η v cos θ): v = v∞ (1 - exp(-t/τ)) with
    # v∞ = tan θ / η and τ = 7 / (5 g η cos θ); η = 0 is uniform acceleration (5/7) g sin θ.
    config = galton.load_config("njit-70", {"back_plate.friction": 2.0,
                                            "back_plate.rolling_viscosity": f"{rolling_viscosity} s/m"})
    release = dataclasses.replace(config.release, height=0.01, z="back-plate", spin=0.0)  # at rest on the plate
    start = initial_states(config.board, release, 0, 0, 1)
    history = simulate(config.board, config.dem, start, time_limit=0.05, integrator=integrator)["history"][0]
    history = history.astype(float)
    t = np.arange(len(history)) * config.dem.sample_interval
    g, theta = 9.80665, np.radians(70)
    if rolling_viscosity == 0.0:
        expected = 5 / 7 * g * np.sin(theta) * t
    else:
        tau = 7 / (5 * g * rolling_viscosity * np.cos(theta))
        expected = np.tan(theta) / rolling_viscosity * (1 - np.exp(-t / tau))
    assert np.abs(-history[:, 4] - expected).max() < 2e-3 * expected.max()
    radius = 0.5 * config.board.particle_diameter
    assert np.abs(history[5:, 4] + radius * history[5:, 6]).max() < 1e-3  # contact point at rest


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_ball_released_just_off_a_pin_top_rolls_off(reference, integrator):
    # Viscous rolling resistance vanishes at rest: a ball 10 µm off the top of a pin, held by
    # friction so that it rolls, cannot stay there (a constant torque μ_r R N would hold it
    # for tilts below arctan μ_r).
    config = galton.load_config("njit-90", {"pins.rolling_viscosity": "5 s/m", "pins.friction": 1.0,
                                            "release.height": "0 mm"})
    start = initial_states(config.board, config.release, 0, 0, 1)
    start[0, 0] = config.board.centre_x + 1e-5
    run = simulate(config.board, config.dem, start, time_limit=0.5, integrator=integrator)
    history = run["history"][0, : run["samples"][0]].astype(float)
    assert np.abs(history[:, 0] - config.board.centre_x).max() > config.board.contact_distance
    assert run["pin_contacts"][0] >= 2


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_zero_friction_leaves_rotation_untouched(reference, frictionless, integrator):
    start = initial_states(reference.board, reference.release, 0, 0, 2)
    start[0, 6:9] = 0.0  # a ball without spin gets none
    start[1, 6:9] = 3.0, -5.0, 7.0  # a spinning ball keeps its spin
    run = simulate(reference.board, frictionless, start, time_limit=1.0, integrator=integrator)
    assert run["pin_contacts"].min() > 10
    history = run["history"]
    assert np.all(history[0, :, 6:9] == 0.0)
    assert np.all(history[1, :, 6:9] == np.float32([3.0, -5.0, 7.0]))


def test_friction_spins_the_ball(reference):
    run = simulate(reference.board, reference.dem, initial_states(reference.board, reference.release, 0, 0, 1),
                   time_limit=0.5)
    assert np.abs(run["history"][0, :, 8]).max() > 1.0


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("preset", ["njit-90", "njit-70"])
def test_mirrored_release_gives_mirrored_trajectory(preset, integrator):
    config = galton.load_config(preset, {"dem.integrator": integrator})
    board = config.board
    start = initial_states(board, config.release, 5, 0, 1)
    mirrored = start.copy()
    mirrored[:, 0] = 2 * board.centre_x - start[:, 0]
    mirrored[:, 7:9] *= -1  # the release spin mirrored too (a pseudovector: ωy, ωz flip)
    one = simulate(board, config.dem, start, time_limit=1.0)["history"][0].astype(float)
    two = simulate(board, config.dem, mirrored, time_limit=1.0)["history"][0].astype(float)
    # reflection x -> -x: vx flips; ω is a pseudovector, so ωy and ωz flip
    two = two * np.array([-1, 1, 1, -1, 1, 1, 1, -1, -1.0])
    two[:, 0] += 2 * board.centre_x
    assert np.abs(one[:, :3] - two[:, :3]).max() < 1e-6
    assert np.abs(one[:, 3:6] - two[:, 3:6]).max() < 1e-4
    assert np.abs(one[:, 0] - board.centre_x).max() > 1e-3  # it did leave the centre line


def _ensemble_stats(config, drops, steps_per_collision, integrator="fixed"):
    """(value, standard error) pairs: mean residence time, exit σ, mean pin contacts."""
    params = galton.load_config(config.settings, {"dem.steps_per_collision": steps_per_collision}).dem
    start = initial_states(config.board, config.release, 1, 0, drops)
    run = simulate(config.board, params, start, histories=False, integrator=integrator)
    assert run["exited"].all()
    residence = run["steps"] * params.time_step
    exit_x = run["final_state"][:, 0] - start[:, 0]
    pins = run["pin_contacts"]
    return (residence.mean(), residence.std(ddof=1) / np.sqrt(drops),
            exit_x.std(ddof=1), exit_x.std(ddof=1) / np.sqrt(2 * (drops - 1)),
            pins.mean(), pins.std(ddof=1) / np.sqrt(drops))


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_halving_dt_changes_ensemble_by_less_than_its_errors(integrator):
    config = galton.load_config("njit-90", {"board.rows": 30, "board.width": "20 cm"})
    coarse = _ensemble_stats(config, 600, 20, integrator)
    fine = _ensemble_stats(config, 600, 40, integrator)
    for value in (0, 2):  # mean residence time, exit σ (2.5 combined errors: 1 % by chance each)
        combined = np.hypot(coarse[value + 1], fine[value + 1])
        assert abs(coarse[value] - fine[value]) < 2.5 * combined


@pytest.mark.parametrize("preset, integrator", [("njit-90", "hybrid"), ("njit-70", "hybrid"),
                                                ("njit-70", "hybrid-sliding"),
                                                ("njit-90-reference", "hybrid-sliding")])  # rolls on a pin alone
def test_hybrid_and_fixed_ensembles_agree_on_a_small_board(preset, integrator):
    # The chaotic flight turns rounding into different drops, so the two agree as ensembles:
    # within 3 combined standard errors (a 0.3 % chance per quantity of a false alarm).
    config = galton.load_config(preset, {"board.rows": 30, "board.width": "20 cm"})
    fixed = _ensemble_stats(config, 300, 20, "fixed")
    hybrid = _ensemble_stats(config, 300, 20, integrator)
    for value in (0, 2, 4):  # mean residence time, exit σ, pin contacts per drop
        assert abs(fixed[value] - hybrid[value]) < 3 * np.hypot(fixed[value + 1], hybrid[value + 1])


@pytest.mark.parametrize("preset, duration", [("njit-90", 0.1), ("njit-70", 0.05)])
def test_hybrid_follows_the_fixed_step_trajectory_until_rounding_grows(preset, duration):
    # The same steps through each contact, the flights in between jumped: until the chaos
    # amplifies the rounding (after ~0.15 s at 90°, ~0.05 s at 70° where the ball also
    # rattles between the plates), the two trajectories are the same to 0.1 µm.
    config = galton.load_config(preset)
    start = initial_states(config.board, config.release, 2, 0, 3)
    fixed = simulate(config.board, config.dem, start, time_limit=duration, integrator="fixed")
    hybrid = simulate(config.board, config.dem, start, time_limit=duration, integrator="hybrid")
    assert fixed["pin_contacts"].min() >= 2  # and many plate impacts at 70°
    np.testing.assert_array_equal(fixed["pin_contacts"], hybrid["pin_contacts"])
    np.testing.assert_array_equal(fixed["steps"], hybrid["steps"])
    apart = np.abs(fixed["history"][..., :3] - hybrid["history"][..., :3]).max()
    assert apart < 1e-7
    # a sample taken inside a contact turns a position difference dx into a velocity one of up
    # to ω dx, ω = sqrt(K1 / m) = π / t_c the contact's own frequency (70°: the ball sits on the plate)
    omega = np.pi / config.dem.collision_time
    assert np.abs(fixed["history"][..., 3:6] - hybrid["history"][..., 3:6]).max() < max(1e-4, omega * apart)


def _on_the_back_plate(params, board, velocity=(0.0, 0.0), spin=(0.0, 0.0, 0.0), overlap=1.0):
    """A sphere on the back plate 8 cm above the first row (no pin within reach for 40 ms),
    pressed in to ``overlap`` times the overlap that bears its weight on the loading spring
    (above 1 it oscillates along the normal), moving in the plane and spinning."""
    radius = 0.5 * board.particle_diameter
    weight = -params.mass * board.gravity()[2]
    state = np.zeros((1, 9))
    state[0, :3] = board.centre_x + 0.3 * board.pin_pitch, 0.08, radius - overlap * weight / params.stiffness
    state[0, 3:5] = velocity
    state[0, 6:] = spin
    return state


def _slid_and_stepped(params, board, start, duration=0.04):
    runs = [simulate(board, params, start, time_limit=duration, integrator=integrator)
            for integrator in ("hybrid-sliding", "hybrid")]
    for run in runs:
        assert run["pin_contacts"][0] == 0 and run["wall_contacts"][0] == 0 and not run["exited"][0]
    assert runs[0]["steps"][0] == runs[1]["steps"][0]
    return runs


@pytest.mark.parametrize("preset", ["njit-70", "njit-70-reference"])
@pytest.mark.parametrize("normal, landing, duration", [("oscillating", 0.0, 0.04), ("hopping", 1e-3, 0.04),
                                                       ("hopping", 1e-2, 0.08)])
def test_a_slide_on_the_back_plate_in_substeps_follows_the_stepped_slide(preset, normal, landing, duration):
    # Thrown sideways and spinning, so that the slip turns under friction and gravity, and
    # oscillating along the normal, or landing to hop along the plate in bounces that die
    # out: at 1 mm/s collapsed at once, at 1 cm/s stepped until they are low enough
    # (COLLAPSE_SHIFT), then collapsed; the stepped ball's hops last about 60 ms at e = 0.9,
    # so that one is compared at 80 ms, once they have died out too. 40 ms (80 ms) of
    # Coulomb sliding in substeps (mean normal force, friction along the slip at each
    # substep's middle) against 16 080 (32 160) steps of the contact.
    config = galton.load_config(preset)
    start = _on_the_back_plate(config.dem, config.board, (0.2, 0.05), (30.0, -40.0, 10.0), overlap=1.5)
    if normal == "hopping":
        start[0, 2], start[0, 5] = 0.5 * config.board.particle_diameter + 1e-9, -landing
    slid, stepped = _slid_and_stepped(config.dem, config.board, start, duration)
    travel = np.hypot(*(stepped["final_state"][0, :2] - start[0, :2]))
    assert travel > 0.008
    assert np.abs(slid["final_state"][0, :2] - stepped["final_state"][0, :2]).max() < 1e-7 * duration / 0.04
    assert np.abs(slid["final_state"][0, 3:5] - stepped["final_state"][0, 3:5]).max() < 2e-5  # of 0.3 m/s
    assert np.abs(slid["final_state"][0, 6:9] - stepped["final_state"][0, 6:9]).max() < 3e-2  # of 50 rad/s
    # substeps hold the normal oscillation's phase: v_z repeats between samples, unlike the steps
    # (from 1 cm/s, at e = 0.9, the first 42 ms are hops, stepped)
    held = lambda run: (np.diff(run["history"][0, :, 5]) == 0).mean()
    assert held(slid) > (0.8 if landing < 5e-3 else 0.45) and held(stepped) < 0.1
    if normal == "hopping":  # collapsed: at rest on the loading spring
        weight = -config.dem.mass * config.board.gravity()[2]
        assert slid["final_state"][0, 2] == 0.5 * config.board.particle_diameter - weight / config.dem.stiffness
        assert slid["final_state"][0, 5] == 0.0


def _perched(params, board, angle):
    """A sphere at rest on the back plate against the first row's centre pin, ``angle`` (rad)
    off its top, pressed into the plate by its weight on the loading spring."""
    state = np.zeros((1, 9))
    state[0, 0] = board.centre_x + board.contact_distance * np.sin(angle)
    state[0, 1] = board.contact_distance * np.cos(angle)
    state[0, 2] = 0.5 * board.particle_diameter + params.mass * board.gravity()[2] / params.stiffness
    return state


@pytest.mark.parametrize("preset", ["njit-70", "njit-70-reference"])
def test_a_ball_rolls_off_a_pin_on_the_plate_as_a_rigid_sphere_on_two_contacts(preset):
    # Let go near the top of a pin, on the tilted plate: it rolls off without slipping on
    # either contact, so ω = (-v_y, v_x, v_t) / R and its kinetic energy is (m + 2 I / R²) v² / 2:
    # ρ θ'' = g sin θ / (1 + 2 I / (m R²)) = g sin θ / 1.8 (θ from the top, in the plate's plane),
    # until the friction it needs passes Coulomb's limit (plate μ = 0.092: at θ ≈ 8°; 0.3: ≈ 30°).
    # Stepped through (16 000 steps to 40 ms), and integrated in substeps while its grip is sure
    # (ROLL_GRIP), then stepped; the two agree through the slip that follows and beyond.
    config = galton.load_config(preset, {"dem.sample_interval": "0.1 ms"})
    board, params = config.board, config.dem
    start = _perched(params, board, 0.05)
    runs = [simulate(board, params, start, time_limit=0.08, integrator=integrator)
            for integrator in ("hybrid-sliding", "hybrid")]
    for run in runs:  # (the stepped ball chatters on the pin: its contact may begin again)
        assert run["pin_contacts"][0] >= 1 and run["wall_contacts"][0] == 0 and not run["exited"][0]
    rolled, stepped = (run["history"][0].astype(float) for run in runs)
    angle = lambda history: np.arctan2(history[:, 0] - board.centre_x, history[:, 1])
    gravity = np.hypot(*board.gravity()[:2])
    rho = board.contact_distance
    times = np.arange(len(stepped)) * params.sample_interval
    rigid = solve_ivp(lambda t, y: (y[1], gravity * np.sin(y[0]) / (1.8 * rho)), (0.0, times[400]), (0.05, 0.0),
                      t_eval=times[:401], rtol=1e-10, atol=1e-13).y[0]
    # 40 ms: 2.9° -> 9.2° (at 1.4 m, one contact turning the ball: 12.5°); off by up to 1.8e-5
    # rad stepped, 7.5e-5 in substeps (a roll begins at one phase of the springs' ringing)
    for history in (rolled, stepped):
        assert np.abs(angle(history)[:401] - rigid).max() < 2e-4
    assert np.hypot(*(rolled[:, :2] - stepped[:, :2]).T).max() < 3e-6  # to 80 ms, past 50°: 1.1 µm
    # of 0.15 m/s; the springs' ringing, up to 0.2 mm/s, is held in substeps and runs on in steps
    assert np.abs(rolled[:, 3:5] - stepped[:, 3:5]).max() < 5e-4
    # substeps hold the plate's normal oscillation: v_z repeats between samples, unlike the steps
    held = lambda history: (np.diff(history[:, 5]) == 0).mean()
    assert held(rolled) > 0.05 and held(stepped) < 0.01


@pytest.mark.parametrize("preset", ["njit-90", "njit-90-reference"])
def test_a_ball_rolls_off_a_pin_alone_as_a_rigid_sphere_on_one_contact(preset):
    # On the vertical board, let go near the top of a pin between the plates, rolling along
    # the pin's axis at v_z = 3 mm/s (ω_t = -v_z / R) and spinning about the pin-to-centre
    # line at ω_n = 20 rad/s: it rolls off without slipping, ρ θ'' = g sin θ / (1 + I / (m R²))
    # = g sin θ / 1.4, and the spin trades with the axial motion, v_z' = -I / (I + m R²) R θ' ω_n,
    # ω_n' = θ' v_z / R (θ clockwise from the top, as this ball rolls: n = (sin θ, cos θ)); until the friction it needs passes Coulomb's limit (μ = 0.092:
    # at θ ≈ 13°; 0.3: ≈ 31°). Stepped, and integrated in substeps while its grip is sure, then
    # stepped; the two agree through the slip that follows, until it reaches the cover plate.
    config = galton.load_config(preset, {"dem.sample_interval": "0.1 ms"})
    board, params = config.board, config.dem
    radius, rho, gravity = 0.5 * board.particle_diameter, board.contact_distance, -board.gravity()[1]
    angle, axial, spin = 0.05, 0.003, 20.0
    start = np.zeros((1, 9))
    distance = rho - params.mass * gravity * np.cos(angle) / params.stiffness  # on the loading spring
    start[0, :3] = board.centre_x + distance * np.sin(angle), distance * np.cos(angle), 0.5 * board.plate_gap
    start[0, 5] = axial
    start[0, 6:8] = spin * np.sin(angle) + axial / radius * np.cos(angle), spin * np.cos(angle) - axial / radius * np.sin(angle)
    runs = [simulate(board, params, start, time_limit=0.05, integrator=integrator)
            for integrator in ("hybrid-sliding", "hybrid")]
    for run in runs:
        assert run["pin_contacts"][0] == 1 and not run["exited"][0]
    rolled, stepped = (run["history"][0].astype(float) for run in runs)
    assert not np.array_equal(rolled, stepped)  # the substeps did run (without them: bit for bit)
    inertia = 0.4  # I / (m R²), a solid sphere
    share = inertia / (1.0 + inertia)

    def rigid(t, y):
        turn = y[1]
        return turn, gravity * np.sin(y[0]) / ((1.0 + inertia) * rho), -share * radius * turn * y[3], turn * y[2] / radius

    times = np.arange(401) * params.sample_interval
    theta, _, v_z, _ = solve_ivp(rigid, (0.0, times[-1]), (angle, 0.0, axial, spin), t_eval=times, rtol=1e-10,
                                 atol=1e-13).y
    # 40 ms: 2.9° -> 12.7° (with two contacts' rolling mass, 1.8: 9.9°), v_z 3 -> 1.4 mm/s
    assert np.degrees(theta[-1]) == pytest.approx(12.7, abs=0.05) and v_z[-1] == pytest.approx(1.435e-3, rel=1e-3)
    for history in (rolled, stepped):
        # off by 3.4e-6 rad stepped, 4.0e-5 and 1.1e-4 in substeps (a roll begins at one phase of
        # the ringing); v_z by 0.1-0.4 µm/s stepped, 0.3-1.0 in substeps
        assert np.abs(np.arctan2(history[:401, 0] - board.centre_x, history[:401, 1]) - theta).max() < 2e-4
        assert np.abs(history[:401, 5] - v_z).max() < 3e-6
    assert np.abs(rolled[:, :3] - stepped[:, :3]).max() < 1e-6  # to 50 ms, past 20°: 0.15-0.4 µm
    assert np.abs(rolled[:, 3:6] - stepped[:, 3:6]).max() < 1e-4  # 9-19 µm/s


def test_a_sliding_drop_is_the_same_recorded_or_not():
    # Substeps end on the sample grid whether samples are kept or not (studies keep none),
    # and every sample of the grid is kept.
    config = galton.load_config("njit-70")
    start = initial_states(config.board, config.release, 0, 0, 12)
    kept, unkept = (simulate(config.board, config.dem, start, time_limit=2.0, histories=histories)
                    for histories in (True, False))
    for name in ("final_state", "steps", "pin_contacts"):
        np.testing.assert_array_equal(kept[name], unkept[name])
    np.testing.assert_array_equal(kept["samples"], kept["steps"] // config.dem.steps_per_sample + 1)
    assert not np.isnan(kept["history"][np.arange(12), kept["samples"] - 1]).any()


def test_a_ball_let_go_on_the_tilted_plate_slides_down_as_coulomb_says():
    # At rest on the plate, no spin: it slides straight down at g sin θ - μ g cos θ (μ = 0.092
    # far below tan θ / 3.5, so it never rolls), whichever way the slide is integrated.
    config = galton.load_config("njit-70")
    board, params = config.board, config.dem
    start = _on_the_back_plate(params, board)
    acceleration = -board.gravity()[1] + params.back_plate.friction * board.gravity()[2]
    for run in _slid_and_stepped(params, board, start):
        t = run["steps"][0] * params.time_step
        # 2e-5: the first 10 µs, while the tangential spring stretches to the Coulomb limit
        assert run["final_state"][0, 1] - start[0, 1] == pytest.approx(-0.5 * acceleration * t**2, rel=2e-5)
        assert run["final_state"][0, 4] == pytest.approx(-acceleration * t, rel=2e-5)
        assert run["final_state"][0, 0] == start[0, 0]


def test_a_frictionless_slide_in_substeps_conserves_energy_to_rounding():
    config = galton.load_config("njit-70")
    params = _dem("njit-70", friction=0.0)
    start = _on_the_back_plate(params, config.board, (0.2, 0.05), (30.0, -40.0, 10.0))
    slid, _ = _slid_and_stepped(params, config.board, start)
    energy = [0.5 * params.mass * (state[3:5] ** 2).sum() - params.mass * state[:2] @ config.board.gravity()[:2]
              for state in (start[0], slid["final_state"][0])]
    assert abs(energy[1] - energy[0]) < 1e-9 * 0.5 * params.mass * 0.2**2
    np.testing.assert_array_equal(slid["final_state"][0, 6:], start[0, 6:])  # no torque without friction


@pytest.mark.parametrize("preset", ["njit-90", "njit-70"])
def test_skipping_free_flight_changes_nothing(preset):
    config = galton.load_config(preset)
    start = initial_states(config.board, config.release, 4, 0, 3)
    # the fixed step: the presets' hybrid integrator never searches in free flight at all
    fast = simulate(config.board, config.dem, start, time_limit=3.0, integrator="fixed")
    exhaustive = simulate(config.board, config.dem, start, time_limit=3.0, skip_free_flight=False,
                          integrator="fixed")
    assert fast["pin_contacts"].min() > 50
    for name in ("history", "final_state", "steps", "pin_contacts", "exited"):
        np.testing.assert_array_equal(fast[name], exhaustive[name])


def test_ensemble_identical_across_threads_and_batches(reference):
    previous = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run_dem(reference, drops=6, seed=3, batch_size=6)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        split = run_dem(reference, drops=6, seed=3, batch_size=4)
    finally:
        numba.set_num_threads(previous)
    for name in ("release_x", "exit_x", "residence_time", "pin_contacts", "x", "vx", "wz"):
        np.testing.assert_array_equal(one[name].values, split[name].values)
    assert one.exited.all() and one.attrs["model"] == "dem"


def test_interrupted_run_resumes_to_the_same_result(reference, tmp_path, monkeypatch):
    import galton.dem.runner as runner

    config = galton.load_config("njit-90", {"board.rows": 20, "board.width": "15 cm"})
    whole = run_dem(config, drops=6, seed=2, batch_size=2, store=tmp_path / "whole.zarr")
    original = interrupt_the_first_batch(monkeypatch)  # Ctrl-C while the first batch runs
    with pytest.raises(RunInterrupted) as stop:
        run_dem(config, drops=6, seed=2, batch_size=2, store=tmp_path / "cut.zarr")
    assert stop.value.done == 2  # the batch in flight was finished and kept
    monkeypatch.setattr(runner, "simulate", original)
    resumed = run_dem(config, drops=6, seed=2, batch_size=2, store=tmp_path / "cut.zarr", resume=True)
    assert bool(resumed.completed.all())
    for name in ("exit_x", "residence_time", "pin_contacts", "x", "y", "wz", "n_samples"):
        np.testing.assert_array_equal(whole[name].values, resumed[name].values)
    # the wall time counts every batch once, the one finished before the interrupt included
    assert np.all(resumed.compute_time.values > 0)
    assert resumed.attrs["wall_time_s"] == pytest.approx(float(resumed.compute_time.sum()))
    assert resumed.attrs["session_wall_time_s"] < resumed.attrs["wall_time_s"] + 5.0


def test_resume_refuses_another_config(reference, tmp_path):
    config = galton.load_config("njit-90", {"board.rows": 5})
    run_dem(config, drops=2, seed=0, store=tmp_path / "a.zarr")
    other = galton.load_config("njit-90", {"board.rows": 6})
    with pytest.raises(galton.errors.ConfigError, match="--resume"):
        run_dem(other, drops=2, seed=0, store=tmp_path / "a.zarr", resume=True)


def test_time_limit_reports_not_exited(reference):
    config = galton.load_config("njit-90", {"dem.time_limit": "0.2 s"})
    ds = run_dem(config, drops=2)
    assert not ds.exited.any()
    assert np.allclose(ds.residence_time.values, 0.2, rtol=1e-6)
    assert (ds.n_samples.values == 201).all()


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_the_last_row_of_pins_is_a_row_like_the_others(integrator):
    # A two-row board; the ball falls through the gap of row 0 straight onto the pin of row 1,
    # the last row. It must bounce off it, not fall through it.
    config = galton.load_config("njit-90", {"board.rows": 2, "board.width": "3 cm", "dem.integrator": integrator})
    board = config.board
    state = np.zeros(9)
    state[:3] = board.centre_x + 0.5 * board.pin_pitch + 1e-5, 0.5 * board.row_spacing, 0.5 * board.plate_gap
    run = simulate(board, config.dem, state, time_limit=2.0, histories=False, integrator=integrator)
    assert run["pin_contacts"][0] >= 1 and run["exited"][0]
    # and it left the last row sideways: the pin of row 1, under it, deflected it by more than a contact width
    assert abs(run["final_state"][0, 0] - state[0]) > board.contact_distance


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_a_vertical_board_presses_nothing_on_the_back_plate(integrator):
    # θ = 90°: gravity across the plates is exactly 0 (not cos(π/2) = 6e-17), so a ball
    # released on the back plate never presses on it (no contact to step: the hybrid jumps as
    # with the mid-gap release), and its in-plane motion is the mid-gap release's.
    assert galton.load_config("njit-90").board.gravity()[2] == 0.0
    assert galton.load_config("njit-70").board.gravity()[2] == pytest.approx(-9.80665 * np.cos(np.radians(70)))
    runs = {}
    for z in ("back-plate", "mid-gap"):
        config = galton.load_config("njit-90", {"release.z": z, "release.spin": "0 rad/s", "board.rows": 20,
                                                "board.width": "10 cm"})
        start = initial_states(config.board, config.release, 0, 0, 4)
        runs[z] = simulate(config.board, config.dem, start, integrator=integrator)
    plate = runs["back-plate"]["history"]
    radius = 0.5 * galton.load_config("njit-90").board.particle_diameter
    assert np.all((plate[:, :, 2] == np.float32(radius)) | np.isnan(plate[:, :, 2]))
    np.testing.assert_array_equal(plate[:, :, :2], runs["mid-gap"]["history"][:, :, :2])
    np.testing.assert_array_equal(runs["back-plate"]["steps"], runs["mid-gap"]["steps"])


def test_release_spreads_reach_the_drops_reproducibly():
    config = galton.load_config("njit-90")
    board, release = config.board, config.release
    assert release.z == "uniform" and release.spin == 5.0
    first = initial_states(board, release, 3, 0, 400)
    again = np.concatenate([initial_states(board, release, 3, 0, 150), initial_states(board, release, 3, 150, 250)])
    assert np.array_equal(first, again)  # per drop, whatever the batch split
    assert not np.array_equal(first, initial_states(board, release, 4, 0, 400))  # and per seed
    radius = 0.5 * board.particle_diameter
    z, spin = first[:, 2], np.linalg.norm(first[:, 6:9], axis=1)
    assert np.all((z >= radius) & (z <= board.plate_gap - radius))
    assert np.ptp(z) > 0.9 * (board.plate_gap - 2 * radius)  # the whole clearance
    assert np.all(spin <= 5.0) and spin.max() > 4.9 and len(np.unique(spin)) == 400
    # isotropic axes: each component's mean square is a third of the whole
    assert np.allclose((first[:, 6:9] ** 2).mean(0) / (spin**2).mean(), 1 / 3, atol=0.06)
    # the spreads draw their own counters: the horizontal offsets are those of a plain release
    plain = initial_states(board, dataclasses.replace(release, z="mid-gap", spin=0.0), 3, 0, 400)
    assert np.array_equal(first[:, 0], plain[:, 0]) and np.all(plain[:, 6:] == 0)


def _plate_friction_pair(release_changes):
    config = galton.load_config("njit-90")
    release = dataclasses.replace(config.release, **release_changes)
    start = initial_states(config.board, release, 0, 0, 4)
    finals = []
    for friction in (0.092, 0.5):
        params = galton.load_config("njit-90", {"back_plate.friction": friction,
                                                "cover_plate.friction": friction}).dem
        finals.append(simulate(config.board, params, start, time_limit=1.0, histories=False)["final_state"])
    return finals


def test_on_the_vertical_board_the_plates_matter_once_the_release_spins():
    # Released at mid-gap without spin, the 90-degree board is exactly two-dimensional: the
    # plates' material changes nothing, bit for bit. A spinning release reaches them.
    flat = _plate_friction_pair({"z": "mid-gap", "spin": 0.0})
    assert np.array_equal(flat[0], flat[1])
    spun = _plate_friction_pair({})
    assert not np.allclose(spun[0][:, :2], spun[1][:, :2], rtol=0, atol=1e-6)


#: Every surface Hertz-Mindlin, frictionless: e(v) from the viscoelastic damping alone.
HERTZ = {f"{name}.contact_law": "hertz-mindlin" for name in SURFACES}


@pytest.mark.parametrize("target, surface", [("pin", "pins"), ("plate", "back_plate"), ("wall", "walls")])
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_hertz_restitution_falls_with_speed_as_the_viscoelastic_law_says(reference, target, surface, integrator):
    from galton.contact import viscoelastic_restitution

    params = _dem(friction=0.0, dem=HERTZ)
    k_hertz, _, damping = params.hertz[SURFACES.index(surface)]
    measured = [_head_on(reference.board, params, speed, target, integrator) for speed in SPEEDS]
    expected = [viscoelastic_restitution(damping * (k_hertz / params.mass) ** 0.4 * speed**0.2) for speed in SPEEDS]
    assert measured == pytest.approx(expected, rel=5e-3)
    assert measured[SPEEDS.index(1.0)] == pytest.approx(params.surfaces[surface].restitution, rel=5e-3)
    assert np.all(np.diff(measured) < 0)  # e falls with the impact speed, 1 - e ∝ v^(1/5)
    ratio = (1 - measured[-1]) / (1 - measured[0])
    assert ratio == pytest.approx((SPEEDS[-1] / SPEEDS[0]) ** 0.2, rel=0.1)  # to first order in the damping


@pytest.mark.parametrize("speed", [0.1, 1.0])
def test_elastic_hertz_contact_lasts_hertz_time(reference, speed):
    from galton.contact import hertz_contact_time

    # Sampled every step (0.05 us), an elastic plate impact touches for Hertz's t_H.
    params = _dem(friction=0.0, restitution=1.0, dem={**HERTZ, "dem.sample_interval": "0.05 us",
                                                       "dem.time_step": "0.05 us"})
    board, radius = reference.board, 0.5 * reference.board.particle_diameter
    state = np.zeros(9)
    state[:3] = board.centre_x + 0.5 * board.pin_pitch, -board.row_spacing / 3, radius + 1e-7
    state[5] = -speed
    expected = hertz_contact_time(params.mass, params.hertz[1][0], speed)
    run = simulate(board, params, state, gravity=np.zeros(3), time_limit=1e-7 / speed + 1.5 * expected)
    touching = run["history"][0, : run["samples"][0], 2] < radius
    assert touching.sum() * params.time_step == pytest.approx(expected, rel=0.01)
    assert run["final_state"][0, 5] == pytest.approx(speed, rel=1e-4)  # elastic


@pytest.mark.parametrize("target", ["pin", "plate"])
def test_hertz_mindlin_sliding_impacts_follow_the_coulomb_line(reference, target):
    # In gross sliding the tangential impulse is μ times the normal one, whatever the normal law.
    params = _dem(dem=HERTZ)
    material = params.surfaces["pins" if target == "pin" else "back_plate"]
    for psi in (2.0, 4.0):
        beta, e = _oblique(reference.board, params, target, psi)
        assert beta == pytest.approx(-1 + 3.5 * material.friction * (1 + e) / psi, abs=2e-3)


def test_hertz_time_step_comes_from_the_hertz_contact_time():
    from galton.contact import hertz_contact_time

    latching, hertz = _dem(), _dem(dem=HERTZ)
    assert hertz.contact_time == pytest.approx(hertz_contact_time(hertz.mass, max(k for k, _, _ in hertz.hertz), 1.0))
    assert hertz.contact_time < latching.contact_time == latching.collision_time
    assert hertz.time_step <= hertz.contact_time / 20 < latching.time_step
    assert latching.hertz == ((0.0, 0.0, 0.0),) * 4


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_a_spherical_pin_deflects_out_of_the_plane(integrator):
    # A ball passing 0.1 mm above a spherical pin's centre plane meets a tilted normal
    # n = (-sqrt(a² - h²), 0, h) / a: v' = v - (1 + e)(v·n) n (frictionless); a cylinder
    # would leave vz = 0.
    config = galton.load_config("njit-90", {"board.pin_shape": "sphere", "release.spin": "0 rad/s",
                                            **{f"{name}.friction": 0.0 for name in SURFACES}})
    board, params = config.board, config.dem
    a, h, speed = board.contact_distance, 1e-4, 0.3
    state = np.zeros(9)
    state[:3] = board.centre_x - np.sqrt(a**2 - h**2) - 1e-6, 0.0, board.pin_z + h
    state[3] = speed
    run = simulate(board, params, state, gravity=np.zeros(3), time_limit=2 * params.collision_time + 1e-6 / speed,
                   histories=False, integrator=integrator)
    assert run["pin_contacts"][0] == 1
    normal = np.array([-np.sqrt(a**2 - h**2), 0.0, h]) / a
    velocity = np.array([speed, 0.0, 0.0])
    expected = velocity - (1 + params.pins.restitution) * (velocity @ normal) * normal
    assert run["final_state"][0, 3:6] == pytest.approx(expected, abs=2e-3 * speed)
    assert run["final_state"][0, 5] > 0.01 * speed  # out of the plane
    cylinder = galton.load_config("njit-90", {f"{name}.friction": 0.0 for name in SURFACES})
    flat = simulate(cylinder.board, cylinder.dem, state, gravity=np.zeros(3),
                    time_limit=2 * params.collision_time + 1e-6 / speed, histories=False, integrator=integrator)
    assert flat["pin_contacts"][0] == 1 and flat["final_state"][0, 5] == 0.0


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_half_pins_on_the_walls_conserve_energy_when_elastic(integrator):
    # Drops let go against the left wall of a narrow walled board bounce off its half pins;
    # elastic and frictionless, the energy holds to the usual contact-start error.
    config = galton.load_config("njit-90", {"board.width": "3 cm", "board.rows": 30, "board.wall_pins": True,
                                            **{f"{name}.{key}": value for name in SURFACES
                                               for key, value in (("restitution", 1.0), ("friction", 0.0))}})
    board, params = config.board, config.dem
    start = initial_states(board, config.release, 0, 0, 4)
    start[:, 0] = 0.5 * board.particle_diameter + 1e-4 + np.arange(4) * 2e-4
    run = simulate(board, params, start, time_limit=1.5, integrator=integrator)
    wall_pins = board.pin_positions()[board.pin_positions()[:, 1] == 0.0][:, 1:]
    for i in range(4):
        history = run["history"][i, : run["samples"][i]].astype(float)
        near = np.min(np.hypot(history[:, 0, None] - wall_pins[None, :, 0], history[:, 1, None] - wall_pins[None, :, 1]),
                      axis=1)
        assert near.min() < 1.02 * board.contact_distance  # it met a half pin (sampled every 1 ms)
        free = _free_samples(board, history)
        energy = _energy(params, board, history)
        assert np.ptp(energy[free]) < 2e-2 * params.mass * board.in_plane_gravity() * board.height
    plain = galton.load_config(config.settings, {"board.wall_pins": False})
    other = simulate(plain.board, plain.dem, start, time_limit=1.5, integrator=integrator)
    assert not np.allclose(other["final_state"][:, :2], run["final_state"][:, :2])  # the half pins acted
