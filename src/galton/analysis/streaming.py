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
        self._batches = {}  # first drop -> (drop ids, lengths, x, v_x) of its exited drops
        self._spans = {}  # first drop -> drops of the batch, exited or not
        self._done = {}  # first drop -> (msd, vacf), once computed
        self._gathered = None  # what gathered() last returned, until a batch is added
        self._worker = None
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
        kept = (first_drop + np.flatnonzero(exited), lengths,
                np.asarray(x)[exited, :width].astype(np.float32, copy=False),
                np.asarray(vx)[exited, :width].astype(np.float32, copy=False))
        with self._lock:
            self._batches[int(first_drop)] = kept
            self._spans[int(first_drop)] = len(exited)
            self._done.pop(int(first_drop), None)
            self._gathered = None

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
            spans = dict(self._spans)
        for start in range(0, size, batch):
            stop = min(size, start + batch)
            if any(first <= start and stop <= first + count for first, count in spans.items()):
                continue
            part = ds[["x", "vx", "n_samples", "exited"]].isel(drop_id=slice(start, stop))
            longest = int(part.n_samples.max()) if part.sizes["drop_id"] else 0
            part = part.isel(sample=slice(0, max(longest, 1))).load()
            self.add(start, part.x.values, part.vx.values, part.n_samples.values, part.exited.values)

    def subset(self, positions):
        """The lag functions of the exited drops at ``positions`` (indices into this
        ensemble, in the order given), as those of an ensemble of just those drops (an
        ``isel`` of it): nothing is computed again."""
        ids, lengths, msd, vacf = self.gathered()
        row_of = {int(drop): row for row, drop in enumerate(ids)}
        rows = np.array([row_of[int(p)] for p in positions if int(p) in row_of], dtype=np.int64)
        if len(rows) != len(positions):
            raise ValueError("a subset holds drops that did not exit or were not added")
        part = HistoryLags()
        width = int(lengths[rows].max(initial=1))
        if len(rows) and np.array_equal(rows, np.arange(rows[0], rows[0] + len(rows))):
            rows = slice(int(rows[0]), int(rows[0]) + len(rows))  # a block of rows (the first n drops): a view, no copy
        part._batches[0] = (np.arange(len(positions)), lengths[rows], None, None)
        part._spans[0] = len(positions)
        part._done[0] = (msd[rows, :width], vacf[rows, :width])
        return part

    def start(self):
        """Begin computing the batches' lag functions in a thread (the transforms release the
        GIL), so that the command's other work, its tables, runs beside them; :meth:`gathered`
        then waits for them."""
        self._worker = threading.Thread(target=self._gather, name="lag sums", daemon=True)
        self._worker.start()

    def positions(self):
        """x (m, float32) of every exited drop added, in drop order, NaN past each drop's end:
        the stored histories' x of those drops, without reading the store again."""
        with self._lock:
            kept = [self._batches[key] for key in sorted(self._batches)]
        return _stacked([batch[2] for batch in kept], np.float32)

    def gathered(self):
        """(drop ids, lengths, msd, vacf) of every exited drop added, in drop order; the lag
        arrays are NaN-padded to the longest."""
        if self._worker is not None:
            self._worker.join()
        return self._gather()

    def _gather(self):
        """:meth:`gathered`, computed once: each batch's lag functions are written straight into
        its rows of the two whole arrays (no per-batch arrays besides them: half the memory)."""
        with self._lock:
            if self._gathered is not None:
                return self._gathered
            keys = sorted(self._batches)
            kept = [self._batches[key] for key in keys]
            done = {key: self._done[key] for key in keys if key in self._done}
        ids = np.concatenate([batch[0] for batch in kept]) if kept else np.zeros(0, np.int64)
        lengths = np.concatenate([batch[1] for batch in kept]) if kept else np.zeros(0, np.int64)
        widths = [done[key][0].shape[1] if key in done else batch[2].shape[1] for key, batch in zip(keys, kept)]
        if len(keys) == 1 and keys[0] in done:  # a subset's one batch: no copy
            msd, vacf = done[keys[0]]
        else:
            msd, vacf = (np.full((len(ids), max(widths, default=0)), np.nan) for _ in range(2))
            row = 0
            for key, (_, batch_lengths, x, vx), width in zip(keys, kept, widths):
                rows = slice(row, row + len(batch_lengths))
                row = rows.stop
                if key in done:
                    msd[rows, :width], vacf[rows, :width] = done[key]
                    continue
                recorded = np.arange(width) < batch_lengths[:, None]
                for values, kind, out in ((x, "msd", msd), (vx, "acf", vacf)):  # zeros past each end
                    per_series(np.where(recorded, values.astype(np.float64), 0.0), batch_lengths, kind, workers=-1,
                               out=out[rows])
                done[key] = (msd[rows, :width], vacf[rows, :width])
        with self._lock:
            if len(self._batches) == len(keys):  # none added meanwhile
                self._done.update(done)
                self._gathered = (ids, lengths, msd, vacf)
        return ids, lengths, msd, vacf


def _stacked(arrays, dtype=np.float64):
    """The rows of ``arrays`` (each NaN past its series' ends) one under another, NaN-padded
    to the widest; a single array is returned as it is (a subset's one batch: no copy)."""
    if len(arrays) == 1:
        return arrays[0]
    width = max((a.shape[1] for a in arrays), default=0)
    stacked = np.full((sum(len(a) for a in arrays), width), np.nan, dtype=dtype)
    row = 0
    for a in arrays:
        stacked[row:row + len(a), :a.shape[1]] = a
        row += len(a)
    return stacked
