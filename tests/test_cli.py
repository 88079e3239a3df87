import json
import subprocess
import sys

import numpy as np
import pytest

from galton import load_config
from galton.cli import main


def galton(*args):
    """Run the real command in a subprocess; return (exit status, stdout, stderr)."""
    done = subprocess.run([sys.executable, "-m", "galton", *args], capture_output=True, text=True, timeout=600)
    return done.returncode, done.stdout, done.stderr


@pytest.mark.parametrize("args, key", [
    (["map", "--c=-0.3in"], "map.c"),
    (["map", "--c", "0in"], "map.c"),
    (["map", "--c", "0.3parsec", "--drops", "10"], "map.c"),  # a kick wider than the board
    (["map", "--sweep", "0.1in:30in:1in", "--drops", "10"], "--sweep"),
    (["map", "--c", "0.3"], "map.c"),
    (["map", "--c", "0.3 parsecz"], "map.c"),
    (["map", "--c", "0.3 kg"], "map.c"),
    (["map", "--drops", "0"], "map.drops"),
    (["map", "--sweep", "0.1in:0.9in"], "--sweep"),
    (["study", "sensitivity", "--vary", "pins.friction=0.5"], "--vary"),
    (["study", "sensitivity", "--vary", "pins.restitution=0.5:1.2"], "pins.restitution"),
    (["study", "sensitivity", "--vary", "pins.friction=0:1", "--method", "sobol", "--samples", "6"], "--samples"),
    (["study", "sensitivity", "--vary", "pins.friction=0:1", "--set", "rows=3"], "--set"),
    (["run", "--preset", "njit-90", "--drops", "1", "--out", "/dev/null/x"], "--out"),
    (["calibrate", "dem", "--measured", "nowhere.toml", "--vary", "pins.friction=0:1"], "--measured"),
    (["calibrate", "dem", "--measured", "docs/measured-example.toml", "--vary", "pins.friction=0:1",
      "--trials", "1"], "--trials"),
])
def test_bad_input_is_one_line_and_exit_2(args, key):
    status, out, err = galton(*args)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith(f"galton: error: {key}")


def test_unknown_config_key_suggests(tmp_path):
    path = tmp_path / "board.toml"
    path.write_text('[board]\nrow_spaceing = "5/32 in"\n')
    status, _, err = galton("map", str(path))
    assert status == 2 and "did you mean 'board.row_spacing'" in err and len(err.strip().splitlines()) == 1


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["map", "--drops", "many"])
    assert exit_info.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", [[], ["map"], ["run"], ["analyze"], ["export"], ["preset"], ["pins"], ["study"],
                                     ["study", "sensitivity"], ["calibrate"], ["calibrate", "dem"]])
