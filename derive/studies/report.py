"""The paper's case study as a report: figures like the paper's Figs. 2-5 and metrics.

``make paper`` (``smcgen paper``) runs the closed loop of Table A with the compiled C engine
for the published W = [1, 3] (and optionally a user-given W), for every switching reading and
for computed torque alone (W = 0) as the baseline, and writes ``reports/paper_case/``:

* ``fig2_tracking_errors*.png``, ``fig3_torques*.png``, ``fig4_tau_sw*.png``,
  ``fig5_phase_planes*.png`` -- joints in rows, switching readings in columns;
* ``metrics.json`` (every number) and ``metrics.md`` (the same as tables, with the paper's
  requirements marked met / not met and a plain statement of what reproduces).

Every number comes from the runs; nothing is copied from the paper.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_dir
from ..model.spec import SWITCHING_READINGS, RobotSpec
from ..sim.metrics import PAPER_REQUIREMENTS, band_percent_of_initial, case_metrics, settling_time
from ..sim.reference import Case, SimResult
from .figures import pyplot, save_png
from .sliding import ideal_sliding_trajectory

__all__ = ["run_paper_case", "write_paper_report", "ideal_sliding_trajectory"]

PUBLISHED_W = (1.0, 3.0)


def _w_tag(W: Sequence[float]) -> str:
    return "W" + "_".join(f"{w:g}".replace(".", "p").replace("-", "m") for w in W)


def run_paper_case(
    robot: RobotSpec, W: Sequence[float], dt: float = 1e-3, T: float = 10.0, t0: float = 0.0, engine: str = "c"
) -> dict:
    """Closed loops for every reading plus computed torque; returns {label: SimResult}."""
    alpha = list(robot.controller.alpha)
    runs = {}
    if engine == "c":
        from ..sim.csim import simulate_c as sim

        for reading in SWITCHING_READINGS:
            runs[reading] = sim(robot.nominal, robot.actual, alpha, W, reading, dt=dt, T=T, t0=t0)
        runs["computed-torque"] = sim(robot.nominal, robot.actual, alpha, [0.0] * robot.n, dt=dt, T=T, t0=t0)
    else:
        from ..sim.reference import simulate as sim_py

        for reading in SWITCHING_READINGS:
            runs[reading] = sim_py(robot.nominal, robot.actual, alpha, W, reading, dt=dt, T=T, t0=t0)
        runs["computed-torque"] = sim_py(robot.nominal, robot.actual, alpha, None, dt=dt, T=T, t0=t0, law="ct")
    return runs


def _figures(runs: dict, case: Case, alpha, tag: str, W, out: Path, label: str = "robot 'paper_2link'") -> list:
    plt = pyplot()

    readings = list(SWITCHING_READINGS)
    n = case.n
    files = []
    ct = runs["computed-torque"]

    def grid(title):
        fig, axes = plt.subplots(n, len(readings), figsize=(4.2 * len(readings), 2.6 * n), sharex=True, squeeze=False)
        fig.suptitle(f"{title} — {label}, alpha = {list(alpha)}, W = {list(W)}", fontsize=11)
        return fig, axes

    def save(fig, name, legend=True):
        if legend:
            fig.axes[0].legend(fontsize=7)
        files.append(save_png(fig, out / f"{name}_{tag}.png"))

    def panels(axes, time_axis=True):
        """(column, reading, joint, axes) over the grid, each panel titled by its reading in the
        top row, gridded, and given the time label in the bottom row when ``time_axis``."""
        for c, r in enumerate(readings):
            for j in range(n):
                ax = axes[j][c]
                yield c, r, j, ax
                if j == 0:
                    ax.set_title(r)
                if time_axis and j == n - 1:
                    ax.set_xlabel("t [s]")
                ax.grid(alpha=0.3)

    # Fig. 2: tracking errors
    fig, axes = grid("Fig. 2: tracking errors e = q - q_d")
    e_ct, _ = ct.errors(case)
    errors = {r: runs[r].errors(case)[0] for r in readings}
    for _, r, j, ax in panels(axes):
        ax.plot(runs[r].t, errors[r][:, j], lw=1.2, label=r)
        ax.plot(ct.t, e_ct[:, j], lw=0.8, ls="--", color="0.5", label="computed torque")
        ax.axhspan(-0.005, 0.005, color="g", alpha=0.15, lw=0)
        ax.set_ylabel(f"e{j + 1} [rad]")
    save(fig, "fig2_tracking_errors")

    # Fig. 3: torques
    fig, axes = grid("Fig. 3: control torque tau = tau_eq + tau_sw")
    for _, r, j, ax in panels(axes):
        ax.plot(runs[r].t, runs[r].tau[:, j], lw=1.0)
        ax.set_ylabel(f"tau{j + 1} [N m]")
    save(fig, "fig3_torques", legend=False)

    # Fig. 4: switching torque, with the disturbance (with opposite sign) for comparison
    fig, axes = grid("Fig. 4: switching torque tau_sw (dashed: -d)")
    d = case.disturbance(runs[readings[0]].t)
    for _, r, j, ax in panels(axes):
        ax.plot(runs[r].t, runs[r].tausw[:, j], lw=1.0, label="tau_sw")
        ax.plot(runs[r].t, -d[:, j], lw=0.8, ls="--", color="0.4", label="-d")
        ax.set_ylabel(f"tau_sw{j + 1} [N m]")
    save(fig, "fig4_tau_sw")

    # Fig. 5: phase planes with the sliding surface through the initial error state
    fig, axes = grid("Fig. 5: phase plane (e, e') and the sliding surface S = 0 from e(t0)")
    ideal = {}
    for r in readings:
        e, ed = runs[r].errors(case)
        ideal[r] = (e, ed) + ideal_sliding_trajectory(runs[r].t, e[0], ed[0], alpha)
    for _, r, j, ax in panels(axes, time_axis=False):
        e, ed, ei, edi = ideal[r]
        ax.plot(e[:, j], ed[:, j], lw=1.0, label="closed loop")
        ax.plot(ei[:, j], edi[:, j], lw=0.9, ls="--", color="k", label="sliding surface")
        ax.set_xlabel(f"e{j + 1} [rad]")
        ax.set_ylabel(f"e{j + 1}' [rad/s]")
    save(fig, "fig5_phase_planes")
    return files


def _invariance(res: SimResult, case: Case, alpha) -> list:
    """max |e - e_ideal| over the run, per joint (distance from the ideal sliding motion)."""
    e, ed = res.errors(case)
    ei, _ = ideal_sliding_trajectory(res.t, e[0], ed[0], alpha)
    return [float(v) for v in np.abs(e - ei).max(axis=0)]


def _fmt(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool):
        return "met" if v else "**not met**"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def _markdown(data: dict) -> str:
    req = data["requirements"]
    lines = [
        "# The paper's case study, measured",
        "",
        f"Generated by `make paper` (smcgen). Plant: {data['plant']}, its actual column; controller: its nominal "
        f"column; the paper's case (reference and disturbance); alpha = {data['alpha']}; "
        f"dt = {data['dt']} s (RK4, sgn(S) at every stage); T = {data['T']} s; "
        f"t0 = {data['t0']} s; q(t0) = q'(t0) = 0; engine: {data['engine']}. "
        "Settling time: the first time after which |e| stays inside the band. Steady state: "
        f"t in [{data['steady_window'][0]}, {data['steady_window'][1]}] s.",
        "",
        f"Requirements as printed in the paper: settling time < {req['settling_time_s']} s; steady-state "
        f"|e| < {req['steady_abs_e_rad']} rad and |e'| < {req['steady_abs_ed_rad_s']} rad/s.",
        "",
    ]
    for block in data["runs"]:
        lines += [f"## W = {block['W']}", ""]
        labels = list(block["laws"].keys())
        header = "| quantity | joint | " + " | ".join(labels) + " |"
        lines += [header, "|" + "---|" * (len(labels) + 2)]
        rows = [
            ("settling time, ±0.005 rad [s]", lambda j: j["settling_time_s"]["abs_0.005rad"]),
            ("settling time, 2 % of e(t0) [s]", lambda j: j["settling_time_s"]["pct_2"]),
            ("settling time, 5 % of e(t0) [s]", lambda j: j["settling_time_s"]["pct_5"]),
            ("steady max \\|e\\| [rad]", lambda j: j["steady_max_abs_e_rad"]),
            ("steady max \\|e'\\| [rad/s]", lambda j: j["steady_max_abs_ed_rad_s"]),
            ("max \\|tau\\| [N m]", lambda j: j["max_abs_tau"]),
            ("TV(tau) per second [N m/s]", lambda j: j["tau_total_variation_per_s"]),
            ("power share of tau above 10 Hz", lambda j: j["tau_hf_power_share"]),
            ("max \\|S\\| over [3, 10] s", lambda j: j["max_abs_s_window"]),
            ("max \\|e − e_ideal\\| [rad]", None),
            ("settling < 3 s (±0.005 rad)", lambda j: j["met"]["settling_abs_0.005rad"]),
            ("steady \\|e\\| < 0.005 rad", lambda j: j["met"]["steady_abs_e"]),
            ("steady \\|e'\\| < 0.1 rad/s", lambda j: j["met"]["steady_abs_ed"]),
        ]
        n = data["n"]
        for name, get in rows:
            for k in range(n):
                cells = []
                for lab in labels:
                    m = block["laws"][lab]
                    if get is None:
                        cells.append(_fmt(m["invariance_max_abs_e_dev_rad"][k]))
                    else:
                        cells.append(_fmt(get(m["metrics"]["joints"][k])))
                lines.append(f"| {name} | {k + 1} | " + " | ".join(cells) + " |")
        lines.append("")
        if block.get("encoder"):
            lines += _encoder_markdown(block["encoder"], n, block["W"])
    lines += ["## What reproduces and what does not", ""] + [f"- {s}" for s in data["findings"]] + [""]
    lines += ["Figures: " + ", ".join(f"`{f}`" for f in data["figures"]), ""]
    return "\n".join(lines)


def encoder_rows(robot: RobotSpec, W, case: Case, T: float = 10.0, dt: float = 1e-3) -> list:
    """The encoder-only rows of the report: the generated C controller (dsmc, the robot's
    reading) sampled at ``dt`` with a zero-order hold on the MuJoCo engine (the robot's
    [actual] chain as the plant), once with ideal sensors and then with q only from an encoder
    (the robot's [sensors] counts, else 16 and 12 bits) through the generated default
    estimator (``smcN_estimate``, design's gains) and through backward differencing; per row
    the steady max |e| (second half of the run), the settling time into ±0.005 rad and the
    torque chatter (RMS of the torque change per sample) as a ratio to the ideal-sensor run's."""
    from ..model.sensors import DEFAULT_ESTIMATOR
    from .encoder import chatter, run_encoder, steady_max_error

    sens = robot.sensors
    counts = [tuple(sens.counts_per_rev)] if sens is not None else [(65536.0,) * robot.n, (4096.0,) * robot.n]
    delay = sens.delay_samples if sens is not None else 0
    est = sens.estimator if sens is not None else DEFAULT_ESTIMATOR
    runs = [("ideal sensors", None, None, 0)]
    for c in counts:
        runs += [(f"encoder, {est}", c, est, delay), ("encoder, differencing", c, None, delay)]
    rows, ideal = [], None
    for label, c, e, d in runs:
        res = run_encoder(
            robot, W=list(W), counts_per_rev=None if c is None else list(c), delay=d, estimator=e, T=T, dt=dt, case=case
        )
        m = case_metrics(res, case)
        ch = chatter(res)
        ideal = ch if ideal is None else ideal
        rows.append(
            {
                "sensing": label,
                "counts_per_rev": None if c is None else list(c),
                "delay_samples": d,
                "steady_max_abs_e_rad": steady_max_error(res, case).tolist(),
                "settling_abs_0.005rad_s": [j["settling_time_s"]["abs_0.005rad"] for j in m["joints"]],
                "chatter_over_ideal": (ch / np.where(ideal > 0, ideal, np.nan)).tolist(),
            }
        )
    return rows


def _encoder_markdown(rows: list, n: int, W) -> list:
    lines = [
        f"### Encoder-only sensing, W = {list(W)}",
        "",
        "The generated C controller (dsmc) sampled at 1 kHz with a zero-order hold, the plant in MuJoCo "
        "(the actual chain); q, q', q'' from ideal sensors, or q only from an encoder (floor of q over one "
        "count) through the generated estimator (`smcN_estimate`) or backward differencing. Steady state: "
        "the second half of the run; chatter: RMS of the torque change per sample over the ideal-sensor run's.",
        "",
        "| sensing | counts/rev | delay | joint | steady max \\|e\\| [rad] | settling ±0.005 rad [s] "
        "| chatter / ideal |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = "–" if r["counts_per_rev"] is None else ", ".join(f"{x:g}" for x in r["counts_per_rev"])
        for k in range(n):
            lines.append(
                f"| {r['sensing']} | {c} | {r['delay_samples']} | {k + 1} | {_fmt(r['steady_max_abs_e_rad'][k])} | "
                f"{_fmt(r['settling_abs_0.005rad_s'][k])} | {_fmt(r['chatter_over_ideal'][k])} |"
            )
    return lines + [""]


def _ideal_settling(case: Case, alpha, dt: float, T: float, t0: float) -> dict:
    """Settling times of the ideal sliding motion S = 0 from e(t0) (no W can beat these)."""
    t = t0 + dt * np.arange(int(round(T / dt)) + 1)
    qr, qr_d, _ = case.reference(t0)
    e0, ed0 = -qr, -qr_d  # q(t0) = q'(t0) = 0
    e, _ = ideal_sliding_trajectory(t, e0, ed0, alpha)
    out = {"abs_0.005rad": settling_time(t, e, np.full(case.n, 0.005))}
    for p in (2.0, 5.0):
        out[f"pct_{p:g}"] = settling_time(t, e, band_percent_of_initial(e, p))
    # None: not settled within the run (a --T shorter than the motion needs)
    return {k: [float(x) if np.isfinite(x) else None for x in np.atleast_1d(v)] for k, v in out.items()}


def _findings(data: dict) -> list:
    out = []
    ideal = data["ideal_sliding_settling_s"]
    lim = data["requirements"]["settling_time_s"]
    for key, label in (("abs_0.005rad", "±0.005 rad"), ("pct_2", "2 % of e(t0)"), ("pct_5", "5 % of e(t0)")):
        vals = ideal[key]
        if any(v is None for v in vals):
            out.append(
                f"Ideal sliding motion (S = 0 from e(t0), alpha = {data['alpha']}) does not settle into "
                f"{label} within the run ({data['T']:g} s) for every joint."
            )
            continue
        verdict = (
            f"not below {lim:g} s, so no W can meet 'settling < {lim:g} s' in this band"
            if max(vals) >= lim
            else f"below {lim:g} s, so this band can be met once the sliding mode holds"
        )
        out.append(
            f"Ideal sliding motion (S = 0 from e(t0), alpha = {data['alpha']}) settles into {label} at "
            f"[{', '.join(f'{v:.3g}' for v in vals)}] s: {verdict}."
        )
    for block in data["runs"]:
        W = block["W"]
        for lab, m in block["laws"].items():
            met = m["metrics"]["all_met"]
            js = m["metrics"]["joints"]
            # None where the run does not reach the steady window (a short --T) or never settles
            e_ss = ", ".join(_fmt(j["steady_max_abs_e_rad"], 3) for j in js)
            ed_ss = ", ".join(_fmt(j["steady_max_abs_ed_rad_s"], 3) for j in js)
            st = ", ".join(_fmt(j["settling_time_s"]["abs_0.005rad"], 3) for j in js)
            verdict = "meets" if met.get("all") else "does NOT meet"
            hfs = [j["tau_hf_power_share"] for j in js if j["tau_hf_power_share"] is not None]
            chat = (
                f"share of tau's power above 10 Hz at most {max(hfs):.2g} "
                f"({'no chattering' if max(hfs) < 1e-3 else 'chattering'})"
                if hfs
                else "tau's power spectrum not measured (run too short)"
            )
            out.append(
                f"W = {W}, {lab}: {verdict} the printed requirements — steady max |e| = [{e_ss}] rad, "
                f"max |e'| = [{ed_ss}] rad/s, settling (±0.005 rad) = [{st}] s; {chat}."
            )
    return out


def write_paper_report(
    out_dir: Path | str,
    robot: RobotSpec,
    extra_W: Sequence[float] | None = None,
    dt: float = 1e-3,
    T: float = 10.0,
    t0: float = 0.0,
    engine: str = "c",
    encoder: bool = False,
) -> Path:
    """Run the case and write the report folder atomically; returns its path.  ``encoder``:
    also the encoder-only section (:func:`encoder_rows`, on MuJoCo) for every W."""
    out_dir = Path(out_dir)
    case = Case.paper(robot.n)
    alpha = list(robot.controller.alpha)
    Ws = [tuple(PUBLISHED_W)]
    if extra_W is not None and tuple(extra_W) != tuple(PUBLISHED_W):
        Ws.append(tuple(float(w) for w in extra_W))
    from .defaults import plant_label

    data = {
        "robot": robot.name,
        "plant": plant_label(robot),
        "n": robot.n,
        "alpha": alpha,
        "dt": dt,
        "T": T,
        "t0": t0,
        "engine": engine,
        "steady_window": [5.0, 10.0],
        "requirements": dict(PAPER_REQUIREMENTS),
        "runs": [],
        "figures": [],
    }
    with atomic_dir(out_dir) as tmp:
        for W in Ws:
            runs = run_paper_case(robot, W, dt=dt, T=T, t0=t0, engine=engine)
            tag = _w_tag(W)
            block = {"W": list(W), "laws": {}}
            for lab, res in runs.items():
                block["laws"][lab] = {
                    "metrics": case_metrics(res, case),
                    "invariance_max_abs_e_dev_rad": _invariance(res, case, alpha),
                }
                res.to_csv(tmp / f"run_{tag}_{lab}.csv")
            if encoder:
                block["encoder"] = encoder_rows(robot, W, case, T=T)
            data["runs"].append(block)
            data["figures"] += _figures(runs, case, alpha, tag, W, tmp, data["plant"])
        data["ideal_sliding_settling_s"] = _ideal_settling(case, alpha, dt, T, t0)
        data["findings"] = _findings(data)
        (tmp / "metrics.json").write_text(json.dumps(data, indent=1, allow_nan=False, default=_json_default) + "\n")
        (tmp / "metrics.md").write_text(_markdown(data))
    return out_dir


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(f"not JSON-able: {type(v)}")
