"""Calibrating the map's kick amplitude c to a target (SPEC §5): the c for which the map
reproduces a DEM run's (or an experiment's) radial slope or exit σ on the same board.

The slope is not monotonic in c (trapped, drifting and diffusive windows alternate), so
every window of c that matches is reported, and the one chosen is said with the reason.
"""

import numpy as np

from ..errors import ConfigError
from .sweep import c_sweep

Z95 = 1.959963984540054

#: What can be matched: name -> (c-sweep variable, its standard error, summary key, unit).
TARGETS = {"slope": ("radial_slope", "radial_slope_stderr", "radial_slope_m2", "m²"),
           "sigma": ("exit_std", "exit_std_stderr", "exit_std_m", "m")}


def target_from_summary(summary, quantity):
    """(value, standard error) of a run's radial slope or exit σ from its summary.json (SI)."""
    _, _, key, _ = TARGETS[quantity]
    value = summary.get(key)
    if value is None:
        raise ConfigError("--target", None, f"the run reports no {key}")
    if quantity == "slope":
        return float(value), float(summary.get("radial_slope_stderr_m2") or 0.0)
    count = summary.get("exited", summary.get("drops", 0))
    return float(value), float(value / np.sqrt(2 * (count - 1))) if count > 1 else 0.0


def matching_windows(c, z):
    """Runs of consecutive c where the map matches the target: |z| ≤ 1.96 (within the 95 %
    interval of their combined errors), or z changes sign between two neighbours (the map
    crosses the target between them, however steeply). A list of (first index, last index)."""
    z = np.asarray(z, dtype=float)
    inside = np.abs(z) <= Z95
    crossing = np.zeros_like(inside)
    changes = np.flatnonzero(np.sign(z[:-1]) * np.sign(z[1:]) < 0)
    crossing[changes] = crossing[changes + 1] = True
    inside |= crossing
    windows, start = [], None
    for i, ok in enumerate(inside):
        if ok and start is None:
            start = i
        if not ok and start is not None:
            windows.append((start, i - 1))
            start = None
    if start is not None:
        windows.append((start, len(inside) - 1))
    return windows


def calibrate_map(board, release, c_values, target, target_error, quantity, drops, seed=0, client=None):
    """Scan c and find where the map reproduces the target.

    Parameters
    ----------
    board, release : Board, Release
        The target's board.
    c_values : array_like (m)
    target, target_error : float
        The target value and its standard error (SI; 0 for an exact number).
    quantity : {"slope", "sigma"}
    drops, seed : int
        Map drops per c and their seed.

    Returns
    -------
    (xarray.Dataset, dict)
        The sweep with ``z`` (the mismatch in combined standard errors) over c; and the
        result: ``windows`` (each: c range, best c where |z| is least, the c where the
        mismatch crosses zero if it does, mean diffusive fraction), ``chosen`` (index),
        ``reason`` and ``warnings``.
    """
    variable, error_variable, _, _ = TARGETS[quantity]
    sweep = c_sweep(board, release, c_values, drops, seed, client)
    value, error = sweep[variable].values, sweep[error_variable].values
    z = (value - target) / np.sqrt(error**2 + target_error**2)
    sweep["z"] = ("c", z, {"long_name": "(map - target) / combined standard error"})
    c = sweep.c.values
    found = []
    for first, last in matching_windows(c, z):
        span = slice(first, last + 1)
        best = first + int(np.nanargmin(np.abs(z[span])))
        crossing = None
        sign_change = np.flatnonzero(np.diff(np.sign(z[span])) != 0)
        if len(sign_change):  # linear interpolation of the mismatch to zero
            i = first + int(sign_change[0])
            crossing = float(c[i] - z[i] * (c[i + 1] - c[i]) / (z[i + 1] - z[i]))
        found.append({"c_low_m": float(c[first]), "c_high_m": float(c[last]), "c_best_m": float(c[best]),
                      "c_crossing_m": crossing, "points": last - first + 1,
                      "diffusive_fraction": float(np.mean(sweep.fraction_diffusive.values[span]))})
    warnings = []
    if not found:
        best = int(np.nanargmin(np.abs(z)))
        warnings.append(f"no c from {c[0]:.4g} m to {c[-1]:.4g} m matches within 95 %; the closest is "
                        f"c = {c[best]:.4g} m ({z[best]:+.2f} standard errors)")
        result = {"windows": [], "chosen": None, "reason": None, "c_m": float(c[best]), "c_low95_m": None,
                  "c_high95_m": None}
    else:
        # A real board's drops spread diffusively: prefer the window where the map is most
        # diffusive, then the widest (the most robust match), then the smallest c.
        order = sorted(range(len(found)), key=lambda k: (-round(found[k]["diffusive_fraction"], 2),
                                                          -found[k]["points"], found[k]["c_low_m"]))
        chosen = order[0]
        window = found[chosen]
        reason = (f"the most diffusive of {len(found)} matching windows (diffusive fraction "
                  f"{window['diffusive_fraction']:.2f})" if len(found) > 1 else "the only matching window")
        if len(found) > 1:
            warnings.append(f"{len(found)} windows of c match the target: " + "; ".join(
                f"{w['c_low_m'] / 0.0254:.4g}-{w['c_high_m'] / 0.0254:.4g} in" for w in found)
                + f"; chose {window['c_low_m'] / 0.0254:.4g}-{window['c_high_m'] / 0.0254:.4g} in, {reason}")
        estimate = window["c_crossing_m"] if window["c_crossing_m"] is not None else window["c_best_m"]
        step = float(np.median(np.diff(c))) if len(c) > 1 else 0.0
        result = {"windows": found, "chosen": chosen, "reason": reason, "c_m": estimate,
                  # the window's edges, widened by half a grid step to where the match ends
                  "c_low95_m": max(float(c[0]), window["c_low_m"] - 0.5 * step),
                  "c_high95_m": min(float(c[-1]), window["c_high_m"] + 0.5 * step)}
    result.update({"quantity": quantity, "target": target, "target_stderr": target_error, "drops": drops,
                   "seed": seed, "warnings": warnings})
    sweep.attrs.update({"quantity": quantity, "target": target, "target_stderr": target_error})
    return sweep, result
