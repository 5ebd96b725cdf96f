r"""The state estimators of the generated C (``smcN_estimate``), as CasADi Functions.

From encoder angles alone (``y = q`` quantised) and the torque applied over the last sample,
each estimator gives :math:`\hat q, \hat{\dot q}, \hat{\ddot q}` for the controller step.  Both
use the nominal model's forward dynamics :math:`f_0(q, \dot q, \tau) = H_0^{-1}(\tau - M_0\dot q
- G_0 - F_0)` (the plant's O(n) articulated-body program of :mod:`~derive.codegen.plant`, built
on the estimator's chain) as the known part of the acceleration, and estimate the rest,
:math:`\sigma = \ddot q - f_0` (model error, disturbance, friction), per joint.  With
``use_model = 0`` they drop :math:`f_0` and become purely kinematic.

Every kernel has one signature, ``(x[4n], y[n], tau[n], dt, pk, kg) -> (x_next[4n], out[3n],
dmin)``, with ``kg[4n]`` the gains for this dt from the method's gains kernel
``{prefix}k_estimator_gains_{name}(dt, pk)`` (kind ``estg``; the C API caches them per dt):
the state blocks of n (``q, qd, sigma, sigma_dot``; the differentiator leaves the last block 0),
the new sample, the torque held over the sample, the sample time, the packed parameters
``pk = [p, g, use_model, lead]`` (the chain without its folded rows, the estimator's gain per
joint, the flag, the eso's lead in samples); the new state, ``out = [q, qd, qdd]`` and the
smallest articulated inertia of the model at the prior state (> 0 exactly when :math:`H_0` is positive definite).

Order of one call (both estimators): predict the state over the sample from the prior with
the nominal acceleration :math:`a = f_0(\hat q_{k-1}, \hat{\dot q}_{k-1}, \tau_{k-1}) +
\hat\sigma_{k-1}` held over the sample (zero-order hold of the torque, the Taylor terms of the
integrator chain exact), then correct with the innovation :math:`r = y_k - \hat q^-_k`; the
output acceleration is :math:`a + \hat\sigma_k` (the one forward-dynamics evaluation per call;
:math:`\hat\sigma` absorbs its one-sample staleness).

``eso`` -- extended-state observer (linear).  Model :math:`\ddot q = f_0 + \sigma`,
:math:`\dot\sigma = \sigma_1`, :math:`\dot\sigma_1 = 0`: a 4th-order integrator chain per joint.
In the scaled coordinates :math:`\tilde x = [q, \Delta t\,\dot q, \Delta t^2\sigma, \Delta t^3
\sigma_1]` its transition matrix is the constant Taylor matrix :math:`\Phi_{ij} = 1/(j-i)!`,
whatever :math:`\Delta t`; the gain :math:`\tilde K` of the current-estimator form
:math:`\tilde x_k = \tilde x^-_k + \tilde K r` places all four poles of the error dynamics
:math:`(I - \tilde K C)\Phi` at :math:`p = e^{-\omega\Delta t}`, the exact image of
continuous poles at :math:`-\omega` (Ackermann's formula, solved here once with SymPy as
polynomials in p; no Euler step, no bias at any :math:`\omega\Delta t`).  The gain per joint
is :math:`\omega` [rad/s].  Its output acceleration is the one-sample-ahead prediction
:math:`f_0 + \hat\sigma + \ell\,\Delta t\,\hat{\dot\sigma}` with the lead :math:`\ell`
(samples, default 1): the torque the controller computes from it is held over the next sample,
and the estimate of :math:`\sigma` lags (docs/estimator.md has the figures).

``red`` -- Levant's robust exact differentiator of order 2 on the same model (states
:math:`z_0 = \hat q, z_1 = \hat{\dot q}, z_2 = \hat\sigma`), in the form of Livne & Levant
(2014): the Taylor terms of the chain exact, the homogeneous output injections times
:math:`\Delta t`,

.. math::
    z_0 \mathrel{-}= \Delta t\,\lambda_2 L^{1/3}|e|^{2/3}\mathrm{sgn}(e),\quad
    z_1 \mathrel{-}= \Delta t\,\lambda_1 L^{2/3}|e|^{1/3}\mathrm{sgn}(e),\quad
    z_2 \mathrel{-}= \Delta t\,\lambda_0 L\,\mathrm{sgn}(e),

with :math:`e = z^-_0 - y` and Levant's :math:`(\lambda_2, \lambda_1, \lambda_0) = (2, 2.12,
1.1)`.  The gain per joint is :math:`L` [rad/s^3], a bound on :math:`|\dot\sigma|`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import casadi as ca
import sympy as sp

from ..model.dynamics import DynamicsModel
from ..model.laws import ESTIMATOR_ENUM, ESTIMATOR_NAMES
from .controller import FunctionSpec, _cse
from .plant import expand_params, forward_dynamics, kept_count

if TYPE_CHECKING:
    from .config import GenerateConfig

__all__ = ["ESTIMATORS", "ESTIMATOR_ORDER", "RED_LAMBDA", "eso_gain_polynomials", "estimator_kernels", "ESTIMATOR_GAIN"]

#: the estimators the C API offers, in the order of smc_estimator_method (0, 1, ...)
#: (derive/model/laws.py's table)
ESTIMATORS: tuple[str, ...] = ESTIMATOR_NAMES
#: states per joint of each estimator
ESTIMATOR_ORDER = {"eso": 4, "red": 3}
#: the name and unit of each estimator's gain per joint
ESTIMATOR_GAIN = {"eso": ("omega", "rad/s"), "red": ("lipschitz", "rad/s^3")}
#: Levant's coefficients of the 2nd-order differentiator (non-recursive form), first injection first
RED_LAMBDA = (2.0, 2.12, 1.1)


@lru_cache(maxsize=None)
def eso_gain_polynomials(order: int = 4) -> tuple[tuple[float, ...], ...]:
    """The scaled current-estimator gain :math:`\\tilde K(p)` of an integrator chain of ``order``
    states, as polynomials in :math:`a = 1 - p`: a tuple of coefficient tuples (highest power
    first), one per state.  Ackermann's formula :math:`\\tilde K = (\\Phi - pI)^m O^{-1} e_m`,
    :math:`O = [C\\Phi; \\dots; C\\Phi^m]`, with the constant Taylor matrix :math:`\\Phi`."""
    p, a = sp.symbols("p a")
    m = order
    Phi = sp.Matrix(m, m, lambda i, j: sp.Rational(1, sp.factorial(j - i)) if j >= i else 0)
    C = sp.Matrix([[1] + [0] * (m - 1)])
    O = sp.Matrix.vstack(*[C * Phi ** (k + 1) for k in range(m)])
    K = ((Phi - p * sp.eye(m)) ** m) * O.inv() * sp.Matrix([0] * (m - 1) + [1])
    out = []
    for k in K:
        poly = sp.Poly(sp.expand(k.subs(p, 1 - a)), a)
        out.append(tuple(float(c) for c in poly.all_coeffs()))
    return tuple(out)


def _horner(coeffs: Iterable[float], a: ca.SX) -> ca.SX:
    r = ca.SX(0.0)
    for c in coeffs:
        r = r * a + c
    return r


def _split(x: ca.SX, n: int, k: int) -> list[ca.SX]:
    return [x[j * n : (j + 1) * n] for j in range(k)]


def _eso_gains(n: int, dt: ca.SX, omega: ca.SX) -> ca.SX:
    """The eso's correction gains for one dt: K0, K1 / dt, K2 / dt^2, K3 / dt^3 per joint."""
    a = 1 - ca.exp(-omega * dt)
    K = [_horner(c, a) for c in eso_gain_polynomials(4)]
    return ca.vertcat(K[0], K[1] / dt, K[2] / (dt * dt), K[3] / (dt**3))


