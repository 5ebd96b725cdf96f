r"""The joint-torque regressor of the planar chain of general links and its base parameters.

Physical parameters
-------------------
Per joint k (in this order, seven per joint, joint-major)::

    theta_k = [m_k, h_k = m_k lc_k, hy_k = m_k lcy_k, Ibar_k = I_k + m_k (lc_k^2 + lcy_k^2),
               fv_k, fc_k, ia_k]

``h, hy`` are link k's first moment in its frame (along and across the link), ``Ibar`` its
inertia about its joint, ``fv`` viscous friction [N m s/rad], ``fc`` Coulomb friction [N m],
``ia`` the armature (reflected rotor inertia gr^2 I_rotor) [kg m^2].  The geometry (``l``,
``offset``, ``sense``) and gravity (``g`` along -y, ``gx`` along +x) are known inputs of the
regressor.  With these the torque of the chain with friction and armature is linear::

    tau = H(q) qdd + M(q, qd) qd + G(q) + ia * qdd + fv * qd + fc * sign(qd) = Y(q, qd, qdd) theta

A payload rigidly fixed to the last link (``derive.model.payload``) adds its own mass, first
moment and inertia about joint n to the last link's ``m, h, hy, Ibar``: its columns are the
last link's, and it is identified as part of that link (:func:`regressor` with ``payload=True``
appends them).

Composite and base parameters
-----------------------------
The rigid part depends on the link parameters only through the composite parameters of the
structured derivation (``derive.model.dynamics``)::

    beta_a = h_a + l_a sum_{k>a} m_k,   gamma_a = hy_a,   J_a = Ibar_a + l_a^2 sum_{k>a} m_k

and ``tau_i = sense_i sum_{a>=i} Q_a`` with
``Q_a = sum_b K_ab alpha_b + sum_{b != a} S_ab w_b^2 + g (beta_a c_a - gamma_a s_a) + gx (beta_a s_a + gamma_a c_a)``
(``K``, ``S`` of ``derive.model.dynamics``, linear in beta and gamma; ``alpha_b``, ``w_b`` the
absolute accelerations and rates).  The regressor of ``(beta, gamma, J)`` is the Jacobian of that
expression, taken symbolically (:func:`symbolic_composite_regressor`).

Not every combination is identifiable from torques:

* ``beta_1`` and ``gamma_1`` enter only through gravity: they are base parameters iff
  ``(g, gx) != 0``;
* ``J_1`` and ``ia_1`` have the same column (``qdd_1`` on joint 1): only ``J_1 + ia_1`` is;
* the masses enter only through beta and J.

The base parameters are therefore, in this order::

    [J_1 + ia_1, J_2 .. J_n, beta_1 (only with gravity), beta_2 .. beta_n,
     gamma_1 (only with gravity), gamma_2 .. gamma_n (only when ``lateral``),
     ia_2 .. ia_n, fv_1 .. fv_n, fc_1 .. fc_n]

``lateral`` says whether the centres of mass may lie off the joint lines (``lcy != 0``): for
the paper's link the gamma are known to be 0 and are left out, which gives ``5 n - 2`` base
parameters for a horizontal arm and ``5 n - 1`` with gravity; with ``lateral`` there are
``6 n - 3`` and ``6 n - 1``.  Their regressor has full column rank on exciting data (checked
in the tests), and ``Y = Y_base K`` with ``K`` the linear map :func:`base_map` from physical to
base parameters (``lateral = False`` assumes ``hy = 0``).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .chain import PlanarChain

#: a float array (regressors, parameter vectors and maps)
FloatArray = NDArray[np.float64]

__all__ = [
    "PHYS_PER_JOINT",
    "LINK_PER_JOINT",
    "phys_names",
    "base_names",
    "phys_vector",
    "composite_map",
    "base_map",
    "base_expressions",
    "symbolic_composite_regressor",
    "composite_regressor",
    "regressor",
    "base_regressor",
    "torque",
    "geometry",
    "has_gravity",
    "is_lateral",
]

#: Names of the seven physical parameters of one joint, in the order of theta_k.
PHYS_PER_JOINT = ("m", "h", "hy", "Ibar", "fv", "fc", "ia")
#: The link's (rigid-body) parameters among them: also the payload's columns.
LINK_PER_JOINT = PHYS_PER_JOINT[:4]
_NP = len(PHYS_PER_JOINT)
_IM, _IH, _IHY, _IB, _IFV, _IFC, _IIA = range(_NP)


def phys_names(n: int) -> list[str]:
    """Names of the physical parameters theta.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    list of str
        ``["m1", "h1", "hy1", "Ibar1", "fv1", "fc1", "ia1", "m2", ...]`` (7 n names).
    """
    return [f"{p}{k}" for k in range(1, n + 1) for p in PHYS_PER_JOINT]


def has_gravity(chain: PlanarChain) -> bool:
    """Whether the chain's gravity ``(gx, -g)`` is nonzero (then beta_1, gamma_1 are identifiable)."""
    return float(chain.g) != 0.0 or float(getattr(chain, "gx", 0.0) or 0.0) != 0.0


