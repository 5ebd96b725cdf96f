"""The library's self-description ``smcN_describe()`` (``smcN_describe.c`` / ``.h``): what
:func:`~derive.codegen.clib.load_library` needs to call a compiled library, as data the library
itself returns -- its dimensions, the size of ``smc_real``, every struct of its header with
each field's type, array dimensions and offset, the values of ``smc_law`` and
``smc_switching``, and the laws and readings compiled in.

Each entry is a line of words (its meaning) and a number the C compiler computes
(``sizeof``, ``offsetof``, an enumerator, a macro), so a mirror built from the words and
checked against the numbers has the compiler's layout.  The words of the struct entries are
read here, at generation time, from the header just rendered (:func:`parse_header`), so the
header's template stays the one place the structs are declared.  A firmware that does not call
``smcN_describe`` links nothing of it (``-ffunction-sections -fdata-sections --gc-sections``).

Entry words (one entry per line of ``names``; its number in ``values``):

* ``n``: joints (``{PU}NQ``); ``real``: ``sizeof(smc_real)``; ``macro NAME``: ``{PU}NAME``;
* ``struct NAME``: ``sizeof({P}NAME)``;
* ``field STRUCT NAME TYPE DIM...``: ``offsetof({P}STRUCT, NAME)``; TYPE is ``real``, ``int``
  or a struct's NAME; the array dimensions follow (none for a scalar);
* ``law NAME`` / ``reading NAME``: the enumerator's value (every law and reading of
  :mod:`derive.model.laws`); ``built law NAME`` / ``built reading NAME``: compiled in (its
  value the enumerator's too).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

from ..model.laws import LAWS, READINGS

__all__ = ["parse_header", "Entry", "entries", "MACROS"]

#: the header's integer macros the description carries (``macro NAME``; each a plain number, so that
#: its cast to size_t is of a constant, not of a composite expression: MISRA 10.8)
MACROS = ("NQ", "NP", "NCHAIN", "NPK", "NDK", "THETA_PER_JOINT")

_STRUCT_RE = re.compile(r"typedef struct \{\n(.*?)\n\} (\w+);", re.S)
_FIELD_RE = re.compile(r"^\s*(smc_real|int|\w+)\s+(\w+)((?:\s*\[[^\]]+\])*)\s*;")
_DEFINE_RE = re.compile(r"^#define (\w+) (\d+)\s*(?:/\*.*)?$", re.M)


def parse_header(text: str, prefix: str) -> dict[str, list[tuple[str, str, tuple[int, ...]]]]:
    """``{struct: [(field, base type, dims)]}`` of every ``typedef struct`` of a generated header.

    Array sizes may use the header's integer macros (``SMCN_NQ``, ``SMCN_NPK``, ...) and
    ``+ - * ( )``.  ``prefix`` is the library's symbol prefix (``smc2_``); struct names and
    struct-typed fields' types are given without it.
    """
    macros = {m.group(1): int(m.group(2)) for m in _DEFINE_RE.finditer(text)}
    PU = prefix.upper()
    if f"{PU}NQ" in macros:
        macros.setdefault(f"{PU}NX", 3 * macros[f"{PU}NQ"])
    out: dict[str, list[tuple[str, str, tuple[int, ...]]]] = {}
    for body, name in _STRUCT_RE.findall(text):
        fields: list[tuple[str, str, tuple[int, ...]]] = []
        for line in body.splitlines():
            line = re.sub(r"/\*.*?\*/", "", line).strip()
            if not line:
                continue
            m = _FIELD_RE.match(line)
            if not m:
                raise ValueError(f"{name}: cannot read the field declaration {line!r}")
            dims = []
            for d in re.findall(r"\[([^\]]+)\]", m.group(3)):
                expr = re.sub(r"\b[A-Z_][A-Z0-9_]*\b", lambda mm: str(macros[mm.group(0)]), d)
                if not re.fullmatch(r"[\d\s()+*-]+", expr):
                    raise ValueError(f"{name}.{m.group(2)}: array size {d!r}")
                dims.append(int(eval(expr)))  # noqa: S307 - digits and + - * ( ) only
            base = m.group(1)
            if base not in ("smc_real", "int"):
                base = base[len(prefix) :] if base.startswith(prefix) else base
            fields.append((m.group(2), "real" if base == "smc_real" else base, tuple(dims)))
        out[name[len(prefix) :] if name.startswith(prefix) else name] = fields
    return out


@dataclass(frozen=True)
class Entry:
    """One entry of the description: its words and the C expression of its number."""

    words: str
    value: str


def entries(header: str, prefix: str, laws: Sequence[str], readings: Sequence[str]) -> list[Entry]:
    """The entries of ``smcN_describe`` for the rendered header ``header`` of the library with
    symbol prefix ``prefix``, ``laws`` and ``readings`` compiled in."""
    PU = prefix.upper()
    out = [Entry("n", f"(size_t){PU}NQ"), Entry("real", "sizeof(smc_real)")]
    out += [Entry(f"macro {m}", f"(size_t){PU}{m}") for m in MACROS if re.search(rf"^#define {PU}{m}\b", header, re.M)]
    for sname, fields in parse_header(header, prefix).items():
        out.append(Entry(f"struct {sname}", f"sizeof({prefix}{sname})"))
        for fname, base, dims in fields:
            words = " ".join(["field", sname, fname, base, *map(str, dims)])
            out.append(Entry(words, f"offsetof({prefix}{sname}, {fname})"))
    out += [Entry(f"law {law.name}", f"(size_t){law.enum}") for law in LAWS]
    out += [Entry(f"reading {r.name}", f"(size_t){r.enum}") for r in READINGS]
    out += [Entry(f"built law {law.name}", f"(size_t){law.enum}") for law in LAWS if law.name in laws]
    out += [Entry(f"built reading {r.name}", f"(size_t){r.enum}") for r in READINGS if r.name in readings]
    return out
