"""Global sensitivity of the DEM's observables to uncertain parameters (SPEC §5), with SALib.

Each factor is a config key varied over a range (its measured uncertainty); each sample
point is one small DEM ensemble, all with the same seed (common random numbers). Morris
screening (elementary effects, μ* and σ with bootstrap intervals) ranks the factors with few
ensembles; Sobol' indices (first-order S1 and total ST) apportion the variance, at more cost.
Points are evaluated one by one and, with a folder, saved as they finish, so a study can be
interrupted and resumed.
"""

import numpy as np
import xarray as xr

from ..config import load_config
from ..errors import ConfigError
from ..io import append_journal, claim_study_folder, read_journal
from .factors import check_factors
from .observables import OBSERVABLES, dem_observables

METHODS = ("morris", "sobol")
#: Morris grid levels (SALib's default: 4, an even number so that Δ = p / (2 (p - 1))).
MORRIS_LEVELS = 4


def sample_points(factors, method, samples, seed):
    """SALib's sample matrix, shape (points, factors), SI units.

    ``samples`` is the number of Morris trajectories (points = r (k + 1)) or Sobol's base
    sample N (points = N (k + 2), N a power of two).
    """
    problem = _problem(factors)
    if method == "morris":
        from SALib.sample import morris

        return morris.sample(problem, samples, num_levels=MORRIS_LEVELS, seed=seed)
    from SALib.sample import sobol

    return sobol.sample(problem, samples, calc_second_order=False, seed=seed)


def run_sensitivity(source, factors, method="morris", samples=10, drops=50, seed=0, overrides=None, folder=None,
                    progress=False, client=None):
    """Evaluate the DEM at every sample point and compute the sensitivity indices.

    Parameters
    ----------
    source : str, Path, dict or None
        The base config (preset name, TOML path or settings), as for :func:`galton.load_config`.
    factors : list of Factor
    method : {"morris", "sobol"}
    samples : int
        Morris trajectories r, or Sobol' base sample N (a power of two).
    drops, seed : int
        Drops per ensemble and the one seed they all use.
    overrides : dict, optional
        Config overrides applied to every point (e.g. a smaller board).
    folder : Path, optional
        Where ``points.json`` (the plan) and ``evaluations.jsonl`` (one line per finished
        point) are kept; an existing plan is resumed if it is the same study, refused if not.
    progress : bool
        A progress bar on stderr.
    client : distributed.Client, optional
        Run the points as tasks on this Dask cluster (see :mod:`galton.cluster`).

    Returns
    -------
    xarray.Dataset
        ``inputs`` (point, factor) and ``outputs`` (point, observable); the indices over
        (observable, factor): Morris ``mu_star``, ``mu_star_conf``, ``sigma``, ``mu`` in the
        observable's units; Sobol' ``S1``, ``S1_conf``, ``ST``, ``ST_conf``; and ``rank``
        (1: the most influential factor for that observable).
    """
    check_study(source, factors, method, samples, drops, overrides)
    points = sample_points(factors, method, samples, seed)
    plan = {"method": method, "samples": int(samples), "drops": int(drops), "seed": int(seed),
            "source": str(source), "overrides": {k: str(v) for k, v in (overrides or {}).items()},
            "factors": [[f.key, f.low, f.high, f.unit] for f in factors], "points": points.tolist()}
    done = _resume(folder, plan) if folder is not None else {}
    outputs = np.full((len(points), len(OBSERVABLES)), np.nan)
    from tqdm import tqdm

    from ..cluster import run_points

    remaining = [index for index in range(len(points)) if index not in done]
    arguments = [(source, {**(overrides or {}), **{f.key: f.setting(v) for f, v in zip(factors, points[index])}},
                  drops, seed) for index in remaining]
    with tqdm(total=len(points), initial=len(done), unit="point", desc="sensitivity", disable=not progress) as bar:
        for position, values in run_points(_point_outputs, arguments, client, "sensitivity-point"):
            index = remaining[position]
            done[index] = values
            if folder is not None:  # one line per finished point, in the order they finish
                append_journal(folder / "evaluations.jsonl", {"point": index, "outputs": values})
            bar.update()
    for index in range(len(points)):
        outputs[index] = done[index]
    return _indices(factors, method, points, outputs, seed)


def _point_outputs(source, settings, drops, seed):
    """Every observable (SI, in :data:`OBSERVABLES` order) of one point's DEM ensemble."""
    values, _ = dem_observables(load_config(source, settings), drops, seed)
    return [values[key] for key in OBSERVABLES]


def check_study(source, factors, method, samples, drops, overrides=None):
    """Refuse, before anything is created or run, a study that cannot run as asked."""
    if method not in METHODS:
        raise ConfigError("--method", method, f"must be one of {', '.join(METHODS)}")
    if int(samples) != samples or samples < 2:
        raise ConfigError("--samples", samples, "must be a whole number >= 2")
    if method == "sobol" and samples & (samples - 1):
        raise ConfigError("--samples", samples, "Sobol' sampling needs a power of two, e.g. 8, 16, 32")
    if drops < 8:
        raise ConfigError("--drops", drops, "at least 8 drops per point are needed to measure σ and the slope")
    check_factors(source, factors, overrides)


def _problem(factors):
    return {"num_vars": len(factors), "names": [f.key for f in factors], "bounds": [[f.low, f.high] for f in factors]}


def _indices(factors, method, points, outputs, seed):
    names = [f.key for f in factors]
    observables = list(OBSERVABLES)
    problem = _problem(factors)
    fields = ("mu_star", "mu_star_conf", "sigma", "mu") if method == "morris" else ("S1", "S1_conf", "ST", "ST_conf")
    table = {name: np.full((len(observables), len(factors)), np.nan) for name in fields}
    for j, key in enumerate(observables):
        y = outputs[:, j]
        if not np.all(np.isfinite(y)):
            continue  # an ensemble too small to measure it: no indices rather than wrong ones
        if method == "morris":
            from SALib.analyze import morris

            result = morris.analyze(problem, points, y, num_levels=MORRIS_LEVELS, conf_level=0.95, seed=seed)
        else:
            from SALib.analyze import sobol

            result = sobol.analyze(problem, y, calc_second_order=False, conf_level=0.95, seed=seed)
        for name in fields:
            table[name][j] = np.asarray(result[name], dtype=float)
    primary = table["mu_star" if method == "morris" else "ST"]
    order = np.argsort(-np.nan_to_num(primary, nan=-np.inf), axis=1)
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(1, len(factors) + 1)[None, :].repeat(len(observables), 0), axis=1)
    units = {key: OBSERVABLES[key][1] for key in observables}
    data = {name: (("observable", "factor"), values) for name, values in table.items()}
    data["rank"] = (("observable", "factor"), rank)
    data["inputs"] = (("point", "factor"), points)
    data["outputs"] = (("point", "observable"), outputs)
    return xr.Dataset(data, coords={"factor": names, "observable": observables,
                                    "observable_unit": ("observable", [units[k] for k in observables]),
                                    "observable_label": ("observable", [OBSERVABLES[k][0] for k in observables]),
                                    "factor_low": ("factor", [f.low for f in factors]),
                                    "factor_high": ("factor", [f.high for f in factors]),
                                    "factor_unit": ("factor", [f.unit for f in factors])},
                      attrs={"method": method, "seed": int(seed)})


def _resume(folder, plan):
    """Finished points of an earlier run of the same study in ``folder``, by index."""
    claim_study_folder(folder, plan, "points.json")
    return {int(entry["point"]): [np.nan if v is None else v for v in entry["outputs"]]
            for entry in read_journal(folder / "evaluations.jsonl")}
