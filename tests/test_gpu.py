"""The GPU kernels: one thread per drop, calling the CPU kernels' own @njit functions.

Here, without a GPU, they run under Numba's CUDA simulator (in a subprocess, since the
simulator is chosen when numba.cuda is first imported) and must give the CPU's results bit
for bit; where numba-cuda and its NVVM compiler are installed, the DEM and map kernels are
also compiled to PTX, which checks that every shared function compiles for the device. On a
machine with a GPU the same comparisons run on the device, to rounding over a short board
and statistically over the full one.
"""

import json
import os
import subprocess
import sys
import types

import numpy as np
import pytest

import galton
from galton.resources import gpu_available

COMPARE = r"""
import json, sys
import numpy as np
import galton
from galton.dem.runner import initial_states, simulate
from galton.map.model import MapParams
from galton.map.runner import run_map

config = galton.load_config("njit-90", {"board.rows": 6, "board.width": "4 cm"})
out = {}
tilted = galton.load_config("njit-70", {"board.rows": 6, "board.width": "4 cm"})
for integrator, board_config in (("hybrid", config), ("fixed", config), ("hybrid-sliding", tilted)):
    start = initial_states(board_config.board, board_config.release, 3, 0, 6)
    runs = [simulate(board_config.board, board_config.dem, start, time_limit=2.0, integrator=integrator, device=device)
            for device in ("gpu", "cpu")]
    out[integrator] = {
        "exit_difference_m": float(np.abs(runs[0]["final_state"][:, 0] - runs[1]["final_state"][:, 0]).max()),
        "history_difference_m": float(np.nanmax(np.abs(runs[0]["history"][..., :3] - runs[1]["history"][..., :3]))),
        "same_counts": all(np.array_equal(runs[0][k], runs[1][k]) for k in ("pin_contacts", "exited", "samples")),
        "exited": int(runs[1]["exited"].sum()), "pin_contacts": int(runs[1]["pin_contacts"].min())}
params = MapParams(config.map.c, 300, 4)
maps = [run_map(config.board, config.release, params, trajectories=True, device=device) for device in ("gpu", "cpu")]
out["map"] = {"exit_difference_m": float(np.abs(maps[0].exit_x - maps[1].exit_x).max()),
              "same_regimes": bool((maps[0].regime == maps[1].regime).all())}
print(json.dumps(out))
"""


#: The pour's GPU launches against the CPU kernel: a head-on collision without gravity, and
#: three balls in the bins (the floor, a divider, one onto another, one released later).
POUR_COMPARE = r"""
import json
import numpy as np
import galton
from galton.dem import pour_kernel as kernel
from galton.dem.pour import Pour

config = galton.load_config("njit-90", {"board.rows": 6, "board.width": "4 cm", "pour.bin_height": "2 cm",
                                         "release.spin": "0 rad/s", "balls.restitution": 0.8})
board = config.board
radius = 0.5 * board.particle_diameter
z = 0.5 * board.plate_gap
out = {}

def run(initial, release_steps, gravity, steps):
    runs = {}
    for device in ("gpu", "cpu"):
        pour = Pour.start(config, initial=initial, release_steps=release_steps, gravity=gravity, device=device)
        while pour.advance(steps) == kernel.BUFFER_FULL:
            pass
        runs[device] = pour
    return runs

# Head on, no gravity: 0.1 mm apart, closing at 0.4 m/s.
initial = np.zeros((2, 9))
initial[:, 1], initial[:, 2] = 0.02, z
initial[0, 0], initial[1, 0] = board.centre_x - radius - 5e-5, board.centre_x + radius + 5e-5
initial[0, 3], initial[1, 3] = 0.2, -0.2
runs = run(initial, np.zeros(2, dtype=np.int64), [0.0, 0.0, 0.0], 400)
v = {d: runs[d].velocities() for d in runs}
out["head_on"] = {"restitution": float((v["gpu"][1, 0] - v["gpu"][0, 0]) / 0.4),
                  "momentum": float(abs(v["gpu"][0, 0] + v["gpu"][1, 0])),
                  "difference": float(np.abs(v["gpu"] - v["cpu"]).max()),
                  "balls": runs["gpu"].arrays["ints"][:, kernel.BALLS].tolist()}
# Three balls dropped into the bins: the floor, a divider, each other; the third released later.
floor = runs["gpu"].inputs["bins"][3]
first = runs["gpu"].inputs["bins"][1]
half = runs["gpu"].inputs["bins"][5]
initial = np.zeros((3, 9))
initial[:, 2] = z
initial[0, :2] = first - 2.5 * radius, floor + radius + 1e-5
initial[1, :2] = first - 2.5 * radius + 2e-4, floor + 3 * radius + 1.1e-4
initial[1, 4], initial[1, 8] = -0.3, 2.0
initial[2, :2] = first + radius + half + 5e-5, floor + 5 * radius
initial[2, 3] = -0.1
runs = run(initial, np.array([0, 0, 150]), None, 500)
gpu, cpu = runs["gpu"], runs["cpu"]
counts = (kernel.RELEASED, kernel.BALLS, kernel.PINS, kernel.EXIT_STEP)
out["bins"] = {"difference": float(np.abs(gpu.positions() - cpu.positions()).max()),
               "velocity_difference": float(np.abs(gpu.velocities() - cpu.velocities()).max()),
               "released": gpu.arrays["ints"][:, kernel.RELEASED].tolist(),
               "same_counts": bool(np.array_equal(gpu.arrays["ints"][:, counts], cpu.arrays["ints"][:, counts])),
               "ball_contacts": gpu.arrays["ints"][:, kernel.BALLS].tolist(),
               "divider": bool(gpu.velocities()[2, 0] > 0.0),
               "moved": float(np.abs(gpu.positions() - initial[:, :3]).max()),
               "frames_equal": bool(np.allclose(gpu.inputs["frames"], cpu.inputs["frames"], atol=1e-9,
                                                equal_nan=True))}
print(json.dumps(out))
"""


