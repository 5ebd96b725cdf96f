"""Forward dynamics in O(n) (derive/codegen/plant.py, articulated bodies) and the n = 30 C.

* the CasADi forward dynamics equals H^-1 (tau - M qd - G) of the sympy model and
  Pinocchio's ``aba`` for n = 1 ... 12 and random chains, states and seeds, and Pinocchio up
  to n = 30;
* ``dmin`` (the smallest articulated inertia) equals the smallest pivot of the LDL^T
  factorisation of H taken from the tip, so it is > 0 exactly when H is positive definite;
  it is <= 0 for the singular chains of the C API's tests;
* the closed-loop RK4 kernel (four calls of one stage Function) equals an RK4 written here
  over the inline right-hand side ``closed_loop_rhs``;
* n = 30: the library (the paper's law and reading, no estimator: the dynamics kernels are
  those of every library, and the laws' kernels compile strict at n <= 12 in test_c_builds.py)
  is generated, its kernels and API compiled (gcc -O1, strict warnings, and the kernels once
  more in float, syntax only), and the kernels ``smc30_k_inverse_dynamics``
  / ``smc30_k_forward_dynamics`` called through their CasADi signature
  ``int f(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem)``
  agree with Pinocchio's ``rnea`` / ``aba`` to 1e-9 relative.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from test_pinocchio import pinocchio_chain

from conftest import WARN, assert_rel_close, check, make_random_chain, make_random_state, run
from derive import PlanarChain, derive_dynamics
from derive.codegen.config import GenerateConfig, default_robot
from derive.codegen.controller import GAIN_NAMES, closed_loop_rhs, sim_kernel
from derive.codegen.limits import MAX_N
from derive.codegen.plant import forward_dynamics
from derive.codegen.render import generate
from derive.model.params import param_count

RTOL = 1e-10


def fd_function(n: int) -> ca.Function:
    """The plant's forward dynamics as a CasADi Function (q, qd, tau, p) -> (qdd, dmin)."""
    q, qd, tau, p = (ca.SX.sym(s, k) for s, k in (("q", n), ("qd", n), ("tau", n), ("p", param_count(n))))
    qdd, dmin = forward_dynamics(derive_dynamics(n), q, qd, tau, p)
    return ca.Function("fd", [q, qd, tau, p], [qdd, dmin])


def tip_first_pivots(H: np.ndarray) -> np.ndarray:
    """Pivots of the LDL^T factorisation of H with the joints in reversed order."""
    Hr = H[::-1, ::-1].copy()
    n = Hr.shape[0]
    D = np.zeros(n)
    L = np.eye(n)
    for j in range(n):
        D[j] = Hr[j, j] - np.sum(L[j, :j] ** 2 * D[:j])
        for i in range(j + 1, n):
            L[i, j] = (Hr[i, j] - np.sum(L[i, :j] * L[j, :j] * D[:j])) / D[j]
    return D


def pin_aba(chain: PlanarChain, q, qd, tau) -> np.ndarray:
    model = pinocchio_chain(chain)
    return pin.aba(
        model, model.createData(), np.asarray(q, float), np.asarray(qd, float), np.asarray(tau, float)
    ).copy()


@pytest.mark.slow
@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", tuple(range(1, 13)))
def test_forward_dynamics_matches_sympy_and_pinocchio(n, seed):
    """qdd = H^-1 (tau - M qd - G) (sympy model, linear solve) = pin.aba; dmin = tip-first pivot."""
    rng = np.random.default_rng(9000 + 31 * n + seed)
    chain = make_random_chain(rng, n, g=None)
    f = fd_function(n)
    nm = derive_dynamics(n).numeric(chain)
    for _ in range(2):
        q, qd, _ = make_random_state(rng, n, scale=3.0)
        tau = rng.uniform(-5.0, 5.0, n)
        qdd, dmin = (np.array(v, float).ravel() for v in f(q, qd, tau, chain.as_vector()))
        H = nm.H(q)
        expect = np.linalg.solve(H, tau - nm.M(q, qd) @ qd - nm.G(q))
        scale = np.linalg.cond(H)
        assert_rel_close(qdd, expect, RTOL * scale, f"sympy, n={n}")
        assert_rel_close(qdd, pin_aba(chain, q, qd, tau), RTOL * scale, f"pinocchio, n={n}")
        piv = tip_first_pivots(H)
        assert dmin[0] == pytest.approx(piv.min(), rel=1e-10 * scale)
        assert dmin[0] > 0


