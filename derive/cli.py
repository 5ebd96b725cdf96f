"""``smcgen`` command line: parse, call one function per command, print, exit codes.

Each subcommand's parser is built from the shared option builders of :mod:`derive.cliopts`
(typed values, typed defaults); each handler checks what only the robot file can check, calls
one function of ``derive.studies`` / ``derive.codegen`` / ``derive.model`` and prints the
result it returns.  Exit status 0 on success, 2 on bad input (one line on stderr, never a
traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any, TypeVar

from . import cliopts as opt
from .cliopts import DefaultsFormatter as _DefaultsFormatter
from .cliopts import Parser as _Parser
from .model.validate import RobotError
from .usage import UsageError, check_out, int_in, number, number_list

__all__ = ["main", "UsageError"]
_T = TypeVar("_T")
_DefaultsFormatter = _DefaultsFormatter  # the names tests and tools import


def _options(cls: type[_T], args: argparse.Namespace) -> _T:
    """A command's options dataclass from the parsed arguments (the fields it names)."""
    import dataclasses

    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]  # a dataclass by contract
    return cls(**{k: getattr(args, k) for k in names if hasattr(args, k)})


def _write_text(out: str, text: str, quiet: bool = False) -> None:
    """Write a text file atomically (derive.atomic) and say so (unless ``quiet``)."""
    from .atomic import atomic_file

    with atomic_file(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    if not quiet:
        print(f"smcgen: wrote {out}")


DERIVE_MAX_N = 40


def _cmd_derive(args: argparse.Namespace) -> int:
    from .model.listing import symbolic_listing

    sys.stdout.write(symbolic_listing(args.n, args.format).render())
    return 0


def _cmd_links(args: argparse.Namespace) -> int:
    from .model.robotfile import load_robot

    print(load_robot(args.file).n)
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    from .codegen.command import GenerateRequest, generate_command

    sys.stdout.write(generate_command(_options(GenerateRequest, args)).render())
    return 0


def _warn_if_not_float_usable(robot: Any) -> None:
    """Emitted libraries build with SMC_REAL_FLOAT too: say so when the robot fails the float rule."""
    from .codegen.command import warn_if_not_float_usable

    warn_if_not_float_usable(robot)


def _load_robot_arg(path: str | None, n: int | None) -> Any:
    from .model.robotfile import load_robot

    if path is None:
        return None
    spec = load_robot(path)
    if n is not None and spec.n != n:
        raise UsageError(f"{spec.source} describes n = {spec.n} links but --n {n} was given")
    return spec


#: generations from this n on print their stages on stderr (n = 4 takes a few seconds, 12 about ten)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .codegen.config import default_robot
    from .codegen.limits import MAX_N
    from .studies.simulation import SimulateOptions, simulate_command

    check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, args.n)
    if robot is None:
        robot = default_robot(args.n if args.n is not None else 2)
    if robot.n > MAX_N:
        raise UsageError(f"n must be in 1 ... {MAX_N}, got {robot.n}")
    run = simulate_command(robot, _options(SimulateOptions, args))
    sys.stdout.write(run.render())
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from .model.mjcf import export_mjcf

    check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None)
    _write_text(args.out, export_mjcf(robot, args.table, timestep=args.timestep), quiet=True)
    print(f"smcgen: wrote {args.out} (MJCF of [{args.table}], n = {robot.n}, robot '{robot.name}')")
    return 0


def _cmd_import_mjcf(args: argparse.Namespace) -> int:
    from .model.mjcf import mjcf_to_toml

    check_out(args.out, "file")
    _write_text(args.out, mjcf_to_toml(args.file, name=args.name, axis_tol=args.axis_tol))
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    from .studies.runs import paper_command

    check_out(args.out, "folder")
    sys.stdout.write(paper_command(_load_robot_arg(args.robot, None), args).render())
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from .model.spec import RobotSpec
    from .studies.design_run import DesignOptions, design_command

    check_out(args.out, "file")
    robot = _load_robot_arg(args.robot, None) or RobotSpec.paper()
    outcome = design_command(robot, _options(DesignOptions, args))
    sys.stdout.write(outcome.render())
    _write_text(args.out, outcome.text)
    return 0