def _red_gains(n: int, dt: ca.SX, L: ca.SX) -> ca.SX:
    """The red's injection gains for one dt: dt l2 L^(1/3), dt l1 L^(2/3), dt l0 L per joint (and 0)."""
    l3 = L ** (1.0 / 3.0)
    l2, l1, l0 = RED_LAMBDA
    return ca.vertcat(dt * l2 * l3, dt * l1 * (l3 * l3), dt * l0 * L, ca.SX.zeros(n))


def _eso(n: int, x: ca.SX, y: ca.SX, f0: ca.SX, dt: ca.SX, kg: ca.SX, lead: ca.SX) -> tuple[ca.SX, ca.SX]:
    q, v, s, s1 = _split(x, n, 4)
    k0, k1, k2, k3 = _split(kg, n, 4)
    a_ = f0 + s
    # prediction over the sample (exact for a held a and sigma_1)
    qm = q + dt * v + dt * dt / 2 * a_ + dt**3 / 6 * s1
    vm = v + dt * a_ + dt * dt / 2 * s1
    sm = s + dt * s1
    s1m = s1
    r = y - qm
    qn = qm + k0 * r
    vn = vm + k1 * r
    sn = sm + k2 * r
    s1n = s1m + k3 * r
    return ca.vertcat(qn, vn, sn, s1n), ca.vertcat(qn, vn, f0 + (sn + (lead * dt) * s1n))


