r"""The chattering benchmark (``smcgen compare --benchmark chattering``): the law family with an
actuator that is not ideal, measured on the torque a motor would have to produce.

Set-up, per robot (the paper's arm, Table A, and a 6-link arm of uniform rods whose actual
masses and inertias are 20 % above the nominal ones, with gravity 9.81 and the paper's
reference and disturbance generalised to six joints):

* the generated C controller step (``smcN_step`` through :mod:`derive.codegen.clib`) at the
  sample time ``Ts`` (1 ms), zero-order hold of its torque;
* the actuator: the commanded torque clipped to ``tau_limit`` and passed through a first-order
  lag :math:`T_a\dot\tau_a = \tau_c - \tau_a` (``T_a`` 2 ms unless told), the plant feels
  :math:`\tau_a + d`;
* the plant: the generated forward dynamics of the actual chain, RK4 with ``substeps`` steps
  per sample on ``[q, q', tau_a]``;
* sensing: exact q, q' at the sample instants; the acceleration the dynamic sliding mode needs
  is the backward difference :math:`(\dot q_k - \dot q_{k-1})/T_s` (noise-free: the reading
  most favourable to dsmc short of an accelerometer);
* encoder-only rows (:data:`ENCODER_ROWS`, on the paper's arm): q read by a 16-bit encoder
  (``q_m = s floor(q / s)``, s = 2 pi / 65536) and nothing else; q, q', q'' for the law from the
  generated estimator ``smcN_estimate`` (``eso``, design's gains for the sample rate, told the
  commanded torque of the last sample).

Gains are designed by one rule for every law: the law's own sliding condition evaluated along
its ideal sliding motion over the whole run (:func:`~derive.studies.design.condition_bound`,
margin 1.2): W for dsmc (reading lyapunov's bound, used for all three readings, as the paper
uses one W) and smc-sat; k1, k2 (Moreno–Osorio) for sta, once from the bound over the whole run
and once from the bound after the first 3 s; the paper's published W = [1, 3] is run as well on
the paper's arm.  ``ct`` is computed torque (W = 0).  ``adaptive`` is the Slotine–Li law
(``smcN_adaptive_*``) with c = 2, K = 10, Gamma = 5, started from the nominal chain's rigid base
parameters inside the box of :func:`~derive.sim.adaptive.default_bounds`.

Metrics over the steady window (t >= ``t_ss``): max |e| per joint (the worst joint is reported),
the total variation of the commanded torque per second :math:`\sum_k |\tau_{k+1} - \tau_k| / T`
(summed over joints), the share of its power above 10 Hz (periodogram of each joint's torque
minus its mean, summed over joints), and over the whole run the peak |tau| and the absolute
mechanical work :math:`\int \sum_i |\tau_{a,i}\dot q_i|\,dt`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..codegen.clib import SmcError, load_library
from ..codegen.config import GenerateConfig, input_hash
from ..codegen.render import generate
from ..model.chain import PlanarChain
from ..model.spec import ControllerSpec, RobotSpec
from ..resources import cache_dir
from ..sim.adaptive import default_bounds, rigid_base
from ..sim.reference import Case
from .design import condition_bound
from .design_sta import sta_propose

__all__ = ["ENCODER_ROWS", "LAW_ROWS", "benchmark", "run_loop", "write_chattering_report"]

#: (row label, law, reading) of the benchmark, in table order
LAW_ROWS = (
    ("dsmc lyapunov", "dsmc", "lyapunov"),
    ("dsmc paper-literal", "dsmc", "paper-literal"),
    ("dsmc step3", "dsmc", "step3"),
    ("smc-sat", "smc-sat", None),
    ("sta", "sta", None),
    ("ct", "ct", None),
    ("adaptive", "adaptive", None),
)

#: the laws run once more with encoder-only sensing (paper's arm), and the encoder's counts per revolution
ENCODER_ROWS = ("dsmc lyapunov", "sta", "adaptive")
ENCODER_COUNTS = 65536.0


def _library(nominal: PlanarChain):
    """The generated library of the benchmark robot (its nominal chain fixes the adaptive law's base set)."""
    n = nominal.n
    robot = (
        RobotSpec(f"bench_{n}link", nominal, nominal, ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n))
        if n != 2
        else RobotSpec.paper()
    )
    config = GenerateConfig(n=n, robot=robot, fold=False)
    base = cache_dir("chattering", f"n{n}-{input_hash(config)[:16]}")
    folder = base / f"n{n}"
    if not (folder / f"smc{n}.h").exists():
        generate(config, base)
    return load_library(folder)


