"""The command line's building blocks: the help formatter, the parser, the option builders.

Every option that several ``smcgen`` subcommands take is added by one function here, so that
its name, type, default and help exist once; the subcommands' parsers (``derive.cli``) call
them.  Values are converted when the command line is parsed (the converters of
:mod:`derive.usage`, which raise :class:`~derive.usage.UsageError`: one line, exit status 2).
Defaults are the typed values themselves, and ``--help`` shows them (:class:`DefaultsFormatter`).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from typing import Any

from .usage import UsageError, int_in, number, number_pair

__all__ = [
    "DefaultsFormatter",
    "Parser",
    "shown_default",
    "add_robot",
    "add_n",
    "add_out",
    "add_engine",
    "add_precision",
    "add_dt",
    "add_T",
    "add_t0",
    "add_seed",
    "add_W",
    "add_margin",
    "add_uncertainty",
    "add_encoder",
    "add_scheduler",
    "add_log_reading",
    "add_axis_tol",
    "add_name",
    "one_line",
    "show_warning",
    "value_options",
    "attach_negative_values",
    "cpus",
    "add_compiled",
]


def shown_default(value: object) -> str:
    """A default as ``--help`` shows it: numbers without a trailing ``.0``, tuples comma-joined."""
    if isinstance(value, (tuple, list)):
        return ",".join(shown_default(v) for v in value)
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return str(value)


class DefaultsFormatter(argparse.HelpFormatter):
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
        return f"{text} (default: {shown_default(action.default).replace('%', '%%')})"


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are :class:`UsageError` (one line, exit 2)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> Any:  # one line, exit 2
        raise UsageError(message)


# ---------------------------------------------------------------------------------------
# option builders: one per option family
# ---------------------------------------------------------------------------------------
Sub = argparse.ArgumentParser


def add_robot(p: Sub, default: str | None = None, *, required: bool = False, help: str | None = None) -> None:
    """``--robot R.toml``: the robot file (``default`` says what runs without one)."""
    text = help or ("robot TOML file" + (f" (default: {default})" if default else ""))
    p.add_argument("--robot", required=required, metavar="R.toml" if required else None, help=text)


def add_n(p: Sub, hi: int, help: str, *, required: bool = False) -> None:
    """``--n N``: the number of links, an integer in 1 ... ``hi``."""
    p.add_argument("--n", required=required, type=int_in("n", 1, hi), help=help)


def add_out(p: Sub, help: str, default: str | None = None, metavar: str | None = None) -> None:
    """``--out``: what the command writes (required unless it has a default)."""
    p.add_argument("--out", required=default is None, default=default, metavar=metavar, help=help)


def add_engine(p: Sub, choices: tuple[str, ...], help: str, default: str | None = "c") -> None:
    """``--engine``: which simulation runs the closed loop."""
    p.add_argument("--engine", choices=choices, default=default, help=help)


def add_precision(p: Sub) -> None:
    """``--precision double|float``: the C engine's scalar type."""
    p.add_argument("--precision", choices=("double", "float"), default="double", help="C engine scalar type")


def add_dt(p: Sub, help: str = "fixed RK4 step [s]", default: float = 0.001, flag: str = "--dt") -> None:
    """``--dt`` (or ``flag``): a step [s] > 0."""
    p.add_argument(flag, type=number(flag, positive=True), default=default, help=help)


def add_T(p: Sub, help: str = "duration [s]", default: float = 10.0, *, nonneg: bool = False) -> None:
    """``--T``: a duration [s], > 0 (``>= 0`` with ``nonneg``)."""
    p.add_argument("--T", type=number("--T", positive=not nonneg, nonneg=nonneg), default=default, help=help)


def add_t0(p: Sub) -> None:
    """``--t0``: the start time [s]."""
    p.add_argument(
        "--t0", type=number("--t0"), default=0.0, help="start time [s] (default 0; the paper's first sample is 0.01)"
    )


def add_seed(p: Sub, hi: int, help: str) -> None:
    """``--seed``: an integer in 0 ... ``hi``, default 0."""
    p.add_argument("--seed", type=int_in("--seed", 0, hi), default=0, help=help)


