"""Dask: a real local cluster of two worker processes on loopback gives the embedded
runner's ensembles drop for drop, loses no drop when a worker is killed, and resumes runs
started without it."""

import os
import signal
import threading

import numpy as np
import pytest

import galton
from galton.cli import main
from galton.cluster import dask_client
from galton.dem.runner import RunInterrupted, run_dem
from galton.map.model import MapParams
from galton.map.runner import run_map
from galton.studies.sweep import c_sweep

pytest.importorskip("distributed")

COMPARED = ("release_x", "exit_x", "residence_time", "exited", "pin_contacts", "wall_contacts", "n_samples", "x", "y",
            "vz", "wx")


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def small():
    return galton.load_config("njit-90", {"board.rows": 12, "board.width": "6 cm"})


def _assert_same(one, two):
    """Equal drop for drop; a store keeps every sample up to the time limit, an in-memory
    ensemble up to its longest drop, so histories compare over the common samples, NaN after."""
    for name in COMPARED:
        a, b = one[name].values, two[name].values
        if a.ndim == 2:
            common = min(a.shape[1], b.shape[1])
            assert np.isnan(a[:, common:]).all() and np.isnan(b[:, common:]).all()
            a, b = a[:, :common], b[:, :common]
        np.testing.assert_array_equal(a, b, err_msg=name)


@pytest.mark.parametrize("batch_size", [1, 7, 100])
def test_cluster_ensemble_is_the_embedded_one_drop_for_drop(client, small, batch_size):
    embedded = run_dem(small, drops=24, seed=5, batch_size=10)
    assert len(client.nthreads()) == 2
    _assert_same(embedded, run_dem(small, drops=24, seed=5, batch_size=batch_size, client=client))


def test_killed_worker_loses_no_drop(client, small, tmp_path, monkeypatch):
    import galton.dem.runner as runner

    config = galton.load_config(small.settings, {"dem.integrator": "fixed"})  # slower batches: some in flight
    embedded = run_dem(config, drops=24, seed=1, batch_size=2)
    first_written = threading.Event()
    original = runner._write_batch

    def write_and_signal(*args):
        original(*args)
        first_written.set()

    monkeypatch.setattr(runner, "_write_batch", write_and_signal)
    pids = client.run(os.getpid)
    victim_address, victim = next(iter(pids.items()))
    result = {}

    def run():
        result["ds"] = run_dem(config, drops=24, seed=1, batch_size=2, store=tmp_path / "ensemble.zarr", client=client)

    thread = threading.Thread(target=run)
    thread.start()
    assert first_written.wait(120)
    os.kill(victim, signal.SIGKILL)  # mid-run: its batches in flight are lost with it
    thread.join(300)
    assert not thread.is_alive()
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)
    ds = result["ds"]
    assert bool(ds.completed.all())
    _assert_same(embedded, ds)
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it, for the tests after this one


def test_run_interrupted_embedded_resumes_on_the_cluster(client, small, tmp_path, monkeypatch):
    import galton.dem.runner as runner

    whole = run_dem(small, drops=12, seed=2, batch_size=3)
    original = runner.compute_batch
    calls = {"n": 0}

    def interrupt_after_first(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 1:
            signal.raise_signal(signal.SIGINT)
        return original(*args, **kwargs)

    monkeypatch.setattr(runner, "compute_batch", interrupt_after_first)
    with pytest.raises(RunInterrupted) as stop:
        run_dem(small, drops=12, seed=2, batch_size=3, store=tmp_path / "cut.zarr")
    assert stop.value.done == 3
    monkeypatch.setattr(runner, "compute_batch", original)
    resumed = run_dem(small, drops=12, seed=2, batch_size=3, store=tmp_path / "cut.zarr", resume=True, client=client)
    assert bool(resumed.completed.all())
    _assert_same(whole, resumed)


def test_map_ensemble_and_c_sweep_on_the_cluster_are_the_embedded_ones(client, small):
    params = MapParams(small.map.c, 5000, 3)
    embedded = run_map(small.board, small.release, params, trajectories=True)
    spread = run_map(small.board, small.release, params, trajectories=True, batch_size=700, client=client)
    for name in ("release_x", "exit_x", "regime", "trajectory"):
        np.testing.assert_array_equal(embedded[name].values, spread[name].values)
    c_values = np.array([0.1, 0.3, 0.5]) * 0.0254
    one = c_sweep(small.board, small.release, c_values, 500, 1)
    two = c_sweep(small.board, small.release, c_values, 500, 1, client=client)
    for name in one.data_vars:
        np.testing.assert_array_equal(one[name].values, two[name].values)


def test_cli_runs_on_a_local_cluster_and_refuses_bad_cluster_options(tmp_path, capsys):
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 8\nwidth = "5 cm"\n')
    assert main(["run", str(config), "--drops", "6", "--workers", "2", "--out", str(tmp_path / "a"),
                 "--no-progress"]) == 0
    assert main(["run", str(config), "--drops", "6", "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    import xarray as xr

    _assert_same(xr.open_zarr(tmp_path / "a" / "ensemble.zarr", consolidated=False),
                 xr.open_zarr(tmp_path / "b" / "ensemble.zarr", consolidated=False))
    capsys.readouterr()
    for flags, key in ((["--workers", "0"], "--workers"), (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
                                                           "--workers"),
                       (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler")):
        out = tmp_path / f"refused{len(flags)}{key}"
        assert main(["run", str(config), "--drops", "6", "--out", str(out), *flags]) == 2
        error = capsys.readouterr().err
        assert key in error and len(error.strip().splitlines()) == 1
        assert not out.exists()


def test_a_calibration_on_the_cluster_is_the_embedded_one(client):
    # Each wave's trials go out as tasks; each trial depends on its parameters and the seed
    # alone, so the trials, the posterior and the confirmation are the embedded ones.
    from galton.measured import Measurement
    from galton.studies.calibration import calibrate_dem
    from galton.studies.factors import parse_factor

    overrides = {"board.rows": 12, "board.width": "6 cm"}
    measured = [Measurement("residence_time", "residence_time_mean_s", 0.95, 0.02)]
    factors = [parse_factor("pins.restitution=0.5:0.95")]
    here = calibrate_dem("njit-90", factors, measured, trials=6, drops=16, overrides=overrides)
    there = calibrate_dem("njit-90", factors, measured, trials=6, drops=16, overrides=overrides, client=client)
    assert there["trials"] == here["trials"] and there["best"] == here["best"]
    assert there["quantities"] == here["quantities"]


def test_a_task_that_raises_is_retried_and_one_that_keeps_raising_fails_the_run(client, tmp_path):
    from galton.cluster import TASK_RETRIES, run_points

    def flaky(value, flag, failures):
        """Raises the first ``failures`` times it runs (counted in a file), then doubles."""
        from pathlib import Path

        path = Path(flag)
        count = int(path.read_text()) if path.exists() else 0
        if count < failures:
            path.write_text(str(count + 1))
            raise RuntimeError(f"transient failure {count + 1}")
        return 2 * value

    once = tmp_path / "once"
    assert dict(run_points(flaky, [(3, str(once), 1)], client, "flaky")) == {0: 6}
    assert once.read_text() == "1"  # it did fail once, and the retry answered
    always = tmp_path / "always"
    with pytest.raises(RuntimeError, match="transient failure"):
        dict(run_points(flaky, [(3, str(always), TASK_RETRIES + 1)], client, "flaky"))
    assert always.read_text() == str(TASK_RETRIES + 1)  # tried 1 + TASK_RETRIES times, then given up
