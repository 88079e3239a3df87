"""Analyses of drop ensembles (SPEC §4): pure functions over arrays, SI units."""

# Imported on first use, so that a command needing one analysis module (the run's lag sums,
# :mod:`.streaming`) does not wait for SciPy's statistics, which the others import.
_PUBLIC = {
    "ErgodicityResult": ".diffusion", "ExitDistribution": ".distribution", "MsdResult": ".diffusion",
    "RadialResult": ".dispersion", "VacfResult": ".diffusion", "analyze": ".summary",
    "dispersion_per_height": ".dispersion", "drop_velocities": ".velocities", "ergodicity": ".diffusion",
    "exit_distribution": ".distribution", "free_fall_bounds": ".velocities", "mean_with_interval": ".velocities",
    "msd_diffusion": ".diffusion", "per_series": ".correlation", "per_series_direct": ".correlation",
    "radial_dispersion": ".dispersion", "vacf_diffusion": ".diffusion", "variance_diffusion": ".dispersion",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'galton.analysis' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_PUBLIC[name], __name__), name)
