r"""The MuJoCo engine: the generated C controller closed on MuJoCo's simulation of the plant.

``smcgen simulate --engine mujoco`` (docs/mujoco.md).  MuJoCo is the optional extra
``smcgen[mujoco]``.

Semantics
---------
The controller is the generated library for n links (every chain term a runtime input, the
same generation as the C engine's, :func:`derive.sim.csim.engine_folder`), loaded with
:func:`derive.load_library`, set up with the robot file's nominal model and gains.  At every
sample ``t_k = t0 + k dt``, ``k = 0 .. N``:

1. the plant's joint angles go through the sensor model (:mod:`derive.sim.sensors`: ideal or
   encoder, delay; q' and q'' by backward differences of the measured q, or an estimator);
2. ``smcN_step`` computes tau[k] from them and the reference at t_k (its switching state z
   advances by one Euler step of dt);
3. tau[k] is held for the interval (zero-order hold) while MuJoCo integrates the plant with
   its RK4 integrator in ``substeps`` steps of dt / substeps; the disturbance d(t) of the case
   enters as generalised forces (``qfrc_applied``), held over each sub-step at its midpoint.

The torque reaches the plant through its motors when it has one joint motor per joint
(``ctrl = tau / gear``, so the motor's force range clips it as MuJoCo models it; the exported
model has such motors), and as ``qfrc_applied`` when the plant has no actuators (a URDF).

Row k of the :class:`~derive.sim.reference.SimResult` holds the plant's true q, q' at t_k and
tau[k], tau_sw, S of the step at t_k and the switching state z[k] it started from (the C
engine's sampled mode records the same), so the CSV columns and the tracking summary are those of the other engines.
"""

from __future__ import annotations

import ctypes
import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..model.joint_terms import FRICTION_COMPENSATION
from ..model.mjcf import MjcfError, arm_joints, chain_spec, load_plant, require_mujoco
from ..model.spec import RobotSpec
from ..model.validate import RobotError
from .reference import Case, SimResult
from .sampled_loop import loop_settings, run_loop
from .sensors import SensorModel

__all__ = [
    "simulate_mujoco",
    "c_estimator",
    "MujocoEngineError",
    "plant_model",
    "Plant",
    "DEFAULT_SUBSTEPS",
    "batch_metrics",
    "run_samples",
    "write_log",
]

#: MuJoCo RK4 steps per control sample by default (the torque is held over the sample, so one RK4
#: step of dt integrates the interval; docs/mujoco.md has the measured effect of more)
DEFAULT_SUBSTEPS = 1


class MujocoEngineError(RobotError):
    """The MuJoCo closed loop cannot run (a plant that does not match, a diverged simulation)."""


def _doubles(struct, offset: int, count: int) -> np.ndarray:
    """A float64 numpy view of ``count`` doubles at byte ``offset`` of a ctypes struct."""
    ptr = ctypes.cast(ctypes.addressof(struct) + offset, ctypes.POINTER(ctypes.c_double))
    return np.ctypeslib.as_array(ptr, shape=(count,))


def _engine_library(n: int, friction: str = FRICTION_COMPENSATION):
    from ..codegen.clib import load_library
    from .csim import engine_folder

    return load_library(engine_folder(n, friction))


