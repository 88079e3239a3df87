"""Running DEM ensembles: initial states, batches, streaming to Zarr, resume.

Drop i's release offset comes from the counter-based stream (seed, i), so an ensemble is
the same whatever the batch size, the thread count, or how often it was interrupted.
"""

import dataclasses
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np
import xarray as xr

from .. import __version__
from ..choices import HYBRIDS
from ..errors import ConfigError
from ..cluster import run_points
from ..geometry import board_attrs
from ..io import (PAST_END, atomic_output, batch_checksum, consolidate_store, damaged_batches, load_ensemble,
                  open_checked, settings_to_toml, software_versions)
from ..resources import check_memory
from ..rng import MAX_SEED, SPIN_COUNTERS, Z_COUNTER, release_offsets, uniform_draws
from ..state import STATE
from .kernel import simulate_drops
from .params import SURFACES

#: Samples per Zarr chunk along time. A chunk costs a fixed overhead to write, so few large
#: ones (a batch's drops x 5000 samples) write 1500 histories in a third of the time that
#: chunks of 1000 samples took here; a drop's history is read a batch at a time anyway.
HISTORY_CHUNK = 5000
#: Zstandard at level 1: 15 % faster to write than the default level, as small.
HISTORY_CODEC_LEVEL = 1
#: Drops a batch of a new run (and a Zarr chunk along drops) unless asked otherwise:
#: ``galton run`` on njit-90 took 6.4 s (median of 5) at 100 against 6.9 s at 50, whose more
#: and smaller writes held up the kernel, and more at 200 and 300 (longer tails of the
#: batch's slowest drops). Results do not depend on it.
BATCH_SIZE = 100


def kernel_arguments(board, params, gravity=None):
    """Board and material scalars packed as the kernel's ``geometry`` and ``material`` arrays.

    Parameters
    ----------
    board : Board
    params : DemParams
    gravity : array_like of 3 floats, optional
        Gravity in board coordinates (m/s²); default ``board.gravity()``.

    Returns
    -------
    (ndarray, ndarray, ndarray, float)
        geometry (16,), material (6,), the surface table (4, 8) (see
        :meth:`DemParams.surface_table`) and the exit height y (m).
    """
    radius = 0.5 * board.particle_diameter
    k_even, k_odd = board.row_pin_range(0), board.row_pin_range(1)
    geometry = np.array([board.row_spacing, board.pin_pitch, board.row_offset, board.rows, board.centre_x,
                         board.width, board.plate_gap, radius, board.contact_distance, *k_even, *k_odd,
                         board.pin_z if board.pin_shape == "sphere" else np.nan, *_wall_pin_bits(board)],
                        dtype=float)
    g = board.gravity() if gravity is None else np.asarray(gravity, dtype=float)
    inertia = 0.4 * params.mass * radius**2
    material = np.array([params.mass, params.stiffness, inertia, *g], dtype=float)
    exit_y = -board.height - board.contact_distance
    return geometry, material, params.surface_table(), exit_y


def _wall_pin_bits(board):
    """(left, right): which row parities have a half pin on that wall, bit 0 even rows, bit 1 odd."""
    sides = [board.wall_pin_sides(parity) for parity in (0, 1)]
    return tuple(sum(int(sides[parity][side]) << parity for parity in (0, 1)) for side in (0, 1))


