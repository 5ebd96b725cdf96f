r"""The joint-torque regressor as a CasADi Function, for the C API's ``smcN_regressor``.

``tau = Y(q, qd, qdd) theta`` with theta the physical parameters of
:mod:`derive.model.regressor` (per joint, joint-major, :data:`~derive.model.regressor.PHYS_PER_JOINT`:
``m, h = m lc, hy = m lcy, Ibar = I + m (lc^2 + lcy^2), fv, fc, ia``) and the chain's geometry
and gravity (``l, offset, sense, g, gx``, picked by name from the flat parameter vector ``p`` of
:data:`~derive.model.params.PARAM_LAYOUT`; its mass rows are not read) as inputs.

Built from the structure of the O(n) inverse dynamics of :mod:`derive.model.dynamics`, not by
differentiating a dense expression.  With the absolute angles, rates and accelerations
``phi_a, w_a, alpha_a``, ``c_a, s_a`` the cosine and sine of ``phi_a``,
``u_a = c_a alpha_a - s_a w_a^2``, ``y_a = s_a alpha_a + c_a w_a^2``,
``X_a = g + sum_{b<a} l_b u_b``, ``Y_a = gx + sum_{b<a} l_b y_b``, the derivatives of
``tau_i = sense_i sum_{a>=i} Q_a`` with respect to the composite parameters are, for ``b >= i``
(zero for ``b < i``)::

    dtau_i/dbeta_b  = sense_i (c_b X_b + s_b Y_b + LC_ib u_b + LS_ib y_b)
    dtau_i/dgamma_b = sense_i (c_b Y_b - s_b X_b - LC_ib y_b + LS_ib u_b)
    dtau_i/dJ_b     = sense_i alpha_b

with ``LC_ib = sum_{a=i}^{b-1} l_a c_a``, ``LS_ib = sum_{a=i}^{b-1} l_a s_a`` (running sums along
the row).  Through ``beta_b = h_b + l_b sum_{k>b} m_k``, ``gamma_b = hy_b``,
``J_b = Ibar_b + l_b^2 sum_{k>b} m_k`` the mass column is the running sum
``dtau_i/dm_k = sum_{b<k} l_b dtau_i/dbeta_b + l_b^2 dtau_i/dJ_b``.  The joint columns are
``qd_i`` (fv), ``sign(qd_i)`` (fc: the sign, 0 at qd = 0, which is the plant's friction model;
an estimator that wants a smooth sign replaces that column itself) and ``qdd_i`` (ia) on the
diagonal.  Every entry costs O(1) after O(n) shared terms: O(n^2) operations for the
``n x 7 n`` outputs.

The output ``Y`` is one vector of ``n * 7 n`` entries in row-major order: ``Y[i * NTHETA + j]``
is ``dtau_i / dtheta_j``.
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

from ..model.dynamics import DynamicsModel
from ..model.params import PARAM_LAYOUT
from ..model.regressor import PHYS_PER_JOINT
from .controller import FunctionSpec
from .plant import expand_params, kept_count

__all__ = ["regressor_entries", "regressor_kernel", "regressor_theta", "ntheta", "GEOMETRY"]

#: The rows of PARAM_LAYOUT the regressor reads (the others are its parameters theta).
GEOMETRY = ("l", "offset", "sense", "g", "gx")


def ntheta(n: int) -> int:
    """Number of physical parameters of an n-link chain (columns of Y)."""
    return len(PHYS_PER_JOINT) * n


def _fields(p: ca.SX, n: int) -> dict[str, Any]:
    """The rows of :data:`PARAM_LAYOUT` in the flat vector ``p``, by name (lists for per-joint rows)."""
    out: dict[str, Any] = {}
    k = 0
    for name, per_joint, *_ in PARAM_LAYOUT:
        if per_joint:
            out[name] = [p[k + j] for j in range(n)]
            k += n
        else:
            out[name] = p[k]
            k += 1
    return out


def regressor_entries(
    q: ca.SX, qd: ca.SX, qdd: ca.SX, geom: dict[str, Any], n: int, qd_r: ca.SX | None = None
) -> list[list[ca.SX]]:
    """Y as a list of rows (each ``7 n`` expressions), for CasADi SX inputs.

    Parameters
    ----------
    q, qd, qdd : casadi.SX
        Joint angles, rates and accelerations (n each).
    geom : dict
        ``l, offset, sense`` (lists of n) and ``g, gx`` (scalars), as CasADi expressions.
    n : int
        Number of joints.
    qd_r : casadi.SX, optional
        A second velocity: the velocity products w_a^2 become w_a w_r,a (the symmetric bilinear
        form of the Coriolis terms, Christoffel's C(q, qd) qd_r), for the adaptive law's
        two-velocity regressor (:mod:`~derive.codegen.laws_adaptive`); the joint columns keep qd.
    """
    l, off, sen, g, gx = (geom[k] for k in GEOMETRY)
    c, s, u, y, al = [], [], [], [], []
    phi, w, a, wr = 0, 0, 0, 0
    for k in range(n):
        phi = phi + sen[k] * q[k] + off[k]
        w = w + sen[k] * qd[k]
        a = a + sen[k] * qdd[k]
        if qd_r is not None:
            wr = wr + sen[k] * qd_r[k]
        ck, sk, w2 = ca.cos(phi), ca.sin(phi), (w * w if qd_r is None else w * wr)
        c.append(ck)
        s.append(sk)
        al.append(a)
        u.append(ck * a - sk * w2)
        y.append(sk * a + ck * w2)
    X, Y = [g], [gx]
    for k in range(1, n):
        X.append(X[-1] + l[k - 1] * u[k - 1])
        Y.append(Y[-1] + l[k - 1] * y[k - 1])
    own_b = [c[b] * X[b] + s[b] * Y[b] for b in range(n)]  # the b = i terms, shared by every row
    own_g = [c[b] * Y[b] - s[b] * X[b] for b in range(n)]
    npj = len(PHYS_PER_JOINT)
    im, ih, ihy, ib, ifv, ifc, iia = (PHYS_PER_JOINT.index(k) for k in ("m", "h", "hy", "Ibar", "fv", "fc", "ia"))
    rows = []
    for i in range(n):
        row = [ca.SX(0)] * (npj * n)
        lc_, ls_, mass = 0, 0, 0
        for b in range(i, n):
            yb = sen[i] * (own_b[b] + lc_ * u[b] + ls_ * y[b])
            yg = sen[i] * (own_g[b] - lc_ * y[b] + ls_ * u[b])
            yj = sen[i] * al[b]
            row[npj * b + ih], row[npj * b + ihy], row[npj * b + ib] = yb, yg, yj
            row[npj * b + im] = mass  # sum over a < b of l_a dtau/dbeta_a + l_a^2 dtau/dJ_a
            mass = mass + l[b] * yb + l[b] * l[b] * yj
            lc_ = lc_ + l[b] * c[b]
            ls_ = ls_ + l[b] * s[b]
        row[npj * i + ifv] = qd[i]
        row[npj * i + ifc] = ca.sign(qd[i])
        row[npj * i + iia] = qdd[i]
        rows.append(row)
    return rows


def regressor_kernel(model: DynamicsModel, prefix: str, folded: Sequence[str] = ()) -> FunctionSpec:
    """``{prefix}k_regressor(q, qd, qdd, p) -> Y``: the regressor (module docstring), ``Y`` row-major
    ``n x 7 n``; ``p`` is the chain's flat parameter vector (only its geometry and gravity rows are
    read) without the rows ``folded`` into constants (:func:`~derive.codegen.plant.expand_params`)."""
    n = model.n
    sym = ca.SX.sym
    q, qd, qdd, p = sym("q", n), sym("qd", n), sym("qdd", n), sym("p", kept_count(n, folded))
    fields = _fields(expand_params(p, n, folded), n)
    rows = regressor_entries(q, qd, qdd, {k: fields[k] for k in GEOMETRY}, n)
    Y = ca.vertcat(*[e for row in rows for e in row])
    f = ca.Function(f"{prefix}k_regressor", [q, qd, qdd, p], [ca.cse(Y)], ["q", "qd", "qdd", "p"], ["y"])
    return FunctionSpec(
        f,
        "reg",
        None,
        None,
        f"joint-torque regressor Y (row-major {n} x {ntheta(n)}): tau = Y theta, theta per joint "
        f"[{', '.join(PHYS_PER_JOINT)}]",
    )


def regressor_theta(n: int) -> dict[str, Any]:
    """Plain data for the templates: ``count`` (7 n), the per-joint names and their meanings."""
    meaning = {
        "m": "link mass [kg]",
        "h": "m lc [kg m]",
        "hy": "m lcy [kg m]",
        "Ibar": "I + m (lc^2 + lcy^2), inertia about the joint [kg m^2]",
        "fv": "viscous friction [N m s/rad]",
        "fc": "Coulomb friction [N m]",
        "ia": "armature gr^2 I_rotor [kg m^2]",
    }
    return {
        "count": ntheta(n),
        "per_joint": len(PHYS_PER_JOINT),
        "names": [{"name": k, "index": i, "meaning": meaning[k]} for i, k in enumerate(PHYS_PER_JOINT)],
    }
