"""Studies on a small board: sensitivity and DEM calibration, and the measured-values file."""

import json

import numpy as np
import pytest

from galton import load_config
from galton.errors import ConfigError
from galton.measured import QUANTITIES, Measurement, load_measured
from galton.studies.calibration import calibrate_dem
from galton.studies.prediction import judge, predict
from galton.studies.observables import dem_observables
from galton.studies.factors import Factor, parse_factor
from galton.studies.sensitivity import run_sensitivity

#: A small board, released as the reference study did (mid-gap, no spin): the ball then never
#: leaves its plane, so the plates' and walls' materials provably cannot matter.
SMALL = {"board.rows": 10, "board.width": "8 cm", "release.z": "mid-gap", "release.spin": "0 rad/s"}


def test_factor_parsing_converts_units_and_refuses_bad_ranges():
    assert parse_factor("pins.friction=0.1:0.6") == Factor("pins.friction", 0.1, 0.6, "")
    viscous = parse_factor("back_plate.rolling_viscosity=0s/m:2 s/m")
    assert (viscous.low, viscous.high, viscous.unit) == (0.0, 2.0, "s/m")
    assert viscous.setting(1.5) == "1.5 s/m"
    gap = parse_factor("board.plate_gap=3.5mm:0.4cm")
    assert gap.low == pytest.approx(3.5e-3) and gap.high == pytest.approx(4e-3)
    for text, reason in (("pins.friction", "KEY=LO:HI"), ("pins.fiction=0:1", "not a config key"),
                         ("board.rows=10:20", "not a continuous"), ("pins.friction=0.6:0.1", "LO < HI"),
                         ("board.plate_gap=3.5:4", "needs a unit")):
        with pytest.raises(ConfigError, match=reason):
            parse_factor(text)


def test_sobol_indices_of_the_ishigami_function_are_its_known_ones():
    # y = sin x1 + 7 sin² x2 + 0.1 x3⁴ sin x1 on [-π, π]³ (Ishigami & Homma 1990): S1 = 0.3139,
    # 0.4424, 0 and ST = 0.5576, 0.4424, 0.2437, in closed form. galton's sampler and index
    # computation, fed the function instead of DEM ensembles, must give them.
    from SALib.test_functions import Ishigami

    from galton.studies.observables import OBSERVABLES
    from galton.studies.sensitivity import _indices, sample_points

    factors = [Factor(f"x{i}", -np.pi, np.pi) for i in (1, 2, 3)]
    points = sample_points(factors, "sobol", 1024, 0)
    outputs = np.repeat(Ishigami.evaluate(points)[:, None], len(OBSERVABLES), axis=1)
    indices = _indices(factors, "sobol", points, outputs, 0).isel(observable=0)
    np.testing.assert_allclose(indices.S1.values, [0.3139, 0.4424, 0.0], atol=0.03)
    np.testing.assert_allclose(indices.ST.values, [0.5576, 0.4424, 0.2437], atol=0.03)
    assert list(indices["rank"].values) == [1, 2, 3]
    assert np.all(indices.S1_conf.values < 0.1)


def test_sobol_apportions_the_variance_to_the_planted_dominant_parameter():
    factors = [parse_factor("pins.tangential_restitution=0.3:0.5"), parse_factor("pins.restitution=0.3:0.95")]
    indices = run_sensitivity("njit-90", factors, method="sobol", samples=8, drops=16, overrides=SMALL)
    assert indices.sizes["point"] == 32  # N (k + 2)
    for observable in ("residence_time_mean_s", "vy_mean_m_s"):
        row = indices.sel(observable=observable)
        dominant, rival = (row.sel(factor=f) for f in ("pins.restitution", "pins.tangential_restitution"))
        assert int(dominant["rank"]) == 1 and float(dominant.ST) > 0.7 and float(dominant.S1) > 0.7
        assert float(rival.ST) < 0.3


def test_a_range_that_leaves_physics_is_refused_before_running(tmp_path):
    with pytest.raises(ConfigError, match="pins.restitution"):
        run_sensitivity("njit-90", [parse_factor("pins.restitution=0.5:1.5")], samples=2, drops=8,
                        overrides=SMALL, folder=tmp_path / "s")
    assert not (tmp_path / "s").exists()


