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

This module knows nothing of sympy or CasADi; it only holds and validates numbers.
"""

from __future__ import annotations

import math
import re
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .laws import CONTROL_LAWS, ROBOT_LAWS, SWITCHING_READINGS

if sys.version_info >= (3, 11):  # pragma: no cover - depends on the interpreter
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: a float array (annotations)
FloatArray = NDArray[np.float64]

__all__ = [
    "RobotError",
    "RobotWarning",
    "PlanarChain",
    "ControllerSpec",
    "RobotSpec",
    "validate_case",
    "validate_limits",
    "load_robot",
    "dump_robot",
    "SWITCHING_READINGS",
    "CONTROL_LAWS",
    "ROBOT_LAWS",
    "PARAM_LAYOUT",
    "NAME_RULE",
    "check_name",
    "derived_name",
    "BAND",
    "mass_matrix",
    "check_usable",
    "JOINT_TERMS",
    "FRICTION_WIDTH",
    "FRICTION_MODES",
    "FRICTION_COMPENSATION",
    "PARAM_RULES",
    "param_count",
    "PAYLOAD_KEYS",
    "compose_payload",
]

# the laws and readings: one table each (derive/model/laws.py), their names re-exported here


def sta_k1_default(W: Iterable[float]) -> tuple[float, ...]:
    """k1 of the super-twisting law when a robot file gives none: Levant's classic pair
    k1 = 1.5 sqrt(L), k2 = 1.1 L read backwards from k2 = W (so L = W / 1.1)."""
    return tuple(1.5 * math.sqrt(max(float(w), 0.0) / 1.1) for w in W)


_FIELDS = ("l", "m", "lc", "I")
#: Per-link fields of the general planar link that a file may omit, with their defaults (the
#: paper's link): centre of mass across the link, zero-angle offset, joint sense.
_GENERAL_FIELDS = (("lcy", 0.0), ("offset", 0.0), ("sense", 1.0))
_ALL_KEYS = _FIELDS + ("g", "gx") + tuple(k for k, _ in _GENERAL_FIELDS)

#: The chain's parameters in their one flat layout: ``PlanarChain.as_vector()``, the CasADi
#: kernels' ``p``/``pa`` inputs, ``DynamicsModel.params`` and the C struct ``smcN_chain`` all
#: follow this table, in this order.  Columns: name, per joint (else one scalar), unit,
#: meaning, the rule a valid value obeys (see :data:`PARAM_RULES`) and the default (None: the
#: value is required; otherwise the value that makes the term vanish, which a generator may fold
#: into constants when a robot holds it everywhere).  The first five rows
#: are the paper's link (the layout of smcgen before the general link); the rows after them
#: have defaults that make the link the paper's (lcy = 0, offset = 0, sense = +1, gx = 0) and the
#: joint terms (:data:`JOINT_TERMS`: friction and armature, 0 = the paper's rigid model).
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


# --- joint terms (friction, armature) ---------------------------------------------------------
_JOINT_TERM_NAMES = ("fv", "fc", "armature")
#: The per-joint friction and armature rows of :data:`PARAM_LAYOUT` (a view of it: name, unit,
#: meaning).  All default to 0, so a file without them describes the paper's rigid model; a robot
#: file writes them only when one is nonzero.  The plant adds ``fv qd + fc sgn(qd)`` to the torque
#: it must overcome and ``armature`` to the diagonal of H; a controller's nominal model has the
#: armature in H0 and compensates the friction with the smooth sign ``tanh(qd / FRICTION_WIDTH)``
#: (docs/conventions.md).
JOINT_TERMS = tuple((name, unit, meaning) for name, _pj, unit, meaning, *_ in PARAM_LAYOUT if name in _JOINT_TERM_NAMES)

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


# --- payload at the tip -------------------------------------------------------------------
#: Keys of a chain table's optional ``payload`` sub-table (``[nominal.payload]``,
#: ``[actual.payload]``): name, unit, meaning.  All default to 0 (no payload).
PAYLOAD_KEYS = (
    ("mass", "kg", "payload mass"),
    ("x", "m", "payload centre of mass from joint n, along the last link"),
    ("y", "m", "payload centre of mass across the last link (+90 degrees from it)"),
    ("I", "kg m^2", "payload inertia about its own centre of mass (axis normal to the plane)"),
)


class RobotError(ValueError):
    """A robot description (arguments or file) that cannot be used; the message says why."""


# --- what input may be (docs/trust.md) ------------------------------------------------------
#: A robot's ``name`` lands in C comments, Markdown, Make/CMake comments and TOML: it must match
#: this pattern (whole string), which no context can misread.
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
NAME_RULE = "1 to 64 ASCII characters: a letter, then letters, digits, '_' or '-'"


def check_name(value: Any, what: str = "'name'") -> str:
    """Return ``value`` if it obeys :data:`NAME_RULE`.

    Raises
    ------
    RobotError
        ``WHAT must be <the rule>; got <value, escaped>`` otherwise (also for non-strings).
    """
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        shown = ascii(value) if len(ascii(value)) <= 80 else ascii(value)[:70] + "..."
        raise RobotError(f"{what} must be {NAME_RULE}; got {shown}")
    return value


def derived_name(base: str, suffix: str) -> str:
    """``base + suffix`` within the 64 characters of :data:`NAME_RULE` (``base`` is shortened).

    Used for the names ``design`` (``_design``) and ``montecarlo`` (``_runK``) write back.
    """
    return check_name(base[: 64 - len(suffix)] + suffix)


#: Every nonzero number a robot file or an option gives lies in a magnitude band of its SI unit
#: (docs/trust.md).  Top edge 1e6 (1e18 for I and tau_max, of dimension kg m^2): with n <= 30 (the
#: generator's MAX_N) every entry of H is at most n^3 * 1e18 ~ 2.7e22, so the largest torque term
#: H0 (Kp |e| + W) with |e| <= pi, Kp = alpha^2 <= 1e12, is ~3e35, inside float's 3.4e38 (one
#: decade more overflows).  Bottom edge 1e-6 for the strictly positive l, m and gains (a micrometre, a
#: milligram: below that it is no arm, and m l^2 Kp >= 1e-30 stays a normal float); quantities
#: that may be 0 (lc, I, g, W, the case) only need a normal float (>= 1.18e-38) when nonzero.
BAND = (1e-6, 1e6)
_TINY = float(np.finfo(np.float32).tiny)
_BANDS = {
    "I": (_TINY, 1e18),
    "tau_max": (1e-18, 1e18),
    "lc": (_TINY, 1e6),
    "g": (_TINY, 1e6),
    "W": (_TINY, 1e6),
    "k3": (_TINY, 1e6),
    "case": (_TINY, 1e6),
    "lcy": (_TINY, 1e6),
    "gx": (_TINY, 1e6),
    "offset": (_TINY, 1e6),
    "fv": (_TINY, 1e18),
    "fc": (_TINY, 1e18),
    "armature": (_TINY, 1e18),
}
_EPS = {"double": 2.0**-52, "float": 2.0**-23}
_WHY_BAND = "so that H, tau and the gains stay finite and normal in single precision"


def _check_band(name: str, vals: Iterable[float], kind: str | None = None) -> None:
    lo, hi = _BANDS.get(kind or name, BAND)
    for k, v in enumerate(vals):
        if v != 0.0 and not lo <= abs(v) <= hi:
            raise RobotError(
                f"'{name}[{k + 1}]' = {v!r} is outside the usable range: a nonzero magnitude must "
                f"lie in [{lo:g}, {hi:g}] ({_WHY_BAND})"
            )


def mass_matrix(chain: "PlanarChain", q: Iterable[float]) -> FloatArray:
    """The inertia matrix H(q) in numpy, for the checks at load (no sympy, no CasADi).

    Parameters
    ----------
    chain : PlanarChain
        The chain.
    q : sequence of float
        Joint angles [rad], length n.

    Returns
    -------
    numpy.ndarray
        (n, n): the sum over links k of m_k Jv_k^T Jv_k + I_k Jw_k^T Jw_k, with Jv_k the Jacobian
        of link k's centre of mass and Jw_k = [sense_1 .. sense_k 0 .. 0] (the general link:
        absolute angles cumsum(sense q + offset), centre of mass at (lc, lcy) in the link frame),
        plus diag(armature).
    """
    sense = np.asarray(chain.sense, dtype=float)
    th = np.cumsum(sense * np.asarray(q, dtype=float) + np.asarray(chain.offset, dtype=float))
    H = np.zeros((chain.n, chain.n))
    for k in range(chain.n):
        perp = np.stack([-np.sin(th[: k + 1]), np.cos(th[: k + 1])], 1)
        arm = np.append(chain.l[:k], chain.lc[k])[:, None] * perp
        arm[k] -= chain.lcy[k] * np.array([np.cos(th[k]), np.sin(th[k])])  # d/dphi of lcy * perp
        Jv = np.cumsum(arm[::-1], axis=0)[::-1] * sense[: k + 1, None]  # row i: d(centre of mass k)/d q_i
        H[: k + 1, : k + 1] += chain.m[k] * (Jv @ Jv.T) + chain.I[k] * np.outer(sense[: k + 1], sense[: k + 1])
    return H + np.diag(chain.armature)


def check_usable(chain: "PlanarChain", precision: str = "double", where: str = "") -> None:
    """Check that ``chain`` makes a usable model in ``precision``.

    Rule (docs/trust.md): every number in its magnitude band (:data:`BAND`, ``_BANDS``); H(q)
    positive definite with condition number at most 1 / (4 n eps) at q = 0, q = pi and 32 fixed
    pseudo-random q: the rounding of H (norm ~ n eps |H|) then moves no eigenvalue by more than a
    quarter of the smallest one, so H and the LDL^T pivots of the solve stay positive.

    Parameters
    ----------
    chain : PlanarChain
        The chain (nominal or actual).
    precision : {"double", "float"}
        Whose unit roundoff eps applies.
    where : str
        Prefix of the message (e.g. ``"[nominal] "``).

    Raises
    ------
    RobotError
        One line with the entry or the q, the condition number and the limit.
    """
    for name, per_joint, *_ in PARAM_LAYOUT:
        v = getattr(chain, name)
        _check_band(name, v if per_joint else (v,))
    n, kmax = chain.n, 1.0 / (4.0 * chain.n * _EPS[precision])
    qs = [np.zeros(n), np.full(n, np.pi)] + list(np.random.default_rng(20021).uniform(-np.pi, np.pi, (32, n)))
    for q in qs:
        lam = np.linalg.eigvalsh(mass_matrix(chain, q))
        if not (np.all(np.isfinite(lam)) and lam[0] > 0.0 and lam[-1] <= kmax * lam[0]):
            cond = lam[-1] / lam[0] if lam[0] > 0.0 else float("inf")
            raise RobotError(
                f"{where}the inertia matrix H(q) at q = [{', '.join(f'{x:.3g}' for x in q)}] has "
                f"condition number {cond:.3g}, more than 1/(4 n eps) = {kmax:.3g} in {precision}: "
                "rounding can make it lose positive definiteness (masses, inertias or lengths out "
                "of proportion)"
            )


class RobotWarning(UserWarning):
    """A robot description that is usable but unusual (e.g. a centre of mass beyond the link);
    from a robot file the message starts with ``FILE:LINE: [table]`` like a :class:`RobotError`."""


def _as_floats(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise RobotError(f"'{name}' must be a list of numbers, got {values!r}")
    out = []
    for k, v in enumerate(values):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise RobotError(f"'{name}[{k + 1}]' must be a number, got {v!r}")
        fv = float(v)
        if not math.isfinite(fv):
            raise RobotError(f"'{name}[{k + 1}]' must be finite, got {v!r}")
        out.append(fv)
    return tuple(out)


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
        inertia [kg m^2] (:data:`JOINT_TERMS`); None means zeros.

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
            arrays[name] = _as_floats(name, getattr(self, name))
            object.__setattr__(self, name, arrays[name])
        n = len(self.l)
        if n < 1:
            raise RobotError("a chain needs at least one link (n >= 1), got n = 0")
        for name, default in _GENERAL_FIELDS:
            v = getattr(self, name)
            arrays[name] = (float(default),) * n if v is None else _as_floats(name, v)
            object.__setattr__(self, name, arrays[name])
        for name in _FIELDS[1:] + tuple(k for k, _ in _GENERAL_FIELDS):
            if len(arrays[name]) != n:
                raise RobotError(
                    f"'{name}' has {len(arrays[name])} entries but 'l' has {n}; all link arrays need length n"
                )
        for name in ("g", "gx"):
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
            if self.l[k] <= 0:
                raise RobotError(f"'l[{k + 1}]' must be > 0, got {self.l[k]!r}")
            if self.m[k] <= 0:
                raise RobotError(f"'m[{k + 1}]' must be > 0, got {self.m[k]!r}")
            if self.I[k] < 0:
                raise RobotError(f"'I[{k + 1}]' must be >= 0, got {self.I[k]!r}")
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
        for name in _JOINT_TERM_NAMES:
            v = getattr(self, name)
            vals = (0.0,) * n if v is None else _as_floats(name, v)
            if len(vals) != n:
                raise RobotError(f"'{name}' has {len(vals)} entries but 'l' has {n}; all link arrays need length n")
            for k, x in enumerate(vals):
                if x < 0:
                    raise RobotError(f"'{name}[{k + 1}]' must be >= 0, got {x!r}")
            _check_band(name, vals)
            object.__setattr__(self, name, tuple(vals))

    @property
    def has_joint_terms(self) -> bool:
        """True when any of fv, fc, armature is nonzero."""
        return any(any(getattr(self, k)) for k in _JOINT_TERM_NAMES)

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
        """Plain dict suitable for TOML output; the general-link keys and the joint terms only
        where they differ from the paper's rigid link (so a paper-style chain gives the same dict
        as before them)."""
        d: dict[str, Any] = {"l": list(self.l), "m": list(self.m), "lc": list(self.lc), "I": list(self.I), "g": self.g}
        if self.gx != 0.0:
            d["gx"] = self.gx
        for name, default in _GENERAL_FIELDS:
            if any(v != default for v in getattr(self, name)):
                d[name] = list(getattr(self, name))
        for k in _JOINT_TERM_NAMES:  # only when used: files of the rigid model stay as they were
            if any(getattr(self, k)):
                d[k] = list(getattr(self, k))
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
        armature (:data:`JOINT_TERMS`) and an optional ``payload`` table (:data:`PAYLOAD_KEYS`),
        composed into the last link by :func:`compose_payload`."""
        keys = _ALL_KEYS + _JOINT_TERM_NAMES + ("payload",)
        unknown = sorted(set(data) - set(keys))
        if unknown:
            raise RobotError(f"{where}unknown key {unknown[0]!r} (expected {', '.join(keys)})")
        missing = [k for k in _FIELDS if k not in data]
        if missing:
            raise RobotError(f"{where}missing key '{missing[0]}'")
        try:
            chain = cls(
                l=data["l"],
                m=data["m"],
                lc=data["lc"],
                I=data["I"],
                g=data.get("g", 0.0),
                lcy=data.get("lcy"),
                offset=data.get("offset"),
                sense=data.get("sense"),
                gx=data.get("gx", 0.0),
                **{k: data[k] for k in _JOINT_TERM_NAMES if k in data},
            )
        except RobotError as exc:
            raise RobotError(f"{where}{exc}") from None
        if "g" not in data:  # after the values' checks, so that a bad value is reported first
            raise RobotError(f"{where}missing key 'g' (gravity along -y in m/s^2; write g = 0.0 for a horizontal arm)")
        if "payload" in data:
            chain = compose_payload(chain, data["payload"], where)
        return chain


