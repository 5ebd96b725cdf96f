"""Emit the embedded C library ``generated/n{N}/`` for one n.

Register first, emit later: :func:`plan` collects the CasADi Functions and the plain data
the templates need; :func:`render` runs CasADi's ``CodeGenerator`` once over all kernels,
makes its output strict-embedded clean (:func:`sanitize_casadi_c`) and renders one Jinja2
template per API file; :func:`generate` writes everything into a temporary folder next to
the target and swaps it in only when complete (:mod:`derive.atomic`).

Output is deterministic: no timestamps, no absolute paths, stable ordering, numbers printed
with ``repr``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import casadi as ca
import jinja2
import numpy as np

from .. import __version__
from ..atomic import write_files
from ..model.chain import (
    CONTROL_LAWS,
    FRICTION_WIDTH,
    PARAM_LAYOUT,
    SWITCHING_READINGS,
    ControllerSpec,
    PlanarChain,
    RobotSpec,
    param_count,
)
from ..model.dynamics import derive_dynamics
from ..resources import PACKAGE, RUNTIME, TEMPLATES
from . import laws_adaptive, stack_record
from .controller import PROTECTIONS, FunctionSpec, build_functions
from .coverage import step_prechecks
from .estimator import ESTIMATORS, estimator_context, estimator_kernels
from .layout import align_comments, format_guard
from .limits import MAX_N
from .plant import foldable_rows
from .regressor import regressor_kernel, regressor_theta

__all__ = [
    "GenerateConfig",
    "default_robot",
    "Plan",
    "plan",
    "render",
    "generate",
    "sanitize_casadi_c",
    "MAX_N",
    "valid_prefix",
    "PROTECTIONS",
]

RUNTIME_FILES = ("smc_runtime.h", "smc_runtime.c")
# (str | None keys: a kernel's law or reading may be None; looked up only where it is set)
_LAW_ENUM: dict[str | None, str] = {
    "dsmc": "SMC_LAW_DSMC",
    "smc-sgn": "SMC_LAW_SMC_SGN",
    "smc-sat": "SMC_LAW_SMC_SAT",
    "smc-tanh": "SMC_LAW_SMC_TANH",
    "ct": "SMC_LAW_CT",
    "sta": "SMC_LAW_STA",
}

_READING_ENUM: dict[str | None, str] = {
    "lyapunov": "SMC_SWITCHING_LYAPUNOV",
    "paper-literal": "SMC_SWITCHING_PAPER_LITERAL",
    "step3": "SMC_SWITCHING_STEP3",
}

# (API file, template) in emission order
_TEMPLATED = (
    ("{p}.h", "smc.h.j2"),
    ("{p}.c", "smc.c.j2"),
    ("example_main.c", "example_main.c.j2"),
    ("{p}.mk", "smc.mk.j2"),
    ("Makefile", "Makefile.j2"),
    ("CMakeLists.txt", "CMakeLists.txt.j2"),
    ("README.md", "README.md.j2"),
    (".gitignore", "gitignore.j2"),
)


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


@dataclass
class Plan:
    """Everything to emit for one n, collected before anything is written."""

    config: GenerateConfig
    functions: list[FunctionSpec] = field(default_factory=list)
    context: dict[str, Any] = field(default_factory=dict)


def _fmt(x: float) -> str:
    """C literal with full precision, wrapped for the float/double switch."""
    r = repr(float(x))
    if "e" not in r and "." not in r and "inf" not in r and "nan" not in r:
        r += ".0"
    return f"SMC_LIT({r})"


def _join(xs: Iterable[float]) -> str:
    return ", ".join(_fmt(x) for x in xs)


def wrap_list(text: str, col: int, close: str = "", width: int = 100, cont: str = "") -> str:
    """Items of a comma-separated C list (``"a, b, c"``) packed into lines of at most ``width``
    columns, the way clang-format packs an initialiser: the first line continues a line whose
    first ``col`` columns are written before, every further line starts at column ``col``.
    ``close`` follows the last item; ``cont`` ends each line but the last (``" \\"`` in a
    macro).  A template filter (``{{ values | wrap_list(col, " };") }}``)."""
    items = [it for it in text.split(", ") if it]
    lines: list[str] = []
    cur = ""
    for k, item in enumerate(items):
        piece = item + (close if k == len(items) - 1 else ",")
        cand = f"{cur} {piece}" if cur else piece
        if cur and col + len(cand) + len(cont) > width:
            lines.append(cur)
            cur = piece
        else:
            cur = cand
    lines.append(cur)
    return (cont + "\n" + " " * col).join(lines)


def _chain_ctx(c: PlanarChain) -> dict[str, Any]:
    return {"l": _join(c.l), "m": _join(c.m), "lc": _join(c.lc), "I": _join(c.I), "g": _fmt(c.g)}


def struct_param_count(n: int) -> int:
    """How many entries of the parameter layout the C chain struct carries: all of
    :data:`~derive.model.chain.PARAM_LAYOUT` (the general planar link included, folded rows
    too: the struct is the same for every library of n links)."""
    return param_count(n)


def _io_doc(f: ca.Function, which: str) -> str:
    if which == "in":
        items = [f"{f.name_in(i)}[{f.size1_in(i)}]" for i in range(f.n_in())]
    else:
        items = [f"{f.name_out(i)}[{f.size1_out(i)}]" for i in range(f.n_out())]
    return ", ".join(items)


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
        **({"command": config.command} if config.command and _option_parts(config) else {}),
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


# a PARAM_LAYOUT row's rule as documentation (the checks: _check_rows)
_RULE = {"pos": "> 0", "nonneg": ">= 0", "finite": "finite", "sign": "+1 or -1"}


def _chain_fields(n: int, PU: str, folded: Sequence[str] = ()) -> list[dict[str, Any]]:
    """``smcN_chain``'s fields, from :data:`~derive.model.chain.PARAM_LAYOUT`: declaration, offset
    in the kernels' flat vector ``p`` (None for a row ``folded`` into constants, which has no
    entry there), its default as a C literal, its validation rule and documentation."""
    out: list[dict[str, Any]] = []
    off = 0
    for name, per_joint, unit, meaning, rule, default in PARAM_LAYOUT:
        text = _RULE[rule]
        size = n if per_joint else 1
        is_folded = name in folded
        out.append(
            {
                "name": name,
                "per_joint": per_joint,
                "unit": unit,
                "meaning": meaning,
                "rule": text,
                "dims": f"[{PU}NQ]" if per_joint else "",
                "offset": None if is_folded else off,
                "size": size,
                "count": f"{PU}NQ" if per_joint else "1",
                "ptr": f"c->{name}" if per_joint else f"&c->{name}",
                "folded": is_folded,
                "has_default": default is not None,
                "rule_key": rule,
                "macro": _macro(name),
                "default": None if default is None else _fmt(default),
                "default_text": None if default is None else repr(float(default)),
            }
        )
        if not is_folded:
            off += size
    return out


# the validation rule of a PARAM_LAYOUT row -> the rule code of the generated check tables
_CHECK = {"pos": "CHK_POS", "nonneg": "CHK_NONNEG", "finite": "CHK_FINITE", "sign": "CHK_SIGN"}
# smcN_params' gains and limits (smc_real arrays of NQ) with their rules, in check order
_GAIN_CHECKS = (
    ("kp", "CHK_FINITE"),
    ("kv", "CHK_FINITE"),
    ("w", "CHK_NONNEG"),
    ("c", "CHK_FINITE"),
    ("phi", "CHK_NONNEG"),
    ("tau_max", "CHK_NONNEG"),
    ("z_max", "CHK_NONNEG"),
)


def _check_rows(
    chain_fields: Sequence[dict[str, Any]], P: str, PU: str, n: int, protections: Sequence[str], specialized: bool
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[str]]:
    """The rows of the two validation tables of ``smcN.c`` (one loop checks them, in order, and
    returns the first failure): ``chain`` for a ``smcN_chain`` (the rows not folded by their
    rule, then the folded ones equal to their default: ``SMC_E_PARAM``, then ``SMC_E_FOLDED``),
    ``params`` for ``smcN_params`` (the model's rows not folded, the gains and limits, the folded
    rows unless ``--specialize`` checks the whole model, then the protections not compiled in,
    which must be 0).  Each row: C offset expression, element count (a C expression), rule code.

    Rows next to each other in check order whose fields are adjacent in their struct and share
    one rule become one row (``l`` and ``m``, ``gx`` to ``offset``, ...): ``smcN_chain`` holds
    only ``smc_real`` and the gains are consecutive ``smc_real`` arrays, so there is no padding
    between them (``smcN.c`` asserts both at compile time).  A folded field's rule names its
    default by its index in the third list returned, the distinct defaults in order."""
    defaults = [
        lit for _, lit in sorted({(float(f["default_text"]), f["default"]) for f in chain_fields if f["folded"]})
    ]

    def row(off: str, count: str, size: int, pos: int, rule: str, block: str) -> dict[str, Any]:
        return {"off": off, "count": count, "size": size, "pos": pos, "rule": rule, "block": block}

    def rows(struct: str, member: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
        valid: list[dict[str, Any]] = []
        fold: list[dict[str, Any]] = []
        pos = 0
        for f in chain_fields:
            off = f"offsetof({struct}, {member}{f['name']})"
            if f["folded"]:
                rule = f"CHK_FOLDED + {defaults.index(f['default'])}"
                fold.append(row(off, f["count"], f["size"], pos, rule, "chain"))
            else:
                valid.append(row(off, f["count"], f["size"], pos, _CHECK[f["rule_key"]], "chain"))
            pos += f["size"]
        return valid, fold

    cv, cf = rows(f"{P}chain", "")
    pv, pf = rows(f"{P}params", "model.")
    gains = [row(f"offsetof({P}params, {g})", f"{PU}NQ", n, k * n, r, "gains") for k, (g, r) in enumerate(_GAIN_CHECKS)]
    off = [
        row(f"offsetof({P}params, {g})", f"{PU}NQ", n, _GAIN_POS[g] * n, "CHK_ZERO", "gains")
        for g in ("tau_max", "z_max")
        if g not in protections
    ]
    return _merged(cv + cf), _merged(pv + gains + ([] if specialized else pf) + off), defaults


# position of each gain array in smcN_params' run of consecutive smc_real arrays kp ... z_max
_GAIN_POS = {g: k for k, (g, _) in enumerate(_GAIN_CHECKS)}


def _runs(
    items: Sequence[dict[str, Any]],
    joins: Callable[[dict[str, Any], dict[str, Any]], bool],
    limit: int | None = None,
) -> list[dict[str, Any]]:
    """Items as runs: each item joins the run before it when ``joins(prev, item)`` holds for the
    run's last item ``prev`` (and the run's ``size`` stays within ``limit``).  A run is a copy of
    its first item with ``members`` (its items, in order) and, where the items have them,
    ``count`` (a C expression) and ``size`` summed over its items.  The one run builder of the
    emitted C: validation rows of one rule over adjacent fields (:func:`_merged`), the block
    copies of adjacent chain fields (:func:`_chain_runs`), and the block copy and the fix-up
    loops of ``pack_params`` (:func:`_pack_plan`)."""
    out: list[dict[str, Any]] = []
    for it in items:
        last = out[-1] if out else None
        if (
            last is not None
            and joins(last["members"][-1], it)
            and (limit is None or last["size"] + it["size"] <= limit)
        ):
            last["members"].append(it)
            if "count" in it:
                last["count"] = f"{last['count']} + {it['count']}"
            last["size"] += it["size"]
        else:
            out.append(dict(it, members=[it]))
    return out


def _merged(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Consecutive rows of one rule over adjacent fields of one block as one row (count <= 255)."""
    out = _runs(
        rows,
        lambda prev, r: (
            prev["rule"] == r["rule"] and prev["block"] == r["block"] and prev["pos"] + prev["size"] == r["pos"]
        ),
        limit=255,
    )
    if any(r["size"] > 255 for r in out):
        raise AssertionError("a validation row holds more than 255 elements")
    return out


