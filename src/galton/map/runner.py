"""Running map ensembles: batches through the kernel of the chosen device, on this machine or
a Dask cluster, gathered into one dataset."""

import numpy as np
import xarray as xr

from ..geometry import board_attrs
from ..resources import check_memory
from .model import REGIMES, run_map_kernel


def check_map_memory(board, params, trajectories):
    """Refuse an ensemble whose arrays (and their analysis, about three times as much) would
    not fit in memory."""
    per_drop = 8 + 8 + 1 + (8 * board.rows if trajectories else 0)
    check_memory("map.drops", params.drops, 3 * per_drop * params.drops)


def _run_batch_into(board, release, params, start, release_x, exit_x, regime, path, device):
    """Drops ``start ... start + len(exit_x) - 1`` through the kernel of ``device``, into the
    arrays given (``path`` (0, 0) keeps no trajectories)."""
    kernel = run_map_kernel
    if device == "gpu":
        from .gpu import run_map_kernel_gpu as kernel
    kernel(params.seed, start, release.offset, board.rows, board.contact_distance, params.c, board.pin_pitch,
           board.row_offset, release_x, exit_x, regime, path)


def map_batch(board, release, params, start, stop, trajectories=False, device="cpu"):
    """Drops ``start ... stop - 1`` of a map ensemble, as a Dask task returns them.

    Returns
    -------
    tuple of ndarray
        ``release_x``, ``exit_x`` (m), ``regime`` (codes) and the trajectories, shape
        (stop - start, rows) or (0, 0).
    """
    count = stop - start
    arrays = (np.empty(count), np.empty(count), np.empty(count, dtype=np.int8),
              np.empty((count, board.rows) if trajectories else (0, 0)))
    _run_batch_into(board, release, params, start, *arrays, device)
    return arrays


def run_map(board, release, params, trajectories=False, batch_size=1_000_000, device="cpu", client=None):
    """Run a map-model ensemble on a board.

    Parameters
    ----------
    board : galton.geometry.Board
    release : galton.release.Release
        Only ``release.offset`` is used.
    params : MapParams
    trajectories : bool
        Also return every drop's position after every row.
    batch_size : int
        Drops per kernel call (per Dask task with a client); results do not depend on it.
    device : str
        "cpu" or "gpu" (:mod:`galton.map.gpu`).
    client : distributed.Client, optional
        Run the batches as tasks on this Dask cluster (see :mod:`galton.cluster`).

    Returns
    -------
    xarray.Dataset
        ``release_x`` and ``exit_x`` (drop_id; m, relative to the centre line), ``regime``
        (drop_id; codes of :data:`REGIMES`) and, if asked, ``trajectory`` (drop_id, row; m).
    """
    drops, rows = params.drops, board.rows
    check_map_memory(board, params, trajectories)
    release_x = np.empty(drops)
    exit_x = np.empty(drops)
    regime = np.empty(drops, dtype=np.int8)
    path = np.empty((drops, rows) if trajectories else (0, 0))
    spans = [(start, min(drops, start + batch_size)) for start in range(0, drops, batch_size)]
    if device == "gpu" and client is None:
        from ..resources import check_gpu

        check_gpu("--device")
    if client is None:
        for start, stop in spans:
            _run_batch_into(board, release, params, start, release_x[start:stop], exit_x[start:stop],
                            regime[start:stop], path[start:stop] if trajectories else path, device)
    else:
        from ..cluster import run_points

        arguments = [(board, release, params, *span, trajectories, device) for span in spans]
        for index, (part_release, part_exit, part_regime, part_path) in run_points(map_batch, arguments, client,
                                                                                   "map-batch"):
            start, stop = spans[index]
            release_x[start:stop], exit_x[start:stop], regime[start:stop] = part_release, part_exit, part_regime
            if trajectories:
                path[start:stop] = part_path
    data = {
        "release_x": ("drop_id", release_x, {"units": "m", "long_name": "release position from the centre line"}),
        "exit_x": ("drop_id", exit_x, {"units": "m", "long_name": "exit position from the centre line"}),
        "regime": ("drop_id", regime, {"flag_values": list(range(len(REGIMES))), "flag_meanings": " ".join(REGIMES)}),
    }
    if trajectories:
        data["trajectory"] = (("drop_id", "row"), path, {"units": "m", "long_name": "position after each row"})
    return xr.Dataset(data, coords={"drop_id": np.arange(drops), **({"row": np.arange(rows)} if trajectories else {})},
                      attrs={"model": "map", "c_m": params.c, "seed": params.seed,
                             "release_offset_m": release.offset, **board_attrs(board)})
