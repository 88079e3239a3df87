"""The pour: many balls at once (galton.dem.pour, galton.dem.pour_kernel), tested as physics.

Small boards and few balls: the kernel compiles once (cached), each pour takes seconds."""

import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from galton import load_config
from galton.errors import ConfigError
from galton.dem import pour_kernel as kernel
from galton.dem.pour import Pour, open_pour, run_pour
from galton.dem.runner import run_dem
from galton.resources import gpu_available

SMALL = {"board.rows": 6, "board.width": "4 cm", "pour.bin_height": "2 cm", "release.spin": "0 rad/s"}


def pour_to_end(pour, seconds):
    """Advance until the pour settles, clogs or reaches ``seconds``; returns the reason."""
    stop = int(seconds / pour.dt)
    while True:
        reason = pour.advance(stop)
        if reason != kernel.BUFFER_FULL:
            return reason


def energy(pour, mass, inertia, gravity):
    """Kinetic, rotational and gravitational energy of the released balls (J)."""
    released = pour.arrays["ints"][:, kernel.MODE] != kernel.WAITING
    position, velocity = pour.positions()[released], pour.velocities()[released]
    return float(np.sum(0.5 * mass * np.sum(velocity[:, :3] ** 2, axis=1)
                        + 0.5 * inertia * np.sum(velocity[:, 3:] ** 2, axis=1)
                        - mass * position @ gravity))


def test_head_on_collision_restitution_and_momentum():
    """Two balls meeting head on, no gravity: the relative speed comes out e times the
    one going in (the [balls] restitution), and momentum is conserved to rounding."""
    config = load_config("njit-90", {**SMALL, "balls.restitution": 0.8})
    radius = 0.5 * config.board.particle_diameter
    centre, z, speed = config.board.centre_x, 0.5 * config.board.plate_gap, 0.2
    initial = np.zeros((2, 9))
    initial[:, 1], initial[:, 2] = 0.02, z  # above the first row: nothing else to touch
    initial[0, 0], initial[1, 0] = centre - 3 * radius, centre + 3 * radius
    initial[0, 3], initial[1, 3] = speed, -speed
    pour = Pour.start(config, initial=initial, release_steps=np.zeros(2, dtype=np.int64), gravity=[0.0, 0.0, 0.0])
    pour_to_end(pour, 0.06)
    velocity = pour.velocities()
    assert velocity[0, 0] < 0 < velocity[1, 0], "the balls must have bounced apart"
    assert (velocity[1, 0] - velocity[0, 0]) / (2 * speed) == pytest.approx(0.8, abs=2e-3)
    assert abs(velocity[0, 0] + velocity[1, 0]) < 1e-12 * speed
    assert np.abs(velocity[:, 1:]).max() < 1e-12  # head on: nothing across the line of centres
    assert pour.arrays["ints"][:, kernel.BALLS].tolist() == [1, 1]


#: Elastic, frictionless, smooth: no energy lost in a contact.
SMOOTH = {"restitution": 1.0, "friction": 0.0, "tangential_restitution": -1.0}


def _flown_and_stepped(config, initial, seconds):
    """The pour of balls ``initial``, all released at once, advanced ``seconds`` (s) twice:
    flying as usual, and with every ball stepped at every step (no skin to fly): the two Pours."""
    pours = []
    for skin_factor in (1.0, 0.0):
        pour = Pour.start(config, initial=initial, release_steps=np.zeros(len(initial), dtype=np.int64))
        pour.inputs["settings"][3] *= skin_factor
        pour_to_end(pour, seconds)
        pours.append(pour)
    return pours


def _ball_steps(pour):
    return int(pour.arrays["counters"][kernel.BALL_STEPS])