def initial_states(board, release, seed, first_drop, count):
    """Release states of drops ``first_drop ... first_drop + count - 1``, shape (count, 9).

    At rest, a gap ``release.height`` above the first row's centre pin, offset uniformly
    within ±``release.offset`` of the centre line; at mid-gap, resting on the back plate or
    uniform over the clearance between the plates; spinning at up to ``release.spin``
    (isotropic direction, magnitude uniform). Each number comes from the drop's own counter
    of its stream (:mod:`galton.rng`), so a drop's release never depends on the others.
    """
    states = np.zeros((count, len(STATE)))
    offsets = release_offsets(seed, first_drop, count, release.offset, np.empty(count))
    states[:, 0] = board.centre_x + offsets
    states[:, 1] = board.contact_distance + release.height
    radius = 0.5 * board.particle_diameter
    if release.z == "mid-gap":
        states[:, 2] = 0.5 * board.plate_gap
    elif release.z == "back-plate":
        states[:, 2] = radius
    else:
        clearance = board.plate_gap - 2.0 * radius
        states[:, 2] = radius + clearance * uniform_draws(seed, first_drop, count, Z_COUNTER, np.empty(count))
    if release.spin > 0.0:
        polar, turn, fraction = (uniform_draws(seed, first_drop, count, counter, np.empty(count))
                                 for counter in SPIN_COUNTERS)
        cos_polar, azimuth = 2.0 * polar - 1.0, 2.0 * np.pi * turn
        sin_polar = np.sqrt(1.0 - cos_polar**2)
        speed = release.spin * fraction
        states[:, 6] = speed * sin_polar * np.cos(azimuth)
        states[:, 7] = speed * sin_polar * np.sin(azimuth)
        states[:, 8] = speed * cos_polar
    return states


def simulate(board, params, initial, gravity=None, time_limit=None, histories=True, skip_free_flight=True,
             integrator=None, device=None, history=None):
    """Run the kernel on given initial states (one batch, in memory).

    Parameters
    ----------
    board : Board
    params : DemParams
    initial : ndarray, shape (n, 9)
        Start states (m, m/s, rad/s).
    gravity : array_like, optional
        Override of the board's gravity (m/s²), e.g. zero for collision tests.
    time_limit : float, optional
        Override of ``params.time_limit`` (s).
    histories : bool
        Record sampled histories (else only per-drop results).
    skip_free_flight : bool
        Skip the contact search in provably contact-free flight (same results, faster);
        False searches at every step, the reference the optimisation is tested against.
        Only the fixed-step integrator uses it.
    integrator : str, optional
        Override of ``params.integrator`` (one of :data:`galton.choices.INTEGRATORS`).
    device : str, optional
        Override of ``params.device`` ("cpu" or "gpu"; see :mod:`galton.dem.gpu`).
    history : ndarray, optional
        A float32 array of at least (n, 9, samples) to record into (the kernel's layout: a
        row per variable), e.g. one reused from batch to batch (:class:`HistoryBuffers`);
        default a new one.

    Returns
    -------
    dict of ndarray
        ``history`` (n, samples, 9) float32 (a view of the kernel's array), ``final_state``
        (n, 9), ``steps``, ``samples``, ``pin_contacts``, ``wall_contacts`` (n,) int64,
        ``exited`` (n,) bool.
    """
    initial = np.ascontiguousarray(initial, dtype=float).reshape(-1, len(STATE))
    geometry, material, surface, exit_y = kernel_arguments(board, params, gravity)
    max_steps, max_samples = _lengths(params, time_limit)
    max_samples = max_samples if histories else 1
    n = len(initial)
    shape = (n, len(STATE), max_samples)
    out = {
        "history": np.empty(shape, dtype=np.float32) if history is None else history[:n, :, :max_samples],
        "final_state": np.empty((n, len(STATE))),
        "steps": np.empty(n, dtype=np.int64),
        "samples": np.empty(n, dtype=np.int64),
        "pin_contacts": np.empty(n, dtype=np.int64),
        "wall_contacts": np.empty(n, dtype=np.int64),
        "exited": np.empty(n, dtype=np.bool_),
    }
    integrator = integrator or params.integrator
    hybrid, slide = integrator in HYBRIDS, integrator == "hybrid-sliding"
    if (device or params.device) == "gpu":
        from ..resources import check_gpu

        check_gpu()
        from .gpu import simulate_drops_gpu

        simulate_drops_gpu(initial, geometry, material, surface, params.time_step, params.steps_per_sample, max_steps,
                           exit_y, hybrid, slide, out)
        return _samples_last(out)
    previous = numba.set_parallel_chunksize(1)  # drops differ in length: hand them out one by one
    try:
        simulate_drops(initial, geometry, material, surface, params.time_step, params.steps_per_sample, max_steps, exit_y,
                       skip_free_flight, hybrid, slide, out["history"], out["final_state"], out["steps"], out["samples"], out["pin_contacts"],
                       out["wall_contacts"], out["exited"])
    finally:
        numba.set_parallel_chunksize(previous)
    return _samples_last(out)


