"""The general planar link: centre of mass across the link, joint offsets and senses, gravity
as a plane vector (derive/model/chain.py, derive/model/dynamics.py).

Everything the symbolic model gives for random general chains (hypothesis, n = 1 ... 8) is
compared with numpy forms written here from the link kinematics alone, which share nothing
with the derivation:

* the centre-of-mass kinematics: link a's frame turns by phi_a = sum_{k<=a} (sense_k q_k +
  offset_k), joint a+1 sits l_a along its x-axis, its centre of mass at (lc_a, lcy_a) in it;
* x^T H x = sum m |v|^2 + I w^2 (H is the kinetic energy's Gram matrix), H symmetric and
  positive definite (Cholesky, lambda_min above the solver's backward error);
* Hdot - 2 M skew-symmetric (Hdot by the complex step on a complex-capable lambdification);
* the power balance d(T + V)/dt = qd^T tau for tau = H qdd + M qd + G, with the time
  derivative of the kinematic energy taken by the complex step along (qd, qdd): exact up to
  round-off, and it holds only if M is the Christoffel form and G the gradient of V;
* a recursive Newton-Euler in the plane (forces and moments link by link) against
  H qdd + M qd + G and against the O(n) tau program;
* the symmetries that define offset and sense: a joint of sense -1 at q is the joint of
  sense +1 at -q with its torque negated; an offset o at q is the zero offset at q + o.

The paper's chain (lcy = 0, offset = 0, sense = +1, gx = 0) gives the same numbers as
before the general link: checked bit for bit against the paper-link model.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import make_random_chain, make_random_state, tau_program
from derive import PlanarChain, derive_dynamics
from derive.model.params import PARAM_LAYOUT, param_count
from derive.model.validate import RobotError

EPS = float(np.finfo(float).eps)
NS = tuple(range(1, 9))
PROPS = settings(
    max_examples=12, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
)


# ---------------------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------------------
def _fl(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def _vec(n, el):
    return st.lists(el, min_size=n, max_size=n)


@st.composite
def general_chains(draw, n):
    """l in [0.2, 2], m in [0.1, 5], (lc, lcy) / l in [-0.5, 1.5] x [-0.8, 0.8] with the centre
    of mass at least 0.05 l from the joint, I / (m l^2) in [0.005, 0.5], any offset, either
    sense, gravity (gx, -g) in [-20, 20]^2."""
    l = np.array(draw(_vec(n, _fl(0.2, 2.0))))
    m = np.array(draw(_vec(n, _fl(0.1, 5.0))))
    lc = np.array(draw(_vec(n, _fl(-0.5, 1.5)))) * l
    lcy = np.array(draw(_vec(n, _fl(-0.8, 0.8)))) * l
    small = np.hypot(lc, lcy) < 0.05 * l
    lc = np.where(small, 0.05 * l, lc)
    I = np.array(draw(_vec(n, _fl(0.005, 0.5)))) * m * l * l
    offset = draw(_vec(n, _fl(-math.pi, math.pi)))
    sense = draw(_vec(n, st.sampled_from((1.0, -1.0))))
    g, gx = draw(_fl(-20.0, 20.0)), draw(_fl(-20.0, 20.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return PlanarChain(
            l=l.tolist(),
            m=m.tolist(),
            lc=lc.tolist(),
            I=I.tolist(),
            g=g,
            lcy=lcy.tolist(),
            offset=offset,
            sense=sense,
            gx=gx,
        )


@st.composite
def chain_and_state(draw, n):
    chain = draw(general_chains(n))
    q = np.array(draw(_vec(n, _fl(-math.pi, math.pi))))
    qd = np.array(draw(_vec(n, _fl(-3.0, 3.0))))
    qdd = np.array(draw(_vec(n, _fl(-10.0, 10.0))))
    return chain, q, qd, qdd


def _replace(chain: PlanarChain, **kw) -> PlanarChain:
    """dataclasses.replace without the counterweight warning (lc outside [0, l] is drawn on purpose)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dataclasses.replace(chain, **kw)


def random_general_chain(rng: np.random.Generator, n: int) -> PlanarChain:
    """A random general chain from numpy (for the non-hypothesis tests)."""
    base = make_random_chain(rng, n)
    return _replace(
        base,
        lcy=(rng.uniform(-0.5, 0.5, n) * np.asarray(base.l)).tolist(),
        offset=rng.uniform(-np.pi, np.pi, n).tolist(),
        sense=rng.choice([-1.0, 1.0], n).tolist(),
        gx=float(rng.uniform(-10, 10)),
    )


