"""DEM throughput: the hybrid integrators against the fixed step, and full-ensemble wall times.

Run by hand: ``python benchmarks/bench_dem.py [--presets njit-90 njit-70] [--drops 1500]``.
Side by side in the same process, on a sample of drops, alternating so both see the same
machine, it times four ways of running the same drops: the hybrid with slides on the back
plate in substeps (the default), the hybrid (free flights jumped to the next contact), the
fixed step skipping the contact search in provably free flight, and the fixed step
searching at every step (the first baseline). Throughput is simulated
ball-seconds per wall-second and per core. Then it times a full ensemble with histories
streamed to Zarr, for each integrator.
"""

import argparse
import platform
import tempfile
import time

import numba

import galton
from galton.dem.runner import initial_states, run_dem, simulate

WAYS = {"hybrid-sliding": ("hybrid-sliding", True), "hybrid": ("hybrid", True),
        "fixed, skipping free flight": ("fixed", True), "fixed, search every step": ("fixed", False)}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--presets", nargs="+", default=["njit-90", "njit-70"])
    parser.add_argument("--drops", type=int, default=None, help="full ensemble (default: the preset's, 1500)")
    parser.add_argument("--sample-drops", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    threads = numba.get_num_threads()
    print(f"machine: {platform.processor() or platform.machine()}, {threads} threads")
    for preset in args.presets:
        config = galton.load_config(preset)
        board, params = config.board, config.dem
        drops = config.dem_drops if args.drops is None else args.drops
        print(f"\n{preset}: dt = {params.time_step:.4g} s = t_c/{params.collision_time / params.time_step:.1f}")
        sample = initial_states(board, config.release, config.dem_seed, 0, args.sample_drops)
        for integrator, skip in WAYS.values():  # load the cache
            simulate(board, params, sample[:2], time_limit=0.01, histories=False, skip_free_flight=skip,
                     integrator=integrator)
        rates = {name: [] for name in WAYS}
        for _ in range(args.repeat):
            for name, (integrator, skip) in WAYS.items():
                start = time.perf_counter()
                run = simulate(board, params, sample, histories=False, skip_free_flight=skip, integrator=integrator)
                rates[name].append(run["steps"].sum() * params.time_step / (time.perf_counter() - start))
        best = {name: max(values) for name, values in rates.items()}
        baseline = best["fixed, search every step"]
        for name, rate in best.items():
            print(f"  {name:28s} {rate:10.4g} ball-s/s ({rate / threads:.4g} per core), {rate / baseline:6.1f}x "
                  f"the search at every step, {rate / best['fixed, skipping free flight']:5.1f}x the skipping one")
        for integrator in ("hybrid-sliding", "hybrid", "fixed"):
            run_config = galton.load_config(preset, {"dem.integrator": integrator})
            with tempfile.TemporaryDirectory() as folder:
                start = time.perf_counter()
                ds = run_dem(run_config, drops=drops, store=f"{folder}/ensemble.zarr", batch_size=50)  # the README: batches of 50
                wall = time.perf_counter() - start
                simulated = float(ds.residence_time.sum())
                exited = int(ds.exited.sum())
                kernel = float(ds.compute_time.sum())
            print(f"  full ensemble, {integrator}: {drops} drops ({exited} exited), histories streamed to Zarr: "
                  f"{wall:.1f} s wall ({kernel:.1f} s in the kernel), {simulated / wall:.4g} ball-s/s")


if __name__ == "__main__":
    main()
