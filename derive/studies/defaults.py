r"""Defaults scaled to the robot: the case to simulate and design for when a robot file has none.

The paper's case (``q_d = 1 ± 0.2 sin(pi t)`` rad, a 0.5 N m disturbance on every joint) is
the paper's robot's; applied to any other robot it can leave the joint limits, ask for a pose
the actuators cannot hold, or swamp a joint whose gravity torque is a fraction of a newton
metre.  Without a ``[case]``, :func:`robot_case` therefore returns

* the paper's case for the paper's robot (Table A, nominal and actual) only;
* otherwise a reference ``q_d,k = c_k + a_k sin(pi t)`` around a pose c inside the joint
  limits that the actuators can hold: c_k is the middle of joint k's ``[limits]`` (0 where a
  joint has none, kept :data:`LIMIT_MARGIN` of the range inside a one-sided limit), and
  ``a_k = 0.2 (-1)^k`` rad as in the paper, shrunk to stay within 80 % of the distance to
  the nearer limit and below half the joint's speed limit (``a omega <= velocity / 2``);
* and a disturbance ``d_k = D_k sin(pi t)`` with ``D_k`` = :data:`DISTURBANCE_FRACTION` (10 %)
  of the joint's torque scale: the largest gravity torque the joint carries over poses
  inside its limits, or, for an arm without gravity in its plane, its effort limit
  (``tau_max``), or else the largest torque the reference needs.

:func:`describe_case` says all of this in a few lines, which ``simulate`` and ``design`` print.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.spec import RobotSpec
from ..sim.reference import Case

__all__ = [
    "DISTURBANCE_FRACTION",
    "LIMIT_MARGIN",
    "DefaultCase",
    "is_paper_robot",
    "robot_case",
    "torque_scale",
    "describe_case",
    "plant_label",
]

#: The default disturbance bound as a fraction of each joint's torque scale (:func:`torque_scale`).
DISTURBANCE_FRACTION = 0.1
#: How far inside a one-sided joint limit the default reference's centre stays (fraction of pi).
LIMIT_MARGIN = 0.1
#: Poses sampled inside the joint limits for the gravity torque scale (fixed seed).
_POSES = 512


@dataclass(frozen=True)
class DefaultCase:
    """The case to run and how it was chosen.

    Attributes
    ----------
    case : Case
    source : str
        ``file`` (the robot file's ``[case]``), ``paper`` (the paper's robot) or ``scaled``.
    scale : numpy.ndarray or None
        Per joint torque scale [N m] the disturbance is a fraction of (``scaled`` only).
    scale_kind : list of str
        Per joint what the scale is: ``gravity``, ``effort limit`` or ``reference`` (the largest
        torque the reference needs).
    hold : numpy.ndarray or None
        |G(c)| [N m], the gravity torque at the reference's centre.
    """

    case: Case
    source: str
    scale: np.ndarray | None = None
    scale_kind: tuple = ()
    hold: np.ndarray | None = None
    fraction: float = DISTURBANCE_FRACTION


def is_paper_robot(robot: RobotSpec) -> bool:
    """The paper's arm: Table A's nominal and actual columns (any name, any controller)."""
    return robot.n == 2 and robot.nominal == PlanarChain.paper_nominal() and robot.actual == PlanarChain.paper_actual()


def _limits(robot: RobotSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = robot.n
    lim = robot.limits or {}
    lo = np.array(lim.get("lower", [-math.inf] * n), float)
    hi = np.array(lim.get("upper", [math.inf] * n), float)
    vel = np.array(lim.get("velocity", [math.inf] * n), float)
    return lo, hi, vel


def _centre(lo: float, hi: float) -> float:
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    m = LIMIT_MARGIN * math.pi
    if math.isfinite(lo):
        return max(0.0, lo + m)
    if math.isfinite(hi):
        return min(0.0, hi - m)
    return 0.0


def torque_scale(robot: RobotSpec, case: Case | None = None) -> tuple[np.ndarray, tuple]:
    """Per joint torque scale [N m] and what it is (see the module docstring).

    The gravity torque scale is max |G_k(q)| of the nominal chain over the centre of the
    reference and :data:`_POSES` poses drawn uniformly inside the joint limits (within ±pi
    where a joint has none), with a fixed seed."""
    n = robot.n
    num = derive_dynamics(n).numeric(robot.nominal)
    lo, hi, _ = _limits(robot)
    a, b = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    rng = np.random.default_rng(0)
    poses = rng.uniform(a, b, (_POSES, n))
    if case is not None:
        poses = np.vstack([np.asarray(case.c, float), poses])
    G = np.abs(np.array([num.G(q) for q in poses])).max(axis=0)
    tmax = robot.controller.tau_max
    ref_tau = None
    scale, kind = np.empty(n), []
    for k in range(n):
        if G[k] > 1e-9 * max(1.0, float(np.max(G))) and G[k] > 0:
            scale[k], what = G[k], "gravity"
        elif tmax is not None:
            scale[k], what = tmax[k], "effort limit"
        else:
            if ref_tau is None:
                t = np.linspace(0.0, 2.0, 201)
                qr, qrd, qrdd = (case or Case.paper(n)).reference(t)
                taus = [num.inverse_dynamics(q, v, w) for q, v, w in zip(qr, qrd, qrdd)]
                ref_tau = np.abs(np.array(taus)).max(axis=0)
            scale[k], what = ref_tau[k], "reference"
        kind.append(what)
    return scale, tuple(kind)


def robot_case(robot: RobotSpec, fraction: float = DISTURBANCE_FRACTION) -> DefaultCase:
    """The robot file's ``[case]``, the paper's case for the paper's robot, else the scaled one
    (disturbance bound ``fraction`` x each joint's torque scale)."""
    n = robot.n
    if robot.case:
        return DefaultCase(Case.from_dict(robot.case, n), "file")
    if is_paper_robot(robot):
        return DefaultCase(Case.paper(n), "paper")
    lo, hi, vel = _limits(robot)
    omega = math.pi
    c = np.array([_centre(lo[k], hi[k]) for k in range(n)])
    room = np.minimum(c - lo, hi - c)
    a = np.array([0.2 * (-1) ** k for k in range(n)])
    amp = np.minimum.reduce([np.abs(a), 0.8 * room, 0.5 * vel / omega])
    a = np.sign(a) * amp
    base = Case(c=tuple(float(v) for v in c), a=tuple(float(v) for v in a), D=(0.0,) * n, omega=omega, omega_d=omega)
    scale, kind = torque_scale(robot, base)
    from ..model.urdf import _decimal_clean

    D = np.array(_decimal_clean([float(v) for v in fraction * scale]))
    num = derive_dynamics(n).numeric(robot.nominal)
    hold = np.abs(num.G(c))
    hold = np.where(hold <= 1e-12 * max(1.0, float(np.max(scale))), 0.0, hold)  # round-off of a zero torque
    return DefaultCase(base.with_disturbance(tuple(float(v) for v in D)), "scaled", scale, kind, hold, fraction)


def plant_label(robot: RobotSpec) -> str:
    """How reports name the robot they ran: ``robot 'NAME'``, with "(the paper's Table A)" for
    the paper's arm."""
    return f"robot '{robot.name}'" + (" (the paper's Table A)" if is_paper_robot(robot) else "")


def _fmt(xs) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in xs) + "]"