def _compare(env, script=COMPARE):
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_gpu_kernels_under_the_cuda_simulator_give_the_cpu_results():
    pytest.importorskip("numba.cuda")
    result = _compare({**os.environ, "NUMBA_ENABLE_CUDASIM": "1"})
    for integrator in ("hybrid", "fixed", "hybrid-sliding"):  # the last on a tilted board, which slides
        entry = result[integrator]
        assert entry["exited"] == 6 and entry["pin_contacts"] >= 4  # drops that met pins and left
        assert entry["same_counts"] and entry["exit_difference_m"] == 0.0 and entry["history_difference_m"] == 0.0
    assert result["map"]["same_regimes"] and result["map"]["exit_difference_m"] == 0.0


def test_pour_gpu_launches_under_the_cuda_simulator_give_the_cpu_pour_to_rounding():
    """One thread per ball, every ball stepped (galton.dem.pour_gpu), against the CPU kernel,
    which flies and steps the same balls: the same contacts and releases, positions to
    rounding (the flights' parabolas and the summation order of the forces differ)."""
    pytest.importorskip("numba.cuda")
    result = _compare({**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}, POUR_COMPARE)
    head_on, bins = result["head_on"], result["bins"]
    assert head_on["restitution"] == pytest.approx(0.8, abs=2e-3) and head_on["momentum"] < 1e-12
    assert head_on["balls"] == [1, 1] and head_on["difference"] < 1e-10
    assert bins["same_counts"] and bins["released"][2] >= 150
    assert min(bins["ball_contacts"]) >= 1 and bins["divider"]
    assert bins["moved"] > 1e-3 and bins["difference"] < 1e-12 and bins["velocity_difference"] < 1e-8
    assert bins["frames_equal"]


@pytest.mark.skipif(not gpu_available() or os.environ.get("NUMBA_ENABLE_CUDASIM") == "1", reason="no CUDA GPU here")
def test_pour_gpu_on_the_device_agrees_with_the_cpu():
    result = _compare(dict(os.environ), POUR_COMPARE)
    assert result["head_on"]["difference"] < 1e-8 and result["bins"]["same_counts"]
    assert result["bins"]["difference"] < 1e-9


@pytest.mark.skipif(not gpu_available() or os.environ.get("NUMBA_ENABLE_CUDASIM") == "1", reason="no CUDA GPU here")
def test_gpu_kernels_on_the_device_agree_with_the_cpu_to_rounding():
    result = _compare(dict(os.environ))
    for integrator in ("hybrid", "fixed", "hybrid-sliding"):
        entry = result[integrator]
        assert entry["exited"] == 6 and entry["exit_difference_m"] < 1e-6  # 6 rows: rounding not yet amplified
    assert result["map"]["exit_difference_m"] < 1e-9