@contextlib.contextmanager
def _scheduler(args: argparse.Namespace) -> Iterator[Any]:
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


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from .model.spec import RobotSpec
    from .studies.runs import montecarlo_command

    check_out(args.out, "folder")
    robot = _load_robot_arg(args.robot, None) or RobotSpec.paper()
    sys.stdout.write(montecarlo_command(robot, args, _scheduler).render())
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .studies.runs import compare_command

    robot = None
    if args.benchmark != "chattering":
        check_out(args.out, "folder")
        robot = _load_robot_arg(args.robot, None)
    sys.stdout.write(compare_command(robot, args).render())
    return 0


def _cmd_sampled(args: argparse.Namespace) -> int:
    from .studies.runs import sampled_command

    check_out(args.out, "folder")
    sys.stdout.write(sampled_command(_load_robot_arg(args.robot, None), args, _scheduler).render())
    return 0


def _cmd_excite(args: argparse.Namespace) -> int:
    from .studies.identify_run import excite_command

    check_out(args.out, "file")
    sys.stdout.write(excite_command(_load_robot_arg(args.robot, None), args).render())
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from .studies.identify_run import identify_command

    fig = args.figure or (os.path.splitext(args.out)[0] + ".png")
    check_out(args.out, "file")
    check_out(fig, "file")
    sys.stdout.write(identify_command(_load_robot_arg(args.robot, None), args, fig).render())
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from .studies.identify_run import predict_command

    check_out(args.out, "file")
    sys.stdout.write(predict_command(_load_robot_arg(args.robot, None), args).render())
    return 0


def _cmd_import_urdf(args: argparse.Namespace) -> int:
    from .studies.design_run import import_urdf_command

    check_out(args.out, "file")
    outcome = import_urdf_command(args)
    sys.stdout.write(outcome.render())
    _write_text(args.out, outcome.text)
    return 0


# ---------------------------------------------------------------------------------------
# the parser: every option family through the builders of derive.cliopts
# ---------------------------------------------------------------------------------------
_ENCODER_HELP = "--sensor encoder: eso, red or none (default: [sensors], else eso)"
_TORQUE_HELP = (
    "held: each logged torque was applied until the next sample (a digital controller's "
    "command, paired with the accelerations between samples); sampled: torques sampled "
    "from a continuous signal (a torque sensor), used as logged"
)


def _add_generate(sub: Any, max_n: int) -> None:
    g = sub.add_parser("generate", help="emit the C library generated/nN/")
    opt.add_n(g, max_n, f"number of links (1 ... {max_n}); default: the robot file's")
    opt.add_robot(
        g,
        help="robot TOML file whose values become the C defaults (default: Table A for n = 2, uniform rods otherwise)",
    )
    opt.add_out(g, "output root (default: generated); writes OUT/nN/", default="generated")
    opt.add_compiled(g)
    g.set_defaults(func=_cmd_generate)


def _add_simulate(sub: Any, max_n: int) -> None:

    s = sub.add_parser("simulate", help="run the closed loop (nominal controller, actual plant + disturbance)")
    s.add_argument(
        "--reference",
        metavar="FILE.csv",
        help="follow this trajectory (smcgen excite's t, q, dq, ddq) from its first pose, at its step, "
        "instead of the [case] reference (python engine)",
    )
    opt.add_engine(
        s,
        ("c", "python", "mujoco"),
        "c: the compiled generated library; python: the independent reference; mujoco: the "
        "compiled controller step at 1/dt on MuJoCo's plant (smcgen[mujoco]) (default: c; "
        "python with --reference)",
        default=None,
    )
    opt.add_robot(s, "the paper's arm")
    opt.add_n(s, max_n, "number of links when no robot file is given (uniform rods; default: 2, the paper's arm)")
    opt.add_gains(s)
    opt.add_dt(s)
    opt.add_T(s, nonneg=True)
    opt.add_t0(s)
    opt.add_precision(s)
    opt.add_out(s, "CSV file to write")
    opt.add_sensing(s)
    s.set_defaults(func=_cmd_simulate)


