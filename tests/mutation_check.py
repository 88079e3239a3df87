"""Mutation check, run by hand before a release: plant small, plausible bugs one at a time in a
copy of the source and see that the tests catch each.

    python tests/mutation_check.py [--only NAME]

Each mutant is one textual edit of one file. The copy (src/ and tests/ in a temporary
folder) is imported ahead of the installed galton through PYTHONPATH, with a fresh Numba
cache, and the physics tests run on it; a mutant is caught when they fail. The last result
is in the README's testing section. Exit status 1 if any mutant survives.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (file under src/galton, text, replacement, what the bug is)
MUTANTS = {
    "tangential-sign": ("contact.py", "fx, fy, fz = -k_t * sx, -k_t * sy, -k_t * sz",
                        "fx, fy, fz = k_t * sx, k_t * sy, k_t * sz", "tangential force sign flipped"),
    "unloading-stiffness": ("dem/params.py", "self.stiffness / m.restitution**2", "self.stiffness / m.restitution",
                            "K2 = K1 / e instead of K1 / e²"),
    "last-row": ("dem/kernel.py", "if 0 <= row < rows:\n            row_nearest2", "if 0 <= row < rows - 1:\n"
                 "            row_nearest2", "the last pin row ignored"),
    "left-wall-count": ("dem/kernel.py", "if slot >= 4 and contacts[base + slot, 0] == 0.0:",
                        "if slot == 5 and contacts[base + slot, 0] == 0.0:", "left-wall contacts not counted"),
    "skip-bound": ("dem/kernel.py", "    gap = min(pin_gap, left_gap, right_gap, back_gap, cover_gap)",
                   "    gap = 3.0 * min(pin_gap, left_gap, right_gap, back_gap, cover_gap)",
                   "free-flight skip bound x3"),
    "spring-rescale": ("contact.py", "            scale = length / projected", "            scale = 1.0",
                       "tangential spring rescale removed"),
    "hertz-damping": ("contact.py", "force = k_hertz * root * (overlap + 1.5 * damping * overlap_rate)",
                      "force = k_hertz * root * (overlap + damping * overlap_rate)",
                      "viscoelastic damping without its 3/2"),
    "wall-pins": ("dem/kernel.py", "elif k < k_low and (left_wall_pins >> slot) & 1:",
                  "elif k < k_low and (left_wall_pins >> slot) & 2:", "the left wall's half pins ignored"),
    "sphere-normal": ("dem/kernel.py", "dx / distance, dy / distance, dz / distance,",
                      "dx / distance, dy / distance, 0.0,", "spherical pins' normal kept in the plane"),
    "rolling-mass": ("dem/kernel.py", "inverse_rolling_mass = 1.0 / (1.0 + 2.0 * spin_mass / mass)",
                     "inverse_rolling_mass = 1.0 / (1.0 + spin_mass / mass)",
                     "a roll around a pin on the plate with one contact's rolling mass"),
    "roll-grip": ("dem/kernel.py", "ROLL_GRIP = 0.8", "ROLL_GRIP = 3.0", "a roll kept rolling past Coulomb's limit"),
    "alone-rolling-mass": ("dem/kernel.py", "alone_inverse_rolling_mass = 1.0 / (1.0 + spin_mass / mass)",
                           "alone_inverse_rolling_mass = 1.0 / (1.0 + 2.0 * spin_mass / mass)",
                           "a roll on a pin alone with two contacts' rolling mass"),
    "axial-spin": ("dem/kernel.py", "-turn * axial_speed / radius", "turn * axial_speed / radius",
                   "a roll on a pin alone: the axial motion turns the spin about n the wrong way"),
}

#: The tests each mutant is run against (the physics layers).
TESTS = ["tests/test_contact.py", "tests/test_dem.py", "tests/test_events.py"]


def run_mutant(name):
    """(caught, seconds, last line of pytest's output) for one mutant."""
    path, text, replacement, _ = MUTANTS[name]
    with tempfile.TemporaryDirectory() as scratch:
        copy = Path(scratch)
        shutil.copytree(ROOT / "src", copy / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        shutil.copytree(ROOT / "tests", copy / "tests", ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy(ROOT / "conftest.py", copy / "conftest.py")
        target = copy / "src" / "galton" / path
        source = target.read_text()
        if source.count(text) != 1:
            raise SystemExit(f"{name}: the text to mutate is not in {path} exactly once; update MUTANTS")
        target.write_text(source.replace(text, replacement))
        env = {**os.environ, "PYTHONPATH": str(copy / "src"), "NUMBA_CACHE_DIR": str(copy / "numba-cache")}
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *TESTS],
                              cwd=copy, env=env, capture_output=True, text=True)
        lines = done.stdout.strip().splitlines()
        return done.returncode != 0, time.perf_counter() - started, lines[-1] if lines else done.stderr[-200:]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=MUTANTS, action="append", help="run only this mutant (repeatable)")
    args = parser.parse_args()
    survived = []
    for name in args.only or MUTANTS:
        caught, seconds, last = run_mutant(name)
        print(f"{name:20s} {'caught' if caught else 'SURVIVED':9s} {seconds:5.0f} s  {MUTANTS[name][3]}: {last}",
              flush=True)
        if not caught:
            survived.append(name)
    print(f"{len(MUTANTS) - len(survived) if not args.only else len(args.only or []) - len(survived)} caught, "
          f"{len(survived)} survived")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