# ---------------------------------------------------------------------------------------
# the independent forms (numpy, from the kinematics)
# ---------------------------------------------------------------------------------------
def _arrays(chain):
    return (np.asarray(getattr(chain, k), float) for k in ("l", "m", "lc", "lcy", "I", "sense", "offset"))


def kinematics(chain: PlanarChain, q, qd):
    """Joint and centre-of-mass positions and velocities, link angles and rates (complex-safe).

    Returns
    -------
    P, C, vP, vC : arrays (n, 2)
        Proximal joint and centre of mass of each link, and their velocities.
    phi, w : arrays (n,)
    """
    l, m, lc, lcy, I, sense, offset = _arrays(chain)
    q, qd = np.asarray(q), np.asarray(qd)
    phi = np.cumsum(sense * q + offset)
    w = np.cumsum(sense * qd)
    e = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    ep = np.stack((-np.sin(phi), np.cos(phi)), axis=1)
    n = chain.n
    dtype = np.result_type(q, qd, float)
    P, vP = np.zeros((n, 2), dtype), np.zeros((n, 2), dtype)
    for a in range(1, n):
        P[a] = P[a - 1] + l[a - 1] * e[a - 1]
        vP[a] = vP[a - 1] + l[a - 1] * w[a - 1] * ep[a - 1]
    C = P + lc[:, None] * e + lcy[:, None] * ep
    vC = vP + w[:, None] * (lc[:, None] * ep - lcy[:, None] * e)
    return P, C, vP, vC, phi, w


def energy(chain: PlanarChain, q, qd):
    """T + V from the kinematics; gravity is the plane vector (gx, -g)."""
    l, m, lc, lcy, I, sense, offset = _arrays(chain)
    _, C, _, vC, _, w = kinematics(chain, q, qd)
    T = 0.5 * np.sum(m * np.sum(vC * vC, axis=1) + I * w * w)
    gvec = np.array([chain.gx, -chain.g])
    V = -np.sum(m * (C @ gvec))
    return T + V


def kinetic_form(chain: PlanarChain, q, x) -> float:
    """2 T at rates x (zero gravity)."""
    l, m, lc, lcy, I, sense, offset = _arrays(chain)
    _, _, _, vC, _, w = kinematics(chain, q, x)
    return float(np.sum(m * np.sum(vC * vC, axis=1) + I * w * w))


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def rnea_general(chain: PlanarChain, q, qd, qdd) -> np.ndarray:
    """Planar recursive Newton-Euler for general links: tau_k = sense_k * (moment about joint k
    that link k-1 exerts on links k..n)."""
    l, m, lc, lcy, I, sense, offset = _arrays(chain)
    n = chain.n
    P, C, _, _, phi, w = kinematics(chain, q, qd)
    al = np.cumsum(sense * np.asarray(qdd))
    e = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    ep = np.stack((-np.sin(phi), np.cos(phi)), axis=1)
    gvec = np.array([chain.gx, -chain.g])
    aP = np.zeros((n + 1, 2))
    aC = np.zeros((n, 2))
    for a in range(n):
        r = lc[a] * e[a] + lcy[a] * ep[a]  # centre of mass from joint a
        rp = np.array([-r[1], r[0]])
        aC[a] = aP[a] + al[a] * rp - w[a] ** 2 * r
        aP[a + 1] = aP[a] + l[a] * (al[a] * ep[a] - w[a] ** 2 * e[a])
    f = np.zeros((n + 1, 2))
    nz = np.zeros(n + 1)
    for a in range(n - 1, -1, -1):
        fa_net = m[a] * (aC[a] - gvec)
        f[a] = f[a + 1] + fa_net
        nz[a] = nz[a + 1] + I[a] * al[a] + _cross(C[a] - P[a], fa_net) + _cross(l[a] * e[a], f[a + 1])
    return sense * nz[:n]


@functools.lru_cache(maxsize=None)
def _complex_H(n: int):
    model = derive_dynamics(n)
    f = sp.lambdify([model.q, model.params], model.H, modules="numpy", cse=True)
    return lambda q, p: np.array(f(list(q), list(p)), dtype=complex).reshape(n, n)


def _scale(chain: PlanarChain, q, qd, qdd) -> float:
    """Size of the terms in tau: sum of |m| |r| (|acc| + |g|) and I |alpha| over the links."""
    l, m, lc, lcy, I, *_ = _arrays(chain)
    reach = np.sum(l) + np.max(np.hypot(lc, lcy))
    acc = np.sum(np.abs(qdd)) + np.sum(np.abs(qd)) ** 2 + math.hypot(chain.g, chain.gx)
    return float(np.sum(m) * reach * reach * acc + np.sum(I) * np.sum(np.abs(qdd)))


