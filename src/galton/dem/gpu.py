"""The DEM on an NVIDIA GPU (numba-cuda): one thread per drop, the CPU kernel's own drop.

The kernel is a thin launcher: each thread takes its contact scratch from local memory and
calls :func:`galton.dem.kernel.simulate_drop`, the same ``@njit`` function the CPU kernel
calls, which numba-cuda compiles as a device function; the contact laws
(:mod:`galton.contact`) and the event times (:mod:`galton.dem.events`) come with it, written
once. Under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) the same launcher runs on
the CPU, which is how the tests check it on machines without a GPU.

The GPU fuses multiply-adds and rounds some operations differently, and the flight is
chaotic: the same drop agrees with the CPU to rounding over a short board, and the two
ensembles agree statistically over a full one.
"""

import numpy as np
from numba import config, cuda, float64, njit

from .kernel import N_COLUMNS, N_SLOTS, simulate_drop

THREADS_PER_BLOCK = 64


if config.ENABLE_CUDASIM:
    def _host_view(array):
        """The simulator's device arrays wrap NumPy arrays, which the CPU-compiled drop takes."""
        return getattr(array, "_ary", array)
else:
    @njit(cache=True, inline="always")
    def _host_view(array):
        return array


@cuda.jit
def _simulate_drops_gpu(initial, geometry, material, surface, dt, steps_per_sample, max_steps, exit_y, hybrid,
                        slide, history, final_state, steps, samples, pin_contacts, wall_contacts, exited):
    i = cuda.grid(1)
    if i >= initial.shape[0]:
        return
    contacts = cuda.local.array((N_SLOTS, N_COLUMNS), float64)
    n_steps, n_samples, n_pins, n_walls, out = simulate_drop(
        _host_view(initial[i]), _host_view(geometry), _host_view(material), _host_view(surface), dt, steps_per_sample,
        max_steps, exit_y, True, hybrid, slide, _host_view(history[i]), contacts,
        _host_view(final_state[i]))
    steps[i] = n_steps
    samples[i] = n_samples
    pin_contacts[i] = n_pins
    wall_contacts[i] = n_walls
    exited[i] = out


def simulate_drops_gpu(initial, geometry, material, surface, dt, steps_per_sample, max_steps, exit_y, hybrid, slide,
                       out):
    """Run drops ``initial[i]`` on the GPU, one thread each; fills the arrays of ``out``
    (the dict :func:`galton.dem.runner.simulate` returns), copying them to the device and
    back. Arguments as for :func:`galton.dem.kernel.simulate_drops`."""
    names = ("history", "final_state", "steps", "samples", "pin_contacts", "wall_contacts", "exited")
    device = {name: cuda.to_device(out[name]) for name in names}
    blocks = (len(initial) + THREADS_PER_BLOCK - 1) // THREADS_PER_BLOCK
    _simulate_drops_gpu[blocks, THREADS_PER_BLOCK](
        cuda.to_device(np.ascontiguousarray(initial)), cuda.to_device(geometry), cuda.to_device(material),
        cuda.to_device(np.ascontiguousarray(surface)), dt, steps_per_sample, max_steps, exit_y, hybrid, slide,
        *(device[name] for name in names))
    cuda.synchronize()
    for name in names:
        device[name].copy_to_host(out[name])
