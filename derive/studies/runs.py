"""The study commands: ``smcgen montecarlo``, ``sampled``, ``compare`` and ``paper``.

Each function checks the options against the robot file, runs the study, writes its report
folder and returns the :class:`~derive.studies.outcome.Report` the command prints.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..usage import UsageError, check_out, float_list, given, parse_uncertainty
from .outcome import Report

__all__ = ["montecarlo_command", "sampled_weights", "sampled_command", "compare_command", "paper_command"]


def montecarlo_command(robot: Any, args: Any, scheduler: Callable[[Any], Any]) -> Report:
    """``smcgen montecarlo``: the study on ``robot`` with these options, its report folder
    written; the printed summary.  ``scheduler(args)`` is the context of the Dask client
    (None without ``--scheduler``), entered once the options are checked."""
    from ..model.mjcf import require_mujoco
    from .defaults import robot_case
    from .design import UNCERTAIN_FIELDS, UncertaintyBox
    from .montecarlo import DisturbanceBox, montecarlo, stderr_progress, write_report
    from .simulation import encoder_study_options

    runs, seed, jobs = args.runs, args.seed, args.jobs
    rel, ab = parse_uncertainty(args.uncertainty, UNCERTAIN_FIELDS)
    # the disturbance's default scaled to the robot like its case (the paper's 0.5 / 0.2 N m for its arm)
    try:
        d_scale = float(max(abs(float(d)) for d in robot_case(robot).case.D))
    except ValueError as exc:
        raise UsageError(f"{robot.source}: [case] {exc}") from None
    d_max = args.d_max if args.d_max is not None else d_scale
    dist = DisturbanceBox(
        d_max=d_max,
        omega=args.d_omega,
        step_max=args.d_step if args.d_step is not None else 0.4 * d_scale,
        t_step=args.t_step,
    )
    dt, T = args.dt, args.T
    box = UncertaintyBox(robot.nominal, rel=rel, abs=ab)
    show = runs >= 200 and not args.quiet
    if args.engine == "mujoco":
        require_mujoco()
        if args.scheduler is not None:
            raise UsageError("--engine mujoco runs its samples in this process: give it without --scheduler")
    encoder = encoder_study_options(args, robot, dt)
    with scheduler(args) as client:
        res = montecarlo(
            robot,
            box,
            dist,
            runs,
            seed,
            dt=dt,
            T=T,
            jobs=jobs,
            progress=stderr_progress if show else None,
            scheduler=client,
            engine=args.engine,
            encoder=encoder,
        )
    out = write_report(res, robot, args.out)
    sm = res["summary"]
    where = (
        f"{sm['cluster_threads']} worker threads at {args.scheduler}"
        if client
        else "1 process"
        if args.engine == "mujoco"
        else f"{jobs} processes"
    )
    lines = [
        f"smcgen montecarlo: {runs} runs in {sm['wall_seconds']:.1f} s ({sm['runs_per_minute']:.0f} runs/min, "
        f"{where}); {100 * sm['share_meeting_requirement']:.1f} % meet the steady-state requirement; "
        f"worst max |e| = {max(sm['worst'][0]['max_ss_e']):.3g} rad ({sm['worst'][0]['label']})",
        f"smcgen: wrote {out}/ (summary.md, summary.json, runs.csv, histograms, worst_*.toml)",
    ]
    return Report(lines)


def sampled_weights(robot: Any, W_text: str | None) -> tuple[Any, list[float], str]:
    """``smcgen sampled``'s robot and W: ``--W`` as given, else the robot file's W, else (no
    robot file) 1.2 x the sliding condition of the paper's arm; and where W came from."""
    from ..model.spec import RobotSpec
    from ..sim.reference import Case
    from .design import condition_bound

    if W_text:
        W = float_list(W_text, (robot or RobotSpec.paper()).n, "--W") or []
        if any(w < 0 for w in W):
            raise UsageError(f"--W entries must be >= 0, got {W_text!r}")
        src = "--W"
    elif robot is not None:  # the file's W: what the user designed and will run
        W = list(robot.controller.W)
        src = "the robot file's W (--W to give another)"
    else:  # the built-in paper arm (make sampled): the designed W, as the study has always run
        robot = RobotSpec.paper()
        ctl = robot.controller
        wb = condition_bound(robot.nominal, [("actual", robot.actual)], Case.paper(robot.n), ctl.alpha, ctl.switching)
        W = list(wb.propose(1.2))
        src = "1.2 x the sliding condition for the paper's arm (no --robot)"
    return robot or RobotSpec.paper(), W, src


