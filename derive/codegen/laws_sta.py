r"""The super-twisting algorithm (second-order sliding mode) as CasADi expressions.

On the first-order surface :math:`\sigma = \dot e + c\,e` (no acceleration needed), with the
integral state :math:`z = -v` held in the controller's switching state:

.. math::
    u = -k_1 |\sigma|^{1/2}\,\mathrm{sgn}(\sigma) - k_3\sigma - z, \qquad \dot z = k_2\,\mathrm{sgn}(\sigma),

    \tau = H_0(q)(\ddot q_d - c\dot e + u) + M_0\dot q + G_0 \;(+\text{friction compensation}),
    \qquad \tau_{sw} = H_0(q)\,u .

With the nominal model exact, :math:`\dot\sigma = u + \rho` where :math:`\rho = H^{-1}\times`
(the model error and the disturbance), which is the super-twisting normal form; :math:`k_3 = 0`
is the classic law, :math:`k_3 > 0` the generalised (linear + STA) one.  The gains travel in the
existing fields of ``smcN_params``: ``c`` the slope, ``kv`` k1, ``w`` k2, ``kp`` k3 (docs/laws.md).
The sampled step advances :math:`z_{k+1} = z_k + \Delta t\,k_2\,\mathrm{sgn}(\sigma_k)` (forward
Euler, the same as the dsmc switching state).
"""

from __future__ import annotations

from typing import Mapping

import casadi as ca

__all__ = ["sta_gains", "sta_rate", "sta_surface", "sta_u"]


def sta_gains(gains: Mapping[str, ca.SX]) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(c, k1, k2, k3)`` of the super-twisting law from the shared gain vectors."""
    return gains["c"], gains["kv"], gains["w"], gains["kp"]


def sta_surface(e: ca.SX, ed: ca.SX, gains: Mapping[str, ca.SX]) -> ca.SX:
    """sigma = e' + c e."""
    c = gains["c"]
    return ed + c * e


def sta_u(s: ca.SX, z: ca.SX, gains: Mapping[str, ca.SX]) -> ca.SX:
    """u = -k1 |s|^(1/2) sgn(s) - k3 s - z (elementwise)."""
    _, k1, _, k3 = sta_gains(gains)
    return -(k1 * (ca.sign(s) * ca.sqrt(ca.fabs(s))) + k3 * s + z)


def sta_rate(s: ca.SX, gains: Mapping[str, ca.SX]) -> ca.SX:
    """z' = k2 sgn(s)."""
    return gains["w"] * ca.sign(s)
