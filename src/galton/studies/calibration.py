"""Calibration of the DEM to measurements (SPEC §5): the posterior of the uncertain
parameters given measured quantities, a confirmation run at its estimate, and the
directions the data leave free.

The design runs in waves. Wave 0 is a Latin hypercube over the factors' ranges; after each
wave, Gaussian-process emulators of the observables are fitted to every trial so far and
the posterior is sampled on them by MCMC (:mod:`galton.studies.posterior`); the next wave's
points are its best point and a space-filling (maximin) choice among its samples, so new
trials go where the posterior is and refine the emulators there. Each trial is a DEM
ensemble with the same seed (common random numbers, so that trials differ by their
parameters rather than by their release noise). Waves and trials are journaled as they are
planned and finish, so a calibration can be interrupted and resumed, and a larger
``trials`` continues it. At the end a confirmation ensemble with more drops runs at the
estimate; the residuals reported are its own.
"""

import numpy as np

from ..config import load_config
from ..errors import ConfigError
from ..io import append_journal, claim_study_folder, read_journal
from . import posterior
from .factors import check_factors
from .observables import dem_observables

#: Steps of the final MCMC, and of each wave's (which only places the next trials).
MCMC_STEPS = 3000
WAVE_MCMC_STEPS = 1000
#: Posterior samples kept with the result (for predictions and the corner plot).
KEPT_SAMPLES = 4000


