"""Encoder-only closed loops: the generated controller step fed by the generated state estimator.

There is no closed loop of its own here: :func:`run_encoder` runs the MuJoCo engine
(:func:`derive.sim.mujoco.simulate_mujoco`, the plant that matters; or the python and C
engines' sampled loop, :func:`derive.sim.sampled_loop.simulate_sampled`) with an encoder sensor
(:class:`derive.sim.sensors.SensorModel`: q quantised to its counts, ``delay`` samples old)
and the generated C estimator of the controller's own library (``smcN_estimate``), told the
torque the plant got over the last sample.  ``counts_per_rev=None`` is the ideal-sensor loop
(exact q, q' and the plant's q'' at the sample under the held torque); ``estimator=None``
with an encoder is plain backward differencing.  :func:`estimator_fields` turns an estimator
name, the encoder and the closed loop into the C estimator's fields (design's gain rule,
:func:`design_estimator`, or a ``[sensors]`` table's gains); :func:`steady_max_error` and
:func:`chatter` are the benchmark's figures of a run.  ``smcgen simulate --engine mujoco
--sensor encoder``, ``smcgen sampled`` (its encoder-only row), ``smcgen montecarlo --sensor
encoder`` and benchmarks/bench_estimator.py all run through here or the engine directly.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..model.sensors import DEFAULT_ESTIMATOR, SensorSpec
from ..sim.reference import Case, SimResult

__all__ = [
    "run_encoder",
    "encoder_sensor",
    "estimator_fields",
    "steady_max_error",
    "chatter",
    "design_estimator",
    "OMEGA_16BIT",
]


def encoder_sensor(counts_per_rev, delay: int = 0):
    """The MuJoCo engine's sensor model of an incremental encoder (``None``: the ideal sensor)."""
    from ..sim.sensors import SensorModel

    if counts_per_rev is None:
        return SensorModel(delay=int(delay))
    cpr = tuple(float(c) for c in np.atleast_1d(np.asarray(counts_per_rev, dtype=float)))
    return SensorModel("encoder", counts_per_rev=cpr, delay=int(delay))


def estimator_fields(
    name: str,
    counts_per_rev,
    alpha,
    rate_hz: float = 1000.0,
    delay: int = 0,
    table: SensorSpec | None = None,
    **overrides,
) -> dict:
    """The generated C estimator's fields (``lib.estimator(**fields)`` less the chain and the
    resolution, which the engine adds) for estimator ``name`` on these encoders: the gains of
    ``table`` (a ``[sensors]`` table) when it names the same estimator, else design's rule for
    these counts, this rate and the closed loop's ``alpha``; ``use_model`` and ``lead`` from the
    table (defaults otherwise); ``overrides`` (``omega=...``, ``use_model=0``) last."""
    n = len(np.atleast_1d(alpha))
    counts = tuple(float(c) for c in np.broadcast_to(np.asarray(counts_per_rev, dtype=float), (n,)))
    spec = SensorSpec(counts_per_rev=counts, rate_hz=float(rate_hz), delay_samples=int(delay), estimator=name)
    if table is not None:
        spec = dataclasses.replace(
            spec,
            use_model=table.use_model,
            model_q=table.model_q,
            lead=table.lead,
            gains=table.gains if table.estimator == name else None,
        )
    if "use_model" in overrides:
        um = overrides["use_model"]
        um = um if isinstance(um, (bool, str)) else {0: False, 1: True, 2: "constant"}[int(um)]
        spec = dataclasses.replace(spec, use_model=um)
    if spec.gains is None:
        spec, _ = design_estimator(spec, alpha)
    fields = {
        "method": name,
        ("omega" if name == "eso" else "lipschitz"): list(spec.gains),
        "use_model": spec.use_model_code,
        "model_q": list(spec.model_angles(n)),
        "lead": spec.lead,
    }
    fields.update(overrides)
    fields["use_model"] = spec.use_model_code  # the C field's code for True, False, "constant"
    return fields