def compose_payload(chain: "PlanarChain", payload: Mapping[str, Any], where: str = "") -> "PlanarChain":
    """``chain`` with a payload rigidly fixed to its last link composed into that link.

    The payload (:data:`PAYLOAD_KEYS`: ``mass`` m_p, centre of mass ``(x, y)`` in the last link's
    frame, inertia ``I`` about its own centre) and link n make one rigid body, exactly:
    ``m' = m + m_p``, ``lc' = (m lc + m_p x) / m'``, ``lcy' = (m lcy + m_p y) / m'`` and, by the
    parallel-axis theorem about the new centre,
    ``I' = I + I_p + m ((lc - lc')^2 + (lcy - lcy')^2) + m_p ((x - lc')^2 + (y - lcy')^2)``
    (a sum of terms >= 0, no cancellation).  A payload of zero mass adds only its inertia; an
    absent or all-zero payload returns ``chain`` itself, so the paper case is unchanged.  The
    result is an ordinary chain: the payload is not kept apart (docs/robot-files.md).

    Parameters
    ----------
    chain : PlanarChain
        The links without the payload.
    payload : mapping
        Keys of :data:`PAYLOAD_KEYS`, each optional (default 0).
    where : str
        Prefix of error messages (e.g. ``"[nominal] "``).

    Raises
    ------
    RobotError
        Unknown keys, non-numbers, a negative mass or inertia, a value outside its band.
    """
    if not isinstance(payload, Mapping):
        raise RobotError(f"{where}'payload' must be a table (keys {', '.join(k for k, *_ in PAYLOAD_KEYS)})")
    names = tuple(k for k, *_ in PAYLOAD_KEYS)
    unknown = sorted(set(payload) - set(names))
    if unknown:
        raise RobotError(f"{where}[payload] unknown key {unknown[0]!r} (expected {', '.join(names)})")
    v: dict[str, float] = {}
    for k in names:
        x = payload.get(k, 0.0)
        if (
            isinstance(x, (bool, np.bool_))
            or not isinstance(x, (int, float, np.integer, np.floating))
            or not math.isfinite(x)
        ):
            raise RobotError(f"{where}[payload] 'payload.{k}' must be a finite number, got {x!r}")
        v[k] = float(x)
    for k in ("mass", "I"):
        if v[k] < 0:
            raise RobotError(f"{where}[payload] 'payload.{k}' must be >= 0, got {v[k]!r}")
    for k, kind in (("mass", "m"), ("x", "lc"), ("y", "lc"), ("I", "I")):
        try:
            _check_band(f"payload.{k}", (v[k],), kind)
        except RobotError as exc:
            raise RobotError(f"{where}[payload] " + str(exc).replace("[1]'", "'", 1)) from None
    mp, px, py, Ip = v["mass"], v["x"], v["y"], v["I"]
    if mp == 0.0 and Ip == 0.0:
        return chain
    tip = chain.n - 1
    m, lc, lcy, I = chain.m[tip], chain.lc[tip], chain.lcy[tip], chain.I[tip]
    if mp == 0.0:
        m2, lc2, lcy2, I2 = m, lc, lcy, I + Ip
    else:
        m2 = m + mp
        lc2 = (m * lc + mp * px) / m2
        lcy2 = (m * lcy + mp * py) / m2
        I2 = I + Ip + m * ((lc - lc2) ** 2 + (lcy - lcy2) ** 2) + mp * ((px - lc2) ** 2 + (py - lcy2) ** 2)

    def last(t: tuple[float, ...], x: float) -> tuple[float, ...]:
        return tuple(t[:tip]) + (x,)

    import dataclasses

    with warnings.catch_warnings():  # a payload beyond the tip moves lc past l: not a counterweight
        warnings.simplefilter("ignore", RobotWarning)
        return dataclasses.replace(
            chain, m=last(chain.m, m2), lc=last(chain.lc, lc2), lcy=last(chain.lcy, lcy2), I=last(chain.I, I2)
        )


