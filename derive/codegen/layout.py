"""Layout of the rendered C API: trailing comments aligned as the repository's ``.clang-format``
asks (clang-format's ``AlignTrailingComments``), so that the templates need not pad by hand.

The templates write a trailing block comment one space after its code; :func:`align_comments`
(the Jinja filter ``align_comments``) then moves the comments of each run of consecutive lines
to one column, the rule clang-format follows: a run is broken by a line without a trailing
comment (a blank line, code alone, a comment on its own line) and by a comment that cannot reach
the run's column within the width (or whose code reaches past the run's last possible column).
"""

from __future__ import annotations

import re

#: a line's trailing block comment: code, then ``/* ... */`` to the end of the line
_TRAILING = re.compile(r"^(?P<code>.*?\S)\s*(?P<comment>/\*(?:(?!\*/).)*\*/)\s*$")


def _split(line: str) -> tuple[str, str] | None:
    """(code, comment) of a line that ends with a one-line block comment after code, else None."""
    m = _TRAILING.match(line)
    if m is None:
        return None
    code = m.group("code")
    stripped = code.lstrip()
    if stripped.startswith(("/*", "*")) or code.count('"') % 2 == 1:  # a comment, or in a string
        return None
    return code, m.group("comment")


def align_comments(text: str, width: int = 100) -> str:
    """``text`` with the trailing block comments of consecutive lines aligned.

    Parameters
    ----------
    text : str
        Rendered C.
    width : int
        The column limit: a comment whose last column would pass it starts a new run.

    Returns
    -------
    str
        The same code; only the spaces before trailing comments change.
    """
    lines = text.split("\n")
    parts: list[tuple[str, str] | None] = []
    in_comment = False
    for line in lines:
        if in_comment:
            parts.append(None)
            in_comment = "*/" not in line
            continue
        parts.append(_split(line))
        opened = line.rfind("/*")
        in_comment = opened >= 0 and "*/" not in line[opened:]
    out = list(lines)
    run: list[int] = []
    lo, hi = 0, 0

    def flush() -> None:
        for k in run:
            code, comment = parts[k]  # type: ignore[misc]
            out[k] = code + " " * (lo - len(code)) + comment

    for k, pc in enumerate(parts):
        if pc is None:
            flush()
            run = []
            continue
        cmin = len(pc[0]) + 1
        cmax = width - len(pc[1]) if width >= len(pc[1]) else cmin
        if run and (cmin <= hi and cmax >= lo):
            lo, hi = max(lo, cmin), min(hi, cmax)
            run.append(k)
        else:
            flush()
            run, lo, hi = [k], cmin, cmax
    flush()
    return "\n".join(out)


def format_guard(block: str) -> str:
    """``block`` (declarations of value tables, one per line unless :func:`~derive.codegen.render.
    wrap_list` wrapped them) between ``/* clang-format off */`` and ``/* clang-format on */`` when
    a value list is wrapped over lines, else as it is: clang-format would lay a wrapped list out in
    columns of its own choosing, the tables keep one reviewed layout (the Jinja filter
    ``format_guard``).

    Parameters
    ----------
    block : str
        Rendered C lines, each ending with a newline.

    Returns
    -------
    str
    """
    lines = block.split("\n")
    if all(ln.rstrip().endswith(";") or ln.lstrip().startswith("/*") or not ln.strip() for ln in lines):
        return block
    indent = lines[0][: len(lines[0]) - len(lines[0].lstrip())]
    body = block if block.endswith("\n") else block + "\n"
    return f"{indent}/* clang-format off */\n{body}{indent}/* clang-format on */\n"