def _chain_values(c: PlanarChain) -> list[dict[str, Any]]:
    """The chain's values per PARAM_LAYOUT field, as C literals (``{...}`` lists for arrays)."""
    out: list[dict[str, Any]] = []
    for name, per_joint, *_ in PARAM_LAYOUT:
        v = getattr(c, name)
        out.append({"name": name, "per_joint": per_joint, "value": _join(v) if per_joint else _fmt(v)})
    return out


def _macro(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]", "_", name).upper()


def _kernel_io(specs: Sequence[FunctionSpec], PU: str) -> dict[str, Any]:
    """Index macros of every kernel kind's inputs and outputs, from the CasADi Functions'
    ``name_in``/``name_out`` (one source of the argument order).  Every kernel of one kind
    has the same signature (checked)."""
    io: dict[str, Any] = {}
    for s in specs:
        f = s.function
        sig = ([f.name_in(i) for i in range(f.n_in())], [f.name_out(i) for i in range(f.n_out())])
        sizes = {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()), "sz_iw": int(f.sz_iw()), "sz_w": int(f.sz_w())}
        if s.kind in io:
            if (io[s.kind]["in_names"], io[s.kind]["out_names"]) != sig:
                raise AssertionError(f"the {s.kind} kernels do not share one signature")
            for k, v in sizes.items():
                io[s.kind][k] = max(io[s.kind][k], v)
            continue
        K = f"{PU}{s.kind.upper()}"
        io[s.kind] = {
            "in_names": sig[0],
            "out_names": sig[1],
            "n_in_macro": f"{K}_N_IN",
            "n_out_macro": f"{K}_N_OUT",
            "n_in": len(sig[0]),
            "n_out": len(sig[1]),
            "ins": [
                {"name": nm, "macro": f"{K}_IN_{_macro(nm)}", "index": i, "size": f.numel_in(i)}
                for i, nm in enumerate(sig[0])
            ],
            "outs": [
                {"name": nm, "macro": f"{K}_OUT_{_macro(nm)}", "index": i, "size": f.numel_out(i)}
                for i, nm in enumerate(sig[1])
            ],
        }
        io[s.kind].update(sizes)
        io[s.kind]["in"] = {d["name"]: d["macro"] for d in io[s.kind]["ins"]}
        io[s.kind]["out"] = {d["name"]: d["macro"] for d in io[s.kind]["outs"]}
    return io


