#!/usr/bin/env python
"""Geared arms out of the box (issue 24): tracking with Coulomb friction, the designed W.

For each arm URDF of ``robots/`` (default: ``geared_3link.urdf``, the 3-link vertical arm of the
issue, and ``geared_2link_scara.urdf``, a 2-link vertical arm with heavier gearboxes) it does
what a new user does: ``import-urdf`` (which designs the file with its defaults: 0.5 s settling,
m and I ±20 %, a disturbance bound of 10 % of each joint's gravity torque, z_max from the
effort limits), then runs the built-in C engine (``simulate_c``, dt = 1 ms, T = 10 s) and
reports the steady-state max |e| (t >= 5 s) per joint for

* ``exact``: nominal = actual, no disturbance: dsmc and computed torque (target <= 5e-3 rad);
* ``mass±20``: the plant's masses (and inertias) x 1.2 and x 0.8 with the file's disturbance,
  dsmc with the designed W (target <= 1e-2 rad, worst of the two plants);
* both with the friction compensation fed forward from the reference velocity (the default)
  and, for comparison, from the measured velocity (``friction_compensation = "measured"``,
  the form before issue 24), with W designed for each;

and the designed W beside the issue's [1618, 4722, 16420] (target: at least 10 x smaller on
the 3-link arm).  The same cases run on MuJoCo (``simulate_mujoco``, the controller's step every
1 ms, zero-order hold) loading the arm's URDF itself, completed with the rotor inertia of its
Drake transmission tags (``derive.model.mjcf.load_plant``; MuJoCo's reader drops them): for
``mass±20`` MuJoCo's bodies' masses and inertias are scaled by 1.2 and 0.8 in the compiled model
(``mj_setConst`` after).  A missed target is reported, and the exit status is 1.

Usage::

    python benchmarks/bench_friction.py [--urdf robots/X.urdf ...] [--json PATH] [--quick] [--no-mujoco]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from derive.cli import main as cli_main  # noqa: E402
from derive.model.robotfile import load_robot  # noqa: E402
from derive.sim.csim import simulate_c  # noqa: E402
from derive.sim.reference import Case  # noqa: E402

URDFS = [REPO / "robots" / "geared_3link.urdf", REPO / "robots" / "geared_2link_scara.urdf"]
ISSUE_W = [1618.0, 4722.0, 16420.0]
T, DT, T_STEADY = 10.0, 1e-3, 5.0
TARGET_EXACT, TARGET_MASS = 5e-3, 1e-2


def _import(urdf: Path, out: Path, friction: str) -> object:
    """import-urdf (designing) into ``out``; with ``measured``, redesign with that compensation."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_main(["import-urdf", str(urdf), "--out", str(out)])
        if rc != 0:
            raise SystemExit(f"import-urdf {urdf} failed")
        if friction == "measured":
            text = out.read_text().replace('law = "dsmc"', 'law = "dsmc"\nfriction_compensation = "measured"')
            src = out.with_suffix(".measured.toml")
            src.write_text(text)
            rc = cli_main(
                ["design", "--robot", str(src), "--settling", "0.5", "--uncertainty", "m=20%,I=20%", "--out", str(out)]
            )
            if rc != 0:
                raise SystemExit(f"design {src} failed")
    return load_robot(out)


def _steady(res, case) -> np.ndarray:
    e, _ = res.errors(case)
    return np.abs(e[res.t >= T_STEADY]).max(axis=0)


def _run(robot, actual, case, law, friction):
    ctl = robot.controller
    return simulate_c(
        robot.nominal,
        actual,
        ctl.alpha,
        ctl.W if law == "dsmc" else None,
        ctl.switching,
        dt=DT,
        T=T,
        case=case,
        law=law,
        tau_max=ctl.tau_max,
        z_max=ctl.z_max,
        freeze=ctl.freeze_on_saturation,
        friction=friction,
    )


def _run_mujoco(robot, urdf: Path, case, law, mass=1.0):
    """The closed loop on MuJoCo's load of ``urdf`` (completed), its masses and inertias x ``mass``."""
    import mujoco

    from derive.sim.mujoco import plant_model, simulate_mujoco

    pl = plant_model(robot, urdf)
    if mass != 1.0:
        m = pl.model
        m.body_mass[:] *= mass
        m.body_inertia[:] *= mass
        mujoco.mj_setConst(m, mujoco.MjData(m))
    r = dataclasses.replace(robot, controller=dataclasses.replace(robot.controller, law=law))
    return simulate_mujoco(r, T=T, dt=DT, case=case, plant=pl)


