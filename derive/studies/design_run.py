"""``smcgen design`` and ``smcgen import-urdf``: a designed robot file and the report that says why.

:func:`design_command` designs the gains of the law asked for (dsmc: alpha from a settling
time, W from the reading's sliding condition, the estimator's gains; sta: k1, k2 from the bound
on the perturbation's rate; adaptive: K, Gamma and the projection box of the rigid base
parameters); :func:`import_urdf_command` reads a URDF and designs it the same way.  Both
return a :class:`DesignOutcome`: the printed report (:meth:`~DesignOutcome.render`) and the
robot file's text, which the command line writes atomically.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..usage import UsageError, float_list, parse_uncertainty

__all__ = ["DesignOptions", "DesignOutcome", "design_command", "import_urdf_command"]


@dataclass(frozen=True)
class DesignOptions:
    """``smcgen design``'s options as parsed (numbers typed; lists still text, checked
    against the robot's n here)."""

    law: str = "dsmc"
    settling: float | None = None
    band: float | None = None
    band_pct: float | None = None
    switching: str | None = None
    adaptive_k: str | None = None
    gamma: float = 5.0
    sta_rule: str = "moreno-osorio"
    uncertainty: str | None = None
    explicit_actual: bool = False
    disturbance: str = "bound"
    d_max: str | None = None
    d_rate: str | None = None
    margin: float = 1.2
    samples: int = 200
    seed: int = 0
    T: float = 10.0
    dt_eval: float = 0.01
    no_anti_windup: bool = False


@dataclass
class DesignOutcome:
    """A designed robot file and its explanation.

    Attributes
    ----------
    lines : list of str
        The report, one printed line each.
    text : str
        The robot file to write (its comment lines first).
    """

    lines: list[str]
    text: str

    def render(self) -> str:
        """The report as printed (each line ending in a newline)."""
        return "".join(line + "\n" for line in self.lines)


def design_command(robot: Any, args: DesignOptions) -> DesignOutcome:
    """Design ``robot``'s controller as ``smcgen design`` does (``args.law``: dsmc, sta or
    adaptive) and return the report and the robot file's text (:class:`DesignOutcome`).  Bad
    input raises :class:`~derive.usage.UsageError`; nothing is written here."""
    from ..model.robotfile import dump_robot
    from .design import UNCERTAIN_FIELDS
    from .designer import run_design

    n = robot.n
    Ts, band, band_pct, margin = args.settling, args.band, args.band_pct, args.margin
    samples_n, seed, T, dt_eval = args.samples, args.seed, args.T, args.dt_eval
    if band is not None and band_pct is not None:
        raise UsageError("give --band or --band-pct, not both")
    if Ts is None and (band is not None or band_pct is not None):
        raise UsageError("--band / --band-pct need --settling")
    rel, ab = parse_uncertainty(args.uncertainty, UNCERTAIN_FIELDS) if args.uncertainty else ({}, {})
    if args.law in ("sta", "adaptive"):
        return _design_law(args, robot, Ts, band, band_pct, rel, ab, samples_n, seed, margin, T, dt_eval)
    try:
        res = run_design(
            robot,
            settling=Ts,
            band=band,
            band_pct=band_pct,
            reading=args.switching,
            rel=rel,
            ab=ab,
            explicit_actual=args.explicit_actual,
            disturbance=args.disturbance,
            d_max=float_list(args.d_max, n, "--d-max"),
            d_rate=float_list(args.d_rate, n, "--d-rate"),
            margin=margin,
            samples=samples_n,
            seed=seed,
            T=T,
            dt_eval=dt_eval,
            anti_windup=not args.no_anti_windup,
        )
    except ValueError as exc:
        raise UsageError(f"{robot.source}: {exc}") from None
    lines = list(res.lines)
    # the state estimator's gains for the closed loop just designed (docs/estimator.md)
    import dataclasses

    from ..model.sensors import SensorSpec
    from ..studies.encoder import design_estimator

    sensors, why = design_estimator(robot.sensors or SensorSpec.default(n), list(res.robot.controller.alpha))
    lines += why
    designed = dataclasses.replace(res.robot, sensors=sensors)
    return DesignOutcome(lines, "".join(f"# {c}\n" for c in res.comment) + dump_robot(designed))


