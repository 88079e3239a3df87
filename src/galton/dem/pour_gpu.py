"""The pour on an NVIDIA GPU (numba-cuda): one thread per ball, the CPU kernel's own functions.

Every released ball is stepped by velocity Verlet at every step, in three launches per step,
one thread per ball each, as the CPU kernel's passes are:

1. half kick and drift (:func:`galton.dem.pour_kernel.drift_and_locate`), then the ball
   links itself into the cell list of its new position (an atomic exchange on the cell's
   head);
2. forces from the board, the bins and the other balls
   (:func:`galton.dem.pour_kernel.forces_of`, :func:`galton.dem.pour_kernel.sphere_forces`,
   which call the one-ball kernel's contact functions), each thread writing only its own
   ball's contacts;
3. the second half kick, the exit line and the settling count
   (:func:`galton.dem.pour_kernel._settle_count`);

then, when a release is due, one thread runs the CPU's own release loop
(:func:`galton.dem.pour_kernel.release_due`), and when a frame is due, a fourth launch
writes it.

No ball flies and none sleeps: those are the CPU's ways of not stepping a ball, and a GPU
steps thousands at once. The cell lists of two consecutive steps are kept apart (two rows
of heads), so that each ball clears the cell it was in the step before while the others
link themselves into the new list. The pour is "settled" when every ball has been released,
has left the board and has stayed within ``pour.sleep_distance`` of one point for
``pour.sleep_time``, the CPU kernel's criterion for falling asleep.

The order in which the threads link themselves sets the order in which a ball's contact
forces are summed, so a GPU pour agrees with the CPU's to rounding over a short time, and
statistically beyond. Under Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) the same
launches run on the CPU, which is how the tests check them.
"""

import numpy as np
from numba import config, cuda, int64

from . import pour_kernel as kernel
from .gpu import THREADS_PER_BLOCK, _host_view

#: Steps between two looks at the counters (a copy from the device).
CHECK_STEPS = 256


@cuda.jit
def _drift_and_link(state, force, ints, heads, counters, grid, material, dt, step):
    i = cuda.grid(1)
    if i == 0:
        counters[kernel.N_ASLEEP] = 0  # counted afresh in this step's third launch
    if i >= state.shape[0] or ints[i, kernel.MODE] != kernel.ACTIVE:
        return
    old = ints[i, kernel.CELL]
    if old >= 0:
        heads[(step + 1) % 2, old] = -1  # the list of the step before, no longer read
    cell = kernel.drift_and_locate(i, _host_view(state), _host_view(force), _host_view(grid), dt, material[0],
                                   material[2])
    ints[i, kernel.CELL] = cell
    ints[i, kernel.CELL_NEXT] = cuda.atomic.exch(heads, (step % 2, cell), int64(i))


@cuda.jit
def _forces(state, force, board_history, ball_history, partner, ints, heads, geometry, bins, grid, material, surface,
            balls_surface, dt, near, step):
    i = cuda.grid(1)
    if i >= state.shape[0] or ints[i, kernel.MODE] != kernel.ACTIVE:
        return
    kernel.forces_of(i, step, _host_view(state), _host_view(force), _host_view(board_history),
                     _host_view(ball_history), _host_view(partner), _host_view(ints), _host_view(heads[step % 2]),
                     _host_view(geometry), _host_view(bins), _host_view(grid), _host_view(material),
                     _host_view(surface), _host_view(balls_surface), dt, near)


@cuda.jit
def _kick_and_account(state, force, ints, exit_x, rest, counters, bins, material, settings, step):
    i = cuda.grid(1)
    n = state.shape[0]
    if i >= n:
        return
    dt, exit_y, sleep_distance, sleep_steps = settings[0], settings[1], settings[4], int(settings[6])
    mode = ints[i, kernel.MODE]
    if mode == kernel.ACTIVE:
        kernel.kick_of(i, _host_view(state), _host_view(force), dt, material[0], material[2])
        if ints[i, kernel.EXIT_STEP] < 0 and state[i, 1] < exit_y:
            ints[i, kernel.EXIT_STEP] = step
            exit_x[i] = state[i, 0]
            cuda.atomic.add(counters, kernel.N_EXITED, 1)
            cuda.atomic.max(counters, kernel.LAST_EXIT, step)
        kernel._settle_count(i, _host_view(state), _host_view(ints), _host_view(rest), sleep_distance, bins[4])
        if kernel._rested(i, _host_view(state), _host_view(ints), bins[4], sleep_steps, int(settings[9])):
            cuda.atomic.add(counters, kernel.N_ASLEEP, 1)


@cuda.jit
def _write_frame(state, ints, frames, frame):
    i = cuda.grid(1)
    if i < state.shape[0]:
        waiting = ints[i, kernel.MODE] == kernel.WAITING
        for axis in range(3):
            frames[frame, i, axis] = np.nan if waiting else state[i, axis]


