"""Robustness study: the closed loop over sampled plants and disturbances, in compiled C.

Each run samples an actual plant from the uncertainty box around the nominal model
(:class:`derive.studies.design.UncertaintyBox`) and a disturbance
``d_i(t) = D_i sin(omega_d t) + step_i [t >= t_step]`` (amplitude, frequency and a step), and
runs the paper's case with the compiled generated library through the simulation program's
batch mode, which returns per-run summaries computed in C with the definitions of
:mod:`derive.sim.metrics`.  Sample ``k`` is drawn from its own ``numpy`` generator, the ``k``-th
child of ``SeedSequence(seed).spawn(runs)``, so a study is reproducible and a sample does not
depend on how many runs there are or where they run; the runs are split over ``jobs``
processes, or, with ``scheduler``, over the workers of a Dask cluster
(:mod:`derive.studies.cluster`) with the same results.

``smcgen montecarlo`` writes ``reports/montecarlo/``: ``runs.csv`` (every sample and its
metrics), ``summary.json`` / ``summary.md`` (share meeting the requirement, worst cases),
histograms, and ``worst_*.toml`` robot files that reproduce the worst runs with
``smcgen simulate --robot``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_dir
from ..model.chain import PlanarChain
from ..model.params import PARAM_LAYOUT
from ..model.robotfile import dump_robot
from ..model.spec import RobotSpec
from ..model.validate import derived_name
from ..sim.csim import CEngineError, adaptive_gains, build_sim_program, sim_command, sim_program_path
from ..sim.metrics import PAPER_REQUIREMENTS
from ..sim.reference import Case
from .defaults import robot_case
from .design import UncertaintyBox
from .figures import pyplot, save_png

__all__ = [
    "DisturbanceBox",
    "Sample",
    "sample_runs",
    "run_batch",
    "batch_task",
    "montecarlo",
    "write_report",
    "METRICS",
]

#: per-joint metrics returned by the C batch mode, in its column order
METRICS = ("ss_e", "ss_ed", "settle_abs", "settle_pct5", "max_tau", "max_s", "tv_tau")


@dataclass(frozen=True)
class DisturbanceBox:
    """Ranges of the sampled disturbance (per joint amplitude, one frequency, a step).

    Parameters
    ----------
    d_max : float
        Sine amplitude drawn uniformly in [0, d_max] per joint [N m].
    omega : (float, float)
        Frequency range [rad/s] of the sine.
    step_max : float
        Step amplitude drawn uniformly in [-step_max, step_max] per joint [N m].
    t_step : (float, float)
        Range of the step's time [s].
    """

    d_max: float = 0.5
    omega: tuple = (0.5 * math.pi, 2.0 * math.pi)
    step_max: float = 0.2
    t_step: tuple = (2.0, 8.0)


@dataclass(frozen=True)
class Sample:
    """One run's plant and disturbance."""

    label: str
    plant: PlanarChain
    D: tuple
    omega_d: float
    step: tuple
    t_step: float

    def line(self) -> str:
        """The simulation program's batch line."""
        vals = list(self.plant.as_vector()) + list(self.D) + [self.omega_d] + list(self.step) + [self.t_step]
        return ",".join(repr(float(v)) for v in vals)

    def case(self, base: Case) -> Case:
        """The run's case: the reference of ``base`` (the robot's case, :func:`robot_case`)
        with this sample's disturbance."""
        return Case(
            c=base.c, a=base.a, D=self.D, omega=base.omega, omega_d=self.omega_d, step=self.step, t_step=self.t_step
        )


def sample_runs(box: UncertaintyBox, dist: DisturbanceBox, runs: int, seed: int) -> list:
    """``runs`` samples, sample ``k`` drawn from the ``k``-th of ``SeedSequence(seed).spawn(runs)``
    (reproducible; the first ``k`` samples of a study are those of a ``k``-run study)."""
    iv = box.intervals()
    keys = sorted(iv)
    n = box.nominal.n
    out = []
    for k, child in enumerate(np.random.SeedSequence(seed).spawn(runs)):
        rng = np.random.default_rng(child)
        vals = {key: float(rng.uniform(*iv[key])) for key in keys}
        plant = box._chain(vals) if keys else box.nominal
        D = tuple(float(x) for x in rng.uniform(0.0, dist.d_max, n))
        om = float(rng.uniform(*dist.omega))
        step = tuple(float(x) for x in rng.uniform(-dist.step_max, dist.step_max, n))
        ts = float(rng.uniform(*dist.t_step))
        out.append(Sample(f"run{k}", plant, D, om, step, ts))
    return out


