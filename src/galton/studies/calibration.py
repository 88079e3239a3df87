"""Calibration of the DEM to measurements (SPEC §5): the uncertain parameters that reproduce
measured quantities, with an uncertainty of their own.

The objective is χ² = Σ (simulated - measured)² / (u_measured² + u_simulated²) over the
measured quantities, u_simulated being the ensemble's statistical error, so a noisy ensemble
is not over-fitted. Each trial is a DEM ensemble with the same seed (common random numbers,
so that trials differ by their parameters rather than by their release noise); Optuna's TPE
sampler, a Bayesian optimiser for noisy, expensive objectives, picks the trials. Trials are
journaled in the study folder as they finish, so a calibration can be interrupted and
resumed.

The uncertainty comes from linear models of the observables fitted over the trials (the
Gauss-Newton covariance (Jᵀ W J)⁻¹ about the best point, J the slopes, W the inverse
combined variances): observables are smooth in the parameters even where one noisy ensemble
makes χ² rough. A parameter on which no measured quantity depends significantly is reported
as not constrained, and parameters that each matter but cannot be separated by the measured
quantities (fewer independent combinations than parameters, or estimates correlated beyond
|ρ| = 0.8) are reported as degenerate.
"""

import numpy as np
from scipy import stats

from ..config import load_config
from ..errors import ConfigError
from ..io import claim_study_folder
from .factors import check_factors
from .observables import dem_observables

#: An interval over this share of its range is reported as not constrained.
UNCONSTRAINED_SHARE = 0.8
#: |correlation| of two parameter estimates past which the data cannot tell them apart.
DEGENERATE_CORRELATION = 0.8


def calibrate_dem(source, factors, measurements, trials=40, drops=100, seed=0, overrides=None, folder=None,
                  progress=False, client=None):
    """Find the parameters that reproduce measured quantities.

    Parameters
    ----------
    source : str, Path, dict or None
        The base config, as for :func:`galton.load_config`.
    factors : list of Factor
        The parameters to fit and their ranges.
    measurements : list of Measurement
        From :func:`galton.measured.load_measured`.
    trials : int
        Total DEM ensembles to evaluate (a resumed study runs only the rest).
    drops, seed : int
        Drops per ensemble and the one seed they all use (also the sampler's).
    overrides : dict, optional
        Config overrides for every trial.
    folder : Path, optional
        Where the trial journal is kept (resumable); in memory without it.
    progress : bool
        A progress bar on stderr.
    client : distributed.Client, optional
        Run each trial's ensemble batches on this Dask cluster (the trials themselves are
        sequential: each is chosen from those before it).

    Returns
    -------
    dict
        ``best`` {key: value (SI)}, ``chi2_min``, ``quantities`` (each with measured and
        simulated value, uncertainties and the residual in combined standard deviations),
        ``intervals`` (68.27 %) and ``intervals_95``: {key: {low, high, unconstrained,
        at_bound}} (an unconstrained parameter's interval is its whole range);
        ``degenerate`` (groups that cannot be told apart, with the reason), ``best_trial``
        and ``trials`` (every trial's parameters, χ² and simulated values). ``best`` is the
        linearised estimate; the residuals are those of the best trial.
    """
    import optuna

    check_calibration(source, factors, measurements, trials, drops, overrides)
    plan = {"drops": int(drops), "seed": int(seed), "source": str(source),
            "overrides": {k: str(v) for k, v in (overrides or {}).items()},
            "factors": [[f.key, f.low, f.high, f.unit] for f in factors],
            "measured": [[m.key, m.value, m.uncertainty] for m in measurements]}
    storage = None
    if folder is not None:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        claim_study_folder(folder, plan, "plan.json")
        storage = JournalStorage(JournalFileBackend(str(folder / "trials.journal")))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name="calibrate-dem", storage=storage, load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=seed))

    def objective(trial):
        point = {f.key: trial.suggest_float(f.key, f.low, f.high) for f in factors}
        config = load_config(source, {**(overrides or {}), **{f.key: f.setting(point[f.key]) for f in factors}})
        values, errors = dem_observables(config, drops, seed, client)
        trial.set_user_attr("values", {m.key: _finite(values[m.key]) for m in measurements})
        trial.set_user_attr("errors", {m.key: _finite(errors[m.key]) for m in measurements})
        return _chi2(measurements, values, errors)

    finished = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    remaining = int(trials) - len(finished)
    if remaining > 0:
        from tqdm import tqdm

        with tqdm(total=int(trials), initial=len(finished), unit="trial", desc="calibration",
                  disable=not progress) as bar:
            study.optimize(objective, n_trials=remaining, callbacks=[lambda *_: bar.update()])
    return _summarise(study, factors, measurements)


