"""The library's self-description ``smcN_describe()`` (``smcN_describe.c`` / ``.h``): what
:func:`~derive.codegen.clib.load_library` needs to call a compiled library, as data the library
itself returns -- its dimensions, the size of ``smc_real``, every struct of its header with
each field's type, array dimensions and offset, the values of ``smc_law`` and
``smc_switching``, and the laws and readings compiled in.

Each entry is a line of words (its meaning) and a number the C compiler computes
(``sizeof``, ``offsetof``, an enumerator, a macro), so a mirror built from the words and
checked against the numbers has the compiler's layout.  The words of the struct entries come
from the plan's table of the header's structs (:mod:`derive.codegen.structs`), the one the
header's template declares them from, so that the header and its description cannot disagree.
A firmware that does not call ``smcN_describe`` links nothing of it (``-ffunction-sections
-fdata-sections --gc-sections``).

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

from dataclasses import dataclass
from typing import Sequence

from ..model.laws import LAWS, READINGS
from .structs import CStruct

__all__ = ["Entry", "entries", "MACROS"]

#: the header's integer macros the description carries (``macro NAME``; each a plain number, so that
#: its cast to size_t is of a constant, not of a composite expression: MISRA 10.8)
MACROS = ("NQ", "NP", "NCHAIN", "NPK", "NDK", "THETA_PER_JOINT")


@dataclass(frozen=True)
class Entry:
    """One entry of the description: its words and the C expression of its number."""

    words: str
    value: str


def entries(structs: Sequence[CStruct], prefix: str, laws: Sequence[str], readings: Sequence[str]) -> list[Entry]:
    """The entries of ``smcN_describe`` for the header's ``structs`` of the library with symbol
    prefix ``prefix``, ``laws`` and ``readings`` compiled in."""
    PU = prefix.upper()
    out = [Entry("n", f"(size_t){PU}NQ"), Entry("real", "sizeof(smc_real)")]
    out += [Entry(f"macro {m}", f"(size_t){PU}{m}") for m in MACROS]
    for s in structs:
        out.append(Entry(f"struct {s.name}", f"sizeof({prefix}{s.name})"))
        for f in s.fields:
            words = " ".join(["field", s.name, f.name, f.type, *(str(d.value) for d in f.dims)])
            out.append(Entry(words, f"offsetof({prefix}{s.name}, {f.name})"))
    out += [Entry(f"law {law.name}", f"(size_t){law.enum}") for law in LAWS]
    out += [Entry(f"reading {r.name}", f"(size_t){r.enum}") for r in READINGS]
    out += [Entry(f"built law {law.name}", f"(size_t){law.enum}") for law in LAWS if law.name in laws]
    out += [Entry(f"built reading {r.name}", f"(size_t){r.enum}") for r in READINGS if r.name in readings]
    return out
