"""The lag functions of a DEM ensemble's histories, computed batch by batch.

``galton run`` hands each finished batch to :meth:`HistoryLags.add` while it is still in
memory (in the writer thread, as the kernel runs the next one), so the analysis never reads
the histories back from the store. A stored run is read the same way, a stored batch at a
time, by :meth:`HistoryLags.complete`: ``galton analyze`` of a finished run, and a resumed
run's batches from earlier sessions, give the same numbers bit for bit, because every batch
goes through the same arithmetic whichever way it arrives.
"""

import threading

import numpy as np

from .correlation import per_series

#: Drops read from a store at once when it gives no batch size (an in-memory ensemble).
READ_BATCH = 50


class HistoryLags:
    """Per-drop time-origin-averaged MSD of x (m²) and VACF of v_x (m²/s²), at lags of one
    sample interval, of the drops that exited, gathered from batches in any order."""

    def __init__(self):
        self._batches = {}  # first drop -> (drop ids, lengths, msd, vacf)
        self._lock = threading.Lock()

    def add(self, first_drop, x, vx, n_samples, exited):
        """Add one batch: drops ``first_drop ... first_drop + len(x) - 1``.

        Only the exited drops' recorded samples are kept (float32, as stored); their lag
        functions are computed by :meth:`gathered`, batch by batch, on every core: done here,
        in the writer thread while the kernel runs, the transforms cost twice as much.

        Parameters
        ----------
        first_drop : int
        x, vx : ndarray, shape (drops, samples)
            Histories (m, m/s); samples at or past a drop's ``n_samples`` are ignored.
        n_samples : ndarray of int, shape (drops,)
        exited : ndarray of bool, shape (drops,)
            Only these drops enter the analyses (the others were cut by the time limit).
        """
        exited = np.asarray(exited, dtype=bool)
        lengths = np.asarray(n_samples, dtype=np.int64)[exited]
        width = int(lengths.max(initial=0))
        kept = (first_drop + np.flatnonzero(exited), lengths, np.asarray(x)[exited, :width].astype(np.float32),
                np.asarray(vx)[exited, :width].astype(np.float32))
        with self._lock:
            self._batches[int(first_drop)] = kept

    def add_batch(self, batch):
        """Add a batch dataset as :func:`galton.dem.runner.run_dem` hands it over."""
        self.add(int(batch.drop_id[0]), batch.x.values, batch.vx.values, batch.n_samples.values,
                 batch.exited.values)

    def complete(self, ds):
        """Add, from ``ds`` (a DEM ensemble, typically a stored one), every batch not added
        yet, reading one stored batch of histories at a time."""
        size = int(ds.sizes["drop_id"])
        chunks = ds.x.chunks
        batch = chunks[0][0] if chunks else READ_BATCH
        with self._lock:
            seen = set(self._batches)
        for start in range(0, size, batch):
            if start in seen:
                continue
            part = ds[["x", "vx", "n_samples", "exited"]].isel(drop_id=slice(start, min(size, start + batch)))
            longest = int(part.n_samples.max()) if part.sizes["drop_id"] else 0
            part = part.isel(sample=slice(0, max(longest, 1))).load()
            self.add(start, part.x.values, part.vx.values, part.n_samples.values, part.exited.values)

    def gathered(self):
        """(drop ids, lengths, msd, vacf) of every exited drop added, in drop order; the lag
        arrays are NaN-padded to the longest."""
        with self._lock:
            entries = [self._batches[key] for key in sorted(self._batches)]
        ids = np.concatenate([entry[0] for entry in entries]) if entries else np.zeros(0, np.int64)
        lengths = np.concatenate([entry[1] for entry in entries]) if entries else np.zeros(0, np.int64)
        width = max((entry[2].shape[1] for entry in entries), default=0)
        msd, vacf = np.empty((len(ids), width)), np.empty((len(ids), width))
        row = 0
        for _, entry_lengths, x, vx in entries:
            rows = slice(row, row + len(entry_lengths))
            recorded = np.arange(x.shape[1]) < entry_lengths[:, None]
            for values, kind, out in ((x, "msd", msd), (vx, "acf", vacf)):
                series = np.where(recorded, values, np.nan).astype(float)
                out[rows, :series.shape[1]] = per_series(series, entry_lengths, kind, workers=-1)
                out[rows, series.shape[1]:] = np.nan
            row += len(entry_lengths)
        return ids, lengths, msd, vacf