# how smcN_setup fills each parameter input of the kernels from smcN_params
_PACK_KIND = {
    "p": "chain",
    "kp": "copy",
    "kv": "copy",
    "c": "copy",
    "phi": "copy",
    "w": "w",
    "tau_max": "limit",
    "z_max": "limit",
    "freeze": "flag",
}


def _chain_runs(chain_fields: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The fields of ``smcN_chain`` that ``chain_to_vector`` copies into p, as runs of fields
    adjacent in the struct (and so in p): one block copy each (``name``: the run's first
    field, ``offset`` in p, ``count`` a C expression)."""
    kept: list[dict[str, Any]] = []
    pos = 0
    for f in chain_fields:
        if not f["folded"]:
            kept.append({"name": f["name"], "offset": f["offset"], "count": f["count"], "size": f["size"], "pos": pos})
        pos += f["size"]
    return _runs(kept, lambda prev, f: prev["pos"] + prev["size"] == f["pos"])


def _pack_plan(
    pack: Sequence[dict[str, Any]], PU: str
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[dict[str, Any]]]:
    """How ``pack_params`` fills the packed block: copies, then fix-ups in place.

    * ``run``: the longest run of the block's gain entries that are consecutive smc_real arrays
      of ``smcN_params`` in their struct order (kp ... z_max) and adjacent in pk: one ``memcpy``
      (the struct asserts them dense); ``rest``: every other entry, copied one by one;
    * ``fixups``, applied to pk after the copies: each run of limit entries adjacent in pk
      (tau_max, z_max: 0 -> +inf) as one loop, and computed torque's W = 0.

    Returns (run, rest, fixups)."""
    order = [g for g, _ in _GAIN_CHECKS]

    def adjacent(prev: dict[str, Any], a: dict[str, Any]) -> bool:
        return bool(prev["offset"] + prev["size"] == a["offset"])

    def gain(a: dict[str, Any]) -> bool:
        return a["field"] in order and a["kind"] != "flag"

    runs = _runs(
        pack,
        lambda prev, a: (
            gain(prev) and gain(a) and adjacent(prev, a) and order.index(a["field"]) == order.index(prev["field"]) + 1
        ),
    )
    best: list[dict[str, Any]] = max((r["members"] for r in runs if gain(r)), key=len, default=[])
    if len(best) < 2:
        best = []
    rest = [a for a in pack if a not in best]
    fixups = [
        {
            "kind": "limit",
            "macro": r["macro"],
            "offset": r["offset"],
            "fields": [m["field"] for m in r["members"]],
            "count": " + ".join([f"{PU}NQ"] * len(r["members"])),
        }
        for r in _runs([a for a in pack if a["kind"] == "limit"], adjacent)
    ]
    fixups += [
        {"kind": "w", "macro": a["macro"], "offset": a["offset"], "fields": ["w"]} for a in pack if a["kind"] == "w"
    ]
    return best, rest, sorted(fixups, key=lambda f: f["offset"])  # in pk's order


def _pack_layout(specs: Sequence[FunctionSpec], PU: str, np_: int, n: int) -> list[dict[str, Any]]:
    """The packed parameter block of ``smcN_ctrl``: every parameter input of the step and sim
    kernels (all but the per-call inputs and the plant ``pa``), in the step kernel's order,
    with its offset macro ``{PU}PK_{NAME}``."""
    names: list[str] = []
    step_parts = None
    for s in specs:
        if s.kind not in ("step", "sim"):
            continue
        f = s.function
        if s.kind == "step":  # its one parameter input pk: the block's first entries
            parts = [nm for nm, _ in s.pk_parts or ()]  # (a step kernel has them)
            if step_parts is not None and parts != step_parts:
                raise AssertionError("the step kernels do not share one parameter layout")
            if names[: len(parts)] not in (parts, names):
                raise AssertionError("the step kernels' parameters must lead the packed block")
            step_parts = parts
            for nm in parts:
                if nm not in names:
                    names.append(nm)
            continue
        for i in range(f.n_in()):
            nm = f.name_in(i)
            if nm in ("x", "refs", "ds", "dt", "pa"):
                continue
            if nm not in names:
                names.append(nm)
    out: list[dict[str, Any]] = []
    off = 0
    for nm in names:
        if nm not in _PACK_KIND:
            raise AssertionError(f"no packing rule for the kernel input {nm!r}")
        size = np_ if nm == "p" else (1 if nm == "freeze" else n)
        out.append(
            {
                "name": nm,
                "macro": f"{PU}PK_{_macro(nm)}",
                "offset": off,
                "size": size,
                "kind": _PACK_KIND[nm],
                "field": "freeze_on_saturation" if nm == "freeze" else nm,
            }
        )
        off += size
    return out


class ConfigError(ValueError):
    """A generation request that cannot be honoured (bad n, default law not compiled in, ...)."""


def plan(config: GenerateConfig) -> Plan:
    """Register the kernels and prepare the templates' data (nothing is written)."""
    n = config.n
    if not 1 <= n <= MAX_N:
        raise ConfigError(f"n must be in 1 ... {MAX_N}, got {n}")
    if config.robot.n != n:
        raise ConfigError(f"the robot has n = {config.robot.n} links but N = {n} was asked for")
    ctl = config.robot.controller
    if ctl.law == "adaptive":  # its own object (smcN_adaptive_*); smcN_params defaults to the first law built
        ctl = dataclasses.replace(ctl, law=config.laws[0])
    if ctl.law not in config.laws:
        raise ConfigError(f"the default law {ctl.law!r} is not among the laws compiled in ({', '.join(config.laws)})")
    if ctl.law == "dsmc" and ctl.switching not in config.readings:
        raise ConfigError(f"the default switching reading {ctl.switching!r} is not compiled in")
    model = derive_dynamics(n)
    p_fixed = None
    if config.specialize:  # the library will not check H0(q = 0) at init: it is checked here, once
        H0 = model.numeric(config.robot.nominal).H([0.0] * n)
        if not np.all(np.isfinite(H0)) or np.min(np.linalg.eigvalsh(H0)) <= 0.0:
            raise ConfigError(
                f"--specialize: the nominal inertia H0(q = 0) of robot '{config.robot.name}' is not positive definite"
            )
        p_fixed = config.robot.nominal.as_vector()
    if config.name is not None:
        valid_prefix(config.name)
    unknown = sorted(set(config.protections) - set(PROTECTIONS))
    if unknown:
        raise ConfigError(f"unknown protection {unknown[0]!r} (known: {', '.join(PROTECTIONS)})")
    if "freeze" in config.protections and "tau_max" not in config.protections:
        raise ConfigError("the protection 'freeze' holds z while a joint saturates: it needs 'tau_max'")
    for field_, on in (
        ("tau_max", ctl.tau_max is not None),
        ("z_max", ctl.z_max is not None),
        ("freeze", ctl.freeze_on_saturation),
    ):
        if on and field_ not in config.protections:
            raise ConfigError(f"the default controller sets {field_!r} but that protection is not compiled in")
    folded = config.folded
    specs: list[FunctionSpec] = build_functions(
        model,
        config.prefix,
        config.readings,
        config.laws,
        p_fixed,
        protections=tuple(config.protections),
        folded=folded,
        friction=ctl.friction_compensation,
    )
    specs.append(regressor_kernel(model, config.prefix, folded))  # smcN_regressor, for on-line estimation
    specs += estimator_kernels(model, config.prefix, config.estimators, folded)  # smcN_estimate
    # the adaptive law's kernels (smcN_regressor2, smcN_adaptive_*): base set from the nominal chain
    ad_flags = config.adaptive_flags or laws_adaptive.base_flags(config.robot.nominal)
    try:
        ad_defaults = laws_adaptive.adaptive_defaults(config.robot, config.adaptive_flags)
    except ValueError as exc:
        raise ConfigError(f"the adaptive law's defaults: {exc}") from None
    specs.append(laws_adaptive.regressor2_kernel(model, config.prefix, *ad_flags, folded=folded))
    specs.append(laws_adaptive.adaptive_kernel(model, config.prefix, *ad_flags, folded=folded))
    P, PU = config.prefix, config.prefix.upper()
    digest = input_hash(config)
    kernels = []
    for s in specs:
        f = s.function
        kernels.append(
            {
                "name": s.name,
                "kind": s.kind,
                "doc": s.doc,
                "n_in": f.n_in(),
                "n_out": f.n_out(),
                "inputs_doc": _io_doc(f, "in"),
                "outputs_doc": _io_doc(f, "out"),
                "instructions": f.n_instructions(),
            }
        )
    by = {(s.kind, s.law, s.reading): s.name for s in specs}
    variants: list[dict[str, Any]] = [
        {
            "law": s.law,
            "reading": s.reading,
            "law_enum": _LAW_ENUM[s.law],
            "reading_enum": _READING_ENUM.get(s.reading),
            "step": s.name,
            "derive": by[("derive", s.law, s.reading)],
            "sim": by[("sim", s.law, s.reading)],
        }
        for s in specs
        if s.kind == "step"
    ]
    for i, v in enumerate(variants):
        v["index"] = i + 1
    readings = [{"name": r, "enum": _READING_ENUM[r]} for r in config.readings if ("step", "dsmc", r) in by]
    io = _kernel_io(specs, PU)
    # the step kernel's one output, blocks of n: s, tau_sw, tau_unsat (or tau without the torque
    # limit), z'; smcN_step writes it after z in the fields z ... tau of smcN_ctrl, and its loop
    # smc_protect turns z' into tau and writes z[k+1]
    blocks = {tuple(s.out_blocks or ()) for s in specs if s.kind == "step"}  # (a step kernel has them)
    if (
        io["step"]["out_names"] != ["out"]
        or len(blocks) != 1
        or next(iter(blocks)) not in (("s", "tau_sw", "tau", "zdot"), ("s", "tau_sw", "tau_unsat", "zdot"))
    ):
        raise AssertionError(
            f"step kernel outputs {io['step']['out_names']} {blocks}: out = s, tau_sw, tau_unsat | tau, zdot"
        )
    io["step"]["blocks"] = {nm: k for k, nm in enumerate(next(iter(blocks)))}
    chain_fields = _chain_fields(n, PU, folded)
    np_ = sum(f["size"] for f in chain_fields if not f["folded"])
    pack = _pack_layout(specs, PU, np_, n)
    gain_run, pack_rest, pack_fixups = _pack_plan(pack, PU)
    chain_rows, param_rows, folded_values = _check_rows(
        chain_fields, P, PU, n, config.protections, bool(config.specialize)
    )
    defaults = _chain_ctx(config.robot.nominal)
    zeros = [0.0] * n
    defaults.update(
        {
            # the super-twisting law keeps k3 in kp and k1 in kv (docs/laws.md)
            "kp": _join(ctl.k3_eff if ctl.law == "sta" else ctl.Kp),
            "kv": _join(ctl.k1_eff if ctl.law == "sta" else ctl.Kv),
            "w": _join(ctl.W),
            "c": _join(ctl.c_eff),
            "phi": _join(ctl.phi_eff),
            "tau_max": _join(ctl.tau_max if ctl.tau_max is not None else zeros),
            "z_max": _join(ctl.z_max if ctl.z_max is not None else zeros),
            "freeze": 1 if ctl.freeze_on_saturation else 0,
            "law": _LAW_ENUM[ctl.law],
            "switching": _READING_ENUM[ctl.switching],
            "alpha": ", ".join(repr(a) for a in ctl.alpha),
        }
    )
    law_enums = sorted({_LAW_ENUM[lw] for lw in config.laws})
    context = {
        "n": n,
        "p": config.stem,
        "P": P,
        "PU": PU,
        "version": __version__,
        "casadi_version": ca.__version__,
        "input_hash": digest,
        "kernels": kernels,
        "readings": readings,
        "variants": variants,
        "step_prechecks": step_prechecks([s for s in specs if s.kind == "step"], n),
        "laws": [lw for lw in config.laws],
        "default_law": config.robot.controller.law,
        "law_enums": law_enums,
        "has_ct": "ct" in config.laws,
        "fd_kernel": by[("fd", None, None)],
        "id_kernel": by[("id", None, None)],
        "reg_kernel": by[("reg", None, None)],
        "reg2_kernel": by[("reg2", None, None)],
        "adapt_kernel": by[("adapt", None, None)],
        "adaptive": {
            "count": laws_adaptive.base_count(n, *ad_flags),
            "names": laws_adaptive.base_theta_names(n, *ad_flags),
            "gravity": bool(ad_flags[0]),
            "defaults": {k: _join(v) for k, v in ad_defaults.items()},
        },
        "theta": regressor_theta(n),
        "defaults": defaults,
        "plant": _chain_ctx(config.robot.actual),
        "nominal_chain": _chain_values(config.robot.nominal),
        "plant_chain": _chain_values(config.robot.actual),
        "chain_fields": chain_fields,
        "np": np_,
        "nchain": param_count(n),
        "io": io,
        "pack": pack,
        "chain_runs": _chain_runs(chain_fields),
        "gain_run": gain_run,
        "pack_rest": pack_rest,
        "pack_fixups": pack_fixups,
        "chain_rows": chain_rows,
        "param_rows": param_rows,
        "folded_values": folded_values,
        "check_rules": sorted({r["rule"] for r in chain_rows + param_rows}),
        "ndk": max([1] + [s.function.numel_out(0) for s in specs if s.kind == "derive"]),
        "fold": config.fold,
        "folded": [f for f in chain_fields if f["folded"]],
        "foldable": [f for f in chain_fields if f["has_default"]],
        "friction_width": repr(FRICTION_WIDTH),
        "friction_compensation": ctl.friction_compensation,
        "protections": list(config.protections),
        "protections_off": [x for x in PROTECTIONS if x not in config.protections],
        "robot_name": config.robot.name,
        "default_reading": ctl.switching,
        "runtime_files": list(RUNTIME_FILES),
        "specialized": config.specialize,
        "regen": regenerate_hint(config),
        "est": estimator_context(config, specs, _fmt),
    }
    return Plan(config=config, functions=specs, context=context)


def regenerate_hint(config: GenerateConfig) -> str:
    """How to regenerate this output: ``make generate N=n`` for the defaults, else the command
    that made it (``config.command``) or, without one, the options."""
    parts = _option_parts(config)
    if not parts:
        return f"`make generate N={config.n}`"
    if config.command and "*/" not in config.command and "-->" not in config.command and "`" not in config.command:
        return f"`{config.command}`"  # (a command that would end a C or HTML comment is described instead)
    return f"`smcgen generate --n {config.n}` and the options that made it ({'; '.join(parts)})"


def _option_parts(config: GenerateConfig) -> list[str]:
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


_FLOAT_LIT = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)(?![\w.])")
_MATH = re.compile(r"(?<![\w.])(sin|cos|tan|sqrt|fabs|exp|log|tanh|fmin|fmax|pow|floor|ceil)\(")


