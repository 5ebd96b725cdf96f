"""``smcgen`` command line: parse, call, print, exit codes.

Exit status 0 on success, 2 on bad input (one line on stderr, never a traceback).
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Sequence

from .chain import RobotError

__all__ = ["main"]


class UsageError(Exception):
    """Bad command-line input; reported as one line and exit status 2."""


class _Parser(argparse.ArgumentParser):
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


# ---------------------------------------------------------------------------------------
# smcgen derive
# ---------------------------------------------------------------------------------------
DERIVE_MAX_N = 40


def _cmd_derive(args: argparse.Namespace) -> int:
    import sympy as sp

    from .dynamics import derive_dynamics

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
# smcgen generate
# ---------------------------------------------------------------------------------------
def _load_robot_arg(path: str | None, n: int | None):
    from .chain import load_robot

    if path is None:
        return None
    spec = load_robot(path)
    if n is not None and spec.n != n:
        raise UsageError(f"{path} describes n = {spec.n} links but --n {n} was given")
    return spec


def _choice_list(text: str, allowed, what: str) -> tuple:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise UsageError(f"{what}: unknown entry {bad[0] if bad else text!r} (choose from {', '.join(allowed)})")
    return tuple(x for x in allowed if x in items)


def _cmd_generate(args: argparse.Namespace) -> int:
    import dataclasses
    from pathlib import Path

    from .chain import CONTROL_LAWS

    from .codegen import MAX_N, GenerateConfig, default_robot, generate

    n = _positive_int(args.n, 1, MAX_N) if args.n is not None else None
    robot = _load_robot_arg(args.robot, n)
    if n is None:
        if robot is None:
            raise UsageError("give --n N or --robot FILE")
        n = robot.n
        if n > MAX_N:
            raise UsageError(f"n must be in 1 ... {MAX_N}, got {n}")
    robot = robot or default_robot(n)
    laws = _choice_list(args.laws, CONTROL_LAWS, "--laws") if args.laws else CONTROL_LAWS
    if args.law:
        if args.law not in CONTROL_LAWS:
            raise UsageError(f"unknown law {args.law!r} (choose from {', '.join(CONTROL_LAWS)})")
        robot = dataclasses.replace(robot, controller=dataclasses.replace(robot.controller, law=args.law))
    if robot.controller.law not in laws:
        raise UsageError(f"the default law {robot.controller.law!r} is not among --laws {','.join(laws)}")
    target = generate(GenerateConfig(n=n, robot=robot, laws=laws), Path(args.out))
    print(f"smcgen: wrote {target}/ (n = {n}, robot '{robot.name}')")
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


def _atomic_write_result(res, out: str) -> None:
    from .atomic import atomic_file

    with atomic_file(out) as tmp:
        res.to_csv(tmp)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .chain import ControllerSpec
    from .codegen import MAX_N, default_robot

    n = _positive_int(args.n, 1, MAX_N) if args.n is not None else None
    robot = _load_robot_arg(args.robot, n)
    if robot is None:
        robot = default_robot(n if n is not None else 2)
    n = robot.n
    if n > MAX_N:
        raise UsageError(f"n must be in 1 ... {MAX_N}, got {n}")
    ctl = robot.controller
    alpha = _float_list(args.alpha, n, "--alpha") or list(ctl.alpha)
    W = _float_list(args.W, n, "--W") or list(ctl.W)
    switching = args.switching or ctl.switching
    law = args.law or ctl.law
    c = _float_list(args.c, n, "--c") or list(ctl.c_eff)
    phi = _float_list(args.phi, n, "--phi") or list(ctl.phi_eff)
    ControllerSpec(alpha=tuple(alpha), W=tuple(W), switching=switching, law=law, c=tuple(c), phi=tuple(phi),
                   tau_max=ctl.tau_max, z_max=ctl.z_max).validate(n)
    opts = dict(law=law, c=c, phi=phi, tau_max=ctl.tau_max, z_max=ctl.z_max, freeze=ctl.freeze_on_saturation)
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", nonneg=True)
    t0 = _finite(args.t0, "--t0")
    if T / dt > 5e7:
        raise UsageError(f"--T / --dt = {T / dt:.3g} steps is too many (at most 5e7)")
    if args.engine == "python":
        from .reference import simulate

        res = simulate(robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0, **opts)
    else:
        from .csim import CEngineError, simulate_c

        try:
            res = simulate_c(robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0,
                             precision=args.precision, **opts)
        except CEngineError as exc:
            raise UsageError(f"C engine: {exc}") from None
    _atomic_write_result(res, args.out)
    print(f"smcgen: wrote {args.out} ({len(res.t)} rows; engine {args.engine}, robot '{robot.name}', "
          f"switching {switching}, law {law}, W = {W}, alpha = {alpha}, dt = {dt!r}, T = {T!r})")
    return 0


# ---------------------------------------------------------------------------------------
# smcgen paper
# ---------------------------------------------------------------------------------------
def _cmd_paper(args: argparse.Namespace) -> int:
    from .report import write_paper_report

    robot = _load_robot_arg(args.robot, None)
    if robot is None:
        from .chain import RobotSpec

        robot = RobotSpec.paper()
    W = _float_list(args.W, robot.n, "--W")
    if W is not None and any(w < 0 for w in W):
        raise UsageError(f"--W entries must be >= 0, got {args.W!r}")
    dt = _finite(args.dt, "--dt", positive=True)
    T = _finite(args.T, "--T", positive=True)
    t0 = _finite(args.t0, "--t0")
    out = write_paper_report(args.out, robot, extra_W=W, dt=dt, T=T, t0=t0, engine=args.engine)
    print(f"smcgen: wrote {out}/ (metrics.md, metrics.json, figures)")
    return 0


def _build_parser() -> _Parser:
    p = _Parser(prog="smcgen", description="Dynamic sliding mode controller generator for planar n-link arms.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"smcgen {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    d = sub.add_parser("derive", help="print the symbolic H, M, G of an n-link chain")
    d.add_argument("--n", required=True, help="number of links (1 ... %d)" % DERIVE_MAX_N)
    d.add_argument("--format", default="text", choices=("text", "latex", "json"))
    d.set_defaults(func=_cmd_derive)

    g = sub.add_parser("generate", help="emit the C library generated/nN/")
    g.add_argument("--n", help="number of links (1 ... 12); default: the robot file's")
    g.add_argument("--robot", help="robot TOML file whose values become the C defaults")
    g.add_argument("--out", default="generated", help="output root (default: generated); writes OUT/nN/")
    g.add_argument("--law", help="default law in PARAMS_DEFAULT: dsmc, smc-sgn, smc-sat, smc-tanh, ct")
    g.add_argument("--laws", help="laws compiled in, comma-separated (default: all)")
    g.set_defaults(func=_cmd_generate)

    from .chain import CONTROL_LAWS, SWITCHING_READINGS

    s = sub.add_parser("simulate", help="run the closed loop (nominal controller, actual plant + disturbance)")
    s.add_argument("--engine", choices=("c", "python"), default="c",
                   help="c: the compiled generated library; python: the independent reference")
    s.add_argument("--robot", help="robot TOML file (default: the paper's arm)")
    s.add_argument("--n", help="number of links when no robot file is given (uniform rods)")
    s.add_argument("--switching", choices=SWITCHING_READINGS, help="reading of tau_sw (default: the robot file's)")
    s.add_argument("--law", choices=CONTROL_LAWS,
                   help="dsmc (paper), smc-sgn / smc-sat / smc-tanh (conventional, eqs. 5-6), ct (computed torque);"
                        " default: the robot file's")
    s.add_argument("--c", help="slope c of the conventional surface S = e' + c e (default: alpha)")
    s.add_argument("--phi", help="boundary layer of smc-sat / smc-tanh (default 0.05)")
    s.add_argument("--W", help="switching weights w1,w2,... (default: the robot file's)")
    s.add_argument("--alpha", help="surface eigenvalues a1,a2,...: Kv = 2a, Kp = a^2")
    s.add_argument("--dt", default="0.001", help="fixed RK4 step [s] (default 0.001)")
    s.add_argument("--T", default="10", help="duration [s] (default 10)")
    s.add_argument("--t0", default="0", help="start time [s] (default 0; the paper's first sample is 0.01)")
    s.add_argument("--precision", choices=("double", "float"), default="double", help="C engine scalar type")
    s.add_argument("--out", required=True, help="CSV file to write")
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser("paper", help="the paper's case study: figures 2-5 and metrics into reports/paper_case/")
    r.add_argument("--robot", help="robot TOML file (default: Table A)")
    r.add_argument("--W", help="a user-given W (w1,w2) reported beside the published W = [1, 3]")
    r.add_argument("--dt", default="0.001")
    r.add_argument("--T", default="10")
    r.add_argument("--t0", default="0")
    r.add_argument("--engine", choices=("c", "python"), default="c")
    r.add_argument("--out", default="reports/paper_case")
    r.set_defaults(func=_cmd_paper)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``smcgen`` console script."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            raise UsageError("missing command (try: smcgen --help)")
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            return int(args.func(args) or 0)
    except (UsageError, RobotError) as exc:
        print(f"smcgen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcgen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
