"""MuJoCo as the independent plant (docs/mujoco.md): MJCF export and import, the sensor model,
and the MuJoCo closed loop against the built-in engine.

* export: MuJoCo's mass matrix (``mj_fullM``) and bias forces (``qfrc_bias``) of the written
  MJCF equal smcgen's H(q) and M(q, qd) qd + G(q) (the O(n) tau program of the sympy model plus
  the armature) to 1e-12 relative, for random chains with every general-link field;
* import: a reacher-like arm (capsule inertia, a fixed tip body, geared motors) gives a chain
  whose H (chain.mass_matrix, numpy) equals MuJoCo's of the original file; underactuated,
  sliding, non-planar and malformed files are refused with one line naming the joint;
* the closed loop on the paper's case agrees with the built-in C engine within 2 % (paper's W)
  and stays below 1e-3 rad with the designed W; the sampled study's clean sensor on MuJoCo
  reproduces the C sampled mode within 1 %; Monte Carlo rows have the C batch's definitions and
  agree with it within 5 % on perturbed plants;
* plants: the exported file as --plant runs the in-memory plant's loop bit for bit, a URDF that
  MuJoCo loads (torque through qfrc_applied) the same loop to 1e-9 rad; plants whose joints do
  not match, files MuJoCo cannot load, a zero encoder resolution and a missing extra are one
  line, exit 2, nothing written;
* the sensor model: quantisation, delay and differences as defined; an estimator sees the
  quantised angle and the held torque (after the plant's motor limits);
* encoder-only: 16-bit angles alone through the generated C estimator keep the paper's arm
  within a generous bound where differencing loses it; the CLI's encoder options take the
  robot file's [sensors] table and refuse bad values in one line.
"""

from __future__ import annotations

import math
import sys

import mujoco  # noqa: E402  (the test extra installs it: no skip)
import numpy as np
import pytest

from conftest import REPO, tau_program
from derive.cli import main
from derive.model.chain import PlanarChain
from derive.model.inertia import mass_matrix
from derive.model.robotfile import load_robot
from derive.model.spec import ControllerSpec, RobotSpec
from derive.sim.reference import Case
from derive.sim.sensors import SensorError, SensorModel

pytestmark = pytest.mark.mujoco
DATA = REPO / "tests" / "data" / "mjcf"


def smcgen_H_bias(chain: PlanarChain, q, qd):
    """smcgen's H(q) and M(q, qd) qd + G(q): columns of the rigid-body tau program, + armature."""
    n = chain.n
    tau = tau_program(n)
    p = chain.as_vector()
    z = np.zeros(n)
    g0 = tau(q, z, z, p)
    H = np.column_stack([tau(q, z, e, p) - g0 for e in np.eye(n)]) + np.diag(chain.armature)
    return H, tau(q, qd, z, p)


def random_robot(rng, n: int) -> RobotSpec:
    l = rng.uniform(0.3, 1.5, n)
    m = rng.uniform(0.2, 3.0, n)
    ch = PlanarChain(
        l=l,
        m=m,
        lc=rng.uniform(-0.2, 1.0, n) * l,
        I=rng.uniform(0.01, 0.3, n) * m * l * l,
        g=float(rng.uniform(-12, 12)),
        gx=float(rng.uniform(-5, 5)),
        lcy=rng.uniform(-0.2, 0.2, n),
        offset=rng.uniform(-3, 3, n),
        sense=rng.choice([-1.0, 1.0], n),
        fv=rng.uniform(0, 1, n),
        fc=rng.uniform(0, 1, n),
        armature=rng.uniform(0, 0.5, n),
    )
    ctl = ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n, tau_max=tuple(rng.uniform(1, 10, n)))
    return RobotSpec(
        "r", ch, ch, ctl, limits={"lower": list(-rng.uniform(1, 3, n)), "upper": list(rng.uniform(1, 3, n))}
    )


def full_M(model, data) -> np.ndarray:
    H = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, H)
    return H