@pytest.mark.slow
@pytest.mark.parametrize("n", (16, 20, 30))
def test_forward_dynamics_long_chains_match_pinocchio(n):
    """Up to MAX_N links the O(n) recursion agrees with Pinocchio (the sympy matrices are not
    needed for this)."""
    assert n <= MAX_N
    rng = np.random.default_rng(4242 + n)
    f = fd_function(n)
    for _ in range(2):
        chain = make_random_chain(rng, n, g=None)
        q, qd, _ = make_random_state(rng, n, scale=2.0)
        tau = rng.uniform(-5.0, 5.0, n)
        qdd = np.array(f(q, qd, tau, chain.as_vector())[0], float).ravel()
        assert_rel_close(qdd, pin_aba(chain, q, qd, tau), 1e-9, f"pinocchio, n={n}")


def test_dmin_is_not_positive_for_singular_inertia():
    """H singular (a tip without inertia, a pendulum without inertia) gives dmin <= 0, also when
    the zero pivot makes the pivots further in NaN."""
    for chain in (
        PlanarChain(l=[1.0], m=[1.0], lc=[0.0], I=[0.0], g=9.81),
        PlanarChain(l=[1.0, 0.5], m=[1.0, 0.5], lc=[0.5, 0.0], I=[0.1, 0.0], g=9.81),
        PlanarChain(l=[1.0, 0.5, 0.7], m=[1.0, 0.5, 0.3], lc=[0.5, 0.2, 0.0], I=[0.1, 0.1, 0.0], g=9.81),
    ):
        n = chain.n
        v = [0.3] * n
        _, dmin = fd_function(n)(v, v, v, chain.as_vector())
        assert not float(dmin) > 0.0, (n, float(dmin))


@pytest.mark.parametrize("law,reading", (("dsmc", "lyapunov"), ("dsmc", "step3"), ("smc-sat", None)))
@pytest.mark.parametrize("n", (2, 5))
def test_sim_kernel_is_rk4_of_the_inline_rhs(n, law, reading):
    """The RK4 kernel built from four calls of one stage Function equals RK4 over the inline
    right-hand side (the same closed loop written as one SX expression)."""
    rng = np.random.default_rng(300 + n)
    model = derive_dynamics(n)
    fd = fd_function(n)
    kern = sim_kernel(model, "t_", law, reading, fd)
    sx = ca.SX.sym
    x, ref, d, p0, pa = sx("x", 3 * n), sx("ref", 3 * n), sx("d", n), sx("p", param_count(n)), sx("pa", param_count(n))
    g_syms = [sx(k, n) for k in GAIN_NAMES] + [sx("freeze")]
    gains = dict(zip(list(GAIN_NAMES) + ["freeze"], g_syms))
    out = closed_loop_rhs(model, law, reading, x, ref, d, p0, pa, gains)
    rhs = ca.Function("rhs", [x, ref, d, p0, pa] + g_syms, [out[0], out[4]])
    nominal, actual = make_random_chain(rng, n), make_random_chain(rng, n)
    gv = [
        rng.uniform(1, 5, n),
        rng.uniform(1, 5, n),
        rng.uniform(0.5, 2, n),
        rng.uniform(1, 3, n),
        rng.uniform(0.05, 0.2, n),
        np.full(n, 50.0),
        np.full(n, 10.0),
        0.0,
    ]
    xs = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n)])
    refs, ds, dt = rng.uniform(-1, 1, 9 * n), rng.uniform(-1, 1, 3 * n), 1e-3
    pn, pact = nominal.as_vector(), actual.as_vector()
    got = kern(xs, refs, ds, dt, pn, pact, *gv)
    stage = [(refs[0 : 3 * n], ds[0:n]), (refs[3 * n : 6 * n], ds[n : 2 * n]), (refs[6 * n :], ds[2 * n :])]

    def f(xx, i):
        k, dm = rhs(xx, stage[i][0], stage[i][1], pn, pact, *gv)
        return np.array(k, float).ravel(), float(dm)

    k1, d1 = f(xs, 0)
    k2, d2 = f(xs + dt / 2 * k1, 1)
    k3, d3 = f(xs + dt / 2 * k2, 1)
    k4, d4 = f(xs + dt * k3, 2)
    xn = xs + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    xn[2 * n :] = np.clip(xn[2 * n :], -gv[6], gv[6])
    np.testing.assert_allclose(np.array(got[0], float).ravel(), xn, rtol=1e-13, atol=1e-13)
    assert float(got[4]) == pytest.approx(min(d1, d2, d3, d4), rel=1e-13)


