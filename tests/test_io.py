import json

import numpy as np
import xarray as xr

from galton import MapParams, run_map
from galton.io import load_ensemble, read_summary, save_ensemble, write_exit_csv, write_summary


def test_summary_is_plain_json_with_nan_as_null(tmp_path):
    path = tmp_path / "summary.json"
    write_summary({"a": np.float32(1.5), "n": np.int64(3), "bad": float("nan"), "v": np.array([1.0, 2.0]),
                   "flag": np.bool_(True), "nested": {"x": np.float64(2.0)}}, path)
    assert json.loads(path.read_text()) == {"a": 1.5, "n": 3, "bad": None, "v": [1.0, 2.0], "flag": True,
                                            "nested": {"x": 2.0}}
    assert read_summary(path)["n"] == 3 and read_summary(tmp_path / "none.json") == {}


def test_map_ensemble_round_trips_through_zarr_and_csv(tmp_path, reference):
    ds = run_map(reference.board, reference.release, MapParams(c=0.0076, drops=50), trajectories=True)
    save_ensemble(ds, tmp_path / "e.zarr")
    back = load_ensemble(tmp_path / "e.zarr")
    xr.testing.assert_identical(ds.load(), back.load())
    write_exit_csv(ds, tmp_path / "exits.csv")
    table = np.loadtxt(tmp_path / "exits.csv", delimiter=",", skiprows=1)
    assert table.shape == (50, 5)
    np.testing.assert_allclose(table[:, 2], ds.exit_x.values, rtol=1e-8)


def test_dem_histories_read_back_nan_after_each_end(tmp_path):
    ds = xr.Dataset({"x": (("drop_id", "sample"), np.zeros((2, 4), dtype=np.float32)),
                     "n_samples": ("drop_id", np.array([2, 4]))}, attrs={"model": "dem"})
    save_ensemble(ds, tmp_path / "d.zarr")  # zeros where a Zarr fill value might stand
    back = load_ensemble(tmp_path / "d.zarr").x.values
    assert np.isnan(back[0, 2:]).all() and np.isfinite(back[0, :2]).all() and np.isfinite(back[1]).all()


def test_a_runner_store_reads_nan_past_each_end_unmasked(tmp_path, monkeypatch):
    # The DEM runner's store says its histories are NaN past each end, so loading skips the
    # mask; what it reads is what the masked read gives, bit for bit.
    import galton
    from galton import io
    from galton.dem.runner import run_dem

    config = galton.load_config("njit-90", {"board.rows": 4, "board.width": "3 cm"})
    run_dem(config, drops=6, seed=1, store=tmp_path / "e.zarr", batch_size=3)
    unmasked = load_ensemble(tmp_path / "e.zarr")
    lengths = unmasked.n_samples.values
    assert unmasked.x.attrs[io.PAST_END] == "NaN" and lengths.min() < lengths.max()
    monkeypatch.setattr(io, "PAST_END", "another attribute")  # as an older store reads
    masked = load_ensemble(tmp_path / "e.zarr")
    for name in ("x", "vy", "wz"):
        np.testing.assert_array_equal(unmasked[name].values, masked[name].values)
    x = unmasked.x.values
    for drop, length in enumerate(lengths):
        assert np.isfinite(x[drop, :length]).all() and np.isnan(x[drop, length:]).all()


def test_settings_round_trip_through_toml():
    import tomllib

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from galton.config import PRESETS, preset_settings
    from galton.io import settings_to_toml

    for name in PRESETS:
        assert tomllib.loads(settings_to_toml(preset_settings(name))) == preset_settings(name)
    values = st.one_of(st.text(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=False, allow_infinity=False),
                       st.booleans())
    keys = st.text(min_size=1, max_size=8)

    @settings(max_examples=100, deadline=None)
    @given(st.dictionaries(keys, st.dictionaries(keys, values, max_size=4), max_size=3))
    def round_trip(nested):
        assert tomllib.loads(settings_to_toml(nested)) == nested

    round_trip()
