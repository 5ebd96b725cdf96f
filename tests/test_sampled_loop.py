"""Encoder-only closed loops on the built-in engines (docs/estimator.md, derive.sim.sampled_loop).

* the paper's arm with the designed W and q from a 16-bit encoder alone tracks within a
  generous bound on the python engine (numpy step, numpy estimator reference, RK4 plant) and on
  the C engine (the generated smcN_step and smcN_estimate, the same plant); differencing the
  same angles misses it (so the bound can fail);
* the two engines see the same quantised angles and agree to 1e-9 rad, over n, estimators,
  models and delays: the numpy references against the generated C inside the closed loop;
* the CLI's ``simulate --engine python|c --sensor encoder`` takes the robot file's [sensors]
  table (its CSV equals the loop's run with those settings given explicitly); bad input is one
  line, exit 2, nothing written.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from derive.cli import main
from derive.model.robotfile import dump_robot, load_robot
from derive.model.sensors import SensorSpec
from derive.model.spec import RobotSpec
from derive.sim.reference import Case, SimResult
from derive.sim.sampled_loop import simulate_sampled
from derive.sim.sensors import SensorModel
from derive.studies.encoder import estimator_fields

W_DESIGNED = [34.93, 215.58]


def _paper_run(engine: str, estimator="eso", T: float = 3.0):
    """T s of the paper's arm from the reference, q from a 16-bit encoder; max |e| over t >= T / 2."""
    robot = RobotSpec.paper()
    case = Case.paper(2)
    q0, qd0 = (np.asarray(v, float).reshape(2) for v in case.reference(0.0)[:2])
    fields = None if estimator is None else estimator_fields(estimator, 65536.0, robot.controller.alpha, 1000.0)
    res = simulate_sampled(
        robot,
        engine,
        W=W_DESIGNED,
        T=T,
        case=case,
        q0=q0,
        qd0=qd0,
        sensor=SensorModel("encoder", counts_per_rev=(65536.0,)),
        estimator=fields,
    )
    e, _ = res.errors(case)
    return np.max(np.abs(e[res.t >= T / 2]), axis=0), res


def test_encoder_only_python_and_c_engines_track_and_agree():
    e_py, py = _paper_run("python")
    e_c, c = _paper_run("c")
    assert "numpy reference" in py.meta["estimator"] and "smc2_estimate" in c.meta["estimator"]
    assert np.all(e_py <= 1e-2) and np.all(e_c <= 1e-2), (e_py, e_c)
    # the same quantised angles reach both controllers: the loops agree to round-off
    assert np.max(np.abs(py.q - c.q)) <= 1e-9, np.max(np.abs(py.q - c.q))
    assert np.max(np.abs(py.tau - c.tau)) <= 1e-7 * np.max(np.abs(c.tau)), np.max(np.abs(py.tau - c.tau))
    assert np.array_equal(py.meta["q_measured"], c.meta["q_measured"])
    e_diff, _ = _paper_run("c", estimator=None)
    assert np.any(e_diff > 1e-2), e_diff


@pytest.mark.parametrize(
    "n, seed, method, use_model, delay",
    [(1, 0, "eso", 1, 0), (1, 1, "red", 0, 1), (3, 2, "eso", 2, 1), (3, 3, "red", 1, 0), (2, 4, "eso", 0, 2)],
)
def test_python_engine_matches_c_engine(n, seed, method, use_model, delay):
    """Random gains and starts on the default robot of n links (a 12-bit encoder, law dsmc):
    the numpy step and estimator references close the same loop as the generated C."""
    from derive.codegen.config import default_robot

    rng = np.random.default_rng(seed)
    robot = default_robot(n)
    case = Case.paper(n)
    gain = rng.uniform(40.0, 120.0, n) if method == "eso" else rng.uniform(20.0, 80.0, n)
    fields = {
        "method": method,
        ("omega" if method == "eso" else "lipschitz"): list(gain),
        "use_model": use_model,
        "model_q": list(rng.uniform(0.5, 1.5, n)),
        "lead": float(rng.uniform(0.0, 1.0)),
    }
    kw = dict(
        W=list(rng.uniform(5.0, 50.0, n)),
        T=0.3,
        case=case,
        q0=list(rng.uniform(-0.3, 0.3, n)),
        sensor=SensorModel("encoder", counts_per_rev=(4096.0,), delay=delay),
    )
    py = simulate_sampled(robot, "python", estimator=dict(fields), **kw)
    c = simulate_sampled(robot, "c", estimator=dict(fields), **kw)
    assert np.max(np.abs(py.q - c.q)) <= 1e-9, np.max(np.abs(py.q - c.q))
    assert np.max(np.abs(py.z - c.z)) <= 1e-9 * max(1.0, np.max(np.abs(c.z))), np.max(np.abs(py.z - c.z))
    assert np.max(np.abs(py.tau - c.tau)) <= 1e-7 * max(1.0, np.max(np.abs(c.tau)))
    assert np.any(py.z != 0.0)  # the switching state moved: the comparison covers it


