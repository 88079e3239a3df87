"""Files in and out: ensemble data (Zarr), CSV tables, the summary JSON and VTK export.

Kernels and analyses never touch files; this module and the CLI do.
"""

import json
import math
import os
import shutil
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import xarray as xr

from .errors import ConfigError
from .state import STATE as HISTORY


def make_folder(path, key="--out"):
    """Create the folder ``path`` (and its parents); a path that cannot be one is bad input."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(key, str(path), f"cannot be made a folder ({exc.strerror or exc})") from None
    return path


def save_ensemble(ds, path):
    """Write an ensemble dataset to a Zarr store at ``path``, replacing it whole or not at all."""
    with atomic_output(path) as temporary:
        ds.to_zarr(str(temporary), mode="w", consolidated=False)
        consolidate_store(temporary)


#: The libraries whose versions can change a run's numbers, recorded with every ensemble.
NUMERIC_PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "xarray", "zarr")


def software_versions():
    """galton's, Python's and the numeric libraries' versions, and the machine's
    architecture, as a JSON string (stored in an ensemble's ``software_versions``)."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    from . import __version__

    versions = {"galton": __version__, "python": platform.python_version(), "machine": platform.machine()}
    for package in NUMERIC_PACKAGES:
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = None
    return json.dumps(versions)


def save_netcdf(ds, path):
    """Write a dataset as NetCDF, whole or not at all."""
    with atomic_output(path) as temporary:
        ds.to_netcdf(temporary)


#: The attribute of a stored history saying what it holds past each drop's end.
PAST_END = "past_each_end"


def load_ensemble(path):
    """Open an ensemble written by galton (Zarr store or NetCDF file), lazily.

    DEM histories are NaN after each drop's last sample, whatever fill value the Zarr
    library in use gives to chunks that were never written.
    """
    path = Path(path)
    nan_filled = False  # the histories are NaN past each drop's end as stored (see PAST_END)
    if path.suffix == ".nc":
        ds = xr.open_dataset(path)
    else:
        import zarr

        group = zarr.open_group(str(path), mode="r")
        ds = xr.open_zarr(str(path), consolidated=is_consolidated(path), chunks=_history_read_chunks(group))
        # Small, and read by every analysis: once, now, each in one call (not a task per chunk).
        ds = ds.assign({name: variable.copy(data=group[name][...]) for name, variable in ds.data_vars.items()
                        if variable.dims == ("drop_id",)})
        # A DEM runner's store says its histories are NaN past each drop's end, written so and
        # NaN where never written: then no mask is needed (it cost a quarter of the reading).
        nan_filled = all(group[name].attrs.get(PAST_END) == "NaN" for name in HISTORY if name in group)
    if ds.attrs.get("model") == "dem" and "n_samples" in ds and "sample" in ds.dims and not nan_filled:
        import dask.array as da

        # lazy, like the histories it masks: a NumPy mask would be copied into every variable's graph
        sample = xr.DataArray(da.arange(ds.sizes["sample"], chunks=-1), dims="sample")
        recorded = sample < ds.n_samples
        ds = ds.assign({name: ds[name].where(recorded) for name in HISTORY if name in ds})
    return ds


def consolidate_store(path):
    """Gather a finished Zarr store's metadata into its root (one file to read on opening;
    xarray warns of a store without). Zarr's note that format 3 does not yet specify this
    is not the user's concern: Zarr and xarray read it."""
    import warnings

    import zarr

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata")
        zarr.consolidate_metadata(str(path))


def is_consolidated(path):
    """Whether a Zarr store keeps its metadata in one place (written when a run finishes);
    stores without are opened without asking for it, which would only warn."""
    path = Path(path)
    try:
        root = json.loads((path / "zarr.json").read_text())
    except (OSError, ValueError):
        return (path / ".zmetadata").exists()
    return root.get("consolidated_metadata") is not None


def _history_read_chunks(group):
    """Dask chunks for reading a DEM store: one batch's whole histories per chunk. A task
    per stored chunk costs more than the read (1500 histories in chunks of 1000 samples:
    2.8 s against 1.4 s here), and larger blocks make reading one drop (an export, a
    figure) decompress many others. {} (the store's own chunks) for anything else."""
    try:
        history = group["x"]
    except Exception:  # no histories, or a damaged store: opened as it is, and judged by the caller
        return {}
    return {"drop_id": history.chunks[0], "sample": -1}


#: Per-drop variables of a DEM store whose every finished batch is checksummed.
CHECKED = ("release_x", "exit_x", "residence_time", "exited", "pin_contacts", "steps", "n_samples")


def batch_checksum(ds):
    """The first 8 bytes of SHA-256 over a batch's per-drop variables (:data:`CHECKED`), as
    an integer; stored with the batch (``batch_checksum``, one copy per drop)."""
    import hashlib

    digest = hashlib.sha256()
    for name in CHECKED:
        digest.update(np.ascontiguousarray(np.asarray(ds[name].values)).tobytes())
    return int.from_bytes(digest.digest()[:8], "little") >> 1  # fits an int64


def damaged_batches(ds):
    """The finished batches of a DEM ensemble whose data no longer match their checksum.

    Returns a list of (start, stop) drop ranges: a deleted or truncated chunk reads back as
    another value (the fill value), and so gives another checksum.
    """
    chunks = ds.completed.encoding.get("chunks") or ds.completed.encoding.get("preferred_chunks", {})
    size = int(ds.sizes["drop_id"])
    batch = chunks[0] if isinstance(chunks, tuple) and chunks else size
    completed = ds.completed.values.astype(bool)
    stored = ds.batch_checksum.values
    per_drop = ds[list(CHECKED)].load()  # read once, then checked batch by batch
    damaged = []
    for start in range(0, size, batch):
        stop = min(size, start + batch)
        if not completed[start:stop].any():
            continue
        part = per_drop.isel(drop_id=slice(start, stop))
        if not completed[start:stop].all() or np.any(stored[start:stop] != batch_checksum(part)):
            damaged.append((start, stop))
    return damaged


def open_checked(store, key, allow_damaged_batches=False):
    """Open an ensemble and refuse, with what is wrong and what to do, one that is damaged:
    unreadable metadata, a missing variable, or (DEM) batches that fail their checksum
    (unless ``allow_damaged_batches``: a resume redoes those)."""
    import warnings

    store = Path(store)
    try:
        with warnings.catch_warnings():  # zarr warns of the part it cannot read; the refusal below says it
            warnings.simplefilter("ignore")
            ds = load_ensemble(store)
        model = ds.attrs.get("model")
        if model == "dem":
            missing = [name for name in (*CHECKED, "completed", "batch_checksum", *HISTORY) if name not in ds]
            if missing:
                raise ConfigError(key, str(store.parent), f"the ensemble is damaged: {', '.join(missing)} "
                                  "cannot be read; run it again into a new --out")
            damaged = damaged_batches(ds)
            if damaged and not allow_damaged_batches:
                spans = ", ".join(f"drops {a}-{b - 1}" for a, b in damaged[:5]) + (" ..." if len(damaged) > 5 else "")
                raise ConfigError(key, str(store.parent), f"the ensemble is damaged: {spans} no longer match their "
                                  "checksums; the same `galton run` command with --resume redoes them")
        elif model != "map":
            raise ConfigError(key, str(store.parent), "holds no galton ensemble (its attributes are missing)")
    except ConfigError:
        raise
    except Exception as exc:  # zarr and xarray raise many kinds for a store cut short
        raise ConfigError(key, str(store.parent), f"the ensemble cannot be read ({type(exc).__name__}: {exc}); "
                          "it is damaged or was cut short while being made: run it again into a new --out") from None
    return ds


def open_finished_run(folder, key="RUN_DIR"):
    """The ensemble of a finished ``galton run`` or ``galton map`` in ``folder``, checked
    sound (:func:`open_checked`); refuses (ConfigError on ``key``) a folder without one or a
    DEM run not yet complete."""
    folder = Path(folder)
    store = folder / "ensemble.zarr"
    if not store.exists():
        raise ConfigError(key, str(folder), "holds no ensemble.zarr (made by `galton run` or `galton map`)")
    ds = open_checked(store, key)
    if ds.attrs.get("model") == "dem" and not bool(ds.completed.all()):
        raise ConfigError(key, str(folder), "the run is incomplete; finish it with `galton run --resume`")
    return ds


def _plain(value):
    """JSON-ready Python value: numpy scalars and arrays to Python, NaN to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    return value


#: Marks the temporary files and folders of writes in progress; a kill leaves them, and
#: the next command to lock the folder removes them.
PARTIAL = ".partial-"


@contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path`` (same suffix, so writers that go by it still
    work); once the block has written it, it is flushed to disk and renamed over ``path``.
    A kill mid-write leaves ``path`` as it was. Works for files and for folders (Zarr)."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}{PARTIAL}{os.getpid()}{path.suffix}")
    _remove(temporary)
    try:
        yield temporary
        if temporary.is_file():
            with open(temporary, "rb+") as stream:
                os.fsync(stream.fileno())
        if path.is_dir() and temporary.is_dir():  # a folder cannot be renamed over a full one
            retired = path.with_name(f".{path.stem}{PARTIAL}old-{os.getpid()}{path.suffix}")
            os.replace(path, retired)
            os.replace(temporary, path)
            _remove(retired)
        else:
            os.replace(temporary, path)
    except BaseException:
        # Best effort: after a Ctrl-C a library's own writer thread (Zarr's) may still be
        # adding files. What is left is removed by the next command that locks the folder;
        # the interrupt, not a cleanup error, is what the user must see.
        _remove(temporary, ignore_errors=True)
        raise


def _remove(path, ignore_errors=False):
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=ignore_errors)
    else:
        try:
            path.unlink(missing_ok=True)
        except OSError:
            if not ignore_errors:
                raise


def remove_partial_outputs(folder):
    """Delete what killed writes left in ``folder`` (call only while holding its lock)."""
    for leftover in Path(folder).glob(f".*{PARTIAL}*"):
        _remove(leftover)


def write_text_atomic(path, text):
    """Write ``text`` to ``path`` whole or not at all (see :func:`atomic_output`)."""
    with atomic_output(path) as temporary:
        temporary.write_text(text)


#: What a galton output folder holds, written into it by the first command that uses it.
KIND_FILE = ".galton-kind"


@contextmanager
def locked_folder(path, kind=None, key="--out"):
    """Use ``path`` as a galton output folder of one ``kind`` ("dem", "map", "sweep",
    "sensitivity", "calibration"), locked against other galton commands while in use.

    The lock is the operating system's (``filelock``): it dies with the process, so a killed
    run never leaves a folder locked. A folder holds one run of one kind; using it for
    another kind is refused. ``kind=None`` locks a folder whatever it holds (``analyze``).

    Raises
    ------
    ConfigError
        When another galton command holds the folder, or it holds a run of another kind.
    """
    from filelock import FileLock, Timeout

    created = not Path(path).exists()
    folder = make_folder(path, key)
    lock = FileLock(str(folder / ".galton.lock"))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise ConfigError(key, str(folder), "another galton command is writing into this folder now; "
                          "wait for it to finish or choose another --out") from None
    try:
        remove_partial_outputs(folder)
        existing = folder_kind(folder)
        if kind is not None:
            if existing not in (None, kind):
                raise ConfigError(key, str(folder), f"holds a {existing} run; a folder holds one run of one "
                                  "kind: choose another --out")
            if existing is None:
                write_text_atomic(folder / KIND_FILE, kind + "\n")
        yield folder
    finally:
        lock.release()
        if created and {p.name for p in folder.iterdir()} <= {KIND_FILE, ".galton.lock"}:
            # refused or failed before writing anything: leave no empty folder behind. Best
            # effort: after a Ctrl-C, Zarr's writer thread may still be adding a partial
            # store's files (the next command that locks the folder removes them); the
            # interrupt, not this cleanup, is what the user must see.
            try:
                for leftover in folder.iterdir():
                    leftover.unlink()
                folder.rmdir()
            except OSError:
                pass


def folder_kind(folder):
    """The kind of run a galton folder holds (see :func:`locked_folder`), None if empty.
    Folders from before the kind file are recognised by their contents."""
    folder = Path(folder)
    marker = folder / KIND_FILE
    if marker.exists():
        return marker.read_text().strip() or None
    if (folder / "ensemble.zarr").exists():
        try:
            store = folder / "ensemble.zarr"
            return str(xr.open_zarr(str(store), consolidated=is_consolidated(store)).attrs.get("model"))
        except Exception:  # a damaged store still says what the folder was for
            return "dem"
    for name, kind in (("sweep.nc", "sweep"), ("points.json", "sensitivity"), ("plan.json", "calibration")):
        if (folder / name).exists():
            return kind
    return None


def claim_study_folder(folder, plan, name="plan.json"):
    """Make ``folder`` a study's folder: write its plan (a JSON-ready dict) the first time,
    and refuse a folder whose plan differs (another study), so a resumed study never mixes
    points of two."""
    folder = make_folder(folder)
    path = folder / name
    if path.exists():
        try:
            stored = json.loads(path.read_text())
        except json.JSONDecodeError:
            stored = None
        if stored != json.loads(json.dumps(plan)):
            raise ConfigError("--out", str(folder), "holds another study; choose a new --out")
    else:
        write_text_atomic(path, json.dumps(plan))
    return folder


def read_journal(path):
    """The entries of a study's journal (one JSON object a line, as :func:`append_journal`
    writes them); a last line cut by a kill is dropped from the file, so its point runs
    again."""
    path = Path(path)
    if not path.exists():
        return []
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        write_text_atomic(path, text)
    entries = []
    for line in text.splitlines():
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return entries


def append_journal(path, entry):
    """Append one finished point (a JSON-ready dict; NaN becomes null) to a study's journal,
    on disk before the next point begins."""
    with open(path, "a") as stream:
        stream.write(json.dumps(_plain(entry)) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


def write_summary(summary, path):
    """Write a summary dict as indented JSON (SI units; NaN becomes null), atomically."""
    write_text_atomic(path, json.dumps(_plain(summary), indent=2) + "\n")


def read_summary(path):
    """Read a summary JSON file into a dict ({} if absent)."""
    path = Path(path)
    return json.loads(path.read_text()) if path.exists() else {}


def write_exit_csv(ds, path):
    """One row per drop: index, release and exit x (m, from the centre line), displacement,
    and the model's per-drop extras (regime; or residence time, exited, pin contacts)."""
    columns = {"drop_id": ds["drop_id"].values, "release_x_m": ds.release_x.values, "exit_x_m": ds.exit_x.values,
               "displacement_m": (ds.exit_x - ds.release_x).values}
    for name, unit in (("regime", ""), ("residence_time", "_s"), ("exited", ""), ("pin_contacts", ""),
                       ("wall_contacts", "")):
        if name in ds:
            columns[name + unit] = ds[name].values
    table = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])
    formats = ["%d" if name in ("drop_id", "regime", "exited", "pin_contacts", "wall_contacts") else "%.9e" for name in columns]
    with atomic_output(path) as temporary:
        np.savetxt(temporary, table, delimiter=",", header=",".join(columns), comments="", fmt=formats)


