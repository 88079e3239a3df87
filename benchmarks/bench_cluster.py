"""Dask overhead: drops per second of the embedded runner against a local cluster.

Run by hand: ``python benchmarks/bench_cluster.py [--workers 2] [--dem-drops 600]``.
In one process, alternating so that both see the same machine: a DEM ensemble (hybrid,
no histories, batches of 50) and a map ensemble (batches of 10⁵), embedded and on a local
cluster of ``--workers`` worker processes (each with an equal share of the cores for Numba).
On one machine the cluster cannot be faster than the embedded runner, which already uses
every core: the ratio is the price of the cluster, paid back when the workers are many
machines. The ensembles are checked identical.
"""

import argparse
import platform
import time

import numba
import numpy as np

import galton
from galton.cluster import dask_client
from galton.dem.runner import run_dem
from galton.map.model import MapParams
from galton.map.runner import run_map


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--dem-drops", type=int, default=600)
    parser.add_argument("--map-drops", type=int, default=2_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    config = galton.load_config("njit-90")
    params = MapParams(config.map.c, args.map_drops, 0)
    print(f"machine: {platform.processor() or platform.machine()}, {numba.get_num_threads()} threads; "
          f"local cluster of {args.workers} workers")
    started = time.perf_counter()
    with dask_client(workers=args.workers) as client:
        print(f"cluster start: {time.perf_counter() - started:.2f} s")
        jobs = {
            "DEM": lambda c: run_dem(config, drops=args.dem_drops, histories=False, batch_size=50,
                                     client=c).exit_x.values,
            "map": lambda c: run_map(config.board, config.release, params, batch_size=100_000, client=c).exit_x.values,
        }
        for name, job in jobs.items():
            job(None), job(client)  # compile and load the caches everywhere
            best = {"embedded": np.inf, "cluster": np.inf}
            results = {}
            for _ in range(args.repeat):
                for where, c in (("embedded", None), ("cluster", client)):
                    start = time.perf_counter()
                    results[where] = job(c)
                    best[where] = min(best[where], time.perf_counter() - start)
            assert np.array_equal(results["embedded"], results["cluster"])
            drops = args.dem_drops if name == "DEM" else args.map_drops
            print(f"{name}: {drops} drops, best of {args.repeat}: embedded {drops / best['embedded']:.4g} drops/s, "
                  f"cluster {drops / best['cluster']:.4g} drops/s; cluster/embedded {best['embedded'] / best['cluster']:.2f}"
                  " (identical ensembles)")


if __name__ == "__main__":
    main()
