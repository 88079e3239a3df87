"""Replaying a finished run from its own record, and saying whether it came out the same.

A run's ensemble keeps everything that fixes its numbers: the whole config, the drop count,
the seed, the batch size and the versions of galton, Python and the numeric libraries.
"""

import json
from pathlib import Path

import numpy as np

from .config import config_from_toml
from .io import save_ensemble, software_versions

#: Per-drop records of how long things took: they differ from run to run by nature.
TIMINGS = ("compute_time",)

#: Drops compared at a time, so that long histories are never all in memory.
COMPARE_BLOCK = 100


def replay(original, out, progress=False):
    """Run again a stored ensemble into ``out`` and compare the two.

    Parameters
    ----------
    original : xarray.Dataset
        A finished run's ensemble, from :func:`galton.io.open_finished_run`.
    out : Path
        An empty folder for the replayed ``ensemble.zarr``.
    progress : bool
        Show the DEM progress bar.

    Returns
    -------
    dict
        ``identical`` (bool: every per-drop result and history equal bit for bit),
        ``differences`` (per differing variable: drops that differ and the largest absolute
        difference, in the variable's SI unit), ``versions`` (software whose version differs
        from the recorded one: recorded, now), ``drops``, ``seed``, ``model``.
    """
    out = Path(out)
    model = original.attrs["model"]
    config = config_from_toml(original.attrs["config_toml"], name=original.attrs.get("config_name", ""))
    seed, drops = int(original.attrs["seed"]), original.sizes["drop_id"]
    if model == "dem":
        from .dem.runner import run_dem

        chunks = original.completed.encoding.get("chunks") or (50,)
        replayed = run_dem(config, drops=drops, seed=seed, store=out / "ensemble.zarr", batch_size=int(chunks[0]),
                           progress=progress)
    else:
        import dataclasses

        from .map.runner import run_map

        params = dataclasses.replace(config.map, drops=drops, seed=seed)
        replayed = run_map(config.board, config.release, params, trajectories="trajectory" in original)
        replayed.attrs.update(original.attrs)
        save_ensemble(replayed, out / "ensemble.zarr")
    differences = compare_ensembles(original, replayed)
    recorded = json.loads(original.attrs.get("software_versions", "{}"))
    now = json.loads(software_versions())
    versions = {name: (recorded.get(name), version) for name, version in now.items() if recorded.get(name) != version}
    return {"identical": not differences, "differences": differences, "versions": versions, "drops": drops,
            "seed": seed, "model": model}


def compare_ensembles(first, second):
    """Variables of two ensembles that are not bit-identical (timings aside).

    Returns
    -------
    dict
        Per differing variable: ``drops`` (how many drops differ; every drop when the shapes
        differ) and ``largest`` (largest absolute difference, NaN where not comparable).
    """
    import dask
    import dask.local

    # Read block by block in this thread: once in about five runs of the fault test, dask's
    # thread pool and Zarr's event loop waited on each other here for good.
    with dask.config.set(scheduler=dask.local.get_sync):  # by function: a name imports dask.distributed
        return _differences(first, second)


def _differences(first, second):
    differences = {}
    for name in first.data_vars:
        if name in TIMINGS:
            continue
        if name not in second.data_vars or first[name].shape != second[name].shape:
            differences[name] = {"drops": first.sizes["drop_id"], "largest": float("nan")}
            continue
        differing, largest = 0, 0.0
        for start in range(0, first.sizes["drop_id"], COMPARE_BLOCK):
            block = slice(start, start + COMPARE_BLOCK)
            a = np.asarray(first[name].isel(drop_id=block).values)
            b = np.asarray(second[name].isel(drop_id=block).values)
            unequal = _bits(a) != _bits(b)
            per_drop = unequal.reshape(len(unequal), -1).any(axis=1) if unequal.ndim else unequal
            differing += int(np.count_nonzero(per_drop))
            if unequal.any() and np.issubdtype(a.dtype, np.number):
                with np.errstate(invalid="ignore"):
                    gap = np.abs(a.astype(float) - b.astype(float))[unequal]
                largest = max(largest, float(np.nanmax(gap)) if np.isfinite(gap).any() else float("nan"))
        if differing:
            differences[name] = {"drops": differing, "largest": largest}
    return differences


def _bits(values):
    """The values' bytes as integers, so that equal means bit-identical (NaN equal to NaN,
    0.0 unequal to -0.0)."""
    values = np.ascontiguousarray(values)
    if values.dtype.kind == "f":
        return values.view(f"u{values.dtype.itemsize}")
    return values