def add_W(p: Sub, help: str) -> None:
    """``--W w1,w2,...``: switching weights (checked against n by the command)."""
    p.add_argument("--W", help=help)


def add_margin(p: Sub, help: str) -> None:
    """``--margin``: a factor >= 1 on a bound."""
    p.add_argument("--margin", type=number("--margin", positive=True, at_least=1.0), default=1.2, help=help)


def add_uncertainty(p: Sub, help: str, default: str | None = None) -> None:
    """``--uncertainty NAME=VALUE[%],...``: the box around the nominal model (parsed by
    :func:`derive.usage.parse_uncertainty`)."""
    p.add_argument("--uncertainty", default=default, help=help)


def add_encoder(p: Sub, estimator_help: str) -> None:
    """``--sensor encoder`` and its counts, delay and estimator (the studies on MuJoCo)."""
    p.add_argument(
        "--sensor",
        choices=("encoder",),
        help="--engine mujoco: encoder-only runs (q from the encoder alone, q', q'' from --estimator)",
    )
    p.add_argument("--counts-per-rev", help="--sensor encoder: counts per revolution (default: [sensors])")
    p.add_argument("--delay", help="--sensor encoder: delay in samples (default: [sensors] delay_samples, else 0)")
    p.add_argument("--estimator", help=estimator_help)


def add_scheduler(p: Sub, help: str) -> None:
    """``--scheduler ADDRESS``: a Dask cluster to run on."""
    p.add_argument("--scheduler", metavar="ADDRESS", help=help)


def add_log_reading(p: Sub, torque_help: str, window_help: str = "Savitzky-Golay window [s]") -> None:
    """``--window`` and ``--torque``: how identify and predict read a log."""
    p.add_argument("--window", type=number("--window", positive=True), default=0.2, help=window_help)
    p.add_argument("--torque", choices=("held", "sampled"), default="held", help=torque_help)


def add_axis_tol(p: Sub, default: float, help: str) -> None:
    """``--axis-tol``: the largest sine of the angle between joint axes that counts as parallel."""
    p.add_argument("--axis-tol", type=number("--axis-tol", positive=True), default=default, help=help)


def add_name(p: Sub, source: str) -> None:
    """``--name``: the robot name of an imported file."""
    p.add_argument("--name", help=f"robot name (default: {source}, made a valid one)")


def add_compiled(p: Sub) -> None:
    """``generate``'s selection of what is compiled in (laws, readings, protections, estimators), the
    library's name, ``--specialize`` and ``--no-fold``."""
    p.add_argument(
        "--law",
        help="default law in PARAMS_DEFAULT: dsmc, smc-sgn, smc-sat, smc-tanh, ct (default: the "
        "robot file's, else dsmc)",
    )
    p.add_argument("--laws", help="laws compiled in, comma-separated (default: all)")
    p.add_argument(
        "--readings",
        help="switching readings of dsmc compiled in, comma-separated: lyapunov, paper-literal, step3 (default: all)",
    )
    p.add_argument(
        "--protections",
        help="protections compiled into the step, comma-separated: tau_max, "
        "z_max, freeze, or 'none' (default: all); one left out costs nothing "
        "at run time and its parameter must be 0",
    )
    p.add_argument(
        "--estimators",
        help="state estimators compiled in (smcN_estimate), comma-separated: eso, "
        "red, or 'none' (default: all; docs/estimator.md)",
    )
    p.add_argument(
        "--prefix",
        metavar="NAME",
        help="library name: files NAME.h/.c, symbols NAME_*, macros NAME_* (default: smcN); "
        "two libraries of one n with different names link into one program",
    )
    p.add_argument(
        "--specialize",
        metavar="FILE.toml",
        help="bake FILE's nominal model into the controller kernels (faster, smaller; the C "
        "params then accept only that model); FILE is also the robot file",
    )
    p.add_argument(
        "--no-fold",
        action="store_true",
        help="keep every chain term a runtime input; by default a field with a default (gx, lcy, "
        "offset, sense, ...) that the robot's nominal and actual chains hold everywhere is "
        "folded into constants (smaller, faster kernels) and the C API then refuses any other "
        "value in it (SMC_E_FOLDED)",
    )


