"""Energy tests: the energies themselves, conservation of the free arm, and the power balance.

The simulations integrate ``model.numeric(chain).forward_dynamics`` with a classical RK4 in
numpy; an integrator of order 4 with dt = 5e-4 keeps the energy error well below 1e-8
(about 1e-10 to 1e-9 here; dt = 1e-3 gives about 4e-9 for n = 3).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from conftest import make_random_chain, make_random_state
from derive import PlanarChain, derive_dynamics

DT = 5e-4
T_END = 2.5


def com_energy(chain: PlanarChain, q, qd) -> tuple[float, float]:
    """(T, V) from the centre-of-mass positions and velocities (forward kinematics only)."""
    l, m, lc, I = (np.asarray(x, float) for x in (chain.l, chain.m, chain.lc, chain.I))
    phi, w = np.cumsum(q), np.cumsum(qd)
    joint = np.zeros(2)
    vjoint = np.zeros(2)
    T = V = 0.0
    for a in range(chain.n):
        e = np.array([np.cos(phi[a]), np.sin(phi[a])])
        ep = np.array([-np.sin(phi[a]), np.cos(phi[a])])
        com, vcom = joint + lc[a] * e, vjoint + lc[a] * w[a] * ep
        T += 0.5 * m[a] * vcom @ vcom + 0.5 * I[a] * w[a] ** 2
        V += m[a] * chain.g * com[1]
        joint, vjoint = joint + l[a] * e, vjoint + l[a] * w[a] * ep
    return T, V


def rk4(f, x0: np.ndarray, t0: float, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Classical fourth-order Runge-Kutta; returns times (steps + 1,) and states (steps + 1, dim)."""
    xs = np.empty((steps + 1, x0.size))
    xs[0] = x0
    x, t = x0.copy(), t0
    for k in range(steps):
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = t0 + (k + 1) * dt
        xs[k + 1] = x
    return t0 + dt * np.arange(steps + 1), xs


def _torque(t: float, n: int) -> np.ndarray:
    """A smooth, non-trivial joint torque history."""
    k = np.arange(1, n + 1)
    return 2.0 * np.sin(1.7 * k * t + 0.3 * k) + 0.5 * np.cos(3.1 * t)


def _simulate(nm, q0, qd0, torque=None, M_scale: float = 1.0, dt: float = DT):
    """Integrate the arm; the state also carries the work W = int qd . tau dt."""
    n = nm.n

    def f(t, x):
        q, qd = x[:n], x[n : 2 * n]
        tau = np.zeros(n) if torque is None else torque(t, n)
        if M_scale == 1.0:
            qdd = nm.forward_dynamics(q, qd, tau)
        else:  # a deliberately wrong model, to show the test can fail
            qdd = np.linalg.solve(nm.H(q), tau - M_scale * nm.M(q, qd) @ qd - nm.G(q))
        return np.concatenate([qd, qdd, [qd @ tau]])

    x0 = np.concatenate([q0, qd0, [0.0]])
    return rk4(f, x0, 0.0, dt, int(round(T_END / dt)))


def _energies(nm, xs):
    n = nm.n
    E = np.array([sum(nm.energy(x[:n], x[n : 2 * n])) for x in xs])
    T = np.array([nm.energy(x[:n], x[n : 2 * n])[0] for x in xs])
    return E, T


# ---------------------------------------------------------------------------------------
# the energies
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", (1, 2, 3, 5, 8))
def test_energies_match_forward_kinematics(n, seed):
    """nm.energy and the symbolic T, V equal the COM-based energies."""
    rng = np.random.default_rng(seed)
    chain = make_random_chain(rng, n, g=None)
    model = derive_dynamics(n)
    nm = model.numeric(chain)
    q, qd, _ = make_random_state(rng, n)
    T_ref, V_ref = com_energy(chain, q, qd)
    T, V = nm.energy(q, qd)
    scale = abs(T_ref) + abs(V_ref) + 1e-300
    assert abs(T - T_ref) <= 1e-13 * scale
    assert abs(V - V_ref) <= 1e-13 * scale
    subs = dict(zip(model.q, q)) | dict(zip(model.qd, qd)) | dict(zip(model.params, chain.as_vector()))
    assert abs(float(model.kinetic_energy().xreplace(subs)) - T_ref) <= 1e-12 * scale
    assert abs(float(model.potential_energy().xreplace(subs)) - V_ref) <= 1e-12 * scale