def sanitize_casadi_c(text: str, prefix: str) -> str:
    """Make CasADi's C output clean for a strict embedded build (see CASADI_NOTES.md).

    * floating literals become ``SMC_LIT(x)`` (an ``f`` suffix in float mode);
    * math calls become ``SMC_SIN(...)`` etc. (``sinf`` in float mode);
    * CasADi's helper functions become ``static``, its unprefixed version/size queries get
      the library prefix (two generated libraries can be linked together);
    * unused parameters (``iw``, ``w``, ``mem``; ``arg``, ``res`` of an empty kernel) are cast to void;
    * CasADi's NULL checks on every argument and result pointer (``arg[i]? arg[i][j] : 0``,
      ``if (res[i]!=0) ...``) are dropped: the API always passes every pointer, and the
      branches stop the compiler from pairing sin/cos of one angle into sincos;
    * ``casadi_fmin``/``casadi_fmax`` compare inline instead of calling libm (the API passes
      only finite numbers and +inf, where both agree);
    * logical operations on reals (``a&&b``, ``!a``, ``a?b:0``, from ``if_else`` and
      ``logic_and``) compare with zero explicitly, which clang's ``-Wfloat-conversion`` needs.
    """
    out = []
    for line in text.splitlines():
        stripped = line.lstrip()
        if stripped.startswith(("/*", "*", "//", "#")):
            out.append(line)
            continue
        line = _FLOAT_LIT.sub(lambda m: f"SMC_LIT({m.group(1)})", line)
        line = _MATH.sub(lambda m: f"SMC_{m.group(1).upper()}(", line)
        line = re.sub(r"^(casadi_real|casadi_int|void|int) (casadi_\w+\()", r"static \1 \2", line)
        out.append(line)
        if re.match(
            r"static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
            r"casadi_real\* w, int mem\) \{$",
            line,
        ):
            out.append("  (void)arg; (void)res; (void)iw; (void)w; (void)mem;")
        elif re.match(r"void \w+_release\(int mem\) \{$", line):
            out.append("  (void)mem;")
    text = "\n".join(out) + "\n"
    text = re.sub(r"\b_casadi_(version|int_size|real_size)\b", lambda m: f"{prefix}casadi_{m.group(1)}", text)
    text = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", text)
    text = re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", text)
    text = re.sub(r"\((a\d+)(&&|\|\|)(a\d+)\)", r"(\1!=0\2\3!=0)", text)
    text = re.sub(r"\(!(a\d+)\)", r"(\1==0)", text)
    text = re.sub(r"\((a\d+)\?", r"(\1!=0?", text)
    text = text.replace("return SMC_FMIN(x, y);", "return x<y ? x : y;").replace(
        "return SMC_FMAX(x, y);", "return x>y ? x : y;"
    )
    return text