def add_gains(p: Sub) -> None:
    """``--switching``, ``--law`` and the gains that override the robot file's (c, phi, k1, k3, W, alpha)."""
    from .model.laws import CONTROL_LAWS, SWITCHING_READINGS

    p.add_argument("--switching", choices=SWITCHING_READINGS, help="reading of tau_sw (default: the robot file's)")
    p.add_argument(
        "--law",
        choices=CONTROL_LAWS + ("adaptive",),
        help="dsmc (paper), smc-sgn / smc-sat / smc-tanh (conventional, eqs. 5-6), ct (computed torque),"
        " sta (super-twisting), adaptive (Slotine-Li, --engine c or python); default: the robot file's",
    )
    p.add_argument("--c", help="slope c of the conventional surface S = e' + c e (default: alpha)")
    p.add_argument("--phi", help="boundary layer of smc-sat / smc-tanh (default 0.05)")
    p.add_argument(
        "--k1",
        help="super-twisting gain k1 of -k1 |S|^1/2 sgn S (default: the robot file's, else 1.5 sqrt(W / 1.1)); W is k2",
    )
    p.add_argument("--k3", help="super-twisting linear gain k3 of -k3 S (generalised form; default 0)")
    add_W(p, "switching weights w1,w2,... or one value for every joint (default: the robot file's)")
    p.add_argument(
        "--alpha",
        help="surface eigenvalues a1,a2,... or one value for every joint: Kv = 2a, Kp = a^2 "
        "(default: the robot file's)",
    )


def add_sensing(p: Sub) -> None:
    """The sampled loop's plant, sensor, estimator, noise and log (``simulate --engine mujoco``,
    ``--sensor encoder``); None: not given (each is refused with an engine that has no use for it)."""
    p.add_argument(
        "--plant",
        metavar="FILE.xml|FILE.urdf",
        help="mujoco: the plant MuJoCo loads (default: the robot file's [actual] chain exported); a URDF "
        "gets the rotor inertia of its Drake transmission tags as joint armature (MuJoCo's reader drops it)",
    )
    p.add_argument(
        "--log",
        metavar="LOG.csv",
        help="mujoco (python, c: with --sensor encoder): also write the log a robot would record (t, q as "
        "the sensor reports it, tau as commanded, held), the format smcgen identify --torque held reads",
    )
    p.add_argument(
        "--plant-raw",
        action="store_true",
        default=None,
        help="mujoco: load the --plant URDF exactly as MuJoCo reads it (no armature added)",
    )
    p.add_argument(
        "--substeps", help="mujoco (python, c: with --sensor encoder): RK4 steps per control sample (default 1)"
    )
    p.add_argument(
        "--sensor",
        choices=("ideal", "encoder"),
        help="mujoco: what the controller sees (default ideal); python, c: encoder runs the sampled loop on "
        "the RK4 of the [actual] chain (docs/estimator.md)",
    )
    p.add_argument(
        "--counts-per-rev",
        help="--sensor encoder: encoder counts per revolution, per joint or one for all "
        "(default: the robot's [sensors] counts_per_rev)",
    )
    p.add_argument(
        "--delay",
        help="mujoco, --sensor encoder: measurement delay in samples (default: the robot's [sensors] "
        "delay_samples with --sensor encoder, else 0)",
    )
    p.add_argument(
        "--estimator",
        help="--sensor encoder: q', q'' from the generated C estimator eso or red (smcN_estimate; its numpy "
        "reference on --engine python), or none (backward differences); default: the robot's [sensors] "
        "estimator and gains, else eso with design's gains (docs/estimator.md)",
    )
    p.add_argument(
        "--signal",
        choices=("exact", "difference", "velocity"),
        help="mujoco: q' and q'' exact from the plant, backward differences of the measured q, or a "
        "velocity sensor whose difference is low-passed at --filter-hz (default: exact for the "
        "ideal sensor, difference for the encoder)",
    )
    p.add_argument(
        "--filter-hz",
        help="mujoco, --signal velocity: cutoff of the acceleration's first-order low-pass [Hz] (default 0: none)",
    )
    p.add_argument("--noise-qd", help="mujoco: standard deviation of the velocity noise [rad/s] (default 0)")
    p.add_argument("--noise-qdd", help="mujoco: standard deviation of the acceleration noise [rad/s^2] (default 0)")
    p.add_argument("--seed", help="mujoco: seed of the sensor noise (default 0)")


