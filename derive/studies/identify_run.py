"""``smcgen excite``, ``identify`` and ``predict``: the identification commands (docs/identification.md).

Each function checks the options against the robot file and the log, writes its output
atomically and returns the :class:`~derive.studies.outcome.Report` the command prints.
"""

from __future__ import annotations

from typing import Any

from ..usage import UsageError, float_list
from .outcome import Report

__all__ = ["excite_command", "identify_command", "predict_command"]


def _window_samples(text: str, t) -> int:
    """--window SECONDS -> an odd number of samples of the log's step."""
    import numpy as np

    w = float(text)
    dt = float(np.mean(np.diff(t))) if t.size > 1 else 1.0
    k = int(round(w / dt))
    return max(k + 1 - k % 2, 7)


def excite_command(robot: Any, args: Any) -> Report:
    """``smcgen excite``: write the excitation trajectory's CSV; the report."""
    from ..atomic import atomic_file
    from ..studies.identify import design_excitation

    n = robot.n
    qlim = float_list(args.qlim, n, "--qlim") or []
    qd_max = float_list(args.qd_max, n, "--qd-max") or []
    q0 = float_list(args.q0, n, "--q0") or [0.0] * n
    if any(v <= 0 for v in qlim + qd_max):
        raise UsageError("--qlim and --qd-max must be > 0")
    T, dt = args.T, args.dt
    if T / dt > 1e7:
        raise UsageError(f"--T / --dt = {T / dt:.3g} samples is too many (at most 1e7)")
    harmonics, seed = args.harmonics, args.seed
    exc = design_excitation(robot.nominal, qlim, qd_max, q0, T=T, harmonics=harmonics, dt=dt, seed=seed)
    with atomic_file(args.out) as tmp:
        tmp.write_text(exc.csv_text())
    return Report(
        [
            f"smcgen: wrote {args.out} ({exc.t.size} rows, {harmonics} harmonics of {1.0 / T:.4g} Hz); condition "
            f"number of the base regressor: {exc.cond:.4g}"
        ]
    )


def _read_log_arg(path: str, n: int, need_tau: bool):
    from ..studies.identify import LogError, read_log

    try:
        return read_log(path, n, need_tau=need_tau)
    except LogError as exc:
        raise UsageError(str(exc)) from None


def identify_command(robot: Any, args: Any, fig: str) -> Report:
    """``smcgen identify``: identify the base parameters from the log, write the robot file and
    the figure ``fig``; the report (the estimates, the notes, what was written)."""
    from dataclasses import replace

    from ..atomic import atomic_file
    from ..model.robotfile import dump_robot
    from ..model.validate import derived_name
    from ..studies.identify import LogError, consistent_chain, identify, write_figure

    log = _read_log_arg(args.log, robot.n, True)
    window = _window_samples(args.window, log.t)
    try:
        res = identify(
            robot.nominal,
            log,
            window,
            lateral={"auto": None, "on": True, "off": False}[args.lateral],
            torque_hold=args.torque == "held",
        )
    except LogError as exc:
        raise UsageError(f"{args.log}: {exc}") from None
    chain, notes = consistent_chain(robot.nominal, res.names, res.theta)
    spec = replace(robot, name=derived_name(robot.name, "_id"), nominal=chain)
    text = dump_robot(spec)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text)
    write_figure(res, fig)
    lines = [res.summary()] + [f"smcgen: note: {note}" for note in notes]
    lines.append(f"smcgen: wrote {args.out} ([nominal] identified; filter window {window} samples) and {fig}")
    return Report(lines)


def predict_command(robot: Any, args: Any) -> Report:
    """``smcgen predict``: write the torques the robot's [nominal] model predicts on the log;
    the report (with the RMS error where the log has torques)."""
    import numpy as np

    from ..atomic import atomic_file
    from ..studies.identify import LogError, predict

    log = _read_log_arg(args.log, robot.n, False)
    window = _window_samples(args.window, log.t)
    try:
        t, pred, raw = predict(robot.nominal, log, window, torque_hold=args.torque == "held")
    except LogError as exc:
        raise UsageError(f"{args.log}: {exc}") from None
    n = robot.n
    lines = [",".join(["t"] + [f"tau{i}" for i in range(1, n + 1)])]
    for k in range(t.size):
        lines.append(",".join(repr(float(v)) for v in (t[k], *pred[k])))
    with atomic_file(args.out) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    msg = f"smcgen: wrote {args.out} ({t.size} rows)"
    if raw is not None:
        rms = np.sqrt(np.mean((raw - pred) ** 2, axis=0))
        rel = rms / np.maximum(np.sqrt(np.mean(raw**2, axis=0)), 1e-300)
        msg += "; RMS error per joint [N m]: " + ", ".join(f"{r:.4g} ({100 * e:.2f} %)" for r, e in zip(rms, rel))
    return Report([msg])