def test_help_is_complete(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "usage: galton" in text
    if command == ["map"]:
        for option in ("--c", "--drops", "--seed", "--out", "--sweep", "--preset"):
            assert option in text


def test_map_writes_every_output(tmp_path):
    out = tmp_path / "run"
    assert main(["map", "--preset", "njit-90", "--c", "0.3in", "--drops", "600", "--seed", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("drops", "rows", "c_m", "exit_mean_m", "exit_std_m", "radial_slope_m2", "regime_fraction",
                "c_bound_m", "wall_time_s"):
        assert key in summary
    assert summary["drops"] == 600 and summary["c_m"] == pytest.approx(0.3 * 0.0254)
    assert set(summary["regime_fraction"]) == {"diffusive", "periodic_bounded", "drifting"}
    assert sum(summary["regime_fraction"].values()) == pytest.approx(1.0)
    lines = (out / "exits.csv").read_text().splitlines()
    assert lines[0].startswith("drop_id,release_x_m,exit_x_m") and len(lines) == 601
    from galton.io import load_ensemble

    assert load_ensemble(out / "ensemble.zarr").sizes["drop_id"] == 600
    for name in ("exit_histogram.png", "trajectory.png", "radial.png"):
        _assert_png(out / name)


def test_map_sweep(tmp_path):
    out = tmp_path / "sweep"
    assert main(["map", "--sweep", "0.1in:0.5in:0.2in", "--drops", "300", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [round(s["c_m"] / 0.0254, 6) for s in summary["sweep"]] == [0.1, 0.3, 0.5]
    assert summary["c_bound_m"] == pytest.approx(0.2009 * 0.0254, rel=1e-3)
    _assert_png(out / "sweep.png")


def test_preset_copy_round_trips(tmp_path):
    copy = tmp_path / "mine.toml"
    assert main(["preset", "njit-70", "--copy", str(copy)]) == 0
    assert load_config(copy).board == load_config("njit-70").board


def test_pins_csv(tmp_path):
    out = tmp_path / "pins.csv"
    assert main(["pins", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "row,x_m,y_m" and 4900 <= len(lines) - 1 <= 5100


def _assert_png(path, min_size=(300, 200)):
    from PIL import Image

    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] >= min_size[0] and image.size[1] >= min_size[1]
        extrema = image.convert("L").getextrema()
        assert extrema[0] < extrema[1], "blank image"


SMALL_BOARD = """
[board]
rows = 12
width = "8 cm"
[dem]
drops = 8
time_limit = "5 s"
"""


def test_run_then_analyze(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text(SMALL_BOARD)
    out = tmp_path / "dem"
    assert main(["run", str(config), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("drops", "exited", "residence_time_mean_s", "vx_mean_m_s", "vy_mean_m_s", "exit_std_m", "wall_time_s",
                "ball_steps", "D_msd_m2_s", "D_msd_stderr_m2_s", "D_vacf_m2_s", "correlation_time_s", "D_radial_m2_s",
                "radial_slope_m2", "D_variance_m2_s", "normality", "residence_time_mean_s_ci95"):
        assert key in summary, key
    assert summary["drops"] == 8 and summary["exited"] == 8
    assert summary["residence_time_mean_s"] > summary["free_fall_time_s"]
    assert summary["vy_mean_m_s"] < summary["free_fall_speed_m_s"]
    for name in ("trajectory.png", "exit_histogram.png", "msd.png", "vacf.png", "radial.png"):
        _assert_png(out / name)
    assert (out / "trajectory_0.csv").read_text().startswith("t_s,x_m,y_m,z_m")
    assert (out / "board.vtu").read_bytes()[:200].count(b'type="UnstructuredGrid"') == 1
    assert main(["export", str(out), "--drop", "2", "--drop", "5"]) == 0
    assert (out / "trajectory_5.csv").read_text().count("\n") > 10
    import meshio

    mesh = meshio.read(out / "trajectories.vtu")
    pins = len(load_config(config).board.pin_positions())
    label = mesh.cell_data["trajectory"][0]
    assert (label == 0).sum() == pins and set(np.unique(label)) == {0, 1, 2}
    segments = mesh.cells[0].data[label == 2]  # drop 5, in order: consecutive samples joined
    assert len(segments) == (out / "trajectory_5.csv").read_text().count("\n") - 2
    np.testing.assert_array_equal(segments[1:, 0], segments[:-1, 1])
    assert main(["export", str(out), "--drop", "99"]) == 2
    # a second run into the same folder must not silently overwrite it
    assert main(["run", str(config), "--out", str(out), "--no-progress"]) == 2
    assert main(["analyze", str(out), "--fit-window", "0.1s:0.3s", "--convention", "reference"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["D_msd_fit_window_s"] == [0.1, 0.3] and again["convention"] == "reference"
    assert again["wall_time_s"] == summary["wall_time_s"]  # analysis merges, keeping the run's own numbers


def test_analyze_map_run_with_residence_time(tmp_path):
    out = tmp_path / "map"
    assert main(["map", "--drops", "300", "--out", str(out)]) == 0
    assert main(["analyze", str(out), "--residence-time", "6.7s", "--fit-window", "20:60"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["D_msd_fit_window_rows"] == [20.0, 60.0]
    assert summary["D_variance_m2_s"] == pytest.approx(summary["D_variance_m2_row"] * 100 / 6.7)


def test_analyze_refuses_a_folder_without_a_run(tmp_path):
    status, _, err = galton("analyze", str(tmp_path))
    assert status == 2 and err.startswith("galton: error: RUN_DIR")


def test_tiny_dem_ensemble_reports_what_it_can(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(SMALL_BOARD)
    out = tmp_path / "tiny"
    assert main(["run", str(config), "--drops", "3", "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exited"] == 3 and "residence_time_mean_s" in summary and "D_msd_m2_s" in summary
    assert "radial_slope_m2" not in summary  # three drops make no distribution


def test_study_sensitivity_writes_its_outputs(tmp_path):
    out = tmp_path / "sens"
    status, text, err = galton("study", "sensitivity", "--vary", "pins.restitution=0.4:0.9", "--vary",
                               "walls.friction=0.1:0.5", "--samples", "2", "--drops", "8", "--set", "board.rows=8",
                               "--set", 'board.width="6 cm"', "--out", str(out), "--no-progress")
    assert status == 0, err
    assert "residence_time_mean_s: pins.restitution > walls.friction" in text
    summary = json.loads((out / "sensitivity.json").read_text())
    assert summary["points"] == 6 and summary["indices"]["exit_std_m"]["ranking"][0] == "pins.restitution"
    assert (out / "evaluations.csv").read_text().startswith("pins.restitution,walls.friction,residence_time")
    assert len((out / "evaluations.csv").read_text().splitlines()) == 7
    _assert_png(out / "sensitivity.png")


def test_calibrate_dem_and_predict_write_their_outputs(tmp_path):
    measured = tmp_path / "measured.toml"
    measured.write_text('name = "synthetic"\nsource = "galton"\n[quantities]\n'
                        'residence_time = { value = "0.75 s", uncertainty = "0.02 s" }\n'
                        'vx = { value = "-0.077 cm/s", uncertainty = "0.05 cm/s" }\n')
    out = tmp_path / "cal"
    status, text, err = galton("calibrate", "dem", "--measured", str(measured), "--vary", "pins.restitution=0.3:0.95",
                               "--trials", "6", "--drops", "8", "--set", "board.rows=8", "--set",
                               'board.width="6 cm"', "--out", str(out), "--no-progress")
    assert status == 0, err
    assert text.startswith("estimate (the posterior's densest sample)") and "residence_time: measured 0.75" in text
    assert "not fitted: vx" in text  # a signed quantity reads, and is left for the predictions
    result = json.loads((out / "calibration.json").read_text())
    assert result["measured"]["name"] == "synthetic" and "pins.restitution" in result["intervals_95"]
    assert result["confirmation"]["drops"] == 32 and "posterior_samples" not in result
    assert len((out / "trials.csv").read_text().splitlines()) == 7
    _assert_png(out / "calibration.png")
    status, _, err = galton("calibrate", "dem", "--measured", str(measured), "--fit", "vy", "--vary",
                            "pins.restitution=0.3:0.95", "--out", str(tmp_path / "other"))
    assert status == 2 and err.startswith("galton: error: --fit") and not (tmp_path / "other").exists()
    prediction = tmp_path / "pred"
    status, text, err = galton("predict", str(out), "--samples", "2", "--drops", "10", "--measured", str(measured),
                               "--out", str(prediction), "--no-progress")
    assert status == 0, err
    assert "residence_time:" in text and "vx:" in text and "measured -0.077: z = " in text
    summary = json.loads((prediction / "prediction.json").read_text())
    assert summary["board"] == "njit-90" and len(summary["draws"]) == 2
    assert {d["params"]["pins.restitution"] for d in summary["draws"]} <= {float(v) for v in
                                                                         _posterior_values(out / "posterior.nc")}
    assert summary["draws"][0]["drops"] == 10 and set(summary["measured"]) == {"residence_time", "vx"}
    _assert_png(prediction / "prediction.png")


def _posterior_values(path):
    import xarray as xr

    with xr.open_dataset(path) as posterior:
        return posterior.samples.values[:, 0].tolist()


def test_a_folder_holds_one_run_of_one_kind_and_one_command_at_a_time(tmp_path):
    out = tmp_path / "run"
    assert main(["map", "--drops", "20", "--out", str(out)]) == 0
    status, _, err = galton("map", "--sweep", "0.2in:0.3in:0.1in", "--drops", "10", "--out", str(out))
    assert status == 2 and "holds a map run" in err and len(err.strip().splitlines()) == 1
    status, _, err = galton("run", "--drops", "2", "--out", str(out))
    assert status == 2 and "holds a map run" in err
    assert (out / "ensemble.zarr").exists() and main(["analyze", str(out)]) == 0
    from filelock import FileLock

    with FileLock(str(out / ".galton.lock")):  # as a concurrent galton command holds it
        status, _, err = galton("map", "--drops", "20", "--out", str(out))
    assert status == 2 and "another galton command is writing into this folder" in err


@pytest.mark.parametrize("args, key", [
    (["analyze", "RUN", "--vacf-cutoff=-1s"], "--vacf-cutoff"),
    (["analyze", "RUN", "--vacf-cutoff", "0s"], "--vacf-cutoff"),
    (["analyze", "RUN", "--vacf-cutoff", "nan s"], "--vacf-cutoff"),
    (["analyze", "RUN", "--bin-width", "0cm"], "--bin-width"),
    (["map", "--residence-time=-6.7s"], "--residence-time"),
    (["map", "--c", "nan in"], "map.c"),
])
def test_analysis_options_that_would_give_wrong_numbers_are_refused(tmp_path, capsys, args, key):
    run = tmp_path / "run"
    assert main(["map", "--drops", "20", "--out", str(run)]) == 0
    capsys.readouterr()
    status = main([str(run) if a == "RUN" else a for a in args])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith(f"galton: error: {key}") and len(err.strip().splitlines()) == 1


def test_a_histogram_finer_than_any_run_can_fill_is_refused_before_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(["run", "--drops", "4", "--bin-width", "1 nm", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "bins over the board's width; at most 100000" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("offset", ["1 m", "nan m", "inf m"])
def test_a_release_off_the_board_is_refused(offset):
    from galton.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        load_config("njit-90", {"release.offset": offset})
    assert str(info.value).startswith("release.offset")


def test_preset_copy_never_overwrites_without_force(tmp_path):
    target = tmp_path / "mine.toml"
    target.write_text("# my edits\n")
    assert main(["preset", "njit-70", "--copy", str(target)]) == 2
    assert target.read_text() == "# my edits\n"
    assert main(["preset", "njit-70", "--copy", str(target), "--force"]) == 0
    assert "angle = \"70 deg\"" in target.read_text()


def test_an_unwritable_output_is_one_line(tmp_path):
    status, _, err = galton("pins", "--out", str(tmp_path / "missing" / "pins.csv"))
    assert status == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("toml, args", [
    ("", ["map", "--drops", "7"]),
    ('[release]\noffset = "0 m"\n', ["map", "--drops", "20"]),
    ("[board]\nrows = 1\n", ["map", "--drops", "20"]),
    ("[board]\nrows = 2\n", ["run", "--drops", "3", "--no-progress"]),
    ('[dem]\ntime_limit = "0.05 s"\n', ["run", "--drops", "2", "--no-progress"]),
    ('[dem]\nsample_interval = "5 s"\n', ["run", "--drops", "2", "--no-progress"]),
    ("", ["map", "--sweep", "0.2in:0.3in:0.1in", "--drops", "2"]),
])
def test_small_or_degenerate_requests_compute_what_they_can(tmp_path, toml, args):
    config = tmp_path / "c.toml"
    config.write_text(toml or "[map]\n")
    out = tmp_path / "out"
    assert main([args[0], str(config), *args[1:], "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "skipped" in summary  # what could not be computed, and why


@pytest.mark.parametrize("args, key", [
    (["map", "--seed", str(2**64)], "map.seed"),
    (["run", "--seed", str(2**64), "--drops", "2"], "dem.seed"),
    (["map", "--drops", str(10**12)], "map.drops"),
])
def test_absurd_magnitudes_are_refused_before_anything_is_made(tmp_path, args, key):
    out = tmp_path / "never"
    status, _, err = galton(*args, "--out", str(out))
    assert status == 2 and err.startswith(f"galton: error: {key}") and not out.exists()


@pytest.mark.parametrize("board, key", [('width = "1e9 m"', "board.width"), ("rows = 1000000000", "board.rows")])
@pytest.mark.parametrize("command", ["run", "map", "pins"])
def test_absurd_boards_are_refused_with_the_memory_they_need(tmp_path, board, key, command):
    config = tmp_path / "huge.toml"
    config.write_text(f"[board]\n{board}\n")
    out = tmp_path / "never"
    status, _, err = galton(command, str(config), "--out", str(out))
    assert status == 2 and err.startswith(f"galton: error: {key}") and "GiB of memory" in err and not out.exists()


def test_a_damaged_store_is_refused_and_resume_redoes_its_batches(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 10\nwidth = "8 cm"\n')
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    for out in (whole, cut):
        assert main(["run", str(config), "--drops", "6", "--batch-size", "2", "--out", str(out), "--no-progress"]) == 0
    (cut / "ensemble.zarr" / "exited" / "c" / "1").unlink()  # one chunk of `exited` lost
    status, _, err = galton("analyze", str(cut))
    assert status == 2 and "drops 2-3 no longer match their checksums" in err and "--resume" in err
    status, _, err = galton("run", str(config), "--drops", "6", "--batch-size", "3", "--out", str(cut), "--resume")
    assert status == 2 and "--batch-size = 3: the stored run used 2" in err
    # without --batch-size, a resume takes the stored run's (a new run's default is another)
    assert main(["run", str(config), "--drops", "6", "--out", str(cut), "--resume", "--no-progress"]) == 0
    first, again = (json.loads((out / "summary.json").read_text()) for out in (whole, cut))
    for key in ("exit_std_m", "D_msd_m2_s", "residence_time_mean_s", "ball_steps"):
        assert first[key] == again[key]
    (cut / "ensemble.zarr" / "x" / "zarr.json").unlink()  # a history array's metadata lost ...
    assert galton("analyze", str(cut))[0] == 0  # ... is kept in the root's consolidated copy too
    root = cut / "ensemble.zarr" / "zarr.json"
    root.write_text(json.dumps({k: v for k, v in json.loads(root.read_text()).items() if k != "consolidated_metadata"}))
    status, _, err = galton("analyze", str(cut))  # both copies lost
    assert status == 2 and "x cannot be read" in err
    status, _, err = galton("run", str(config), "--drops", "6", "--batch-size", "2", "--out", str(cut), "--resume")
    assert status == 2 and len(err.strip().splitlines()) == 1 and "x cannot be read" in err  # refused, one line
    (cut / "ensemble.zarr" / "zarr.json").unlink()  # the store's own metadata lost: as if cut short while made
    status, _, err = galton("analyze", str(cut))
    assert status == 2 and len(err.strip().splitlines()) == 1 and "cut short" in err
    status, _, err = galton("run", str(config), "--drops", "6", "--batch-size", "2", "--seed", "4", "--out",
                            str(whole), "--resume")
    assert status == 2 and "seed = 0, this one 4" in err


def test_two_runs_into_one_folder_at_once_one_is_refused_the_other_intact(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 20\nwidth = "10 cm"\n')
    out = tmp_path / "shared"
    command = [sys.executable, "-m", "galton", "run", str(config), "--drops", "40", "--batch-size", "5",
               "--no-progress", "--out", str(out)]
    runs = [subprocess.Popen([*command, "--seed", str(seed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for seed in (3, 5)]
    results = [(run.wait(timeout=600), run.stderr.read()) for run in runs]
    statuses = sorted(status for status, _ in results)
    assert statuses == [0, 2], results
    refusal = next(err for status, err in results if status == 2)
    assert len(refusal.strip().splitlines()) == 1
    assert "another galton command" in refusal or "holds a run already" in refusal
    from galton import run_dem
    from galton.io import open_checked

    winner = 3 if results[0][0] == 0 else 5
    ds = open_checked(out / "ensemble.zarr", "RUN_DIR")
    assert int(ds.attrs["seed"]) == winner and bool(ds.completed.all())
    alone = run_dem(load_config(config), drops=40, seed=winner, batch_size=5, histories=False)
    assert (ds.exit_x.values == alone.exit_x.values).all()  # nothing of the other seed mixed in


def test_map_tables_are_written_on_request_only_for_large_ensembles(tmp_path, monkeypatch):
    from galton import report

    monkeypatch.setattr(report, "MAX_TABLE_ROWS", 100)
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 10\n')
    for tables, written in (("auto", False), ("yes", True)):
        out = tmp_path / tables
        assert main(["map", str(config), "--drops", "200", "--tables", tables, "--out", str(out)]) == 0
        assert (out / "exits.csv").exists() is written
    summary = json.loads((tmp_path / "auto" / "summary.json").read_text())
    assert "ensemble.zarr holds the same numbers" in summary["exits_csv"]


def test_drops_trapped_against_a_wall_are_counted_and_said(tmp_path):
    # The 3 cm board at 70°: its wall pockets are reported before the run, and the drops that
    # end in them are counted by where they stopped, on the run's last line and in the summary.
    config = tmp_path / "narrow.toml"
    config.write_text('[board]\nwidth = "3 cm"\nrows = 30\nangle = "70 deg"\nwall_pins = false\n'
                      '[release]\nz = "back-plate"\nspin = "0 rad/s"\n[dem]\ntime_limit = "4 s"\n')
    out = tmp_path / "run"
    status, text, err = galton("run", str(config), "--drops", "40", "--out", str(out), "--no-progress")
    assert status == 0, err
    assert "galton: warning: board.width = 3 cm: the outermost pins of odd rows stand 3.094 mm" in err
    assert "avoids it" in err
    summary = json.loads((out / "summary.json").read_text())
    where = summary["not_exited_where"]
    assert where["at_wall"] > 0 and sum(where.values()) == summary["drops"] - summary["exited"]
    assert f"{where['at_wall']} at wall" in text.splitlines()[-1]
    assert "still on the board at the 4 s limit" in text.splitlines()[-1]


@pytest.mark.parametrize("given", [None, "1"])
def test_the_command_sets_its_process_defaults_and_keeps_the_users(given):
    # NumPy without huge-page requests, one OpenBLAS thread and a collector every 10 000
    # objects, set before NumPy loads; a user's own NUMPY_MADVISE_HUGEPAGE wins.
    import os

    probe = ("import sys, galton.cli, galton.__main__ as entry\n"
             "def report(argv):\n"
             "    import gc, os\n"
             "    from numpy._core.multiarray import _get_madvise_hugepage\n"
             "    print(_get_madvise_hugepage(), os.environ['OPENBLAS_NUM_THREADS'], gc.get_threshold()[0])\n"
             "    return 0\n"
             "galton.cli.main = report\n"
             "sys.exit(entry.main([]))\n")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMPY_MADVISE_HUGEPAGE", "OPENBLAS_NUM_THREADS")}
    if given:
        env["NUMPY_MADVISE_HUGEPAGE"] = given
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    huge, threads, threshold = done.stdout.split()
    assert huge == ("True" if given else "False") and threads == "1" and threshold == "10000"