# ---------------------------------------------------------------------------------------
# properties over random general chains
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", NS)
@PROPS
@given(data=st.data())
def test_H_is_gram_matrix_symmetric_positive_definite(n, data):
    """x^T H x = sum m |v|^2 + I w^2; H = H^T; Cholesky succeeds and lambda_min > 16 n eps lambda_max."""
    chain, q, x, _ = data.draw(chain_and_state(n))
    H = derive_dynamics(n).numeric(chain).H(q)
    twoT = kinetic_form(chain, q, x)
    assert abs(x @ H @ x - twoT) <= 64 * n * EPS * (np.abs(x) @ np.abs(H) @ np.abs(x)) + 1e-300
    assert np.array_equal(H, H.T)
    lam = np.linalg.eigvalsh(H)
    assert lam[0] > 16 * n * EPS * lam[-1], lam
    np.linalg.cholesky(H)


@pytest.mark.parametrize("n", NS)
@PROPS
@given(data=st.data())
def test_Hdot_minus_2M_skew(n, data):
    """Hdot - 2M is skew-symmetric (Hdot by the complex step, h = 1e-30)."""
    chain, q, qd, _ = data.draw(chain_and_state(n))
    h = 1e-30
    Hdot = _complex_H(n)(q + 1j * h * qd, chain.as_vector()).imag / h
    M = derive_dynamics(n).numeric(chain).M(q, qd)
    S = Hdot - 2 * M
    scale = np.max(np.abs(Hdot)) + 2 * np.max(np.abs(M)) + 1e-300
    assert np.max(np.abs(S + S.T)) <= 64 * n * EPS * scale


@pytest.mark.parametrize("n", NS)
@PROPS
@given(data=st.data())
def test_power_balance(n, data):
    """d(T + V)/dt along (qd, qdd) equals qd^T (H qdd + M qd + G): the energy balance."""
    chain, q, qd, qdd = data.draw(chain_and_state(n))
    # the complex step h (qd, qdd) must stay a normal number: for rates near 1e-300 a fixed
    # h = 1e-30 underflows to 0 and the derivative reads 0 (hypothesis drew qd = 9.8e-299)
    h = 1e-30 / max(float(np.max(np.abs(np.r_[qd, qdd]))), 1e-250)
    dE = energy(chain, q + 1j * h * qd, qd + 1j * h * qdd).imag / h
    tau = derive_dynamics(n).numeric(chain).inverse_dynamics(q, qd, qdd)
    power = qd @ tau
    scale = np.abs(qd) @ np.full(n, _scale(chain, q, qd, qdd))
    assert abs(dE - power) <= 1e-12 * scale, (dE, power)


@pytest.mark.parametrize("n", NS)
@PROPS
@given(data=st.data())
def test_inverse_dynamics_and_program_equal_newton_euler(n, data):
    """H qdd + M qd + G (sympy matrices) and the O(n) tau program equal a planar Newton-Euler."""
    chain, q, qd, qdd = data.draw(chain_and_state(n))
    ref = rnea_general(chain, q, qd, qdd)
    nm = derive_dynamics(n).numeric(chain)
    tol = 1e-12 * _scale(chain, q, qd, qdd)
    assert np.max(np.abs(nm.inverse_dynamics(q, qd, qdd) - ref)) <= tol
    assert np.max(np.abs(tau_program(n)(q, qd, qdd, chain.as_vector()) - ref)) <= tol
    G = nm.G(q)
    assert np.max(np.abs(G - rnea_general(chain, q, 0 * qd, 0 * qdd))) <= tol


@pytest.mark.parametrize("n", (1, 2, 3, 5))
@PROPS
@given(data=st.data())
def test_sense_and_offset_are_reparametrisations(n, data):
    """sense -1 at q = sense +1 at -q with tau negated; offset o at q = offset 0 at q + o."""
    chain, q, qd, qdd = data.draw(chain_and_state(n))
    k = data.draw(st.integers(0, n - 1))
    nm = derive_dynamics(n)
    s = np.asarray(chain.sense)
    flipped = _replace(chain, sense=tuple(np.where(np.arange(n) == k, -s, s)))
    sign = np.where(np.arange(n) == k, -1.0, 1.0)
    tau = nm.numeric(chain).inverse_dynamics(q, qd, qdd)
    tau_f = nm.numeric(flipped).inverse_dynamics(sign * q, sign * qd, sign * qdd)
    tol = 1e-12 * _scale(chain, q, qd, qdd)
    assert np.max(np.abs(sign * tau_f - tau)) <= tol
    zero = _replace(chain, offset=(0.0,) * n)
    shift = np.asarray(chain.offset) * s  # sense_k (q_k + sense_k o_k) = sense_k q_k + o_k
    tau_z = nm.numeric(zero).inverse_dynamics(q + shift, qd, qdd)
    assert np.max(np.abs(tau_z - tau)) <= tol


