"""``smcgen derive``: the symbolic H, M, G of the planar n-link chain as text, LaTeX or JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import sympy as sp

from .dynamics import derive_dynamics

__all__ = ["SymbolicListing", "symbolic_listing"]


@dataclass(frozen=True)
class SymbolicListing:
    """The derived model of an n-link chain in one of the printed forms.

    Attributes
    ----------
    lines : tuple of str
        One printed line each (a JSON document is one line of several).
    """

    lines: tuple[str, ...]

    def render(self) -> str:
        """The listing as printed (each line ending in a newline)."""
        return "".join(line + "\n" for line in self.lines)

    def to_json(self) -> dict[str, Any]:
        """The JSON form's document (only for a listing made with ``fmt="json"``)."""
        doc: dict[str, Any] = json.loads("\n".join(self.lines))
        return doc


def symbolic_listing(n: int, fmt: str = "text") -> SymbolicListing:
    """H(q) qdd + M(q, qd) qd + G(q) = tau of the n-link chain: ``fmt`` ``text`` (H's upper
    triangle, M, G line by line), ``latex`` or ``json`` (every entry as SymPy's text)."""
    model = derive_dynamics(n)
    lines: list[str] = []
    if fmt == "json":
        out = {
            "n": n,
            "q": [str(s) for s in model.q],
            "qd": [str(s) for s in model.qd],
            "params": [str(s) for s in model.params],
            "H": [[str(model.H[i, j]) for j in range(n)] for i in range(n)],
            "M": [[str(model.M[i, j]) for j in range(n)] for i in range(n)],
            "G": [str(model.G[i, 0]) for i in range(n)],
        }
        lines.append(json.dumps(out, indent=1))
    elif fmt == "latex":
        lines.append(f"% planar {n}-link chain: H(q) qdd + M(q, qd) qd + G(q) = tau")
        lines.append("H = " + sp.latex(model.H))
        lines.append("M = " + sp.latex(model.M))
        lines.append("G = " + sp.latex(model.G))
    else:
        lines.append(f"# planar {n}-link chain: H(q) qdd + M(q, qd) qd + G(q) = tau")
        lines.append(f"# parameters: {' '.join(str(s) for s in model.params)}")
        for name, mat in (("H", model.H), ("M", model.M)):
            for i in range(n):
                for j in range(n):
                    if name == "H" and j < i:
                        continue
                    lines.append(f"{name}[{i + 1},{j + 1}] = {mat[i, j]}")
        for i in range(n):
            lines.append(f"G[{i + 1}] = {model.G[i, 0]}")
    return SymbolicListing(tuple(lines))
