"""Friction and armature: the per-joint terms beyond the paper's rigid link.

Which rows of the parameter table (``derive.model.params.PARAM_LAYOUT``) are joint terms, the
width of the smooth sign with which a controller compensates its nominal Coulomb friction, and
the velocities that compensation may use (docs/conventions.md, section 9).  Numbers only: the
plant, the models and the generated C read these constants.
"""

from __future__ import annotations

from .params import PARAM_LAYOUT

__all__ = ["JOINT_TERM_NAMES", "JOINT_TERMS", "FRICTION_WIDTH", "FRICTION_MODES", "FRICTION_COMPENSATION"]

#: The rows of the parameter layout that are joint terms: viscous and Coulomb friction and the
#: reflected rotor inertia (each per joint, default 0).
JOINT_TERM_NAMES = ("fv", "fc", "armature")

#: The per-joint friction and armature rows of ``PARAM_LAYOUT`` (a view of it: name, unit,
#: meaning).  All default to 0, so a file without them describes the paper's rigid model; a robot
#: file writes them only when one is nonzero.  The plant adds ``fv qd + fc sgn(qd)`` to the torque
#: it must overcome and ``armature`` to the diagonal of H; a controller's nominal model has the
#: armature in H0 and compensates the friction with the smooth sign ``tanh(qd / FRICTION_WIDTH)``
#: (docs/conventions.md).
JOINT_TERMS = tuple((name, unit, meaning) for name, _pj, unit, meaning, *_ in PARAM_LAYOUT if name in JOINT_TERM_NAMES)

#: Width [rad/s] of the smooth sign ``tanh(qd / FRICTION_WIDTH)`` with which a controller
#: compensates its nominal Coulomb friction ``fc0`` (the numpy reference and the generated C
#: alike): below about this rate the compensation fades, so that it does not chatter at rest.
#: The plant, the inverse dynamics and the forward dynamics use the sign itself.
FRICTION_WIDTH = 0.01

#: The velocity a controller's friction compensation ``fv0 v + fc0 tanh(v / FRICTION_WIDTH)``
#: is computed from (``[controller] friction_compensation``): ``reference``, the reference
#: velocity q_d' fed forward (the default: the Coulomb term is already there when the joint
#: is at rest or reverses, where the friction is largest and the measured velocity, hence a
#: measured-velocity compensation, is zero), or ``measured``, the measured velocity qd.
FRICTION_MODES = ("reference", "measured")
FRICTION_COMPENSATION = "reference"