class Plant:
    """A MuJoCo model as the plant of an n-joint robot: which qpos/qvel/dof entries are the
    robot's joints, and how the torque reaches them."""

    def __init__(self, model, n: int, where: str, names: Sequence[str] | None = None):
        mj = require_mujoco()
        self.model, self.where = model, where
        if model.nu > 0:
            ids, got, _ = arm_joints(model, where)
        else:
            ids = list(range(model.njnt))
            for j in ids:
                if int(model.jnt_type[j]) != int(mj.mjtJoint.mjJNT_HINGE):
                    nm = mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
                    raise MujocoEngineError(
                        f"{where}: joint '{nm}' is not a hinge: the plant must be a chain of hinges"
                    )
            got = [mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, j) or f"#{j}" for j in ids]
            for k in range(1, len(ids)):  # joint k must hang from joint k-1
                b, prev = int(model.jnt_bodyid[ids[k]]), int(model.jnt_bodyid[ids[k - 1]])
                while b not in (0, prev):
                    b = int(model.body_parentid[b])
                if b != prev:
                    raise MujocoEngineError(
                        f"{where}: joint '{got[k]}' does not hang from joint '{got[k - 1]}': the "
                        "plant's joints must be one chain in the robot file's order"
                    )
        if len(ids) != n:
            raise MujocoEngineError(
                f"{where}: the plant has {len(ids)} joints ({', '.join(got)}) but the robot file has n = {n}"
            )
        if names is not None:
            for k, (a, b) in enumerate(zip(got, names)):
                if a != b:
                    raise MujocoEngineError(
                        f"{where}: joint {k + 1} is '{a}' but the robot file's joint {k + 1} is "
                        f"'{b}' (joints = {list(names)})"
                    )
        self.names = got
        self.added: list = []  # (joint, term, value) set on top of MuJoCo's load (a URDF's rotor inertia)
        self.qadr = np.array([model.jnt_qposadr[j] for j in ids])
        self.dadr = np.array([model.jnt_dofadr[j] for j in ids])
        self.direct = bool(
            model.nq == n
            and model.nv == n
            and np.array_equal(self.qadr, np.arange(n))
            and np.array_equal(self.dadr, np.arange(n))
        )
        self.act = None
        if model.nu > 0:
            act = np.empty(n, dtype=int)
            scale = np.empty(n)
            for a in range(model.nu):
                j = int(model.actuator_trnid[a, 0])
                k = ids.index(j) if j in ids else None
                if k is None:
                    continue
                act[k] = a
                gain = float(model.actuator_gainprm[a, 0]) * float(model.actuator_gear[a, 0])
                if (
                    gain == 0.0
                    or int(model.actuator_gaintype[a]) != int(mj.mjtGain.mjGAIN_FIXED)
                    or int(model.actuator_biastype[a]) != int(mj.mjtBias.mjBIAS_NONE)
                    or int(model.actuator_dyntype[a]) != int(mj.mjtDyn.mjDYN_NONE)
                ):
                    raise MujocoEngineError(
                        f"{where}: the actuator of joint '{got[k]}' is not a motor: a torque source is needed"
                    )
                scale[k] = 1.0 / gain
            self.act, self.scale = act, scale
            # a control or force range clips ctrl = tau / gear: the torque limit as MuJoCo models it
            self.direct_act = bool(model.nu == n and np.array_equal(act, np.arange(n)))

    def describe(self) -> str:
        how = "its motors (ctrl = tau / gear)" if self.act is not None else "qfrc_applied"
        return f"{self.where} (joints {', '.join(self.names)}; torque through {how})"

    def completed(self) -> str | None:
        """One line naming the joint terms smcgen set on top of MuJoCo's load (None: none)."""
        if not self.added:
            return None
        by_term: dict = {}
        for joint, term, value in self.added:
            by_term.setdefault(term, []).append(f"{joint} {value!r}")
        what = "; ".join(f"{term} {', '.join(v)}" for term, v in by_term.items())
        return (
            f"{self.where}: MuJoCo's URDF reader leaves out the joint terms the file states in Drake's "
            f"transmission tags; added from the file (as import-urdf reads them, armature = gear_ratio^2 "
            f"rotor_inertia): {what} (--plant-raw: the plant as MuJoCo reads it)"
        )


def plant_model(robot: RobotSpec, plant: str | Path | None = None, raw: bool = False):
    """The MuJoCo plant: ``plant`` (an MJCF or URDF file, loaded by MuJoCo; a URDF completed
    with the joint terms MuJoCo's reader drops unless ``raw``, :func:`derive.model.mjcf.load_plant`)
    or the robot file's ``[actual]`` chain exported (:func:`derive.model.mjcf.chain_spec`).
    Returns a :class:`Plant` (``added``: the terms set on top of MuJoCo's load)."""
    from ..model.mjcf import joint_names

    if plant is not None:
        model, added = load_plant(plant, raw=raw)
        from ..model.safeio import shown_path

        pl = Plant(model, robot.n, shown_path(plant), robot.joints)
        pl.added = added
        _warn_joint_terms(robot, pl)
        return pl
    limits = robot.limits or {}
    s, _ = chain_spec(
        robot.actual, robot.name, joint_names(robot), robot.controller.tau_max, limits.get("lower"), limits.get("upper")
    )
    try:
        model = s.compile()
    except ValueError as exc:
        raise MjcfError(
            f"{robot.source}: MuJoCo refuses the exported [actual] chain: {' '.join(str(exc).split())}"
        ) from None
    return Plant(model, robot.n, f"{robot.source} [actual] exported", None)


