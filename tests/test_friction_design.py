"""Issue 24 / issue 19 item 5: a geared arm tracks out of the box.

* the sliding condition with the friction compensation compiled in, split into its terms,
  against a finite difference of H0^-1 phi computed in numpy (independent of CasADi's AD);
* defaults scaled to the robot (reference inside the limits, disturbance = 10 % of the
  gravity torque) and the paper's case only for the paper's robot;
* anti-windup from the torque limit: z_max = tau_max / min H0_ii, and z stays inside it in a
  saturated closed loop;
* import-urdf: a robot name that is not valid made valid (and said so), ``--name``, the
  design written into the file so that the imported double pendulum tracks in the C engine
  with 20 % more mass and its disturbance, decimal-clean numbers, plain numbers in messages;
* simulate's advice for a joint that does not track names the W to use, not 'run design'.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from derive import derive_dynamics, load_robot
from derive.model.chain import PlanarChain
from derive.model.joint_terms import FRICTION_WIDTH
from derive.model.spec import ControllerSpec, RobotSpec
from derive.model.urdf import _decimal_clean, import_urdf, urdf_to_toml
from derive.sim.reference import Case, simulate
from derive.studies.defaults import DISTURBANCE_FRACTION, is_paper_robot, robot_case
from derive.studies.design import TERMS, condition_bound, sliding_trajectory
from derive.studies.designer import z_max_from_limit

SMCGEN = [sys.executable, "-m", "derive.cli"]
PENDULUM = REPO / "tests" / "data" / "double_pendulum_simple.urdf"
ARM3 = REPO / "robots" / "geared_3link.urdf"


def _cli(*args):
    return subprocess.run([*SMCGEN, *map(str, args)], capture_output=True, text=True, cwd=REPO, timeout=600)


def _geared(n: int, rng) -> PlanarChain:
    l = rng.uniform(0.2, 0.5, n)
    m = rng.uniform(0.5, 2.0, n)
    return PlanarChain(
        l=l.tolist(),
        m=m.tolist(),
        lc=(0.5 * l).tolist(),
        I=(m * l * l / 12).tolist(),
        g=9.81,
        fv=rng.uniform(0.1, 0.8, n).tolist(),
        fc=rng.uniform(0.1, 0.5, n).tolist(),
        armature=rng.uniform(0.005, 0.05, n).tolist(),
    )


@pytest.mark.parametrize("friction", ["reference", "measured"])
@pytest.mark.parametrize("seed", [0, 1])
def test_condition_terms_match_finite_difference(seed, friction):
    """lyapunov condition with the case's own disturbance 0: the signed terms mismatch +
    friction (+ compensation slope, measured) equal d/dt (H0^-1 phi) by a central difference of
    phi computed with the numpy models, away from velocity reversals (where the plant's sign
    jumps); with the reference-fed compensation the slope H0^-1 fc0 sech^2(u/w) u'/w (in
    numpy) is reported, not in the bound."""
    rng = np.random.default_rng([24, seed])
    n = 2
    nom = _geared(n, rng)
    act = dataclasses.replace(
        nom, m=[1.2 * v for v in nom.m], fc=[0.7 * v for v in nom.fc], fv=[1.3 * v for v in nom.fv]
    )
    case = Case(c=(0.3, -0.2), a=(0.2, -0.15), D=(0.0, 0.0))
    alpha = [4.0, 4.0]
    wb = condition_bound(
        nom, [("a", act)], case, alpha, "lyapunov", T=2.0, dt_eval=0.01, disturbance="case", friction=friction
    )
    t = wb.t
    h = 1e-6
    fn, fa = derive_dynamics(n).numeric(nom), derive_dynamics(n).numeric(act)

    def psi(tt):
        q, qd, qdd, _ = sliding_trajectory(case, alpha, np.array([0.0, tt]))
        q, qd, qdd = q[1], qd[1], qdd[1]
        u = case.reference(tt)[1] if friction == "reference" else qd
        phi = (
            fn.H(q) @ qdd
            + fn.M(q, qd) @ qd
            + fn.G(q)
            + np.asarray(nom.fv) * u
            + np.asarray(nom.fc) * np.tanh(u / FRICTION_WIDTH)
        ) - fa.inverse_dynamics(q, qd, qdd)
        ud = case.reference(tt)[2] if friction == "reference" else qdd
        slope = np.asarray(nom.fc) * (1 - np.tanh(u / FRICTION_WIDTH) ** 2) / FRICTION_WIDTH * ud
        return np.linalg.solve(fn.H(q), phi), qd, u, np.linalg.solve(fn.H(q), slope)

    checked = 0
    for k in range(5, len(t) - 5, 7):
        _, qd, u, slope = psi(t[k])
        if np.min(np.abs(qd)) < 0.05 or np.min(np.abs(u)) < 0.05:
            continue  # a reversal nearby: the sign jumps, the tanh is steep
        fd = (psi(t[k] + h)[0] - psi(t[k] - h)[0]) / (2 * h)
        if friction == "reference":  # the slope is reported apart, not in the bound
            fd = fd - slope
        np.testing.assert_allclose(wb.series["a"][k], np.abs(fd), rtol=1e-5, atol=1e-6)
        checked += 1
    assert checked >= 10
    for j in range(n):
        assert set(wb.terms[j]) == set(TERMS)
        assert sum(wb.shares(j).values()) == pytest.approx(1.0)
    if friction == "reference":
        assert wb.terms[0]["compensation slope"] == 0.0 and np.all(wb.excluded["compensation slope"] > 100)
    else:
        assert wb.excluded == {} and max(wb.terms[j]["compensation slope"] for j in range(n)) > 0


def test_defaults_scaled_to_the_robot():
    """Without [case]: the reference lies inside the joint limits and below half the speed
    limit, the disturbance is 10 % of each joint's largest gravity torque (checked against a
    fine grid of poses); the paper's robot keeps the paper's case."""
    paper = RobotSpec.paper()
    assert is_paper_robot(paper) and robot_case(paper).case == Case.paper(2)
    rng = np.random.default_rng(3)
    chain = _geared(2, rng)
    lim = {"lower": [-0.5, 0.2], "upper": [1.5, 0.6], "velocity": [0.3, 5.0]}
    robot = RobotSpec("arm", chain, chain, ControllerSpec(alpha=(2.0, 2.0), W=(1.0, 1.0)), limits=lim)
    dc = robot_case(robot)
    assert dc.source == "scaled"
    t = np.linspace(0, 2, 401)
    qr, qrd, _ = dc.case.reference(t)
    assert np.all(qr > np.array(lim["lower"])) and np.all(qr < np.array(lim["upper"]))
    assert np.all(np.abs(qrd) <= 0.5 * np.array(lim["velocity"]) + 1e-12)
    num = derive_dynamics(2).numeric(chain)
    grid = [np.array([a, b]) for a in np.linspace(-0.5, 1.5, 81) for b in np.linspace(0.2, 0.6, 21)]
    gmax = np.abs(np.array([num.G(q) for q in grid])).max(axis=0)
    np.testing.assert_allclose(np.asarray(dc.case.D), DISTURBANCE_FRACTION * gmax, rtol=2e-2)


def test_anti_windup_from_the_torque_limit():
    """z_max = tau_max / min H0_ii along the sliding motion, and with the torque saturated the
    closed loop keeps |z| <= z_max (without the bound z winds up far beyond it)."""
    rng = np.random.default_rng(5)
    chain = _geared(2, rng)
    tau_max = (0.3, 0.2)  # far below what gravity needs: saturated all the time
    robot = RobotSpec("arm", chain, chain, ControllerSpec(alpha=(4.0, 4.0), W=(50.0, 50.0), tau_max=tau_max))
    case = Case(c=(0.0, 0.0), a=(0.2, -0.2), D=(0.0, 0.0))
    zmax = z_max_from_limit(robot, case, [4.0, 4.0], "lyapunov", T=2.0)
    H = derive_dynamics(2).numeric(chain).H
    q = sliding_trajectory(case, [4.0, 4.0], np.arange(0, 2.005, 0.01))[0]
    np.testing.assert_allclose(zmax, np.asarray(tau_max) / np.min([np.diag(H(x)) for x in q], axis=0), rtol=1e-12)
    kw = dict(case=case, T=1.0, tau_max=tau_max)
    on = simulate(chain, chain, [4.0, 4.0], [50.0, 50.0], z_max=zmax, **kw)
    off = simulate(chain, chain, [4.0, 4.0], [50.0, 50.0], **kw)
    assert np.all(np.abs(on.z) <= zmax + 1e-12)
    assert np.max(np.abs(off.z[-1]) / zmax) > 1.0


def test_decimal_clean():
    assert _decimal_clean(0.25000000000000006) == 0.25
    assert _decimal_clean(0.07499999999999996) == 0.075
    assert _decimal_clean([0.030000000000000002, 1 / 3]) == [0.03, 1 / 3]  # 1/3 needs its digits
    assert _decimal_clean(math.pi) == math.pi
    text = urdf_to_toml(ARM3)
    assert "l = [0.3, 0.25, 1.0]" in text and "armature = [0.05, 0.03, 0.0045]" in text
    assert "Sign of g" in text and "g = -9.81" in text
    # a rotation's round-off where the URDF has an exact zero (cos(pi/2) of the pendulum's first
    # centre of mass) is read against the link's size: 0, not -6.1e-18; real values keep theirs
    ch = import_urdf(PENDULUM).chain
    assert ch.lcy == (0.0, -0.1) and ch.lc == (0.1, 0.0)


def test_import_names_and_designs_the_pendulum(tmp_path):
    """'2dof_planar' becomes 'robot_2dof_planar' (said on stdout's file comment), --name chooses,
    a bad --name is one line, exit 2, nothing written; the written file carries the design
    (alpha for 0.5 s, z_max, [case] with D = 10 % of gravity) and tracks in the C engine with
    the last link 20 % heavier and the file's disturbance."""
    bad = tmp_path / "bad.toml"
    proc = _cli("import-urdf", PENDULUM, "--name", "2dof", "--no-design", "--out", bad)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "--name" in proc.stderr
    assert not bad.exists()
    named = tmp_path / "named.toml"
    assert _cli("import-urdf", PENDULUM, "--name", "pend", "--no-design", "--out", named).returncode == 0
    assert load_robot(named).name == "pend"
    out = tmp_path / "dp.toml"
    proc = _cli("import-urdf", PENDULUM, "--out", out)
    assert proc.returncode == 0, proc.stderr
    text = out.read_text()
    assert "'2dof_planar' is not a valid robot-file name" in text and "robot_2dof_planar" in text
    robot = load_robot(out)
    assert robot.name == "robot_2dof_planar"
    ctl = robot.controller
    assert ctl.z_max is not None and ctl.tau_max == (2.0, 1.0)
    case = Case.from_dict(robot.case, 2)
    num = derive_dynamics(2).numeric(robot.nominal)
    g1 = 9.81 * (0.2 * 0.1 + 0.1 * 0.3)  # both links horizontal
    assert case.D[0] == pytest.approx(0.1 * g1, rel=1e-3)
    assert np.all(np.abs(num.G(np.asarray(case.c))) <= np.asarray(ctl.tau_max))
    from derive.sim.csim import simulate_c

    heavy = dataclasses.replace(
        robot.actual, m=[robot.actual.m[0], 1.2 * robot.actual.m[1]], I=[robot.actual.I[0], 1.2 * robot.actual.I[1]]
    )
    res = simulate_c(robot.nominal, heavy, ctl.alpha, ctl.W, case=case, T=6.0, tau_max=ctl.tau_max, z_max=ctl.z_max)
    e, _ = res.errors(case)
    assert np.abs(e[res.t >= 3.0]).max() <= 2e-3


def test_plain_numbers_in_messages(tmp_path):
    urdf = tmp_path / "neg.urdf"
    urdf.write_text(PENDULUM.read_text().replace('<mass value="0.1"/>', '<mass value="-1.2"/>'))
    proc = _cli("import-urdf", urdf, "--out", tmp_path / "x.toml")
    assert proc.returncode == 2 and "got -1.2" in proc.stderr and "np.float64" not in proc.stderr


def test_simulate_advice_names_the_w(tmp_path):
    """The paper's W = [1, 3] on the paper's arm: joint 2 does not track, and the sentence says
    W[2] is below this plant's sliding condition and names a W that meets it."""
    proc = _cli("simulate", "--out", tmp_path / "run.csv")
    assert proc.returncode == 0, proc.stderr
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("smcgen: joint 2 does not track")][0]
    assert "is below this plant's sliding condition" in line and "design" not in line
    proposed = float(line.rsplit("at least ", 1)[1])
    robot = RobotSpec.paper()
    wb = condition_bound(robot.nominal, [("a", robot.actual)], Case.paper(2), [2.0, 2.0])
    assert proposed >= wb.bound[1]


