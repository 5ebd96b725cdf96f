#!/usr/bin/env python3
"""cppcheck's MISRA addon (``misra.py``) with its rule-8.2 token lookup made linear.

cppcheck runs this script in place of ``misra.py`` (``check.py`` passes it as the addon of a
JSON addon file and names the installed ``misra.py`` in ``$SMC_MISRA_ADDON``).  It executes the
installed addon's own source, unchanged but for one line: rule 8.2's helper
``getFollowingRawTokens`` looks for a token's raw-token twin by scanning every raw token of
the file, once per pointer variable, which is quadratic in the file's size (on a six-link
library's kernels, 1,010 pointers times the raw tokens of a 430 kB file: 60 % of the addon's
time).  Here the scan is over a dictionary's entry for the token's (file, line, column), built
once per file, which holds exactly the raw tokens the scan's test would accept, in the same
order, so the rule reports what it reported before.

``check.py`` only uses this script when :func:`patched_source` finds the line it replaces;
with any other addon version it runs the addon as it is.  tests/test_misra.py holds the two
to the same findings on a library with function pointers.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: the line of misra.py that scans every raw token, and what replaces it
_SCAN = "            for rawToken in rawTokens:\n"
_HEAD = "        def getFollowingRawTokens(rawTokens, token, count):\n            following =[]\n"
_INDEXED = "            for rawToken in _smc_raw_twins(rawTokens).get((token.file, token.linenr, token.column), ()):\n"


def patched_source(src: str) -> str | None:
    """``src`` (misra.py's text) with the scan replaced, or None when the addon is not the one
    this patch was written for (the helper's first lines must appear exactly once)."""
    if src.count(_HEAD + _SCAN) != 1:
        return None
    return src.replace(_HEAD + _SCAN, _HEAD + _INDEXED)


_TWINS: dict[int, tuple[list, dict]] = {}


def _smc_raw_twins(raw_tokens: list) -> dict:
    """The raw tokens grouped by (file, line, column), in their order (cached per list)."""
    hit = _TWINS.get(id(raw_tokens))
    if hit is None or hit[0] is not raw_tokens:
        index: dict = {}
        for t in raw_tokens:
            index.setdefault((t.file, t.linenr, t.column), []).append(t)
        hit = _TWINS[id(raw_tokens)] = (raw_tokens, index)
    return hit[1]


def main() -> None:
    addon = Path(os.environ["SMC_MISRA_ADDON"])
    src = patched_source(addon.read_text())
    if src is None:
        raise SystemExit(f"linear_addon.py: {addon} is not the addon this patch was written for")
    sys.path.insert(0, str(addon.parent))  # its imports: cppcheckdata, cppcheck
    sys.argv[0] = str(addon)
    # the addon reads its own file (__file__) for the list of rules it implements
    scope = {"__name__": "__main__", "__file__": str(addon), "_smc_raw_twins": _smc_raw_twins}
    exec(compile(src, str(addon), "exec"), scope)


if __name__ == "__main__":
    main()