def write_csv(path, table, header):
    """A table of numbers as CSV (%.9g), atomically; ``header`` the comma-separated names."""
    with atomic_output(path) as temporary:
        np.savetxt(temporary, np.asarray(table, dtype=float), delimiter=",", header=header, comments="", fmt="%.9g")


def write_pins_csv(board, path):
    """All pin centres: row, x (m), y (m)."""
    with atomic_output(path) as temporary:
        np.savetxt(temporary, board.pin_positions(), delimiter=",", header="row,x_m,y_m", comments="",
                   fmt=["%d", "%.9e", "%.9e"])


def write_trajectory_csv(ds, drop, path):
    """One drop's path (by position in the ensemble). DEM: the sampled history, t (s),
    position (m), velocity (m/s), ω (rad/s); map: x (m, from the centre line) after each row."""
    one = ds.isel(drop_id=drop).load()  # one read of the drop's batch, not one per variable
    if ds.attrs.get("model") == "map":
        table, header, formats = np.column_stack([one.row.values, one.trajectory.values]), "row,x_m", ["%d", "%.9e"]
    else:
        n = int(one.n_samples)
        table = np.column_stack([one.time.values[:n]] + [one[name].values[:n] for name in HISTORY])
        header, formats = "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s", "%.9e"
    with atomic_output(path) as temporary:
        np.savetxt(temporary, table, delimiter=",", header=header, comments="", fmt=formats)