def _samples_last(out):
    """``out`` with its histories seen as (drop, sample, variable), as they are analysed."""
    return {**out, "history": out["history"].transpose(0, 2, 1)}


def _batch_dataset(board, params, first_drop, initial, result, compute_time):
    drop = np.arange(first_drop, first_drop + len(initial))
    residence = result["steps"] * params.time_step
    data = {
        "compute_time": ("drop_id", np.full(len(initial), compute_time / len(initial)),
                         {"units": "s", "long_name": "share of its batch's kernel wall time"}),
        "release_x": ("drop_id", initial[:, 0] - board.centre_x, {"units": "m", "long_name": "release x from the centre line"}),
        "exit_x": ("drop_id", result["final_state"][:, 0] - board.centre_x,
                   {"units": "m", "long_name": "x from the centre line at exit (at the time limit if not exited)"}),
        "residence_time": ("drop_id", residence, {"units": "s", "long_name": "time to exit (the time limit if not exited)"}),
        "exited": ("drop_id", result["exited"], {"long_name": "left the board before the time limit"}),
        "pin_contacts": ("drop_id", result["pin_contacts"], {"long_name": "pin collisions"}),
        "wall_contacts": ("drop_id", result["wall_contacts"], {"long_name": "side-wall collisions"}),
        "steps": ("drop_id", result["steps"],
                  {"long_name": "time steps of dt the drop lasted (the hybrid integrator steps only its contacts)"}),
        "n_samples": ("drop_id", result["samples"], {"long_name": "history samples recorded"}),
    }
    units = {"x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s", "wx": "rad/s", "wy": "rad/s",
             "wz": "rad/s"}
    for j, name in enumerate(STATE):
        data[name] = (("drop_id", "sample"), result["history"][:, :, j], {"units": units[name]})
    batch = xr.Dataset(data, coords={"drop_id": drop})
    batch["batch_checksum"] = ("drop_id", np.full(len(initial), batch_checksum(batch), dtype=np.int64),
                               {"long_name": "checksum of the batch's per-drop results (damage check)"})
    return batch


def ensemble_attrs(config, drops, seed):
    """Provenance attributes of a DEM ensemble: full config, version, board and parameters."""
    params = config.dem
    attrs = {"model": "dem", "galton_version": __version__, "software_versions": software_versions(),
             "config_name": config.name,
             "config_toml": settings_to_toml(config.settings), "drops": int(drops), "seed": int(seed),
             "sample_interval_s": params.sample_interval, "time_step_s": params.time_step,
             "time_limit_s": params.time_limit, "release_offset_m": config.release.offset,
             "release_height_m": config.release.height, "release_z": config.release.z,
             "release_spin_rad_s": config.release.spin, **board_attrs(config.board)}
    for field in dataclasses.fields(params):
        if field.name not in SURFACES:
            attrs[f"dem_{field.name}"] = getattr(params, field.name)
    for name, material in params.surfaces.items():
        for key, value in dataclasses.asdict(material).items():
            attrs[f"dem_{name}_{key}"] = value
        attrs[f"dem_{name}_tangential_stiffness"] = params.tangential_stiffness(name)
    attrs["dem_collision_time_s"] = params.collision_time
    return attrs


class _Interrupt:
    """SIGINT sets a flag, so the batch in flight finishes and is saved; a second one aborts."""

    def __init__(self, enabled=True):
        self.requested = False
        self.enabled = enabled

    def __enter__(self):
        # Only the main thread may take signals; run from another thread, Ctrl-C is the caller's.
        self.enabled = self.enabled and threading.current_thread() is threading.main_thread()
        if self.enabled:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:  # the handler the run replaced raises it (and may note it)
            (self._previous if callable(self._previous) else signal.default_int_handler)(signum, frame)
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        if self.enabled:
            signal.signal(signal.SIGINT, self._previous)


