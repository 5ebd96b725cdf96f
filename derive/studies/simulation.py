"""``smcgen simulate``: one closed-loop run on the engine asked for, and what it says.

:func:`simulate_command` resolves the options against the robot file (each joint's gains, the
case, the MuJoCo engine's sensor and estimator), runs the engine, writes the CSV (and the
robot's log with ``--log``) atomically, and returns a :class:`SimulationRun` whose
:meth:`~SimulationRun.render` is the text the command prints: what was written, the case, the
engine's set-up, the per-joint tracking summary, and for every joint that does not track what
to change (:func:`tracking_advice`, checked against the run's own numbers).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from ..usage import UsageError, check_out, float_list, int_in, number

__all__ = ["SimulateOptions", "SimulationRun", "simulate_command", "tracking_lines", "encoder_study_options"]


@dataclass(frozen=True)
class SimulateOptions:
    """``smcgen simulate``'s options as parsed (None: not given; lists still text, checked
    against the robot's n here)."""

    out: str
    engine: str | None = None
    reference: str | None = None
    switching: str | None = None
    law: str | None = None
    c: str | None = None
    phi: str | None = None
    k1: str | None = None
    k3: str | None = None
    W: str | None = None
    alpha: str | None = None
    dt: float = 0.001
    T: float = 10.0
    t0: float = 0.0
    precision: str = "double"
    plant: str | None = None
    log: str | None = None
    plant_raw: bool | None = None
    substeps: str | None = None
    sensor: str | None = None
    counts_per_rev: str | None = None
    delay: str | None = None
    estimator: str | None = None
    signal: str | None = None
    filter_hz: str | None = None
    noise_qd: str | None = None
    noise_qdd: str | None = None
    seed: str | None = None


@dataclass
class SimulationRun:
    """What one ``smcgen simulate`` run wrote, and its report.

    Attributes
    ----------
    result : SimResult
        The run (its CSV is at ``out``).
    lines : list of str
        The report, one printed line each.
    """

    result: Any
    lines: list[str] = field(default_factory=list)

    def render(self) -> str:
        """The report as printed (each line ending in a newline)."""
        return "".join(line + "\n" for line in self.lines)


def _plain(xs) -> str:
    """A list of numbers as plain text: [0.25, 1.0], never np.float64(0.25)."""
    return "[" + ", ".join(repr(float(x)) for x in xs) + "]"


def _atomic_write_result(res, out: str, case=None) -> None:
    from ..atomic import atomic_file

    with atomic_file(out) as tmp:
        res.to_csv(tmp, reference=case)


def tracking_lines(res, case, advice=None) -> list[str]:
    """The per-joint summary of a run, and a plain sentence for every joint that does not track,
    with what to change (``advice(joint_index, row)`` -> str, when given)."""
    from ..sim.metrics import tracking_summary

    sm = tracking_summary(res, case)
    lines = []
    a, b = sm["steady_window"]
    req = sm["requirements"]
    lines.append(
        f"steady state t in [{a:g}, {b:g}] s; settling into ±{sm['band_rad']:g} rad; "
        f"requirement |e| < {req['steady_abs_e_rad']:g} rad, |e'| < {req['steady_abs_ed_rad_s']:g} rad/s"
    )
    lines.append(
        f"{'joint':>5}  {'max |e| [rad]':>13}  {'max |e1| [rad/s]':>16}  {'settling [s]':>12}  "
        f"{'max |tau|':>10}  verdict".replace("e1", "e'")
    )
    for jt in sm["joints"]:
        st = "never" if jt["settling_time"] is None else f"{jt['settling_time']:.3g}"
        lines.append(
            f"{jt['joint']:>5}  {jt['steady_max_abs_e']:>13.3g}  {jt['steady_max_abs_ed']:>16.3g}  {st:>12}  "
            f"{jt['max_abs_tau']:>10.4g}  {'tracks' if jt['tracks'] else 'does NOT track'}"
        )
    bad = [jt for jt in sm["joints"] if not jt["tracks"]]
    for jt in bad:
        hint = advice(jt["joint"] - 1, jt) if advice is not None else ""
        lines.append(
            f"smcgen: joint {jt['joint']} does not track: steady max |e| = {jt['steady_max_abs_e']:.3g} rad, "
            f"max |e'| = {jt['steady_max_abs_ed']:.3g} rad/s" + (f"; {hint}" if hint else "")
        )
    return lines


