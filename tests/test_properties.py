"""Property-based tests (hypothesis) of the derivation and of the compiled C closed loop.

Part 1 -- invariants of ``derive_dynamics(n)`` over random chains, n = 1 ... 8, and random
states (every check is relative to the size of the terms it compares, so it holds the same
for a 0.2 m, 0.1 kg link and a 2 m, 5 kg one):

* H(q) is the Gram matrix of the kinetic energy: ``x^T H x = sum_k m_k |v_k|^2 + I_k w_k^2``
  with the centre-of-mass velocities v_k and link rates w_k computed from the link geometry
  alone, for every chain including point masses (I_k = 0); with |lc_k| >= 0.05 l_k this form
  is definite: the velocity of link 1's centre of mass is lc_1 q1' perp(e_1), so T = 0 forces
  q1' = 0, and by induction along the chain every q_k' = 0.  (With lc_k = 0 *and* I_k = 0
  the last joint moves nothing and H is singular.)
* H(q) is symmetric and numerically positive definite: ``lambda_min > 16 n eps lambda_max``
  (above the eigen-solver's backward error, so definiteness is certified in double) and a
  Cholesky factorisation succeeds, for rod-like links I_k >= 0.005 m_k l_k^2 -- point masses
  with a small lc make cond(H) grow like (l / lc)^n, 1e17 at n = 8, beyond what double can
  certify.
* Hdot - 2 M is skew-symmetric, with Hdot = sum_k dH/dq_k qd_k computed by the complex step
  ``Im H(q + i h qd) / h`` (h = 1e-30) on a complex-capable lambdification of the symbolic H:
  an exact directional derivative up to round-off, no truncation error and no cancellation.
* ``H qdd + M qd + G`` (the sympy matrices, through ``model.numeric``) equals the O(n) tau
  program ``model.tau_program().inline()`` lambdified separately.
* G equals the gradient of ``model.potential_energy()``, by a fourth-order central
  difference (h = 1e-3: truncation h^4/30 |V^(5)| and rounding eps |V| / h are both below
  1e-12 of the scale |g| sum_a |beta_a|).

Part 2 -- the compiled generated C closed loop (``derive.sim.csim.simulate_c``) against the
independent numpy reference (``derive.sim.reference.simulate``) for n = 1 ... 5.  Generating and
compiling the C engine takes seconds per n (cached by ``build_sim_program``), so n is a fixed
pytest parameter and hypothesis draws everything else: nominal and actual chains (with
gravity, lc of either sign; rod-like, I >= 0.02 m l^2 and |lc| >= 0.1 l, see
``closed_loop_runs``), gains alpha, W, the law (dsmc / smc-sgn / smc-sat / smc-tanh / ct),
the switching reading, c, phi, the protections tau_max, z_max, freeze, the reference and
disturbance, the initial state and dt, over a short horizon T = 0.5 s.  Bounds, as in
``test_c_vs_reference.py``::

    max|dq| <= 1e-9 s_q,   max|dqd| <= 1e-8 s_qd,   max|dtau| <= 1e-7 s_tau,
    s_x = max(1, max|x_reference|)

The bounds are absolute for the paper-sized runs (|q| ~ 1 rad, |tau| ~ 20 N m) that
``test_c_vs_reference.py`` uses, where the engines agree to ~1e-15.  The random chains here
reach |tau| ~ 10^2 ... 10^3 N m (five 1.5 m, 3 kg links under 15 m/s^2 of gravity); round-off in a
sum of terms is proportional to the size of the terms, so the torque (and, for consistency,
q and qd) bounds scale with the run's largest value once it exceeds 1.  Exact ties S = 0 of
the discontinuous laws would let a 1-ulp difference flip sgn(S); the strategies keep the loop
off exact equilibria (nonzero initial offset from the reference, nonzero reference amplitude
and disturbance), which is a property of sgn, not of the code under test.

Reproducibility: every test has explicit ``@settings(derandomize=True, database=None,
deadline=None)``, so the examples are a fixed function of the test's source and CI reruns
exactly the same cases (no ``.hypothesis`` database is read or written).  Budget: 60
examples per derivation property (n = 1 ... 8) and 16 per n for the C engine; about 40 s
in all on a 2-CPU machine once the C engines are cached.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import tau_program
from derive import PlanarChain, derive_dynamics
from derive.model.spec import CONTROL_LAWS, SWITCHING_READINGS
from derive.sim.csim import CEngineError, simulate_c
from derive.sim.reference import Case, simulate

EPS = float(np.finfo(float).eps)

DERIVATION_NS = tuple(range(1, 9))
DERIVATION = settings(
    max_examples=15, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
)
ENGINE = settings(
    max_examples=16,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.differing_executors],
)


# ---------------------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------------------
def _fl(lo: float, hi: float, subnormal: bool = True):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=None if subnormal else False)


def _fln(lo: float, hi: float):
    """Floats without subnormals, for numbers passed to the C simulation program: its
    ``parse_list`` (runtime_c/smc_sim.c) treats strtod's ERANGE on underflow as an error, so a
    subnormal such as W = 5e-324 is rejected ("--w: bad number in '5e-324'"); reported, and
    irrelevant to the agreement tested here."""
    return _fl(lo, hi, subnormal=False)


def _vec(n: int, elements):
    return st.lists(elements, min_size=n, max_size=n)


def _make_chain(l, m, lc_rel, I_rel, g) -> PlanarChain:
    """lc = lc_rel * l, I = I_rel * m l^2; lc outside [0, l] (a counterweight) only warns."""
    l, m = np.asarray(l, float), np.asarray(m, float)
    lc = np.asarray(lc_rel, float) * l
    I = np.asarray(I_rel, float) * m * l * l
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return PlanarChain(l=l.tolist(), m=m.tolist(), lc=lc.tolist(), I=I.tolist(), g=float(g))


@st.composite
def chains(draw, n: int | None = None, n_max: int = 8, I_rel_min: float = 0.0):
    """Random chain: l in [0.2, 2] m, m in [0.1, 5] kg, lc/l in [-0.5, -0.05] or [0.05, 1.5],
    I/(m l^2) in [I_rel_min, 0.5] (exactly 0, a point mass, is drawn often when I_rel_min = 0),
    g in [-20, 20]."""
    if n is None:
        n = draw(st.sampled_from(range(1, n_max + 1)))
    l = draw(_vec(n, _fl(0.2, 2.0)))
    m = draw(_vec(n, _fl(0.1, 5.0)))
    lc_rel = draw(_vec(n, st.one_of(_fl(0.05, 1.5), _fl(-0.5, -0.05))))
    if I_rel_min > 0:
        I_rel = draw(_vec(n, _fl(I_rel_min, 0.5)))
    else:
        I_rel = draw(_vec(n, st.one_of(st.just(0.0), _fl(0.0, 0.5))))
    g = draw(_fl(-20.0, 20.0))
    return _make_chain(l, m, lc_rel, I_rel, g)


@st.composite
def chain_and_state(draw, n: int | None = None, I_rel_min: float = 0.0):
    chain = draw(chains(n=n, I_rel_min=I_rel_min))
    n = chain.n
    q = np.array(draw(_vec(n, _fl(-math.pi, math.pi))))
    qd = np.array(draw(_vec(n, _fl(-3.0, 3.0))))
    qdd = np.array(draw(_vec(n, _fl(-10.0, 10.0))))
    return chain, q, qd, qdd


# ---------------------------------------------------------------------------------------
# independent numerical forms of the symbolic model (cached per n)
# ---------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _complex_H(n: int):
    """H(q, p) lambdified so that it accepts complex q (for the complex step)."""
    model = derive_dynamics(n)
    f = sp.lambdify([model.q, model.params], model.H, modules="numpy", cse=True)
    return lambda q, p: np.array(f(list(q), list(p)), dtype=complex).reshape(n, n)


@functools.lru_cache(maxsize=None)
def _potential(n: int):
    model = derive_dynamics(n)
    f = sp.lambdify([model.q, model.params], model.potential_energy(), modules="numpy")
    return lambda q, p: float(f(list(q), list(p)))


def _numeric(chain: PlanarChain):
    return derive_dynamics(chain.n).numeric(chain)


def _beta(chain: PlanarChain) -> np.ndarray:
    m = np.asarray(chain.m)
    tail = np.concatenate((np.cumsum(m[::-1])[::-1][1:], [0.0]))
    return np.asarray(chain.m) * np.asarray(chain.lc) + np.asarray(chain.l) * tail


def _coupling_bound(chain: PlanarChain) -> float:
    """sum_ab |Mc_ab| with Mc_aa = J_a, Mc_ab = l_min(a,b) beta_max(a,b): bounds every |H_ij|."""
    n = chain.n
    l, m, lc, I = (np.asarray(v) for v in (chain.l, chain.m, chain.lc, chain.I))
    tail = np.concatenate((np.cumsum(m[::-1])[::-1][1:], [0.0]))
    J = I + m * lc * lc + l * l * tail
    beta = _beta(chain)
    return float(sum(abs(J[a]) if a == b else abs(l[min(a, b)] * beta[max(a, b)]) for a in range(n) for b in range(n)))


# ---------------------------------------------------------------------------------------
# part 1: the derivation's invariants
# ---------------------------------------------------------------------------------------
def _kinetic_quadratic_form(chain: PlanarChain, q, x) -> float:
    """2 T = sum_k m_k |v_k|^2 + I_k w_k^2 for joint rates x, from the link kinematics alone.

    Joint j (relative angle) turns every point distal to it about the joint's position P_j, so
    the centre of mass C_k of link k moves with v_k = sum_{j<=k} x_j perp(C_k - P_j), and link k
    turns with w_k = x_1 + ... + x_k.
    """
    phi = np.cumsum(q)
    e = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    P = np.vstack(([0.0, 0.0], np.cumsum(np.asarray(chain.l)[:, None] * e, axis=0)))[:-1]
    C = P + np.asarray(chain.lc)[:, None] * e
    total = 0.0
    for k in range(chain.n):
        r = C[k] - P[: k + 1]
        v = (x[: k + 1, None] * np.stack((-r[:, 1], r[:, 0]), axis=1)).sum(axis=0)
        w = x[: k + 1].sum()
        total += chain.m[k] * float(v @ v) + chain.I[k] * w * w
    return total


@pytest.mark.parametrize("n", DERIVATION_NS)
@DERIVATION
@given(more=st.data())
def test_H_is_the_kinetic_energy_gram_matrix(n, more):
    """x^T H x = sum m |v|^2 + I w^2 >= 0 for every chain, point masses (I = 0) included.

    With |lc_k| > 0 this Gram form is definite (module docstring): H is positive definite.
    """
    chain, q, _, _ = more.draw(chain_and_state(n))
    x = np.array(more.draw(_vec(n, _fl(-3.0, 3.0))))
    H = _numeric(chain).H(q)
    twoT = _kinetic_quadratic_form(chain, q, x)
    scale = _coupling_bound(chain) * float(np.abs(x).sum()) ** 2
    assert abs(x @ H @ x - twoT) <= 64 * n * EPS * scale + 1e-300
    assert np.abs(H - H.T).max() <= 4 * EPS * float(np.abs(H).max())


@pytest.mark.parametrize("n", DERIVATION_NS)
@DERIVATION
@given(more=st.data())
def test_H_symmetric_positive_definite(n, more):
    """lambda_min(H) > 16 n eps lambda_max(H) (the eigen-solver's backward error), Cholesky works.

    That certifies definiteness in double only when H is not within round-off of singular.
    Point-mass links with a small lc make cond(H) grow like (l / lc)^n (measured: 1e17 for
    n = 8 straight chains with I = 0, lc = 0.05 l), so this test draws I >= 0.005 m l^2 (a
    thin rod has m l^2 / 12); point masses are covered by the Gram-form test above.
    """
    chain, q, _, _ = more.draw(chain_and_state(n, I_rel_min=0.005))
    H = _numeric(chain).H(q)
    scale = float(np.abs(H).max())
    assert np.abs(H - H.T).max() <= 4 * EPS * scale
    lam = np.linalg.eigvalsh(H)
    assert lam[0] > 16 * chain.n * EPS * lam[-1], f"lambda = {lam} for {chain}"
    np.linalg.cholesky(H)  # raises LinAlgError unless numerically positive definite


@pytest.mark.parametrize("n", DERIVATION_NS)
@DERIVATION
@given(more=st.data())
def test_Hdot_minus_2M_skew_symmetric(n, more):
    chain, q, qd, _ = more.draw(chain_and_state(n))
    h = 1e-30
    Hdot = _complex_H(n)(q + 1j * h * qd, chain.as_vector()).imag / h
    M = _numeric(chain).M(q, qd)
    N = Hdot - 2.0 * M
    scale = float(np.abs(Hdot).max() + 2.0 * np.abs(M).max()) + 1e-300
    err = float(np.abs(N + N.T).max())
    assert err <= 32 * n * EPS * scale, f"|N + N^T| = {err:.3e}, scale {scale:.3e}"
    # the complex step really is dH/dt: a central difference along qd agrees.  Every entry of H
    # is sum_ab Mc_ab cos(phi_a - phi_b), so with Cb = sum_ab |Mc_ab| the truncation error is
    # <= d^2/6 Cb (sum|qd|)^3 and the rounding error ~ eps Cb / d (d = 1e-6: < 3e-9 Cb here).
    H = _numeric(chain).H
    d = 1e-6
    fd = (H(q + d * qd) - H(q - d * qd)) / (2 * d)
    Cb = _coupling_bound(chain)
    assert np.abs(fd - Hdot).max() <= 1e-8 * Cb * (1.0 + np.abs(qd).sum()) ** 3


@pytest.mark.parametrize("n", DERIVATION_NS)
@DERIVATION
@given(more=st.data())
def test_inverse_dynamics_equals_tau_program(n, more):
    chain, q, qd, qdd = more.draw(chain_and_state(n))
    num = _numeric(chain)
    H, M, G = num.H(q), num.M(q, qd), num.G(q)
    tau_matrix = H @ qdd + M @ qd + G
    tau_prog = tau_program(chain.n)(q, qd, qdd, chain.as_vector())
    # size of the terms: the matrix route's |H||qdd| + |M||qd| + |G|, and the program's own terms,
    # coupling coefficients times an acceleration or a squared rate (they cancel where the matrix
    # route has exact zeros, e.g. sin(phi_a - phi_b) = 0 on a straight chain)
    scale = (
        float((np.abs(H) @ np.abs(qdd) + np.abs(M) @ np.abs(qd) + np.abs(G)).max())
        + _coupling_bound(chain) * (np.abs(qdd).sum() + np.abs(qd).sum() ** 2)
        + abs(chain.g) * float(np.abs(_beta(chain)).sum())
    )
    err = float(np.abs(tau_prog - tau_matrix).max())
    assert err <= 64 * chain.n * EPS * scale, f"max|dtau| = {err:.3e}, scale {scale:.3e}"


@pytest.mark.parametrize("n", DERIVATION_NS)
@DERIVATION
@given(more=st.data())
def test_G_is_gradient_of_potential_energy(n, more):
    chain, q, _, _ = more.draw(chain_and_state(n))
    V = _potential(n)
    p = chain.as_vector()
    h = 1e-3
    grad = np.empty(n)
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        grad[k] = (-V(q + 2 * e, p) + 8 * V(q + e, p) - 8 * V(q - e, p) + V(q - 2 * e, p)) / (12 * h)
    G = _numeric(chain).G(q)
    scale = abs(chain.g) * float(np.abs(_beta(chain)).sum())
    err = float(np.abs(G - grad).max())
    assert err <= 1e-9 * scale + 1e-300, f"max|G - dV/dq| = {err:.3e}, scale {scale:.3e}"
    if chain.g == 0.0:
        assert np.all(G == 0.0)


# ---------------------------------------------------------------------------------------
# part 2: compiled C closed loop against the numpy reference, n = 1 ... 5
# ---------------------------------------------------------------------------------------
C_NS = (1, 2, 3, 4, 5)
TOL_Q, TOL_QD, TOL_TAU = 1e-9, 1e-8, 1e-7
# the super-twisting law's k1 |S|^(1/2) is not Lipschitz at S = 0: a rounding difference d in S
# near a crossing moves tau by about k1 |H0| sqrt(d), sqrt(eps) = 1.5e-8 of the scale where the
# other laws move it by eps (the state stays within TOL_Q / TOL_QD; seen: 6.6e-7 of the scale
# on a drawn n = 5 run)
TOL_TAU_STA = 1e-5
T_SHORT = 0.5


@st.composite
def closed_loop_runs(draw, n: int):
    """Keyword arguments shared by simulate() and simulate_c() for one random run."""
    l = draw(_vec(n, _fln(0.3, 1.5)))
    m = draw(_vec(n, _fln(0.3, 3.0)))
    # Rod-like links (I >= 0.02 m l^2, |lc| >= 0.1 l): with point masses close to their joints H is
    # nearly singular, the accelerations reach 1e3 rad/s^2 and fixed-step RK4 goes unstable, after
    # which the two engines diverge like any two chaotic runs (seen: lc = 0.05 l, I = 0, D = 1).
    lc_rel = draw(_vec(n, st.one_of(_fln(0.1, 1.0), _fln(-0.3, -0.1))))
    I_rel = draw(_vec(n, _fln(0.02, 0.3)))
    g = draw(_fln(-15.0, 15.0))
    nominal = _make_chain(l, m, lc_rel, I_rel, g)
    # the actual plant: every parameter off by up to +-30 % (the same g)
    f = [np.array(draw(_vec(n, _fln(0.7, 1.3)))) for _ in range(4)]
    actual = _make_chain(np.array(l) * f[0], np.array(m) * f[1], np.array(lc_rel) * f[2], np.array(I_rel) * f[3], g)
    law = draw(st.sampled_from(CONTROL_LAWS))
    switching = draw(st.sampled_from(SWITCHING_READINGS))
    alpha = draw(_vec(n, _fln(1.0, 4.0)))
    W = draw(_vec(n, _fln(0.0, 5.0)))
    sign = st.sampled_from((-1.0, 1.0))
    c_ref = draw(_vec(n, _fln(-1.5, 1.5)))
    a_ref = [s * v for s, v in zip(draw(_vec(n, sign)), draw(_vec(n, _fln(0.05, 0.5))))]
    case = Case(
        c=c_ref, a=a_ref, D=draw(_vec(n, _fln(0.1, 1.0))), omega=draw(_fln(0.5, 5.0)), omega_d=draw(_fln(0.5, 5.0))
    )
    off = [s * v for s, v in zip(draw(_vec(n, sign)), draw(_vec(n, _fln(0.05, 0.3))))]
    q0 = (np.array(c_ref) + np.array(off)).tolist()
    qd0 = draw(_vec(n, _fln(-0.5, 0.5)))
    kw = dict(
        nominal=nominal,
        actual=actual,
        alpha=alpha,
        W=W,
        switching=switching,
        law=law,
        case=case,
        q0=q0,
        qd0=qd0,
        dt=draw(st.sampled_from((1e-3, 2e-3))),
        T=T_SHORT,
    )
    if law.startswith("smc-"):
        kw["c"] = draw(st.one_of(st.none(), _vec(n, _fln(1.0, 5.0))))
        kw["phi"] = draw(st.one_of(st.none(), _vec(n, _fln(0.02, 0.5))))
    if law == "sta":  # its default k1 = 1.5 sqrt(W / 1.1) is 0 at W = 0, which both engines refuse
        kw["k1"] = draw(_vec(n, _fln(0.5, 5.0)))
    kw["tau_max"] = draw(st.one_of(st.none(), _vec(n, _fln(2.0, 60.0))))
    if law == "dsmc":
        kw["z_max"] = draw(st.one_of(st.none(), _vec(n, _fln(0.1, 2.0))))
        kw["freeze"] = draw(st.booleans()) if kw["tau_max"] is not None else False
    return kw


@pytest.mark.slow
@pytest.mark.parametrize("n", C_NS)
def test_c_engine_matches_reference_random_runs(n):
    @ENGINE
    @given(closed_loop_runs(n))
    def check(kw):
        try:
            c = simulate_c(**kw)
        except CEngineError as err:
            # a draw whose closed loop diverges (the numpy reference's run overflows to NaN as
            # well: a counterweight behind a light link, for one) has nothing to agree on
            assume("not finite" not in str(err))
            raise
        assert np.all(np.isfinite(c.q)) and np.all(np.isfinite(c.tau))
        # Only a run the step resolves can agree to 1e-9: where the run at dt/2 departs from the
        # one at dt by more than 1e-4 (a stiff draw: a light link behind saturated joints), RK4
        # amplifies rounding exponentially and two correct engines drift apart.  The C engine
        # tells, at a fraction of the reference's cost, before the reference runs once.
        try:
            half = simulate_c(**{**kw, "dt": kw["dt"] / 2})
        except CEngineError as err:
            assume("not finite" not in str(err))  # unstable at dt/2: not resolved either
            raise
        s_c = max(1.0, float(np.abs(c.q).max()))
        assume(float(np.abs(half.q[::2] - c.q).max()) <= 1e-4 * s_c)  # NaN (unstable at dt/2) is not <=
        py = simulate(**kw)
        assert np.all(np.isfinite(py.q)) and np.all(np.isfinite(py.tau))
        s_q = max(1.0, float(np.abs(py.q).max()))
        assert np.array_equal(c.t, py.t)
        s_qd = max(1.0, float(np.abs(py.qd).max()))
        s_tau = max(1.0, float(np.abs(py.tau).max()))
        dq = float(np.abs(c.q - py.q).max())
        dqd = float(np.abs(c.qd - py.qd).max())
        dtau = float(np.abs(c.tau - py.tau).max())
        what = f"n={n} law={kw['law']} {kw['switching']}: dq={dq:.3g} dqd={dqd:.3g} dtau={dtau:.3g}"
        print(what, f"s_tau={s_tau:.3g}")
        assert dq <= TOL_Q * s_q, what
        assert dqd <= TOL_QD * s_qd, what
        tol_tau = TOL_TAU_STA if kw["law"] == "sta" else TOL_TAU
        assert dtau <= tol_tau * s_tau, what
        assert float(np.abs(c.tausw - py.tausw).max()) <= tol_tau * s_tau, what

    check()
