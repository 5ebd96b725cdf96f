"""Parameter hoisting (derive/codegen/hoist.py): the step kernel without its parameter-only
arithmetic, and the derive kernel that computes it once, together equal the kernel they came
from, exactly (the same operations on the same operands), and the step repeats none of it."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from derive.codegen.controller import build_functions
from derive.codegen.hoist import hoist_parameters
from derive.model.dynamics import derive_dynamics
from derive.model.spec import CONTROL_LAWS, SWITCHING_READINGS


def _param_only_instructions(f: ca.Function, param_inputs) -> int:
    """Instructions of f that compute (not just load) a value from the inputs param_inputs alone
    (but for the negation of a loaded entry, which hoisting leaves where it is used)."""
    dep = {}
    count = 0
    for k in range(f.n_instructions()):
        op, i_, o_ = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            dep[o_[0]] = "c"
        elif op == ca.OP_INPUT:
            dep[o_[0]] = "l" if i_[0] in param_inputs else "x"  # a loaded parameter entry
        elif op == ca.OP_OUTPUT:
            continue
        else:
            kinds = {dep[j] for j in i_}
            only_params = "x" not in kinds and ("p" in kinds or "l" in kinds)
            if op == ca.OP_NEG and kinds == {"l"}:
                dep[o_[0]] = "p"
                continue
            dep[o_[0]] = "p" if only_params else ("c" if kinds == {"c"} else "x")
            count += only_params
    return count


def test_hoisting_a_small_function_is_exact_and_complete():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("pk", 3)
    j = p[0] + p[1] * p[2] ** 2  # parameter-only
    out = [ca.sin(x[0]) * j - p[1], x[1] * (p[0] * p[0]) + j * x[0], -p[2]]
    f = ca.Function("f", [x, p], [ca.vertcat(*out)], ["x", "pk"], ["y"])
    step, derive = hoist_parameters(f, "pk")
    assert [step.name_in(i) for i in range(step.n_in())] == ["x", "pk", "dk"]
    assert _param_only_instructions(f, {1}) > 0
    assert _param_only_instructions(step, {1, 2}) == 0
    # j and p0 p0 are computed once; p1 and -p2 (a negated entry) stay in pk
    assert derive.numel_out(0) == 2
    rng = np.random.default_rng(1)
    for _ in range(20):
        xv, pv = rng.normal(size=2), rng.normal(size=3)
        assert np.array_equal(np.array(f(xv, pv)), np.array(step(xv, pv, derive(pv))))


def test_a_function_call_is_refused():
    """Hoisting replays scalar operations: a call of another Function (OP_CALL) is refused, not
    rebuilt into something else."""
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    g = ca.Function("g", [a, b], [a * b + 1, a - b], {"never_inline": True})
    x, p = ca.SX.sym("x", 2), ca.SX.sym("pk", 3)
    f = ca.Function("f", [x, p], [g(p[0], p[1])[0] * x[0]], ["x", "pk"], ["y"])
    with pytest.raises(TypeError, match="without calls"):
        hoist_parameters(f, "pk")


def test_a_function_without_parameter_arithmetic_has_an_empty_block():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("pk", 2)
    f = ca.Function("f", [x, p], [x * p], ["x", "pk"], ["y"])
    step, derive = hoist_parameters(f, "pk")
    assert derive.numel_out(0) == 0 and step.numel_in(2) == 0
    assert np.array_equal(np.array(f([1.0, 2.0], [3.0, 4.0])), np.array(step([1.0, 2.0], [3.0, 4.0], [])))


@pytest.mark.parametrize("n", (1, 2, 3, 6))
def test_step_kernels_repeat_no_parameter_arithmetic_and_equal_the_unsplit_kernel(n):
    """Every law and reading: the emitted step computes nothing from pk and dk alone.  The kernel
    before the split (rebuilt by composing the two) has parameter arithmetic; hoisting it again
    gives a step and derive pair that equal it bit for bit on random inputs."""
    model = derive_dynamics(n)
    specs = build_functions(model, "t_", SWITCHING_READINGS, CONTROL_LAWS)
    steps = {(s.law, s.reading): s for s in specs if s.kind == "step"}
    derives = {(s.law, s.reading): s for s in specs if s.kind == "derive"}
    assert steps.keys() == derives.keys() and steps
    rng = np.random.default_rng(n)
    for key, s in steps.items():
        f, d = s.function, derives[key].function
        names = [f.name_in(i) for i in range(f.n_in())]
        ipk, idk = names.index("pk"), names.index("dk")
        assert idk == f.n_in() - 1
        assert _param_only_instructions(f, {ipk, idk}) == 0, key
        assert d.numel_out(0) >= n, key  # at least one composite inertia per link
        # the unsplit kernel: step with dk = derive(pk), as one Function of the same inputs
        syms = [ca.SX.sym(nm, f.sparsity_in(i)) for i, nm in enumerate(names[:-1])]
        whole = ca.Function(
            "whole",
            syms,
            f.call(syms + [d.call([syms[ipk]])[0]]),
            names[:-1],
            [f.name_out(i) for i in range(f.n_out())],
        )
        assert _param_only_instructions(whole, {ipk}) > _param_only_instructions(f, {ipk, idk})
        step2, derive2 = hoist_parameters(whole, "pk")
        assert _param_only_instructions(step2, {ipk, idk}) == 0, key
        for _ in range(3):
            args = [rng.uniform(0.2, 1.5, f.size1_in(i)) for i in range(f.n_in() - 1)]
            dk = d(args[ipk])
            dk = dk[0] if isinstance(dk, tuple) else dk  # (dk, piv): the pivots of H0(0) beside it
            for got, want in ((f(*args, dk), whole(*args)), (step2(*args, derive2(args[ipk])), whole(*args))):
                got = got if isinstance(got, tuple) else (got,)
                want = want if isinstance(want, tuple) else (want,)
                assert all(np.array_equal(np.array(a), np.array(b)) for a, b in zip(got, want)), key
