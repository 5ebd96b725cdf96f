"""Translate sympy expression trees and straight-line programs into CasADi SX.

A real tree walk (no printing and re-parsing): every sympy node is mapped to the CasADi
operation it denotes, each distinct node once (a memo keyed by the node), so that shared
subexpressions stay shared in the SX graph.  :class:`~derive.model.dynamics.Program` assignments
are translated in order, so an intermediate used many times is one SX node.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import casadi as ca
import sympy as sp

if TYPE_CHECKING:
    from ..model.dynamics import Program

__all__ = ["Translator", "program_to_casadi"]

_FUNCS = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.tanh: ca.tanh,
    sp.sign: ca.sign,
    sp.Abs: ca.fabs,
}


class Translator:
    """Map sympy expressions to CasADi SX given values for their free symbols.

    Parameters
    ----------
    env : mapping of sympy.Symbol to casadi.SX
        Values of the free symbols (scalars).
    """

    def __init__(self, env: Mapping[sp.Symbol, ca.SX]) -> None:
        self.env: dict[sp.Symbol, ca.SX] = dict(env)
        self.memo: dict[sp.Expr, ca.SX] = {}

    def bind(self, sym: sp.Symbol, value: ca.SX) -> None:
        """Give ``sym`` a value (used for program assignments)."""
        self.env[sym] = value

    def __call__(self, expr: Any) -> ca.SX:
        expr = sp.sympify(expr)
        hit = self.memo.get(expr)
        if hit is not None:
            return hit
        out = self._translate(expr)
        self.memo[expr] = out
        return out

    def _translate(self, e: sp.Expr) -> ca.SX:
        if e.is_Symbol:
            try:
                return self.env[e]
            except KeyError:
                raise KeyError(f"no value bound for symbol {e}") from None
        if e.is_Number:
            if e.is_Integer or e.is_Rational or e.is_Float:
                return ca.SX(float(e))
            raise TypeError(f"cannot translate number {e!r}")
        if e.is_Add:
            args = [self(a) for a in e.args]
            acc = args[0]
            for a in args[1:]:
                acc = acc + a
            return acc
        if e.is_Mul:
            coeff, rest = e.as_coeff_Mul()
            if coeff == -1:
                return -self(rest)
            args = [self(a) for a in e.args]
            acc = args[0]
            for a in args[1:]:
                acc = acc * a
            return acc
        if e.is_Pow:
            base, ex = e.args
            b = self(base)
            if ex.is_Integer:
                k = int(ex)
                if k == 2:
                    return b * b
                if k == -1:
                    return 1 / b
                if k > 0:
                    return b**k
                return 1 / (b ** (-k))
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            return b ** self(ex)
        f = _FUNCS.get(e.func)
        if f is not None:
            return f(self(e.args[0]))
        raise TypeError(f"cannot translate {type(e).__name__}: {e}")


def program_to_casadi(program: Program, inputs: Mapping[str, Sequence[ca.SX]]) -> list[ca.SX]:
    """Evaluate a :class:`~derive.model.dynamics.Program` on CasADi values.

    Parameters
    ----------
    program : Program
        Straight-line program from :mod:`derive.model.dynamics`.
    inputs : mapping of str to sequence of casadi.SX
        For each named input of the program (``q``, ``qd``, ``v``, ``p``), its values.

    Returns
    -------
    list of casadi.SX
        The program's outputs.
    """
    env: dict[sp.Symbol, ca.SX] = {}
    for name, syms in program.inputs.items():
        vals = inputs[name]
        if len(vals) != len(syms):
            raise ValueError(f"input {name!r} needs {len(syms)} values, got {len(vals)}")
        for s, v in zip(syms, vals):
            env[s] = v
    tr = Translator(env)
    for sym, expr in program.assignments:
        tr.bind(sym, tr(expr))
    return [tr(o) for o in program.outputs]