def test_morris_ranks_a_planted_dominant_parameter_first_and_resumes(tmp_path):
    # The walls are never reached on this board: their friction cannot matter; the pins'
    # restitution over 0.3-0.95 sets how far and how long the ball bounces; their β₀ over a
    # narrow 0.3-0.5 matters, but less: a rival with a real, smaller effect.
    factors = [parse_factor("walls.friction=0.1:0.8"), parse_factor("pins.tangential_restitution=0.3:0.5"),
               parse_factor("pins.restitution=0.3:0.95")]
    folder = tmp_path / "study"
    whole = run_sensitivity("njit-90", factors, samples=4, drops=16, overrides=SMALL, folder=folder)
    assert whole.sizes["point"] == 16  # r (k + 1)
    for observable in whole.observable.values:
        assert float(whole.mu_star.sel(observable=observable, factor="walls.friction")) == 0.0
    for observable in ("residence_time_mean_s", "vy_mean_m_s"):
        row = whole.sel(observable=observable)
        assert int(row["rank"].sel(factor="pins.restitution")) == 1
        assert int(row["rank"].sel(factor="pins.tangential_restitution")) == 2
        rival, dominant = (float(row.mu_star.sel(factor=f)) for f in ("pins.tangential_restitution",
                                                                       "pins.restitution"))
        assert 0.0 < rival < dominant / 3
    # Cut the log after 5 points (the 6th half written), as a kill would; resume redoes the rest.
    log = folder / "evaluations.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:5]) + lines[5][:10])
    resumed = run_sensitivity("njit-90", factors, samples=4, drops=16, overrides=SMALL, folder=folder)
    np.testing.assert_array_equal(resumed.outputs.values, whole.outputs.values)
    assert len(log.read_text().splitlines()) == 16
    with pytest.raises(ConfigError, match="another study"):
        run_sensitivity("njit-90", factors, samples=4, drops=17, overrides=SMALL, folder=folder)
    assert json.loads((folder / "points.json").read_text())["drops"] == 16


#: A board long enough for the observables to depend smoothly on the pins' restitution.
SMOOTH = {"board.rows": 30, "board.width": "10 cm"}


def _synthetic_measurements(names, planted, seed=7, drops=200):
    """galton itself at ``planted`` settings, another seed and more drops than the trials;
    its statistical errors are the measurement uncertainties."""
    config = load_config("njit-90", {**SMOOTH, **planted})
    values, errors = dem_observables(config, drops, seed)
    return [Measurement(name, QUANTITIES[name][0], values[QUANTITIES[name][0]], errors[QUANTITIES[name][0]])
            for name in names]


def test_dem_calibration_recovers_a_planted_parameter_and_names_the_free_one(tmp_path):
    planted = 0.8
    measurements = _synthetic_measurements(("residence_time", "exit_std"), {"pins.restitution": planted})
    # The walls are never reached: their friction is left free by any measurement here.
    factors = [parse_factor("pins.restitution=0.5:0.95"), parse_factor("walls.friction=0.1:0.8")]
    result = calibrate_dem("njit-90", factors, measurements, trials=14, drops=60, seed=0, overrides=SMOOTH,
                           folder=tmp_path / "cal")
    wide, narrow = result["intervals_95"]["pins.restitution"], result["intervals"]["pins.restitution"]
    assert wide["low"] <= planted <= wide["high"] and not wide["unconstrained"] and not wide["pushed"]
    assert wide["high"] - wide["low"] < 0.4 * (0.95 - 0.5)  # an interval, not the range
    assert wide["low"] <= narrow["low"] <= result["median"]["pins.restitution"] <= narrow["high"] <= wide["high"]
    assert abs(result["best"]["pins.restitution"] - planted) < 0.08
    walls = result["intervals_95"]["walls.friction"]
    assert walls["unconstrained"] and walls["high"] - walls["low"] > 0.8 * 0.7
    fixed = [d for d in result["directions"] if d["kind"] == "fixed"]
    free = [d for d in result["directions"] if d["kind"] == "free"]
    assert len(fixed) == len(free) == 1
    assert abs(fixed[0]["vector"]["pins.restitution"]) > 0.9 and abs(free[0]["vector"]["walls.friction"]) > 0.9
    # the residuals printed are the confirmation run's, at the estimate, with 4x the drops
    config = load_config("njit-90", {**SMOOTH, **{f.key: result["best"][f.key] for f in factors}})
    values, errors = dem_observables(config, 240, 0)
    for m in measurements:
        entry = result["quantities"][m.name]
        assert entry["simulated"] == values[m.key] and entry["simulated_stderr"] == errors[m.key]
        assert entry["residual_sigma"] == pytest.approx((values[m.key] - m.value) / np.hypot(m.uncertainty,
                                                                                              errors[m.key]))
        assert abs(entry["residual_sigma"]) < 3
    # new trials were placed where the posterior is: the later waves land in its 95 % interval
    # far more often than the space-filling first wave does
    inside = {first: np.mean([wide["low"] <= t["pins.restitution"] <= wide["high"] for t in result["trials"]
                              if (t["wave"] == 0) == first]) for first in (True, False)}
    assert inside[False] >= 0.5 and inside[False] > 1.5 * inside[True]
    # resumable: asking for more trials runs only the new ones, keeping the old
    more = calibrate_dem("njit-90", factors, measurements, trials=16, drops=60, seed=0, overrides=SMOOTH,
                         folder=tmp_path / "cal")
    assert len(more["trials"]) == 16 and more["trials"][:14] == result["trials"]