@pytest.mark.skipif(not gpu_available() or os.environ.get("NUMBA_ENABLE_CUDASIM") == "1", reason="no CUDA GPU here")
def test_gpu_ensemble_agrees_with_the_cpu_statistically_on_the_full_board():
    from galton.dem.runner import initial_states, simulate

    config = galton.load_config("njit-90")
    start = initial_states(config.board, config.release, 0, 0, 400)
    runs = {device: simulate(config.board, config.dem, start, histories=False, device=device)
            for device in ("gpu", "cpu")}
    for name in ("steps", "pin_contacts"):
        gpu, cpu = runs["gpu"][name].astype(float), runs["cpu"][name].astype(float)
        error = np.hypot(gpu.std(ddof=1), cpu.std(ddof=1)) / np.sqrt(len(start))
        assert abs(gpu.mean() - cpu.mean()) < 3 * error, name
    spread = [np.std(runs[d]["final_state"][:, 0] - start[:, 0], ddof=1) for d in ("gpu", "cpu")]
    assert abs(spread[0] - spread[1]) < 3 * np.hypot(*spread) / np.sqrt(2 * (len(start) - 1))


def _ptx_compiler():
    """numba-cuda's compile_ptx, with a stand-in device of compute capability 8.0 so that
    nested device functions compile without a GPU; None where NVVM is missing."""
    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1":
        return None
    try:
        from numba import cuda, float64
        import numba.cuda.dispatcher as dispatcher

        cuda.compile_ptx(lambda x: x + 1.0, (float64,), device=True, cc=(8, 0))
    except Exception:  # no numba-cuda, no NVVM: nothing to compile with
        return None
    return cuda, dispatcher


def test_gpu_kernels_compile_to_ptx(monkeypatch):
    compiler = _ptx_compiler()
    if compiler is None:
        pytest.skip("numba-cuda with NVVM is not installed (pip install galton[gpu])")
    cuda, dispatcher = compiler
    from numba import boolean, float32, float64, int8, int64

    monkeypatch.setattr(dispatcher, "get_current_device", lambda: types.SimpleNamespace(compute_capability=(8, 0)))
    from galton.dem import gpu
    from galton.map import gpu as map_gpu

    dem = (float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], float64, int64, int64, float64, boolean,
           boolean, float32[:, :, ::1], float64[:, ::1], int64[::1], int64[::1], int64[::1], int64[::1], boolean[::1])
    ptx, _ = cuda.compile_ptx(gpu._simulate_drops_gpu.py_func, dem, cc=(8, 0))
    assert ".entry" in ptx
    map_signature = (int64, int64, float64, int64, float64, float64, float64, float64, float64[::1], float64[::1],
                     int8[::1], float64[:, ::1])
    ptx, _ = cuda.compile_ptx(map_gpu._run_map_gpu.py_func, map_signature, cc=(8, 0))
    assert ".entry" in ptx
    from galton.dem import pour_gpu

    f2, i2, f1, i1, f8, i8 = float64[:, ::1], int64[:, ::1], float64[::1], int64[::1], float64, int64
    pour = {"_drift_and_link": (f2, f2, i2, i2, i1, f1, f1, f8, i8),
            "_forces": (f2, f2, f2, f2, i1, i2, i2, f1, f1, f1, f1, f2, f1, f8, f8, i8),
            "_kick_and_account": (f2, f2, i2, f1, f2, i1, f1, f1, f1, i8),
            "_release": (f2, f2, f2, f2, i1, i2, i2, i1, i1, f1, f1, f1, f1, f2, f1, f8, f8, i8),
            "_write_frame": (f2, i2, float32[:, :, ::1], i8)}
    for name, signature in pour.items():
        ptx, _ = cuda.compile_ptx(getattr(pour_gpu, name).py_func, signature, cc=(8, 0))
        assert ".entry" in ptx, name


def test_gpu_run_where_there_is_none_is_refused_before_anything_is_made(tmp_path, capsys):
    if gpu_available():
        pytest.skip("this machine has a GPU")
    from galton.cli import main

    assert main(["run", "--device", "gpu", "--drops", "4", "--out", str(tmp_path / "run")]) == 2
    assert main(["map", "--device", "gpu", "--drops", "4", "--out", str(tmp_path / "map")]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 2 and all("gpu" in line for line in error)
    assert not (tmp_path / "run").exists() and not (tmp_path / "map").exists()
    with pytest.raises(galton.errors.ConfigError, match="dem.device"):
        galton.load_config("njit-90", {"dem.device": "tpu"})