def calibrate_dem(source, factors, measurements, trials=40, drops=100, seed=0, overrides=None, folder=None,
                  progress=False, client=None, confirm_drops=None):
    """The posterior of the parameters given measured quantities.

    Parameters
    ----------
    source : str, Path, dict or None
        The base config, as for :func:`galton.load_config`.
    factors : list of Factor
        The parameters to fit and their ranges (the uniform prior).
    measurements : list of Measurement
        From :func:`galton.measured.load_measured`. A quantity without an uncertainty is
        given the trials' median statistical error (the only scale there is), and said so.
    trials : int
        DEM ensembles in the design (a resumed study runs only the rest).
    drops, seed : int
        Drops per trial ensemble and the one seed they all use (also the design's).
    overrides : dict, optional
        Config overrides for every trial.
    folder : Path, optional
        Where the journal is kept (resumable); in memory without it.
    progress : bool
        A progress bar on stderr.
    client : distributed.Client, optional
        Run each wave's trials as tasks on this Dask cluster.
    confirm_drops : int, optional
        Drops of the confirmation ensemble at the estimate (default 4 × ``drops``).

    Returns
    -------
    dict
        ``best`` (= ``estimate``) and ``median`` {key: SI}; ``intervals`` (68.27 %) and
        ``intervals_95`` {key: {low, high, unconstrained, at_bound, pushed}};
        ``correlation``, ``directions`` and ``degenerate`` (see
        :func:`galton.studies.posterior.describe`); ``quantities``: per measured quantity
        the measured value and uncertainty, the confirmation's simulated value and standard
        error, the residual in combined standard deviations and the emulator's value there;
        ``confirmation`` {drops, seed, chi2}; ``best_trial`` and ``chi2_min`` (the design's
        lowest-χ² trial, for reference); ``mcmc`` (walkers, steps, acceptance,
        autocorrelation); ``trials`` (each trial's wave, parameters, χ² and values);
        ``posterior_samples`` (samples, factors) SI and ``posterior_log_prob``.
    """
    confirm_drops = int(confirm_drops or 4 * drops)
    check_calibration(source, factors, measurements, trials, drops, overrides, confirm_drops)
    plan = {"method": "gp-emcee", "drops": int(drops), "seed": int(seed), "source": str(source),
            "overrides": dict(overrides or {}),  # TOML values as given: `galton predict` reuses them
            "factors": [[f.key, f.low, f.high, f.unit] for f in factors],
            "measured": [[m.key, m.value, m.uncertainty] for m in measurements]}
    journal = None
    if folder is not None:
        claim_study_folder(folder, plan, "plan.json")
        journal = folder / "journal.jsonl"
    entries = read_journal(journal) if journal else []
    waves = [e["points"] for e in entries if e["kind"] == "wave"]
    done = {(e["wave"], e["index"]): e for e in entries if e["kind"] == "trial"}

    def record(entry):
        if journal:
            append_journal(journal, entry)

    from tqdm import tqdm

    k = len(factors)
    first = min(int(trials), max(2 * k + 2, int(np.ceil(0.4 * trials))))
    with tqdm(total=int(trials), initial=min(len(done), int(trials)), unit="trial", desc="calibration",
              disable=not progress) as bar:
        wave = 0
        while True:
            if wave == len(waves):
                planned = sum(len(w) for w in waves)
                if planned >= trials:
                    break
                if wave == 0:
                    from scipy.stats import qmc

                    points = qmc.LatinHypercube(d=k, seed=seed).random(first)
                else:
                    size = min(int(trials) - planned, max(2, int(np.ceil((trials - first) / 4))))
                    points = _next_wave(factors, measurements, done, size, seed + wave)
                waves.append(np.asarray(points).tolist())
                record({"kind": "wave", "wave": wave, "points": waves[wave]})
            _run_wave(source, factors, overrides, drops, seed, wave, waves[wave], done, record, client, bar)
            wave += 1
    finished = [done[key] for key in sorted(done)]
    z, values, errors = _arrays(finished, measurements)
    emulator = posterior.Emulator(z, values, errors, seed)
    measured = np.array([m.value for m in measurements])
    uncertainty = _uncertainties(measurements, errors)
    chain = posterior.sample(posterior.log_posterior(emulator, measured, uncertainty), k, seed, steps=MCMC_STEPS)
    summary = posterior.describe(chain, factors)
    estimate = summary["estimate"]
    confirmation = next((e for e in entries if e["kind"] == "confirmation" and e["drops"] == confirm_drops
                         and np.allclose([e["params"][f.key] for f in factors], [estimate[f.key] for f in factors],
                                         rtol=0, atol=1e-12)), None)
    if confirmation is None:
        config = load_config(source, {**(overrides or {}), **{f.key: f.setting(estimate[f.key]) for f in factors}})
        sim, err = dem_observables(config, confirm_drops, seed, client)
        confirmation = {"kind": "confirmation", "drops": confirm_drops, "params": estimate,
                        "values": {m.key: sim[m.key] for m in measurements},
                        "errors": {m.key: err[m.key] for m in measurements}}
        record(confirmation)
    emulated, emulated_sd = emulator.predict(np.array([[(estimate[f.key] - f.low) / (f.high - f.low)
                                                        for f in factors]]))
    quantities, chi2 = {}, 0.0
    for j, m in enumerate(measurements):
        value = _float(confirmation["values"][m.key])
        error = _float(confirmation["errors"][m.key])
        combined = np.hypot(uncertainty[j], error if np.isfinite(error) else 0.0)
        residual = (value - m.value) / combined if combined > 0 and np.isfinite(value) else float("nan")
        chi2 += residual**2
        quantities[m.name] = {"key": m.key, "measured": m.value, "measured_uncertainty": m.uncertainty,
                              "uncertainty_used": float(uncertainty[j]),
                              "uncertainty_given": bool(m.uncertainty > 0), "simulated": value,
                              "simulated_stderr": error, "residual_sigma": residual,
                              "emulated": float(emulated[0, j]), "emulated_sd": float(emulated_sd[0, j])}
    trial_chi2 = [_chi2(t, measurements, uncertainty) for t in finished]
    best_trial = finished[int(np.nanargmin(trial_chi2))] if np.any(np.isfinite(trial_chi2)) else finished[0]
    keep = np.random.default_rng(seed).permutation(len(chain.z))[:KEPT_SAMPLES]
    low = np.array([f.low for f in factors])
    span = np.array([f.high - f.low for f in factors])
    return {"method": "Gaussian-process emulators (scikit-learn) of each observable, posterior sampled by MCMC "
                      "(emcee), trials placed in waves inside the posterior",
            "best": estimate, **summary, "quantities": quantities,
            "confirmation": {"drops": confirm_drops, "seed": int(seed), "chi2": float(chi2)},
            "quantities_fitted": len(measurements), "parameters_fitted": k,
            "best_trial": best_trial["params"], "chi2_min": float(np.nanmin(trial_chi2)),
            "mcmc": {"walkers": chain.walkers, "steps": chain.steps, "acceptance": chain.acceptance,
                     "autocorrelation_steps": chain.autocorrelation, "samples": int(len(chain.z))},
            "trials": [{"wave": t["wave"], "chi2": c, **t["params"],
                        **{f"simulated {key}": _float(v) for key, v in t["values"].items()}}
                       for t, c in zip(finished, trial_chi2)],
            "posterior_samples": low + span * chain.z[keep], "posterior_log_prob": chain.log_prob[keep],
            "factor_units": {f.key: f.unit for f in factors}}


