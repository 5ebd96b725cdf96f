"""Tests of the symbolic dynamics (derive/model/dynamics.py).

* n = 2 against the paper's appendix (symbolic);
* structural properties for n = 1 ... 8: H symmetric positive definite, Hdot - 2M skew,
  M in Christoffel form, G = dV/dq, structured vs christoffel routes, the O(n) programs;
* an independent recursive Newton-Euler and a Jacobian-based inertia matrix written here in
  numpy, which share nothing with the derivation.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp

from conftest import assert_rel_close, make_random_chain, make_random_state
from derive import PlanarChain, derive_dynamics
from derive.model.dynamics import DynamicsModel, NumericModel, Program

SEEDS = (0, 1, 2)
NS_NUMERIC = tuple(range(1, 9))
NS_SYMBOLIC = (1, 2, 3)


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
def _is_zero(expr: sp.Expr) -> bool:
    """True if ``expr`` is identically zero.

    Trigonometric identities are decided exactly by rewriting cos/sin as exponentials, which
    turns every expression into a Laurent polynomial in exp(i q_k).
    """
    e = sp.expand(expr)
    if e == 0:
        return True
    return sp.expand(e.rewrite(sp.exp)) == 0


def _christoffel_M(H: sp.MatrixBase, q, qd) -> sp.Matrix:
    """Christoffel-form matrix of H: M_ij = sum_k 1/2 (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) qd_k."""
    n = H.shape[0]
    M = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            M[i, j] = sum(
                sp.Rational(1, 2) * (H[i, j].diff(q[k]) + H[i, k].diff(q[j]) - H[j, k].diff(q[i])) * qd[k]
                for k in range(n)
            )
    return M


def _Hdot_sym(model: DynamicsModel) -> sp.Matrix:
    """dH/dt = sum_k dH/dq_k qd_k, by exact differentiation."""
    n = model.n
    Hd = sp.zeros(n, n)
    for qk, qdk in zip(model.q, model.qd):
        Hd += model.H.diff(qk) * qdk
    return Hd


@functools.lru_cache(maxsize=None)
def _Hdot_numeric(n: int):
    """Callable (q, qd, p) -> Hdot, lambdified from the exact derivative."""
    model = derive_dynamics(n)
    f = sp.lambdify((model.q, model.qd, model.params), _Hdot_sym(model), modules="numpy", cse=True)
    return lambda q, qd, p: np.asarray(f(q, qd, p), dtype=float).reshape(n, n)


def _numeric(n: int, seed: int, g: float | None = 9.81) -> NumericModel:
    return derive_dynamics(n).numeric(make_random_chain(np.random.default_rng(seed), n, g))


def _run_program(prog: Program, values: dict) -> np.ndarray:
    """Evaluate a straight-line program step by step with numbers (as generated code would)."""
    env = {}
    for key, syms in prog.inputs.items():
        for s, v in zip(syms, values[key]):
            env[s] = sp.Float(float(v), 30)
    for sym, expr in prog.assignments:
        assert expr.free_symbols <= set(env), f"{sym} uses an undefined symbol"
        env[sym] = sp.Float(sp.N(expr.xreplace(env), 30), 30)
    out = []
    for o in prog.outputs:
        out.append(float(sp.N(sp.sympify(o).xreplace(env), 30)))
    return np.array(out)


# ---------------------------------------------------------------------------------------
# independent reference: planar recursive Newton-Euler and Jacobian inertia (numpy only)
# ---------------------------------------------------------------------------------------
def _cross2(r, f):
    return r[0] * f[1] - r[1] * f[0]


def rnea_planar(chain: PlanarChain, q, qd, qdd) -> np.ndarray:
    """Joint torques of the planar chain by recursive Newton-Euler (forces in the base frame).

    Parameters
    ----------
    chain : PlanarChain
        Link parameters; gravity ``chain.g`` along -y.
    q, qd, qdd : array_like, shape (n,)
        Relative joint angles, rates and accelerations.

    Returns
    -------
    numpy.ndarray, shape (n,)
        tau such that the chain moves with (q, qd, qdd).
    """
    n = chain.n
    l, m, lc, I = (np.asarray(x, float) for x in (chain.l, chain.m, chain.lc, chain.I))
    gvec = np.array([0.0, -chain.g])
    phi, w, al = np.cumsum(q), np.cumsum(qd), np.cumsum(qdd)
    e = np.stack([np.cos(phi), np.sin(phi)], axis=1)  # unit vector along link a
    ep = np.stack([-np.sin(phi), np.cos(phi)], axis=1)  # e rotated by +90 degrees
    # forward pass: acceleration of each proximal joint and of each centre of mass
    acc_joint = np.zeros((n + 1, 2))
    acc_com = np.zeros((n, 2))
    for a in range(n):
        rel = al[a] * ep[a] - w[a] ** 2 * e[a]
        acc_com[a] = acc_joint[a] + lc[a] * rel
        acc_joint[a + 1] = acc_joint[a] + l[a] * rel
    # backward pass: force f[a] and moment nz[a] exerted on link a by link a-1 (or the base)
    f = np.zeros((n + 1, 2))
    nz = np.zeros(n + 1)
    for a in range(n - 1, -1, -1):
        f[a] = f[a + 1] + m[a] * (acc_com[a] - gvec)
        r_prox = -lc[a] * e[a]  # proximal joint relative to the COM
        r_dist = (l[a] - lc[a]) * e[a]  # distal joint relative to the COM
        nz[a] = nz[a + 1] + I[a] * al[a] - _cross2(r_prox, f[a]) + _cross2(r_dist, f[a + 1])
    return nz[:n].copy()


def inertia_by_jacobians(chain: PlanarChain, q) -> np.ndarray:
    """H = sum_a m_a Jv_a^T Jv_a + I_a Jw_a^T Jw_a from the COM positions' Jacobians."""
    n = chain.n
    l, m, lc, I = (np.asarray(x, float) for x in (chain.l, chain.m, chain.lc, chain.I))
    phi = np.cumsum(q)
    H = np.zeros((n, n))
    for a in range(n):
        Jv = np.zeros((2, n))
        Jw = np.zeros(n)
        Jw[: a + 1] = 1.0
        for b in range(a + 1):
            r = lc[a] if b == a else l[b]
            # a point at r along link b moves by r e_perp(phi_b) per unit of every q_j, j <= b
            Jv[:, : b + 1] += r * np.array([-np.sin(phi[b]), np.cos(phi[b])])[:, None]
        H += m[a] * Jv.T @ Jv + I[a] * np.outer(Jw, Jw)
    return H


