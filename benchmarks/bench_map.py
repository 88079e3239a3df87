"""Map model throughput: the Numba ensemble runner against the plain-NumPy runner.

Both iterate the same map over the same release positions, side by side in one process.
Run by hand: ``python benchmarks/bench_map.py [--drops N] [--repeat R]``.
"""

import argparse
import platform
import time

import numba
import numpy as np

import galton
from galton.map.model import iterate_map


def best_of(repeat, func):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--drops", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    config = galton.load_config("njit-90")
    board = config.board
    params = galton.MapParams(c=0.3 * 0.0254, drops=args.drops, seed=0)
    galton.run_map(board, config.release, galton.MapParams(params.c, 1000))  # compile / load cache
    ds = galton.run_map(board, config.release, params)
    x0 = ds.release_x.values
    row_steps = args.drops * board.rows
    t_numba = best_of(args.repeat, lambda: galton.run_map(board, config.release, params))
    t_numpy = best_of(args.repeat, lambda: iterate_map(x0, board.rows, board.contact_distance, params.c,
                                                       board.pin_pitch, board.row_offset))
    print(f"machine: {platform.processor() or platform.machine()}, {numba.get_num_threads()} threads")
    print(f"{args.drops} drops x {board.rows} rows = {row_steps:.3g} row-steps, best of {args.repeat}")
    print(f"numba runner (with classification): {t_numba:.3f} s  {row_steps / t_numba:.3g} row-steps/s")
    print(f"numpy runner (exit positions only): {t_numpy:.3f} s  {row_steps / t_numpy:.3g} row-steps/s")
    print(f"speed-up: {t_numpy / t_numba:.1f}x")
    same = np.std((ds.exit_x - ds.release_x).values) / np.std(iterate_map(x0, board.rows, board.contact_distance,
                                                                            params.c, board.pin_pitch, board.row_offset) - x0)
    print(f"exit sigma ratio numba/numpy: {same:.4f}")


if __name__ == "__main__":
    main()
