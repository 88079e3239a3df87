"""The studies of the results chapter: height, convergence and ergodicity, map calibration."""

import json

import numpy as np
import pytest

from galton import load_config
from galton.analysis import ergodicity
from galton.cli import main
from galton.studies.convergence import bootstrap_band, subset_sizes
from galton.studies.height import height_study, parse_heights
from galton.studies.map_calibration import calibrate_map, matching_windows

SMALL = {"board.rows": 20}


@pytest.mark.parametrize("c, diffusive", [("0.3 in", True), ("0.05 in", False), ("0.165 in", False)])
def test_height_study_flat_for_diffusive_c_flagged_for_trapped_or_drifting(c, diffusive):
    study = height_study("njit-90", "map", [1, 2, 3, 4], 2000, 0, {**SMALL, "map.c": c})
    assert bool(study.attrs["diffusive"]) is diffusive
    assert list(study.rows.values) == [20, 40, 60, 80]
    assert np.allclose(study.width.values, study.width.values[0] * np.sqrt([1, 2, 3, 4]))
    inside = (study.sigma2_per_height_low <= study.sigma2_per_height) & (study.sigma2_per_height <= study.sigma2_per_height_high)
    assert bool(inside.all())


def test_height_study_command_on_the_dem_reports_walls_and_resumes(tmp_path):
    out = tmp_path / "height"
    argv = ["study", "height", "--preset", "njit-90", "--model", "dem", "--heights", "1,2", "--drops", "10",
            "--set", "board.rows=6", "--set", 'board.width="5 cm"', "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    summary = json.loads((out / "height.json").read_text())
    assert [h["rows"] for h in summary["heights"]] == [6, 12]
    assert (out / "height.png").exists()
    # each height's numbers are its own ensemble's: the 1h board run alone gives them
    from galton.dem.runner import run_dem

    alone = run_dem(load_config("njit-90", {"board.rows": 6, "board.width": "5 cm"}), drops=10, seed=0,
                    histories=False)
    first = summary["heights"][0]
    assert first["drops_touching_walls"] == int((alone.wall_contacts.values > 0).sum())
    exited = alone.exited.values.astype(bool)
    assert first["exit_std"] == pytest.approx(np.std((alone.exit_x - alone.release_x).values[exited], ddof=1),
                                              rel=1e-9)
    assert summary["heights"][1]["width"] == pytest.approx(0.05 * np.sqrt(2))
    (out / "height_1.json").write_text((out / "height_1.json").read_text().replace('"multiple": 1', '"multiple": 1 '))
    stamp = (out / "height_2.json").stat().st_mtime_ns
    assert main(argv) == 0  # the finished heights are reused, not run again
    assert (out / "height_2.json").stat().st_mtime_ns == stamp


@pytest.mark.parametrize("text", ["1", "0:3", "a:b", "1,1"])
def test_height_list_is_checked(text):
    with pytest.raises(Exception, match="--heights"):
        parse_heights(text)


def test_convergence_bands_shrink_as_one_over_sqrt_n():
    rng = np.random.default_rng(4)
    walks = rng.normal(0, 1.0, (4000, 100)).sum(axis=1)  # exits of a 100-step random walk
    sizes = subset_sizes(len(walks))
    assert sizes == [10, 20, 50, 100, 200, 500, 1000, 2000, 4000]
    low, high = bootstrap_band(walks, lambda x, axis=-1: np.std(x, ddof=1, axis=axis), sizes)
    width = (high - low) * np.sqrt(sizes)
    assert np.all(np.abs(width[3:] / width[-1] - 1) < 0.25)  # width · sqrt(N) constant


def test_ergodicity_ratio_is_one_for_a_stationary_process_and_not_for_an_ageing_one():
    rng = np.random.default_rng(5)
    walks = np.cumsum(rng.normal(0, 1.0, (300, 400)), axis=1)
    stationary = ergodicity(walks)
    assert abs(stationary.ratio - 1) < 3 * stationary.ratio_stderr
    # steps that grow with time: the ensemble MSD from release curves, time averages do not see it
    ageing = ergodicity(np.cumsum(rng.normal(0, 1.0, (300, 400)) * np.arange(1, 401), axis=1))
    assert abs(ageing.ratio - 1) > 3 * ageing.ratio_stderr


def test_convergence_command_on_a_dem_run(tmp_path):
    run, out = tmp_path / "run", tmp_path / "convergence"
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 8\nwidth = "8 cm"\n')
    assert main(["run", str(config), "--drops", "24", "--out", str(run), "--no-progress"]) == 0
    assert main(["study", "convergence", str(run), "--out", str(out)]) == 0
    summary = json.loads((out / "convergence.json").read_text())
    assert [s["drops"] for s in summary["subsets"]] == [10, 20, 24]
    assert {"exit_std", "residence_time", "D_msd", "D_vacf", "D_variance"} <= set(summary["subsets"][0])
    assert (out / "ergodicity.png").exists() and (out / "convergence.png").exists()
    # the last subset is the whole run: its numbers are the run's own
    whole = json.loads((run / "summary.json").read_text())
    assert summary["subsets"][-1]["exit_std"] == pytest.approx(whole["exit_std_m"], rel=1e-9)
    assert summary["subsets"][-1]["residence_time"] == pytest.approx(whole["residence_time_mean_s"], rel=1e-9)
    assert np.isfinite(summary["ergodicity_ratio"]) and summary["ergodicity_ratio_stderr"] > 0


def test_matching_windows_finds_each_run_of_matches():
    z = np.array([-5, -1, 0.5, 3, 6, 1.5, 4, 8, -3, -6])  # within 1.96: 1, 2, 5; crosses between 7 and 8
    assert matching_windows(np.arange(len(z)), z) == [(1, 2), (5, 5), (7, 8)]


def test_map_calibration_recovers_a_planted_c_within_its_interval():
    from galton.map.model import MapParams
    from galton.map.runner import run_map

    config = load_config("njit-90", SMALL)
    planted = 0.3 * 0.0254
    target_run = run_map(config.board, config.release, MapParams(planted, 4000, seed=11))  # another seed
    exits = (target_run.exit_x - target_run.release_x).values
    sigma, error = exits.std(ddof=1), exits.std(ddof=1) / np.sqrt(2 * (len(exits) - 1))
    c_values = np.arange(0.26, 0.335, 0.01) * 0.0254
    _, result = calibrate_map(config.board, config.release, c_values, sigma, error, "sigma", 4000)
    assert result["chosen"] is not None and len(result["windows"]) == 1
    assert result["c_low95_m"] <= planted <= result["c_high95_m"]
    assert abs(result["c_m"] - planted) < 0.02 * 0.0254


def test_map_calibration_reports_two_windows_where_two_exist(tmp_path):
    out = tmp_path / "calibration"
    assert main(["calibrate", "map", "--preset", "njit-90", "--slope", "3 cm^2", "--range", "0.02in:0.9in:0.01in",
                 "--drops", "500", "--out", str(out)]) == 0
    result = json.loads((out / "map_calibration.json").read_text())
    assert len(result["windows"]) >= 2 and result["warnings"] and result["reason"]
    assert (out / "map_calibration.png").exists()


def test_reference_study_runs_every_part_then_reuses_them_and_redoes_what_changed(tmp_path):
    out = tmp_path / "reference"
    argv = ["study", "reference", "--out", str(out), "--drops", "12", "--set", "board.rows=6", "--set",
            'board.width="6 cm"']
    assert main([*argv, "--map-drops", "200", "--experiment", "docs/measured-oshman-2002.toml"]) == 0
    record = json.loads((out / "parts.json").read_text())
    assert len(record) == 15 and all(entry["finished"] for entry in record.values())
    table = json.loads((out / "comparison" / "comparison.json").read_text())
    names = [c["name"] for c in table["columns"]]
    assert names[-1] == "Oshman 2002, NJIT board at 70 deg" and table["reference"] == names[-1]
    assert {"dem-njit-90-reference", "dem-njit-70-reference", "map-njit-70"} <= set(names)
    report = (out / "report" / "report.html").read_text()
    for part in ("dem-njit-90", "dem-njit-70", "map-sweep", "height-map", "height-dem", "convergence-njit-70",
                 "calibrate-map-njit-90", "map-njit-70", "comparison"):
        assert f": {part}</a>" in report
    stamps = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("*/*.json")}
    argv += ["--experiment", "docs/measured-oshman-2002.toml"]
    assert main([*argv, "--map-drops", "300"]) == 0  # the map parts change; the DEM parts do not
    again = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("*/*.json")}
    redone = {name for name in stamps if again[name] != stamps[name]}
    assert redone == {"map-sweep", "height-map", "calibrate-map-njit-90", "calibrate-map-njit-70", "map-njit-90",
                      "map-njit-70", "comparison"}


