"""Realism of the sampled controller: what firmware sees versus the ideal continuous loop.

The ideal loop (:func:`derive.sim.csim.simulate_c`) evaluates S from the plant's exact
acceleration at every RK4 stage.  On hardware the controller step runs at a sample rate with
zero-order hold, and the acceleration is a filtered difference of a noisy, quantised
velocity.  :func:`run_study` runs the generated ``smcN_step`` in that setting (the simulation
program's sampled mode: plant RK4 with the torque held, Gaussian noise and quantisation on q
and q', first-order low-pass on the velocity difference) over a grid of sample rates and
filter cutoffs, with clean and with noisy sensors, and compares accuracy and chattering with
the ideal loop.  ``smcgen sampled`` writes ``reports/sampled/`` with the table, figures and the
recommended filter and sample rate, chosen from the measured numbers.
"""

from __future__ import annotations

import json
import math
import subprocess
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_dir
from ..model.spec import RobotSpec
from ..sim.csim import CEngineError, adaptive_gains, build_sim_program, read_rows, sim_command, simulate_c
from ..sim.metrics import case_metrics
from ..sim.reference import Case, SimResult
from .defaults import plant_label, robot_case
from .figures import pyplot, save_png

__all__ = ["Sensor", "simulate_sampled", "run_study", "write_sampled_report"]


@dataclass(frozen=True)
class Sensor:
    """Measurement model: noise standard deviations and quantisation steps."""

    name: str
    noise_q: float = 0.0
    noise_qd: float = 0.0
    quant_q: float = 0.0
    quant_qd: float = 0.0


#: a clean sensor, and a 16-bit absolute encoder (2 pi / 2^16 rad) with a velocity estimate
#: of 1e-3 rad/s noise quantised to 1e-4 rad/s
SENSORS = (Sensor("clean"), Sensor("encoder16", noise_q=0.0, noise_qd=1e-3, quant_q=2 * math.pi / 2**16, quant_qd=1e-4))
RATES_HZ = (250.0, 500.0, 1000.0, 2000.0, 5000.0)
FILTERS_HZ = (0.0, 20.0, 50.0, 100.0, 200.0)


