"""Predictions of a calibration (SPEC §5): posterior samples run through the DEM, with
histories, to give what was not fitted (V_x, D by MSD and VACF, the exit histogram, another
board) with intervals.

Each draw is one parameter point from the calibration's posterior and one DEM ensemble at
it, analysed as ``galton run`` analyses its ensembles. A quantity's predictive distribution
mixes the two uncertainties a user would see: the parameters' (the spread between draws)
and the finite ensemble's (each draw's own standard error, added as a normal deviate).
Both are reported apart as well, so a reader sees which one dominates: a wider interval
from the parameters asks for a better measurement; one from the ensemble, for more drops.
Draws are journaled as they finish, so a prediction can be interrupted and resumed.
"""

import numpy as np

from ..analysis import analyze
from ..analysis.estimates import standard_error, summary_estimates
from ..config import load_config
from ..dem.runner import run_dem
from ..errors import ConfigError
from ..io import append_journal, claim_study_folder, read_journal
from .factors import setting

#: Quantity -> its key in a summary (the names of the measured-values file and the comparison).
PREDICTED = ("vx", "vy", "residence_time", "exit_std", "radial_slope", "D_msd", "D_vacf", "D_radial", "D_variance")
#: Normal deviates per draw for the ensemble part of the predictive distribution.
DEVIATES = 400


def draw_points(samples, count, seed):
    """``count`` rows of the posterior samples (samples, factors), chosen at random without
    replacement (seeded): the parameter points the predictions run at."""
    samples = np.asarray(samples)
    if count > len(samples):
        raise ConfigError("--samples", count, f"the calibration kept {len(samples)} posterior samples")
    return samples[np.random.default_rng(seed).choice(len(samples), count, replace=False)]


def predict(source, factors, points, drops=200, seed=0, overrides=None, folder=None, progress=False, client=None):
    """Run the DEM at each posterior point and summarise what it predicts.

    Parameters
    ----------
    source : str, Path, dict or None
        The board to predict (the calibrated one, or another), as for :func:`galton.load_config`.
    factors : list of (key, unit)
        The calibrated parameters, in the columns' order of ``points``.
    points : array (draws, factors)
        Posterior samples (SI), e.g. from :func:`draw_points`.
    drops, seed : int
        Drops per draw's ensemble and its seed (the same for every draw).
    overrides : dict, optional
        Config overrides for every draw (e.g. ``board.rows``).
    folder : Path, optional
        Where finished draws are journaled (resumable).
    progress : bool
    client : distributed.Client, optional
        Run each draw's batches on this Dask cluster.

    Returns
    -------
    dict
        ``quantities`` {name: {median, low68, high68, low95, high95, parameter_sd,
        ensemble_stderr, draws}} (SI); ``histogram`` {edges (m), median, low95, high95}:
        the share of drops per bin (one pin pitch, centred on the last row's pins);
        ``draws``: each draw's parameters and values.
    """
    overrides = dict(overrides or {})
    configs = [load_config(source, {**overrides, **point_settings(factors, point)}) for point in points]
    board = configs[0].board
    plan = {"source": str(source), "overrides": {k: str(v) for k, v in overrides.items()}, "drops": int(drops),
            "seed": int(seed), "factors": [list(f) for f in factors], "points": np.asarray(points).tolist()}
    journal = None
    if folder is not None:
        claim_study_folder(folder, plan, "plan.json")
        journal = folder / "draws.jsonl"
    done = {e["draw"]: e for e in read_journal(journal)} if journal else {}
    edges = _edges(board)
    from tqdm import tqdm

    with tqdm(total=len(points), initial=len(done), unit="draw", desc="prediction", disable=not progress) as bar:
        for index, config in enumerate(configs):
            if index in done:
                continue
            ds = run_dem(config, drops=drops, seed=seed, client=client)
            summary, _ = analyze(ds)
            estimates = summary_estimates(summary, "dem")
            exited = ds.exited.values.astype(bool)
            counts, _ = np.histogram(ds.exit_x.values[exited], bins=edges)
            entry = {"draw": index, "params": dict(zip([f[0] for f in factors], np.asarray(points[index]).tolist())),
                     "exited": int(exited.sum()), "drops": int(drops), "counts": counts.tolist(),
                     "values": {q: estimates[q].value if q in estimates else None for q in PREDICTED},
                     "stderr": {q: standard_error(estimates[q]) if q in estimates else None for q in PREDICTED}}
            done[index] = entry
            if journal:
                append_journal(journal, entry)
            bar.update()
    draws = [done[i] for i in range(len(points))]
    return {"quantities": _quantities(draws, seed), "histogram": _histogram(draws, edges),
            "draws": draws, "drops": int(drops), "seed": int(seed)}