def _parse_batch_output(text: str, n: int) -> list:
    rows = []
    for line in text.splitlines():
        parts = line.split(",")
        if len(parts) != 1 + len(METRICS) * n:
            raise CEngineError(f"unexpected batch output line: {line[:200]!r}")
        st = int(parts[0])
        vals = np.array([float(x) for x in parts[1:]]).reshape(len(METRICS), n)
        rows.append({"status": st, **{m: vals[i] for i, m in enumerate(METRICS)}})
    return rows


def _run_lines(exe: Path, args: Sequence[str], lines: Sequence[str]) -> str:
    """The simulation program's batch output for ``lines`` (one sample a line)."""
    proc = subprocess.run([str(exe), *args], input="\n".join(lines) + "\n", capture_output=True, text=True)
    if proc.returncode != 0:
        raise CEngineError(proc.stderr.strip() or f"batch run exited with {proc.returncode}")
    return proc.stdout


def batch_task(n: int, program: str, args: Sequence[str], lines: Sequence[str]) -> str:
    """One chunk of samples on a cluster worker: plain data in, the batch output text out.

    The worker builds (or finds in its own cache) the simulation program for ``n`` links and
    refuses to run when its file name differs from ``program``, the client's: a different
    smcgen or C compiler on the worker could give different numbers.
    """
    exe = build_sim_program(n)
    if exe.name != program:
        import socket

        raise CEngineError(
            f"the worker on {socket.gethostname()} built the simulation program {exe.name}, the "
            f"client expects {program}: smcgen or the C compiler differ between them"
        )
    return _run_lines(exe, args, lines)


def run_batch(
    exe: Path,
    robot: RobotSpec,
    samples: Sequence[Sample],
    dt: float,
    T: float,
    t0: float = 0.0,
    jobs: int = 2,
    chunks: int = 20,
    progress=None,
    client=None,
) -> list:
    """Run every sample through the C batch mode; returns one metrics dict per sample.

    With a ``dask.distributed`` ``client`` the chunks run on its workers
    (:func:`batch_task`, which builds its own program; ``exe`` only names it) instead of
    ``jobs`` local processes; the rows are the same.
    """
    n = robot.n
    ctl = robot.controller
    base = robot_case(robot).case  # the reference; each sample brings its disturbance
    cmd = sim_command(
        exe,
        robot.nominal,
        robot.nominal,
        ctl.alpha,
        ctl.W,
        ctl.switching,
        dt,
        T,
        t0,
        base,
        np.zeros(n),
        np.zeros(n),
        Path("-"),
        law=ctl.law,
        adaptive=adaptive_gains(robot),
        c=ctl.c_eff,
        phi=ctl.phi_eff,
        tau_max=ctl.tau_max,
        z_max=ctl.z_max,
        freeze=ctl.freeze_on_saturation,
        k1=ctl.k1_eff,
        k3=ctl.k3_eff,
    )
    out_i = cmd.index("--out")
    del cmd[out_i : out_i + 2]
    cmd += ["--batch", "-"]
    if client is not None:
        from .cluster import chunk_size, run_chunks, worker_threads

        size = chunk_size(len(samples), worker_threads(client), chunks)
        chunks_of_lines = [[s.line() for s in samples[i : i + size]] for i in range(0, len(samples), size)]
        texts = run_chunks(client, batch_task, chunks_of_lines, n, exe.name, cmd[1:], progress=progress)
        return [r for text in texts for r in _parse_batch_output(text, n)]
    size = max(1, math.ceil(len(samples) / max(1, chunks)))
    parts = [samples[i : i + size] for i in range(0, len(samples), size)]
    done = [0]
    lock = threading.Lock()

    def work(part):
        rows = _parse_batch_output(_run_lines(exe, cmd[1:], [s.line() for s in part]), n)
        with lock:  # the workers finish concurrently: one count, one progress line at a time
            done[0] += len(part)
            if progress:
                progress(done[0], len(samples))
        return rows

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as ex:
        results = list(ex.map(work, parts))
    return [r for rows in results for r in rows]


