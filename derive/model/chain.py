"""Robot description: the planar n-link revolute chain and its TOML files.

Conventions (the general planar link; docs/general_link.md has the figure in words)
-----------------------------------------------------------------------------------
* Link k's frame has its origin at joint k and its x-axis towards joint k+1; ``l[k]`` is the
  distance between the two joints (for the last link a reference length, which does not
  enter the dynamics).
* The absolute angle of link k (of its x-axis from the base x-axis, counter-clockwise) is
  ``phi_k = phi_{k-1} + sense[k] q_k + offset[k]`` with ``phi_0 = 0``: ``sense[k]`` is +1 when
  the joint axis is parallel to the plane normal (q counter-clockwise), -1 when antiparallel;
  ``offset[k]`` is the link's angle relative to link k-1 at q_k = 0.
* Link k has mass ``m[k]``, centre of mass at ``(lc[k], lcy[k])`` in its frame (``lc`` along
  the link, ``lcy`` across it, +90 degrees from the link's direction), and inertia ``I[k]``
  about its centre of mass (axis normal to the plane of motion).
* Gravity is the vector ``(gx, -g)`` in the base's plane coordinates: ``g`` along -y (the
  paper's convention; ``g = 0`` for a horizontal arm), ``gx`` along +x.
* With ``lcy = 0``, ``offset = 0``, ``sense = +1`` and ``gx = 0`` (the defaults) the link is the
  paper's: q_1 from the base x-axis, q_i relative to link i-1, counter-clockwise positive,
  centre of mass on the line between the joints, gravity along -y.


The chain's fields are the rows of the parameter table :data:`~derive.model.params.PARAM_LAYOUT`
(which are required, which default and to what); what may be checked of a number alone is
checked here, what needs the whole description in :mod:`derive.model.validate`.  The rest of a
robot description lives beside it: the controller and the whole robot in
:mod:`derive.model.spec`, the payload merge in :mod:`derive.model.payload`, the TOML files in
:mod:`derive.model.robotfile`.  This module knows nothing of sympy or CasADi; it only holds and
validates numbers.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .joint_terms import JOINT_TERM_NAMES
from .params import PARAM_LAYOUT, PARAM_RULES, defaulted_rows, param_count, required_rows
from .payload import compose_payload
from .validate import RobotError, RobotWarning, as_floats, check_band

__all__ = ["PlanarChain"]

#: The per-link fields a robot file must give (``l, m, lc, I``; ``g`` is the scalar one).
_FIELDS = required_rows(per_joint=True)
#: Per-link fields of the general planar link that a file may omit, with their defaults (the
#: paper's link): centre of mass across the link, zero-angle offset, joint sense.
_GENERAL_FIELDS = tuple((name, default) for name, pj, default in defaulted_rows(JOINT_TERM_NAMES) if pj)
#: The keys of a robot file's chain table: every row of the layout, then the payload sub-table.
_KEYS = tuple(name for name, *_ in PARAM_LAYOUT) + ("payload",)
#: The scalar fields (gravity ``g`` and ``gx``).
_SCALARS = tuple(name for name, per_joint, *_ in PARAM_LAYOUT if not per_joint)
#: Each row's rule (a key of PARAM_RULES).
_RULE = {name: rule for name, _pj, _u, _m, rule, _d in PARAM_LAYOUT}
#: The per-link rows other than the joint terms whose rule bounds the sign (``l``, ``m``: > 0;
#: ``I``: >= 0), checked link by link in layout order.
_SIGNED = tuple(
    (name, rule)
    for name, per_joint, _u, _m, rule, _d in PARAM_LAYOUT
    if per_joint and rule in ("pos", "nonneg") and name not in JOINT_TERM_NAMES
)


def _check_rule(name: str, k: int, x: float, rule: str) -> None:
    """Raise ``'NAME[k+1]' must be <rule>, got X`` if the finite ``x`` breaks a sign rule."""
    if (rule == "pos" and x <= 0) or (rule == "nonneg" and x < 0):
        raise RobotError(f"'{name}[{k + 1}]' must be {PARAM_RULES[rule]}, got {x!r}")


@dataclass(frozen=True)
class PlanarChain:
    """Numbers describing a planar chain of ``n`` revolute links.

    Parameters
    ----------
    l, m, lc, I : sequence of float
        Per-link length [m], mass [kg], centre-of-mass distance from the proximal joint
        along the link [m] and inertia about the centre of mass [kg m^2], each of length n.
    g : float
        Gravity in the plane of motion [m/s^2], acting along -y (0 for a horizontal arm).
    lcy, offset, sense : sequence of float, optional
        The general planar link (module docstring): centre of mass across the link [m],
        zero-angle offset of each joint [rad], joint sense (+1 or -1).  Default: zeros, zeros
        and ones, the paper's link.
    gx : float
        Gravity along +x in the plane of motion [m/s^2] (default 0).
    fv, fc, armature : sequence of float, optional
        Per-joint viscous friction [N m s/rad], Coulomb friction [N m] and reflected rotor
        inertia [kg m^2] (:data:`~derive.model.joint_terms.JOINT_TERMS`); None means zeros.

    Raises
    ------
    RobotError
        On n < 1, arrays of different lengths, non-finite numbers, l <= 0, m <= 0, I < 0 or a
        sense other than +1 / -1 or a negative joint term.  An ``lc`` outside ``[0, l]`` is
        physical (a counterweight) and only warns (not when the centre of mass is off the joint
        line, lcy != 0, as it is in most imported robots).
    """

    # The fields are typed as __post_init__ leaves them: tuples of n floats, never None (None is
    # the constructor's "default", which __post_init__ replaces; the constructor's own signature is
    # the __init__ below, for the type checker only).
    l: tuple[float, ...]
    m: tuple[float, ...]
    lc: tuple[float, ...]
    I: tuple[float, ...]
    g: float = 0.0
    lcy: tuple[float, ...] = None  # type: ignore[assignment]
    offset: tuple[float, ...] = None  # type: ignore[assignment]
    sense: tuple[float, ...] = None  # type: ignore[assignment]
    gx: float = 0.0
    fv: tuple[float, ...] = None  # type: ignore[assignment]
    fc: tuple[float, ...] = None  # type: ignore[assignment]
    armature: tuple[float, ...] = None  # type: ignore[assignment]

    if TYPE_CHECKING:  # what the dataclass's generated __init__ accepts

        def __init__(
            self,
            l: Sequence[float],
            m: Sequence[float],
            lc: Sequence[float],
            I: Sequence[float],
            g: float = 0.0,
            lcy: Sequence[float] | None = None,
            offset: Sequence[float] | None = None,
            sense: Sequence[float] | None = None,
            gx: float = 0.0,
            fv: Sequence[float] | None = None,
            fc: Sequence[float] | None = None,
            armature: Sequence[float] | None = None,
        ) -> None: ...

    def __post_init__(self) -> None:
        arrays: dict[str, tuple[float, ...]] = {}
        for name in _FIELDS:
            arrays[name] = as_floats(name, getattr(self, name))
            object.__setattr__(self, name, arrays[name])
        n = len(self.l)
        if n < 1:
            raise RobotError("a chain needs at least one link (n >= 1), got n = 0")
        for name, default in _GENERAL_FIELDS:
            v = getattr(self, name)
            arrays[name] = (float(default),) * n if v is None else as_floats(name, v)
            object.__setattr__(self, name, arrays[name])
        for name in _FIELDS[1:] + tuple(k for k, _ in _GENERAL_FIELDS):
            if len(arrays[name]) != n:
                raise RobotError(
                    f"'{name}' has {len(arrays[name])} entries but 'l' has {n}; all link arrays need length n"
                )
        for name in _SCALARS:
            v = getattr(self, name)
            if (
                isinstance(v, (bool, np.bool_))
                or not isinstance(v, (int, float, np.integer, np.floating))
                or not math.isfinite(v)
            ):
                raise RobotError(f"'{name}' must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for k in range(n):
            if self.sense[k] not in (1.0, -1.0):
                raise RobotError(f"'sense[{k + 1}]' must be 1 or -1, got {self.sense[k]!r}")
        for k in range(n):
            for name, rule in _SIGNED:
                _check_rule(name, k, getattr(self, name)[k], rule)
            if not 0.0 <= self.lc[k] <= self.l[k] and self.lcy[k] == 0.0:
                warnings.warn(
                    f"lc[{k + 1}] = {self.lc[k]!r} lies outside [0, l[{k + 1}]] = [0, {self.l[k]!r}]"
                    " (a counterweight? kept as given)",
                    RobotWarning,
                    stacklevel=3,
                )
        self._init_joint_terms(n)

    def _init_joint_terms(self, n: int) -> None:
        """Normalise fv, fc, armature (JOINT_TERMS): None -> zeros; n finite entries >= 0."""
        for name in JOINT_TERM_NAMES:
            v = getattr(self, name)
            vals = (0.0,) * n if v is None else as_floats(name, v)
            if len(vals) != n:
                raise RobotError(f"'{name}' has {len(vals)} entries but 'l' has {n}; all link arrays need length n")
            for k, x in enumerate(vals):
                _check_rule(name, k, x, _RULE[name])
            check_band(name, vals)
            object.__setattr__(self, name, tuple(vals))

    @property
    def has_joint_terms(self) -> bool:
        """True when any of fv, fc, armature is nonzero."""
        return any(any(getattr(self, k)) for k in JOINT_TERM_NAMES)

    @property
    def n(self) -> int:
        """Number of links."""
        return len(self.l)

    @property
    def is_paper_link(self) -> bool:
        """True when every link is the paper's (lcy = 0, offset = 0, sense = +1) and gx = 0."""
        return self.gx == 0.0 and all(v == d for name, d in _GENERAL_FIELDS for v in getattr(self, name))

    def as_vector(self) -> tuple[float, ...]:
        """Flat parameter vector in the order of :data:`PARAM_LAYOUT`: ``[l1..ln, m1..mn, lc1..lcn,
        I1..In, g, gx, lcy1..lcyn, offset1..offsetn, sense1..sensen, fv1..fvn, fc1..fcn,
        armature1..armaturen]`` (the C layout, :func:`param_count` entries)."""
        out: tuple[float, ...] = ()
        for name, per_joint, *_ in PARAM_LAYOUT:
            v = getattr(self, name)
            out += tuple(v) if per_joint else (v,)
        return out

    @classmethod
    def from_vector(cls, n: int, p: Sequence[float]) -> "PlanarChain":
        """Inverse of :meth:`as_vector` for an n-link chain."""
        if len(p) != param_count(n):
            raise RobotError(f"a parameter vector of an n = {n} chain has {param_count(n)} entries, got {len(p)}")
        d: dict[str, Any] = {}
        k = 0
        for name, per_joint, *_ in PARAM_LAYOUT:
            if per_joint:
                d[name], k = tuple(p[k : k + n]), k + n
            else:
                d[name], k = p[k], k + 1
        return cls(**d)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict suitable for TOML output, in the order of :data:`PARAM_LAYOUT`: the
        required rows always, a row with a default (the general link, the joint terms) only where
        some entry differs from it (so a paper-style chain gives the same dict as before them)."""
        d: dict[str, Any] = {}
        for name, per_joint, *_r, default in PARAM_LAYOUT:
            v = getattr(self, name)
            if default is None or any(x != default for x in (v if per_joint else (v,))):
                d[name] = list(v) if per_joint else v
        return d

    @classmethod
    def paper_nominal(cls) -> "PlanarChain":
        """Nominal column of the paper's Table A (horizontal arm, g = 0)."""
        return cls(l=[1.0, 1.0], m=[1.0, 1.0], lc=[0.5, 0.5], I=[0.0833, 0.0833], g=0.0)

    @classmethod
    def paper_actual(cls, lc1: float = 0.7) -> "PlanarChain":
        """Actual column of Table A; ``lc1`` = 0.7 by default (0.5 is the appendix reading)."""
        return cls(l=[1.0, 1.0], m=[1.0, 1.5], lc=[lc1, 0.7], I=[0.0833, 0.1513], g=0.0)

    @classmethod
    def uniform(cls, n: int, l: float = 1.0, m: float = 1.0, g: float = 0.0) -> "PlanarChain":
        """n identical slender rods: lc = l/2 and I = m l^2 / 12."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise RobotError(f"n must be an integer >= 1, got {n!r}")
        n = int(n)
        return cls(l=[l] * n, m=[m] * n, lc=[l / 2] * n, I=[m * l * l / 12.0] * n, g=g)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "") -> "PlanarChain":
        """Build from a mapping with keys l, m, lc, I and g (all required: a missing ``g`` is
        an error, not 0, since a vertical arm modelled without gravity is silently wrong), the
        general link's optional gx, lcy, offset, sense, the optional joint terms fv, fc,
        armature (:data:`~derive.model.joint_terms.JOINT_TERMS`) and an optional ``payload`` table
        (:data:`~derive.model.payload.PAYLOAD_KEYS`), composed into the last link by
        :func:`~derive.model.payload.compose_payload`."""
        unknown = sorted(set(data) - set(_KEYS))
        if unknown:
            raise RobotError(f"{where}unknown key {unknown[0]!r} (expected {', '.join(_KEYS)})")
        missing = [k for k in _FIELDS if k not in data]
        if missing:
            raise RobotError(f"{where}missing key '{missing[0]}'")
        try:
            chain = cls(**{name: data[name] for name, *_ in PARAM_LAYOUT if name in data})
        except RobotError as exc:
            raise RobotError(f"{where}{exc}") from None
        if "g" not in data:  # after the values' checks, so that a bad value is reported first
            raise RobotError(f"{where}missing key 'g' (gravity along -y in m/s^2; write g = 0.0 for a horizontal arm)")
        if "payload" in data:
            chain = compose_payload(chain, data["payload"], where)
        return chain