# ---------------------------------------------------------------------------------------
# 1. n = 2 against the paper's appendix
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def appendix():
    """The appendix's H and M in the model's own symbols (lc1, lc2, I1, I2 symbolic); the model
    with the paper's links (lcy = 0, offset = 0, sense = +1, gx = 0)."""
    model = derive_dynamics(2).paper_link()
    l1, _ = model.l
    m1, m2 = model.m
    lc1, lc2 = model.lc
    I1, I2 = model.I
    q1, q2 = model.q
    qd1, qd2 = model.qd
    c2, s2 = sp.cos(q2), sp.sin(q2)
    H11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    H12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    H22 = m2 * lc2**2 + I2
    H = sp.Matrix([[H11, H12], [H12, H22]])
    k = m2 * l1 * lc2 * s2
    M = sp.Matrix([[-2 * k * qd2, -k * qd2], [k * qd1, 0]])
    return model, H, M


def test_appendix_H_entry_by_entry(appendix):
    """Each entry of the derived H equals the appendix's, symbolically."""
    model, H_paper, _ = appendix
    for i in range(2):
        for j in range(2):
            assert sp.simplify(sp.expand(model.H[i, j] - H_paper[i, j])) == 0, (i, j)


def test_appendix_M_qd_equal_but_matrices_differ(appendix):
    """M qd equals the appendix's M qd, while M itself is a different matrix."""
    model, _, M_paper = appendix
    qd = sp.Matrix(model.qd)
    diff_Mqd = (sp.Matrix(model.M) * qd - M_paper * qd).applyfunc(sp.expand)
    assert diff_Mqd == sp.zeros(2, 1)
    diff_M = (sp.Matrix(model.M) - M_paper).applyfunc(sp.expand)
    assert diff_M != sp.zeros(2, 2) and any(e != 0 for e in diff_M)


