"""Bad command-line input and the converters of option text to typed values.

A converter returns the typed value (``float``, ``int``, a tuple) or raises :class:`UsageError`
with the one line the user sees (``smcgen: error: ...``, exit status 2).  The command line
(``derive.cli``) converts options with them when it parses; the studies' command functions
(``derive.studies.simulation``, ``derive.studies.design_run``) use them for what only a robot
file can check (a list needs one value per joint).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

__all__ = [
    "UsageError",
    "Given",
    "given",
    "int_in",
    "number",
    "float_list",
    "number_list",
    "number_pair",
    "choice_list",
    "parse_uncertainty",
    "check_out",
]


class UsageError(Exception):
    """Bad command-line input; reported as one line and exit status 2."""


class Given(float):
    """A number as the user typed it: a ``float`` that remembers its text (``.text``), so that
    a check made after parsing can quote the input as given (``got '5'``)."""

    text: str

    def __new__(cls, value: float, text: str) -> Given:
        self = super().__new__(cls, value)
        self.text = text
        return self

    def __reduce__(self) -> tuple[Any, ...]:  # pickled (to worker processes) as a plain float
        return (float, (float(self),))


def given(x: float) -> str:
    """``repr`` of the text a value was given as (of the value itself for a default)."""
    return repr(x.text) if isinstance(x, Given) else repr(x)


# ---------------------------------------------------------------------------------------
# converters: text -> typed value, or a UsageError naming the option
# ---------------------------------------------------------------------------------------
def int_in(what: str, lo: int = 1, hi: int | None = None) -> Callable[[str], int]:
    """An integer in ``lo ... hi`` (``hi`` None: no upper bound)."""

    def convert(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise UsageError(f"{what} must be an integer, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            rng = f"{lo} ... {hi}" if hi is not None else f">= {lo}"
            raise UsageError(f"{what} must be in {rng}, got {v}")
        return v

    return convert


def number(
    what: str, positive: bool = False, nonneg: bool = False, at_least: float | None = None
) -> Callable[[str], float]:
    """A finite number (``> 0`` with ``positive``, ``>= 0`` with ``nonneg``; ``>= at_least``
    too when given); a :class:`Given`, which remembers its text."""

    def convert(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise UsageError(f"{what} must be a number, got {text!r}") from None
        if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
            cond = " > 0" if positive else (" >= 0" if nonneg else "")
            raise UsageError(f"{what} must be a finite number{cond}, got {text!r}")
        if at_least is not None and v < at_least:
            raise UsageError(f"{what} must be >= {at_least:g}, got {text!r}")
        return Given(v, text)

    return convert


def float_list(text: str | float | None, n: int, what: str) -> list[float] | None:
    """Comma-separated numbers, one per joint (one value: every joint); None stays None, a
    number (an option's default) is every joint's value."""
    if text is None:
        return None
    if isinstance(text, (int, float)):
        text = repr(float(text))
    try:
        vals = [float(p) for p in text.split(",")]
    except ValueError:
        raise UsageError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if len(vals) == 1 and n > 1:
        vals = vals * n
    if len(vals) != n:
        raise UsageError(f"{what} needs {n} values (one per joint), got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} must be finite, got {text!r}")
    return vals


def number_list(what: str, k: int) -> Callable[[str], tuple[float, ...]]:
    """Exactly ``k`` comma-separated finite numbers (one value: all ``k``)."""

    def convert(text: str) -> tuple[float, ...]:
        vals = float_list(text, k, what)
        assert vals is not None
        return tuple(vals)

    return convert


def number_pair(what: str) -> Callable[[str], tuple[float, float]]:
    """Two numbers ``lo,hi`` with ``lo <= hi``."""

    def convert(text: str) -> tuple[float, float]:
        if len(text.split(",")) != 2:
            raise UsageError(f"{what}: expected two numbers lo,hi, got {text!r}")
        lo, hi = number_list(what, 2)(text)
        if lo > hi:
            raise UsageError(f"{what}: expected lo,hi with lo <= hi, got {text!r}")
        return lo, hi

    return convert


def choice_list(text: str, allowed: Sequence[str], what: str) -> tuple[str, ...]:
    """A comma-separated subset of ``allowed``, in ``allowed``'s order."""
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise UsageError(f"{what}: unknown entry {bad[0] if bad else text!r} (choose from {', '.join(allowed)})")
    return tuple(x for x in allowed if x in items)


def parse_uncertainty(text: str, known: Sequence[str]) -> tuple[dict[str, float], dict[str, float]]:
    """``NAME=VALUE[%],...`` -> the relative (``%``, as fractions) and absolute half-widths."""
    rel: dict[str, float] = {}
    ab: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise UsageError(f"--uncertainty: expected NAME=VALUE[%], got {item!r}")
        name, val = (x.strip() for x in item.split("=", 1))
        if name not in known:
            raise UsageError(f"--uncertainty: unknown parameter {name!r} (choose from {', '.join(known)})")
        pct = val.endswith("%")
        v = number(f"--uncertainty {name}", nonneg=True)(val[:-1] if pct else val)
        (rel if pct else ab)[name] = v / 100.0 if pct else float(v)
    return rel, ab


def check_out(out: str, kind: str) -> None:
    """Fail now, before any work, when ``--out`` cannot be written.

    ``kind`` is ``"file"`` or ``"folder"``: what the command writes at ``out``.  The nearest
    existing ancestor must be a folder in which a file can be created (tried for real, so a
    read-only file system or a root-owned place is caught too); nothing is left behind.
    Every message names ``out`` as the user gave it.
    """
    import errno
    import tempfile

    from .model.safeio import shown_path

    shown = shown_path(out)
    path = os.path.abspath(out)
    if os.path.isdir(path) and kind == "file":
        raise UsageError(f"--out {shown}: is a folder; give the path of the {kind} to write")
    if os.path.exists(path) and not os.path.isdir(path) and kind == "folder":
        raise UsageError(
            f"--out {shown}: exists and is a file; give a folder path (it is created or replaced as a whole)"
        )
    parent = os.path.dirname(path)
    while not os.path.exists(parent):
        up = os.path.dirname(parent)
        if up == parent:
            break
        parent = up
    if not os.path.isdir(parent):
        raise UsageError(f"--out {shown}: {shown_path(parent)} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".smcgen-probe-", dir=parent)
    except OSError as exc:
        why = exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))
        raise UsageError(f"--out {shown}: cannot write into {shown_path(parent)}: {why}") from None
    os.close(fd)
    os.unlink(probe)
