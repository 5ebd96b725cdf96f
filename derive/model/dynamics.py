r"""Symbolic Euler-Lagrange dynamics of a planar n-link revolute chain of general links.

The model is :math:`H(q)\ddot q + M(q,\dot q)\dot q + G(q) = \tau`, with link parameters and
gravity kept symbolic.  It is derived from the Lagrangian written in the chain's own
structure rather than by expanding and simplifying a generic Lagrangian.

The general planar link (conventions in ``derive.model.chain`` and docs/general_link.md)
---------------------------------------------------------------------------------------
Joint k contributes the relative angle :math:`r_k = \sigma_k q_k + o_k` (sense
:math:`\sigma_k = \pm 1`, offset :math:`o_k`); link k's centre of mass sits at
:math:`(l_{c,k}, l_{cy,k})` in its frame, whose x-axis points to joint k+1; gravity is the
plane vector :math:`(g_x, -g)`.  The paper's chain is :math:`\sigma = 1, o = 0, l_{cy} = 0,
g_x = 0`.  Equations are first written in the relative angles r; since
:math:`\dot r = \Sigma\dot q` with :math:`\Sigma = \mathrm{diag}(\sigma)`,
:math:`H = \Sigma H_r \Sigma`, :math:`M = \Sigma M_r \Sigma`, :math:`G = \Sigma G_r`.

Derivation
----------
Let :math:`\varphi_a = r_1 + \dots + r_a` be the absolute angle of link *a*,
:math:`w_a = \dot r_1 + \dots + \dot r_a` its absolute rate, :math:`c_a, s_a` the cosine and
sine of :math:`\varphi_a`.  With the composite parameters

.. math::
    \beta_a = m_a l_{c,a} + l_a \sum_{k>a} m_k, \quad \gamma_a = m_a l_{cy,a}, \quad
    J_a = I_a + m_a (l_{c,a}^2 + l_{cy,a}^2) + l_a^2 \sum_{k>a} m_k ,

(link a's first moment, the mass beyond it lumped at joint a+1, is
:math:`(\beta_a + i\gamma_a) e^{i\varphi_a}` in complex notation) the energies are exactly

.. math::
    T = \tfrac12 \sum_{a,b} K_{ab}\, w_a w_b, \qquad
    V = \sum_a g(\beta_a s_a + \gamma_a c_a) - g_x(\beta_a c_a - \gamma_a s_a),

with :math:`K_{aa} = J_a` and, for :math:`a > b` and :math:`\theta = \varphi_a - \varphi_b`,

.. math::
    K_{ab} = K_{ba} = l_b(\beta_a\cos\theta - \gamma_a\sin\theta), \qquad
    S_{ab} = -S_{ba} = l_b(\beta_a\sin\theta + \gamma_a\cos\theta), \qquad S_{aa} = 0,

so that :math:`\partial K_{ab}/\partial(\varphi_a - \varphi_b) = -S_{ab}`.  The Euler-Lagrange
terms follow term by term, with no expansion and no simplification:

.. math::
    H_{r,ij} = \sum_{a\ge i}\sum_{b\ge j} K_{ab}, \quad
    M_{r,ij} = \sum_{b\ge j} w_b P_{ib},\ P_{ib} = \sum_{a\ge i, a\ne b} S_{ab}, \quad
    G_{r,i} = \sum_{a\ge i} g(\beta_a c_a - \gamma_a s_a) + g_x(\beta_a s_a + \gamma_a c_a).

:math:`M` is the Christoffel-symbol matrix (so :math:`\dot H - 2M` is skew-symmetric).
``derive_dynamics(n, method="christoffel")`` instead differentiates H entry by entry through
the Christoffel symbols; it is slower and exists to cross-check the structured route.

The module also provides the :math:`O(n)` straight-line programs for
:math:`\tau = H v + M\dot q + G` and for :math:`H x`, written in absolute coordinates with
prefix and suffix sums; these are what the code generator translates into CasADi.  With
:math:`\alpha_a = \sum_{k\le a}\sigma_k v_k`, :math:`u_b = c_b\alpha_b - s_b w_b^2`,
:math:`y_b = s_b\alpha_b + c_b w_b^2`:

.. math::
    \tau_i = \sigma_i \sum_{a\ge i} Q_a, \quad
    Q_a = J_a\alpha_a + c_a(\beta_a X_a + \gamma_a Y_a + l_a X'_a)
          + s_a(\beta_a Y_a - \gamma_a X_a + l_a Y'_a),

    X_a = g + \sum_{b<a} l_b u_b, \quad Y_a = g_x + \sum_{b<a} l_b y_b, \quad
    X'_a = \sum_{b>a} \beta_b u_b - \gamma_b y_b, \quad Y'_a = \sum_{b>a} \beta_b y_b + \gamma_b u_b

(gravity enters as the base's acceleration :math:`-(g_x, -g)`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from .chain import PlanarChain
from .params import PARAM_LAYOUT

#: a float array (the numerical model's vectors and matrices)
FloatArray = NDArray[np.float64]

__all__ = ["DynamicsModel", "NumericModel", "Program", "derive_dynamics"]


@dataclass(frozen=True)
class Program:
    """A straight-line program: assignments evaluated in order, then outputs.

    Attributes
    ----------
    inputs : dict of str to tuple of sympy.Symbol
        Named input vectors (e.g. ``{"q": (q1, q2), ...}``).
    assignments : tuple of (sympy.Symbol, sympy.Expr)
        Intermediate values; each expression uses inputs and earlier assignments only.
    outputs : tuple of sympy.Expr
        The program's results, in terms of inputs and assigned symbols.
    """

    inputs: dict[str, tuple[sp.Symbol, ...]]
    assignments: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]

    def inline(self) -> tuple[sp.Expr, ...]:
        """Outputs with every assignment substituted (for checks, not for code)."""
        env: dict[sp.Symbol, sp.Expr] = {}
        for sym, expr in self.assignments:
            env[sym] = expr.xreplace(env)
        return tuple(o.xreplace(env) for o in self.outputs)


class _ProgramBuilder:
    def __init__(self, prefix: str):
        self.prefix = prefix
        self.assignments: list[tuple[sp.Symbol, sp.Expr]] = []
        self.count = 0

    def let(self, expr: sp.Expr, name: str) -> sp.Expr:
        """Bind ``expr`` to a fresh symbol unless it is trivial (a number or a symbol)."""
        if expr.is_Atom:
            return expr
        sym = sp.Symbol(f"{self.prefix}{name}", real=True)
        self.assignments.append((sym, expr))
        return sym


@dataclass(frozen=True, eq=False)
class DynamicsModel:
    """Symbolic model of an n-link planar chain.

    Attributes
    ----------
    n : int
        Number of links.
    q, qd : tuple of sympy.Symbol
        Joint angles and rates.
    l, m, lc, I, lcy, offset, sense : tuple of sympy.Symbol
        Link parameters (``derive.model.chain``); ``g``, ``gx`` are gravity along -y and +x.
    fv, fc, armature : tuple of sympy.Symbol
        The joint terms (``derive.model.joint_terms.JOINT_TERMS``): they are in :attr:`params` but not in
        the rigid H, M, G; the CasADi plant (``derive.codegen.plant``) and :class:`NumericModel`
        add ``armature`` to H's diagonal and the friction to the torque.
    H, M : sympy.ImmutableMatrix
        n x n inertia and Christoffel-form Coriolis/centrifugal matrices.
    G : sympy.ImmutableMatrix
        n x 1 gravity vector.
    fixed : tuple of (sympy.Symbol, number)
        Parameters given values in H, M, G (see :meth:`paper_link`); empty for the general model.
    """

    n: int
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    l: tuple[sp.Symbol, ...]
    m: tuple[sp.Symbol, ...]
    lc: tuple[sp.Symbol, ...]
    I: tuple[sp.Symbol, ...]
    g: sp.Symbol
    H: sp.ImmutableMatrix
    M: sp.ImmutableMatrix
    G: sp.ImmutableMatrix
    lcy: tuple[sp.Symbol, ...] = ()
    offset: tuple[sp.Symbol, ...] = ()
    sense: tuple[sp.Symbol, ...] = ()
    gx: sp.Symbol = None
    fixed: tuple[tuple[sp.Symbol, float], ...] = ()
    fv: tuple[sp.Symbol, ...] = ()
    fc: tuple[sp.Symbol, ...] = ()
    armature: tuple[sp.Symbol, ...] = ()

    @property
    def params(self) -> tuple[sp.Symbol, ...]:
        """Parameter symbols in the flat layout of :data:`derive.model.params.PARAM_LAYOUT`
        (``[l, m, lc, I, g, gx, lcy, offset, sense, fv, fc, armature]``, see PlanarChain.as_vector)."""
        out: tuple[sp.Symbol, ...] = ()
        for name, per_joint, *_ in PARAM_LAYOUT:
            v = getattr(self, name)
            out += tuple(v) if per_joint else (v,)
        return out

    def paper_link(self) -> "DynamicsModel":
        """The model with every link the paper's: lcy = 0, offset = 0, sense = +1, gx = 0
        substituted in H, M and G (``params`` still lists every symbol; the substituted ones
        no longer occur).  For symbolic comparisons with the paper's appendix."""
        fixed = tuple((s, sp.Integer(0)) for s in self.lcy + self.offset + (self.gx,)) + tuple(
            (s, sp.Integer(1)) for s in self.sense
        )
        sub = dict(fixed)
        H, M, G = (sp.ImmutableMatrix(x.xreplace(sub)) for x in (self.H, self.M, self.G))
        return DynamicsModel(
            self.n,
            self.q,
            self.qd,
            self.l,
            self.m,
            self.lc,
            self.I,
            self.g,
            H,
            M,
            G,
            self.lcy,
            self.offset,
            self.sense,
            self.gx,
            fixed,
            self.fv,
            self.fc,
            self.armature,
        )

    # -- energies -------------------------------------------------------------------------
    def composite(self) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Expr]]:
        """Composite parameters (beta_a, gamma_a, J_a) as sympy expressions."""
        beta, gamma, J = _composite(self.l, self.m, self.lc, self.lcy, self.I)
        sub = dict(self.fixed)
        return ([x.xreplace(sub) for x in beta], [x.xreplace(sub) for x in gamma], [x.xreplace(sub) for x in J])

    def angles(self) -> list[sp.Expr]:
        """Absolute link angles phi_a = sum_{k <= a} (sense_k q_k + offset_k)."""
        sub = dict(self.fixed)
        return [x.xreplace(sub) for x in _cumsum(_relative(self.q, self.sense, self.offset))]

    def kinetic_energy(self) -> sp.Expr:
        """T = 1/2 qd^T H qd."""
        qd = sp.Matrix(self.qd)
        return (qd.T * self.H * qd)[0, 0] / 2

    def potential_energy(self) -> sp.Expr:
        """V = sum_a g (beta_a s_a + gamma_a c_a) - gx (beta_a c_a - gamma_a s_a): minus the work
        of gravity (gx, -g) on the chain's first moment."""
        beta, gamma, _ = self.composite()
        phi = self.angles()
        g, gx = (x.xreplace(dict(self.fixed)) for x in (self.g, self.gx))
        return sp.Add(
            *[
                g * (beta[a] * sp.sin(phi[a]) + gamma[a] * sp.cos(phi[a]))
                - gx * (beta[a] * sp.cos(phi[a]) - gamma[a] * sp.sin(phi[a]))
                for a in range(self.n)
            ]
        )

    # -- O(n) programs ---------------------------------------------------------------------
    def tau_program(self, with_velocity: bool = True, with_gravity: bool = True) -> Program:
        """Straight-line O(n) program for ``tau = H(q) v + M(q, qd) qd + G(q)``.

        Parameters
        ----------
        with_velocity : bool
            False drops the velocity terms (qd = 0), giving ``H v + G``.
        with_gravity : bool
            False drops gravity, so that with ``with_velocity=False`` the program is ``H v``.

        Returns
        -------
        Program
            Inputs ``q``, ``qd`` (if used), ``v`` and ``p`` (the parameter symbols).
        """
        return _tau_program(self, with_velocity, with_gravity)

    def hx_program(self) -> Program:
        """Straight-line O(n) program for ``H(q) x`` (inputs ``q``, ``v`` = x, ``p``)."""
        return _tau_program(self, False, False)

    # -- numbers --------------------------------------------------------------------------
    def numeric(self, chain: PlanarChain) -> "NumericModel":
        """Fast numerical callables for a given set of link parameters.

        Parameters
        ----------
        chain : PlanarChain
            Numbers for l, m, lc, I and g; its n must equal the model's.
        """
        if chain.n != self.n:
            raise ValueError(f"chain has n = {chain.n} links but the model has n = {self.n}")
        return NumericModel(self, chain)