@pytest.mark.parametrize("n", [1, 2, 3, 6, 12])
def test_export_matches_smcgen_dynamics(n):
    from derive.model.mjcf import export_mjcf

    rng = np.random.default_rng(100 + n)
    robot = random_robot(rng, n)
    model = mujoco.MjModel.from_xml_string(export_mjcf(robot))
    ch = robot.actual
    # the mapped fields, as MuJoCo compiled them from the written text
    assert np.array_equal(model.opt.gravity, [ch.gx, -ch.g, 0.0])
    assert np.array_equal(model.dof_damping, ch.fv) and np.array_equal(model.dof_frictionloss, ch.fc)
    assert np.array_equal(model.dof_armature, ch.armature)
    assert np.array_equal(model.jnt_range, np.column_stack([robot.limits["lower"], robot.limits["upper"]]))
    tm = np.asarray(robot.controller.tau_max)
    assert np.array_equal(model.actuator_forcerange, np.column_stack([-tm, tm]))
    assert model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = mujoco.MjData(model)
    for _ in range(3):
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        H, bias = smcgen_H_bias(ch, q, qd)
        assert np.max(np.abs(full_M(model, data) - H)) <= 1e-12 * np.max(np.abs(H))
        assert np.max(np.abs(data.qfrc_bias - bias)) <= 1e-12 * np.max(np.abs(bias))


def test_import_reacher_as_mujoco_sees_it(tmp_path):
    out = tmp_path / "reacher.toml"
    assert main(["import-mjcf", str(DATA / "reacher_like.xml"), "--out", str(out)]) == 0
    robot = load_robot(out)
    assert robot.joints == ("shoulder", "elbow")
    model = mujoco.MjModel.from_xml_path(str(DATA / "reacher_like.xml"))
    # gear x ctrlrange: 0.05 x 1 N m; the elbow's range in radians
    assert robot.controller.tau_max == (0.05, 0.05)
    assert robot.limits["upper"][1] == pytest.approx(math.radians(150), rel=1e-15)
    assert robot.limits["lower"][0] == -math.inf
    arm = [int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in robot.joints]
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    for _ in range(4):
        q = rng.uniform(-2.5, 2.5, 2)
        data.qpos[:] = 0.0
        data.qpos[[model.jnt_qposadr[model.dof_jntid[d]] for d in arm]] = q
        mujoco.mj_forward(model, data)
        Hm = full_M(model, data)[np.ix_(arm, arm)]
        H = mass_matrix(robot.actual, q)
        assert np.max(np.abs(Hm - H)) <= 1e-12 * np.max(np.abs(H))
    # the fixed tip body is part of the last link: its mass is the fore capsule's plus the sphere's
    fore = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("fore", "tip")]
    assert robot.actual.m[1] == pytest.approx(float(sum(model.body_mass[b] for b in fore)), rel=1e-14)