def _design_law(args, robot, Ts, band, band_pct, rel, ab, samples_n, seed, margin, T, dt_eval) -> DesignOutcome:
    """``design --law sta|adaptive``: the case (the robot's own, or the default scaled to it), alpha
    (from --settling or the file), the plants of the uncertainty box; then the law's design."""
    import numpy as np

    from ..studies.defaults import robot_case
    from ..studies.design import UncertaintyBox, alpha_for_settling

    n = robot.n
    case = robot_case(robot).case
    qr0, qrd0, _ = case.reference(0.0)
    e0, ed0 = 0.0 - qr0, 0.0 - qrd0
    if Ts is not None:
        bands = np.abs(e0) * band_pct / 100.0 if band_pct is not None else np.full(n, 0.005 if band is None else band)
        alpha = [alpha_for_settling(e0[i], ed0[i], Ts, max(bands[i], 1e-12)) for i in range(n)]
        gains_src = f"from settling time {Ts:g} s, critically damped"
    else:
        alpha = list(robot.controller.alpha)
        gains_src = "from the robot file"
    explicit = (robot.actual,) if (args.explicit_actual or not (rel or ab)) else ()
    box = UncertaintyBox(robot.nominal, rel=rel, abs=ab, explicit=explicit)
    samples = box.samples(n_random=samples_n if (rel or ab) else 0, seed=seed)
    if args.law == "adaptive":
        return _design_adaptive(args, robot, samples, margin)
    d_max = float_list(args.d_max, n, "--d-max")
    d_rate = float_list(args.d_rate, n, "--d-rate")
    return _design_sta(args, robot, case, samples, alpha, margin, T, dt_eval, d_max, d_rate, gains_src)


def _design_adaptive(args, robot, samples, margin) -> DesignOutcome:
    """``design --law adaptive``: K, Gamma and the projection box of the rigid base parameters
    over the plants evaluated (the box widened by 2 x margin on each side)."""
    import dataclasses

    import numpy as np

    from ..codegen.laws_adaptive import adaptive_defaults, base_flags, base_theta_names, rigid_base_values
    from ..model.robotfile import dump_robot
    from ..model.validate import derived_name

    n = robot.n
    lines: list[str] = []
    flags = base_flags(robot.nominal)
    names = base_theta_names(n, *flags)
    th0 = np.asarray(rigid_base_values(robot.nominal))
    allv = np.stack([th0] + [np.asarray(rigid_base_values(ch)) for _, ch in samples if base_flags(ch) == flags])
    f = 2.0 * margin
    lo = np.where(allv.min(axis=0) > 0, allv.min(axis=0) / f, allv.min(axis=0) * f - 1e-3)
    hi = np.where(allv.max(axis=0) > 0, allv.max(axis=0) * f, allv.max(axis=0) / f + 1e-3)
    lo = np.where((th0 <= 0) & (allv.max(axis=0) <= 0), -np.abs(allv).max(axis=0) * f - 1e-3, lo)
    hi = np.where(hi <= lo, lo + np.abs(lo) + 1e-3, hi)
    k = float_list(args.adaptive_k, n, "--adaptive-k") or [10.0] * n
    gamma = [float(args.gamma)] * len(names)
    if any(v <= 0 for v in k):
        raise UsageError(f"--adaptive-k entries must be > 0, got {args.adaptive_k!r}")
    lines.append(
        f"smcgen design: robot '{robot.name}' (n = {n}), law 'adaptive' (Slotine-Li on the rigid base parameters)"
    )
    lines.append(f"over {len(samples)} plants; box = [min / {f:g}, max x {f:g}] of each parameter (margin {margin:g})")
    for j, nm in enumerate(names):
        lines.append(
            f"  {nm}: nominal {th0[j]:.6g}, plants [{allv[:, j].min():.6g}, {allv[:, j].max():.6g}] -> "
            f"[{lo[j]:.6g}, {hi[j]:.6g}]"
        )
    lines.append(f"K = {k}, Gamma = {gamma[0]:g} on every parameter, c = {list(robot.controller.c_eff)}")
    new = dataclasses.replace(
        robot,
        name=derived_name(robot.name, "_design"),
        controller=dataclasses.replace(
            robot.controller,
            adaptive_k=tuple(float(x) for x in k),
            adaptive_gamma=tuple(gamma),
            theta_lo=tuple(float(x) for x in lo),
            theta_hi=tuple(float(x) for x in hi),
        ),
    )
    try:
        adaptive_defaults(new)
    except ValueError as exc:
        raise UsageError(f"design --law adaptive: {exc}") from None
    text = (
        f"# written by smcgen design --law adaptive: K, Gamma and the box of "
        f"{', '.join(names)} (margin {margin:g})\n" + dump_robot(new)
    )
    return DesignOutcome(lines, text)