def run_encoder(
    robot,
    W=None,
    counts_per_rev=65536.0,
    delay: int = 0,
    estimator: Any = DEFAULT_ESTIMATOR,
    T: float = 10.0,
    dt: float = 1e-3,
    case: Case | None = None,
    engine: str = "mujoco",
    **kw,
) -> SimResult:
    """One encoder-only run on the MuJoCo engine (or ``engine="python"`` / ``"c"``: the same
    sampled loop on the RK4 of the ``[actual]`` chain, :func:`derive.sim.sampled_loop.simulate_sampled`).

    Parameters
    ----------
    robot : RobotSpec
        Nominal model in the controller and the estimator; its ``[actual]`` chain (or ``plant=``
        in ``kw``) is MuJoCo's plant.
    counts_per_rev : float, sequence or None
        Encoder counts per revolution (one for all joints or one each); None: the ideal sensor.
    estimator : str, dict, object or None
        A name (``"eso"``, ``"red"``: :func:`estimator_fields` with design's gains), the C
        estimator's fields, an object with ``reset()``/``estimate(...)``, or None (differencing
        with an encoder, exact signals with the ideal sensor).
    kw
        Passed to :func:`derive.sim.mujoco.simulate_mujoco` (``plant``, ``substeps``, ``q0``, ...).
    """
    if isinstance(estimator, str):
        alpha = kw.get("alpha", robot.controller.alpha)
        estimator = estimator_fields(estimator, counts_per_rev, alpha, 1.0 / dt, delay)
    if counts_per_rev is None:
        estimator = None
    sensor = encoder_sensor(counts_per_rev, delay)
    if engine != "mujoco":
        from ..sim.sampled_loop import simulate_sampled

        return simulate_sampled(robot, engine, W=W, dt=dt, T=T, case=case, sensor=sensor, estimator=estimator, **kw)
    from ..sim.mujoco import simulate_mujoco

    return simulate_mujoco(robot, W=W, dt=dt, T=T, case=case, sensor=sensor, estimator=estimator, **kw)


def _second_half(res: SimResult) -> int:
    return len(res.t) // 2


def steady_max_error(res: SimResult, case: Case | None = None) -> np.ndarray:
    """max |e| per joint over the second half of the run (the benchmark's steady state)."""
    e, _ = res.errors(case or Case.paper(res.q.shape[1]))
    return np.max(np.abs(e[_second_half(res) :]), axis=0)


def chatter(res: SimResult) -> np.ndarray:
    """RMS of the torque change per sample, per joint, over the second half of the run."""
    return np.sqrt(np.mean(np.diff(res.tau[_second_half(res) :], axis=0) ** 2, axis=0))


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
    poles stay near 1, where the observer still averages over several counts).  red: L = 50
    (omega / 100)^3 rad/s^3, the same scaling.  Returns (new SensorSpec with ``gains`` set, lines)."""
    counts = np.asarray(sensors.counts_per_rev, dtype=float)
    a_max = float(np.max(alpha))
    lo, hi = 10.0 * a_max, 0.2 * sensors.rate_hz  # 0.2 / dt
    raw = OMEGA_16BIT * (counts / 65536.0) ** 0.25
    omega = np.clip(raw, lo, hi)
    lines = [
        f"estimator '{sensors.estimator}' for {', '.join(f'{c:.0f}' for c in counts)} counts per rev at "
        f"{sensors.rate_hz:g} Hz (delay {sensors.delay_samples} samples):",
        f"  omega = {OMEGA_16BIT:g} rad/s x (counts / 65536)^(1/4) = "
        f"[{', '.join(f'{w:.4g}' for w in raw)}] (noise through the observer ~ omega^2 x a count, "
        "lag ~ 1 / omega^2; 100 rad/s is the benchmark's best at 16 bits on the paper arm)",
    ]
    if np.any(omega != raw):
        lines.append(
            f"  kept within [10 max(alpha), 0.2 / dt] = [{lo:.4g}, {hi:.4g}] rad/s: "
            f"[{', '.join(f'{w:.4g}' for w in omega)}]"
        )
    if sensors.estimator == "eso":
        gains = tuple(float(w) for w in omega)
        lines.append(
            f"  eso gains (omega, rad/s) = [{', '.join(f'{g:.4g}' for g in gains)}], lead {sensors.lead:g} sample(s)"
        )
    else:
        gains = tuple(float(L_AT_OMEGA_16BIT * (w / OMEGA_16BIT) ** 3) for w in omega)
        lines.append(f"  red gains (L = 50 (omega / 100)^3, rad/s^3) = [{', '.join(f'{g:.4g}' for g in gains)}]")
    um = sensors.use_model
    lines.append(
        "  known acceleration: "
        + (
            f"f0 = B0 tau, B0 = H0^-1 at model_q = [{', '.join(f'{x:g}' for x in sensors.model_angles())}] rad "
            '(use_model = "constant": no trigonometry per sample; set model_q inside the arm\'s working region)'
            if um == "constant"
            else "the nominal forward dynamics (use_model = true)"
            if um is True
            else "none, kinematic (use_model = false)"
        )
    )
    if sensors.delay_samples:
        lines.append(
            f"  the {sensors.delay_samples}-sample delay is not compensated: the benchmark's 16-bit "
            "loop with one sample stays within its target (docs/estimator.md)"
        )
    return dataclasses.replace(sensors, gains=gains), lines