def wrap_long_lines(text: str, width: int = 100) -> str:
    """Break CasADi's lines longer than ``width`` columns, deterministically: a code line after
    a comma outside string literals (its continuation indented four more columns: long
    signatures and declaration lists), a whole-line comment after a comma or a space (its
    continuation under the comment's text).  Preprocessor lines and lines with no such break
    point are left as they are (the tests hold the emitted C to ``width``)."""
    out = []
    for line in text.split("\n"):
        stripped = line.lstrip()
        if len(line) <= width or stripped.startswith("#"):
            out.append(line)
            continue
        indent = line[: len(line) - len(stripped)]
        comment = stripped.startswith("/*") and stripped.endswith("*/") and stripped.count("*/") == 1
        if not comment and ("/*" in stripped or "//" in stripped):
            out.append(line)
            continue
        cont = indent + ("   " if comment else "    ")
        rest = line
        while len(rest) > width:
            cut = 0
            for i in range(len(cont) + 1, width):
                if (rest[i] == "," or (comment and rest[i] == " ")) and rest.count('"', 0, i) % 2 == 0:
                    cut = i + 1
            if cut == 0 or not rest[cut:].strip():
                break
            out.append(rest[:cut].rstrip())
            rest = cont + rest[cut:].lstrip()
        out.append(rest)
    return "\n".join(out)


