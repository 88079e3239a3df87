"""Where and how a drop starts: the same rule for the DEM and the map model."""

from dataclasses import dataclass

from .errors import ConfigError

RELEASE_Z = ("mid-gap", "back-plate")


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
        ``"mid-gap"`` (centre between the plates) or ``"back-plate"`` (resting on it).
    """

    offset: float
    height: float
    z: str = "mid-gap"

    def __post_init__(self):
        if self.offset < 0:
            raise ConfigError("release.offset", f"{self.offset:g} m", "must not be negative")
        if self.height < 0:
            raise ConfigError("release.height", f"{self.height:g} m", "must not be negative")
        if self.z not in RELEASE_Z:
            raise ConfigError("release.z", self.z, f"must be one of {', '.join(RELEASE_Z)}")
