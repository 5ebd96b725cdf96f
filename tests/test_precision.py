r"""Float versus double: the generated C library compiled with ``-DSMC_REAL_FLOAT``.

The paper's case (Table A: ``PlanarChain.paper_nominal()`` controls ``paper_actual()``,
alpha = [2, 2], W = [1, 3], dt = 1e-3, T = 10 s, N = 10^4 RK4 steps) is run by
``simulate_c(precision="float")`` and ``precision="double"``; the double run is exact to
~1e-15 (``test_c_vs_reference.py``), so the difference is the float run's error.

Where the float error comes from (u = 2^-24 ~ 6e-8, float's unit round-off)
-----------------------------------------------------------------------------
Every step the float run commits local errors, relative to the size of the terms:

* q:   ``q + dt/6 (k1 + 2 k2 + 2 k3 + k4)`` is rounded to float, error <= u |q|; the increment
  (dt itself is 0.001f = dt (1 + 4.7e-8), four stages, products) adds <= 8 u dt |qd|, so
  ``dq_loc = u (Q + 8 dt V)`` with Q = max|q|, V = max|qd| of the run;
* qd:  the same rounding u |qd|, plus dt times the error of the acceleration.  The torque
  (controller) and the plant's forward dynamics are O(n) sums and an LDL^T solve, each with an
  error <= kappa u (size of its terms), kappa = 16 n (``test_c_api.py``'s kernel bound; the
  kernel test below measures <= 3 n), carried to qdd through |H^-1|:
  ``dv_loc = u (V + kappa dt A)``, A = max | |H^-1| (tau_s + |tau| + |d| + |M||qd| + |G|) |,
  tau_s = |H0| (|qdd_ref| + Kv (|qd| + |qd_ref|) + Kp (|q| + |q_ref|) [+ |z|]) + |M0||qd| + |G0|
  the size of the torque's terms (the reference and q are rounded to float before e = q - q_ref);
* z:   ``dz_loc = u (Z + 8 dt Zd)``, Z = max|z|, Zd = max|z'| (W; |H0 W|; |H0| W by reading).

How the errors propagate (the measured stability factor)
--------------------------------------------------------
While both runs see the same sign pattern sgn(S) at every RK4 stage, the float run is the
double run plus these perturbations, and to first order

    dq(t_N) = sum_k Phi_q(N, k) dq_loc + Phi_v(N, k) dv_loc + (z channel).

Phi is *measured* on the double run: the closed loop is re-run with q0 (then qd0) moved by
1e-8 in one joint at a time (small enough that no stage changes sign, large enough to be 1e7
above the double noise), and r_x(t) = max_i sum_j |y_i^(x_j)(t) - y_i(t)| / 1e-8 is the
response of the output y (q, qd or tau) to a unit perturbation of x (q or qd).  The paper
case is a contracting but slow loop: r_q, r_v peak at ~1.07 and decay over ~2 s (the model
mismatch H^-1 H0 makes it slower than the ideal (s + 2)^2), so their sums L = sum_k r(t_k)
are ~1600-2500 steps -- the memory of the loop.  Perturbations entering later are taken to
propagate like those at t0 (the error dynamics e'' + Kv e' + Kp e = S are time-invariant;
the model mismatch varies slowly along the trajectory).

z is different: with the same sign pattern, z is a pure sum of sign-determined increments
(lyapunov) or of H0(q)-weighted ones, so an error in z never decays -- the loop is marginal in
that direction and the z errors grow like N.  A z offset is an acceleration offset |P| dz,
P = H^-1 H0 (lyapunov) or H^-1 (the other readings), i.e. a qd impulse |P| dz dt at every
step, so its gain onto y is G_z = |P| dt L_v (+ |H0| or 1 directly onto tau).

Two growth laws are computed:

    B_lin = dq_loc L_q + dv_loc L_v + G_z N dz_loc              (errors aligned: worst case)
    B_rw  = dq_loc |r_q|_2 + dv_loc |r_v|_2 + G_z sqrt(N) dz_loc (independent errors: random walk)

(plus kappa u tau_s for tau's own rounding).  Round-off of a slowly varying accumulator is
neither aligned nor independent; the linear bound is the guarantee, the random walk the
estimate that the measurement should not exceed by much.

The switching
-------------
Where S_j comes within the float error of 0 at a stage time, the two runs can take different
signs and z_j jumps apart by (2/3) dt Zd_j (a stage weight 2/6, a sign change 2); that is not
a small perturbation, so the linear propagation above does not cover it.  Two facts bound it:

* inside a sliding (chattering) episode z_j stays in the band of width 2 dt Zd_j around its
  equivalent value in *both* runs, however many stages flip, so |dz_j| <= 2 dt Zd_j; on tau
  this is a direct jump of at most (|H0| or 1) 2 dt Zd -- what is seen: 1.6e-3 N m at the
  lyapunov reading's short sliding episode at t ~ 2.4 s, one flip on joint 1;
* on q the jump is filtered by the loop; the worst case (the offset held over the loop's whole
  memory) is G_z 2 dt Zd.  That is a bound but not a good estimate, so the flip divergence is
  also *measured*: double runs with q0 perturbed by delta = B_rw / 10, B_rw / 3, B_rw (the
  size float's rounding reaches), two sign patterns, provoke flips at the same near-zero
  crossings of S, and D_sw = the largest max|y^delta - y| over them.  It shows the readings
  differ: in lyapunov and step3 the q deviation stays proportional to delta (flips only move
  tau), in paper-literal joint 1 slides for seconds and every flip there moves z_1 by up to
  (2/3) dt |H0 W|_1 ~ 3e-3, which reaches joint 2 through H^-1: a 3e-6 perturbation of the
  double run already gives max|dq| ~ 2e-4.

The tests assert, per reading,

    (a)  max|dq| <= B_lin + G_z 2 dt Zd,            max|dtau| <= B_lin,tau + G_z,tau 2 dt Zd
    (b)  max|dq| <= B_rw + D_sw,                    max|dtau| <= B_rw,tau + band_tau + D_sw,tau

(a) is the guarantee (first order in the rounding, band-confined switching); (b) the sharp
estimate.  Measured on the paper case (this machine, gcc 12, glibc 2.36):

    reading         max|dq| rad  (t, joint)    max|dtau| N m  (t, joint)   margin (a) q/tau   (b) q/tau
    lyapunov        2.0e-6   (9.03 s, 1)       1.6e-3   (2.45 s, 1)        1e4 / 90           60 / 15
    paper-literal   3.8e-4   (8.16 s, 2)       6.4e-3   (8.06 s, 1)        700 / 200          3.3 / 3.3
    step3           3.9e-6   (9.98 s, 2)       1.6e-5   (6.81 s, 1)        7e4 / 8e4          135 / 980

Computed torque (law "ct": no switching, no z) checks the smooth part alone: 2.6e-6 rad,
1.1e-5 N m, and there B_rw by itself must hold (margin 10 / 22).  Every float run must also
differ from double by more than 1e-9 (float arithmetic is really in use) and stay finite.

Single kernels
--------------
``smcN_inverse_dynamics`` and ``smcN_forward_dynamics`` compiled in float and in double are
called (ctypes) at 200 random states per n with float-representable inputs, so only the float
library's own rounding is measured.  tau of the O(n) program: each output is a chain of O(n)
sums and products (error <= ~8 n u the size of the terms) whose sin/cos take absolute angles
phi_a = q_1 + ... + q_a, rounded with an error <= a u sum|q| <= n^2 pi u -- together
(8 n + 4 n^2) u (32 u at n = 2, 192 u at n = 6, "a few hundred" at n = 8) times the size of the
terms |H||qdd| + |M||qd| + |G|.  Forward dynamics add the solve (the articulated-body
recursion factors H as LDL^T from the tip: backward error ~3 n u |H|) and map everything
through |H^-1|: (14 n + 4 n^2) u |H^-1|
(|tau| + |M||qd| + |G| + |H||qdd|).
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
from dataclasses import dataclass

import numpy as np
import pytest

from derive import PlanarChain, derive_dynamics
from derive.model.params import PARAM_LAYOUT
from derive.model.spec import SWITCHING_READINGS
from derive.sim.csim import simulate_c
from derive.sim.reference import Case, SimResult

U = 2.0**-24  # float's unit round-off (eps_f / 2)
ALPHA, W, DT, T = (2.0, 2.0), (1.0, 3.0), 1e-3, 10.0
DELTA0 = 1e-8  # perturbation of the stability-factor runs


# ---------------------------------------------------------------------------------------
# the paper case, float and double, and the measured stability factors
# ---------------------------------------------------------------------------------------
def _run(switching: str, law: str, precision: str = "double", q0=None, qd0=None) -> SimResult:
    return simulate_c(
        PlanarChain.paper_nominal(),
        PlanarChain.paper_actual(),
        list(ALPHA),
        list(W),
        switching,
        dt=DT,
        T=T,
        law=law,
        precision=precision,
        q0=q0,
        qd0=qd0,
    )


def _rows(d: SimResult, switching: str, law: str) -> dict:
    """Sizes along the double run: Q, V, Z, Zd, A, tau_s, |P|, |H0| (see the module docstring)."""
    n = d.n
    nom = derive_dynamics(n).numeric(PlanarChain.paper_nominal())
    act = derive_dynamics(n).numeric(PlanarChain.paper_actual())
    case = Case.paper(n)
    qr, qrd, qrdd = case.reference(d.t)
    dist = case.disturbance(d.t)
    kp, kv = np.square(ALPHA), 2.0 * np.asarray(ALPHA)
    w = np.asarray(W)
    lyap = law == "dsmc" and switching == "lyapunov"
    Z = Zd = A = tau_s = P = H0n = 0.0
    for k in range(len(d.t)):
        q, qd = d.q[k], d.qd[k]
        H0, M0, G0 = nom.H(q), nom.M(q, qd), nom.G(q)
        H, M, G = act.H(q), act.M(q, qd), act.G(q)
        Hinv = np.linalg.inv(H)
        if law != "dsmc":
            z, zd = np.zeros(n), np.zeros(n)
        elif lyap:
            z, zd = -np.linalg.solve(H0, d.tausw[k]), w
        elif switching == "paper-literal":
            z, zd = -d.tausw[k], np.abs(H0 @ w)
        else:
            z, zd = -d.tausw[k], np.abs(H0) @ w
        v = np.abs(qrdd[k]) + kv * (np.abs(qd) + np.abs(qrd[k])) + kp * (np.abs(q) + np.abs(qr[k]))
        ts = (
            np.abs(H0) @ (v + (np.abs(z) if lyap else 0.0))
            + np.abs(M0) @ np.abs(qd)
            + np.abs(G0)
            + (0.0 if lyap else np.abs(z))
        )
        a = np.abs(Hinv) @ (ts + np.abs(d.tau[k]) + np.abs(dist[k]) + np.abs(M) @ np.abs(qd) + np.abs(G))
        Z, Zd = max(Z, float(np.abs(z).max())), max(Zd, float(zd.max()))
        A, tau_s = max(A, float(a.max())), max(tau_s, float(ts.max()))
        P = max(P, float(np.abs(Hinv @ H0 if lyap else Hinv).sum(axis=1).max()))
        H0n = max(H0n, float(np.abs(H0).sum(axis=1).max()))
    return dict(
        Q=float(np.abs(d.q).max()),
        V=float(np.abs(d.qd).max()),
        Z=Z,
        Zd=Zd,
        A=A,
        tau_s=tau_s,
        P=P,
        H0=H0n if lyap else (1.0 if law == "dsmc" else 0.0),
    )


def _responses(d: SimResult, switching: str, law: str) -> dict:
    """r_x^y(t) for x in (q, v) and y in (q, qd, tau), from 2n perturbed double runs."""
    n = d.n
    out = {(x, y): np.zeros(len(d.t)) for x in ("q", "v") for y in ("q", "qd", "tau")}
    acc = {key: np.zeros((len(d.t), n)) for key in out}
    for x in ("q", "v"):
        for j in range(n):
            e = np.zeros(n)
            e[j] = DELTA0
            p = _run(switching, law, q0=e if x == "q" else None, qd0=e if x == "v" else None)
            for y, attr in (("q", "q"), ("qd", "qd"), ("tau", "tau")):
                acc[(x, y)] += np.abs(getattr(p, attr) - getattr(d, attr)) / DELTA0
    for key in out:
        out[key] = acc[key].max(axis=1)
    return out


@dataclass
class Analysis:
    switching: str
    law: str
    dq: float
    dqd: float
    dtau: float
    where_q: tuple
    where_tau: tuple
    mismatch_rows: int
    finite: bool
    sizes: dict
    bounds: dict

    def summary(self) -> str:
        b = self.bounds
        return (
            f"{self.law}/{self.switching}: max|dq| = {self.dq:.3g} rad (t = {self.where_q[0]:.3f} s, joint "
            f"{self.where_q[1]}), max|dtau| = {self.dtau:.3g} N m (t = {self.where_tau[0]:.3f} s, joint "
            f"{self.where_tau[1]}), sgn(S) mismatches at {self.mismatch_rows} rows\n"
            f"    q:   (a) B_lin + G_z 2 dt Zd = {b['q_a']:.3g} (margin {b['q_a'] / self.dq:.3g}), "
            f"(b) B_rw + D_sw = {b['q_rw']:.3g} + {b['q_sw']:.3g} (margin {b['q_b'] / self.dq:.3g})\n"
            f"    tau: (a) {b['tau_a']:.3g} (margin {b['tau_a'] / self.dtau:.3g}), "
            f"(b) B_rw + band + D_sw = {b['tau_rw']:.3g} + {b['tau_band']:.3g} + {b['tau_sw']:.3g} "
            f"(margin {b['tau_b'] / self.dtau:.3g})"
        )


#: analyse() below caches its runs per process: the module runs on one worker
PROCESS_CACHE = True


@functools.lru_cache(maxsize=None)
def analyse(switching: str, law: str = "dsmc") -> Analysis:
    d = _run(switching, law, "double")
    f = _run(switching, law, "float")
    assert np.array_equal(d.t, f.t)
    finite = bool(np.all(np.isfinite(f.columns())))
    n, N = d.n, len(d.t) - 1
    eq, etau = np.abs(f.q - d.q), np.abs(f.tau - d.tau)
    kq, ktau = np.unravel_index(np.argmax(eq), eq.shape), np.unravel_index(np.argmax(etau), etau.shape)
    s = _rows(d, switching, law)
    r = _responses(d, switching, law)
    kappa = 16 * n
    dq_loc = U * (s["Q"] + 8 * DT * s["V"])
    dv_loc = U * (s["V"] + kappa * DT * s["A"])
    dz_loc = U * (s["Z"] + 8 * DT * s["Zd"])
    band = 2 * DT * s["Zd"]
    bounds = {}
    for y in ("q", "tau"):
        Lq, Lv = float(r[("q", y)].sum()), float(r[("v", y)].sum())
        lq, lv = float(np.linalg.norm(r[("q", y)])), float(np.linalg.norm(r[("v", y)]))
        Gz = s["P"] * DT * float(r[("v", y)].sum()) + (s["H0"] if y == "tau" else 0.0)
        own = kappa * U * s["tau_s"] if y == "tau" else 0.0
        bounds[f"{y}_lin"] = own + dq_loc * Lq + dv_loc * Lv + Gz * N * dz_loc
        bounds[f"{y}_rw"] = own + dq_loc * lq + dv_loc * lv + Gz * math.sqrt(N) * dz_loc
        bounds[f"{y}_a"] = bounds[f"{y}_lin"] + Gz * band
        bounds[f"{y}_Gz"] = Gz
    bounds["tau_band"] = s["H0"] * band
    # measured flip divergence: double runs perturbed by the size float's rounding reaches
    d_sw = {"q": 0.0, "tau": 0.0}
    if law == "dsmc":
        delta_star = bounds["q_rw"]
        for scale in (0.1, 1.0 / 3.0, 1.0):
            for signs in ((1.0, 1.0), (1.0, -1.0)):
                p = _run(switching, law, q0=scale * delta_star * np.array(signs))
                d_sw["q"] = max(d_sw["q"], float(np.abs(p.q - d.q).max()))
                d_sw["tau"] = max(d_sw["tau"], float(np.abs(p.tau - d.tau).max()))
    bounds["q_sw"], bounds["tau_sw"] = d_sw["q"], d_sw["tau"]
    bounds["q_b"] = bounds["q_rw"] + d_sw["q"]
    bounds["tau_b"] = bounds["tau_rw"] + bounds["tau_band"] + d_sw["tau"]
    mism = int(np.any(np.sign(f.s) != np.sign(d.s), axis=1).sum()) if law == "dsmc" else 0
    return Analysis(
        switching,
        law,
        float(eq.max()),
        float(np.abs(f.qd - d.qd).max()),
        float(etau.max()),
        (float(d.t[kq[0]]), int(kq[1]) + 1),
        (float(d.t[ktau[0]]), int(ktau[1]) + 1),
        mism,
        finite,
        s,
        bounds,
    )


def _check(a: Analysis) -> None:
    print(a.summary())
    assert a.finite, f"{a.law}/{a.switching}: the float run produced a non-finite number"
    assert a.dq > 1e-9, f"{a.law}/{a.switching}: float and double agree to {a.dq:.3g}: is float really used?"
    assert a.dq <= a.bounds["q_a"], a.summary()
    assert a.dtau <= a.bounds["tau_a"], a.summary()
    assert a.dq <= a.bounds["q_b"], a.summary()
    assert a.dtau <= a.bounds["tau_b"], a.summary()


@pytest.mark.slow
def test_paper_case_float_vs_double():
    """Table A, lyapunov reading, 10 s: the largest float-double deviation of q and tau (printed)
    within the derived bound (a) and the estimate (b) of the module docstring."""
    a = analyse("lyapunov")
    _check(a)
    # the deviation is float-sized: far below what the closed loop itself is sensitive to
    assert a.dq < 1e-4 and a.dtau < 1e-2


@pytest.mark.slow
@pytest.mark.parametrize("switching", SWITCHING_READINGS)
def test_each_reading_float_vs_double(switching):
    _check(analyse(switching))


def test_computed_torque_float_vs_double_smooth_part():
    """No switching, no z: only the contracting (q, qd) propagation; there the random-walk
    estimate alone must cover the measured deviation."""
    a = analyse("lyapunov", "ct")
    _check(a)
    assert a.dq <= a.bounds["q_rw"] and a.dtau <= a.bounds["tau_rw"], a.summary()


# ---------------------------------------------------------------------------------------
# single kernels: inverse and forward dynamics, float vs double
# ---------------------------------------------------------------------------------------
KERNEL_NS = (2, 3, 6)
STATES = 200


@pytest.fixture(scope="module")
def kernel_libs(smc):
    """{(n, precision): CDLL} of the session's libraries (derive.load_library: gcc -O2, the same
    IEEE arithmetic as any other optimisation level on x86-64, with no FMA contraction)."""
    smc.prebuild([(n, p) for n in KERNEL_NS for p in ("double", "float")])
    return {
        (n, p): ctypes.CDLL(str(smc.lib(n, p).path), mode=os.RTLD_LOCAL) for n in KERNEL_NS for p in ("double", "float")
    }


def _chain_struct(n: int, real):
    """smcN_chain as ctypes: its fields are PARAM_LAYOUT's, in its order."""
    fields = [(name, real * n if per_joint else real) for name, per_joint, *_ in PARAM_LAYOUT]
    return type(f"chain{n}_{real.__name__}", (ctypes.Structure,), {"_fields_": fields})