class RunInterrupted(Exception):
    """The run stopped at a user's interrupt; every finished drop is on disk."""

    def __init__(self, done, total, store):
        self.done, self.total, self.store = done, total, store
        if done == total:  # the interrupt came during the last batch: the run is whole
            super().__init__(f"interrupted: all {total} drops saved in {store}, not analysed; "
                             f"`galton analyze {Path(store).parent}` analyses them")
        else:
            super().__init__(f"interrupted: {done} of {total} drops saved in {store}; "
                             "run the same command again with --resume to complete it")


def _lengths(params, time_limit=None):
    """(most steps, most history samples) of a drop under ``time_limit`` (default the params')."""
    limit = params.time_limit if time_limit is None else time_limit
    max_steps = int(np.ceil(limit / params.time_step - 1e-9))
    return max_steps, max_steps // params.steps_per_sample + 1


class HistoryBuffers:
    """History arrays handed out in turn, so that a run's batches reuse two of them: a batch's
    histories are a fresh 108 MB array on njit-90 (100 drops), and the operating system's zeroing of its
    pages on first touch cost the kernel 40 % of its time here. A batch's buffer comes round
    again two batches later, once its batch is written (the run waits for that first)."""

    def __init__(self, count=2):
        self._arrays = [None] * count
        self._turn = 0

    def next(self, shape):
        """A float32 array of ``shape`` (its contents undefined), the least recently given."""
        slot = self._turn % len(self._arrays)
        self._turn += 1
        if self._arrays[slot] is None or self._arrays[slot].shape != shape:
            self._arrays[slot] = np.empty(shape, dtype=np.float32)
        return self._arrays[slot]


def compute_batch(board, params, release, seed, start, stop, histories=True, buffers=None):
    """Drops ``start ... stop - 1`` of an ensemble, run and packed as one batch (a Dask task
    on a cluster; a step of the loop otherwise).

    Returns
    -------
    xarray.Dataset
        The batch's per-drop results and histories (dims drop_id, sample), with each drop's
        share of the kernel's wall time in ``compute_time`` (s). With ``buffers``
        (:class:`HistoryBuffers`), the histories live in one of its arrays, valid until it
        is handed out again.
    """
    initial = initial_states(board, release, seed, start, stop - start)
    history = None
    if buffers is not None and histories:
        history = buffers.next((stop - start, len(STATE), _lengths(params)[1]))
    started = time.perf_counter()
    result = simulate(board, params, initial, histories=histories, history=history)
    return _batch_dataset(board, params, start, initial, result, time.perf_counter() - started)


