r"""Adaptive sliding mode on the dynamics regressor (Slotine–Li), in numpy: the reference of
the law ``adaptive`` (docs/laws.md).

Errors, surface and reference velocity, with :math:`\Lambda` = diag(c)::

    e = q - q_d,   s = e' + c e,   q_r' = q_d' - c e,   q_r'' = q_d'' - c e'

Control and adaptation, with theta the rigid base parameters of
:mod:`derive.model.regressor` (``J_1 + ia_1, J_2.., beta.., gamma..`` in the order of
:func:`~derive.model.regressor.base_names`, without the joint-term columns)::

    tau          = Y(q, q', q_r', q_r'') theta_hat + F0(q') - K s - k_s sat(s / phi)
    theta_hat'   = Proj(-Gamma Y^T s)     (rates into a bound that is reached are zeroed)

``Y(q, q', q_r', q_r'')`` is the regressor of :math:`H(q)\ddot q_r + C(q,\dot q)\dot q_r + G(q)`
with C the Christoffel form (so that :math:`\dot H - 2C` is skew).  It is obtained from the
one-velocity regressor of :mod:`derive.model.regressor` by polarisation: the velocity terms
are the symmetric bilinear form :math:`B(a, b) = \sum_{jk}\Gamma_{ijk}a_j b_k` whose diagonal
is :math:`M(q, v)v`, so :math:`B(\dot q, \dot q_r) = \tfrac14[B(\dot q + \dot q_r, \cdot) -
B(\dot q - \dot q_r, \cdot)]` on the diagonal, i.e.::

    Y(q, q', q_r', q_r'') = Y1(q, 0, q_r'') + (Y1(q, q' + q_r', 0) - Y1(q, q' - q_r', 0)) / 4

(gravity cancels in the difference).  ``F0`` is the nominal model's friction compensation
(fixed, not adapted).  The projection keeps every theta_i in [lo_i, hi_i]; the bounds must
keep the J (each link's inertia about its joint, with the links beyond it) positive.

Closed loop: RK4 on ``[q, q', theta_hat]`` (theta_hat clipped to its box after each step),
the plant as in :func:`derive.sim.reference.simulate`.
"""

from __future__ import annotations

import numpy as np

from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.joint_terms import FRICTION_WIDTH
from ..model.regressor import base_map, base_names, composite_regressor, phys_vector
from .reference import Case

__all__ = [
    "AdaptiveResult",
    "default_bounds",
    "regressor2",
    "rigid_base",
    "rigid_base_names",
    "simulate_adaptive",
]


def _flags(chain: PlanarChain):
    gravity = float(chain.g) != 0.0 or float(chain.gx) != 0.0
    lateral = bool(np.any(np.asarray(chain.lcy, float) != 0.0))
    return gravity, lateral


def rigid_base_names(chain: PlanarChain) -> list[str]:
    """Names of the adapted parameters: the base parameters without the joint terms."""
    n = chain.n
    gravity, lateral = _flags(chain)
    return [b for b in base_names(n, gravity, lateral) if not b.startswith(("ia", "fv", "fc")) or b == "J1+ia1"]


def rigid_base(chain: PlanarChain) -> np.ndarray:
    """The values of :func:`rigid_base_names` for ``chain``."""
    gravity, lateral = _flags(chain)
    K = base_map(chain.l, gravity, lateral)
    return (K @ phys_vector(chain))[: len(rigid_base_names(chain))]


def regressor2(chain: PlanarChain, q, qd, qdr, qddr) -> np.ndarray:
    """Y (n, n_theta) of H(q) qddr + C(q, qd) qdr + G(q) in the rigid base parameters (module
    docstring); only the geometry and gravity of ``chain`` are used."""
    n = chain.n
    gravity, lateral = _flags(chain)
    s0 = 0 if gravity else 1
    Q = np.stack([q, q, q])
    V = np.stack([np.zeros(n), qd + qdr, qd - qdr])
    A = np.stack([qddr, np.zeros(n), np.zeros(n)])
    Yb, Yg, YJ = composite_regressor(chain.l, chain.g, Q, V, A, gx=chain.gx, offset=chain.offset, sense=chain.sense)
    cols = [YJ, Yb[:, :, s0:]] + ([Yg[:, :, s0:]] if lateral else [])
    Y = np.concatenate(cols, axis=2)
    return Y[0] + 0.25 * (Y[1] - Y[2])


def default_bounds(theta0, spread: float = 0.9):
    """Box [lo, hi] around a nominal theta0: |theta0| (1 -/+ spread) on each side for a
    positive entry (so lo > 0 keeps the J positive), +/- (1 + spread) |theta0| otherwise."""
    t = np.asarray(theta0, float)
    a = np.abs(t)
    lo = np.where(t > 0, a * (1 - spread), -(1 + spread) * a - 1e-3)
    hi = np.where(t > 0, a * (1 + 4 * spread), (1 + spread) * a + 1e-3)
    return lo, hi