@dataclass(frozen=True)
class ControllerSpec:
    """Controller settings that a robot file may carry (all optional in the file).

    Parameters
    ----------
    alpha : tuple of float
        Sliding-surface eigenvalue per joint: Kv = 2 alpha, Kp = alpha^2 (critical damping).
    W : tuple of float
        Switching weight per joint (>= 0).
    switching : str
        One of :data:`SWITCHING_READINGS`.
    law : str
        One of :data:`CONTROL_LAWS`.
    tau_max : tuple of float or None
        Optional per-joint torque limit (> 0); None means no saturation.
    c : tuple of float or None
        Slope of the conventional surface S = e' + c e (laws ``smc-*``); None: c = alpha.
    phi : tuple of float or None
        Boundary-layer width of ``smc-sat`` / ``smc-tanh`` (> 0); None: 0.05 per joint.
    z_max : tuple of float or None
        Anti-windup bound on |z_i| (> 0); None: no bound.
    freeze_on_saturation : bool
        Hold the switching state while any joint's torque saturates.
    k1 : tuple of float or None
        Super-twisting (``law = "sta"``): gain of the -k1 |S|^(1/2) sgn(S) term (> 0); None:
        :func:`sta_k1_default` of W.  W is k2, the rate of the integral term v' = -k2 sgn(S).
    k3 : tuple of float or None
        Super-twisting: gain of the linear term -k3 S of the generalised form (>= 0); None: 0.
    adaptive_k : tuple of float or None
        Adaptive law (``smcN_adaptive_*``, docs/laws.md): gain of -K s per joint (> 0); None: 10.
    adaptive_gamma, theta_lo, theta_hi : tuple of float or None
        Adaptive law: adaptation gain (> 0) and projection box of the rigid base parameters (one
        entry per base parameter; their number is checked by ``generate``); None: the defaults of
        :func:`~derive.codegen.laws_adaptive.adaptive_defaults`.
    friction_compensation : str
        The velocity of the friction compensation, one of :data:`FRICTION_MODES`
        (default ``reference``: fed forward from q_d'); a compile-time choice of the generated C.
    """

    alpha: tuple[float, ...]
    W: tuple[float, ...]
    switching: str = "lyapunov"
    law: str = "dsmc"
    tau_max: tuple[float, ...] | None = None
    c: tuple[float, ...] | None = None
    phi: tuple[float, ...] | None = None
    z_max: tuple[float, ...] | None = None
    freeze_on_saturation: bool = False
    k1: tuple[float, ...] | None = None
    k3: tuple[float, ...] | None = None
    adaptive_k: tuple[float, ...] | None = None
    adaptive_gamma: tuple[float, ...] | None = None
    theta_lo: tuple[float, ...] | None = None
    theta_hi: tuple[float, ...] | None = None
    friction_compensation: str = FRICTION_COMPENSATION

    DEFAULT_PHI = 0.05

    @property
    def k1_eff(self) -> tuple[float, ...]:
        """k1 of the super-twisting law (:func:`sta_k1_default` of W when not given)."""
        return self.k1 if self.k1 is not None else sta_k1_default(self.W)

    @property
    def k3_eff(self) -> tuple[float, ...]:
        """k3 of the generalised super-twisting law (0 when not given)."""
        return self.k3 if self.k3 is not None else (0.0,) * len(self.alpha)

    @property
    def c_eff(self) -> tuple[float, ...]:
        """c of the conventional surface (alpha when not given)."""
        return self.c if self.c is not None else self.alpha

    @property
    def phi_eff(self) -> tuple[float, ...]:
        """Boundary-layer widths (DEFAULT_PHI when not given)."""
        return self.phi if self.phi is not None else (self.DEFAULT_PHI,) * len(self.alpha)

    @property
    def Kp(self) -> tuple[float, ...]:
        return tuple(a * a for a in self.alpha)

    @property
    def Kv(self) -> tuple[float, ...]:
        return tuple(2.0 * a for a in self.alpha)

    def validate(self, n: int) -> "ControllerSpec":
        """Check lengths and ranges against an n-link chain; return self."""
        optional = tuple(k for k in ("tau_max", "c", "phi", "z_max", "k1", "k3") if getattr(self, k) is not None)
        for name in ("alpha", "W") + optional:
            vals = _as_floats(name, getattr(self, name))
            object.__setattr__(self, name, vals)
            if len(vals) != n:
                raise RobotError(f"'{name}' has {len(vals)} entries but the chain has n = {n} links")
        for name in ("alpha", "W") + optional:
            _check_band(name, getattr(self, name))
        if any(a <= 0 for a in self.alpha):
            raise RobotError(f"'alpha' entries must be > 0, got {list(self.alpha)}")
        if any(w < 0 for w in self.W):
            raise RobotError(f"'W' entries must be >= 0, got {list(self.W)}")
        for name in ("tau_max", "phi", "z_max"):
            vals = getattr(self, name)
            if vals is not None and any(t <= 0 for t in vals):
                raise RobotError(f"'{name}' entries must be > 0, got {list(vals)}")
        if self.c is not None and any(v <= 0 for v in self.c):
            raise RobotError(f"'c' entries must be > 0, got {list(self.c)}")
        if self.k1 is not None and any(v <= 0 for v in self.k1):
            raise RobotError(f"'k1' entries must be > 0, got {list(self.k1)}")
        if self.k3 is not None and any(v < 0 for v in self.k3):
            raise RobotError(f"'k3' entries must be >= 0, got {list(self.k3)}")
        for name in ("adaptive_k", "adaptive_gamma", "theta_lo", "theta_hi"):
            vals = getattr(self, name)
            if vals is None:
                continue
            vals = _as_floats(name, vals)
            object.__setattr__(self, name, vals)
            if name == "adaptive_k" and len(vals) != n:
                raise RobotError(f"'{name}' has {len(vals)} entries but the chain has n = {n} links")
            if name in ("adaptive_k", "adaptive_gamma") and any(v <= 0 for v in vals):
                raise RobotError(f"'{name}' entries must be > 0, got {list(vals)}")
        if (self.theta_lo is None) != (self.theta_hi is None):
            raise RobotError("'theta_lo' and 'theta_hi' go together")
        if (
            self.theta_lo is not None
            and self.theta_hi is not None
            and (len(self.theta_lo) != len(self.theta_hi) or any(a >= b for a, b in zip(self.theta_lo, self.theta_hi)))
        ):
            raise RobotError("'theta_lo' and 'theta_hi' need as many entries and theta_lo < theta_hi")
        if not isinstance(self.freeze_on_saturation, bool):
            raise RobotError(f"'freeze_on_saturation' must be true or false, got {self.freeze_on_saturation!r}")
        if self.friction_compensation not in FRICTION_MODES:
            raise RobotError(
                f"'friction_compensation' must be one of {', '.join(FRICTION_MODES)}, got "
                f"{self.friction_compensation!r}"
            )
        if self.switching not in SWITCHING_READINGS:
            raise RobotError(
                f"unknown switching reading {self.switching!r} (choose from {', '.join(SWITCHING_READINGS)})"
            )
        if self.law not in ROBOT_LAWS:
            raise RobotError(f"unknown control law {self.law!r} (choose from {', '.join(ROBOT_LAWS)})")
        return self

    @classmethod
    def paper(cls) -> "ControllerSpec":
        """The paper's case study: alpha = [2, 2], W = [1, 3], reading 'lyapunov'."""
        return cls(alpha=(2.0, 2.0), W=(1.0, 3.0))

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"alpha": list(self.alpha), "W": list(self.W), "switching": self.switching, "law": self.law}
        for k in ("tau_max", "c", "phi", "z_max", "k1", "k3", "adaptive_k", "adaptive_gamma", "theta_lo", "theta_hi"):
            if getattr(self, k) is not None:
                d[k] = list(getattr(self, k))
        if self.freeze_on_saturation:
            d["freeze_on_saturation"] = True
        if self.friction_compensation != FRICTION_COMPENSATION:
            d["friction_compensation"] = self.friction_compensation
        return d


