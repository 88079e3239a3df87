"""DEM model parameters: materials, contact stiffness, time step and sampling (SI)."""

from dataclasses import dataclass

import numpy as np

from ..contact import (effective_radius, hertz_constants, hertz_contact_time, sticking_tangential_stiffness,
                       viscoelastic_damping)
from ..choices import DEVICES, INTEGRATORS
from ..errors import ConfigError

#: Fewest time steps per collision time accepted; 20 is the default.
MIN_STEPS_PER_COLLISION = 10
#: Most time steps one drop may take (the default takes at most 1.2e7 over 30 s).
MAX_STEPS_PER_DROP = 1e10
#: Fewest time steps the unloading phase of a collision may take (it lasts e (π/2) sqrt(m/K1)).
MIN_UNLOADING_STEPS = 2


#: The surfaces a sphere can touch, each with its own material; the kernel's surface table
#: has one row per surface, in this order.
SURFACES = ("pins", "back_plate", "cover_plate", "walls")

#: Normal-and-tangential contact laws a surface can have: Walton & Braun's latching spring
#: with the Cundall-Strack spring-slider (stiffness from β₀), or Hertz's force with
#: viscoelastic damping and Mindlin's tangential stiffness (elastic constants from E and ν).
CONTACT_LAWS = ("latching-spring", "hertz-mindlin")

#: Elastic constants of AISI 304 stainless steel: E = 193 GPa, ν = 0.29 (ASM Handbook vol. 1,
#: "Wrought stainless steels", room temperature), the default for the ball and every surface.
STEEL_MODULUS, STEEL_POISSON = 193e9, 0.29


@dataclass(frozen=True)
class SurfaceMaterial:
    """Contact properties of the sphere against one surface (Walton's three parameters).

    Attributes
    ----------
    restitution : float
        Normal restitution e = sqrt(K1/K2), in (0, 1].
    friction : float
        Coulomb friction coefficient μ (≥ 0).
    tangential_restitution : float
        β₀, the tangential restitution of a sticking impact, in [-1, 1]: -1 is a smooth
        surface, +1 reverses the contact point's tangential velocity. Sets the tangential
        spring (see :func:`galton.contact.sticking_tangential_stiffness`).
    rolling_viscosity : float
        η (s/m): viscous rolling resistance, a rolling-friction coefficient η v at rolling
        speed v (0: off).
    contact_law : str
        One of :data:`CONTACT_LAWS`. Under ``"hertz-mindlin"`` e is the restitution at the
        reference impact speed (``dem.overlap_reference_speed``) and rises towards 1 at lower
        speeds, and the tangential stiffness is Mindlin's, from E and ν: β₀ is not used (the
        sticking-regime β₀ then follows from ν, as Maw, Barber & Fawcett 1976 show).
    youngs_modulus : float
        E of the surface (Pa), for Hertz-Mindlin.
    poisson_ratio : float
        ν of the surface, for Hertz-Mindlin.
    """

    restitution: float
    friction: float
    tangential_restitution: float
    rolling_viscosity: float = 0.0
    contact_law: str = "latching-spring"
    youngs_modulus: float = STEEL_MODULUS
    poisson_ratio: float = STEEL_POISSON


def make_surface(name, restitution, friction, tangential_restitution, rolling_viscosity=0.0,
                 contact_law="latching-spring", youngs_modulus=STEEL_MODULUS, poisson_ratio=STEEL_POISSON):
    """A checked :class:`SurfaceMaterial`; errors name ``{name}.{key}``.

    Raises
    ------
    ConfigError
        For a value outside its physical range.
    """
    values = {"restitution": restitution, "friction": friction, "tangential_restitution": tangential_restitution,
              "rolling_viscosity": rolling_viscosity}
    for key, value in values.items():
        if value is None or isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise ConfigError(f"{name}.{key}", value, "must be a finite number")
    if not 0 < restitution <= 1:
        raise ConfigError(f"{name}.restitution", restitution, "must be in (0, 1]")
    if friction < 0:
        raise ConfigError(f"{name}.friction", friction, "a friction coefficient must be >= 0")
    if not -1 <= tangential_restitution <= 1:
        raise ConfigError(f"{name}.tangential_restitution", tangential_restitution,
                          "must be in [-1, 1] (-1 smooth, +1 fully reversed)")
    if rolling_viscosity < 0:
        raise ConfigError(f"{name}.rolling_viscosity", f"{rolling_viscosity} s/m", "must be >= 0")
    if contact_law not in CONTACT_LAWS:
        raise ConfigError(f"{name}.contact_law", contact_law, f"must be one of {', '.join(CONTACT_LAWS)}")
    _elastic(name, youngs_modulus, poisson_ratio)
    return SurfaceMaterial(float(restitution), float(friction), float(tangential_restitution),
                           float(rolling_viscosity), contact_law, float(youngs_modulus), float(poisson_ratio))