class AdaptiveResult:
    """Rows k = 0 .. N: ``t``, ``q``, ``qd``, ``tau``, ``s``, ``theta`` (N + 1, n_theta)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def simulate_adaptive(
    nominal: PlanarChain,
    actual: PlanarChain,
    c,
    K,
    Gamma,
    lo=None,
    hi=None,
    theta0=None,
    ks=None,
    phi=None,
    dt: float = 1e-3,
    T: float = 10.0,
    case: Case | None = None,
    q0=None,
    qd0=None,
    tau_max=None,
) -> AdaptiveResult:
    """The closed loop of the adaptive law (module docstring).

    Parameters
    ----------
    nominal : PlanarChain
        Geometry and gravity of the regressor, the friction compensation, and theta0's default.
    actual : PlanarChain
        The plant.
    c, K : sequence of float (n)
        Surface slope (> 0) and the gain of -K s (> 0).
    Gamma : sequence of float (n_theta) or float
        Diagonal adaptation gain (> 0).
    lo, hi : sequence of float, optional
        The projection's box (default :func:`default_bounds` of theta0).
    theta0 : sequence of float, optional
        Initial estimate (default: the nominal chain's rigid base parameters).
    ks, phi : sequence of float, optional
        Robust term -ks sat(s / phi) (default off; phi default 0.05).
    tau_max : sequence of float, optional
        Torque limit.

    Raises
    ------
    ValueError
        Gamma, K, c or the bounds not positive (lo < hi, lo > 0 on the J), theta0 outside them.
    """
    n = nominal.n
    names = rigid_base_names(nominal)
    nt = len(names)
    th0 = rigid_base(nominal) if theta0 is None else np.asarray(theta0, float).reshape(nt)
    lo_d, hi_d = default_bounds(th0)
    lo = lo_d if lo is None else np.asarray(lo, float).reshape(nt)
    hi = hi_d if hi is None else np.asarray(hi, float).reshape(nt)
    G = np.broadcast_to(np.asarray(Gamma, float), (nt,)).copy()
    c, K = (np.broadcast_to(np.asarray(x, float), (n,)).copy() for x in (c, K))
    if not (np.all(G > 0) and np.all(c > 0) and np.all(K > 0)):
        raise ValueError("Gamma, c and K entries must be > 0")
    J = np.array([nm.startswith("J") for nm in names])
    if not (np.all(lo < hi) and np.all(lo[J] > 0)):
        raise ValueError("bounds need lo < hi and lo > 0 on the J (each link's inertia about its joint)")
    if np.any(th0 < lo) or np.any(th0 > hi):
        raise ValueError("theta0 lies outside its bounds")
    ks = np.zeros(n) if ks is None else np.broadcast_to(np.asarray(ks, float), (n,))
    phi = np.full(n, 0.05) if phi is None else np.broadcast_to(np.asarray(phi, float), (n,))
    tmax = np.full(n, np.inf) if tau_max is None else np.asarray(tau_max, float)
    case = case or Case.paper(n)
    model = derive_dynamics(n)
    nom, act = model.numeric(nominal), model.numeric(actual)
    fr0 = (lambda v: nom.friction(v, FRICTION_WIDTH)) if nom.has_joint_terms else (lambda v: 0.0)
    frp = act.friction if act.has_joint_terms else (lambda v: 0.0)
    N = int(round(T / dt))
    t = dt * np.arange(N + 1)

    def f(x, tk):
        q, qd, th = x[:n], x[n : 2 * n], x[2 * n :]
        qr, qrd, qrdd = (r[0] for r in case.reference(np.array([tk])))
        d = case.disturbance(np.array([tk]))[0]
        e, ed = q - qr, qd - qrd
        s = ed + c * e
        Y = regressor2(nominal, q, qd, qrd - c * e, qrdd - c * ed)
        tau = np.clip(Y @ th + fr0(qd) - K * s - ks * np.clip(s / phi, -1, 1), -tmax, tmax)
        qdd = np.linalg.solve(act.H(q), tau + d - act.M(q, qd) @ qd - act.G(q) - frp(qd))
        thd = -G * (Y.T @ s)
        thd = np.where(((th <= lo) & (thd < 0)) | ((th >= hi) & (thd > 0)), 0.0, thd)
        return np.concatenate([qd, qdd, thd]), tau, s

    x = np.concatenate(
        [
            np.zeros(n) if q0 is None else np.asarray(q0, float),
            np.zeros(n) if qd0 is None else np.asarray(qd0, float),
            th0,
        ]
    )
    X = np.empty((N + 1, x.size))
    TAU, S = np.empty((N + 1, n)), np.empty((N + 1, n))
    for k in range(N + 1):
        X[k] = x
        k1, TAU[k], S[k] = f(x, t[k])
        if k == N:
            break
        k2 = f(x + dt / 2 * k1, t[k] + dt / 2)[0]
        k3 = f(x + dt / 2 * k2, t[k] + dt / 2)[0]
        k4 = f(x + dt * k3, t[k] + dt)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[2 * n :] = np.clip(x[2 * n :], lo, hi)
    return AdaptiveResult(
        t=t, q=X[:, :n], qd=X[:, n : 2 * n], theta=X[:, 2 * n :], tau=TAU, s=S, names=names, lo=lo, hi=hi, case=case
    )
