r"""The plant in CasADi: inverse and forward dynamics of the planar chain.

Built from the symbolic model's :math:`O(n)` programs:

* ``inverse_dynamics``: :math:`\tau = H(q)v + M(q,\dot q)\dot q + G(q)` in :math:`O(n)`;
* ``mass_matrix``: :math:`H(q)` as the Jacobian of the :math:`O(n)` product :math:`H(q)x`
  with respect to x (exact, and it shares every trigonometric term);
* ``forward_dynamics``: :math:`\ddot q = H^{-1}(\tau - M\dot q - G)` in :math:`O(n)` by the
  articulated-body recursion in planar spatial algebra (:func:`articulated_body`), never a
  dense solve: 3-vectors and 3 x 3 inertias per link, n sines and n cosines.  It reads the
  chain through :func:`planar_links` (joint-to-joint vector and centre of mass in the link
  frame, mass, inertia, joint sense and offset, gravity vector), the one mapping from the flat
  parameter vector.  The smallest articulated inertia :math:`D_i` (the pivots of the
  :math:`LDL^T` factorisation of H taken from the tip) is returned too: it is positive
  exactly when H is positive definite, which the C API checks.
* ``ldl_solve``: a dense :math:`LDL^T` solve (for the design tool's :math:`H^{-1}`).

Joint terms (the ``fv``, ``fc``, ``armature`` rows of ``PARAM_LAYOUT``): H above is the rigid
chain's plus ``diag(armature)`` (in :math:`Hx`, in the inverse dynamics and in each joint's
articulated inertia :math:`D_i` of the forward dynamics), and the torque the joints must
overcome gains the friction :math:`f_v\dot q + f_c\,\sigma(\dot q)`
(:func:`joint_friction`): :math:`\sigma = \mathrm{sgn}` for the plant (forward dynamics,
``smcN_inverse_dynamics``), :math:`\tanh(\dot q / w)` with
:data:`~derive.model.joint_terms.FRICTION_WIDTH` for a controller's compensation.
"""

from __future__ import annotations

from typing import Any, Sequence

import casadi as ca

from ..model.chain import PlanarChain
from ..model.dynamics import DynamicsModel
from ..model.params import PARAM_LAYOUT, param_count
from .translate import program_to_casadi

__all__ = [
    "inverse_dynamics",
    "mass_matrix",
    "ldl_solve",
    "forward_dynamics",
    "articulated_body",
    "planar_links",
    "PlanarLink",
    "vec",
    "foldable_rows",
    "kept_count",
    "expand_params",
    "layout_slices",
    "joint_friction",
]


def vec(xs: Sequence[Any]) -> ca.SX:
    """Column SX from a list of scalars."""
    return ca.vertcat(*xs)


def _split(x: ca.SX, n: int) -> list[ca.SX]:
    return [x[k] for k in range(n)]


# ---------------------------------------------------------------------------------------
# Folding defaulted terms: the rows of PARAM_LAYOUT with a default that a robot holds everywhere
# ---------------------------------------------------------------------------------------
def foldable_rows(*chains: PlanarChain) -> tuple[str, ...]:
    """The rows of :data:`~derive.model.params.PARAM_LAYOUT` with a default (not None) whose
    values in every one of ``chains`` all equal that default, in layout order.

    Such a row's entries can be constants of the generated kernels (:func:`expand_params`):
    the terms they multiply vanish and CasADi folds them away.  Nothing here names a row; any
    row with a default qualifies.

    Parameters
    ----------
    *chains : PlanarChain
        The chains the generated library is built for (nominal and actual).

    Returns
    -------
    tuple of str
    """
    out: list[str] = []
    for name, per_joint, *_rest, default in PARAM_LAYOUT:
        if default is None:
            continue
        vals: list[float] = []
        for c in chains:
            v = getattr(c, name)
            vals += [float(x) for x in v] if per_joint else [float(v)]
        if all(x == float(default) for x in vals):
            out.append(name)
    return tuple(out)


def kept_count(n: int, folded: Sequence[str] = ()) -> int:
    """Length of the kernels' parameter vector of an n-link chain when the rows ``folded`` are
    constants (:func:`expand_params`)."""
    return sum(n if per_joint else 1 for name, per_joint, *_ in PARAM_LAYOUT if name not in folded)