def _warn_joint_terms(robot: RobotSpec, pl: "Plant") -> None:
    """One warning line per joint term the robot file's ``[actual]`` has and the plant file lacks
    (MuJoCo's URDF reader does not know Drake's transmission tags, so a URDF's rotor inertia
    reaches smcgen's model but not MuJoCo's plant): the two are then different arms."""
    import warnings

    m = pl.model
    terms = (("armature", m.dof_armature), ("fv", m.dof_damping), ("fc", m.dof_frictionloss))
    for name, arr in terms:
        want = np.asarray(getattr(robot.actual, name), float)
        got = np.asarray(arr, float)[pl.dadr]
        missing = [j + 1 for j in range(robot.n) if want[j] > 0 and got[j] == 0]
        if missing:
            warnings.warn(
                f"{pl.where}: the plant has no {name} on joint(s) {', '.join(map(str, missing))} where "
                f"{robot.source}'s [actual] has {[float(want[j - 1]) for j in missing]}: the plant is another arm "
                "(a URDF's Drake rotor inertia is added unless the plant is loaded raw; an MJCF needs the term on its "
                "joint, or export-mjcf the robot file)",
                stacklevel=2,
            )


def c_estimator(lib, robot: RobotSpec, sensor: SensorModel | None = None, method: str = "eso", **fields):
    """The generated C estimator of ``lib`` (``lib.estimator``, ``smcN_estimate``) for the engine:
    ``method`` and any other ``smcN_estimator_params`` field in ``fields``; the chain defaults to
    the robot's nominal one, ``resolution`` to the encoder's count (2 pi / counts_per_rev) and
    ``qd_max`` to the robot file's ``[limits] velocity`` (0, the jump check off, without one).
    Returns ``(estimator, label)``, the label naming the method and its gains for the summary."""
    from ..codegen.clib import ESTIMATOR_METHODS

    if method not in ESTIMATOR_METHODS:
        raise MujocoEngineError(f"unknown estimator {method!r} (choose from {', '.join(ESTIMATOR_METHODS)}, or none)")
    n = robot.n
    fields.setdefault("model", robot.nominal)
    if sensor is not None and sensor.kind == "encoder" and sensor.counts_per_rev is not None:
        fields.setdefault("resolution", [2.0 * math.pi / c for c in sensor.counts_per_rev])
    vel = (robot.limits or {}).get("velocity")
    if vel is not None and "qd_max" not in fields:
        fields["qd_max"] = [v if math.isfinite(v) else 0.0 for v in np.broadcast_to(np.asarray(vel, float), (n,))]
    p = lib.estimator_params(method=method, **fields)
    est = lib.estimator(p)
    gain_name, unit = ("omega", "rad/s") if method == "eso" else ("lipschitz", "rad/s^3")
    gains = ", ".join(f"{x:g}" for x in getattr(p, gain_name))
    at = ", ".join(f"{x:g}" for x in p.model_q)
    model = {0: "kinematic", 1: "model-based", 2: f"constant model B0 at [{at}]"}.get(int(p.use_model), "?")
    return est, f"{method} ({model}, {gain_name} = [{gains}] {unit}; smc{n}_estimate of the controller's library)"


