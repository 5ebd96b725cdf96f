"""The compiled generated C closed loop against the independent numpy reference.

Both integrate the same closed loop (nominal controller, actual plant, disturbance) with the
same fixed-step RK4 and re-evaluate sgn(S) at every stage, so at equal dt they must agree to
round-off, not merely to the integration error.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO as ROOT
from derive import PlanarChain
from derive.model.spec import SWITCHING_READINGS
from derive.sim.csim import CEngineError, build_sim_program, read_rows, sim_command, simulate_c
from derive.sim.reference import Case, SimResult, simulate

TOL_Q, TOL_QD, TOL_TAU = 1e-9, 1e-8, 1e-7


def _max_diffs(a: SimResult, b: SimResult) -> tuple[float, float, float]:
    assert a.t.shape == b.t.shape
    assert np.array_equal(a.t, b.t)
    return (float(np.abs(a.q - b.q).max()), float(np.abs(a.qd - b.qd).max()), float(np.abs(a.tau - b.tau).max()))


@pytest.mark.slow
@pytest.mark.parametrize("switching", SWITCHING_READINGS)
def test_paper_case_c_matches_reference(switching):
    """Table A, alpha = 2, W = [1, 3], dt = 1e-3, 10 s: max |dq|, |dqd|, |dtau| within bounds."""
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    c = simulate_c(nom, act, [2.0, 2.0], [1.0, 3.0], switching, dt=1e-3, T=10.0)
    py = simulate(nom, act, [2.0, 2.0], [1.0, 3.0], switching, dt=1e-3, T=10.0)
    dq, dqd, dtau = _max_diffs(c, py)
    print(f"{switching}: max|dq| = {dq:.3g}, max|dqd| = {dqd:.3g}, max|dtau| = {dtau:.3g}")
    assert dq <= TOL_Q and dqd <= TOL_QD and dtau <= TOL_TAU
    assert np.abs(c.tausw - py.tausw).max() <= TOL_TAU
    # the switching term is really active (not a computed-torque run in disguise)
    assert np.abs(py.tausw).max() > 0.1


def _random_chain(rng, n, g=9.81):
    return PlanarChain(
        l=rng.uniform(0.3, 1.2, n),
        m=rng.uniform(0.5, 2.0, n),
        lc=rng.uniform(0.1, 0.3, n),
        I=rng.uniform(0.01, 0.1, n),
        g=g,
    )


@pytest.mark.slow
@pytest.mark.parametrize("n,seed", [(3, 0), (3, 1), (5, 2)])
def test_random_chain_c_matches_reference(n, seed):
    """Random nominal and actual chains with gravity, each reading in turn, 10 s."""
    rng = np.random.default_rng(seed)
    nom, act = _random_chain(rng, n), _random_chain(rng, n)
    alpha = rng.uniform(1.5, 3.0, n)
    W = rng.uniform(0.5, 3.0, n)
    switching = SWITCHING_READINGS[seed % 3]
    case = Case(
        c=rng.uniform(0.5, 1.5, n),
        a=rng.uniform(-0.3, 0.3, n),
        D=rng.uniform(0, 0.5, n),
        omega=float(rng.uniform(1, 4)),
        omega_d=float(rng.uniform(1, 4)),
    )
    q0 = rng.uniform(-0.2, 0.2, n)
    c = simulate_c(nom, act, alpha, W, switching, dt=1e-3, T=10.0, case=case, q0=q0)
    py = simulate(nom, act, alpha, W, switching, dt=1e-3, T=10.0, case=case, q0=q0)
    dq, dqd, dtau = _max_diffs(c, py)
    print(f"n={n} {switching}: max|dq| = {dq:.3g}, max|dqd| = {dqd:.3g}, max|dtau| = {dtau:.3g}")
    assert dq <= TOL_Q and dqd <= TOL_QD and dtau <= TOL_TAU


def test_t0_option_matches_reference():
    """Starting at the paper's first sample t0 = 0.01 s shifts both engines alike."""
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    c = simulate_c(nom, act, [2, 2], [1, 3], dt=1e-3, T=2.0, t0=0.01)
    py = simulate(nom, act, [2, 2], [1, 3], dt=1e-3, T=2.0, t0=0.01)
    assert c.t[0] == 0.01
    dq, dqd, dtau = _max_diffs(c, py)
    assert dq <= TOL_Q and dqd <= TOL_QD and dtau <= TOL_TAU


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "derive.cli", *args], capture_output=True, text=True, cwd=ROOT)


@pytest.mark.parametrize("engine", ["c", "python"])
def test_simulate_cli_writes_documented_csv(tmp_path, engine):
    out = tmp_path / "run.csv"
    p = _cli(
        "simulate",
        "--engine",
        engine,
        "--robot",
        "robots/paper_2link.toml",
        "--switching",
        "step3",
        "--W",
        "1,3",
        "--alpha",
        "2,2",
        "--dt",
        "0.002",
        "--T",
        "1",
        "--out",
        str(out),
    )
    assert p.returncode == 0, p.stderr
    assert str(out) in p.stdout
    header = out.read_text().splitlines()[0]
    assert header == "t,q1,q2,dq1,dq2,tau1,tau2,tausw1,tausw2,s1,s2,q_d1,q_d2,dq_d1,dq_d2"  # + the reference
    res = SimResult.from_csv(out)
    assert len(res.t) == 501 and res.t[0] == 0.0 and abs(res.t[-1] - 1.0) < 1e-12
    ref = simulate(PlanarChain.paper_nominal(), PlanarChain.paper_actual(), [2, 2], [1, 3], "step3", dt=0.002, T=1.0)
    assert np.abs(res.q - ref.q).max() <= TOL_Q
    assert np.abs(res.tau - ref.tau).max() <= TOL_TAU


