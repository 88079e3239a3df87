import pytest

from galton import load_config
from galton.config import preset_path, preset_settings
from galton.errors import ConfigError
from galton.units import to_si

INCH = 0.0254


@pytest.mark.parametrize("text", ["1/8 in", "3.175 mm", "0.3175 cm", "0.003175 m"])
def test_lengths_in_any_unit_are_the_same(text):
    assert to_si("k", text, "length") == pytest.approx(0.125 * INCH, rel=1e-12)


@pytest.mark.parametrize("value, reason", [
    (3.0, "needs a unit"), ("3 kg", "not a length"), ("three in", "not a quantity"), ("1 deg", "not a length"),
    ("nan m", "finite"), ("inf in", "finite"), ("10**10**10 m", "plainly"), ("2^8 mm", "plainly"),
])
def test_malformed_units_name_key_value_and_reason(value, reason):
    with pytest.raises(ConfigError) as err:
        to_si("board.pin_diameter", value, "length")
    assert "board.pin_diameter" in str(err.value) and reason in str(err.value)


def test_reference_preset_matches_spec(reference):
    b = reference.board
    assert b.row_spacing == pytest.approx(0.396875e-2)
    assert b.pin_pitch == pytest.approx(2 * b.row_spacing)
    assert b.contact_distance == pytest.approx(0.238125e-2)
    assert b.height == pytest.approx(99 * b.row_spacing) and b.height == pytest.approx(39.29e-2, abs=1e-4)
    assert b.rows == 100 and b.lattice == "triangular"
    assert 4900 <= len(b.pin_positions()) <= 5100
    assert reference.dem_drops == 1500 and reference.dem.pins.restitution == 0.9


def test_seventy_degree_gravity():
    b = load_config("njit-70").board
    g = b.gravity()
    assert -g[1] == pytest.approx(9.2153, abs=1e-3) and -g[2] == pytest.approx(3.354, abs=1e-3)