class _MjPlant:
    """MuJoCo's model and data as the plant of the shared loop (:func:`derive.sim.sampled_loop.run_loop`):
    the torque through the motors (``ctrl = tau / gear``, the torque applied read back from
    ``qfrc_actuator`` after their limits) or as ``qfrc_applied``, the disturbance as
    ``qfrc_applied``; MuJoCo's RK4 of ``model.opt.timestep`` per sub-step."""

    def __init__(self, pl: Plant, model, data):
        mj = require_mujoco()
        self.pl, self.model, self.data = pl, model, data
        self.mj_step, self.mj_forward = mj.mj_step, mj.mj_forward
        self.use_act = pl.act is not None
        self.direct_act = self.use_act and pl.direct_act
        self.direct, self.qadr, self.dadr = pl.direct, pl.qadr, pl.dadr
        n = pl.qadr.shape[0]
        self.q, self.tau_held = np.empty(n), np.zeros(n)
        # the data's arrays once (each attribute access of MjData builds a new view)
        self.qpos, self.qvel, self.qacc = data.qpos, data.qvel, data.qacc
        self.qfrc, self.ctrl, self.qfrc_act = data.qfrc_applied, data.ctrl, data.qfrc_actuator

    def forward(self) -> None:
        self.mj_forward(self.model, self.data)  # qacc at t_k under the torque held over the last interval

    def state(self):
        if self.direct:
            return self.qpos, self.qvel, self.qacc
        np.take(self.qpos, self.qadr, out=self.q)
        return self.q, self.qvel[self.dadr], self.qacc[self.dadr]

    def advance(self, tau, dists, h: float):
        pl, qfrc = self.pl, self.qfrc
        if self.use_act:
            if self.direct_act:
                np.multiply(tau, pl.scale, out=self.ctrl)
            else:
                self.ctrl[pl.act] = tau * pl.scale
        model, data, mj_step = self.model, self.data, self.mj_step
        for row in dists:
            if self.direct:
                if self.use_act:
                    qfrc[:] = row
                else:
                    np.add(tau, row, out=qfrc)
            else:
                qfrc[self.dadr] = row + (0.0 if self.use_act else tau)
            mj_step(model, data)
        if self.use_act:  # the held ctrl through the motors, after their force / control range (constant over the hold)
            np.take(self.qfrc_act, self.dadr, out=self.tau_held)
        else:
            self.tau_held[:] = tau
        return self.tau_held

    def finite(self) -> bool:
        return math.isfinite(self.qvel[0])


def _reference_rows(case: Case, tt, N: int, n: int, substeps: int, t0: float, h: float):
    """The reference rows (N + 1, 3n: q_d, q_d', q_d'') at the samples and the disturbance at
    the sub-step midpoints (N substeps, n)."""
    qr, qrd, qrdd = case.reference(tt)
    REF = np.ascontiguousarray(np.hstack([np.asarray(x, float).reshape(N + 1, n) for x in (qr, qrd, qrdd)]))
    ts = t0 + (np.arange(N * substeps) + 0.5) * h
    dist = np.ascontiguousarray(np.asarray(case.disturbance(ts)).reshape(N * substeps, n)) if N else np.zeros((0, n))
    return REF, dist