def _meets(row: dict, req: dict) -> bool:
    return (
        row["status"] == 0
        and bool(np.all(row["ss_e"] < req["steady_abs_e_rad"]))
        and bool(np.all(row["ss_ed"] < req["steady_abs_ed_rad_s"]))
    )


def montecarlo(
    robot: RobotSpec,
    box: UncertaintyBox,
    dist: DisturbanceBox,
    runs: int,
    seed: int,
    dt: float = 1e-3,
    T: float = 10.0,
    jobs: int = 2,
    progress=None,
    scheduler=None,
    engine: str = "c",
    encoder: dict | None = None,
) -> dict:
    """Sample, run, and summarise; returns a dict with ``samples``, ``rows`` and ``summary``.

    ``encoder`` (MuJoCo engine only: the C batch mode has no estimator): encoder-only runs,
    ``{"counts_per_rev": ..., "delay": 0, "estimator": name or fields or None}`` as
    :func:`derive.studies.encoder.run_encoder` takes them (None: differencing); each sample gets
    a fresh estimator of the controller's library.

    ``scheduler``: a Dask scheduler address or a ``dask.distributed.Client``; the runs then go
    to the cluster's workers (``jobs`` is not used) and give the same rows as a local study.
    ``engine``: ``c`` (the C batch mode) or ``mujoco`` (derive.sim.mujoco.run_samples, serial,
    local only).
    """
    if engine not in ("c", "mujoco"):
        raise ValueError(f"engine must be c or mujoco, got {engine!r}")
    if engine == "mujoco" and robot.controller.law == "adaptive":
        raise ValueError("the adaptive law runs on the C engine (the MuJoCo engine steps smcN_step)")
    if engine == "mujoco" and scheduler is not None:
        raise ValueError("the MuJoCo engine runs its samples in this process: no scheduler")
    if encoder is not None and engine != "mujoco":
        raise ValueError("encoder-only runs need the MuJoCo engine (the C batch mode has no estimator)")
    mj_kw, sensor_text = {}, None
    if encoder is not None:
        from .encoder import encoder_sensor, estimator_fields

        est = encoder.get("estimator", "eso")
        delay = int(encoder.get("delay", 0))
        if isinstance(est, str):
            est = estimator_fields(est, encoder["counts_per_rev"], robot.controller.alpha, 1.0 / dt, delay)
        sm = encoder_sensor(encoder["counts_per_rev"], delay).validate(robot.n)
        mj_kw = {"sensor": sm, "estimator": est}
        sensor_text = (
            sm.describe_q()
            + "; "
            + (
                "estimator " + est["method"] + " " + repr({k: v for k, v in est.items() if k != "method"})
                if isinstance(est, dict)
                else "q', q'' by backward differences"
                if est is None
                else f"estimator {type(est).__name__}"
            )
        )
    client = threads = None
    if scheduler is not None:
        from .cluster import connect, worker_threads

        client = connect(scheduler)
    try:
        samples = sample_runs(box, dist, runs, seed)
        t_start = time.perf_counter()
        if engine == "mujoco":
            from ..sim.mujoco import run_samples

            rows = run_samples(robot, samples, dt, T, progress=progress, **mj_kw)
        else:
            # a cluster's workers build their own program: the client only needs its name
            exe = build_sim_program(robot.n) if client is None else sim_program_path(robot.n)
            rows = run_batch(exe, robot, samples, dt, T, jobs=jobs, progress=progress, client=client)
        wall = time.perf_counter() - t_start
        if client is not None:
            threads = worker_threads(client)
    finally:
        if client is not None and client is not scheduler:
            client.close()
    req = dict(PAPER_REQUIREMENTS)
    meets = [_meets(r, req) for r in rows]
    ss = np.array([r["ss_e"] for r in rows])
    worst_idx = list(np.argsort(-np.nan_to_num(ss.max(axis=1), nan=np.inf))[:5])
    summary = {
        "robot": robot.name,
        "n": robot.n,
        "runs": runs,
        "seed": seed,
        "dt": dt,
        "T": T,
        "jobs": jobs,
        "engine": engine,
        "law": robot.controller.law,
        "switching": robot.controller.switching,
        "alpha": list(robot.controller.alpha),
        "W": list(robot.controller.W),
        "uncertainty": {"rel": box.rel, "abs": box.abs},
        "disturbance": dataclasses.asdict(dist),
        "requirement": f"steady state (t in [5, 10] s): max |e| < {req['steady_abs_e_rad']:g} rad and "
        f"max |e'| < {req['steady_abs_ed_rad_s']:g} rad/s on every joint",
        "share_meeting_requirement": float(np.mean(meets)) if rows else float("nan"),
        "share_settled_5pct_within_3s": float(
            np.mean([r["status"] == 0 and np.all(r["settle_pct5"] < 3.0) for r in rows])
        )
        if rows
        else float("nan"),
        "failed_runs": int(sum(r["status"] != 0 for r in rows)),
        "wall_seconds": wall,
        "runs_per_minute": runs / wall * 60.0 if wall > 0 else float("inf"),
        **({"cluster_threads": threads} if threads is not None else {}),
        **({"sensor": sensor_text} if sensor_text is not None else {}),
        "worst": [
            {
                "label": samples[i].label,
                "max_ss_e": [float(x) for x in rows[i]["ss_e"]],
                "max_ss_ed": [float(x) for x in rows[i]["ss_ed"]],
                "status": rows[i]["status"],
            }
            for i in worst_idx
        ],
    }
    return {"samples": samples, "rows": rows, "summary": summary, "worst_idx": worst_idx}