def test_pair_flights_follow_the_steps():
    """Balls flying near each other (two parabolas under one gravity: uniform relative
    motion) land before they touch: eight thrown at each other over the first row make the
    same collisions as when every ball is stepped at every step, to rounding, in a twentieth
    of the steps (a pair moving apart needs none)."""
    config = load_config("njit-90", {**SMALL, "pour.sleep_distance": "0 m",
                                     **{f"balls.{key}": value for key, value in SMOOTH.items()}})
    d, centre = config.board.particle_diameter, config.board.centre_x
    rng = np.random.default_rng(4)
    initial = np.zeros((8, 9))
    angle = np.arange(8) * 2 * np.pi / 8
    initial[:, 0] = centre + 2.2 * d * np.cos(angle)
    initial[:, 1] = 0.03 + 2.2 * d * np.sin(angle)
    initial[:, 2] = 0.5 * config.board.plate_gap
    speed = rng.uniform(0.05, 0.3, 8)  # towards the middle, a little off: pairs meet and part
    initial[:, 3] = -speed * np.cos(angle + rng.uniform(-0.3, 0.3, 8))
    initial[:, 4] = -speed * np.sin(angle + rng.uniform(-0.3, 0.3, 8))
    flown, stepped = _flown_and_stepped(config, initial, 0.06)
    contacts = [int(pour.arrays["ints"][:, kernel.BALLS].sum()) for pour in (flown, stepped)]
    assert contacts[0] == contacts[1] >= 6, "the test must include ball-ball collisions"
    assert _ball_steps(flown) < 0.05 * _ball_steps(stepped), "the balls must fly between their collisions"
    np.testing.assert_allclose(flown.positions(), stepped.positions(), rtol=0, atol=2e-8)  # a step late: ~1e-6 m
    np.testing.assert_allclose(flown.velocities(), stepped.velocities(), rtol=0, atol=1e-6)


def test_flights_around_the_dividers_tops_follow_the_steps():
    """Around the dividers' rounded tops a ball flies until it crosses a divider's line (the
    top and the flanks lie on or within it): five balls thrown about between the tops, under
    the last row, bouncing off the tops, the pins and each other, end where they end stepped
    at every step, to rounding (a line 20 µm too near: 2 mm off), in a tenth of the steps."""
    from galton.dem.pour_params import bins_geometry

    config = load_config("njit-90", {**SMALL, "pour.sleep_distance": "0 m", "pour.bin_height": "3 cm",
                                     **{f"{surface}.{key}": value for surface in ("pins", "walls", "balls")
                                        for key, value in SMOOTH.items()}})
    dividers, _, top_y = bins_geometry(config.board, config.pour)
    d, spacing = config.board.particle_diameter, config.pour.bin_width
    initial = np.zeros((5, 9))
    initial[:, 0] = 0.5 * (dividers[:5] + dividers[1:6]) + np.array([-0.2, 0.1, 0.15, -0.1, 0.0]) * spacing
    initial[:, 1] = top_y + np.array([0.5, 0.3, 0.6, 0.4, 0.5]) * d
    initial[:, 2] = 0.5 * config.board.plate_gap
    initial[:, 3] = [0.3, -0.2, 0.25, -0.3, 0.1]
    initial[:, 4] = [0.1, 0.2, 0.0, 0.15, 0.3]
    flown, stepped = _flown_and_stepped(config, initial, 0.06)
    assert _ball_steps(flown) < 0.2 * _ball_steps(stepped)
    np.testing.assert_allclose(flown.positions(), stepped.positions(), rtol=0, atol=1e-9)


def test_a_ball_balanced_on_a_pin_is_not_held_there():
    """Let go at rest a micrometre off a pin's top, a ball stays near it longer than a bin's
    sleep time (toppling grows e-fold in sqrt((R + r) / g), 16 ms on njit-90): it must topple
    and fall on, not be held asleep on the board as a pin for the next."""
    config = load_config("njit-90", {**SMALL, "pour.balls": 1})
    board = config.board
    pin_x = board.pin_positions()[2, 1]  # the first row's third pin
    initial = np.zeros((1, 9))
    initial[0, 0] = pin_x + 1e-6
    initial[0, 1] = 0.5 * (board.particle_diameter + board.pin_diameter) * (1 - 1e-4)
    initial[0, 2] = 0.5 * board.plate_gap
    pour = Pour.start(config, initial=initial, release_steps=np.zeros(1, dtype=np.int64))
    assert pour_to_end(pour, 5.0) == kernel.SETTLED
    assert pour.positions()[0, 1] < -board.height