def sampled_command(robot: Any, args: Any, scheduler: Callable[[Any], Any]) -> Report:
    """``smcgen sampled``: the sampled-loop study on ``robot`` (None: the paper's arm) with W
    from :func:`sampled_weights`, on the Dask client of ``scheduler(args)``; the printed lines."""
    from ..model.mjcf import require_mujoco
    from .sampled import write_sampled_report

    robot, W, src = sampled_weights(robot, args.W)
    if args.engine == "mujoco":
        require_mujoco()
    with scheduler(args) as client:  # a bad address is refused before anything is printed
        lines = [f"smcgen sampled: robot '{robot.name}', W = {_plain(W)} ({src})"]
        out = write_sampled_report(args.out, robot, W, scheduler=client, engine=args.engine)
    lines.append(f"smcgen: wrote {out}/ (sampled.md, sampled.json, figure)")
    return Report(lines)


def compare_command(robot: Any, args: Any) -> Report:
    """``smcgen compare``: the controller family on ``robot`` (None: the paper's arm), or with
    ``--benchmark chattering`` the chattering benchmark; the printed line."""
    from ..model.mjcf import require_mujoco
    from ..model.spec import RobotSpec
    from .compare import write_compare_report
    from .simulation import encoder_study_options

    if args.benchmark == "chattering":
        from .chattering import write_chattering_report

        out_dir = args.out if args.out != "reports/compare" else "reports/chattering"
        check_out(out_dir, "folder")
        lag = args.lag
        if not 1e-4 <= lag <= 0.1:
            raise UsageError(f"--lag must be in [1e-4, 0.1] s, got {given(args.lag)}")
        T = args.T
        if T < 6:
            raise UsageError(f"--T must be >= 6 s (the steady window starts at 5 s), got {given(args.T)}")
        out = write_chattering_report(out_dir, lag=lag, T=T)
        return Report([f"smcgen: wrote {out}/ (chattering.md, chattering.json)"])
    check_out(args.out, "folder")
    robot = robot or RobotSpec.paper()
    margin = args.margin
    if args.engine == "mujoco":
        require_mujoco()
    out = write_compare_report(
        args.out, robot, margin, engine=args.engine, encoder=encoder_study_options(args, robot, 1e-3)
    )
    return Report([f"smcgen: wrote {out}/ (compare.md, compare.json, figures)"])


def paper_command(robot: Any, args: Any) -> Report:
    """``smcgen paper``: the paper's case study on ``robot`` (None: the paper's arm) into
    ``args.out``; the printed line."""
    from ..model.spec import RobotSpec
    from .report import write_paper_report

    if robot is None:
        robot = RobotSpec.paper()
    W = float_list(args.W, robot.n, "--W")
    if W is not None and any(w < 0 for w in W):
        raise UsageError(f"--W entries must be >= 0, got {args.W!r}")
    dt, T, t0 = args.dt, args.T, args.t0
    if args.encoder:  # the encoder-only section runs on the MuJoCo engine
        from ..model.mjcf import require_mujoco

        require_mujoco()
    out = write_paper_report(args.out, robot, extra_W=W, dt=dt, T=T, t0=t0, engine=args.engine, encoder=args.encoder)
    return Report([f"smcgen: wrote {out}/ (metrics.md, metrics.json, figures)"])


def _plain(xs) -> str:
    """A list of numbers as plain text: [0.25, 1.0], never np.float64(0.25)."""
    return "[" + ", ".join(repr(float(x)) for x in xs) + "]"
