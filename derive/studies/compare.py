"""``make compare``: the controller family on the paper case, at the published and designed W.

For each controller -- the dynamic sliding mode in its three readings, the conventional
sliding mode with sgn, sat and tanh, and computed torque -- at the published W = [1, 3] and at
the W that :mod:`derive.studies.design` proposes for Table A, the compiled C engine runs the paper's
case at two step sizes (chattering of a discontinuous law grows as dt shrinks).  The report
``reports/compare/`` holds ``compare.json`` / ``compare.md`` (accuracy, chattering, effort,
invariance, and which of the paper's claims the numbers support) and PNG figures (torques
side by side with a zoom on the switching, phase planes).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..atomic import atomic_dir
from ..model.spec import RobotSpec
from ..sim.csim import simulate_c
from ..sim.metrics import case_metrics, hf_power_share, total_variation_per_second
from ..sim.reference import Case, SimResult
from .defaults import describe_case, plant_label, robot_case
from .design import condition_bound
from .figures import pyplot, save_png
from .sliding import ideal_sliding_trajectory

__all__ = ["CONTROLLERS", "run_compare", "write_compare_report"]

#: (label, law, reading) of every controller compared
CONTROLLERS = (
    ("dsmc/lyapunov", "dsmc", "lyapunov"),
    ("dsmc/paper-literal", "dsmc", "paper-literal"),
    ("dsmc/step3", "dsmc", "step3"),
    ("smc-sgn", "smc-sgn", "lyapunov"),
    ("smc-sat", "smc-sat", "lyapunov"),
    ("smc-tanh", "smc-tanh", "lyapunov"),
    ("ct", "ct", "lyapunov"),
)

DT_COARSE, DT_FINE = 1e-3, 1e-4
ZOOM = (6.0, 6.1)


def designed_W(robot: RobotSpec, law: str, reading: str, margin: float = 1.2) -> list | None:
    """W from the sliding condition for the robot and its case (worst-case disturbance), or None for ct."""
    if law == "ct":
        return None
    cond = "conventional" if law.startswith("smc-") else reading
    gain = robot.controller.c_eff if law.startswith("smc-") else robot.controller.alpha
    wb = condition_bound(
        robot.nominal,
        [("actual", robot.actual)],
        robot_case(robot).case,
        gain,
        cond,
        friction=robot.controller.friction_compensation,
    )
    return [float(w) for w in wb.propose(margin)]


def _ideal(res: SimResult, case: Case, law: str, alpha, c):
    e, ed = res.errors(case)
    if law.startswith("smc-"):
        tt = (res.t - res.t[0]).reshape(-1, 1)
        return e[0] * np.exp(-np.asarray(c) * tt)
    return ideal_sliding_trajectory(res.t, e[0], ed[0], alpha)[0]


def _window(t, x, a, b):
    m = (t >= a - 1e-9) & (t <= b + 1e-9)
    return x[m]


def _entry(runs: dict, case: Case, law: str, alpha, c, W) -> dict:
    coarse, fine = runs[DT_COARSE], runs[DT_FINE]
    m = case_metrics(coarse, case)
    e, _ = coarse.errors(case)
    ideal = _ideal(coarse, case, law, alpha, c)
    d = case.disturbance(coarse.t)
    corr = []
    for j in range(coarse.n):
        a = _window(coarse.t, coarse.tausw[:, j], 5.0, 10.0)
        b = _window(coarse.t, -d[:, j], 5.0, 10.0)
        corr.append(float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else None)
    return {
        "W": W,
        "steady_max_abs_e_rad": [j["steady_max_abs_e_rad"] for j in m["joints"]],
        "steady_max_abs_ed_rad_s": [j["steady_max_abs_ed_rad_s"] for j in m["joints"]],
        "settling_abs_0.005rad_s": [j["settling_time_s"]["abs_0.005rad"] for j in m["joints"]],
        "settling_pct5_s": [j["settling_time_s"]["pct_5"] for j in m["joints"]],
        "requirements_met": m["all_met"],
        "tv_tau_per_s": {str(dt): [float(v) for v in total_variation_per_second(r.t, r.tau)] for dt, r in runs.items()},
        "hf_share_above_10Hz": {str(dt): [float(v) for v in hf_power_share(r.t, r.tau)] for dt, r in runs.items()},
        "max_abs_tau": [float(v) for v in np.abs(coarse.tau).max(axis=0)],
        "rms_tau": [float(v) for v in np.sqrt(np.mean(coarse.tau**2, axis=0))],
        "invariance_max_abs_e_minus_ideal_rad": [float(v) for v in np.abs(e - ideal).max(axis=0)],
        "corr_tau_sw_with_minus_d_5_10s": corr,
        "abs_s_at_t0": [float(v) for v in np.abs(coarse.s[0])],
        "max_abs_dq_fine_vs_coarse": float(np.abs(fine.q[:: int(round(DT_COARSE / DT_FINE))] - coarse.q).max()),
    }


ENGINE_TEXT = {
    "c": "compiled C engine, RK4",
    "mujoco": "MuJoCo engine (the generated step sampled at 1/dt with a zero-order hold on MuJoCo's "
    "exported [actual] plant, ideal sensor, MuJoCo RK4)",
}


def _engine_run(engine: str, robot: RobotSpec, encoder: dict | None = None):
    """``simulate_c``'s signature for the chosen engine (``c`` or ``mujoco``), with the robot's
    friction compensation; ``encoder`` (MuJoCo only): encoder-only runs as
    :func:`derive.studies.montecarlo.montecarlo` takes them, the estimator's gains chosen for each dt."""
    if engine == "c":
        if encoder is not None:
            raise ValueError("encoder-only runs need the MuJoCo engine (the C engine has no estimator)")

        def run_c(nominal, actual, alpha, W, reading, **kw):
            return simulate_c(nominal, actual, alpha, W, reading, friction=robot.controller.friction_compensation, **kw)

        return run_c
    if engine != "mujoco":
        raise ValueError(f"unknown engine {engine!r} (c or mujoco)")
    from ..sim.mujoco import plant_model, simulate_mujoco

    plant = plant_model(robot)
    extra: Callable[[float], dict[str, Any]] = lambda dt: {}  # noqa: E731
    if encoder is not None:
        from .encoder import encoder_sensor, estimator_fields

        delay = int(encoder.get("delay", 0))
        sensor = encoder_sensor(encoder["counts_per_rev"], delay)
        est = encoder.get("estimator", "eso")

        def extra(dt):
            e = (
                estimator_fields(est, encoder["counts_per_rev"], robot.controller.alpha, 1.0 / dt, delay)
                if isinstance(est, str)
                else est
            )
            return {"sensor": sensor, "estimator": e}

    def run(nominal, actual, alpha, W, reading, **kw):
        return simulate_mujoco(robot, alpha, W, reading, plant=plant, **extra(kw["dt"]), **kw)

    return run


