"""``smcgen`` command line: parse, call, print, exit codes.

Exit status 0 on success, 2 on bad input (one line on stderr, never a traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import sys
import warnings
from typing import Sequence

from .model.validate import RobotError

__all__ = ["main"]


class UsageError(Exception):
    """Bad command-line input; reported as one line and exit status 2."""


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows every option's default: ``(default: X)`` is appended unless the text
    already says what the default is (options whose default depends on the robot file)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            return f"{text} (default: {'on' if action.default else 'off'})"
        if action.required:
            return f"{text} (required)"
        if action.default is None:
            return f"{text} (default: none)"
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # one line, exit 2
        raise UsageError(message)


def _positive_int(text: str, lo: int = 1, hi: int | None = None, what: str = "n") -> int:
    try:
        v = int(text)
    except ValueError:
        raise UsageError(f"{what} must be an integer, got {text!r}") from None
    if v < lo or (hi is not None and v > hi):
        rng = f"{lo} ... {hi}" if hi is not None else f">= {lo}"
        raise UsageError(f"{what} must be in {rng}, got {v}")
    return v


def _check_out(out: str, kind: str) -> None:
    """Fail now, before any work, when ``--out`` cannot be written.

    ``kind`` is ``"file"`` or ``"folder"``: what the command writes at ``out``.  The nearest
    existing ancestor must be a folder in which a file can be created (tried for real, so a
    read-only file system or a root-owned place is caught too); nothing is left behind.
    Every message names ``out`` as the user gave it.
    """
    import errno
    import tempfile

    from .model.safeio import shown_path

    shown = shown_path(out)
    path = os.path.abspath(out)
    if os.path.isdir(path) and kind == "file":
        raise UsageError(f"--out {shown}: is a folder; give the path of the {kind} to write")
    if os.path.exists(path) and not os.path.isdir(path) and kind == "folder":
        raise UsageError(
            f"--out {shown}: exists and is a file; give a folder path (it is created or replaced as a whole)"
        )
    parent = os.path.dirname(path)
    while not os.path.exists(parent):
        up = os.path.dirname(parent)
        if up == parent:
            break
        parent = up
    if not os.path.isdir(parent):
        raise UsageError(f"--out {shown}: {shown_path(parent)} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".smcgen-probe-", dir=parent)
    except OSError as exc:
        why = exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))
        raise UsageError(f"--out {shown}: cannot write into {shown_path(parent)}: {why}") from None
    os.close(fd)
    os.unlink(probe)


# ---------------------------------------------------------------------------------------
# smcgen derive
# ---------------------------------------------------------------------------------------
DERIVE_MAX_N = 40


def _cmd_derive(args: argparse.Namespace) -> int:
    import sympy as sp

    from .model.dynamics import derive_dynamics

    n = _positive_int(args.n, 1, DERIVE_MAX_N)
    model = derive_dynamics(n)
    if args.format == "json":
        out = {
            "n": n,
            "q": [str(s) for s in model.q],
            "qd": [str(s) for s in model.qd],
            "params": [str(s) for s in model.params],
            "H": [[str(model.H[i, j]) for j in range(n)] for i in range(n)],
            "M": [[str(model.M[i, j]) for j in range(n)] for i in range(n)],
            "G": [str(model.G[i, 0]) for i in range(n)],
        }
        print(json.dumps(out, indent=1))
    elif args.format == "latex":
        print(f"% planar {n}-link chain: H(q) qdd + M(q, qd) qd + G(q) = tau")
        print("H = " + sp.latex(model.H))
        print("M = " + sp.latex(model.M))
        print("G = " + sp.latex(model.G))
    else:
        print(f"# planar {n}-link chain: H(q) qdd + M(q, qd) qd + G(q) = tau")
        print(f"# parameters: {' '.join(str(s) for s in model.params)}")
        for name, mat in (("H", model.H), ("M", model.M)):
            for i in range(n):
                for j in range(n):
                    if name == "H" and j < i:
                        continue
                    print(f"{name}[{i + 1},{j + 1}] = {mat[i, j]}")
        for i in range(n):
            print(f"G[{i + 1}] = {model.G[i, 0]}")
    return 0


# ---------------------------------------------------------------------------------------
# smcgen links (the make wrappers' n when only ROBOT= is given)
# ---------------------------------------------------------------------------------------
def _cmd_links(args: argparse.Namespace) -> int:
    from .model.robotfile import load_robot

    print(load_robot(args.file).n)
    return 0


# ---------------------------------------------------------------------------------------
# smcgen generate
# ---------------------------------------------------------------------------------------
def _load_robot_arg(path: str | None, n: int | None):
    from .model.robotfile import load_robot

    if path is None:
        return None
    spec = load_robot(path)
    if n is not None and spec.n != n:
        raise UsageError(f"{spec.source} describes n = {spec.n} links but --n {n} was given")
    return spec


def _warn_if_not_float_usable(robot) -> None:
    """Emitted libraries build with SMC_REAL_FLOAT too: say so when the robot fails the float rule."""
    from .model.validate import check_usable

    for which in ("nominal", "actual"):
        try:
            check_usable(getattr(robot, which), "float", f"[{which}] ")
        except RobotError as exc:
            warnings.warn(f"for SMC_REAL_FLOAT builds of this library: {exc}", stacklevel=2)
            return


def _choice_list(text: str, allowed, what: str) -> tuple:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise UsageError(f"{what}: unknown entry {bad[0] if bad else text!r} (choose from {', '.join(allowed)})")
    return tuple(x for x in allowed if x in items)


#: generations from this n on print their stages on stderr (n = 4 takes a few seconds, 12 about ten)
PROGRESS_MIN_N = 4


def _stage_printer():
    """A progress callback for long generations: one stderr line per stage, with the time
    since the start (lines also when stderr is not a terminal)."""
    import time

    t0 = time.monotonic()

    def stage(what: str) -> None:
        print(f"smcgen generate: {what} ({time.monotonic() - t0:.1f} s)", file=sys.stderr, flush=True)

    return stage


def _shown(path: str) -> str:
    """A path for a generated file's text: as given when relative, else its name (no absolute
    paths in generated output)."""
    return path if not os.path.isabs(path) else os.path.basename(path)


def _generate_command(args: argparse.Namespace, n: int) -> str:
    """The exact ``smcgen generate`` command of these options (recorded in the generated README)."""
    import shlex

    parts = ["smcgen", "generate", "--n", str(n)]
    for opt, val in (("--robot", args.robot), ("--specialize", args.specialize)):
        if val is not None:
            parts += [opt, _shown(val)]
    for opt, val in (
        ("--law", args.law),
        ("--laws", args.laws),
        ("--readings", args.readings),
        ("--protections", args.protections),
        ("--prefix", args.prefix),
    ):
        if val is not None:
            parts += [opt, val]
    if args.no_fold:
        parts.append("--no-fold")
    parts += ["--out", _shown(args.out)]
    return " ".join(shlex.quote(p) for p in parts)


def _cmd_generate(args: argparse.Namespace) -> int:
    import dataclasses
    from pathlib import Path

    from .codegen.limits import MAX_N
    from .model.spec import CONTROL_LAWS

    n = _positive_int(args.n, 1, MAX_N) if args.n is not None else None
    from .codegen.config import ConfigError, GenerateConfig, default_robot
    from .codegen.render import generate

    if args.specialize is not None and args.robot is not None:
        raise UsageError("--specialize FILE is also the robot file: give it alone, without --robot")
    robot = _load_robot_arg(args.specialize if args.specialize is not None else args.robot, n)
    if n is None:
        if robot is None:
            raise UsageError("give --n N or --robot FILE")
        n = robot.n
        if n > MAX_N:
            raise UsageError(f"n must be in 1 ... {MAX_N}, got {n}")
    robot = robot or default_robot(n)
    _warn_if_not_float_usable(robot)
    laws = _choice_list(args.laws, CONTROL_LAWS, "--laws") if args.laws else CONTROL_LAWS
    if args.law:
        if args.law not in CONTROL_LAWS:
            raise UsageError(f"unknown law {args.law!r} (choose from {', '.join(CONTROL_LAWS)})")
        robot = dataclasses.replace(robot, controller=dataclasses.replace(robot.controller, law=args.law))
    if robot.controller.law not in laws + ("adaptive",):
        raise UsageError(f"the default law {robot.controller.law!r} is not among --laws {','.join(laws)}")
    from .codegen.config import valid_prefix
    from .codegen.controller import PROTECTIONS
    from .model.spec import SWITCHING_READINGS

    readings = _choice_list(args.readings, SWITCHING_READINGS, "--readings") if args.readings else SWITCHING_READINGS
    if args.protections is None:
        protections = PROTECTIONS
    elif args.protections.strip() == "none":
        protections = ()
    else:
        protections = _choice_list(args.protections, PROTECTIONS, "--protections")
    from .codegen.estimator import ESTIMATORS

    if args.estimators is None:
        estimators = ESTIMATORS
    elif args.estimators.strip() == "none":
        estimators = ()
    else:
        estimators = _choice_list(args.estimators, ESTIMATORS, "--estimators")
    if robot.sensors is not None and estimators and robot.sensors.estimator not in estimators:
        raise UsageError(
            f"the robot's [sensors] estimator {robot.sensors.estimator!r} is not among --estimators "
            f"{','.join(estimators)}"
        )
    special = args.specialize is not None
    _check_out(args.out, "folder")
    _check_out(os.path.join(args.out, f"n{n}"), "folder")
    try:
        name = valid_prefix(args.prefix) if args.prefix is not None else None
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    config = GenerateConfig(
        n=n,
        robot=robot,
        laws=laws,
        specialize=special,
        readings=readings,
        name=name,
        protections=protections,
        fold=not args.no_fold,
        estimators=estimators,
        command=_generate_command(args, n),
    )
    try:
        target = generate(config, Path(args.out), progress=_stage_printer() if n >= PROGRESS_MIN_N else None)
    except ConfigError as exc:  # what only the plan can check (e.g. the baked model's inertia)
        raise UsageError(str(exc)) from None
    print(
        f"smcgen: wrote {target}/ (n = {n}, robot '{robot.name}'"
        f"{', its nominal model baked into the controller kernels' if special else ''})"
    )
    return 0


# ---------------------------------------------------------------------------------------
# smcgen simulate
# ---------------------------------------------------------------------------------------
def _float_list(text: str | None, n: int, what: str) -> list | None:
    if text is None:
        return None
    parts = [p for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if len(vals) == 1 and n > 1:
        vals = vals * n
    if len(vals) != n:
        raise UsageError(f"{what} needs {n} values (one per joint), got {len(vals)}")
    import math

    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite, got {text!r}")
    return vals


def _finite(text: str, what: str, positive: bool = False, nonneg: bool = False) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        cond = " > 0" if positive else (" >= 0" if nonneg else "")
        raise UsageError(f"{what} must be a finite number{cond}, got {text!r}")
    return v


def _plain(xs) -> str:
    """A list of numbers as plain text: [0.25, 1.0], never np.float64(0.25)."""
    return "[" + ", ".join(repr(float(x)) for x in xs) + "]"


def _atomic_write_result(res, out: str, case=None) -> None:
    from .atomic import atomic_file

    with atomic_file(out) as tmp:
        res.to_csv(tmp, reference=case)


def _print_tracking(res, case, advice=None) -> None:
    """The per-joint summary of a run, and a plain sentence for every joint that does not track,
    with what to change (``advice(joint_index, row)`` -> str, when given)."""
    from .sim.metrics import tracking_summary

    sm = tracking_summary(res, case)
    a, b = sm["steady_window"]
    req = sm["requirements"]
    print(
        f"steady state t in [{a:g}, {b:g}] s; settling into ±{sm['band_rad']:g} rad; "
        f"requirement |e| < {req['steady_abs_e_rad']:g} rad, |e'| < {req['steady_abs_ed_rad_s']:g} rad/s"
    )
    print(
        f"{'joint':>5}  {'max |e| [rad]':>13}  {'max |e1| [rad/s]':>16}  {'settling [s]':>12}  "
        f"{'max |tau|':>10}  verdict".replace("e1", "e'")
    )
    for jt in sm["joints"]:
        st = "never" if jt["settling_time"] is None else f"{jt['settling_time']:.3g}"
        print(
            f"{jt['joint']:>5}  {jt['steady_max_abs_e']:>13.3g}  {jt['steady_max_abs_ed']:>16.3g}  {st:>12}  "
            f"{jt['max_abs_tau']:>10.4g}  {'tracks' if jt['tracks'] else 'does NOT track'}"
        )
    bad = [jt for jt in sm["joints"] if not jt["tracks"]]
    for jt in bad:
        hint = advice(jt["joint"] - 1, jt) if advice is not None else ""
        print(
            f"smcgen: joint {jt['joint']} does not track: steady max |e| = {jt['steady_max_abs_e']:.3g} rad, "
            f"max |e'| = {jt['steady_max_abs_ed']:.3g} rad/s" + (f"; {hint}" if hint else "")
        )


def _tracking_advice(robot, case, alpha, W, law, switching, tau_max, friction):
    """What to change when a joint does not track: checked against the run's own numbers, never
    'run design' for the W design proposed.  Returns ``advice(j, row) -> str``."""
    cache = {}

    def bound():
        if "wb" not in cache:
            from .studies.design import condition_bound

            reading = {"dsmc": switching, "ct": None}.get(law, "conventional")
            cache["wb"] = (
                None
                if reading is None
                else condition_bound(robot.nominal, [("actual", robot.actual)], case, alpha, reading, friction=friction)
            )
        return cache["wb"]

    def advice(j, row):
        if tau_max is not None and row["max_abs_tau"] >= 0.999 * tau_max[j]:
            return (
                f"its torque reaches the limit tau_max = {tau_max[j]:.4g} N m: the reference asks for more "
                "than the actuator gives (slow or shrink the reference in [case], or raise tau_max)"
            )
        if law == "ct":
            return (
                "computed torque has no switching term to reject a model mismatch or a disturbance: use law "
                "dsmc, or raise alpha "
                f"(now {alpha[j]:.4g}; the steady error of a model mismatch falls as 1/alpha^2)"
            )
        wb = bound()
        if wb is not None and W is not None and W[j] < wb.bound[j]:
            return (
                f"W[{j + 1}] = {W[j]:.4g} is below this plant's sliding condition {wb.bound[j]:.4g} "
                f"(binding term: {max(wb.terms[j], key=wb.terms[j].get)}): raise W[{j + 1}] to at least "
                f"{1.2 * wb.bound[j]:.4g}"
            )
        what = (
            f"W[{j + 1}] = {W[j]:.4g} meets this plant's sliding condition ({wb.bound[j]:.4g}), so W is not "
            "what limits it: "
            if wb is not None and W is not None
            else ""
        )
        extra = (
            "; the friction compensation uses the measured velocity: friction_compensation = "
            '"reference" feeds it forward'
            if friction == "measured" and any(robot.actual.fc)
            else ""
        )
        return (
            what + f"raise alpha[{j + 1}] (now {alpha[j]:.4g}: a stiffer surface shrinks the error of the "
            "pulses the condition does not cover, velocity reversals and sampling) or reduce dt" + extra
        )

    return advice


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .codegen.config import default_robot
    from .codegen.limits import MAX_N
    from .model.spec import ControllerSpec

    _check_out(args.out, "file")
    n = _positive_int(args.n, 1, MAX_N) if args.n is not None else None
    robot = _load_robot_arg(args.robot, n)
    if robot is None:
        robot = default_robot(n if n is not None else 2)
    n = robot.n
    if n > MAX_N:
        raise UsageError(f"n must be in 1 ... {MAX_N}, got {n}")
    if args.precision == "float":
        from .model.validate import check_usable

        for which in ("nominal", "actual"):
            check_usable(getattr(robot, which), "float", f"{robot.source}: [{which}] ")
    ctl = robot.controller
    if (args.law or ctl.law) == "adaptive":
        return _simulate_adaptive(args, robot)
    alpha = _float_list(args.alpha, n, "--alpha") or list(ctl.alpha)
    W = _float_list(args.W, n, "--W") or list(ctl.W)
    switching = args.switching or ctl.switching
    law = args.law or ctl.law
    c = _float_list(args.c, n, "--c") or list(ctl.c_eff)
    phi = _float_list(args.phi, n, "--phi") or list(ctl.phi_eff)
    k1 = _float_list(args.k1, n, "--k1") or (list(ctl.k1) if ctl.k1 is not None else None)
    k3 = _float_list(args.k3, n, "--k3") or (list(ctl.k3) if ctl.k3 is not None else None)
    spec = ControllerSpec(
        alpha=tuple(alpha),
        W=tuple(W),
        switching=switching,
        law=law,
        c=tuple(c),
        phi=tuple(phi),
        tau_max=ctl.tau_max,
        z_max=ctl.z_max,
        k1=None if k1 is None else tuple(k1),
        k3=None if k3 is None else tuple(k3),
    ).validate(n)
    friction = ctl.friction_compensation
    opts = dict(
        law=law, c=c, phi=phi, tau_max=ctl.tau_max, z_max=ctl.z_max, freeze=ctl.freeze_on_saturation, friction=friction
    )
    if law == "sta":
        opts.update(k1=list(spec.k1_eff), k3=list(spec.k3_eff))
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", nonneg=True)
    t0 = _finite(args.t0, "--t0")
    from .studies.defaults import describe_case, robot_case

    engine = args.engine or ("python" if args.reference else "c")
    if args.reference:
        from .sim.tabulated import ReferenceError, read_reference

        if engine == "c":
            raise UsageError(
                "--reference runs the python or the mujoco engine (the C engine takes the [case] reference "
                "only): leave out --engine c"
            )
        vel = (robot.limits or {}).get("velocity")
        try:
            tab = read_reference(args.reference, n, vel)
        except ReferenceError as exc:
            raise UsageError(str(exc)) from None
        t0, t_end = tab.t_range
        dt = float(tab._t[1] - tab._t[0])
        T = t_end - t0
        opts["case"] = tab
        opts["q0"], opts["qd0"] = tab._q[0].tolist(), tab._qd[0].tolist()
        dcase = None
    else:
        try:
            dcase = robot_case(robot)
        except ValueError as exc:
            raise UsageError(f"{robot.source}: [case] {exc}") from None
        opts["case"] = dcase.case
    if T / dt > 5e7:
        raise UsageError(f"--T / --dt = {T / dt:.3g} steps is too many (at most 5e7)")
    mujoco_opts = _mujoco_options(args, n, robot, alpha, dt)
    if args.log is not None:
        _check_out(args.log, "file")
        if os.path.abspath(args.log) == os.path.abspath(args.out):
            raise UsageError("--log and --out name the same file: give two")
    sampled = engine != "mujoco" and bool(mujoco_opts)  # --sensor encoder on the python or c engine
    if sampled and T / dt > 5e6:
        raise UsageError(f"--T / --dt = {T / dt:.3g} samples is too many for the sampled loop (at most 5e6)")
    if sampled:
        from .sim.sampled_loop import LoopError, simulate_sampled

        try:
            res = simulate_sampled(
                robot,
                engine,
                alpha,
                W,
                switching,
                dt=dt,
                T=T,
                t0=t0,
                **{k: v for k, v in opts.items() if k != "friction"},
                **mujoco_opts,
            )
        except LoopError as exc:
            raise UsageError(f"{engine} engine: {exc}") from None
    elif engine == "python":
        from .sim.reference import simulate

        res = simulate(robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0, **opts)
    elif engine == "mujoco":
        from .sim.mujoco import simulate_mujoco

        # the friction compensation is the robot file's, compiled into the engine's library
        res = simulate_mujoco(
            robot,
            alpha,
            W,
            switching,
            dt=dt,
            T=T,
            t0=t0,
            **{k: v for k, v in opts.items() if k != "friction"},
            **mujoco_opts,
        )
    else:
        from .sim.csim import CEngineError, simulate_c

        try:
            res = simulate_c(
                robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0, precision=args.precision, **opts
            )
        except CEngineError as exc:
            raise UsageError(f"C engine: {exc}") from None
    _atomic_write_result(res, args.out, opts["case"])
    if args.log is not None:
        from .atomic import atomic_file
        from .sim.mujoco import write_log

        with atomic_file(args.log) as tmp:
            write_log(res, tmp)
    print(
        f"smcgen: wrote {args.out} ({len(res.t)} rows; engine {engine}, robot '{robot.name}', "
        f"switching {switching}, law {law}, W = {_plain(W)}, alpha = {_plain(alpha)}, dt = {dt!r}, T = {T!r}, "
        f"friction compensation from the {'reference' if friction == 'reference' else 'measured'} velocity)"
    )
    if dcase is None:
        print(
            f"reference: {args.reference} ({len(tab._t)} rows at dt = {dt!r} s, followed from its first pose; "
            "no disturbance)"
            + (
                "; the CSV is a log smcgen identify reads (torques sampled at the rows: identify --torque sampled)"
                if engine == "python" and not sampled
                else ""
            )
        )
    else:
        for line in describe_case(dcase, robot):
            print(line)
    if args.log is not None:
        print(
            f"smcgen: wrote {args.log}: the log a robot would record (t, q as the sensor reported it: "
            f"{res.meta['sensor']}; tau as commanded, held over each sample): smcgen identify --torque held reads it"
        )
    if engine == "mujoco" or sampled:
        m = res.meta
        how = "MuJoCo RK4" if engine == "mujoco" else "RK4"
        who = "the generated C" if engine != "python" else "the numpy references of the step and the estimator"
        print(
            f"engine {engine}: plant {m['plant']}; controller step ({who}) every {dt!r} s (zero-order hold), {how} "
            f"with {m['substeps']} sub-step(s) per sample; controller sees {m['signal']}; "
            f"{m['realtime_factor']:.3g}x real time"
        )
        if m.get("plant_completed"):
            print(f"plant: {m['plant_completed']}")
        print(f"sensor: {m['sensor']}; estimator: {m['estimator']}; acceleration: {m['acceleration']}")
    _print_tracking(
        res, opts["case"], _tracking_advice(robot, opts["case"], alpha, W, law, switching, ctl.tau_max, friction)
    )
    return 0


_MUJOCO_ONLY = (
    "log",
    "plant",
    "plant_raw",
    "substeps",
    "sensor",
    "counts_per_rev",
    "delay",
    "noise_qd",
    "noise_qdd",
    "signal",
    "seed",
    "filter_hz",
    "estimator",
)


def _mujoco_options(args: argparse.Namespace, n: int, robot=None, alpha=None, dt: float = 1e-3) -> dict:
    """The MuJoCo engine's keyword arguments from simulate's options (refused with another engine);
    ``--sensor encoder`` takes counts, delay and the estimator from the robot's [sensors] table
    where the options do not give them (:func:`_encoder_estimator`)."""
    given = [k for k in _MUJOCO_ONLY if getattr(args, k, None) is not None]
    sampled = args.engine != "mujoco"  # python, c: the sampled loop on the [actual] chain (--sensor encoder)
    if sampled:
        if getattr(args, "sensor", None) != "encoder":
            if getattr(args, "sensor", None) == "ideal":
                raise UsageError(
                    "--sensor ideal needs --engine mujoco (the python and c engines take --sensor encoder; "
                    "without --sensor they run the continuous loop)"
                )
            if given:
                raise UsageError(
                    f"--{given[0].replace('_', '-')} needs --engine mujoco "
                    "(or --sensor encoder on the python and c engines)"
                )
            return {}
        if getattr(args, "plant", None) is not None or getattr(args, "plant_raw", False):
            raise UsageError(
                "--plant needs --engine mujoco (the python and c engines' plant is the robot file's [actual] chain)"
            )
    from .sim.sensors import SensorModel

    if args.precision != "double":
        raise UsageError(
            "--precision float is for the C engine's continuous loop (--sensor runs the double library)"
            if sampled
            else "--precision float is for --engine c (the MuJoCo engine runs the double library)"
        )
    if not sampled:
        from .model.mjcf import require_mujoco

        require_mujoco()
    substeps = _positive_int(args.substeps, 1, 10**6, "--substeps") if args.substeps is not None else None
    cpr = None
    table = robot.sensors if robot is not None and args.sensor == "encoder" else None
    if args.counts_per_rev is not None:
        cpr = _float_list(args.counts_per_rev, n, "--counts-per-rev")
    elif table is not None:
        cpr = list(table.counts_per_rev)
    delay = (
        _positive_int(args.delay, 0, 10**6, "--delay")
        if args.delay is not None
        else (table.delay_samples if table is not None else 0)
    )
    sensor = SensorModel(
        kind=args.sensor or "ideal",
        counts_per_rev=tuple(cpr) if cpr else None,
        delay=delay,
        noise_qd=_finite(args.noise_qd, "--noise-qd", nonneg=True) if args.noise_qd else 0.0,
        noise_qdd=_finite(args.noise_qdd, "--noise-qdd", nonneg=True) if args.noise_qdd else 0.0,
        signal=args.signal,
        filter_hz=_finite(args.filter_hz, "--filter-hz", nonneg=True) if args.filter_hz else 0.0,
        seed=_positive_int(args.seed, 0, 2**63 - 1, "--seed") if args.seed is not None else 0,
    ).validate(n)
    if getattr(args, "plant_raw", False) and args.plant is None:
        raise UsageError("--plant-raw needs --plant FILE.urdf (it loads that file as MuJoCo reads it)")
    out = (
        {"sensor": sensor}
        if sampled
        else {"sensor": sensor, "plant": args.plant, "plant_raw": bool(getattr(args, "plant_raw", False))}
    )
    est = _encoder_estimator(args, sensor, table, alpha, dt)
    if est is not None:
        out["estimator"] = est
    if substeps is not None:
        out["substeps"] = substeps
    return out


def _encoder_estimator(args: argparse.Namespace, sensor, table, alpha, dt: float) -> dict | None:
    """--estimator eso|red|none for --sensor encoder (default: the [sensors] table's, else eso):
    the generated C estimator's fields for the MuJoCo engine (None: differencing), gains the
    table's or design's rule (derive.studies.encoder.estimator_fields)."""
    from .model.sensors import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES

    name = args.estimator.strip() if args.estimator is not None else None
    if name is not None and name not in ESTIMATOR_NAMES + ("none",):
        raise UsageError(f"unknown --estimator {name!r} (choose from {', '.join(ESTIMATOR_NAMES)}, none)")
    if sensor.kind != "encoder":
        if name is not None:
            raise UsageError("--estimator needs --sensor encoder (it estimates q', q'' from encoder angles)")
        return None
    if getattr(args, "signal", None) is not None:  # --signal difference: the differenced rates, as asked
        if name not in (None, "none"):
            raise UsageError(f"--signal {args.signal} and --estimator {name} both set q', q'': give one")
        return None
    name = name or (table.estimator if table is not None else DEFAULT_ESTIMATOR)
    if name == "none":
        return None
    from .studies.encoder import estimator_fields

    return estimator_fields(name, sensor.counts_per_rev, alpha, 1.0 / dt, sensor.delay, table)


# ---------------------------------------------------------------------------------------
# smcgen export-mjcf / import-mjcf (derive.model.mjcf, docs/mujoco.md)
# ---------------------------------------------------------------------------------------
def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from .atomic import atomic_file
    from .model.mjcf import export_mjcf

    _check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None)
    dt = _finite(args.timestep, "--timestep", positive=True)
    text = export_mjcf(robot, args.table, timestep=dt)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    print(f"smcgen: wrote {args.out} (MJCF of [{args.table}], n = {robot.n}, robot '{robot.name}')")
    return 0


def _cmd_import_mjcf(args: argparse.Namespace) -> int:
    from .atomic import atomic_file
    from .model.mjcf import mjcf_to_toml

    _check_out(args.out, "file")
    tol = _finite(args.axis_tol, "--axis-tol", positive=True)
    text = mjcf_to_toml(args.file, name=args.name, axis_tol=tol)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    print(f"smcgen: wrote {args.out}")
    return 0


def _add_mjcf_parsers(sub) -> None:
    e = sub.add_parser("export-mjcf", help="the robot file's chain as a MuJoCo MJCF model (needs smcgen[mujoco])")
    e.add_argument("--robot", required=True, metavar="R.toml", help="robot file")
    e.add_argument("--table", choices=("actual", "nominal"), default="actual", help="which chain to export")
    e.add_argument("--timestep", default="0.001", help="the model's option timestep [s]")
    e.add_argument("--out", required=True, metavar="R.xml", help="MJCF file to write")
    e.set_defaults(func=_cmd_export_mjcf)
    i = sub.add_parser(
        "import-mjcf", help="robot file (TOML) of an MJCF file's planar chain of actuated hinges (needs smcgen[mujoco])"
    )
    i.add_argument("file", metavar="FILE.xml")
    i.add_argument("--out", required=True, metavar="R.toml", help="robot file to write")
    i.add_argument("--name", help="robot name (default: the MJCF model's name, made a valid one)")
    i.add_argument(
        "--axis-tol", default="1e-06", help="largest sine of the angle between joint axes that counts as parallel"
    )
    i.set_defaults(func=_cmd_import_mjcf)


def _simulate_adaptive(args, robot) -> int:
    """``simulate --law adaptive`` (or a robot file's ``law = "adaptive"``): the Slotine-Li law
    with the robot file's adaptive gains (their defaults as ``generate`` writes them), on the C
    engine (RK4 on [q, q', theta], the generated smcN_adaptive_step and smcN_regressor2) or the
    numpy reference (derive.sim.adaptive)."""
    import numpy as np

    from .codegen.laws_adaptive import adaptive_defaults
    from .sim.adaptive import simulate_adaptive
    from .sim.reference import Case, SimResult

    engine = args.engine or "c"
    if engine == "mujoco":
        raise UsageError("--law adaptive runs on --engine c or python (the MuJoCo engine steps smcN_step)")
    if getattr(args, "sensor", None) is not None:
        raise UsageError("--sensor runs the sampled loop of smcN_step: not --law adaptive")
    if args.reference:
        raise UsageError("--law adaptive follows the [case] reference: leave out --reference")
    n = robot.n
    try:
        d = adaptive_defaults(robot)
    except ValueError as exc:
        raise UsageError(f"{robot.source}: {exc}") from None
    c = _float_list(args.c, n, "--c") or d["c"]
    if any(v <= 0 for v in c):
        raise UsageError(f"--c entries must be > 0, got {args.c!r}")
    d["c"] = list(c)
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", nonneg=True)
    limit = 5e6 if engine == "python" else 5e7
    if T / dt > limit:
        raise UsageError(f"--T / --dt = {T / dt:.3g} steps is too many for the {engine} engine (at most {limit:.0e})")
    try:
        case = Case.from_dict(robot.case, n) if robot.case else Case.paper(n)
    except ValueError as exc:
        raise UsageError(f"{robot.source}: [case] {exc}") from None
    tmax = robot.controller.tau_max
    final = ""
    if engine == "python":
        r = simulate_adaptive(
            robot.nominal,
            robot.actual,
            c,
            d["k"],
            d["gamma"],
            d["lo"],
            d["hi"],
            d["theta0"],
            dt=dt,
            T=T,
            case=case,
            tau_max=tmax,
        )
        res = SimResult(
            t=r.t,
            q=r.q,
            qd=r.qd,
            tau=r.tau,
            tausw=-np.asarray(d["k"]) * r.s,
            s=r.s,
            z=None,
            meta={"engine": "python", "law": "adaptive", "dt": dt, "T": T},
        )
        final = "; final estimate " + ", ".join(f"{nm} = {v:.6g}" for nm, v in zip(r.names, r.theta[-1]))
    else:
        from .sim.csim import CEngineError, simulate_c

        try:
            res = simulate_c(
                robot.nominal,
                robot.actual,
                c,
                None,
                dt=dt,
                T=T,
                case=case,
                law="adaptive",
                adaptive=d,
                tau_max=tmax,
                precision=args.precision,
                friction=robot.controller.friction_compensation,
            )
        except (CEngineError, ValueError) as exc:
            raise UsageError(f"C engine: {exc}") from None
    _atomic_write_result(res, args.out, case)
    print(
        f"smcgen: wrote {args.out} ({len(res.t)} rows; engine {engine}, robot '{robot.name}', law adaptive, "
        f"c = {list(c)}, K = {d['k']}, Gamma = {d['gamma']}, dt = {dt!r}, T = {T!r}){final}"
    )
    _print_tracking(res, case)
    return 0


# ---------------------------------------------------------------------------------------
# smcgen paper
# ---------------------------------------------------------------------------------------
def _cmd_paper(args: argparse.Namespace) -> int:
    from .studies.report import write_paper_report

    _check_out(args.out, "folder")
    robot = _load_robot_arg(args.robot, None)
    if robot is None:
        from .model.spec import RobotSpec

        robot = RobotSpec.paper()
    W = _float_list(args.W, robot.n, "--W")
    if W is not None and any(w < 0 for w in W):
        raise UsageError(f"--W entries must be >= 0, got {args.W!r}")
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", positive=True)
    t0 = _finite(args.t0, "--t0")
    if args.encoder:  # the encoder-only section runs on the MuJoCo engine
        from .model.mjcf import require_mujoco

        require_mujoco()
    out = write_paper_report(args.out, robot, extra_W=W, dt=dt, T=T, t0=t0, engine=args.engine, encoder=args.encoder)
    print(f"smcgen: wrote {out}/ (metrics.md, metrics.json, figures)")
    return 0


# ---------------------------------------------------------------------------------------
# smcgen design
# ---------------------------------------------------------------------------------------


def _parse_uncertainty(text: str) -> tuple[dict, dict]:
    rel, ab = {}, {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise UsageError(f"--uncertainty: expected NAME=VALUE[%], got {item!r}")
        name, val = (x.strip() for x in item.split("=", 1))
        from .studies.design import UNCERTAIN_FIELDS

        if name not in UNCERTAIN_FIELDS:
            raise UsageError(f"--uncertainty: unknown parameter {name!r} (choose from {', '.join(UNCERTAIN_FIELDS)})")
        pct = val.endswith("%")
        v = _finite(val[:-1] if pct else val, f"--uncertainty {name}", nonneg=True)
        (rel if pct else ab)[name] = v / 100.0 if pct else v
    return rel, ab


def _cmd_design(args: argparse.Namespace) -> int:
    from .model.robotfile import dump_robot
    from .model.spec import RobotSpec
    from .studies.designer import run_design

    _check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None) or RobotSpec.paper()
    n = robot.n
    T = _finite(args.T, "--T", positive=True)
    dt_eval = _finite(args.dt_eval, "--dt-eval", positive=True)
    margin = _finite(args.margin, "--margin", positive=True)
    if margin < 1:
        raise UsageError(f"--margin must be >= 1, got {args.margin!r}")
    samples_n = _positive_int(args.samples, 0, 100000, "--samples")
    seed = _positive_int(args.seed, 0, 2**31, "--seed")
    if args.band is not None and args.band_pct is not None:
        raise UsageError("give --band or --band-pct, not both")
    if args.settling is None and (args.band is not None or args.band_pct is not None):
        raise UsageError("--band / --band-pct need --settling")
    Ts = _finite(args.settling, "--settling", positive=True) if args.settling is not None else None
    band = _finite(args.band, "--band", positive=True) if args.band is not None else None
    band_pct = _finite(args.band_pct, "--band-pct", positive=True) if args.band_pct is not None else None
    rel, ab = _parse_uncertainty(args.uncertainty) if args.uncertainty else ({}, {})
    if args.law in ("sta", "adaptive"):
        return _design_law(args, robot, Ts, band, band_pct, rel, ab, samples_n, seed, margin, T, dt_eval)
    try:
        res = run_design(
            robot,
            settling=Ts,
            band=band,
            band_pct=band_pct,
            reading=args.switching,
            rel=rel,
            ab=ab,
            explicit_actual=args.explicit_actual,
            disturbance=args.disturbance,
            d_max=_float_list(args.d_max, n, "--d-max"),
            d_rate=_float_list(args.d_rate, n, "--d-rate"),
            margin=margin,
            samples=samples_n,
            seed=seed,
            T=T,
            dt_eval=dt_eval,
            anti_windup=not args.no_anti_windup,
        )
    except ValueError as exc:
        raise UsageError(f"{robot.source}: {exc}") from None
    for line in res.lines:
        print(line)
    # the state estimator's gains for the closed loop just designed (docs/estimator.md)
    import dataclasses

    from .model.sensors import SensorSpec
    from .studies.encoder import design_estimator

    sensors, why = design_estimator(robot.sensors or SensorSpec.default(n), list(res.robot.controller.alpha))
    print("\n".join(why))
    designed = dataclasses.replace(res.robot, sensors=sensors)
    from .atomic import atomic_file

    with atomic_file(args.out) as tmp:
        tmp.write_text("".join(f"# {c}\n" for c in res.comment) + dump_robot(designed), encoding="utf-8")
    print(f"smcgen: wrote {args.out}")
    return 0


def _design_law(args, robot, Ts, band, band_pct, rel, ab, samples_n, seed, margin, T, dt_eval) -> int:
    """``design --law sta|adaptive``: the case (the robot's own, or the default scaled to it), alpha
    (from --settling or the file), the plants of the uncertainty box; then the law's design."""
    import numpy as np

    from .studies.defaults import robot_case
    from .studies.design import UncertaintyBox, alpha_for_settling

    n = robot.n
    case = robot_case(robot).case
    qr0, qrd0, _ = case.reference(0.0)
    e0, ed0 = 0.0 - qr0, 0.0 - qrd0
    if Ts is not None:
        bands = np.abs(e0) * band_pct / 100.0 if band_pct is not None else np.full(n, 0.005 if band is None else band)
        alpha = [alpha_for_settling(e0[i], ed0[i], Ts, max(bands[i], 1e-12)) for i in range(n)]
        gains_src = f"from settling time {Ts:g} s, critically damped"
    else:
        alpha = list(robot.controller.alpha)
        gains_src = "from the robot file"
    explicit = (robot.actual,) if (args.explicit_actual or not (rel or ab)) else ()
    box = UncertaintyBox(robot.nominal, rel=rel, abs=ab, explicit=explicit)
    samples = box.samples(n_random=samples_n if (rel or ab) else 0, seed=seed)
    if args.law == "adaptive":
        return _design_adaptive(args, robot, samples, margin)
    d_max = _float_list(args.d_max, n, "--d-max")
    d_rate = _float_list(args.d_rate, n, "--d-rate")
    return _design_sta(args, robot, case, samples, alpha, margin, T, dt_eval, d_max, d_rate, gains_src)


def _design_adaptive(args, robot, samples, margin) -> int:
    """``design --law adaptive``: K, Gamma and the projection box of the rigid base parameters
    over the plants evaluated (the box widened by 2 x margin on each side)."""
    import dataclasses

    import numpy as np

    from .atomic import atomic_file
    from .codegen.laws_adaptive import adaptive_defaults, base_flags, base_theta_names, rigid_base_values
    from .model.robotfile import dump_robot
    from .model.validate import derived_name

    n = robot.n
    flags = base_flags(robot.nominal)
    names = base_theta_names(n, *flags)
    th0 = np.asarray(rigid_base_values(robot.nominal))
    allv = np.stack([th0] + [np.asarray(rigid_base_values(ch)) for _, ch in samples if base_flags(ch) == flags])
    f = 2.0 * margin
    lo = np.where(allv.min(axis=0) > 0, allv.min(axis=0) / f, allv.min(axis=0) * f - 1e-3)
    hi = np.where(allv.max(axis=0) > 0, allv.max(axis=0) * f, allv.max(axis=0) / f + 1e-3)
    lo = np.where((th0 <= 0) & (allv.max(axis=0) <= 0), -np.abs(allv).max(axis=0) * f - 1e-3, lo)
    hi = np.where(hi <= lo, lo + np.abs(lo) + 1e-3, hi)
    k = _float_list(args.adaptive_k, n, "--adaptive-k") or [10.0] * n
    gamma = [_finite(args.gamma, "--gamma", positive=True)] * len(names)
    if any(v <= 0 for v in k):
        raise UsageError(f"--adaptive-k entries must be > 0, got {args.adaptive_k!r}")
    print(f"smcgen design: robot '{robot.name}' (n = {n}), law 'adaptive' (Slotine-Li on the rigid base parameters)")
    print(f"over {len(samples)} plants; box = [min / {f:g}, max x {f:g}] of each parameter (margin {margin:g})")
    for j, nm in enumerate(names):
        print(
            f"  {nm}: nominal {th0[j]:.6g}, plants [{allv[:, j].min():.6g}, {allv[:, j].max():.6g}] -> "
            f"[{lo[j]:.6g}, {hi[j]:.6g}]"
        )
    print(f"K = {k}, Gamma = {gamma[0]:g} on every parameter, c = {list(robot.controller.c_eff)}")
    new = dataclasses.replace(
        robot,
        name=derived_name(robot.name, "_design"),
        controller=dataclasses.replace(
            robot.controller,
            adaptive_k=tuple(float(x) for x in k),
            adaptive_gamma=tuple(gamma),
            theta_lo=tuple(float(x) for x in lo),
            theta_hi=tuple(float(x) for x in hi),
        ),
    )
    try:
        adaptive_defaults(new)
    except ValueError as exc:
        raise UsageError(f"design --law adaptive: {exc}") from None
    with atomic_file(args.out) as tmp:
        tmp.write_text(
            f"# written by smcgen design --law adaptive: K, Gamma and the box of "
            f"{', '.join(names)} (margin {margin:g})\n" + dump_robot(new),
            encoding="utf-8",
        )
    print(f"smcgen: wrote {args.out}")
    return 0


def _design_sta(args, robot, case, samples, alpha, margin, T, dt_eval, d_max, d_rate, gains_src) -> int:
    """``design --law sta``: k1, k2 from the bound L on the perturbation's rate (design_sta)."""
    import dataclasses

    import numpy as np

    from .atomic import atomic_file
    from .model.robotfile import dump_robot
    from .model.validate import derived_name
    from .studies.design import condition_bound
    from .studies.design_sta import sta_check, sta_propose

    n = robot.n
    ctl = robot.controller
    rule = args.sta_rule
    c = list(ctl.c) if (ctl.c is not None and args.settling is None) else list(alpha)
    wb = condition_bound(
        robot.nominal,
        samples,
        case,
        c,
        "sta",
        T=T,
        dt_eval=dt_eval,
        disturbance=args.disturbance,
        d_max=d_max,
        d_rate=d_rate,
    )
    L = wb.bound
    fmt = lambda xs: "[" + ", ".join(f"{x:.4g}" for x in xs) + "]"  # noqa: E731
    print(f"smcgen design: robot '{robot.name}' (n = {n}), law 'sta' (super-twisting), rule '{rule}'")
    print(f"surface S = e' + c e with c = {fmt(c)} ({gains_src})")
    print(
        f"perturbation rate bound L_i >= |d/dt (H0^-1 phi)_i| along e = e0 exp(-c t), t in [0, {T:g}] s, "
        f"over {len(samples)} actual plants:"
    )
    for j in range(n):
        lb, tb = wb.where[j]
        print(f"  joint {j + 1}: L = {L[j]:.6g}, binds at t = {tb:.3g} s (plant: {lb})")
    t_ss = min(3.0, T)
    print(f"  after the initial transient (t >= {t_ss:g} s) the bound is {fmt(wb.bound_after(t_ss))}")
    k1_file, k2_file = np.asarray(ctl.k1_eff), np.asarray(ctl.W)
    for r in ("moreno-osorio", "levant"):
        chk = sta_check(k1_file, k2_file, L, r)
        verdict = "satisfy" if chk.ok.all() else "do NOT satisfy"
        print(f"the robot file's k1 = {fmt(k1_file)}, k2 = W = {fmt(k2_file)} {verdict} the {r} condition")
        for j in range(n):
            print("  " + chk.text(j))
    k1, k2 = sta_propose(L, margin, rule)
    print(f"proposed k1 = {fmt(k1)}, k2 = {fmt(k2)} ({rule}, margin {margin:g} on L)")
    new = dataclasses.replace(
        robot,
        name=derived_name(robot.name, "_design"),
        controller=dataclasses.replace(
            ctl,
            law="sta",
            c=tuple(float(x) for x in c),
            W=tuple(float(x) for x in k2),
            k1=tuple(float(x) for x in k1),
            alpha=tuple(float(a) for a in alpha),
        ),
    )
    with atomic_file(args.out) as tmp:
        tmp.write_text(
            f"# written by smcgen design --law sta: c {gains_src}, k1 and k2 = W from the '{rule}' "
            f"condition with margin {margin:g} on L\n" + dump_robot(new),
            encoding="utf-8",
        )
    print(f"smcgen: wrote {args.out}")
    return 0


# ---------------------------------------------------------------------------------------
# smcgen montecarlo
# ---------------------------------------------------------------------------------------
def _pair(text: str, what: str) -> tuple:
    if len(text.split(",")) != 2:
        raise UsageError(f"{what}: expected two numbers lo,hi, got {text!r}")
    vals = _float_list(text, 2, what)
    if vals[0] > vals[1]:
        raise UsageError(f"{what}: expected lo,hi with lo <= hi, got {text!r}")
    return tuple(vals)


@contextlib.contextmanager
def _scheduler(args: argparse.Namespace):
    """The Dask client of ``--scheduler`` (None without it), connected before any work;
    a missing extra or an unreachable scheduler is a usage error."""
    if getattr(args, "scheduler", None) is None:
        yield None
        return
    from .studies.cluster import ClusterError, connect

    try:
        client = connect(args.scheduler)
    except ClusterError as exc:
        raise UsageError(str(exc)) from None
    try:
        yield client
    finally:
        client.close()


def _encoder_study_options(args: argparse.Namespace, robot, dt: float) -> dict | None:
    """montecarlo's --sensor encoder (MuJoCo engine only): counts, delay and estimator from the
    options, else the robot's [sensors] table, else eso with design's gains."""
    if getattr(args, "sensor", None) is None:
        for k in ("counts_per_rev", "delay", "estimator"):
            if getattr(args, k, None) is not None:
                raise UsageError(f"--{k.replace('_', '-')} needs --sensor encoder")
        return None
    if args.engine != "mujoco":
        raise UsageError("--sensor encoder needs --engine mujoco (the C batch mode has no estimator)")
    from .sim.mujoco import MujocoEngineError  # noqa: F401  (the extra is checked above)
    from .sim.sensors import SensorModel

    table = robot.sensors
    n = robot.n
    cpr = (
        _float_list(args.counts_per_rev, n, "--counts-per-rev")
        if args.counts_per_rev is not None
        else list(table.counts_per_rev)
        if table is not None
        else None
    )
    delay = (
        _positive_int(args.delay, 0, 10**6, "--delay")
        if args.delay is not None
        else table.delay_samples
        if table is not None
        else 0
    )
    sensor = SensorModel("encoder", counts_per_rev=tuple(cpr) if cpr else None, delay=delay).validate(n)
    est = _encoder_estimator(args, sensor, table, robot.controller.alpha, dt)
    if est is not None and (table is None or table.estimator != est["method"] or table.gains is None):
        est = est["method"]  # design's gains for each run's dt
    return {"counts_per_rev": list(sensor.counts_per_rev), "delay": delay, "estimator": est}


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from .model.spec import RobotSpec
    from .studies.design import UncertaintyBox
    from .studies.montecarlo import DisturbanceBox, montecarlo, stderr_progress, write_report

    _check_out(args.out, "folder")
    robot = _load_robot_arg(args.robot, None) or RobotSpec.paper()
    runs = _positive_int(args.runs, 1, 10**7, "--runs")
    seed = _positive_int(args.seed, 0, 2**63 - 1, "--seed")
    jobs = _positive_int(args.jobs, 1, 64, "--jobs")
    rel, ab = _parse_uncertainty(args.uncertainty)
    # the disturbance's default scaled to the robot like its case (the paper's 0.5 / 0.2 N m for its arm)
    from .studies.defaults import robot_case

    try:
        d_scale = float(max(abs(float(d)) for d in robot_case(robot).case.D))
    except ValueError as exc:
        raise UsageError(f"{robot.source}: [case] {exc}") from None
    d_max = _finite(args.d_max, "--d-max", nonneg=True) if args.d_max is not None else d_scale
    dist = DisturbanceBox(
        d_max=d_max,
        omega=_pair(args.d_omega, "--d-omega"),
        step_max=_finite(args.d_step, "--d-step", nonneg=True) if args.d_step is not None else 0.4 * d_scale,
        t_step=_pair(args.t_step, "--t-step"),
    )
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", positive=True)
    box = UncertaintyBox(robot.nominal, rel=rel, abs=ab)
    show = runs >= 200 and not args.quiet
    if args.engine == "mujoco":
        from .model.mjcf import require_mujoco

        require_mujoco()
        if args.scheduler is not None:
            raise UsageError("--engine mujoco runs its samples in this process: give it without --scheduler")
    encoder = _encoder_study_options(args, robot, dt)
    with _scheduler(args) as client:
        res = montecarlo(
            robot,
            box,
            dist,
            runs,
            seed,
            dt=dt,
            T=T,
            jobs=jobs,
            progress=stderr_progress if show else None,
            scheduler=client,
            engine=args.engine,
            encoder=encoder,
        )
    out = write_report(res, robot, args.out)
    sm = res["summary"]
    where = (
        f"{sm['cluster_threads']} worker threads at {args.scheduler}"
        if client
        else "1 process"
        if args.engine == "mujoco"
        else f"{jobs} processes"
    )
    print(
        f"smcgen montecarlo: {runs} runs in {sm['wall_seconds']:.1f} s ({sm['runs_per_minute']:.0f} runs/min, "
        f"{where}); {100 * sm['share_meeting_requirement']:.1f} % meet the steady-state requirement; "
        f"worst max |e| = {max(sm['worst'][0]['max_ss_e']):.3g} rad ({sm['worst'][0]['label']})"
    )
    print(f"smcgen: wrote {out}/ (summary.md, summary.json, runs.csv, histograms, worst_*.toml)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .model.spec import RobotSpec
    from .studies.compare import write_compare_report

    if args.benchmark == "chattering":
        from .studies.chattering import write_chattering_report

        out_dir = args.out if args.out != "reports/compare" else "reports/chattering"
        _check_out(out_dir, "folder")
        lag = _finite(args.lag, "--lag", positive=True)
        if not 1e-4 <= lag <= 0.1:
            raise UsageError(f"--lag must be in [1e-4, 0.1] s, got {args.lag!r}")
        T = _finite(args.T, "--T", positive=True)
        if T < 6:
            raise UsageError(f"--T must be >= 6 s (the steady window starts at 5 s), got {args.T!r}")
        out = write_chattering_report(out_dir, lag=lag, T=T)
        print(f"smcgen: wrote {out}/ (chattering.md, chattering.json)")
        return 0
    _check_out(args.out, "folder")
    robot = _load_robot_arg(args.robot, None) or RobotSpec.paper()
    margin = _finite(args.margin, "--margin", positive=True)
    if margin < 1:
        raise UsageError(f"--margin must be >= 1, got {args.margin!r}")
    if args.engine == "mujoco":
        from .model.mjcf import require_mujoco

        require_mujoco()
    out = write_compare_report(
        args.out, robot, margin, engine=args.engine, encoder=_encoder_study_options(args, robot, 1e-3)
    )
    print(f"smcgen: wrote {out}/ (compare.md, compare.json, figures)")
    return 0


def _cmd_sampled(args: argparse.Namespace) -> int:
    from .model.spec import RobotSpec
    from .sim.reference import Case
    from .studies.design import condition_bound
    from .studies.sampled import write_sampled_report

    _check_out(args.out, "folder")
    robot = _load_robot_arg(args.robot, None)
    if args.W:
        W = _float_list(args.W, (robot or RobotSpec.paper()).n, "--W")
        if any(w < 0 for w in W):
            raise UsageError(f"--W entries must be >= 0, got {args.W!r}")
        src = "--W"
    elif robot is not None:  # the file's W: what the user designed and will run
        W = list(robot.controller.W)
        src = "the robot file's W (--W to give another)"
    else:  # the built-in paper arm (make sampled): the designed W, as the study has always run
        robot = RobotSpec.paper()
        ctl = robot.controller
        wb = condition_bound(robot.nominal, [("actual", robot.actual)], Case.paper(robot.n), ctl.alpha, ctl.switching)
        W = list(wb.propose(1.2))
        src = "1.2 x the sliding condition for the paper's arm (no --robot)"
    robot = robot or RobotSpec.paper()
    if args.engine == "mujoco":
        from .model.mjcf import require_mujoco

        require_mujoco()
    with _scheduler(args) as client:  # a bad address is refused before anything is printed
        print(f"smcgen sampled: robot '{robot.name}', W = {_plain(W)} ({src})")
        out = write_sampled_report(args.out, robot, W, scheduler=client, engine=args.engine)
    print(f"smcgen: wrote {out}/ (sampled.md, sampled.json, figure)")
    return 0


# ---------------------------------------------------------------------------------------
# smcgen excite / identify / predict (derive.studies.identify, docs/identification.md)
# ---------------------------------------------------------------------------------------
def _window_samples(text: str, t) -> int:
    """--window SECONDS -> an odd number of samples of the log's step."""
    import numpy as np

    w = _finite(text, "--window", positive=True)
    dt = float(np.mean(np.diff(t))) if t.size > 1 else 1.0
    k = int(round(w / dt))
    return max(k + 1 - k % 2, 7)


def _cmd_excite(args: argparse.Namespace) -> int:
    from .atomic import atomic_file
    from .studies.identify import design_excitation

    _check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None)
    n = robot.n
    qlim = _float_list(args.qlim, n, "--qlim")
    qd_max = _float_list(args.qd_max, n, "--qd-max")
    q0 = _float_list(args.q0, n, "--q0") or [0.0] * n
    if any(v <= 0 for v in qlim + qd_max):
        raise UsageError("--qlim and --qd-max must be > 0")
    T = _finite(args.T, "--T", positive=True)
    dt = _finite(args.dt, "--dt", positive=True)
    if T / dt > 1e7:
        raise UsageError(f"--T / --dt = {T / dt:.3g} samples is too many (at most 1e7)")
    harmonics = _positive_int(args.harmonics, 1, 20, "--harmonics")
    seed = _positive_int(args.seed, 0, 2**31, "--seed")
    exc = design_excitation(robot.nominal, qlim, qd_max, q0, T=T, harmonics=harmonics, dt=dt, seed=seed)
    with atomic_file(args.out) as tmp:
        tmp.write_text(exc.csv_text())
    print(
        f"smcgen: wrote {args.out} ({exc.t.size} rows, {harmonics} harmonics of {1.0 / T:.4g} Hz); condition "
        f"number of the base regressor: {exc.cond:.4g}"
    )
    return 0


def _read_log_arg(path: str, n: int, need_tau: bool):
    from .studies.identify import LogError, read_log

    try:
        return read_log(path, n, need_tau=need_tau)
    except LogError as exc:
        raise UsageError(str(exc)) from None


def _cmd_identify(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .atomic import atomic_file
    from .model.robotfile import dump_robot
    from .model.validate import derived_name
    from .studies.identify import LogError, consistent_chain, identify, write_figure

    fig = args.figure or (os.path.splitext(args.out)[0] + ".png")
    _check_out(args.out, "file")
    _check_out(fig, "file")
    robot = _load_robot_arg(args.robot, None)
    log = _read_log_arg(args.log, robot.n, True)
    window = _window_samples(args.window, log.t)
    try:
        res = identify(
            robot.nominal,
            log,
            window,
            lateral={"auto": None, "on": True, "off": False}[args.lateral],
            torque_hold=args.torque == "held",
        )
    except LogError as exc:
        raise UsageError(f"{args.log}: {exc}") from None
    chain, notes = consistent_chain(robot.nominal, res.names, res.theta)
    spec = replace(robot, name=derived_name(robot.name, "_id"), nominal=chain)
    text = dump_robot(spec)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text)
    write_figure(res, fig)
    print(res.summary())
    for note in notes:
        print(f"smcgen: note: {note}")
    print(f"smcgen: wrote {args.out} ([nominal] identified; filter window {window} samples) and {fig}")
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    import numpy as np

    from .atomic import atomic_file
    from .studies.identify import LogError, predict

    _check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None)
    log = _read_log_arg(args.log, robot.n, False)
    window = _window_samples(args.window, log.t)
    try:
        t, pred, raw = predict(robot.nominal, log, window, torque_hold=args.torque == "held")
    except LogError as exc:
        raise UsageError(f"{args.log}: {exc}") from None
    n = robot.n
    lines = [",".join(["t"] + [f"tau{i}" for i in range(1, n + 1)])]
    for k in range(t.size):
        lines.append(",".join(repr(float(v)) for v in (t[k], *pred[k])))
    with atomic_file(args.out) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    msg = f"smcgen: wrote {args.out} ({t.size} rows)"
    if raw is not None:
        rms = np.sqrt(np.mean((raw - pred) ** 2, axis=0))
        rel = rms / np.maximum(np.sqrt(np.mean(raw**2, axis=0)), 1e-300)
        msg += "; RMS error per joint [N m]: " + ", ".join(f"{r:.4g} ({100 * e:.2f} %)" for r, e in zip(rms, rel))
    print(msg)
    return 0


def _add_identification_parsers(sub) -> None:
    e = sub.add_parser("excite", help="an excitation trajectory (Fourier series) for identification")
    e.add_argument("--robot", required=True)
    e.add_argument("--out", required=True)
    e.add_argument("--qlim", default="1.5", help="largest |q - q0| per joint [rad] (one value: all)")
    e.add_argument("--qd-max", dest="qd_max", default="2", help="largest |qd| per joint [rad/s]")
    e.add_argument("--q0", default=None, help="centre of the motion per joint [rad] (default 0)")
    e.add_argument("--T", default="10", help="period and duration [s]")
    e.add_argument("--dt", default="0.001", help="sample step of the trajectory [s]")
    e.add_argument("--harmonics", default="4")
    e.add_argument("--seed", default="0")
    e.set_defaults(func=_cmd_excite)
    i = sub.add_parser("identify", help="base parameters from a log (weighted least squares) -> a robot file")
    i.add_argument("--robot", required=True, help="geometry (l, offset, sense, g, gx) and prior values")
    i.add_argument(
        "--lateral",
        choices=("auto", "on", "off"),
        default="auto",
        help="identify the first moments across the links, m lcy (auto: when the prior has lcy != 0)",
    )
    i.add_argument("--log", required=True, help="CSV: t, q1..qn, tau1..taun [, dq1..dqn, ddq1..ddqn]")
    i.add_argument("--out", required=True)
    i.add_argument("--figure", default=None, help="measured vs predicted torque (default: OUT with .png)")
    i.add_argument("--window", default="0.2", help="Savitzky-Golay window [s] (zero-phase derivative filter)")
    i.add_argument(
        "--torque",
        choices=("held", "sampled"),
        default="held",
        help="held: each logged torque was applied until the next sample (a digital controller's "
        "command, paired with the accelerations between samples); sampled: torques sampled "
        "from a continuous signal (a torque sensor), used as logged",
    )
    i.set_defaults(func=_cmd_identify)
    pr = sub.add_parser("predict", help="torques a robot file's [nominal] model predicts on a log")
    pr.add_argument("--robot", required=True)
    pr.add_argument("--log", required=True, help="CSV: t, q1..qn [, dq, ddq] [, tau1..taun for the RMS error]")
    pr.add_argument("--out", required=True)
    pr.add_argument("--window", default="0.2", help="Savitzky-Golay window [s]")
    pr.add_argument(
        "--torque",
        choices=("held", "sampled"),
        default="held",
        help="how the log's torques pair with its samples, as for identify (default held)",
    )
    pr.set_defaults(func=_cmd_predict)


def _cpus() -> int:
    """CPUs this process may run on (its affinity mask; os.cpu_count() where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _build_parser() -> _Parser:
    p = _Parser(prog="smcgen", description="Dynamic sliding mode controller generator for planar n-link arms.")
    from . import __version__
    from .codegen.limits import MAX_N

    p.add_argument("--version", action="version", version=f"smcgen {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    d = sub.add_parser("derive", help="print the symbolic H, M, G of an n-link chain")
    d.add_argument("--n", required=True, help=f"number of links (1 ... {DERIVE_MAX_N})")
    d.add_argument("--format", default="text", choices=("text", "latex", "json"), help="output form")
    d.set_defaults(func=_cmd_derive)

    lk = sub.add_parser("links", help="print the number of links of a robot file (what make uses when N= is not given)")
    lk.add_argument("file", metavar="FILE.toml", help="robot TOML file")
    lk.set_defaults(func=_cmd_links)

    g = sub.add_parser("generate", help="emit the C library generated/nN/")
    g.add_argument("--n", help=f"number of links (1 ... {MAX_N}); default: the robot file's")
    g.add_argument(
        "--robot",
        help="robot TOML file whose values become the C defaults (default: Table A for n = 2, uniform rods otherwise)",
    )
    g.add_argument("--out", default="generated", help="output root (default: generated); writes OUT/nN/")
    g.add_argument(
        "--law",
        help="default law in PARAMS_DEFAULT: dsmc, smc-sgn, smc-sat, smc-tanh, ct (default: the "
        "robot file's, else dsmc)",
    )
    g.add_argument("--laws", help="laws compiled in, comma-separated (default: all)")
    g.add_argument(
        "--readings",
        help="switching readings of dsmc compiled in, comma-separated: lyapunov, paper-literal, step3 (default: all)",
    )
    g.add_argument(
        "--protections",
        help="protections compiled into the step, comma-separated: tau_max, "
        "z_max, freeze, or 'none' (default: all); one left out costs nothing "
        "at run time and its parameter must be 0",
    )
    g.add_argument(
        "--estimators",
        help="state estimators compiled in (smcN_estimate), comma-separated: eso, "
        "red, or 'none' (default: all; docs/estimator.md)",
    )
    g.add_argument(
        "--prefix",
        metavar="NAME",
        help="library name: files NAME.h/.c, symbols NAME_*, macros NAME_* (default: smcN); "
        "two libraries of one n with different names link into one program",
    )
    g.add_argument(
        "--specialize",
        metavar="FILE.toml",
        help="bake FILE's nominal model into the controller kernels (faster, smaller; the C "
        "params then accept only that model); FILE is also the robot file",
    )
    g.add_argument(
        "--no-fold",
        action="store_true",
        help="keep every chain term a runtime input; by default a field with a default (gx, lcy, "
        "offset, sense, ...) that the robot's nominal and actual chains hold everywhere is "
        "folded into constants (smaller, faster kernels) and the C API then refuses any other "
        "value in it (SMC_E_FOLDED)",
    )
    g.set_defaults(func=_cmd_generate)

    from .model.spec import CONTROL_LAWS, SWITCHING_READINGS

    s = sub.add_parser("simulate", help="run the closed loop (nominal controller, actual plant + disturbance)")
    s.add_argument(
        "--reference",
        metavar="FILE.csv",
        help="follow this trajectory (smcgen excite's t, q, dq, ddq) from its first pose, at its step, "
        "instead of the [case] reference (python engine)",
    )
    s.add_argument(
        "--engine",
        choices=("c", "python", "mujoco"),
        default=None,
        help="c: the compiled generated library; python: the independent reference; mujoco: the "
        "compiled controller step at 1/dt on MuJoCo's plant (smcgen[mujoco]) (default: c; "
        "python with --reference)",
    )
    s.add_argument("--robot", help="robot TOML file (default: the paper's arm)")
    s.add_argument(
        "--n", help="number of links when no robot file is given (uniform rods; default: 2, the paper's arm)"
    )
    s.add_argument("--switching", choices=SWITCHING_READINGS, help="reading of tau_sw (default: the robot file's)")
    s.add_argument(
        "--law",
        choices=CONTROL_LAWS + ("adaptive",),
        help="dsmc (paper), smc-sgn / smc-sat / smc-tanh (conventional, eqs. 5-6), ct (computed torque),"
        " sta (super-twisting), adaptive (Slotine-Li, --engine c or python); default: the robot file's",
    )
    s.add_argument("--c", help="slope c of the conventional surface S = e' + c e (default: alpha)")
    s.add_argument("--phi", help="boundary layer of smc-sat / smc-tanh (default 0.05)")
    s.add_argument(
        "--k1",
        help="super-twisting gain k1 of -k1 |S|^1/2 sgn S (default: the robot file's, else 1.5 sqrt(W / 1.1)); W is k2",
    )
    s.add_argument("--k3", help="super-twisting linear gain k3 of -k3 S (generalised form; default 0)")
    s.add_argument("--W", help="switching weights w1,w2,... or one value for every joint (default: the robot file's)")
    s.add_argument(
        "--alpha",
        help="surface eigenvalues a1,a2,... or one value for every joint: Kv = 2a, Kp = a^2 "
        "(default: the robot file's)",
    )
    s.add_argument("--dt", default="0.001", help="fixed RK4 step [s] (default 0.001)")
    s.add_argument("--T", default="10", help="duration [s] (default 10)")
    s.add_argument("--t0", default="0", help="start time [s] (default 0; the paper's first sample is 0.01)")
    s.add_argument("--precision", choices=("double", "float"), default="double", help="C engine scalar type")
    s.add_argument("--out", required=True, help="CSV file to write")
    s.add_argument(
        "--plant",
        metavar="FILE.xml|FILE.urdf",
        help="mujoco: the plant MuJoCo loads (default: the robot file's [actual] chain exported); a URDF "
        "gets the rotor inertia of its Drake transmission tags as joint armature (MuJoCo's reader drops it)",
    )
    s.add_argument(
        "--log",
        metavar="LOG.csv",
        help="mujoco (python, c: with --sensor encoder): also write the log a robot would record (t, q as "
        "the sensor reports it, tau as "
        "commanded, held), the format smcgen identify --torque held reads",
    )
    s.add_argument(
        "--plant-raw",
        action="store_true",
        default=None,
        help="mujoco: load the --plant URDF exactly as MuJoCo reads it (no armature added)",
    )
    s.add_argument(
        "--substeps", help="mujoco (python, c: with --sensor encoder): RK4 steps per control sample (default 1)"
    )
    s.add_argument(
        "--sensor",
        choices=("ideal", "encoder"),
        help="mujoco: what the controller sees (default ideal); python, c: encoder runs the sampled loop on "
        "the RK4 of the [actual] chain (docs/estimator.md)",
    )
    s.add_argument(
        "--counts-per-rev",
        help="--sensor encoder: encoder counts per revolution, per joint or one for all "
        "(default: the robot's [sensors] counts_per_rev)",
    )
    s.add_argument(
        "--delay",
        help="mujoco, --sensor encoder: measurement delay in samples (default: the robot's [sensors] "
        "delay_samples with --sensor encoder, else 0)",
    )
    s.add_argument(
        "--estimator",
        help="--sensor encoder: q', q'' from the generated C estimator eso or "
        "red (smcN_estimate; its numpy reference on --engine python), or none (backward differences); "
        "default: the robot's "
        "[sensors] estimator and gains, else eso with design's gains "
        "(docs/estimator.md)",
    )
    s.add_argument(
        "--signal",
        choices=("exact", "difference", "velocity"),
        help="mujoco: q' and q'' exact from the plant, backward differences of the measured q, or a "
        "velocity sensor whose difference is low-passed at --filter-hz (default: exact for the "
        "ideal sensor, difference for the encoder)",
    )
    s.add_argument(
        "--filter-hz",
        help="mujoco, --signal velocity: cutoff of the acceleration's first-order low-pass [Hz] (default 0: none)",
    )
    s.add_argument("--noise-qd", help="mujoco: standard deviation of the velocity noise [rad/s] (default 0)")
    s.add_argument("--noise-qdd", help="mujoco: standard deviation of the acceleration noise [rad/s^2] (default 0)")
    s.add_argument("--seed", help="mujoco: seed of the sensor noise (default 0)")
    s.set_defaults(func=_cmd_simulate)

    dz = sub.add_parser("design", help="gains from a settling requirement, W from the sliding condition (22)")
    dz.add_argument("--robot", help="robot TOML file (default: Table A)")
    dz.add_argument("--out", required=True, help="robot/controller TOML to write (accepted by generate/simulate)")
    dz.add_argument("--settling", help="required settling time [s]; computes alpha (default: keep the file's)")
    dz.add_argument("--band", help="settling band [rad] (default 0.005)")
    dz.add_argument("--band-pct", help="settling band as a percentage of |e(t0)|")
    dz.add_argument(
        "--switching",
        choices=SWITCHING_READINGS,
        help="reading whose condition is evaluated (default: the robot file's)",
    )
    dz.add_argument(
        "--law",
        choices=("dsmc", "sta", "adaptive"),
        default="dsmc",
        help="dsmc: W from the reading's sliding condition; sta: super-twisting k1, k2 (= W) and c "
        "from the bound on the perturbation's rate; adaptive: K, Gamma and the box of the "
        "rigid base parameters (docs/laws.md)",
    )
    dz.add_argument("--adaptive-k", help="--law adaptive: the gain K of -K s per joint (default 10)")
    dz.add_argument("--gamma", default="5", help="--law adaptive: the adaptation gain (default 5)")
    dz.add_argument(
        "--sta-rule",
        choices=("moreno-osorio", "levant"),
        default="moreno-osorio",
        help="the super-twisting gain condition --law sta designs for (default moreno-osorio)",
    )
    dz.add_argument(
        "--uncertainty",
        help="intervals of l, m, lc, I, fv, fc, armature, e.g. m=30%%,I=30%%,lc=0.1,fc=0.2 "
        "(relative %% or absolute; default: none, only the file's [actual] plant)",
    )
    dz.add_argument(
        "--explicit-actual",
        action="store_true",
        help="also evaluate the file's [actual] plant when --uncertainty is given",
    )
    dz.add_argument(
        "--disturbance",
        choices=("bound", "case"),
        default="bound",
        help="bound: worst case |d| <= d_max, |d'| <= d_rate; case: the case's d(t)",
    )
    dz.add_argument("--d-max", help="disturbance bound per joint [N m] (default: the case's amplitude)")
    dz.add_argument("--d-rate", help="bound on the disturbance's rate [N m/s] (default: amplitude x omega)")
    dz.add_argument("--margin", default="1.2", help="proposed W = margin x bound (default 1.2)")
    dz.add_argument("--samples", default="200", help="random samples of the uncertainty box (default 200)")
    dz.add_argument("--seed", default="0", help="seed of the random samples")
    dz.add_argument("--T", default="10", help="horizon [s] of the evaluation (default 10)")
    dz.add_argument("--dt-eval", default="0.01", help="evaluation step [s] (default 0.01)")
    dz.add_argument(
        "--no-anti-windup",
        action="store_true",
        help="do not propose z_max from the torque limit (default: proposed where tau_max is set)",
    )
    dz.set_defaults(func=_cmd_design)

    mc = sub.add_parser("montecarlo", help="robustness study over sampled plants and disturbances (compiled C)")
    mc.add_argument("--robot", help="robot TOML file (default: Table A); its [controller] is used")
    mc.add_argument("--runs", default="1000", help="number of sampled closed-loop runs")
    mc.add_argument("--seed", default="0", help="seed of the sampling (the same seed gives the same runs)")
    mc.add_argument(
        "--uncertainty",
        default="m=30%,I=30%,lc=0.1",
        help="box around the nominal model (default m=30%%,I=30%%,lc=0.1)",
    )
    mc.add_argument(
        "--d-max",
        help="sine disturbance amplitude range [0, D] per joint [N m] (default: 0.5 for the "
        "paper's arm, else the largest of the robot's scaled case's D)",
    )
    mc.add_argument("--d-omega", default="1.5707963267948966,6.283185307179586", help="its frequency range [rad/s]")
    mc.add_argument(
        "--d-step",
        help="step disturbance range [-S, S] per joint [N m] (default: 0.4 x the --d-max "
        "default: 0.2 for the paper's arm)",
    )
    mc.add_argument("--t-step", default="2,8", help="range of the step's time [s]")
    mc.add_argument("--dt", default="0.001", help="fixed RK4 step [s]")
    mc.add_argument("--T", default="10", help="duration of each run [s]")
    mc.add_argument(
        "--jobs", default=str(_cpus()), help="processes (default: the CPUs this process may use, %(default)s here)"
    )
    mc.add_argument("--quiet", action="store_true", help="no progress line")
    mc.add_argument(
        "--sensor",
        choices=("encoder",),
        help="--engine mujoco: encoder-only runs (q from the encoder alone, q', q'' from --estimator)",
    )
    mc.add_argument("--counts-per-rev", help="--sensor encoder: counts per revolution (default: [sensors])")
    mc.add_argument("--delay", help="--sensor encoder: delay in samples (default: [sensors] delay_samples, else 0)")
    mc.add_argument("--estimator", help="--sensor encoder: eso, red or none (default: [sensors], else eso)")
    mc.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786; needs "
        "smcgen[dask]) instead of --jobs processes: the same results as a local run",
    )
    mc.add_argument(
        "--engine",
        choices=("c", "mujoco"),
        default="c",
        help="c: the C batch mode; mujoco: each sample on MuJoCo (serial, smcgen[mujoco])",
    )
    mc.add_argument("--out", default="reports/montecarlo", help="report folder (created or replaced)")
    mc.set_defaults(func=_cmd_montecarlo)

    cp = sub.add_parser("compare", help="the controller family on the paper case, published vs designed W")
    cp.add_argument("--robot", help="robot TOML file (default: Table A)")
    cp.add_argument("--margin", default="1.2", help="designed W = margin x the sliding condition")
    cp.add_argument(
        "--engine",
        choices=("c", "mujoco"),
        default="c",
        help="c: the compiled library's continuous loop; mujoco: its step sampled at 1/dt on MuJoCo's "
        "plant (smcgen[mujoco])",
    )
    cp.add_argument(
        "--out",
        default="reports/compare",
        help="report folder (created or replaced; reports/chattering for --benchmark chattering)",
    )
    cp.add_argument(
        "--benchmark",
        choices=("chattering",),
        help="chattering: every law with an actuator lag and a torque limit, on the paper's arm and "
        "a 6-link arm (docs/laws.md)",
    )
    cp.add_argument("--lag", default="0.002", help="--benchmark chattering: actuator time constant [s] (default 0.002)")
    cp.add_argument("--T", default="10", help="--benchmark chattering: duration of each run [s] (default 10)")
    cp.add_argument(
        "--sensor",
        choices=("encoder",),
        help="--engine mujoco: encoder-only runs (q from the encoder alone, q', q'' from --estimator)",
    )
    cp.add_argument("--counts-per-rev", help="--sensor encoder: counts per revolution (default: [sensors])")
    cp.add_argument("--delay", help="--sensor encoder: delay in samples (default: [sensors] delay_samples, else 0)")
    cp.add_argument(
        "--estimator",
        help="--sensor encoder: eso, red or none (default: [sensors], else eso; gains "
        "for each dt by design's rule unless [sensors] gives them)",
    )
    cp.set_defaults(func=_cmd_compare)

    sp = sub.add_parser("sampled", help="the controller step at a sample rate with noisy sensors vs the ideal loop")
    sp.add_argument("--robot", help="robot TOML file (default: Table A)")
    sp.add_argument(
        "--W",
        help="switching weights (default: the robot file's W; without --robot, 1.2 x the sliding "
        "condition for the paper's arm)",
    )
    sp.add_argument(
        "--engine",
        choices=("c", "mujoco"),
        default="c",
        help="c: the simulation program's sampled mode; mujoco: the same sensors on MuJoCo's plant (smcgen[mujoco])",
    )
    sp.add_argument("--out", default="reports/sampled", help="report folder (created or replaced)")
    sp.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the grid on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786; "
        "needs smcgen[dask]): the same results as a local run",
    )
    sp.set_defaults(func=_cmd_sampled)

    r = sub.add_parser("paper", help="the paper's case study: figures 2-5 and metrics into reports/paper_case/")
    r.add_argument("--robot", help="robot TOML file (default: Table A)")
    r.add_argument("--W", help="a user-given W (w1,w2) reported beside the published W = [1, 3] (default: none)")
    r.add_argument("--dt", default="0.001", help="fixed RK4 step [s]")
    r.add_argument("--T", default="10", help="duration [s]")
    r.add_argument("--t0", default="0", help="start time [s] (default 0; the paper's first sample is 0.01)")
    r.add_argument(
        "--engine",
        choices=("c", "python"),
        default="c",
        help="c: the compiled generated library; python: the independent reference",
    )
    r.add_argument(
        "--encoder",
        action="store_true",
        help="also an encoder-only section per W: the sampled loop on MuJoCo with ideal sensors, with q from "
        "the robot's [sensors] encoder (else 16 and 12 bits) through the generated estimator, and differencing",
    )
    r.add_argument("--out", default="reports/paper_case", help="report folder (created or replaced)")
    r.set_defaults(func=_cmd_paper)
    _add_identification_parsers(sub)
    _add_import_urdf(sub)
    _add_mjcf_parsers(sub)
    return p


# ---------------------------------------------------------------------------------------
# smcgen import-urdf
# ---------------------------------------------------------------------------------------
def _add_import_urdf(sub) -> None:
    from .model.urdf import AXIS_TOL

    u = sub.add_parser("import-urdf", help="robot file (TOML) of a URDF's planar chain of revolute joints")
    u.add_argument("urdf", metavar="ROBOT.urdf")
    u.add_argument("--out", required=True, metavar="ROBOT.toml", help="robot file to write")
    u.add_argument("--base", help="first link of the chain (default: the URDF's root link)")
    u.add_argument("--tip", help="last link of the chain (default: where the only chain of moving joints ends)")
    u.add_argument(
        "--gravity",
        default="0,0,-9.81",
        metavar="GX,GY,GZ",
        help="gravity in the URDF root frame [m/s^2] (default 0,0,-9.81)",
    )
    u.add_argument(
        "--axis-tol",
        default=repr(AXIS_TOL),
        help=f"largest sine of the angle between joint axes that counts as parallel (default {AXIS_TOL:g})",
    )
    u.add_argument("--name", help="robot name (default: the URDF's, made a valid name if it is not one)")
    u.add_argument(
        "--settling",
        default="0.5",
        help="settling time [s] the gains are designed for (default 0.5: "
        "the stiffer surface keeps the error of a 1 kHz sampled loop within 2e-3 rad on the arms tried)",
    )
    u.add_argument(
        "--uncertainty",
        default="m=20%,I=20%",
        help="uncertainty W is designed for, as for smcgen design (default m=20%%,I=20%%)",
    )
    u.add_argument(
        "--disturbance-fraction",
        default="0.1",
        help="disturbance bound as a fraction of each joint's gravity (else effort-limit) torque (default 0.1)",
    )
    u.add_argument(
        "--no-design",
        action="store_true",
        help="write placeholder gains (alpha = 2, W = 1) and no [case] instead of designing them",
    )
    u.set_defaults(func=_cmd_import_urdf)


def _cmd_import_urdf(args: argparse.Namespace) -> int:
    import dataclasses

    from .atomic import atomic_file
    from .model.robotfile import dump_robot
    from .model.urdf import urdf_to_robot, urdf_to_toml

    _check_out(args.out, "file")
    grav = _float_list(args.gravity, 3, "--gravity")
    tol = _finite(args.axis_tol, "--axis-tol", positive=True)
    if args.no_design:
        text = urdf_to_toml(args.urdf, base=args.base, tip=args.tip, gravity=grav, axis_tol=tol, name=args.name)
    else:
        from .studies.defaults import describe_case, robot_case
        from .studies.designer import run_design

        Ts = _finite(args.settling, "--settling", positive=True)
        frac = _finite(args.disturbance_fraction, "--disturbance-fraction", nonneg=True)
        rel, ab = _parse_uncertainty(args.uncertainty)
        spec, head = urdf_to_robot(args.urdf, base=args.base, tip=args.tip, gravity=grav, axis_tol=tol, name=args.name)
        dc = robot_case(spec, frac)
        case_lines = describe_case(dc, spec)
        spec = dataclasses.replace(spec, case=dc.case.as_dict())
        res = run_design(spec, settling=Ts, rel=rel, ab=ab, name_suffix="")
        for line in res.lines:
            print(line)
        unc = args.uncertainty
        head += [
            f"[controller] designed by import-urdf (smcgen design, the same options): alpha for a settling "
            f"time of {Ts:g} s (--settling), W for the uncertainty {unc} (--uncertainty) with margin 1.2,",
            f"  z_max from the torque limit where one is set; [case] scaled to the robot, its disturbance "
            f"{frac:g} x each joint's torque scale (--disturbance-fraction):",
        ]
        head += ["  " + ln.strip() for ln in case_lines]
        head += [f"  {c}" for c in res.comment]
        text = "".join(f"# {h}\n" for h in head) + dump_robot(res.robot)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    print(f"smcgen: wrote {args.out}")
    return 0


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or exc.__class__.__name__


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line on stderr, like errors (no category, no internal path)."""
    print(
        "smcgen: warning: "
        + (_one_line(message) if isinstance(message, BaseException) else " ".join(str(message).split())),
        file=sys.stderr if file is None else file,
    )


_NEGATIVE_VALUE = re.compile(r"-\.?\d")


def _value_options(parser: argparse.ArgumentParser) -> set:
    """Option strings (of the parser and its subcommands) that take one value."""
    out = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _value_options(sub)
        elif action.option_strings and action.nargs is None and isinstance(action, argparse._StoreAction):
            out |= set(action.option_strings)
    return out


def _attach_negative_values(argv: Sequence[str], value_options: set) -> list:
    """``--W -1,2`` -> ``--W=-1,2``: argparse takes a value starting with '-' for an option
    unless it is a single number, so a list with a negative first entry would be misread."""
    out = []
    for tok in argv:
        if out and out[-1] in value_options and _NEGATIVE_VALUE.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``smcgen`` console script."""
    parser = _build_parser()
    try:
        args = parser.parse_args(
            _attach_negative_values(sys.argv[1:] if argv is None else list(argv), _value_options(parser))
        )
        if not getattr(args, "func", None):
            raise UsageError("missing command (try: smcgen --help)")
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except (UsageError, RobotError) as exc:
        print(f"smcgen: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcgen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # a bug or an environment problem: one line, no traceback
        from .sim.csim import CEngineError

        if isinstance(exc, CEngineError):
            print(f"smcgen: error: C engine: {_one_line(exc)}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"smcgen: error: {where}{exc.strerror or _one_line(exc)}", file=sys.stderr)
            return 2
        if os.environ.get("SMCGEN_DEBUG"):
            raise
        print(
            f"smcgen: internal error: {exc.__class__.__name__}: {_one_line(exc)} (SMCGEN_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