def _hopping_on_the_floor(height, speed=0.0):
    """(time, s) a ball let go ``height`` (m) over a bin's floor, at rest or rolling along it
    at ``speed`` (m/s), falls asleep."""
    from galton.dem.pour_params import bins_geometry

    config = load_config("njit-90", {**SMALL, "pour.balls": 1})
    board = config.board
    dividers, floor_y, _ = bins_geometry(board, config.pour)
    initial = np.zeros((1, 9))
    initial[0, 0] = 0.5 * (dividers[2] + dividers[3])
    initial[0, 1] = floor_y + 0.5 * board.particle_diameter + height
    initial[0, 2] = 0.5 * board.plate_gap
    initial[0, 3], initial[0, 8] = speed, -speed / (0.5 * board.particle_diameter)  # rolling, not sliding
    pour = Pour.start(config, initial=initial, release_steps=np.zeros(1, dtype=np.int64))
    assert pour_to_end(pour, 2.0) == kernel.SETTLED
    return pour.step * pour.dt


def test_a_ball_hopping_in_a_bin_sleeps_once_its_hops_stay_small():
    """In a bin, the time a ball hops counts towards its sleep: let go 10 µm over the floor
    (every hop under the sleep distance, 32 µm), it is asleep one sleep time (0.02 s) later;
    let go 1 mm over it, its hops (e = 0.9: each e² as high) take 17 bounces, 0.24 s, to
    stay under the sleep distance, and it sleeps only after most of that."""
    assert 0.02 <= _hopping_on_the_floor(10e-6) < 0.0215
    assert 0.22 < _hopping_on_the_floor(1e-3) < 0.3


def test_a_ball_at_rest_in_a_bin_sleeps_sooner_only_if_it_stays_nearer():
    """A ball within a sixteenth of the sleep distance d (32 µm) for a quarter of the sleep
    time T (0.02 s) sleeps then: the same bound on its acceleration as d in T, a 4x tighter
    one on its speed. Set down on the floor at rest, it is asleep T/4 later; rolling along it
    at 0.1 d/T, too; at 0.5 d/T (4 µm in T/4, 16 µm in T) only after T, by the coarser test;
    at 2 d/T, which neither allows, it rolls on (asleep once rolling resistance stops it)."""
    sleep_time = 0.02
    assert 0.25 * sleep_time <= _hopping_on_the_floor(0.0) < 0.3 * sleep_time
    d_over_t = 0.01 * 3.175e-3 / sleep_time
    assert 0.25 * sleep_time <= _hopping_on_the_floor(0.0, 0.1 * d_over_t) < 0.3 * sleep_time
    assert sleep_time <= _hopping_on_the_floor(0.0, 0.5 * d_over_t) < 1.1 * sleep_time
    assert _hopping_on_the_floor(0.0, 2.0 * d_over_t) > 1.5 * sleep_time


def _elastic_pour_drift(steps_per_collision):
    """Largest spread of the energy of twelve elastic (e = 1), frictionless, smooth balls
    poured through a small board into its bins, over the moments no contact is open, in units
    of the 12 m g H they fall (H: the board and the bins); and the ball-ball contacts made."""
    overrides = {**SMALL, "pour.balls": 12, "pour.feed_rate": "40 / s", "pour.sleep_distance": "0 m",
                 "dem.steps_per_collision": steps_per_collision,
                 **{f"{surface}.{key}": value for surface in ("pins", "back_plate", "cover_plate", "walls", "balls")
                    for key, value in SMOOTH.items()}}
    config = load_config("njit-90", overrides)
    pour = Pour.start(config)
    mass, inertia = config.dem.mass, 0.4 * config.dem.mass * (0.5 * config.board.particle_diameter) ** 2
    ints = pour.arrays["ints"]
    while (ints[:, kernel.MODE] == kernel.WAITING).any() and pour.step * pour.dt < 2.0:
        pour_to_end(pour, pour.step * pour.dt + 0.05)
    assert (ints[:, kernel.MODE] != kernel.WAITING).all()
    energies = []
    step = int(0.002 / pour.dt)
    for _ in range(400):
        pour.advance(pour.step + step)
        touching = (ints[:, kernel.MODE] == kernel.ACTIVE) & (ints[:, kernel.TOUCHING] & 1 == 1)
        if not touching.any():
            energies.append(energy(pour, mass, inertia, config.board.gravity()))
    assert len(energies) > 50
    fall = config.board.height + config.pour.bin_height
    return np.ptp(energies) / (12 * mass * config.board.in_plane_gravity() * fall), int(ints[:, kernel.BALLS].sum())


