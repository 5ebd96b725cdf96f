"""What a robot is besides its links: the controller's settings and the whole description.

:class:`ControllerSpec` holds a robot file's ``[controller]`` table (gains, law, reading of the
switching term, limits) and :data:`CONTROLLER_KEYS`, its field table, from which the robot-file
reader, :meth:`ControllerSpec.as_dict` (hence ``dump_robot``) and the docs' key table
(docs/robot-files.md) derive.  :class:`RobotSpec` joins the nominal model, the actual plant,
the controller and the optional case, limits, joint names and sensors: what ``load_robot``
returns and ``dump_robot`` writes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

from .chain import PlanarChain
from .joint_terms import FRICTION_COMPENSATION, FRICTION_MODES
from .laws import CONTROL_LAWS, ROBOT_LAWS, SWITCHING_READINGS
from .validate import RobotError, as_floats, check_band, check_name, validate_joint_names

__all__ = [
    "SWITCHING_READINGS",
    "CONTROL_LAWS",
    "ROBOT_LAWS",
    "CONTROLLER_KEYS",
    "sta_k1_default",
    "ControllerSpec",
    "RobotSpec",
]

# the laws and readings: one table each (derive/model/laws.py), their names re-exported here


def sta_k1_default(W: Iterable[float]) -> tuple[float, ...]:
    """k1 of the super-twisting law when a robot file gives none: Levant's classic pair
    k1 = 1.5 sqrt(L), k2 = 1.1 L read backwards from k2 = W (so L = W / 1.1)."""
    return tuple(1.5 * math.sqrt(max(float(w), 0.0) / 1.1) for w in W)


#: The field table of :class:`ControllerSpec`, one row per key of a robot file's
#: ``[controller]`` table, in the order ``dump_robot`` writes them.  Columns: name; written
#: always (else only when it differs from the field's default); the default as the docs show it
#: (None: the field's default, written as TOML); meaning (Markdown, for docs/robot-files.md).
CONTROLLER_KEYS: tuple[tuple[str, bool, str | None, str], ...] = (
    (
        "alpha",
        True,
        "`[2.0, 2.0]` for n = 2, else 2.0 per joint",
        "surface eigenvalue per joint (> 0): Kv = 2α, Kp = α² (critically damped)",
    ),
    ("W", True, "`[1.0, 3.0]` for n = 2, else 1.0 per joint", "switching weight per joint (≥ 0)"),
    (
        "switching",
        True,
        None,
        "reading of τ_sw: `lyapunov`, `paper-literal`, `step3` ([conventions.md](conventions.md))",
    ),
    (
        "law",
        True,
        None,
        "`dsmc` (the paper's dynamic sliding mode), `smc-sgn`, `smc-sat`, `smc-tanh` (conventional, "
        "S = ė + c e), `ct` (computed torque), `sta` (super-twisting), `adaptive` (the Slotine–Li law "
        "of `smcN_adaptive_*` with the `adaptive_*` / `theta_*` keys below: `simulate`, `montecarlo` "
        "and `sampled` run it on the C engine; `generate` leaves `smcN_params`' default law the first "
        "one compiled in)",
    ),
    ("tau_max", False, "none", "torque limit per joint (> 0); absent: no saturation"),
    ("c", False, "α", "slope of the conventional surface (> 0), laws `smc-*`"),
    ("phi", False, "0.05 per joint", "boundary layer of `smc-sat` / `smc-tanh` (> 0)"),
    ("z_max", False, "none", "anti-windup bound on the switching state per joint (> 0)"),
    (
        "k1",
        False,
        "1.5 √(W / 1.1)",
        'super-twisting (`law = "sta"`): gain of −k1 \\|S\\|^½ sgn(S) (> 0); W is k2 (docs/laws.md)',
    ),
    ("k3", False, "0", "super-twisting: gain of the linear term −k3 S of the generalised form (≥ 0)"),
    ("adaptive_k", False, "10 per joint", "adaptive law (`smcN_adaptive_*`): gain K of −K s (> 0)"),
    (
        "adaptive_gamma",
        False,
        "5 per base parameter",
        "adaptive law: adaptation gain Γ (> 0), one per rigid base parameter",
    ),
    (
        "theta_lo",
        False,
        "a box around the nominal θ",
        "adaptive law: lower edge of θ̂'s projection box (with `theta_hi`; lo > 0 on the J)",
    ),
    (
        "theta_hi",
        False,
        "a box around the nominal θ",
        "adaptive law: upper edge of θ̂'s projection box (with `theta_lo`; lo < hi)",
    ),
    ("freeze_on_saturation", False, None, "hold the switching state while any joint saturates"),
    (
        "friction_compensation",
        False,
        None,
        "the velocity the friction compensation uses: `reference` (q̇_d, fed forward) or `measured` (q̇)",
    ),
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
            vals = as_floats(name, getattr(self, name))
            object.__setattr__(self, name, vals)
            if len(vals) != n:
                raise RobotError(f"'{name}' has {len(vals)} entries but the chain has n = {n} links")
        for name in ("alpha", "W") + optional:
            check_band(name, getattr(self, name))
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
            vals = as_floats(name, vals)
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
        """Plain dict for TOML output, in the order of :data:`CONTROLLER_KEYS`: the keys written
        always, and the others where they differ from their default."""
        d: dict[str, Any] = {}
        for name, always, *_ in CONTROLLER_KEYS:
            v = getattr(self, name)
            if always or v != _DEFAULTS[name]:
                d[name] = v if isinstance(v, (str, bool)) else list(v)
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
