"""Values measured on a real board: a small TOML file of named quantities with units.

Read by ``galton calibrate dem`` and ``galton compare``. The format (see
``docs/measured-example.toml``)::

    name = "my board at 70 deg"
    source = "where the numbers come from"

    [quantities]
    residence_time = { value = "7.9 s", uncertainty = "0.2 s" }
    exit_std = { value = "2.7 cm", uncertainty = "0.1 cm" }

``uncertainty`` is the standard (1σ) uncertainty of the value; it may be left out where
unknown (the value is then weighted by the simulation's own statistical error alone).
"""

import difflib
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .units import to_si

#: Quantity name in the file -> (summary key of the same quantity, unit kind, description).
QUANTITIES = {
    "residence_time": ("residence_time_mean_s", "time", "mean residence time"),
    "vy": ("vy_mean_m_s", "speed", "mean V_y = H / t"),
    "exit_std": ("exit_std_m", "length", "standard deviation of the exit positions"),
    "D_variance": ("D_variance_m2_s", "diffusivity", "D from the exit variance, σ² / 2t"),
    "radial_slope": ("radial_slope_m2", "area", "slope of r² against ln(N0 / (N0 - N))"),
    "vx": ("vx_mean_m_s", "speed", "mean V_x = Δx / t"),
    "D_msd": ("D_msd_m2_s", "diffusivity", "D from the mean squared displacement"),
    "D_vacf": ("D_vacf_m2_s", "diffusivity", "D from the velocity autocorrelation (Green-Kubo)"),
    "D_radial": ("D_radial_m2_s", "diffusivity", "D from the radial method"),
}

#: Quantities with a sign (a drift to the left is negative); every other one is positive.
SIGNED = ("vx",)

#: The quantities a DEM calibration can fit (ensembles run without histories).
CALIBRATED = ("residence_time", "vy", "exit_std", "D_variance", "radial_slope")


@dataclass(frozen=True)
class Measurement:
    """One measured quantity, SI units.

    Attributes
    ----------
    name : str
        Its name in the file (a key of :data:`QUANTITIES`).
    key : str
        The summary key of the same quantity in a galton run.
    value, uncertainty : float
        Value and standard uncertainty (0 when not given).
    """

    name: str
    key: str
    value: float
    uncertainty: float


def load_measured(path):
    """Read a measured-values TOML file.

    Returns
    -------
    (dict, list of Measurement)
        The file's ``name`` and ``source`` (strings, may be empty) and its quantities.

    Raises
    ------
    ConfigError
        For an unreadable file, an unknown quantity, a missing or malformed value or unit.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("--measured", str(path), "no such file")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError("--measured", str(path), f"not valid TOML ({exc})") from None
    unknown = set(data) - {"name", "source", "quantities"}
    if unknown:
        raise ConfigError(f"measured.{sorted(unknown)[0]}", None, "unknown key; known: name, source, quantities")
    quantities = data.get("quantities")
    if not isinstance(quantities, dict) or not quantities:
        raise ConfigError("measured.quantities", None, "missing: a [quantities] table of at least one value")
    measurements = []
    for name, entry in quantities.items():
        dotted = f"measured.quantities.{name}"
        if name not in QUANTITIES:
            close = difflib.get_close_matches(name, list(QUANTITIES), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known: {', '.join(QUANTITIES)}"
            raise ConfigError(dotted, None, "unknown quantity" + hint)
        if not isinstance(entry, dict) or "value" not in entry or set(entry) - {"value", "uncertainty"}:
            raise ConfigError(dotted, entry, "write { value = \"...\", uncertainty = \"...\" } with units")
        key, kind, _ = QUANTITIES[name]
        value = to_si(f"{dotted}.value", entry["value"], kind)
        uncertainty = to_si(f"{dotted}.uncertainty", entry["uncertainty"], kind) if "uncertainty" in entry else 0.0
        if not np.isfinite(value) or (value <= 0 and name not in SIGNED):
            raise ConfigError(f"{dotted}.value", entry["value"], "must be positive" if name not in SIGNED
                              else "must be a finite number")
        if not np.isfinite(uncertainty) or uncertainty < 0:
            raise ConfigError(f"{dotted}.uncertainty", entry["uncertainty"], "must not be negative")
        measurements.append(Measurement(name, key, float(value), float(uncertainty)))
    return {"name": str(data.get("name", "")), "source": str(data.get("source", ""))}, measurements
