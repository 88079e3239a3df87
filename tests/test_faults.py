"""Faults a real run meets: Ctrl-C and kills at any moment, replays, interrupted writes."""

import json
import random
import signal
import subprocess
import sys
import time

import pytest

from galton.io import atomic_output, load_ensemble, locked_folder
from galton.replay import compare_ensembles

#: Summary entries that time the run: they differ from run to run by nature.
TIMINGS = ("wall_time_s", "ball_steps_per_s")


def _default_sigint():
    # A test runner started in the background inherits SIGINT ignored, and Python keeps an
    # inherited "ignore": give the command the disposition a terminal would.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args):
    """The installed command's entry point (`python -m galton`), started in a subprocess."""
    return subprocess.Popen([sys.executable, "-m", "galton", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)


def test_sigint_and_sigkill_at_random_moments_then_resume_give_the_uninterrupted_result(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 10\nwidth = "8 cm"\n')
    run = ["run", str(config), "--drops", "16", "--batch-size", "2", "--no-progress"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    started = time.perf_counter()
    reference = start(*run, "--out", str(whole))
    assert reference.wait(timeout=600) == 0, reference.stderr.read()
    duration = time.perf_counter() - started
    moments = random.Random(8)  # reproducible "random" moments over the whole command
    for attempt in range(6):  # start-up, store creation, simulation, analysis, figures, summary
        process = start(*run, "--out", str(cut), "--resume")
        time.sleep(moments.uniform(0.2, duration))
        process.send_signal(signal.SIGINT if attempt % 2 == 0 else signal.SIGKILL)
        _, err = process.communicate(timeout=600)
        assert "Traceback" not in err, err
        if process.returncode == 2:
            pytest.fail(f"refused after a kill: {err}")
    final = start(*run, "--out", str(cut), "--resume")
    _, err = final.communicate(timeout=600)
    assert final.returncode == 0, err
    assert compare_ensembles(load_ensemble(whole / "ensemble.zarr"), load_ensemble(cut / "ensemble.zarr")) == {}
    first, again = (json.loads((out / "summary.json").read_text()) for out in (whole, cut))
    assert {k: v for k, v in first.items() if k not in TIMINGS} == {k: v for k, v in again.items() if k not in TIMINGS}
    assert sorted(p.name for p in whole.iterdir()) == sorted(p.name for p in cut.iterdir())  # no leftovers


@pytest.mark.parametrize("delay", [0.5, 1.2])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, delay):
    out = tmp_path / "never"
    process = start("run", "--preset", "njit-90", "--drops", "2", "--out", str(out))
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=600)
    # -2: Python re-raises the signal at exit when a library saw it first; the shell says 130 for both
    assert process.returncode in (130, -2) and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("galton: interrupted"), err


class _CtrlCWhileNamed:
    """A class attribute whose naming is cut short by Ctrl-C, as Zarr's dataclass fields were
    once while it loaded: Python 3.11 hands that on as a RuntimeError caused by it."""

    def __set_name__(self, owner, name):
        raise KeyboardInterrupt


@pytest.mark.parametrize("error", ["ctrl-c", "failure"])
def test_a_ctrl_c_that_python_wraps_in_another_error_is_still_one_line(monkeypatch, capsys, error):
    from galton.cli import main, runs

    def library_loads(args):
        if error == "failure":
            raise RuntimeError("a real failure") from ValueError("its cause")
        type("Library", (), {"field": _CtrlCWhileNamed()})

    monkeypatch.setattr(runs, "cmd_run", library_loads)
    if error == "failure":  # a failure that is not an interrupt keeps its traceback
        with pytest.raises(RuntimeError, match="a real failure"):
            main(["run", "--preset", "njit-90"])
        return
    assert main(["run", "--preset", "njit-90"]) == 130
    assert capsys.readouterr().err == "galton: interrupted\n"


def test_ctrl_c_during_the_last_batch_stops_the_command_with_the_run_whole(tmp_path):
    # Asked to stop while the only batch runs, the command stops (it used to swallow the
    # interrupt and go on to the analysis, exit 0) with every drop saved, to analyse later.
    out = tmp_path / "run"
    process = start("run", "--preset", "njit-70", "--drops", "600", "--batch-size", "600", "--out", str(out))
    lines = []
    while not (lines and lines[-1].startswith("DEM: 600 drops")):
        lines.append(process.stderr.readline())
        assert lines[-1], "".join(lines)
    time.sleep(1.0)  # the store made, the kernel (3 s here) running
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=600)
    assert process.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("galton: interrupted: all 600 drops saved"), err
    assert not (out / "summary.json").exists()
    assert int(load_ensemble(out / "ensemble.zarr").completed.sum()) == 600
    done = subprocess.run([sys.executable, "-m", "galton", "analyze", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0 and (out / "summary.json").exists(), done.stderr


def test_replay_is_bit_identical_and_says_what_differs(tmp_path):
    import zarr

    from galton.cli import main

    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 8\nwidth = "8 cm"\n')
    run = tmp_path / "run"
    assert main(["run", str(config), "--drops", "5", "--batch-size", "3", "--out", str(run), "--no-progress"]) == 0
    zarr.open_group(str(run / "ensemble.zarr"), mode="r+").attrs["software_versions"] = json.dumps({"numba": "0.1"})
    done = subprocess.run([sys.executable, "-m", "galton", "run", "--replay", str(run), "--out", str(tmp_path / "again"),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and "bit-identical" in done.stdout, done.stderr
    assert "numba 0.1 then" in done.stderr and "python not recorded then" in done.stderr
    first, second = (load_ensemble(folder / "ensemble.zarr") for folder in (run, tmp_path / "again"))
    assert compare_ensembles(first, second) == {}
    # through the command: a stored history altered afterwards replays as NOT identical, exit 1
    store = zarr.open_group(str(run / "ensemble.zarr"), mode="r+")
    store["vy"][4, 3] = -store["vy"][4, 3]
    done = subprocess.run([sys.executable, "-m", "galton", "run", "--replay", str(run), "--no-progress"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 1 and "NOT identical" in done.stdout and "vy in 1 drops" in done.stdout, done.stderr
    store["vy"][4, 3] = -store["vy"][4, 3]
    changed = second.load()
    changed["exit_x"][2] += 1e-15
    changed["vy"][4, 3] = -changed["vy"][4, 3]
    differences = compare_ensembles(first, changed)
    assert differences.keys() == {"exit_x", "vy"} and differences["exit_x"]["drops"] == 1
    assert differences["vy"] == {"drops": 1, "largest": pytest.approx(2 * abs(float(first.vy[4, 3])))}


def test_an_interrupted_write_leaves_the_old_file_and_no_leftover(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(target) as temporary:
            temporary.write_text("half")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    left = tmp_path / ".msd.partial-99.png"  # what a SIGKILL mid-write leaves
    left.write_text("half")
    with locked_folder(tmp_path, key="RUN_DIR"):
        assert not left.exists()


def test_ctrl_c_that_lands_in_a_callback_reaches_the_command():
    # A SIGINT while importlib cleans a module lock is raised inside a weakref callback,
    # where Python can only print it and go on: the hook hands it to the main thread.
    import types

    from galton.__main__ import _deliver_keyboard_interrupts

    # Python's own Ctrl-C handler, as a command started from a terminal has it (a test
    # runner started in the background inherits SIGINT ignored).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _deliver_keyboard_interrupts(types.SimpleNamespace(exc_value=KeyboardInterrupt(), exc_type=KeyboardInterrupt,
                                                               exc_traceback=None, err_msg=None, object=None))
            for _ in range(1000):
                time.sleep(0.001)
    finally:
        signal.signal(signal.SIGINT, previous)


def test_interrupt_while_a_writer_thread_still_fills_the_folder_is_reported_as_the_interrupt(tmp_path):
    # Ctrl-C in the middle of Zarr's store creation: its own IO thread may still add files
    # while the partial folder is removed; the user must see the interrupt, not a cleanup
    # error, and the next command under the folder's lock removes what is left.
    import threading

    from galton.io import remove_partial_outputs

    stop = threading.Event()
    with pytest.raises(KeyboardInterrupt):
        with atomic_output(tmp_path / "ensemble.zarr") as temporary:
            temporary.mkdir()

            def keep_writing():
                for i in range(100000):
                    if stop.is_set():
                        return
                    try:
                        (temporary / f"chunk{i}").write_bytes(b"x")
                    except OSError:  # the folder was removed under it
                        temporary.mkdir(exist_ok=True)

            writer = threading.Thread(target=keep_writing)
            writer.start()
            time.sleep(0.05)
            raise KeyboardInterrupt
    stop.set()
    writer.join()
    remove_partial_outputs(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_kill_in_the_middle_of_the_simulation_loses_no_finished_drop(tmp_path):
    import numpy as np
    import zarr

    config = tmp_path / "small.toml"
    config.write_text('[board]\nrows = 30\nwidth = "10 cm"\n')
    drops = 48
    run = ["run", str(config), "--drops", str(drops), "--batch-size", "1", "--no-progress"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    reference = start(*run, "--out", str(whole))
    assert reference.wait(timeout=600) == 0, reference.stderr.read()
    process = start(*run, "--out", str(cut))
    store, seen = cut / "ensemble.zarr", 0
    deadline = time.monotonic() + 300
    while process.poll() is None and time.monotonic() < deadline:
        if store.exists():
            try:
                seen = int(np.sum(zarr.open_group(str(store), mode="r")["completed"][:]))
            except Exception:  # the store is being made: look again
                seen = 0
            if 0 < seen < drops:
                break
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=600)
    assert 0 < seen < drops, f"the kill did not land mid-simulation ({seen} of {drops} drops stored)"
    kept = int(np.sum(zarr.open_group(str(store), mode="r")["completed"][:]))
    assert seen <= kept < drops  # what was stored stays stored; the run was cut short
    final = start(*run, "--out", str(cut), "--resume")
    _, err = final.communicate(timeout=600)
    assert final.returncode == 0, err
    assert compare_ensembles(load_ensemble(whole / "ensemble.zarr"), load_ensemble(cut / "ensemble.zarr")) == {}


def test_after_a_ctrl_c_the_finalizers_of_objects_it_cut_short_print_nothing():
    # An asyncio loop that a Ctrl-C cuts inside its __init__ fails as it is freed; such an
    # object's complaint after the interrupt is not printed, one before it still is.
    probe = ("import os, signal, sys, time, galton.cli, galton.__main__ as entry\n"
             "class HalfMade:\n"
             "    def __del__(self):\n"
             "        raise AttributeError('half made')\n"
             "def command(argv):\n"
             "    HalfMade()\n"
             "    try:\n"
             "        os.kill(os.getpid(), signal.SIGINT)\n"
             "        time.sleep(5)\n"
             "    except KeyboardInterrupt:\n"
             "        HalfMade()\n"
             "        return entry.INTERRUPTED\n"
             "galton.cli.main = command\n"
             "sys.exit(entry.main([]))\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                          preexec_fn=_default_sigint)
    assert done.returncode == 130
    assert done.stderr.count("half made") == 1, done.stderr


def test_ctrl_c_stops_the_reference_study_and_its_second_process_and_it_resumes(tmp_path):
    out = tmp_path / "reference"
    study = ["study", "reference", "--out", str(out), "--drops", "12", "--set", "board.rows=6", "--set",
             'board.width="6 cm"', "--map-drops", "200"]
    process = start(*study)
    record = out / "parts.json"
    deadline = time.monotonic() + 300
    while process.poll() is None and time.monotonic() < deadline:  # until a part is handed over
        if record.exists() and "map-sweep" in record.read_text():
            break
        time.sleep(0.02)
    time.sleep(0.3)
    process.send_signal(signal.SIGINT)
    # it ends, and with it the second process: one that outlived it would hold these pipes
    _, err = process.communicate(timeout=300)
    assert "Traceback" not in err, err
    assert process.returncode == 130 and err.rstrip().endswith("the finished parts are reused"), err
    again = start(*study)
    said, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    assert ": reused" in said and "15 parts" in said
    assert all(entry["finished"] for entry in json.loads(record.read_text()).values())


def test_a_new_folder_filling_as_its_command_is_interrupted_is_left_to_the_next_command(tmp_path, monkeypatch):
    # After a Ctrl-C, Zarr's writer thread may still add a partial store's files while the
    # command removes the empty folder it made (a CI run met it): the user sees the interrupt,
    # not "Directory not empty", and the next command that locks the folder clears them.
    from pathlib import Path

    out = tmp_path / "new"
    rmdir = Path.rmdir

    def filled_meanwhile(path):
        (path / ".ensemble.zarr.partial-late").mkdir()
        rmdir(path)

    monkeypatch.setattr(Path, "rmdir", filled_meanwhile)
    with pytest.raises(KeyboardInterrupt):
        with locked_folder(out, "dem"):
            raise KeyboardInterrupt
    monkeypatch.setattr(Path, "rmdir", rmdir)
    with locked_folder(out, "dem") as folder:
        assert not list(folder.glob(".*.partial-*"))