def expand_params(p: ca.SX, n: int, folded: Sequence[str] = ()) -> ca.SX:
    """The full parameter vector (layout of :data:`~derive.model.params.PARAM_LAYOUT`) from the
    kept entries ``p`` (the rows not in ``folded``, in layout order), each folded row's entries
    being its default as a constant.

    Parameters
    ----------
    p : casadi.SX
        ``kept_count(n, folded)`` entries.
    n : int
    folded : sequence of str
        Names of rows with a default (see :func:`foldable_rows`).

    Returns
    -------
    casadi.SX
        ``param_count(n)`` entries; ``p`` itself when nothing is folded.
    """
    if not folded:
        return p
    if p.numel() != kept_count(n, folded):
        raise ValueError(f"expand_params: {kept_count(n, folded)} kept entries expected, got {p.numel()}")
    parts: list[ca.SX] = []
    k = 0
    for name, per_joint, *_rest, default in PARAM_LAYOUT:
        width = n if per_joint else 1
        if name in folded:
            if default is None:
                raise ValueError(f"the row {name!r} has no default: it cannot be folded")
            parts += [ca.SX(float(default))] * width
        else:
            parts += [p[k + j] for j in range(width)]
            k += width
    return ca.vertcat(*parts)


def layout_slices(p: ca.SX, n: int) -> dict[str, list[ca.SX]]:
    """The rows of :data:`~derive.model.params.PARAM_LAYOUT` in the flat vector ``p``: name ->
    list of its entries (n for a per-joint row, 1 for a scalar)."""
    at: dict[str, list[ca.SX]] = {}
    k = 0
    for name, per_joint, *_ in PARAM_LAYOUT:
        width = n if per_joint else 1
        at[name] = [p[k + j] for j in range(width)]
        k += width
    return at


def joint_friction(qd: ca.SX, p: ca.SX, n: int, width: float = 0.0) -> ca.SX:
    """Joint friction ``fv qd + fc sigma(qd)`` of the chain ``p``.

    Parameters
    ----------
    qd : casadi.SX
        Joint rates (n).
    p : casadi.SX
        The chain's parameters (``PARAM_LAYOUT``).
    n : int
        Number of links.
    width : float
        0: sigma = sgn (the plant; sgn(0) = 0); > 0: the smooth sign tanh(qd / width) of a
        controller's compensation (:data:`~derive.model.joint_terms.FRICTION_WIDTH`).
    """
    at = layout_slices(p, n)
    sig = [ca.sign(qd[j]) if width <= 0.0 else ca.tanh(qd[j] / width) for j in range(n)]
    return vec([at["fv"][j] * qd[j] + at["fc"][j] * sig[j] for j in range(n)])


def inverse_dynamics(
    model: DynamicsModel,
    q: ca.SX,
    qd: ca.SX | None,
    v: ca.SX,
    p: ca.SX,
    with_gravity: bool = True,
    friction_width: float = 0.0,
    friction_qd: ca.SX | None = None,
) -> ca.SX:
    """tau = (H(q) + diag(armature)) v + M(q, qd) qd + G(q) + fv u + fc sigma(u), u = qd.

    ``qd=None`` drops the velocity terms (the friction with them); ``friction_width`` chooses
    sigma (:func:`joint_friction`: 0 the sign, > 0 the controller's smooth sign);
    ``friction_qd`` is the velocity u the friction is computed from, when not qd (a
    controller's compensation fed forward from the reference velocity).
    """
    n = model.n
    if qd is None:
        prog = model.tau_program(with_velocity=False, with_gravity=with_gravity)
        ins = {"q": _split(q, n), "v": _split(v, n), "p": _split(p, param_count(n))}
    else:
        prog = model.tau_program(with_velocity=True, with_gravity=with_gravity)
        ins = {"q": _split(q, n), "qd": _split(qd, n), "v": _split(v, n), "p": _split(p, param_count(n))}
    arm = layout_slices(p, n)["armature"]
    tau = vec(program_to_casadi(prog, ins)) + vec([arm[j] * v[j] for j in range(n)])
    if qd is not None:
        tau = tau + joint_friction(qd if friction_qd is None else friction_qd, p, n, friction_width)
    return tau