def judge(prediction, measurements):
    """Each measured quantity against its prediction: the measured value, the predictive
    median and 95 % interval, z = (measured − median) / sqrt(s² + u²) with s the predictive
    standard deviation, and whether the measurement lies inside the interval."""
    verdicts = {}
    for m in measurements:
        entry = prediction["quantities"].get(m.name)
        if entry is None or entry["median"] is None:
            continue
        spread = (entry["high68"] - entry["low68"]) / 2
        combined = np.hypot(spread, m.uncertainty)
        verdicts[m.name] = {"measured": m.value, "measured_uncertainty": m.uncertainty, "median": entry["median"],
                            "low95": entry["low95"], "high95": entry["high95"],
                            "z": float((m.value - entry["median"]) / combined) if combined > 0 else None,
                            "inside95": bool(entry["low95"] - 1.96 * m.uncertainty <= m.value
                                             <= entry["high95"] + 1.96 * m.uncertainty)}
    return verdicts


def point_settings(factors, point):
    """Config overrides setting each ``(key, unit)`` of ``factors`` to its value in ``point`` (SI)."""
    return {key: setting(value, unit) for (key, unit), value in zip(factors, point)}


def _edges(board):
    """Bins of one pin pitch centred on the last row's pins, across the board's width (m,
    from the centre line), as ``galton run``'s exit histogram has them."""
    pitch = board.pin_pitch
    shift = ((board.rows - 1) % 2) * board.row_offset * pitch
    count = int(np.ceil(board.width / 2 / pitch)) + 1
    return shift - pitch / 2 + pitch * np.arange(-count, count + 1)


def _quantities(draws, seed):
    rng = np.random.default_rng(seed)
    result = {}
    for name in PREDICTED:
        values = np.array([np.nan if d["values"][name] is None else d["values"][name] for d in draws])
        errors = np.array([np.nan if d["stderr"][name] is None else d["stderr"][name] for d in draws])
        ok = np.isfinite(values)
        if ok.sum() < 2:
            result[name] = {"median": None, "draws": int(ok.sum())}
            continue
        noise = np.where(np.isfinite(errors[ok]), errors[ok], 0.0)
        mixture = (values[ok][:, None] + noise[:, None] * rng.standard_normal((ok.sum(), DEVIATES))).ravel()
        q = np.quantile(mixture, [0.025, 0.15865, 0.5, 0.84135, 0.975])
        result[name] = {"median": float(q[2]), "low68": float(q[1]), "high68": float(q[3]), "low95": float(q[0]),
                        "high95": float(q[4]), "parameter_sd": float(np.std(values[ok], ddof=1)),
                        "ensemble_stderr": float(np.median(noise)), "draws": int(ok.sum())}
    return result


def _histogram(draws, edges):
    shares = np.array([np.asarray(d["counts"], dtype=float) / max(1, d["exited"]) for d in draws])
    low, median, high = np.quantile(shares, [0.025, 0.5, 0.975], axis=0)
    return {"edges": edges.tolist(), "median": median.tolist(), "low95": low.tolist(), "high95": high.tolist()}
