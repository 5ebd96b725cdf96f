"""``smcgen generate``: the options checked against the robot file, then one generation.

:func:`generate_command` resolves a :class:`GenerateRequest` (the command's options: robot
file, n, the laws, readings, protections and estimators compiled in, the library's name) into
a :class:`~derive.codegen.config.GenerateConfig`, generates the library and returns a
:class:`GenerateReport` whose :meth:`~GenerateReport.render` is the line the command prints.
Bad input raises :class:`~derive.usage.UsageError` before anything is written.
"""

from __future__ import annotations

import dataclasses
import os
import shlex
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..model.laws import CONTROL_LAWS, SWITCHING_READINGS
from ..model.robotfile import load_robot
from ..model.spec import RobotSpec
from ..model.validate import RobotError, check_usable
from ..usage import UsageError, check_out, choice_list
from . import render
from .config import ConfigError, GenerateConfig, default_robot, valid_prefix
from .controller import PROTECTIONS
from .estimator import ESTIMATORS
from .limits import MAX_N

__all__ = ["GenerateRequest", "GenerateReport", "generate_command", "warn_if_not_float_usable", "PROGRESS_MIN_N"]


def _compiled_in(value: str | None, choices: tuple[str, ...], flag: str) -> tuple[str, ...]:
    """The entries of ``choices`` an option such as ``--protections`` names: all of them when
    it is not given, none for ``none``, else its comma-separated list (checked)."""
    if value is None:
        return choices
    if value.strip() == "none":
        return ()
    return choice_list(value, choices, flag)


@dataclass(frozen=True)
class GenerateRequest:
    """``smcgen generate``'s options as parsed (None: not given)."""

    out: str = "generated"
    n: int | None = None
    robot: str | None = None
    specialize: str | None = None
    law: str | None = None
    laws: str | None = None
    readings: str | None = None
    protections: str | None = None
    estimators: str | None = None
    prefix: str | None = None
    no_fold: bool = False


@dataclass(frozen=True)
class GenerateReport:
    """What one generation wrote: the folder, n, the robot's name, whether its model was baked in."""

    target: Path
    n: int
    robot_name: str
    specialized: bool

    def render(self) -> str:
        """The line the command prints."""
        baked = ", its nominal model baked into the controller kernels" if self.specialized else ""
        return f"smcgen: wrote {self.target}/ (n = {self.n}, robot '{self.robot_name}'{baked})\n"


def warn_if_not_float_usable(robot: RobotSpec) -> None:
    """Emitted libraries build with SMC_REAL_FLOAT too: say so when the robot fails the float rule."""
    for which in ("nominal", "actual"):
        try:
            check_usable(getattr(robot, which), "float", f"[{which}] ")
        except RobotError as exc:
            warnings.warn(f"for SMC_REAL_FLOAT builds of this library: {exc}", stacklevel=2)
            return


PROGRESS_MIN_N = 4


def _stage_printer() -> Callable[[str], None]:
    """A progress callback for long generations: one stderr line per stage, with the time
    since the start (lines also when stderr is not a terminal)."""
    t0 = time.monotonic()

    def stage(what: str) -> None:
        print(f"smcgen generate: {what} ({time.monotonic() - t0:.1f} s)", file=sys.stderr, flush=True)

    return stage


def _shown(path: str) -> str:
    """A path for a generated file's text: as given when relative, else its name (no absolute
    paths in generated output)."""
    return path if not os.path.isabs(path) else os.path.basename(path)


def _command_line(args: GenerateRequest, n: int) -> str:
    """The exact ``smcgen generate`` command of these options (recorded in the generated README)."""
    parts: list[str] = ["smcgen", "generate", "--n", str(n)]
    for flag, val in (("--robot", args.robot), ("--specialize", args.specialize)):
        if val is not None:
            parts += [flag, _shown(val)]
    for flag, val in (
        ("--law", args.law),
        ("--laws", args.laws),
        ("--readings", args.readings),
        ("--protections", args.protections),
        ("--prefix", args.prefix),
    ):
        if val is not None:
            parts += [flag, val]
    if args.no_fold:
        parts.append("--no-fold")
    parts += ["--out", _shown(args.out)]
    return " ".join(shlex.quote(p) for p in parts)


def generate_command(args: GenerateRequest) -> GenerateReport:
    """Check ``args`` against the robot file, generate the library into ``args.out``/nN/ (the
    stages on stderr from n = PROGRESS_MIN_N on) and return what was written."""
    n = args.n
    if args.specialize is not None and args.robot is not None:
        raise UsageError("--specialize FILE is also the robot file: give it alone, without --robot")
    path = args.specialize if args.specialize is not None else args.robot
    loaded = load_robot(path) if path is not None else None
    if loaded is not None and n is not None and loaded.n != n:
        raise UsageError(f"{loaded.source} describes n = {loaded.n} links but --n {n} was given")
    if n is None:
        if loaded is None:
            raise UsageError("give --n N or --robot FILE")
        n = loaded.n
        if n > MAX_N:
            raise UsageError(f"n must be in 1 ... {MAX_N}, got {n}")
    robot = loaded or default_robot(n)
    warn_if_not_float_usable(robot)
    laws: tuple[str, ...] = choice_list(args.laws, CONTROL_LAWS, "--laws") if args.laws else CONTROL_LAWS
    if args.law:
        if args.law not in CONTROL_LAWS:
            raise UsageError(f"unknown law {args.law!r} (choose from {', '.join(CONTROL_LAWS)})")
        robot = dataclasses.replace(robot, controller=dataclasses.replace(robot.controller, law=args.law))
    if robot.controller.law not in laws + ("adaptive",):
        raise UsageError(f"the default law {robot.controller.law!r} is not among --laws {','.join(laws)}")
    readings: tuple[str, ...] = (
        choice_list(args.readings, SWITCHING_READINGS, "--readings") if args.readings else SWITCHING_READINGS
    )
    protections = _compiled_in(args.protections, PROTECTIONS, "--protections")
    estimators = _compiled_in(args.estimators, ESTIMATORS, "--estimators")
    if robot.sensors is not None and estimators and robot.sensors.estimator not in estimators:
        raise UsageError(
            f"the robot's [sensors] estimator {robot.sensors.estimator!r} is not among --estimators "
            f"{','.join(estimators)}"
        )
    special = args.specialize is not None
    check_out(args.out, "folder")
    check_out(os.path.join(args.out, f"n{n}"), "folder")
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
        command=_command_line(args, n),
    )
    try:
        # render.generate looked up when called (a test stands in for the generation there)
        target = render.generate(config, Path(args.out), progress=_stage_printer() if n >= PROGRESS_MIN_N else None)
    except ConfigError as exc:  # what only the plan can check (e.g. the baked model's inertia)
        raise UsageError(str(exc)) from None
    return GenerateReport(target, n, robot.name, special)