@pytest.mark.parametrize(
    "name, needle",
    [
        ("acrobot_like", "joint 'shoulder' has no actuator"),
        ("cartpole_like", "joint 'slider' is a slide joint"),
        ("nonplanar", "joint 'pitch' axis is not parallel"),
        ("malformed", "MuJoCo cannot load it"),
    ],
)
def test_import_refuses(tmp_path, capsys, name, needle):
    out = tmp_path / "x.toml"
    assert main(["import-mjcf", str(DATA / f"{name}.xml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err and f"{name}.xml" in err
    assert not out.exists()


def test_sensor_quantises_delays_and_differences():
    dt, cpr, d = 1e-3, (4096.0, 1000.0), 2
    meas = SensorModel("encoder", counts_per_rev=cpr, delay=d).measurement(2, np.zeros(2), dt)
    step = 2 * np.pi / np.asarray(cpr)
    rng = np.random.default_rng(3)
    qs = np.cumsum(rng.uniform(-0.01, 0.02, (20, 2)), axis=0)
    seen = []
    for q in qs:
        got = meas.read(q, np.zeros(2))
        seen.append([x.copy() for x in got])
    qm = step * np.floor(qs / step)
    for k in range(20):
        want_q = qm[max(k - d, 0)]
        assert np.array_equal(seen[k][0], want_q)
        want_v = (want_q - qm[max(k - 1 - d, 0)]) / dt if k else np.zeros(2)
        assert np.allclose(seen[k][1], want_v, rtol=0, atol=1e-9)
        prev_v = seen[k - 1][1] if k else np.zeros(2)
        assert np.allclose(seen[k][2], (seen[k][1] - prev_v) / dt, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "bad",
    [
        dict(kind="encoder", counts_per_rev=(0.0,)),
        dict(kind="encoder", counts_per_rev=(-5.0,)),
        dict(kind="encoder"),
        dict(delay=-1),
        dict(kind="encoder", counts_per_rev=(10.0,), signal="exact"),
        dict(filter_hz=50.0),
        dict(signal="velocity", quant_q=-1.0),
    ],
)
def test_sensor_refuses(bad):
    with pytest.raises(SensorError):
        SensorModel(**bad).validate(2)


class Recorder:
    """An estimator that returns the measured angle with zero rates and records its inputs."""

    def __init__(self):
        self.calls = []

    def reset(self):
        self.calls.clear()

    def estimate(self, q_meas, tau_applied, dt):
        self.calls.append((np.array(q_meas), np.array(tau_applied), dt))
        return q_meas, np.zeros_like(q_meas), np.zeros_like(q_meas)


def test_estimator_sees_quantised_q_and_held_torque():
    from derive.sim.mujoco import simulate_mujoco

    robot = load_robot(REPO / "robots" / "paper_2link.toml")
    est = Recorder()
    res = simulate_mujoco(robot, T=0.2, sensor=SensorModel("encoder", counts_per_rev=(1024.0,)), estimator=est)
    assert len(est.calls) == len(res.t)
    step = 2 * np.pi / 1024
    for k, (qm, tau, dt) in enumerate(est.calls):
        assert np.array_equal(qm, step * np.floor(res.q[k] / step))
        assert np.array_equal(tau, res.tau[k - 1] if k else np.zeros(2)) and dt == 1e-3


def _steady(res, case):
    from derive.sim.metrics import tracking_summary

    return np.array([j["steady_max_abs_e"] for j in tracking_summary(res, case)["joints"]])


@pytest.mark.slow
def test_agrees_with_builtin_engine_on_the_paper_case():
    from derive.sim.csim import simulate_c
    from derive.sim.mujoco import simulate_mujoco
    from derive.studies.design import condition_bound

    robot = load_robot(REPO / "robots" / "paper_2link.toml")
    ctl = robot.controller
    case = Case.paper(2)
    designed = condition_bound(robot.nominal, [("actual", robot.actual)], case, ctl.alpha, ctl.switching).propose(1.2)
    for W in (ctl.W, tuple(designed)):
        ref = _steady(simulate_c(robot.nominal, robot.actual, ctl.alpha, W, ctl.switching, T=10.0, case=case), case)
        mj = _steady(simulate_mujoco(robot, W=W, T=10.0, case=case), case)
        if W == ctl.W:  # the paper's W = [1, 3]: about 0.054 and 0.195 rad, the same within 2 %
            assert np.all(np.abs(mj - ref) <= 0.02 * ref), (mj, ref)
            assert 0.04 < ref[0] < 0.07 and 0.15 < ref[1] < 0.25
        else:
            assert np.all(mj < 1e-3) and np.all(ref < 1e-3), (W, mj, ref)


def _paper_toml(tmp_path, joints=None):
    text = (REPO / "robots" / "paper_2link.toml").read_text()
    if joints:
        text = text.replace(
            'name = "paper_2link"', 'name = "paper_2link"\njoints = ' + str(list(joints)).replace("'", '"')
        )
    p = tmp_path / "paper.toml"
    p.write_text(text)
    return p


def test_plant_file_must_match_the_robot(tmp_path, capsys):
    robot = _paper_toml(tmp_path, joints=("shoulder", "elbow"))
    xml = tmp_path / "paper.xml"
    assert main(["export-mjcf", "--robot", str(REPO / "robots" / "paper_2link.toml"), "--out", str(xml)]) == 0
    out = tmp_path / "run.csv"
    # names: the exported file calls them joint1, joint2
    assert (
        main(
            [
                "simulate",
                "--engine",
                "mujoco",
                "--robot",
                str(robot),
                "--plant",
                str(xml),
                "--T",
                "0.01",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "'joint1'" in err and "'shoulder'" in err and not out.exists()
    # count: a 3-link plant for a 2-link robot
    three = tmp_path / "three.xml"
    assert main(["export-mjcf", "--robot", str(_three_link(tmp_path)), "--out", str(three)]) == 0
    assert (
        main(
            [
                "simulate",
                "--engine",
                "mujoco",
                "--robot",
                str(REPO / "robots" / "paper_2link.toml"),
                "--plant",
                str(three),
                "--T",
                "0.01",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "3 joints" in err and not out.exists()
    # a file MuJoCo cannot load: its error in one line with the file name
    assert (
        main(
            ["simulate", "--engine", "mujoco", "--plant", str(DATA / "malformed.xml"), "--T", "0.01", "--out", str(out)]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "malformed.xml" in err and not out.exists()
    # zero resolution
    assert (
        main(
            [
                "simulate",
                "--engine",
                "mujoco",
                "--sensor",
                "encoder",
                "--counts-per-rev",
                "0",
                "--T",
                "0.01",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "resolution" in capsys.readouterr().err and not out.exists()


def _three_link(tmp_path):
    p = tmp_path / "three.toml"
    p.write_text(
        "[nominal]\nl = [1.0, 1.0, 1.0]\nm = [1.0, 1.0, 1.0]\nlc = [0.5, 0.5, 0.5]\nI = [0.1, 0.1, 0.1]\ng = 9.81\n"
    )
    return p


URDF = """<?xml version="1.0"?>
<robot name="arm2">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="{lc1} 0 0"/><mass value="{m1}"/>
    <inertia ixx="{I1}" iyy="{I1}" izz="{I1}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="{lc2} 0 0"/><mass value="{m2}"/>
    <inertia ixx="{I2}" iyy="{I2}" izz="{I2}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="{l1} 0 0"/>
    <axis xyz="0 0 1"/></joint>
</robot>
"""


def test_urdf_plant_loaded_by_mujoco_runs_the_same_loop(tmp_path, capsys):
    """The paper's actual arm as a URDF that MuJoCo loads itself (torque through qfrc_applied)
    gives the closed loop of the exported plant (torque through the motors)."""
    from derive.sim.mujoco import simulate_mujoco

    robot = load_robot(REPO / "robots" / "paper_2link.toml")
    a = robot.actual
    urdf = tmp_path / "arm2.urdf"
    urdf.write_text(URDF.format(lc1=a.lc[0], lc2=a.lc[1], m1=a.m[0], m2=a.m[1], I1=a.I[0], I2=a.I[1], l1=a.l[0]))
    ref = simulate_mujoco(robot, T=1.0)
    got = simulate_mujoco(robot, T=1.0, plant=urdf)
    assert "qfrc_applied" in got.meta["plant"] and "motors" in ref.meta["plant"]
    assert np.max(np.abs(got.q - ref.q)) <= 1e-9


def test_missing_extra_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    out = tmp_path / "run.csv"
    assert main(["simulate", "--engine", "mujoco", "--T", "0.01", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "smcgen[mujoco]" in err and not out.exists()


@pytest.mark.slow
def test_montecarlo_on_mujoco_matches_the_c_batch():
    """batch_metrics (the MuJoCo engine's rows) has the C batch mode's definitions exactly (on a
    C-engine run of the same sample), and montecarlo(engine="mujoco") agrees with the C batch on
    perturbed plants (paper W, steady max |e| within 5 %)."""
    from derive.sim.csim import build_sim_program, simulate_c
    from derive.sim.mujoco import batch_metrics
    from derive.studies.design import UncertaintyBox
    from derive.studies.montecarlo import DisturbanceBox, montecarlo, run_batch, sample_runs

    robot = RobotSpec.paper()
    ctl = robot.controller
    box = UncertaintyBox(robot.nominal, rel={"m": 0.3, "I": 0.3}, abs={"lc": 0.1})
    dist = DisturbanceBox()
    samples = sample_runs(box, dist, 2, 0)
    rows_c = run_batch(build_sim_program(2), robot, samples, 1e-3, 10.0)
    for s, row in zip(samples, rows_c):
        res = simulate_c(robot.nominal, s.plant, ctl.alpha, ctl.W, ctl.switching, T=10.0, case=s.case(Case.paper(2)))
        got = batch_metrics(res, s.case(Case.paper(2)))
        for m, v in got.items():
            assert np.array_equal(v, row[m]), (m, v, row[m])
    mj = montecarlo(robot, box, dist, 2, 0, engine="mujoco")
    assert mj["summary"]["engine"] == "mujoco"
    for row, ref in zip(mj["rows"], rows_c):
        assert row["status"] == 0 and np.all(np.abs(row["ss_e"] - ref["ss_e"]) <= 0.05 * ref["ss_e"]), (row, ref)


@pytest.mark.slow
def test_sampled_study_on_mujoco_matches_the_c_sampled_mode():
    """The velocity signal (a velocity sensor, the acceleration a filtered difference of it)
    reproduces the C simulation program's sampled mode: with clean sensors the two plants --
    MuJoCo's RK4 (1 sub-step) and smcgen's (10 sub-steps) -- give the same steady max |e|."""
    from derive.studies.sampled import SENSORS, _summary, simulate_sampled

    robot = RobotSpec.paper()
    case = Case.paper(2)
    W = (34.93, 215.58)
    clean = SENSORS[0]
    assert clean.name == "clean"
    c = np.array(_summary(simulate_sampled(robot, W, 1000.0, 50.0, clean), case)["steady_max_abs_e_rad"])
    m = np.array(
        _summary(simulate_sampled(robot, W, 1000.0, 50.0, clean, engine="mujoco"), case)["steady_max_abs_e_rad"]
    )
    assert np.all(np.abs(m - c) <= 0.01 * c), (m, c)


def test_exported_file_is_the_plant_bit_for_bit(tmp_path):
    """export-mjcf's file, loaded by MuJoCo as --plant, runs exactly the loop of the plant the
    engine exports in memory (the written numbers reload to the same doubles)."""
    robot = REPO / "robots" / "paper_2link.toml"
    xml, a, b = tmp_path / "paper.xml", tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["export-mjcf", "--robot", str(robot), "--out", str(xml)]) == 0
    assert main(["simulate", "--engine", "mujoco", "--robot", str(robot), "--T", "0.5", "--out", str(a)]) == 0
    assert (
        main(
            [
                "simulate",
                "--engine",
                "mujoco",
                "--robot",
                str(robot),
                "--T",
                "0.5",
                "--plant",
                str(xml),
                "--out",
                str(b),
            ]
        )
        == 0
    )
    assert a.read_bytes() == b.read_bytes()


def test_estimator_is_told_the_torque_the_plant_got():
    """Motors whose force range (5 N m) clips a controller without its own limit: the torque
    handed to the estimator is the clipped one held over the last sample, not the step's."""
    import dataclasses

    from derive.sim.mujoco import simulate_mujoco

    base = RobotSpec.paper()
    robot = dataclasses.replace(base, controller=dataclasses.replace(base.controller, tau_max=(5.0, 5.0)))
    est = Recorder()
    res = simulate_mujoco(
        robot, T=0.3, tau_max=[0.0, 0.0], sensor=SensorModel("encoder", counts_per_rev=(4096.0,)), estimator=est
    )
    told = np.array([c[1] for c in est.calls[1:]])
    held = np.clip(res.tau[:-1], -5.0, 5.0)
    assert np.any(np.abs(res.tau[:-1]) > 5.0)  # the plant did clip
    assert np.max(np.abs(told - held)) <= 1e-12 * 5.0, np.max(np.abs(told - held))


def _reduced_encoder_run(estimator):
    """3 s of the paper's arm (designed W, started on the reference) with q from a 16-bit
    encoder only; max |e| over the last 1.5 s and the torque chatter."""
    from derive.studies.encoder import chatter, run_encoder

    case = Case.paper(2)
    q0, qd0 = (np.asarray(v, float).reshape(2) for v in case.reference(0.0)[:2])
    res = run_encoder(
        RobotSpec.paper(),
        W=[34.93, 215.58],
        counts_per_rev=None if estimator == "ideal" else 65536.0,
        estimator=None if estimator in ("ideal", "none") else estimator,
        T=3.0,
        case=case,
        q0=q0,
        qd0=qd0,
    )
    e, _ = res.errors(case)
    return np.max(np.abs(e[res.t >= 1.5]), axis=0), chatter(res), res


def test_encoder_only_mujoco_loop_reduced():
    """The generated eso of the controller's library, 16-bit encoder angles only, on MuJoCo:
    within 1e-2 rad (about 4x the benchmark's 10 s figure, 2.7e-3) and torque chatter within
    2x the ideal-sensor loop's; differencing the same angles misses the bound (so it can fail)."""
    _, ideal_chatter, _ = _reduced_encoder_run("ideal")
    e, ch, res = _reduced_encoder_run("eso")
    assert res.meta["estimator"].startswith("eso") and "estimator" in res.meta["acceleration"]
    assert np.all(e <= 1e-2), e
    assert np.all(ch <= 2.0 * ideal_chatter), (ch, ideal_chatter)
    e_diff, _, _ = _reduced_encoder_run("none")
    assert np.any(e_diff > 1e-2), e_diff


def test_cli_encoder_takes_the_sensors_table(tmp_path):
    """simulate --engine mujoco --sensor encoder without counts, delay or estimator options runs
    what the robot file's [sensors] says (counts, delay, estimator and its gains): the CSV equals
    the engine's run with those settings given explicitly."""
    import dataclasses

    from derive.model.robotfile import dump_robot
    from derive.model.sensors import SensorSpec
    from derive.sim.mujoco import simulate_mujoco
    from derive.sim.reference import SimResult

    base = RobotSpec.paper()
    robot = dataclasses.replace(
        base,
        sensors=SensorSpec(
            counts_per_rev=(4096.0, 8192.0), delay_samples=1, estimator="eso", gains=(70.0, 60.0), lead=0.5
        ),
    )
    path, out = tmp_path / "arm.toml", tmp_path / "run.csv"
    path.write_text(dump_robot(robot))
    assert (
        main(
            [
                "simulate",
                "--robot",
                str(path),
                "--engine",
                "mujoco",
                "--sensor",
                "encoder",
                "--T",
                "0.3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    got = SimResult.from_csv(out)
    ref = simulate_mujoco(
        load_robot(path),
        T=0.3,
        sensor=SensorModel("encoder", counts_per_rev=(4096.0, 8192.0), delay=1),
        estimator={"method": "eso", "omega": [70.0, 60.0], "use_model": 2, "model_q": [1.0, 1.0], "lead": 0.5},
    )
    assert np.array_equal(got.q, ref.q) and np.array_equal(got.tau, ref.tau)
    # the options override the table: no estimator is differencing, which differs
    assert (
        main(
            [
                "simulate",
                "--robot",
                str(path),
                "--engine",
                "mujoco",
                "--sensor",
                "encoder",
                "--estimator",
                "none",
                "--T",
                "0.3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert not np.array_equal(SimResult.from_csv(out).tau, ref.tau)


@pytest.mark.parametrize(
    "command, extra",
    [
        ("simulate", ["--counts-per-rev", "0"]),
        ("simulate", ["--counts-per-rev", "-4096"]),
        ("simulate", ["--counts-per-rev", "4096", "--estimator", "kalman"]),
        ("simulate", ["--counts-per-rev", "4096", "--delay", "-1"]),
        ("montecarlo", ["--counts-per-rev", "0"]),
        ("montecarlo", ["--counts-per-rev", "4096", "--estimator", "kalman"]),
        ("montecarlo", ["--counts-per-rev", "4096", "--delay", "-2"]),
        ("compare", ["--counts-per-rev", "-1"]),
        ("compare", ["--counts-per-rev", "4096", "--estimator", "levant"]),
    ],
)
def test_cli_encoder_bad_input_is_one_line(tmp_path, capsys, command, extra):
    out = tmp_path / ("run.csv" if command == "simulate" else "report")
    args = [command, "--engine", "mujoco", "--sensor", "encoder", *extra, "--out", str(out)]
    args += ["--T", "0.05"] if command != "compare" else []
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("smcgen: error:"), err
    assert not out.exists()


def test_montecarlo_encoder_only_runs_each_sample_through_the_estimator():
    """montecarlo(engine="mujoco", encoder=...) runs every sampled plant from 16-bit angles
    through a fresh C estimator: its rows equal batch_metrics of run_encoder on that plant and
    disturbance, run by itself; and they differ from the differencing study's rows."""
    import dataclasses

    from derive.sim.mujoco import batch_metrics
    from derive.studies.design import UncertaintyBox
    from derive.studies.encoder import run_encoder
    from derive.studies.montecarlo import DisturbanceBox, montecarlo, sample_runs

    base = RobotSpec.paper()
    robot = dataclasses.replace(base, controller=dataclasses.replace(base.controller, W=(34.93, 215.58)))
    box = UncertaintyBox(robot.nominal, rel={"m": 0.2, "I": 0.2}, abs={})
    dist = DisturbanceBox(d_max=0.2)
    enc = {"counts_per_rev": 65536.0, "estimator": "eso"}
    mc = montecarlo(robot, box, dist, 2, 5, engine="mujoco", encoder=enc)
    assert "encoder" in mc["summary"]["sensor"]
    diff = montecarlo(robot, box, dist, 2, 5, engine="mujoco", encoder={**enc, "estimator": None})
    for s, row, drow in zip(sample_runs(box, dist, 2, 5), mc["rows"], diff["rows"]):
        case = s.case(Case.paper(2))
        ref = batch_metrics(
            run_encoder(dataclasses.replace(robot, actual=s.plant), counts_per_rev=65536.0, estimator="eso", case=case),
            case,
        )
        assert row["status"] == 0 and np.array_equal(row["ss_e"], ref["ss_e"]), (row, ref)
        assert np.all(row["ss_e"] < 0.1 * drow["ss_e"]), (row["ss_e"], drow["ss_e"])


@pytest.mark.parametrize("seed", [0, 1])
def test_a_urdf_plant_gets_the_rotor_inertia_mujocos_reader_drops(tmp_path, seed):
    """MuJoCo's URDF reader ignores Drake's transmission tags.  The engine loads a URDF plant
    with MuJoCo's own parser and adds, per joint, the armature gear_ratio^2 rotor_inertia that
    import-urdf reads (one reader): MuJoCo's H(q) and bias then equal smcgen's of the imported
    [actual] to 1e-12, damping and frictionloss are the file's fv and fc as MuJoCo read them, and
    one line names what was added.  Loaded raw, the plant has no armature, which is named in one
    warning line per term."""
    import warnings

    from derive.model.urdf import urdf_to_toml
    from derive.sim.mujoco import plant_model

    urdf = REPO / "robots" / "geared_3link.urdf"
    f = tmp_path / "g3.toml"
    f.write_text(urdf_to_toml(urdf))  # the chain as imported, without the design
    robot = load_robot(f)
    ch = robot.actual
    assert all(a > 0 for a in ch.armature)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # completed: nothing is missing
        pl = plant_model(robot, urdf)
    m = pl.model
    np.testing.assert_array_equal(m.dof_armature[pl.dadr], ch.armature)
    np.testing.assert_array_equal(m.dof_damping[pl.dadr], ch.fv)
    np.testing.assert_array_equal(m.dof_frictionloss[pl.dadr], ch.fc)
    assert [t for _, t, _ in pl.added] == ["armature"] * 3
    line = pl.completed()
    assert "armature" in line and "--plant-raw" in line and "\n" not in line
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    for _ in range(3):
        q, qd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        d.qpos[pl.qadr], d.qvel[pl.dadr] = q, qd
        mujoco.mj_forward(m, d)
        H, bias = smcgen_H_bias(ch, q, qd)
        np.testing.assert_allclose(full_M(m, d), H, rtol=1e-12, atol=1e-12 * np.abs(H).max())
        np.testing.assert_allclose(d.qfrc_bias[pl.dadr], bias, rtol=1e-12, atol=1e-12 * np.abs(bias).max())
    with pytest.warns(UserWarning, match=r"no armature on joint\(s\) 1, 2, 3") as rec:
        raw = plant_model(robot, urdf, raw=True)
    assert not any("no fv" in str(w.message) or "no fc" in str(w.message) for w in rec)
    assert not raw.added and raw.completed() is None and not any(raw.model.dof_armature)
    for name in ("body_mass", "body_inertia", "body_ipos", "body_pos", "jnt_axis", "jnt_range", "dof_damping"):
        assert np.array_equal(getattr(m, name), getattr(raw.model, name)), name  # nothing MuJoCo read changed
    assert np.array_equal(m.dof_frictionloss, raw.model.dof_frictionloss)
    assert np.array_equal(m.opt.gravity, raw.model.opt.gravity)
    exported = plant_model(robot)
    assert np.allclose(exported.model.dof_armature[exported.dadr], ch.armature, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_geared_arm_tracks_in_mujoco_loading_its_urdf(tmp_path, capsys):
    """Issue 24's target: the 3-link geared arm imported from its URDF and designed with the
    defaults, nominal = actual, no disturbance: dsmc and computed torque track to steady max
    |e| <= 5e-3 rad on MuJoCo loading the URDF itself (completed with its rotor inertia); the
    CLI says what it added and gives the same run, and --plant-raw (no rotor inertia) is another
    arm, which misses."""
    import dataclasses
    import re

    from derive.sim.mujoco import simulate_mujoco

    urdf = REPO / "robots" / "geared_3link.urdf"
    toml = tmp_path / "g3.toml"
    assert main(["import-urdf", str(urdf), "--out", str(toml)]) == 0
    robot = load_robot(toml)
    case = Case.from_dict(robot.case, 3).with_disturbance(0.0)
    worst = {}
    for law in ("dsmc", "ct"):
        r = dataclasses.replace(robot, controller=dataclasses.replace(robot.controller, law=law))
        res = simulate_mujoco(r, plant=urdf, T=10.0, case=case)
        worst[law] = _steady(res, case)
    assert max(worst["dsmc"]) <= 5e-3 and max(worst["ct"]) <= 5e-3, worst
    capsys.readouterr()
    quiet = tmp_path / "quiet.toml"  # the same file with no disturbance, as a user would edit it
    quiet.write_text(re.sub(r"(?m)^D = .*$", "D = [0.0, 0.0, 0.0]", toml.read_text()))
    out = tmp_path / "run.csv"
    args = ["simulate", "--robot", str(quiet), "--engine", "mujoco", "--plant", str(urdf), "--law", "ct"]

    def steady_from_csv():
        e = np.loadtxt(out, delimiter=",", skiprows=1)
        return np.abs(e[:, 1:4] - e[:, -6:-3])[e[:, 0] >= 5.0].max(axis=0)

    assert main(args + ["--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "added from the file" in text and "armature joint1 0.05, joint2 0.03, joint3 0.0045" in text, text
    np.testing.assert_allclose(steady_from_csv(), worst["ct"], rtol=1e-9)
    assert main(args + ["--plant-raw", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "added from the file" not in cap.out and "no armature on joint(s) 1, 2, 3" in cap.err
    assert steady_from_csv().max() > 5e-3  # without its rotor inertia MuJoCo simulates another arm


@pytest.mark.slow
def test_imported_double_pendulum_tracks_in_mujoco_loading_its_own_urdf(tmp_path):
    """Issue 19's target: example-robot-data's double pendulum (a file of the same structure and
    name, tests/data) imports without hand edits, and with the gains import chose tracks in
    MuJoCo -- MuJoCo loading the URDF itself, not smcgen's export -- to steady max |e| <= 2e-3
    rad, also with the last link 20 % heavier and a 0.02 N m disturbance."""
    import re

    from derive.sim.mujoco import simulate_mujoco

    urdf = REPO / "tests" / "data" / "double_pendulum_simple.urdf"
    toml = tmp_path / "dp.toml"
    assert main(["import-urdf", str(urdf), "--out", str(toml)]) == 0
    robot = load_robot(toml)
    text = urdf.read_text()
    head, tail = text.split('<link name="link2"', 1)
    heavy = tmp_path / "heavy.urdf"
    heavy.write_text(head + '<link name="link2"' + re.sub(r'<mass value="0.1"', '<mass value="0.12"', tail, count=1))
    base = Case.from_dict(robot.case, 2)
    for plant, D in ((urdf, base.D), (heavy, (0.02, 0.02))):
        case = Case(c=base.c, a=base.a, omega=base.omega, D=D, omega_d=base.omega_d)
        res = simulate_mujoco(robot, plant=str(plant), T=8.0, case=case)
        e, _ = res.errors(case)
        assert np.abs(e[res.t >= 4.0]).max() <= 2e-3, (plant.name, np.abs(e[res.t >= 4.0]).max(axis=0))


def test_paper_report_encoder_rows():
    """The paper report's encoder-only rows (smcgen paper --encoder) are the MuJoCo engine's runs:
    a 16-bit row equals run_encoder's figures, the table names every row per joint, and the
    ideal row's chatter ratio is 1 (0.6 s: a reduced run)."""
    from derive.studies.encoder import run_encoder, steady_max_error
    from derive.studies.report import _encoder_markdown, encoder_rows

    robot = RobotSpec.paper()
    case = Case.paper(2)
    W = [34.93, 215.6]
    rows = encoder_rows(robot, W, case, T=0.6)
    assert [r["sensing"] for r in rows] == ["ideal sensors"] + ["encoder, eso", "encoder, differencing"] * 2
    assert rows[0]["chatter_over_ideal"] == [1.0, 1.0]
    ref = run_encoder(robot, W=W, counts_per_rev=[65536.0] * 2, estimator="eso", T=0.6, case=case)
    assert rows[1]["steady_max_abs_e_rad"] == steady_max_error(ref, case).tolist()
    md = "\n".join(_encoder_markdown(rows, 2, W))
    assert md.count("| encoder, eso |") == 4 and md.count("| ideal sensors |") == 2