def test_kinetic_energy_is_quadratic_form():
    """kinetic_energy() is exactly qd^T H qd / 2."""
    model = derive_dynamics(3)
    qd = sp.Matrix(model.qd)
    assert sp.expand(model.kinetic_energy() - (qd.T * model.H * qd)[0, 0] / 2) == 0


# ---------------------------------------------------------------------------------------
# conservation and power balance
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", (2, 3))
def test_free_arm_conserves_energy(n):
    """tau = 0, g = 9.81: T + V drifts by < 1e-8 relative over 2.5 s of RK4 (dt = 5e-4)."""
    rng = np.random.default_rng(10 + n)
    chain = make_random_chain(rng, n, g=9.81)
    nm = derive_dynamics(n).numeric(chain)
    q0, qd0, _ = make_random_state(rng, n, scale=1.5)
    _, xs = _simulate(nm, q0, qd0)
    E, T = _energies(nm, xs)
    scale = max(abs(E[0]), T.max())
    assert T.max() - T.min() > 0.1 * scale, "the arm should swing: energy moves between T and V"
    drift = np.max(np.abs(E - E[0])) / scale
    print(f"relative energy drift {drift:.2e}")
    assert drift < 1e-8, drift
    assert np.all(np.abs(xs[:, 2 * n]) == 0.0)  # no work done


def test_energy_test_detects_a_wrong_coriolis_matrix():
    """With M qd scaled by 0.9 the same check fails by orders of magnitude (it can fail)."""
    rng = np.random.default_rng(12)
    chain = make_random_chain(rng, 2, g=9.81)
    nm = derive_dynamics(2).numeric(chain)
    q0, qd0, _ = make_random_state(rng, 2, scale=1.5)
    _, xs = _simulate(nm, q0, qd0, M_scale=0.9)
    E, T = _energies(nm, xs)
    drift = np.max(np.abs(E - E[0])) / max(abs(E[0]), T.max())
    assert drift > 1e-4, drift


@pytest.mark.parametrize("n", (2, 3))
def test_power_balance_with_torque(n):
    """With a torque, T + V - E0 equals the work int qd . tau dt, and dE/dt = qd . tau."""
    rng = np.random.default_rng(20 + n)
    chain = make_random_chain(rng, n, g=9.81)
    nm = derive_dynamics(n).numeric(chain)
    q0, qd0, _ = make_random_state(rng, n, scale=1.0)
    dt = DT
    t, xs = _simulate(nm, q0, qd0, torque=_torque, dt=dt)
    E, T = _energies(nm, xs)
    W = xs[:, 2 * n]
    scale = max(abs(E[0]), T.max(), np.abs(W).max())
    assert np.abs(W).max() > 0.1 * scale, "the torque should do appreciable work"
    err = np.max(np.abs(E - E[0] - W)) / scale
    print(f"work balance error {err:.2e}")
    assert err < 1e-8, err
    # pointwise: 4th-order central difference of E along the trajectory vs the power qd . tau
    qd = xs[:, n : 2 * n]
    power = np.array([qd[k] @ _torque(t[k], n) for k in range(len(t))])
    dEdt = (E[:-4] - 8 * E[1:-3] + 8 * E[3:-1] - E[4:]) / (12 * dt)
    pscale = np.abs(power).max()
    err = np.max(np.abs(dEdt - power[2:-2])) / pscale
    print(f"pointwise power error {err:.2e}")
    assert err < 1e-5, err


@pytest.mark.parametrize("n", (2, 4))
def test_power_balance_instantaneous(n):
    """dE/dt = qd . tau at random states, with dE/dt from a directional derivative of E."""
    rng = np.random.default_rng(30 + n)
    chain = make_random_chain(rng, n, g=9.81)
    nm = derive_dynamics(n).numeric(chain)
    for _ in range(5):
        q, qd, _ = make_random_state(rng, n)
        tau = rng.uniform(-5, 5, n)
        qdd = nm.forward_dynamics(q, qd, tau)
        h = 1e-5
        Ep = sum(nm.energy(q + h * qd, qd + h * qdd))
        Em = sum(nm.energy(q - h * qd, qd - h * qdd))
        dEdt = (Ep - Em) / (2 * h)
        assert dEdt == pytest.approx(qd @ tau, rel=1e-6, abs=1e-6 * np.abs(tau).sum())