def _pretend(argv, log):
    """A stand-in for a galton command line: writes every product a study part could look for
    into its --out folder (the map runs read a calibration's c and a DEM run's residence)."""
    from pathlib import Path

    log.append(argv)
    out = Path(argv[argv.index("--out") + 1])
    folder = out.parent if out.suffix == ".html" else out
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("summary.json", "height.json", "convergence.json", "map_calibration.json", "comparison.json"):
        (folder / name).write_text(json.dumps({"c_m": 0.0076, "residence_time_mean_s": 7.9}))
    for name in ("sweep.png", "report.html"):
        (folder / name).write_text("")
    return 0


def test_the_reference_study_in_one_process_runs_each_part_after_what_it_reads(tmp_path):
    from galton.studies.reference import reference_parts, run_reference

    log = []
    outcome = run_reference(tmp_path, lambda argv: _pretend(argv, log), drops=12, map_drops=200, say=lambda line: None,
                            beside=False)
    parts = reference_parts(12, 200, 0)
    assert [argv[argv.index("--out") + 1] for argv in log] == [
        str(tmp_path / ("report/report.html" if p.name == "report" else p.name)) for p in parts]
    assert set(outcome) == {p.name for p in parts} and not any(entry["reused"] for entry in outcome.values())
    again = run_reference(tmp_path, lambda argv: _pretend(argv, log), drops=12, map_drops=200, say=lambda line: None,
                          beside=False)
    assert len(log) == len(parts) and all(entry["reused"] for entry in again.values())
