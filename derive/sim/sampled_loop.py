r"""The sampled closed loop every engine shares: sensor, controller step, plant under a held torque.

One loop (:func:`run_loop`) for the MuJoCo engine (:mod:`derive.sim.mujoco`, the plant MuJoCo's
simulation) and the encoder-only runs of the python and C engines (``smcgen simulate --engine
python|c --sensor encoder``, :func:`simulate_sampled`: the plant :class:`Rk4Plant`, classic
RK4 on the actual chain's forward dynamics).  At every sample ``t_k = t0 + k dt``:

1. the plant's q (and q', q'' for an exact signal) go through the sensor model
   (:class:`derive.sim.sensors.Measurement`: encoder counts, delay; differences or the
   estimator, told the torque the plant got over the last sample);
2. the controller step computes tau[k] from them and the reference at t_k; its switching state
   advances by one Euler step of dt (``smcN_step``'s semantics);
3. the plant integrates over the sample with tau[k] held (zero-order hold), in ``substeps``
   steps, the case's disturbance held over each sub-step at its midpoint.

The plant is the only difference between the engines' loops; the controller and the estimator
are the generated C (``--engine c``, ``--engine mujoco``: :func:`derive.load_library`) or their
numpy references (``--engine python``: :class:`NumpyStep` and
:func:`derive.sim.estimator.reference_estimator`).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.joint_terms import FRICTION_COMPENSATION, FRICTION_WIDTH

__all__ = ["Rk4Plant", "NumpyStep", "run_loop", "simulate_sampled", "LoopError"]


class LoopError(RuntimeError):
    """The sampled loop cannot go on (a controller status, a diverged plant): one line."""


class Rk4Plant:
    r"""The actual chain as a sampled loop's plant: :math:`\ddot q = H^{-1}(\tau + d - M\dot q - G
    - \text{friction})` (the numpy model of :mod:`derive.model.dynamics`), classic RK4 with the
    torque and the disturbance held over each step."""

    def __init__(self, actual: PlanarChain, q0, qd0):
        self.n = actual.n
        self.model = derive_dynamics(self.n).numeric(actual)
        self.q = np.array(q0, dtype=float)
        self.qd = np.array(qd0, dtype=float)
        self.qdd = np.zeros(self.n)
        self._tau = np.zeros(self.n)
        self._d = np.zeros(self.n)

    def describe(self) -> str:
        return "the robot file's [actual] chain, classic RK4 of its forward dynamics (numpy)"

    def _acc(self, q, qd, u):
        return self.model.forward_dynamics(q, qd, u)

    def forward(self) -> None:
        """q'' at the sample under the torque and disturbance last held (the exact signal)."""
        self.qdd = self._acc(self.q, self.qd, self._tau + self._d)

    def state(self):
        return self.q, self.qd, self.qdd

    def advance(self, tau, dists, h: float) -> np.ndarray:
        """Integrate over one sample with ``tau`` held, one RK4 step of ``h`` per row of
        ``dists``; returns the torque the plant got (``tau``: no motor limits here)."""
        q, qd = self.q, self.qd
        for d in dists:
            u = tau + d
            a1 = self._acc(q, qd, u)
            q2, v2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
            a2 = self._acc(q2, v2, u)
            q3, v3 = q + 0.5 * h * v2, qd + 0.5 * h * a2
            a3 = self._acc(q3, v3, u)
            q4, v4 = q + h * v3, qd + h * a3
            a4 = self._acc(q4, v4, u)
            q = q + h / 6.0 * (qd + 2.0 * v2 + 2.0 * v3 + v4)
            qd = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            self._d = d
        self.q, self.qd = q, qd
        self._tau = np.array(tau, dtype=float)
        return self._tau

    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.qd)) and np.all(np.isfinite(self.q)))


class NumpyStep:
    r"""The numpy reference of ``smcN_step`` for ``law`` dsmc (every switching reading) and ct:
    from the measured q, q', q'' and the reference (``inp``: q, qd, qdd, q_ref, qd_ref,
    qdd_ref, blocks of n), with the switching state z of the last call::

        tau_u = H0 (q_d'' - Kv e' - Kp e) + M0 q' + G0 + friction_0 + tau_sw,  tau_sw = -H0 z (lyapunov) or -z
        S = (q'' - q_d'') + Kv e' + Kp e,   z <- clip(z + dt zdot(sgn S), -z_max, z_max)

    with zdot zeroed while a joint saturates when ``freeze``; writes ``out`` (z_next, s,
    tau_sw, tau_unsat, tau) and ``tau`` and returns 0.  Independent of the generated C (the
    sympy model's numeric H, M, G)."""

    LAWS = ("dsmc", "ct")

    def __init__(
        self,
        nominal: PlanarChain,
        alpha,
        W,
        switching: str,
        law: str,
        dt: float,
        tau_max=None,
        z_max=None,
        freeze: bool = False,
        friction: str = FRICTION_COMPENSATION,
    ):
        if law not in self.LAWS:
            raise LoopError(
                f"the python engine's sampled loop runs law {' or '.join(self.LAWS)}, not {law!r} "
                "(--engine c or mujoco run every law)"
            )
        n = nominal.n
        self.n, self.law, self.reading, self.dt = n, law, switching, float(dt)
        self.nom = derive_dynamics(n).numeric(nominal)
        alpha = np.asarray(alpha, dtype=float)
        self.kp, self.kv = alpha * alpha, 2.0 * alpha
        self.W = np.asarray(W if W is not None else np.zeros(n), dtype=float)
        self.tmax = np.full(n, np.inf) if tau_max is None else np.where(np.asarray(tau_max, float) > 0, tau_max, np.inf)
        self.zmax = np.full(n, np.inf) if z_max is None else np.where(np.asarray(z_max, float) > 0, z_max, np.inf)
        self.freeze, self.ff_ref = bool(freeze), friction == "reference"
        self.z = np.zeros(n)
        self.inp = np.zeros(6 * n)
        self.out = np.zeros(5 * n)
        self.tau = np.zeros(n)

    def __call__(self) -> int:
        n = self.n
        q, qd, qdd, qr, qrd, qrdd = (self.inp[i * n : (i + 1) * n] for i in range(6))
        e, ed = q - qr, qd - qrd
        H0, M0, G0 = self.nom.hmg(q, qd)
        tau_eq = H0 @ (qrdd - self.kv * ed - self.kp * e) + M0 @ qd + G0
        if self.nom.has_joint_terms:
            tau_eq = tau_eq + self.nom.friction(qrd if self.ff_ref else qd, FRICTION_WIDTH)
        z = self.z
        if self.law == "ct":
            tau_sw, zdot = np.zeros(n), np.zeros(n)
        else:
            tau_sw = -(H0 @ z) if self.reading == "lyapunov" else -z
        tau_u = tau_eq + tau_sw
        tau = np.clip(tau_u, -self.tmax, self.tmax)
        S = (qdd - qrdd) + self.kv * ed + self.kp * e
        if self.law != "ct":
            sg = np.sign(S)
            if self.reading == "lyapunov":
                zdot = sg * self.W
            elif self.reading == "step3":
                zdot = H0 @ (sg * self.W)
            else:  # paper-literal
                zdot = sg * (H0 @ self.W)
            if self.freeze and np.any(np.abs(tau_u) > self.tmax):
                zdot = np.zeros(n)
        z_next = np.clip(z + self.dt * zdot, -self.zmax, self.zmax)
        self.z = z_next
        self.out[:] = np.concatenate((z_next, S, tau_sw, tau_u, tau))
        self.tau[:] = tau
        return 0


def run_loop(
    plant: Any,
    step: Callable[[], int],
    inp: np.ndarray,
    out: np.ndarray,
    tau: np.ndarray,
    meas: Any,
    ref: np.ndarray,
    dist: np.ndarray,
    substeps: int,
    h: float,
    exact: bool,
    fail: Callable[[int, int], Exception],
):
    """The shared loop (module docstring).  ``plant``: ``forward()``, ``state() -> (q, q', q'')``,
    ``advance(tau, dist_rows, h) -> tau_applied``, ``finite()``; ``step()`` reads ``inp`` (q,
    q', q'', the reference: 6 blocks of n) and writes ``out`` (z_next, s, tau_sw, tau_unsat,
    tau) and ``tau``, returning a status (``fail(k, status)`` is raised on a nonzero one);
    ``meas`` the sensor's :class:`~derive.sim.sensors.Measurement`; ``ref`` the reference rows
    (N + 1, 3n); ``dist`` the disturbance at the sub-step midpoints (N substeps, n).
    Returns ``(Q, QD, QM, OUT, k_last)``, the plant's true q, q', the measured q and the step's
    outputs per sample."""
    n = tau.shape[0]
    N = ref.shape[0] - 1
    Q, QD, QM, OUT = np.empty((N + 1, n)), np.empty((N + 1, n)), np.empty((N + 1, n)), np.empty((N + 1, 5 * n))
    in_q, in_qd, in_qdd, in_ref = inp[:n], inp[n : 2 * n], inp[2 * n : 3 * n], inp[3 * n :]
    tau_held = np.zeros(n)
    m = meas.model
    # the ideal sensor without delay or noise hands the plant's arrays straight to the controller
    fast = exact and m.kind == "ideal" and not m.delay and not meas.noisy
    k = 0
    for k in range(N + 1):
        if exact and k:
            plant.forward()
        q_true, qd_true, qdd_true = plant.state()
        Q[k] = q_true
        QD[k] = qd_true
        if fast:  # (QM = Q after the loop)
            in_q[:] = q_true
            in_qd[:] = qd_true
            in_qdd[:] = qdd_true
        else:
            qm, qdm, qddm = meas.read(q_true, tau_held, qd_true, qdd_true)
            QM[k] = meas.q_meas
            in_q[:] = qm
            in_qd[:] = qdm
            in_qdd[:] = qddm
        in_ref[:] = ref[k]
        st = step()
        if st:
            raise fail(k, st)
        OUT[k] = out
        if k == N:
            break
        tau_held[:] = plant.advance(tau, dist[k * substeps : (k + 1) * substeps], h)
        if not plant.finite():
            break
    if fast:
        QM[:] = Q
    return Q, QD, QM, OUT, k


def loop_settings(robot, error: type, alpha, W, switching, law, tau_max, z_max, freeze, substeps, dt, T):
    """``(alpha, W, switching, law, tau_max, z_max, freeze)`` of a sampled run: each as given, else
    the robot file's ``[controller]``; raises ``error`` (one line) on a bad ``substeps``, ``dt`` or
    ``T``.  The one reading of these for every engine of the loop (built-in and MuJoCo)."""
    ctl = robot.controller
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise error(f"--substeps must be a whole number >= 1, got {substeps!r}")
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(T) and T >= 0):
        raise error(f"dt must be > 0 and T >= 0, got dt = {dt!r}, T = {T!r}")
    return (
        np.asarray(ctl.alpha if alpha is None else alpha, float),
        np.asarray(ctl.W if W is None else W, float),
        switching or ctl.switching,
        law or ctl.law,
        ctl.tau_max if tau_max is None else tau_max,
        ctl.z_max if z_max is None else z_max,
        ctl.freeze_on_saturation if freeze is None else freeze,
    )


def simulate_sampled(
    robot,
    engine: str = "python",
    alpha=None,
    W=None,
    switching: str | None = None,
    dt: float = 1e-3,
    T: float = 10.0,
    t0: float = 0.0,
    case=None,
    q0=None,
    qd0=None,
    law: str | None = None,
    c=None,
    phi=None,
    tau_max=None,
    z_max=None,
    freeze: bool | None = None,
    substeps: int = 1,
    sensor=None,
    estimator: Any = None,
    k1=None,
    k3=None,
):
    """The sampled loop (module docstring) on the :class:`Rk4Plant` of the robot's ``[actual]``
    chain: ``engine="python"`` with :class:`NumpyStep` and the estimators' numpy references,
    ``engine="c"`` with the generated controller and estimator of the C engine's library (the
    MuJoCo engine's, :func:`derive.sim.mujoco.c_step`, :func:`derive.sim.mujoco.c_estimator`).

    ``estimator``: a mapping of the C estimator's fields (``method``, ``omega`` or
    ``lipschitz``, ``use_model``, ``model_q``, ``lead``: :func:`derive.studies.encoder.estimator_fields`),
    an object with ``reset()`` / ``estimate(...)``, or None (differencing).  Returns a
    :class:`~derive.sim.reference.SimResult` with the MuJoCo engine's ``meta`` keys
    (``q_measured``, ``signal``, ``sensor``, ``estimator``, ``acceleration``, ``plant``).

    Raises
    ------
    LoopError
        One line: a law the python engine does not run, a failed step, a diverged plant.
    """
    import time

    from .estimator import reference_estimator
    from .reference import Case, SimResult
    from .sensors import SensorModel

    if engine not in ("python", "c"):
        raise LoopError(f"unknown engine {engine!r} for the sampled loop (python, c)")
    n = robot.n
    ctl = robot.controller
    alpha, W, switching, law, tau_max, z_max, freeze = loop_settings(
        robot, LoopError, alpha, W, switching, law, tau_max, z_max, freeze, substeps, dt, T
    )
    case = case or Case.paper(n)
    sensor = (sensor or SensorModel()).validate(n)
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
    h = dt / substeps
    est_label = None
    if engine == "python":
        ns = NumpyStep(robot.nominal, alpha, W, switching, law, dt, tau_max, z_max, freeze, ctl.friction_compensation)
        step, inp, out, tau = ns, ns.inp, ns.out, ns.tau
        if isinstance(estimator, dict):
            name = estimator["method"]
            gain = estimator["omega" if name == "eso" else "lipschitz"]
            estimator = reference_estimator(
                name,
                robot.nominal,
                gain,
                int(estimator.get("use_model", 1)),
                estimator.get("lead", 1.0),
                estimator.get("model_q"),
            )
            gname, unit = ("omega", "rad/s") if name == "eso" else ("lipschitz", "rad/s^3")
            at = ", ".join(f"{x:g}" for x in np.broadcast_to(np.asarray(estimator.B0_at, float), (n,)))
            model = {0: "kinematic", 1: "model-based", 2: f"constant model B0 at [{at}]"}[estimator.use_model]
            gains = ", ".join(f"{x:g}" for x in estimator.gain)
            est_label = f"{name} ({model}, {gname} = [{gains}] {unit}; the numpy reference derive.sim.estimator)"

        def status(st):
            return str(st)
    else:
        from .mujoco import _engine_library, c_estimator, c_step

        lib = _engine_library(n, ctl.friction_compensation)
        if isinstance(estimator, dict):
            estimator, est_label = c_estimator(lib, robot, sensor, **estimator)
        c_ = ctl.c_eff if c is None else c
        phi_ = ctl.phi_eff if phi is None else phi
        step, inp, out, tau = c_step(lib, robot, alpha, W, switching, law, dt, c_, phi_, tau_max, z_max, freeze, k1, k3)
        status = lib.status_str
    if estimator is not None and est_label is None:
        est_label = type(estimator).__name__
    from .mujoco import _reference_rows

    N = int(round(T / dt))
    tt = t0 + np.arange(N + 1) * dt
    REF, dist = _reference_rows(case, tt, N, n, substeps, t0, h)
    plant = Rk4Plant(robot.actual, q0, qd0)
    meas = sensor.measurement(n, q0, dt, estimator)
    exact = sensor.signal == "exact" and estimator is None
    if exact:
        plant.forward()

    def fail(k, st):
        return LoopError(f"the controller step failed at t = {tt[k]!r} s: status {st}: {status(st)}")

    wall = time.perf_counter()
    Q, QD, QM, OUT, k = run_loop(plant, step, inp, out, tau, meas, REF, dist, substeps, h, exact, fail)
    wall = time.perf_counter() - wall
    if not plant.finite():
        raise LoopError(f"the plant diverged at t = {tt[min(k + 1, N)]:.6g} s: try more --substeps or a smaller --dt")
    Z = np.vstack([np.zeros((1, n)), OUT[:-1, :n]])  # the step at t_k leaves z[k+1]: row k holds z[k]
    meta = {
        "engine": engine,
        "law": law,
        "switching": switching,
        "dt": dt,
        "T": T,
        "t0": t0,
        "N": N,
        "alpha": alpha.tolist(),
        "W": W.tolist(),
        "substeps": int(substeps),
        "plant": plant.describe(),
        "plant_completed": None,
        "q_measured": QM,
        "signal": sensor.describe(estimator, est_label),
        "sensor": sensor.describe_q(),
        "estimator": est_label or "none",
        "acceleration": sensor.acceleration(est_label),
        "wall_seconds": wall,
        "realtime_factor": (N * dt / wall) if wall > 0 else math.inf,
    }
    return SimResult(
        t=tt,
        q=Q,
        qd=QD,
        tau=OUT[:, 4 * n :].copy(),
        tausw=OUT[:, 2 * n : 3 * n].copy(),
        s=OUT[:, n : 2 * n].copy(),
        z=Z,
        meta=meta,
    )
