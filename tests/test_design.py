"""Design tools: gains from a settling requirement, W from the sliding condition."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO as ROOT
from derive import PlanarChain, derive_dynamics, load_robot
from derive.sim.csim import simulate_c
from derive.sim.metrics import case_metrics
from derive.sim.reference import Case
from derive.studies.design import (
    UncertaintyBox,
    alpha_for_settling,
    condition_bound,
    design_W,
    settling_time_ideal,
    sliding_trajectory,
)


@pytest.mark.parametrize("alpha,band", [(2.0, 0.005), (1.3, 0.02), (5.0, 0.001)])
def test_settling_time_matches_closed_form(alpha, band):
    """e0 = 1, e0' = 0: e(t) = (1 + a t) e^{-a t}; the settling time T solves (1 + a T) e^{-a T} = band."""
    T = settling_time_ideal(1.0, 0.0, alpha, band)
    assert (1 + alpha * T) * math.exp(-alpha * T) == pytest.approx(band, rel=1e-9)
    # independent: dense grid of the same signal
    t = np.linspace(0, 20 / alpha, 2_000_001)
    e = (1 + alpha * t) * np.exp(-alpha * t)
    T_grid = t[np.nonzero(np.abs(e) >= band)[0][-1]]
    assert abs(T - T_grid) <= t[1]


@pytest.mark.parametrize(
    "e0,ed0,Ts,band", [(-1.0, -0.628, 3.0, 0.005), (-1.0, 0.628, 2.0, 0.05), (0.5, 0.0, 1.0, 0.01)]
)
def test_alpha_for_settling_is_the_smallest_alpha(e0, ed0, Ts, band):
    a = alpha_for_settling(e0, ed0, Ts, band)
    assert settling_time_ideal(e0, ed0, a, band) <= Ts + 1e-9
    assert settling_time_ideal(e0, ed0, a * (1 - 1e-6), band) > Ts - 1e-6


def _psi_series(nominal, actual, case, alpha, t):
    """H0^-1 phi and phi along the ideal sliding motion, from the sympy model's numbers."""
    n = nominal.n
    model = derive_dynamics(n)
    m0, ma = model.numeric(nominal), model.numeric(actual)
    q, qd, qdd, _ = sliding_trajectory(case, alpha, t)
    d = case.disturbance(t)
    psi, phi = np.empty((len(t), n)), np.empty((len(t), n))
    for k in range(len(t)):
        phi[k] = m0.inverse_dynamics(q[k], qd[k], qdd[k]) - ma.inverse_dynamics(q[k], qd[k], qdd[k]) + d[k]
        psi[k] = np.linalg.solve(m0.H(q[k]), phi[k])
    return psi, phi, q


@pytest.mark.parametrize("reading", ["lyapunov", "step3"])
def test_w_bound_matches_finite_differences(reading):
    """The AD bound along the trajectory equals a brute-force central difference in time."""
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    case = Case.paper(2)
    alpha = [2.0, 2.0]
    wb = condition_bound(nom, [("A", act)], case, alpha, reading, T=2.0, dt_eval=0.01, disturbance="case")
    h = 1e-5
    idx = [10, 50, 120, 199]
    for k in idx:
        tk = wb.t[k]
        tt = np.array([0.0, tk - h, tk + h, tk])  # the motion starts at t[0] = 0
        psi, phi, q = _psi_series(nom, act, case, alpha, tt)
        if reading == "lyapunov":
            fd = (psi[2] - psi[1]) / (2 * h)
        else:
            H0 = derive_dynamics(2).numeric(nom).H(q[3])
            fd = np.linalg.solve(H0, (phi[2] - phi[1]) / (2 * h))
        assert np.allclose(wb.series["A"][k], np.abs(fd), rtol=1e-5, atol=1e-6), (k, wb.series["A"][k], fd)


def test_paper_literal_condition_checks_torque_space():
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    wb = condition_bound(nom, [("A", act)], Case.paper(2), [2, 2], "paper-literal", T=4.0)
    W = wb.propose(1.0)
    assert wb.satisfied_by(W).all()
    assert not wb.satisfied_by(0.9 * W).all()


def test_box_contains_explicit_and_corners():
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    box = UncertaintyBox(nom, rel={"m": 0.3}, abs={"lc": 0.1}, explicit=(act,))
    s = box.samples(n_random=5, seed=1)
    assert len(s) == 1 + 2**4 + 5
    ms = np.array([c.m for _, c in s[1:17]])
    assert set(np.round(ms[:, 1], 12)) == {0.7, 1.3}
    W, wb = design_W(nom, box, Case.paper(2), [2, 2], "lyapunov", n_random=5, T=3.0)
    assert np.all(W >= 1.2 * wb.bound_after(0.0) - 1e-12)


