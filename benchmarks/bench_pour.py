"""The pour's cost against the number of balls, and what its economies save.

Run by hand: ``python benchmarks/bench_pour.py [--balls 250 500 1000] [--feed-rate 100/s]
[--set pour.release_offset=2cm ...]``. In one process, on one machine, one after another, it
pours each number of balls at the same feed rate and prints the simulated time, the wall
time, the active ball-steps (balls stepped by velocity Verlet, summed over steps) and the
wall time per ball-step, then each pour's cost against the smallest one's, per ball. Then,
as a baseline run side by side, a small pour without sleeping (every ball in a pile stepped
at every step, as a plain DEM code steps it) to the time the same pour with it settled; and
the smallest pour again with the step loop compiled with Numba's defaults, which count the
references to every array a function is handed (``pour_kernel.CPU_ONLY`` turns them off).
"""

import argparse
import contextlib
import platform
import time

import numba
from numba.core.registry import CPUDispatcher

import galton
from galton.dem import pour_kernel as kernel
from galton.dem.pour import Pour


def pour_once(config):
    """(simulated s, wall s, ball-steps, outcome) of one pour of ``config``, in memory."""
    pour = Pour.start(config)
    stop = int(config.pour.time_limit / pour.dt)
    started = time.perf_counter()
    while (reason := pour.advance(stop)) == kernel.BUFFER_FULL:
        pass
    wall = time.perf_counter() - started
    counters = pour.arrays["counters"]
    outcome = {kernel.SETTLED: "settled", kernel.CLOGGED: "clogged"}.get(reason, "time limit")
    return counters[kernel.STEP] * pour.dt, wall, int(counters[kernel.BALL_STEPS]), outcome


@contextlib.contextmanager
def reference_counted():
    """The pour kernel's CPU-only functions (``pour_kernel.CPU_ONLY``) compiled anew with
    Numba's defaults, reference counting on, while in the block: the baseline of that choice."""
    cpu_only = {name: f for name, f in vars(kernel).items()
                if isinstance(f, CPUDispatcher) and f.targetoptions.get("_nrt") is False}
    try:
        for name, f in cpu_only.items():  # advance, compiled at its first call, calls these
            options = {k: v for k, v in f.targetoptions.items() if k not in ("_nrt", "cache", "nopython")}
            setattr(kernel, name, numba.njit(**options)(f.py_func))
        yield
    finally:
        for name, f in cpu_only.items():
            setattr(kernel, name, f)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="njit-90")
    parser.add_argument("--balls", nargs="+", type=int, default=[250, 500, 1000])
    parser.add_argument("--feed-rate", default="100/s")
    parser.add_argument("--baseline-balls", type=int, default=60)
    parser.add_argument("--set", action="append", default=["pour.release_offset=2cm"], metavar="KEY=VALUE")
    args = parser.parse_args()
    overrides = dict(pair.split("=", 1) for pair in args.set)
    print(f"machine: {platform.processor() or platform.machine()}, {numba.get_num_threads()} threads; "
          f"{args.preset}, feed {args.feed_rate}, {overrides}")
    pour_once(galton.load_config(args.preset, {**overrides, "pour.balls": 4}))  # compile (or load the cache)
    rows = []
    for balls in args.balls:
        config = galton.load_config(args.preset, {**overrides, "pour.balls": balls, "pour.feed_rate": args.feed_rate})
        simulated, wall, steps, outcome = pour_once(config)
        rows.append((balls, wall))
        print(f"{balls:6d} balls: {outcome} at {simulated:6.1f} s simulated, {wall:7.1f} s wall, "
              f"{steps / 1e6:8.1f} M ball-steps, {wall / steps * 1e6:.3f} µs each")
    smallest, base = rows[0]
    for balls, wall in rows[1:]:
        print(f"{balls} against {smallest} balls: {wall / base:.2f} x the time for {balls / smallest:.2f} x the balls "
              f"({wall / base / (balls / smallest):.2f} per ball)")
    few = {**overrides, "pour.balls": args.baseline_balls, "pour.feed_rate": args.feed_rate}
    simulated, wall, steps, outcome = pour_once(galton.load_config(args.preset, few))
    print(f"{args.baseline_balls} balls, sleeping: {outcome} at {simulated:.1f} s, {wall:.1f} s wall, "
          f"{steps / 1e6:.1f} M ball-steps")
    awake = {**few, "pour.sleep_distance": "0 m", "pour.time_limit": f"{simulated} s"}
    simulated, wall_awake, steps, outcome = pour_once(galton.load_config(args.preset, awake))
    print(f"{args.baseline_balls} balls, never sleeping (baseline), to the same time: {wall_awake:.1f} s wall, "
          f"{steps / 1e6:.1f} M ball-steps: sleeping is {wall_awake / wall:.1f} x faster")
    config = galton.load_config(args.preset, {**overrides, "pour.balls": args.balls[0], "pour.feed_rate": args.feed_rate})
    with reference_counted():
        pour_once(galton.load_config(args.preset, {**overrides, "pour.balls": 4}))  # compiles
        _, wall_counted, steps_counted, _ = pour_once(config)
    _, wall, steps, _ = pour_once(config)
    assert steps == steps_counted, "the same pour either way"
    print(f"{args.balls[0]} balls, the step loop with Numba's reference counts (baseline): {wall_counted:.1f} s wall, "
          f"without them: {wall:.1f} s: {wall_counted / wall:.2f} x faster")


if __name__ == "__main__":
    main()
