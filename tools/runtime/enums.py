#!/usr/bin/env python3
"""The shipped runtime's enums and name tables, made from smcgen's tables.

    python tools/runtime/enums.py            # exit 1 and name the blocks that drifted
    python tools/runtime/enums.py --write    # rewrite them in runtime_c/

``runtime_c/smc_runtime.h`` and ``smc_runtime.c`` stay plain C sources that ship as they are
(every generated library copies them), but their enums and name tables are facts of the
Python tables: the status codes of ``derive.codegen.status.STATUSES`` (the enum with its
comments, ``SMC_STATUS_COUNT``, ``smc_status_str``'s messages), the control laws and the
switching readings of ``derive.model.laws.LAWS`` / ``READINGS`` (the enums ``smc_law`` and
``smc_switching``, ``SMC_LAW_COUNT``, ``smc_law_str`` and ``smc_switching_str``) and the state
estimators of ``derive.model.laws.ESTIMATORS`` (``smc_estimator_method``).  This script renders
each block from its table and finds it in the C by the declarations that frame it (the
``typedef`` after an enum, the function or array a table belongs to), so that the sources need
no markers; tests/test_docs.py fails until a changed table is written into them.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Callable, NamedTuple

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from derive.codegen.layout import align_comments  # noqa: E402
from derive.codegen.status import STATUSES  # noqa: E402
from derive.model.laws import ESTIMATORS, LAWS, READINGS  # noqa: E402

RUNTIME = REPO / "runtime_c"
#: the column limit of the runtime's C (.clang-format)
WIDTH = 100
# the body of an enum: anything up to its closing brace
_BODY = r"enum \{\n(?:(?!\};)[\s\S])*?\};\n"


def _c_string(text: str) -> str:
    if any(c in text for c in '"\\') or not text.isprintable():
        raise ValueError(f"not a plain C string: {text!r}")
    return f'"{text}"'


def _comment(text: str) -> str:
    if "*/" in text or "/*" in text:
        raise ValueError(f"cannot be a C comment: {text!r}")
    return f"/* {text} */"


def _enum(rows: list[tuple[str, str]], typedef: str, count: str | None = None) -> str:
    """``enum { NAME = 0, ... };`` with a trailing comment per row (none for an empty one),
    aligned as clang-format aligns them, then ``typedef int TYPEDEF;`` and ``#define COUNT n``."""
    lines = ["enum {"]
    for k, (name, doc) in enumerate(rows):
        code = f"    {name} = {k}" + ("," if k < len(rows) - 1 else "")
        lines.append(f"{code} {_comment(doc)}" if doc else code)
    lines += ["};", f"typedef int {typedef};"]
    if count is not None:
        lines += ["", f"#define {count} {len(rows)}"]
    return align_comments("\n".join(lines) + "\n", WIDTH)


def _columns(texts: list[str]) -> list[str]:
    """Texts of ``", "``-separated parts laid out as columns: each part but the last padded to
    the widest of its column plus two spaces, the last to the widest of its column."""
    parts = [t.split(", ") for t in texts]
    if len({len(p) for p in parts}) != 1:
        raise ValueError(f"the rows have different numbers of parts: {texts}")
    cols = list(zip(*parts))
    out = []
    for p in parts:
        cells = [c + ("," if j < len(p) - 1 else "") for j, c in enumerate(p)]
        widths = [max(len(r[j]) for r in cols) + (1 if j < len(p) - 1 else 0) for j in range(len(p))]
        out.append("".join(c.ljust(w + (2 if j < len(p) - 1 else 0)) for j, (c, w) in enumerate(zip(cells, widths))))
    return out


def _name_function(func: str, arg: str, rows: list[tuple[str, str]]) -> str:
    """``const char *FUNC(int ARG)``: the name of each enumerator, ``"unknown"`` otherwise."""
    lines = [f"const char *{func}(int {arg})", "{", "    const char *name;", f"    switch ({arg}) {{"]
    for enum, name in rows:
        lines += [f"    case {enum}:", f"        name = {_c_string(name)};", "        break;"]
    lines += ["    default:", '        name = "unknown";', "        break;", "    }", "    return name;", "}"]
    return "\n".join(lines) + "\n"