def _add_design(sub: Any) -> None:
    from .model.laws import SWITCHING_READINGS

    dz = sub.add_parser("design", help="gains from a settling requirement, W from the sliding condition (22)")
    opt.add_robot(dz, "Table A")
    opt.add_out(dz, "robot/controller TOML to write (accepted by generate/simulate)")
    opt.add_settling(dz)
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
    dz.add_argument(
        "--gamma", type=number("--gamma", positive=True), default=5.0, help="--law adaptive: the adaptation gain"
    )
    dz.add_argument(
        "--sta-rule",
        choices=("moreno-osorio", "levant"),
        default="moreno-osorio",
        help="the super-twisting gain condition --law sta designs for",
    )
    opt.add_uncertainty(
        dz,
        "intervals of l, m, lc, I, fv, fc, armature, e.g. m=30%%,I=30%%,lc=0.1,fc=0.2 "
        "(relative %% or absolute; default: none, only the file's [actual] plant)",
    )
    dz.add_argument(
        "--explicit-actual",
        action="store_true",
        help="also evaluate the file's [actual] plant when --uncertainty is given",
    )
    opt.add_disturbance_bound(dz)
    opt.add_margin(dz, "proposed W = margin x bound")
    dz.add_argument(
        "--samples", type=int_in("--samples", 0, 100000), default=200, help="random samples of the uncertainty box"
    )
    opt.add_seed(dz, 2**31, "seed of the random samples")
    opt.add_T(dz, "horizon [s] of the evaluation")
    opt.add_dt(dz, "evaluation step [s]", default=0.01, flag="--dt-eval")
    dz.add_argument(
        "--no-anti-windup",
        action="store_true",
        help="do not propose z_max from the torque limit (default: proposed where tau_max is set)",
    )
    dz.set_defaults(func=_cmd_design)


def _add_studies(sub: Any) -> None:
    mc = sub.add_parser("montecarlo", help="robustness study over sampled plants and disturbances (compiled C)")
    opt.add_robot(mc, help="robot TOML file (default: Table A); its [controller] is used")
    mc.add_argument("--runs", type=int_in("--runs", 1, 10**7), default=1000, help="number of sampled closed-loop runs")
    opt.add_seed(mc, 2**63 - 1, "seed of the sampling (the same seed gives the same runs)")
    opt.add_uncertainty(mc, "box around the nominal model", default="m=30%,I=30%,lc=0.1")
    opt.add_disturbance_box(mc)
    opt.add_dt(mc)
    opt.add_T(mc, "duration of each run [s]")
    mc.add_argument(
        "--jobs",
        type=int_in("--jobs", 1, 64),
        default=opt.cpus(),
        help="processes (default: the CPUs this process may use, %(default)s here)",
    )
    mc.add_argument("--quiet", action="store_true", help="no progress line")
    opt.add_encoder(mc, _ENCODER_HELP)
    opt.add_scheduler(
        mc,
        "run on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786; needs "
        "smcgen[dask]) instead of --jobs processes: the same results as a local run",
    )
    opt.add_engine(mc, ("c", "mujoco"), "c: the C batch mode; mujoco: each sample on MuJoCo (serial, smcgen[mujoco])")
    opt.add_out(mc, "report folder (created or replaced)", default="reports/montecarlo")
    mc.set_defaults(func=_cmd_montecarlo)

    cp = sub.add_parser("compare", help="the controller family on the paper case, published vs designed W")
    opt.add_robot(cp, "Table A")
    opt.add_margin(cp, "designed W = margin x the sliding condition")
    opt.add_engine(
        cp,
        ("c", "mujoco"),
        "c: the compiled library's continuous loop; mujoco: its step sampled at 1/dt on MuJoCo's "
        "plant (smcgen[mujoco])",
    )
    opt.add_out(
        cp, "report folder (created or replaced; reports/chattering for --benchmark chattering)", "reports/compare"
    )
    cp.add_argument(
        "--benchmark",
        choices=("chattering",),
        help="chattering: every law with an actuator lag and a torque limit, on the paper's arm and "
        "a 6-link arm (docs/laws.md)",
    )
    cp.add_argument(
        "--lag",
        type=number("--lag", positive=True),
        default=0.002,
        help="--benchmark chattering: actuator time constant [s]",
    )
    opt.add_T(cp, "--benchmark chattering: duration of each run [s]")
    opt.add_encoder(
        cp,
        "--sensor encoder: eso, red or none (default: [sensors], else eso; gains "
        "for each dt by design's rule unless [sensors] gives them)",
    )
    cp.set_defaults(func=_cmd_compare)

    sp = sub.add_parser("sampled", help="the controller step at a sample rate with noisy sensors vs the ideal loop")
    opt.add_robot(sp, "Table A")
    opt.add_W(
        sp,
        "switching weights (default: the robot file's W; without --robot, 1.2 x the sliding "
        "condition for the paper's arm)",
    )
    opt.add_engine(
        sp,
        ("c", "mujoco"),
        "c: the simulation program's sampled mode; mujoco: the same sensors on MuJoCo's plant (smcgen[mujoco])",
    )
    opt.add_out(sp, "report folder (created or replaced)", default="reports/sampled")
    opt.add_scheduler(
        sp,
        "run the grid on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786; "
        "needs smcgen[dask]): the same results as a local run",
    )
    sp.set_defaults(func=_cmd_sampled)

    r = sub.add_parser("paper", help="the paper's case study: figures 2-5 and metrics into reports/paper_case/")
    opt.add_robot(r, "Table A")
    opt.add_W(r, "a user-given W (w1,w2) reported beside the published W = [1, 3] (default: none)")
    opt.add_dt(r)
    opt.add_T(r)
    opt.add_t0(r)
    opt.add_engine(r, ("c", "python"), "c: the compiled generated library; python: the independent reference")
    r.add_argument(
        "--encoder",
        action="store_true",
        help="also an encoder-only section per W: the sampled loop on MuJoCo with ideal sensors, with q from "
        "the robot's [sensors] encoder (else 16 and 12 bits) through the generated estimator, and differencing",
    )
    opt.add_out(r, "report folder (created or replaced)", default="reports/paper_case")
    r.set_defaults(func=_cmd_paper)


