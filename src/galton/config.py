"""Config files and presets → frozen parameter dataclasses. The only place units are parsed.

A config is a TOML file with the sections ``[board]``, ``[release]``, ``[dem]``, ``[map]``
and one per surface the sphere touches, ``[pins]``, ``[back_plate]``, ``[cover_plate]`` and
``[walls]``, each with its material (see ``presets/njit-90.toml``); a pour (many balls at
once) reads ``[pour]`` and the ball-ball material ``[balls]``, which the presets leave to
their defaults (:mod:`galton.dem.pour`). Missing keys take the
default preset's values; unknown keys are refused with the nearest known key suggested, and
keys of earlier versions with what replaced them.
"""

import copy
import dataclasses
import difflib
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .choices import DEFAULT_PRESET, DEVICES, INTEGRATORS, PRESETS
from .dem.params import CONTACT_LAWS, SURFACES, DemParams, SurfaceMaterial, make_dem_params, make_surface
from .dem.pour_params import BALL_ON_BALL, POUR_KEYS, PourParams, make_pour_params
from .errors import ConfigError
from .geometry import LATTICES, PIN_SHAPES, Board
from .map.model import MapParams, check_kick
from .release import RELEASE_Z, Release
from .rng import MAX_SEED
from .units import to_si


#: section -> key -> kind. Kinds are unit kinds of :mod:`galton.units`, or int/float/bool/choice.
SCHEMA = {
    "board": {
        "lattice": ("choice", LATTICES), "row_spacing": "length", "pin_pitch": "length",
        "pin_diameter": "length", "particle_diameter": "length", "rows": "int", "width": "length",
        "plate_gap": "length", "angle": "angle", "pin_shape": ("choice", PIN_SHAPES), "pin_z": "length",
        "wall_pins": "bool",
    },
    "release": {"offset": "length", "height": "length", "z": ("choice", RELEASE_Z), "spin": "angular_speed"},
    "dem": {
        "drops": "int", "seed": "int", "density": "density", "stiffness": "stiffness", "max_overlap": "fraction",
        "overlap_reference_speed": "speed", "steps_per_collision": "int", "time_step": "time",
        "sample_interval": "time", "time_limit": "time", "integrator": ("choice", INTEGRATORS),
        "device": ("choice", DEVICES), "youngs_modulus": "pressure", "poisson_ratio": "float",
    },
    "map": {"drops": "int", "seed": "int", "c": "length"},
    **{surface: {"restitution": "float", "friction": "float", "tangential_restitution": "float",
                 "rolling_viscosity": "inverse_speed", "contact_law": ("choice", CONTACT_LAWS),
                 "youngs_modulus": "pressure", "poisson_ratio": "float"} for surface in (*SURFACES, "balls")},
    "pour": POUR_KEYS,
}

#: Keys of earlier versions, refused with what replaced them.
RETIRED = {
    "dem.restitution": "each surface has its own now: set pins.restitution, back_plate.restitution, "
                       "cover_plate.restitution and walls.restitution",
    "dem.friction_pin": "renamed pins.friction",
    "dem.friction_plate": "each surface has its own now: set back_plate.friction, cover_plate.friction "
                          "and walls.friction",
    "dem.tangential_stiffness_ratio": "the tangential spring now follows from each surface's measured "
                                      "tangential restitution: set pins.tangential_restitution etc.",
    "dem.rolling_friction": "the constant-torque rolling resistance held balls on pin tops; use the viscous "
                            "pins.rolling_viscosity, back_plate.rolling_viscosity, ... (s/m)",
}


@dataclass(frozen=True)
class Config:
    """Everything a run needs, in SI units, plus the user's settings for provenance."""

    board: Board
    release: Release
    dem: DemParams
    map: MapParams
    dem_drops: int
    dem_seed: int
    pour: PourParams = None
    balls: SurfaceMaterial = BALL_ON_BALL
    settings: dict = field(default_factory=dict, compare=False, hash=False)
    name: str = ""