_CASE_VECTORS = ("c", "a", "D", "step")
_CASE_SCALARS = ("omega", "omega_d", "t_step")


def validate_case(d: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Check a ``[case]`` table (reference q_d = c + a sin(omega t); disturbance
    d = D sin(omega_d t) + step [t >= t_step]); returns it with floats."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k in _CASE_VECTORS:
            vals = _as_floats(k, v)
            if len(vals) != n:
                raise RobotError(f"'{k}' has {len(vals)} entries but the chain has n = {n} links")
            _check_band(k, vals, "case")
            out[k] = list(vals)
        elif k in _CASE_SCALARS:
            vals = _as_floats(k, [v])
            _check_band(k, vals, "case")
            out[k] = vals[0]
        else:
            raise RobotError(f"unknown key {k!r} (expected {', '.join(_CASE_VECTORS + _CASE_SCALARS)})")
    return out


_LIMIT_KEYS = ("lower", "upper", "velocity")


def validate_limits(d: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Check a ``[limits]`` table: per-joint ``lower``, ``upper`` position limits [rad] and
    ``velocity`` limits [rad/s] (``smcgen import-urdf`` copies them from the URDF; ``-inf`` /
    ``inf`` for none).  Recorded for the user; the generated controller does not enforce them."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k not in _LIMIT_KEYS:
            raise RobotError(f"unknown key '{k}' (expected {', '.join(_LIMIT_KEYS)})")
        if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
            raise RobotError(f"'{k}' must be a list of numbers, got {v!r}")
        vals = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(x):
                raise RobotError(f"'{k}[{i + 1}]' must be a number, got {x!r}")
            vals.append(float(x))
        if len(vals) != n:
            raise RobotError(f"'{k}' has {len(vals)} entries but the chain has n = {n} links")
        out[k] = vals
    if "velocity" in out and any(x <= 0 for x in out["velocity"]):
        raise RobotError(f"'velocity' entries must be > 0, got {out['velocity']}")
    if "lower" in out and "upper" in out:
        for i, (lo, hi) in enumerate(zip(out["lower"], out["upper"])):
            if lo > hi:
                raise RobotError(f"'lower[{i + 1}]' = {lo!r} exceeds 'upper[{i + 1}]' = {hi!r}")
    return out


def validate_joint_names(names: Any, n: int) -> tuple[str, ...]:
    """Check a robot file's ``joints``: n distinct names, each 1 to 64 printable ASCII characters."""
    if isinstance(names, (str, bytes)) or not isinstance(names, Iterable):
        raise RobotError(f"'joints' must be a list of names, got {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise RobotError(f"'joints' has {len(out)} entries but the chain has n = {n} links")
    for k, v in enumerate(out):
        if not (
            isinstance(v, str)
            and 1 <= len(v) <= 64
            and v.isascii()
            and v.isprintable()
            and '"' not in v
            and "\\" not in v
        ):
            raise RobotError(
                f"'joints[{k + 1}]' must be 1 to 64 printable ASCII characters (no quote or backslash), "
                f"got {ascii(v)[:80]}"
            )
    if len(set(out)) != n:
        raise RobotError(f"'joints' names a joint twice: {list(out)}")
    return out


@dataclass(frozen=True)
class RobotSpec:
    """A robot file's content: nominal model, actual plant, controller settings, and
    optionally the case (reference and disturbance) to simulate and the joint limits."""

    name: str
    nominal: PlanarChain
    actual: PlanarChain
    controller: ControllerSpec
    source: str = field(default="<builtin>", compare=False)
    case: dict[str, Any] | None = None
    limits: dict[str, Any] | None = None
    #: the joints' names in chain order (optional; ``import-mjcf`` writes them, the MuJoCo engine
    #: checks a ``--plant`` file's joints against them)
    joints: tuple[str, ...] | None = None
    #: the [sensors] table (derive.model.sensors.SensorSpec), None when the file has none
    sensors: Any = None

    def __post_init__(self) -> None:
        check_name(self.name)
        if self.joints is not None:
            object.__setattr__(self, "joints", validate_joint_names(self.joints, self.nominal.n))

    @property
    def n(self) -> int:
        return self.nominal.n

    @classmethod
    def paper(cls) -> "RobotSpec":
        """Table A with the paper's gains, without reading any file."""
        return cls("paper_2link", PlanarChain.paper_nominal(), PlanarChain.paper_actual(), ControllerSpec.paper())


def _line_of(text: str, table: str | None, key: str) -> int | None:
    """1-based line of ``key = ...`` inside ``[table]`` (top level if None) of a TOML text."""
    current = None
    key_re = re.compile(r"^\s*(?:\"?)" + re.escape(key) + r"(?:\"?)\s*=")
    head_re = re.compile(r"^\s*\[\s*([^\]]+?)\s*\]")
    for lineno, line in enumerate(text.splitlines(), start=1):
        h = head_re.match(line)
        if h:
            current = h.group(1)
            if table is not None and current == table and key == "":
                return lineno
            continue
        if current == table and key_re.match(line):
            return lineno
    if table is not None:
        for lineno, line in enumerate(text.splitlines(), start=1):
            h = head_re.match(line)
            if h and h.group(1) == table:
                return lineno
    return None


def _key_of_error(msg: str) -> str | None:
    m = re.search(r"'([A-Za-z_]+)(?:\[\d+\])?'", msg)
    return m.group(1) if m else None


def load_robot(path: str | Path) -> RobotSpec:
    """Read a robot file.

    The file has a ``[nominal]`` table (the controller's model), an optional ``[actual]``
    table (the simulated plant; defaults to the nominal one) and an optional ``[controller]``
    table (``alpha``, ``W``, ``switching``, ``law``, ``tau_max``; defaults to the paper's).

    Raises
    ------
    RobotError
        With ``FILE:LINE: message`` for unreadable, malformed or invalid files.
    """
    from .safeio import ROBOT_FILE_LIMIT, InputError, read_text_limited, shown_path

    p = Path(path)
    ps = shown_path(p)
    try:
        text = read_text_limited(p, ROBOT_FILE_LIMIT, "robot file")
    except InputError as exc:
        raise RobotError(str(exc)) from None
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise RobotError(f"{ps}: malformed TOML: nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        lineno = getattr(exc, "lineno", None)
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        if lineno is None and m:
            lineno = int(m.group(1))
        where = f"{ps}:{lineno}" if lineno else f"{ps}"
        raise RobotError(f"{where}: malformed TOML: {msg}") from None

    def fail(table: str | None, exc_msg: str, key: str | None = None) -> RobotError:
        key = key if key is not None else _key_of_error(exc_msg)
        lineno = _line_of(text, table, key) if key else None
        if lineno is None and table is not None:
            lineno = _line_of(text, table, "")
        where = f"{ps}:{lineno}" if lineno else f"{ps}"
        return RobotError(f"{where}: {exc_msg}")

    known = {"name", "joints", "nominal", "actual", "controller", "case", "limits", "sensors"}
    for k in data:
        if k not in known:
            raise fail(
                None,
                f"unknown top-level key {k!r} (expected name, joints, [nominal], [actual], [controller], [case], "
                "[limits], [sensors])",
                k,
            )
    if "nominal" not in data:
        raise RobotError(f"{ps}:1: missing [nominal] table (the controller's model)")
    if not isinstance(data["nominal"], dict):
        raise fail(None, "'nominal' must be a table", "nominal")
    chains = {}
    for table in ("nominal", "actual"):
        if table not in data:
            continue
        if not isinstance(data[table], dict):
            raise fail(None, f"'{table}' must be a table", table)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RobotWarning)
                chains[table] = PlanarChain.from_mapping(data[table], where=f"[{table}] ")
            check_usable(chains[table], "double", f"[{table}] ")
        except RobotError as exc:
            pm = re.search(r"\[payload\] (?:'payload\.(\w+)'|unknown key '(\w+)')", str(exc))
            if pm:  # point at the key in [table.payload]
                raise fail(f"{table}.payload", str(exc), pm.group(1) or pm.group(2)) from None
            raise fail(table, str(exc)) from None
        for w in caught:  # re-issued with the file, line and table, like an error
            if issubclass(w.category, RobotWarning):
                warnings.warn(str(fail(table, f"[{table}] {w.message}", "lc")), RobotWarning, stacklevel=2)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    nominal = chains["nominal"]
    actual = chains.get("actual", nominal)
    if actual.n != nominal.n:
        raise fail("actual", f"[actual] has n = {actual.n} links but [nominal] has n = {nominal.n}", "l")
    ctl = data.get("controller", {})
    if not isinstance(ctl, dict):
        raise fail(None, "'controller' must be a table", "controller")
    allowed = {
        "alpha",
        "W",
        "switching",
        "law",
        "tau_max",
        "c",
        "phi",
        "z_max",
        "freeze_on_saturation",
        "k1",
        "k3",
        "adaptive_k",
        "adaptive_gamma",
        "theta_lo",
        "theta_hi",
        "friction_compensation",
    }
    for k in ctl:
        if k not in allowed:
            raise fail("controller", f"[controller] unknown key {k!r} (expected {', '.join(sorted(allowed))})", k)
    default = (
        ControllerSpec.paper() if nominal.n == 2 else ControllerSpec(alpha=(2.0,) * nominal.n, W=(1.0,) * nominal.n)
    )
    try:
        spec = ControllerSpec(
            alpha=ctl.get("alpha", default.alpha),
            W=ctl.get("W", default.W),
            switching=ctl.get("switching", default.switching),
            law=ctl.get("law", default.law),
            tau_max=ctl.get("tau_max"),
            c=ctl.get("c"),
            phi=ctl.get("phi"),
            z_max=ctl.get("z_max"),
            freeze_on_saturation=ctl.get("freeze_on_saturation", False),
            k1=ctl.get("k1"),
            k3=ctl.get("k3"),
            adaptive_k=ctl.get("adaptive_k"),
            adaptive_gamma=ctl.get("adaptive_gamma"),
            theta_lo=ctl.get("theta_lo"),
            theta_hi=ctl.get("theta_hi"),
            friction_compensation=ctl.get("friction_compensation", FRICTION_COMPENSATION),
        ).validate(nominal.n)
    except RobotError as exc:
        key = _key_of_error(str(exc))
        if "switching reading" in str(exc):
            key = "switching"
        elif "control law" in str(exc):
            key = "law"
        raise fail("controller", f"[controller] {exc}", key) from None
    try:
        name = (
            check_name(data["name"])
            if "name" in data
            else check_name(p.stem, "the file has no 'name' and the file name's stem")
        )
    except RobotError as exc:
        raise fail(None, str(exc), "name") from None
    case = None
    if "case" in data:
        if not isinstance(data["case"], dict):
            raise fail(None, "'case' must be a table", "case")
        try:
            case = validate_case(data["case"], nominal.n)
        except RobotError as exc:
            raise fail("case", f"[case] {exc}") from None
    limits = None
    if "limits" in data:
        if not isinstance(data["limits"], dict):
            raise fail(None, "'limits' must be a table", "limits")
        try:
            limits = validate_limits(data["limits"], nominal.n)
        except RobotError as exc:
            raise fail("limits", f"[limits] {exc}") from None
    joints = None
    if "joints" in data:
        try:
            joints = validate_joint_names(data["joints"], nominal.n)
        except RobotError as exc:
            raise fail(None, str(exc), "joints") from None
    sensors = None
    if "sensors" in data:
        from .sensors import validate_sensors

        if not isinstance(data["sensors"], dict):
            raise fail(None, "'sensors' must be a table", "sensors")
        try:
            sensors = validate_sensors(data["sensors"], nominal.n)
        except ValueError as exc:
            raise fail("sensors", f"[sensors] {exc}") from None
    return RobotSpec(
        name=name,
        nominal=nominal,
        actual=actual,
        controller=spec,
        source=ps,
        case=case,
        limits=limits,
        joints=joints,
        sensors=sensors,
    )


def _toml_string(v: str) -> str:
    """A TOML basic string: quote, backslash, control characters and DEL escaped."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def dump_robot(spec: RobotSpec) -> str:
    """TOML text for a :class:`RobotSpec` that :func:`load_robot` reads back identically.

    The name obeys :data:`NAME_RULE` (``RobotSpec`` checks it) and the controller is validated
    here (RobotError otherwise), so what ``design`` writes back loads again.
    """
    spec.controller.validate(spec.n)

    def fmt(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return _toml_string(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(float(v))

    lines = [f"name = {fmt(spec.name)}"] + ([f"joints = {fmt(list(spec.joints))}"] if spec.joints else []) + [""]
    for table, chain in (("nominal", spec.nominal), ("actual", spec.actual)):
        lines.append(f"[{table}]")
        for k, v in chain.as_dict().items():
            lines.append(f"{k} = {fmt(v)}")
        lines.append("")
    lines.append("[controller]")
    for k, v in spec.controller.as_dict().items():
        lines.append(f"{k} = {fmt(v)}")
    if spec.case:
        lines += ["", "[case]"]
        for k, v in spec.case.items():
            lines.append(f"{k} = {fmt(v)}")
    if spec.limits:
        lines += ["", "[limits]"]
        for k, v in spec.limits.items():
            lines.append(f"{k} = {fmt(v)}")
    if spec.sensors is not None:
        lines += ["", "[sensors]"]
        for k, v in spec.sensors.as_dict().items():
            if v is not None:
                lines.append(f"{k} = {v if isinstance(v, int) and not isinstance(v, bool) else fmt(v)}")
    return "\n".join(lines) + "\n"