def tracking_advice(robot, case, alpha, W, law, switching, tau_max, friction):
    """What to change when a joint does not track: checked against the run's own numbers, never
    'run design' for the W design proposed.  Returns ``advice(j, row) -> str``."""
    cache = {}

    def bound():
        if "wb" not in cache:
            from ..studies.design import condition_bound

            reading = {"dsmc": switching, "ct": None}.get(law, "conventional")
            cache["wb"] = (
                None
                if reading is None
                else condition_bound(robot.nominal, [("actual", robot.actual)], case, alpha, reading, friction=friction)
            )
        return cache["wb"]

    def advice(j, row):
        if tau_max is not None and row["max_abs_tau"] >= 0.999 * tau_max[j]:
            return (
                f"its torque reaches the limit tau_max = {tau_max[j]:.4g} N m: the reference asks for more "
                "than the actuator gives (slow or shrink the reference in [case], or raise tau_max)"
            )
        if law == "ct":
            return (
                "computed torque has no switching term to reject a model mismatch or a disturbance: use law "
                "dsmc, or raise alpha "
                f"(now {alpha[j]:.4g}; the steady error of a model mismatch falls as 1/alpha^2)"
            )
        wb = bound()
        if wb is not None and W is not None and W[j] < wb.bound[j]:
            return (
                f"W[{j + 1}] = {W[j]:.4g} is below this plant's sliding condition {wb.bound[j]:.4g} "
                f"(binding term: {max(wb.terms[j], key=wb.terms[j].get)}): raise W[{j + 1}] to at least "
                f"{1.2 * wb.bound[j]:.4g}"
            )
        what = (
            f"W[{j + 1}] = {W[j]:.4g} meets this plant's sliding condition ({wb.bound[j]:.4g}), so W is not "
            "what limits it: "
            if wb is not None and W is not None
            else ""
        )
        extra = (
            "; the friction compensation uses the measured velocity: friction_compensation = "
            '"reference" feeds it forward'
            if friction == "measured" and any(robot.actual.fc)
            else ""
        )
        return (
            what + f"raise alpha[{j + 1}] (now {alpha[j]:.4g}: a stiffer surface shrinks the error of the "
            "pulses the condition does not cover, velocity reversals and sampling) or reduce dt" + extra
        )

    return advice