def c_step(lib, robot: RobotSpec, alpha, W, switching, law, dt, c, phi, tau_max, z_max, freeze, k1=None, k3=None):
    """The generated controller of ``lib`` as the shared loop's step: set up with the robot's
    nominal chain and these gains; returns ``(step, inp, out, tau)``, ``step()`` calling
    ``smcN_step`` through a bare function pointer on numpy views of its ctypes structs
    (``inp``: q, qd, qdd, q_ref, qd_ref, qdd_ref; ``out``: z, s, tau_sw, tau_unsat, tau)."""
    n = robot.n
    ctl = robot.controller
    zero = np.zeros(n)
    if law == "sta":  # the super-twisting law keeps k3 in kp and k1 in kv (docs/laws.md)
        kp, kv = (
            np.asarray(ctl.k3_eff if k3 is None else k3, float),
            np.asarray(ctl.k1_eff if k1 is None else k1, float),
        )
    else:
        kp, kv = alpha * alpha, 2.0 * alpha
    params = lib.params(
        model=robot.nominal,
        law=law,
        switching=switching,
        kp=kp,
        kv=kv,
        w=W,
        c=c,
        phi=phi,
        tau_max=zero if tau_max is None else tau_max,
        z_max=zero if z_max is None else z_max,
        freeze_on_saturation=int(bool(freeze)),
    )
    controller = lib.controller(params)
    t_ = lib.types
    inp = t_.input()
    cs = controller.ctrl
    # numpy views on the ctypes structs (no allocation in the loop): the input's six arrays and the
    # controller's s, tau_sw, tau_unsat, tau are contiguous in the generated header
    in_all = _doubles(inp, 0, 6 * n)
    Z_OFF = type(cs).z.offset
    if type(cs).tau.offset - Z_OFF != 4 * n * 8 or type(inp).qdd_ref.offset != 5 * n * 8:
        raise MujocoEngineError("internal: the generated structs' layout is not the one the engine reads")
    c_out = _doubles(cs, Z_OFF, 5 * n)  # z, s, tau_sw, tau_unsat, tau
    tau_buf = t_.array()
    tau_np = np.ctypeslib.as_array(tau_buf)
    tau_np[:] = 0.0
    # smcN_step through a bare function pointer with prebuilt arguments: the prototype's per-call
    # argument conversion costs more than the step itself at n = 2 (the types are those of smcN_step)
    fn = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(lib.fn("step"), ctypes.c_void_p).value)
    ctrl_ref, inp_ref = ctypes.byref(cs), ctypes.byref(inp)
    dt_c = ctypes.c_double(dt)

    def step(keep=(controller, inp, tau_buf)) -> int:  # keep: the structs live as long as the step
        return fn(ctrl_ref, inp_ref, dt_c, tau_buf)

    return step, in_all, c_out, tau_np


