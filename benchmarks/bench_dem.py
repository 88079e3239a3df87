"""DEM throughput: ball-steps per second and the wall time of the full reference ensemble.

Run by hand: ``python benchmarks/bench_dem.py [--preset njit-90] [--drops 1500]``.
Side by side in the same process it times a baseline: the same kernel built without the
fast-math licences (plain IEEE arithmetic, as a straightforward Numba port would be),
on a sample of drops, so the ratio does not depend on how busy the machine is.
"""

import argparse
import platform
import tempfile
import time

import numba
import numpy as np

import galton
from galton.dem import kernel
from galton.dem.runner import initial_states, kernel_arguments, run_dem, simulate


def strict_kernel():
    """simulate_drop compiled without fast-math: the baseline."""
    strict = numba.njit(kernel.simulate_drop.py_func)

    @numba.njit(parallel=True)
    def drops(initial, geometry, material, dt, steps_per_sample, max_steps, exit_y, history, steps):
        for i in numba.prange(initial.shape[0]):
            _, steps[i], _, _, _ = strict(initial[i], geometry, material, dt, steps_per_sample, max_steps, exit_y,
                                          history[i])

    return drops


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="njit-90")
    parser.add_argument("--drops", type=int, default=None, help="default: the preset's (1500)")
    parser.add_argument("--baseline-drops", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    config = galton.load_config(args.preset)
    board, params = config.board, config.dem
    drops = config.dem_drops if args.drops is None else args.drops
    threads = numba.get_num_threads()
    print(f"machine: {platform.processor() or platform.machine()}, {threads} threads; preset {args.preset}; "
          f"dt = {params.time_step:.4g} s = t_c/{params.collision_time / params.time_step:.1f}")

    sample = initial_states(board, config.release, config.dem_seed, 0, args.baseline_drops)
    simulate(board, params, sample[:2], time_limit=0.01, histories=False)  # load the cache
    baseline = strict_kernel()
    geometry, material, exit_y = kernel_arguments(board, params)
    max_steps = int(np.ceil(params.time_limit / params.time_step))
    history = np.empty((len(sample), 1, 9), dtype=np.float32)
    steps = np.empty(len(sample), dtype=np.int64)
    baseline(sample[:2], geometry, material, params.time_step, params.steps_per_sample, 10, exit_y, history, steps)
    rates = {"fast-math kernel": [], "strict IEEE kernel": []}
    numba.set_parallel_chunksize(1)
    for _ in range(args.repeat):  # alternate, so both see the same machine
        start = time.perf_counter()
        fast = simulate(board, params, sample, histories=False)
        rates["fast-math kernel"].append(fast["steps"].sum() / (time.perf_counter() - start))
        start = time.perf_counter()
        baseline(sample, geometry, material, params.time_step, params.steps_per_sample, max_steps, exit_y, history,
                 steps)
        rates["strict IEEE kernel"].append(steps.sum() / (time.perf_counter() - start))
    best = {name: max(values) for name, values in rates.items()}
    print(f"{args.baseline_drops} drops, no histories, best of {args.repeat}: "
          + ", ".join(f"{name} {rate:.3g} ball-steps/s" for name, rate in best.items())
          + f"; ratio {best['fast-math kernel'] / best['strict IEEE kernel']:.2f}x")

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        ds = run_dem(config, drops=drops, store=f"{folder}/ensemble.zarr", progress=True)
        wall = time.perf_counter() - start
        total = int(ds.steps.sum())
        exited = int(ds.exited.sum())
    print(f"full ensemble: {drops} drops ({exited} exited), histories streamed to Zarr: {wall:.1f} s wall, "
          f"{total:.3g} ball-steps, {total / wall:.3g} ball-steps/s = {total / wall / threads:.3g} per thread")


if __name__ == "__main__":
    main()
