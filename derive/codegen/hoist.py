"""Parameter hoisting: what a kernel computes from its parameters alone, computed once.

A controller step recomputes, at every call, quantities that depend only on its parameters:
the composite inertias and first moments of the nominal model (``J_a = I_a + m_a lc_a^2 +
l_a^2 sum m``, ``beta_a``), products of gains and masses.  A hand-written controller computes
them once, when its parameters are set.  :func:`hoist_parameters` does the same to any SX
kernel: it walks the kernel's instructions, marks every value that depends on the parameter
input alone, and cuts the graph where such a value meets one that depends on the per-call
inputs.  The values at the cut become the entries
of a derived block ``dk``:

* ``derive(pk) -> dk`` computes them (called by ``smcN_setup`` and ``smcN_update``);
* ``step(..., pk, dk)`` is the original kernel with those values read from ``dk``.

The two compute exactly the operations of the original kernel, on the same operands in the
same order (each instruction is rebuilt with ``SX.binary``/``SX.unary`` of its own opcode), so
``step(x, derive(pk))`` equals ``kernel(x, pk)`` bit for bit wherever the compiler evaluates
both as written (no contraction into fused multiply-adds), in either floating-point type.
A parameter entry the per-call computation uses as it is stays in ``pk`` (a copy into ``dk``
would cost a load and a store per entry in the derive kernel, and the memory), and so does a
negated entry (``-tau_max`` of a clamp): one negation of a value the step loads anyway costs
less there than a load, a negation and a store per entry in the derive kernel and a load in
the step.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["hoist_parameters"]

# kinds of a work-vector value while the instructions are replayed
_CONST, _PARAM_INPUT, _PARAM, _CALL = "c", "i", "p", "s"
_NEG_INPUT = "n"  # the negation of a parameter entry: recomputed where it is used


def hoist_parameters(
    f: ca.Function, pk_name: str, dk_name: str = "dk", derive_name: str | None = None
) -> tuple[ca.Function, ca.Function]:
    """Split an SX Function into a parameter-only part and the rest.

    Parameters
    ----------
    f : casadi.Function
        An SX Function (straight-line; no calls).
    pk_name : str
        Name of its parameter input.
    dk_name : str
        Name of the derived block, the new last input of the returned step Function.
    derive_name : str, optional
        Name of the derive Function (default ``f.name() + "_derive"``).

    Returns
    -------
    step : casadi.Function
        ``f``'s inputs, then ``dk_name``; ``f``'s outputs.  Its instructions are those of ``f``
        that depend on the per-call inputs.
    derive : casadi.Function
        ``derive(pk) -> dk``.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: parameter hoisting needs an SX Function")
    names = [f.name_in(i) for i in range(f.n_in())]
    pk_index = names.index(pk_name)
    ins = [ca.SX.sym(names[i], f.sparsity_in(i)) for i in range(f.n_in())]
    outs = [ca.SX.zeros(f.sparsity_out(i)) for i in range(f.n_out())]
    work: dict[int, tuple[str, ca.SX, int]] = {}  # work slot -> (kind, expression, producing instruction)
    cut: dict[int, ca.SX] = {}  # producing instruction -> its entry of dk
    d_sym: list[ca.SX] = []
    d_expr: list[ca.SX] = []

    def per_call(v: tuple[str, ca.SX, int]) -> ca.SX:
        """The value as an operand of a per-call instruction: a computed parameter value through dk."""
        kind, e, k = v
        if kind != _PARAM:
            return e
        if k not in cut:
            cut[k] = ca.SX.sym(f"{dk_name}_{len(d_sym)}")
            d_sym.append(cut[k])
            d_expr.append(e)
        return cut[k]

    for k in range(f.n_instructions()):
        op, i_, o_ = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            work[o_[0]] = (_CONST, ca.SX(f.instruction_constant(k)), k)
        elif op == ca.OP_INPUT:
            kind = _PARAM_INPUT if i_[0] == pk_index else _CALL
            work[o_[0]] = (kind, ins[i_[0]].nz[i_[1]], k)
        elif op == ca.OP_OUTPUT:
            outs[o_[0]].nz[o_[1]] = per_call(work[i_[0]])
        else:
            vs = [work[j] for j in i_]
            if op == ca.OP_CALL or len(o_) != 1 or len(vs) not in (1, 2):
                raise TypeError(
                    f"{f.name()}: instruction {k} (op {op}, {len(vs)} operands, {len(o_)} results) "
                    "is not a scalar operation: parameter hoisting needs straight-line code without calls"
                )
            if op == ca.OP_NEG and vs[0][0] == _PARAM_INPUT:
                kind, es = _NEG_INPUT, [vs[0][1]]
            elif all(v[0] != _CALL for v in vs):
                kind, es = _PARAM, [v[1] for v in vs]
            else:
                kind, es = _CALL, [per_call(v) for v in vs]
            e = ca.SX.binary(op, es[0], es[1]) if len(es) == 2 else ca.SX.unary(op, es[0])
            work[o_[0]] = (kind, e, k)
    dk = ca.vertcat(*d_sym) if d_sym else ca.SX(0, 1)
    step_in = ins + [dk]
    step_names = names + [dk_name]
    out_names = [f.name_out(i) for i in range(f.n_out())]
    step = ca.Function(f.name(), step_in, outs, step_names, out_names)
    derive = ca.Function(
        derive_name or f"{f.name()}_derive",
        [ins[pk_index]],
        [ca.vertcat(*d_expr) if d_expr else ca.SX(0, 1)],
        [pk_name],
        [dk_name],
    )
    return step, derive