def _red(n: int, x: ca.SX, y: ca.SX, f0: ca.SX, dt: ca.SX, kg: ca.SX, lead: ca.SX) -> tuple[ca.SX, ca.SX]:
    q, v, s, _ = _split(x, n, 4)
    k0, k1, k2, _ = _split(kg, n, 4)
    a_ = f0 + s
    qm = q + dt * v + dt * dt / 2 * a_
    vm = v + dt * a_
    e = qm - y
    sg = ca.sign(e)
    c = ca.fabs(e) ** (1.0 / 3.0)  # |e|^(1/3); |e|^(2/3) = c c
    qn = qm - k0 * (c * c) * sg
    vn = vm - k1 * c * sg
    sn = s - k2 * sg
    return ca.vertcat(qn, vn, sn, ca.SX.zeros(n)), ca.vertcat(qn, vn, f0 + sn)


def estimator_kernels(
    model: DynamicsModel, prefix: str, estimators: Sequence[str] = ESTIMATORS, folded: Sequence[str] = ()
) -> list[FunctionSpec]:
    """The estimator kernels ``{prefix}k_estimate_{name}`` (kind ``est``, ``reading`` = the name)
    of ``estimators``, in :data:`ESTIMATORS` order."""
    unknown = sorted(set(estimators) - set(ESTIMATORS))
    if unknown:
        raise ValueError(f"unknown estimator {unknown[0]!r}")
    if not estimators:  # no estimator API, so no kernel (an unused one is a compiler warning)
        return []
    n = model.n
    np_ = kept_count(n, folded)
    sym = ca.SX.sym
    x, y, tau, dt, pk = sym("x", 4 * n), sym("y", n), sym("tau", n), sym("dt"), sym("pk", np_ + n + 2)
    kg = sym("kg", 4 * n)
    p, g, um, lead = pk[0:np_], pk[np_ : np_ + n], pk[np_ + n], pk[np_ + n + 1]
    q, v = x[0:n], x[n : 2 * n]
    qdd, dmin = forward_dynamics(model, q, v, tau, expand_params(p, n, folded))
    f0 = ca.if_else(um != 0, qdd, ca.SX.zeros(n))
    specs: list[FunctionSpec] = []
    # use_model = 2: the constant input gain B0 = H0(q*)^-1 (d qdd / d tau of the model at q*, at
    # rest; exact: the forward dynamics is affine in tau), computed once by the setup kernel;
    # the prediction's nominal term is then f0 = B0 tau, with no trigonometry per sample
    # (ADRC's b0; sigma absorbs gravity, Coriolis and the change of H along the motion).  Also
    # the kinematic estimate's kernel (use_model = 0: B0 = 0).
    qs = sym("qs", n)
    fd_s, dmin_s = forward_dynamics(model, qs, ca.SX.zeros(n), tau, expand_params(p, n, folded))
    b0_of = ca.jacobian(fd_s, tau)
    b0 = sym("b0", n * n)
    specs.append(
        FunctionSpec(
            ca.Function(
                f"{prefix}k_estimator_b0",
                [pk, qs],
                _cse([ca.reshape(b0_of, n * n, 1), dmin_s]),
                ["pk", "qs"],
                ["b0", "dmin"],
            ),
            "estq",
            None,
            None,
            "the estimator's constant input gain B0 = H0(qs)^-1 (column-major) for use_model = 2 (setup)",
        )
    )
    f0_b = ca.mtimes(ca.reshape(b0, n, n), tau)
    for name in ESTIMATORS:
        if name not in estimators:
            continue
        gname, unit = ESTIMATOR_GAIN[name]
        gains = ca.Function(
            f"{prefix}k_estimator_gains_{name}",
            [dt, pk],
            _cse([(_eso_gains if name == "eso" else _red_gains)(n, dt, g)]),
            ["dt", "pk"],
            ["kg"],
        )
        specs.append(
            FunctionSpec(
                gains, "estg", None, name, f"the gains of estimator '{name}' for one sample time (cached per dt)"
            )
        )
        x_next, out = (_eso if name == "eso" else _red)(n, x, y, f0, dt, kg, lead)
        fn = ca.Function(
            f"{prefix}k_estimate_{name}",
            [x, y, tau, dt, pk, kg],
            _cse([x_next, out, dmin]),
            ["x", "y", "tau", "dt", "pk", "kg"],
            ["x_next", "out", "dmin"],
        )
        specs.append(
            FunctionSpec(fn, "est", None, name, f"state estimator '{name}' ({gname} [{unit}] per joint): one sample")
        )
        xb_next, outb = (_eso if name == "eso" else _red)(n, x, y, f0_b, dt, kg, lead)
        fnb = ca.Function(
            f"{prefix}k_estimate_{name}_b0",
            [x, y, tau, dt, pk, kg, b0],
            _cse([xb_next, outb]),
            ["x", "y", "tau", "dt", "pk", "kg", "b0"],
            ["x_next", "out"],
        )
        specs.append(
            FunctionSpec(
                fnb, "estb", None, name, f"state estimator '{name}' with the constant input gain b0 (use_model 0, 2)"
            )
        )
    return specs