def _add_identification(sub: Any) -> None:
    e = sub.add_parser("excite", help="an excitation trajectory (Fourier series) for identification")
    opt.add_robot(e, required=True, help="robot file")
    opt.add_out(e, "CSV file to write")
    e.add_argument("--qlim", default=1.5, help="largest |q - q0| per joint [rad] (one value: all)")
    e.add_argument("--qd-max", dest="qd_max", default=2.0, help="largest |qd| per joint [rad/s]")
    e.add_argument("--q0", default=None, help="centre of the motion per joint [rad] (default 0)")
    opt.add_T(e, "period and duration [s]")
    opt.add_dt(e, "sample step of the trajectory [s]")
    e.add_argument("--harmonics", type=int_in("--harmonics", 1, 20), default=4, help="harmonics of 1/T")
    opt.add_seed(e, 2**31, "seed of the phases")
    e.set_defaults(func=_cmd_excite)
    i = sub.add_parser("identify", help="base parameters from a log (weighted least squares) -> a robot file")
    opt.add_robot(i, required=True, help="geometry (l, offset, sense, g, gx) and prior values")
    i.add_argument(
        "--lateral",
        choices=("auto", "on", "off"),
        default="auto",
        help="identify the first moments across the links, m lcy (auto: when the prior has lcy != 0)",
    )
    i.add_argument("--log", required=True, help="CSV: t, q1..qn, tau1..taun [, dq1..dqn, ddq1..ddqn]")
    opt.add_out(i, "robot file to write")
    i.add_argument("--figure", default=None, help="measured vs predicted torque (default: OUT with .png)")
    opt.add_log_reading(i, _TORQUE_HELP, "Savitzky-Golay window [s] (zero-phase derivative filter)")
    i.set_defaults(func=_cmd_identify)
    pr = sub.add_parser("predict", help="torques a robot file's [nominal] model predicts on a log")
    opt.add_robot(pr, required=True, help="robot file")
    pr.add_argument("--log", required=True, help="CSV: t, q1..qn [, dq, ddq] [, tau1..taun for the RMS error]")
    opt.add_out(pr, "CSV file to write")
    opt.add_log_reading(pr, "how the log's torques pair with its samples, as for identify")
    pr.set_defaults(func=_cmd_predict)


