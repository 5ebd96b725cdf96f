"""Friction and armature (PlanarChain.fv, fc, armature): robot files, numeric model, reference,
and the generated C (inverse and forward dynamics, controller step, closed-loop RK4 step, the
``simulate --engine c`` program) and the design bound against the numpy reference."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, assert_rel_close, make_random_chain
from derive import PlanarChain, RobotError, derive_dynamics, load_robot
from derive.model import regressor as rg
from derive.model.joint_terms import FRICTION_MODES, FRICTION_WIDTH
from derive.model.params import PARAM_LAYOUT, param_count
from derive.model.robotfile import dump_robot
from derive.model.spec import RobotSpec
from derive.sim.csim import simulate_c
from derive.sim.reference import Case, SimResult, simulate
from derive.studies.design import condition_bound, sliding_trajectory

FILE = """name = "fr"
[nominal]
l = [1.0, 1.0]
m = [1.0, 1.0]
lc = [0.5, 0.5]
I = [0.0833, 0.0833]
g = 0.0
{nom}
[actual]
l = [1.0, 1.0]
m = [1.0, 1.5]
lc = [0.7, 0.7]
I = [0.0833, 0.1513]
g = 0.0
fv = [0.3, 0.2]
fc = [0.5, 0.4]
armature = [0.05, 0.02]
"""


def test_file_round_trip_and_defaults(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(FILE.format(nom=""))
    spec = load_robot(p)
    assert spec.nominal.fv == (0.0, 0.0) and not spec.nominal.has_joint_terms
    assert spec.actual.armature == (0.05, 0.02) and spec.actual.has_joint_terms
    q = tmp_path / "s.toml"
    q.write_text(dump_robot(spec))
    assert load_robot(q) == spec
    assert "fv" not in dump_robot(RobotSpec.paper())  # the paper's file is unchanged


@pytest.mark.parametrize(
    "line, msg",
    [
        ("fv = [-0.1, 0.0]", "'fv[1]' must be >= 0"),
        ("fc = [0.1]", "'fc' has 1 entries"),
        ("armature = [0.0, nan]", "must be finite"),
    ],
)
def test_bad_joint_terms_refused(tmp_path, line, msg):
    p = tmp_path / "r.toml"
    p.write_text(FILE.format(nom=line))
    with pytest.raises(RobotError, match=msg.replace("[", r"\[")):
        load_robot(p)


@pytest.mark.parametrize("n", (1, 3, 6))
def test_numeric_model_with_joint_terms(n):
    """H carries the armature on its diagonal; inverse dynamics = the regressor's torque with the
    terms; forward dynamics inverts it."""
    rng = np.random.default_rng(40 + n)
    base = make_random_chain(rng, n)
    fv, fc, ia = rng.uniform(0, 0.5, n), rng.uniform(0, 0.5, n), rng.uniform(0, 0.2, n)
    ch = PlanarChain(l=base.l, m=base.m, lc=base.lc, I=base.I, g=base.g, fv=fv, fc=fc, armature=ia)
    q, qd, qdd = rng.uniform(-2, 2, (3, n))
    rigid, full = derive_dynamics(n).numeric(base), derive_dynamics(n).numeric(ch)
    np.testing.assert_allclose(full.H(q) - rigid.H(q), np.diag(ia), atol=1e-14)
    tau = full.inverse_dynamics(q, qd, qdd)
    assert_rel_close(tau, rg.torque(ch, q, qd, qdd)[0], 1e-12, "tau")
    assert_rel_close(full.forward_dynamics(q, qd, tau), qdd, 1e-10, "qdd")
    np.testing.assert_allclose(full.friction(qd, 0.01), fv * qd + fc * np.tanh(qd / 0.01))


def test_reference_compensates_known_friction():
    """Computed torque on a plant with friction and armature: the controller whose nominal model
    knows them tracks an order of magnitude better than the rigid one (plant uses sign(qd))."""
    actual = PlanarChain(
        l=[1.0, 1.0],
        m=[1.0, 1.5],
        lc=[0.7, 0.7],
        I=[0.0833, 0.1513],
        fv=[0.3, 0.2],
        fc=[0.5, 0.4],
        armature=[0.05, 0.02],
    )
    rigid = PlanarChain(l=actual.l, m=actual.m, lc=actual.lc, I=actual.I)
    case = Case(c=[1.0, 1.0], a=[0.5, 0.5], D=[0.0, 0.0], omega=1.0, omega_d=1.0)
    errs = {}
    for name, nom in (("rigid", rigid), ("known", actual)):
        r = simulate(nom, actual, [4.0, 4.0], None, law="ct", dt=2e-3, T=4.0, case=case, q0=[1.0, 1.0], qd0=[0.5, 0.5])
        qr = case.reference(r.t)[0]
        errs[name] = float(np.max(np.abs(r.q - qr)[len(r.t) // 2 :]))
    assert errs["known"] < 0.1 * errs["rigid"], errs
    with pytest.raises(ValueError, match="friction_width"):
        simulate(actual, actual, [4.0, 4.0], None, law="ct", T=0.01, friction_width=0.0)


def test_joint_terms_are_layout_rows():
    """fv, fc, armature are the last rows of PARAM_LAYOUT (per joint, >= 0, default 0): the flat
    vector, the C struct and the kernels carry them; param_count is 10 n + 2."""
    assert [r[0] for r in PARAM_LAYOUT[-3:]] == ["fv", "fc", "armature"]
    assert all(r[1] and r[4] == "nonneg" and r[5] == 0.0 for r in PARAM_LAYOUT[-3:])
    assert param_count(4) == 42
    c = PlanarChain(
        l=[1.0, 1.0], m=[1.0, 1.0], lc=[0.5, 0.5], I=[0.1, 0.1], fv=[0.1, 0.2], fc=[0.3, 0.4], armature=[0.5, 0.6]
    )
    assert c.as_vector()[-6:] == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    assert PlanarChain.from_vector(2, c.as_vector()) == c


def _chain_with_terms(rng, n, general=True):
    """A random chain (the general link when ``general``) with random friction and armature."""
    b = make_random_chain(rng, n)
    extra = {}
    if general:
        extra = dict(
            lcy=rng.uniform(-0.1, 0.1, n),
            offset=rng.uniform(-0.5, 0.5, n),
            sense=rng.choice([-1.0, 1.0], n),
            gx=float(rng.uniform(-2, 2)),
        )
    return PlanarChain(
        l=b.l,
        m=b.m,
        lc=b.lc,
        I=b.I,
        g=b.g,
        fv=rng.uniform(0.05, 0.5, n),
        fc=rng.uniform(0.05, 0.5, n),
        armature=rng.uniform(0.01, 0.3, n),
        **extra,
    )


CASES = [(n, seed) for n in (2, 3, 6) for seed in (0, 1)]


@pytest.mark.slow
@pytest.mark.parametrize("n,seed", CASES)
def test_c_dynamics_with_joint_terms(smc, n, seed):
    """smcN_inverse_dynamics = (H + diag(armature)) qdd + M qd + G + fv qd + fc sgn(qd) (the sign,
    as the numpy model; a joint at rest feels none of fc) and smcN_forward_dynamics inverts it,
    to 1e-9 of the numpy reference."""
    lib = smc.lib(n, fold=False).lib
    rng = np.random.default_rng([n, seed, 12])
    ch = _chain_with_terms(rng, n)
    num = derive_dynamics(n).numeric(ch)
    q, qd, qdd = rng.uniform(-2, 2, (3, n))
    qd[0] = 0.0  # sgn(0) = 0 in both
    tau = lib.inverse_dynamics(ch, q, qd, qdd)
    assert_rel_close(tau, num.inverse_dynamics(q, qd, qdd), 1e-9, "inverse dynamics")
    assert_rel_close(lib.forward_dynamics(ch, q, qd, tau), qdd, 1e-9, "forward(inverse)")
    tau2 = rng.uniform(-5, 5, n)
    assert_rel_close(lib.forward_dynamics(ch, q, qd, tau2), num.forward_dynamics(q, qd, tau2), 1e-9, "forward dynamics")
    # the terms are visible: the rigid chain's torque differs
    rigid = PlanarChain(
        l=ch.l, m=ch.m, lc=ch.lc, I=ch.I, g=ch.g, lcy=ch.lcy, offset=ch.offset, sense=ch.sense, gx=ch.gx
    )
    assert np.max(np.abs(lib.inverse_dynamics(rigid, q, qd, qdd) - tau)) > 1e-3


@pytest.mark.parametrize("reading", ["lyapunov", "step3"])
@pytest.mark.parametrize("n,seed", CASES)
def test_c_step_with_joint_terms(smc, n, seed, reading):
    """Two controller steps (z = 0, then z != 0): tau = H0 (qdd_ref - Kv ed - Kp e) + M0 qd + G0 +
    fv0 qd_ref + fc0 tanh(qd_ref / FRICTION_WIDTH) + tau_sw (the compensation fed forward from
    the reference velocity, the default), H0 with the nominal armature, in numpy."""
    lib = smc.lib(n, fold=False).lib
    rng = np.random.default_rng([n, seed, 13])
    nom = _chain_with_terms(rng, n)
    num = derive_dynamics(n).numeric(nom)
    kp, kv, w = rng.uniform(1, 10, n), rng.uniform(1, 5, n), rng.uniform(0.5, 3, n)
    ctrl = lib.controller(model=nom, law="dsmc", switching=reading, kp=kp, kv=kv, w=w)
    z, dt = np.zeros(n), 1e-3
    for k in range(2):
        q, qd, qdd, qr, qr_d, qr_dd = rng.uniform(-1, 1, (6, n))
        qr_d[-1] = 0.003  # inside the smooth sign's width: tanh, not sgn
        tau = ctrl.step(q, qd, qdd, qr, qr_d, qr_dd, dt)
        e, ed = q - qr, qd - qr_d
        H0 = num.H(q)
        sw = -(H0 @ z) if reading == "lyapunov" else -z
        ref = H0 @ (qr_dd - kv * ed - kp * e) + num.M(q, qd) @ qd + num.G(q) + num.friction(qr_d, FRICTION_WIDTH) + sw
        assert_rel_close(tau, ref, 1e-9, f"step {k}")
        S = (qdd - qr_dd) + kv * ed + kp * e
        zdot = np.sign(S) * w if reading == "lyapunov" else H0 @ (np.sign(S) * w)
        z = z + dt * zdot
        assert_rel_close(ctrl.z, z, 1e-9, f"z after step {k}")


def _case(rng, n):
    return Case(
        c=rng.uniform(-0.5, 0.5, n),
        a=rng.uniform(0.3, 0.8, n),
        D=rng.uniform(0, 0.5, n),
        omega=float(rng.uniform(3, 6)),
        omega_d=float(rng.uniform(1, 4)),
    )


@pytest.mark.parametrize("n,seed", CASES)
def test_c_sim_step_with_joint_terms(smc, n, seed):
    """600 RK4 steps of smcN_sim_step (nominal and actual with different friction and armature,
    the reference crossing zero velocity) against the numpy reference's closed loop, to 1e-9."""
    lib = smc.lib(n, fold=False).lib
    rng = np.random.default_rng([n, seed, 14])
    nom = _chain_with_terms(rng, n)
    # the plant: the same geometry, masses and inertias off by up to 20 %, other joint terms
    act = dataclasses.replace(
        nom,
        m=nom.m * rng.uniform(0.8, 1.2, n),
        I=nom.I * rng.uniform(0.8, 1.2, n),
        fv=rng.uniform(0.05, 0.5, n),
        fc=rng.uniform(0.05, 0.5, n),
        armature=rng.uniform(0.01, 0.3, n),
    )
    alpha, W = rng.uniform(1.5, 3.0, n), rng.uniform(0.5, 3.0, n)
    case, dt, N = _case(rng, n), 1e-3, 600
    q0 = rng.uniform(-0.2, 0.2, n)
    py = simulate(nom, act, alpha, W, "lyapunov", dt=dt, T=N * dt, case=case, q0=q0)
    params = lib.params(model=nom, law="dsmc", switching="lyapunov", kp=alpha * alpha, kv=2 * alpha, w=W)
    x = np.concatenate((q0, np.zeros(2 * n)))
    for k in range(N):
        tk = py.t[k]
        times = np.array([tk, tk + dt / 2, tk + dt])
        r = case.reference(times)
        refs = [(r[0][i], r[1][i], r[2][i]) for i in range(3)]
        x, out = lib.sim_step(params, act, x, refs, case.disturbance(times), dt)
        assert_rel_close(out["tau"], py.tau[k], 1e-9, f"tau at step {k}")
    assert_rel_close(x[:n], py.q[N], 1e-9, "q")
    assert_rel_close(x[n : 2 * n], py.qd[N], 1e-9, "qd")
    # the plant's sign jumps inside the compared run: some joint's velocity reverses
    assert np.any(np.diff(np.sign(py.qd[1:]), axis=0) != 0)


