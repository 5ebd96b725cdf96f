"""What a robot is besides its links: the controller's settings and the whole description.

:class:`ControllerSpec` holds a robot file's ``[controller]`` table (gains, law, reading of the
switching term, limits) and :data:`CONTROLLER_KEYS`, its field table, from which the robot-file
reader, :meth:`ControllerSpec.validate`, :meth:`ControllerSpec.as_dict` (hence ``dump_robot``)
and the docs' key table (docs/robot-files.md) derive.  :class:`RobotSpec` joins the nominal model, the actual plant,
the controller and the optional case, limits, joint names and sensors: what ``load_robot``
returns and ``dump_robot`` writes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Literal, NamedTuple

from .chain import PlanarChain
from .joint_terms import FRICTION_COMPENSATION, FRICTION_MODES
from .laws import CONTROL_LAWS, ROBOT_LAWS, SWITCHING_READINGS
from .validate import RobotError, as_floats, check_band, check_name, validate_joint_names

__all__ = [
    "SWITCHING_READINGS",
    "CONTROL_LAWS",
    "ROBOT_LAWS",
    "CONTROLLER_KEYS",
    "ControllerKey",
    "sta_k1_default",
    "ControllerSpec",
    "RobotSpec",
]

# the laws and readings: one table each (derive/model/laws.py), their names re-exported here


def sta_k1_default(W: Iterable[float]) -> tuple[float, ...]:
    """k1 of the super-twisting law when a robot file gives none: Levant's classic pair
    k1 = 1.5 sqrt(L), k2 = 1.1 L read backwards from k2 = W (so L = W / 1.1)."""
    return tuple(1.5 * math.sqrt(max(float(w), 0.0) / 1.1) for w in W)


class ControllerKey(NamedTuple):
    """A row of :data:`CONTROLLER_KEYS`: a key of a robot file's ``[controller]`` table (a field
    of :class:`ControllerSpec`), how it is written and documented, and the rule its value obeys,
    from which :meth:`ControllerSpec.validate` checks it."""

    #: the key (the field's name)
    name: str
    #: written always by ``dump_robot`` (else only when it differs from the field's default)
    always: bool
    #: the default as the docs show it (None: the field's default, written as TOML)
    shown: str | None
    #: meaning (Markdown, for docs/robot-files.md)
    meaning: str
    #: the value: a list of finite numbers (``floats``), true or false (``flag``) or one of
    #: ``choices`` (``choice``)
    kind: Literal["floats", "flag", "choice"]
    #: floats: one per joint (else as many as the quantity has, checked where it is used)
    per_joint: bool = False
    #: floats: every nonzero magnitude within the usable band (:func:`~derive.model.validate.check_band`)
    band: bool = False
    #: floats: the rule every entry obeys (``pos``: > 0, ``nonneg``: >= 0; None: any finite)
    rule: Literal["pos", "nonneg"] | None = None
    #: choice: the values allowed, and the refusal of another (``{value!r}``, ``{choices}``)
    choices: tuple[str, ...] = ()
    refusal: str = ""


#: The field table of :class:`ControllerSpec`, one row per key of a robot file's
#: ``[controller]`` table, in the order ``dump_robot`` writes them (:class:`ControllerKey`).
CONTROLLER_KEYS: tuple[ControllerKey, ...] = (
    ControllerKey(
        "alpha",
        True,
        "`[2.0, 2.0]` for n = 2, else 2.0 per joint",
        "surface eigenvalue per joint (> 0): Kv = 2α, Kp = α² (critically damped)",
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "W",
        True,
        "`[1.0, 3.0]` for n = 2, else 1.0 per joint",
        "switching weight per joint (≥ 0)",
        kind="floats",
        per_joint=True,
        band=True,
        rule="nonneg",
    ),
    ControllerKey(
        "switching",
        True,
        None,
        "reading of τ_sw: `lyapunov`, `paper-literal`, `step3` ([conventions.md](conventions.md))",
        kind="choice",
        choices=SWITCHING_READINGS,
        refusal="unknown switching reading {value!r} (choose from {choices})",
    ),
    ControllerKey(
        "law",
        True,
        None,
        "`dsmc` (the paper's dynamic sliding mode), `smc-sgn`, `smc-sat`, `smc-tanh` (conventional, "
        "S = ė + c e), `ct` (computed torque), `sta` (super-twisting), `adaptive` (the Slotine–Li law "
        "of `smcN_adaptive_*` with the `adaptive_*` / `theta_*` keys below: `simulate`, `montecarlo` "
        "and `sampled` run it on the C engine; `generate` leaves `smcN_params`' default law the first "
        "one compiled in)",
        kind="choice",
        choices=ROBOT_LAWS,
        refusal="unknown control law {value!r} (choose from {choices})",
    ),
    ControllerKey(
        "tau_max",
        False,
        "none",
        "torque limit per joint (> 0); absent: no saturation",
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "c",
        False,
        "α",
        "slope of the conventional surface (> 0), laws `smc-*`",
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "phi",
        False,
        "0.05 per joint",
        "boundary layer of `smc-sat` / `smc-tanh` (> 0)",
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "z_max",
        False,
        "none",
        "anti-windup bound on the switching state per joint (> 0)",
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "k1",
        False,
        "1.5 √(W / 1.1)",
        'super-twisting (`law = "sta"`): gain of −k1 \\|S\\|^½ sgn(S) (> 0); W is k2 (docs/laws.md)',
        kind="floats",
        per_joint=True,
        band=True,
        rule="pos",
    ),
    ControllerKey(
        "k3",
        False,
        "0",
        "super-twisting: gain of the linear term −k3 S of the generalised form (≥ 0)",
        kind="floats",
        per_joint=True,
        band=True,
        rule="nonneg",
    ),
    ControllerKey(
        "adaptive_k",
        False,
        "10 per joint",
        "adaptive law (`smcN_adaptive_*`): gain K of −K s (> 0)",
        kind="floats",
        per_joint=True,
        rule="pos",
    ),
    ControllerKey(
        "adaptive_gamma",
        False,
        "5 per base parameter",
        "adaptive law: adaptation gain Γ (> 0), one per rigid base parameter",
        kind="floats",
        rule="pos",
    ),
    ControllerKey(
        "theta_lo",
        False,
        "a box around the nominal θ",
        "adaptive law: lower edge of θ̂'s projection box (with `theta_hi`; lo > 0 on the J)",
        kind="floats",
    ),
    ControllerKey(
        "theta_hi",
        False,
        "a box around the nominal θ",
        "adaptive law: upper edge of θ̂'s projection box (with `theta_lo`; lo < hi)",
        kind="floats",
    ),
    ControllerKey(
        "freeze_on_saturation", False, None, "hold the switching state while any joint saturates", kind="flag"
    ),
    ControllerKey(
        "friction_compensation",
        False,
        None,
        "the velocity the friction compensation uses: `reference` (q̇_d, fed forward) or `measured` (q̇)",
        kind="choice",
        choices=FRICTION_MODES,
        refusal="'friction_compensation' must be one of {choices}, got {value!r}",
    ),
)

#: a list's rule: the test every entry passes and its words
_LIST_RULES: dict[str, tuple[Callable[[float], bool], str]] = {
    "pos": (lambda v: v > 0, "> 0"),
    "nonneg": (lambda v: v >= 0, ">= 0"),
}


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
        """Check lengths and ranges against an n-link chain; return self (the lists as tuples of
        floats).  Every check is a column of :data:`CONTROLLER_KEYS`, made in phases so that the
        first error a file has is the one reported, each phase over the keys in the table's
        order: the banded lists (those given) as numbers, one per joint; their band; their
        rules; the other lists, each as numbers, its length and its rule; ``theta_lo`` and
        ``theta_hi`` together; the flags and the choices."""
        given = [
            k
            for k in CONTROLLER_KEYS
            if k.kind == "floats" and (getattr(self, k.name) is not None or _DEFAULTS[k.name] is dataclasses.MISSING)
        ]
        banded = [k for k in given if k.band]
        for k in banded:
            self._as_list(k, n)
        for k in banded:
            check_band(k.name, getattr(self, k.name))
        for k in banded:
            self._check_rule(k)
        for k in given:
            if not k.band:
                self._as_list(k, n)
                self._check_rule(k)
        if (self.theta_lo is None) != (self.theta_hi is None):
            raise RobotError("'theta_lo' and 'theta_hi' go together")
        if (
            self.theta_lo is not None
            and self.theta_hi is not None
            and (len(self.theta_lo) != len(self.theta_hi) or any(a >= b for a, b in zip(self.theta_lo, self.theta_hi)))
        ):
            raise RobotError("'theta_lo' and 'theta_hi' need as many entries and theta_lo < theta_hi")
        for k in CONTROLLER_KEYS:
            value = getattr(self, k.name)
            if k.kind == "flag" and not isinstance(value, bool):
                raise RobotError(f"'{k.name}' must be true or false, got {value!r}")
            if k.kind == "choice" and value not in k.choices:
                raise RobotError(k.refusal.format(value=value, choices=", ".join(k.choices)))
        return self

    def _as_list(self, key: ControllerKey, n: int) -> None:
        """The list ``key`` as a tuple of finite floats, in place; one per joint when it is so."""
        vals = as_floats(key.name, getattr(self, key.name))
        object.__setattr__(self, key.name, vals)
        if key.per_joint and len(vals) != n:
            raise RobotError(f"'{key.name}' has {len(vals)} entries but the chain has n = {n} links")

    def _check_rule(self, key: ControllerKey) -> None:
        """Every entry of the list ``key`` obeys its rule."""
        if key.rule is None:
            return
        test, words = _LIST_RULES[key.rule]
        vals = getattr(self, key.name)
        if not all(test(v) for v in vals):
            raise RobotError(f"'{key.name}' entries must be {words}, got {list(vals)}")

    @classmethod
    def paper(cls) -> "ControllerSpec":
        """The paper's case study: alpha = [2, 2], W = [1, 3], reading 'lyapunov'."""
        return cls(alpha=(2.0, 2.0), W=(1.0, 3.0))

    def as_dict(self) -> dict[str, Any]:
        """Plain dict for TOML output, in the order of :data:`CONTROLLER_KEYS`: the keys written
        always, and the others where they differ from their default."""
        d: dict[str, Any] = {}
        for key in CONTROLLER_KEYS:
            v = getattr(self, key.name)
            if key.always or v != _DEFAULTS[key.name]:
                d[key.name] = v if isinstance(v, (str, bool)) else list(v)
        return d


#: Each field's default (``dataclasses.MISSING`` for the required alpha and W).
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ControllerSpec)}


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