def simulate_command(robot: Any, args: SimulateOptions) -> SimulationRun:
    """Run ``smcgen simulate`` on ``robot`` (a RobotSpec) with these options: write the CSV
    (and the log) and return the report (:class:`SimulationRun`).  Bad input raises
    :class:`~derive.usage.UsageError` before anything is written."""
    from ..model.spec import ControllerSpec

    n = robot.n
    if args.precision == "float":
        from ..model.validate import check_usable

        for which in ("nominal", "actual"):
            check_usable(getattr(robot, which), "float", f"{robot.source}: [{which}] ")
    ctl = robot.controller
    if (args.law or ctl.law) == "adaptive":
        return _simulate_adaptive(args, robot)
    alpha = float_list(args.alpha, n, "--alpha") or list(ctl.alpha)
    W = float_list(args.W, n, "--W") or list(ctl.W)
    switching = args.switching or ctl.switching
    law = args.law or ctl.law
    c = float_list(args.c, n, "--c") or list(ctl.c_eff)
    phi = float_list(args.phi, n, "--phi") or list(ctl.phi_eff)
    k1 = float_list(args.k1, n, "--k1") or (list(ctl.k1) if ctl.k1 is not None else None)
    k3 = float_list(args.k3, n, "--k3") or (list(ctl.k3) if ctl.k3 is not None else None)
    spec = ControllerSpec(
        alpha=tuple(alpha),
        W=tuple(W),
        switching=switching,
        law=law,
        c=tuple(c),
        phi=tuple(phi),
        tau_max=ctl.tau_max,
        z_max=ctl.z_max,
        k1=None if k1 is None else tuple(k1),
        k3=None if k3 is None else tuple(k3),
    ).validate(n)
    friction = ctl.friction_compensation
    opts = dict(
        law=law, c=c, phi=phi, tau_max=ctl.tau_max, z_max=ctl.z_max, freeze=ctl.freeze_on_saturation, friction=friction
    )
    if law == "sta":
        opts.update(k1=list(spec.k1_eff), k3=list(spec.k3_eff))
    dt, T, t0 = float(args.dt), float(args.T), float(args.t0)
    from ..studies.defaults import describe_case, robot_case

    engine = args.engine or ("python" if args.reference else "c")
    if args.reference:
        from ..sim.tabulated import ReferenceError, read_reference

        if engine == "c":
            raise UsageError(
                "--reference runs the python or the mujoco engine (the C engine takes the [case] reference "
                "only): leave out --engine c"
            )
        vel = (robot.limits or {}).get("velocity")
        try:
            tab: Any = read_reference(args.reference, n, vel)
        except ReferenceError as exc:
            raise UsageError(str(exc)) from None
        t0, t_end = tab.t_range
        dt = float(tab._t[1] - tab._t[0])
        T = t_end - t0
        opts["case"] = tab
        opts["q0"], opts["qd0"] = tab._q[0].tolist(), tab._qd[0].tolist()
        dcase = None
    else:
        try:
            dcase = robot_case(robot)
        except ValueError as exc:
            raise UsageError(f"{robot.source}: [case] {exc}") from None
        opts["case"] = dcase.case
    if T / dt > 5e7:
        raise UsageError(f"--T / --dt = {T / dt:.3g} steps is too many (at most 5e7)")
    mujoco_opts = _mujoco_options(args, n, robot, alpha, dt)
    if args.log is not None:
        check_out(args.log, "file")
        if os.path.abspath(args.log) == os.path.abspath(args.out):
            raise UsageError("--log and --out name the same file: give two")
    sampled = engine != "mujoco" and bool(mujoco_opts)  # --sensor encoder on the python or c engine
    if sampled and T / dt > 5e6:
        raise UsageError(f"--T / --dt = {T / dt:.3g} samples is too many for the sampled loop (at most 5e6)")
    if sampled:
        from ..sim.sampled_loop import LoopError, simulate_sampled

        try:
            res = simulate_sampled(
                robot,
                engine,
                alpha,
                W,
                switching,
                dt=dt,
                T=T,
                t0=t0,
                **{k: v for k, v in opts.items() if k != "friction"},
                **mujoco_opts,
            )
        except LoopError as exc:
            raise UsageError(f"{engine} engine: {exc}") from None
    elif engine == "python":
        from ..sim.reference import simulate

        res = simulate(robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0, **opts)
    elif engine == "mujoco":
        from ..sim.mujoco import simulate_mujoco

        # the friction compensation is the robot file's, compiled into the engine's library
        res = simulate_mujoco(
            robot,
            alpha,
            W,
            switching,
            dt=dt,
            T=T,
            t0=t0,
            **{k: v for k, v in opts.items() if k != "friction"},
            **mujoco_opts,
        )
    else:
        from ..sim.csim import CEngineError, simulate_c

        try:
            res = simulate_c(
                robot.nominal, robot.actual, alpha, W, switching, dt=dt, T=T, t0=t0, precision=args.precision, **opts
            )
        except CEngineError as exc:
            raise UsageError(f"C engine: {exc}") from None
    _atomic_write_result(res, args.out, opts["case"])
    lines: list[str] = []
    if args.log is not None:
        from ..atomic import atomic_file
        from ..sim.mujoco import write_log

        with atomic_file(args.log) as tmp:
            write_log(res, tmp)
    lines.append(
        f"smcgen: wrote {args.out} ({len(res.t)} rows; engine {engine}, robot '{robot.name}', "
        f"switching {switching}, law {law}, W = {_plain(W)}, alpha = {_plain(alpha)}, dt = {dt!r}, T = {T!r}, "
        f"friction compensation from the {'reference' if friction == 'reference' else 'measured'} velocity)"
    )
    if dcase is None:
        lines.append(
            f"reference: {args.reference} ({len(tab._t)} rows at dt = {dt!r} s, followed from its first pose; "
            "no disturbance)"
            + (
                "; the CSV is a log smcgen identify reads (torques sampled at the rows: identify --torque sampled)"
                if engine == "python" and not sampled
                else ""
            )
        )
    else:
        lines += describe_case(dcase, robot)
    if args.log is not None:
        lines.append(
            f"smcgen: wrote {args.log}: the log a robot would record (t, q as the sensor reported it: "
            f"{res.meta['sensor']}; tau as commanded, held over each sample): smcgen identify --torque held reads it"
        )
    if engine == "mujoco" or sampled:
        m = res.meta
        how = "MuJoCo RK4" if engine == "mujoco" else "RK4"
        who = "the generated C" if engine != "python" else "the numpy references of the step and the estimator"
        lines.append(
            f"engine {engine}: plant {m['plant']}; controller step ({who}) every {dt!r} s (zero-order hold), {how} "
            f"with {m['substeps']} sub-step(s) per sample; controller sees {m['signal']}; "
            f"{m['realtime_factor']:.3g}x real time"
        )
        if m.get("plant_completed"):
            lines.append(f"plant: {m['plant_completed']}")
        lines.append(f"sensor: {m['sensor']}; estimator: {m['estimator']}; acceleration: {m['acceleration']}")
    lines += tracking_lines(
        res, opts["case"], tracking_advice(robot, opts["case"], alpha, W, law, switching, ctl.tau_max, friction)
    )
    return SimulationRun(res, lines)


