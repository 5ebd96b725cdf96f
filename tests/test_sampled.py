"""The sampled controller (the firmware's view) against an independent Python loop."""

from __future__ import annotations

import math

import numpy as np

from derive import RobotSpec, derive_dynamics
from derive.sim.reference import Case
from derive.studies.sampled import Sensor, simulate_sampled


def _python_sampled(nom, act, alpha, W, fs, fc, T, substeps, case):
    """The same sampled loop written from the equations (lyapunov reading, clean sensor)."""
    n = nom.n
    model = derive_dynamics(n)
    m0, ma = model.numeric(nom), model.numeric(act)
    alpha = np.asarray(alpha, float)
    Kp, Kv = alpha**2, 2 * alpha
    Ts = 1.0 / fs
    h = Ts / substeps
    a = 1.0 - math.exp(-2 * math.pi * fc * Ts)
    q, qd, z, acc = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    qd_prev = None
    rows = []
    for k in range(int(round(T * fs)) + 1):
        t = k * Ts
        qr, qrd, qrdd = case.reference(t)
        if qd_prev is not None:
            acc = acc + a * ((qd - qd_prev) / Ts - acc)
        qd_prev = qd.copy()
        e, ed = q - qr, qd - qrd
        H0 = m0.H(q)
        tau = H0 @ (qrdd - Kv * ed - Kp * e - z) + m0.M(q, qd) @ qd + m0.G(q)
        S = (acc - qrdd) + Kv * ed + Kp * e
        rows.append((t, q.copy(), tau.copy()))
        z = z + Ts * np.sign(S) * W

        def f(tt, qq, vv, tau=tau):
            return vv, ma.forward_dynamics(qq, vv, tau + case.disturbance(tt))

        for m in range(substeps):
            t1 = t + m * h
            k1 = f(t1, q, qd)
            k2 = f(t1 + h / 2, q + h / 2 * k1[0], qd + h / 2 * k1[1])
            k3 = f(t1 + h / 2, q + h / 2 * k2[0], qd + h / 2 * k2[1])
            k4 = f(t1 + h, q + h * k3[0], qd + h * k3[1])
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            qd = qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return rows


def test_sampled_c_matches_python_loop():
    robot = RobotSpec.paper()
    W = [10.0, 40.0]
    case = Case.paper(2)
    c = simulate_sampled(robot, W, 1000.0, 50.0, Sensor("clean"), T=0.3, substeps=10)
    py = _python_sampled(robot.nominal, robot.actual, [2, 2], np.array(W), 1000.0, 50.0, 0.3, 10, case)
    assert len(c.t) == len(py)
    dq = max(np.abs(c.q[k] - py[k][1]).max() for k in range(len(py)))
    dtau = max(np.abs(c.tau[k] - py[k][2]).max() for k in range(len(py)))
    assert dq < 1e-9 and dtau < 1e-7, (dq, dtau)


def test_noise_is_seeded_and_sampling_approaches_the_ideal_loop():
    robot = RobotSpec.paper()
    W = [34.9, 215.6]
    enc = Sensor("enc", noise_qd=1e-3, quant_q=2 * math.pi / 2**16, quant_qd=1e-4)
    a = simulate_sampled(robot, W, 1000.0, 50.0, enc, T=2.0, seed=3)
    b = simulate_sampled(robot, W, 1000.0, 50.0, enc, T=2.0, seed=3)
    c = simulate_sampled(robot, W, 1000.0, 50.0, enc, T=2.0, seed=4)
    assert np.array_equal(a.tau, b.tau) and not np.array_equal(a.tau, c.tau)
    case = Case.paper(2)
    errs = []
    for fs in (250.0, 1000.0, 5000.0):
        r = simulate_sampled(robot, W, fs, 0.0, Sensor("clean"), T=10.0)
        e, _ = r.errors(case)
        errs.append(np.abs(e[r.t >= 5.0]).max())
    assert errs[0] > errs[1] > errs[2]