SIMULATE_BAD = [
    (["--W", "1,2,3"], "--W needs 2 values (one per joint), got 3"),
    (["--W", "a,b"], "--W must be comma-separated numbers, got 'a,b'"),
    (["--dt", "0"], "--dt must be a finite number > 0, got '0'"),
    (["--dt", "nan"], "--dt must be a finite number > 0, got 'nan'"),
    (["--T", "-1"], "--T must be a finite number >= 0, got '-1'"),
    (["--alpha", "0,1"], "'alpha' entries must be > 0"),
    (["--W", "-1,1"], "'W' entries must be >= 0"),
    (["--switching", "nope"], "--switching: invalid choice: 'nope'"),
    (["--robot", "does/not/exist.toml"], "does/not/exist.toml: no such robot file"),
    (["--n", "0"], "n must be in 1 ... "),
    (["--engine", "fortran"], "--engine: invalid choice: 'fortran'"),
]


@pytest.mark.parametrize("args, says", SIMULATE_BAD, ids=[" ".join(a) for a, _ in SIMULATE_BAD])
def test_simulate_cli_bad_input(tmp_path, args, says):
    """One line that names what is wrong with the input, and the previous output untouched."""
    out = tmp_path / "keep.csv"
    out.write_text("previous\n")
    p = _cli("simulate", *args, "--out", str(out))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error:"), p.stderr
    assert says in lines[0], p.stderr
    assert out.read_text() == "previous\n" and [q.name for q in tmp_path.iterdir()] == ["keep.csv"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "kw",
    [
        dict(law="smc-sgn", W=[5.0, 5.0]),
        dict(law="smc-sat", W=[5.0, 5.0], phi=[0.1, 0.2]),
        dict(law="smc-tanh", W=[5.0, 5.0], c=[3.0, 1.5]),
        dict(law="ct"),
        dict(law="dsmc", switching="step3", tau_max=[8.0, 3.0], z_max=[0.5, 0.5], freeze=True),
        dict(law="dsmc", switching="paper-literal", W=[3.0, 8.0], tau_max=[10.0, 4.0], freeze=True),
        dict(law="dsmc", switching="lyapunov", W=[3.0, 8.0], z_max=[0.3, 0.3]),
        dict(law="smc-sat", W=[5.0, 5.0], tau_max=[6.0, 2.0]),
    ],
    ids=lambda kw: "-".join(f"{k}" for k in kw),
)
def test_law_family_and_protections_c_matches_reference(kw):
    """Every law of the family, saturation and anti-windup: C and reference agree, and the
    protections really act (the torque limit is reached, |z| stays within z_max).  Four seconds:
    the protections act in the transient, and 4,000 steps of agreement hold the two engines to
    the same arithmetic as ten (the paper-case tests run the whole 10 s)."""
    kw = dict(kw)
    W = kw.pop("W", [1.0, 3.0])
    switching = kw.pop("switching", "lyapunov")
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    c = simulate_c(nom, act, [2.0, 2.0], W, switching, T=4.0, **kw)
    py = simulate(nom, act, [2.0, 2.0], W, switching, T=4.0, **kw)
    dq, dqd, dtau = _max_diffs(c, py)
    assert dq <= TOL_Q and dqd <= TOL_QD and dtau <= TOL_TAU
    if "tau_max" in kw:
        assert np.allclose(np.abs(py.tau).max(axis=0), kw["tau_max"])
    if "z_max" in kw:
        assert np.all(np.abs(py.z) <= np.asarray(kw["z_max"]) + 1e-15)
        assert np.abs(py.z).max() >= 0.99 * min(kw["z_max"])
    if kw.get("law") == "ct":
        assert np.all(py.tausw == 0)


@pytest.mark.parametrize("sampled", [False, True], ids=["rk4", "sampled"])
def test_binary_rows_are_the_csv_rows_bit_for_bit(tmp_path, sampled):
    """The simulation program's --format f64 (what smcgen reads back) holds the numbers of its
    CSV exactly, in the closed loop and in sampled mode (noisy, quantised encoder)."""
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    exe = build_sim_program(2)
    outs = {fmt: tmp_path / f"run.{fmt}" for fmt in ("csv", "f64")}
    for fmt, out in outs.items():
        cmd = sim_command(
            exe,
            nom,
            act,
            [2.0, 2.0],
            [1.0, 3.0],
            "lyapunov",
            1e-3,
            0.3,
            0.0,
            Case.paper(2),
            [0.1, 0.0],
            [0.0, 0.0],
            out,
            tau_max=[3.0, 3.0],
        )
        if sampled:
            cmd += ["--sample-period", "0.002", "--quant-q", "1e-4", "--noise-qd", "0.01", "--substeps", "2"]
        subprocess.run([*cmd, "--format", fmt], check=True, capture_output=True)
    text, rows = SimResult.from_csv(outs["csv"]), read_rows(outs["f64"], 2)
    assert text.t.shape == ((151,) if sampled else (301,))
    for name in ("t", "q", "qd", "tau", "tausw", "s"):
        a, b = getattr(text, name), getattr(rows, name)
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64)), name
    outs["f64"].write_bytes(outs["f64"].read_bytes()[:-8])
    with pytest.raises(CEngineError, match="not rows of 11"):
        read_rows(outs["f64"], 2)
    bad = subprocess.run([*cmd, "--format", "xml"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--format takes csv or f64" in bad.stderr
    i = cmd.index("--out")  # binary rows only into a file (not a terminal, not a batch's lines)
    bad = subprocess.run([*cmd[:i], *cmd[i + 2 :], "--format", "f64"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--format f64 needs --out FILE" in bad.stderr and bad.stdout == ""