def describe_case(dc: DefaultCase, robot: RobotSpec) -> list[str]:
    """Lines saying which case runs and, for the scaled one, how it was chosen."""
    c = dc.case
    if dc.source == "file":
        return [
            f"case: the robot file's [case]: q_d = {_fmt(c.c)} + {_fmt(c.a)} sin({c.omega:g} t) rad, "
            f"disturbance {_fmt(c.D)} sin({c.omega_d:g} t) N m"
        ]
    if dc.source == "paper":
        return [
            "case: the paper's (q_d = [1, 1] + [0.2, -0.2] sin(pi t) rad, disturbance 0.5 sin(pi t) N m on every joint)"
        ]
    lines = [
        f"case (no [case] in the robot file; scaled to robot '{robot.name}'): q_d = {_fmt(c.c)} + "
        f"{_fmt(c.a)} sin({c.omega:.4g} t) rad, "
        f"{'inside the joint limits' if robot.limits else 'around q = 0 (no [limits])'}; "
        f"gravity torque at its centre |G| = {_fmt(dc.hold)} N m"
        + (f" (effort limits {_fmt(robot.controller.tau_max)} N m)" if robot.controller.tau_max else "")
    ]
    kinds = sorted(set(dc.scale_kind))
    what = " / ".join(kinds)
    if robot.controller.tau_max is not None and np.any(dc.hold > np.asarray(robot.controller.tau_max)):
        lines.append(
            "  warning: the gravity torque at the centre exceeds an effort limit: give a [case] around a "
            "pose the arm can hold"
        )
    lines.append(
        f"  disturbance d = D sin({c.omega_d:.4g} t), D = {dc.fraction:g} x the joint's "
        f"{what} torque {_fmt(dc.scale)} N m = {_fmt(c.D)} N m (give a [case] to choose another)"
    )
    return lines