def _add_importers(sub: Any) -> None:
    from .model.urdf import AXIS_TOL

    u = sub.add_parser("import-urdf", help="robot file (TOML) of a URDF's planar chain of revolute joints")
    u.add_argument("urdf", metavar="ROBOT.urdf")
    opt.add_out(u, "robot file to write", metavar="ROBOT.toml")
    u.add_argument("--base", help="first link of the chain (default: the URDF's root link)")
    u.add_argument("--tip", help="last link of the chain (default: where the only chain of moving joints ends)")
    u.add_argument(
        "--gravity",
        type=number_list("--gravity", 3),
        default=(0.0, 0.0, -9.81),
        metavar="GX,GY,GZ",
        help="gravity in the URDF root frame [m/s^2]",
    )
    opt.add_axis_tol(u, AXIS_TOL, "largest sine of the angle between joint axes that counts as parallel")
    opt.add_name(u, "the URDF's")
    u.add_argument(
        "--settling",
        type=number("--settling", positive=True),
        default=0.5,
        help="settling time [s] the gains are designed for (default 0.5: "
        "the stiffer surface keeps the error of a 1 kHz sampled loop within 2e-3 rad on the arms tried)",
    )
    opt.add_uncertainty(u, "uncertainty W is designed for, as for smcgen design", default="m=20%,I=20%")
    u.add_argument(
        "--disturbance-fraction",
        type=number("--disturbance-fraction", nonneg=True),
        default=0.1,
        help="disturbance bound as a fraction of each joint's gravity (else effort-limit) torque",
    )
    u.add_argument(
        "--no-design",
        action="store_true",
        help="write placeholder gains (alpha = 2, W = 1) and no [case] instead of designing them",
    )
    u.set_defaults(func=_cmd_import_urdf)
    e = sub.add_parser("export-mjcf", help="the robot file's chain as a MuJoCo MJCF model (needs smcgen[mujoco])")
    opt.add_robot(e, required=True, help="robot file")
    e.add_argument("--table", choices=("actual", "nominal"), default="actual", help="which chain to export")
    opt.add_dt(e, "the model's option timestep [s]", flag="--timestep")
    opt.add_out(e, "MJCF file to write", metavar="R.xml")
    e.set_defaults(func=_cmd_export_mjcf)
    i = sub.add_parser(
        "import-mjcf", help="robot file (TOML) of an MJCF file's planar chain of actuated hinges (needs smcgen[mujoco])"
    )
    i.add_argument("file", metavar="FILE.xml")
    opt.add_out(i, "robot file to write", metavar="R.toml")
    opt.add_name(i, "the MJCF model's name")
    opt.add_axis_tol(i, 1e-06, "largest sine of the angle between joint axes that counts as parallel")
    i.set_defaults(func=_cmd_import_mjcf)


def _build_parser() -> _Parser:
    from . import __version__
    from .codegen.limits import MAX_N

    p = _Parser(prog="smcgen", description="Dynamic sliding mode controller generator for planar n-link arms.")
    p.add_argument("--version", action="version", version=f"smcgen {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    d = sub.add_parser("derive", help="print the symbolic H, M, G of an n-link chain")
    opt.add_n(d, DERIVE_MAX_N, f"number of links (1 ... {DERIVE_MAX_N})", required=True)
    d.add_argument("--format", default="text", choices=("text", "latex", "json"), help="output form")
    d.set_defaults(func=_cmd_derive)
    lk = sub.add_parser("links", help="print the number of links of a robot file (what make uses when N= is not given)")
    lk.add_argument("file", metavar="FILE.toml", help="robot TOML file")
    lk.set_defaults(func=_cmd_links)
    _add_generate(sub, MAX_N)
    _add_simulate(sub, MAX_N)
    _add_design(sub)
    _add_studies(sub)
    _add_identification(sub)
    _add_importers(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``smcgen`` console script."""
    parser = _build_parser()
    try:
        args = parser.parse_args(
            opt.attach_negative_values(sys.argv[1:] if argv is None else list(argv), opt.value_options(parser))
        )
        if not getattr(args, "func", None):
            raise UsageError("missing command (try: smcgen --help)")
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = opt.show_warning
            return int(args.func(args) or 0)
    except (UsageError, RobotError) as exc:
        print(f"smcgen: error: {opt.one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcgen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # a bug or an environment problem: one line, no traceback
        from .sim.csim import CEngineError

        if isinstance(exc, CEngineError):
            print(f"smcgen: error: C engine: {opt.one_line(exc)}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"smcgen: error: {where}{exc.strerror or opt.one_line(exc)}", file=sys.stderr)
            return 2
        if os.environ.get("SMCGEN_DEBUG"):
            raise
        print(
            f"smcgen: internal error: {exc.__class__.__name__}: {opt.one_line(exc)} "
            "(SMCGEN_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
