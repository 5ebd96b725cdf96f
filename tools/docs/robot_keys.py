#!/usr/bin/env python3
"""docs/robot-files.md's key tables, made from the tables the robot-file reader uses.

    python tools/docs/robot_keys.py            # exit 1 and name the tables that drifted
    python tools/docs/robot_keys.py --write    # rewrite them in docs/robot-files.md

A robot file's keys are facts of the code: a chain table's are the rows of
``derive.model.params.PARAM_LAYOUT``, its ``payload`` sub-table's ``derive.model.payload.PAYLOAD_KEYS``,
``[controller]``'s ``derive.model.spec.CONTROLLER_KEYS``.  The docs show each as a Markdown table
between the markers ``<!-- keys:NAME -->`` and ``<!-- /keys:NAME -->``; this script renders
them from those tables, so that a key added, renamed or re-ranged in the code shows up in the
docs (tests/test_docs.py fails until they are rewritten).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from derive.model.joint_terms import JOINT_TERM_NAMES  # noqa: E402
from derive.model.params import PARAM_LAYOUT, PARAM_RULES  # noqa: E402
from derive.model.payload import PAYLOAD_KEYS  # noqa: E402
from derive.model.spec import CONTROLLER_KEYS, ControllerSpec  # noqa: E402

DOC = REPO / "docs" / "robot-files.md"
_BLOCK = re.compile(r"<!-- keys:(\w+) -->\n(.*?)<!-- /keys:\1 -->", re.S)


def _typeset(text: str) -> str:
    """The tables' ASCII in the docs' typography: squares and products of units, >= as ≥."""
    return text.replace("^2", "²").replace(">=", "≥")


def _unit(unit: str) -> str:
    return _typeset(unit).replace(" ", "·")


def _table(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _layout(keep: Callable[[str, object], bool], with_default: bool) -> str:
    rows = []
    for name, per_joint, unit, meaning, rule, default in PARAM_LAYOUT:
        if not keep(name, default):
            continue
        row = (f"`{name}`", _unit(unit), _typeset(meaning), _typeset(PARAM_RULES[rule]))
        if with_default:
            row += (f"`{default!r}`" + (" per joint" if per_joint else ""),)
        rows.append(row)
    head = ("key", "unit", "meaning", "rule") + (("default",) if with_default else ())
    return _table(head, rows)


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return f'"{value}"' if isinstance(value, str) else repr(value)


def _controller() -> str:
    defaults = {f.name: f.default for f in dataclasses.fields(ControllerSpec)}
    rows = [
        (f"`{k.name}`", k.shown if k.shown is not None else f"`{_toml(defaults[k.name])}`", k.meaning)
        for k in CONTROLLER_KEYS
    ]
    return _table(("key", "default", "meaning"), rows)


def _payload() -> str:
    rows = [
        (f"`{name}`", _unit(unit), _typeset(meaning), _typeset(PARAM_RULES[rule]))
        for name, unit, meaning, rule, _band in PAYLOAD_KEYS
    ]
    return _table(("key", "unit", "meaning", "rule"), rows)


#: Each table of the docs: its name in the markers and how it is made.
TABLES: dict[str, Callable[[], str]] = {
    "chain": lambda: _layout(lambda name, default: default is None, False),
    "general": lambda: _layout(lambda name, default: default is not None and name not in JOINT_TERM_NAMES, True),
    "joint": lambda: _layout(lambda name, default: name in JOINT_TERM_NAMES, True),
    "payload": _payload,
    "controller": _controller,
}


def blocks(text: str) -> dict[str, str]:
    """The key tables of a docs text: marker name -> the table between the markers."""
    return {m.group(1): m.group(2) for m in _BLOCK.finditer(text)}


def rewrite(text: str) -> str:
    """``text`` with every key table rendered afresh."""
    return _BLOCK.sub(lambda m: f"<!-- keys:{m.group(1)} -->\n{TABLES[m.group(1)]()}<!-- /keys:{m.group(1)} -->", text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite the tables in docs/robot-files.md")
    args = ap.parse_args(argv)
    text = DOC.read_text(encoding="utf-8")
    found = blocks(text)
    missing = sorted(set(TABLES) - set(found))
    if missing:
        print(f"{DOC.relative_to(REPO)}: no markers for the key tables {', '.join(missing)}", file=sys.stderr)
        return 1
    if args.write:
        DOC.write_text(rewrite(text), encoding="utf-8")
        return 0
    drifted = [name for name, body in found.items() if body != TABLES[name]()]
    if drifted:
        print(
            f"{DOC.relative_to(REPO)}: key tables {', '.join(drifted)} differ from the code's; "
            "run python tools/docs/robot_keys.py --write",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