ROBOT = """name = "friction_2link"
[nominal]
l = [1.0, 1.0]
m = [1.0, 1.0]
lc = [0.5, 0.5]
I = [0.0833, 0.0833]
g = 9.81
fv = [0.2, 0.1]
fc = [0.3, 0.2]
armature = [0.04, 0.01]
[actual]
l = [1.0, 1.0]
m = [1.0, 1.5]
lc = [0.7, 0.7]
I = [0.0833, 0.1513]
g = 9.81
fv = [0.3, 0.2]
fc = [0.5, 0.4]
armature = [0.05, 0.02]
[controller]
alpha = [2.0, 2.0]
W = [1.0, 3.0]
"""


@pytest.mark.slow
def test_simulate_engines_agree_with_friction(tmp_path):
    """``smcgen simulate --engine c`` and ``--engine python`` on a robot with friction and armature
    (nominal and actual): the same run to round-off, and no warning that C ignores the terms.

    The bound on q is 1e-8, not the rigid runs' 1e-9: at a velocity reversal (t ~ 1 s here) the
    plant's sign jumps and the compensation's tanh(qd / 0.01) has a slope fc0 / 0.01 = 30 N m s,
    so the two engines' last-bit differences grow there from 1e-16 to ~3e-9 (measured), then
    stay."""
    robot = tmp_path / "fr.toml"
    robot.write_text(ROBOT)
    res = {}
    for engine in ("c", "python"):
        out = tmp_path / f"{engine}.csv"
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "derive.cli",
                "simulate",
                "--engine",
                engine,
                "--robot",
                str(robot),
                "--dt",
                "0.002",
                "--T",
                "3",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            cwd=REPO,
        )
        assert p.returncode == 0, p.stderr
        assert "fv, fc, armature" not in p.stderr
        res[engine] = SimResult.from_csv(out)
    c, py = res["c"], res["python"]
    assert np.array_equal(c.t, py.t) and len(c.t) == 1501
    assert np.abs(c.q - py.q).max() <= 1e-8
    assert np.abs(c.qd - py.qd).max() <= 1e-7
    assert np.abs(c.tau - py.tau).max() <= 1e-6
    spec = load_robot(robot)
    rigid = simulate(
        spec.nominal,
        PlanarChain(l=spec.actual.l, m=spec.actual.m, lc=spec.actual.lc, I=spec.actual.I, g=spec.actual.g),
        [2.0, 2.0],
        [1.0, 3.0],
        dt=0.002,
        T=3.0,
    )
    assert np.abs(rigid.q - py.q).max() > 1e-3  # the C engine really sees the friction


