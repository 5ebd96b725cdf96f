"""What to generate and where it came from: :class:`GenerateConfig` (n, robot, laws, readings,
protections, estimators, name), its checks (:class:`ConfigError`, :func:`valid_prefix`), the
default robot, and the provenance every emitted file carries: :func:`input_hash` over
:func:`provenance_files` (collected, not listed), the banner and the way to regenerate.

The first stage of the generator (config -> :mod:`~derive.codegen.plan` ->
:mod:`~derive.codegen.cleanup` -> :mod:`~derive.codegen.render`); it imports none of the others.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from .. import __version__
from ..model.chain import PlanarChain
from ..model.spec import CONTROL_LAWS, SWITCHING_READINGS, ControllerSpec, RobotSpec
from ..resources import PACKAGE, RUNTIME, TEMPLATES
from .controller import PROTECTIONS
from .estimator import ESTIMATORS
from .plant import foldable_rows

__all__ = [
    "GenerateConfig",
    "ConfigError",
    "default_robot",
    "valid_prefix",
    "provenance_files",
    "input_hash",
    "regenerate_hint",
    "option_parts",
    "banner",
    "RUNTIME_FILES",
]

#: the runtime files every generated folder ships, copied as they are from runtime_c/
RUNTIME_FILES = ("smc_runtime.h", "smc_runtime.c")


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate.

    Parameters
    ----------
    n : int
        Number of links, 1 ... MAX_N.
    robot : RobotSpec
        Defaults baked into ``{P}PARAMS_DEFAULT`` / ``{P}PLANT_DEFAULT`` (runtime inputs
        stay inputs: one library serves every arm with n links).
    readings : tuple of str
        Switching readings of the dynamic sliding mode compiled in.
    laws : tuple of str
        Control laws compiled in (``ct`` reuses the dsmc/lyapunov kernels).
    specialize : bool
        Bake ``robot.nominal`` into the controller kernels (``smcgen generate --specialize``):
        CasADi folds the constants, and the API then accepts only that model in
        ``params.model`` (``SMC_E_SPECIALIZED`` otherwise).  Gains, W and the laws stay
        runtime inputs; so does the plant of the simulation.
    name : str or None
        The library's name (``--prefix``): file stem, symbol prefix ``{name}_`` and macro prefix
        ``{NAME}_``; ``smc{n}`` when None.  Two libraries of different names link into one
        program.
    protections : tuple of str
        The protections (:data:`~derive.codegen.controller.PROTECTIONS`) compiled into the
        controller step; one left out costs nothing at run time and its parameter must be 0.
    estimators : tuple of str
        The state estimators of :data:`~derive.codegen.estimator.ESTIMATORS` compiled in
        (``smcN_estimate``; none: no estimator API).
    fold : bool
        Fold defaulted terms (``smcgen generate`` without ``--no-fold``): every row of
        :data:`~derive.model.chain.PARAM_LAYOUT` with a default that the robot's nominal and
        actual chains both hold everywhere becomes constants in every kernel
        (:func:`~derive.codegen.plant.foldable_rows`); ``smcN_chain`` keeps the field, and the
        API refuses any other value in it with ``SMC_E_FOLDED``.  False keeps every term a
        runtime input.
    """

    n: int
    robot: RobotSpec
    readings: tuple[str, ...] = SWITCHING_READINGS
    laws: tuple[str, ...] = CONTROL_LAWS
    specialize: bool = False
    name: str | None = None
    protections: tuple[str, ...] = PROTECTIONS
    fold: bool = True
    estimators: tuple[str, ...] = ESTIMATORS
    #: the exact command that made this output (``smcgen generate`` records it), written into the
    #: generated README and banners as the way to regenerate; None: described from the options
    command: str | None = None
    #: (gravity, lateral) of the adaptive law's base set; None: those of the nominal chain.  The
    #: engines' library takes (True, False), a set that holds every chain with lcy = 0 (the
    #: beta_1 column is zero without gravity)
    adaptive_flags: tuple[bool, bool] | None = None

    @property
    def folded(self) -> tuple[str, ...]:
        """The PARAM_LAYOUT rows folded into constants (empty without ``fold``)."""
        return foldable_rows(self.robot.nominal, self.robot.actual) if self.fold else ()

    @property
    def prefix(self) -> str:
        return f"{self.stem}_"

    @property
    def stem(self) -> str:
        return self.name if self.name else f"smc{self.n}"


class ConfigError(ValueError):
    """A generation request that cannot be honoured (bad n, default law not compiled in, ...)."""


_PREFIX_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")
# names the shared runtime (smc_runtime.h: smc_*, SMC_*) or C itself could collide with
_RESERVED = {"smc", "casadi"}


