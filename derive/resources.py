"""Where smcgen's data files are: templates, the C runtime, the robot presets, the cache.

In a source checkout they are the repository's top-level ``templates/``, ``runtime_c/`` and
``robots/``; in an installed wheel the build maps the same folders into the package as
``derive/_data/...``.  Nothing else in the package knows the difference.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PACKAGE", "SOURCE_ROOT", "data_dir", "TEMPLATES", "RUNTIME", "ROBOTS", "cache_dir"]

PACKAGE = Path(__file__).resolve().parent
_DATA = PACKAGE / "_data"
# the repository root when running from a checkout (None in an installed wheel)
SOURCE_ROOT: Path | None = PACKAGE.parent if (PACKAGE.parent / "templates").is_dir() and not _DATA.is_dir() else None


def data_dir(name: str) -> Path:
    """The folder ``name`` (``templates``, ``runtime_c`` or ``robots``) of this installation."""
    packaged = _DATA / name
    if packaged.is_dir():
        return packaged
    if SOURCE_ROOT is not None:
        return SOURCE_ROOT / name
    raise FileNotFoundError(f"smcgen's data folder {name!r} is missing from this installation ({packaged})")


TEMPLATES = data_dir("templates")
RUNTIME = data_dir("runtime_c")
ROBOTS = data_dir("robots")


def cache_dir(*parts: str) -> Path:
    """A folder under the user's cache directory (``$XDG_CACHE_HOME/smcgen``, else ``~/.cache/smcgen``);
    ``$SMCGEN_CACHE_DIR`` overrides the base.  Never inside the package or the working directory."""
    base = os.environ.get("SMCGEN_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = os.path.join(xdg, "smcgen") if xdg else os.path.join(os.path.expanduser("~"), ".cache", "smcgen")
    return Path(base).joinpath(*parts)
