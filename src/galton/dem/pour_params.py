"""A pour's settings: :class:`PourParams` (the ``[pour]`` section), the ball-ball material
(``[balls]``) and the bins under the last row. Light to import: the config reads it."""

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .params import CONTACT_LAWS, STEEL_MODULUS, STEEL_POISSON, SurfaceMaterial


#: Ball-ball contacts of the default (stainless-steel) balls. Steel spheres colliding with
#: steel spheres below 1 m/s rebound with e = 0.88-0.97 (Kuwabara & Kono 1987, Jpn. J. Appl.
#: Phys. 26:1230, their fig. 6): 0.93, the middle of that range; friction and tangential
#: restitution as for the pins (Foerster et al. 1994; see presets/njit-90.toml), the only
#: oblique-impact measurements of hard smooth spheres found. Rolling resistance is not
#: modelled between balls.
BALL_ON_BALL = SurfaceMaterial(restitution=0.93, friction=0.092, tangential_restitution=0.44, rolling_viscosity=0.0,
                               contact_law="latching-spring", youngs_modulus=STEEL_MODULUS,
                               poisson_ratio=STEEL_POISSON)

#: The ``[pour]`` keys and their kinds (see :mod:`galton.config`).
POUR_KEYS = {"balls": "int", "feed_rate": "rate", "release_offset": "length", "release_speed": "speed", "bin_width": "length", "bin_height": "length",
             "divider_thickness": "length", "frame_interval": "time", "time_limit": "time", "clog_time": "time",
             "sleep_distance": "length", "sleep_time": "time"}

@dataclass(frozen=True)
class PourParams:
    """A pour's settings (SI units). Build them with :func:`make_pour_params`.

    Attributes
    ----------
    balls : int
        Balls poured.
    feed_rate : float
        Balls released per second (1/s), one after another over the centre line.
    release_offset : float
        Half-width of the feed's outlet (m): each ball's release offset is uniform in
        ±release_offset (the rest of its release as ``[release]`` says).
    release_speed : float
        Speed at which balls leave the outlet, downwards (m/s).
    bin_width : float
        Distance between dividers (m); dividers stand under the last row's pins.
    bin_height : float
        Height of the dividers above the bins' floor (m).
    divider_thickness : float
        Thickness of a divider (m): a slab across the gap, rounded at its top.
    frame_interval : float
        Interval between frames of every ball's position (s).
    time_limit : float
        Longest simulated time of the pour (s).
    clog_time : float
        The board is clogged when no ball has left it for this long while balls remain (s).
    sleep_distance, sleep_time : float
        A ball in a bin that has stayed within ``sleep_distance`` (m) of one point for
        ``sleep_time`` (s), and is in contact, is held at rest until a moving ball touches
        it (in a bin, also after ``sleep_time`` / 4 within ``sleep_distance`` / 16); on the
        board it must stay in contact throughout, and for at least ten times the e-folding
        time of toppling off a pin's top; ``sleep_distance = 0``: never (see
        :mod:`galton.dem.pour_kernel`).
    ball_surface : tuple
        The ball-ball row of the kernel's surface table.
    """

    balls: int
    feed_rate: float
    release_offset: float
    release_speed: float
    bin_width: float
    bin_height: float
    divider_thickness: float
    frame_interval: float
    time_limit: float
    clog_time: float
    sleep_distance: float
    sleep_time: float
    ball_surface: tuple

    @property
    def feeding_time(self):
        """Time over which the balls are released at the feed rate (s)."""
        return (self.balls - 1) / self.feed_rate