# ---------------------------------------------------------------------------------------
# the paper's chain is the special case
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", (1, 2, 3, 6))
def test_paper_link_numbers_unchanged(n):
    """With the defaults the general model gives the paper-link model's numbers bit for bit,
    and the paper-link model is the general one with lcy = 0, offset = 0, sense = 1, gx = 0."""
    rng = np.random.default_rng(40 + n)
    chain = make_random_chain(rng, n)
    assert chain.is_paper_link and chain.lcy == (0.0,) * n and chain.sense == (1.0,) * n
    model = derive_dynamics(n)
    paper = model.paper_link()
    for sym, _ in paper.fixed:
        assert not any(sym in e.free_symbols for e in (*paper.H, *paper.M, *paper.G))
    fH = sp.lambdify([paper.q, paper.params], paper.H, modules="numpy")
    fG = sp.lambdify([paper.q, paper.params], paper.G, modules="numpy")
    q, qd, qdd = make_random_state(rng, n)
    nm = model.numeric(chain)
    np.testing.assert_allclose(nm.H(q), np.array(fH(list(q), list(chain.as_vector())), float), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(
        nm.G(q), np.array(fG(list(q), list(chain.as_vector())), float).reshape(n), rtol=1e-14, atol=1e-14
    )
    np.testing.assert_allclose(
        nm.inverse_dynamics(q, qd, qdd),
        rnea_general(chain, q, qd, qdd),
        rtol=1e-12,
        atol=1e-12 * _scale(chain, q, qd, qdd),
    )


def test_layout_extends_the_paper_layout():
    """The flat vector starts with the paper's [l, m, lc, I, g]; the general entries follow, then
    the joint terms fv, fc, armature."""
    c = PlanarChain(
        l=[1.0, 0.8],
        m=[1.0, 2.0],
        lc=[0.5, 0.4],
        I=[0.1, 0.05],
        g=9.81,
        lcy=[0.01, -0.02],
        offset=[0.3, -0.2],
        sense=[1, -1],
        gx=1.5,
        fv=[0.3, 0.2],
        fc=[0.5, 0.4],
        armature=[0.05, 0.02],
    )
    v = c.as_vector()
    assert len(v) == param_count(2) == 5 * 2 + 2 + 2 * 2 + 3 * 2
    assert v[:9] == (1.0, 0.8, 1.0, 2.0, 0.5, 0.4, 0.1, 0.05, 9.81)
    assert v[9:] == (1.5, 0.01, -0.02, 0.3, -0.2, 1.0, -1.0, 0.3, 0.2, 0.5, 0.4, 0.05, 0.02)
    assert PlanarChain.from_vector(2, v) == c
    assert [r[0] for r in PARAM_LAYOUT] == [
        "l",
        "m",
        "lc",
        "I",
        "g",
        "gx",
        "lcy",
        "offset",
        "sense",
        "fv",
        "fc",
        "armature",
    ]
    assert [str(s) for s in derive_dynamics(2).params][9:] == [
        "gx",
        "lcy1",
        "lcy2",
        "offset1",
        "offset2",
        "sense1",
        "sense2",
        "fv1",
        "fv2",
        "fc1",
        "fc2",
        "armature1",
        "armature2",
    ]


def test_defaults_and_dict_of_a_paper_chain():
    """Omitted general fields are the paper's; as_dict of a paper chain has only the old keys."""
    c = PlanarChain(l=[1.0], m=[1.0], lc=[0.5], I=[0.1], g=0.0)
    assert (c.lcy, c.offset, c.sense, c.gx) == ((0.0,), (0.0,), (1.0,), 0.0)
    assert set(c.as_dict()) == {"l", "m", "lc", "I", "g"}
    assert c == PlanarChain(l=[1.0], m=[1.0], lc=[0.5], I=[0.1], g=0.0, lcy=[0.0], offset=[0.0], sense=[1.0])
    d = dataclasses.replace(c, sense=(-1.0,)).as_dict()
    assert d["sense"] == [-1.0] and "lcy" not in d


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"sense": [0.5]}, r"'sense\[1\]' must be 1 or -1"),
        ({"sense": [0.0]}, r"'sense\[1\]' must be 1 or -1"),
        ({"sense": [1.0, 1.0]}, "'sense' has 2 entries"),
        ({"offset": [math.nan]}, r"'offset\[1\]' must be finite"),
        ({"lcy": ["a"]}, r"'lcy\[1\]' must be a number"),
        ({"gx": math.inf}, "'gx' must be a finite number"),
        ({"gx": True}, "'gx' must be a finite number"),
    ],
)
def test_bad_general_fields(kw, msg):
    """Each general field is validated and named in the message."""
    with pytest.raises(RobotError, match=msg):
        PlanarChain(l=[1.0], m=[1.0], lc=[0.5], I=[0.1], **kw)