def test_frictionless_elastic_pour_conserves_energy():
    """Each contact starts between two steps, a first-order impulse error of random sign: the
    energy of an elastic, frictionless pour wanders a little and converges as dt shrinks, as
    the one-ball kernel's does (tests/test_dem.py)."""
    coarse, contacts = _elastic_pour_drift(20)
    fine, _ = _elastic_pour_drift(160)
    assert contacts > 50, "the test must include ball-ball contacts"
    assert coarse < 2e-2
    assert fine < coarse / 4


def test_pile_in_a_bin_comes_to_rest():
    """Balls poured into bins settle: the pour ends 'settled', every ball asleep in a bin, no
    two overlapping by more than the contact law's usual fraction of a diameter."""
    config = load_config("njit-90", {**SMALL, "pour.balls": 40, "pour.feed_rate": "30 / s"})
    pour = Pour.start(config)
    assert pour_to_end(pour, 20.0) == kernel.SETTLED
    ints = pour.arrays["ints"]
    assert (ints[:, kernel.MODE] == kernel.ASLEEP).all()
    position = pour.positions()
    d = config.board.particle_diameter
    assert (position[:, 1] < -config.board.height).all()
    distances = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=-1)
    distances[np.diag_indices(len(position))] = np.inf
    assert distances.min() > 0.99 * d
    assert np.abs(pour.arrays["state"][:, 3:]).max() == 0.0


def test_low_feed_rate_pour_matches_independent_drops():
    """Balls far apart never meet on the board: their exits have the distribution of the
    independent drops of `galton run` with the same release (two-sample Kolmogorov-Smirnov),
    and the bins' counts agree with the drops' exits binned at the dividers (χ²)."""
    overrides = {"board.rows": 10, "board.width": "8 cm", "pour.bin_height": "8 cm", "pour.balls": 150,
                 "pour.feed_rate": "2 / s", "pour.release_speed": "0 m/s", "pour.release_offset": "2 mm",
                 "release.offset": "2 mm", "dem.seed": 3}
    config = load_config("njit-90", overrides)
    pour = Pour.start(config)
    pour_to_end(pour, 150 / 2 + 20)
    ints = pour.arrays["ints"]
    exits = pour.arrays["exit_x"][ints[:, kernel.EXIT_STEP] >= 0] - config.board.centre_x
    assert len(exits) == 150
    drops = run_dem(config, drops=400, seed=11, histories=False)
    drop_exits = drops.exit_x.values
    assert stats.ks_2samp(exits, drop_exits).pvalue > 1e-3
    from galton.dem.pour_params import bin_edges

    edges = bin_edges(config.board, config.pour.bin_width) - config.board.centre_x
    rest = pour.positions()[:, 0] - config.board.centre_x
    poured, _ = np.histogram(rest, edges)
    dropped, _ = np.histogram(drop_exits, edges)
    keep = (poured + dropped) >= 5
    table = np.array([poured[keep], dropped[keep]])
    assert stats.chi2_contingency(table)[1] > 1e-3


def test_resumed_pour_equals_an_unbroken_one(tmp_path):
    """Saved and loaded halfway, a pour ends bit for bit as one run straight through."""
    config = load_config("njit-90", {**SMALL, "pour.balls": 25, "pour.feed_rate": "50 / s"})
    straight = Pour.start(config)
    pour_to_end(straight, 4.0)
    broken = Pour.start(config)
    pour_to_end(broken, 0.7)
    broken.save(tmp_path / "state.npz")
    resumed = Pour.start(config)
    resumed.load_state(tmp_path / "state.npz")
    pour_to_end(resumed, 4.0)
    for name in Pour.STATE:
        np.testing.assert_array_equal(resumed.arrays[name], straight.arrays[name], err_msg=name)