def is_lateral(chain: PlanarChain) -> bool:
    """Whether some centre of mass of ``chain`` lies off its joint line (``lcy != 0``)."""
    return any(float(x) != 0.0 for x in (getattr(chain, "lcy", None) or ()))


def geometry(chain: PlanarChain) -> dict[str, Any]:
    """The regressor's known inputs of ``chain``: ``{"l", "g", "gx", "offset", "sense"}``."""
    return {"l": chain.l, "g": chain.g, "gx": chain.gx, "offset": chain.offset, "sense": chain.sense}


def base_names(n: int, gravity: bool, lateral: bool = False) -> list[str]:
    """Names of the base parameters (module docstring).

    Parameters
    ----------
    n : int
        Number of joints.
    gravity : bool
        Whether ``(g, gx) != 0`` (then beta_1 and, with ``lateral``, gamma_1 are identifiable).
    lateral : bool
        Whether the gamma (centres of mass across the links) are parameters.

    Returns
    -------
    list of str
        In the order of :func:`base_regressor`.
    """
    out = ["J1+ia1"] + [f"J{a}" for a in range(2, n + 1)]
    out += [f"beta{a}" for a in range(1 if gravity else 2, n + 1)]
    if lateral:
        out += [f"gamma{a}" for a in range(1 if gravity else 2, n + 1)]
    out += [f"ia{a}" for a in range(2, n + 1)]
    out += [f"fv{a}" for a in range(1, n + 1)] + [f"fc{a}" for a in range(1, n + 1)]
    return out


def phys_vector(
    chain: PlanarChain,
    fv: ArrayLike | None = None,
    fc: ArrayLike | None = None,
    ia: ArrayLike | None = None,
) -> FloatArray:
    """The physical parameter vector theta (7 n) of ``chain`` and the joint terms.

    Parameters
    ----------
    chain : PlanarChain
        Link masses, centres of mass (``lc``, and ``lcy`` when present) and inertias (a payload
        already composed into the last link).  Its ``fv``, ``fc``, ``armature`` attributes are
        used when present and the arguments are None.
    fv, fc, ia : sequence of float, optional
        Viscous, Coulomb friction and armature per joint (default: the chain's, else 0).
    """
    n = chain.n
    terms = []
    for arg, attr in ((fv, "fv"), (fc, "fc"), (ia, "armature")):
        v = arg if arg is not None else getattr(chain, attr, None)
        terms.append(np.zeros(n) if v is None else np.asarray(v, float).reshape(n))
    m, lc, I = (np.asarray(getattr(chain, k), float) for k in ("m", "lc", "I"))
    lcy = np.asarray(getattr(chain, "lcy", None) or np.zeros(n), float)
    th = np.stack([m, m * lc, m * lcy, I + m * (lc * lc + lcy * lcy), terms[0], terms[1], terms[2]], axis=1)
    return th.reshape(-1)