def run_dem(config, drops=None, seed=None, store=None, resume=False, batch_size=None, progress=False,
            histories=True, client=None, on_batch=None):
    """Run a DEM ensemble (the project's main job).

    Parameters
    ----------
    config : Config
        From :func:`galton.load_config`.
    drops, seed : int, optional
        Override ``config.dem_drops`` / ``config.dem_seed``.
    store : str or Path, optional
        Zarr store to stream results into, batch by batch (histories never all held in
        memory); an existing store is replaced unless ``resume``. Without it the whole
        ensemble is kept in memory.
    resume : bool
        Continue an interrupted run in ``store``; the result equals an uninterrupted run.
    batch_size : int, optional
        Drops per parallel batch (and per Zarr chunk); results do not depend on it. Default:
        the stored run's when resuming one, else :data:`BATCH_SIZE`.
    progress : bool
        Show a progress bar (drops done, ETA) on stderr.
    histories : bool
        Record the sampled time histories.
    client : distributed.Client, optional
        Run the batches as tasks on this Dask cluster (see :mod:`galton.cluster`); this
        process writes the store. The ensemble is the same drop for drop.
    on_batch : callable, optional
        Called with each finished batch (an xarray.Dataset over its drops) while it is in
        memory: with a store, once it is stored, in the writer thread (so alongside the
        kernel's next batch); e.g. :meth:`galton.analysis.streaming.HistoryLags.add_batch`. Batches that
        a resume finds done are not handed over.

    Returns
    -------
    xarray.Dataset
        Per drop: ``release_x``, ``exit_x`` (m, from the centre line), ``residence_time`` (s),
        ``exited``, ``pin_contacts``, ``wall_contacts``, ``steps``, ``n_samples``; over (drop_id, sample): ``x`` ...
        ``wz`` (float32, NaN after a drop's end); coordinate ``time`` (s); ``compute_time``
        (s, each drop's share of its batch's kernel time). Attributes ``wall_time_s`` (their
        sum: the simulation's time over every session of a resumed run) and
        ``session_wall_time_s`` (this call's). With a store, the dataset is opened lazily.

    Raises
    ------
    RunInterrupted
        After Ctrl-C with a store, once the batch in flight is saved (without a store,
        Ctrl-C raises KeyboardInterrupt as usual).
    """
    drops = config.dem_drops if drops is None else int(drops)
    seed = config.dem_seed if seed is None else int(seed)
    if drops < 1:
        raise ConfigError("dem.drops", drops, "must be positive")
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError("dem.seed", seed, "must be a whole number from 0 to 2**63 - 1")
    if batch_size is not None and batch_size < 1:
        raise ConfigError("--batch-size", batch_size, "must be positive")
    check_ensemble_memory(drops)
    params = config.dem
    if params.device == "gpu" and client is None:  # on a cluster, the workers' GPUs count
        from ..resources import check_gpu

        check_gpu()
    max_samples = params.max_samples if histories else 1
    attrs = ensemble_attrs(config, drops, seed)
    done = np.zeros(drops, dtype=bool)
    store = None if store is None else Path(store)
    resuming = store is not None and resume and store.exists()
    if batch_size is None and not resuming:  # a resume takes the stored run's
        batch_size = BATCH_SIZE
    if store is not None:
        if resuming:
            done, batch_size = _check_resumable(store, attrs, batch_size)
        else:  # made whole under a temporary name: a kill mid-creation leaves no half store
            with atomic_output(store) as temporary:
                _create_store(temporary, drops, max_samples, batch_size, attrs, params.sample_interval)
        arrays = _open_for_writing(store)
    spans = [(start, min(drops, start + batch_size)) for start in range(0, drops, batch_size)]
    spans = [(start, stop) for start, stop in spans if not done[start:stop].all()]
    pieces = []
    bar = _progress_bar(drops, int(done.sum()), progress)
    started = time.perf_counter()
    # One writer thread stores batch k while the kernel (which releases the GIL) runs k + 1.
    with _Interrupt(enabled=store is not None) as interrupt, ThreadPoolExecutor(max_workers=1) as writer:
        pending = None
        # In order here; on a cluster as batches finish, two per worker in flight (histories are large).
        # Stored batches reuse two history arrays here; kept in memory (or on a cluster) each has its own.
        buffers = HistoryBuffers(2) if store is not None and client is None else None
        batches = run_points(compute_batch, [(config.board, params, config.release, seed, *span, histories, buffers)
                                             for span in spans], client, "dem-batch", per_worker=2,
                             stop=lambda: interrupt.requested)
        for index, batch in batches:
            start, stop = spans[index]
            if store is None:
                # each kept only as long as its longest drop: a batch's buffer spans the time limit
                pieces.append(batch.isel(sample=slice(0, max(1, int(batch.n_samples.max())))).copy(deep=True))
                if on_batch is not None:
                    on_batch(batch)
                done[start:stop] = True
                bar.update(stop - start)
                continue
            if pending is not None:
                _finish(pending, done, bar)
            pending = (writer.submit(_write_batch, arrays, batch, start, stop, on_batch), start, stop)
        if pending is not None:
            _finish(pending, done, bar)
    if not done.all():
        bar.close()
        raise RunInterrupted(int(done.sum()), drops, store)
    bar.close()
    wall = time.perf_counter() - started
    if store is None:
        longest = max(piece.sizes["sample"] for piece in pieces)
        pieces = [piece.pad(sample=(0, longest - piece.sizes["sample"])) for piece in pieces]  # NaN after the ends
        ds = xr.concat(sorted(pieces, key=lambda piece: int(piece.drop_id[0])), dim="drop_id")
        ds = ds.assign_coords(time=("sample", np.arange(ds.sizes["sample"]) * params.sample_interval, {"units": "s"}))
        ds.attrs.update(attrs)
    else:
        consolidate_store(store)
        if interrupt.requested:  # asked to stop as the last batch ran: stop, with the run whole
            raise RunInterrupted(drops, drops, store)
        ds = load_ensemble(store)
    # The simulation's wall time, over every session of a resumed run: each finished batch
    # keeps its own kernel time, so a resume adds only the batches it ran.
    ds.attrs["wall_time_s"] = float(ds.compute_time.sum())
    ds.attrs["session_wall_time_s"] = wall
    return ds


