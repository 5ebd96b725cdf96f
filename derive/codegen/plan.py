"""The plan of one library: the CasADi Functions to emit and the plain data the templates read
(:class:`Plan`; :func:`plan` registers the kernels and prepares it, nothing is written).

The records: ``smcN_chain``'s fields from :data:`~derive.model.chain.PARAM_LAYOUT`
(:func:`chain_field_rows`), the header's structs (:mod:`~derive.codegen.structs`) and the
self-description's entries made from them (:mod:`~derive.codegen.describe`), the rows of the
validation tables (:class:`CheckRow`, :func:`check_rows`), the packed
parameter block of ``smcN_ctrl`` and how ``pack_params`` fills it (:func:`pack_layout`,
:func:`pack_plan`), every kernel kind's input/output index macros (:func:`kernel_io`), and the
defaults as C literals (:func:`c_lit`, :func:`c_list`).  Deterministic: stable order, numbers
printed with ``repr``.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import casadi as ca
import numpy as np

from .. import __version__
from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.joint_terms import FRICTION_WIDTH
from ..model.laws import GAIN_NAMES, GAINS, LAW_ENUM, READING_ENUM
from ..model.params import PARAM_LAYOUT, PARAM_RULES, param_count
from . import laws_adaptive
from .config import RUNTIME_FILES, ConfigError, GenerateConfig, input_hash, regenerate_hint, valid_prefix
from .controller import PROTECTIONS, FunctionSpec, build_functions
from .coverage import step_prechecks
from .describe import Entry, entries
from .estimator import estimator_context, estimator_kernels
from .limits import MAX_N
from .regressor import regressor_kernel, regressor_theta
from .structs import CStruct, api_structs

__all__ = [
    "Plan",
    "Context",
    "plan",
    "c_lit",
    "c_list",
    "struct_param_count",
    "chain_field_rows",
    "ChainField",
    "CheckRow",
    "check_rows",
    "kernel_io",
    "DIRECT_KINDS",
    "pack_layout",
    "pack_plan",
]

# a kernel's law or reading may be None (looked up only where it is set); the names and their C
# enumerators are derive/model/laws.py's tables
_LAW_ENUM: dict[str | None, str] = {k: v for k, v in LAW_ENUM.items()}
_READING_ENUM: dict[str | None, str] = {k: v for k, v in READING_ENUM.items()}


@dataclass(frozen=True)
class Context:
    """The data the templates read, one typed record (each field a name the templates use).
    The records inside are plain data (dicts and lists of C text, names and numbers)."""

    #: links
    n: int
    #: the library's stem (file names)
    p: str
    #: symbol prefix (``smc2_``)
    P: str
    #: macro prefix (``SMC2_``)
    PU: str
    #: smcgen's version
    version: str
    #: CasADi's version
    casadi_version: str
    #: :func:`~derive.codegen.config.input_hash`
    input_hash: str
    #: every kernel: name, kind, doc, argument counts and documentation, CasADi's instruction count
    kernels: list[dict[str, Any]]
    #: the dsmc readings compiled in (name, enumerator)
    readings: list[dict[str, Any]]
    #: the step variants (law, reading, kernels, selector index)
    variants: list[dict[str, Any]]
    #: what ``smcN_step`` checks before its kernel (:func:`~derive.codegen.coverage.step_prechecks`)
    step_prechecks: list[dict[str, Any]]
    #: the laws compiled in
    laws: list[str]
    #: the robot's law
    default_law: str
    #: the enumerators of the laws compiled in
    law_enums: list[str]
    #: the gain fields in struct order (:data:`~derive.model.laws.GAINS`)
    gain_names: list[str]
    #: computed torque compiled in
    has_ct: bool
    #: the forward-dynamics kernel's name
    fd_kernel: str
    #: the inverse-dynamics kernel's name
    id_kernel: str
    #: the regressor kernel's name
    reg_kernel: str
    #: the adaptive law's regressor kernel's name
    reg2_kernel: str
    #: the adaptive step kernel's name
    adapt_kernel: str
    #: the adaptive law's base set (count, names, gravity, defaults)
    adaptive: dict[str, Any]
    #: the regressor's parameters (:func:`~derive.codegen.regressor.regressor_theta`)
    theta: dict[str, Any]
    #: ``PARAMS_DEFAULT``'s values as C literals
    defaults: dict[str, Any]
    #: ``PLANT_DEFAULT``'s paper-link values as C literals
    plant: dict[str, Any]
    #: the nominal chain per PARAM_LAYOUT field
    nominal_chain: list[dict[str, Any]]
    #: the plant chain per PARAM_LAYOUT field
    plant_chain: list[dict[str, Any]]
    #: ``smcN_chain``'s fields (:func:`chain_field_rows`)
    chain_fields: list[ChainField]
    #: entries of the kernels' flat ``p``
    np: int
    #: values in a ``smcN_chain``
    nchain: int
    #: every kernel kind's index macros (:func:`kernel_io`)
    io: dict[str, Any]
    #: the packed parameter block (:func:`pack_layout`)
    pack: list[dict[str, Any]]
    #: the block copies of ``chain_to_vector``
    chain_runs: list[dict[str, Any]]
    #: the gains ``pack_params`` copies at once (:func:`pack_plan`)
    gain_run: list[dict[str, Any]]
    #: the entries it copies one by one
    pack_rest: list[dict[str, Any]]
    #: the fix-ups after the copies
    pack_fixups: list[dict[str, Any]]
    #: ``smcN_chain``'s validation rows (:func:`check_rows`)
    chain_rows: list[CheckRow]
    #: ``smcN_params``' validation rows
    param_rows: list[CheckRow]
    #: the distinct defaults of the folded rows
    folded_values: list[str]
    #: the rule codes the rows use
    check_rules: list[str]
    #: entries of the derive kernels' output ``dk``
    ndk: int
    #: folding asked for
    fold: bool
    #: the chain fields folded
    folded: list[ChainField]
    #: the chain fields with a default
    foldable: list[ChainField]
    #: the friction's smoothing width
    friction_width: str
    #: the friction feed-forward's velocity
    friction_compensation: str
    #: the protections compiled in
    protections: list[str]
    #: the protections left out
    protections_off: list[str]
    #: the robot's name
    robot_name: str
    #: the robot's reading
    default_reading: str
    #: the runtime files shipped
    runtime_files: list[str]
    #: ``--specialize``
    specialized: bool
    #: :func:`~derive.codegen.config.regenerate_hint`
    regen: str
    #: the estimator API's data (None: none compiled in)
    est: dict[str, Any] | None
    #: every struct of the header (:func:`~derive.codegen.structs.api_structs`), which the header
    #: declares and the self-description describes
    structs: list[CStruct]
    #: the entries of the self-description ``smcN_describe`` (:func:`~derive.codegen.describe.entries`)
    describe: list[Entry]

    def as_dict(self) -> dict[str, Any]:
        """The fields by name (the templates' globals)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass
class Plan:
    """Everything to emit for one n, collected before anything is written."""

    config: GenerateConfig
    functions: list[FunctionSpec]
    context: Context


def c_lit(x: float) -> str:
    """C literal with full precision, wrapped for the float/double switch."""
    r = repr(float(x))
    if "e" not in r and "." not in r and "inf" not in r and "nan" not in r:
        r += ".0"
    return f"SMC_LIT({r})"


def c_list(xs: Iterable[float]) -> str:
    return ", ".join(c_lit(x) for x in xs)


def _chain_ctx(c: PlanarChain) -> dict[str, Any]:
    return {"l": c_list(c.l), "m": c_list(c.m), "lc": c_list(c.lc), "I": c_list(c.I), "g": c_lit(c.g)}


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


# a PARAM_LAYOUT row's rule as documentation (the checks: check_rows)
# (PARAM_RULES's words, the header's comments say them without 'exactly')
_RULE = {k: v.removeprefix("exactly ") for k, v in PARAM_RULES.items()}


@dataclass(frozen=True)
class ChainField:
    """One field of ``smcN_chain`` (a row of :data:`~derive.model.chain.PARAM_LAYOUT`) as the
    templates and the validation tables read it."""

    #: the field's name (C and PARAM_LAYOUT)
    name: str
    #: an array of NQ (True) or a scalar
    per_joint: bool
    unit: str
    meaning: str
    #: the rule in words (``> 0``, ...) and as PARAM_LAYOUT's key (``pos``, ...)
    rule: str
    rule_key: str
    #: the declaration's dimensions (``[SMC2_NQ]`` or empty)
    dims: str
    #: offset in the kernels' flat ``p`` (None: folded into constants, no entry there)
    offset: int | None
    #: elements (n or 1) and the same as a C expression (``SMC2_NQ`` or ``1``)
    size: int
    count: str
    #: a pointer to the field's first element in a ``smcN_chain *c``
    ptr: str
    folded: bool
    has_default: bool
    #: the field's name as a macro suffix
    macro: str
    #: the default as a C literal and in words (None: required)
    default: str | None
    default_text: str | None


def chain_field_rows(n: int, PU: str, folded: Sequence[str] = ()) -> list[ChainField]:
    """``smcN_chain``'s fields, from :data:`~derive.model.chain.PARAM_LAYOUT`: declaration, offset
    in the kernels' flat vector ``p`` (None for a row ``folded`` into constants, which has no
    entry there), its default as a C literal, its validation rule and documentation."""
    out: list[ChainField] = []
    off = 0
    for name, per_joint, unit, meaning, rule, default in PARAM_LAYOUT:
        size = n if per_joint else 1
        is_folded = name in folded
        out.append(
            ChainField(
                name=name,
                per_joint=per_joint,
                unit=unit,
                meaning=meaning,
                rule=_RULE[rule],
                rule_key=rule,
                dims=f"[{PU}NQ]" if per_joint else "",
                offset=None if is_folded else off,
                size=size,
                count=f"{PU}NQ" if per_joint else "1",
                ptr=f"c->{name}" if per_joint else f"&c->{name}",
                folded=is_folded,
                has_default=default is not None,
                macro=_macro(name),
                default=None if default is None else c_lit(default),
                default_text=None if default is None else repr(float(default)),
            )
        )
        if not is_folded:
            off += size
    return out


# the validation rule of a PARAM_LAYOUT row -> the rule code of the generated check tables
_CHECK = {"pos": "CHK_POS", "nonneg": "CHK_NONNEG", "finite": "CHK_FINITE", "sign": "CHK_SIGN"}
# smcN_params' gains and limits (smc_real arrays of NQ) with their check codes, in check order
# (derive/model/laws.py's GAINS: struct order)
_GAIN_CHECKS = tuple((g.name, _CHECK[g.rule]) for g in GAINS)


@dataclass(frozen=True)
class CheckRow:
    """One row of a validation table of ``smcN.c`` (:func:`check_rows`): ``size`` elements of one
    struct from ``off`` on, checked by one rule."""

    #: the offset of its first element in the struct, a C expression (``offsetof(...)``)
    off: str
    #: its elements as a C expression (``SMC2_NQ + SMC2_NQ``) and as a number
    count: str
    size: int
    #: the position of its first element in its block (the chain's values or the gains, in order)
    pos: int
    #: the rule code (``CHK_POS``, ``CHK_FOLDED + 1``, ...)
    rule: str
    #: its block: ``chain`` (the fields of a chain) or ``gains`` (smcN_params' gains and limits)
    block: str
    #: the rows of one field each merged into this one, in order (:func:`_merged`; empty for those)
    members: tuple[CheckRow, ...] = ()


def check_rows(
    chain_fields: Sequence[ChainField], P: str, PU: str, n: int, protections: Sequence[str], specialized: bool
) -> tuple[list[CheckRow], list[CheckRow], list[str]]:
    """The rows of the two validation tables of ``smcN.c`` (one loop checks them, in order, and
    returns the first failure): ``chain`` for a ``smcN_chain`` (the rows not folded by their
    rule, then the folded ones equal to their default: ``SMC_E_PARAM``, then ``SMC_E_FOLDED``),
    ``params`` for ``smcN_params`` (the model's rows not folded, the gains and limits, the folded
    rows unless ``--specialize`` checks the whole model, then the protections not compiled in,
    which must be 0).  Each row a :class:`CheckRow`.

    Rows next to each other in check order whose fields are adjacent in their struct and share
    one rule become one row (``l`` and ``m``, ``gx`` to ``offset``, ...): ``smcN_chain`` holds
    only ``smc_real`` and the gains are consecutive ``smc_real`` arrays, so there is no padding
    between them (``smcN.c`` asserts both at compile time).  A folded field's rule names its
    default by its index in the third list returned, the distinct defaults in order."""
    defaults = [
        lit for _, lit in sorted({(float(f.default_text or "nan"), f.default or "") for f in chain_fields if f.folded})
    ]

    def rows(struct: str, member: str) -> tuple[list[CheckRow], list[CheckRow]]:
        valid: list[CheckRow] = []
        fold: list[CheckRow] = []
        pos = 0
        for f in chain_fields:
            off = f"offsetof({struct}, {member}{f.name})"
            if f.folded:
                rule = f"CHK_FOLDED + {defaults.index(f.default or '')}"
                fold.append(CheckRow(off, f.count, f.size, pos, rule, "chain"))
            else:
                valid.append(CheckRow(off, f.count, f.size, pos, _CHECK[f.rule_key], "chain"))
            pos += f.size
        return valid, fold

    cv, cf = rows(f"{P}chain", "")
    pv, pf = rows(f"{P}params", "model.")
    gains = [
        CheckRow(f"offsetof({P}params, {g})", f"{PU}NQ", n, k * n, r, "gains") for k, (g, r) in enumerate(_GAIN_CHECKS)
    ]
    off = [
        CheckRow(f"offsetof({P}params, {g})", f"{PU}NQ", n, _GAIN_POS[g] * n, "CHK_ZERO", "gains")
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
    ``count`` (a C expression) and ``size`` summed over its items.  The run builder of the block
    copies of adjacent chain fields (:func:`_chain_runs`) and of the block copy and the fix-up
    loops of ``pack_params`` (:func:`pack_plan`); the validation rows merge the same way
    (:func:`_merged`)."""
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


def _merged(rows: Sequence[CheckRow]) -> list[CheckRow]:
    """Consecutive rows of one rule over adjacent fields of one block as one row (count <= 255):
    a row joins the one before it when the last row merged into that has its rule and block and
    ends where it starts; the merged row keeps its first row's offset and position, sums the
    counts and sizes and lists the rows it holds in ``members``."""
    out: list[CheckRow] = []
    for r in rows:
        last = out[-1] if out else None
        prev = last.members[-1] if last is not None else None
        if (
            last is not None
            and prev is not None
            and (prev.rule, prev.block, prev.pos + prev.size) == (r.rule, r.block, r.pos)
            and last.size + r.size <= 255
        ):
            out[-1] = dataclasses.replace(
                last, count=f"{last.count} + {r.count}", size=last.size + r.size, members=(*last.members, r)
            )
        else:
            out.append(dataclasses.replace(r, members=(r,)))
    if any(r.size > 255 for r in out):
        raise AssertionError("a validation row holds more than 255 elements")
    return out


def _chain_values(c: PlanarChain) -> list[dict[str, Any]]:
    """The chain's values per PARAM_LAYOUT field, as C literals (``{...}`` lists for arrays)."""
    out: list[dict[str, Any]] = []
    for name, per_joint, *_ in PARAM_LAYOUT:
        v = getattr(c, name)
        out.append({"name": name, "per_joint": per_joint, "value": c_list(v) if per_joint else c_lit(v)})
    return out


def _macro(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]", "_", name).upper()


#: the kernel kinds that get a direct form NAME_direct(arg0, ..., res0, ...[, w]) besides CasADi's
#: entry point (cleanup.direct_forms): the step kernels, which smcN_step calls, and the derive
#: kernels, which smcN_setup / smcN_update call, with plain pointers instead of pointer arrays
DIRECT_KINDS = ("step", "derive")


def kernel_io(specs: Sequence[FunctionSpec], PU: str) -> dict[str, Any]:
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


def _chain_runs(chain_fields: Sequence[ChainField]) -> list[dict[str, Any]]:
    """The fields of ``smcN_chain`` that ``chain_to_vector`` copies into p, as runs of fields
    adjacent in the struct (and so in p): one block copy each (``name``: the run's first
    field, ``offset`` in p, ``count`` a C expression)."""
    kept: list[dict[str, Any]] = []
    pos = 0
    for f in chain_fields:
        if not f.folded:
            kept.append({"name": f.name, "offset": f.offset, "count": f.count, "size": f.size, "pos": pos})
        pos += f.size
    return _runs(kept, lambda prev, f: prev["pos"] + prev["size"] == f["pos"])


def pack_plan(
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


def pack_layout(specs: Sequence[FunctionSpec], PU: str, np_: int, n: int) -> list[dict[str, Any]]:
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
    io = kernel_io(specs, PU)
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
    chain_fields = chain_field_rows(n, PU, folded)
    np_ = sum(f.size for f in chain_fields if not f.folded)
    pack = pack_layout(specs, PU, np_, n)
    gain_run, pack_rest, pack_fixups = pack_plan(pack, PU)
    chain_rows, param_rows, folded_values = check_rows(
        chain_fields, P, PU, n, config.protections, bool(config.specialize)
    )
    defaults = _chain_ctx(config.robot.nominal)
    zeros = [0.0] * n
    defaults.update(
        {
            # the super-twisting law keeps k3 in kp and k1 in kv (docs/laws.md)
            "kp": c_list(ctl.k3_eff if ctl.law == "sta" else ctl.Kp),
            "kv": c_list(ctl.k1_eff if ctl.law == "sta" else ctl.Kv),
            "w": c_list(ctl.W),
            "c": c_list(ctl.c_eff),
            "phi": c_list(ctl.phi_eff),
            "tau_max": c_list(ctl.tau_max if ctl.tau_max is not None else zeros),
            "z_max": c_list(ctl.z_max if ctl.z_max is not None else zeros),
            "freeze": 1 if ctl.freeze_on_saturation else 0,
            "law": _LAW_ENUM[ctl.law],
            "switching": _READING_ENUM[ctl.switching],
            "alpha": ", ".join(repr(a) for a in ctl.alpha),
        }
    )
    law_enums = sorted({_LAW_ENUM[lw] for lw in config.laws})
    est = estimator_context(config, specs, c_lit)
    ndk = max([1] + [s.function.numel_out(0) for s in specs if s.kind == "derive"])
    ntheta_base = laws_adaptive.base_count(n, *ad_flags)
    structs = api_structs(
        n,
        PU,
        [(f.name, f.per_joint, f"{f.meaning} [{f.unit}], {f.rule}") for f in chain_fields],
        config.protections,
        npk=pack[-1]["offset"] + pack[-1]["size"],
        ndk=ndk,
        np_=np_,
        ntheta_base=ntheta_base,
        estimator=est is not None,
    )
    context = Context(
        n=n,
        p=config.stem,
        P=P,
        PU=PU,
        version=__version__,
        casadi_version=ca.__version__,
        input_hash=digest,
        kernels=kernels,
        readings=readings,
        variants=variants,
        step_prechecks=step_prechecks([s for s in specs if s.kind == "step"], n),
        laws=[lw for lw in config.laws],
        default_law=config.robot.controller.law,
        law_enums=law_enums,
        gain_names=list(GAIN_NAMES),
        has_ct="ct" in config.laws,
        fd_kernel=by[("fd", None, None)],
        id_kernel=by[("id", None, None)],
        reg_kernel=by[("reg", None, None)],
        reg2_kernel=by[("reg2", None, None)],
        adapt_kernel=by[("adapt", None, None)],
        adaptive={
            "count": ntheta_base,
            "names": laws_adaptive.base_theta_names(n, *ad_flags),
            "gravity": bool(ad_flags[0]),
            "defaults": {k: c_list(v) for k, v in ad_defaults.items()},
        },
        theta=regressor_theta(n),
        defaults=defaults,
        plant=_chain_ctx(config.robot.actual),
        nominal_chain=_chain_values(config.robot.nominal),
        plant_chain=_chain_values(config.robot.actual),
        chain_fields=chain_fields,
        np=np_,
        nchain=param_count(n),
        io=io,
        pack=pack,
        chain_runs=_chain_runs(chain_fields),
        gain_run=gain_run,
        pack_rest=pack_rest,
        pack_fixups=pack_fixups,
        chain_rows=chain_rows,
        param_rows=param_rows,
        folded_values=folded_values,
        check_rules=sorted({r.rule for r in chain_rows + param_rows}),
        ndk=ndk,
        fold=config.fold,
        folded=[f for f in chain_fields if f.folded],
        foldable=[f for f in chain_fields if f.has_default],
        friction_width=repr(FRICTION_WIDTH),
        friction_compensation=ctl.friction_compensation,
        protections=list(config.protections),
        protections_off=[x for x in PROTECTIONS if x not in config.protections],
        robot_name=config.robot.name,
        default_reading=ctl.switching,
        runtime_files=list(RUNTIME_FILES),
        specialized=config.specialize,
        regen=regenerate_hint(config),
        est=est,
        structs=structs,
        describe=entries(structs, P, config.laws, config.readings),
    )
    return Plan(config=config, functions=specs, context=context)