def composite_map(l: ArrayLike) -> FloatArray:
    """The linear map from physical to composite parameters.

    Parameters
    ----------
    l : sequence of float
        Link lengths [m].

    Returns
    -------
    numpy.ndarray
        A (3 n, 7 n) with ``[beta; gamma; J] = A theta`` (friction and armature columns are zero).
    """
    l = np.asarray(l, float)
    n = l.size
    A = np.zeros((3 * n, _NP * n))
    for a in range(n):
        A[a, _NP * a + _IH] = 1.0  # h_a
        A[n + a, _NP * a + _IHY] = 1.0  # hy_a
        A[2 * n + a, _NP * a + _IB] = 1.0  # Ibar_a
        for k in range(a + 1, n):
            A[a, _NP * k + _IM] = l[a]  # l_a m_k
            A[2 * n + a, _NP * k + _IM] = l[a] ** 2  # l_a^2 m_k
    return A


def base_map(l: ArrayLike, gravity: bool, lateral: bool = False) -> FloatArray:
    """The linear map from physical to base parameters.

    Parameters
    ----------
    l : sequence of float
        Link lengths [m].
    gravity : bool
        Whether ``(g, gx) != 0``.
    lateral : bool
        Whether the gamma are base parameters (else ``hy = 0`` is assumed: ``Y = Y_base K``
        holds on the columns of ``hy`` only then).

    Returns
    -------
    numpy.ndarray
        K (n_base, 7 n): the base parameters are ``K theta``.
    """
    l = np.asarray(l, float)
    n = l.size
    A = composite_map(l)
    rows = []
    r = A[2 * n].copy()
    r[_NP * 0 + _IIA] = 1.0  # J_1 + ia_1
    rows.append(r)
    rows += [A[2 * n + a] for a in range(1, n)]
    rows += [A[a] for a in range(0 if gravity else 1, n)]
    if lateral:
        rows += [A[n + a] for a in range(0 if gravity else 1, n)]

    def unit(j: int) -> FloatArray:
        e = np.zeros(_NP * n)
        e[j] = 1.0
        return e

    rows += [unit(_NP * a + _IIA) for a in range(1, n)]
    rows += [unit(_NP * a + _IFV) for a in range(n)] + [unit(_NP * a + _IFC) for a in range(n)]
    return np.array(rows)


def base_expressions(n: int, gravity: bool, lateral: bool = False) -> list[sp.Expr]:
    """The base parameters as sympy expressions.

    Parameters
    ----------
    n : int
        Number of joints.
    gravity : bool
        Whether ``(g, gx) != 0``.
    lateral : bool
        Whether the gamma are base parameters.

    Returns
    -------
    list of sympy.Expr
        In the order of :func:`base_names`, in the symbols
        ``l_k, m_k, lc_k, lcy_k, I_k, fv_k, fc_k, ia_k``.
    """
    from .dynamics import _composite

    sym = {
        k: tuple(sp.Symbol(f"{k}{j}") for j in range(1, n + 1)) for k in ("l", "m", "lc", "lcy", "I", "fv", "fc", "ia")
    }
    lcy = sym["lcy"] if lateral else (sp.Integer(0),) * n
    beta, gamma, J = _composite(sym["l"], sym["m"], sym["lc"], lcy, sym["I"])
    s0 = 0 if gravity else 1
    out: list[sp.Expr] = (
        [J[0] + sym["ia"][0]] + J[1:] + beta[s0:] + (gamma[s0:] if lateral else []) + list(sym["ia"][1:])
    )
    return out + list(sym["fv"]) + list(sym["fc"])


