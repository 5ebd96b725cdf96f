"""The generated state estimator (smcN_estimate) against its numpy reference, its bad-input
statuses with the state kept, the [sensors] table, and a reduced encoder-only closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import (
    SMC_E_DT,
    SMC_E_INPUT,
    SMC_E_JUMP,
    SMC_E_NULL,
    SMC_E_PARAM,
    SMC_E_STATE,
    make_random_chain,
    raw,
    run,
)
from derive import PlanarChain, SmcError
from derive.sim.estimator import reference_estimator

METHODS = ("eso", "red")


def _signal(rng, n, N, dt, res):
    """Quantised smooth angles and random torques for N samples."""
    t = np.arange(N) * dt
    f = rng.uniform(0.5, 3.0, n)
    a = rng.uniform(0.2, 1.0, n)
    y = np.floor((a * np.sin(np.outer(t, f) + rng.uniform(0, 3, n))) / res) * res
    tau = rng.normal(size=(N, n))
    return y, tau


def _run_pair(lib, ref, y, tau, dt, bandwidth):
    """max |C - reference| of q, q', q'' over the run, each relative to its scale: the larger of
    1, the output's largest value over the run, and bandwidth^i max |q| -- what the observer's
    gain from an angle to the i-th derivative (about bandwidth^i) makes of the rounding of q
    (q'' = 6 omega^2 r + ... in the eso: the last bits of q are amplified by that much in both)."""
    A = [[], [], []]
    B = [[], [], []]
    for k in range(len(y)):
        a = lib.estimate(y[k], tau[k], dt)
        b = ref.estimate(y[k], tau[k], dt)
        for i in range(3):
            A[i].append(a[i])
            B[i].append(b[i])
    A, B = [np.array(v) for v in A], [np.array(v) for v in B]
    qmax = float(np.max(np.abs(B[0])))
    return np.array(
        [
            float(np.max(np.abs(A[i] - B[i]))) / max(1.0, float(np.max(np.abs(B[i]))), bandwidth**i * qmax)
            for i in range(3)
        ]
    )


@pytest.mark.parametrize("n, seed", [(1, 0), (2, 0), (2, 1), (3, 0), (6, 0)])
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("use_model", [1, 0, 2])
def test_c_matches_reference_double(smc, n, seed, method, use_model):
    """q, q', q'' of 200 samples agree with the numpy reference to 1e-12 (relative to the
    scale of _run_pair), on a random nominal chain, random gains, angles and torques; with
    use_model 2 also random angles of the constant model (B0: the C's jacobian of its
    articulated-body program against numpy's inverse of the dense H)."""
    lib = smc.lib(n, "double").lib
    rng = np.random.default_rng(1000 * seed + 100 * n + 7 * use_model + METHODS.index(method))
    nominal = make_random_chain(rng, n)
    gain = rng.uniform(50, 200, n) if method == "eso" else rng.uniform(100, 2000, n)
    dt, res = 1e-3, 2 * math.pi / 2**16
    mq = rng.uniform(-3, 3, n)
    est = lib.estimator(method=method, use_model=use_model, model=nominal, omega=gain, lipschitz=gain, model_q=mq)
    ref = reference_estimator(method, nominal, gain, use_model, model_q=mq)
    y, tau = _signal(rng, n, 200, dt, res)
    bw = float(np.max(gain)) if method == "eso" else float(np.max(gain)) ** (1 / 3)
    err = _run_pair(est, ref, y, tau, dt, bw)
    assert np.all(err <= 1e-12), f"relative errors (q, qd, qdd) {err}"
    # reset restarts both
    est.reset()
    ref.reset()
    err = _run_pair(est, ref, y[:20], tau[:20], dt, bw)
    assert np.all(err <= 1e-12), err


@pytest.mark.parametrize("method", METHODS)
def test_c_matches_reference_float(smc, method):
    """The float build follows the double reference over 1 s of 16-bit samples: q within a few
    counts, q' within 2e-2 rad/s, q'' within 2 % of its range plus 1 rad/s^2."""
    lib = smc.lib(2, "float").lib
    rng = np.random.default_rng(5)
    nominal = PlanarChain.paper_nominal()
    dt, res = 1e-3, 2 * math.pi / 2**16
    gain = 100.0 if method == "eso" else 500.0
    est = lib.estimator(method=method, model=nominal, omega=gain, lipschitz=gain)
    assert est.lib.estimator_params().use_model == 2  # the default: the constant model at 1 rad
    ref = reference_estimator(method, nominal, gain, "constant")
    y, tau = _signal(rng, 2, 1000, dt, res)
    y = y.astype(np.float32).astype(float)
    tau = tau.astype(np.float32).astype(float)
    worst = np.zeros(3)
    span = 0.0
    for k in range(len(y)):
        a = est.estimate(y[k], tau[k], dt)
        b = ref.estimate(y[k], tau[k], dt)
        span = max(span, float(np.max(np.abs(b[2]))))
        worst = np.maximum(worst, [float(np.max(np.abs(a[i] - b[i]))) for i in range(3)])
    assert worst[0] <= 4 * res and worst[1] <= 2e-2 and worst[2] <= 0.02 * span + 1.0, (worst, span)


def _fresh(lib, **kw):
    est = lib.estimator(**kw)
    est.estimate([0.1, 0.2], [0.0, 0.0], 1e-3)
    est.estimate([0.1001, 0.2], [0.1, 0.0], 1e-3)
    return est


def _unchanged_but_status(before: bytes, est) -> bool:
    t = type(est.est)
    off = t.status.offset
    after = raw(est.est)
    return before[:off] == after[:off] and before[off + 4 :] == after[off + 4 :]


@pytest.mark.parametrize("method", METHODS)
def test_bad_input_keeps_state(smc, method):
    """NaN/inf angle or torque, dt <= 0 or NaN, a jump beyond qd_max dt + one count, NULL
    pointers: the status code, the estimator and the input struct left as they were."""
    L = smc.lib(2, "double")
    lib, t = L.lib, L.t
    res = 2 * math.pi / 2**16
    est = _fresh(lib, method=method, qd_max=[5.0, 5.0], resolution=[res, res])
    fn = lib.fn("estimate")
    R2 = t.real * 2
    cases = [
        ([math.nan, 0.2], [0, 0], 1e-3, SMC_E_INPUT),
        ([0.1, math.inf], [0, 0], 1e-3, SMC_E_INPUT),
        ([0.1, 0.2], [math.nan, 0], 1e-3, SMC_E_INPUT),
        ([0.1, 0.2], [0, 0], 0.0, SMC_E_DT),
        ([0.1, 0.2], [0, 0], -1e-3, SMC_E_DT),
        ([0.1, 0.2], [0, 0], math.nan, SMC_E_DT),
        ([0.1001 + 5e-3 + 2 * res, 0.2], [0, 0], 1e-3, SMC_E_JUMP),
        ([0.1001, 0.2 - 5e-3 - 2 * res], [0, 0], 1e-3, SMC_E_JUMP),
    ]
    for q, tau, dt, code in cases:
        inp = t.input()
        inp.q[:] = [7.0, 7.0]
        before, before_in = raw(est.est), raw(inp)
        st = fn(est.est, R2(*q), R2(*tau), dt, inp)
        assert st == code, (q, tau, dt, st)
        assert est.status == code
        assert _unchanged_but_status(before, est) and raw(inp) == before_in
    # within the limit it is accepted
    est.estimate([0.1001 + 5e-3, 0.2], [0, 0], 1e-3)
    before = raw(est.est)
    assert fn(est.est, None, R2(0, 0), 1e-3, t.input()) == SMC_E_NULL
    assert fn(est.est, R2(0, 0), R2(0, 0), 1e-3, None) == SMC_E_NULL
    assert _unchanged_but_status(before, est)
    assert fn(None, R2(0, 0), R2(0, 0), 1e-3, t.input()) == SMC_E_NULL


def test_unset_and_bad_params(smc):
    """An estimator never set up: SMC_E_STATE from estimate and reset; setup refuses an unknown
    method, use_model not 0/1/2, model_q not finite, the method's gain <= 0, negative or NaN arrays, a bad chain."""
    L = smc.lib(2, "double")
    lib, t = L.lib, L.t
    est = t.estimator()
    before = raw(est)
    R2 = t.real * 2
    assert lib.fn("estimate")(est, R2(0.1, 0.2), R2(0, 0), 1e-3, t.input()) == SMC_E_STATE
    assert lib.fn("estimator_reset")(est) == SMC_E_STATE
    assert est.status == SMC_E_STATE
    est.status = 0
    assert raw(est) == before
    good = lib.estimator()
    for fields in (
        {"method": 7},
        {"method": -1},
        {"use_model": 3},
        {"use_model": -1},
        {"model_q": math.nan},
        {"method": "eso", "omega": 0.0},
        {"method": "red", "lipschitz": -1.0},
        {"resolution": math.nan},
        {"qd_max": -1.0},
        {"omega": math.inf},
        {"mass": -1.0},
    ):
        mass = fields.pop("mass", None)
        p = lib.estimator_params(**fields)
        if mass is not None:
            p.model.m[1] = mass
        b = raw(good.est)
        with pytest.raises(SmcError) as exc:
            good.setup(p)
        assert exc.value.code == SMC_E_PARAM, fields
        assert _unchanged_but_status(b, good)
    # the red method ignores omega, eso ignores lipschitz (but both must be finite, >= 0)
    lib.estimator(method="red", omega=0.0)
    lib.estimator(method="eso", lipschitz=0.0)


def test_defaults_from_sensors_table(tmp_path):
    """generate writes a [sensors] table into ESTIMATOR_PARAMS_DEFAULT: the method, the gains,
    one count per joint and the [limits] velocity as the jump check's speed limit."""
    from derive import load_library
    from derive.codegen.config import GenerateConfig
    from derive.codegen.render import generate
    from derive.model.robotfile import load_robot

    robot = tmp_path / "arm.toml"
    robot.write_text(
        "name = 'arm1'\n[nominal]\nl = [1.0]\nm = [1.0]\nlc = [0.5]\nI = [0.1]\ng = 9.81\n"
        "[limits]\nvelocity = [3.0]\n"
        "[sensors]\ncounts_per_rev = 4096\nrate_hz = 500\nestimator = 'red'\ngains = [321.0]\n"
        "use_model = false\n"
    )
    spec = load_robot(robot)
    lib = load_library(generate(GenerateConfig(1, spec, laws=("dsmc",), readings=("lyapunov",)), tmp_path / "g"))
    p = lib.estimator_params()
    assert (p.method, p.use_model) == (1, 0)
    assert list(p.lipschitz) == [321.0] and list(p.qd_max) == [3.0]
    assert list(p.resolution) == [2 * math.pi / 4096]


_ARM2 = (
    "name = 'arm2'\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, 1.0]\nlc = [0.5, 0.5]\nI = [0.1, 0.1]\ng = 9.81\n[sensors]\n"
)


@pytest.mark.parametrize(
    "body, what",
    [
        ("counts_per_rev = 0", "counts_per_rev"),
        ("counts_per_rev = [4096, -1]", "counts_per_rev"),
        ("counts_per_rev = 4096\nestimator = 'kalman'", "estimator"),
        ("counts_per_rev = 4096\ndelay_samples = 1.5", "delay_samples"),
        ("counts_per_rev = 4096\ndelay_samples = -1", "delay_samples"),
        ("counts_per_rev = 4096\nrate_hz = 0", "rate_hz"),
        ("rate_hz = 1000", "counts_per_rev"),
        ("counts_per_rev = 4096\nspeed = 1", "speed"),
        ("counts_per_rev = 4096\nuse_model = 'fast'", "use_model"),
        ("counts_per_rev = 4096\nmodel_q = [1.0, 2.0, 3.0]", "model_q"),
        ("counts_per_rev = 4096\nmodel_q = 'up'", "model_q"),
    ],
)
def test_sensors_table_refused(tmp_path, body, what):
    """A bad [sensors] table: one line naming the file, the line of the key and the key."""
    from derive.model.robotfile import load_robot
    from derive.model.validate import RobotError

    robot = tmp_path / "arm.toml"
    robot.write_text(_ARM2 + body + "\n")
    with pytest.raises(RobotError) as exc:
        load_robot(robot)
    msg = str(exc.value)
    assert "\n" not in msg and what in msg and "[sensors]" in msg and msg.startswith(f"{robot}:"), msg


def test_sensors_table_refused_cli(tmp_path):
    """The command line: that line on stderr, exit 2, nothing written."""
    import sys

    robot = tmp_path / "arm.toml"
    robot.write_text(_ARM2 + "counts_per_rev = 4096\nestimator = 'kalman'\n")
    out = tmp_path / "out"
    proc = run([sys.executable, "-m", "derive.cli", "generate", "--robot", robot, "--out", out])
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "estimator" in lines[0], proc.stderr
    assert not out.exists()


def test_estimators_compiled_in(tmp_path):
    """generate --estimators eso: the red method is refused (SMC_E_PARAM), the eso runs;
    --estimators none: no estimator API in the library."""
    from derive import load_library
    from derive.codegen.config import GenerateConfig, default_robot
    from derive.codegen.render import generate

    eso = load_library(
        generate(
            GenerateConfig(1, default_robot(1), laws=("dsmc",), readings=("lyapunov",), estimators=("eso",)),
            tmp_path / "eso",
        )
    )
    with pytest.raises(SmcError) as exc:
        eso.estimator(method="red")
    assert exc.value.code == SMC_E_PARAM
    q, qd, qdd = eso.estimator(method="eso").estimate([0.5], [0.0], 1e-3)
    assert q[0] == 0.5 and qd[0] == 0.0
    none = load_library(
        generate(
            GenerateConfig(1, default_robot(1), laws=("dsmc",), readings=("lyapunov",), estimators=()),
            tmp_path / "none",
        )
    )
    assert not none.has_estimator and not hasattr(none.c, "smc1_estimate")


@pytest.mark.parametrize(
    "bits, rate, alpha, omega",
    [
        (16, 1000.0, 2.0, 100.0),
        (12, 1000.0, 2.0, 50.0),
        (20, 1000.0, 2.0, 200.0),
        (16, 250.0, 2.0, 50.0),
        (8, 1000.0, 4.0, 40.0),
    ],
)
def test_design_rule_and_round_trip(tmp_path, bits, rate, alpha, omega):
    """design's eso gain: 100 rad/s x (counts / 2^16)^(1/4), within [10 max(alpha), 0.2 rate];
    the red's L = 50 (omega / 100)^3; the [sensors] table it writes reads back the same."""
    import dataclasses

    from derive.model.robotfile import dump_robot, load_robot
    from derive.model.sensors import SensorSpec
    from derive.model.spec import RobotSpec
    from derive.studies.encoder import design_estimator

    s = SensorSpec(counts_per_rev=(2.0**bits,) * 2, rate_hz=rate)
    eso, why = design_estimator(s, [alpha, 1.0])
    assert eso.gains == pytest.approx((omega, omega), rel=1e-12) and why
    red, _ = design_estimator(dataclasses.replace(s, estimator="red"), [alpha, 1.0])
    assert red.gains == pytest.approx((50 * (omega / 100) ** 3,) * 2, rel=1e-12)
    robot = dataclasses.replace(RobotSpec.paper(), sensors=eso)
    path = tmp_path / "r.toml"
    path.write_text(dump_robot(robot))
    assert load_robot(path).sensors == eso


def test_measurement_in_place(smc):
    """q_meas may be in->q: the estimate in place equals the one from a separate array."""
    L = smc.lib(2, "double")
    lib, t = L.lib, L.t
    a, b = lib.estimator(), lib.estimator()
    fn = lib.fn("estimate")
    rng = np.random.default_rng(3)
    for _ in range(30):
        q = rng.uniform(-1e-3, 1e-3, 2) + 0.3
        tau = rng.normal(size=2)
        ia, ib = t.input(), t.input()
        ib.q[:] = q.tolist()
        assert fn(a.est, t.vec(q), t.vec(tau), 1e-3, ia) == 0
        assert fn(b.est, ib.q, t.vec(tau), 1e-3, ib) == 0
        assert raw(ia) == raw(ib) and raw(a.est) == raw(b.est)