_MUJOCO_ONLY = (
    "log",
    "plant",
    "plant_raw",
    "substeps",
    "sensor",
    "counts_per_rev",
    "delay",
    "noise_qd",
    "noise_qdd",
    "signal",
    "seed",
    "filter_hz",
    "estimator",
)


def _mujoco_options(args: SimulateOptions, n: int, robot=None, alpha=None, dt: float = 1e-3) -> dict:
    """The MuJoCo engine's keyword arguments from simulate's options (refused with another engine);
    ``--sensor encoder`` takes counts, delay and the estimator from the robot's [sensors] table
    where the options do not give them (:func:`_encoder_estimator`)."""
    given = [k for k in _MUJOCO_ONLY if getattr(args, k, None) is not None]
    sampled = args.engine != "mujoco"  # python, c: the sampled loop on the [actual] chain (--sensor encoder)
    if sampled:
        if getattr(args, "sensor", None) != "encoder":
            if getattr(args, "sensor", None) == "ideal":
                raise UsageError(
                    "--sensor ideal needs --engine mujoco (the python and c engines take --sensor encoder; "
                    "without --sensor they run the continuous loop)"
                )
            if given:
                raise UsageError(
                    f"--{given[0].replace('_', '-')} needs --engine mujoco "
                    "(or --sensor encoder on the python and c engines)"
                )
            return {}
        if getattr(args, "plant", None) is not None or getattr(args, "plant_raw", False):
            raise UsageError(
                "--plant needs --engine mujoco (the python and c engines' plant is the robot file's [actual] chain)"
            )
    from ..sim.sensors import SensorModel

    if args.precision != "double":
        raise UsageError(
            "--precision float is for the C engine's continuous loop (--sensor runs the double library)"
            if sampled
            else "--precision float is for --engine c (the MuJoCo engine runs the double library)"
        )
    if not sampled:
        from ..model.mjcf import require_mujoco

        require_mujoco()
    substeps = int_in("--substeps", 1, 10**6)(args.substeps) if args.substeps is not None else None
    cpr = None
    table = robot.sensors if robot is not None and args.sensor == "encoder" else None
    if args.counts_per_rev is not None:
        cpr = float_list(args.counts_per_rev, n, "--counts-per-rev")
    elif table is not None:
        cpr = list(table.counts_per_rev)
    delay = (
        int_in("--delay", 0, 10**6)(args.delay)
        if args.delay is not None
        else (table.delay_samples if table is not None else 0)
    )
    sensor = SensorModel(
        kind=args.sensor or "ideal",
        counts_per_rev=tuple(cpr) if cpr else None,
        delay=delay,
        noise_qd=number("--noise-qd", nonneg=True)(args.noise_qd) if args.noise_qd else 0.0,
        noise_qdd=number("--noise-qdd", nonneg=True)(args.noise_qdd) if args.noise_qdd else 0.0,
        signal=args.signal,
        filter_hz=number("--filter-hz", nonneg=True)(args.filter_hz) if args.filter_hz else 0.0,
        seed=int_in("--seed", 0, 2**63 - 1)(args.seed) if args.seed is not None else 0,
    ).validate(n)
    if getattr(args, "plant_raw", False) and args.plant is None:
        raise UsageError("--plant-raw needs --plant FILE.urdf (it loads that file as MuJoCo reads it)")
    out: dict[str, Any] = (
        {"sensor": sensor}
        if sampled
        else {"sensor": sensor, "plant": args.plant, "plant_raw": bool(getattr(args, "plant_raw", False))}
    )
    est = _encoder_estimator(args, sensor, table, alpha, dt)
    if est is not None:
        out["estimator"] = est
    if substeps is not None:
        out["substeps"] = substeps
    return out