def test_generated_readme_records_the_command(tmp_path):
    """The README of a non-default generation records the exact command; run again from the same
    folder, that command writes the same bytes."""
    import re
    import shlex

    assert _cli("import-urdf", PENDULUM, "--no-design", "--out", tmp_path / "p.toml").returncode == 0
    cmd = [*SMCGEN, "generate", "--robot", "p.toml", "--laws", "dsmc,ct", "--out", "gen"]
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    assert subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=env).returncode == 0
    readme = (tmp_path / "gen" / "n2" / "README.md").read_text()
    m = re.search(r"\| regenerate with \| `([^`]+)` \|", readme)
    assert m and m.group(1) == "smcgen generate --n 2 --robot p.toml --laws dsmc,ct --out gen"
    first = {p.name: p.read_bytes() for p in (tmp_path / "gen" / "n2").iterdir()}
    args = shlex.split(m.group(1))[1:]
    proc = subprocess.run([*SMCGEN, *args], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert {p.name: p.read_bytes() for p in (tmp_path / "gen" / "n2").iterdir()} == first


ARM2 = """name = "arm2f"
[nominal]
l = [0.4, 0.3]
m = [1.5, 0.8]
lc = [0.2, 0.15]
I = [0.02, 0.006]
g = 9.81
fv = [0.4, 0.2]
fc = [0.3, 0.15]
armature = [0.03, 0.01]
[controller]
alpha = [8.0, 8.0]
W = [50.0, 50.0]
[limits]
velocity = [2.5, 2.5]
"""


@pytest.fixture(scope="module")
def excitation(tmp_path_factory):
    d = tmp_path_factory.mktemp("excite")
    (d / "arm.toml").write_text(ARM2)
    proc = _cli(
        "excite",
        "--robot",
        d / "arm.toml",
        "--T",
        "4",
        "--dt",
        "0.002",
        "--qlim",
        "1",
        "--qd-max",
        "1.5",
        "--out",
        d / "exc.csv",
    )
    assert proc.returncode == 0, proc.stderr
    return d


def test_excite_simulate_identify_predict(excitation):
    """excite -> simulate --reference -> identify --torque sampled -> predict is one path: the
    arm follows the trajectory, identify gets the friction back within 2 % and predict on the
    training log gives identify's residual."""
    d = excitation
    proc = _cli("simulate", "--robot", d / "arm.toml", "--reference", d / "exc.csv", "--out", d / "log.csv")
    assert proc.returncode == 0, proc.stderr
    exc = np.loadtxt(d / "exc.csv", delimiter=",", skiprows=1)
    log = np.loadtxt(d / "log.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(log[:, 0], exc[:, 0])
    assert np.abs(log[:, 1:3] - exc[:, 1:3]).max() < 5e-3
    proc = _cli(
        "identify",
        "--robot",
        d / "arm.toml",
        "--log",
        d / "log.csv",
        "--torque",
        "sampled",
        "--window",
        "0.1",
        "--out",
        d / "id.toml",
    )
    assert proc.returncode == 0, proc.stderr
    ch = load_robot(d / "id.toml").nominal
    np.testing.assert_allclose(ch.fv, [0.4, 0.2], rtol=2e-2)
    np.testing.assert_allclose(ch.fc, [0.3, 0.15], rtol=2e-2)
    rms_id = [float(x) for x in proc.stdout.split("residual RMS per joint [N m]: ")[1].splitlines()[0].split(", ")]
    proc = _cli(
        "predict",
        "--robot",
        d / "id.toml",
        "--log",
        d / "log.csv",
        "--torque",
        "sampled",
        "--window",
        "0.1",
        "--out",
        d / "pred.csv",
    )
    assert proc.returncode == 0, proc.stderr
    rms_pr = [float(part.split(" ")[0]) for part in proc.stdout.split("[N m]: ")[1].split(", ")]
    np.testing.assert_allclose(rms_pr, rms_id, rtol=1e-3)


@pytest.mark.parametrize(
    "edit,expect",
    [
        (
            lambda rows: [rows[0].replace(",ddq2", "")] + [",".join(r.split(",")[:-1]) for r in rows[1:]],
            "missing column 'ddq2'",
        ),
        (lambda rows: rows[:5] + [rows[6], rows[5]] + rows[7:], "time does not increase"),
        (
            lambda rows: rows[:10] + [",".join([rows[10].split(",")[0], "0.9"] + rows[10].split(",")[2:])] + rows[11:],
            "more than its speed limit",
        ),
    ],
)
@pytest.mark.parametrize("engine", ["python", pytest.param("mujoco", marks=pytest.mark.mujoco)])
def test_bad_reference_is_one_line(excitation, tmp_path, edit, expect, engine):
    rows = (excitation / "exc.csv").read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(edit(rows)) + "\n")
    out, log = tmp_path / "out.csv", tmp_path / "log.csv"
    extra = []
    if engine == "mujoco":
        extra = ["--engine", "mujoco", "--sensor", "encoder", "--counts-per-rev", "4096", "--log", log]
    proc = _cli("simulate", "--robot", excitation / "arm.toml", "--reference", bad, "--out", out, *extra)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and expect in proc.stderr, proc.stderr
    assert not out.exists() and not log.exists()


@pytest.mark.parametrize(
    "extra,expect",
    [
        (["--log", "LOG"], "--log needs --engine mujoco"),
        (["--engine", "c", "--log", "LOG"], "--reference runs the python or the mujoco engine"),
        (["--engine", "mujoco", "--plant-raw"], "--plant-raw needs --plant"),
        (["--engine", "mujoco", "--log", "OUT"], "--log and --out name the same file"),
    ],
)
def test_simulate_log_options_refused_in_one_line(excitation, tmp_path, capsys, extra, expect):
    from derive.cli import main

    out, log = tmp_path / "out.csv", tmp_path / "log.csv"
    extra = [str(log) if a == "LOG" else str(out) if a == "OUT" else a for a in extra]
    args = ["simulate", "--robot", str(excitation / "arm.toml"), "--reference", str(excitation / "exc.csv")]
    assert main([*args, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and expect in err, err
    assert not out.exists() and not log.exists()


@pytest.mark.mujoco
def test_excite_simulate_encoder_log_identify_predict_on_mujoco(excitation, tmp_path, capsys):
    """excite -> simulate --engine mujoco --reference --sensor encoder --log -> identify --torque
    held -> predict: the log holds what a 16-bit encoder reported of MuJoCo's plant (its floor to
    a count, exactly) and the commanded torques; identify gets the friction back within 2 % from
    it, and predict on that training log reproduces identify's residual."""
    from derive.cli import main

    d = excitation
    run, log = tmp_path / "run.csv", tmp_path / "log.csv"
    args = ["simulate", "--robot", d / "arm.toml", "--reference", d / "exc.csv", "--engine", "mujoco"]
    args += ["--sensor", "encoder", "--counts-per-rev", "65536", "--out", run, "--log", log]
    assert main([str(a) for a in args]) == 0
    assert "identify --torque held" in capsys.readouterr().out
    assert log.read_text().splitlines()[0] == "t,q1,q2,tau1,tau2"
    exc = np.loadtxt(d / "exc.csv", delimiter=",", skiprows=1)
    r = np.loadtxt(run, delimiter=",", skiprows=1)
    lg = np.loadtxt(log, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(lg[:, 0], exc[:, 0])
    step = 2.0 * math.pi / 65536.0
    np.testing.assert_array_equal(lg[:, 1:3], step * np.floor(r[:, 1:3] / step))
    np.testing.assert_array_equal(lg[:, 3:5], r[:, 5:7])
    # it follows the excitation from the encoder alone (whole run, start included: 5.3e-3 rad with
    # the estimator's constant-model default, 0.35 rad and more with differenced rates)
    assert np.abs(r[:, 1:3] - exc[:, 1:3]).max() < 1e-2
    common = ["--log", str(log), "--torque", "held", "--window", "0.1"]
    assert main(["identify", "--robot", str(d / "arm.toml"), *common, "--out", str(tmp_path / "id.toml")]) == 0
    out = capsys.readouterr().out
    ch = load_robot(tmp_path / "id.toml").nominal
    np.testing.assert_allclose(ch.fv, [0.4, 0.2], rtol=2e-2)
    np.testing.assert_allclose(ch.fc, [0.3, 0.15], rtol=2e-2)
    rms_id = [float(x) for x in out.split("residual RMS per joint [N m]: ")[1].splitlines()[0].split(", ")]
    assert main(["predict", "--robot", str(tmp_path / "id.toml"), *common, "--out", str(tmp_path / "p.csv")]) == 0
    out = capsys.readouterr().out
    rms_pr = [float(part.split(" ")[0]) for part in out.split("[N m]: ")[1].split(", ")]
    np.testing.assert_allclose(rms_pr, rms_id, rtol=1e-3)