def _call(lib, n: int, precision: str, name: str, chain: PlanarChain, *vecs) -> np.ndarray:
    real = ctypes.c_float if precision == "float" else ctypes.c_double
    S = _chain_struct(n, real)
    c = S()
    for field, per_joint, *_ in PARAM_LAYOUT:
        if per_joint:
            getattr(c, field)[:] = getattr(chain, field)
        else:
            setattr(c, field, getattr(chain, field))
    arr = real * n
    args = [arr(*map(float, v)) for v in vecs]
    out = arr()
    f = getattr(lib, f"smc{n}_{name}")
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.POINTER(S)] + [ctypes.POINTER(real)] * (len(vecs) + 1)
    st = f(ctypes.byref(c), *args, out)
    assert st == 0, f"smc{n}_{name} ({precision}) returned status {st}"
    return np.array(out[:], dtype=float)


def _f32(x) -> np.ndarray:
    return np.asarray(np.asarray(x, dtype=float).astype(np.float32), dtype=float)


def _random_chain(rng, n: int) -> PlanarChain:
    l = rng.uniform(0.3, 1.5, n)
    m = rng.uniform(0.2, 3.0, n)
    lc = rng.uniform(0.05, 0.95, n) * l
    I = rng.uniform(0.01, 0.3, n) * m * l * l
    return PlanarChain(
        l=_f32(l).tolist(), m=_f32(m).tolist(), lc=_f32(lc).tolist(), I=_f32(I).tolist(), g=float(np.float32(9.81))
    )


