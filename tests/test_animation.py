"""Animations, the ParaView time series and the browser viewer of finished runs."""

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from galton.animation import Renderer, Tracks, schedule, stamp_discs, tracks_of
from galton.cli import main
from galton.config import config_from_toml
from galton.io import open_finished_run


@pytest.fixture(scope="module")
def dem_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dem") / "run"
    config = folder.parent / "small.toml"
    config.write_text('[board]\nrows = 12\nwidth = "6 cm"\n')
    assert main(["run", str(config), "--drops", "12", "--batch-size", "4", "--out", str(folder), "--no-progress"]) == 0
    return folder


@pytest.fixture(scope="module")
def map_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("map") / "run"
    assert main(["map", "--drops", "30", "--out", str(folder)]) == 0
    return folder


def _board(folder):
    ds = open_finished_run(folder)
    return ds, config_from_toml(ds.attrs["config_toml"]).board


def test_tracks_follow_the_stored_histories(dem_run):
    ds, board = _board(dem_run)
    tracks = tracks_of(ds, board, 5)
    dt = float(ds.attrs["sample_interval_s"])
    n = int(ds.n_samples[2])
    times = np.full(5, np.nan)
    times[2] = 10.5 * dt  # halfway between samples 10 and 11
    x, y = tracks.at(np.where(np.isnan(times), -1.0, times))
    assert np.isnan(x[[0, 1, 3, 4]]).all()  # before their start
    expected = 0.5 * (ds.x.values[2, 10] + ds.x.values[2, 11])
    assert x[2] == pytest.approx(expected, rel=1e-6) and y[2] == pytest.approx(0.5 * (ds.y.values[2, 10] + ds.y.values[2, 11]), rel=1e-6)
    end, _ = tracks.at(np.full(5, (n - 1) * dt + 1e-9))
    assert np.isnan(end[2])  # gone once it has left
    assert tracks.exit_x[2] == pytest.approx(float(ds.exit_x[2]) + board.centre_x)


def test_the_schedule_staggers_and_ends_after_the_last_drop():
    tracks = Tracks(np.zeros((3, 11)), np.zeros((3, 11)), 0.1, np.array([11, 6, 11]), np.zeros(3), "s")
    plan = schedule(tracks, stagger=0.5, speed=2.0, fps=10)
    assert plan.release.tolist() == [0.0, 0.5, 1.0]
    assert plan.frames == int(np.ceil((2.0 / 2.0 + 1.0) * 10)) + 1  # the last drop out at 2 s of simulation
    assert plan.simulated_time(10) == pytest.approx(2.0)


def test_discs_are_stamped_where_asked():
    image = np.zeros((20, 30, 3), dtype=np.uint8)
    stamp_discs(image, np.array([5.0, np.nan, 20.5]), np.array([5.0, 3.0, 10.5]), 2.0, np.array([255, 0, 0], np.uint8))
    red = image[:, :, 0] > 0
    assert red[5, 5] and red[10, 20] and not red[0, 0] and not red[15, 10]
    assert 9 <= red[:10, :10].sum() <= 16  # about π r²


def test_frames_show_the_balls_and_the_histogram_fills(dem_run):
    ds, board = _board(dem_run)
    tracks = tracks_of(ds, board, 12)
    plan = schedule(tracks, stagger=0.05, speed=1.0, fps=10)
    renderer = Renderer(board, tracks, plan, size=(320, 240))
    first, last = renderer.frame(2), renderer.frame(plan.frames - 1)
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    ball = np.all(first == (200, 40, 40), axis=2).sum()
    bars = np.all(last == (70, 110, 180), axis=2).sum()
    assert ball > 0 and np.all(last == (200, 40, 40), axis=2).sum() == 0  # all out at the end
    assert bars > 0 and np.all(first == (70, 110, 180), axis=2).sum() == 0  # the histogram filled in
    assert renderer.counts(np.inf).sum() == int(ds.exited.sum())


