"""Analyses of drop ensembles (SPEC §4): pure functions over arrays, SI units."""

from .correlation import per_series, per_series_direct
from .diffusion import ErgodicityResult, MsdResult, VacfResult, ergodicity, msd_diffusion, vacf_diffusion
from .dispersion import RadialResult, dispersion_per_height, radial_dispersion, variance_diffusion
from .distribution import ExitDistribution, exit_distribution
from .summary import analyze
from .velocities import drop_velocities, free_fall_bounds, mean_with_interval

__all__ = [
    "ErgodicityResult", "ExitDistribution", "MsdResult", "RadialResult", "VacfResult", "analyze", "dispersion_per_height",
    "drop_velocities", "ergodicity", "exit_distribution", "free_fall_bounds", "mean_with_interval", "msd_diffusion",
    "per_series", "per_series_direct", "radial_dispersion", "vacf_diffusion", "variance_diffusion",
]