def _status_text() -> str:
    lines = ["    static const char *const smc_status_text[SMC_STATUS_COUNT] = {"]
    for k, s in enumerate(STATUSES):
        lines.append(f"        {_c_string(s.message)}" + ("," if k < len(STATUSES) - 1 else ""))
    lines.append("    };")
    return "\n".join(lines) + "\n"


class Block(NamedTuple):
    """A block of a runtime file: the file, how to find it (a regular expression matching the
    whole block exactly once) and how to render it."""

    file: str
    pattern: str
    render: Callable[[], str]


#: Each block by name.
BLOCKS: dict[str, Block] = {
    "status": Block(
        "smc_runtime.h",
        _BODY + r"typedef int smc_status;\n\n#define SMC_STATUS_COUNT \d+\n",
        lambda: _enum([(s.enum, s.doc) for s in STATUSES], "smc_status", "SMC_STATUS_COUNT"),
    ),
    "law": Block(
        "smc_runtime.h",
        _BODY + r"typedef int smc_law;\n\n#define SMC_LAW_COUNT \d+\n",
        lambda: _enum([(law.enum, law.summary) for law in LAWS], "smc_law", "SMC_LAW_COUNT"),
    ),
    "switching": Block(
        "smc_runtime.h",
        _BODY + r"typedef int smc_switching;\n",
        lambda: _enum(list(zip([r.enum for r in READINGS], _columns([r.summary for r in READINGS]))), "smc_switching"),
    ),
    "estimator": Block(
        "smc_runtime.h",
        _BODY + r"typedef int smc_estimator_method;\n",
        lambda: _enum([(e.enum, e.summary) for e in ESTIMATORS], "smc_estimator_method"),
    ),
    "status_text": Block(
        "smc_runtime.c",
        r" *static const char \*const smc_status_text\[SMC_STATUS_COUNT\] = \{\n[^;]*?\n *\};\n",
        _status_text,
    ),
    "law_str": Block(
        "smc_runtime.c",
        r"const char \*smc_law_str\(int law\)\n\{\n[\s\S]*?\n\}\n",
        lambda: _name_function("smc_law_str", "law", [(law.enum, law.name) for law in LAWS]),
    ),
    "switching_str": Block(
        "smc_runtime.c",
        r"const char \*smc_switching_str\(int switching\)\n\{\n[\s\S]*?\n\}\n",
        lambda: _name_function("smc_switching_str", "switching", [(r.enum, r.name) for r in READINGS]),
    ),
}


def find(text: str, block: Block) -> re.Match[str]:
    """The one place of ``block`` in ``text`` (ValueError when there is none or more)."""
    found = list(re.finditer(block.pattern, text))
    if len(found) != 1:
        raise ValueError(f"{block.file}: {len(found)} places match {block.pattern!r}, expected 1")
    return found[0]


def drifted(sources: dict[str, str]) -> list[str]:
    """The names of the blocks whose text in ``sources`` (file name -> text) is not the rendered one."""
    return [name for name, b in BLOCKS.items() if find(sources[b.file], b).group(0) != b.render()]


def rewrite(text: str, file: str) -> str:
    """``text`` of the runtime file ``file`` with each of its blocks rendered afresh."""
    for b in BLOCKS.values():
        if b.file == file:
            m = find(text, b)
            text = text[: m.start()] + b.render() + text[m.end() :]
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite the blocks in runtime_c/")
    args = ap.parse_args(argv)
    files = sorted({b.file for b in BLOCKS.values()})
    sources = {f: (RUNTIME / f).read_text(encoding="utf-8") for f in files}
    try:
        if args.write:
            for f in files:
                new = rewrite(sources[f], f)
                if new != sources[f]:
                    (RUNTIME / f).write_text(new, encoding="utf-8")
            return 0
        names = drifted(sources)
    except ValueError as exc:
        print(f"runtime_c/{exc}", file=sys.stderr)
        return 1
    if names:
        print(
            f"runtime_c: the blocks {', '.join(names)} differ from the tables; "
            "run python tools/runtime/enums.py --write",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