@cuda.jit
def _release(state, force, board_history, ball_history, partner, ints, heads, active, counters, geometry, bins, grid,
             material, surface, balls_surface, dt, near, step):
    if cuda.grid(1) == 0:  # one thread: the CPU kernel's own loop, in order
        kernel.release_due(step, _host_view(state), _host_view(force), _host_view(board_history),
                           _host_view(ball_history), _host_view(partner), _host_view(ints), _host_view(heads[step % 2]),
                           _host_view(active), _host_view(counters), _host_view(geometry), _host_view(bins),
                           _host_view(grid), _host_view(material), _host_view(surface), _host_view(balls_surface), dt,
                           near)


def advance(arrays, inputs, stop_step):
    """:func:`galton.dem.pour_kernel.advance` on the GPU: the same arrays (copied to the
    device and back), the same reasons to return; every released ball is stepped."""
    n = arrays["state"].shape[0]
    counters, ints = arrays["counters"], arrays["ints"]
    ints[:, kernel.CELL] = -1  # every step builds its list afresh
    names = ("state", "force", "board_history", "ball_history", "partner", "ints", "exit_x", "rest", "active")
    d = {name: cuda.to_device(np.ascontiguousarray(arrays[name])) for name in names}  # the state, on the device
    device_counters = cuda.to_device(counters)
    heads = cuda.to_device(np.full((2, len(arrays["heads"])), -1, dtype=np.int64))
    fixed = {name: cuda.to_device(np.ascontiguousarray(inputs[name]))
             for name in ("geometry", "bins", "grid", "material", "surface", "balls_surface", "settings")}
    frames_host = inputs["frames"]
    frames = cuda.to_device(frames_host)
    settings = inputs["settings"]
    dt, steps_per_frame, clog_steps = float(settings[0]), int(settings[5]), int(settings[7])
    near = 2.0 * float(inputs["geometry"][7]) + float(settings[2])
    blocks = (n + THREADS_PER_BLOCK - 1) // THREADS_PER_BLOCK
    threads = min(n, THREADS_PER_BLOCK) if config.ENABLE_CUDASIM else THREADS_PER_BLOCK
    scheduled = ints[:, kernel.RELEASED].copy()  # a waiting ball's release step
    step, frames_done = int(counters[kernel.STEP]), int(counters[kernel.FRAMES])
    released = int(counters[kernel.NEXT_RELEASE])
    ball_steps, checked = int(counters[kernel.BALL_STEPS]), step
    reason = kernel.REACHED_STOP
    while step < stop_step:
        step += 1
        frame = frames_done % frames_host.shape[0] if step % steps_per_frame == 0 else -1
        _drift_and_link[blocks, threads](d["state"], d["force"], d["ints"], heads, device_counters, fixed["grid"],
                                         fixed["material"], dt, step)
        _forces[blocks, threads](d["state"], d["force"], d["board_history"], d["ball_history"], d["partner"],
                                 d["ints"], heads, fixed["geometry"], fixed["bins"], fixed["grid"], fixed["material"],
                                 fixed["surface"], fixed["balls_surface"], dt, near, step)
        _kick_and_account[blocks, threads](d["state"], d["force"], d["ints"], d["exit_x"], d["rest"], device_counters,
                                           fixed["bins"], fixed["material"], fixed["settings"], step)
        if released < n and scheduled[released] <= step:  # (until the next look at the counters says it is done)
            _release[1, 1](d["state"], d["force"], d["board_history"], d["ball_history"], d["partner"], d["ints"],
                           heads, d["active"], device_counters, fixed["geometry"], fixed["bins"], fixed["grid"],
                           fixed["material"], fixed["surface"], fixed["balls_surface"], dt, near, step)
        if frame >= 0:
            _write_frame[blocks, threads](d["state"], d["ints"], frames, frame)
            frames_done += 1
        full = frame >= 0 and frames_done % frames_host.shape[0] == 0
        if not (full or step % CHECK_STEPS == 0 or step == stop_step):
            continue
        counters[...] = device_counters.copy_to_host()
        ball_steps += released * (step - checked)
        checked = step
        released, exited = int(counters[kernel.NEXT_RELEASE]), int(counters[kernel.N_EXITED])
        if full:
            reason = kernel.BUFFER_FULL
            break
        if released == n and exited == n and counters[kernel.N_ASLEEP] == n:
            reason = kernel.SETTLED
            break
        # (the first ball is released when due: there is nothing yet in its way)
        if released > exited and step - max(int(counters[kernel.LAST_EXIT]), int(scheduled[0])) > clog_steps:
            reason = kernel.CLOGGED
            break
    counters[...] = device_counters.copy_to_host()
    for name in names:
        d[name].copy_to_host(arrays[name])
    frames.copy_to_host(frames_host)
    counters[kernel.STEP], counters[kernel.FRAMES] = step, frames_done
    counters[kernel.BALL_STEPS] = ball_steps + int(counters[kernel.NEXT_RELEASE]) * (step - checked)
    return reason
