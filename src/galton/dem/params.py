"""DEM model parameters: materials, contact stiffness, time step and sampling (SI)."""

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

#: Fewest time steps per collision time accepted; 20 is the default.
MIN_STEPS_PER_COLLISION = 10


@dataclass(frozen=True)
class DemParams:
    """Resolved DEM parameters (SI units). Build them with :func:`make_dem_params`.

    Attributes
    ----------
    mass : float
        Particle mass (kg).
    restitution : float
        Normal restitution coefficient e = sqrt(K1/K2), in (0, 1].
    stiffness : float
        Loading stiffness K1 (N/m); the unloading stiffness is K2 = K1 / e².
    friction_pin, friction_plate : float
        Coulomb friction coefficients on pins and on plates and walls.
    tangential_stiffness_ratio : float
        Tangential spring stiffness over K1 (2/7 by default, which matches the tangential and
        normal oscillation periods of a solid sphere).
    rolling_friction : float
        Rolling resistance coefficient μ_r: a torque μ_r R F_n against rolling (0: off).
    time_step : float
        Integration step dt (s); a whole fraction of ``sample_interval``.
    sample_interval : float
        Interval between recorded samples of the time history (s).
    time_limit : float
        Longest simulated time of one drop (s); a drop still on the board then is recorded
        as not exited.
    """

    mass: float
    restitution: float
    stiffness: float
    friction_pin: float
    friction_plate: float
    tangential_stiffness_ratio: float
    rolling_friction: float
    time_step: float
    sample_interval: float
    time_limit: float

    @property
    def unloading_stiffness(self):
        """K2 = K1 / e² (N/m)."""
        return self.stiffness / self.restitution**2

    @property
    def collision_time(self):
        """t_c = π sqrt(m / K1) (s)."""
        return collision_time(self.mass, self.stiffness)

    @property
    def steps_per_sample(self):
        """Time steps between two recorded samples."""
        return int(round(self.sample_interval / self.time_step))

    @property
    def max_samples(self):
        """Samples a drop can record, the release included."""
        return int(np.floor(self.time_limit / self.sample_interval + 1e-9)) + 1


def collision_time(mass, stiffness):
    """t_c = π sqrt(m / K1) (s), the time scale the time step is cut from."""
    return np.pi * np.sqrt(mass / stiffness)


def sphere_mass(diameter, density):
    """Mass of a solid sphere (kg) from its diameter (m) and density (kg/m³)."""
    return density * np.pi * diameter**3 / 6.0


def make_dem_params(particle_diameter, density=7900.0, restitution=0.6, stiffness=None,
                    max_overlap=0.005, overlap_reference_speed=1.0, friction_pin=0.3,
                    friction_plate=0.3, tangential_stiffness_ratio=2.0 / 7.0, rolling_friction=0.0,
                    steps_per_collision=20, time_step=None, sample_interval=1e-3, time_limit=30.0):
    """Resolve user-level DEM settings into :class:`DemParams`.

    K1 is either given (``stiffness``, N/m) or follows from the largest allowed overlap: a
    particle hitting a fixed obstacle at ``overlap_reference_speed`` (m/s) stores its kinetic
    energy in the loading spring, ½ m v² = ½ K1 δ², with δ = ``max_overlap`` × particle
    diameter. The time step is ``t_c / steps_per_collision`` unless ``time_step`` (s) is
    given, shortened to a whole fraction of ``sample_interval``.

    Raises
    ------
    ConfigError
        For values outside their physical range or a time step too large for the stiffness.
    """
    _positive("dem.density", density, "kg/m^3")
    _positive("dem.sample_interval", sample_interval, "s")
    _positive("dem.time_limit", time_limit, "s")
    if not 0 < restitution <= 1:
        raise ConfigError("dem.restitution", restitution, "must be in (0, 1]")
    for key, value in (("dem.friction_pin", friction_pin), ("dem.friction_plate", friction_plate),
                       ("dem.rolling_friction", rolling_friction)):
        if not np.isfinite(value) or value < 0:
            raise ConfigError(key, value, "a friction coefficient must be >= 0")
    if not 0 < tangential_stiffness_ratio <= 1:
        raise ConfigError("dem.tangential_stiffness_ratio", tangential_stiffness_ratio, "must be in (0, 1]")
    mass = sphere_mass(particle_diameter, density)
    if stiffness is None:
        if not 0 < max_overlap < 0.5:
            raise ConfigError("dem.max_overlap", max_overlap, "must be a fraction of the diameter in (0, 0.5)")
        _positive("dem.overlap_reference_speed", overlap_reference_speed, "m/s")
        stiffness = mass * (overlap_reference_speed / (max_overlap * particle_diameter)) ** 2
    _positive("dem.stiffness", stiffness, "N/m")
    t_c = collision_time(mass, stiffness)
    if time_step is None:
        if int(steps_per_collision) != steps_per_collision or steps_per_collision < MIN_STEPS_PER_COLLISION:
            raise ConfigError("dem.steps_per_collision", steps_per_collision,
                              f"must be a whole number >= {MIN_STEPS_PER_COLLISION} for a resolved contact")
        time_step = t_c / steps_per_collision
    _positive("dem.time_step", time_step, "s")
    if time_step > t_c / MIN_STEPS_PER_COLLISION:
        raise ConfigError("dem.time_step", f"{time_step:.3g} s",
                          f"too large for the stiffness: the collision time is {t_c:.3g} s, "
                          f"so dt must be <= {t_c / MIN_STEPS_PER_COLLISION:.3g} s")
    if sample_interval < time_step:
        raise ConfigError("dem.sample_interval", f"{sample_interval:g} s",
                          f"shorter than the time step {time_step:.3g} s")
    time_step = sample_interval / np.ceil(sample_interval / time_step - 1e-9)
    return DemParams(mass, float(restitution), float(stiffness), float(friction_pin), float(friction_plate),
                     float(tangential_stiffness_ratio), float(rolling_friction), float(time_step),
                     float(sample_interval), float(time_limit))


def _positive(key, value, unit):
    if value is None or not np.isfinite(value) or value <= 0:
        raise ConfigError(key, f"{value} {unit}", "must be positive")