def robots() -> dict:
    """The two benchmark robots as (nominal, actual, case, tau_limit)."""
    six_nom = PlanarChain.uniform(6, l=0.4, m=1.0, g=9.81)
    six_act = PlanarChain(
        l=six_nom.l, m=[1.2 * m for m in six_nom.m], lc=six_nom.lc, I=[1.2 * i for i in six_nom.I], g=9.81
    )
    return {
        "paper 2-link": (PlanarChain.paper_nominal(), PlanarChain.paper_actual(), Case.paper(2), 200.0),
        "6-link": (six_nom, six_act, Case.paper(6), 200.0),
    }


def run_loop(
    lib, nominal, actual, case, law, reading, gains, Ts=1e-3, T=10.0, lag=2e-3, tau_limit=200.0, substeps=2, counts=None
):
    """One sampled closed loop with the actuator lag; returns (t, q, qd, tau_cmd, tau_a) arrays
    (the plant's q, q').  ``counts``: encoder-only sensing with this many counts per revolution
    (module docstring), else exact q, q'."""
    n = nominal.n
    est = None
    if counts is not None:
        from .encoder import estimator_fields

        res = 2.0 * math.pi / counts
        fields = estimator_fields("eso", counts, [2.0] * n, 1.0 / Ts)
        est = lib.estimator(model=nominal, resolution=[res] * n, **fields)
    if law == "adaptive":
        ctl = _AdaptiveStep(lib, nominal, gains)
    else:
        fields = dict(model=nominal, law=law, tau_max=[0.0] * n, z_max=[0.0] * n, **gains)
        if reading is not None:
            fields["switching"] = reading
        ctl = lib.controller(**fields)
    plant = lib.types.make_chain(actual)
    N = int(round(T / Ts))
    t = Ts * np.arange(N + 1)
    qr, qrd, qrdd = case.reference(t)
    q, qd, ta = np.zeros(n), np.zeros(n), np.zeros(n)
    qd_prev = qd.copy()
    Q, QD, TC, TA = (np.empty((N + 1, n)) for _ in range(4))
    h = Ts / substeps
    # the disturbance at every RK4 stage time, once (index 2 (k substeps + j) + {0, 1, 2})
    dtab = case.disturbance(Ts * np.arange(N * substeps * 2 + 1) / (2 * substeps))
    fd = lib.forward_dynamics

    def f(i2, q_, qd_, ta_, tc_):
        return qd_, fd(plant, q_, qd_, ta_ + dtab[i2]), (tc_ - ta_) / lag

    tc = np.zeros(n)
    for k in range(N + 1):
        if est is None:
            acc = (qd - qd_prev) / Ts if k > 0 else np.zeros(n)
            tc = ctl.step(q, qd, acc, qr[k], qrd[k], qrdd[k], Ts)
        else:
            qm, vm, am = est.estimate(res * np.floor(q / res), tc, Ts)
            tc = ctl.step(qm, vm, am, qr[k], qrd[k], qrdd[k], Ts)
        tc = np.clip(tc, -tau_limit, tau_limit)
        Q[k], QD[k], TC[k], TA[k] = q, qd, tc, ta
        if k == N:
            break
        qd_prev = qd.copy()
        for j in range(substeps):
            i2 = 2 * (k * substeps + j)
            a1 = f(i2, q, qd, ta, tc)
            a2 = f(i2 + 1, q + h / 2 * a1[0], qd + h / 2 * a1[1], ta + h / 2 * a1[2], tc)
            a3 = f(i2 + 1, q + h / 2 * a2[0], qd + h / 2 * a2[1], ta + h / 2 * a2[2], tc)
            a4 = f(i2 + 2, q + h * a3[0], qd + h * a3[1], ta + h * a3[2], tc)
            q = q + h / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
            qd = qd + h / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
            ta = ta + h / 6 * (a1[2] + 2 * a2[2] + 2 * a3[2] + a4[2])
    return t, Q, QD, TC, TA