def preset_settings(name):
    """The raw (unit-string) settings of a built-in preset, as a nested dict."""
    if name not in PRESETS:
        close = difflib.get_close_matches(name, PRESETS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else f"; choose one of {', '.join(PRESETS)}"
        raise ConfigError("preset", name, "no such preset" + hint)
    text = resources.files("galton").joinpath(f"presets/{name}.toml").read_text()
    return tomllib.loads(text)


def preset_path(name):
    """Path of a preset's TOML file inside the installed package (for users to copy)."""
    preset_settings(name)
    return Path(str(resources.files("galton").joinpath(f"presets/{name}.toml")))


def load_config(source=None, overrides=None):
    """Build a :class:`Config` from a preset name, a TOML path or a settings dict.

    Parameters
    ----------
    source : str, Path, dict or None
        A preset name (``"njit-90"``), a path to a TOML file, a nested settings dict, or
        None for the default preset. Settings absent from a file or dict are taken from
        the default preset.
    overrides : dict, optional
        ``{"section.key": value}`` applied last (what the command line sets).

    Raises
    ------
    ConfigError
        For an unreadable file, an unknown key, a malformed unit or an unphysical value.
    """
    name = DEFAULT_PRESET
    settings = preset_settings(DEFAULT_PRESET)
    if isinstance(source, dict):
        user, name = source, "custom"
    elif source is None or str(source) in PRESETS:
        user, name = {}, str(source or DEFAULT_PRESET)
        settings = preset_settings(name)
    else:
        path = Path(source)
        if not path.is_file():
            close = difflib.get_close_matches(str(source), PRESETS, n=1)
            hint = f"; did you mean the preset '{close[0]}'?" if close else ""
            raise ConfigError("config", str(source), "no such file or preset" + hint)
        try:
            user = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError("config", str(source), f"not valid TOML ({exc})") from None
        name = path.stem
    settings = _merge(settings, user)
    for dotted, value in (overrides or {}).items():
        section, key = dotted.split(".", 1)
        _check_key(section, key)
        settings.setdefault(section, {})[key] = value
    return build_config(settings, name)


def parse_overrides(pairs):
    """``KEY=VALUE`` strings (``--set``) as ``{"section.key": value}``; VALUE is read as TOML
    (a number, true/false, or a quoted string), else taken as a plain string ("5 rad/s").

    Raises
    ------
    ConfigError
        For a pair without ``=`` or without a section.
    """
    overrides = {}
    for text in pairs or []:
        key, sep, value = text.partition("=")
        if not sep or "." not in key:
            raise ConfigError("--set", text, "write SECTION.KEY=VALUE, e.g. board.rows=20")
        try:
            overrides[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            overrides[key.strip()] = value.strip()
    return overrides


def _merge(base, user):
    merged = copy.deepcopy(base)
    for section, values in user.items():
        if section not in SCHEMA:
            _unknown("", section, SCHEMA)
        if not isinstance(values, dict):
            raise ConfigError(section, values, "must be a [section] of keys")
        for key, value in values.items():
            _check_key(section, key)
            merged.setdefault(section, {})[key] = value
    return merged


def _check_key(section, key):
    if f"{section}.{key}" in RETIRED:
        raise ConfigError(f"{section}.{key}", None, "no longer a key; " + RETIRED[f"{section}.{key}"])
    if section not in SCHEMA:
        _unknown("", section, SCHEMA)
    if key not in SCHEMA[section]:
        _unknown(section + ".", key, SCHEMA[section])


def _unknown(prefix, key, known):
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.5)
    hint = f"; did you mean '{prefix}{close[0]}'?" if close else f"; known: {', '.join(known)}"
    raise ConfigError(prefix + key, None, "unknown key" + hint)


def _value(settings, section, key, positive=True):
    """One setting converted to SI; None when absent."""
    raw = settings.get(section, {}).get(key)
    if raw is None:
        return None
    kind = SCHEMA[section][key]
    dotted = f"{section}.{key}"
    if isinstance(kind, tuple):
        if raw not in kind[1]:
            close = difflib.get_close_matches(str(raw), kind[1], n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConfigError(dotted, raw, f"must be one of {', '.join(kind[1])}{hint}")
        return raw
    if kind == "int":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(dotted, raw, "must be a whole number")
        if raw < (0 if key == "seed" else 1):
            raise ConfigError(dotted, raw, "must not be negative" if key == "seed" else "must be positive")
        if raw > MAX_SEED:
            raise ConfigError(dotted, raw, f"must be below 2**63 ({MAX_SEED + 1})")
        return raw
    if kind == "bool":
        if not isinstance(raw, bool):
            raise ConfigError(dotted, raw, "must be true or false")
        return raw
    if kind == "float":
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ConfigError(dotted, raw, "must be a plain number")
        return float(raw)
    value = to_si(dotted, raw, kind)
    if positive and kind not in ("angle",) and value <= 0:
        raise ConfigError(dotted, raw, "must be positive")
    return value


def build_config(settings, name=""):
    """Turn a complete nested settings dict (unit strings) into a :class:`Config`."""

    def get(section, key, default=None, positive=True):
        value = _value(settings, section, key, positive)
        return default if value is None else value

    row_spacing = get("board", "row_spacing")
    particle_diameter = get("board", "particle_diameter")
    rows = get("board", "rows")
    board = Board(
        row_spacing=row_spacing,
        pin_pitch=get("board", "pin_pitch", 2 * row_spacing),
        pin_diameter=get("board", "pin_diameter"),
        particle_diameter=particle_diameter,
        rows=rows,
        width=get("board", "width", (rows - 1) * row_spacing),
        plate_gap=get("board", "plate_gap", 1.1 * particle_diameter),
        angle=get("board", "angle"),
        lattice=get("board", "lattice", "triangular"),
        pin_shape=get("board", "pin_shape", "cylinder"),
        pin_z=get("board", "pin_z", positive=False),
        wall_pins=get("board", "wall_pins", False),
    )
    offset = get("release", "offset", 0.0, positive=False)
    free = 0.5 * board.width - 0.5 * particle_diameter
    if not offset < free:
        raise ConfigError("release.offset", settings["release"]["offset"],
                          f"drops must start on the board: the offset must be under {free * 100:.4g} cm, "
                          "half the width less the particle radius")
    release = Release(offset=offset,
                      height=get("release", "height", 0.0, positive=False),
                      z=get("release", "z", "mid-gap"),
                      spin=get("release", "spin", 0.0, positive=False))
    dem_keys = [k for k in SCHEMA["dem"] if k not in ("drops", "seed")]
    dem_kwargs = {k: _value(settings, "dem", k) for k in dem_keys}
    surfaces = {}
    for surface in SURFACES:
        values = {k: _value(settings, surface, k, positive=False) for k in SCHEMA[surface]}
        absent = [k for k in ("restitution", "friction", "tangential_restitution") if values[k] is None]
        if absent:
            raise ConfigError(f"{surface}.{absent[0]}", None, "missing: every surface needs its material")
        surfaces[surface] = make_surface(surface, **{k: v for k, v in values.items() if v is not None})
    dem = make_dem_params(particle_diameter, surfaces, pin_diameter=board.pin_diameter, pin_shape=board.pin_shape,
                          **{k: v for k, v in dem_kwargs.items() if v is not None})
    map_params = MapParams(c=get("map", "c"), drops=get("map", "drops", 10000), seed=get("map", "seed", 0))
    check_kick(map_params.c, board)
    ball_values = {k: _value(settings, "balls", k, positive=False) for k in SCHEMA["balls"]}
    balls = make_surface("balls", **{**dataclasses.asdict(BALL_ON_BALL),
                                     **{k: v for k, v in ball_values.items() if v is not None}})
    may_be_zero = ("sleep_distance", "release_speed", "release_offset")
    pour_values = {k: _value(settings, "pour", k, positive=k not in may_be_zero) for k in POUR_KEYS}
    pour = make_pour_params(board, dem, balls, **{k: v for k, v in pour_values.items() if v is not None})
    return Config(board=board, release=release, dem=dem, map=map_params,
                  dem_drops=get("dem", "drops", 1500), dem_seed=get("dem", "seed", 0), pour=pour, balls=balls,
                  settings=copy.deepcopy(settings), name=name)


def config_from_toml(text, name=""):
    """Rebuild a :class:`Config` from the TOML text stored in an ensemble's attributes.

    A stored config without ``dem.integrator`` predates the hybrid integrator and was run
    with the fixed step, which it keeps (the default is now the hybrid); one without
    ``release.spin`` predates the release spin and was released without one.
    """
    settings = tomllib.loads(text)
    settings.setdefault("dem", {}).setdefault("integrator", "fixed")
    settings.setdefault("release", {}).setdefault("spin", "0 rad/s")
    return dataclasses.replace(load_config(settings), name=name)