def bench_arm(urdf: Path, frictions, with_mujoco: bool = True) -> dict:
    out = {"urdf": urdf.name, "modes": {}}
    with tempfile.TemporaryDirectory(prefix="bench-friction-") as tmp:
        for friction in frictions:
            t0 = time.perf_counter()
            robot = _import(urdf, Path(tmp) / f"{urdf.stem}.toml", friction)
            t_design = time.perf_counter() - t0
            case = Case.from_dict(robot.case, robot.n)
            quiet = case.with_disturbance(0.0)
            row = {
                "W": list(robot.controller.W),
                "alpha": list(robot.controller.alpha),
                "z_max": list(robot.controller.z_max or []),
                "D": list(case.D),
                "design_s": t_design,
            }
            for law in ("dsmc", "ct"):
                row[f"exact_{law}"] = _steady(_run(robot, robot.nominal, quiet, law, friction), quiet).tolist()
            worst = np.zeros(robot.n)
            for f in (1.2, 0.8):
                act = dataclasses.replace(
                    robot.nominal, m=[f * m for m in robot.nominal.m], I=[f * i for i in robot.nominal.I]
                )
                worst = np.maximum(worst, _steady(_run(robot, act, case, "dsmc", friction), case))
            row["mass20_dsmc"] = worst.tolist()
            if with_mujoco:
                for law in ("dsmc", "ct"):
                    row[f"mujoco_exact_{law}"] = _steady(_run_mujoco(robot, urdf, quiet, law), quiet).tolist()
                worst = np.zeros(robot.n)
                for f in (1.2, 0.8):
                    worst = np.maximum(worst, _steady(_run_mujoco(robot, urdf, case, "dsmc", f), case))
                row["mujoco_mass20_dsmc"] = worst.tolist()
            out["modes"][friction] = row
            out["name"] = robot.name
    return out


def _fmt(xs) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in xs) + "]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", nargs="*", type=Path, default=URDFS)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--quick", action="store_true", help="the reference-fed compensation only")
    ap.add_argument("--no-mujoco", action="store_true", help="the built-in C engine only")
    args = ap.parse_args(argv)
    frictions = ("reference",) if args.quick else ("reference", "measured")
    results, missed = [], []
    print(
        f"bench_friction: C engine and MuJoCo loading the URDF, dt = {DT:g} s, T = {T:g} s, steady max |e| [rad] "
        f"over t >= {T_STEADY:g} s"
    )
    for urdf in args.urdf:
        r = bench_arm(urdf, frictions, not args.no_mujoco)
        results.append(r)
        for friction, row in r["modes"].items():
            print(
                f"{r['name']} ({r['urdf']}), friction compensation from the {friction} velocity "
                f"(design {row['design_s']:.1f} s):"
            )
            print(
                f"  designed alpha = {_fmt(row['alpha'])}, W = {_fmt(row['W'])}, z_max = {_fmt(row['z_max'])}, "
                f"D = {_fmt(row['D'])} N m"
            )
            print(
                f"  exact plant, no disturbance: dsmc {_fmt(row['exact_dsmc'])}, computed torque "
                f"{_fmt(row['exact_ct'])}   (target <= {TARGET_EXACT:g})"
            )
            print(
                f"  m, I x 1.2 and x 0.8 + disturbance: dsmc {_fmt(row['mass20_dsmc'])}   (target <= {TARGET_MASS:g})"
            )
            if "mujoco_exact_dsmc" in row:
                print(
                    f"  MuJoCo loading {r['urdf']} (+ rotor inertia), exact, no disturbance: dsmc "
                    f"{_fmt(row['mujoco_exact_dsmc'])}, computed torque {_fmt(row['mujoco_exact_ct'])}   "
                    f"(target <= {TARGET_EXACT:g})"
                )
                print(
                    f"  MuJoCo, m, I x 1.2 and x 0.8 + disturbance: dsmc {_fmt(row['mujoco_mass20_dsmc'])}   "
                    f"(target <= {TARGET_MASS:g})"
                )
            if friction != "reference":
                continue
            keys = [("exact_dsmc", TARGET_EXACT), ("exact_ct", TARGET_EXACT), ("mass20_dsmc", TARGET_MASS)]
            keys += [("mujoco_" + k, lim) for k, lim in keys if "mujoco_" + k in row]
            for key, lim in keys:
                if max(row[key]) > lim:
                    missed.append(f"{r['name']} {key} {_fmt(row[key])} > {lim:g}")
            if r["urdf"] == "geared_3link.urdf":
                ratio = [iw / w for iw, w in zip(ISSUE_W, row["W"])]
                print(f"  issue 24's W {_fmt(ISSUE_W)} / designed W = {_fmt(ratio)}   (target >= 10)")
                if min(ratio) < 10:
                    missed.append(f"W ratio {_fmt(ratio)} < 10")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    for m in missed:
        print(f"bench_friction: target missed: {m}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