def test_designed_W_meets_steady_state_requirements_on_table_a():
    """The paper's W = [1, 3] fails condition (22) on Table A; the designed W holds the
    sliding mode: steady-state |e| < 0.005 rad and |e'| < 0.1 rad/s."""
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    case = Case.paper(2)
    wb = condition_bound(nom, [("A", act)], case, [2, 2], "lyapunov", disturbance="bound")
    assert not wb.satisfied_by([1.0, 3.0]).any()
    W = wb.propose(1.2)
    m = case_metrics(simulate_c(nom, act, [2, 2], W, "lyapunov"), case)
    assert m["all_met"]["steady_abs_e"] and m["all_met"]["steady_abs_ed"]
    m_pub = case_metrics(simulate_c(nom, act, [2, 2], [1, 3], "lyapunov"), case)
    assert not m_pub["all_met"]["steady_abs_e"]


@pytest.mark.parametrize(
    "law,reading",
    [
        ("dsmc", "lyapunov"),
        ("dsmc", "paper-literal"),
        ("dsmc", "step3"),
        ("smc-sgn", "lyapunov"),
        ("smc-sat", "lyapunov"),
        ("smc-tanh", "lyapunov"),
    ],
)
def test_nominal_plant_without_disturbance_meets_requirements(law, reading):
    """Exact model, no disturbance: every sliding-mode law meets the steady-state requirements
    and settles into 5 % of e(t0) within 3 s (the ±0.005 rad band cannot be met by any W at
    alpha = 2: the ideal motion itself needs 3.85 s; see the paper report).  The conventional
    laws start off their surface S = e' + c e (|S(0)| = 2.6 on joint 1) and reach it at rate W,
    so they get W = 5 (reaching in about 0.5 s); the dynamic laws keep the paper's W."""
    nom = PlanarChain.paper_nominal()
    case = Case.paper(2).with_disturbance(0.0)
    W = [1, 3] if law == "dsmc" else [5, 5]
    res = simulate_c(nom, nom, [2, 2], W, reading, case=case, law=law)
    m = case_metrics(res, case)
    assert m["all_met"]["steady_abs_e"] and m["all_met"]["steady_abs_ed"], m
    assert all(j["settling_time_s"]["pct_5"] < 3.0 for j in m["joints"])


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "derive.cli", *args], capture_output=True, text=True, cwd=ROOT)


@pytest.mark.slow
def test_design_cli_reports_verdict_and_writes_usable_toml(tmp_path):
    out = tmp_path / "design.toml"
    p = _cli("design", "--out", str(out), "--settling", "3", "--band-pct", "5")
    assert p.returncode == 0, p.stderr
    assert "W = [1, 3] does NOT satisfy the condition" in p.stdout
    assert "proposed W" in p.stdout and "binds at t =" in p.stdout
    spec = load_robot(out)
    for i in range(2):
        assert (
            settling_time_ideal(
                -1.0 if i == 0 else -1.0, [-0.2 * math.pi, 0.2 * math.pi][i], spec.controller.alpha[i], 0.05
            )
            <= 3.0 + 1e-9
        )
    g = _cli("generate", "--robot", str(out), "--out", str(tmp_path / "gen"))
    assert g.returncode == 0, g.stderr
    s = _cli("simulate", "--robot", str(out), "--T", "1", "--out", str(tmp_path / "s.csv"))
    assert s.returncode == 0, s.stderr


DESIGN_BAD = [
    (["--margin", "0.5"], "--margin must be >= 1, got '0.5'"),
    (["--settling", "-1"], "--settling must be a finite number > 0, got '-1'"),
    (["--uncertainty", "x=3"], "--uncertainty: unknown parameter 'x' (choose from l, m, lc, I,"),
    (["--uncertainty", "m"], "--uncertainty: expected NAME=VALUE[%], got 'm'"),
    (["--band", "0.01"], "--band / --band-pct need --settling"),
    (["--samples", "-3"], "--samples must be in 0 ... "),
    (["--settling", "3", "--band", "0.01", "--band-pct", "5"], "give --band or --band-pct, not both"),
]


@pytest.mark.parametrize("args, says", DESIGN_BAD, ids=[" ".join(a) for a, _ in DESIGN_BAD])
def test_design_cli_bad_input(tmp_path, args, says):
    """One line that names what is wrong, and no robot file written."""
    p = _cli("design", "--out", str(tmp_path / "x.toml"), *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error:"), p.stderr
    assert says in lines[0], p.stderr
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())
