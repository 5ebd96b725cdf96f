"""The chain's parameter table: one row per field of the planar link, in its flat layout.

:data:`PARAM_LAYOUT` is the one source of the chain's fields.  ``PlanarChain`` (its fields,
``as_vector``, the keys of a robot file's ``[nominal]`` / ``[actual]`` table, which are
required and which default), the CasADi kernels' ``p`` / ``pa`` inputs, the C struct
``smcN_chain`` and the docs' key tables (docs/robot-files.md, tools/docs/robot_keys.py) all read it.
This module imports nothing of the package.
"""

from __future__ import annotations

__all__ = ["PARAM_LAYOUT", "PARAM_RULES", "param_count", "required_rows", "defaulted_rows"]

#: The chain's parameters in their one flat layout: ``PlanarChain.as_vector()``, the CasADi
#: kernels' ``p``/``pa`` inputs, ``DynamicsModel.params`` and the C struct ``smcN_chain`` all
#: follow this table, in this order.  Columns: name, per joint (else one scalar), unit,
#: meaning, the rule a valid value obeys (see :data:`PARAM_RULES`) and the default (None: the
#: value is required; otherwise the value that makes the term vanish, which a generator may fold
#: into constants when a robot holds it everywhere).  The first five rows
#: are the paper's link (the layout of smcgen before the general link); the rows after them
#: have defaults that make the link the paper's (lcy = 0, offset = 0, sense = +1, gx = 0) and the
#: joint terms (``derive.model.joint_terms.JOINT_TERMS``: friction and armature, 0 = the paper's
#: rigid model).
PARAM_LAYOUT = (
    ("l", True, "m", "link length", "pos", None),
    ("m", True, "kg", "link mass", "pos", None),
    ("lc", True, "m", "centre of mass from the proximal joint, along the link", "finite", None),
    ("I", True, "kg m^2", "inertia about the centre of mass", "nonneg", None),
    ("g", False, "m/s^2", "gravity along -y in the plane of motion (0: horizontal arm)", "finite", None),
    ("gx", False, "m/s^2", "gravity along +x in the plane of motion", "finite", 0.0),
    ("lcy", True, "m", "centre of mass across the link (+90 degrees from it)", "finite", 0.0),
    ("offset", True, "rad", "angle of the link relative to the previous one at q = 0", "finite", 0.0),
    ("sense", True, "1", "joint axis parallel (+1) or antiparallel (-1) to the plane normal", "sign", 1.0),
    ("fv", True, "N m s/rad", "viscous friction", "nonneg", 0.0),
    ("fc", True, "N m", "Coulomb friction", "nonneg", 0.0),
    ("armature", True, "kg m^2", "reflected rotor inertia gr^2 I_rotor, added to H's diagonal", "nonneg", 0.0),
)

#: What each rule of :data:`PARAM_LAYOUT` admits (every value must also be finite).
PARAM_RULES = {
    "pos": "> 0",
    "nonneg": ">= 0",
    "finite": "finite",
    "sign": "exactly +1 or -1",
}


def param_count(n: int) -> int:
    """Length of the flat parameter vector of an n-link chain (:data:`PARAM_LAYOUT`)."""
    return sum(n if per_joint else 1 for _, per_joint, *_ in PARAM_LAYOUT)


def required_rows(per_joint: bool) -> tuple[str, ...]:
    """Names of the rows without a default (a robot file must give them), per joint or scalar,
    in layout order: ``l, m, lc, I`` and ``g``."""
    return tuple(name for name, pj, *_r, default in PARAM_LAYOUT if default is None and pj == per_joint)


def defaulted_rows(exclude: tuple[str, ...] = ()) -> tuple[tuple[str, bool, float], ...]:
    """``(name, per joint, default)`` of the rows with a default, in layout order, without the
    names in ``exclude``."""
    return tuple(
        (name, pj, float(default))
        for name, pj, *_r, default in PARAM_LAYOUT
        if default is not None and name not in exclude
    )