def _elastic(section, modulus, poisson):
    if not (np.isfinite(modulus) and modulus > 0):
        raise ConfigError(f"{section}.youngs_modulus", f"{modulus:g} Pa", "must be positive")
    if not -1 < poisson < 0.5:
        raise ConfigError(f"{section}.poisson_ratio", poisson, "must be in (-1, 0.5) for a stable elastic solid")


@dataclass(frozen=True)
class DemParams:
    """Resolved DEM parameters (SI units). Build them with :func:`make_dem_params`.

    Attributes
    ----------
    mass : float
        Particle mass (kg).
    stiffness : float
        Loading stiffness K1 (N/m), shared by every surface; each surface's unloading
        stiffness is K2 = K1 / e².
    pins, back_plate, cover_plate, walls : SurfaceMaterial
        The sphere's contact properties against each surface.
    time_step : float
        Integration step dt (s); a whole fraction of ``sample_interval``.
    sample_interval : float
        Interval between recorded samples of the time history (s).
    time_limit : float
        Longest simulated time of one drop (s); a drop still on the board then is recorded
        as not exited.
    integrator : str
        One of :data:`INTEGRATORS`.
    device : str
        One of :data:`DEVICES`.
    hertz : tuple
        Per surface of :data:`SURFACES`, (K (N/m^{3/2}), Mindlin's C (N/m^{3/2}), A (s)) of
        a Hertz-Mindlin surface (see :func:`galton.contact.hertz_constants`), zeros for a
        latching-spring one.
    youngs_modulus, poisson_ratio : float
        The sphere's E (Pa) and ν, for Hertz-Mindlin surfaces.
    contact_time : float
        The shortest elastic contact time of the laws in use at the reference impact speed
        (s): π sqrt(m/K1) for the latching spring, Hertz's t_H for a Hertz surface; the time
        step is cut from it.
    """

    mass: float
    stiffness: float
    pins: SurfaceMaterial
    back_plate: SurfaceMaterial
    cover_plate: SurfaceMaterial
    walls: SurfaceMaterial
    time_step: float
    sample_interval: float
    time_limit: float
    integrator: str = "hybrid-sliding"
    device: str = "cpu"
    hertz: tuple = ((0.0, 0.0, 0.0),) * len(SURFACES)
    contact_time: float = None
    youngs_modulus: float = STEEL_MODULUS
    poisson_ratio: float = STEEL_POISSON

    @property
    def surfaces(self):
        """``{name: SurfaceMaterial}`` in the order of :data:`SURFACES`."""
        return {name: getattr(self, name) for name in SURFACES}

    def tangential_stiffness(self, surface):
        """k_t (N/m) of one surface, from its β₀ and e."""
        material = getattr(self, surface)
        return sticking_tangential_stiffness(self.mass, self.stiffness, material.restitution,
                                             material.tangential_restitution)

    def surface_table(self):
        """The kernel's per-surface table, shape (4, 8), one row per surface of
        :data:`SURFACES`: K2 (N/m), k_t (N/m), μ, η (s/m), the law (index in
        :data:`CONTACT_LAWS`), K, C (N/m^{3/2}) and A (s)."""
        return np.array([[self.stiffness / m.restitution**2, self.tangential_stiffness(name), m.friction,
                          m.rolling_viscosity, CONTACT_LAWS.index(m.contact_law), *hertz]
                         for (name, m), hertz in zip(self.surfaces.items(), self.hertz)], dtype=float)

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