def _casadi_sources(p: Plan, workdir: Path) -> tuple[str, str]:
    """CasADi's C source and header of the plan's functions, cleaned (sanitize_casadi_c) and
    wrapped to 100 columns, each without its last newline: the bodies that the templates
    smc_kernels.c.j2 / smc_kernels.h.j2 put under the banner and the index macros."""
    cfg = p.config
    name = f"{cfg.stem}_kernels"
    cg = ca.CodeGenerator(
        name,
        {
            "with_header": True,
            "casadi_real": "smc_real",
            "casadi_int": "int",
            "include_math": False,
            "with_export": False,
        },
    )
    for s in p.functions:
        cg.add(s.function)
    cg.generate(str(workdir) + os.sep)
    out = []
    for ext in ("c", "h"):
        text = wrap_long_lines(sanitize_casadi_c((workdir / f"{name}.{ext}").read_text(), cfg.prefix))
        if not text.endswith("\n"):
            raise ValueError(f"CasADi's {name}.{ext} does not end with a newline")
        out.append(text[:-1])
    return out[0], out[1]


#: the banner's description of the kernel files (the others name only the file)
_KERNEL_WHAT = {
    "c": "{name}.c: numerical kernels emitted by CasADi {casadi}.",
    "h": "{name}.h: kernel declarations and work-array sizes (*_SZ_*).\n"
    " * Calling a kernel directly: every arg[i] and every res[i] must point to a buffer\n"
    " * (CasADi's NULL checks are removed for speed); the smcN_* API does this for you.",
}


