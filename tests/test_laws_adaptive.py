"""The adaptive sliding mode on the regressor (Slotine-Li): the generated two-velocity regressor
and adaptive step against the numpy reference (derive.sim.adaptive), the setup's refusals,
and (slow) the closed-loop targets of the law on the paper's arm."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive import PlanarChain
from derive.model.dynamics import derive_dynamics
from derive.sim.adaptive import (
    default_bounds,
    regressor2,
    rigid_base,
    rigid_base_names,
    simulate_adaptive,
)
from derive.sim.reference import Case

E_PARAM, E_STATE = 4, 7


def _chain(n):
    return PlanarChain.paper_nominal() if n == 2 else PlanarChain.uniform(n)


def _vec(t, x):
    return (t.real * len(x))(*[float(v) for v in x])


@pytest.mark.parametrize("n,seed", [(2, 0), (2, 1), (3, 2), (3, 3)])
def test_regressor2_c_matches_numpy(smc, n, seed):
    """smcN_regressor2 = the numpy polarised regressor (1e-12), and with qdr = qd its torque is
    the rigid inverse dynamics of smcN_inverse_dynamics."""
    L = smc.lib(n).lib
    t = L.types
    rng = np.random.default_rng(seed)
    chain = _chain(n)
    names = rigid_base_names(chain)
    nb = len(names)
    for _ in range(3):
        q, qd, qdr, qddr = (rng.uniform(-2, 2, n) for _ in range(4))
        out = (t.real * (n * nb))()
        assert L.fn("regressor2")(t.make_chain(chain), t.vec(q), t.vec(qd), t.vec(qdr), t.vec(qddr), out) == 0
        Y = np.frombuffer(out, float).reshape(n, nb)
        Yn = regressor2(chain, q, qd, qdr, qddr)
        assert np.abs(Y - Yn).max() <= 1e-12 * max(1.0, np.abs(Yn).max())
        tau_c = L.inverse_dynamics(chain, q, qd, qddr)
        Y1 = (t.real * (n * nb))()
        L.fn("regressor2")(t.make_chain(chain), t.vec(q), t.vec(qd), t.vec(qd), t.vec(qddr), Y1)
        tau_y = np.frombuffer(Y1, float).reshape(n, nb) @ rigid_base(chain)
        assert np.abs(tau_y - tau_c).max() <= 1e-12 * max(1.0, np.abs(tau_c).max())


def _ap(t, n, nb, rng, theta0):
    ap = t.adaptive_params()
    lo, hi = default_bounds(theta0)
    for name, v in (
        ("c", rng.uniform(1, 5, n)),
        ("k", rng.uniform(1, 20, n)),
        ("ks", rng.uniform(0, 1, n)),
        ("phi", rng.uniform(0.01, 0.1, n)),
        ("tau_max", np.zeros(n)),
        ("gamma", rng.uniform(1, 20, nb)),
        ("lo", lo),
        ("hi", hi),
        ("theta0", theta0),
    ):
        getattr(ap, name)[:] = [float(x) for x in v]
    return ap


@pytest.mark.parametrize("n,seed", [(2, 0), (2, 1), (3, 2)])
def test_adaptive_step_c_matches_numpy(smc, n, seed):
    """smcN_adaptive_step: tau, s and the projected theta[k+1] against the numpy formula over a
    few random samples; reset returns theta to theta0; set_theta refuses an estimate outside the
    box; setup refuses bad gamma, bounds and theta0 with the object unchanged."""
    L = smc.lib(n).lib
    t = L.types
    rng = np.random.default_rng(seed)
    chain = _chain(n)
    num = derive_dynamics(n).numeric(chain)
    th0 = rigid_base(chain)
    nb = th0.size
    ap = _ap(t, n, nb, rng, th0)
    a = t.adaptive()
    assert L.fn("adaptive_setup")(a, t.make_chain(chain), ap) == 0
    P = {k: np.array(getattr(ap, k)[:]) for k in ("c", "k", "ks", "phi", "gamma", "lo", "hi")}
    th = th0.copy()
    dt = 1e-3
    for _ in range(5):
        inp = t.input()
        vals = [rng.uniform(-1, 1, n) for _ in range(6)]
        for name, v in zip(("q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref"), vals):
            getattr(inp, name)[:] = v.tolist()
        tau = t.array()
        assert L.fn("adaptive_step")(a, inp, dt, tau) == 0
        q, qd, _, qr, qrd, qrdd = vals
        e, ed = q - qr, qd - qrd
        s = ed + P["c"] * e
        Y = regressor2(chain, q, qd, qrd - P["c"] * e, qrdd - P["c"] * ed)
        tau_n = Y @ th - P["k"] * s - P["ks"] * np.clip(s / P["phi"], -1, 1)
        th = np.clip(th - dt * P["gamma"] * (Y.T @ s), P["lo"], P["hi"])
        assert np.abs(np.array(tau[:]) - tau_n).max() <= 1e-12 * max(1.0, np.abs(tau_n).max())
        assert np.abs(np.array(a.theta[:]) - th).max() <= 1e-13 and np.abs(np.array(a.s[:]) - s).max() <= 1e-14
    assert not np.array_equal(th, th0)
    # the rigid model of the regressor is the numeric one's (an independent derivation)
    q = rng.uniform(-1, 1, n)
    assert np.abs(regressor2(chain, q, 0 * q, 0 * q, q) @ th0 - num.H(q) @ q - num.G(q)).max() <= 1e-12
    before = bytes(a)
    bad_th = np.array(a.ap.hi[:]) * 2.0
    assert L.fn("adaptive_set_theta")(a, _vec(t, bad_th)) == E_PARAM
    a.status = 0
    assert bytes(a) == before
    for field, value in (("gamma", -1.0), ("lo", 0.0), ("hi", -1e9), ("theta0", 1e9), ("k", 0.0)):
        bad = t.adaptive_params.from_buffer_copy(ap)
        getattr(bad, field)[0] = value
        assert L.fn("adaptive_setup")(a, t.make_chain(chain), bad) == E_PARAM, field
        a.status = 0
        assert bytes(a) == before, field
    assert L.fn("adaptive_reset")(a) == 0 and np.array_equal(np.array(a.theta[:]), th0)
    fresh = t.adaptive()
    assert L.fn("adaptive_reset")(fresh) == E_STATE


class _MultiSine:
    """q_d = c0 + sum_k A_k sin(w_k t) per joint, no disturbance: a persistently exciting reference."""

    def __init__(self, amps, freqs, c0):
        self.A, self.w, self.c0 = (np.asarray(x, float) for x in (amps, freqs, c0))
        self.n = self.c0.size

    def reference(self, t):
        ph = self.w[None] * np.asarray(t, float).reshape(-1, 1, 1)
        return (
            self.c0 + (self.A * np.sin(ph)).sum(-1),
            (self.A * self.w * np.cos(ph)).sum(-1),
            -(self.A * self.w**2 * np.sin(ph)).sum(-1),
        )

    def disturbance(self, t):
        return np.zeros((np.size(t), self.n))


def _payload_plant():
    nom = PlanarChain.paper_nominal()
    m = list(nom.m)
    m[-1] *= 1.5
    return nom, dataclasses.replace(nom, m=tuple(m))


@pytest.mark.slow
def test_adaptive_payload_steady_error_within_1p5_of_true_parameters():
    """Last link's mass 1.5x the nominal (the paper case's reference and disturbance): steady max|e|
    starting from the nominal estimate is within 1.5x of the same law started at the truth."""
    nom, act = _payload_plant()
    case = Case.paper(2)
    kw = dict(c=[5, 5], K=[10, 10], Gamma=[5, 5, 5], T=8.0, dt=2e-3, case=case)

    def ss(r):
        return np.abs(r.q - case.reference(r.t)[0])[r.t >= 5].max()

    wrong = ss(simulate_adaptive(nom, act, **kw))
    true = ss(simulate_adaptive(nom, act, theta0=rigid_base(act), **kw))
    print(f"steady max|e|: nominal start {wrong:.4g}, true start {true:.4g}, ratio {wrong / true:.3f}")
    assert wrong <= 1.5 * true


@pytest.mark.slow
def test_adaptive_estimate_converges_on_exciting_reference():
    """Multi-sine reference, no disturbance: theta_hat within 10 % of the true base parameters."""
    nom, act = _payload_plant()
    case = _MultiSine([[0.5, 0.3, 0.2], [0.4, 0.3, 0.3]], [[1.0, 2.3, 3.7], [1.4, 2.9, 4.3]], [1.0, -0.5])
    r = simulate_adaptive(nom, act, c=[5, 5], K=[10, 10], Gamma=[20, 20, 20], T=10.0, dt=5e-3, case=case)
    rel = np.abs(r.theta[-1] - rigid_base(act)) / np.abs(rigid_base(act))
    print("relative error of theta_hat:", rel)
    assert np.all(rel < 0.1)
    assert np.abs(r.theta[0] - rigid_base(act)).max() / np.abs(rigid_base(act)).max() > 0.2  # it had to move


@pytest.mark.slow
def test_design_adaptive_writes_gains_that_generate_takes(tmp_path):
    """``design --law adaptive`` writes K, Gamma and a box around the plants' base parameters;
    ``generate`` from that file puts them into smcN_adaptive_params_default, which sets up."""
    import subprocess
    import sys

    from conftest import REPO
    from derive.codegen.clib import load_library
    from derive.codegen.config import GenerateConfig
    from derive.codegen.render import generate
    from derive.model.robotfile import load_robot

    out = tmp_path / "ad.toml"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "derive.cli",
            "design",
            "--law",
            "adaptive",
            "--uncertainty",
            "m=50%",
            "--samples",
            "10",
            "--gamma",
            "7",
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    robot = load_robot(out)
    ctl = robot.controller
    th0 = rigid_base(robot.nominal)
    assert np.all(np.asarray(ctl.theta_lo) < th0) and np.all(th0 < np.asarray(ctl.theta_hi))
    assert np.all(np.asarray(ctl.theta_lo)[:2] > 0) and ctl.adaptive_gamma == (7.0, 7.0, 7.0)
    # the heaviest plant of the box (m = 1.5 x) lies inside it
    heavy = dataclasses.replace(robot.nominal, m=tuple(1.5 * m for m in robot.nominal.m))
    assert np.all(np.asarray(ctl.theta_lo) <= rigid_base(heavy)) and np.all(rigid_base(heavy) <= ctl.theta_hi)
    folder = generate(GenerateConfig(2, robot), tmp_path / "gen")
    L = load_library(folder)
    t = L.types
    ap = t.adaptive_params()
    assert L.fn("adaptive_params_default")(ap) == 0
    assert np.array_equal(np.array(ap.lo[:]), ctl.theta_lo) and np.array_equal(np.array(ap.gamma[:]), [7.0] * 3)
    assert np.allclose(np.array(ap.theta0[:]), th0, rtol=0, atol=1e-15)
    a = t.adaptive()
    assert L.fn("adaptive_setup")(a, t.make_chain(robot.nominal), ap) == 0
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "derive.cli",
            "design",
            "--law",
            "adaptive",
            "--gamma",
            "0",
            "--out",
            str(tmp_path / "no.toml"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "no.toml").exists()


@pytest.mark.slow
def test_simulate_cli_adaptive_is_the_reference(tmp_path):
    """``simulate --law adaptive`` on both engines writes the reference's run with the robot's
    adaptive defaults; the MuJoCo engine refuses it with one line and writes nothing."""
    import subprocess
    import sys

    from conftest import REPO
    from derive.sim.reference import SimResult

    def cli(engine, out):
        return subprocess.run(
            [sys.executable, "-m", "derive.cli", "simulate", "--law", "adaptive", "--engine", engine]
            + ["--T", "0.2", "--dt", "0.002", "--out", str(out)],
            cwd=REPO,
            capture_output=True,
            text=True,
        )

    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    th0 = rigid_base(nom)
    lo, hi = [0.1 * t for t in th0], [4.6 * t for t in th0]
    ref = simulate_adaptive(
        nom, act, [2.0, 2.0], [10.0, 10.0], [5.0] * 3, lo, hi, th0, dt=0.002, T=0.2, case=Case.paper(2)
    )
    for engine, tol in (("python", 1e-15), ("c", 1e-12)):
        out = tmp_path / f"ad_{engine}.csv"
        p = cli(engine, out)
        assert p.returncode in (0, 2) and "law adaptive" in p.stdout, p.stderr
        res = SimResult.from_csv(out)
        assert np.abs(res.q - ref.q).max() <= tol and np.abs(res.tau - ref.tau).max() <= 1e-11, engine
    bad = tmp_path / "no.csv"
    q = cli("mujoco", bad)
    assert q.returncode == 2 and len(q.stderr.strip().splitlines()) == 1 and not bad.exists()


def _engine_case(n):
    """(nominal, actual with the last link 1.5x heavier, robot) of the engine tests: n = 2 the
    paper's arm (no gravity: the engines' beta_1 is padded in), n = 3 rods with gravity."""
    from derive.model.spec import ControllerSpec, RobotSpec

    if n == 2:
        nom = PlanarChain.paper_nominal()
    else:
        nom = dataclasses.replace(PlanarChain.uniform(n), g=9.81)
    act = dataclasses.replace(nom, m=tuple(nom.m[:-1]) + (1.5 * nom.m[-1],))
    robot = RobotSpec("t", nom, act, ControllerSpec(alpha=(3.0,) * n, W=(0.0,) * n, law="adaptive"))
    return nom, act, robot


@pytest.mark.parametrize("n", [2, 3])
def test_c_engine_adaptive_is_the_reference(n):
    """The built-in C engine's ``--law adaptive`` (RK4 on [q, q', theta] with the generated
    smcN_adaptive_step and smcN_regressor2) against derive.sim.adaptive: q, q' to 1e-12 and tau to
    1e-11 of its scale over 0.25 s with a 1.5x payload, theta moving (and n = 2 reaching a bound)."""
    from derive.codegen.laws_adaptive import adaptive_defaults
    from derive.sim.csim import simulate_c

    nom, act, robot = _engine_case(n)
    d = adaptive_defaults(robot)
    d["gamma"] = [50.0] * len(d["gamma"])
    case = Case.paper(n)
    T, dt = 0.25, 1e-3
    ref = simulate_adaptive(nom, act, d["c"], d["k"], d["gamma"], d["lo"], d["hi"], d["theta0"], dt=dt, T=T, case=case)
    res = simulate_c(nom, act, d["c"], None, dt=dt, T=T, case=case, law="adaptive", adaptive=d)
    assert np.abs(ref.theta[-1] - ref.theta[0]).max() > 1e-3  # the estimate moves
    assert np.abs(res.q - ref.q).max() <= 1e-12 and np.abs(res.qd - ref.qd).max() <= 1e-12
    assert np.abs(res.tau - ref.tau).max() <= 1e-11 * np.abs(ref.tau).max()
    assert np.abs(res.s - ref.s).max() <= 1e-12
    assert np.abs(res.tausw + np.asarray(d["k"]) * ref.s).max() <= 1e-11 * np.abs(ref.tau).max()


def test_c_engine_sampled_adaptive_is_numpy():
    """The simulation program's sampled mode with ``--law adaptive`` (smcN_adaptive_step each
    sample, torque held, plant RK4 sub-steps) against the same loop in numpy (the projected
    forward-Euler theta update of docs/laws.md, numpy's regressor2 and dynamics)."""
    import subprocess
    import tempfile
    from pathlib import Path

    from derive.codegen.laws_adaptive import adaptive_defaults
    from derive.sim.csim import build_sim_program, engine_adaptive, sim_command
    from derive.sim.reference import SimResult

    n, Ts, sub, T = 2, 2e-3, 2, 0.2
    nom, act, robot = _engine_case(n)
    d = adaptive_defaults(robot)
    d["gamma"], d["ks"], d["tau_max"] = [30.0] * len(d["gamma"]), [0.5] * n, [25.0] * n
    case = Case.paper(n)
    exe = build_sim_program(n)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s.csv"
        cmd = sim_command(
            exe,
            nom,
            act,
            d["c"],
            None,
            "lyapunov",
            Ts,
            T,
            0.0,
            case,
            np.zeros(n),
            np.zeros(n),
            out,
            law="adaptive",
            adaptive=d,
        )
        cmd += ["--sample-period", repr(Ts), "--substeps", str(sub)]
        subprocess.run(cmd, check=True, capture_output=True)
        res = SimResult.from_csv(out)
    e = engine_adaptive(nom, d)  # the numpy loop in the nominal's own set (beta_1 stays 0 anyway)
    assert len(e["theta0"]) == len(d["theta0"]) + 1
    model = derive_dynamics(n)
    A = model.numeric(act)
    c, K, ks, phi, G = (np.asarray(d[k], float) for k in ("c", "k", "ks", "phi", "gamma"))
    lo, hi, th = np.asarray(d["lo"]), np.asarray(d["hi"]), np.asarray(d["theta0"], float)
    q, qd = np.zeros(n), np.zeros(n)
    h = Ts / sub
    for k in range(int(round(T / Ts)) + 1):
        t = k * Ts
        qr, qrd, qrdd = (x[0] for x in case.reference(np.array([t])))
        err, ed = q - qr, qd - qrd
        s = ed + c * err
        Y = regressor2(nom, q, qd, qrd - c * err, qrdd - c * ed)
        tau = np.clip(Y @ th - K * s - ks * np.clip(s / phi, -1, 1), -25.0, 25.0)
        assert np.abs(res.q[k] - q).max() <= 1e-12 and np.abs(res.tau[k] - tau).max() <= 1e-10, k
        th = np.clip(th - Ts * G * (Y.T @ s), lo, hi)

        def f(tt, x, tau=tau):
            dist = case.disturbance(np.array([tt]))[0]
            qq, vv = x[:n], x[n:]
            return np.concatenate([vv, np.linalg.solve(A.H(qq), tau + dist - A.M(qq, vv) @ vv - A.G(qq))])

        x = np.concatenate([q, qd])
        for j in range(sub):
            tt = t + j * h
            k1 = f(tt, x)
            k2 = f(tt + h / 2, x + h / 2 * k1)
            k3 = f(tt + h / 2, x + h / 2 * k2)
            k4 = f(tt + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q, qd = x[:n], x[n:]
    assert np.abs(th - np.asarray(d["theta0"])).max() > 1e-3


def test_c_engine_adaptive_refusals(tmp_path):
    """A nominal chain with lateral offsets (the engines' set has no gamma) is refused in one
    ValueError; the MuJoCo engine refuses the adaptive law in montecarlo and sampled."""
    from derive.codegen.laws_adaptive import adaptive_defaults
    from derive.sim.csim import simulate_c
    from derive.studies.montecarlo import montecarlo
    from derive.studies.sampled import simulate_sampled

    nom, act, robot = _engine_case(2)
    lat = dataclasses.replace(nom, lcy=(0.0, 0.05))
    with pytest.raises(ValueError, match="lcy"):
        simulate_c(
            lat,
            lat,
            [2.0, 2.0],
            None,
            law="adaptive",
            adaptive=adaptive_defaults(dataclasses.replace(robot, nominal=lat)),
        )
    with pytest.raises(ValueError, match="needs its gains"):
        simulate_c(nom, act, [2.0, 2.0], None, law="adaptive")
    with pytest.raises(ValueError, match="C engine"):
        montecarlo(robot, None, None, 1, 0, engine="mujoco")
    with pytest.raises(ValueError, match="C engine"):
        simulate_sampled(robot, None, 1000.0, 0.0, None, engine="mujoco")
