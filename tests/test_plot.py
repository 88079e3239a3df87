"""Every figure is drawn headless (Agg) and checked to be a non-blank image of the right size."""

import numpy as np
import pytest
from PIL import Image

from galton import MapParams, plot, run_map
from galton.analysis import exit_distribution, msd_diffusion, radial_dispersion, vacf_diffusion
from galton.studies import c_sweep


def _check(ax, path, size):
    plot.save(ax, path)
    with Image.open(path) as image:
        assert image.size == size
        grey = np.asarray(image.convert("L"), dtype=float)
    assert grey.std() > 5, "blank figure"
    assert len(ax.lines) + len(ax.collections) + len(ax.patches) > 0


@pytest.fixture(scope="module")
def walks():
    rng = np.random.default_rng(0)
    return np.cumsum(rng.normal(0, 1e-4, (50, 400)), axis=1)


def test_exit_histogram(tmp_path):
    dist = exit_distribution(np.random.default_rng(1).normal(0, 0.04, 1000))
    ax = plot.plot_exit_histogram(dist, title="test")
    assert "Gaussian" in ax.get_legend().get_texts()[1].get_text()
    _check(ax, tmp_path / "hist.png", (640, 480))


def test_msd_and_vacf(tmp_path, walks):
    _check(plot.plot_msd(msd_diffusion(walks, dt=1e-3)), tmp_path / "msd.png", (640, 480))
    _check(plot.plot_vacf(vacf_diffusion(np.diff(walks, axis=1) / 1e-3, 1e-3)), tmp_path / "vacf.png", (640, 480))


def test_radial(tmp_path, walks):
    _check(plot.plot_radial(radial_dispersion(walks[:, -1])), tmp_path / "radial.png", (640, 480))


def test_trajectory_over_pins(tmp_path, reference):
    board = reference.board
    ds = run_map(board, reference.release, MapParams(c=0.0076, drops=1), trajectories=True)
    x = ds.trajectory.values[0] + board.centre_x
    y = -np.arange(board.rows) * board.row_spacing
    ax = plot.plot_trajectory(board, x, y, label="drop 0")
    assert len(ax.collections[0].get_offsets()) > 100  # pins drawn
    _check(ax, tmp_path / "trajectory.png", (500, 800))


def test_sweep(tmp_path, reference):
    sweep = c_sweep(reference.board, reference.release, [0.002, 0.006, 0.01], drops=200)
    assert sweep.fraction_periodic_bounded.values[0] == 1.0  # below the bound: trapped
    _check(plot.plot_sweep(sweep), tmp_path / "sweep.png", (700, 400))
    _check(plot.plot_regimes(sweep), tmp_path / "regimes.png", (700, 300))
