"""The height study (SPEC §5): the same board at 1h, 2h, ... rows, and whether the spread
grows diffusively (σ² ∝ H) or not (trapped: σ flat; drifting: σ ∝ H)."""

import json
import math

import numpy as np
import xarray as xr
from scipy import stats

from ..config import load_config
from ..errors import ConfigError
from ..io import claim_study_folder, write_text_atomic
from ..map.model import MapParams
from ..map.runner import run_map

#: Bootstrap resamples for each height's intervals.
BOOTSTRAP = 1000

#: p-value of the χ² test of a constant σ²/H below which the transport is flagged as not
#: diffusive at these heights.
FLAT_P = 0.01

#: Most multiples of the base height one study may take.
MAX_HEIGHTS = 20


def parse_heights(text):
    """``"1:6"`` (1 to 6) or ``"1,2,4"``: whole multiples of the base board's rows."""
    try:
        if ":" in text:
            low, high = (int(part) for part in text.split(":"))
            values = list(range(low, high + 1))
        else:
            values = [int(part) for part in text.split(",")]
    except ValueError:
        raise ConfigError("--heights", text, "write LOW:HIGH or a list, e.g. 1:6 or 1,2,4 (whole multiples)") from None
    if not values or min(values) < 1 or len(set(values)) != len(values):
        raise ConfigError("--heights", text, "need distinct whole multiples of at least 1")
    if len(values) > MAX_HEIGHTS:
        raise ConfigError("--heights", text, f"{len(values)} heights; at most {MAX_HEIGHTS}")
    if len(values) < 2:
        raise ConfigError("--heights", text, "need at least two heights to compare")
    return sorted(values)


def height_configs(source, multiples, overrides=None):
    """The config at each multiple k of the base rows. The board's width grows as sqrt(k),
    as the spread does in diffusive transport, so that the walls stay as far from the spread
    (in units of σ) as on the base board; the map has no side walls and ignores the width."""
    base = load_config(source, overrides)
    configs = {}
    for k in multiples:
        grown = {**(overrides or {}), "board.rows": base.board.rows * k,
                 "board.width": f"{base.board.width * math.sqrt(k)!r} m"}
        configs[k] = load_config(source, grown)
    return base, configs


def height_study(source, model, multiples, drops, seed=0, overrides=None, folder=None, progress=False, client=None):
    """Run one ensemble per height and measure how the exit spread grows with height.

    Parameters
    ----------
    source : str, Path or dict
        The base board (preset, TOML path or settings); heights are multiples of its rows.
    model : {"map", "dem"}
    multiples : list of int
    drops, seed : int
        Per height (one seed for all, so heights differ by the board alone).
    overrides : dict, optional
    folder : Path, optional
        Where each height's result is saved as it finishes (``height_K.json``); a study run
        again into it reuses them.
    progress : bool
    client : distributed.Client, optional
        Run the heights as tasks on this Dask cluster (see :mod:`galton.cluster`).

    Returns
    -------
    xarray.Dataset
        Over ``height`` (m), with ``multiple``, ``rows``, ``width`` (m), ``exit_std`` (m),
        ``sigma2_per_height`` (σ²/H, m), ``diffusion`` (D: m²/row for the map, m²/s for the
        DEM, from the exit variance), each with ``_low``/``_high`` (bootstrap 95 %), and
        ``drops_touching_walls``; attributes ``flat_p_value`` (χ² test of a constant σ²/H),
        ``diffusive`` (p ≥ :data:`FLAT_P`), ``model``, ``drops``, ``seed``.
    """
    if model not in ("map", "dem"):
        raise ConfigError("--model", model, "must be map or dem")
    base, configs = height_configs(source, multiples, overrides)
    plan = {"study": "height", "model": model, "multiples": list(multiples), "drops": drops, "seed": seed,
            "base": base.settings}
    if folder is not None:
        claim_study_folder(folder, plan, "height_plan.json")
    from tqdm import tqdm

    from ..cluster import run_points

    results = {}
    for k in multiples:
        saved = None if folder is None else folder / f"height_{k}.json"
        if saved is not None and saved.exists():
            results[k] = json.loads(saved.read_text())
    remaining = [k for k in multiples if k not in results]
    with tqdm(total=len(multiples), initial=len(results), desc="heights", disable=not progress) as bar:
        for index, result in run_points(_one_height, [(configs[k], model, drops, seed, k) for k in remaining], client,
                                        "height"):
            if folder is not None:  # saved as it finishes: a study cut short keeps it
                write_text_atomic(folder / f"height_{remaining[index]}.json", json.dumps(result))
            results[remaining[index]] = result
            bar.update()
    return _dataset([results[k] for k in multiples], model, drops, seed)