def check_calibration(source, factors, measurements, trials, drops, overrides=None):
    """Refuse, before anything is created or run, a calibration that cannot run as asked."""
    if int(trials) != trials or trials < 2:
        raise ConfigError("--trials", trials, "must be a whole number >= 2")
    if drops < 8:
        raise ConfigError("--drops", drops, "at least 8 drops per trial are needed to measure σ and the slope")
    if not measurements:
        raise ConfigError("--measured", None, "no measured quantity to calibrate against")
    from ..measured import CALIBRATED

    for m in measurements:
        if m.name not in CALIBRATED:
            raise ConfigError(f"measured.quantities.{m.name}", None, "a DEM calibration fits "
                              f"{', '.join(CALIBRATED)} (its ensembles keep no histories); leave it out here")
    check_factors(source, factors, overrides)


def _finite(value):
    return float(value) if np.isfinite(value) else None


def _chi2(measurements, values, errors):
    """χ² of simulated ``values`` (with their ``errors``) against the measurements; inf when
    a quantity could not be measured in the ensemble."""
    total = 0.0
    for m in measurements:
        value, error = values[m.key], errors[m.key]
        if not np.isfinite(value):
            return float("inf")
        variance = m.uncertainty**2 + (error**2 if np.isfinite(error) else 0.0)
        if variance <= 0:
            raise ConfigError(f"measured.quantities.{m.name}.uncertainty", None,
                              "needed: the simulation gives this quantity no statistical error")
        total += (value - m.value) ** 2 / variance
    return float(total)


def _summarise(study, factors, measurements):
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE and np.isfinite(t.value)]
    if not done:
        raise ConfigError("--vary", ", ".join(f.key for f in factors),
                          "no trial gave a finite χ² (too few drops exited); widen the ranges or add drops")
    chi2 = np.array([t.value for t in done])
    params = np.array([[t.params[f.key] for f in factors] for t in done])
    low = np.array([f.low for f in factors])
    span = np.array([f.high - f.low for f in factors])
    best = done[int(np.argmin(chi2))]
    simulated = np.array([[t.user_attrs["values"][m.key] for m in measurements] for t in done], dtype=float)
    errors = np.array([[t.user_attrs["errors"][m.key] or 0.0 for m in measurements] for t in done], dtype=float)
    measured = np.array([m.value for m in measurements])
    variance = np.array([m.uncertainty for m in measurements]) ** 2 + np.median(errors, axis=0) ** 2
    estimate, covariance, constrained, inseparable = _linearised_fit((params - low) / span, simulated, measured,
                                                                     variance, chi2)
    centre = low + span * estimate if estimate is not None else params[np.argmin(chi2)]
    intervals = {}
    for name, z in (("intervals", 1.0), ("intervals_95", stats.norm.ppf(0.975))):
        intervals[name] = {}
        for j, f in enumerate(factors):
            if constrained[j]:
                half = z * span[j] * np.sqrt(covariance[j, j])
                a, b = float(centre[j] - half), float(centre[j] + half)
            else:
                a, b = f.low, f.high
            wide = not constrained[j] or (b - a) / span[j] > UNCONSTRAINED_SHARE
            intervals[name][f.key] = {"low": a, "high": b, "unconstrained": bool(wide),
                                      "at_bound": bool(a < f.low or b > f.high)}
    degenerate = []
    if inseparable:
        degenerate.append({"factors": [factors[i].key for i in inseparable], "correlation": None,
                           "reason": "each changes the measured quantities, but fewer independent combinations "
                                     "are measured than there are parameters"})
    for i in range(len(factors)):
        for j in range(i + 1, len(factors)):
            if constrained[i] and constrained[j]:
                rho = covariance[i, j] / np.sqrt(covariance[i, i] * covariance[j, j])
                if abs(rho) > DEGENERATE_CORRELATION:
                    degenerate.append({"factors": [factors[i].key, factors[j].key], "correlation": float(rho),
                                       "reason": "their estimates are strongly correlated"})
    quantities = {}
    for m in measurements:
        value, error = best.user_attrs["values"][m.key], best.user_attrs["errors"][m.key] or 0.0
        combined = np.hypot(m.uncertainty, error)
        quantities[m.name] = {"key": m.key, "measured": m.value, "measured_uncertainty": m.uncertainty,
                              "simulated": value, "simulated_stderr": error,
                              "residual_sigma": (value - m.value) / combined if combined > 0 else None}
    return {"best": {f.key: float(centre[j]) for j, f in enumerate(factors)},
            "best_trial": {f.key: float(best.params[f.key]) for f in factors}, "chi2_min": float(best.value),
            "quantities_fitted": len(measurements), "parameters_fitted": len(factors), **intervals,
            "degenerate": degenerate, "quantities": quantities,
            "trials": [{"number": t.number, "chi2": float(t.value), **{f.key: float(t.params[f.key]) for f in factors},
                        **{f"simulated {k}": v for k, v in t.user_attrs["values"].items()}} for t in done]}