#: Memory a drop's results take, with the copies the analyses make of them (bytes).
BYTES_PER_DROP = 400


def check_ensemble_memory(drops):
    """Refuse (ConfigError on ``dem.drops``) an ensemble whose per-drop results and their
    analysis would not fit in this machine's memory."""
    check_memory("dem.drops", drops, BYTES_PER_DROP * drops)


def _open_for_writing(store):
    """The store's arrays, opened once for the run's batch writes: {name: zarr.AsyncArray}.

    Every chunk is written, without Zarr's test of whether it holds only the fill value:
    a batch's region spans only the samples its drops used, so none does, and the test
    (a chunk of NaN made and compared with each) took 7 % of the writing's time here."""
    import zarr

    group = zarr.open_group(str(store), mode="r+")
    return {name: array.async_array.with_config({"write_empty_chunks": True}) for name, array in group.arrays()}


def _write_batch(arrays, batch, start, stop, on_batch=None):
    """Store one batch's drops (with their checksum): only the sample range they used, then
    their completed flags; then hand the batch to ``on_batch``.

    Every region is written in one call of Zarr's event loop, concurrently: one call per
    variable (as xarray's region writes make) waited on that loop once each, which, with
    the kernel's threads on every core, cost more than the writing itself here. A history
    is written a chunk at a time, each handed over whole: Zarr encodes such a chunk as it
    is given, but copies each chunk of a larger region into a new chunk of NaN first."""
    import asyncio

    from zarr.core.sync import sync

    used = min(-(-int(batch.n_samples.max()) // HISTORY_CHUNK) * HISTORY_CHUNK, batch.sizes["sample"])
    regions = []
    for name, variable in batch.data_vars.items():
        if variable.dims == ("drop_id",):
            regions.append((name, (slice(start, stop),), np.ascontiguousarray(variable.values)))
            continue
        for first in range(0, used, HISTORY_CHUNK):
            samples = slice(first, min(first + HISTORY_CHUNK, used))
            regions.append((name, (slice(start, stop), samples), np.ascontiguousarray(variable.values[:, samples])))

    async def write(regions):
        await asyncio.gather(*(arrays[name].setitem(where, values) for name, where, values in regions))

    sync(write(regions))
    # Marked complete only once its data are on disk: resume trusts this flag.
    sync(write([("completed", (slice(start, stop),), np.ones(stop - start, dtype=bool))]))
    if on_batch is not None:
        on_batch(batch)


def _finish(pending, done, bar):
    future, start, stop = pending
    future.result()
    done[start:stop] = True
    bar.update(stop - start)


def _progress_bar(total, initial, enabled):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="drop", disable=not enabled, dynamic_ncols=True,
                desc="DEM drops")


#: The per-drop variables of a DEM store and their types.
PER_DROP = {"release_x": np.float64, "exit_x": np.float64, "residence_time": np.float64, "exited": bool,
            "pin_contacts": np.int64, "wall_contacts": np.int64, "steps": np.int64, "n_samples": np.int64,
            "compute_time": np.float64, "batch_checksum": np.int64, "completed": bool}


def _create_store(store, drops, max_samples, batch_size, attrs, interval):
    """An empty DEM store as xarray reads it (dimension names, the ``time`` coordinate),
    made by Zarr directly: xarray's template of lazy arrays took 1.4 s here to say the same."""
    import zarr
    from zarr.codecs import ZstdCodec

    root = zarr.open_group(str(store), mode="w", attributes=_json_ready(attrs))
    root.create_array("drop_id", data=np.arange(drops), dimension_names=["drop_id"])
    root.create_array("time", data=np.arange(max_samples) * interval, dimension_names=["sample"],
                      attributes={"units": "s"})
    for name, dtype in PER_DROP.items():
        root.create_array(name, shape=(drops,), chunks=(batch_size,), dtype=dtype, fill_value=0,
                          dimension_names=["drop_id"])
    # Samples never written (past every drop's end) read back as NaN, not 0, and the kernel
    # writes NaN past each drop's end: a store that says so needs no mask on reading.
    for name in STATE:
        root.create_array(name, shape=(drops, max_samples), chunks=(batch_size, min(HISTORY_CHUNK, max_samples)),
                          dtype=np.float32, fill_value=np.nan, compressors=ZstdCodec(level=HISTORY_CODEC_LEVEL),
                          dimension_names=["drop_id", "sample"],
                          attributes={"coordinates": "time", PAST_END: "NaN"})


def _json_ready(attrs):
    """Attributes as plain Python values (NumPy scalars become floats, ints and bools)."""
    return {key: value.item() if isinstance(value, np.generic) else value for key, value in attrs.items()}


def _settings_difference(stored, current):
    """The first keys whose values differ between two config TOML texts, in words."""
    import tomllib

    old, new = tomllib.loads(stored), tomllib.loads(current)
    keys = sorted({(s, k) for d in (old, new) for s in d for k in d[s]})
    changed = [f"{s}.{k} = {old.get(s, {}).get(k)!r} there, {new.get(s, {}).get(k)!r} here" for s, k in keys
               if old.get(s, {}).get(k) != new.get(s, {}).get(k)]
    return "; ".join(changed[:3]) + ("; ..." if len(changed) > 3 else "") + " (use a new --out)"


def _settings_of(text):
    """The settings a stored config text means (compared as values, not as text, so that a
    run stored by another TOML writer still resumes)."""
    import tomllib

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return None


def check_resumable(config, store, batch_size=None, drops=None, seed=None):
    """Refuse (ConfigError) a resume of ``store`` with another config, seed, drop count or
    batch size (None: the stored run's); returns which drops are done and sound."""
    drops = config.dem_drops if drops is None else int(drops)
    seed = config.dem_seed if seed is None else int(seed)
    return _check_resumable(Path(store), ensemble_attrs(config, drops, seed), batch_size)[0]


def _check_resumable(store, attrs, batch_size):
    """Which drops of a stored run are done and sound, and its batch size (``batch_size``,
    checked against the stored run's, or the stored run's if None); refuses another run's
    store. Batches that fail their checksum are marked not done, so the resume redoes them
    (each drop's result depends on seed and index alone)."""
    existing = open_checked(store, "--resume", allow_damaged_batches=True)
    if existing.attrs.get("model") != "dem":
        raise ConfigError("--resume", str(store.parent), "holds a map run, not a DEM run")
    for key in ("drops", "seed", "galton_version"):
        if existing.attrs.get(key) != attrs[key]:
            raise ConfigError("--resume", str(store.parent), f"the stored run has {key} = {existing.attrs.get(key)}, "
                              f"this one {attrs[key]}; resume with the same, or use a new --out")
    if _settings_of(existing.attrs.get("config_toml", "")) != _settings_of(attrs["config_toml"]):
        raise ConfigError("--resume", str(store.parent), "the stored run has another config: "
                          + _settings_difference(existing.attrs.get("config_toml", ""), attrs["config_toml"]))
    chunks = existing.completed.encoding.get("chunks") or existing.completed.encoding.get("preferred_chunks", {})
    stored_batch = chunks[0] if isinstance(chunks, tuple) else None
    if batch_size is None:
        batch_size = BATCH_SIZE if stored_batch is None else stored_batch
    elif stored_batch is not None and stored_batch != batch_size:
        raise ConfigError("--batch-size", batch_size, f"the stored run used {stored_batch}; resume with the same")
    done = existing.completed.values.astype(bool)
    for start, stop in damaged_batches(existing):
        done[start:stop] = False
    return done, batch_size