@pytest.mark.parametrize("name", ["board.gif", "board.mp4"])
def test_animate_writes_a_whole_video(dem_run, name, tmp_path):
    from PIL import Image

    out = tmp_path / name
    assert main(["animate", str(dem_run), "--out", str(out), "--drops", "6", "--size", "160x120", "--fps", "8",
                 "--no-progress"]) == 0
    assert out.stat().st_size > 1000 and not list(tmp_path.glob(".*partial*"))
    if name.endswith(".gif"):
        with Image.open(out) as gif:
            assert gif.size == (160, 120) and gif.n_frames > 5
    else:
        assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_animate_refuses_bad_requests_before_writing(dem_run, tmp_path):
    for extra, key in ((["--out", str(tmp_path / "a.avi")], "--out"), (["--size", "100"], "--size"),
                       (["--drops", "0"], "--drops"), (["--speed", "-1"], "--speed"),
                       (["--stagger", "2"], "dem")):
        done = subprocess.run([sys.executable, "-m", "galton", "animate", str(dem_run), *extra], capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not list(tmp_path.iterdir())


def test_map_runs_animate_row_by_row(map_run, tmp_path):
    ds, board = _board(map_run)
    tracks = tracks_of(ds, board, 10)
    assert tracks.time_unit == "row" and tracks.x.shape == (10, board.rows + 1)
    np.testing.assert_allclose(tracks.x[:, -1], ds.exit_x.values[:10] + board.centre_x)
    assert main(["animate", str(map_run), "--out", str(tmp_path / "m.gif"), "--drops", "5", "--speed", "200",
                 "--no-progress"]) == 0


def test_the_paraview_time_series_lists_every_step(dem_run, tmp_path):
    out = tmp_path / "drops.pvd"
    assert main(["animate", str(dem_run), "--out", str(out), "--drops", "4", "--step", "0.1s"]) == 0
    steps = ElementTree.parse(out).getroot().find("Collection").findall("DataSet")
    assert len(steps) > 5
    times = [float(step.get("timestep")) for step in steps]
    assert times == sorted(times) and times[1] == pytest.approx(0.1)
    import meshio

    mesh = meshio.read(out.parent / steps[1].get("file"))
    assert 1 <= len(mesh.points) <= 4 and set(mesh.point_data["drop"]) <= {0, 1, 2, 3}


def test_the_viewer_plays_and_a_drop_can_be_picked(dem_run, tmp_path):
    out = tmp_path / "viewer.html"
    assert main(["view", str(dem_run), "--out", str(out)]) == 0
    text = out.read_text()
    assert "http" not in text.replace("http://www.w3.org", "") and "__DATA__" not in text
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium here (Debian: apt-get install chromium); .ci/run installs it")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=4000", "--enable-logging=stderr"]
    done = subprocess.run([browser, *flags, "--dump-dom", out.as_uri() + "#selftest"], capture_output=True, text=True,
                          timeout=120)
    start = done.stdout.index('<pre id="selftest">') + len('<pre id="selftest">')
    report = json.loads(done.stdout[start:done.stdout.index("</pre>", start)].replace("&quot;", '"'))
    assert report["errors"] == [] and "Uncaught" not in done.stderr
    assert report["after"] - report["before"] > 0.5  # the clock advanced while playing (1 s at 1x)
    assert report["target"] >= 0 and report["chosen"] == report["target"]  # the drop under the click was picked
    assert report["drops"] == 12 and report["shownAtEnd"] == 0  # every drop has left the board


def test_the_report_links_a_runs_viewer(dem_run, tmp_path):
    assert main(["view", str(dem_run)]) == 0
    report = tmp_path / "pages" / "report.html"
    assert main(["report", str(dem_run), "--out", str(report)]) == 0
    text = report.read_text()
    start = text.index('href="', text.index("play, scrub and pick")) + len('href="')
    target = text[start:text.index('"', start)]
    assert (report.parent / target).resolve() == (dem_run / "viewer.html").resolve()


def test_an_interrupted_animation_leaves_no_file(dem_run, tmp_path, monkeypatch):
    import galton.animation as animation

    original = animation.Renderer.frame

    def interrupted(self, k):
        if k == 3:
            raise KeyboardInterrupt  # Ctrl-C while the frames are written
        return original(self, k)

    monkeypatch.setattr(animation.Renderer, "frame", interrupted)
    for name in ("cut.mp4", "cut.gif"):
        assert main(["animate", str(dem_run), "--out", str(tmp_path / name), "--drops", "4", "--size", "160x120",
                     "--no-progress"]) == 130
    assert list(tmp_path.iterdir()) == []
