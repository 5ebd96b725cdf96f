"""Which inputs of a kernel can turn an output non-finite, read off its instructions.

``smcN_step`` refuses a non-finite input (``SMC_E_INPUT``) or switching state
(``SMC_E_STATE``) and a step whose outputs are not finite (``SMC_E_NONFINITE``), and it
checks the outputs anyway.  Where every entry of an input provably makes some checked output
non-finite when it is not finite itself, the output check already catches it: the step then
runs its kernel first, checks the outputs, and only on a failure looks for the cause in the
API's order (the state, dt, the input), so that the status is the same as if each had been
checked first.  :func:`uncovered` finds the entries for which that does not hold (an input
the kernel does not read, or reads only through a comparison, a sign, a clamp, a tanh ...):
those the step checks before its kernel as before.

The argument is IEEE arithmetic, exactly as the C evaluates it (no -ffast-math): a
non-finite operand (an infinity or a NaN) makes the result of ``x + y``, ``x - y``, ``x * y``
(``inf * 0`` is NaN), ``-x``, ``x * x``, ``2 x``, ``|x|``, ``sqrt(x)``, ``sin(x)``, ``cos(x)``
non-finite whatever the other operand, and so does a non-finite numerator of ``x / y``.  Any
other operation (a denominator, ``tanh``, ``sign``, ``fmin``/``fmax``, comparisons,
conditionals, ``exp``) may map a non-finite value to a finite one and ends the propagation.
The set of entries found is therefore an upper bound of those that need their own check.
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

__all__ = ["uncovered"]

#: operations whose result is non-finite when any operand is
_ALL_OPERANDS = frozenset(
    {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_FABS, ca.OP_SQRT, ca.OP_SIN, ca.OP_COS}
)
#: operations whose result is non-finite when their first operand is
_FIRST_OPERAND = frozenset({ca.OP_DIV, ca.OP_ASSIGN})


def uncovered(f: ca.Function, inputs: Sequence[str], output: int, checked: int) -> dict[str, list[int]]:
    """The entries of ``inputs`` whose non-finite value may leave the checked outputs finite.

    Parameters
    ----------
    f : casadi.Function
        An SX Function (straight-line code).
    inputs : sequence of str
        Names of the inputs to analyse.
    output : int
        Index of the output that is checked.
    checked : int
        The number of its first entries that are checked.

    Returns
    -------
    dict
        Input name -> sorted list of its entries (nonzero indices) not proven covered.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: the coverage analysis needs an SX Function")
    index = {f.name_in(i): i for i in range(f.n_in())}
    bit: dict[tuple[int, int], int] = {}
    for name in inputs:
        i = index[name]
        for k in range(f.nnz_in(i)):
            bit[i, k] = 1 << len(bit)
    work: dict[int, int] = {}
    covered = 0
    for k in range(f.n_instructions()):
        op, i_, o_ = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            work[o_[0]] = 0
        elif op == ca.OP_INPUT:
            work[o_[0]] = bit.get((i_[0], i_[1]), 0)
        elif op == ca.OP_OUTPUT:
            if o_[0] == output and o_[1] < checked:
                covered |= work[i_[0]]
        elif op in _ALL_OPERANDS:
            mask = 0
            for j in i_:
                if j >= 0:
                    mask |= work[j]
            work[o_[0]] = mask
        elif op in _FIRST_OPERAND:
            work[o_[0]] = work[i_[0]]
        else:
            for j in o_:
                work[j] = 0
    out: dict[str, list[int]] = {}
    for name in inputs:
        i = index[name]
        out[name] = [k for k in range(f.nnz_in(i)) if not covered & bit[i, k]]
    return out


#: the fields of smcN_input, n entries each, in the order of the step kernel's input ``in``
INPUT_FIELDS = ("q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref")


def _runs(entries: Sequence[int], n: int, fields: Sequence[str], array: str) -> list[dict[str, Any]]:
    """Runs of consecutive entries within one field: ``{"array", "start", "count"}`` each."""
    runs: list[dict[str, Any]] = []
    for k in entries:
        field, j = fields[k // n], k % n
        last = runs[-1] if runs else None
        if last is not None and last["field"] == field and last["start"] + last["count"] == j:
            last["count"] += 1
        else:
            runs.append({"field": field, "array": array.format(field), "start": j, "count": 1})
    return runs


def step_uncovered(spec: Any, n: int) -> dict[str, list[int]]:
    """:func:`uncovered` for a step kernel as ``smcN_step`` checks it: the blocks of its
    output before ``zdot`` (s, tau_sw, tau_unsat or tau) and z[k+1], which the step's loop
    computes in C as z + dt z' (z + 0 while frozen): a sum, non-finite when z is, unless the
    bound z_max is compiled in (a clip proves nothing), so z counts as covered without it.

    Parameters
    ----------
    spec : FunctionSpec
        A step kernel (``out_blocks`` ending with ``zdot``, ``pk_parts`` naming the protections
        compiled in).
    n : int

    Returns
    -------
    dict
        Input name (``in``, ``z``) -> the uncovered entries.
    """
    blocks = spec.out_blocks
    un = uncovered(spec.function, ("in", "z"), 0, blocks.index("zdot") * n)
    if "z_max" not in [name for name, _ in spec.pk_parts]:
        un["z"] = []
    return un


def step_prechecks(step_specs: Sequence[Any], n: int) -> list[dict[str, Any]]:
    """What ``smcN_step`` checks before its kernel, per group of step kernels: the entries of
    the input ``in`` and of ``z`` that the kernel's output check does not cover
    (:func:`step_uncovered`).

    Parameters
    ----------
    step_specs : sequence of FunctionSpec
        The step kernels in the order of their indices (1, 2, ...).
    n : int

    Returns
    -------
    list of dict
        ``{"indices": [kernel index, ...], "checks": [{"array", "start", "count"}, ...]}``, one
        per distinct set of checks, kernels without any left out.
    """
    groups: dict[tuple[tuple[str, int, int], ...], dict[str, Any]] = {}
    for index, s in enumerate(step_specs, start=1):
        un = step_uncovered(s, n)
        checks = _runs(un["in"], n, INPUT_FIELDS, "in->{}") + _runs(un["z"], n, ("z",), "ctrl->{}")
        if checks:
            key = tuple((c["array"], c["start"], c["count"]) for c in checks)
            groups.setdefault(key, {"indices": [], "checks": checks})["indices"].append(index)
    return list(groups.values())