_METHOD_ENUM = ESTIMATOR_ENUM


def estimator_context(
    config: GenerateConfig, specs: Sequence[FunctionSpec], fmt: Callable[[float], str]
) -> dict[str, Any] | None:
    """The templates' data of the estimator API (None when no estimator is compiled in):
    the methods compiled in (name, C enum, kernel) and the defaults of
    ``smcN_estimator_params`` from the robot's ``[sensors]`` table (16-bit encoders and the
    default estimator without one) and its ``[limits]`` velocity (the jump check's speed
    limit; 0, no check, without one).  ``fmt`` formats a C literal."""
    from ..model.sensors import DEFAULT_GAIN, SensorSpec

    if not config.estimators:
        return None
    n = config.n
    by = {s.reading: s.name for s in specs if s.kind == "est"}
    byg = {s.reading: s.name for s in specs if s.kind == "estg"}
    byb = {s.reading: s.name for s in specs if s.kind == "estb"}
    methods: list[dict[str, Any]] = [
        {"name": m, "enum": _METHOD_ENUM[m], "kernel": by[m], "gains": byg[m], "kernel_b0": byb[m], "index": i + 1}
        for i, m in enumerate(x for x in ESTIMATORS if x in config.estimators)
    ]
    sens = config.robot.sensors if config.robot.sensors is not None else SensorSpec.default(n)
    default = sens.estimator
    if default not in config.estimators:
        if config.robot.sensors is not None:
            raise ValueError(
                f"the robot's [sensors] estimator {default!r} is not among the estimators compiled in "
                f"({', '.join(config.estimators)})"
            )
        default = methods[0]["name"]
    gains = {m: (sens.gain if m == sens.estimator else (DEFAULT_GAIN[m],) * n) for m in ESTIMATORS}
    vel = (config.robot.limits or {}).get("velocity")
    qd_max = [v if v < float("inf") else 0.0 for v in vel] if vel else [0.0] * n

    def join(xs: Iterable[float]) -> str:
        return ", ".join(fmt(x) for x in xs)

    return {
        "methods": methods,
        "b0_kernel": next(s.name for s in specs if s.kind == "estq"),
        "model_q": join(sens.model_angles(n)),
        "default": _METHOD_ENUM[default],
        "default_name": default,
        "has_sensors": config.robot.sensors is not None,
        "use_model": sens.use_model_code,
        "lead": fmt(sens.lead),
        "omega": join(gains["eso"]),
        "lipschitz": join(gains["red"]),
        "resolution": join(sens.resolution),
        "qd_max": join(qd_max),
        "counts_per_rev": ", ".join(repr(float(c)) for c in sens.counts_per_rev),
    }
