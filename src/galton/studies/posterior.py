"""The posterior of a calibration: Gaussian-process emulators of the observables, sampled
by MCMC, and what the samples say in words.

Why this method. A DEM ensemble is expensive (seconds), noisy (a finite number of drops)
and non-linear in its parameters, and two parameters can trade against each other along a
valley (a stiffer pin and a more slippery plate give the same residence time). Following
Kennedy & O'Hagan (2001, J. R. Stat. Soc. B 63:425), each observable gets a Gaussian-process
emulator (scikit-learn) fitted to the trials, its known statistical error per trial as the
noise; the measurements' likelihood is then evaluated on the emulators, whose own
uncertainty adds to the measurement's, and sampled by an affine-invariant ensemble MCMC
(emcee; Goodman & Weare 2010), which follows curved, degenerate valleys without tuning.
Tens of ensembles suffice, where ABC-SMC would need thousands, and a valley stays a valley:
the samples spread along it instead of collapsing to a point. The prior is uniform over
each factor's range. No model-discrepancy term is fitted: with a handful of measured
numbers it could not be told from the parameters; the measurement uncertainties carry it.

Coordinates: parameters are scaled to the unit cube, z = (x - low) / (high - low).
"""

from dataclasses import dataclass

import numpy as np

#: A combination whose posterior spread is below this share of the prior's is fixed by the data.
FIXED_SHRINK = 0.5
#: A 95 % interval over this share of its range is reported as not constrained.
UNCONSTRAINED_SHARE = 0.8
#: |correlation| of two parameters' posterior samples past which they trade against each other.
DEGENERATE_CORRELATION = 0.6
#: A unit direction with a second component at least this large mixes several parameters.
MIXED_COMPONENT = 0.35


class Emulator:
    """Gaussian-process emulators of each observable over the unit cube of parameters.

    Parameters
    ----------
    z : array (trials, parameters)
        Trial points in unit-cube coordinates.
    values, errors : array (trials, observables)
        Simulated values and their statistical standard errors (NaN where not measured:
        such a trial is left out of that observable's emulator).
    seed : int
        For the optimiser's restarts.

    Each emulator is a constant times an anisotropic squared-exponential kernel plus a white
    noise, on values standardised to zero mean and unit variance, with each trial's squared
    standard error as its own noise. The white noise is the trials' scatter about a smooth
    trend beyond their stated errors (a chaotic board jumps between regimes as a parameter
    moves); it is kept as ``scatter`` (SI standard deviation per observable), since no
    measurement can place the parameters more finely than that.
    """

    def __init__(self, z, values, errors, seed=0):
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        z = np.asarray(z, dtype=float)
        k = z.shape[1]
        self.models, self.centre, self.scale, self.white = [], [], [], []
        for j in range(values.shape[1]):
            ok = np.isfinite(values[:, j])
            if ok.sum() < 3:
                raise ValueError(f"observable {j}: fewer than 3 trials measured it")
            y = values[ok, j]
            centre, scale = float(y.mean()), float(y.std()) or 1.0
            error = np.where(np.isfinite(errors[ok, j]), errors[ok, j], np.nanmedian(errors[ok, j]))
            noise = np.maximum(np.nan_to_num((error / scale) ** 2), 1e-10)
            kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.full(k, 0.5), (0.03, 30.0)) \
                + WhiteKernel(1e-3, (1e-8, 1.0))
            model = GaussianProcessRegressor(kernel, alpha=noise, n_restarts_optimizer=3, random_state=seed)
            with warnings.catch_warnings():  # a hyperparameter at its bound (no white noise) is an answer
                warnings.simplefilter("ignore", ConvergenceWarning)
                model.fit(z[ok], (y - centre) / scale)
            self.models.append(model)
            self.centre.append(centre)
            self.scale.append(scale)
            self.white.append(float(model.kernel_.k2.noise_level))
        self.scatter = np.array(self.scale) * np.sqrt(self.white)

    def predict(self, z):
        """Emulated means and standard deviations of the mean (the white noise left out),
        both (points, observables), SI."""
        z = np.atleast_2d(z)
        mean = np.empty((len(z), len(self.models)))
        sd = np.empty_like(mean)
        for j, model in enumerate(self.models):
            m, s = model.predict(z, return_std=True)
            mean[:, j] = self.centre[j] + self.scale[j] * m
            sd[:, j] = self.scale[j] * np.sqrt(np.maximum(s**2 - self.white[j], 0.0))
        return mean, sd