def run_compare(
    robot: RobotSpec, margin: float = 1.2, T: float = 10.0, engine: str = "c", encoder: dict | None = None
) -> dict:
    """Every controller at both W sets and both step sizes; returns results and the runs.
    ``engine``: ``c`` (the continuous loop of the compiled library) or ``mujoco``; ``encoder``:
    encoder-only runs on MuJoCo (:func:`_engine_run`)."""
    sim = _engine_run(engine, robot, encoder)
    case = robot_case(robot).case
    alpha = list(robot.controller.alpha)
    c = list(robot.controller.c_eff)
    phi = list(robot.controller.phi_eff)
    published = list(robot.controller.W)
    results, runs_all = {}, {}
    for label, law, reading in CONTROLLERS:
        W_design = designed_W(robot, law, reading, margin)
        for wname, W in (("published", published), ("designed", W_design)):
            if W is None and wname == "designed":
                continue
            Wr = published if W is None else W
            runs = {
                dt: sim(robot.nominal, robot.actual, alpha, Wr, reading, dt=dt, T=T, case=case, law=law, c=c, phi=phi)
                for dt in (DT_COARSE, DT_FINE)
            }
            key = f"{label} @ {wname} W"
            results[key] = {
                "controller": label,
                "law": law,
                "reading": reading,
                "W_set": wname,
                **_entry(runs, case, law, alpha, c, Wr if law != "ct" else None),
            }
            runs_all[key] = runs
    return {
        "results": results,
        "runs": runs_all,
        "case": case,
        "alpha": alpha,
        "engine": engine,
        "signal": next(iter(runs_all.values()))[DT_COARSE].meta.get("signal") if encoder is not None else None,
    }