def _design_sta(args, robot, case, samples, alpha, margin, T, dt_eval, d_max, d_rate, gains_src) -> DesignOutcome:
    """``design --law sta``: k1, k2 from the bound L on the perturbation's rate (design_sta)."""
    import dataclasses

    import numpy as np

    from ..model.robotfile import dump_robot
    from ..model.validate import derived_name
    from ..studies.design import condition_bound
    from ..studies.design_sta import sta_check, sta_propose

    n = robot.n
    lines: list[str] = []
    ctl = robot.controller
    rule = args.sta_rule
    c = list(ctl.c) if (ctl.c is not None and args.settling is None) else list(alpha)
    wb = condition_bound(
        robot.nominal,
        samples,
        case,
        c,
        "sta",
        T=T,
        dt_eval=dt_eval,
        disturbance=args.disturbance,
        d_max=d_max,
        d_rate=d_rate,
    )
    L = wb.bound
    fmt = lambda xs: "[" + ", ".join(f"{x:.4g}" for x in xs) + "]"  # noqa: E731
    lines.append(f"smcgen design: robot '{robot.name}' (n = {n}), law 'sta' (super-twisting), rule '{rule}'")
    lines.append(f"surface S = e' + c e with c = {fmt(c)} ({gains_src})")
    lines.append(
        f"perturbation rate bound L_i >= |d/dt (H0^-1 phi)_i| along e = e0 exp(-c t), t in [0, {T:g}] s, "
        f"over {len(samples)} actual plants:"
    )
    for j in range(n):
        lb, tb = wb.where[j]
        lines.append(f"  joint {j + 1}: L = {L[j]:.6g}, binds at t = {tb:.3g} s (plant: {lb})")
    t_ss = min(3.0, T)
    lines.append(f"  after the initial transient (t >= {t_ss:g} s) the bound is {fmt(wb.bound_after(t_ss))}")
    k1_file, k2_file = np.asarray(ctl.k1_eff), np.asarray(ctl.W)
    for r in ("moreno-osorio", "levant"):
        chk = sta_check(k1_file, k2_file, L, r)
        verdict = "satisfy" if chk.ok.all() else "do NOT satisfy"
        lines.append(f"the robot file's k1 = {fmt(k1_file)}, k2 = W = {fmt(k2_file)} {verdict} the {r} condition")
        for j in range(n):
            lines.append("  " + chk.text(j))
    k1, k2 = sta_propose(L, margin, rule)
    lines.append(f"proposed k1 = {fmt(k1)}, k2 = {fmt(k2)} ({rule}, margin {margin:g} on L)")
    new = dataclasses.replace(
        robot,
        name=derived_name(robot.name, "_design"),
        controller=dataclasses.replace(
            ctl,
            law="sta",
            c=tuple(float(x) for x in c),
            W=tuple(float(x) for x in k2),
            k1=tuple(float(x) for x in k1),
            alpha=tuple(float(a) for a in alpha),
        ),
    )
    text = (
        f"# written by smcgen design --law sta: c {gains_src}, k1 and k2 = W from the '{rule}' "
        f"condition with margin {margin:g} on L\n" + dump_robot(new)
    )
    return DesignOutcome(lines, text)


def import_urdf_command(args: Any) -> DesignOutcome:
    """``smcgen import-urdf``: the URDF's chain as a robot file, its controller designed as
    ``smcgen design`` would (unless ``args.no_design``); the report and the file's text."""
    import dataclasses

    from ..model.robotfile import dump_robot
    from ..model.urdf import urdf_to_robot, urdf_to_toml

    grav, tol = list(args.gravity), float(args.axis_tol)
    lines: list[str] = []
    if args.no_design:
        text = urdf_to_toml(args.urdf, base=args.base, tip=args.tip, gravity=grav, axis_tol=tol, name=args.name)
    else:
        from .defaults import describe_case, robot_case
        from .design import UNCERTAIN_FIELDS
        from .designer import run_design

        Ts, frac = float(args.settling), float(args.disturbance_fraction)
        rel, ab = parse_uncertainty(args.uncertainty, UNCERTAIN_FIELDS)
        spec, head = urdf_to_robot(args.urdf, base=args.base, tip=args.tip, gravity=grav, axis_tol=tol, name=args.name)
        dc = robot_case(spec, frac)
        case_lines = describe_case(dc, spec)
        spec = dataclasses.replace(spec, case=dc.case.as_dict())
        res = run_design(spec, settling=Ts, rel=rel, ab=ab, name_suffix="")
        lines += res.lines
        unc = args.uncertainty
        head += [
            f"[controller] designed by import-urdf (smcgen design, the same options): alpha for a settling "
            f"time of {Ts:g} s (--settling), W for the uncertainty {unc} (--uncertainty) with margin 1.2,",
            f"  z_max from the torque limit where one is set; [case] scaled to the robot, its disturbance "
            f"{frac:g} x each joint's torque scale (--disturbance-fraction):",
        ]
        head += ["  " + ln.strip() for ln in case_lines]
        head += [f"  {c}" for c in res.comment]
        text = "".join(f"# {h}\n" for h in head) + dump_robot(res.robot)
    return DesignOutcome(lines, text)