def test_run_pour_writes_a_store_and_detects_a_clog(tmp_path):
    """Bins one ball deep overflow into the board, balls stop leaving it: the pour says
    'clogged'; its store reopens with frames and per-ball results."""
    config = load_config("njit-90", {**SMALL, "board.rows": 3, "board.width": "2.5 cm", "pour.balls": 60,
                                     "pour.feed_rate": "60 / s", "pour.bin_height": "3.2 mm",
                                     "pour.clog_time": "0.5 s", "pour.frame_interval": "50 ms"})
    ds = run_pour(config, tmp_path)
    assert ds.attrs["outcome"] == "clogged"
    assert (~np.isfinite(ds.exit_time.values)).sum() > 0
    again = open_pour(tmp_path / "pour.zarr")
    assert again.sizes["frame"] == ds.sizes["frame"] > 2
    frame = again.x.values[-1]
    assert np.isfinite(frame).sum() == int(np.isfinite(ds.release_time.values).sum())
    assert not (tmp_path / "pour-checkpoint.npz").exists()
    # resumed, the finished pour is returned as it is; a store made when a setting resolved
    # otherwise (a default changed between versions) is refused, not reused
    assert run_pour(config, tmp_path, resume=True).attrs["wall_time_s"] == ds.attrs["wall_time_s"]
    import zarr

    zarr.open_group(str(tmp_path / "pour.zarr"), mode="r+").attrs["sleep_time_s"] = 0.1
    with pytest.raises(ConfigError, match="settings"):
        run_pour(config, tmp_path, resume=True)
    # `galton animate` plays the pour: every released ball drawn in its last frame
    from PIL import Image

    from galton.animation import BALL
    from galton.cli import main

    gif = tmp_path / "pour.gif"
    assert main(["animate", str(tmp_path), "--out", str(gif), "--size", "320x240", "--fps", "4", "--speed", "2",
                 "--no-progress"]) == 0
    image = Image.open(gif)
    image.seek(image.n_frames - 1)
    pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    ball_pixels = int(np.all(np.abs(pixels.astype(int) - np.array(BALL)) < 40, axis=1).sum())
    assert ball_pixels > 3 * np.isfinite(frame).sum()


def test_the_viewer_plays_a_pour_into_its_bins(tmp_path):
    """`galton view` of a pour: each ball from its own release time, its path kept up to the
    frame it stopped on and drawn at rest from then on; the page plays in a browser."""
    import base64
    import json
    import shutil

    from galton.cli import main
    from galton.viewer import QUANTUM

    config = load_config("njit-90", {**SMALL, "pour.balls": 20, "pour.feed_rate": "30 / s"})
    ds = run_pour(config, tmp_path)
    assert ds.attrs["outcome"] == "settled"
    assert main(["view", str(tmp_path)]) == 0
    text = (tmp_path / "viewer.html").read_text()
    start = text.index("const DATA = ") + len("const DATA = ")
    data = json.loads(text[start:text.index(";\n", start)])
    frames, interval = ds.sizes["frame"], ds.attrs["frame_interval_s"]
    first = np.ceil(ds.release_time.values / interval - 1e-9).astype(int)  # each from its first frame
    np.testing.assert_allclose(data["pour"]["release"], first * interval)
    assert len(data["pour"]["dividers_m"]) == len(ds.attrs["bin_edges_m"]) - 2
    cut = [count < frames - f for count, f in zip(data["counts"], first)]  # kept up to where it came to rest
    assert sum(cut) >= 0.75 * len(cut)  # (a ball set moving by a later one moves on nearly to the end)
    ends = np.cumsum(data["counts"]) - 1
    paths = np.frombuffer(base64.b64decode(data["paths"]), dtype="<i2").reshape(-1, 2) * QUANTUM
    np.testing.assert_allclose(paths[ends], np.column_stack([ds.x.values[-1], ds.y.values[-1]]), atol=QUANTUM)
    assert main(["view", str(tmp_path), "--stagger", "0.1s"]) == 2  # a pour keeps its own release times
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium here (Debian: apt-get install chromium); .ci/run installs it")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=4000", "--enable-logging=stderr"]
    done = subprocess.run([browser, *flags, "--dump-dom", (tmp_path / "viewer.html").as_uri() + "#selftest"],
                          capture_output=True, text=True, timeout=120)
    start = done.stdout.index('<pre id="selftest">') + len('<pre id="selftest">')
    report = json.loads(done.stdout[start:done.stdout.index("</pre>", start)].replace("&quot;", '"'))
    assert report["errors"] == [] and "Uncaught" not in done.stderr
    assert report["after"] - report["before"] > 0.5
    assert report["target"] >= 0 and report["chosen"] == report["target"]
    assert report["drops"] == 20 and report["shownAtEnd"] == 20  # all at rest in the bins