def _cumsum(xs: Sequence[sp.Expr]) -> list[sp.Expr]:
    out, acc = [], sp.Integer(0)
    for x in xs:
        acc = acc + x
        out.append(acc)
    return out


def _composite(
    l: Sequence[sp.Expr], m: Sequence[sp.Expr], lc: Sequence[sp.Expr], lcy: Sequence[sp.Expr], I: Sequence[sp.Expr]
) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Expr]]:
    n = len(l)
    beta, gamma, J = [], [], []
    for a in range(n):
        tail = sp.Add(*m[a + 1 :])
        beta.append(m[a] * lc[a] + l[a] * tail)
        gamma.append(m[a] * lcy[a])
        J.append(I[a] + m[a] * (lc[a] ** 2 + lcy[a] ** 2) + l[a] ** 2 * tail)
    return beta, gamma, J


def _relative(q: Sequence[sp.Expr], sense: Sequence[sp.Expr], offset: Sequence[sp.Expr]) -> list[sp.Expr]:
    """Relative link angles r_k = sense_k q_k + offset_k."""
    return [s * qk + o for qk, s, o in zip(q, sense, offset)]


def _symbols(n: int) -> dict[str, Any]:
    def vec(name: str, **kw: bool) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"{name}{k}", **kw) for k in range(1, n + 1))

    syms = {
        "q": vec("q", real=True),
        "qd": vec("qd", real=True),
        "l": vec("l", positive=True),
        "m": vec("m", positive=True),
        "lc": vec("lc", real=True),
        "I": vec("I", nonnegative=True),
        "g": sp.Symbol("g", real=True),
        "gx": sp.Symbol("gx", real=True),
        "lcy": vec("lcy", real=True),
        "offset": vec("offset", real=True),
        "sense": vec("sense", real=True),
        "fv": vec("fv", nonnegative=True),
        "fc": vec("fc", nonnegative=True),
        "armature": vec("armature", nonnegative=True),
    }
    return syms


