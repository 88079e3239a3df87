"""Names the config and the command accept, free of imports: ``galton --help`` lists them
without loading NumPy, Numba or pint."""

#: The built-in boards (``presets/NAME.toml``); the first is the default.
PRESETS = ("njit-90", "njit-70", "njit-90-reference", "njit-70-reference", "njit-70-oshman")
DEFAULT_PRESET = PRESETS[0]

#: Integrators of the DEM kernel: a fixed time step throughout; the hybrid that jumps each
#: free flight to its next contact, found exactly, and steps only through contacts; and the
#: hybrid that also integrates a sustained slide on the back plate, and a roll around a pin
#: on it, in substeps (the default).
INTEGRATORS = ("fixed", "hybrid", "hybrid-sliding")
#: The integrators that jump free flights.
HYBRIDS = ("hybrid", "hybrid-sliding")

#: Where a kernel runs: the CPU cores (Numba, parallel over drops) or an NVIDIA GPU
#: (numba-cuda, one thread per drop).
DEVICES = ("cpu", "gpu")