class _AdaptiveStep:
    """The generated ``smcN_adaptive_*`` object behind the interface of clib's Controller.step."""

    def __init__(self, lib, nominal, gains):
        t = self.t = lib.types
        self.lib = lib
        ap = t.adaptive_params()
        for k, v in gains.items():
            getattr(ap, k)[:] = [float(x) for x in v]
        self.a = t.adaptive()
        lib.check("adaptive_setup", lib.fn("adaptive_setup")(self.a, t.make_chain(nominal), ap))

    def step(self, q, qd, qdd, q_ref, qd_ref, qdd_ref, dt):
        inp = self.t.input()
        for name, v in (("q", q), ("qd", qd), ("qdd", qdd), ("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref)):
            getattr(inp, name)[:] = np.asarray(v, float).tolist()
        tau = self.t.array()
        self.lib.check("adaptive_step", self.lib.fn("adaptive_step")(self.a, inp, dt, tau))
        return np.array(tau[:])


def metrics(t, Q, QD, TC, TA, case, t_ss=5.0) -> dict:
    """The benchmark's metrics of one run (module docstring)."""
    qr, _, _ = case.reference(t)
    ss = t >= t_ss - 1e-12
    Ts = float(t[1] - t[0])
    dur = float(t[ss][-1] - t[ss][0])
    tc = TC[ss]
    tv = float(np.abs(np.diff(tc, axis=0)).sum() / dur)
    x = tc - tc.mean(axis=0)
    P = np.abs(np.fft.rfft(x, axis=0)) ** 2
    fr = np.fft.rfftfreq(x.shape[0], Ts)
    total = float(P[1:].sum())
    hf = float(P[fr > 10.0].sum() / total) if total > 0 else 0.0
    e_ss = np.abs(Q[ss] - qr[ss]).max(axis=0)
    work = float(np.sum(np.abs(TA * QD)) * Ts)
    return {
        "ss_max_e": float(e_ss.max()),
        "ss_max_e_joint": e_ss.tolist(),
        "tv_per_s": tv,
        "hf_share": hf,
        "peak_tau": float(np.abs(TC).max()),
        "work": work,
    }


def designed_gains(nominal, actual, case, margin=1.2, T=10.0) -> dict:
    """Per law the gains of the one design rule (module docstring)."""
    n = nominal.n
    alpha = [2.0] * n
    samples = [("actual", actual)]
    wl = condition_bound(nominal, samples, case, alpha, "lyapunov", T=T).propose(margin)
    wc = condition_bound(nominal, samples, case, alpha, "conventional", T=T).propose(margin)
    sb = condition_bound(nominal, samples, case, alpha, "sta", T=T)
    k1, k2 = sta_propose(sb.bound, margin, "moreno-osorio")
    k1s, k2s = sta_propose(sb.bound_after(min(3.0, T)), margin, "moreno-osorio")
    kp, kv = [a * a for a in alpha], [2 * a for a in alpha]
    th0 = rigid_base(nominal)
    lo, hi = default_bounds(th0)
    adaptive = dict(
        c=alpha,
        k=[10.0] * n,
        ks=[0.0] * n,
        phi=[0.05] * n,
        tau_max=[0.0] * n,
        gamma=[5.0] * th0.size,
        lo=list(lo),
        hi=list(hi),
        theta0=list(th0),
    )
    dsmc = dict(kp=kp, kv=kv, w=list(wl))
    return {
        "dsmc": dsmc,
        "smc-sat": dict(c=alpha, w=list(wc), phi=[0.05] * n),
        "sta": dict(c=alpha, kv=list(k1), w=list(k2), kp=[0.0] * n),
        "sta-ss": dict(c=alpha, kv=list(k1s), w=list(k2s), kp=[0.0] * n),
        "ct": dict(kp=kp, kv=kv, w=[0.0] * n),
        "adaptive": adaptive,
    }


def benchmark(lag=2e-3, Ts=1e-3, T=10.0, tau_limit=None, which=None) -> list:
    """Every law of :data:`LAW_ROWS` on every robot of :func:`robots`; a list of result rows."""
    rows = []
    for rname, (nom, act, case, tlim) in robots().items():
        if which is not None and rname not in which:
            continue
        lib = _library(nom)
        g = designed_gains(nom, act, case, T=T)
        runs = [(lbl, law, rd, g["dsmc" if law == "dsmc" else law], "designed") for lbl, law, rd in LAW_ROWS]
        i_sta = next(i for i, r in enumerate(runs) if r[1] == "sta")
        runs.insert(i_sta + 1, ("sta", "sta", None, g["sta-ss"], "designed on the bound for t >= 3 s"))
        runs = [r + (None,) for r in runs]
        if nom.n == 2:
            pub = dict(g["dsmc"], w=[1.0, 3.0])
            runs.insert(1, ("dsmc lyapunov", "dsmc", "lyapunov", pub, "published W = [1, 3]", None))
            enc = f"designed, encoder only ({ENCODER_COUNTS:.0f} counts/rev, eso)"
            runs += [
                (lbl, law, rd, g["dsmc" if law == "dsmc" else law], enc, ENCODER_COUNTS)
                for lbl, law, rd in LAW_ROWS
                if lbl in ENCODER_ROWS
            ]
        for lbl, law, rd, gains, src, counts in runs:
            row = {
                "robot": rname,
                "law": lbl,
                "gains": src,
                "lag_s": lag,
                "Ts": Ts,
                "tau_limit": tau_limit if tau_limit is not None else tlim,
                "params": {k: [float(v) for v in vs] for k, vs in gains.items()},
            }
            try:
                out = run_loop(
                    lib, nom, act, case, law, rd, gains, Ts=Ts, T=T, lag=lag, tau_limit=row["tau_limit"], counts=counts
                )
                m = metrics(*out, case)
                fin = all(math.isfinite(v) for v in (m["ss_max_e"], m["tv_per_s"]))
                row.update(
                    m,
                    status="ok"
                    if fin and m["ss_max_e"] < 0.5
                    else ("lost tracking (steady max|e| >= 0.5 rad)" if fin else "diverged"),
                )
            except SmcError as exc:
                row.update(status=f"error: {exc}")
            rows.append(row)
    return rows


def _fmt(x) -> str:
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def _verdicts(rows) -> list:
    lines = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        rs = [r for r in rows if r["robot"] == robot and r.get("status") == "ok"]
        if not rs:
            continue
        best = {k: min(rs, key=lambda r: r[k]) for k in ("ss_max_e", "tv_per_s", "hf_share", "peak_tau", "work")}
        names = {
            "ss_max_e": "steady-state error",
            "tv_per_s": "torque variation",
            "hf_share": "power above 10 Hz",
            "peak_tau": "peak torque",
            "work": "energy",
        }
        lines.append(
            f"- **{robot}**: "
            + "; ".join(f"{names[k]}: {b['law']} ({b['gains']}, {_fmt(b[k])})" for k, b in best.items())
            + "."
        )
        d = next((r for r in rs if r["law"] == "dsmc lyapunov" and r["gains"] == "designed"), None)
        for s in (r for r in rs if r["law"] == "sta" and d is not None):
            lines.append(
                f"  STA ({s['gains']}) vs the paper's dsmc (lyapunov, designed W): "
                f"steady max|e| {_fmt(s['ss_max_e'])} vs "
                f"{_fmt(d['ss_max_e'])} rad, TV(tau)/s {_fmt(s['tv_per_s'])} vs {_fmt(d['tv_per_s'])} N m/s "
                f"(ratio {_fmt(s['tv_per_s'] / d['tv_per_s'])}), power above 10 Hz {_fmt(s['hf_share'])} vs "
                f"{_fmt(d['hf_share'])}."
            )
        losers = [k for k in best if best[k]["law"].startswith("dsmc")]
        lost = [names[k] for k in best if k not in losers]
        if lost:
            lines.append(f"  The paper's law (dsmc, any reading) does not win on: {', '.join(lost)}.")
    return lines


def write_chattering_report(out, lag=2e-3, Ts=1e-3, T=10.0) -> Path:
    """Run :func:`benchmark` and write ``out/chattering.md`` and ``out/chattering.json`` atomically."""
    from ..atomic import atomic_file

    rows = benchmark(lag=lag, Ts=Ts, T=T)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    head = (
        "| robot | law | gains | steady max abs(e) [rad] | TV(tau)/s [N m/s] | power > 10 Hz | peak abs(tau) [N m] "
        "| work [J] | status |\n|---|---|---|---|---|---|---|---|---|\n"
    )
    body = "".join(
        f"| {r['robot']} | {r['law']} | {r['gains']} | {_fmt(r.get('ss_max_e', '-'))} | "
        f"{_fmt(r.get('tv_per_s', '-'))} | {_fmt(r.get('hf_share', '-'))} | {_fmt(r.get('peak_tau', '-'))} | "
        f"{_fmt(r.get('work', '-'))} | {r['status']} |\n"
        for r in rows
    )
    md = (
        f"# Chattering benchmark\n\nSampled generated C controller (Ts = {Ts:g} s), actuator first-order lag "
        f"{lag * 1e3:g} ms and torque limit, {T:g} s, steady window t >= 5 s (derive/studies/chattering.py, "
        "docs/laws.md).\n\n" + head + body + "\n## Who wins on what\n\n" + "\n".join(_verdicts(rows)) + "\n"
    )
    with atomic_file(out / "chattering.md") as tmp:
        tmp.write_text(md, encoding="utf-8")
    with atomic_file(out / "chattering.json") as tmp:
        tmp.write_text(
            json.dumps({"lag_s": lag, "Ts": Ts, "T": T, "rows": rows}, indent=1, sort_keys=True) + "\n",
            encoding="utf-8",
        )
    return out
