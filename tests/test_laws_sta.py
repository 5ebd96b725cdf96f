"""The super-twisting law (``law = "sta"``): the generated C against the numpy reference (the
closed loop and the sampled step), the setup's checks, and ``design --law sta`` closing the
loop on the paper case."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from derive import PlanarChain
from derive.codegen.clib import SmcError
from derive.model.dynamics import derive_dynamics
from derive.model.robotfile import load_robot
from derive.sim.csim import simulate_c
from derive.sim.reference import Case, simulate
from derive.studies.design_sta import STA_RULES, sta_check, sta_propose


def _random_chain(rng, n, g=9.81):
    return PlanarChain(
        l=rng.uniform(0.3, 1.2, n),
        m=rng.uniform(0.5, 2.0, n),
        lc=rng.uniform(0.1, 0.3, n),
        I=rng.uniform(0.01, 0.1, n),
        g=g,
    )


@pytest.mark.parametrize("n,seed", [(2, 0), (2, 1), (3, 3)])
def test_sta_closed_loop_c_matches_reference(n, seed):
    """Random chains, gains (k3 = 0 and > 0) and case: C RK4 closed loop = numpy to round-off."""
    rng = np.random.default_rng(seed)
    nom = PlanarChain.paper_nominal() if n == 2 and seed == 0 else _random_chain(rng, n)
    act = PlanarChain.paper_actual() if n == 2 and seed == 0 else _random_chain(rng, n)
    case = (
        Case.paper(n)
        if seed == 0
        else Case(
            c=rng.uniform(0.5, 1.5, n),
            a=rng.uniform(-0.3, 0.3, n),
            D=rng.uniform(0, 0.5, n),
            omega=float(rng.uniform(1, 4)),
            omega_d=float(rng.uniform(1, 4)),
        )
    )
    kw = dict(
        law="sta",
        c=rng.uniform(1.0, 4.0, n),
        k1=rng.uniform(2.0, 10.0, n),
        k3=np.zeros(n) if seed % 2 == 0 else rng.uniform(0.5, 3.0, n),
        z_max=None if seed < 3 else rng.uniform(0.5, 2.0, n),
        case=case,
    )
    W = rng.uniform(5.0, 40.0, n)
    c = simulate_c(nom, act, [2.0] * n, W, T=0.6, **kw)
    py = simulate(nom, act, [2.0] * n, W, T=0.6, **kw)
    assert np.array_equal(c.t, py.t)
    dq, dqd = np.abs(c.q - py.q).max(), np.abs(c.qd - py.qd).max()
    scale = max(1.0, float(np.abs(py.tau).max()))
    # |S|^(1/2) is not Lipschitz at S = 0: a round-off difference eps in S (or q') moves tau by
    # up to about k1 sqrt(eps) at a crossing of S = 0, and the state carries that on, crossing
    # after crossing (seen on n = 2, seed 1, once the reference's rounding moved by 1e-15: q 3.2e-11,
    # q' 9.7e-9, tau 2.1e-6 of its scale).  So the run is held to test_properties' closed-loop
    # bounds, relative to each signal's scale: 1e-9 (q), 1e-8 (q'), 1e-5 (tau, TOL_TAU_STA); the
    # single step, which has no such history, to 1e-12 below
    dtau = np.abs(c.tau - py.tau).max() / scale
    dsw = np.abs(c.tausw - py.tausw).max() / scale
    s_q, s_qd = max(1.0, float(np.abs(py.q).max())), max(1.0, float(np.abs(py.qd).max()))
    print(f"n={n} seed={seed}: dq={dq:.3g} dqd={dqd:.3g} (scales {s_q:.3g}, {s_qd:.3g}) dtau/scale={dtau:.3g}")
    assert dq <= 1e-9 * s_q and dqd <= 1e-8 * s_qd and dtau <= 1e-5 and dsw <= 1e-5
    assert np.abs(c.s - py.s).max() <= 1e-8 * s_qd
    # the integral term is really active: z moves, so tau_sw is not the square-root term alone
    assert np.abs(py.z).max() > 1e-3


def _numpy_step(num, p, inp, z, dt):
    """tau and z[k+1] of one sampled super-twisting step, from the numeric model (no codegen)."""
    q, qd, qdd, qr, qrd, qrdd = inp
    c, k1, k2, k3 = p["c"], p["kv"], p["w"], p["kp"]
    e, ed = q - qr, qd - qrd
    S = ed + c * e
    u = -(k1 * np.sign(S) * np.sqrt(np.abs(S)) + k3 * S + z)
    tau = num.H(q) @ (qrdd - c * ed + u) + num.M(q, qd) @ qd + num.G(q)
    return tau, z + dt * k2 * np.sign(S), S


@pytest.mark.parametrize("n,seed", [(2, 0), (2, 1), (3, 2)])
def test_sta_sampled_step_matches_numpy(smc, n, seed):
    """smcN_step with law sta: tau, S and z[k+1] = z + dt k2 sgn(S) over a few random samples;
    smcN_reset clears z; bad k1 / k3 are refused with the controller unchanged."""
    lib = smc.lib(n).lib
    rng = np.random.default_rng(seed)
    chain = (
        PlanarChain.paper_nominal()
        if n == 2
        else PlanarChain(l=[1.0] * n, m=[1.0] * n, lc=[0.5] * n, I=[0.08] * n, g=9.81)
    )
    num = derive_dynamics(n).numeric(chain)
    p = dict(
        c=rng.uniform(1, 4, n),
        kv=rng.uniform(1, 10, n),
        w=rng.uniform(1, 50, n),
        kp=rng.uniform(0, 3, n) if seed else np.zeros(n),
    )
    ctl = lib.controller(model=chain, law="sta", **p)
    z = np.zeros(n)
    dt = 1e-3
    for _ in range(5):
        inp = [rng.uniform(-1, 1, n) for _ in range(6)]
        tau = ctl.step(*inp, dt)
        tau_np, z, S = _numpy_step(num, p, inp, z, dt)
        assert np.abs(tau - tau_np).max() <= 1e-12 * max(1.0, np.abs(tau_np).max())
        assert np.abs(ctl.s - S).max() <= 1e-14 and np.abs(ctl.z - z).max() <= 1e-14
    assert np.abs(ctl.z).max() > 0
    before = bytes(ctl.ctrl)
    for bad in (dict(kv=-np.abs(p["kv"])), dict(kv=np.zeros(n)), dict(kp=-1.0 - p["kp"])):
        with pytest.raises(SmcError) as exc:
            ctl.setup(lib.params(model=chain, law="sta", **{**p, **bad}))
        assert exc.value.code == 4  # SMC_E_PARAM
        assert ctl.status == 4
        ctl.ctrl.status = 0  # all but the status (which records the refusal) as it was
        assert bytes(ctl.ctrl) == before
        assert np.array_equal(ctl.z, z)
    ctl.reset()
    assert np.all(ctl.z == 0) and np.all(ctl.tau == 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sta_rules_propose_and_report_shortfall(seed):
    """The proposed gains meet their rule (and Moreno-Osorio's also Levant's k2 > L); halving
    the binding gain fails with a shortfall of about 50 %."""
    rng = np.random.default_rng(seed)
    L = rng.uniform(0.1, 200.0, 3)
    for rule in STA_RULES:
        k1, k2 = sta_propose(L, 1.2, rule)
        chk = sta_check(k1, k2, L, rule)
        assert chk.ok.all() and np.all(chk.ratio > 1.0)
        if rule == "moreno-osorio":
            bad = sta_check(k1, 0.5 * chk.required, L, rule)
        else:
            bad = sta_check(0.5 * chk.required, k2, L, rule)
        assert not bad.ok.any() and np.allclose(bad.ratio, 0.5)
        assert all("FAILS, short by 50 %" in bad.text(j) for j in range(3))


def test_design_sta_closes_the_loop_on_the_paper_case(tmp_path):
    """``design --law sta`` on Table A writes law, c, k1 and k2 = W; the generated C then tracks
    within the paper's band; the published W = [1, 3] as k2 is reported short of both rules."""
    out = tmp_path / "sta.toml"
    p = subprocess.run(
        [sys.executable, "-m", "derive.cli", "design", "--law", "sta", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    assert "do NOT satisfy the moreno-osorio condition" in p.stdout and "do NOT satisfy the levant" in p.stdout
    robot = load_robot(out)
    ctl = robot.controller
    assert ctl.law == "sta" and ctl.k1 is not None
    n = robot.n
    case = Case.paper(n)
    res = simulate_c(
        robot.nominal,
        robot.actual,
        ctl.alpha,
        ctl.W,
        law="sta",
        c=ctl.c_eff,
        k1=ctl.k1_eff,
        k3=ctl.k3_eff,
        T=10.0,
        case=case,
    )
    qr, _, _ = case.reference(res.t)
    ss = res.t >= 5.0
    e_ss = np.abs(res.q - qr)[ss].max(axis=0)
    print("steady max|e|", e_ss)
    assert np.all(e_ss < 0.005)


def test_hand_written_references_match_the_generated_steps(smc, tmp_path):
    """tools/cortexm/c/hand_laws.c (the hand-written super-twisting and adaptive steps the
    Cortex-M4F counts compare against) computes what the generated library computes: the host
    double build of laws_count_main.c, 2000 random samples, to 1e-12 of the torque scale."""
    gen = smc.gen(2)
    exe = tmp_path / "laws_count"
    here = REPO / "tools" / "cortexm" / "c"
    cmd = [
        "cc",
        "-std=c99",
        "-O2",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-Wshadow",
        "-Wdouble-promotion",
        "-Wfloat-conversion",
        "-DSMC_N=2",
        f"-I{gen}",
        f"-I{REPO / 'runtime_c'}",
        str(here / "laws_count_main.c"),
        str(here / "hand_laws.c"),
        str(gen / "smc2.c"),
        str(gen / "smc2_kernels.c"),
        str(gen / "smc_runtime.c"),
        "-lm",
        "-o",
        str(exe),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("dev,"))
    d = {k: float(v) for k, v in (kv.split("=") for kv in line.split(",")[1:])}
    assert d["tau_scale"] > 1.0
    assert max(d["sta_tau"], d["ad_tau"]) <= 1e-12 * d["tau_scale"]
    assert d["sta_z"] <= 1e-15 and d["ad_theta"] <= 1e-12
