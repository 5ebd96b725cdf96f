"""The README's layout tour names every module of the package, and only modules that exist."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _layout_rows() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    start = text.index("## Layout")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def test_readme_layout_names_every_module():
    rows = _layout_rows()
    named = set()
    # a row names modules as `derive/a/b.py` or, after one such, as `c.py` of the same folder
    for line in rows.splitlines():
        if not line.startswith("| `"):
            continue
        first = line.split("|")[1]
        folder = None
        for ref in re.findall(r"`([^`]+)`", first):
            if "/" in ref:
                folder = ref.rsplit("/", 1)[0]
                named.add(ref)
            elif folder is not None and ref.endswith(".py"):
                named.add(f"{folder}/{ref}")
    modules = {
        p.relative_to(REPO).as_posix()
        for p in (REPO / "derive").rglob("*.py")
        if p.name != "__init__.py" and "_data" not in p.parts
    }
    missing = sorted(modules - named)
    assert not missing, f"README's layout table does not name {missing}"
    stale = sorted(m for m in named if m.endswith(".py") and not (REPO / m).is_file())
    assert not stale, f"README's layout table names modules that do not exist: {stale}"