def _worst_robot(robot: RobotSpec, s: Sample) -> RobotSpec:
    case = s.case(robot_case(robot).case)
    return dataclasses.replace(robot, name=derived_name(robot.name, f"_{s.label}"), actual=s.plant, case=case.as_dict())


def _histograms(result: dict, out: Path) -> list:
    plt = pyplot()

    rows = [r for r in result["rows"] if r["status"] == 0]
    n = result["summary"]["n"]
    files = []
    for key, label, thr in (
        ("ss_e", "steady-state max |e| [rad]", PAPER_REQUIREMENTS["steady_abs_e_rad"]),
        ("ss_ed", "steady-state max |e'| [rad/s]", PAPER_REQUIREMENTS["steady_abs_ed_rad_s"]),
        ("settle_pct5", "settling time into 5 % of e(t0) [s]", 3.0),
    ):
        fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.0), squeeze=False)
        for j in range(n):
            vals = np.array([r[key][j] for r in rows])
            vals = vals[np.isfinite(vals)]
            ax = axes[0][j]
            if vals.size:
                ax.hist(vals, bins=40, color="C0")
            ax.axvline(thr, color="r", ls="--", lw=1, label="requirement")
            ax.set_xlabel(label)
            ax.set_title(f"joint {j + 1}")
            ax.legend(fontsize=7)
        fig.suptitle(f"Monte Carlo: {result['summary']['runs']} runs, seed {result['summary']['seed']}", fontsize=10)
        files.append(save_png(fig, out / f"hist_{key}.png"))
    return files


