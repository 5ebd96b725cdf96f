r"""Independent numpy references of the generated state estimators (``smcN_estimate``).

What the C of :mod:`derive.codegen.estimator` is checked against: the nominal acceleration
from the sympy model's numeric H, M, G and friction (a dense linear solve, not the
articulated-body recursion), and the observer gain by Ackermann's formula evaluated
numerically (not the closed-form polynomials the generator derives).  Never imports
``derive.codegen`` or casadi.

Every estimator has ``reset()`` and ``estimate(q_meas, tau_applied, dt) -> (q, qd, qdd)``, the
interface the closed-loop engines take.  One call: the prior state is propagated over the
sample with the nominal acceleration :math:`a = f_0(\hat q, \hat{\dot q}, \tau) + \hat\sigma`
held (Taylor terms of the integrator chain), then corrected with the new sample; the first
call after a reset starts at the sample, at rest (docs/estimator.md).

:class:`Differencing` (backward differences of the samples) is the baseline of the benchmark;
it has no C counterpart.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics

__all__ = ["EsoReference", "RedReference", "Differencing", "reference_estimator", "eso_gain", "RED_LAMBDA"]

#: Levant's coefficients (lambda_2, lambda_1, lambda_0) of the non-recursive 2nd-order differentiator
RED_LAMBDA = (2.0, 2.12, 1.1)


def eso_gain(p: float, order: int = 4) -> np.ndarray:
    r"""The scaled current-estimator gain :math:`\tilde K` that puts every eigenvalue of
    :math:`(I - \tilde K C)\Phi` at ``p``, :math:`\Phi_{ij} = 1/(j-i)!` (Ackermann's formula for
    the pair :math:`(\Phi, C\Phi)`, numerically)."""
    m = order
    Phi = np.array([[1.0 / math.factorial(j - i) if j >= i else 0.0 for j in range(m)] for i in range(m)])
    C = np.zeros((1, m))
    C[0, 0] = 1.0
    O = np.vstack([C @ np.linalg.matrix_power(Phi, k + 1) for k in range(m)])
    alpha = np.linalg.matrix_power(Phi - p * np.eye(m), m)
    e = np.zeros(m)
    e[-1] = 1.0
    return alpha @ np.linalg.solve(O, e)


class _Base:
    """``use_model``: 0 (or False) kinematic, 1 (or True) the nominal forward dynamics, 2 (or
    ``"constant"``) the constant input gain B0 = H0(model_q)^-1 (the inverse of the numeric
    mass matrix at ``model_q``, default 1 rad per joint), f0 = B0 tau."""

    def __init__(self, nominal: PlanarChain, gain, use_model=True, lead: float = 1.0, model_q=None):
        self.lead = float(lead)
        self.n = nominal.n
        self.model = derive_dynamics(self.n).numeric(nominal)
        self.gain = np.broadcast_to(np.asarray(gain, dtype=float), (self.n,)).copy()
        self.use_model = {"constant": 2}.get(use_model, None) if isinstance(use_model, str) else int(use_model)
        if self.use_model not in (0, 1, 2):
            raise ValueError(f"use_model must be 0, 1, 2 (True, False, 'constant'), got {use_model!r}")
        q0 = np.broadcast_to(np.asarray(1.0 if model_q is None else model_q, dtype=float), (self.n,))
        self.B0_at = q0.copy()  # where the constant model's H0 is taken (use_model 2)
        self.B0 = np.linalg.inv(self.model.H(q0)) if self.use_model == 2 else None
        self.reset()

    def reset(self) -> None:
        """The next sample restarts the estimate."""
        self.x = None

    def f0(self, q, qd, tau) -> np.ndarray:
        """The nominal acceleration (0 without the model)."""
        if self.use_model == 0:
            return np.zeros(self.n)
        if self.use_model == 2:
            return self.B0 @ np.asarray(tau, dtype=float)
        return self.model.forward_dynamics(q, qd, tau)

    def estimate(self, q_meas, tau_applied, dt: float):
        """One sample; returns (q, qd, qdd) as arrays."""
        y = np.asarray(q_meas, dtype=float)
        if self.x is None:
            self.x = np.zeros((4, self.n))
            self.x[0] = y
        self.x, out = self._step(self.x, y, np.asarray(tau_applied, dtype=float), float(dt))
        return out


class EsoReference(_Base):
    """Extended-state observer: q'' = f0 + sigma, sigma'' = 0, poles at exp(-omega dt); the
    output acceleration f0 + sigma + lead dt sigma' (``lead`` samples ahead)."""

    def _step(self, x, y, tau, dt):
        q, v, s, s1 = x
        f0 = self.f0(q, v, tau)
        a = f0 + s
        qm = q + dt * v + dt * dt / 2 * a + dt**3 / 6 * s1
        vm = v + dt * a + dt * dt / 2 * s1
        sm = s + dt * s1
        r = y - qm
        K = np.array([eso_gain(math.exp(-w * dt)) for w in self.gain]).T  # (4, n)
        xn = np.array([qm + K[0] * r, vm + K[1] * r / dt, sm + K[2] * r / dt**2, s1 + K[3] * r / dt**3])
        return xn, (xn[0].copy(), xn[1].copy(), f0 + (xn[2] + (self.lead * dt) * xn[3]))


class RedReference(_Base):
    """Levant's 2nd-order robust exact differentiator on q'' = f0 + sigma, |sigma'| <= L."""

    def _step(self, x, y, tau, dt):
        q, v, s, _ = x
        L = self.gain
        f0 = self.f0(q, v, tau)
        a = f0 + s
        qm = q + dt * v + dt * dt / 2 * a
        vm = v + dt * a
        e = qm - y
        l2, l1, l0 = RED_LAMBDA
        sg = np.sign(e)
        ae = np.abs(e)
        qn = qm - dt * l2 * np.cbrt(L) * ae ** (2.0 / 3.0) * sg
        vn = vm - dt * l1 * np.cbrt(L) ** 2 * np.cbrt(ae) * sg
        sn = s - dt * l0 * L * sg
        xn = np.array([qn, vn, sn, np.zeros(self.n)])
        return xn, (qn.copy(), vn.copy(), f0 + sn)


class Differencing:
    """Backward differences of the samples: qd = (y_k - y_{k-1}) / dt, qdd from qd the same way
    (zero at the first sample or two)."""

    def __init__(self, n: int):
        self.n = n
        self.reset()

    def reset(self) -> None:
        self.y = self.v = None

    def estimate(self, q_meas, tau_applied, dt: float):
        y = np.asarray(q_meas, dtype=float).copy()
        v = np.zeros(self.n) if self.y is None else (y - self.y) / dt
        a = np.zeros(self.n) if self.v is None else (v - self.v) / dt
        self.y, self.v = y, v
        return y, v, a


def reference_estimator(name: str, nominal: PlanarChain, gain, use_model=True, lead: float = 1.0, model_q=None):
    """The reference of estimator ``name`` (``eso``, ``red``; ``diff`` for :class:`Differencing`)."""
    if name == "eso":
        return EsoReference(nominal, gain, use_model, lead, model_q)
    if name == "red":
        return RedReference(nominal, gain, use_model, 1.0, model_q)
    if name == "diff":
        return Differencing(nominal.n)
    raise ValueError(f"unknown estimator {name!r} (known: eso, red, diff)")