def _pair_tables(n: int, r: Sequence[sp.Expr]) -> tuple[list[list[sp.Expr]], list[list[sp.Expr]]]:
    """cos/sin of phi_a - phi_b for a > b, each a function of a sum of relative angles."""
    C = [[None] * n for _ in range(n)]
    S = [[None] * n for _ in range(n)]
    for a in range(n):
        for b in range(a):
            rel = sp.Add(*r[b + 1 : a + 1])  # phi_a - phi_b
            C[a][b] = sp.cos(rel)
            S[a][b] = sp.sin(rel)
    return C, S


def _coupling(
    n: int,
    l: Sequence[sp.Expr],
    beta: Sequence[sp.Expr],
    gamma: Sequence[sp.Expr],
    J: Sequence[sp.Expr],
    C: Sequence[Sequence[sp.Expr]],
    S: Sequence[Sequence[sp.Expr]],
) -> tuple[list[list[sp.Expr]], list[list[sp.Expr]]]:
    """K_ab (symmetric) and S_ab (antisymmetric) of the module docstring."""
    K = [[None] * n for _ in range(n)]
    Sk = [[sp.Integer(0)] * n for _ in range(n)]
    for a in range(n):
        K[a][a] = J[a]
        for b in range(a):
            K[a][b] = K[b][a] = l[b] * (beta[a] * C[a][b] - gamma[a] * S[a][b])
            Sk[a][b] = l[b] * (beta[a] * S[a][b] + gamma[a] * C[a][b])
            Sk[b][a] = -Sk[a][b]
    return K, Sk


