"""Identification from simulated logs (derive.studies.identify, smcgen excite/identify/predict).

The logs come from a plant the identification does not see: the true chain has other masses and
centres of mass than the robot file's prior, viscous and Coulomb friction and armature; the plant
is integrated by RK4 under a PD + feed-forward tracking controller with the torque held over each
step; the logged angles carry Gaussian noise and encoder quantisation; no rates or accelerations
are logged.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from derive import PlanarChain, derive_dynamics, load_robot
from derive.cli import main
from derive.model import regressor as rg
from derive.model.robotfile import dump_robot
from derive.model.spec import ControllerSpec, RobotSpec
from derive.sim import metrics
from derive.sim.reference import Case, simulate
from derive.studies import identify as idf

pytestmark = pytest.mark.slow

DT = 2e-3
NOISE = 5e-5
QUANT = 2 * np.pi / 2**16


def _true(g):
    return PlanarChain(
        l=[1.0, 1.0],
        m=[1.0, 1.5],
        lc=[0.7, 0.7],
        I=[0.0833, 0.1513],
        g=g,
        fv=[0.3, 0.2],
        fc=[0.5, 0.4],
        armature=[0.05, 0.02],
    )


def _prior(g):
    return PlanarChain(l=[1.0, 1.0], m=[1.0, 1.0], lc=[0.5, 0.5], I=[0.0833, 0.0833], g=g)


def _general(g, gx):
    """A general-link arm (centres of mass off the joint lines, offsets, a negative sense) and its prior."""
    geom = dict(l=[1.0, 0.8], g=g, gx=gx, offset=[0.2, 0.3], sense=[1.0, -1.0])
    true = PlanarChain(
        m=[1.2, 1.4],
        lc=[0.6, 0.35],
        lcy=[0.08, -0.12],
        I=[0.09, 0.07],
        fv=[0.3, 0.2],
        fc=[0.5, 0.3],
        armature=[0.05, 0.02],
        **geom,
    )
    prior = PlanarChain(m=[1.0, 1.0], lc=[0.5, 0.4], lcy=[0.05, 0.05], I=[0.08, 0.05], **geom)
    return true, prior


def _three(g):
    """n = 3 with a light last link, and its prior."""
    true = PlanarChain(
        l=[1.0, 0.8, 0.5],
        m=[1.2, 1.0, 0.6],
        lc=[0.6, 0.45, 0.3],
        I=[0.1, 0.06, 0.02],
        g=g,
        fv=[0.3, 0.2, 0.1],
        fc=[0.5, 0.3, 0.2],
        armature=[0.05, 0.03, 0.01],
    )
    prior = PlanarChain(l=true.l, m=[1.0, 1.0, 1.0], lc=[0.5, 0.4, 0.25], I=[0.08, 0.05, 0.02], g=g)
    return true, prior


def simulate_log(true, prior, exc, seed, noise=True):
    """q (noisy, quantised; exact with ``noise=False``) and tau (held over each step) of ``true``
    tracking ``exc``."""
    n = true.n
    dm = derive_dynamics(n)
    pl, pr = dm.numeric(true), dm.numeric(prior)
    rng = np.random.default_rng(seed)
    x = np.concatenate([exc.q[0], exc.qd[0]])
    qs, taus = np.empty_like(exc.q), np.empty_like(exc.q)
    for k in range(exc.t.size):
        q, qd = x[:n], x[n:]
        qs[k] = q
        tau = pr.inverse_dynamics(exc.q[k], exc.qd[k], exc.qdd[k]) + pr.H(q) @ (
            400.0 * (exc.q[k] - q) + 40.0 * (exc.qd[k] - qd)
        )
        taus[k] = tau

        def f(x, tau=tau):
            return np.concatenate([x[n:], pl.forward_dynamics(x[:n], x[n:], tau)])

        k1 = f(x)
        k2 = f(x + DT / 2 * k1)
        k3 = f(x + DT / 2 * k2)
        k4 = f(x + DT * k3)
        x = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if not noise:
        return qs, taus
    qm = np.round((qs + NOISE * rng.normal(size=qs.shape)) / QUANT) * QUANT
    return qm, taus


#: The arms the sweep and the general-link / three-link tests share (key -> (true, prior)).
ARMS = {"general": _general, "three": _three}


@functools.lru_cache(maxsize=None)
def _log(arm, seed, noise=True):
    """(true, prior, exc, q, tau): the 8 s, 500 Hz identification log of ``arm = (name, *gravity)``
    on excitation seed ``seed`` with noise seed ``seed + 100`` (one simulation per process)."""
    true, prior = ARMS[arm[0]](*arm[1:])
    lim = ([1.5] * 2, [2.0] * 2) if true.n == 2 else ([1.2] * 3, [1.5] * 3)
    exc = idf.design_excitation(prior, *lim, T=8.0, dt=DT, seed=seed)
    q, tau = simulate_log(true, prior, exc, seed + 100, noise=noise)
    return true, prior, exc, q, tau


def write_log(path, t, q, tau):
    n = q.shape[1]
    head = ["t"] + [f"q{i}" for i in range(1, n + 1)] + [f"tau{i}" for i in range(1, n + 1)]
    rows = [",".join(head)] + [",".join(repr(float(v)) for v in (t[k], *q[k], *tau[k])) for k in range(t.size)]
    path.write_text("\n".join(rows) + "\n")


@pytest.fixture(scope="module", params=(0.0, 9.81), ids=("g0", "g9.81"))
def setup(request, tmp_path_factory):
    """Robot file (prior), an identification log and a held-out log from another excitation."""
    g = request.param
    d = tmp_path_factory.mktemp(f"id{g}")
    true, prior = _true(g), _prior(g)
    robot = d / "prior.toml"
    robot.write_text(dump_robot(RobotSpec("arm", prior, true, ControllerSpec.paper())))
    out = {}
    for name, seed, T in (("fit", 0, 8.0), ("held", 5, 6.0)):
        exc = idf.design_excitation(prior, [1.5, 1.5], [2.0, 2.0], T=T, dt=DT, seed=seed)
        q, tau = simulate_log(true, prior, exc, seed + 100)
        write_log(d / f"{name}.csv", exc.t, q, tau)
        out[name] = (exc, q, tau)
    return g, d, true, prior, robot, out


def test_identify_recovers_base_parameters(setup, capsys):
    """smcgen identify: the base parameters come back within 3 standard errors (Newey-West); the
    written robot file is physically consistent, loads, and has those base parameters."""
    g, d, true, prior, robot, _ = setup
    rc = main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(d / "id.toml")])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "condition number" in text and (d / "id.png").stat().st_size > 1000
    spec = load_robot(d / "id.toml")
    log = idf.read_log(d / "fit.csv", 2)
    res = idf.identify(prior, log, 101)  # the CLI default 0.2 s at 500 Hz
    K = rg.base_map(true.l, g != 0.0)
    th_true = K @ rg.phys_vector(true)
    z = (res.theta - th_true) / res.se
    assert np.all(np.abs(z) < 3.0), dict(zip(res.names, np.round(z, 2)))
    # what the file holds reproduces the identified base parameters where they are physical
    ch = spec.nominal
    assert all(m > 0 for m in ch.m) and all(i >= 0 for i in ch.I)
    th_file = K @ rg.phys_vector(ch)
    ok = [k for k, nm in enumerate(res.names) if res.theta[k] >= 0 or not nm.startswith(("fv", "fc", "ia"))]
    np.testing.assert_allclose(th_file[ok], res.theta[ok], rtol=1e-9, atol=1e-12)
    assert spec.actual == load_robot(robot).actual


def test_predict_held_out(setup, capsys):
    """smcgen predict: the identified model predicts the held-out log's torques within 5 % RMS
    per joint, the prior does not come near."""
    g, d, true, prior, robot, out = setup
    assert main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(d / "id.toml")]) == 0
    capsys.readouterr()
    rel = {}
    for name, rf in (("id", d / "id.toml"), ("prior", robot)):
        assert main(["predict", "--robot", str(rf), "--log", str(d / "held.csv"), "--out", str(d / "p.csv")]) == 0
        msg = capsys.readouterr().out
        rows = np.loadtxt(d / "p.csv", delimiter=",", skiprows=1)
        raw = out["held"][2]
        t = out["held"][0].t
        k0 = int(np.searchsorted(t, rows[0, 0]))
        meas = raw[k0 : k0 + rows.shape[0]]
        rel[name] = np.sqrt(np.mean((rows[:, 1:] - meas) ** 2, axis=0)) / np.sqrt(np.mean(meas**2, axis=0))
        assert "RMS error" in msg
    assert np.all(rel["id"] < 0.05), rel
    assert np.all(rel["prior"] > 2 * rel["id"]), rel


@pytest.mark.parametrize("torque", ["held", "sampled"])
def test_predict_on_the_training_log_reproduces_identify(setup, torque):
    """predict pairs torques and samples as identify does (same --torque): on the training log,
    the identified chain's prediction error is identify's residual RMS, per joint."""
    g, d, true, prior, robot, out = setup
    log = idf.read_log(d / "fit.csv", 2)
    res = idf.identify(prior, log, 101, torque_hold=torque == "held")
    ch, _ = idf.consistent_chain(prior, res.names, res.theta)
    K = rg.base_map(prior.l, g != 0.0)
    if not np.allclose(K @ rg.phys_vector(ch), res.theta, rtol=1e-9, atol=1e-12):
        pytest.fail("the consistent chain does not reproduce the identified base parameters")
    t, pred, raw = idf.predict(ch, log, 101, torque_hold=torque == "held")
    np.testing.assert_array_equal(t, res.t)
    np.testing.assert_allclose(raw, res.tau, rtol=0, atol=1e-12)
    rms = np.sqrt(np.mean((raw - pred) ** 2, axis=0))
    np.testing.assert_allclose(rms, res.rms, rtol=1e-7)


def test_identified_controller_meets_steady_state(setup, capsys):
    """Computed torque on the nominal model, plant = the true chain, the paper's reference:
    built from the identified file it meets the steady-state requirement |e| < 0.005 rad over
    [5, 10] s; built from the prior it does not."""
    g, d, true, prior, robot, _ = setup
    assert main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(d / "id.toml")]) == 0
    capsys.readouterr()
    ident = load_robot(d / "id.toml").nominal
    req = metrics.PAPER_REQUIREMENTS["steady_abs_e_rad"]
    ss = {}
    for name, nom in (("id", ident), ("prior", prior)):
        r = simulate(nom, true, [4.0, 4.0], None, law="ct", dt=2e-3, T=10.0, case=Case.paper(2, D=0.0))
        e = r.q - Case.paper(2, D=0.0).reference(r.t)[0]
        ss[name] = float(np.max(metrics.steady_state_max(r.t, e, 5.0, 10.0)))
    assert ss["id"] < req < ss["prior"], ss


def test_identify_torque_option(setup, capsys):
    """--torque sampled takes the logged torques as samples (no half-step pairing): another fit
    than --torque held, the default, on the same log; a value it does not know is one line, exit 2."""
    g, d, true, prior, robot, _ = setup
    out = {}
    for mode in ("held", "sampled"):
        f = d / f"id_{mode}.toml"
        assert (
            main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(f), "--torque", mode])
            == 0
        )
        out[mode] = load_robot(f).nominal
    assert main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(d / "id_dflt.toml")]) == 0
    capsys.readouterr()
    assert out["held"] != out["sampled"]
    assert (d / "id_dflt.toml").read_text() == (d / "id_held.toml").read_text()  # held is the default
    bad = d / "id_bad.toml"
    rc = main(["identify", "--robot", str(robot), "--log", str(d / "fit.csv"), "--out", str(bad), "--torque", "zoh"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--torque" in err, err
    assert not bad.exists()


def test_excite_cli(tmp_path, capsys):
    """smcgen excite: within the limits, rates and accelerations the derivatives of q, and a
    condition number below that of most random coefficient sets of the same limits."""
    robot = tmp_path / "r.toml"
    robot.write_text(dump_robot(RobotSpec("arm", _prior(9.81), _prior(9.81), ControllerSpec.paper())))
    out = tmp_path / "traj.csv"
    assert (
        main(
            [
                "excite",
                "--robot",
                str(robot),
                "--out",
                str(out),
                "--qlim",
                "1.2,0.8",
                "--qd-max",
                "1.5",
                "--T",
                "5",
                "--dt",
                "0.002",
            ]
        )
        == 0
    )
    msg = capsys.readouterr().out
    cond = float(msg.rsplit(":", 1)[1])
    d = np.loadtxt(out, delimiter=",", skiprows=1)
    t, q, qd, qdd = d[:, 0], d[:, 1:3], d[:, 3:5], d[:, 5:7]
    assert np.all(np.abs(q) <= np.array([1.2, 0.8]) + 1e-12) and np.all(np.abs(qd) <= 1.5 + 1e-12)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], qd[1:-1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(qd, t, axis=0)[1:-1], qdd[1:-1], atol=5e-3)
    ch = _prior(9.81)
    wf, tg = 2 * np.pi / 5.0, np.linspace(0, 5.0, 400, endpoint=False)
    rng = np.random.default_rng(123)
    conds = [
        idf._cond(
            ch,
            *idf._fit_limits(
                *rng.normal(size=(2, 2, 4)), np.zeros(2), wf, tg, np.array([1.2, 0.8]), np.array([1.5, 1.5])
            ),
            np.zeros(2),
            wf,
            tg,
        )
        for _ in range(20)
    ]
    assert cond < np.percentile(conds, 10), (cond, sorted(conds)[:3])
    out2 = tmp_path / "traj2.csv"
    assert (
        main(
            [
                "excite",
                "--robot",
                str(robot),
                "--out",
                str(out2),
                "--qlim",
                "1.2,0.8",
                "--qd-max",
                "1.5",
                "--T",
                "5",
                "--dt",
                "0.002",
            ]
        )
        == 0
    )
    assert out2.read_bytes() == out.read_bytes()  # deterministic


GOOD = "t,q1,q2,tau1,tau2\n" + "".join(f"{k * 0.001!r},{0.1 * k},{0.2 * k},1.0,2.0\n" for k in range(40))


@pytest.mark.parametrize(
    "text, msg",
    [
        (GOOD.replace("tau2", "torque2"), "missing column 'tau2'"),
        (GOOD.replace("0.1,0.2,1.0,2.0", "0.1,abc,1.0,2.0"), "is not a number"),
        (GOOD.replace("0.1,0.2,1.0,2.0", "0.1,nan,1.0,2.0"), "NaN and inf are refused"),
        ("t,q1,q2,tau1,tau2\n0,0,0,0,0\n0.01,0,0,0,0\n", "fewer than the 10 needed"),
        (GOOD.replace("\n0.005,", "\n0.001,", 1), "time does not increase"),
        (GOOD.replace("\n0.001,0.1,0.2,1.0,2.0", "\n0.001,0.1,1.0,2.0"), "fields but the header has"),
        (GOOD, "fewer than the filter window"),
        ("", "empty log"),
    ],
)
@pytest.mark.parametrize("cmd", ("identify", "predict"))
def test_bad_logs_exit_2(tmp_path, capsys, text, msg, cmd):
    robot = tmp_path / "r.toml"
    robot.write_text(dump_robot(RobotSpec.paper()))
    log = tmp_path / "log.csv"
    log.write_text(text)
    out = tmp_path / "out.x"
    if cmd == "predict" and "tau2" in msg:
        text = text.replace("torque2", "dq1")
        log.write_text(text)
        msg = "missing column 'dq2'"
    rc = main([cmd, "--robot", str(robot), "--log", str(log), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and msg in err, err
    assert not out.exists()


@pytest.mark.parametrize("cmd", ("excite", "identify", "predict"))
def test_bad_robot_file_exit_2(tmp_path, capsys, cmd):
    """A robot file with a negative mass: one line naming it, exit 2, nothing written."""
    robot = tmp_path / "r.toml"
    robot.write_text(dump_robot(RobotSpec.paper()).replace("m = [1.0, 1.0]", "m = [-1.0, 1.0]"))
    log = tmp_path / "log.csv"
    log.write_text(GOOD)
    args = [cmd, "--robot", str(robot), "--out", str(tmp_path / "o")] + ([] if cmd == "excite" else ["--log", str(log)])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(robot) in err and "'m[1]' must be > 0" in err, err
    assert not (tmp_path / "o").exists()


def test_identified_file_is_accepted(setup, capsys):
    """generate, simulate (Python reference) and design accept what identify writes; design's
    output keeps the identified joint terms."""
    g, d, *_ = setup
    idt = d / "id.toml"
    assert main(["identify", "--robot", str(d / "prior.toml"), "--log", str(d / "fit.csv"), "--out", str(idt)]) == 0
    assert main(["generate", "--n", "2", "--robot", str(idt), "--out", str(d / "gen")]) == 0
    assert (d / "gen" / "n2").is_dir()
    assert main(["simulate", "--engine", "python", "--robot", str(idt), "--T", "0.2", "--out", str(d / "s.csv")]) == 0
    assert main(["design", "--robot", str(idt), "--out", str(d / "design.toml")]) == 0
    capsys.readouterr()
    assert load_robot(d / "design.toml").nominal.fc == load_robot(idt).nominal.fc


@pytest.mark.parametrize("g", (0.0, 9.81))
def test_identify_three_links(g):
    """n = 3 (a light last link): base parameters within 3 standard errors; the consistent chain
    reproduces them; on a held-out log it predicts the torques within 5 % RMS overall and per
    joint as well as the true parameters do (the rest is the filter's noise on a small tau3)."""
    true, prior, exc, q, tau = _log(("three", g), 0)
    r = idf.identify(prior, idf.Log(exc.t, q, None, None, tau), 101)
    K = rg.base_map(true.l, g != 0.0)
    th = K @ rg.phys_vector(true)
    assert np.all(np.abs(r.theta - th) < 3.0 * r.se), dict(zip(r.names, np.round((r.theta - th) / r.se, 2)))
    ch, _ = idf.consistent_chain(prior, r.names, r.theta)
    assert all(m > 0 for m in ch.m) and all(i >= 0 for i in ch.I)
    np.testing.assert_allclose(K @ rg.phys_vector(ch), r.theta, rtol=1e-9, atol=1e-12)
    exc2 = idf.design_excitation(prior, [1.2] * 3, [1.5] * 3, T=6.0, dt=DT, seed=5)
    q2, tau2 = simulate_log(true, prior, exc2, 105)
    errs = {}
    for name, c in (("id", ch), ("true", true)):
        _, pred, raw = idf.predict(c, idf.Log(exc2.t, q2, None, None, tau2), 101)
        errs[name] = np.sqrt(np.mean((pred - raw) ** 2, axis=0))
    scale = np.sqrt(np.mean(raw**2, axis=0))
    assert np.linalg.norm(errs["id"]) < 0.05 * np.linalg.norm(scale), errs
    assert np.all(errs["id"] < 1.1 * errs["true"] + 1e-3 * scale), errs


@pytest.mark.parametrize("g,gx", [(9.81, 0.0), (0.0, 0.0), (9.81, 2.0)])
def test_identify_general_link(tmp_path, capsys, g, gx):
    """A general-link arm (centres of mass off the joint lines, an offset, a negative sense, gx)
    is identified, not refused: smcgen identify recovers the base parameters (the gamma = m lcy
    and the friction among them) within 3 standard errors, the friction torque within 10 %; the
    written robot file keeps the geometry, is
    physically consistent, has those base parameters and predicts held-out torques within 5 %
    (the prior, at least twice worse)."""
    true, prior = _general(g, gx)
    robot = tmp_path / "general.toml"
    robot.write_text(dump_robot(RobotSpec("general", prior, true, ControllerSpec(alpha=(2.0, 2.0), W=(1.0, 1.0)))))
    logs = {"fit": _log(("general", g, gx), 0)[2:]}
    exc = idf.design_excitation(prior, [1.5, 1.5], [2.0, 2.0], T=6.0, dt=DT, seed=5)
    logs["held"] = (exc, *simulate_log(true, prior, exc, 105))
    for name, (exc, q, tau) in logs.items():
        write_log(tmp_path / f"{name}.csv", exc.t, q, tau)
    out = tmp_path / "id.toml"
    assert main(["identify", "--robot", str(robot), "--log", str(tmp_path / "fit.csv"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "gamma2" in text and ("gamma1" in text) == (g != 0.0 or gx != 0.0)
    exc, q, tau = logs["fit"]
    r = idf.identify(prior, idf.Log(exc.t, q, None, None, tau), 101)
    # lateral = False (smcgen identify --lateral off) leaves the gamma out: on this plant, whose
    # centres of mass are off the joint lines, the fit is then visibly worse
    r_off = idf.identify(prior, idf.Log(exc.t, q, None, None, tau), 101, lateral=False)
    assert not any(nm.startswith("gamma") for nm in r_off.names)
    assert np.linalg.norm(r_off.rms) > 2.0 * np.linalg.norm(r.rms), (r_off.rms, r.rms)
    grav = g != 0.0 or gx != 0.0
    assert len(r.names) == 6 * 2 - (1 if grav else 3)
    K = rg.base_map(true.l, grav, lateral=True)
    th = K @ rg.phys_vector(true)
    # every base parameter, friction included, within 3 standard errors (measured worst |z| over
    # seeds 0..7 of the three gravity settings: 2.2; before the parallel filtering and the
    # reversal band the friction pair scattered to 4.6)
    z = dict(zip(r.names, np.round((r.theta - th) / r.se, 2)))
    assert np.all(np.abs(r.theta - th) < 3.0 * r.se), z
    est = dict(zip(r.names, r.theta))
    for j in range(2):

        def fr(fv, fc, j=j):
            return fv * exc.qd[:, j] + fc * np.sign(exc.qd[:, j])

        want = fr(true.fv[j], true.fc[j])
        got = fr(est[f"fv{j + 1}"], est[f"fc{j + 1}"])
        assert np.sqrt(np.mean((got - want) ** 2)) < 0.1 * np.sqrt(np.mean(want**2)), (j, z)
    ch = load_robot(out).nominal
    for k in ("l", "offset", "sense", "g", "gx"):
        assert getattr(ch, k) == getattr(prior, k), k
    assert all(m > 0 for m in ch.m) and all(i >= 0 for i in ch.I)
    np.testing.assert_allclose(K @ rg.phys_vector(ch), r.theta, rtol=1e-9, atol=1e-12)
    exc2, q2, tau2 = logs["held"]
    _, pred, raw = idf.predict(ch, idf.Log(exc2.t, q2, None, None, tau2), 101)
    err = np.sqrt(np.mean((pred - raw) ** 2))
    assert err < 0.05 * np.sqrt(np.mean(raw**2)), err
    # the prior's own prediction is visibly worse (the test can fail)
    _, pred0, _ = idf.predict(prior, idf.Log(exc2.t, q2, None, None, tau2), 101)
    assert np.sqrt(np.mean((pred0 - raw) ** 2)) > 2.0 * err


# --- every base parameter within its standard errors, over seeds -----------------------------
#: The arms of the seed sweep: the general link with both gravity components (the case whose
#: friction pair scattered most before the estimator's fix) and n = 3 without gravity.
SWEEP = {"general": ("general", 9.81, 2.0), "three": ("three", 0.0)}
#: _log() and _sweep_z() cache their simulations and fits per process: the tests of one arm
#: run on one worker (the others as a group of their own)
PROCESS_CACHE = "arm"
SEEDS = (0, 1, 2, 3)


@functools.lru_cache(maxsize=None)
def _sweep_z(arm, seed):
    """Names and z = (estimate - true) / SE of the base parameters on the log of ``seed``."""
    true, prior, exc, q, tau = _log(SWEEP[arm], seed)
    r = idf.identify(prior, idf.Log(exc.t, q, None, None, tau), 101)
    K = rg.base_map(true.l, rg.has_gravity(prior), lateral=rg.is_lateral(prior))
    return tuple(r.names), (r.theta - K @ rg.phys_vector(true)) / r.se


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("arm", sorted(SWEEP))
def test_base_parameters_within_standard_errors(arm, seed):
    """Every base parameter -- J, beta, gamma, ia *and* the friction pair fv, fc of every joint --
    within k = 3 Newey-West standard errors of the plant's, on logs from the unseen plant
    (friction, armature, noise, quantisation, no rates or accelerations logged).

    k = 3 is the usual bound for ~10 parameters over several seeds; measured worst |z| over seeds
    0..7 of seven arms (n = 2 paper and general links, n = 3, with and without gravity): 2.2 (J),
    1.9 (fc), 1.8 (fv).  The estimator before the parallel filter, the held-torque alignment and
    the reversal band reached 3.5 (general) and 3.15 (three) on these seeds, 4.6 over all."""
    names, z = _sweep_z(arm, seed)
    assert np.all(np.abs(z) < 3.0), dict(zip(names, np.round(z, 2)))


@pytest.mark.parametrize("arm", sorted(SWEEP))
def test_friction_not_biased_over_seeds(arm):
    """No parameter is off to the same side on every seed: the mean z over the four seeds of each
    base parameter is within 1.5 (3 / sqrt(4), the bound for unbiased estimates with these
    standard errors).  Measured: at most 1.1 (J2, general), the friction pair at most 0.8; the
    previous estimator had general fc1 at -2.3, three fc3 at -2.3 and three fv2, fv3 at +2.2:
    Coulomb friction read as viscous."""
    names = _sweep_z(arm, SEEDS[0])[0]
    zm = np.mean([_sweep_z(arm, s)[1] for s in SEEDS], axis=0)
    assert np.all(np.abs(zm) < 1.5), dict(zip(names, np.round(zm, 2)))


def test_exact_on_noise_free_logs():
    """On a log without noise or quantisation (the general link, both gravity components) the
    parallel-filtered fit is exact: every base parameter within 1e-4 of the plant's (measured
    6e-6; n = 2 paper link and n = 3: 5e-6, 7e-7), where the filter, the held torque or the
    Coulomb sign would otherwise leave a systematic error (the previous estimator: 1.6e-2 in fc2,
    1.1e-2 in fv2).
    Taking the held torques as samples of a continuous torque (``torque_hold=False``) moves them
    by half a step: measured 1.7e-2, at least ten times the held fit's error."""
    true, prior, exc, q, tau = _log(SWEEP["general"], 0, noise=False)
    K = rg.base_map(true.l, rg.has_gravity(prior), lateral=rg.is_lateral(prior))
    th = K @ rg.phys_vector(true)
    err = {}
    for hold in (True, False):
        r = idf.identify(prior, idf.Log(exc.t, q, None, None, tau), 101, torque_hold=hold)
        err[hold] = np.abs(r.theta - th)
    assert np.all(err[True] < 1e-4), dict(zip(r.names, err[True]))
    assert np.max(err[False]) > 10 * max(np.max(err[True]), 1e-4), (err[True], err[False])


def test_reversal_band_and_smoothing_filter():
    """The smoothing filter is the one behind the SG second derivative ([1, -2, 1] * k = d, sum 1,
    symmetric); a joint that never leaves the reversal band is refused in one line."""
    for w in (7, 21, 101):
        k = idf.smoothing_coefficients(w)
        d = idf.savgol_coefficients(w, idf.SG_DEGREE, 2, 1.0)
        np.testing.assert_allclose(np.convolve(k, [1.0, -2.0, 1.0]), d, atol=1e-12)
        assert k.size == w - 2 and abs(k.sum() - 1.0) < 1e-12 and np.allclose(k, k[::-1])
    t = np.arange(600) * DT
    q = np.stack([np.sin(2.0 * t), np.zeros_like(t)], axis=1)
    with pytest.raises(idf.LogError, match="joint 2's rate never leaves the reversal band"):
        idf.identify(_prior(0.0), idf.Log(t, q, None, None, np.ones_like(q)), 101)