def simulate_mujoco(
    robot: RobotSpec,
    alpha=None,
    W=None,
    switching: str | None = None,
    dt: float = 1e-3,
    T: float = 10.0,
    t0: float = 0.0,
    case: Case | None = None,
    q0=None,
    qd0=None,
    law: str | None = None,
    c=None,
    phi=None,
    tau_max=None,
    z_max=None,
    freeze: bool | None = None,
    plant: Any = None,
    plant_raw: bool = False,
    substeps: int = DEFAULT_SUBSTEPS,
    sensor: SensorModel | None = None,
    estimator: Any = None,
    k1=None,
    k3=None,
) -> SimResult:
    """Closed loop of the generated C controller on MuJoCo's plant (module docstring).

    Parameters
    ----------
    robot : RobotSpec
        Nominal model and controller settings (alpha, W, ... default to its ``[controller]``);
        its ``[actual]`` chain is the plant unless ``plant`` is given.
    plant : str, Path or Plant, optional
        An MJCF or URDF file MuJoCo loads (its joints must match the robot's: count, chain
        order, and the names of the robot file's ``joints`` when it has them).  A URDF is
        completed with the joint terms MuJoCo's reader drops (the rotor inertia of Drake's
        transmission tags as armature; :func:`derive.model.mjcf.load_plant`).
    plant_raw : bool
        Load a URDF plant exactly as MuJoCo reads it (no completion).
    substeps : int
        MuJoCo RK4 steps per control sample (>= 1).
    sensor : SensorModel, optional
        What the controller sees (default: ideal angles, differenced rates).
    estimator : object or mapping, optional
        Replaces the differencing.  An object with ``reset()`` / ``estimate(q_meas,
        tau_applied, dt) -> (q, qd, qdd)`` (the hook), or a mapping of
        ``smcN_estimator_params`` fields (``method="eso"`` or ``"red"``, ``omega``,
        ``lipschitz``, ``use_model``, ``lead``, ...): the generated C estimator of the engine's
        own library (the controller's), set up with the robot's nominal chain and, for an
        encoder, its resolution (:func:`c_estimator`).  ``tau_applied`` is the torque the plant
        got over the last sample: the step's (saturated) torque as held, after the plant's own
        motor limits (MuJoCo's ``qfrc_actuator``).
    k1, k3 : sequence of float, optional
        Super-twisting gains (``law="sta"``; default the robot file's ``k1_eff``, ``k3_eff``).

    Returns
    -------
    SimResult
        ``meta`` has ``engine = "mujoco"``, ``q_measured`` (the angles the sensor reported at
        the samples, shape (N + 1, n): quantised, delayed; :func:`write_log` writes them with
        the torques as a log ``smcgen identify`` reads), ``signal`` (what the controller saw), ``sensor``,
        ``estimator`` (its name, or ``"none"``), ``acceleration`` (where q'' came from),
        ``plant``, ``substeps`` and the wall time.

    Raises
    ------
    MujocoEngineError, MjcfError, SensorError
        One line (a plant that does not match, a model MuJoCo refuses, a diverged run).
    """
    mj = require_mujoco()
    n = robot.n
    ctl = robot.controller
    alpha, W, switching, law, tau_max, z_max, freeze = loop_settings(
        robot, MujocoEngineError, alpha, W, switching, law, tau_max, z_max, freeze, substeps, dt, T
    )
    c = ctl.c_eff if c is None else c
    phi = ctl.phi_eff if phi is None else phi
    case = case or Case.paper(n)
    sensor = (sensor or SensorModel()).validate(n)
    pl = plant if isinstance(plant, Plant) else plant_model(robot, plant, raw=plant_raw)
    model = pl.model
    model.opt.integrator = int(mj.mjtIntegrator.mjINT_RK4)
    h = dt / substeps
    model.opt.timestep = h
    data = mj.MjData(model)
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
    data.qpos[pl.qadr] = q0
    data.qvel[pl.dadr] = qd0
    mj.mj_forward(model, data)

    # the friction compensation is compiled in: the library of the robot's form
    lib = _engine_library(n, robot.controller.friction_compensation)
    est_label = None
    if isinstance(estimator, dict):
        estimator, est_label = c_estimator(lib, robot, sensor, **estimator)
    elif estimator is not None:
        est_label = type(estimator).__name__
    step, in_all, c_out, tau_np = c_step(
        lib, robot, alpha, W, switching, law, dt, c, phi, tau_max, z_max, freeze, k1, k3
    )

    N = int(round(T / dt))
    tt = t0 + np.arange(N + 1) * dt
    REF, dist = _reference_rows(case, tt, N, n, substeps, t0, h)
    meas = sensor.measurement(n, q0, dt, estimator)
    exact = sensor.signal == "exact" and estimator is None
    mjp = _MjPlant(pl, model, data)

    def fail(k, st):
        return MujocoEngineError(f"the controller step failed at t = {tt[k]!r} s: status {st}: {lib.status_str(st)}")

    wall = time.perf_counter()
    Q, QD, QM, OUT, k = run_loop(mjp, step, in_all, c_out, tau_np, meas, REF, dist, substeps, h, exact, fail)
    bad = data.warning[int(mj.mjtWarning.mjWARN_BADQACC)]
    if bad.number or not np.all(np.isfinite(data.qvel)):
        t_bad = bad.time if bad.number else tt[min(k + 1, N)]
        raise MujocoEngineError(
            f"{pl.where}: MuJoCo's simulation diverged (bad acceleration at t = {t_bad:.6g} "
            "s); try more --substeps or a smaller --dt"
        )
    S, TSW, TAU = OUT[:, n : 2 * n], OUT[:, 2 * n : 3 * n], OUT[:, 4 * n :]
    Z = np.vstack([np.zeros((1, n)), OUT[:-1, :n]])  # the step at t_k leaves z[k+1]: row k holds z[k]
    wall = time.perf_counter() - wall
    signal = sensor.describe(estimator, est_label)
    meta = {
        "engine": "mujoco",
        "law": law,
        "switching": switching,
        "dt": dt,
        "T": T,
        "t0": t0,
        "N": N,
        "alpha": alpha.tolist(),
        "W": W.tolist(),
        "substeps": int(substeps),
        "plant": pl.describe(),
        "plant_completed": pl.completed(),
        "q_measured": QM,
        "signal": signal,
        "sensor": sensor.describe_q(),
        "estimator": est_label or "none",
        "acceleration": sensor.acceleration(est_label),
        "wall_seconds": wall,
        "realtime_factor": (N * dt / wall) if wall > 0 else math.inf,
    }
    return SimResult(t=tt, q=Q, qd=QD, tau=TAU.copy(), tausw=TSW.copy(), s=S.copy(), z=Z, meta=meta)