def inertia_times(model: DynamicsModel, q: ca.SX, x: ca.SX, p: ca.SX) -> ca.SX:
    """(H(q) + diag(armature)) x in O(n)."""
    n = model.n
    prog = model.hx_program()
    arm = layout_slices(p, n)["armature"]
    hx = program_to_casadi(prog, {"q": _split(q, n), "v": _split(x, n), "p": _split(p, param_count(n))})
    return vec([hx[j] + arm[j] * x[j] for j in range(n)])


def mass_matrix(model: DynamicsModel, q: ca.SX, p: ca.SX) -> ca.SX:
    """H(q) as the exact Jacobian of H(q) x with respect to x."""
    x = ca.SX.sym("x_unit", model.n)
    hx = inertia_times(model, q, x, p)
    H = ca.jacobian(hx, x)
    # H x is linear in x, so the Jacobian does not depend on x; make that explicit.
    return ca.densify(ca.substitute(H, x, ca.DM.zeros(model.n)))


def ldl_solve(H: ca.SX, b: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Solve H x = b for symmetric H by LDL^T; returns (x, smallest pivot of D)."""
    n = H.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    D: list[Any] = [None] * n
    for j in range(n):
        dj = H[j, j]
        for k in range(j):
            dj = dj - L[j][k] * L[j][k] * D[k]
        D[j] = dj
        for i in range(j + 1, n):
            lij = H[i, j]
            for k in range(j):
                lij = lij - L[i][k] * L[j][k] * D[k]
            L[i][j] = lij / dj
    y: list[Any] = [None] * n
    for i in range(n):
        yi = b[i]
        for k in range(i):
            yi = yi - L[i][k] * y[k]
        y[i] = yi
    x: list[Any] = [None] * n
    for i in range(n - 1, -1, -1):
        xi = y[i] / D[i]
        for k in range(i + 1, n):
            xi = xi - L[k][i] * x[k]
        x[i] = xi
    dmin = D[0]
    for j in range(1, n):
        dmin = ca.fmin(dmin, D[j])
    return vec(x), dmin


# ---------------------------------------------------------------------------------------
# Forward dynamics in O(n): the articulated-body recursion in planar spatial algebra
# ---------------------------------------------------------------------------------------
#
# Planar spatial vectors have three coordinates in the frame of their link: a motion
# (omega, vx, vy) (angular rate, velocity of the frame's origin) and a force (nz, fx, fy)
# (moment about the origin, force).  Frame i sits at joint i with its x-axis along link i;
# it is rotated by theta_i = sense_i q_i + offset_i from frame i-1 and placed at rho_i (in
# frame i-1): the joint-to-joint vector of link i-1 (the origin of the base for i = 1).


class PlanarLink:
    """One link in planar terms, each field a CasADi scalar (or a number).

    Attributes
    ----------
    r : tuple of 2
        Joint-to-joint vector (from this link's joint to the next one) in the link frame.
    com : tuple of 2
        Centre of mass in the link frame (along, across the link).
    m, I : scalar
        Mass and inertia about the centre of mass.
    sense : scalar
        +1 or -1: theta = sense q + offset.
    offset : scalar
        Constant joint angle offset.
    armature : scalar
        Reflected rotor inertia of the joint, added to its articulated inertia D (default 0).
    """

    __slots__ = ("r", "com", "m", "I", "sense", "offset", "armature")

    def __init__(
        self,
        r: tuple[Any, Any],
        com: tuple[Any, Any],
        m: Any,
        I: Any,
        sense: Any,
        offset: Any,
        armature: Any = 0.0,
    ) -> None:
        self.r, self.com, self.m, self.I, self.sense, self.offset = r, com, m, I, sense, offset
        self.armature = armature


def planar_links(p: ca.SX, n: int) -> tuple[list[PlanarLink], tuple[Any, Any]]:
    """The links and the gravity vector of the flat parameter vector ``p`` (the one mapping
    from :data:`~derive.model.params.PARAM_LAYOUT` to the planar quantities of
    :func:`forward_dynamics`).

    Parameters
    ----------
    p : casadi.SX
        The chain's parameters in the layout of ``PARAM_LAYOUT``.
    n : int
        Number of links.

    Returns
    -------
    links : list of PlanarLink
        The general planar link (derive.model.chain): r = (l, 0), com = (lc, lcy), sense,
        offset and armature from the layout.
    gravity : tuple of 2
        The gravity vector in the base frame, (gx, -g).
    """
    at = layout_slices(p, n)
    links = [
        PlanarLink(
            r=(at["l"][i], 0.0),
            com=(at["lc"][i], at["lcy"][i]),
            m=at["m"][i],
            I=at["I"][i],
            sense=at["sense"][i],
            offset=at["offset"][i],
            armature=at["armature"][i],
        )
        for i in range(n)
    ]
    return links, (at["gx"][0], -at["g"][0])


def articulated_body(
    q: Sequence[Any], qd: Sequence[Any], tau: Sequence[Any], links: Sequence[PlanarLink], gravity: tuple[Any, Any]
) -> tuple[list[Any], list[Any]]:
    r"""Featherstone's articulated-body algorithm for a planar chain of revolute joints.

    Three passes, each O(n): velocities and bias forces outwards; articulated inertias
    :math:`I^A_i` and bias forces :math:`p^A_i` inwards, with
    :math:`D_i = S_i^T I^A_i S_i`; accelerations outwards.  Gravity enters as the base's
    acceleration :math:`-g`.

    The :math:`D_i` are the pivots of the :math:`LDL^T` factorisation of H taken from the
    tip (i = n first): H is positive definite exactly when all of them are positive.  A link's
    armature (a rotor turning with the joint's rate, its gyroscopic terms neglected) adds to its
    :math:`D_i` only: H gains it on the diagonal.

    Parameters
    ----------
    q, qd, tau : sequence of casadi.SX
        Joint angles, rates and torques (n each).
    links : list of PlanarLink
    gravity : tuple of 2
        Gravity vector in the base frame.

    Returns
    -------
    qdd : list of casadi.SX
    D : list of casadi.SX
        The articulated inertias about the joint axes, tip first.
    """
    n = len(links)
    cs: list[Any] = []
    sn: list[Any] = []
    vel: list[tuple[Any, Any, Any]] = []
    cbias: list[tuple[Any, Any, Any]] = []
    rho: list[tuple[Any, Any]] = []
    v: tuple[Any, Any, Any] = (0.0, 0.0, 0.0)
    IA: list[list[list[Any]]] = []
    pA: list[list[Any]] = []
    for i in range(n):
        lk = links[i]
        th = lk.sense * q[i] + lk.offset
        c, s = ca.cos(th), ca.sin(th)
        rx, ry = (0.0, 0.0) if i == 0 else links[i - 1].r
        # v_i = X_i v_{i-1} + S_i qd_i; X_i: v' = E (v + omega perp(rho)), E = R(theta)^T
        ux, uy = v[1] - v[0] * ry, v[2] + v[0] * rx
        wq = lk.sense * qd[i]
        v = (v[0] + wq, c * ux + s * uy, -s * ux + c * uy)
        # velocity-product acceleration v_i x S_i qd_i
        cb = (0.0, wq * v[2], -wq * v[1])
        # rigid-body inertia at the joint: [[I + m|c|^2, -m cy, m cx], [-m cy, m, 0], [m cx, 0, m]]
        cx, cy, m = lk.com[0], lk.com[1], lk.m
        mcx, mcy = m * cx, m * cy
        i00 = lk.I + mcx * cx + mcy * cy
        # momentum h = I v and bias force p = v x* h (h's angular part does not enter p in the plane)
        h1 = -mcy * v[0] + m * v[1]
        h2 = mcx * v[0] + m * v[2]
        pA.append([v[1] * h2 - v[2] * h1, -v[0] * h2, v[0] * h1])
        IA.append([[i00, -mcy, mcx], [-mcy, m, 0.0], [mcx, 0.0, m]])
        cs.append(c)
        sn.append(s)
        vel.append(v)
        cbias.append(cb)
        rho.append((rx, ry))
    U: list[Any] = [None] * n
    D: list[Any] = [None] * n
    u: list[Any] = [None] * n
    for i in range(n - 1, -1, -1):
        sg = links[i].sense
        A, pa = IA[i], pA[i]
        Ui = [sg * A[0][0], sg * A[1][0], sg * A[2][0]]
        Di = sg * Ui[0] + links[i].armature
        ui = tau[i] - sg * pa[0]
        U[i], D[i], u[i] = Ui, Di, ui
        if i == 0:
            break
        # articulated inertia seen through the joint, Ia = A - U U^T / D: with D = A00 + armature
        # (sense^2 = 1) its first row is A[0] armature / D, exactly zero without armature
        inv = 1.0 / Di
        a11 = A[1][1] - Ui[1] * Ui[1] * inv
        a12 = A[1][2] - Ui[1] * Ui[2] * inv
        a22 = A[2][2] - Ui[2] * Ui[2] * inv
        ka = links[i].armature * inv
        a00, a01, a02 = A[0][0] * ka, A[0][1] * ka, A[0][2] * ka
        cb = cbias[i]
        ui_d = ui * inv
        f0 = pa[0] + a01 * cb[1] + a02 * cb[2] + Ui[0] * ui_d
        f1 = pa[1] + a11 * cb[1] + a12 * cb[2] + Ui[1] * ui_d
        f2 = pa[2] + a12 * cb[1] + a22 * cb[2] + Ui[2] * ui_d
        # to the parent frame: rotate by R(theta) (E^T) then shift by rho
        c, s = cs[i], sn[i]
        F1, F2 = c * f1 - s * f2, s * f1 + c * f2
        rx, ry = rho[i]
        P = pA[i - 1]
        pA[i - 1] = [P[0] + f0 + rx * F2 - ry * F1, P[1] + F1, P[2] + F2]
        # B = E^T Ia E (linear block R Ia_ll R^T, coupling b0 = R Ia_0l), then C = T^T B T with
        # T = [[1, 0], [perp(rho), 1]]
        t11, t12 = c * a11 - s * a12, c * a12 - s * a22  # rows of R Ia_ll
        t21, t22 = s * a11 + c * a12, s * a12 + c * a22
        b11 = t11 * c - t12 * s
        b12 = t11 * s + t12 * c
        b22 = t21 * s + t22 * c
        b01, b02 = c * a01 - s * a02, s * a01 + c * a02
        px, py = -ry, rx  # perp(rho)
        Bp1 = b11 * px + b12 * py
        Bp2 = b12 * px + b22 * py
        C01, C02 = b01 + Bp1, b02 + Bp2
        Q = IA[i - 1]
        IA[i - 1] = [
            [Q[0][0] + a00 + 2.0 * (px * b01 + py * b02) + px * Bp1 + py * Bp2, Q[0][1] + C01, Q[0][2] + C02],
            [Q[1][0] + C01, Q[1][1] + b11, Q[1][2] + b12],
            [Q[2][0] + C02, Q[2][1] + b12, Q[2][2] + b22],
        ]
    qdd: list[Any] = [None] * n
    a: tuple[Any, Any, Any] = (0.0, -gravity[0], -gravity[1])  # the base accelerates against gravity
    for i in range(n):
        c, s = cs[i], sn[i]
        rx, ry = rho[i]
        ux, uy = a[1] - a[0] * ry, a[2] + a[0] * rx
        cb = cbias[i]
        ap = (a[0] + cb[0], c * ux + s * uy + cb[1], -s * ux + c * uy + cb[2])
        Ui = U[i]
        qdd[i] = (u[i] - (Ui[0] * ap[0] + Ui[1] * ap[1] + Ui[2] * ap[2])) / D[i]
        a = (ap[0] + links[i].sense * qdd[i], ap[1], ap[2])
    return qdd, D[::-1]


def forward_dynamics(model: DynamicsModel, q: ca.SX, qd: ca.SX, tau: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX]:
    """qdd = H(q)^-1 (tau - M(q, qd) qd - G(q) - fv qd - fc sgn(qd)) in O(n)
    (:func:`articulated_body`; H with the armature on its diagonal).

    Returns
    -------
    qdd : casadi.SX
    dmin : casadi.SX
        The smallest articulated inertia D_i: > 0 exactly when H(q) is positive definite.
        Taken from the tip inwards, so that a NaN that a zero pivot causes further in does not
        hide it.
    """
    n = model.n
    links, gravity = planar_links(p, n)
    tau_net = tau - joint_friction(qd, p, n)  # the plant feels the sign itself
    qdd, D = articulated_body(_split(q, n), _split(qd, n), _split(tau_net, n), links, gravity)
    dmin = D[0]
    for d in D[1:]:
        dmin = ca.fmin(d, dmin)  # C: d < dmin ? d : dmin keeps dmin when d is NaN
    return vec(qdd), dmin