def write_vtu(board, path, trajectories=()):
    """VTK XML UnstructuredGrid (.vtu, binary and zlib-compressed, by meshio; opens in
    ParaView): each pin a line across the plate gap, and each trajectory (an (n, 3) array of
    x, y, z in m) a chain of line segments. The cell array ``trajectory`` is 0 on pins and
    k on the k-th trajectory's segments, to colour or threshold them by."""
    import meshio

    pins = board.pin_positions()
    n_pins = len(pins)
    points = [np.column_stack([pins[:, 1], pins[:, 2], np.zeros(n_pins)]),
              np.column_stack([pins[:, 1], pins[:, 2], np.full(n_pins, board.plate_gap)])]
    segments = [np.column_stack([np.arange(n_pins), np.arange(n_pins) + n_pins])]
    labels = [np.zeros(n_pins, dtype=np.int32)]
    start = 2 * n_pins
    for number, path_points in enumerate(trajectories, start=1):
        path_points = np.asarray(path_points, dtype=float)
        path_points = path_points[np.all(np.isfinite(path_points), axis=1)]
        chain = start + np.arange(len(path_points))
        points.append(path_points)
        segments.append(np.column_stack([chain[:-1], chain[1:]]))
        labels.append(np.full(max(len(path_points) - 1, 0), number, dtype=np.int32))
        start += len(path_points)
    mesh = meshio.Mesh(np.concatenate(points), [("line", np.concatenate(segments))],
                       cell_data={"trajectory": [np.concatenate(labels)]})
    with atomic_output(path) as temporary:
        meshio.write(temporary, mesh, file_format="vtu", binary=True, compression="zlib")


def settings_to_toml(settings):
    """A nested settings dict (strings, numbers, booleans) written back as TOML text
    (tomli-w; ``tomllib.loads`` gives the same dict back, tested)."""
    import tomli_w

    return tomli_w.dumps(settings)