def make_pour_params(board, dem, balls_material, balls=500, feed_rate=20.0, release_offset=None, release_speed=None,
                     bin_width=None, bin_height=None, divider_thickness=None, frame_interval=0.02, time_limit=None,
                     clog_time=20.0, sleep_distance=None, sleep_time=0.02):
    """Check and resolve a pour's settings; defaults: an outlet one pin pitch wide over the
    centre pin (a ball let go exactly above it would balance there and hold up the next),
    leaving it at sqrt(g w) for an outlet w wide (the speed scale of granular discharge through
    an orifice: Beverloo, Leniger & van de Velde 1961, Chem. Eng. Sci. 15:260), bins
    one pin pitch wide and as deep as the board is tall, dividers as thick as a pin, time limit
    the feeding time + 60 s, sleeping within 1 % of a diameter for 0.02 s (400 contact times of
    the default board; a ball with nothing under it falls 2 mm, 60 times that distance, in it).

    Raises
    ------
    ConfigError
        Naming the ``pour.*`` or ``balls.*`` key, its value and the reason.
    """
    bin_width = board.pin_pitch if bin_width is None else bin_width
    release_offset = 0.5 * board.pin_pitch if release_offset is None else release_offset
    if release_speed is None:
        release_speed = float(np.sqrt(board.in_plane_gravity() * 2.0 * release_offset))
    sleep_distance = 0.01 * board.particle_diameter if sleep_distance is None else sleep_distance
    if not release_offset < 0.5 * board.width - 0.5 * board.particle_diameter:
        raise ConfigError("pour.release_offset", f"{release_offset * 1e3:.4g} mm",
                          "balls must start on the board: under half the width less the particle radius")
    bin_height = max(board.height, board.particle_diameter) if bin_height is None else bin_height
    divider_thickness = board.pin_diameter if divider_thickness is None else divider_thickness
    if bin_width - divider_thickness <= board.particle_diameter:
        raise ConfigError("pour.bin_width", f"{bin_width * 1e3:.4g} mm",
                          f"a bin must be wider than a ball ({board.particle_diameter * 1e3:.4g} mm) plus a divider "
                          f"({divider_thickness * 1e3:.4g} mm)")
    if divider_thickness >= 2.0 * board.row_spacing:
        raise ConfigError("pour.divider_thickness", f"{divider_thickness * 1e3:.4g} mm", "thicker than two rows")
    if balls > 10_000_000:
        raise ConfigError("pour.balls", balls, "at most 10 million")
    time_limit = (balls - 1) / feed_rate + 60.0 if time_limit is None else time_limit
    if time_limit / dem.time_step > 1e12:
        raise ConfigError("pour.time_limit", f"{time_limit:g} s", f"{time_limit / dem.time_step:.3g} steps; at most 1e12")
    if frame_interval < dem.time_step:
        raise ConfigError("pour.frame_interval", f"{frame_interval:g} s", f"shorter than the time step {dem.time_step:.3g} s")
    if frame_interval > time_limit:
        raise ConfigError("pour.frame_interval", f"{frame_interval:g} s", "longer than the time limit")
    if balls_material.rolling_viscosity > 0.0:
        raise ConfigError("balls.rolling_viscosity", f"{balls_material.rolling_viscosity} s/m",
                          "rolling resistance between balls is not modelled; set 0 s/m")
    return PourParams(int(balls), float(feed_rate), float(release_offset), float(release_speed), float(bin_width), float(bin_height), float(divider_thickness),
                      float(frame_interval), float(time_limit), float(clog_time), float(sleep_distance), float(sleep_time),
                      _ball_surface(board, dem, balls_material))


def _ball_surface(board, dem, material):
    """The ball-ball row of the surface table: the board's rows' layout, for two equal balls
    (the tangential stiffness from β₀ is the same as against a fixed surface: both the normal
    and the tangential effective masses halve; Hertz's constants for radius R/2)."""
    from ..contact import (effective_radius, hertz_constants, hertz_contact_time, sticking_tangential_stiffness,
                           viscoelastic_damping)

    radius = 0.5 * board.particle_diameter
    k_t = sticking_tangential_stiffness(dem.mass, dem.stiffness, material.restitution, material.tangential_restitution)
    hertz = (0.0, 0.0, 0.0)
    if material.contact_law == "hertz-mindlin":
        k_hertz, mindlin = hertz_constants(effective_radius(radius, radius, "sphere"), dem.youngs_modulus,
                                           dem.poisson_ratio, dem.youngs_modulus, dem.poisson_ratio)
        speed = 1.0
        damping = viscoelastic_damping(0.5 * dem.mass, k_hertz, material.restitution, speed)
        if hertz_contact_time(0.5 * dem.mass, k_hertz, speed) < 10 * dem.time_step:
            raise ConfigError("balls.contact_law", material.contact_law,
                              "a ball-ball Hertz contact lasts under 10 time steps; set dem.steps_per_collision higher")
        hertz = (float(k_hertz), float(mindlin), float(damping))
    else:
        unloading = material.restitution * 0.5 * np.pi * np.sqrt(0.5 * dem.mass / dem.stiffness)
        if unloading < 2 * dem.time_step:
            raise ConfigError("balls.restitution", material.restitution,
                              "the unloading half of a ball-ball collision lasts under 2 time steps")
    return (dem.stiffness / material.restitution**2, k_t, material.friction, 0.0,
            float(CONTACT_LAWS.index(material.contact_law)), *hertz)


def divider_positions(board, bin_width):
    """x (m) of the dividers: under the last row's pins (one pitch apart by default), every
    ``bin_width`` from the last-row pin nearest the centre line, inside the walls."""
    shift = ((board.rows - 1) % 2) * board.row_offset * board.pin_pitch
    centre_pin = board.centre_x + shift
    low = -np.floor(centre_pin / bin_width - 1e-9)
    high = np.floor((board.width - centre_pin) / bin_width - 1e-9)
    positions = centre_pin + np.arange(low, high + 1) * bin_width
    return positions[(positions > 1e-9) & (positions < board.width - 1e-9)]


def bin_edges(board, bin_width):
    """Edges of the bins (m): the walls and the dividers."""
    return np.concatenate([[0.0], divider_positions(board, bin_width), [board.width]])


def bins_geometry(board, pour):
    """(dividers (m), floor y, divider top y): the divider tops one row spacing below the last
    row (closer than a ball, so none passes between a last-row pin and the divider under it)."""
    top = -board.height - board.row_spacing
    return divider_positions(board, pour.bin_width), top - pour.bin_height, top
