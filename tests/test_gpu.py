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
start = initial_states(config.board, config.release, 3, 0, 6)
out = {}
for integrator in ("hybrid", "fixed"):
    runs = [simulate(config.board, config.dem, start, time_limit=2.0, integrator=integrator, device=device)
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


def _compare(env):
    done = subprocess.run([sys.executable, "-c", COMPARE], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_gpu_kernels_under_the_cuda_simulator_give_the_cpu_results():
    pytest.importorskip("numba.cuda")
    result = _compare({**os.environ, "NUMBA_ENABLE_CUDASIM": "1"})
    for integrator in ("hybrid", "fixed"):
        entry = result[integrator]
        assert entry["exited"] == 6 and entry["pin_contacts"] >= 4  # drops that met pins and left
        assert entry["same_counts"] and entry["exit_difference_m"] == 0.0 and entry["history_difference_m"] == 0.0
    assert result["map"]["same_regimes"] and result["map"]["exit_difference_m"] == 0.0


@pytest.mark.skipif(not gpu_available() or os.environ.get("NUMBA_ENABLE_CUDASIM") == "1", reason="no CUDA GPU here")
def test_gpu_kernels_on_the_device_agree_with_the_cpu_to_rounding():
    result = _compare(dict(os.environ))
    for integrator in ("hybrid", "fixed"):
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
           float32[:, :, ::1], float64[:, ::1], int64[::1], int64[::1], int64[::1], int64[::1], boolean[::1])
    ptx, _ = cuda.compile_ptx(gpu._simulate_drops_gpu.py_func, dem, cc=(8, 0))
    assert ".entry" in ptx
    map_signature = (int64, int64, float64, int64, float64, float64, float64, float64, float64[::1], float64[::1],
                     int8[::1], float64[:, ::1])
    ptx, _ = cuda.compile_ptx(map_gpu._run_map_gpu.py_func, map_signature, cc=(8, 0))
    assert ".entry" in ptx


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