def test_unknown_key_suggests_the_near_one(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text('[board]\npin_diamter = "1 mm"\n')
    with pytest.raises(ConfigError, match=r"did you mean 'board.pin_diameter'"):
        load_config(path)


@pytest.mark.parametrize("override, key", [
    ({"board.pin_diameter": "-1 mm"}, "board.pin_diameter"),
    ({"board.rows": 0}, "board.rows"),
    ({"map.c": "0 in"}, "map.c"),
    ({"map.c": "-0.1 in"}, "map.c"),
    ({"pins.restitution": 1.5}, "pins.restitution"),
    ({"back_plate.restitution": 0.0}, "back_plate.restitution"),
    ({"walls.friction": -0.1}, "walls.friction"),
    ({"cover_plate.tangential_restitution": 1.5}, "cover_plate.tangential_restitution"),
    ({"pins.tangential_restitution": "0.4"}, "pins.tangential_restitution"),
    ({"pins.rolling_viscosity": "-1 s/m"}, "pins.rolling_viscosity"),
    ({"pins.rolling_viscosity": "1 m/s"}, "pins.rolling_viscosity"),
    ({"dem.restitution": 0.6}, "dem.restitution"),
    ({"dem.rolling_friction": 0.01}, "dem.rolling_friction"),
    ({"board.plate_gap": "3 mm"}, "board.plate_gap"),
    ({"dem.time_step": "1 ms"}, "dem.time_step"),
    ({"release.spin": "-1 rad/s"}, "release.spin"),
    ({"release.spin": "5 m/s"}, "release.spin"),
    ({"release.z": "middle"}, "release.z"),
    ({"pins.contact_law": "hertz"}, "pins.contact_law"),
    ({"pins.poisson_ratio": 0.6}, "pins.poisson_ratio"),
    ({"walls.youngs_modulus": "0 GPa"}, "walls.youngs_modulus"),
    ({"dem.youngs_modulus": "193 m"}, "dem.youngs_modulus"),
    ({"dem.poisson_ratio": -1.0}, "dem.poisson_ratio"),
    ({"board.wall_pins": "yes"}, "board.wall_pins"),
    ({"board.pin_shape": "cube"}, "board.pin_shape"),
    ({"board.pin_shape": "sphere", "board.pin_z": "1 m"}, "board.pin_z"),
])
def test_bad_values_are_refused_with_their_key(override, key):
    with pytest.raises(ConfigError) as err:
        load_config("njit-90", override)
    assert str(err.value).startswith(key)


def test_particle_that_cannot_pass_names_the_gap():
    with pytest.raises(ConfigError) as err:
        load_config("njit-90", {"board.particle_diameter": "7 mm"})
    message = str(err.value)
    assert message.startswith("board.pin_pitch") and "narrower than the particle" in message


def test_diagonal_gap_is_checked():
    with pytest.raises(ConfigError, match="diagonal gap"):
        load_config("njit-90", {"board.row_spacing": "2 mm", "board.pin_pitch": "8 mm", "board.particle_diameter": "3 mm",
                                "board.plate_gap": "4 mm"})


@pytest.mark.parametrize("pair, differ", [
    (("njit-90", "njit-70"), {("board", "angle")}),  # the physical release is the same on both
    (("njit-90-reference", "njit-70-reference"), {("board", "angle"), ("release", "z")})])
def test_presets_parse_and_differ_only_in_angle_and_release(pair, differ):
    a, b = (preset_settings(name) for name in pair)
    diff = {(s, k) for s in a for k in a[s] if a[s][k] != b[s][k]}
    assert diff == differ


@pytest.mark.parametrize("angle", ["90", "70"])
def test_reference_presets_differ_from_the_measured_ones_only_in_materials(angle):
    measured, reference = preset_settings(f"njit-{angle}"), preset_settings(f"njit-{angle}-reference")
    assert {s for s in measured if measured[s] != reference[s]} == {"pins", "back_plate", "cover_plate", "walls",
                                                                    "release", "board"}
    assert {k for k in measured["board"] if measured["board"][k] != reference["board"][k]} == {"wall_pins"}
    assert load_config(f"njit-{angle}-reference").release.spin == 0.0  # the study's release, no spin
    config = load_config(f"njit-{angle}-reference")
    # the reference study's e = 0.6 everywhere, with galton 0.1's tangential spring k_t = 2/7 K1
    for name, material in config.dem.surfaces.items():
        assert material.restitution == 0.6
        assert config.dem.tangential_stiffness(name) == pytest.approx(2 / 7 * config.dem.stiffness, rel=1e-12)


def test_retired_keys_say_what_replaced_them():
    with pytest.raises(ConfigError, match="no longer a key; .*pins.restitution"):
        load_config("njit-90", {"dem.restitution": 0.6})


def test_stiffness_from_overlap(reference):
    dem, d = reference.dem, reference.board.particle_diameter
    # ½ m v² = ½ K1 δ² at 1 m/s with δ = 0.5 % of d
    assert dem.stiffness == pytest.approx(dem.mass * (1.0 / (0.005 * d)) ** 2)
    assert dem.time_step <= dem.collision_time / 20
    assert dem.sample_interval / dem.time_step == pytest.approx(round(dem.sample_interval / dem.time_step))


def test_stored_config_from_before_the_hybrid_integrator_replays_with_the_fixed_step():
    import tomllib

    import tomli_w

    from galton.config import config_from_toml, preset_path

    settings = tomllib.loads(preset_path("njit-90").read_text())
    assert settings["dem"]["integrator"] == "hybrid-sliding"  # the default now, written into every stored config
    del settings["dem"]["integrator"]
    del settings["release"]["spin"]
    stored = config_from_toml(tomli_w.dumps(settings))
    assert stored.dem.integrator == "fixed" and stored.release.spin == 0.0  # as galton < 0.4 ran it
    assert load_config("njit-90").dem.integrator == "hybrid-sliding"
    assert load_config("njit-90").release.spin == 5.0


def test_the_calibrated_preset_differs_from_njit_70_only_in_the_fitted_parameters():
    # A calibration to the board's own measurement ships labelled, beside the defaults.
    default, calibrated = preset_settings("njit-70"), preset_settings("njit-70-oshman")
    diff = {(s, k) for s in default for k in default[s] if default[s][k] != calibrated[s][k]}
    # and in the release it was fitted with (galton 0.3's: on the back plate, no spin)
    assert diff == {("pins", "restitution"), ("pins", "friction"), ("back_plate", "friction"), ("release", "z"),
                    ("release", "spin"), ("board", "wall_pins")}
    text = preset_path("njit-70-oshman").read_text()
    assert "CALIBRATED" in text and "NOT a default" in text and "galton calibrate dem" in text


def test_boards_the_kernel_cannot_resolve_are_refused():
    # Row spacing below the contact distance: a ball between two rows could reach a third.
    with pytest.raises(ConfigError, match=r"board.row_spacing.*contact distance a = .*2.381 mm"):
        load_config("njit-90", {"board.row_spacing": "1.2 mm", "board.pin_pitch": "12 mm", "board.width": "10 cm"})
    with pytest.raises(ConfigError, match="pins of neighbouring rows overlap"):
        load_config("njit-90", {"board.lattice": "rectangular", "board.row_spacing": "1.5 mm"})
    # exactly at the contact distance is resolved (a third row's pin is just out of reach)
    load_config("njit-90", {"board.lattice": "rectangular", "board.row_spacing": "3/32 in"})


def test_a_kick_wider_than_the_board_is_refused():
    with pytest.raises(ConfigError, match="map.c.*wider than the board"):
        load_config("njit-90", {"map.c": "0.3 parsec"})
    load_config("njit-90", {"map.c": "0.9 in"})
