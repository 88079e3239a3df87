"""What the user waits for: each command's whole time against its simulation, and against a
previous release, side by side in one run.

Every command runs in a fresh process, as a user runs it (warm Numba caches: each version
runs every command once before the timed runs). The simulation's own time is the one the
run records (``summary.json``'s ``wall_time_s``: the kernel's wall time, batch by batch).
The previous release runs from a temporary git worktree of ``--previous`` with this
environment's libraries (``PYTHONPATH`` ahead of the editable install). Prints a Markdown
table: best of ``--repeat`` runs, and the target of issue 20 (2 x simulation + 1.5 s).

Run by hand: ``python benchmarks/bench_whole.py [--previous REV] [--repeat N] [--only NAME]``
(``--only study`` for the reference study, whose simulation time is its four DEM
ensembles' kernel time; ``--only "first run"`` for the main job with an empty Numba cache,
as on a fresh install, compiling its kernels).
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (arguments, where its recorded simulation time is: "run", "study" or None)
COMMANDS = {
    "galton --help": (["--help"], None),
    "galton run --help": (["run", "--help"], None),
    "galton run (njit-90, 1500 drops)": (["run", "--no-progress"], "run"),
    "galton run --preset njit-70 --drops 300": (["run", "--preset", "njit-70", "--drops", "300", "--no-progress"], "run"),
    "galton map --drops 1000000": (["map", "--drops", "1000000"], "run"),
    "galton study reference": (["study", "reference"], "study"),
    "galton run, first run (Numba compiling)": (["run", "--no-progress"], "run"),
}
#: Commands run only when ``--only`` names them (the study takes minutes a run).
LONG = ("galton study reference", "galton run, first run (Numba compiling)")
#: Commands run each time with an empty Numba cache, as on a fresh install: what the
#: README's first command waits for.
COLD = ("galton run, first run (Numba compiling)",)


def run_once(source, arguments, writes, scratch, cold=False):
    """(whole wall time, recorded simulation time or None) of one command in a fresh process.
    A study's simulation time is its DEM ensembles' kernel time (their ``wall_time_s``).
    ``cold``: with an empty Numba cache, so that it compiles every kernel it calls."""
    out = Path(scratch) / "out"
    shutil.rmtree(out, ignore_errors=True)
    cache = Path(scratch) / "numba-cache"
    shutil.rmtree(cache, ignore_errors=True)
    # Python writes each module's bytecode once, as it does for a user: a shell that forbids
    # it (PYTHONDONTWRITEBYTECODE) would have every run compile galton's sources again.
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}, "PYTHONPATH": str(source)}
    if cold:
        env["NUMBA_CACHE_DIR"] = str(cache)
    command = [sys.executable, "-m", "galton", *arguments] + (["--out", str(out)] if writes else [])
    started = time.perf_counter()
    subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    whole = time.perf_counter() - started
    if writes == "run":
        return whole, json.loads((out / "summary.json").read_text())["wall_time_s"]
    if writes == "study":
        return whole, sum(json.loads(path.read_text())["wall_time_s"] for path in out.glob("dem-*/summary.json"))
    return whole, None


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--previous", default="bb3a435", help="git revision of the previous release (default 0.4.0)")
    parser.add_argument("--repeat", type=int, default=2, help="timed runs per command and version (best kept)")
    parser.add_argument("--only", action="append", help="run only the commands whose name contains this "
                        "(the reference study runs only when named)")
    args = parser.parse_args()
    chosen = {name: spec for name, spec in COMMANDS.items()
              if (any(part in name for part in args.only) if args.only else name not in LONG)}
    with tempfile.TemporaryDirectory(prefix="galton-bench-") as scratch:
        previous = Path(scratch) / "previous"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(previous), args.previous],
                       check=True, capture_output=True)
        try:
            versions = {"this": ROOT / "src", "previous": previous / "src"}
            rows = []
            for name, (arguments, writes) in chosen.items():
                best = {}
                cold = name in COLD
                for label, source in versions.items():
                    if not cold:
                        run_once(source, arguments, writes, scratch)  # compiles or loads the Numba caches
                for _ in range(args.repeat):
                    for label, source in versions.items():  # alternated, so both see the machine alike
                        whole, simulation = run_once(source, arguments, writes, scratch, cold)
                        if label not in best or whole < best[label][0]:
                            best[label] = (whole, simulation)
                rows.append((name, *best["this"], *best["previous"]))
                print(f"{name}: {best}", file=sys.stderr, flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(previous)], check=False)
    print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; previous release {args.previous}; best of {args.repeat}\n")
    print("| command | whole (s) | simulation (s) | whole / simulation | target 2 x sim + 1.5 s | previous release: "
          "whole (s) | simulation (s) | speed-up of the whole |")
    print("|---|---|---|---|---|---|---|---|")
    for name, whole, simulation, old_whole, old_simulation in rows:
        sim = f"{simulation:.2f}" if simulation else "-"
        ratio = f"{whole / simulation:.1f}" if simulation else "-"
        target = f"{2 * simulation + 1.5:.1f}" if simulation else "0.5"
        old_sim = f"{old_simulation:.2f}" if old_simulation else "-"
        print(f"| `{name}` | {whole:.2f} | {sim} | {ratio} | {target} | {old_whole:.2f} | {old_sim} | "
              f"{old_whole / whole:.2f}x |")


if __name__ == "__main__":
    main()
