"""Robot files: the TOML reader and writer of a :class:`~derive.model.spec.RobotSpec`.

The keys a file may hold come from the tables they describe: a chain table's from
``derive.model.params.PARAM_LAYOUT`` (and its ``payload`` sub-table's from
``derive.model.payload.PAYLOAD_KEYS``), ``[controller]``'s from
``derive.model.spec.CONTROLLER_KEYS``, the top level's from :data:`TOP_LEVEL_KEYS`.  Every
error names the file and the line of the offending key (``FILE:LINE: message``, found by a
small line lookup over the TOML text), so that a user can go straight to it (docs/robot-files.md).
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path
from typing import Any

from .chain import PlanarChain
from .spec import CONTROLLER_KEYS, ControllerSpec, RobotSpec
from .validate import (
    RobotError,
    RobotWarning,
    check_name,
    check_usable,
    validate_case,
    validate_joint_names,
    validate_limits,
)

if sys.version_info >= (3, 11):  # pragma: no cover - depends on the interpreter
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["TOP_LEVEL_KEYS", "load_robot", "dump_robot", "toml_string"]

#: The top level of a robot file: each key and whether it is a table, in the order messages
#: list them.
TOP_LEVEL_KEYS = (
    ("name", False),
    ("joints", False),
    ("nominal", True),
    ("actual", True),
    ("controller", True),
    ("case", True),
    ("limits", True),
    ("sensors", True),
)


def _line_of(text: str, table: str | None, key: str) -> int | None:
    """1-based line of ``key = ...`` inside ``[table]`` (top level if None) of a TOML text."""
    current = None
    key_re = re.compile(r"^\s*(?:\"?)" + re.escape(key) + r"(?:\"?)\s*=")
    head_re = re.compile(r"^\s*\[\s*([^\]]+?)\s*\]")
    for lineno, line in enumerate(text.splitlines(), start=1):
        h = head_re.match(line)
        if h:
            current = h.group(1)
            if table is not None and current == table and key == "":
                return lineno
            continue
        if current == table and key_re.match(line):
            return lineno
    if table is not None:
        for lineno, line in enumerate(text.splitlines(), start=1):
            h = head_re.match(line)
            if h and h.group(1) == table:
                return lineno
    return None


def _key_of_error(msg: str) -> str | None:
    m = re.search(r"'([A-Za-z_]+)(?:\[\d+\])?'", msg)
    return m.group(1) if m else None


def load_robot(path: str | Path) -> RobotSpec:
    """Read a robot file.

    The file has a ``[nominal]`` table (the controller's model), an optional ``[actual]``
    table (the simulated plant; defaults to the nominal one) and an optional ``[controller]``
    table (the keys of :data:`~derive.model.spec.CONTROLLER_KEYS`; alpha and W default to the
    paper's for n = 2, else 2.0 and 1.0 per joint), besides the optional ``[case]``, ``[limits]``,
    ``[sensors]``, ``name`` and ``joints`` (:data:`TOP_LEVEL_KEYS`).

    Raises
    ------
    RobotError
        With ``FILE:LINE: message`` for unreadable, malformed or invalid files.
    """
    from .safeio import ROBOT_FILE_LIMIT, InputError, read_text_limited, shown_path

    p = Path(path)
    ps = shown_path(p)
    try:
        text = read_text_limited(p, ROBOT_FILE_LIMIT, "robot file")
    except InputError as exc:
        raise RobotError(str(exc)) from None
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise RobotError(f"{ps}: malformed TOML: nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        lineno = getattr(exc, "lineno", None)
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        if lineno is None and m:
            lineno = int(m.group(1))
        where = f"{ps}:{lineno}" if lineno else f"{ps}"
        raise RobotError(f"{where}: malformed TOML: {msg}") from None

    def fail(table: str | None, exc_msg: str, key: str | None = None) -> RobotError:
        key = key if key is not None else _key_of_error(exc_msg)
        lineno = _line_of(text, table, key) if key else None
        if lineno is None and table is not None:
            lineno = _line_of(text, table, "")
        where = f"{ps}:{lineno}" if lineno else f"{ps}"
        return RobotError(f"{where}: {exc_msg}")

    known = {k for k, _ in TOP_LEVEL_KEYS}
    for k in data:
        if k not in known:
            expected = ", ".join(f"[{t}]" if is_table else t for t, is_table in TOP_LEVEL_KEYS)
            raise fail(None, f"unknown top-level key {k!r} (expected {expected})", k)
    if "nominal" not in data:
        raise RobotError(f"{ps}:1: missing [nominal] table (the controller's model)")
    if not isinstance(data["nominal"], dict):
        raise fail(None, "'nominal' must be a table", "nominal")
    chains = {}
    for table in ("nominal", "actual"):
        if table not in data:
            continue
        if not isinstance(data[table], dict):
            raise fail(None, f"'{table}' must be a table", table)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RobotWarning)
                chains[table] = PlanarChain.from_mapping(data[table], where=f"[{table}] ")
            check_usable(chains[table], "double", f"[{table}] ")
        except RobotError as exc:
            pm = re.search(r"\[payload\] (?:'payload\.(\w+)'|unknown key '(\w+)')", str(exc))
            if pm:  # point at the key in [table.payload]
                raise fail(f"{table}.payload", str(exc), pm.group(1) or pm.group(2)) from None
            raise fail(table, str(exc)) from None
        for w in caught:  # re-issued with the file, line and table, like an error
            if issubclass(w.category, RobotWarning):
                warnings.warn(str(fail(table, f"[{table}] {w.message}", "lc")), RobotWarning, stacklevel=2)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    nominal = chains["nominal"]
    actual = chains.get("actual", nominal)
    if actual.n != nominal.n:
        raise fail("actual", f"[actual] has n = {actual.n} links but [nominal] has n = {nominal.n}", "l")
    ctl = data.get("controller", {})
    if not isinstance(ctl, dict):
        raise fail(None, "'controller' must be a table", "controller")
    allowed = {name for name, *_ in CONTROLLER_KEYS}
    for k in ctl:
        if k not in allowed:
            raise fail("controller", f"[controller] unknown key {k!r} (expected {', '.join(sorted(allowed))})", k)
    default = (
        ControllerSpec.paper() if nominal.n == 2 else ControllerSpec(alpha=(2.0,) * nominal.n, W=(1.0,) * nominal.n)
    )
    try:
        # keys the table omits take the field's default, but alpha and W scale with n
        spec = ControllerSpec(**{"alpha": default.alpha, "W": default.W, **ctl}).validate(nominal.n)
    except RobotError as exc:
        key = _key_of_error(str(exc))
        if "switching reading" in str(exc):
            key = "switching"
        elif "control law" in str(exc):
            key = "law"
        raise fail("controller", f"[controller] {exc}", key) from None
    try:
        name = (
            check_name(data["name"])
            if "name" in data
            else check_name(p.stem, "the file has no 'name' and the file name's stem")
        )
    except RobotError as exc:
        raise fail(None, str(exc), "name") from None
    case = None
    if "case" in data:
        if not isinstance(data["case"], dict):
            raise fail(None, "'case' must be a table", "case")
        try:
            case = validate_case(data["case"], nominal.n)
        except RobotError as exc:
            raise fail("case", f"[case] {exc}") from None
    limits = None
    if "limits" in data:
        if not isinstance(data["limits"], dict):
            raise fail(None, "'limits' must be a table", "limits")
        try:
            limits = validate_limits(data["limits"], nominal.n)
        except RobotError as exc:
            raise fail("limits", f"[limits] {exc}") from None
    joints = None
    if "joints" in data:
        try:
            joints = validate_joint_names(data["joints"], nominal.n)
        except RobotError as exc:
            raise fail(None, str(exc), "joints") from None
    sensors = None
    if "sensors" in data:
        from .sensors import validate_sensors

        if not isinstance(data["sensors"], dict):
            raise fail(None, "'sensors' must be a table", "sensors")
        try:
            sensors = validate_sensors(data["sensors"], nominal.n)
        except ValueError as exc:
            raise fail("sensors", f"[sensors] {exc}") from None
    return RobotSpec(
        name=name,
        nominal=nominal,
        actual=actual,
        controller=spec,
        source=ps,
        case=case,
        limits=limits,
        joints=joints,
        sensors=sensors,
    )


def toml_string(v: str) -> str:
    """A TOML basic string: quote, backslash, control characters and DEL escaped."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def dump_robot(spec: RobotSpec) -> str:
    """TOML text for a :class:`RobotSpec` that :func:`load_robot` reads back identically.

    The name obeys :data:`NAME_RULE` (``RobotSpec`` checks it) and the controller is validated
    here (RobotError otherwise), so what ``design`` writes back loads again.
    """
    spec.controller.validate(spec.n)

    def fmt(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return toml_string(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(float(v))

    lines = [f"name = {fmt(spec.name)}"] + ([f"joints = {fmt(list(spec.joints))}"] if spec.joints else []) + [""]
    for table, chain in (("nominal", spec.nominal), ("actual", spec.actual)):
        lines.append(f"[{table}]")
        for k, v in chain.as_dict().items():
            lines.append(f"{k} = {fmt(v)}")
        lines.append("")
    lines.append("[controller]")
    for k, v in spec.controller.as_dict().items():
        lines.append(f"{k} = {fmt(v)}")
    if spec.case:
        lines += ["", "[case]"]
        for k, v in spec.case.items():
            lines.append(f"{k} = {fmt(v)}")
    if spec.limits:
        lines += ["", "[limits]"]
        for k, v in spec.limits.items():
            lines.append(f"{k} = {fmt(v)}")
    if spec.sensors is not None:
        lines += ["", "[sensors]"]
        for k, v in spec.sensors.as_dict().items():
            if v is not None:
                lines.append(f"{k} = {v if isinstance(v, int) and not isinstance(v, bool) else fmt(v)}")
    return "\n".join(lines) + "\n"