# ---------------------------------------------------------------------------------------
# n = 30 in C
# ---------------------------------------------------------------------------------------
N_BIG = 30
_ARR = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def big_lib(tmp_path_factory):
    """generated/n30 in a temporary folder, kernels + API compiled into a shared library (-O1:
    the warnings still see the optimiser's flow analysis, at half of -O2's 30 s compile; -O2
    builds are checked at the smaller n)."""
    assert N_BIG <= MAX_N
    root = tmp_path_factory.mktemp("n30")
    config = GenerateConfig(N_BIG, default_robot(N_BIG), laws=("dsmc",), readings=("lyapunov",), estimators=())
    gen = generate(config, root / "gen")
    srcs = [gen / f"smc{N_BIG}_kernels.c", gen / f"smc{N_BIG}.c", gen / "smc_runtime.c"]
    so = root / f"libsmc{N_BIG}.so"
    check(
        run(["gcc", "-std=c99", "-O1", "-shared", "-fPIC", *WARN, "-I", gen, *srcs, "-lm", "-o", so]), "gcc -O1 n = 30"
    )
    check(run(["gcc", "-std=c99", "-fsyntax-only", "-DSMC_REAL_FLOAT", *WARN, "-I", gen, srcs[0]]), "gcc float n = 30")
    return ctypes.CDLL(str(so))


def call_kernel(lib, name: str, args, n_out_sizes):
    """Call a CasADi kernel through its C signature with work arrays from ``{name}_work``."""
    fn = getattr(lib, name)
    work = getattr(lib, f"{name}_work")
    sizes = [ctypes.c_int() for _ in range(4)]  # casadi_int is int (cleanup.py)
    assert work(*[ctypes.byref(s) for s in sizes]) == 0
    sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
    bufs = [np.ascontiguousarray(a, dtype=np.float64) for a in args]
    outs = [np.full(k, np.nan) for k in n_out_sizes]
    arg = (_ARR * max(sz_arg, 1))(*[b.ctypes.data_as(_ARR) for b in bufs])
    res = (_ARR * max(sz_res, 1))(*[o.ctypes.data_as(_ARR) for o in outs])
    iw = (ctypes.c_int * max(sz_iw, 1))()
    w = (ctypes.c_double * max(sz_w, 1))()
    fn.argtypes = [
        ctypes.POINTER(_ARR),
        ctypes.POINTER(_ARR),
        ctypes.POINTER(ctypes.c_int),
        ctypes.POINTER(ctypes.c_double),
        ctypes.c_int,
    ]
    fn.restype = ctypes.c_int
    assert fn(arg, res, iw, w, 0) == 0
    return outs


@pytest.mark.slow
@pytest.mark.parametrize("seed", (0, 1, 2))
def test_n30_c_kernels_match_pinocchio(big_lib, seed):
    """smc30_k_inverse_dynamics = pin.rnea and smc30_k_forward_dynamics = pin.aba (<= 1e-9
    relative), on random chains with gravity and random states; dmin > 0."""
    n = N_BIG
    rng = np.random.default_rng(3000 + seed)
    chain = make_random_chain(rng, n, g=None)
    model = pinocchio_chain(chain)
    data = model.createData()
    p = np.array(chain.as_vector())
    for _ in range(3):
        q, qd, qdd = make_random_state(rng, n)
        tau_pin = pin.rnea(model, data, q, qd, qdd).copy()
        (tau,) = call_kernel(big_lib, f"smc{n}_k_inverse_dynamics", [q, qd, qdd, p], [n])
        assert_rel_close(tau, tau_pin, 1e-9, "rnea n=30")
        tau_in = rng.uniform(-5.0, 5.0, n)
        qdd_c, dmin = call_kernel(big_lib, f"smc{n}_k_forward_dynamics", [q, qd, tau_in, p], [n, 1])
        qdd_pin = pin.aba(model, data, q, qd, tau_in).copy()
        assert_rel_close(qdd_c, qdd_pin, 1e-9, "aba n=30")
        assert dmin[0] > 0