def write_report(result: dict, robot: RobotSpec, out_dir: Path | str) -> Path:
    """Write the study's folder atomically."""
    out_dir = Path(out_dir)
    n = robot.n
    with atomic_dir(out_dir) as tmp:
        # the plant's columns: every entry of its parameter vector (as_vector), named by PARAM_LAYOUT
        plant_cols = [
            f"{name}{k + 1}" if per_joint else name
            for name, per_joint, *_ in PARAM_LAYOUT
            for k in range(n if per_joint else 1)
        ]
        head = (
            ["label"]
            + plant_cols
            + [f"D{k + 1}" for k in range(n)]
            + ["omega_d"]
            + [f"step{k + 1}" for k in range(n)]
            + ["t_step", "status"]
            + [f"{m}{k + 1}" for m in METRICS for k in range(n)]
        )
        lines = [",".join(head)]
        for s, r in zip(result["samples"], result["rows"]):
            vals = list(s.plant.as_vector()) + list(s.D) + [s.omega_d] + list(s.step) + [s.t_step]
            mets = [v for m in METRICS for v in r[m]]
            lines.append(
                ",".join(
                    [s.label] + [repr(float(v)) for v in vals] + [str(r["status"])] + [repr(float(v)) for v in mets]
                )
            )
        (tmp / "runs.csv").write_text("\n".join(lines) + "\n")
        worst_files = []
        for rank, i in enumerate(result["worst_idx"], start=1):
            s = result["samples"][i]
            name = f"worst_{rank}.toml"
            (tmp / name).write_text(
                f"# Monte Carlo worst case {rank}: {s.label} (reproduce with smcgen simulate "
                f"--robot {name})\n" + dump_robot(_worst_robot(robot, s)),
                encoding="utf-8",
            )
            worst_files.append(name)
        summary = dict(result["summary"])
        summary["figures"] = _histograms(result, tmp)
        summary["worst_files"] = worst_files
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
        sm = summary
        md = [
            f"# Monte Carlo robustness study: {sm['robot']}",
            "",
            f"{sm['runs']} runs (seed {sm['seed']}), dt = {sm['dt']} s, T = {sm['T']} s, law {sm['law']}"
            f" ({sm['switching']}), alpha = {sm['alpha']}, W = {sm['W']}, "
            + (
                "MuJoCo engine (each sample's plant exported to MuJoCo), one process"
                if sm.get("engine") == "mujoco"
                else f"compiled C engine, {_where(sm)}"
            )
            + f": {sm['wall_seconds']:.1f} s wall, {sm['runs_per_minute']:.0f} runs per minute."
            + (f" Encoder-only: the controller sees {sm['sensor']}." if sm.get("sensor") else ""),
            "",
            f"Uncertainty: relative {sm['uncertainty']['rel']}, absolute {sm['uncertainty']['abs']}; "
            f"disturbance: {sm['disturbance']}.",
            "",
            f"Requirement: {sm['requirement']}.",
            "",
            f"- share meeting the requirement: **{100 * sm['share_meeting_requirement']:.1f} %**",
            f"- share settled into 5 % of e(t0) within 3 s: {100 * sm['share_settled_5pct_within_3s']:.1f} %",
            f"- runs where the library reported an error: {sm['failed_runs']}",
            "",
            "| worst | run | max steady |e| [rad] | max steady |e'| [rad/s] | robot file |",
            "|---|---|---|---|---|",
        ]
        for rank, (w, f) in enumerate(zip(sm["worst"], worst_files), start=1):
            md.append(
                f"| {rank} | {w['label']} | {', '.join(f'{x:.3g}' for x in w['max_ss_e'])} | "
                f"{', '.join(f'{x:.3g}' for x in w['max_ss_ed'])} | `{f}` |"
            )
        md += ["", "Figures: " + ", ".join(f"`{f}`" for f in sm["figures"]), ""]
        (tmp / "summary.md").write_text("\n".join(md))
    return out_dir


def _where(sm: dict) -> str:
    if "cluster_threads" in sm:
        return f"a Dask cluster of {sm['cluster_threads']} worker threads"
    return f"{sm['jobs']} processes"


def stderr_progress(done: int, total: int) -> None:
    """Progress on stderr (for long runs): one line rewritten in place on a terminal, else a
    line per update (a log or a pipe gets no carriage returns)."""
    if sys.stderr.isatty():
        print(
            f"\rsmcgen montecarlo: {done}/{total} runs", end="" if done < total else "\n", file=sys.stderr, flush=True
        )
    else:
        sys.stderr.write(f"smcgen montecarlo: {done}/{total} runs\n")
        sys.stderr.flush()