def log_posterior(emulator, measured, uncertainty):
    """log p(z | data) up to a constant, vectorised over points z (n, k): a uniform prior
    on the unit cube and independent Gaussian measurements whose variance is the
    measurement's plus the emulator's and the trials' scatter, u² + s(z)² + scatter²."""
    measured = np.asarray(measured, dtype=float)
    variance_measured = np.asarray(uncertainty, dtype=float) ** 2 + emulator.scatter**2

    def evaluate(z):
        z = np.atleast_2d(z)
        result = np.full(len(z), -np.inf)
        inside = np.all((z >= 0.0) & (z <= 1.0), axis=1)
        if inside.any():
            mean, sd = emulator.predict(z[inside])
            variance = variance_measured + sd**2
            result[inside] = -0.5 * np.sum((mean - measured) ** 2 / variance + np.log(variance), axis=1)
        return result

    return evaluate


@dataclass(frozen=True)
class Chain:
    """MCMC samples of the posterior.

    Attributes
    ----------
    z : array (samples, parameters)
        Unit-cube coordinates, burn-in discarded, thinned.
    log_prob : array (samples,)
    acceptance : float
        Mean acceptance fraction of the walkers (0.2-0.5 is healthy).
    autocorrelation : float
        Largest integrated autocorrelation time over the parameters, in steps (emcee's
        estimate; NaN when the chain is too short for one).
    walkers, steps : int
    """

    z: np.ndarray
    log_prob: np.ndarray
    acceptance: float
    autocorrelation: float
    walkers: int
    steps: int