def add_settling(p: Sub) -> None:
    """``--settling`` and its band (``--band`` or ``--band-pct``): the settling requirement alpha is designed for."""
    p.add_argument(
        "--settling",
        type=number("--settling", positive=True),
        help="required settling time [s]; computes alpha (default: keep the file's)",
    )
    p.add_argument("--band", type=number("--band", positive=True), help="settling band [rad] (default 0.005)")
    p.add_argument(
        "--band-pct", type=number("--band-pct", positive=True), help="settling band as a percentage of |e(t0)|"
    )


def add_disturbance_bound(p: Sub) -> None:
    """``--disturbance`` and the bounds ``--d-max``, ``--d-rate`` the sliding condition is evaluated with."""
    p.add_argument(
        "--disturbance",
        choices=("bound", "case"),
        default="bound",
        help="bound: worst case |d| <= d_max, |d'| <= d_rate; case: the case's d(t)",
    )
    p.add_argument("--d-max", help="disturbance bound per joint [N m] (default: the case's amplitude)")
    p.add_argument("--d-rate", help="bound on the disturbance's rate [N m/s] (default: amplitude x omega)")


def add_disturbance_box(p: Sub) -> None:
    """The Monte Carlo study's disturbance box: sine amplitude and frequency, step size and time."""
    p.add_argument(
        "--d-max",
        type=number("--d-max", nonneg=True),
        help="sine disturbance amplitude range [0, D] per joint [N m] (default: 0.5 for the "
        "paper's arm, else the largest of the robot's scaled case's D)",
    )
    p.add_argument(
        "--d-omega",
        type=number_pair("--d-omega"),
        default=(1.5707963267948966, 6.283185307179586),
        help="its frequency range [rad/s]",
    )
    p.add_argument(
        "--d-step",
        type=number("--d-step", nonneg=True),
        help="step disturbance range [-S, S] per joint [N m] (default: 0.4 x the --d-max "
        "default: 0.2 for the paper's arm)",
    )
    p.add_argument("--t-step", type=number_pair("--t-step"), default=(2.0, 8.0), help="range of the step's time [s]")


# ---------------------------------------------------------------------------------------
# what the parser needs around argparse: negative list values, one-line warnings, CPUs
# ---------------------------------------------------------------------------------------
def one_line(exc: BaseException) -> str:
    """An exception's text on one line (its class name when it has none)."""
    return " ".join(str(exc).split()) or exc.__class__.__name__


def show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """Warnings as one line on stderr, like errors (no category, no internal path)."""
    print(
        "smcgen: warning: "
        + (one_line(message) if isinstance(message, BaseException) else " ".join(str(message).split())),
        file=sys.stderr if file is None else file,
    )


NEGATIVE_VALUE = re.compile(r"-\.?\d")


def value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings (of the parser and its subcommands) that take one value."""
    out: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= value_options(sub)
        elif action.option_strings and action.nargs is None and isinstance(action, argparse._StoreAction):
            out |= set(action.option_strings)
    return out


def attach_negative_values(argv: Sequence[str], value_options: set[str]) -> list[str]:
    """``--W -1,2`` -> ``--W=-1,2``: argparse takes a value starting with '-' for an option
    unless it is a single number, so a list with a negative first entry would be misread."""
    out: list[str] = []
    for tok in argv:
        if out and out[-1] in value_options and NEGATIVE_VALUE.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def cpus() -> int:
    """CPUs this process may run on (its affinity mask; os.cpu_count() where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)
