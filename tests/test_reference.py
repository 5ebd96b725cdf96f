"""derive.sim.reference: the independent numpy closed loop, on cases whose results are known."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from derive import PlanarChain, derive_dynamics
from derive.sim.metrics import case_metrics
from derive.sim.reference import Case, SimResult, csv_header, simulate

ROOT = Path(__file__).resolve().parents[1]
READINGS = ("lyapunov", "step3", "paper-literal")
ALPHA = [2.0, 2.0]
W_PAPER = [1.0, 3.0]


def critically_damped(t, e0, ed0, alpha):
    """Solution of e'' + 2 alpha e' + alpha^2 e = 0 from (e0, ed0) at t = 0."""
    t = np.asarray(t)[:, None]
    return (e0 + (ed0 + alpha * e0) * t) * np.exp(-alpha * t)


# --- Case ---------------------------------------------------------------------------------
def test_case_paper_matches_the_printed_trajectory():
    case = Case.paper()
    assert case.n == 2 and case.c == (1.0, 1.0) and case.a == (0.2, -0.2) and case.D == (0.5, 0.5)
    qd, qd_dot, qd_ddot = case.reference(0.01)  # the paper's "first step"
    np.testing.assert_allclose(qd, [1.0063, 0.9937], atol=1e-4)
    np.testing.assert_allclose(qd_dot, [0.6280, -0.6280], atol=1e-3)
    t = 0.37
    np.testing.assert_allclose(qd, [1 + 0.2 * math.sin(math.pi * 0.01), 1 - 0.2 * math.sin(math.pi * 0.01)])
    _, _, acc = case.reference(t)
    np.testing.assert_allclose(
        acc, [-0.2 * math.pi**2 * math.sin(math.pi * t), 0.2 * math.pi**2 * math.sin(math.pi * t)]
    )
    np.testing.assert_allclose(case.disturbance(t), [0.5 * math.sin(math.pi * t)] * 2)
    # vectorised evaluation agrees with the scalar one
    ts = np.linspace(0, 3, 7)
    vec = case.reference(ts)
    for k, tk in enumerate(ts):
        for a, b in zip(vec, case.reference(tk)):
            np.testing.assert_allclose(a[k], b, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(case.disturbance(ts)[3], case.disturbance(ts[3]))
    c3 = Case.paper(3)
    assert c3.a == (0.2, -0.2, 0.2)
    assert Case.paper(2, D=0.0).disturbance(1.3).tolist() == [0.0, 0.0]
    with pytest.raises(ValueError):
        Case(c=[1.0, 1.0], a=[0.2], D=[0.5, 0.5])
    with pytest.raises(ValueError):
        Case(c=[1.0], a=[0.2], D=[math.nan])
    with pytest.raises(ValueError):
        Case.paper(0)


def test_reference_never_imports_the_casadi_path():
    code = (
        "import sys, derive.sim.reference, derive.sim.metrics\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'casadi' or m in "
        "('derive.codegen.controller', 'derive.codegen.plant', 'derive.codegen.config', "
        "'derive.codegen.plan', 'derive.codegen.cleanup', 'derive.codegen.render')]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


# --- (a) plant = nominal model, no disturbance --------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("dt", [1e-3, 5e-4])
def test_exact_model_stays_on_the_sliding_surface(dt):
    """Plant = nominal model, d = 0, 'lyapunov' reading.

    Then H qdd = H (v - z) exactly, so S = -z (up to rounding) and z obeys zdot = -sgn(z) W.
    Asserted bound: |S| <= W dt (+1e-9 for rounding).  Why: each RK4 step changes z by at
    most (dt/6)(1 + 2 + 2 + 1) W = W dt, and once z != 0 the first stage pushes it back
    (k1 = -sgn(z) W), which makes |z_{k+1}| <= max(|z_k|, W dt); from z(t0) = 0 the state
    can never leave [-W dt, W dt].  Observed: the RK4 map has a fixed point at z = ±W dt/6
    (stage values -1/6, +1/3, -2/3, +5/6 of W dt, weighted mean exactly 0), so |S| settles at
    W dt / 6 and the net forcing of e by z averages out.  Hence e follows
    e'' + Kv e' + Kp e = 0, i.e. (e0 + (ed0 + alpha e0) t) exp(-alpha t), to ~1e-6 rad
    (observed ~5e-8 rad).
    """
    nom = PlanarChain.paper_nominal()
    case = Case.paper(2, D=0.0)
    W = np.array(W_PAPER)
    r = simulate(nom, nom, ALPHA, W, dt=dt, T=5.0, case=case)
    assert np.all(np.abs(r.s) <= W * dt + 1e-9)
    np.testing.assert_allclose(r.s, -r.z, atol=1e-9)  # S = -z: the plant is the model
    e, ed = r.errors(case)
    np.testing.assert_allclose(e[0], -np.array(case.reference(0.0)[0]))  # e(0) = -q_d(0)
    ea = critically_damped(r.t - r.t[0], e[0], ed[0], 2.0)
    err = np.abs(e - ea).max()
    print(f"\n[a] dt={dt:g}: max|S|/(W dt) = {np.abs(r.s).max(axis=0) / (W * dt)}, max|e - e_analytic| = {err:.3e} rad")
    assert err < 1e-6


def test_exact_model_with_gravity_n3_follows_the_surface():
    """Same as (a) for a 3-link chain under gravity (exercises G0 in tau_eq) with t0 = 0.01."""
    chain = PlanarChain(l=[1.0, 0.8, 0.6], m=[1.2, 0.9, 0.5], lc=[0.45, 0.4, 0.3], I=[0.1, 0.05, 0.02], g=9.81)
    case = Case.paper(3, D=0.0)
    W = np.array([1.0, 2.0, 3.0])
    r = simulate(
        chain, chain, [2.0, 3.0, 4.0], W, dt=1e-3, T=2.0, t0=0.01, case=case, q0=[0.1, -0.2, 0.3], qd0=[0.5, 0.0, -0.5]
    )
    assert r.t[0] == 0.01 and r.t[-1] == 0.01 + 2000 * 1e-3
    assert np.all(np.abs(r.s) <= W * 1e-3 + 1e-9)
    e, ed = r.errors(case)
    for j, a in enumerate([2.0, 3.0, 4.0]):
        ea = critically_damped(r.t - r.t[0], e[0, j : j + 1], ed[0, j : j + 1], a)[:, 0]
        assert np.abs(e[:, j] - ea).max() < 1e-6


# --- (b) W = 0 is computed torque ---------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("switching", READINGS)
def test_zero_weight_is_computed_torque(switching):
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    case = Case.paper()
    r = simulate(nom, act, ALPHA, [0.0, 0.0], switching=switching, T=2.0)
    ct = simulate(nom, act, ALPHA, None, law="ct", T=2.0)
    for name in ("t", "q", "qd", "tau", "tausw", "s", "z"):
        assert np.array_equal(getattr(r, name), getattr(ct, name)), name
    assert np.all(r.z == 0) and np.all(r.tausw == 0)
    # tau = H0 (qdd_d - Kv ed - Kp e) + M0 qd + G0 at every row, recomputed here
    num = derive_dynamics(2).numeric(nom)
    qr, qr_d, qr_dd = case.reference(r.t)
    e, ed = r.q - qr, r.qd - qr_d
    Kv, Kp = 2 * np.array(ALPHA), np.array(ALPHA) ** 2
    for k in range(len(r.t)):
        q, qd = r.q[k], r.qd[k]
        expect = num.H(q) @ (qr_dd[k] - Kv * ed[k] - Kp * e[k]) + num.M(q, qd) @ qd + num.G(q)
        np.testing.assert_allclose(r.tau[k], expect, rtol=1e-13, atol=1e-12)
    # W is really ignored by the 'ct' law
    ct2 = simulate(nom, act, ALPHA, [5.0, 5.0], law="ct", T=2.0)
    assert np.array_equal(ct2.q, ct.q)


# --- (c) the paper case, all three readings ----------------------------------------------
@pytest.fixture(scope="module")
def paper_runs():
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    runs = {sw: simulate(nom, act, ALPHA, W_PAPER, switching=sw, dt=1e-3, T=10.0) for sw in READINGS}
    runs["ct"] = simulate(nom, act, ALPHA, None, law="ct", dt=1e-3, T=10.0)
    return runs


@pytest.mark.slow
def test_paper_case_runs_and_reports(paper_runs):
    """Table A, alpha = [2, 2], W = [1, 3], dt = 1e-3, T = 10 s, q(0) = qd(0) = 0.

    Records what happens; the paper's claims (settling < 3 s, steady-state |e| < 0.005 rad,
    |ed| < 0.1 rad/s) are printed as met / not met, not asserted.
    """
    case = Case.paper()
    print()
    for name, r in paper_runs.items():
        assert r.t.shape == (10001,) and r.q.shape == (10001, 2)
        assert r.t[-1] == 10.0 and r.t[1] == 1e-3
        for arr in (r.q, r.qd, r.tau, r.tausw, r.s, r.z):
            assert np.all(np.isfinite(arr))
        m = case_metrics(r, case)
        json.dumps(m, allow_nan=False)
        for jt in m["joints"]:
            st = {k: (None if v is None else round(v, 3)) for k, v in jt["settling_time_s"].items()}
            print(
                f"[c] {name:13s} joint {jt['joint']}: ss max|e| = {jt['steady_max_abs_e_rad']:.4g} rad, "
                f"ss max|ed| = {jt['steady_max_abs_ed_rad_s']:.4g} rad/s, settling {st}, "
                f"max|S|[3,10] = {jt['max_abs_s_window']:.3g}, max|tau| = {jt['max_abs_tau']:.3g}, "
                f"TV(tau)/s = {jt['tau_total_variation_per_s']:.3g}, "
                f"HF share = {jt['tau_hf_power_share']:.2e}"
            )
        print(f"[c] {name:13s} paper requirements met: {m['all_met']}")


def test_paper_case_uses_the_plant_acceleration(paper_runs):
    """S comes from the plant's qdd: it is not -z (the nominal prediction) and it matches a
    finite-difference derivative of the recorded qd (qdd is continuous: z is a state)."""
    case = Case.paper()
    Kv, Kp = 2 * np.array(ALPHA), np.array(ALPHA) ** 2
    for sw in READINGS:
        r = paper_runs[sw]
        if sw == "lyapunov":
            assert np.abs(r.s + r.z).max() > 0.1
        qr, qr_d, qr_dd = case.reference(r.t)
        qdd_fd = np.gradient(r.qd, r.t, axis=0)
        s_fd = (qdd_fd - qr_dd) + Kv * (r.qd - qr_d) + Kp * (r.q - qr)
        assert np.abs(s_fd - r.s)[1:-1].max() < 1e-2
        # the recorded tau_sw is the reading's function of the state z
        num = derive_dynamics(2).numeric(PlanarChain.paper_nominal())
        k = 4321
        if sw == "lyapunov":
            np.testing.assert_allclose(r.tausw[k], -num.H(r.q[k]) @ r.z[k], rtol=1e-13)
        else:
            np.testing.assert_allclose(r.tausw[k], -r.z[k], rtol=0, atol=0)


# --- (d) CSV ------------------------------------------------------------------------------
def test_csv_round_trip_is_exact(paper_runs, tmp_path):
    r = paper_runs["paper-literal"]
    path = tmp_path / "run.csv"
    r.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "t,q1,q2,dq1,dq2,tau1,tau2,tausw1,tausw2,s1,s2"
    assert lines[0].split(",") == csv_header(2)
    assert len(lines) == 10002
    back = SimResult.from_csv(path)
    for name in ("t", "q", "qd", "tau", "tausw", "s"):
        a, b = getattr(r, name), getattr(back, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
        assert np.array_equal(np.signbit(a), np.signbit(b)), name  # even -0.0
    assert back.z is None
    path2 = tmp_path / "again.csv"
    back.to_csv(path2)
    assert path2.read_bytes() == path.read_bytes()
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1,dq1,tau1,tausw1,S1\n0,0,0,0,0,0\n")
    with pytest.raises(ValueError):
        SimResult.from_csv(bad)
    short = tmp_path / "short.csv"  # a row one field short, and one row of eleven numbers wide
    short.write_text(lines[0] + "\n" + lines[1] + "\n" + lines[2].rsplit(",", 1)[0] + "\n")
    with pytest.raises(ValueError, match="short.csv: after the header"):
        SimResult.from_csv(short)
    with pytest.raises(ValueError, match="expected 11 fields a row, got 10"):
        (tmp_path / "narrow.csv").write_text(lines[0] + "\n" + lines[2].rsplit(",", 1)[0] + "\n")
        SimResult.from_csv(tmp_path / "narrow.csv")
    assert SimResult.from_csv(_header_only(tmp_path, lines[0])).t.shape == (0,)


def _header_only(tmp_path, header: str):
    p = tmp_path / "header.csv"
    p.write_text(header + "\n")
    return p


# --- (e) convergence ----------------------------------------------------------------------
@pytest.mark.slow
def test_convergence_order_on_the_discontinuous_rhs():
    """Paper case, 'lyapunov' reading, T = 3 s, dt = 2e-3, 1e-3, 5e-4 (and 1.25e-4 as a
    fine reference); q compared on the common 2e-3 grid, max over time and joints.

    RK4 is fourth order only on smooth right-hand sides; here sgn(S) switches, and each
    switching instant is resolved only to within a step, so the global error is O(dt).
    Observed (successive differences d(2e-3, 1e-3) / d(1e-3, 5e-4)): ratio ~3.2, i.e.
    order ~1.7 on this case; the error against the fine reference has a fitted slope of ~1.3
    over these three steps.  The ratio is erratic: over T = 2 or 4 s, or for the 'step3' and
    'paper-literal' readings, single ratios between ~0.4 and ~5 occur (the error is not
    monotone in dt at these resolutions), while the slope fitted over dt = 4e-3 ... 2.5e-4
    against a 6.25e-5 reference is 0.75 ... 1.3 for all three readings.  Asserted: the
    successive-difference order >= 0.8 and the fitted slope >= 0.7 ("at least ~1"), and no
    sign of fourth order (ratio < 16 / 2 = 8).
    """
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    T = 3.0
    dts = (2e-3, 1e-3, 5e-4)
    runs = [simulate(nom, act, ALPHA, W_PAPER, dt=dt, T=T) for dt in dts]
    ref_dt = 1.25e-4
    ref = simulate(nom, act, ALPHA, W_PAPER, dt=ref_dt, T=T)
    q = [r.q[:: round(2e-3 / dt)] for r, dt in zip(runs, dts)]
    assert all(x.shape == q[0].shape for x in q)
    d1 = np.abs(q[0] - q[1]).max()
    d2 = np.abs(q[1] - q[2]).max()
    ratio = d1 / d2
    order = math.log2(ratio)
    qref = ref.q[:: round(2e-3 / ref_dt)]
    E = [np.abs(x - qref).max() for x in q]
    slope = np.polyfit(np.log(dts), np.log(E), 1)[0]
    print(
        f"\n[e] |q(2e-3) - q(1e-3)| = {d1:.3e}, |q(1e-3) - q(5e-4)| = {d2:.3e}, ratio = {ratio:.3f}, "
        f"observed order = {order:.2f}; errors vs dt=1.25e-4: {[f'{x:.2e}' for x in E]}, "
        f"fitted slope = {slope:.2f}"
    )
    assert order >= 0.8
    assert slope >= 0.7
    assert ratio < 8.0


# --- (f) n = 3, random links --------------------------------------------------------------
@pytest.mark.slow
def test_random_three_link_chain_runs(tmp_path):
    rng = np.random.default_rng(20260101)
    n = 3
    l = rng.uniform(0.5, 1.5, n)
    m = rng.uniform(0.5, 2.0, n)
    lc = l * rng.uniform(0.2, 0.8, n)
    I = m * l**2 / 12 * rng.uniform(0.5, 1.5, n)
    nom = PlanarChain(l=l.tolist(), m=m.tolist(), lc=lc.tolist(), I=I.tolist(), g=9.81)
    act = PlanarChain(
        l=l.tolist(),
        m=(m * rng.uniform(0.8, 1.2, n)).tolist(),
        lc=(lc * rng.uniform(0.9, 1.1, n)).tolist(),
        I=(I * rng.uniform(0.8, 1.2, n)).tolist(),
        g=9.81,
    )
    case = Case.paper(3)
    for sw in READINGS:
        r = simulate(nom, act, [2.0, 2.0, 2.0], [5.0, 5.0, 5.0], switching=sw, dt=1e-3, T=2.0, case=case)
        assert r.t.shape == (2001,)
        for arr in (r.q, r.qd, r.tau, r.tausw, r.s, r.z):
            assert arr.shape == (2001, 3) and np.all(np.isfinite(arr))
        e, _ = r.errors(case)
        print(f"\n[f] n=3 {sw}: |e(2 s)| = {np.abs(e[-1])}")
    r.to_csv(tmp_path / "n3.csv")
    back = SimResult.from_csv(tmp_path / "n3.csv")
    assert back.n == 3 and np.array_equal(back.s, r.s)


# --- argument checking --------------------------------------------------------------------
def test_bad_arguments_raise_value_error():
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    ok = dict(nominal=nom, actual=act, alpha=ALPHA, W=W_PAPER, T=0.01)
    simulate(**ok)
    bad = [
        dict(law="smc"),
        dict(switching="literal"),
        dict(alpha=[2.0]),
        dict(alpha=[2.0, 0.0]),
        dict(W=[1.0, 2.0, 3.0]),
        dict(W=[1.0, -1.0]),
        dict(W=None),
        dict(dt=0.0),
        dict(T=-1.0),
        dict(dt=math.nan),
        dict(q0=[0.0]),
        dict(qd0=[0.0, 0.0, 0.0]),
        dict(case=Case.paper(3)),
        dict(actual=PlanarChain.uniform(3)),
    ]
    for b in bad:
        with pytest.raises(ValueError):
            simulate(**{**ok, **b})


def test_time_grid_and_row_semantics():
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    r = simulate(nom, act, ALPHA, W_PAPER, dt=0.003, T=0.1, t0=0.01)
    N = round(0.1 / 0.003)
    assert r.t.shape == (N + 1,)
    assert np.array_equal(r.t, 0.01 + np.arange(N + 1) * 0.003)
    # row 0: z = 0, so tau_sw = 0 and tau = tau_eq at the initial state
    assert np.all(r.z[0] == 0) and np.all(r.tausw[0] == 0)
    assert np.array_equal(r.q[0], [0.0, 0.0])
    zero = simulate(nom, act, ALPHA, W_PAPER, T=0.0)
    assert zero.t.shape == (1,) and np.all(np.isfinite(zero.s))