def _linear_models(x, simulated, trials, active, origin):
    """Least-squares y ≈ a + b·(x - x₀) of every observable over ``trials``: intercepts
    (observables,), slopes (parameters, observables) and the slopes' standard errors."""
    design = np.column_stack([np.ones(len(trials)), x[np.ix_(trials, active)] - origin[active]])
    inverse_normal = np.linalg.pinv(design.T @ design)
    coefficients = inverse_normal @ design.T @ simulated[trials]
    residual = simulated[trials] - design @ coefficients
    scatter = (residual**2).sum(0) / max(1, len(trials) - design.shape[1])
    return coefficients[0], coefficients[1:], np.sqrt(np.outer(np.diag(inverse_normal)[1:], scatter))


def _linearised_fit(x, simulated, measured, variance, chi2):
    """Gauss-Newton on linear models of the observables (x scaled to [0, 1]).

    Which parameters the data constrain is judged over every trial: a parameter no
    observable depends on by more than 2 standard errors of its slope is set aside as
    unconstrained, and parameters that all matter but whose Fisher matrix F = Jᵀ W J is
    singular (fewer independent combinations measured than parameters) are inseparable.
    The estimate and its covariance F⁻¹ come from the better half of the trials, around the
    best one x₀ (a local linearisation): x₀ + F⁻¹ Jᵀ W (measured - a), with weights
    W = 1 / (u_measured² + u_simulated²). Fitting the observables, not χ², keeps the ensemble
    noise of single trials out of the curvature.

    Returns (estimate, covariance, constrained, inseparable): the estimate is None when no
    parameter is constrained.
    """
    k = x.shape[1]
    order = np.argsort(chi2)
    origin = x[order[0]]
    weights = 1.0 / variance
    covariance = np.full((k, k), np.nan)
    constrained = np.zeros(k, dtype=bool)
    active = list(range(k))
    while active and len(order) >= len(active) + 3:
        _, slopes, errors = _linear_models(x, simulated, order, active, origin)
        significance = np.max(np.abs(slopes) / np.maximum(errors, 1e-300), axis=1)
        if significance.min() > 2.0:
            break
        active.pop(int(np.argmin(significance)))
    else:
        return None, covariance, constrained, []
    fisher = (slopes * weights) @ slopes.T
    if np.linalg.cond(fisher) > 1e8:
        return None, covariance, constrained, list(active)
    local = order[: max(len(active) + 4, len(order) // 2)]
    intercept, local_slopes, _ = _linear_models(x, simulated, local, active, origin)
    local_fisher = (local_slopes * weights) @ local_slopes.T
    if np.linalg.cond(local_fisher) < 1e8:  # else the global linearisation serves
        intercept, slopes, fisher = intercept, local_slopes, local_fisher
    else:
        intercept = _linear_models(x, simulated, order, active, origin)[0]
    inverse = np.linalg.inv(fisher)
    estimate = origin.copy()
    estimate[active] = np.clip(origin[active] + inverse @ (slopes * weights) @ (measured - intercept), 0.0, 1.0)
    covariance[np.ix_(active, active)] = inverse
    constrained[active] = True
    return estimate, covariance, constrained, []