def _claims(results: dict) -> list:
    """Which of the paper's claims the numbers support."""
    R = results
    fine, coarse = str(DT_FINE), str(DT_COARSE)
    out = []
    ds = [k for k in R if R[k]["law"] == "dsmc"]
    hf_ds = max(max(R[k]["hf_share_above_10Hz"][fine]) for k in ds)
    hf_sgn = max(max(R[k]["hf_share_above_10Hz"][fine]) for k in R if R[k]["law"] == "smc-sgn")
    out.append(
        {
            "claim": "The dynamic sliding mode's torque is chattering-free (sec. 3, Figs. 3-4).",
            "evidence": f"share of tau's power above 10 Hz at dt = {fine} s: dynamic SMC at most {hf_ds:.2g}; "
            f"conventional sgn-SMC up to {hf_sgn:.2g}.",
            "supported": bool(hf_ds < 1e-3 and hf_ds < hf_sgn),
        }
    )
    tv = [(R[k]["tv_tau_per_s"][coarse], R[k]["tv_tau_per_s"][fine]) for k in R if R[k]["law"] == "smc-sgn"]
    grow = all(max(f) > 1.5 * max(c_) for c_, f in tv)
    out.append(
        {
            "claim": "A discontinuous sgn law chatters, and its chattering grows as the step shrinks (sec. 2).",
            "evidence": "TV(tau) per second of smc-sgn at dt = 1e-3 / 1e-4 s: "
            + "; ".join(
                f"[{', '.join(f'{x:.3g}' for x in c_)}] / [{', '.join(f'{x:.3g}' for x in f)}]" for c_, f in tv
            ),
            "supported": bool(grow),
        }
    )
    inv_ds = {k: max(R[k]["invariance_max_abs_e_minus_ideal_rad"]) for k in ds}
    inv_ds_designed = [v for k, v in inv_ds.items() if R[k]["W_set"] == "designed"]
    inv_smc = [max(R[k]["invariance_max_abs_e_minus_ideal_rad"]) for k in R if R[k]["law"].startswith("smc-")]
    out.append(
        {
            "claim": "No reaching phase: the error follows the sliding surface from the initial state (global "
            "invariance, Fig. 5).",
            "evidence": "max |e - e_ideal| [rad]: "
            + "; ".join(f"{k}: {v:.3g}" for k, v in inv_ds.items())
            + f"; conventional laws: {min(inv_smc):.3g} to {max(inv_smc):.3g}. With z(t0) = 0 the "
            "surface does not pass through the initial state of an uncertain plant: "
            "S(t0) = H0^-1 phi(t0), measured |S(t0)| = ["
            + ", ".join(f"{x:.3g}" for x in R[ds[0]]["abs_s_at_t0"])
            + "], so a reaching phase "
            "remains (it vanishes only if z(t0) = H0^-1 phi(t0), which needs the unknown plant).",
            "supported": bool(inv_ds_designed and max(inv_ds_designed) < 0.05),
        }
    )
    pub = [k for k in ds if R[k]["W_set"] == "published"]
    met = [bool(R[k]["requirements_met"]["steady_abs_e"] and R[k]["requirements_met"]["steady_abs_ed"]) for k in pub]
    out.append(
        {
            "claim": "With W = [1, 3] the tracking requirements are met (Fig. 2: steady |e| < 0.005 rad, "
            "|e'| < 0.1 rad/s).",
            "evidence": "; ".join(
                f"{k}: steady max |e| = [{', '.join(f'{x:.3g}' for x in R[k]['steady_max_abs_e_rad'])}]" for k in pub
            ),
            "supported": bool(all(met)),
        }
    )
    corr = [(k, R[k]["corr_tau_sw_with_minus_d_5_10s"]) for k in ds]
    out.append(
        {
            "claim": "tau_sw takes the form of the matched disturbance with opposite sign (Fig. 4).",
            "evidence": "correlation of tau_sw with -d over [5, 10] s: "
            + "; ".join(f"{k}: [{', '.join('—' if v is None else f'{v:.2f}' for v in cs)}]" for k, cs in corr),
            "supported": bool(all(v is not None and v > 0.9 for _, cs in corr for v in cs)),
        }
    )
    return out


