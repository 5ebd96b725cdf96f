"""The closed-form nominal model of derive/codegen/dense.py against the O(n) programs.

H0 (with the armature), M0 qd + G0 and the friction equal plant.inverse_dynamics and
plant.mass_matrix to rounding on random general chains (lateral centres of mass, offsets,
senses of both signs, gravity along both axes), n = 1 ... 4, and a step kernel of every law at
n = 2 equals the kernel built from the O(n) programs (controller.DENSE_H_MAX_N = 0).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from derive.codegen import controller, dense, plant
from derive.model.dynamics import derive_dynamics
from derive.model.params import PARAM_LAYOUT, param_count


def _random_params(rng, n):
    pv, k = rng.uniform(0.2, 2.0, param_count(n)), 0
    for name, per_joint, *_ in PARAM_LAYOUT:
        w = n if per_joint else 1
        if name == "sense":
            pv[k : k + w] = rng.choice([-1.0, 1.0], w)
        elif name in ("offset", "lcy", "gx", "lc"):
            pv[k : k + w] = rng.uniform(-1.0, 1.0, w)
        k += w
    return pv


@pytest.mark.parametrize("n", (1, 2, 3, 4))
def test_dense_model_equals_the_programs(n):
    rng = np.random.default_rng(7 + n)
    model = derive_dynamics(n)
    q, qd, v, p = (ca.SX.sym(nm, k) for nm, k in (("q", n), ("qd", n), ("v", n), ("p", param_count(n))))
    H, h = dense.dense_model(q, qd, p, n)
    Hm = ca.vertcat(*[ca.horzcat(*row) for row in H])
    tau = ca.mtimes(Hm, v) + ca.vertcat(*h) + plant.joint_friction(qd, p, n, 0.0)
    ref = plant.inverse_dynamics(model, q, qd, v, p)
    f = ca.Function("f", [q, qd, v, p], [tau, ref, Hm, plant.mass_matrix(model, q, p)])
    for _ in range(40):
        got, want, Hd, Hr = (
            np.asarray(x)
            for x in f(rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), _random_params(rng, n))
        )
        assert np.max(np.abs(got - want)) <= 1e-13 * max(1.0, np.max(np.abs(want))), n
        assert np.max(np.abs(Hd - Hr)) <= 1e-13 * max(1.0, np.max(np.abs(Hr))), n
        assert np.array_equal(Hd, Hd.T)


def _kernels(n):
    """{step kernel name: (step, derive)} of every law and reading at n links."""
    specs = controller.build_functions(derive_dynamics(n), "t_")
    derive = {(s.law, s.reading): s.function for s in specs if s.kind == "derive"}
    return {s.name: (s.function, derive[s.law, s.reading]) for s in specs if s.kind == "step"}


def test_step_kernels_equal_the_o_n_ones(monkeypatch):
    rng = np.random.default_rng(3)
    fast = _kernels(2)
    monkeypatch.setattr(controller, "DENSE_H_MAX_N", 0)
    slow = _kernels(2)
    assert set(fast) == set(slow) and len(fast) == 7
    for name, (step, der) in fast.items():
        step_o, der_o = slow[name]
        assert step.n_instructions() < step_o.n_instructions(), name
        for _ in range(20):
            x = [rng.uniform(0.2, 1.5, step.nnz_in(i)) for i in range(4)]
            x[2] = np.array([1e-3])
            got = np.asarray(step(*x, der(x[3])[0])).ravel()
            want = np.asarray(step_o(*x, der_o(x[3])[0])).ravel()
            assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.max(np.abs(want))), name