class _InterruptAfter:
    """Stands in for the pour's Ctrl-C handler: 'pressed' once the pour has checked twice."""

    def __init__(self, enabled=True):
        self.checks = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @property
    def requested(self):
        self.checks += 1
        return self.checks > 2


def test_interrupted_run_pour_resumes_to_the_same_store(tmp_path, monkeypatch):
    """Ctrl-C saves the state and the frames so far; --resume completes the pour, whose
    frames and per-ball results equal an unbroken pour's; a finished pour resumes to itself."""
    import galton.dem.pour as pour_module

    config = load_config("njit-90", {**SMALL, "pour.balls": 20, "pour.feed_rate": "40 / s",
                                     "pour.frame_interval": "10 ms"})
    straight = run_pour(config, tmp_path / "straight")
    monkeypatch.setattr(pour_module, "_Interrupt", _InterruptAfter)
    with pytest.raises(pour_module.PourInterrupted):
        run_pour(config, tmp_path / "broken")
    assert (tmp_path / "broken" / "pour-checkpoint.npz").exists()
    monkeypatch.undo()
    resumed = run_pour(config, tmp_path / "broken", resume=True)
    for name in ("release_time", "exit_time", "rest_x", "rest_y", "bin", "ball_contacts", "x", "y", "z"):
        np.testing.assert_array_equal(resumed[name].values, straight[name].values, err_msg=name)
    again = run_pour(config, tmp_path / "broken", resume=True)
    np.testing.assert_array_equal(again["x"].values, straight["x"].values)


@pytest.mark.parametrize("arguments, key", [
    (["--balls", "0"], "pour.balls"),
    (["--feed-rate=-5/s"], "pour.feed_rate"),
    (["--set", "pour.bin_width=2mm"], "pour.bin_width"),
    (["--set", "balls.rolling_viscosity=0.1s/m"], "balls.rolling_viscosity"),
    (["--set", "pour.feed_rat=3/s"], "pour.feed_rat"),
    pytest.param(["--device", "gpu"], "dem.device", marks=pytest.mark.skipif(gpu_available(), reason="a GPU is here")),
])
def test_bad_pour_input_is_refused_on_one_line(tmp_path, arguments, key):
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "galton", "pour", "--out", str(out), *arguments],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert key in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_feed_rate_study_pours_each_rate_once_and_reuses_them(tmp_path):
    """`galton study feed-rate`: a pour per rate in its own folder, the table and the figure;
    run again, it reuses the finished pours (same numbers, no new simulation)."""
    import xarray as xr

    from galton.cli import main

    arguments = ["study", "feed-rate", "--rates", "20/s,80/s", "--balls", "8", "--set", "board.rows=6",
                 "--set", "board.width=4cm", "--set", "pour.bin_height=2cm", "--out", str(tmp_path), "--no-progress"]
    assert main(arguments) == 0
    study = xr.open_dataset(tmp_path / "feed_rate.nc")
    assert study.rate.values.tolist() == [20.0, 80.0]
    assert (study.feed_rate_realised.values <= study.rate.values + 1e-9).all()
    assert np.isfinite(study.exit_sigma.values).all() and (study.outcome.values == "settled").all()
    assert (tmp_path / "feed_rate.png").stat().st_size > 10_000 and (tmp_path / "rate-80" / "pour.zarr").exists()
    stamp = (tmp_path / "rate-20" / "pour.zarr" / "zarr.json").stat().st_mtime
    assert main(arguments) == 0
    assert (tmp_path / "rate-20" / "pour.zarr" / "zarr.json").stat().st_mtime == stamp
    np.testing.assert_array_equal(xr.open_dataset(tmp_path / "feed_rate.nc").exit_sigma.values, study.exit_sigma.values)