def _figures(res: dict, out: Path) -> list:
    plt = pyplot()

    files = []
    case = res["case"]
    for wset in ("published", "designed"):
        keys = [k for k in res["runs"] if res["results"][k]["W_set"] == wset]
        n = case.n
        # torques, full run and zoom on the switching (fine step)
        fig, axes = plt.subplots(2 * n, len(keys), figsize=(2.9 * len(keys), 2.1 * 2 * n), squeeze=False)
        for c_, k in enumerate(keys):
            fine = res["runs"][k][DT_FINE]
            m = (fine.t >= ZOOM[0]) & (fine.t <= ZOOM[1])
            for j in range(n):
                ax = axes[j][c_]
                ax.plot(fine.t, fine.tau[:, j], lw=0.6)
                ax.set_title(k.split(" @")[0] if j == 0 else "", fontsize=8)
                ax.set_ylabel(f"tau{j + 1} [N m]", fontsize=7)
                ax.tick_params(labelsize=6)
                axz = axes[n + j][c_]
                axz.plot(fine.t[m], fine.tau[m, j], lw=0.7, color="C1")
                axz.set_ylabel(f"tau{j + 1} zoom", fontsize=7)
                axz.tick_params(labelsize=6)
                if j == n - 1:
                    axz.set_xlabel(f"t [s] (zoom {ZOOM[0]}-{ZOOM[1]} s, dt = {DT_FINE})", fontsize=7)
        fig.suptitle(f"Torques at the {wset} W (top: 0-10 s; bottom: zoom on the switching)", fontsize=10)
        files.append(save_png(fig, out / f"torques_{wset}_W.png", dpi=80))
        # phase planes
        fig, axes = plt.subplots(n, len(keys), figsize=(2.9 * len(keys), 2.5 * n), squeeze=False)
        for c_, k in enumerate(keys):
            r = res["results"][k]
            coarse = res["runs"][k][DT_COARSE]
            e, ed = coarse.errors(case)
            if r["law"].startswith("smc-"):
                cc = np.asarray(r.get("c", res["alpha"]))
                ei = e[0] * np.exp(-cc * (coarse.t - coarse.t[0]).reshape(-1, 1))
                edi = -cc * ei
            else:
                ei, edi = ideal_sliding_trajectory(coarse.t, e[0], ed[0], res["alpha"])
            for j in range(n):
                ax = axes[j][c_]
                ax.plot(e[:, j], ed[:, j], lw=0.8)
                ax.plot(ei[:, j], edi[:, j], "k--", lw=0.7)
                ax.set_title(k.split(" @")[0] if j == 0 else "", fontsize=8)
                ax.set_xlabel(f"e{j + 1}", fontsize=7)
                ax.set_ylabel(f"e{j + 1}'", fontsize=7)
                ax.tick_params(labelsize=6)
        fig.suptitle(f"Phase planes at the {wset} W (dashed: ideal sliding motion from e(t0))", fontsize=10)
        files.append(save_png(fig, out / f"phase_planes_{wset}_W.png", dpi=80))
    return files