def make_dem_params(particle_diameter, surfaces, density=7900.0, stiffness=None, max_overlap=0.005,
                    overlap_reference_speed=1.0, steps_per_collision=20, time_step=None, sample_interval=1e-3,
                    time_limit=30.0, integrator="hybrid-sliding", device="cpu", pin_diameter=None, pin_shape="cylinder",
                    youngs_modulus=STEEL_MODULUS, poisson_ratio=STEEL_POISSON):
    """Resolve user-level DEM settings into :class:`DemParams`.

    K1 is either given (``stiffness``, N/m) or follows from the largest allowed overlap: a
    particle hitting a fixed obstacle at ``overlap_reference_speed`` (m/s) stores its kinetic
    energy in the loading spring, ½ m v² = ½ K1 δ², with δ = ``max_overlap`` × particle
    diameter. A Hertz-Mindlin surface takes its constants from the elastic moduli of the
    sphere (``youngs_modulus``, ``poisson_ratio``) and the surface, and its damping from its
    restitution at ``overlap_reference_speed``. The time step is the shortest elastic
    contact time at that speed over ``steps_per_collision`` unless ``time_step`` (s) is given,
    shortened to a whole fraction of ``sample_interval``.

    Parameters
    ----------
    particle_diameter : float
        Sphere diameter (m).
    surfaces : dict
        ``{name: SurfaceMaterial}`` for every name of :data:`SURFACES`.
    pin_diameter : float, optional
        Pin diameter (m): the pins' curvature, needed when the pins are Hertz-Mindlin.
    pin_shape : str
        ``"cylinder"`` or ``"sphere"`` (see :func:`galton.contact.effective_radius`).

    Raises
    ------
    ConfigError
        For values outside their physical range or a time step too large for the stiffness.
    """
    if integrator not in INTEGRATORS:
        raise ConfigError("dem.integrator", integrator, f"must be one of {', '.join(INTEGRATORS)}")
    if device not in DEVICES:
        raise ConfigError("dem.device", device, f"must be one of {', '.join(DEVICES)}")
    _positive("dem.density", density, "kg/m^3")
    _positive("dem.sample_interval", sample_interval, "s")
    _positive("dem.time_limit", time_limit, "s")
    missing = [name for name in SURFACES if name not in surfaces]
    if missing:
        raise ConfigError(missing[0], None, "no material given for this surface")
    mass = sphere_mass(particle_diameter, density)
    if stiffness is None:
        if not 0 < max_overlap < 0.5:
            raise ConfigError("dem.max_overlap", max_overlap, "must be a fraction of the diameter in (0, 0.5)")
        _positive("dem.overlap_reference_speed", overlap_reference_speed, "m/s")
        try:
            stiffness = mass * (overlap_reference_speed / (max_overlap * particle_diameter)) ** 2
        except OverflowError:
            raise ConfigError("dem.max_overlap", max_overlap, "so small that the stiffness it asks for overflows") \
                from None
    _positive("dem.stiffness", stiffness, "N/m")
    _elastic("dem", youngs_modulus, poisson_ratio)
    hertz, contact_times = [], []
    for name in SURFACES:
        material = surfaces[name]
        if material.contact_law != "hertz-mindlin":
            hertz.append((0.0, 0.0, 0.0))
            contact_times.append(collision_time(mass, stiffness))
            continue
        if name == "pins" and pin_diameter is None:
            raise ConfigError("board.pin_diameter", None, "needed for Hertz-Mindlin pins")
        radius = (effective_radius(0.5 * particle_diameter, 0.5 * pin_diameter, pin_shape) if name == "pins"
                  else effective_radius(0.5 * particle_diameter))
        k_hertz, mindlin = hertz_constants(radius, youngs_modulus, poisson_ratio, material.youngs_modulus,
                                           material.poisson_ratio)
        damping = viscoelastic_damping(mass, k_hertz, material.restitution, overlap_reference_speed)
        hertz.append((float(k_hertz), float(mindlin), float(damping)))
        contact_times.append(hertz_contact_time(mass, k_hertz, overlap_reference_speed))
    t_c = min(contact_times)
    if time_step is None:
        if int(steps_per_collision) != steps_per_collision or steps_per_collision < MIN_STEPS_PER_COLLISION:
            raise ConfigError("dem.steps_per_collision", steps_per_collision,
                              f"must be a whole number >= {MIN_STEPS_PER_COLLISION} for a resolved contact")
        time_step = t_c / steps_per_collision
    _positive("dem.time_step", time_step, "s")
    if time_step > t_c / MIN_STEPS_PER_COLLISION:
        raise ConfigError("dem.time_step", f"{time_step:.3g} s",
                          f"too large for the stiffness: the shortest contact time is {t_c:.3g} s, "
                          f"so dt must be <= {t_c / MIN_STEPS_PER_COLLISION:.3g} s")
    for name, material in surfaces.items():
        if material.contact_law != "latching-spring":
            continue
        # The latching spring unloads with K2 = K1 / e²: a quarter period of e (π/2) sqrt(m/K1),
        # which the step must resolve too.
        unloading = material.restitution * 0.5 * np.pi * np.sqrt(mass / stiffness)
        if unloading < MIN_UNLOADING_STEPS * time_step:
            raise ConfigError(f"{name}.restitution", material.restitution,
                              f"the unloading half of a collision lasts {unloading:.3g} s, under "
                              f"{MIN_UNLOADING_STEPS} time steps of {time_step:.3g} s: a larger restitution or a "
                              "smaller dem.time_step")
    if time_limit / time_step > MAX_STEPS_PER_DROP:
        raise ConfigError("dem.time_step", f"{time_step:.3g} s",
                          f"{time_limit / time_step:.3g} steps per drop over the {time_limit:g} s time limit; "
                          f"at most {MAX_STEPS_PER_DROP:.0e}")
    if sample_interval > time_limit:
        raise ConfigError("dem.sample_interval", f"{sample_interval:g} s",
                          f"longer than the time limit {time_limit:g} s: no history would be recorded")
    if sample_interval < time_step:
        raise ConfigError("dem.sample_interval", f"{sample_interval:g} s",
                          f"shorter than the time step {time_step:.3g} s")
    time_step = sample_interval / np.ceil(sample_interval / time_step - 1e-9)
    return DemParams(mass, float(stiffness), *(surfaces[name] for name in SURFACES), float(time_step),
                     float(sample_interval), float(time_limit), integrator, device, tuple(hertz), float(t_c),
                     float(youngs_modulus), float(poisson_ratio))


def _positive(key, value, unit):
    if value is None or not np.isfinite(value) or value <= 0:
        raise ConfigError(key, f"{value} {unit}", "must be positive")
