"""DEM throughput: ball-steps per second and the wall time of the full reference ensemble.

Run by hand: ``python benchmarks/bench_dem.py [--preset njit-90] [--drops 1500]``.
Side by side in the same process, on a sample of drops, it times the baseline: the same
kernel searching for contacts at every step instead of skipping provably contact-free
flight (the results are bit-for-bit the same; tests check it), so the ratio does not
depend on how busy the machine is.
"""

import argparse
import platform
import tempfile
import time

import numba

import galton
from galton.dem.runner import initial_states, run_dem, simulate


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
    rates = {"skipping free flight": [], "search every step": []}
    for _ in range(args.repeat):  # alternate, so both see the same machine
        for name, skip in (("skipping free flight", True), ("search every step", False)):
            start = time.perf_counter()
            run = simulate(board, params, sample, histories=False, skip_free_flight=skip)
            rates[name].append(run["steps"].sum() / (time.perf_counter() - start))
    best = {name: max(values) for name, values in rates.items()}
    print(f"{args.baseline_drops} drops, no histories, best of {args.repeat}: "
          + ", ".join(f"{name} {rate:.3g} ball-steps/s" for name, rate in best.items())
          + f"; ratio {best['skipping free flight'] / best['search every step']:.2f}x")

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