def _derive_structured(n: int) -> DynamicsModel:
    sy = _symbols(n)
    q, qd, l, m, lc, lcy, I, g, gx = (sy[k] for k in ("q", "qd", "l", "m", "lc", "lcy", "I", "g", "gx"))
    sense, offset = sy["sense"], sy["offset"]
    beta, gamma, J = _composite(l, m, lc, lcy, I)
    r = _relative(q, sense, offset)
    C, S = _pair_tables(n, r)
    K, Sk = _coupling(n, l, beta, gamma, J, C, S)
    w = _cumsum([s * x for s, x in zip(sense, qd)])
    phi = _cumsum(r)
    H = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            terms = [K[a][b] for a in range(i, n) for b in range(j, n)]
            H[i, j] = H[j, i] = sense[i] * sense[j] * sp.Add(*terms)
    # P_ib = sum_{a >= i, a != b} S_ab
    P = [[sp.Add(*[Sk[a][b] for a in range(i, n) if a != b]) for b in range(n)] for i in range(n)]
    Mm = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            Mm[i, j] = sense[i] * sense[j] * sp.Add(*[w[b] * P[i][b] for b in range(j, n)])
    dV = [
        g * (beta[a] * sp.cos(phi[a]) - gamma[a] * sp.sin(phi[a]))
        + gx * (beta[a] * sp.sin(phi[a]) + gamma[a] * sp.cos(phi[a]))
        for a in range(n)
    ]
    G = sp.Matrix([sense[i] * sp.Add(*dV[i:]) for i in range(n)])
    return DynamicsModel(
        n,
        q,
        qd,
        l,
        m,
        lc,
        I,
        g,
        sp.ImmutableMatrix(H),
        sp.ImmutableMatrix(Mm),
        sp.ImmutableMatrix(G),
        lcy,
        offset,
        sense,
        gx,
        (),
        sy["fv"],
        sy["fc"],
        sy["armature"],
    )