def simulate_sampled(
    robot: RobotSpec,
    W,
    sample_hz: float,
    filter_hz: float,
    sensor: Sensor,
    T: float = 10.0,
    substeps: int = 10,
    seed: int = 1,
    case: Case | None = None,
    engine: str = "c",
) -> SimResult:
    """One sampled run of the generated controller step; rows at the sample times.  ``engine``:
    ``c`` (the simulation program's sampled mode, ``substeps`` RK4 steps per sample) or ``mujoco``
    (derive.sim.mujoco with the same sensor as its velocity signal, MuJoCo's RK4, its default
    sub-steps)."""
    n = robot.n
    ctl = robot.controller
    case = case or robot_case(robot).case
    if engine == "mujoco" and ctl.law == "adaptive":
        raise ValueError("the adaptive law runs on the C engine (the MuJoCo engine steps smcN_step)")
    if engine == "mujoco":
        from ..sim.mujoco import simulate_mujoco
        from ..sim.sensors import SensorModel

        sm = SensorModel(
            signal="velocity",
            noise_q=sensor.noise_q,
            quant_q=sensor.quant_q,
            noise_qd=sensor.noise_qd,
            quant_qd=sensor.quant_qd,
            filter_hz=float(filter_hz),
            seed=int(seed),
        )
        return simulate_mujoco(robot, W=W, dt=1.0 / sample_hz, T=T, case=case, sensor=sm)
    exe = build_sim_program(n, friction=ctl.friction_compensation)
    with tempfile.TemporaryDirectory(prefix="smcgen-sampled-") as tmp:
        out = Path(tmp) / "s.f64"
        cmd = sim_command(
            exe,
            robot.nominal,
            robot.actual,
            ctl.alpha,
            W,
            ctl.switching,
            1.0 / sample_hz,
            T,
            0.0,
            case,
            np.zeros(n),
            np.zeros(n),
            out,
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
        cmd += [
            "--sample-period",
            repr(1.0 / sample_hz),
            "--filter-hz",
            repr(float(filter_hz)),
            "--noise-q",
            repr(sensor.noise_q),
            "--noise-qd",
            repr(sensor.noise_qd),
            "--quant-q",
            repr(sensor.quant_q),
            "--quant-qd",
            repr(sensor.quant_qd),
            "--substeps",
            str(int(substeps)),
            "--seed",
            str(int(seed)),
            "--format",
            "f64",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CEngineError(proc.stderr.strip() or f"sampled run exited with {proc.returncode}")
        return read_rows(out, n)


def _summary(res: SimResult, case: Case) -> dict:
    m = case_metrics(res, case)
    return {
        "steady_max_abs_e_rad": [j["steady_max_abs_e_rad"] for j in m["joints"]],
        "steady_max_abs_ed_rad_s": [j["steady_max_abs_ed_rad_s"] for j in m["joints"]],
        "tv_tau_per_s": [j["tau_total_variation_per_s"] for j in m["joints"]],
        "hf_share_above_10Hz": [j["tau_hf_power_share"] for j in m["joints"]],
        "steady_met": bool(m["all_met"]["steady_abs_e"] and m["all_met"]["steady_abs_ed"]),
    }


def _ideal(robot: RobotSpec, W, T: float) -> dict:
    case = robot_case(robot).case
    ctl = robot.controller
    ideal = simulate_c(
        robot.nominal,
        robot.actual,
        ctl.alpha,
        W,
        ctl.switching,
        dt=1e-4,
        T=T,
        case=case,
        law=ctl.law,
        adaptive=adaptive_gains(robot),
        c=ctl.c_eff,
        phi=ctl.phi_eff,
        tau_max=ctl.tau_max,
        z_max=ctl.z_max,
        freeze=ctl.freeze_on_saturation,
        friction=ctl.friction_compensation,
        k1=ctl.k1_eff,
        k3=ctl.k3_eff,
    )
    return _summary(ideal, case)


def grid_task(robot: RobotSpec, W, T: float, engine: str, points) -> list:
    """The rows of grid points ``(sensor, sample_hz, filter_hz)``: plain data in and out, so a
    cluster worker runs it as well (the simulation program is built where the task runs)."""
    case = robot_case(robot).case
    return [
        {
            "sensor": asdict(sensor),
            "sample_hz": rate,
            "filter_hz": fc,
            **_summary(simulate_sampled(robot, W, rate, fc, sensor, T=T, case=case, engine=engine), case),
        }
        for sensor, rate, fc in points
    ]


#: the encoder-only rows: counts per revolution of the encoder (16 bits, as ``encoder16``'s q)
ENCODER_ONLY_COUNTS = 65536.0


def encoder_only_rows(robot: RobotSpec, W, rates=RATES_HZ, T: float = 10.0) -> list | str:
    """The encoder-only rows: q from a 16-bit encoder alone, q' and q'' from the generated C
    estimator (the default, design's gains for each rate), on the MuJoCo engine (the only
    engine that runs the estimator in the loop: the C engine's sampled mode takes a velocity
    sensor).  A string (the reason) when MuJoCo is not installed, or for the adaptive law."""
    from ..model.mjcf import MujocoMissing, require_mujoco
    from ..model.sensors import DEFAULT_ESTIMATOR
    from .encoder import run_encoder

    if robot.controller.law == "adaptive":
        return "the adaptive law has no encoder-only rows here (the MuJoCo engine steps smcN_step)"
    try:
        require_mujoco()
    except MujocoMissing as exc:
        return str(exc)
    case = robot_case(robot).case
    sensor = {
        "name": f"encoder16 only ({DEFAULT_ESTIMATOR})",
        "counts_per_rev": ENCODER_ONLY_COUNTS,
        "estimator": DEFAULT_ESTIMATOR,
    }
    return [
        {
            "sensor": sensor,
            "sample_hz": rate,
            "filter_hz": 0.0,
            "engine": "mujoco",
            **_summary(
                run_encoder(
                    robot,
                    W=W,
                    counts_per_rev=ENCODER_ONLY_COUNTS,
                    estimator=DEFAULT_ESTIMATOR,
                    T=T,
                    dt=1.0 / rate,
                    case=case,
                ),
                case,
            ),
        }
        for rate in rates
    ]


def run_study(
    robot: RobotSpec,
    W,
    rates=RATES_HZ,
    filters=FILTERS_HZ,
    sensors=SENSORS,
    T: float = 10.0,
    scheduler=None,
    engine: str = "c",
    encoder_only: bool = True,
) -> dict:
    """The ideal loop and every sampled variant (on ``engine``: c or mujoco); returns plain data.

    ``scheduler`` (a ``dask.distributed`` Client or a scheduler address): the runs go to the
    cluster's workers, one grid point a task, with the same results as here.  ``encoder_only``:
    also :func:`encoder_only_rows` (here, at each rate), under ``"encoder_only"``.
    """
    points = [(sensor, rate, fc) for sensor in sensors for rate in rates for fc in filters if fc < rate / 2]
    head = {"robot": robot.name, "plant": plant_label(robot), "W": [float(w) for w in W], "engine": engine}
    enc = encoder_only_rows(robot, W, rates, T) if encoder_only else []
    if scheduler is None:
        return {
            **head,
            "ideal": _ideal(robot, W, T),
            "runs": grid_task(robot, W, T, engine, points),
            "encoder_only": enc,
        }
    from .cluster import connect, run_chunks

    client = connect(scheduler)
    try:
        ideal = client.submit(_ideal, robot, W, T, pure=False)
        rows = run_chunks(client, grid_task, [[p] for p in points], robot, W, T, engine)
        return {**head, "ideal": ideal.result(), "runs": [r for part in rows for r in part], "encoder_only": enc}
    finally:
        if client is not scheduler:
            client.close()


def recommend(data: dict) -> dict:
    """From the noisy-sensor runs that meet the steady-state requirement: the lowest sample
    rate (its most accurate filter) as the minimum, and the run with the least power above
    10 Hz as the preferred setting."""
    noisy = [r for r in data["runs"] if r["sensor"]["name"] != "clean"]
    ok = [r for r in noisy if r["steady_met"]]
    if not ok:
        best = min(noisy, key=lambda r: max(r["steady_max_abs_e_rad"]))
        return {
            "minimum": best,
            "preferred": best,
            "why": "no noisy-sensor setting met the steady-state requirement; both entries are the most accurate run",
        }
    minimum = min(ok, key=lambda r: (r["sample_hz"], max(r["steady_max_abs_e_rad"])))
    preferred = min(ok, key=lambda r: (max(r["hf_share_above_10Hz"]), r["sample_hz"]))
    return {
        "minimum": minimum,
        "preferred": preferred,
        "why": "minimum: the lowest sample rate whose noisy-sensor run meets the steady-state requirement (its "
        "most accurate filter); preferred: the run meeting it with the least power of tau above 10 Hz",
    }


def _degradation(data: dict) -> str:
    ideal = data["ideal"]
    noisy = [r for r in data["runs"] if r["sensor"]["name"] != "clean"]
    best_e = min(max(r["steady_max_abs_e_rad"]) for r in noisy)
    tv = [max(r["tv_tau_per_s"]) for r in noisy]
    hf = [max(r["hf_share_above_10Hz"]) for r in noisy]
    return (
        f"the best noisy-sensor steady-state error is {best_e:.3g} rad against "
        f"{max(ideal['steady_max_abs_e_rad']):.3g} "
        f"rad ideal ({best_e / max(ideal['steady_max_abs_e_rad']):.1f}x); TV(tau) per second is {min(tv):.3g} to "
        f"{max(tv):.3g} against {max(ideal['tv_tau_per_s']):.3g} ideal, and the share of tau's power above 10 Hz "
        f"{min(hf):.2g} to {max(hf):.2g} against {max(ideal['hf_share_above_10Hz']):.2g}: the switching state "
        "now integrates sgn of a noisy, delayed S, so z dithers with steps of W / f_s and the torque chatters "
        "at the sample rate; without a filter the differenced velocity noise dominates S."
    )


def _cutoff(fc: float) -> str:
    return "none" if fc == 0 else f"{fc:g} Hz"


def _figure(data: dict, out: Path) -> str:
    import matplotlib.ticker

    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    ideal_e = max(data["ideal"]["steady_max_abs_e_rad"])
    for sname, ls in (("clean", "--"), ("encoder16", "-")):
        for k, fc in enumerate(sorted({r["filter_hz"] for r in data["runs"]})):
            rs = sorted(
                (r for r in data["runs"] if r["sensor"]["name"] == sname and r["filter_hz"] == fc),
                key=lambda r: r["sample_hz"],
            )
            if not rs:
                continue
            x = [r["sample_hz"] for r in rs]
            lab = f"{sname}, filter {_cutoff(fc)}"
            axes[0].loglog(
                x, [max(r["steady_max_abs_e_rad"]) for r in rs], ls, color=f"C{k}", marker="o", ms=3, label=lab
            )
            axes[1].loglog(
                x, [max(max(r["hf_share_above_10Hz"]), 1e-12) for r in rs], ls, color=f"C{k}", marker="o", ms=3
            )
    enc = data.get("encoder_only")
    if isinstance(enc, list) and enc:
        rs = sorted(enc, key=lambda r: r["sample_hz"])
        x = [r["sample_hz"] for r in rs]
        axes[0].loglog(
            x,
            [max(r["steady_max_abs_e_rad"]) for r in rs],
            "-",
            color="k",
            marker="s",
            ms=4,
            label=rs[0]["sensor"]["name"] + ", MuJoCo",
        )
        axes[1].loglog(x, [max(max(r["hf_share_above_10Hz"]), 1e-12) for r in rs], "-", color="k", marker="s", ms=4)
    axes[0].axhline(ideal_e, color="k", lw=0.8, label="ideal continuous loop")
    axes[0].axhline(0.005, color="r", lw=0.8, ls=":", label="requirement 0.005 rad")
    axes[0].set_xlabel("sample rate [Hz]")
    axes[0].set_ylabel("steady-state max |e| [rad]")
    axes[1].axhline(1e-3, color="r", lw=0.8, ls=":")
    axes[1].set_xlabel("sample rate [Hz]")
    axes[1].set_ylabel("share of tau's power above 10 Hz")
    axes[0].legend(fontsize=6, ncol=2)
    for ax in axes:
        ax.set_xticks(sorted({r["sample_hz"] for r in data["runs"]}))
        ax.set_xticks([], minor=True)
        ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    fig.suptitle(
        "Sampled controller step vs the ideal loop (W = [" + ", ".join(f"{w:.4g}" for w in data["W"]) + "])",
        fontsize=10,
    )
    return save_png(fig, out / "sampled_accuracy_chattering.png")


def write_sampled_report(out_dir: Path | str, robot: RobotSpec, W, **kw) -> Path:
    """Run the study and write ``out_dir`` atomically."""
    data = run_study(robot, W, **kw)
    data["recommendation"] = recommend(data)
    rec = data["recommendation"]
    with atomic_dir(out_dir) as tmp:
        data["figure"] = _figure(data, tmp)
        (tmp / "sampled.json").write_text(json.dumps(data, indent=1) + "\n")
        f = lambda xs: ", ".join(f"{x:.3g}" for x in xs)  # noqa: E731
        md = [
            "# The sampled controller step versus the ideal continuous loop",
            "",
            (
                f"{data['plant']}, the adaptive law (`smcN_adaptive_step`, the robot file's adaptive gains). "
                "Ideal: RK4 closed loop on [q, q', theta] at dt = 1e-4 s. Sampled: `smcN_adaptive_step` at the "
                "sample rate, torque held (zero-order hold), "
                if robot.controller.law == "adaptive"
                else f"{data['plant']}, W = {data['W']} ({robot.controller.law}, {robot.controller.switching}), "
                f"alpha = {list(robot.controller.alpha)}. Ideal: RK4 closed loop at dt = 1e-4 s with S from the "
                "plant's exact acceleration at every stage. Sampled: `smcN_step` at the sample rate, torque held "
                "(zero-order hold), "
            )
            + (
                "plant MuJoCo (the exported [actual] chain, its RK4, one sub-step per sample)"
                if data.get("engine") == "mujoco"
                else "plant RK4 with 10 substeps"
            )
            + ", acceleration = first-order low-pass (cutoff below) of the difference of "
            "the measured velocity. Sensors: `clean`; `encoder16`: q quantised to 2 pi / 2^16 rad, q' with "
            "1e-3 rad/s Gaussian noise quantised to 1e-4 rad/s.",
            "",
            f"Ideal loop: steady max |e| = [{f(data['ideal']['steady_max_abs_e_rad'])}] rad, TV(tau)/s = "
            f"[{f(data['ideal']['tv_tau_per_s'])}], HF share = [{f(data['ideal']['hf_share_above_10Hz'])}].",
            "",
            f"**Recommended** ({rec['why']}): at least **{rec['minimum']['sample_hz']:g} Hz with a "
            f"{_cutoff(rec['minimum']['filter_hz'])} acceleration filter** (steady max |e| = "
            f"[{f(rec['minimum']['steady_max_abs_e_rad'])}] rad, HF share "
            f"[{f(rec['minimum']['hf_share_above_10Hz'])}]);"
            f" preferred **{rec['preferred']['sample_hz']:g} Hz with {_cutoff(rec['preferred']['filter_hz'])}** "
            f"(steady max |e| = [{f(rec['preferred']['steady_max_abs_e_rad'])}] rad, HF share "
            f"[{f(rec['preferred']['hf_share_above_10Hz'])}]).",
            "",
            "Degradation versus the ideal loop, measured: " + _degradation(data),
            "",
            "| sensor | sample rate [Hz] | filter [Hz] | steady max \\|e\\| [rad] | steady max \\|e'\\| [rad/s] | "
            "TV(tau)/s | HF share > 10 Hz | steady req. met |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in data["runs"]:
            md.append(
                f"| {r['sensor']['name']} | {r['sample_hz']:g} | {_cutoff(r['filter_hz'])} | "
                f"{f(r['steady_max_abs_e_rad'])} | {f(r['steady_max_abs_ed_rad_s'])} | {f(r['tv_tau_per_s'])} | "
                f"{f(r['hf_share_above_10Hz'])} | {'yes' if r['steady_met'] else 'no'} |"
            )
        enc = data.get("encoder_only")
        if isinstance(enc, list):
            for r in enc:
                md.append(
                    f"| {r['sensor']['name']} | {r['sample_hz']:g} | – (estimator) | "
                    f"{f(r['steady_max_abs_e_rad'])} | {f(r['steady_max_abs_ed_rad_s'])} | {f(r['tv_tau_per_s'])} | "
                    f"{f(r['hf_share_above_10Hz'])} | {'yes' if r['steady_met'] else 'no'} |"
                )
        if enc:
            md += [
                "",
                "Encoder-only rows (`encoder16 only`): q from a 16-bit encoder alone (no velocity sensor), "
                "q' and q'' from the generated C estimator `smcN_estimate` (design's gains for the rate, "
                "docs/estimator.md), run on the MuJoCo engine whatever `--engine` (the C engine's sampled "
                "mode takes a velocity sensor); not part of the recommendation, which is about the velocity "
                "sensor's filter."
                if isinstance(enc, list)
                else f"Encoder-only rows left out: {enc}",
            ]
        md += ["", f"Figure: `{data['figure']}`", ""]
        (tmp / "sampled.md").write_text("\n".join(md))
    return Path(out_dir)
