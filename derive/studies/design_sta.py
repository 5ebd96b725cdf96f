r"""Gains of the super-twisting law (``law = "sta"``) from a bound on the perturbation's rate.

On the surface :math:`\sigma = \dot e + c e` the law :math:`\tau = H_0(\ddot q_d - c\dot e + u) +
M_0\dot q + G_0` leaves, with the nominal model's error and the disturbance lumped into
:math:`\varphi = \Delta H\ddot q + \Delta M\dot q + \Delta G + d` (module
:mod:`~derive.studies.design`), :math:`\dot\sigma = u + \rho`, :math:`\rho = H_0^{-1}\varphi` (to
first order in the model error).  The super-twisting normal form

.. math::
    \dot\sigma = -k_1|\sigma|^{1/2}\mathrm{sgn}(\sigma) + v, \qquad
    \dot v = -k_2\,\mathrm{sgn}(\sigma) + \dot\rho

reaches :math:`\sigma = \dot\sigma = 0` in finite time when :math:`|\dot\rho_i| \le L_i` and the
gains meet one of two sufficient conditions (per joint):

* **Moreno–Osorio** (the quadratic strict Lyapunov function of Moreno & Osorio, "Strict
  Lyapunov functions for the super-twisting algorithm", IEEE TAC 57(4), 2012:
  :math:`V = \zeta^T P \zeta`, :math:`\zeta = (|\sigma|^{1/2}\mathrm{sgn}\,\sigma, v)`,
  :math:`P = \tfrac12\begin{pmatrix}4k_2 + k_1^2 & -k_1\\ -k_1 & 2\end{pmatrix}`): the range of
  gains in which :math:`\dot V < 0` for every perturbation rate :math:`|\dot\rho| \le L`,
  :math:`k_1 > 0` and :math:`k_2 > L + 2L^2/k_1^2` (worked out in docs/laws.md; finite-time
  convergence then follows from the homogeneity of V);
* **Levant** (Levant, "Sliding order and sliding accuracy in sliding mode control", IJC
  58(6), 1993, and "Robust exact differentiation via sliding mode technique", Automatica 34,
  1998, with the control gain 1): :math:`k_2 > L` and :math:`k_1^2 \ge 4L\,(k_2 + L)/(k_2 - L)`.

``L`` is :func:`~derive.studies.design.condition_bound` with ``reading="sta"``: the lyapunov
reading's :math:`|\tfrac{d}{dt}(H_0^{-1}\varphi)_i|` evaluated along the first-order sliding
motion :math:`e = e_0 e^{-ct}`.  What this does not cover: the control-gain mismatch
:math:`H^{-1}H_0 \ne I` multiplying u (the margin must absorb it), and the first seconds'
reaching phase.  A margin m > 1 is applied to L before the gains are formed, so the proposed
gains satisfy the chosen condition strictly for the evaluated L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["STA_RULES", "StaCheck", "sta_check", "sta_propose"]

#: The gain conditions ``design --law sta`` knows, default first.
STA_RULES = ("moreno-osorio", "levant")


@dataclass
class StaCheck:
    """One condition checked per joint.

    Attributes
    ----------
    rule : str
    ok : numpy.ndarray of bool, shape (n,)
    ratio : numpy.ndarray, shape (n,)
        How far the gains are from the limit of the failing (or tightest) inequality: the
        gain over its required value (> 1 met, < 1 short by ``1 - ratio``).
    which : list of str
        Per joint, the inequality that ``ratio`` refers to.
    required : numpy.ndarray, shape (n,)
        The required value of that inequality's gain.
    """

    rule: str
    ok: np.ndarray
    ratio: np.ndarray
    which: list
    required: np.ndarray

    def text(self, j: int) -> str:
        """One line for joint j (0-based)."""
        verdict = "met" if self.ok[j] else f"FAILS, short by {100 * (1 - self.ratio[j]):.3g} %"
        return (
            f"joint {j + 1}: {self.which[j]} needs {self.required[j]:.6g}, "
            f"has {self.ratio[j] * self.required[j]:.6g} ({verdict})"
        )


def sta_check(k1, k2, L, rule: str = "moreno-osorio") -> StaCheck:
    """Check super-twisting gains against ``rule`` for a perturbation-rate bound L (per joint)."""
    k1, k2, L = (np.asarray(x, float) for x in (k1, k2, L))
    n = L.size
    ok = np.zeros(n, bool)
    ratio = np.zeros(n)
    which, req = [], np.zeros(n)
    for j in range(n):
        if rule == "moreno-osorio":
            if not k1[j] > 0:
                which.append("k1 > 0")
                req[j], ratio[j], ok[j] = 0.0, 0.0, False
                continue
            need = L[j] + 2.0 * L[j] ** 2 / k1[j] ** 2
            which.append("k2 > L + 2 L^2 / k1^2")
            req[j] = need
            ratio[j] = k2[j] / need if need > 0 else math.inf
            ok[j] = bool(k2[j] > need) or (need == 0 and k2[j] >= 0)
        elif rule == "levant":
            if not k2[j] > L[j]:
                which.append("k2 > L")
                req[j] = L[j]
                ratio[j] = k2[j] / L[j] if L[j] > 0 else math.inf
                ok[j] = False
                continue
            need = math.sqrt(4.0 * L[j] * (k2[j] + L[j]) / (k2[j] - L[j]))
            which.append("k1 >= sqrt(4 L (k2 + L) / (k2 - L))")
            req[j] = need
            ratio[j] = k1[j] / need if need > 0 else math.inf
            ok[j] = bool(k1[j] >= need)
        else:
            raise ValueError(f"unknown super-twisting rule {rule!r} (choose from {', '.join(STA_RULES)})")
    return StaCheck(rule=rule, ok=ok, ratio=ratio, which=which, required=req)


def sta_propose(L, margin: float = 1.2, rule: str = "moreno-osorio") -> tuple[np.ndarray, np.ndarray]:
    """(k1, k2) meeting ``rule`` for the bound ``margin * L``: Moreno–Osorio k1 = 2 sqrt(L'),
    k2 = 3.5 L' (2.33 x the condition's L' + 2 L'^2 / k1^2 = 1.5 L': the room covers the
    control-gain mismatch the bound leaves out); Levant k2 = 2 L', k1 = sqrt(4 L' (k2 + L') / (k2 - L')) =
    sqrt(12 L'), with L' = margin L (a floor of 1e-6 keeps the gains > 0 for L = 0)."""
    if not margin >= 1.0:
        raise ValueError(f"margin must be >= 1, got {margin!r}")
    Lm = np.maximum(margin * np.asarray(L, float), 1e-6)
    if rule == "moreno-osorio":
        k1 = 2.0 * np.sqrt(Lm)
        k2 = 3.5 * Lm
    elif rule == "levant":
        k2 = 2.0 * Lm
        k1 = np.sqrt(4.0 * Lm * (k2 + Lm) / (k2 - Lm))
    else:
        raise ValueError(f"unknown super-twisting rule {rule!r} (choose from {', '.join(STA_RULES)})")
    return k1, k2
