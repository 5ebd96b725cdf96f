"""Encoder-only closed loop: the generated controller step fed by a state estimator.

A small sampled loop around a library from :func:`derive.load_library`: at each sample the
encoder reads the plant's angles quantised to its counts (``delay`` samples old), the
estimator turns them and the torque held over the last sample into q, q', q'', the generated
``smcN_step`` computes the torque, which the plant (the library's own forward dynamics of the
actual chain plus the case's disturbance) integrates with RK4 sub-steps under a zero-order
hold.  ``estimator=None`` is the ideal-sensor loop: exact q and q', and q'' the plant's
acceleration just before the sample (with the torque held over the last sample).

The MuJoCo engine of ``smcgen simulate`` takes the same estimator objects (``reset()``,
``estimate(q_meas, tau_applied, dt)``); this loop is what the benchmark and the tests use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sim.reference import Case

__all__ = ["EncoderRun", "run_encoder_loop", "quantise", "design_estimator", "OMEGA_16BIT"]


def quantise(q, resolution) -> np.ndarray:
    """An incremental encoder's angle: the count below q (floor) times the resolution."""
    r = np.asarray(resolution, dtype=float)
    return np.floor(np.asarray(q, dtype=float) / r) * r


@dataclass
class EncoderRun:
    """One run: times, true angles, torques, and the summary figures."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    e: np.ndarray

    def steady_max_error(self) -> np.ndarray:
        """max |e| per joint over the second half of the run."""
        k = len(self.t) // 2
        return np.max(np.abs(self.e[k:]), axis=0)

    def chatter(self) -> np.ndarray:
        """RMS of the torque change per sample, per joint, over the second half."""
        k = len(self.t) // 2
        return np.sqrt(np.mean(np.diff(self.tau[k:], axis=0) ** 2, axis=0))


def run_encoder_loop(lib, params, plant, case: Case | None = None, estimator=None, bits: float = 16,
                     delay: int = 0, T: float = 10.0, dt: float = 1e-3, substeps: int = 4,
                     start_on_reference: bool = False) -> EncoderRun:
    """Run the sampled loop.

    Parameters
    ----------
    lib : derive.codegen.clib.Library
        The generated library (its controller and forward dynamics).
    params : smcN_params
        The controller's parameters (``lib.params(...)``).
    plant : PlanarChain
        The actual plant.
    case : Case, optional
        Reference and disturbance (the paper's by default).
    estimator : object or None
        ``reset()`` and ``estimate(q_meas, tau_applied, dt) -> (q, qd, qdd)``; None: ideal sensors.
    bits : float
        Encoder resolution, 2 pi / 2**bits rad per count.
    delay : int
        Samples between reading the encoder and the controller using it.
    start_on_reference : bool
        Start at q_d(0), q_d'(0) (no transient) instead of at rest at q = 0 (the paper's runs).
    """
    n = lib.n
    case = case or Case.paper(n)
    ctl = lib.controller(params)
    chain = lib.chain(plant)
    res = 2 * math.pi / 2.0 ** bits
    N = int(round(T / dt))
    h = dt / substeps
    q, qd = np.zeros(n), np.zeros(n)  # at rest at q = 0, as the paper's runs
    if start_on_reference:
        q, qd = (np.asarray(v, dtype=float).reshape(n).copy() for v in case.reference(0.0)[:2])
    tau = np.zeros(n)
    hist = [quantise(q, res)] * (delay + 1)
    if estimator is not None:
        estimator.reset()
    ts, qs, taus, es = [], [], [], []

    def acc(qq, vv, t):
        return lib.forward_dynamics(chain, qq, vv, tau + np.asarray(case.disturbance(t), float).reshape(n))

    for k in range(N):
        t = k * dt
        qr, qrd, qrdd = (np.asarray(v, dtype=float).reshape(n) for v in case.reference(t))
        if estimator is None:
            qh, qdh, qddh = q, qd, acc(q, qd, t)
        else:
            hist.append(quantise(q, res))
            y = hist[-1 - delay]
            hist = hist[-(delay + 1):]
            qh, qdh, qddh = estimator.estimate(y, tau, dt)
        tau = ctl.step(qh, qdh, qddh, qr, qrd, qrdd, dt)
        ts.append(t)
        qs.append(q.copy())
        taus.append(tau.copy())
        es.append(q - qr)
        for j in range(substeps):  # RK4 under the held torque
            s = t + j * h
            k1q, k1v = qd, acc(q, qd, s)
            k2q, k2v = qd + h / 2 * k1v, acc(q + h / 2 * k1q, qd + h / 2 * k1v, s + h / 2)
            k3q, k3v = qd + h / 2 * k2v, acc(q + h / 2 * k2q, qd + h / 2 * k2v, s + h / 2)
            k4q, k4v = qd + h * k3v, acc(q + h * k3q, qd + h * k3v, s + h)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return EncoderRun(np.array(ts), np.array(qs), np.array(taus), np.array(es))


#: the eso's bandwidth at 16-bit encoders and 1 kHz that the benchmark found best on the paper's
#: arm (benchmarks/bench_estimator.py; docs/estimator.md)
OMEGA_16BIT = 100.0
#: the red's L at that bandwidth (L scales as omega^3: the differentiator's gains are L^(1/3), L^(2/3), L)
L_AT_OMEGA_16BIT = 50.0


def design_estimator(sensors, alpha) -> tuple:
    """The estimator's gains for ``sensors`` (a :class:`~derive.model.sensors.SensorSpec`) and a
    closed loop of error dynamics ``alpha`` (rad/s per joint), with the reasons as lines.

    eso: quantisation noise reaches q'' through the observer about as omega^2 times a count,
    while the lag of the estimate costs about as 1/omega^2, so the best omega grows as
    counts^(1/4): omega = 100 rad/s x (counts / 65536)^(1/4), the benchmark's best at 16 bits
    (and its best at 12 bits, 50 rad/s, is what the rule gives); kept within [10 max(alpha),
    0.2 rate] (faster than the error dynamics it serves; omega dt <= 0.2, so that the discrete
    poles stay near 1, where the observer still averages over several counts).  red: L = 50 (omega / 100)^3 rad/s^3, the same scaling.  Returns
    (new SensorSpec with ``gains`` set, lines)."""
    import dataclasses

    counts = np.asarray(sensors.counts_per_rev, dtype=float)
    a_max = float(np.max(alpha))
    lo, hi = 10.0 * a_max, 0.2 * sensors.rate_hz  # 0.2 / dt
    raw = OMEGA_16BIT * (counts / 65536.0) ** 0.25
    omega = np.clip(raw, lo, hi)
    lines = [f"estimator '{sensors.estimator}' for {', '.join(f'{c:.0f}' for c in counts)} counts per rev at "
             f"{sensors.rate_hz:g} Hz (delay {sensors.delay_samples} samples):",
             f"  omega = {OMEGA_16BIT:g} rad/s x (counts / 65536)^(1/4) = "
             f"[{', '.join(f'{w:.4g}' for w in raw)}] (noise through the observer ~ omega^2 x a count, "
             "lag ~ 1 / omega^2; 100 rad/s is the benchmark's best at 16 bits on the paper arm)"]
    if np.any(omega != raw):
        lines.append(f"  kept within [10 max(alpha), 0.2 / dt] = [{lo:.4g}, {hi:.4g}] rad/s: "
                     f"[{', '.join(f'{w:.4g}' for w in omega)}]")
    if sensors.estimator == "eso":
        gains = tuple(float(w) for w in omega)
        lines.append(f"  eso gains (omega, rad/s) = [{', '.join(f'{g:.4g}' for g in gains)}], lead "
                     f"{sensors.lead:g} sample(s)")
    else:
        gains = tuple(float(L_AT_OMEGA_16BIT * (w / OMEGA_16BIT) ** 3) for w in omega)
        lines.append(f"  red gains (L = 50 (omega / 100)^3, rad/s^3) = [{', '.join(f'{g:.4g}' for g in gains)}]")
    if sensors.delay_samples:
        lines.append(f"  the {sensors.delay_samples}-sample delay is not compensated: the benchmark's 16-bit "
                     "loop with one sample stays within its target (docs/estimator.md)")
    return dataclasses.replace(sensors, gains=gains), lines
