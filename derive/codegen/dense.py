r"""The nominal model of a short chain in closed form, arranged for the controller step.

For the few links where a dense :math:`H_0(q)` is as cheap as the :math:`O(n)` programs
(``controller.DENSE_H_MAX_N``), the controller step is written the way one writes the two-link
controller by hand: :math:`H_0`, :math:`M_0\dot q` and :math:`G_0` from the composite
parameters of the structured derivation (:mod:`derive.model.dynamics`),

.. math::
    \beta_a = m_a l_{c,a} + l_a \textstyle\sum_{b>a} m_b, \quad \gamma_a = m_a l_{cy,a}, \quad
    J_a = I_a + m_a (l_{c,a}^2 + l_{cy,a}^2) + l_a^2 \textstyle\sum_{b>a} m_b,

    K_{ab} = l_b(\beta_a C_{ab} - \gamma_a S_{ab}), \quad
    \Sigma_{ab} = l_b(\beta_a S_{ab} + \gamma_a C_{ab}) \quad (a > b),

with :math:`C_{ab}, S_{ab}` the cosine and sine of the relative angle
:math:`r_{b+1} + \dots + r_a` (:math:`r_k = \sigma_k q_k + o_k`), :math:`\phi_a` the absolute
angle and :math:`w_b = \sum_{k \le b} \sigma_k \dot q_k`:

.. math::
    H_{ij} = \sigma_i\sigma_j \sum_{a \ge i} \sum_{b \ge j} K_{ab} \;(K_{aa} = J_a), \qquad
    (M_0\dot q)_i = \sigma_i \sum_{a > b} \Sigma_{ab}\,([a \ge i]\,w_b^2 - [b \ge i]\,w_a^2),

    G_i = \sigma_i \sum_{a \ge i} (g\beta_a + g_x\gamma_a)\cos\phi_a + (g_x\beta_a - g\gamma_a)\sin\phi_a .

Every product is written parameter factors first, and every sum parameter terms first, so
that each coefficient (:math:`J_1 + J_2`, :math:`2 l_1\beta_2`, :math:`g\beta_2`, ...) is one
parameter-only value, which :mod:`~derive.codegen.hoist` computes once at setup: the step
multiplies it by one cosine or sine.  A coefficient of a term folded to zero (``lcy``, ``gx`` at
their defaults) is the constant 0 and CasADi drops the term with its sine or cosine.  The
values equal those of the :math:`O(n)` programs to rounding (the same model; the
``tests/test_dense.py`` comparison).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from .plant import layout_slices

__all__ = ["dense_model"]


def dense_model(q: ca.SX, qd: ca.SX | None, p: ca.SX, n: int) -> tuple[list[list[Any]], list[Any]]:
    """H0(q) with the armature on its diagonal, and M0(q, qd) qd + G0(q), of the chain ``p``.

    Parameters
    ----------
    q, qd : casadi.SX
        Joint angles and rates (n each); ``qd=None`` leaves the velocity terms out.
    p : casadi.SX
        The chain's parameters in the layout of ``PARAM_LAYOUT`` (folded rows as constants).
    n : int

    Returns
    -------
    H : list of list of casadi.SX
        n x n, symmetric (the same SX for H[i][j] and H[j][i]).
    h : list of casadi.SX
        n entries of M0 qd + G0 (no friction).
    """
    at = layout_slices(p, n)
    l, m, lc, lcy, inertia = at["l"], at["m"], at["lc"], at["lcy"], at["I"]
    sense, offset, arm = at["sense"], at["offset"], at["armature"]
    g, gx = at["g"][0], at["gx"][0]
    tail = [None] * n  # sum of the masses beyond link a
    acc = ca.SX(0.0)
    for a in range(n - 1, -1, -1):
        tail[a] = acc
        acc = m[a] + acc
    beta = [m[a] * lc[a] + l[a] * tail[a] for a in range(n)]
    gamma = [m[a] * lcy[a] for a in range(n)]
    J = [inertia[a] + m[a] * (lc[a] * lc[a] + lcy[a] * lcy[a]) + (l[a] * l[a]) * tail[a] for a in range(n)]
    r = [sense[k] * q[k] + offset[k] for k in range(n)]
    pairs = [(a, b) for a in range(n) for b in range(a)]
    rel = {}
    for a, b in pairs:
        ang = r[b + 1]
        for k in range(b + 2, a + 1):
            ang = ang + r[k]
        rel[a, b] = (ca.cos(ang), ca.sin(ang))
    cphi, sphi, ang = [], [], None
    for k in range(n):
        ang = r[k] if ang is None else ang + r[k]
        cphi.append(ca.cos(ang))
        sphi.append(ca.sin(ang))

    H = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            sij = sense[i] * sense[j]
            const = ca.SX(0.0)
            for a in range(max(i, j), n):
                const = const + J[a]
            const = sij * const
            if i == j:
                const = const + arm[i]
            terms = const
            for a, b in pairs:
                mult = int(a >= i and b >= j) + int(b >= i and a >= j)
                if mult:
                    c_ab, s_ab = rel[a, b]
                    k_c = (mult * sij) * (l[b] * beta[a])
                    k_s = (mult * sij) * (l[b] * gamma[a])
                    terms = terms + (k_c * c_ab - k_s * s_ab)
            H[i][j] = H[j][i] = terms

    h = []
    w2 = []
    if qd is not None:
        w = None
        for k in range(n):
            w = sense[k] * qd[k] if w is None else w + sense[k] * qd[k]
            w2.append(w * w)
    for i in range(n):
        acc = ca.SX(0.0)
        if qd is not None:
            for a, b in pairs:
                d = (w2[b] if a >= i else ca.SX(0.0)) - (w2[a] if b >= i else ca.SX(0.0))
                c_ab, s_ab = rel[a, b]
                k_s = sense[i] * (l[b] * beta[a])
                k_c = sense[i] * (l[b] * gamma[a])
                acc = acc + (k_s * s_ab + k_c * c_ab) * d
        for a in range(i, n):
            k_cos = sense[i] * (g * beta[a] + gx * gamma[a])
            k_sin = sense[i] * (gx * beta[a] - g * gamma[a])
            acc = acc + (k_cos * cphi[a] + k_sin * sphi[a])
        h.append(acc)
    return H, h
