"""The feed-rate study: one pour per feed rate, from balls that never meet on the board to a
crowded one, and what the spread and the residence time do across them.

Each rate's pour is a folder of its own under the study's (``rate-R``), saved as it
finishes; a study run again reuses the pours it finished (the same config and rate).
"""

from pathlib import Path

import numpy as np

from ..errors import ConfigError


def feed_rate_study(config, rates, folder, progress=False):
    """Pour ``config.pour.balls`` balls at each feed rate of ``rates`` (1/s).

    Returns
    -------
    xarray.Dataset
        Over ``rate`` (the set feed rate, 1/s): ``feed_rate_realised`` (1/s), ``exit_sigma``
        and its standard error (m), ``residence_mean`` and its standard error (s),
        ``ball_contacts_mean``, ``outcome`` (settled, clogged or time limit), ``wall_time``
        (s).
    """
    import copy

    import xarray as xr

    from ..analysis.pour import pour_summary
    from ..config import build_config
    from ..dem.pour import run_pour

    rates = np.asarray(sorted(set(float(rate) for rate in rates)))
    if len(rates) < 2 or (rates <= 0).any():
        raise ConfigError("--rates", list(rates), "give at least two positive feed rates")
    rows = []
    for rate in rates:
        # the same config but the rate, from its own settings (so its time limit follows, and
        # its record says the rate)
        settings = copy.deepcopy(config.settings)
        settings.setdefault("pour", {})["feed_rate"] = f"{float(rate)!r} / s"
        where = Path(folder) / f"rate-{rate:g}"
        where.mkdir(parents=True, exist_ok=True)
        # a finished pour of this config is returned as it is; one of another config refused
        ds = run_pour(build_config(settings, config.name), where, resume=True, progress=progress)
        summary = pour_summary(ds)
        n = max(summary["exited"], 2)
        rows.append((summary["feed_rate_realised_per_s"], summary["exit_sigma_m"],
                     summary["exit_sigma_m"] / np.sqrt(2 * (n - 1)), summary["residence_mean_s"],
                     summary["residence_sem_s"], summary["ball_contacts_mean"], summary["outcome"],
                     summary["wall_time_s"]))
    columns = list(zip(*rows))
    names = ("feed_rate_realised", "exit_sigma", "exit_sigma_se", "residence_mean", "residence_se",
             "ball_contacts_mean", "outcome", "wall_time")
    units = ("1/s", "m", "m", "s", "s", "", "", "s")
    return xr.Dataset({name: ("rate", np.asarray(values), {"units": unit} if unit else {})
                       for name, values, unit in zip(names, columns, units)},
                      coords={"rate": ("rate", rates, {"units": "1/s"})},
                      attrs={"balls": config.pour.balls, "config_name": config.name})
