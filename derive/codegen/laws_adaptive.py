r"""Adaptive sliding mode on the regressor (Slotine–Li) as CasADi kernels, for the C API's
``smcN_regressor2`` and ``smcN_adaptive_*`` (docs/laws.md; the numpy reference is
:mod:`derive.sim.adaptive`).

theta are the *rigid base parameters* of :mod:`derive.model.regressor` (``J_1 + ia_1, J_2 ..
J_n``, then ``beta_1`` (with gravity) / ``beta_2 .. beta_n``, then the gamma when the centres of
mass may lie off the links), chosen at generation from the robot's nominal chain (gravity and
lateral offsets on or off).  Their columns are those of the composite regressor, which
:func:`~derive.codegen.regressor.regressor_entries` already forms (the ``Ibar``, ``h`` and ``hy``
columns of the physical regressor are dtau/dJ, dtau/dbeta and dtau/dgamma).

The two-velocity regressor :math:`Y(q,\dot q,\dot q_r,\ddot q_r)` of
:math:`H\ddot q_r + C(q,\dot q)\dot q_r + G` (C the Christoffel form) is the polarisation of the
one-velocity one, ``R(q, 0, qddr) + (R(q, qd + qdr, 0) - R(q, qd - qdr, 0)) / 4``, formed in one
pass: the velocities enter the rigid part only through the products w_a^2 of the absolute
rates, which become w_a w_r,a (:func:`regressor2_rows`).

The sampled adaptive step (``k_adapt``), with ``s = e' + c e``, ``qr' = q_d' - c e``,
``qr'' = q_d'' - c e'``::

    tau          = Y theta[k] + F0(q') - K s - ks sat(s / phi)      (then clipped to tau_max)
    theta[k+1]   = clip(theta[k] - dt Gamma Y^T s, lo, hi)             (projected forward Euler)

``F0`` is the nominal chain's friction compensation ``fv0 q' + fc0 tanh(q' / w)`` (fixed).
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

from ..model.chain import PlanarChain
from ..model.dynamics import DynamicsModel
from ..model.joint_terms import FRICTION_WIDTH
from ..model.regressor import PHYS_PER_JOINT
from ..model.spec import RobotSpec
from .controller import FunctionSpec
from .plant import expand_params, kept_count
from .regressor import GEOMETRY, _fields, regressor_entries

__all__ = [
    "adaptive_defaults",
    "adaptive_kernel",
    "base_count",
    "base_flags",
    "base_theta_names",
    "regressor2_kernel",
    "regressor2_rows",
    "rigid_base_values",
    "rigid_rows",
]

_NP = len(PHYS_PER_JOINT)
_IH, _IHY, _IB = (PHYS_PER_JOINT.index(k) for k in ("h", "hy", "Ibar"))


def base_flags(chain: PlanarChain) -> tuple[bool, bool]:
    """(gravity, lateral) of a chain: which base columns exist."""
    gravity = float(chain.g) != 0.0 or float(chain.gx) != 0.0
    lateral = any(float(v) != 0.0 for v in chain.lcy)
    return gravity, lateral


def base_theta_names(n: int, gravity: bool, lateral: bool) -> list[str]:
    """Names of the adapted parameters, in order."""
    s0 = 1 if gravity else 2
    out = ["J1+ia1"] + [f"J{a}" for a in range(2, n + 1)] + [f"beta{a}" for a in range(s0, n + 1)]
    return out + ([f"gamma{a}" for a in range(s0, n + 1)] if lateral else [])


def base_count(n: int, gravity: bool, lateral: bool) -> int:
    """Number of adapted parameters."""
    return len(base_theta_names(n, gravity, lateral))


def rigid_base_values(chain: PlanarChain, flags: tuple[bool, bool] | None = None) -> list[float]:
    """The rigid base parameters of ``chain`` (its J, beta and gamma, in order), in the set of
    ``flags`` = (gravity, lateral) (default: the chain's own, :func:`base_flags`)."""
    from ..model.regressor import base_map, phys_vector

    gravity, lateral = flags or base_flags(chain)
    K = base_map(chain.l, gravity, lateral)
    return [float(v) for v in (K @ phys_vector(chain))[: base_count(chain.n, gravity, lateral)]]


def adaptive_defaults(robot: RobotSpec, flags: tuple[bool, bool] | None = None) -> dict[str, list[float]]:
    """The adaptive law's defaults of a robot (``smcN_ADAPTIVE_PARAMS_DEFAULT``): c = the robot's
    c (alpha when none), K = adaptive_k or 10, ks = 0, phi = 0.05, no torque limit, gamma =
    adaptive_gamma or 5, the box theta_lo/theta_hi or, around the nominal estimate theta0,
    [0.1 theta0, 4.6 theta0] for a positive entry and +/- (1.9 |theta0| + 1e-3) otherwise.
    ``flags`` (gravity, lateral) chooses another base set than the nominal chain's."""
    ctl, nom = robot.controller, robot.nominal
    n = nom.n
    flags = flags or base_flags(nom)
    th0 = rigid_base_values(nom, flags)
    nb = len(th0)
    if ctl.theta_lo is not None and ctl.theta_hi is not None:  # (ControllerSpec: both or neither)
        lo, hi = list(ctl.theta_lo), list(ctl.theta_hi)
    else:  # a nominal J of 0 (a point mass at the joint) gets a tiny positive floor, and theta0 that
        lo = [0.1 * t if t > 0 else (1e-9 if j < n else -1.9 * abs(t) - 1e-3) for j, t in enumerate(th0)]
        hi = [4.6 * t if t > 0 else 1.9 * abs(t) + 1e-3 for t in th0]
        th0 = [min(max(t, a), b) for t, a, b in zip(th0, lo, hi)]
    gamma = list(ctl.adaptive_gamma) if ctl.adaptive_gamma is not None else [5.0] * nb
    for name, v in (("adaptive_gamma", gamma), ("theta_lo", lo), ("theta_hi", hi)):
        if len(v) != nb:
            raise ValueError(
                f"'{name}' needs {nb} entries (the rigid base parameters "
                f"{', '.join(base_theta_names(n, *flags))}), got {len(v)}"
            )
    if any(not (a <= t <= b) for a, t, b in zip(lo, th0, hi)) or any(a <= 0 for a in lo[:n]):
        raise ValueError("the nominal estimate must lie inside [theta_lo, theta_hi] and theta_lo > 0 on the J")
    return {
        "c": list(ctl.c_eff),
        "k": list(ctl.adaptive_k) if ctl.adaptive_k is not None else [10.0] * n,
        "ks": [0.0] * n,
        "phi": [0.05] * n,
        "tau_max": [0.0] * n,
        "gamma": gamma,
        "lo": lo,
        "hi": hi,
        "theta0": th0,
    }


def rigid_rows(
    q: ca.SX,
    qd: ca.SX,
    qdd: ca.SX,
    geom: dict[str, Any],
    n: int,
    gravity: bool,
    lateral: bool,
    qd_r: ca.SX | None = None,
) -> list[list[ca.SX]]:
    """The rigid base regressor's rows at (q, qd, qdd) (velocity products qd x qd_r with qd_r)."""
    s0 = 0 if gravity else 1
    out: list[list[ca.SX]] = []
    for row in regressor_entries(q, qd, qdd, geom, n, qd_r=qd_r):
        cols = [row[_NP * b + _IB] for b in range(n)] + [row[_NP * b + _IH] for b in range(s0, n)]
        if lateral:
            cols += [row[_NP * b + _IHY] for b in range(s0, n)]
        out.append(cols)
    return out


def regressor2_rows(
    q: ca.SX, qd: ca.SX, qdr: ca.SX, qddr: ca.SX, geom: dict[str, Any], n: int, gravity: bool, lateral: bool
) -> ca.SX:
    """Y(q, qd, qdr, qddr) as an n x n_theta SX matrix: the rigid columns of
    :func:`rigid_rows` (the velocity products w_a^2 replaced by w_a w_r,a, the polarisation
    (w + w_r)^2 / 4 - (w - w_r)^2 / 4 done by hand), formed in each link's own frame.

    :func:`~derive.codegen.regressor.regressor_entries` works with the absolute link angles
    phi_b (cos and sin of each); every rigid term is a dot or cross product of two links'
    directions, so it depends on the differences phi_b - phi_a only.  Here the vectors are
    carried from link to link by the relative rotation of each joint (``R(theta_k)^T``,
    theta_k = sense_k q_k + offset_k): with P_b the gravity-and-acceleration term at joint b and
    L_ib = sum_{a=i}^{b-1} l_a e_a, both in link b's frame, and v_b = (alpha_b, w_b w_r,b),::

        dtau_i/dbeta_b  = sense_i (P_b.x + L_ib . v_b),   dtau_i/dgamma_b = sense_i (P_b.y + L_ib x' v_b)
        P_{b+1} = R(theta_{b+1})^T (P_b + l_b v_b),   L_i,b+1 = R(theta_{b+1})^T (L_ib + l_b (1, 0))

    (``x'``: L.y alpha - L.x w w_r), P_0 = R(theta_1)^T (g, gx).  Without gravity in the base set
    (``gravity`` False: no beta_1, so the set itself assumes g = gx = 0) P_0 = 0 and the first
    joint's angle drops out, as in a hand-written two-link law."""
    l, off, sen, g, gx = (geom[k] for k in GEOMETRY)
    s0 = 0 if gravity else 1
    cr: list[ca.SX] = []
    sr: list[ca.SX] = []
    al: list[ca.SX] = []
    w2: list[ca.SX] = []
    w: Any = 0
    a: Any = 0
    wr: Any = 0
    for k in range(n):
        th = sen[k] * q[k] + off[k]
        cr.append(ca.cos(th))
        sr.append(ca.sin(th))
        w = w + sen[k] * qd[k]
        wr = wr + sen[k] * qdr[k]
        a = a + sen[k] * qddr[k]
        al.append(a)
        w2.append(w * wr)

    def rot_t(k: int, x: Any, y: Any) -> tuple[Any, Any]:  # R(theta_k)^T (x, y)
        return cr[k] * x + sr[k] * y, cr[k] * y - sr[k] * x

    P: list[tuple[Any, Any]] = []
    px, py = rot_t(0, g, gx) if gravity else (ca.SX(0), ca.SX(0))
    for b in range(n):
        P.append((px, py))
        if b + 1 < n:
            px, py = rot_t(b + 1, px + l[b] * al[b], py + l[b] * w2[b])
    rows: list[list[ca.SX]] = []
    for i in range(n):
        yj, yb, yg = [ca.SX(0)] * n, [ca.SX(0)] * n, [ca.SX(0)] * n
        Lx, Ly = ca.SX(0), ca.SX(0)
        for b in range(i, n):
            yj[b] = sen[i] * al[b]
            yb[b] = sen[i] * (P[b][0] + Lx * al[b] + Ly * w2[b])
            yg[b] = sen[i] * (P[b][1] + Ly * al[b] - Lx * w2[b])
            if b + 1 < n:
                Lx, Ly = rot_t(b + 1, Lx + l[b], Ly)
        rows.append(yj + yb[s0:] + (yg[s0:] if lateral else []))
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def regressor2_kernel(
    model: DynamicsModel, prefix: str, gravity: bool, lateral: bool, folded: Sequence[str] = ()
) -> FunctionSpec:
    """``{prefix}k_regressor2(q, qd, qdr, qddr, p) -> y``, y row-major n x n_theta."""
    n = model.n
    sym = ca.SX.sym
    q, qd, qdr, qddr, p = sym("q", n), sym("qd", n), sym("qdr", n), sym("qddr", n), sym("p", kept_count(n, folded))
    fields = _fields(expand_params(p, n, folded), n)
    Y = regressor2_rows(q, qd, qdr, qddr, {k: fields[k] for k in GEOMETRY}, n, gravity, lateral)
    f = ca.Function(
        f"{prefix}k_regressor2", [q, qd, qdr, qddr, p], [ca.cse(ca.vec(Y.T))], ["q", "qd", "qdr", "qddr", "p"], ["y"]
    )
    return FunctionSpec(
        f,
        "reg2",
        None,
        None,
        f"two-velocity regressor (row-major {n} x {base_count(n, gravity, lateral)}): "
        "H(q) qddr + C(q, qd) qdr + G(q) = Y theta, theta the rigid base parameters",
    )


def _clip(x: Any, lo: Any, hi: Any) -> ca.SX:
    """x clipped to [lo, hi]."""
    return ca.fmin(ca.fmax(x, lo), hi)


def adaptive_kernel(
    model: DynamicsModel, prefix: str, gravity: bool, lateral: bool, folded: Sequence[str] = ()
) -> FunctionSpec:
    """``{prefix}k_adapt(in, theta, dt, p, c, k, ks, phi, gamma, lo, hi, tau_max) -> (theta_next, s, tau)``."""
    n = model.n
    nt = base_count(n, gravity, lateral)
    sym = ca.SX.sym
    x_in, theta, dt = sym("in", 6 * n), sym("theta", nt), sym("dt")
    p = sym("p", kept_count(n, folded))
    c, k, ks, phi, tmax = sym("c", n), sym("k", n), sym("ks", n), sym("phi", n), sym("tau_max", n)
    gam, lo, hi = sym("gamma", nt), sym("lo", nt), sym("hi", nt)
    q, qd, qr, qrd, qrdd = x_in[0:n], x_in[n : 2 * n], x_in[3 * n : 4 * n], x_in[4 * n : 5 * n], x_in[5 * n : 6 * n]
    fields = _fields(expand_params(p, n, folded), n)
    e, ed = q - qr, qd - qrd
    s = ed + c * e
    Y = regressor2_rows(q, qd, qrd - c * e, qrdd - c * ed, {kk: fields[kk] for kk in GEOMETRY}, n, gravity, lateral)
    fv, fc = ca.vertcat(*fields["fv"]), ca.vertcat(*fields["fc"])
    f0 = fv * qd + fc * ca.tanh(qd / FRICTION_WIDTH)
    tau_u = ca.mtimes(Y, theta) + f0 - k * s - ks * _clip(s / phi, -1, 1)
    tau = _clip(tau_u, -tmax, tmax)
    th_next = _clip(theta - dt * gam * ca.mtimes(Y.T, s), lo, hi)
    outs = ca.cse(ca.vertcat(th_next, s, tau))
    f = ca.Function(
        f"{prefix}k_adapt",
        [x_in, theta, dt, p, c, k, ks, phi, gam, lo, hi, tmax],
        [outs[0:nt], outs[nt : nt + n], outs[nt + n : nt + 2 * n]],
        ["in", "theta", "dt", "p", "c", "k", "ks", "phi", "gamma", "lo", "hi", "tau_max"],
        ["theta_next", "s", "tau"],
    )
    return FunctionSpec(
        f,
        "adapt",
        None,
        None,
        "adaptive step (Slotine-Li): tau = Y theta + F0 - K s - ks sat(s / phi), clipped; "
        "theta_next = clip(theta - dt Gamma Y^T s, lo, hi)",
    )