def write_log(res: SimResult, path) -> None:
    """The log a robot running this loop would record, as ``smcgen identify`` reads it:
    ``t, q1..qn, tau1..taun`` (header row, numbers '%.17g'), q the angles the sensor reported at
    the samples (``res.meta["q_measured"]``: encoder counts, delay) and tau the torque the
    controller commanded there, held over the sample that follows (``identify --torque held``).
    No rates: identify differentiates the logged angles, as it would a robot's."""
    q = np.asarray(res.meta["q_measured"], float)
    n = q.shape[1]
    header = ["t"] + [f"q{i}" for i in range(1, n + 1)] + [f"tau{i}" for i in range(1, n + 1)]
    with open(path, "w", encoding="ascii", newline="") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, np.column_stack([res.t, q, res.tau]), fmt="%.17g", delimiter=",")


def batch_metrics(
    res: SimResult, case: Case, ss=(5.0, 10.0), s_window=(3.0, 10.0), band: float = 0.005, band_pct: float = 5.0
) -> dict:
    """The per-joint summary of the C engine's batch mode (``runtime_c/smc_sim.c``, the same
    definitions) of a run: ``ss_e``, ``ss_ed`` (max |e|, |e'| on the closed window ``ss``, 1e-6 dt
    tolerance), ``settle_abs``, ``settle_pct5`` (t of the last sample outside +-band, +-band_pct %
    of |e(t0)|, plus dt; 0 if never outside, inf if the last is), ``max_tau``, ``max_s`` (on
    ``s_window``), ``tv_tau`` (total variation of tau per second)."""
    t = np.asarray(res.t, float)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    tol = 1e-6 * dt
    e, ed = res.errors(case)
    ae = np.abs(e)
    steps = t.size - 1

    def window(x, lo, hi):
        sel = (t >= lo - tol) & (t <= hi + tol)
        return np.max(np.abs(x[sel]), axis=0) if np.any(sel) else np.zeros(x.shape[1])

    def settle(limit):
        out = np.empty(e.shape[1])
        for i in range(e.shape[1]):
            bad = np.flatnonzero(~(ae[:, i] <= limit[i]))
            out[i] = 0.0 if bad.size == 0 else (math.inf if bad[-1] == steps else (bad[-1] + 1) * dt)
        return out

    n = e.shape[1]
    tv = np.sum(np.abs(np.diff(res.tau, axis=0)), axis=0) / (steps * dt) if steps > 0 else np.zeros(n)
    return {
        "ss_e": window(e, *ss),
        "ss_ed": window(ed, *ss),
        "settle_abs": settle(np.full(n, band)),
        "settle_pct5": settle(band_pct / 100.0 * ae[0]),
        "max_tau": np.max(np.abs(res.tau), axis=0),
        "max_s": window(res.s, *s_window),
        "tv_tau": tv,
    }


def run_samples(robot: RobotSpec, samples: Sequence, dt: float, T: float, progress=None, **kw) -> list:
    """The Monte Carlo samples (``derive.studies.montecarlo.Sample``: plant and disturbance) on
    MuJoCo, one after the other; one :func:`batch_metrics` row per sample, with ``status`` 0,
    or 1 (metrics NaN) when the run diverged or the controller failed."""
    import dataclasses

    rows = []
    from ..studies.defaults import robot_case

    n = robot.n
    base = robot_case(robot).case  # the reference; each sample brings its disturbance
    for k, s in enumerate(samples):
        case = s.case(base)
        try:
            res = simulate_mujoco(dataclasses.replace(robot, actual=s.plant), dt=dt, T=T, case=case, **kw)
            rows.append({"status": 0, **batch_metrics(res, case)})
        except MujocoEngineError:
            rows.append(
                {
                    "status": 1,
                    **{
                        m: np.full(n, np.nan)
                        for m in ("ss_e", "ss_ed", "settle_abs", "settle_pct5", "max_tau", "max_s", "tv_tau")
                    },
                }
            )
        if progress:
            progress(k + 1, len(samples))
    return rows