def test_robot_file_general_keys_round_trip(tmp_path):
    """[nominal]/[actual] accept lcy, offset, sense, gx; dump_robot/load_robot round-trips them."""
    from derive.model.robotfile import dump_robot, load_robot

    path = tmp_path / "r.toml"
    path.write_text(
        'name = "g"\n[nominal]\nl = [1.0, 0.5]\nm = [1.0, 1.0]\nlc = [0.5, 0.2]\nI = [0.1, 0.1]\n'
        "g = 9.81\ngx = -0.5\nlcy = [0.0, 0.05]\noffset = [0.0, 1.5707963267948966]\nsense = [1, -1]\n"
    )
    spec = load_robot(path)
    assert spec.nominal.sense == (1.0, -1.0) and spec.actual == spec.nominal and spec.nominal.gx == -0.5
    path2 = tmp_path / "r2.toml"
    path2.write_text(dump_robot(spec))
    assert load_robot(path2).nominal.as_vector() == spec.nominal.as_vector()
    path.write_text(path.read_text().replace("sense = [1, -1]", "sense = [1, 2]"))
    with pytest.raises(RobotError, match=r"r.toml:\d+: \[nominal\] 'sense\[2\]' must be 1 or -1"):
        load_robot(path)


@pytest.mark.parametrize("n", (2, 4))
def test_general_chain_reference_simulation_conserves_energy(n):
    """The numpy reference's plant path (ct law, W = 0) on a general chain: with tau = 0 the
    free arm's energy (from the kinematics here) is conserved by RK4 to 1e-8."""
    rng = np.random.default_rng(7 + n)
    chain = random_general_chain(rng, n)
    nm = derive_dynamics(n).numeric(chain)
    x = np.concatenate(make_random_state(rng, n, 1.0)[:2])
    E0 = energy(chain, x[:n], x[n:])

    def f(x):
        return np.concatenate((x[n:], nm.forward_dynamics(x[:n], x[n:], np.zeros(n))))

    dt = 5e-4
    for _ in range(2000):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    scale = np.sum(chain.m) * (np.sum(chain.l) * math.hypot(chain.g, chain.gx) + 1.0)
    assert abs(energy(chain, x[:n], x[n:]) - E0) <= 1e-8 * scale


def test_reference_simulation_exact_general_model_follows_the_surface():
    """derive/sim/reference.py on a general chain (controller model = plant): the sliding
    variable stays in the W dt band and the error follows the critically damped motion
    e(t) = (e0 + (ed0 + a e0) t) exp(-a t), as for the paper's link."""
    from derive.sim.reference import Case, simulate

    chain = PlanarChain(
        l=[1.0, 0.8, 0.6],
        m=[1.2, 0.9, 0.5],
        lc=[0.45, 0.1, 0.3],
        I=[0.1, 0.05, 0.02],
        g=9.81,
        lcy=[0.05, 0.2, -0.1],
        offset=[0.4, -1.0, 2.5],
        sense=[-1, 1, -1],
        gx=-3.0,
    )
    case = Case.paper(3, D=0.0)
    W = np.array([1.0, 2.0, 3.0])
    alpha = [2.0, 3.0, 4.0]
    r = simulate(chain, chain, alpha, W, dt=1e-3, T=2.0, case=case, q0=[0.1, -0.2, 0.3], qd0=[0.5, 0.0, -0.5])
    assert np.all(np.abs(r.s) <= W * 1e-3 + 1e-9)
    e, ed = r.errors(case)
    t = r.t - r.t[0]
    for j, a in enumerate(alpha):
        ea = (e[0, j] + (ed[0, j] + a * e[0, j]) * t) * np.exp(-a * t)
        assert np.abs(e[:, j] - ea).max() < 1e-6
    # and the plant really is the general one: the paper-link plant gives other torques
    r0 = simulate(chain, _replace(chain, sense=(1.0,) * 3), alpha, W, dt=1e-3, T=0.2, case=case)
    assert np.abs(r0.tau[:50] - r.tau[:50]).max() > 1e-3