@pytest.mark.parametrize("reading", ["lyapunov", "step3"])
def test_design_bound_with_joint_terms(reading):
    """The W bound's AD terms with friction and armature equal a central difference in time of
    phi = [nominal model with tanh compensation] - [plant with sgn] + d (numpy), away from the
    velocity reversals where the plant's sign jumps (the measured-velocity compensation, whose
    slope is in the bound; the reference-fed one: tests/test_friction_design.py)."""
    rng = np.random.default_rng(7)
    nom, act = _chain_with_terms(rng, 2, general=False), _chain_with_terms(rng, 2, general=False)
    case, alpha = Case.paper(2), [2.0, 2.0]
    wb = condition_bound(
        nom, [("A", act)], case, alpha, reading, T=2.0, dt_eval=0.01, disturbance="case", friction="measured"
    )
    m0, ma = derive_dynamics(2).numeric(nom), derive_dynamics(2).numeric(act)
    h, checked = 1e-5, 0
    for k in range(5, 200, 7):
        tk = wb.t[k]
        tt = np.array([0.0, tk - h, tk + h, tk])
        q, qd, qdd, _ = sliding_trajectory(case, alpha, tt)
        if np.min(np.abs(qd[1:3])) < 0.05:
            continue
        d = case.disturbance(tt)
        phi = np.array(
            [
                m0.inverse_dynamics(q[i], qd[i], qdd[i])
                - m0.friction(qd[i])
                + m0.friction(qd[i], FRICTION_WIDTH)
                - ma.inverse_dynamics(q[i], qd[i], qdd[i])
                + d[i]
                for i in range(4)
            ]
        )
        if reading == "lyapunov":
            psi = [np.linalg.solve(m0.H(q[i]), phi[i]) for i in (1, 2)]
            fd = (psi[1] - psi[0]) / (2 * h)
        else:
            fd = np.linalg.solve(m0.H(q[3]), (phi[2] - phi[1]) / (2 * h))
        assert np.allclose(wb.series["A"][k], np.abs(fd), rtol=1e-5, atol=1e-6), (k, wb.series["A"][k], fd)
        checked += 1
    assert checked >= 15
    rigid = condition_bound(
        PlanarChain(l=nom.l, m=nom.m, lc=nom.lc, I=nom.I, g=nom.g),
        [("A", PlanarChain(l=act.l, m=act.m, lc=act.lc, I=act.I, g=act.g))],
        case,
        alpha,
        reading,
        T=2.0,
        dt_eval=0.01,
        disturbance="case",
        friction="measured",
    )
    assert np.max(np.abs(rigid.bound - wb.bound)) > 1e-3