@functools.lru_cache(maxsize=None)
def symbolic_composite_regressor(
    n: int,
) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix, sp.ImmutableMatrix, tuple[Any, ...]]:
    """Symbolic regressor of the composite parameters.

    Returns
    -------
    (Yb, Yg, YJ, symbols)
        ``Yb[i, a] = d tau_i / d beta_a``, ``Yg[i, a] = d tau_i / d gamma_a`` and
        ``YJ[i, a] = d tau_i / d J_a`` (sympy matrices, independent of beta, gamma and J since
        tau is linear in them), and the tuple of input symbols
        ``(q, qd, qdd, l, g, gx, offset, sense)``.
    """
    vec: Callable[..., tuple[sp.Symbol, ...]] = lambda name, **kw: tuple(  # noqa: E731
        sp.Symbol(f"{name}{k}", **kw) for k in range(1, n + 1)
    )
    q, qd, qdd = vec("q", real=True), vec("qd", real=True), vec("qdd", real=True)
    l, offset, sense = vec("l", positive=True), vec("offset", real=True), vec("sense", real=True)
    g, gx = sp.Symbol("g", real=True), sp.Symbol("gx", real=True)
    beta, gamma, J = vec("beta"), vec("gamma"), vec("J")
    r = [sense[k] * q[k] + offset[k] for k in range(n)]
    phi = [sp.Add(*r[: a + 1]) for a in range(n)]
    w = [sp.Add(*[sense[k] * qd[k] for k in range(a + 1)]) for a in range(n)]
    al = [sp.Add(*[sense[k] * qdd[k] for k in range(a + 1)]) for a in range(n)]
    Q = []
    for a in range(n):
        terms = [
            J[a] * al[a],
            g * (beta[a] * sp.cos(phi[a]) - gamma[a] * sp.sin(phi[a])),
            gx * (beta[a] * sp.sin(phi[a]) + gamma[a] * sp.cos(phi[a])),
        ]
        for b in range(n):
            if b == a:
                continue
            hi, lo = max(a, b), min(a, b)
            th = sp.Add(*r[lo + 1 : hi + 1])  # phi_hi - phi_lo
            K = l[lo] * (beta[hi] * sp.cos(th) - gamma[hi] * sp.sin(th))
            S = l[lo] * (beta[hi] * sp.sin(th) + gamma[hi] * sp.cos(th))  # S_{hi, lo} = -S_{lo, hi}
            terms.append(K * al[b] + (S if a > b else -S) * w[b] ** 2)
        Q.append(sp.Add(*terms))
    tau = [sense[i] * sp.Add(*Q[i:]) for i in range(n)]
    mats = [sp.ImmutableMatrix([[sp.diff(t, x) for x in xs] for t in tau]) for xs in (beta, gamma, J)]
    return mats[0], mats[1], mats[2], (q, qd, qdd, l, g, gx, offset, sense)


@functools.lru_cache(maxsize=None)
def _lambdified(n: int) -> Callable[..., Any]:
    Yb, Yg, YJ, args = symbolic_composite_regressor(n)
    exprs = list(Yb) + list(Yg) + list(YJ)
    f: Callable[..., Any] = sp.lambdify(args, exprs, modules=["numpy"], cse=True)
    return f


