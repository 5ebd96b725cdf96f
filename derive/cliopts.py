"""The command line's building blocks: the help formatter, the parser, the option builders.

Every option that several ``smcgen`` subcommands take is added by one function here, so that
its name, type, default and help exist once; the subcommands' parsers (``derive.cli``) call
them.  Values are converted when the command line is parsed (the converters of
:mod:`derive.usage`, which raise :class:`~derive.usage.UsageError`: one line, exit status 2).
Defaults are the typed values themselves, and ``--help`` shows them (:class:`DefaultsFormatter`).
"""

from __future__ import annotations

import argparse
from typing import Any

from .usage import UsageError, int_in, number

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
    :func:`derive.cli.parse_uncertainty`)."""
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
