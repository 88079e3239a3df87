"""Uncertain parameters of a study: a config key and the range it is varied over."""

from dataclasses import dataclass

import numpy as np

from ..config import SCHEMA, load_config
from ..errors import ConfigError
from ..units import SI_UNITS, to_si


@dataclass(frozen=True)
class Factor:
    """One uncertain parameter: a config key and its range, in SI units.

    Attributes
    ----------
    key : str
        Dotted config key, e.g. ``"back_plate.friction"``.
    low, high : float
        Range (SI units of the key's kind).
    unit : str
        SI unit written into the config for each sample ('' for plain numbers).
    """

    key: str
    low: float
    high: float
    unit: str = ""

    def setting(self, value):
        """The config value for ``value`` (SI): a float, or a string with the SI unit."""
        return setting(value, self.unit)


def setting(value, unit):
    """The config value of an SI ``value`` whose SI unit is ``unit`` ('' for plain numbers)."""
    return float(value) if not unit else f"{float(value)!r} {unit}"


def parse_factor(text, option="--vary"):
    """A :class:`Factor` from ``KEY=LO:HI`` (with units where the key has them).

    Raises
    ------
    ConfigError
        For an unknown key, a key that is not a continuous number, bad bounds or LO ≥ HI.
    """
    key, sep, bounds = text.partition("=")
    parts = bounds.split(":")
    if not sep or len(parts) != 2:
        raise ConfigError(option, text, "write KEY=LO:HI, e.g. back_plate.friction=0.1:0.6")
    section, _, name = key.partition(".")
    if section not in SCHEMA or name not in SCHEMA[section]:
        raise ConfigError(option, text, f"'{key}' is not a config key")
    kind = SCHEMA[section][name]
    if kind in ("int",) or isinstance(kind, tuple):
        raise ConfigError(option, text, f"'{key}' is not a continuous quantity and cannot be varied")
    if kind == "float":
        try:
            low, high = (float(part) for part in parts)
        except ValueError:
            raise ConfigError(option, text, f"'{key}' takes plain numbers") from None
        unit = ""
    else:
        low, high = (to_si(f"{option} {key}", part, kind) for part in parts)
        unit = SI_UNITS[kind]
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ConfigError(option, text, "need finite LO < HI")
    return Factor(key, float(low), float(high), unit)


def check_factors(source, factors, overrides=None):
    """Refuse, before anything runs, a factor range whose ends make an invalid config."""
    if len({f.key for f in factors}) != len(factors):
        raise ConfigError("--vary", ", ".join(f.key for f in factors), "a key is varied twice")
    if not factors:
        raise ConfigError("--vary", None, "give at least one KEY=LO:HI")
    for factor in factors:
        for end in (factor.low, factor.high):
            load_config(source, {**(overrides or {}), factor.key: factor.setting(end)})