def render(p: Plan) -> dict[str, str]:
    """All files of ``generated/n{N}/`` as a mapping name -> text."""
    cfg = p.config
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["wrap_list"] = wrap_list
    env.filters["align_comments"] = align_comments  # trailing comments as clang-format aligns them
    env.filters["format_guard"] = format_guard
    files: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="smcgen-casadi-") as tmp:
        casadi_c, casadi_h = _casadi_sources(p, Path(tmp))
    kname = f"{cfg.stem}_kernels"
    kctx = dict(
        p.context,
        kernels_stem=kname,
        kernels_guard=f"{cfg.prefix.upper()}KERNELS_H",
        casadi_c=casadi_c,
        casadi_h=casadi_h,
    )
    for ext in ("c", "h"):
        what = _KERNEL_WHAT[ext].format(name=kname, casadi=ca.__version__)
        ctx = dict(kctx)
        ctx["banner"] = banner(p.context["version"], p.context["input_hash"], what, p.context["regen"])
        files[f"{kname}.{ext}"] = env.get_template(f"smc_kernels.{ext}.j2").render(**ctx)
    kc, kh = files[f"{kname}.c"], files[f"{kname}.h"]
    # the work-array sizes as CasADi's emitter wrote them (*_SZ_*), for the wrappers of smcN.c
    sizes: dict[str, dict[str, int]] = {}
    for m in re.finditer(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", kh, flags=re.M):
        sizes.setdefault(m.group(1), {})[m.group(2).lower()] = int(m.group(3))
    kernels = [dict(k, sz=sizes.get(k["name"], {})) for k in p.context["kernels"]]
    for f in RUNTIME_FILES:
        files[f] = (RUNTIME / f).read_text()
    # the README last: it prints the worst-case stack recorded for exactly this C (stack_record)
    for out_name, tpl in sorted(_TEMPLATED, key=lambda t: t[1] == "README.md.j2"):
        name = out_name.format(p=cfg.stem)
        ctx = dict(p.context)
        ctx["kernels"] = kernels
        ctx["stack"] = stack_record.lookup(files) if tpl == "README.md.j2" else None
        ctx["banner"] = banner(p.context["version"], p.context["input_hash"], f"{name}", p.context["regen"])
        ctx["banner_hash"] = "\n".join(
            "# " + ln.strip().lstrip("/*").strip().rstrip("*/").strip() for ln in ctx["banner"].splitlines()
        )
        ctx["kernel_lines"] = kc.count("\n")
        files[name] = env.get_template(tpl).render(**ctx)
    return dict(sorted(files.items()))


def generate(
    config: GenerateConfig, out_root: Path | str = "generated", progress: Callable[[str], object] | None = None
) -> Path:
    """Plan, render and write ``{out_root}/n{N}``; returns that folder.

    Parameters
    ----------
    progress : callable, optional
        Called with a short description before each stage (derivation, kernels, emission,
        writing); the command line prints these for long generations.
    """
    say = progress or (lambda what: None)
    target = Path(out_root) / f"n{config.n}"
    say(f"deriving H, M, G of the {config.n}-link chain (SymPy)")
    derive_dynamics(config.n)
    say("building the kernels (CasADi)")
    p = plan(config)
    say("emitting C and rendering the templates")
    files = render(p)
    say(f"writing {target}/")
    write_files(files, target)
    return target