def _encoder_estimator(args: Any, sensor, table, alpha, dt: float) -> dict | None:
    """--estimator eso|red|none for --sensor encoder (default: the [sensors] table's, else eso):
    the generated C estimator's fields for the MuJoCo engine (None: differencing), gains the
    table's or design's rule (derive.studies.encoder.estimator_fields)."""
    from ..model.sensors import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES

    name = args.estimator.strip() if args.estimator is not None else None
    if name is not None and name not in ESTIMATOR_NAMES + ("none",):
        raise UsageError(f"unknown --estimator {name!r} (choose from {', '.join(ESTIMATOR_NAMES)}, none)")
    if sensor.kind != "encoder":
        if name is not None:
            raise UsageError("--estimator needs --sensor encoder (it estimates q', q'' from encoder angles)")
        return None
    if getattr(args, "signal", None) is not None:  # --signal difference: the differenced rates, as asked
        if name not in (None, "none"):
            raise UsageError(f"--signal {args.signal} and --estimator {name} both set q', q'': give one")
        return None
    name = name or (table.estimator if table is not None else DEFAULT_ESTIMATOR)
    if name == "none":
        return None
    from ..studies.encoder import estimator_fields

    return estimator_fields(name, sensor.counts_per_rev, alpha, 1.0 / dt, sensor.delay, table)