@pytest.mark.slow
@pytest.mark.parametrize("n", KERNEL_NS)
def test_kernels_float_vs_double(kernel_libs, n):
    rng = np.random.default_rng(1000 + n)
    model = derive_dynamics(n)
    worst = {"inverse": 0.0, "forward": 0.0}
    c_id, c_fd = 8 * n + 4 * n * n, 14 * n + 4 * n * n
    for _ in range(STATES):
        chain = _random_chain(rng, n)
        num = model.numeric(chain)
        q = _f32(rng.uniform(-math.pi, math.pi, n))
        qd = _f32(rng.uniform(-3, 3, n))
        qdd = _f32(rng.uniform(-10, 10, n))
        tau = _f32(rng.uniform(-20, 20, n))
        H, M, G = num.H(q), num.M(q, qd), num.G(q)
        absHinv = np.abs(np.linalg.inv(H))
        # inverse dynamics
        ref = _call(kernel_libs[(n, "double")], n, "double", "inverse_dynamics", chain, q, qd, qdd)
        got = _call(kernel_libs[(n, "float")], n, "float", "inverse_dynamics", chain, q, qd, qdd)
        scale = float((np.abs(H) @ np.abs(qdd) + np.abs(M) @ np.abs(qd) + np.abs(G)).max())
        err = float(np.abs(got - ref).max())
        assert np.all(np.isfinite(got)) and err <= c_id * U * scale, (n, err, scale)
        worst["inverse"] = max(worst["inverse"], err / (U * scale))
        # forward dynamics
        ref = _call(kernel_libs[(n, "double")], n, "double", "forward_dynamics", chain, q, qd, tau)
        got = _call(kernel_libs[(n, "float")], n, "float", "forward_dynamics", chain, q, qd, tau)
        scale = float((absHinv @ (np.abs(tau) + np.abs(M) @ np.abs(qd) + np.abs(G) + np.abs(H) @ np.abs(ref))).max())
        err = float(np.abs(got - ref).max())
        assert np.all(np.isfinite(got)) and err <= c_fd * U * scale, (n, err, scale)
        worst["forward"] = max(worst["forward"], err / (U * scale))
    print(
        f"n={n}: worst float error / (u * size of terms): inverse {worst['inverse']:.1f} (bound {c_id}), "
        f"forward {worst['forward']:.1f} (bound {c_fd})"
    )