def _f(v, d=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{d}g}"


def _markdown(data: dict) -> str:
    R = data["results"]
    lines = [
        f"# Controller family on {data['plant']}",
        "",
        f"{data['plant']}, alpha = {data['alpha']} (Kv = 2 alpha, Kp = alpha^2; conventional laws: c = alpha, "
        f"phi = {data['phi']}), {data['case_text']}, "
        + (
            ENGINE_TEXT["mujoco"].replace("ideal sensor", "encoder only: the controller sees " + data["signal"])
            if data.get("signal")
            else ENGINE_TEXT[data.get("engine", "c")]
        )
        + f" at dt = {DT_COARSE} s "
        f"(accuracy, effort, invariance) and {DT_FINE} s (chattering, second column). Designed W: "
        f"{data['margin']} x the sliding condition of each law for this robot and case with a worst-case "
        "disturbance (`smcgen design`).",
        "",
        "| controller | W | steady max \\|e\\| [rad] | steady max \\|e'\\| [rad/s] | settling 5 % [s] | "
        f"TV(tau)/s dt={DT_COARSE} | TV(tau)/s dt={DT_FINE} | HF share dt={DT_COARSE} | HF share dt={DT_FINE} | "
        "RMS tau [N m] | max \\|e − e_ideal\\| [rad] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in R.values():
        j = lambda xs: ", ".join(_f(x) for x in xs)  # noqa: E731
        W = "—" if r["W"] is None else "[" + ", ".join(_f(w, 4) for w in r["W"]) + "]"
        lines.append(
            f"| {r['controller']} ({r['W_set']}) | {W} | {j(r['steady_max_abs_e_rad'])} | "
            f"{j(r['steady_max_abs_ed_rad_s'])} | {j(r['settling_pct5_s'])} | "
            f"{j(r['tv_tau_per_s'][str(DT_COARSE)])} | {j(r['tv_tau_per_s'][str(DT_FINE)])} | "
            f"{j(r['hf_share_above_10Hz'][str(DT_COARSE)])} | {j(r['hf_share_above_10Hz'][str(DT_FINE)])} | "
            f"{j(r['rms_tau'])} | {j(r['invariance_max_abs_e_minus_ideal_rad'])} |"
        )
    lines += [
        "",
        "## The paper's claims against these numbers",
        "",
        "| claim | supported? | evidence |",
        "|---|---|---|",
    ]
    for c in data["claims"]:
        lines.append(f"| {c['claim']} | {'yes' if c['supported'] else '**no**'} | {c['evidence']} |")
    lines += ["", "Figures: " + ", ".join(f"`{f}`" for f in data["figures"]), ""]
    return "\n".join(lines)


def write_compare_report(
    out_dir: Path | str, robot: RobotSpec, margin: float = 1.2, engine: str = "c", encoder: dict | None = None
) -> Path:
    """Run everything and write ``out_dir`` atomically."""
    res = run_compare(robot, margin, engine=engine, encoder=encoder)
    dc = robot_case(robot)
    data = {
        "robot": robot.name,
        "plant": plant_label(robot),
        "case_text": "; ".join(ln.strip() for ln in describe_case(dc, robot)),
        "alpha": res["alpha"],
        "phi": list(robot.controller.phi_eff),
        "margin": margin,
        "dt": [DT_COARSE, DT_FINE],
        "engine": engine,
        "results": res["results"],
        **({"signal": res["signal"]} if res.get("signal") else {}),
    }
    data["claims"] = _claims(res["results"])
    with atomic_dir(out_dir) as tmp:
        data["figures"] = _figures(res, tmp)
        (tmp / "compare.json").write_text(json.dumps(data, indent=1) + "\n")
        (tmp / "compare.md").write_text(_markdown(data))
    return Path(out_dir)