def _samples(x: ArrayLike, n: int, what: str) -> FloatArray:
    a = np.asarray(x, float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n:
        raise ValueError(f"{what} must have shape (N, {n}) or ({n},), got {np.shape(x)}")
    return a


def _geom(n: int, gx: float, offset: ArrayLike | None, sense: ArrayLike | None) -> tuple[float, FloatArray, FloatArray]:
    off = np.zeros(n) if offset is None else np.asarray(offset, float).reshape(n)
    sen = np.ones(n) if sense is None else np.asarray(sense, float).reshape(n)
    return float(gx), off, sen


def composite_regressor(
    l: ArrayLike,
    g: float,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    gx: float = 0.0,
    offset: ArrayLike | None = None,
    sense: ArrayLike | None = None,
) -> tuple[FloatArray, ...]:
    """Numbers of the composite regressor at N samples.

    Parameters
    ----------
    l : sequence of float
        Link lengths [m].
    g : float
        Gravity along -y [m/s^2].
    q, qd, qdd : array_like
        Joint angles, rates and accelerations, shape (N, n) or (n,).
    gx : float
        Gravity along +x [m/s^2].
    offset, sense : sequence of float, optional
        The general link's joint offsets and senses (default 0 and +1).

    Returns
    -------
    (Yb, Yg, YJ)
        Each (N, n, n): ``tau = Yb @ beta + Yg @ gamma + YJ @ J`` (rigid part).
    """
    l = np.asarray(l, float)
    n = l.size
    q, qd, qdd = (_samples(x, n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    gx, off, sen = _geom(n, gx, offset, sense)
    N = q.shape[0]
    vals = _lambdified(n)(tuple(q.T), tuple(qd.T), tuple(qdd.T), tuple(l), float(g), gx, tuple(off), tuple(sen))
    out = np.empty((3 * n * n, N))
    for k, v in enumerate(vals):
        out[k] = np.broadcast_to(np.asarray(v, float), (N,))
    return tuple(out[k * n * n : (k + 1) * n * n].T.reshape(N, n, n) for k in range(3))


def _joint_columns(
    qd: FloatArray, qdd: FloatArray, sign_of: Callable[[FloatArray], FloatArray] = np.sign
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(N, n, n) diagonal blocks for fv (qd), fc (sign qd), ia (qdd)."""
    eye = np.eye(qd.shape[1])
    return (eye[None] * qd[:, None, :], eye[None] * sign_of(qd)[:, None, :], eye[None] * qdd[:, None, :])


def regressor(
    l: ArrayLike,
    g: float,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    gx: float = 0.0,
    offset: ArrayLike | None = None,
    sense: ArrayLike | None = None,
    payload: bool = False,
) -> FloatArray:
    """The regressor of the physical parameters.

    Parameters
    ----------
    l, g, q, qd, qdd, gx, offset, sense
        As in :func:`composite_regressor`.
    payload : bool
        Append the payload's four columns ``[mp, mp px, mp py, Ip + mp (px^2 + py^2)]`` (mass,
        first moment in the last link's frame, inertia about joint n): the last link's
        ``m, h, hy, Ibar`` columns.

    Returns
    -------
    numpy.ndarray
        Y (N, n, 7 n) (``7 n + 4`` with ``payload``) with ``tau = Y theta`` (Coulomb columns
        ``sign(qd)``, 0 at qd = 0).
    """
    l = np.asarray(l, float)
    n = l.size
    q, qd, qdd = (_samples(x, n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    Yb, Yg, YJ = composite_regressor(l, g, q, qd, qdd, gx=gx, offset=offset, sense=sense)
    Y = np.concatenate([Yb, Yg, YJ], axis=2) @ composite_map(l)
    Fv, Fc, Ia = _joint_columns(qd, qdd)
    Y[:, :, _IFV::_NP] = Fv
    Y[:, :, _IFC::_NP] = Fc
    Y[:, :, _IIA::_NP] = Ia
    if payload:
        Y = np.concatenate([Y, Y[:, :, _NP * (n - 1) : _NP * (n - 1) + len(LINK_PER_JOINT)]], axis=2)
    return Y


def base_regressor(
    l: ArrayLike,
    g: float,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    *,
    gx: float = 0.0,
    offset: ArrayLike | None = None,
    sense: ArrayLike | None = None,
    lateral: bool = False,
) -> FloatArray:
    """The base regressor (N, n, n_base) in the order of :func:`base_names`.

    Parameters are those of :func:`composite_regressor`; ``(g, gx) != 0`` adds the beta_1 (and
    gamma_1) columns, ``lateral`` the gamma columns.  Built from its own columns (not as a
    projection of :func:`regressor`): ``[YJ, Yb, Yg (lateral), qdd_k e_k (k >= 2), qd_k e_k,
    sign(qd_k) e_k]``.
    """
    l = np.asarray(l, float)
    n = l.size
    s0 = 0 if (float(g) != 0.0 or float(gx) != 0.0) else 1
    q, qd, qdd = (_samples(x, n, w) for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    Yb, Yg, YJ = composite_regressor(l, g, q, qd, qdd, gx=gx, offset=offset, sense=sense)
    Fv, Fc, Ia = _joint_columns(qd, qdd)
    cols = [YJ, Yb[:, :, s0:]] + ([Yg[:, :, s0:]] if lateral else []) + [Ia[:, :, 1:], Fv, Fc]
    return np.concatenate(cols, axis=2)


def torque(
    chain: PlanarChain,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    fv: ArrayLike | None = None,
    fc: ArrayLike | None = None,
    ia: ArrayLike | None = None,
) -> FloatArray:
    """Joint torques of ``chain`` with friction and armature, through the regressor.

    Parameters
    ----------
    chain : PlanarChain
        Links, geometry, gravity and (unless given here) joint terms.
    q, qd, qdd : array_like
        Shape (N, n) or (n,).
    fv, fc, ia : sequence of float, optional
        Override the chain's joint terms.

    Returns
    -------
    numpy.ndarray
        tau, shape (N, n).
    """
    th = phys_vector(chain, fv, fc, ia)
    gm = geometry(chain)
    return regressor(gm.pop("l"), gm.pop("g"), q, qd, qdd, **gm) @ th
