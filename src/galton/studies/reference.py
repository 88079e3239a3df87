"""The whole reference study (SPEC §5) as one resumable plan of galton commands.

Each part is one command writing one folder; a part is reused when its folder holds its
finished product and the part's signature (its command, its config and the signatures of
the parts it reads) is the one recorded; otherwise it is redone from scratch.
"""

import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from ..config import load_config
from ..io import settings_to_toml, write_text_atomic

#: The two DEM boards of the reference study.
PRESETS = ("njit-90", "njit-70")
#: Every DEM run of the study: the boards with measured materials and with the reference
#: study's own contact parameters (its Table 4.9 has both beside the experiment).
DEM_PRESETS = PRESETS + tuple(f"{p}-reference" for p in PRESETS)


@dataclass(frozen=True)
class Part:
    """One command of the study: its folder (under the study folder), the file that shows it
    finished, the parts it reads, a function (study folder -> argv) that builds it, and
    whether it runs DEM ensembles (``heavy``: the kernel's threads take every core)."""

    name: str
    product: str
    depends: tuple
    argv: object  # callable: Path -> list of str
    title: str
    heavy: bool = False


def reference_parts(drops, map_drops, seed, experiment=None):
    """The parts, in the order they run; ``experiment``, a measured-values file, joins the
    comparison table."""
    parts = []
    for preset in DEM_PRESETS:
        config = lambda d, p=preset: str(d / "configs" / f"{p}.toml")  # noqa: E731
        parts.append(Part(f"dem-{preset}", "summary.json", (), lambda d, p=preset, c=config: [
            "run", c(d), "--drops", str(drops), "--seed", str(seed), "--out", str(d / f"dem-{p}"), "--resume"],
            f"DEM, {preset}, {drops} drops", heavy=True))
    base = lambda d: str(d / "configs" / "njit-90.toml")  # noqa: E731
    parts.append(Part("map-sweep", "sweep.png", (), lambda d: [
        "map", base(d), "--sweep", "0.015in:0.9in:0.015in", "--drops", str(min(map_drops, 2000)),
        "--seed", str(seed), "--out", str(d / "map-sweep")], "map c sweep, njit-90 board"))
    parts.append(Part("height-map", "height.json", (), lambda d: [
        "study", "height", base(d), "--model", "map", "--heights", "1:6", "--drops", str(map_drops),
        "--seed", str(seed), "--out", str(d / "height-map"), "--no-progress"], "height study, map, 1h-6h"))
    parts.append(Part("height-dem", "height.json", (), lambda d: [
        "study", "height", base(d), "--model", "dem", "--heights", "1,2", "--drops", str(drops),
        "--seed", str(seed), "--out", str(d / "height-dem"), "--no-progress"], "height study, DEM, 1h and 2h",
        heavy=True))
    for preset in PRESETS:
        parts.append(Part(f"convergence-{preset}", "convergence.json", (f"dem-{preset}",), lambda d, p=preset: [
            "study", "convergence", str(d / f"dem-{p}"), "--seed", str(seed), "--out", str(d / f"convergence-{p}")],
            f"convergence and ergodicity, {preset}"))
        parts.append(Part(f"calibrate-map-{preset}", "map_calibration.json", (f"dem-{preset}",),
                          lambda d, p=preset: ["calibrate", "map", "--target", str(d / f"dem-{p}"), "--drops",
                                               str(min(map_drops, 2000)), "--seed", str(seed),
                                               "--out", str(d / f"calibrate-map-{p}")],
                          f"map c calibrated to the DEM's radial slope, {preset}"))
        parts.append(Part(f"map-{preset}", "summary.json", (f"dem-{preset}", f"calibrate-map-{preset}"),
                          lambda d, p=preset: _calibrated_map(d, p, map_drops, seed),
                          f"map at the calibrated c, {preset} board"))
    runs = [f"{kind}-{p}" for p in PRESETS for kind in ("dem", "map")] + [f"dem-{p}-reference" for p in PRESETS]
    measured = ["--experiment", str(experiment)] if experiment else []
    parts.append(Part("comparison", "comparison.json", tuple(runs), lambda d: [
        "compare", *(str(d / r) for r in runs), *measured, "--out", str(d / "comparison")], "comparison table"))
    every = tuple(p.name for p in parts)
    parts.append(Part("report", "report.html", every, lambda d: [
        "report", *(str(d / name) for name in every), "--out", str(d / "report" / "report.html"),
        "--title", "galton: the reference study"], "HTML report"))
    return parts


def _calibrated_map(folder, preset, map_drops, seed):
    """A map run at the c calibrated to the DEM run, with the DEM's residence time (so that
    its D is per second and comparable)."""
    calibration = json.loads((folder / f"calibrate-map-{preset}" / "map_calibration.json").read_text())
    dem = json.loads((folder / f"dem-{preset}" / "summary.json").read_text())
    return ["map", str(folder / "configs" / f"{preset}.toml"), "--c", f"{calibration['c_m']!r} m",
            "--drops", str(map_drops), "--seed", str(seed), "--residence-time",
            f"{dem['residence_time_mean_s']!r} s", "--out", str(folder / f"map-{preset}")]


def write_configs(folder, overrides=None):
    """The two presets (with any overrides) as config files in ``folder/configs``; each
    part runs from these files, so their text is part of its signature."""
    (folder / "configs").mkdir(parents=True, exist_ok=True)
    for preset in DEM_PRESETS:
        text = settings_to_toml(load_config(preset, overrides).settings)
        path = folder / "configs" / f"{preset}.toml"
        if not path.exists() or path.read_text() != text:
            write_text_atomic(path, text)


