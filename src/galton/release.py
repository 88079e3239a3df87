"""Where and how a drop starts: the same rule for the DEM and the map model."""

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

#: Where the ball starts between the plates: centred, resting on the back plate, or anywhere
#: in the clearance (uniform, per drop), as a hand or a feeder wider than the gap leaves it.
RELEASE_Z = ("mid-gap", "back-plate", "uniform")


@dataclass(frozen=True)
class Release:
    """Initial condition of every drop.

    Attributes
    ----------
    offset : float
        Half-width of the uniform random horizontal offset about the centre line (m);
        the reference study used 0.0005 in.
    height : float
        Free gap between the particle and the top of the first row's centre pin at release (m).
    z : str
        ``"mid-gap"`` (centre between the plates), ``"back-plate"`` (resting on it) or
        ``"uniform"`` (anywhere in the clearance, drawn per drop).
    spin : float
        Largest angular speed at release (rad/s): each drop gets a spin of random direction
        (isotropic) and magnitude uniform in [0, spin]. 0 releases without spin. Without a
        spin about an in-plane axis, a drop on the vertical board never moves in z.
    """

    offset: float
    height: float
    z: str = "mid-gap"
    spin: float = 0.0

    def __post_init__(self):
        if self.offset < 0:
            raise ConfigError("release.offset", f"{self.offset:g} m", "must not be negative")
        if self.height < 0:
            raise ConfigError("release.height", f"{self.height:g} m", "must not be negative")
        if self.z not in RELEASE_Z:
            raise ConfigError("release.z", self.z, f"must be one of {', '.join(RELEASE_Z)}")
        if not (np.isfinite(self.spin) and self.spin >= 0):
            raise ConfigError("release.spin", f"{self.spin:g} rad/s", "must be a finite angular speed >= 0")