@pytest.mark.slow
def test_design_cli_with_joint_terms(tmp_path):
    """``smcgen design`` on a robot with friction and armature keeps them in the file it writes
    (which generate accepts without a warning).  With the measured-velocity compensation an
    interval on fc around the nominal, beside the explicit [actual], raises the proposed W (the
    slope fc0 / w of its tanh is in the bound); fed forward from the reference velocity, the
    Coulomb magnitude enters W only through d/dt H0^-1 times a bounded step, and the same
    interval leaves W within 10 %."""
    W = {}
    for mode in ("measured", "reference"):
        robot = tmp_path / f"fr_{mode}.toml"
        robot.write_text(ROBOT + f'friction_compensation = "{mode}"\n')
        for tag, extra in (("plain", []), ("fc", ["--uncertainty", "fc=0.2", "--explicit-actual"])):
            out = tmp_path / f"{mode}_{tag}.toml"
            p = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "derive.cli",
                    "design",
                    "--robot",
                    str(robot),
                    "--out",
                    str(out),
                    "--samples",
                    "20",
                    "--T",
                    "4",
                    *extra,
                ],
                capture_output=True,
                text=True,
                cwd=REPO,
            )
            assert p.returncode == 0, p.stderr
            spec = load_robot(out)
            assert spec.actual.fc == (0.5, 0.4) and spec.nominal.armature == (0.04, 0.01)
            assert spec.controller.friction_compensation == mode
            W[mode, tag] = np.asarray(spec.controller.W)
    m_plain, m_fc = W["measured", "plain"], W["measured", "fc"]
    assert np.all(m_fc >= m_plain) and np.any(m_fc > 1.01 * m_plain), W
    r_plain, r_fc = W["reference", "plain"], W["reference", "fc"]
    assert np.all(r_fc >= r_plain) and np.all(r_fc <= 1.1 * r_plain), W
    assert np.all(r_plain < m_plain), W
    g = subprocess.run(
        [
            sys.executable,
            "-m",
            "derive.cli",
            "generate",
            "--robot",
            str(tmp_path / "reference_fc.toml"),
            "--out",
            str(tmp_path / "gen"),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert g.returncode == 0 and "fv, fc, armature" not in g.stderr, g.stderr


@pytest.mark.parametrize("friction", FRICTION_MODES)
def test_friction_modes_c_engine_vs_reference(friction):
    """Both friction compensations (fed forward from q_d', or from the measured qd) compiled
    into the C engine: 500 RK4 steps against the numpy reference with the same mode, to 1e-9,
    and the two modes give different runs (the option reaches the kernels)."""
    rng = np.random.default_rng([2, 7, 15])
    nom = _chain_with_terms(rng, 2)
    act = dataclasses.replace(nom, fc=[1.5 * v for v in nom.fc], fv=[0.5 * v for v in nom.fv])
    case = _case(rng, 2)
    kw = dict(dt=1e-3, T=0.5, case=case, law="ct")
    c = simulate_c(nom, act, [3.0, 3.0], None, friction=friction, **kw)
    py = simulate(nom, act, [3.0, 3.0], None, friction=friction, **kw)
    other = simulate(nom, act, [3.0, 3.0], None, friction=[m for m in FRICTION_MODES if m != friction][0], **kw)
    assert_rel_close(c.q, py.q, 1e-9, f"q ({friction})")
    assert_rel_close(c.tau, py.tau, 1e-9, f"tau ({friction})")
    assert np.max(np.abs(other.tau - py.tau)) > 1e-3