def run_reference(folder, command, drops=1500, map_drops=10000, seed=0, overrides=None, say=print, experiment=None,
                  beside=True):
    """Run (or finish) the reference study in ``folder``.

    The DEM parts run one after another in this process; the others, single-threaded
    analyses and map runs, run meanwhile in a second process, each as soon as the parts it
    reads are done, on the core the kernel's threads leave to this process's own Python
    work (its tables and figures).

    Parameters
    ----------
    folder : Path
    command : callable
        Runs one galton command line (a list of str) and returns its exit status; a
        module-level function (it is handed to the second process).
    drops, map_drops, seed : int
        DEM drops per ensemble, map drops per ensemble, and the seed of every part.
    overrides : dict, optional
        Config overrides for both presets (e.g. a smaller board for a quick look).
    say : callable
        Where the progress lines go.
    experiment : Path, optional
        A measured-values file for the comparison table (e.g. docs/measured-oshman-2002.toml).
    beside : bool
        Run the light parts in a second process (False: every part here, in order).

    Returns
    -------
    dict
        Per part: ``reused`` (bool) and ``seconds``; the exit status of a failed part stops
        the study (``failed``: its name and status).
    """
    folder = Path(folder)
    write_configs(folder, overrides)
    record_path = folder / "parts.json"
    record = json.loads(record_path.read_text()) if record_path.exists() else {}
    signatures, outcome = {}, {}
    parts = reference_parts(drops, map_drops, seed, experiment)
    number = {part.name: f"[{n}/{len(parts)}] {part.title}" for n, part in enumerate(parts, start=1)}
    waiting = list(parts)
    elsewhere = []  # (future, part) handed to the second process, in order
    failed = None

    def ready(part):
        return all(outcome.get(d, {}).get("done") for d in part.depends)

    def begin(part):
        """The part's command line, or None where it is reused as it stands."""
        argv = part.argv(folder)
        signature = json.dumps({"argv": argv, "configs": _config_texts(folder, argv),
                                "inputs": [signatures[d] for d in part.depends]})
        signatures[part.name] = signature
        out = folder / part.name
        known = record.get(part.name, {})
        if known.get("signature") == signature and known.get("finished") and (out / part.product).exists():
            outcome[part.name] = {"done": True, "reused": True, "seconds": 0.0}
            say(f"{number[part.name]}: reused")
            return None
        if out.exists() and known.get("signature") != signature:  # made by another command: redone whole
            shutil.rmtree(out)
        # (the same command cut short runs again into its folder: a DEM run resumes, a
        # height study keeps its finished heights)
        record[part.name] = {"signature": signature, "finished": False}
        write_text_atomic(record_path, json.dumps(record, indent=1))
        say(f"{number[part.name]} ...")
        return argv

    def end(part, status, seconds):
        nonlocal failed
        if status != 0:
            say(f"{number[part.name]}: failed (exit status {status})")
            failed = failed or {"part": part.name, "status": status}
            return
        record[part.name]["finished"] = True
        write_text_atomic(record_path, json.dumps(record, indent=1))
        outcome[part.name] = {"done": True, "reused": False, "seconds": seconds}
        say(f"{number[part.name]}: done in {seconds:.1f} s")

    def collect(block):
        """Take in the second process's finished parts, in the order handed over (waiting
        for the first, with ``block``)."""
        while elsewhere and (block or elsewhere[0][0].done()):
            future, part = elsewhere.pop(0)
            status, printed, seconds = future.result()
            if printed:
                say(printed.rstrip("\n"))
            end(part, status, seconds)
            block = False

    pool = _second_process() if beside else None
    try:
        while waiting and failed is None:
            collect(block=False)
            if pool is not None:  # hand over the light parts whose inputs are done: every one while DEM
                # parts remain (this process is then busy for long), else one at a time (it helps)
                light = [p for p in waiting if not p.heavy and ready(p)]
                if not any(p.heavy for p in waiting):
                    light = light[:1] if not elsewhere else []
                for part in light:
                    waiting.remove(part)
                    argv = begin(part)
                    if argv is not None:
                        elsewhere.append((pool.submit(_run_printing_after, command, argv), part))
            here = next((p for p in waiting if ready(p) and (p.heavy or pool is None)), None)
            here = here or next((p for p in waiting if ready(p)), None)  # none heavy is ready: help
            if here is None:
                if not elsewhere:
                    break
                collect(block=True)
                continue
            waiting.remove(here)
            argv = begin(here)
            if argv is not None:
                started = time.perf_counter()
                end(here, command(argv), time.perf_counter() - started)
        if failed is not None:
            for future, *_ in elsewhere:
                future.cancel()
            elsewhere[:] = [entry for entry in elsewhere if not entry[0].cancelled()]
        while elsewhere:
            collect(block=True)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return {**outcome, "failed": failed} if failed is not None else outcome


def _second_process():
    """A process for the light parts (spawned: no copy of this one's threads)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_serve_beside, initargs=(os.getpid(),))


def _serve_beside(parent):
    """The second process's start: Ctrl-C is the study's to answer (its part, at most seconds
    long, finishes), and it ends if the study's process is gone (killed)."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="study watch", daemon=True).start()


def _run_printing_after(command, argv):
    """Run one part's command line, keeping what it prints to be said when it ends (the
    DEM part beside it prints as it runs). Returns (exit status, the printed text, seconds)."""
    import contextlib
    import io

    printed = io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        status = command(argv)
    return status, printed.getvalue(), time.perf_counter() - started


def _config_texts(folder, argv):
    """The text of every config file a command line names (so an edit redoes its parts)."""
    return {a: Path(a).read_text() for a in argv or [] if a.endswith(".toml") and Path(a).is_file()}