def valid_prefix(name: str) -> str:
    """``name`` if it can prefix a generated library's symbols, else ConfigError.

    A C identifier of 1 ... 31 characters starting with a letter, not ending in ``_``, and not
    ``smc`` or ``casadi`` (the shared runtime's ``smc_*`` and CasADi's ``casadi_*``)."""
    if not isinstance(name, str) or not _PREFIX_RE.fullmatch(name) or name.endswith("_") or name.lower() in _RESERVED:
        raise ConfigError(
            f"--prefix must be a C identifier of 1 to 31 letters, digits or '_' that starts with a "
            f"letter, does not end in '_' and is not 'smc' or 'casadi', got {name!r}"
        )
    return name


def default_robot(n: int) -> RobotSpec:
    """The paper's robot for n = 2; n uniform slender rods (g = 0) otherwise."""
    if n == 2:
        return RobotSpec.paper()
    chain = PlanarChain.uniform(n)
    return RobotSpec(f"uniform_{n}link", chain, chain, ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n))


def provenance_files() -> list[tuple[str, Path]]:
    """Every file whose content can change what ``generate`` writes, collected (never listed by
    hand): each Python module of the installed package, each template, each runtime file.

    Returns
    -------
    list of (str, pathlib.Path)
        ``(name, path)`` in a stable order; ``name`` is the path relative to its root with the
        root's tag (``derive/``, ``templates/``, ``runtime_c/``), so no two entries share one.
    """
    out = [
        (f"derive/{p.relative_to(PACKAGE).as_posix()}", p)
        for p in sorted(PACKAGE.rglob("*.py"))
        if p.relative_to(PACKAGE).parts[0] != "_data"
    ]
    out += [(f"templates/{p.name}", p) for p in sorted(TEMPLATES.glob("*.j2"))]
    # the runtime as it ships (the top-level C files; the wheel carries no more)
    out += [(f"runtime_c/{p.name}", p) for p in sorted(RUNTIME.glob("*")) if p.suffix in (".c", ".h")]
    return out


def input_hash(config: GenerateConfig) -> str:
    """sha256 over everything that determines the output (no paths, no times): the configuration
    and the content of every file of :func:`provenance_files`."""
    h = hashlib.sha256()
    blob = {
        "generator": __version__,
        "casadi": ca.__version__,
        "n": config.n,
        "readings": list(config.readings),
        "laws": list(config.laws),
        "specialize": config.specialize,
        "name": config.stem,
        "protections": list(config.protections),
        "fold": config.fold,
        "estimators": list(config.estimators),
        **({"adaptive_flags": list(config.adaptive_flags)} if config.adaptive_flags is not None else {}),
        "sensors": None if config.robot.sensors is None else config.robot.sensors.as_dict(),
        **({"command": config.command} if config.command and option_parts(config) else {}),
        "robot": {
            "name": config.robot.name,
            "nominal": config.robot.nominal.as_dict(),
            "actual": config.robot.actual.as_dict(),
            "controller": config.robot.controller.as_dict(),
        },
    }
    h.update(json.dumps(blob, sort_keys=True).encode())
    for name, path in provenance_files():
        data = path.read_bytes()
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def regenerate_hint(config: GenerateConfig) -> str:
    """How to regenerate this output: ``make generate N=n`` for the defaults, else the command
    that made it (``config.command``) or, without one, the options."""
    parts = option_parts(config)
    if not parts:
        return f"`make generate N={config.n}`"
    if config.command and "*/" not in config.command and "-->" not in config.command and "`" not in config.command:
        return f"`{config.command}`"  # (a command that would end a C or HTML comment is described instead)
    return f"`smcgen generate --n {config.n}` and the options that made it ({'; '.join(parts)})"


def option_parts(config: GenerateConfig) -> list[str]:
    """What differs from ``make generate N=n``'s defaults, in words (empty: nothing)."""
    parts = []
    if config.robot != default_robot(config.n):
        parts.append(f"robot '{config.robot.name}'")
    if config.specialize:
        parts.append("--specialize")
    if tuple(config.laws) != CONTROL_LAWS:
        parts.append(f"--laws {','.join(config.laws)}")
    if tuple(config.readings) != SWITCHING_READINGS:
        parts.append(f"--readings {','.join(config.readings)}")
    if config.name is not None:
        parts.append(f"--prefix {config.name}")
    if tuple(config.protections) != PROTECTIONS:
        parts.append(f"--protections {','.join(config.protections) or 'none'}")
    if not config.fold:
        parts.append("--no-fold")
    if tuple(config.estimators) != ESTIMATORS:
        parts.append(f"--estimators {','.join(config.estimators) or 'none'}")
    return parts


def banner(version: str, digest: str, what: str, regen: str) -> str:
    """The 'do not edit' banner at the top of every emitted C/C++ file (the command on a line
    of its own where the first line would pass 100 columns)."""
    first = f"/* Generated by smcgen {version} -- DO NOT EDIT; regenerate with {regen}."
    if len(first) > 100:
        first = f"/* Generated by smcgen {version} -- DO NOT EDIT; regenerate with\n *   {regen}."
    return f"{first}\n * {what}\n * inputs sha256: {digest} */"