def _one_height(config, model, drops, seed, multiple):
    board = config.board
    if model == "map":
        ds = run_map(board, config.release, MapParams(config.map.c, drops, seed))
        displacement, time, walls = (ds.exit_x - ds.release_x).values, None, 0
    else:
        from ..dem.runner import run_dem

        ds = run_dem(config, drops=drops, seed=seed, histories=False)
        exited = ds.exited.values.astype(bool)
        displacement = (ds.exit_x - ds.release_x).values[exited]
        time = ds.residence_time.values[exited]
        walls = int((ds.wall_contacts.values > 0).sum())
    if len(displacement) < 8:
        raise ConfigError("--drops", drops, f"{len(displacement)} drops exited at {multiple}h; at least 8 are needed")
    height = board.height
    rng = np.random.default_rng(seed)

    def spread(x, t=None, axis=-1):
        variance = np.var(x, ddof=1, axis=axis)
        per = board.rows if t is None else np.mean(t, axis=axis)
        return np.stack([np.sqrt(variance), variance / height, variance / (2 * per)])

    point = spread(displacement, time)
    samples = (displacement,) if time is None else (displacement, time)
    # The three from the same resamples, a hundred at a time: all at once, 10 000 drops'
    # resamples were 160 MB of new arrays each time (0.55 s for three, against 0.13 s).
    boot = stats.bootstrap(samples, spread, paired=True, n_resamples=BOOTSTRAP, method="percentile",
                           random_state=rng, vectorized=True, batch=100)
    intervals = list(zip(boot.confidence_interval.low.tolist(), boot.confidence_interval.high.tolist()))
    return {"multiple": multiple, "rows": board.rows, "height_m": height, "width_m": board.width,
            "drops": int(len(displacement)), "drops_touching_walls": walls,
            **{name: float(value) for name, value in zip(("exit_std", "sigma2_per_height", "diffusion"), point)},
            **{f"{name}_{side}": bounds[i] for name, bounds in zip(("exit_std", "sigma2_per_height", "diffusion"),
                                                                    intervals) for i, side in enumerate(("low", "high"))}}


def _dataset(results, model, drops, seed):
    values = {key: np.array([r[key] for r in results]) for key in results[0] if key != "height_m"}
    height = np.array([r["height_m"] for r in results])
    # σ²/H constant within errors? χ² of the weighted mean, errors from the bootstrap widths.
    ratio = values["sigma2_per_height"]
    error = (values["sigma2_per_height_high"] - values["sigma2_per_height_low"]) / (2 * 1.959963984540054)
    weights = 1 / np.maximum(error, 1e-300) ** 2
    mean = np.sum(weights * ratio) / np.sum(weights)
    chi2 = float(np.sum(weights * (ratio - mean) ** 2))
    p_value = float(stats.chi2.sf(chi2, len(ratio) - 1))
    units = {"exit_std": "m", "sigma2_per_height": "m", "diffusion": "m2/row" if model == "map" else "m2/s",
             "width_m": "m"}
    data = {}
    for key, array in values.items():
        unit = units.get(key.rsplit("_", 1)[0] if key.endswith(("_low", "_high")) else key, "1")
        data[key.removesuffix("_m") if key == "width_m" else key] = ("height", array, {"units": unit})
    return xr.Dataset(data, coords={"height": ("height", height, {"units": "m"})},
                      attrs={"model": model, "drops": drops, "seed": seed, "flat_p_value": p_value,
                             "sigma2_per_height_mean_m": float(mean), "chi2": chi2, "diffusive": int(p_value >= FLAT_P)})