def test_appendix_derived_M_is_christoffel_form_and_paper_M_is_not(appendix):
    """The derived M is the Christoffel matrix of H (Hdot - 2M skew); the appendix's is not."""
    model, H_paper, M_paper = appendix
    M_chr = _christoffel_M(sp.Matrix(model.H), model.q, model.qd)
    assert (sp.Matrix(model.M) - M_chr).applyfunc(sp.expand) == sp.zeros(2, 2)
    Hd = _Hdot_sym(model)
    S = Hd - 2 * sp.Matrix(model.M)
    assert (S + S.T).applyfunc(sp.expand) == sp.zeros(2, 2)
    S_paper = Hd - 2 * M_paper
    assert (S_paper + S_paper.T).applyfunc(sp.expand) != sp.zeros(2, 2)


def test_appendix_no_gravity_when_g_is_zero(appendix):
    """The appendix has no G term: G vanishes for g = 0 and is linear in g."""
    model, _, _ = appendix
    assert model.G.subs(model.g, 0) == sp.zeros(2, 1)
    assert (model.G - model.g * model.G.diff(model.g)).applyfunc(sp.expand) == sp.zeros(2, 1)


def test_appendix_numbers_nominal_table_A():
    """At Table A (nominal), H(q2 = 0) has the closed-form numbers of the appendix."""
    nm = derive_dynamics(2).numeric(PlanarChain.paper_nominal())
    H = nm.H([0.3, 0.0])
    # H11 = 0.25 + (1 + 0.25 + 1) + 2*0.0833, H12 = 0.25 + 0.5 + 0.0833, H22 = 0.25 + 0.0833
    expected = np.array([[2.5 + 0.1666, 0.8333], [0.8333, 0.3333]])
    np.testing.assert_allclose(H, expected, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------
# 2. structural properties
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", NS_SYMBOLIC)
def test_symbolic_properties_small_n(n):
    """n <= 3, fully symbolic: H symmetric, M = Christoffel(H), Hdot - 2M skew, G = dV/dq."""
    model = derive_dynamics(n)
    H, M = sp.Matrix(model.H), sp.Matrix(model.M)
    assert H == H.T
    assert (M - _christoffel_M(H, model.q, model.qd)).applyfunc(sp.expand) == sp.zeros(n, n)
    S = _Hdot_sym(model) - 2 * M
    assert all(_is_zero(e) for e in (S + S.T))
    V = model.potential_energy()
    assert all(_is_zero(model.G[i, 0] - V.diff(model.q[i])) for i in range(n))
    T = model.kinetic_energy()
    qd = sp.Matrix(model.qd)
    assert _is_zero(T - (qd.T * H * qd)[0, 0] / 2)


@pytest.mark.parametrize("n", NS_NUMERIC)
def test_G_is_gradient_of_potential_symbolic(n):
    """G_i - dV/dq_i expands to zero for n = 1 ... 8 (cheap: V is a sum of sines)."""
    model = derive_dynamics(n)
    V = model.potential_energy()
    for i, qi in enumerate(model.q):
        assert sp.expand(model.G[i, 0] - V.diff(qi)) == 0, i


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_H_symmetric_positive_definite(n, seed):
    """H(q) is symmetric and positive definite at random states and parameters."""
    nm = _numeric(n, seed)
    rng = np.random.default_rng(100 + seed)
    for _ in range(3):
        q, _, _ = make_random_state(rng, n)
        H = nm.H(q)
        np.testing.assert_allclose(H, H.T, rtol=0, atol=1e-14 * np.abs(H).max())
        eig = np.linalg.eigvalsh(H)
        assert eig.min() > 0, eig
        np.linalg.cholesky(H)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_Hdot_minus_2M_skew(n, seed):
    """Hdot - 2M is skew-symmetric (Hdot by exact differentiation, evaluated numerically)."""
    nm = _numeric(n, seed)
    p = nm.chain.as_vector()
    Hdot = _Hdot_numeric(n)
    rng = np.random.default_rng(200 + seed)
    for _ in range(3):
        q, qd, _ = make_random_state(rng, n)
        Hd = Hdot(q, qd, p)
        S = Hd - 2 * nm.M(q, qd)
        scale = max(np.abs(Hd).max(), 1.0)
        np.testing.assert_allclose(S + S.T, 0.0, atol=1e-12 * scale)
        # and so Hdot = M + M^T exactly (the Christoffel form)
        M = nm.M(q, qd)
        np.testing.assert_allclose(M + M.T, Hd, atol=1e-12 * scale)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_Hdot_finite_difference(n, seed):
    """The exact Hdot agrees with a central difference of H along qd (checks the checker)."""
    nm = _numeric(n, seed)
    rng = np.random.default_rng(300 + seed)
    q, qd, _ = make_random_state(rng, n)
    h = 1e-5
    fd = (nm.H(q + h * qd) - nm.H(q - h * qd)) / (2 * h)
    Hd = _Hdot_numeric(n)(q, qd, nm.chain.as_vector())
    np.testing.assert_allclose(Hd, fd, atol=1e-8 * max(np.abs(Hd).max(), 1.0))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_G_is_gradient_of_potential_numeric(n, seed):
    """nm.G equals a central difference of the potential energy V(q) of nm.energy."""
    nm = _numeric(n, seed, g=None)
    rng = np.random.default_rng(400 + seed)
    q, _, _ = make_random_state(rng, n)
    zero = np.zeros(n)
    h = 1e-6
    grad = np.array([(nm.energy(q + h * e, zero)[1] - nm.energy(q - h * e, zero)[1]) / (2 * h) for e in np.eye(n)])
    assert_rel_close(nm.G(q), grad, 1e-7, "G vs dV/dq")


@pytest.mark.parametrize("n", (1, 2, 3, 4))
def test_structured_equals_christoffel(n):
    """The structured route and the Christoffel route give identical H, M, G (symbolic)."""
    a = derive_dynamics(n)
    b = derive_dynamics(n, method="christoffel")
    assert a is not b
    for name in ("H", "M", "G"):
        d = (getattr(a, name) - getattr(b, name)).applyfunc(sp.expand)
        assert d == sp.zeros(*d.shape), name
    # and numerically, at one random parameter set and state
    chain = make_random_chain(np.random.default_rng(n), n)
    na, nb = a.numeric(chain), b.numeric(chain)
    q, qd, _ = make_random_state(np.random.default_rng(10 + n), n)
    np.testing.assert_allclose(na.M(q, qd), nb.M(q, qd), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(na.G(q), nb.G(q), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("n", NS_SYMBOLIC)
def test_programs_symbolic(n):
    """tau_program().inline() = H v + M qd + G and hx_program().inline() = H v, symbolically."""
    model = derive_dynamics(n)
    tp, hp = model.tau_program(), model.hx_program()
    assert set(tp.inputs) == {"q", "qd", "v", "p"}
    assert set(hp.inputs) == {"q", "v", "p"}
    v = sp.Matrix(tp.inputs["v"])
    assert tuple(hp.inputs["v"]) == tuple(tp.inputs["v"])
    assert tuple(tp.inputs["p"]) == model.params and tuple(tp.inputs["q"]) == model.q
    tau_ref = model.H * v + model.M * sp.Matrix(model.qd) + model.G
    hx_ref = model.H * v
    for out, ref in ((tp.inline(), tau_ref), (hp.inline(), hx_ref)):
        assert len(out) == n
        assert all(_is_zero(out[i] - ref[i, 0]) for i in range(n))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_programs_numeric(n, seed):
    """The straight-line programs, run step by step, agree with H v + M qd + G, H v + G, H v."""
    model = derive_dynamics(n)
    nm = _numeric(n, seed)
    rng = np.random.default_rng(500 + seed)
    q, qd, v = make_random_state(rng, n)
    p = nm.chain.as_vector()
    H, M, G = nm.H(q), nm.M(q, qd), nm.G(q)
    full = _run_program(model.tau_program(), {"q": q, "qd": qd, "v": v, "p": p})
    assert_rel_close(full, H @ v + M @ qd + G, 1e-12, "tau_program")
    no_vel = _run_program(model.tau_program(with_velocity=False), {"q": q, "v": v, "p": p})
    assert_rel_close(no_vel, H @ v + G, 1e-12, "tau_program(with_velocity=False)")
    hx = _run_program(model.hx_program(), {"q": q, "v": v, "p": p})
    assert_rel_close(hx, H @ v, 1e-12, "hx_program")
    no_grav = _run_program(model.tau_program(with_gravity=False), {"q": q, "qd": qd, "v": v, "p": p})
    assert_rel_close(no_grav, H @ v + M @ qd, 1e-12, "tau_program(with_gravity=False)")


@pytest.mark.parametrize("n", (1, 2, 6, 12))
def test_programs_are_linear_size(n):
    """The tau program has O(n) assignments and n outputs (no hidden O(n^2) blow-up)."""
    prog = derive_dynamics(n).tau_program()
    assert len(prog.outputs) == n
    assert len(prog.assignments) <= 20 * n
    # each assignment is small: a bounded number of operations
    assert max(sp.count_ops(e) for _, e in prog.assignments) <= 16
    targets = [s for s, _ in prog.assignments]
    assert len(set(targets)) == len(targets)


# ---------------------------------------------------------------------------------------
# 3. independent numerical check (recursive Newton-Euler, Jacobians)
# ---------------------------------------------------------------------------------------
def test_rnea_reference_single_pendulum():
    """The reference RNEA gives the textbook pendulum: tau = (I + m lc^2) qdd + m g lc cos q."""
    chain = PlanarChain(l=[1.3], m=[2.0], lc=[0.4], I=[0.05], g=9.81)
    q, qd, qdd = 0.7, -1.1, 0.9
    tau = rnea_planar(chain, [q], [qd], [qdd])
    expected = (0.05 + 2.0 * 0.4**2) * qdd + 2.0 * 9.81 * 0.4 * np.cos(q)
    assert tau[0] == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_inverse_dynamics_vs_rnea(n, seed):
    """H qdd + M qd + G equals an independent recursive Newton-Euler to ~1e-12 relative."""
    nm = _numeric(n, seed, g=None)
    rng = np.random.default_rng(600 + seed)
    for _ in range(3):
        q, qd, qdd = make_random_state(rng, n)
        ref = rnea_planar(nm.chain, q, qd, qdd)
        tau = nm.H(q) @ qdd + nm.M(q, qd) @ qd + nm.G(q)
        assert_rel_close(tau, ref, 1e-12, "H qdd + M qd + G vs RNEA")
        assert_rel_close(nm.inverse_dynamics(q, qd, qdd), ref, 1e-12, "inverse_dynamics vs RNEA")
        # the separate pieces: G (qd = qdd = 0) and M qd (g = 0 would need another chain)
        assert_rel_close(nm.G(q), rnea_planar(nm.chain, q, 0 * q, 0 * q), 1e-12, "G vs RNEA")
        bias = rnea_planar(nm.chain, q, qd, 0 * q)
        assert_rel_close(nm.M(q, qd) @ qd + nm.G(q), bias, 1e-12, "M qd + G vs RNEA")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", NS_NUMERIC)
def test_H_vs_jacobians(n, seed):
    """H equals sum m Jv^T Jv + I Jw^T Jw from the COM Jacobians (and the RNEA columns)."""
    nm = _numeric(n, seed)
    q, _, _ = make_random_state(np.random.default_rng(700 + seed), n)
    H = nm.H(q)
    assert_rel_close(H, inertia_by_jacobians(nm.chain, q), 1e-12, "H vs Jacobians")
    chain0 = PlanarChain(l=nm.chain.l, m=nm.chain.m, lc=nm.chain.lc, I=nm.chain.I, g=0.0)
    cols = np.column_stack([rnea_planar(chain0, q, 0 * q, e) for e in np.eye(n)])
    assert_rel_close(H, cols, 1e-12, "H vs RNEA columns")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", (2, 5, 8))
def test_forward_dynamics_inverts_rnea(n, seed):
    """forward_dynamics(q, qd, RNEA(q, qd, qdd)) recovers qdd."""
    nm = _numeric(n, seed)
    q, qd, qdd = make_random_state(np.random.default_rng(800 + seed), n)
    tau = rnea_planar(nm.chain, q, qd, qdd)
    got = nm.forward_dynamics(q, qd, tau)
    cond = np.linalg.cond(nm.H(q))
    np.testing.assert_allclose(got, qdd, atol=1e-13 * cond * max(np.abs(qdd).max(), 1.0))


def test_counterweight_chain_vs_rnea():
    """lc < 0 or lc > l (a counterweight) is physical: it warns, and the dynamics still match."""
    with pytest.warns(UserWarning, match="outside"):
        chain = PlanarChain(l=[1.0, 0.8, 0.6], m=[1.0, 2.0, 0.5], lc=[-0.2, 0.4, 0.9], I=[0.1, 0.05, 0.02], g=9.81)
    nm = derive_dynamics(3).numeric(chain)
    q, qd, qdd = make_random_state(np.random.default_rng(9), 3)
    assert_rel_close(nm.inverse_dynamics(q, qd, qdd), rnea_planar(chain, q, qd, qdd), 1e-12, "counterweight")


# ---------------------------------------------------------------------------------------
# API behaviour
# ---------------------------------------------------------------------------------------
def test_derive_dynamics_cached_and_shapes():
    """derive_dynamics is cached; H, M are n x n, G is n x 1; params follow the C layout."""
    m3 = derive_dynamics(3)
    assert derive_dynamics(3) is m3
    assert m3.H.shape == (3, 3) and m3.M.shape == (3, 3) and m3.G.shape == (3, 1)
    assert len(m3.q) == len(m3.qd) == 3
    assert [str(s) for s in m3.params] == [
        "l1",
        "l2",
        "l3",
        "m1",
        "m2",
        "m3",
        "lc1",
        "lc2",
        "lc3",
        "I1",
        "I2",
        "I3",
        "g",
        "gx",
        "lcy1",
        "lcy2",
        "lcy3",
        "offset1",
        "offset2",
        "offset3",
        "sense1",
        "sense2",
        "sense3",
        "fv1",
        "fv2",
        "fv3",
        "fc1",
        "fc2",
        "fc3",
        "armature1",
        "armature2",
        "armature3",
    ]
    assert isinstance(m3.H, sp.ImmutableMatrix)


@pytest.mark.parametrize("bad", [0, -1, 2.0, "3", True, None])
def test_derive_dynamics_rejects_bad_n(bad):
    """n must be an integer >= 1."""
    with pytest.raises(ValueError, match="n must be an integer"):
        derive_dynamics(bad)


def test_derive_dynamics_rejects_bad_method():
    """An unknown method is a ValueError naming the choices."""
    with pytest.raises(ValueError, match="structured or christoffel"):
        derive_dynamics(2, method="newton")


def test_numeric_checks_sizes():
    """numeric() refuses a chain of another n; H, M, G refuse vectors of the wrong length."""
    model = derive_dynamics(2)
    with pytest.raises(ValueError, match="n = 3"):
        model.numeric(PlanarChain.uniform(3))
    nm = model.numeric(PlanarChain.uniform(2))
    with pytest.raises(ValueError, match="length 2"):
        nm.H([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="length 2"):
        nm.M([0.0, 0.0], [0.0])


def test_numeric_parameters_matter():
    """Two NumericModels of one symbolic model use their own parameters (no stale cache)."""
    model = derive_dynamics(2)
    a = model.numeric(PlanarChain.paper_nominal())
    b = model.numeric(PlanarChain.paper_actual())
    q = [0.4, 0.9]
    assert not np.allclose(a.H(q), b.H(q))
    assert_rel_close(a.H(q), inertia_by_jacobians(PlanarChain.paper_nominal(), q), 1e-13, "nominal")
    assert_rel_close(b.H(q), inertia_by_jacobians(PlanarChain.paper_actual(), q), 1e-13, "actual")