@pytest.mark.parametrize("engine", ["python", "c"])
def test_cli_takes_the_sensors_table(tmp_path, engine):
    base = RobotSpec.paper()
    robot = dataclasses.replace(
        base,
        sensors=SensorSpec(
            counts_per_rev=(4096.0, 8192.0), delay_samples=1, estimator="eso", gains=(70.0, 60.0), lead=0.5
        ),
    )
    path, out = tmp_path / "arm.toml", tmp_path / "run.csv"
    path.write_text(dump_robot(robot))
    args = ["simulate", "--robot", str(path), "--engine", engine, "--sensor", "encoder", "--T", "0.3"]
    log = tmp_path / "log.csv"
    assert main(args + ["--out", str(out), "--log", str(log)]) == 0
    got = SimResult.from_csv(out)
    ref = simulate_sampled(
        load_robot(path),
        engine,
        T=0.3,
        sensor=SensorModel("encoder", counts_per_rev=(4096.0, 8192.0), delay=1),
        estimator={"method": "eso", "omega": [70.0, 60.0], "use_model": 2, "model_q": [1.0, 1.0], "lead": 0.5},
    )
    assert np.array_equal(got.q, ref.q) and np.array_equal(got.tau, ref.tau)
    # the log holds what the encoder reported, one sample late (the table's delay), and the torque
    rows = np.loadtxt(log, delimiter=",", skiprows=1)
    steps = 2.0 * np.pi / np.array([4096.0, 8192.0])
    seen = np.vstack([np.floor(ref.q[:1] / steps), np.floor(ref.q[:-1] / steps)]) * steps
    assert np.allclose(rows[:, 1:3], seen, rtol=0.0, atol=1e-12) and np.array_equal(rows[:, 3:], ref.tau)
    # --estimator none is differencing: another run
    out2 = tmp_path / "diff.csv"
    assert main(args + ["--estimator", "none", "--out", str(out2)]) == 0
    assert not np.array_equal(SimResult.from_csv(out2).tau, got.tau)


@pytest.mark.parametrize(
    "engine, extra, what",
    [
        ("python", [], "--counts-per-rev"),  # the paper's robot file has no [sensors] table
        ("c", ["--counts-per-rev", "0"], "resolution"),
        ("python", ["--counts-per-rev", "4096", "--estimator", "kalman"], "kalman"),
        ("c", ["--counts-per-rev", "4096", "--delay", "-1"], "--delay"),
        ("c", ["--counts-per-rev", "4096", "--precision", "float"], "float"),
        ("python", ["--counts-per-rev", "4096", "--plant", "x.xml"], "--plant"),
        ("python", ["--counts-per-rev", "4096", "--law", "smc-sat"], "smc-sat"),
        ("c", ["--counts-per-rev", "4096", "--law", "adaptive"], "adaptive"),
    ],
)
def test_cli_bad_input_is_one_line(tmp_path, capsys, engine, extra, what):
    out = tmp_path / "run.csv"
    args = ["simulate", "--engine", engine, "--sensor", "encoder", *extra, "--T", "0.05", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("smcgen: error:") and what in err[0], err
    assert not out.exists()


def test_options_without_the_encoder_are_refused(tmp_path, capsys):
    out = tmp_path / "run.csv"
    for extra in (["--estimator", "eso"], ["--sensor", "ideal"], ["--delay", "1"]):
        assert main(["simulate", "--engine", "python", *extra, "--T", "0.05", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--engine mujoco" in err[0], err
    assert not out.exists()


@pytest.mark.mujoco
def test_c_engine_loop_is_the_mujoco_loop_with_another_plant():
    """The C engine's sampled loop and the MuJoCo engine's run the same controller, estimator and
    sensor through one loop: on the exported [actual] chain (MuJoCo's RK4, one sub-step) and on
    the numpy RK4 of that chain they agree to 1e-9 rad with a 16-bit encoder and one sample of delay."""
    from derive.sim.mujoco import simulate_mujoco

    robot = RobotSpec.paper()
    fields = estimator_fields("eso", 65536.0, robot.controller.alpha, 1000.0, 1)
    kw = dict(W=W_DESIGNED, T=1.0, sensor=SensorModel("encoder", counts_per_rev=(65536.0,), delay=1))
    mj = simulate_mujoco(robot, estimator=dict(fields), **kw)
    c = simulate_sampled(robot, "c", estimator=dict(fields), **kw)
    assert np.max(np.abs(mj.q - c.q)) <= 1e-9, np.max(np.abs(mj.q - c.q))
    assert np.max(np.abs(mj.tau - c.tau)) <= 1e-7 * np.max(np.abs(c.tau))