def test_predictions_cover_a_planted_truth():
    # A posterior around the planted restitution; the truth is galton there with another seed.
    planted = 0.8
    points = np.random.default_rng(1).normal(planted, 0.01, size=(4, 1))
    prediction = predict("njit-90", [("pins.restitution", "")], points, drops=80, seed=0, overrides=SMOOTH)
    truth = _synthetic_measurements(("residence_time", "exit_std", "radial_slope"), {"pins.restitution": planted})
    verdicts = judge(prediction, truth)
    assert set(verdicts) == {"residence_time", "exit_std", "radial_slope"}
    for name, verdict in verdicts.items():
        assert verdict["inside95"] and abs(verdict["z"]) < 3, name
    entry = prediction["quantities"]["residence_time"]
    assert entry["low95"] < entry["low68"] < entry["median"] < entry["high68"] < entry["high95"]
    assert entry["high95"] - entry["low95"] < 0.2 * entry["median"]  # an interval, not a shrug
    for name in ("vx", "D_msd", "D_vacf"):  # what no calibration fits, predicted from the histories
        assert prediction["quantities"][name]["median"] is not None
    shares = np.array(prediction["histogram"]["median"])
    assert shares.sum() == pytest.approx(1.0, abs=0.2) and np.all(np.array(prediction["histogram"]["low95"])
                                                                  <= shares)
    # a prediction that misses is said to miss
    wrong = [Measurement("residence_time", "residence_time_mean_s", 2 * entry["median"], 0.01)]
    assert not judge(prediction, wrong)["residence_time"]["inside95"]


def test_measured_file_reads_units_and_refuses_mistakes(tmp_path):
    path = tmp_path / "measured.toml"
    path.write_text('name = "test"\n[quantities]\nresidence_time = { value = "7.9 s", uncertainty = "200 ms" }\n'
                    'exit_std = { value = "2.7 cm" }\nD_variance = { value = "0.45 cm^2/s", uncertainty = "0.03 cm^2/s" }\n')
    info, measured = load_measured(path)
    assert info["name"] == "test"
    by_name = {m.name: m for m in measured}
    assert by_name["residence_time"].uncertainty == pytest.approx(0.2)
    assert by_name["exit_std"].value == pytest.approx(0.027) and by_name["exit_std"].uncertainty == 0.0
    assert by_name["D_variance"].value == pytest.approx(0.45e-4)
    for text, reason in (('[quantities]\nresidence_tme = { value = "7 s" }', "did you mean 'residence_time'"),
                         ('[quantities]\nexit_std = { value = "2.7" }', "needs a unit"),
                         ('[quantities]\nexit_std = { value = "2.7 s" }', "not a length"),
                         ('[quantities]\nexit_std = "2.7 cm"', "write { value"),
                         ('name = "x"', "missing")):
        path.write_text(text)
        with pytest.raises(ConfigError, match=reason):
            load_measured(path)
    # V_x is signed (a drift to the left); the other quantities are not
    path.write_text('[quantities]\nvx = { value = "-0.077 cm/s", uncertainty = "0.05 cm/s" }\n')
    (vx,) = load_measured(path)[1]
    assert vx.value == pytest.approx(-7.7e-4) and vx.uncertainty == pytest.approx(5e-4)
    path.write_text('[quantities]\nvy = { value = "-5.49 cm/s" }\n')
    with pytest.raises(ConfigError, match="must be positive"):
        load_measured(path)


def test_example_measured_file_in_docs_is_valid():
    from pathlib import Path

    info, measured = load_measured(Path(__file__).parents[1] / "docs" / "measured-example.toml")
    assert info["source"] and len(measured) >= 3
    info, measured = load_measured(Path(__file__).parents[1] / "docs" / "measured-oshman-2002.toml")
    by_name = {m.name: m for m in measured}
    assert "Oshman" in info["source"] and "no uncertainties reported" in info["source"]
    assert by_name["vx"].value == pytest.approx(-7.7e-4) and by_name["residence_time"].value == pytest.approx(7.218)
    assert by_name["radial_slope"].value == pytest.approx(48.61e-4) and by_name["D_radial"].value == pytest.approx(1.68e-4)
    assert by_name["vy"].value == pytest.approx(0.0549)
