r"""One design run, explained: gains, W, anti-windup, and the lines that say why.

``smcgen design`` and ``smcgen import-urdf`` (which designs the file it writes, so that an
imported robot tracks out of the box) both call :func:`run_design`.  It

1. takes the case the robot runs (:func:`~derive.studies.defaults.robot_case`: the file's
   ``[case]``, the paper's case for the paper's robot, else a reference inside the joint
   limits and a disturbance bound of 10 % of each joint's gravity or effort-limit torque);
2. computes alpha per joint for a settling time (:func:`~derive.studies.design.alpha_for_settling`)
   when one is asked for, and says which settling time it aimed for and which it got;
3. evaluates the sliding condition of the reading with the friction compensation compiled in
   (:func:`~derive.studies.design.condition_bound`), and says for each joint which term binds
   (rigid-body mismatch, friction, disturbance, compensation slope) and its share;
4. proposes W = margin x the bound, and, where the file has a torque limit, the anti-windup
   bound ``z_max`` from it (:func:`z_max_from_limit`), since a saturated joint otherwise winds
   z up without bound.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..model.dynamics import derive_dynamics
from ..model.spec import RobotSpec
from ..model.validate import derived_name
from .defaults import describe_case, robot_case
from .design import TERMS, UncertaintyBox, alpha_for_settling, condition_bound, settling_time_ideal, sliding_trajectory

__all__ = ["DesignResult", "run_design", "z_max_from_limit", "CONDITION_TEXT"]

CONDITION_TEXT = {
    "lyapunov": "W_i >= |d/dt (H0^-1 phi)_i|  (design step 1; eq. 19 makes S = H0^-1 phi - z exact)",
    "step3": "W_i >= |(H0^-1 d/dt phi)_i|  (eq. 22 as printed)",
    "paper-literal": "(H0 W)_i >= |(H0^-1 d/dt phi)_i| / (H0^-1)_ii  (eqs. 14/15: sgn(S) and H0 do not commute)",
}


def _fmt(xs) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in xs) + "]"


@dataclass
class DesignResult:
    """What :func:`run_design` made.

    Attributes
    ----------
    robot : RobotSpec
        The designed robot (its ``[controller]`` replaced).
    lines : list of str
        The explanation, to print.
    comment : list of str
        What to write above the robot file's content (without the leading ``#``).
    alpha, W : numpy.ndarray
    z_max : numpy.ndarray or None
    wb : WBound
    """

    robot: RobotSpec
    lines: list
    comment: list
    alpha: np.ndarray
    W: np.ndarray
    z_max: np.ndarray | None
    wb: object = None
    case: object = None
    extra: dict = field(default_factory=dict)


def z_max_from_limit(robot: RobotSpec, case, alpha, reading: str, T: float = 10.0, dt_eval: float = 0.01):
    """Anti-windup bound on |z| from the torque limit, per joint.

    In the ``lyapunov`` reading tau_sw = -H0(q) z, so beyond ``|z_i| = tau_max_i / H0_ii`` the
    switching torque of joint i alone exceeds its limit; the smallest H0_ii along the ideal
    sliding motion gives the largest z that can still act, ``z_max_i = tau_max_i / min H0_ii``.
    In the ``step3`` and ``paper-literal`` readings tau_sw = -z: ``z_max = tau_max``."""
    tmax = np.asarray(robot.controller.tau_max, float)
    if reading != "lyapunov":
        return tmax.copy()
    t = np.arange(0.0, T + 0.5 * dt_eval, dt_eval)
    q = sliding_trajectory(case, alpha, t)[0]
    H = derive_dynamics(robot.n).numeric(robot.nominal).H
    dmin = np.min(np.array([np.diag(H(qk)) for qk in q]), axis=0)
    return tmax / dmin


def run_design(
    robot: RobotSpec,
    *,
    settling: float | None = None,
    band: float | None = None,
    band_pct: float | None = None,
    reading: str | None = None,
    rel: dict | None = None,
    ab: dict | None = None,
    explicit_actual: bool = False,
    disturbance: str = "bound",
    d_max=None,
    d_rate=None,
    margin: float = 1.2,
    samples: int = 200,
    seed: int = 0,
    T: float = 10.0,
    dt_eval: float = 0.01,
    anti_windup: bool = True,
    name_suffix: str = "_design",
) -> DesignResult:
    """Design the robot's controller and explain it (see the module docstring).

    Parameters mirror ``smcgen design``'s options; ``rel`` / ``ab`` are the uncertainty box's
    relative and absolute half-widths (empty: the file's ``[actual]`` is the one plant).
    """
    n = robot.n
    ctl = robot.controller
    reading = reading or ctl.switching
    rel, ab = dict(rel or {}), dict(ab or {})
    dcase = robot_case(robot)
    case = dcase.case
    qr0, qrd0, _ = case.reference(0.0)
    e0, ed0 = 0.0 - qr0, 0.0 - qrd0  # no -0 printed
    lines = [f"smcgen design: robot '{robot.name}' (n = {n}), switching reading '{reading}'"]
    lines += describe_case(dcase, robot)
    if settling is not None:
        if band_pct is not None:
            bands = np.abs(e0) * band_pct / 100.0
            band_text = f"{band_pct:g} % of |e(t0)|"
        else:
            b = 0.005 if band is None else band
            bands = np.full(n, b)
            band_text = f"±{b:g} rad"
        alpha = np.array([alpha_for_settling(e0[i], ed0[i], settling, max(bands[i], 1e-12)) for i in range(n)])
        gains_src = f"from settling time {settling:g} s into {band_text}, critically damped"
    else:
        alpha = np.array(ctl.alpha, float)
        bands = np.full(n, 0.005)
        band_text = "±0.005 rad"
        gains_src = "from the robot file"
    ts_ideal = [settling_time_ideal(e0[i], ed0[i], alpha[i], max(bands[i], 1e-12)) for i in range(n)]
    lines.append(
        f"gains ({gains_src}): alpha = {_fmt(alpha)}, Kp = alpha^2 = {_fmt(np.square(alpha))}, "
        f"Kv = 2 alpha = {_fmt(2 * alpha)}"
    )
    aimed = (
        f"aimed for settling time {settling:g} s"
        if settling is not None
        else "no settling time asked for (--settling): alpha kept"
    )
    lines.append(
        f"{aimed}; the ideal sliding motion from e(t0) = {_fmt(e0)}, e'(t0) = {_fmt(ed0)} settles into "
        f"{band_text} at {_fmt(ts_ideal)} s"
    )
    explicit = (robot.actual,) if (explicit_actual or not (rel or ab)) else ()
    box = UncertaintyBox(robot.nominal, rel=rel, abs=ab, explicit=explicit)
    plants = box.samples(n_random=samples if (rel or ab) else 0, seed=seed)
    friction = ctl.friction_compensation
    wb = condition_bound(
        robot.nominal,
        plants,
        case,
        alpha,
        reading,
        T=T,
        dt_eval=dt_eval,
        disturbance=disturbance,
        d_max=d_max,
        d_rate=d_rate,
        friction=friction,
    )
    W_new = wb.propose(margin)
    lines.append(f"condition: {CONDITION_TEXT[reading]}, phi = dH q'' + dM q' + dG + dF + d,")
    lines.append(
        f"  evaluated along the ideal sliding motion (q'' = the commanded acceleration) for t in [0, {T:g}] s "
        f"every {dt_eval:g} s, time derivatives by CasADi AD,"
    )
    unc = ", ".join([f"{k} ±{100 * v:g} %" for k, v in rel.items()] + [f"{k} ±{v:g}" for k, v in ab.items()])
    dist = (
        "the case's d(t) = D sin(w_d t)"
        if disturbance == "case"
        else f"worst case |d| <= {_fmt(d_max if d_max is not None else np.abs(case.D))} N m, "
        f"|d'| <= {_fmt(d_rate if d_rate is not None else np.abs(case.D) * case.omega_d)} N m/s"
    )
    lines.append(
        f"  over {len(plants)} actual plants ({'explicit [actual]' if explicit else 'no explicit plant'}"
        f"{', box corners and ' + str(samples) + ' random samples of ' + unc if (rel or ab) else ''}); "
        f"disturbance: {dist}"
    )
    fr_text = (
        "fed forward from the reference velocity, fv0 qd_ref + fc0 tanh(qd_ref / 0.01)"
        if friction == "reference"
        else "from the measured velocity, fv0 q' + fc0 tanh(q' / 0.01)"
    )
    if any(robot.nominal.fc) or any(robot.nominal.fv) or any(robot.actual.fc) or any(robot.actual.fv):
        lines.append(f"  friction compensation as compiled in: {fr_text}")
    for j in range(n):
        lb, tb = wb.where[j]
        sh = wb.shares(j)
        top = max(sh, key=sh.get)  # type: ignore[arg-type]  # (typeshed: dict.get as a key is an overload max refuses)
        parts = ", ".join(
            f"{k} {100 * sh[k]:.0f} %" for k in TERMS if k != "compensation slope" or friction == "measured"
        )
        lines.append(
            f"  joint {j + 1}: bound {wb.bound[j]:.4g}, binds at t = {tb:.3g} s (plant: {lb}); "
            f"{top} binds -- share of W: {parts}"
        )
    if "compensation slope" in wb.excluded:
        sl = wb.excluded["compensation slope"]
        if np.any(sl > 0):
            lines.append(
                f"  not in W: the compensation's slope fc0/0.01 x qdd_ref at velocity reversals, up to "
                f"{_fmt(sl)} (a pulse mirroring the plant's Coulomb jump; docs/robot-files.md)"
            )
    t_ss = min(3.0, T)
    lines.append(f"  after the initial transient (t >= {t_ss:g} s) the bound is {_fmt(wb.bound_after(t_ss))}")
    ok = wb.satisfied_by(ctl.W)
    verdict = "satisfies" if ok.all() else "does NOT satisfy"
    lines.append(
        f"the robot file's W = {_fmt(ctl.W)} {verdict} the condition"
        + ("" if ok.all() else " (joints " + ", ".join(str(j + 1) for j in range(n) if not ok[j]) + " fall short)")
    )
    lines.append(f"proposed W = {_fmt(W_new)} (margin {margin:g})")
    z_max = None
    new_ctl = dataclasses.replace(
        ctl, alpha=tuple(float(a) for a in alpha), W=tuple(float(w) for w in W_new), switching=reading
    )
    comment = [f"written by smcgen design: gains {gains_src}, W from the '{reading}' condition with margin {margin:g}"]
    if unc:
        comment.append(f"uncertainty: {unc}; disturbance: {dist}")
    if ctl.tau_max is not None and anti_windup:
        if ctl.z_max is not None:
            lines.append(f"anti-windup: the file's z_max = {_fmt(ctl.z_max)} kept (torque limit {_fmt(ctl.tau_max)})")
        else:
            z_max = z_max_from_limit(robot, case, alpha, reading, T, dt_eval)
            new_ctl = dataclasses.replace(new_ctl, z_max=tuple(float(v) for v in z_max))
            why = (
                "tau_max / min H0_ii along the motion: beyond it the switching torque alone saturates"
                if reading == "lyapunov"
                else "tau_max: tau_sw = -z"
            )
            lines.append(
                f"anti-windup on: z_max = {_fmt(z_max)} ({why}; without it a saturated joint winds z up without bound)"
            )
            comment.append(f"anti-windup: z_max = {why}")
    elif ctl.tau_max is None:
        lines.append("anti-windup: no torque limit in the file (tau_max), none proposed")
    new = dataclasses.replace(
        robot, name=derived_name(robot.name, name_suffix) if name_suffix else robot.name, controller=new_ctl
    )
    return DesignResult(robot=new, lines=lines, comment=comment, alpha=alpha, W=W_new, z_max=z_max, wb=wb, case=case)
