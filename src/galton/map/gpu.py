"""The map model on an NVIDIA GPU (numba-cuda): one thread per drop.

Each thread draws its release from the drop's own counter-based stream, steps it row by
row with :func:`galton.map.model._map_step` and classifies its last rows with
:func:`galton.map.model.classify_tail`: the ``@njit`` functions of the CPU kernel, which
numba-cuda compiles as device functions. Results equal the CPU kernel's to rounding (the
GPU may fuse multiply-adds). Under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) the
launcher runs on the CPU, which is how the tests check it without a GPU.
"""

import numpy as np
from numba import cuda, float64

from ..rng import uniform
from .model import CLASSIFY_WINDOW, _map_step, classify_tail

THREADS_PER_BLOCK = 128


@cuda.jit
def _run_map_gpu(seed, first_drop, offset, rows, a, c, pitch, row_offset, release_x, exit_x, regime, trajectories):
    i = cuda.grid(1)
    if i >= exit_x.shape[0]:
        return
    keep = trajectories.shape[0] == exit_x.shape[0] and trajectories.shape[1] == rows
    window = min(rows, CLASSIFY_WINDOW)
    first_tail_row = rows - window
    tail = cuda.local.array(CLASSIFY_WINDOW, float64)
    x = offset * (2.0 * uniform(seed, first_drop + i, 0) - 1.0)
    release_x[i] = x
    for row in range(rows):
        x = _map_step(x, (row & 1) * row_offset * pitch, a, c, pitch)
        if row >= first_tail_row:
            tail[row - first_tail_row] = x
        if keep:
            trajectories[i, row] = x
    exit_x[i] = x
    regime[i] = classify_tail(tail[:window], pitch, row_offset)


def run_map_kernel_gpu(seed, first_drop, offset, rows, a, c, pitch, row_offset, release_x, exit_x, regime,
                       trajectories):
    """:func:`galton.map.model.run_map_kernel` on the GPU: same arguments, same outputs
    (filled in place, through copies to the device and back)."""
    outputs = [cuda.to_device(np.ascontiguousarray(array)) for array in (release_x, exit_x, regime, trajectories)]
    blocks = (len(exit_x) + THREADS_PER_BLOCK - 1) // THREADS_PER_BLOCK
    _run_map_gpu[blocks, THREADS_PER_BLOCK](seed, first_drop, offset, rows, a, c, pitch, row_offset, *outputs)
    cuda.synchronize()
    for host, device in zip((release_x, exit_x, regime, trajectories), outputs):
        host[...] = device.copy_to_host()