def _simulate_adaptive(args: SimulateOptions, robot: Any) -> SimulationRun:
    """``simulate --law adaptive`` (or a robot file's ``law = "adaptive"``): the Slotine-Li law
    with the robot file's adaptive gains (their defaults as ``generate`` writes them), on the C
    engine (RK4 on [q, q', theta], the generated smcN_adaptive_step and smcN_regressor2) or the
    numpy reference (derive.sim.adaptive)."""
    import numpy as np

    from ..codegen.laws_adaptive import adaptive_defaults
    from ..sim.adaptive import simulate_adaptive
    from ..sim.reference import Case, SimResult

    engine = args.engine or "c"
    if engine == "mujoco":
        raise UsageError("--law adaptive runs on --engine c or python (the MuJoCo engine steps smcN_step)")
    if getattr(args, "sensor", None) is not None:
        raise UsageError("--sensor runs the sampled loop of smcN_step: not --law adaptive")
    if args.reference:
        raise UsageError("--law adaptive follows the [case] reference: leave out --reference")
    n = robot.n
    try:
        d = adaptive_defaults(robot)
    except ValueError as exc:
        raise UsageError(f"{robot.source}: {exc}") from None
    c = float_list(args.c, n, "--c") or d["c"]
    if any(v <= 0 for v in c):
        raise UsageError(f"--c entries must be > 0, got {args.c!r}")
    d["c"] = list(c)
    dt, T = float(args.dt), float(args.T)
    limit = 5e6 if engine == "python" else 5e7
    if T / dt > limit:
        raise UsageError(f"--T / --dt = {T / dt:.3g} steps is too many for the {engine} engine (at most {limit:.0e})")
    try:
        case = Case.from_dict(robot.case, n) if robot.case else Case.paper(n)
    except ValueError as exc:
        raise UsageError(f"{robot.source}: [case] {exc}") from None
    tmax = robot.controller.tau_max
    final = ""
    if engine == "python":
        r: Any = simulate_adaptive(
            robot.nominal,
            robot.actual,
            c,
            d["k"],
            d["gamma"],
            d["lo"],
            d["hi"],
            d["theta0"],
            dt=dt,
            T=T,
            case=case,
            tau_max=tmax,
        )
        res = SimResult(
            t=r.t,
            q=r.q,
            qd=r.qd,
            tau=r.tau,
            tausw=-np.asarray(d["k"]) * r.s,
            s=r.s,
            z=None,
            meta={"engine": "python", "law": "adaptive", "dt": dt, "T": T},
        )
        final = "; final estimate " + ", ".join(f"{nm} = {v:.6g}" for nm, v in zip(r.names, r.theta[-1]))
    else:
        from ..sim.csim import CEngineError, simulate_c

        try:
            res = simulate_c(
                robot.nominal,
                robot.actual,
                c,
                None,
                dt=dt,
                T=T,
                case=case,
                law="adaptive",
                adaptive=d,
                tau_max=tmax,
                precision=args.precision,
                friction=robot.controller.friction_compensation,
            )
        except (CEngineError, ValueError) as exc:
            raise UsageError(f"C engine: {exc}") from None
    _atomic_write_result(res, args.out, case)
    lines = [
        f"smcgen: wrote {args.out} ({len(res.t)} rows; engine {engine}, robot '{robot.name}', law adaptive, "
        f"c = {list(c)}, K = {d['k']}, Gamma = {d['gamma']}, dt = {dt!r}, T = {T!r}){final}"
    ]
    lines += tracking_lines(res, case)
    return SimulationRun(res, lines)


def encoder_study_options(args: Any, robot, dt: float) -> dict | None:
    """montecarlo's --sensor encoder (MuJoCo engine only): counts, delay and estimator from the
    options, else the robot's [sensors] table, else eso with design's gains."""
    if getattr(args, "sensor", None) is None:
        for k in ("counts_per_rev", "delay", "estimator"):
            if getattr(args, k, None) is not None:
                raise UsageError(f"--{k.replace('_', '-')} needs --sensor encoder")
        return None
    if args.engine != "mujoco":
        raise UsageError("--sensor encoder needs --engine mujoco (the C batch mode has no estimator)")
    from ..sim.mujoco import MujocoEngineError  # noqa: F401  (the extra is checked above)
    from ..sim.sensors import SensorModel

    table = robot.sensors
    n = robot.n
    cpr = (
        float_list(args.counts_per_rev, n, "--counts-per-rev")
        if args.counts_per_rev is not None
        else list(table.counts_per_rev)
        if table is not None
        else None
    )
    delay = (
        int_in("--delay", 0, 10**6)(args.delay)
        if args.delay is not None
        else table.delay_samples
        if table is not None
        else 0
    )
    sensor = SensorModel("encoder", counts_per_rev=tuple(cpr) if cpr else None, delay=delay).validate(n)
    est = _encoder_estimator(args, sensor, table, robot.controller.alpha, dt)
    if est is not None and (table is None or table.estimator != est["method"] or table.gains is None):
        est = est["method"]  # design's gains for each run's dt
    return {"counts_per_rev": list(sensor.counts_per_rev or ()), "delay": delay, "estimator": est}