def _derive_christoffel(n: int) -> DynamicsModel:
    """Reference route: H from the Lagrangian, M from Christoffel symbols of H, G = dV/dq."""
    base = _derive_structured(n)
    q, qd = base.q, base.qd
    Hm = base.H
    dH = [Hm.diff(qk) for qk in q]  # dH/dq_k
    Mm = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            Mm[i, j] = sp.Add(
                *[sp.Rational(1, 2) * (dH[k][i, j] + dH[j][i, k] - dH[i][j, k]) * qd[k] for k in range(n)]
            )
    V = base.potential_energy()
    G = sp.Matrix([sp.diff(V, qi) for qi in q])
    return DynamicsModel(
        n,
        q,
        qd,
        base.l,
        base.m,
        base.lc,
        base.I,
        base.g,
        Hm,
        sp.ImmutableMatrix(Mm),
        sp.ImmutableMatrix(G),
        base.lcy,
        base.offset,
        base.sense,
        base.gx,
        (),
        base.fv,
        base.fc,
        base.armature,
    )


@functools.lru_cache(maxsize=None)
def derive_dynamics(n: int, method: str = "structured") -> DynamicsModel:
    """Derive H, M (Christoffel form) and G of the planar n-link chain.

    Parameters
    ----------
    n : int
        Number of links (>= 1).
    method : {"structured", "christoffel"}
        ``structured`` (default) uses the closed forms of the module docstring;
        ``christoffel`` differentiates H through the Christoffel symbols (slow; for checks).

    Returns
    -------
    DynamicsModel
        Cached: a second call with the same arguments returns the same object.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    n = int(n)
    if method == "structured":
        return _derive_structured(n)
    if method == "christoffel":
        return _derive_christoffel(n)
    raise ValueError(f"unknown derivation method {method!r} (choose structured or christoffel)")


def _tau_program(model: DynamicsModel, with_velocity: bool, with_gravity: bool) -> Program:
    n = model.n
    q, l, m, lc, I, g = model.q, model.l, model.m, model.lc, model.I, model.g
    lcy, sense, offset, gx = model.lcy, model.sense, model.offset, model.gx
    qd = model.qd if with_velocity else (sp.Integer(0),) * n
    v = tuple(sp.Symbol(f"v{k}", real=True) for k in range(1, n + 1))
    pb = _ProgramBuilder("_t")
    # composite parameters, from suffix sums of masses
    msuf = [sp.Integer(0)] * (n + 1)
    for a in range(n - 1, -1, -1):
        msuf[a] = pb.let(msuf[a + 1] + m[a], f"msuf{a + 1}") if a < n - 1 else m[a]
    beta, gamma, J = [], [], []
    for a in range(n):
        tail = msuf[a + 1]
        beta.append(pb.let(m[a] * lc[a] + l[a] * tail, f"beta{a + 1}"))
        gamma.append(pb.let(m[a] * lcy[a], f"gamma{a + 1}"))
        J.append(pb.let(I[a] + m[a] * (lc[a] * lc[a] + lcy[a] * lcy[a]) + l[a] * l[a] * tail, f"J{a + 1}"))
    # absolute angles, rates and accelerations
    c, s, u, y, alpha = [], [], [], [], []
    phi = sp.Integer(0)
    wa = sp.Integer(0)
    al = sp.Integer(0)
    for a in range(n):
        phi = pb.let(phi + sense[a] * q[a] + offset[a], f"phi{a + 1}")
        c.append(pb.let(sp.cos(phi), f"c{a + 1}"))
        s.append(pb.let(sp.sin(phi), f"s{a + 1}"))
        al = pb.let(al + sense[a] * v[a], f"alpha{a + 1}")
        alpha.append(al)
        if with_velocity:
            wa = pb.let(wa + sense[a] * qd[a], f"w{a + 1}")
            w2 = pb.let(wa * wa, f"wsq{a + 1}")
            u.append(pb.let(c[a] * al - s[a] * w2, f"u{a + 1}"))
            y.append(pb.let(s[a] * al + c[a] * w2, f"y{a + 1}"))
        else:
            u.append(pb.let(c[a] * al, f"u{a + 1}"))
            y.append(pb.let(s[a] * al, f"y{a + 1}"))
    # prefix sums X_a = g + sum_{b<a} l_b u_b, Y_a = gx + ... (gravity as the base's
    # acceleration); suffix X'_a = sum_{b>a} beta_b u_b - gamma_b y_b, Y'_a likewise
    X0, Y0 = (g, gx) if with_gravity else (sp.Integer(0), sp.Integer(0))
    X, Y = [X0] * n, [Y0] * n
    for a in range(1, n):
        X[a] = pb.let(X[a - 1] + l[a - 1] * u[a - 1], f"X{a + 1}")
        Y[a] = pb.let(Y[a - 1] + l[a - 1] * y[a - 1], f"Y{a + 1}")
    Xs, Ys = [sp.Integer(0)] * n, [sp.Integer(0)] * n
    for a in range(n - 2, -1, -1):
        Xs[a] = pb.let(Xs[a + 1] + beta[a + 1] * u[a + 1] - gamma[a + 1] * y[a + 1], f"Xs{a + 1}")
        Ys[a] = pb.let(Ys[a + 1] + beta[a + 1] * y[a + 1] + gamma[a + 1] * u[a + 1], f"Ys{a + 1}")
    Q = []
    for a in range(n):
        qc = beta[a] * X[a] + gamma[a] * Y[a] + l[a] * Xs[a]
        qs = beta[a] * Y[a] - gamma[a] * X[a] + l[a] * Ys[a]
        Q.append(pb.let(J[a] * alpha[a] + c[a] * qc + s[a] * qs, f"Q{a + 1}"))
    tau = [sp.Integer(0)] * n
    acc = sp.Integer(0)
    for a in range(n - 1, -1, -1):
        acc = pb.let(acc + Q[a], f"taur{a + 1}") if a < n - 1 else Q[a]
        tau[a] = sense[a] * acc
    inputs = {"q": q, "v": v, "p": model.params}
    if with_velocity:
        inputs = {"q": q, "qd": model.qd, "v": v, "p": model.params}
    return Program(inputs=inputs, assignments=tuple(pb.assignments), outputs=tuple(tau))


class NumericModel:
    """Numerical H(q), M(q, qd), G(q) for one parameter set, as numpy arrays.

    Built by ``sympy.lambdify`` (with common-subexpression elimination) of the symbolic
    matrices; the compiled callables are cached per model, so building a second
    ``NumericModel`` for other parameters is cheap.
    """

    def __init__(self, model: DynamicsModel, chain: PlanarChain) -> None:
        self.model = model
        self.chain = chain
        self.n = model.n
        self._p: FloatArray = np.asarray(chain.as_vector(), dtype=float)
        fH, fM, fG, fHMG = _lambdified(model)
        self._fH, self._fM, self._fG, self._fHMG = fH, fM, fG, fHMG
        # joint terms (joint_terms.JOINT_TERMS): armature on H's diagonal, friction in friction()
        self._arm: FloatArray = np.diag(np.asarray(chain.armature, float))
        self._fv: FloatArray = np.asarray(chain.fv, float)
        self._fc: FloatArray = np.asarray(chain.fc, float)
        self.has_joint_terms = bool(np.any(self._arm) or np.any(self._fv) or np.any(self._fc))

    def _q(self, q: ArrayLike) -> FloatArray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.n,):
            raise ValueError(f"expected a vector of length {self.n}, got shape {q.shape}")
        return q

    def H(self, q: ArrayLike) -> FloatArray:
        """Inertia matrix, shape (n, n), with the chain's armature on the diagonal."""
        H: FloatArray = np.asarray(self._fH(self._q(q), self._p), dtype=float).reshape(self.n, self.n)
        return H + self._arm if self.has_joint_terms else H

    def hmg(self, q: FloatArray, qd: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(H(q), M(q, qd), G(q))`` in one evaluation (their common subexpressions once): what a
        simulation loop needs at every stage.  H carries the armature as :meth:`H` does.

        Parameters
        ----------
        q, qd : numpy.ndarray, shape (n,)
            Joint angles and rates (float arrays; not checked, for speed).
        """
        H, M, G = self._fHMG(q.reshape(-1), qd.reshape(-1), self._p)
        H = np.asarray(H, dtype=float)
        if self.has_joint_terms:
            H = H + self._arm
        return H, np.asarray(M, dtype=float), np.asarray(G, dtype=float).reshape(self.n)

    def friction(self, qd: ArrayLike, width: float = 0.0) -> FloatArray:
        """Joint friction ``fv qd + fc sgn(qd)``, shape (n,).

        Parameters
        ----------
        qd : sequence of float
            Joint rates [rad/s].
        width : float
            0: the sign (the plant); > 0: the smooth sign ``tanh(qd / width)`` a controller's
            compensation uses (width in rad/s).
        """
        qd = self._q(qd)
        s = np.sign(qd) if width <= 0.0 else np.tanh(qd / width)
        return self._fv * qd + self._fc * s

    def M(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """Christoffel-form Coriolis/centrifugal matrix, shape (n, n)."""
        M: FloatArray = np.asarray(self._fM(self._q(q), self._q(qd), self._p), dtype=float)
        return M.reshape(self.n, self.n)

    def G(self, q: ArrayLike) -> FloatArray:
        """Gravity vector, shape (n,)."""
        G: FloatArray = np.asarray(self._fG(self._q(q), self._p), dtype=float)
        return G.reshape(self.n)

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """tau = H qdd + M qd + G (+ fv qd + fc sgn(qd) when the chain has friction)."""
        tau: FloatArray = self.H(q) @ np.asarray(qdd, float) + self.M(q, qd) @ np.asarray(qd, float) + self.G(q)
        return tau + self.friction(qd) if self.has_joint_terms else tau

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> FloatArray:
        """qdd = H^-1 (tau - M qd - G - friction), by a linear solve."""
        rhs = np.asarray(tau, float) - self.M(q, qd) @ np.asarray(qd, float) - self.G(q)
        if self.has_joint_terms:
            rhs = rhs - self.friction(qd)
        return np.linalg.solve(self.H(q), rhs)

    def energy(self, q: ArrayLike, qd: ArrayLike) -> tuple[float, float]:
        """Kinetic and potential energy (T, V)."""
        qd = self._q(qd)
        q = self._q(q)
        T = 0.5 * qd @ self.H(q) @ qd
        n = self.n
        ch = self.chain
        l, m, lc, lcy = ch.l, ch.m, ch.lc, ch.lcy
        phi = np.cumsum(np.asarray(ch.sense) * q + np.asarray(ch.offset))
        V = 0.0
        for a in range(n):
            beta = m[a] * lc[a] + l[a] * sum(m[a + 1 :])
            gamma = m[a] * lcy[a]
            c, s = np.cos(phi[a]), np.sin(phi[a])
            V += ch.g * (beta * s + gamma * c) - ch.gx * (beta * c - gamma * s)
        return float(T), float(V)


@functools.lru_cache(maxsize=None)
def _lambdified(
    model: DynamicsModel,
) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """H(q, p), M(q, qd, p), G(q, p) and the fused (H, M, G)(q, qd, p) of one model, each
    ``sympy.lambdify``-ed (with common-subexpression elimination) on its first call only.

    The arguments are the model's own scalar symbols, taken from flat sequences: sympy prints
    scalar symbols about four times faster than the elements of a MatrixSymbol, which is what
    lambdify's time goes into at large n (n = 10: 1.3 s for the fused function, 5.2 s with
    MatrixSymbol arguments), and a caller that needs only the fused function never pays for the
    other three."""
    q, qd, p = list(model.q), list(model.qd), list(model.params)

    def lazy(args: tuple[list[sp.Symbol], ...], exprs: Any) -> Callable[..., Any]:
        built: list[Callable[..., Any]] = []

        def call(*vals: Any) -> Any:
            if not built:
                built.append(sp.lambdify(args, exprs, modules=["numpy"], cse=True))
            return built[0](*vals)

        return call

    return (
        lazy((q, p), model.H),
        lazy((q, qd, p), model.M),
        lazy((q, p), model.G),
        lazy((q, qd, p), (model.H, model.M, model.G)),
    )
