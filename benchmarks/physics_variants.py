"""What a physics choice changes: the same board and seed under several settings, side by side.

Run by hand: ``python benchmarks/physics_variants.py --preset njit-90 --drops 1500
--variant "no spin" release.spin=0rad/s --variant "20 rad/s" release.spin=20rad/s``.
Each variant is the preset with ``--set``-style overrides (a variant with no overrides is the
preset itself, always run first as the baseline). For each it prints the exit σ, the mean
residence time, D = σ²/(2 t̄) and the fraction of drops that ever touched a plate (|z| moved
more than 1 µm), with 95 % intervals, plus the wall time; and the difference of each quantity
from the baseline in combined standard errors.
"""

import argparse
import time

import numpy as np

import galton
from galton.config import parse_overrides
from galton.dem.runner import initial_states, simulate


def measure(config, drops, seed):
    """Exit σ (m), mean residence time (s), D (m²/s), plate-touching fraction, each as
    (value, standard error), and the wall time (s)."""
    start = time.perf_counter()
    initial = initial_states(config.board, config.release, seed, 0, drops)
    run = simulate(config.board, config.dem, initial, histories=True)
    wall = time.perf_counter() - start
    exited = run["exited"]
    dx = run["final_state"][exited, 0] - initial[exited, 0]
    t = run["steps"][exited] * config.dem.time_step
    n = len(dx)
    sigma = np.std(dx, ddof=1)
    sigma_error = sigma / np.sqrt(2 * (n - 1))
    mean_t, t_error = t.mean(), t.std(ddof=1) / np.sqrt(n)
    d = sigma**2 / (2 * mean_t)
    d_error = d * np.hypot(2 * sigma_error / sigma, t_error / mean_t)
    z = run["history"][:, :, 2]
    moved = np.nanmax(np.abs(z - initial[:, 2:3]), axis=1) > 1e-6
    frac = moved.mean()
    return {"sigma": (sigma, sigma_error), "residence": (mean_t, t_error), "D": (d, d_error),
            "moved_z": (frac, np.sqrt(frac * (1 - frac) / len(moved))), "exited": int(n)}, wall


def parse_variant(words):
    name, *pairs = words
    return name, parse_overrides(pairs)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="njit-90")
    parser.add_argument("--drops", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variant", nargs="+", action="append", default=[],
                        metavar=("NAME", "KEY=VALUE"), help="a name and its overrides")
    args = parser.parse_args()
    variants = [("preset", {})] + [parse_variant(words) for words in args.variant]
    results = []
    for name, overrides in variants:
        config = galton.load_config(args.preset, overrides)
        values, wall = measure(config, args.drops, args.seed)
        results.append((name, values, wall))
    base = results[0][1]
    print(f"{args.preset}, {args.drops} drops, seed {args.seed}; ± is the 95 % interval; (z) the difference "
          "from the preset in combined standard errors")
    print(f"{'variant':24s} {'exit σ (cm)':>20s} {'residence (s)':>22s} {'D (cm²/s)':>22s} {'moved in z':>18s} "
          f"{'exited':>7s} {'wall (s)':>8s}")
    for name, values, wall in results:
        cells = []
        for key, scale, fmt in (("sigma", 100, "{:.3f}"), ("residence", 1, "{:.3f}"), ("D", 1e4, "{:.3f}"),
                                ("moved_z", 1, "{:.2f}")):
            value, error = values[key]
            zscore = (value - base[key][0]) / np.hypot(error, base[key][1]) if base[key][1] + error > 0 else 0
            cells.append(f"{fmt.format(value * scale)} ± {fmt.format(1.96 * error * scale)} ({zscore:+.1f})")
        print(f"{name:24s} {cells[0]:>20s} {cells[1]:>22s} {cells[2]:>22s} {cells[3]:>18s} {values['exited']:7d} "
              f"{wall:8.1f}")


if __name__ == "__main__":
    main()
