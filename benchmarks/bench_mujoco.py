#!/usr/bin/env python
"""Benchmark the MuJoCo closed loop (``smcgen simulate --engine mujoco``): real-time factor.

For n = 2 (the paper's arm, robots/paper_2link.toml) and n = 6 (the generator's default
6-link robot) at 1 kHz control, ideal sensor, one RK4 sub-step per sample (the defaults):
the wall time of :func:`derive.sim.mujoco.simulate_mujoco` over ``--T`` simulated seconds,
median of ``--repeat`` runs, as a real-time factor (simulated seconds per wall second; the
build of the controller library and the export of the plant are done once before timing and
do not count).  Beside it, what one sample costs in its parts, timed in isolation: MuJoCo's
``mj_step`` (RK4) and ``mj_forward`` (the exact acceleration at the sample), and the
generated ``smcN_step`` called through ctypes; the rest of the sample is the Python loop.
Targets (issue 19): >= 20x real time at n = 2, >= 5x at n = 6.  A missed target is
reported, not an error.  The machine's load average is printed: on a shared 2-CPU machine
every figure scales with it.

Usage::

    python benchmarks/bench_mujoco.py [--T 5] [--repeat 3] [--json PATH]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TARGETS = {2: 20.0, 6: 5.0}


def _robot(n: int):
    from derive.codegen.config import default_robot
    from derive.model.robotfile import load_robot

    return load_robot(REPO / "robots" / "paper_2link.toml") if n == 2 else default_robot(n)


def _per_call(fn, reps: int = 20000) -> float:
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t) / reps * 1e6


def bench(n: int, T: float, repeat: int) -> dict:
    import mujoco

    from derive.sim.mujoco import _engine_library, plant_model, simulate_mujoco

    robot = _robot(n)
    plant = plant_model(robot)
    simulate_mujoco(robot, T=0.05, plant=plant)  # builds and loads the library once
    walls = []
    for _ in range(repeat):
        res = simulate_mujoco(robot, T=T, plant=plant)
        walls.append(res.meta["wall_seconds"])
    wall = statistics.median(walls)
    model = plant.model
    data = mujoco.MjData(model)
    lib = _engine_library(n)
    ctl = lib.controller(lib.params(model=robot.nominal))
    inp, tau = lib.types.input(), lib.types.array()
    for k in range(n):
        inp.q[k], inp.q_ref[k] = 0.1 * k, 0.2
    # the call as the engine makes it: a bare function pointer with prebuilt arguments
    step = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(lib.fn("step"), ctypes.c_void_p).value)
    cr, ir, dtc = ctypes.byref(ctl.ctrl), ctypes.byref(inp), ctypes.c_double(1e-3)
    parts = {
        "mj_step_us": _per_call(lambda: mujoco.mj_step(model, data)),
        "mj_forward_us": _per_call(lambda: mujoco.mj_forward(model, data)),
        "smc_step_ctypes_us": _per_call(lambda: step(cr, ir, dtc, tau)),
    }
    per_sample = wall / (round(T / 1e-3) + 1) * 1e6
    parts["python_loop_us"] = per_sample - sum(parts.values())
    return {
        "n": n,
        "T": T,
        "dt": 1e-3,
        "substeps": res.meta["substeps"],
        "walls_s": walls,
        "realtime_factor": T / wall,
        "per_sample_us": per_sample,
        "parts": parts,
        "target": TARGETS[n],
        "met": T / wall >= TARGETS[n],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per n (median)")
    ap.add_argument("--json", help="also write the results as JSON")
    args = ap.parse_args(argv)
    import mujoco

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(
        f"MuJoCo closed loop (mujoco {mujoco.__version__}, 1 kHz control, ideal sensor, RK4 1 sub-step); "
        f"load average {load[0]:.2f} on {os.cpu_count()} CPUs"
    )
    print(
        f"{'n':>3}  {'real-time x':>11}  {'target':>6}  {'us/sample':>9}  {'mj_step':>8}  {'mj_forward':>10}  "
        f"{'smc_step':>8}  {'python':>7}"
    )
    out = []
    for n in (2, 6):
        r = bench(n, args.T, args.repeat)
        p = r["parts"]
        print(
            f"{n:>3}  {r['realtime_factor']:>11.1f}  {r['target']:>5.0f}x  {r['per_sample_us']:>9.1f}  "
            f"{p['mj_step_us']:>8.1f}  {p['mj_forward_us']:>10.1f}  {p['smc_step_ctypes_us']:>8.1f}  "
            f"{p['python_loop_us']:>7.1f}  {'met' if r['met'] else 'MISSED'}"
        )
        out.append(r)
    if args.json:
        Path(args.json).write_text(json.dumps({"load_average": load, "runs": out}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
