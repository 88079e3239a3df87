"""The analyses of a run from its batches in memory equal those of the stored run."""

import subprocess
import sys
import warnings

import numpy as np
import pytest
import xarray as xr

import galton
from conftest import interrupt_the_first_batch
from galton.analysis import analyze
from galton.analysis.correlation import per_series, per_series_direct
from galton.analysis.diffusion import msd_diffusion, vacf_diffusion
from galton.analysis.streaming import HistoryLags
from galton.dem.runner import RunInterrupted, run_dem
from galton.io import is_consolidated, load_ensemble, save_ensemble


@pytest.fixture(scope="module")
def board():
    # Short histories, a few drops cut by the time limit: the exited mask matters.
    return galton.load_config("njit-90", {"board.rows": 16, "board.width": "8 cm", "dem.time_limit": "1.1 s"})


def _numbers(summary):
    return {key: value for key, value in summary.items() if isinstance(value, (int, float))}


def test_streamed_analysis_is_the_stored_runs_bit_for_bit(board, tmp_path):
    lags = HistoryLags()
    ds = run_dem(board, drops=40, seed=3, batch_size=6, store=tmp_path / "e.zarr", on_batch=lags.add_batch)
    assert 0 < int(ds.exited.sum()) < 40  # both kinds of drop are in it
    lags.start()  # computed in a thread, as `galton run` does beside its tables
    streamed, streamed_curves = analyze(ds, lags=lags)
    stored, stored_curves = analyze(load_ensemble(tmp_path / "e.zarr"))  # read back, a stored batch at a time
    assert _numbers(streamed) == _numbers(stored)
    assert "D_msd_m2_s" in streamed and "D_vacf_m2_s" in streamed
    np.testing.assert_array_equal(streamed_curves["msd"].msd, stored_curves["msd"].msd)
    np.testing.assert_array_equal(streamed_curves["vacf"].vacf, stored_curves["vacf"].vacf)
    # and, to rounding, the analysis of the whole histories at once, as before batches
    exited = ds.exited.values
    whole_msd = msd_diffusion(ds.x.values[exited], float(ds.attrs["sample_interval_s"]))
    whole_vacf = vacf_diffusion(ds.vx.values[exited], float(ds.attrs["sample_interval_s"]))
    assert streamed["D_msd_m2_s"] == pytest.approx(whole_msd.diffusion, rel=1e-10)
    assert streamed["D_msd_stderr_m2_s"] == pytest.approx(whole_msd.diffusion_stderr, rel=1e-10)
    assert streamed["D_vacf_m2_s"] == pytest.approx(whole_vacf.diffusion, rel=1e-10)
    assert streamed["correlation_time_s"] == pytest.approx(whole_vacf.correlation_time, rel=1e-10)


def test_a_resumed_run_reads_the_earlier_sessions_batches(board, tmp_path, monkeypatch):
    import galton.dem.runner as runner

    whole = run_dem(board, drops=18, seed=5, batch_size=6, store=tmp_path / "whole.zarr")
    original = interrupt_the_first_batch(monkeypatch)
    with pytest.raises(RunInterrupted):
        run_dem(board, drops=18, seed=5, batch_size=6, store=tmp_path / "cut.zarr")
    monkeypatch.setattr(runner, "simulate", original)
    lags = HistoryLags()
    resumed = run_dem(board, drops=18, seed=5, batch_size=6, store=tmp_path / "cut.zarr", resume=True,
                      on_batch=lags.add_batch)
    assert len(lags.gathered()[0]) < int(resumed.exited.sum())  # the first batch was not handed over
    assert _numbers(analyze(resumed, lags=lags)[0]) == _numbers(analyze(whole)[0])


def test_lags_of_other_drops_are_refused(board, tmp_path):
    lags = HistoryLags()
    ds = run_dem(board, drops=12, seed=3, batch_size=6, store=tmp_path / "e.zarr", on_batch=lags.add_batch)
    other = HistoryLags()
    other.add(0, ds.x.values[:6], ds.vx.values[:6], ds.n_samples.values[:6], np.ones(6, dtype=bool))
    with pytest.raises(ValueError, match="other drops"):
        analyze(ds, lags=other)


def test_blocked_lag_sums_equal_the_definition():
    rng = np.random.default_rng(4)
    lengths = rng.integers(1, 60, size=37)
    values = np.full((37, 60), np.nan)
    for row, n in enumerate(lengths):
        values[row, :n] = np.cumsum(rng.normal(size=n))
    for kind in ("msd", "acf"):
        direct = per_series_direct(values, lengths, kind)
        for chunk in (1, 5, 64):
            np.testing.assert_allclose(per_series(values, lengths, kind, chunk=chunk), direct, rtol=1e-9, atol=1e-9)


def test_a_finished_store_opens_quickly_and_quietly(board, tmp_path, reference):
    run_dem(board, drops=4, seed=0, store=tmp_path / "e.zarr")
    map_run = galton.run_map(reference.board, reference.release, galton.MapParams(c=0.0076, drops=20))
    save_ensemble(map_run, tmp_path / "m.zarr")
    for store in ("e.zarr", "m.zarr"):
        assert is_consolidated(tmp_path / store)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # "Failed to open Zarr store with consolidated metadata" would raise
            assert xr.open_zarr(tmp_path / store).sizes["drop_id"] in (4, 20)


def test_help_loads_no_numerical_library():
    code = ("import sys; from galton.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'numba', 'pint', 'xarray', 'scipy', 'matplotlib') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout.strip() == "[]"


def test_the_run_starts_without_waiting_for_the_analyses_libraries(tmp_path):
    # The analyses' and figures' libraries (SciPy's statistics, matplotlib) load in a thread
    # while the kernel runs: a main thread that imported them (or waited for that thread's
    # import) before the simulation would add their 1.5 s to the command. Reading the
    # finished store back must not import dask.distributed either (0.24 s, no cluster).
    code = f"""
import sys
import galton.dem.runner as runner
from galton.cli import main
seen = {{}}
def run_dem(*args, **kwargs):
    seen.update((name, name in sys.modules) for name in ("galton.report", "scipy.stats", "matplotlib"))
    return original(*args, **kwargs)
original, runner.run_dem = runner.run_dem, run_dem
status = main(["run", "--drops", "2", "--no-progress", "--out", {str(tmp_path / "run")!r}])
print(status, sorted(name for name, loaded in seen.items() if loaded), "distributed" in sys.modules)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert done.stdout.split("\n")[-2] == "0 [] False", done.stderr


def test_convergence_subsets_take_rows_of_one_reading(board, tmp_path):
    from galton.studies.convergence import convergence, ergodicity_of_run, history_lags

    ds = run_dem(board, drops=120, seed=3, batch_size=12, store=tmp_path / "e.zarr")
    lags = history_lags(ds)
    shared = convergence(ds, lags=lags)
    order = np.flatnonzero(ds.exited.values)
    for n in shared.drops.values:
        fresh, _ = analyze(ds.isel(drop_id=order[:n]))  # a subset analysed on its own, as before
        for name, key in (("D_msd", "D_msd_m2_s"), ("D_vacf", "D_vacf_m2_s")):
            assert float(shared[name].sel(drops=n)) == pytest.approx(fresh[key], rel=1e-10), (name, n)
    with_lags, without = ergodicity_of_run(ds, lags=lags), ergodicity_of_run(ds)
    assert with_lags.ratio == pytest.approx(without.ratio, rel=1e-10)
    with pytest.raises(ValueError, match="did not exit"):
        lags.subset(np.flatnonzero(~ds.exited.values)[:1])
