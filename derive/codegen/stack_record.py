"""The recorded worst-case stack of generated libraries on the Cortex-M4F (``stack_record.json``).

The generator runs without a cross compiler, so it cannot measure a library's stack itself.
``make size`` / ``make stack-record`` measure it (``tools/cortexm/stack.py``: GCC's
``-fstack-usage`` frames over its call graph) and record the figures here, keyed by the digest
of the C the library is built from (:func:`digest`); a later generation of the same C finds
them (:func:`lookup`) and prints them in its README.  A change of the C changes the digest, so
a stale figure is never printed: the README then says that none is recorded, and the cross
test (``tests/test_stack.py``) that recomputes generated/n2's figure fails until it is
recorded again.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any, Mapping

RECORD = Path(__file__).resolve().parent / "stack_record.json"
#: the files of a library folder whose content determines the compiled code
_C_FILE = re.compile(r"(smc\w*|[A-Za-z_]\w*)\.(c|h)$")
_SKIP = {"example_main.c"}
_HASH = re.compile(r"\b[0-9a-f]{64}\b")


def digest(files: Mapping[str, str]) -> str:
    """sha256 over the library's C sources and headers (name -> text; other files ignored),
    with the generator's input hash blanked (it names the generator's sources, not the code: a
    change of the README template must not lose the record)."""
    h = hashlib.sha256()
    for name in sorted(files):
        if _C_FILE.fullmatch(name) and name not in _SKIP:
            data = _HASH.sub("#" * 64, files[name]).encode()
            h.update(f"{name}\0{len(data)}\0".encode())
            h.update(data)
    return h.hexdigest()


def digest_of_folder(gen: Path | str) -> str:
    """:func:`digest` of a generated library folder."""
    gen = Path(gen)
    return digest({p.name: p.read_text() for p in gen.iterdir() if p.is_file()})


def load(path: Path = RECORD) -> dict[str, Any]:
    """The whole record: {digest: {"n": n, "toolchain": text, "functions": {name: bytes}}}."""
    path = Path(path)
    rec: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    return rec


def lookup(files: Mapping[str, str], path: Path = RECORD) -> dict[str, Any] | None:
    """The recorded entry for these C sources, or None."""
    return load(path).get(digest(files))


def record(gen: Path | str, n: int, functions: Mapping[str, int], toolchain: str, path: Path = RECORD) -> str:
    """Record the exported functions' worst-case stack (bytes) for the library in ``gen``,
    replacing any earlier entry of the same n; returns the digest."""
    key = digest_of_folder(gen)
    rec = {k: v for k, v in load(path).items() if v.get("n") != n}
    rec[key] = {"n": n, "toolchain": toolchain, "functions": dict(sorted(functions.items()))}
    Path(path).write_text(json.dumps(dict(sorted(rec.items())), indent=2) + "\n")
    return key
