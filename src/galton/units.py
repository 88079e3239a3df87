"""Unit conversion at the edge: every user quantity becomes an SI float here, once.

Lengths accept any pint spelling (``"1/8 in"``, ``"3.175 mm"``, ``"0.3175 cm"``). A bare
number is refused for a dimensional quantity: on a board built in inches and simulated in
metres, a unitless length is more often a mistake than a convenience.
"""

import math
import re

import pint

from .errors import ConfigError



def _registry():
    """pint's registry, its parsed definitions cached on disk by pint (building it from its
    text took 0.27 s of every command here, reading the cache 0.06 s); a cache that cannot
    be used costs only that time."""
    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # an unwritable or damaged cache folder
        return pint.UnitRegistry()


ureg = _registry()
#: A power of a number ("10**3", "2^8"); powers of units ("m^3", "m**2") are fine.
_POWER_OF_A_NUMBER = re.compile(r"[0-9.)]\s*(\*\*|\^)")

#: pint dimensionality of each kind of quantity the config uses, and an example for errors.
DIMENSIONS = {
    "length": ("[length]", "3.175 mm"),
    "angle": ("", "90 deg"),
    "time": ("[time]", "1 ms"),
    "speed": ("[length] / [time]", "1 m/s"),
    "inverse_speed": ("[time] / [length]", "0.5 s/m"),
    "angular_speed": ("1 / [time]", "5 rad/s"),
    "rate": ("1 / [time]", "100 / s"),
    "area": ("[length] ** 2", "30 cm^2"),
    "diffusivity": ("[length] ** 2 / [time]", "1.2 cm^2/s"),
    "density": ("[mass] / [length] ** 3", "7900 kg/m^3"),
    "stiffness": ("[mass] / [time] ** 2", "5e5 N/m"),
    "pressure": ("[mass] / [length] / [time] ** 2", "193 GPa"),
    "fraction": ("", "0.5 %"),
}


#: The SI unit each kind converts to, as pint writes it back.
SI_UNITS = {"length": "m", "angle": "rad", "time": "s", "speed": "m/s", "inverse_speed": "s/m", "angular_speed": "rad/s", "rate": "1/s",
            "density": "kg/m^3", "stiffness": "N/m", "pressure": "Pa", "area": "m^2", "diffusivity": "m^2/s",
            "fraction": ""}


def to_si(key, value, kind):
    """Convert a user quantity to a float in SI units, refusing NaN and infinities.

    See :func:`_to_si` for the rules.
    """
    result = _to_si(key, value, kind)
    if not math.isfinite(result):
        raise ConfigError(key, value, "must be a finite quantity")
    return result


def _to_si(key, value, kind):
    """Convert a user quantity to a float in SI units (metres, seconds, radians, ...).

    Parameters
    ----------
    key : str
        Dotted config name, used in the error message.
    value : str or float
        A string with a unit (``"5/32 in"``). Plain numbers are accepted only for
        ``kind="fraction"`` (taken as a fraction, not percent) and ``kind="angle"`` is
        never unitless.
    kind : str
        One of :data:`DIMENSIONS`.

    Returns
    -------
    float
        The value in SI base units (radians for angles, a pure number for fractions).

    Raises
    ------
    ConfigError
        If the string does not parse, has no unit, or has the wrong dimension.
    """
    dimensionality, example = DIMENSIONS[kind]
    if isinstance(value, bool):
        raise ConfigError(key, value, f"expected a {kind} such as '{example}'")
    if isinstance(value, (int, float)):
        if kind == "fraction":
            return float(value)
        raise ConfigError(key, value, f"a {kind} needs a unit, e.g. '{example}'")
    if not isinstance(value, str):
        raise ConfigError(key, value, f"expected a {kind} such as '{example}'")
    if _POWER_OF_A_NUMBER.search(value) or len(value) > 100:
        # pint would evaluate "10**10**10" exactly, for ever: numbers are written plainly
        raise ConfigError(key, value, f"write the number plainly or in e-notation, e.g. '{example}' or '1e-3 m'")
    try:
        quantity = ureg.Quantity(value.strip())
    except Exception as exc:  # pint raises several unrelated types for bad strings
        raise ConfigError(key, value, f"not a quantity ({type(exc).__name__}); write e.g. '{example}'") from None
    if not isinstance(quantity, pint.Quantity):
        quantity = ureg.Quantity(float(quantity))
    if kind == "angle":
        if quantity.unitless:
            raise ConfigError(key, value, f"an angle needs a unit, e.g. '{example}'")
        if not quantity.check(""):
            raise ConfigError(key, value, f"not an angle; write e.g. '{example}'")
        return float(quantity.to("radian").magnitude)
    if kind == "fraction":
        if not quantity.check(""):
            raise ConfigError(key, value, f"not a fraction; write e.g. '{example}'")
        return float(quantity.to("").magnitude)
    if quantity.unitless:
        raise ConfigError(key, value, f"a {kind} needs a unit, e.g. '{example}'")
    if not quantity.check(dimensionality):
        raise ConfigError(key, value, f"has units of {quantity.units:~}, not a {kind}; write e.g. '{example}'")
    return float(quantity.to_base_units().magnitude)
