"""A pour: many balls in the board at once, into bins with dividers under the last row.

Ball i is released as drop i of ``galton run`` is (same stream, same release state), at
``i / feed_rate`` s, or as soon after as its place is clear of the ball before it. The whole
pour is one simulation (:mod:`galton.dem.pour_kernel`); :class:`Pour` holds its state as
arrays, which a checkpoint saves whole, so an interrupted pour resumes to the very same
result. :func:`run_pour` runs one into a folder: a checkpoint at intervals, the frames of
every ball's position in a Zarr store as they come, the per-ball results at the end.
"""

import dataclasses
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from .. import __version__
from ..errors import ConfigError
from ..geometry import board_attrs
from ..io import atomic_output, consolidate_store, settings_to_toml, software_versions
from ..rng import MAX_SEED
from . import pour_kernel as kernel
from .kernel import N_COLUMNS
from .pour_params import bin_edges, bins_geometry
from .runner import _Interrupt, _json_ready, initial_states, kernel_arguments


def _prefer_openmp():
    """Numba's parallel regions in this process: OpenMP first where it is installed, unless
    the user chose (NUMBA_THREADING_LAYER or _PRIORITY). TBB, Numba's default, puts its
    workers to sleep between the pour's short regions, three a step, and waking them took up
    to 2 ms here (a 1000-ball pour 10x slower at 50 active balls); ``galton run``'s few long
    regions are as fast or faster on TBB, so the choice is the pour's alone. A process that
    has already started a parallel region keeps its layer."""
    if not any(name in os.environ for name in ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY")):
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


#: Outcomes of a pour, as :func:`galton.dem.pour_kernel.advance` reports them.
OUTCOMES = {kernel.SETTLED: "settled", kernel.CLOGGED: "clogged", kernel.REACHED_STOP: "time limit"}


@dataclass
class Pour:
    """A pour's whole state: the kernel's arrays. Made by :meth:`start`, advanced by
    :meth:`advance`, saved and loaded whole (:meth:`save`, :meth:`load_state`)."""

    arrays: dict
    inputs: dict
    device: str = "cpu"

    #: the kernel's state arrays, in its argument order
    STATE = ("state", "force", "board_history", "ball_history", "partner", "ints", "exit_x", "rest", "heads",
             "calendar", "active", "counters")

    @classmethod
    def start(cls, config, seed=None, initial=None, release_steps=None, gravity=None, frame_buffer=50, device=None):
        """A pour of ``config`` before its first release.

        Parameters
        ----------
        initial : ndarray, shape (n, 9), optional
            Release states (default: the drops' of ``galton run``, seed ``dem.seed``).
        release_steps : ndarray of int, optional
            Each ball's release step (default: ``i / feed_rate``).
        gravity : array_like of 3 floats, optional
            Override of the board's gravity (m/s²), e.g. zero for collision tests.
        device : str, optional
            "cpu" or "gpu" (:mod:`galton.dem.pour_gpu`); default ``dem.device``.
        """
        _prefer_openmp()
        board, dem, pour = config.board, config.dem, config.pour
        seed = config.dem_seed if seed is None else int(seed)
        if not 0 <= seed <= MAX_SEED:
            raise ConfigError("dem.seed", seed, "must be a whole number from 0 to 2**63 - 1")
        n = pour.balls if initial is None else len(initial)
        if initial is None:
            release = dataclasses.replace(config.release, offset=pour.release_offset)
            initial = initial_states(board, release, seed, 0, n)
            initial[:, 4] = -pour.release_speed
        if release_steps is None:
            release_steps = np.rint(np.arange(n) / pour.feed_rate / dem.time_step).astype(np.int64)
        geometry, material, surface, exit_y = kernel_arguments(board, dem, gravity)
        dividers, floor_y, top_y = bins_geometry(board, pour)
        spacing = pour.bin_width
        bins = np.array([spacing, dividers[0] if len(dividers) else 0.0, len(dividers), floor_y, top_y,
                         0.5 * pour.divider_thickness])
        d = board.particle_diameter
        # margin: how near a flying sphere may come to a stepped one in contact before that
        # one lands it; two spheres closing at the fastest a fall from the release to the
        # floor allows must take four steps to cross it (an active sphere looks out for
        # flying ones every step)
        top = float(np.max(initial[:, 1]))
        fastest = float(np.max(np.linalg.norm(initial[:, 3:6], axis=1)) + np.sqrt(2.0 * np.linalg.norm(material[3:6])
                                                                                   * max(top - floor_y, 0.0)))
        margin, skin = max(0.02 * d, 8.0 * fastest * dem.time_step), 0.5 * d
        # cushion: a pair's flight ends this short of contact; a sleeper woken by a touch
        # moves off by at most half its hardest contact's acceleration (fastest · π / t_c)
        # times a step squared, 0.08 of a step at the fastest speed, before it lands the
        # flying ones near it
        cushion = 0.25 * fastest * dem.time_step
        size = 2 * d + 2 * skin + margin
        x0, y0 = -size, floor_y - size
        top += size
        columns = int(np.ceil((board.width + 2 * size) / size)) + 1
        rows = int(np.ceil((top - y0) / size)) + 1
        grid = np.array([x0, y0, size, columns, rows], dtype=float)
        sleep_steps = max(1, int(round(pour.sleep_time / dem.time_step)))
        # On the board a sphere may come to rest only for ten times the e-folding time of
        # toppling off a pin's top, sqrt((R + r_pin) / g): long enough that none balanced
        # there by chance stays within sleep_distance (held still, it would be a pin).
        g_plane = float(np.linalg.norm(material[3:5]))
        topple = np.sqrt(0.5 * (d + board.pin_diameter) / g_plane) if g_plane > 0.0 else np.inf
        board_sleep_steps = max(sleep_steps, int(np.ceil(min(10.0 * topple, 1e3) / dem.time_step)))
        frame_steps = max(1, int(round(pour.frame_interval / dem.time_step)))
        settings = np.array([dem.time_step, exit_y, margin, skin, pour.sleep_distance, frame_steps, sleep_steps,
                             int(round(pour.clog_time / dem.time_step)), numba.get_num_threads(), board_sleep_steps,
                             cushion, 0], dtype=float)
        ints = np.full((n, kernel.N_INTS), -1, dtype=np.int64)
        ints[:, kernel.MODE] = kernel.WAITING
        ints[:, kernel.RELEASED] = release_steps
        ints[:, kernel.QUIET] = 0
        ints[:, kernel.QUIET_FINE] = 0
        ints[:, kernel.PINS] = 0
        ints[:, kernel.BALLS] = 0
        ints[:, kernel.TOUCHING] = 0
        board_history = np.zeros((n * kernel.BOARD_SLOTS, N_COLUMNS))
        board_history[:, 4] = -1.0
        counters = np.zeros(kernel.N_COUNTERS, dtype=np.int64)
        counters[kernel.STEP] = -1  # the first release is at step 0
        counters[kernel.LAST_EXIT] = -1
        arrays = {"state": np.ascontiguousarray(initial, dtype=float).copy(), "force": np.zeros((n, 6)),
                  "board_history": board_history, "ball_history": np.zeros((n * kernel.BALL_SLOTS, 4)),
                  "partner": np.full(n * kernel.BALL_SLOTS, -1, dtype=np.int64), "ints": ints,
                  "exit_x": np.full(n, np.nan), "rest": np.zeros((n, 6)), "heads": np.full(columns * rows, -1, dtype=np.int64),
                  "calendar": np.full(kernel.RING, -1, dtype=np.int64), "active": np.zeros(n, dtype=np.int64),
                  "counters": counters}
        inputs = {"geometry": geometry, "bins": bins, "grid": grid, "material": material, "surface": surface[:4],
                  "balls_surface": np.array(pour.ball_surface, dtype=float), "settings": settings,
                  "frames": np.full((frame_buffer, n, 3), np.nan, dtype=np.float32),
                  "scratch": np.zeros(n, dtype=np.int64)}
        return cls(arrays, inputs, device or dem.device)

    @property
    def step(self):
        """The step the state is at (-1 before the first)."""
        return int(self.arrays["counters"][kernel.STEP])

    @property
    def dt(self):
        return float(self.inputs["settings"][0])

    def advance(self, stop_step):
        """Run the kernel on to ``stop_step`` or until it must return (a full frame buffer, the
        pour settled or clogged); returns its reason (:data:`galton.dem.pour_kernel.REACHED_STOP`
        ...)."""
        a, b = self.arrays, self.inputs
        if self.device == "gpu":
            from . import pour_gpu

            return pour_gpu.advance(a, b, int(stop_step))
        return int(kernel.advance(a["state"], a["force"], a["board_history"], a["ball_history"], a["partner"],
                                  a["ints"], a["exit_x"], a["rest"], a["heads"], a["calendar"], a["active"], a["counters"],
                                  b["scratch"], b["frames"], b["geometry"], b["bins"], b["grid"], b["material"],
                                  b["surface"], b["balls_surface"], b["settings"], int(stop_step)))

    def _flights(self):
        """(which balls fly, their time since take-off (s) as a column, gravity (m/s²))."""
        ints = self.arrays["ints"]
        flying = ints[:, kernel.MODE] == kernel.FLYING
        return flying, ((self.step - ints[flying, kernel.ANCHOR]) * self.dt)[:, None], self.inputs["material"][3:6]

    def positions(self):
        """Every ball's position now (m), shape (n, 3): NaN before release, a flying one on
        its parabola."""
        state = self.arrays["state"]
        out = state[:, :3].copy()
        flying, t, g = self._flights()
        out[flying] = state[flying, :3] + t * (state[flying, 3:6] + 0.5 * g * t)
        out[self.arrays["ints"][:, kernel.MODE] == kernel.WAITING] = np.nan
        return out

    def velocities(self):
        """Every ball's velocity (m/s) and angular velocity (rad/s) now, shape (n, 6)."""
        out = self.arrays["state"][:, 3:9].copy()
        flying, t, g = self._flights()
        out[flying, :3] += t * g
        out[self.arrays["ints"][:, kernel.MODE] == kernel.WAITING] = np.nan
        return out

    def save(self, path):
        """The whole state in one .npz, written atomically."""
        with atomic_output(path) as temporary:
            with open(temporary, "wb") as stream:
                np.savez(stream, **self.arrays)

    def load_state(self, path):
        """Take the state saved in ``path`` (a pour of the same config)."""
        with np.load(path) as saved:
            for name in self.STATE:
                if saved[name].shape != self.arrays[name].shape:
                    raise ConfigError("--resume", str(path), "the checkpoint is of another pour")
                self.arrays[name][...] = saved[name]


def pour_attrs(config, seed):
    """Provenance of a pour: the config, versions, the board and the pour's settings."""
    pour = config.pour
    attrs = {"model": "pour", "galton_version": __version__, "software_versions": software_versions(),
             "config_name": config.name, "config_toml": settings_to_toml(config.settings), "seed": int(seed),
             "balls": pour.balls, "feed_rate_per_s": pour.feed_rate,
             "release_offset_m": pour.release_offset, "bin_width_m": pour.bin_width,
             "bin_height_m": pour.bin_height, "divider_thickness_m": pour.divider_thickness,
             "frame_interval_s": pour.frame_interval, "time_limit_s": pour.time_limit, "clog_time_s": pour.clog_time,
             "release_speed_m_s": pour.release_speed, "sleep_distance_m": pour.sleep_distance, "sleep_time_s": pour.sleep_time,
             "time_step_s": config.dem.time_step, **board_attrs(config.board)}
    _, floor_y, top_y = bins_geometry(config.board, pour)
    attrs.update(bin_edges_m=[float(edge) for edge in bin_edges(config.board, pour.bin_width)], divider_top_m=top_y,
                 bin_floor_m=floor_y)
    for key, value in dataclasses.asdict(config.balls).items():
        attrs[f"balls_{key}"] = value
    return attrs


class PourInterrupted(Exception):
    """The pour stopped at a user's interrupt, its state saved."""

    def __init__(self, time_s, folder):
        self.time_s, self.folder = time_s, folder
        super().__init__(f"interrupted at t = {time_s:.2f} s of the pour, saved in {folder}; run the same "
                         "command again with --resume to complete it")


CHECKPOINT = "pour-checkpoint.npz"
STORE = "pour.zarr"


def run_pour(config, folder, resume=False, seed=None, progress=False, checkpoint_interval=60.0):
    """Pour ``config.pour.balls`` balls through the board into its bins.

    Parameters
    ----------
    config : Config
    folder : Path
        Where the store (``pour.zarr``) and the checkpoint go.
    resume : bool
        Continue from the folder's checkpoint; the result equals an unbroken pour.
    progress : bool
        A progress bar of simulated time on stderr.
    checkpoint_interval : float
        Wall-clock seconds between checkpoints.

    Returns
    -------
    xarray.Dataset
        Per ball (``ball_id``): ``release_time``, ``exit_time`` (s; NaN: never left),
        ``residence_time`` (s), ``exit_x`` (m from the centre line), ``rest_x``, ``rest_y``
        (m, where it is at the end), ``bin`` (-1: not in a bin), ``pin_contacts``,
        ``ball_contacts``; over (``frame``, ``ball_id``): ``x``, ``y``, ``z`` (float32, m);
        attributes: the provenance, ``outcome`` (settled, clogged or time limit),
        ``end_time_s``, ``wall_time_s``.
    """
    import zarr

    folder = Path(folder)
    seed = config.dem_seed if seed is None else int(seed)
    pour = Pour.start(config, seed)
    attrs = pour_attrs(config, seed)
    dt = pour.dt
    frame_steps = int(pour.inputs["settings"][5])
    stop = int(np.ceil(config.pour.time_limit / dt))
    max_frames = stop // frame_steps + 1
    store_path, checkpoint = folder / STORE, folder / CHECKPOINT
    n = config.pour.balls
    written = 0
    wall_before = 0.0
    stored = zarr.open_group(str(store_path), mode="r") if resume and store_path.exists() else None
    # the same config, seed and resolved settings (a default can change between versions)
    settings = {key: value for key, value in _json_ready(attrs).items()
                if key not in ("software_versions", "galton_version")}
    if stored is not None and any(json.dumps(stored.attrs.get(key)) != json.dumps(value)
                                  for key, value in settings.items()):
        raise ConfigError("--resume", str(folder), "the stored pour has another config, seed or settings; use a new "
                          "--out")
    if stored is not None and "outcome" in stored.attrs:
        return open_pour(store_path)  # finished: nothing left to do
    if stored is not None and checkpoint.exists():
        pour.load_state(checkpoint)
        written = int(pour.arrays["counters"][kernel.FRAMES])
        wall_before = float(stored.attrs.get("wall_time_s", 0.0))
    else:
        with atomic_output(store_path) as temporary:
            root = zarr.open_group(str(temporary), mode="w", attributes=_json_ready(attrs))
            chunk = max(1, min(max_frames, 2**22 // max(1, 3 * n)))
            for name in ("x", "y", "z"):
                root.create_array(name, shape=(max_frames, n), chunks=(chunk, n), dtype=np.float32, fill_value=np.nan,
                                  dimension_names=["frame", "ball_id"])
        checkpoint.unlink(missing_ok=True)
    group = zarr.open_group(str(store_path), mode="r+")
    buffer = pour.inputs["frames"]
    bar = _progress(config.pour.time_limit, max(pour.step, 0) * dt, progress)
    started = time.perf_counter()
    last_checkpoint = started
    reason = kernel.REACHED_STOP

    def flush():
        nonlocal written
        done = int(pour.arrays["counters"][kernel.FRAMES])
        if done > written:
            rows = np.arange(written, done)
            block = buffer[rows % buffer.shape[0]]
            for axis, name in enumerate("xyz"):
                group[name][written:done] = block[:, :, axis]
            written = done

    with _Interrupt() as interrupt:
        while pour.step < stop:
            target = min(stop, pour.step + max(1, int(0.05 / dt)))
            reason = pour.advance(target)
            if reason == kernel.BUFFER_FULL:
                flush()
            bar.update(max(pour.step, 0) * dt - bar.n)
            if reason in (kernel.SETTLED, kernel.CLOGGED):
                break
            now = time.perf_counter()
            if interrupt.requested or now - last_checkpoint > checkpoint_interval:
                flush()
                pour.save(checkpoint)
                group.attrs["wall_time_s"] = wall_before + now - started
                last_checkpoint = now
                if interrupt.requested:
                    bar.close()
                    raise PourInterrupted(max(pour.step, 0) * dt, folder)
    bar.close()
    flush()
    wall = wall_before + time.perf_counter() - started
    for name in "xyz":
        group[name].resize((written, n))
    ds = pour_results(config, pour)
    attrs.update(outcome=OUTCOMES.get(reason, "time limit"), end_time_s=pour.step * dt, wall_time_s=wall,
                 steps=pour.step)
    per_ball = ds.drop_vars([name for name in ds.data_vars if "frame" in ds[name].dims])
    per_ball.attrs = {}
    per_ball.to_zarr(str(store_path), mode="a", consolidated=False)
    group = zarr.open_group(str(store_path), mode="r+")
    group.attrs.update(_json_ready(attrs))
    consolidate_store(store_path)
    checkpoint.unlink(missing_ok=True)
    return open_pour(store_path)


def pour_results(config, pour):
    """The per-ball results of a pour's state, as an xarray.Dataset over ``ball_id``."""
    import xarray as xr

    a = pour.arrays
    ints, dt = a["ints"], pour.dt
    board = config.board
    released = ints[:, kernel.MODE] != kernel.WAITING
    release_time = np.where(released, ints[:, kernel.RELEASED] * dt, np.nan)
    exit_time = np.where(ints[:, kernel.EXIT_STEP] >= 0, ints[:, kernel.EXIT_STEP] * dt, np.nan)
    position = pour.positions()
    edges = bin_edges(board, config.pour.bin_width)
    _, floor_y, top_y = bins_geometry(board, config.pour)
    in_bins = np.isfinite(position[:, 1]) & (position[:, 1] < top_y)
    bins = np.where(in_bins, np.clip(np.searchsorted(edges, position[:, 0]) - 1, 0, len(edges) - 2), -1)
    return xr.Dataset(
        {"release_time": ("ball_id", release_time, {"units": "s"}),
         "exit_time": ("ball_id", exit_time, {"units": "s"}),
         "residence_time": ("ball_id", exit_time - release_time, {"units": "s"}),
         "exit_x": ("ball_id", a["exit_x"] - board.centre_x, {"units": "m"}),
         "rest_x": ("ball_id", position[:, 0] - board.centre_x, {"units": "m"}),
         "rest_y": ("ball_id", position[:, 1], {"units": "m"}),
         "bin": ("ball_id", bins.astype(np.int64)),
         "pin_contacts": ("ball_id", ints[:, kernel.PINS].copy()),
         "ball_contacts": ("ball_id", ints[:, kernel.BALLS].copy()),
         "asleep": ("ball_id", ints[:, kernel.MODE] == kernel.ASLEEP)},
        coords={"ball_id": np.arange(len(ints))})


def open_pour(store):
    """A finished pour's store as an xarray.Dataset (frames lazily, with their ``time``)."""
    import xarray as xr

    ds = xr.open_zarr(str(store), consolidated=True)
    frames = ds.sizes.get("frame", 0)
    return ds.assign_coords(time=("frame", np.arange(frames) * ds.attrs["frame_interval_s"], {"units": "s"}))


def _progress(total, initial, enabled):
    from tqdm import tqdm

    return tqdm(total=round(total, 2), initial=initial, unit="s", disable=not enabled, dynamic_ncols=True,
                desc="pour (simulated s)", bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} s [{elapsed}<{remaining}]")