def check_calibration(source, factors, measurements, trials, drops, overrides=None, confirm_drops=None):
    """Refuse, before anything is created or run, a calibration that cannot run as asked."""
    if int(trials) != trials or trials < 2:
        raise ConfigError("--trials", trials, "must be a whole number >= 2")
    if drops < 8:
        raise ConfigError("--drops", drops, "at least 8 drops per trial are needed to measure σ and the slope")
    if confirm_drops is not None and confirm_drops < drops:
        raise ConfigError("--confirm-drops", confirm_drops, f"must be at least --drops ({drops})")
    if not measurements:
        raise ConfigError("--measured", None, "no measured quantity to calibrate against")
    from ..measured import CALIBRATED

    for m in measurements:
        if m.name not in CALIBRATED:
            raise ConfigError(f"measured.quantities.{m.name}", None, "a DEM calibration fits "
                              f"{', '.join(CALIBRATED)} (its ensembles keep no histories); leave it out here, "
                              "and judge it with `galton predict`")
    check_factors(source, factors, overrides)
    if trials < 2 * len(factors) + 2:
        raise ConfigError("--trials", trials, f"at least {2 * len(factors) + 2} trials are needed to emulate "
                          f"{len(factors)} parameters")


def _run_wave(source, factors, overrides, drops, seed, wave, points, done, record, client, bar):
    """Run the wave's trials not yet done, journaling each as it finishes."""
    from ..cluster import run_points

    remaining = [i for i in range(len(points)) if (wave, i) not in done]
    params = {i: {f.key: f.low + z * (f.high - f.low) for f, z in zip(factors, points[i])} for i in remaining}
    arguments = [(source, {**(overrides or {}), **{f.key: f.setting(params[i][f.key]) for f in factors}}, drops, seed)
                 for i in remaining]
    for position, (values, errors) in run_points(_trial, arguments, client, "calibration-trial"):
        i = remaining[position]
        entry = {"kind": "trial", "wave": wave, "index": i, "z": points[i], "params": params[i],
                 "values": values, "errors": errors}
        done[(wave, i)] = entry
        record(entry)
        bar.update()


def _trial(source, settings, drops, seed):
    """One trial: the observables of a DEM ensemble and their standard errors (SI)."""
    return dem_observables(load_config(source, settings), drops, seed)


def _next_wave(factors, measurements, done, size, seed):
    """The next wave's unit-cube points: the posterior's best point, then a maximin choice
    among its samples, given the trials so far."""
    finished = [done[key] for key in sorted(done)]
    z, values, errors = _arrays(finished, measurements)
    emulator = posterior.Emulator(z, values, errors, seed)
    log_prob = posterior.log_posterior(emulator, [m.value for m in measurements],
                                       _uncertainties(measurements, errors))
    chain = posterior.sample(log_prob, len(factors), seed, steps=WAVE_MCMC_STEPS)
    rng = np.random.default_rng(seed)
    candidates = chain.z[rng.choice(len(chain.z), min(500, len(chain.z)), replace=False)]
    return posterior.maximin_points(candidates, z, size, first=chain.z[int(np.argmax(chain.log_prob))])


def _arrays(finished, measurements):
    z = np.array([t["z"] for t in finished], dtype=float)
    values = np.array([[_float(t["values"][m.key]) for m in measurements] for t in finished])
    errors = np.array([[_float(t["errors"][m.key]) for m in measurements] for t in finished])
    if not np.isfinite(values).any(axis=0).all() or np.isfinite(values).sum(axis=0).min() < 3:
        raise ConfigError("--vary", None, "fewer than 3 trials measured every quantity (too few drops exited); "
                          "widen the ranges or add drops")
    return z, values, errors


def _uncertainties(measurements, errors):
    """Each measurement's standard uncertainty; the trials' median statistical error where
    the file gives none."""
    median = np.nanmedian(errors, axis=0)
    return np.array([m.uncertainty if m.uncertainty > 0 else median[j] for j, m in enumerate(measurements)])


def _chi2(trial, measurements, uncertainty):
    """χ² of one trial against the measurements (its own statistical errors included)."""
    total = 0.0
    for j, m in enumerate(measurements):
        value, error = _float(trial["values"][m.key]), _float(trial["errors"][m.key])
        if not np.isfinite(value):
            return float("nan")
        total += (value - m.value) ** 2 / (uncertainty[j] ** 2 + (error**2 if np.isfinite(error) else 0.0))
    return float(total)


def _float(value):
    return float("nan") if value is None else float(value)
