"""galton: particles falling through a lattice of pins, by DEM and by a nonlinear map."""

__version__ = "0.4.0"

# Imported on first use, so that `import galton` (and the command's start-up, which a Ctrl-C
# may interrupt) loads no NumPy, Numba or pint until they are needed.
_PUBLIC = {"Board": ".geometry", "MapParams": ".map.model", "load_config": ".config", "run_dem": ".dem.runner",
           "run_map": ".map.runner"}

__all__ = [*_PUBLIC, "__version__"]


def __getattr__(name):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'galton' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_PUBLIC[name], __name__), name)
