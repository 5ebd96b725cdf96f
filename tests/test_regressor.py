"""The joint-torque regressor and base parameters (derive.model.regressor).

Checked against the sympy model's inverse dynamics, Pinocchio's joint-torque regressor (plus
the friction and armature columns, built here by hand) and for the rank of the base regressor.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_pinocchio import pinocchio_chain

from conftest import assert_rel_close, make_random_chain
from derive import PlanarChain, derive_dynamics
from derive.model import regressor as rg

NS = tuple(range(1, 9))


def _states(rng, n, N, scale=2.0):
    return (rng.uniform(-np.pi, np.pi, (N, n)), rng.uniform(-scale, scale, (N, n)), rng.uniform(-scale, scale, (N, n)))


def _terms(rng, n):
    return rng.uniform(0.0, 0.5, n), rng.uniform(0.0, 0.8, n), rng.uniform(0.0, 0.2, n)


@pytest.mark.parametrize("g", (0.0, 9.81))
@pytest.mark.parametrize("n", NS)
def test_regressor_equals_inverse_dynamics(n, g):
    """Y theta = H qdd + M qd + G + ia qdd + fv qd + fc sign(qd) at random chains and states."""
    rng = np.random.default_rng(300 + n + int(g))
    chain = make_random_chain(rng, n, g=g)
    fv, fc, ia = _terms(rng, n)
    nm = derive_dynamics(n).numeric(chain)
    q, qd, qdd = _states(rng, n, 4)
    tau = rg.torque(chain, q, qd, qdd, fv, fc, ia)
    for k in range(4):
        ref = nm.inverse_dynamics(q[k], qd[k], qdd[k]) + ia * qdd[k] + fv * qd[k] + fc * np.sign(qd[k])
        assert_rel_close(tau[k], ref, 1e-11, f"n={n} sample {k}")


@pytest.mark.parametrize("g", (0.0, 9.81))
@pytest.mark.parametrize("n", NS)
def test_base_regressor_full_rank_and_reproduces_tau(n, g):
    """Y = Y_base K; Y_base has full column rank 5n-2 (g = 0) or 5n-1 on random samples, and
    the base parameters K theta reproduce tau; the full Y is rank deficient by exactly the
    number of unidentifiable combinations."""
    rng = np.random.default_rng(700 + n + int(g))
    chain = make_random_chain(rng, n, g=g)
    fv, fc, ia = _terms(rng, n)
    q, qd, qdd = _states(rng, n, 8 * n + 10)
    Y = rg.regressor(chain.l, g, q, qd, qdd)
    Yb = rg.base_regressor(chain.l, g, q, qd, qdd)
    K = rg.base_map(chain.l, g != 0.0)
    nb = 5 * n - (1 if g else 2)
    assert K.shape == (nb, 7 * n) and len(rg.base_names(n, g != 0.0)) == nb
    paper = np.ones(7 * n, bool)
    paper[2::7] = False  # hy = 0: the paper's link, whose base parameters have no gamma
    assert_rel_close(Yb @ K[:, paper], Y[:, :, paper], 1e-12, "Y = Yb K")
    Yb2, Y2 = Yb.reshape(-1, nb), Y[:, :, paper].reshape(-1, 6 * n)
    assert np.linalg.matrix_rank(Yb2) == nb
    assert np.linalg.matrix_rank(Y2) == nb
    th = rg.phys_vector(chain, fv, fc, ia)
    assert_rel_close(Yb @ (K @ th), Y @ th, 1e-12, "base params reproduce tau")


@pytest.mark.parametrize("lateral", (False, True))
@pytest.mark.parametrize("n", (2, 5))
def test_base_expressions_match_base_map(n, lateral):
    """The symbolic base parameters evaluate to K theta (the paper's link, and with lateral the
    general link whose centres of mass lie off the joint lines)."""
    import sympy as sp

    rng = np.random.default_rng(n)
    chain = general_chain(rng, n) if lateral else make_random_chain(rng, n)
    fv, fc, ia = _terms(rng, n)
    vals = {}
    for name, v in (
        ("l", chain.l),
        ("m", chain.m),
        ("lc", chain.lc),
        ("lcy", chain.lcy),
        ("I", chain.I),
        ("fv", fv),
        ("fc", fc),
        ("ia", ia),
    ):
        vals.update({sp.Symbol(f"{name}{k + 1}"): float(x) for k, x in enumerate(v)})
    ex = np.array([float(e.subs(vals)) for e in rg.base_expressions(n, True, lateral)])
    K = rg.base_map(chain.l, True, lateral)
    np.testing.assert_allclose(ex, K @ rg.phys_vector(chain, fv, fc, ia), rtol=1e-13)


@pytest.mark.parametrize("n", NS)
def test_against_pinocchio_regressor(n):
    """Columns m, m cx, m cy, Izz (about the joint) of pin.computeJointTorqueRegressor are Y's
    columns m, h, hy, Ibar; the friction and armature columns are qd, sign(qd), qdd on the diagonal."""
    rng = np.random.default_rng(900 + n)
    chain = make_random_chain(rng, n, g=None)
    model = pinocchio_chain(chain)
    data = model.createData()
    q, qd, qdd = _states(rng, n, 3)
    Y = rg.regressor(chain.l, chain.g, q, qd, qdd)
    for k in range(3):
        Yp = np.asarray(pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])).reshape(n, 10 * n)
        pick = np.empty((n, 4 * n))
        for j in range(n):
            pick[:, 4 * j : 4 * j + 4] = Yp[:, [10 * j, 10 * j + 1, 10 * j + 2, 10 * j + 9]]
        mine = Y[k].reshape(n, n, 7)[:, :, :4].reshape(n, 4 * n)
        assert_rel_close(mine, pick, 1e-10, f"pinocchio n={n}")
        jt = Y[k].reshape(n, n, 7)[:, :, 4:]
        np.testing.assert_array_equal(jt[:, :, 0], np.diag(qd[k]))
        np.testing.assert_array_equal(jt[:, :, 1], np.diag(np.sign(qd[k])))
        np.testing.assert_array_equal(jt[:, :, 2], np.diag(qdd[k]))
        # and Pinocchio's regressor times its own parameters is rnea (the comparison can fail)
        tau_pin = pin.rnea(model, data, q[k], qd[k], qdd[k])
        th = rg.phys_vector(chain)
        assert_rel_close(Y[k] @ th, tau_pin, 1e-10, "Y theta = rnea")


def test_regressor_detects_a_wrong_parameter():
    """A 1 % change of one mass changes Y theta visibly (the comparison is sensitive)."""
    chain = PlanarChain.uniform(3, g=9.81)
    other = PlanarChain(l=chain.l, m=chain.m[:2] + (chain.m[2] * 1.01,), lc=chain.lc, I=chain.I, g=9.81)
    q, qd, qdd = _states(np.random.default_rng(1), 3, 1)
    nm = derive_dynamics(3).numeric(other)
    with pytest.raises(AssertionError):
        assert_rel_close(rg.torque(chain, q, qd, qdd)[0], nm.inverse_dynamics(q[0], qd[0], qdd[0]), 1e-10, "x")


def general_chain(rng, n, g=9.81, gx=None):
    """A random chain of general links: lcy, offset, sense and gx all used."""
    base = make_random_chain(rng, n, g=g)
    return PlanarChain(
        l=base.l,
        m=base.m,
        lc=base.lc,
        I=base.I,
        g=g,
        gx=float(rng.uniform(-5.0, 5.0)) if gx is None else gx,
        lcy=rng.uniform(-0.3, 0.3, n) * np.asarray(base.l),
        offset=rng.uniform(-1.0, 1.0, n),
        sense=rng.choice([-1.0, 1.0], n),
    )


def pinocchio_general(chain) -> pin.Model:
    """The general planar chain in Pinocchio: joint k at (l_{k-1}, 0, 0) of link k-1 rotated by
    offset_k about z, axis (0, 0, sense_k), centre of mass (lc, lcy, 0), gravity (gx, -g, 0)."""
    model = pin.Model()
    parent = 0
    for k in range(chain.n):
        c, s = np.cos(chain.offset[k]), np.sin(chain.offset[k])
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        t = np.array([chain.l[k - 1], 0.0, 0.0]) if k > 0 else np.zeros(3)
        joint = pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, chain.sense[k]]))
        parent = model.addJoint(parent, joint, pin.SE3(R, t), f"joint{k + 1}")
        Izz = chain.I[k]
        inertia = pin.Inertia(
            chain.m[k], np.array([chain.lc[k], chain.lcy[k], 0.0]), np.diag([0.5 * Izz + 1e-6, 0.5 * Izz + 1e-6, Izz])
        )
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.gravity.linear = np.array([chain.gx, -chain.g, 0.0])
    return model


@pytest.mark.parametrize("n,seed", [(1, 0), (2, 1), (3, 2), (4, 3), (6, 4), (8, 5)])
def test_general_link_against_pinocchio_regressor(n, seed):
    """The general link (lcy, offset, sense, gx): Y's columns m, h, hy, Ibar are Pinocchio's
    m, m cx, m cy, Izz, and Y theta is Pinocchio's rnea and the sympy model's inverse dynamics
    with friction and armature."""
    rng = np.random.default_rng(1300 + seed)
    chain = general_chain(rng, n)
    model = pinocchio_general(chain)
    data = model.createData()
    q, qd, qdd = _states(rng, n, 3)
    gm = rg.geometry(chain)
    Y = rg.regressor(gm.pop("l"), gm.pop("g"), q, qd, qdd, **gm)
    fv, fc, ia = _terms(rng, n)
    nm = derive_dynamics(n).numeric(chain)
    for k in range(3):
        Yp = np.asarray(pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])).reshape(n, 10 * n)
        pick = np.concatenate([Yp[:, [10 * j, 10 * j + 1, 10 * j + 2, 10 * j + 9]] for j in range(n)], axis=1)
        mine = Y[k].reshape(n, n, 7)[:, :, :4].reshape(n, 4 * n)
        assert_rel_close(mine, pick, 1e-10, f"pinocchio general n={n}")
        assert_rel_close(Y[k] @ rg.phys_vector(chain), pin.rnea(model, data, q[k], qd[k], qdd[k]), 1e-10, "rnea")
        ref = nm.inverse_dynamics(q[k], qd[k], qdd[k]) + ia * qdd[k] + fv * qd[k] + fc * np.sign(qd[k])
        assert_rel_close(Y[k] @ rg.phys_vector(chain, fv, fc, ia), ref, 1e-10, "inverse dynamics")


@pytest.mark.parametrize("g,gx", [(0.0, 0.0), (9.81, 0.0), (0.0, 3.0), (9.81, -2.0)])
@pytest.mark.parametrize("n", (1, 2, 3, 5))
def test_lateral_base_regressor(n, g, gx):
    """With lateral = True (centres of mass off the joint lines) the base regressor has full
    column rank 6n-3 (no gravity) or 6n-1, Y = Y_base K on every column, and the base
    parameters reproduce the torque of a general chain."""
    rng = np.random.default_rng(1700 + n)
    chain = general_chain(rng, n, g=g, gx=gx)
    gm = rg.geometry(chain)
    l, gg = gm.pop("l"), gm.pop("g")
    q, qd, qdd = _states(rng, n, 8 * n + 10)
    grav = rg.has_gravity(chain)
    assert grav == (g != 0.0 or gx != 0.0)
    Y = rg.regressor(l, gg, q, qd, qdd, **gm)
    Yb = rg.base_regressor(l, gg, q, qd, qdd, lateral=True, **gm)
    K = rg.base_map(l, grav, lateral=True)
    nb = 6 * n - (1 if grav else 3)
    assert K.shape == (nb, 7 * n) and len(rg.base_names(n, grav, True)) == nb
    assert_rel_close(Yb @ K, Y, 1e-12, "Y = Yb K")
    assert np.linalg.matrix_rank(Yb.reshape(-1, nb)) == nb
    assert np.linalg.matrix_rank(Y.reshape(-1, 7 * n)) == nb
    th = rg.phys_vector(chain, *_terms(rng, n))
    assert_rel_close(Yb @ (K @ th), Y @ th, 1e-12, "base params reproduce tau")