def sample(log_prob, dimensions, seed=0, walkers=None, steps=1500):
    """Sample ``log_prob`` (vectorised, see :func:`log_posterior`) with emcee.

    The walkers start from a crude posterior sample: 4000 uniform points resampled by their
    posterior weight, so no burn-in is spent finding the mode; the first half of the chain
    is discarded all the same.
    """
    import logging

    import emcee

    logging.getLogger("emcee").setLevel(logging.ERROR)  # its short-chain warning; the estimate is reported

    walkers = walkers or max(24, 4 * dimensions)
    walkers += walkers % 2
    rng = np.random.default_rng(seed)
    candidates = rng.random((4000, dimensions))
    weight = log_prob(candidates)
    weight = np.exp(weight - weight.max())
    few = np.count_nonzero(weight) < walkers  # a sharp posterior: repeat its few points, the jitter parts them
    start = candidates[rng.choice(len(candidates), walkers, replace=few, p=weight / weight.sum())]
    start = np.clip(start + 1e-4 * rng.standard_normal(start.shape), 0.0, 1.0)
    sampler = emcee.EnsembleSampler(walkers, dimensions, log_prob, vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(start, steps, progress=False)
    thin = 5
    z = sampler.get_chain(discard=steps // 2, thin=thin, flat=True)
    log_p = sampler.get_log_prob(discard=steps // 2, thin=thin, flat=True)
    try:
        tau = float(np.max(sampler.get_autocorr_time(discard=steps // 2, quiet=True)))
    except Exception:  # emcee refuses an estimate from too short a chain
        tau = float("nan")
    return Chain(z, log_p, float(np.mean(sampler.acceptance_fraction)), tau, walkers, steps)


def maximin_points(candidates, existing, count, first=None):
    """``count`` points from ``candidates`` (n, k), each in turn the one farthest from
    ``existing`` and those already chosen: a space-filling design inside the posterior.
    ``first``, if given, is taken first (the posterior's best point)."""
    chosen = [] if first is None else [np.asarray(first)]
    reference = np.vstack([existing, *chosen]) if len(existing) or chosen else np.empty((0, candidates.shape[1]))
    distance = np.min(np.linalg.norm(candidates[:, None, :] - reference[None, :, :], axis=2), axis=1) \
        if len(reference) else np.full(len(candidates), np.inf)
    while len(chosen) < count:
        pick = int(np.argmax(distance))
        chosen.append(candidates[pick])
        distance = np.minimum(distance, np.linalg.norm(candidates - candidates[pick], axis=1))
    return np.array(chosen[:count])


def describe(chain, factors):
    """The posterior in numbers and words.

    Parameters
    ----------
    chain : Chain
    factors : list of Factor
        The parameters (their keys and ranges, SI).

    Returns
    -------
    dict
        ``estimate`` {key: value}: the sampled point of highest posterior density (a point
        of the valley where there is one); ``median``; ``intervals`` (68.27 %) and
        ``intervals_95`` {key: {low, high, unconstrained, at_bound, pushed}}: central
        credible intervals, ``pushed`` "low"/"high" where the posterior piles against a
        range end (the data push it there), ``unconstrained`` where the 95 % interval spans
        over 80 % of the range; ``correlation`` (k, k); ``directions``: the principal axes
        of the posterior in prior-standardised coordinates, each ``fixed`` (its spread is
        under half the prior's) or ``free``, with its shrink factor, its unit vector and the
        step of one posterior standard deviation along it in SI units, said in ``text``;
        ``degenerate``: pairs that trade against each other, with their correlation.
    """
    keys = [f.key for f in factors]
    low = np.array([f.low for f in factors])
    span = np.array([f.high - f.low for f in factors])
    x = low + span * chain.z
    best = x[int(np.argmax(chain.log_prob))]
    result = {"estimate": dict(zip(keys, best.tolist())),
              "median": dict(zip(keys, np.median(x, axis=0).tolist()))}
    wide_low, wide_high = np.quantile(x, [0.025, 0.975], axis=0)
    # a parameter is unconstrained by its 95 % interval, whichever interval is asked
    unconstrained = (wide_high - wide_low) / span > UNCONSTRAINED_SHARE
    pushed = [_pushed(chain.z[:, j]) for j in range(len(factors))]
    for name, share in (("intervals", 0.6827), ("intervals_95", 0.95)):
        lo, hi = np.quantile(x, [(1 - share) / 2, (1 + share) / 2], axis=0)
        result[name] = {f.key: {"low": float(lo[j]), "high": float(hi[j]), "unconstrained": bool(unconstrained[j]),
                                **pushed[j]} for j, f in enumerate(factors)}
    k = len(keys)
    standard = chain.z * np.sqrt(12.0)  # the uniform prior has unit variance in these coordinates
    covariance = np.atleast_2d(np.cov(standard, rowvar=False))
    sd = np.sqrt(np.diag(covariance))
    result["correlation"] = (covariance / np.outer(sd, sd)).tolist() if k > 1 else [[1.0]]
    eigenvalues, vectors = np.linalg.eigh(covariance)
    directions = []
    for value, vector in zip(eigenvalues, vectors.T):
        vector = vector * np.sign(vector[np.argmax(np.abs(vector))])
        shrink = float(np.sqrt(max(value, 0.0)))
        step = vector * shrink * span / np.sqrt(12.0)
        kind = "fixed" if shrink < FIXED_SHRINK else "free"
        directions.append({"kind": kind, "shrink": shrink, "vector": dict(zip(keys, vector.tolist())),
                           "step": dict(zip(keys, step.tolist())), "text": _direction_text(kind, shrink, keys, vector,
                                                                                           step)})
    result["directions"] = directions
    degenerate = []
    for i in range(k):
        for j in range(i + 1, k):
            rho = result["correlation"][i][j]
            if abs(rho) > DEGENERATE_CORRELATION:
                degenerate.append({"factors": [keys[i], keys[j]], "correlation": float(rho),
                                   "reason": f"they trade against each other (posterior correlation {rho:+.2f}): "
                                             "the data fix a combination of them, not each"})
    for direction in directions:
        mixed = sorted(np.abs(list(direction["vector"].values())))[-2:] if k > 1 else [0.0]
        if direction["kind"] == "free" and k > 1 and mixed[0] >= MIXED_COMPONENT:
            involved = [key for key, c in direction["vector"].items() if abs(c) >= MIXED_COMPONENT]
            if not any(set(involved) == set(g["factors"]) for g in degenerate):
                degenerate.append({"factors": involved, "correlation": None,
                                   "reason": "they move together along a valley of equally good fits "
                                             f"({direction['shrink']:.0%} of the ranges' spread along it)"})
    result["degenerate"] = degenerate
    return result


def _pushed(z):
    """Whether the marginal piles against a range end: its densest tenth of the range is the
    end's and holds more than twice its prior share."""
    counts, _ = np.histogram(z, bins=10, range=(0.0, 1.0))
    share = counts / max(1, len(z))
    end = None
    if np.argmax(counts) == 0 and share[0] > 0.2:
        end = "low"
    elif np.argmax(counts) == 9 and share[9] > 0.2:
        end = "high"
    return {"pushed": end, "at_bound": end is not None}


def _direction_text(kind, shrink, keys, vector, step):
    """One principal axis of the posterior in words."""
    if kind == "fixed":
        terms = [(c, key) for key, c in zip(keys, vector) if abs(c) >= 0.1]
        combination = "".join(f"{' − ' if c < 0 else ' + ' if n else ''}{abs(c):.2f} × {key}"
                              for n, (c, key) in enumerate(terms)).replace(" − ", "−", 1 if terms[0][0] < 0 else 0)
        return (f"the data fix {combination} (each in units of its range): its posterior spread is "
                f"{shrink:.0%} of what the ranges alone allow")
    move = " together with ".join(f"{key} {s:+.3g}" for key, c, s in zip(keys, vector, step) if abs(c) >= 0.1)
    return (f"the data leave a direction free: {move} (one posterior standard deviation, {shrink:.0%} of the "
            "ranges' own spread) fits the measurements as well")
