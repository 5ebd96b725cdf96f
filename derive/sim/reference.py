r"""Independent closed-loop reference simulation of the paper's controller, in numpy.

This module is what the CasADi path (``derive.codegen.controller``, ``derive.codegen.plant``) and the
generated C are checked against, so it deliberately shares nothing with them: it uses only
the robot description of ``derive.model`` (numbers) and ``derive.model.dynamics`` (the sympy
model's numeric callables H(q), M(q, qd), G(q)), and never imports casadi.

The closed loop
---------------
Reference and disturbance (:class:`Case`)::

    q_d,k(t) = c_k + a_k sin(omega t),        d_k(t) = D_k sin(omega_d t)

Errors and gains (eq. 2, critically damped surface)::

    e = q - q_d,   ed = qd - q_d',   Kv = diag(2 alpha),   Kp = diag(alpha^2)

Equivalent control on the *nominal* model (eq. 13)::

    tau_eq = H0(q) (q_d'' - Kv ed - Kp e) + M0(q, qd) qd + G0(q)

Switching term, with switching state ``z`` (n-vector, ``z(t0) = 0``), in one of the three
readings of the paper (see ``docs/conventions.md``)::

    'lyapunov'       tau_sw = -H0(q) z     zdot = sgn(S) * W            (eq. 19; default)
    'step3'          tau_sw = -z           zdot = H0(q) (sgn(S) * W)    (design step 3)
    'paper-literal'  tau_sw = -z           zdot = sgn(S) * (H0(q) W)    (eqs. 14/15)

(``*`` is elementwise; ``sgn`` is :func:`numpy.sign`, so ``sgn(0) = 0`` as in eq. 7.)
With ``law="ct"`` the switching term is absent: ``tau_sw = 0``, ``zdot = 0`` (plain computed
torque on the nominal model).

The conventional sliding mode (paper eqs. 5-6), ``law="smc-sgn" | "smc-sat" | "smc-tanh"``::

    S = ed + c e,   tau = H0(q) (q_d'' - c ed - sigma(S) * W) + M0 qd + G0,   tau_sw = -H0 (sigma(S) * W)

with sigma = sgn, clip(S / phi, -1, 1) or tanh(S / phi); it has no switching state.

The super-twisting algorithm, ``law="sta"`` (W is k2; k1, k3 given or their defaults)::

    S = ed + c e,   u = -k1 |S|^(1/2) sgn(S) - k3 S - z,   zdot = k2 sgn(S)   (z = -v)
    tau = H0(q) (q_d'' - c ed + u) + M0 qd + G0,   tau_sw = H0 u

Protections (all off by default): ``tau_max`` clips each joint's torque; ``z_max`` bounds
``|z_i|`` -- zdot_i is zeroed where ``|z_i| >= z_max_i`` and ``z_i zdot_i > 0``, and z is
clipped after each RK4 step; ``freeze=True`` zeroes all of zdot while any joint's unclipped
torque exceeds its limit.

Plant, with the *actual* parameters and the disturbance::

    qdd = solve(H(q), tau + d(t) - M(q, qd) qd - G(q)),    tau = tau_eq + tau_sw

Joint terms (``PlanarChain.fv``, ``fc``, ``armature``; all 0 in the paper's case): the armature
is on the diagonal of H and H0; the plant's friction ``fv qd + fc sgn(qd)`` is subtracted from
its right-hand side, and the controller adds its nominal model's compensation
``fv0 v + fc0 tanh(v / friction_width)`` to tau_eq, with ``v`` the reference velocity q_d'
(``friction="reference"``, the default: fed forward, so that it is already there at rest and
at a reversal) or the measured qd (``friction="measured"``) -- a smooth sign of width
``friction_width`` (default ``derive.model.joint_terms.FRICTION_WIDTH`` = 0.01 rad/s, the width the
generated C uses too), so that the compensation does not chatter at rest.

Sliding variable (eq. 8), from the plant's acceleration -- never from the nominal model's
prediction, which would make ``S = -z`` identically and silently turn the controller into
computed torque::

    S = (qdd - q_d'') + Kv ed + Kp e

Integration
-----------
Fixed-step classic RK4 on ``x = [q, qd, z]`` with ``f(t, x) = [qd, qdd, zdot]``; ``sgn(S)``
is re-evaluated at every stage, at times ``t_k, t_k + dt/2, t_k + dt/2, t_k + dt``::

    k1 = f(t_k, x_k)
    k2 = f(t_k + dt/2, x_k + (dt/2) k1)
    k3 = f(t_k + dt/2, x_k + (dt/2) k2)
    k4 = f(t_k + dt,   x_k + dt k3)
    x_{k+1} = x_k + (dt/6) (k1 + 2 k2 + 2 k3 + k4)

with ``t_k = t0 + k dt`` (computed so, not accumulated), ``k = 0 .. N``, ``N = round(T/dt)``.
Row ``k`` of the outputs ``tau``, ``tausw`` and ``s`` is the stage-1 evaluation
``f(t_k, x_k)``; for the last row ``f`` is evaluated once more at the final state.

Because ``sgn(S)`` is discontinuous the right-hand side is not smooth, and the integrator is
not fourth order on it: near the sliding surface ``z`` dithers with steps of about ``W dt``
and the global error behaves like a low-order (about first-order) method.
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.joint_terms import FRICTION_COMPENSATION, FRICTION_MODES, FRICTION_WIDTH
from ..model.spec import CONTROL_LAWS, SWITCHING_READINGS

__all__ = ["Case", "SimResult", "simulate", "SWITCHING", "LAWS", "csv_header", "reference_header"]

#: The switching readings, default first (``derive.model.spec.SWITCHING_READINGS``).
SWITCHING = SWITCHING_READINGS

#: Control laws the reference simulates (``derive.model.spec.CONTROL_LAWS``): the paper's dynamic
#: sliding mode, the conventional sliding mode with sgn / sat / tanh, and computed torque.
LAWS = CONTROL_LAWS


def _vector(name: str, value: Any, n: int | None = None) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        raise ValueError(f"{name} must be a sequence of numbers, got {value!r}")
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence, got shape {arr.shape}")
    if n is not None and arr.shape != (n,):
        raise ValueError(f"{name} has {arr.shape[0]} entries but the chain has n = {n} links")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Case:
    """Reference trajectory and matched disturbance for an n-link tracking run.

    ``q_d,k(t) = c_k + a_k sin(omega t)`` and
    ``d_k(t) = D_k sin(omega_d t) + step_k [t >= t_step]``.

    Parameters
    ----------
    c, a : sequence of float
        Per-joint offset [rad] and amplitude [rad] of the reference; ``n = len(c)``.
    D : sequence of float
        Per-joint disturbance amplitude [N m].
    omega, omega_d : float
        Angular frequencies [rad/s] of the reference and of the disturbance.
    step : sequence of float, optional
        Per-joint step added to the disturbance from ``t_step`` on [N m] (default none).
    t_step : float
        Time of the step [s] (default +inf: never).

    Raises
    ------
    ValueError
        On arrays of different lengths, empty arrays or non-finite numbers.
    """

    c: tuple[float, ...]
    a: tuple[float, ...]
    D: tuple[float, ...]
    omega: float = math.pi
    omega_d: float = math.pi
    step: tuple[float, ...] | None = None
    t_step: float = math.inf

    def __post_init__(self) -> None:
        c = _vector("c", self.c)
        n = c.shape[0]
        if n < 1:
            raise ValueError("a Case needs at least one joint")
        a = _vector("a", self.a, n)
        D = _vector("D", self.D, n)
        for name, arr in (("c", c), ("a", a), ("D", D)):
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        for name in ("omega", "omega_d"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float, np.floating, np.integer))
                or not math.isfinite(float(v))
            ):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        # numpy copies for fast evaluation (not part of the value)
        object.__setattr__(self, "_c", np.array(self.c))
        object.__setattr__(self, "_a", np.array(self.a))
        object.__setattr__(self, "_D", np.array(self.D))
        step = np.zeros(n) if self.step is None else _vector("step", self.step, n)
        object.__setattr__(self, "step", tuple(float(v) for v in step))
        object.__setattr__(self, "_step", step)
        ts = self.t_step
        if isinstance(ts, bool) or not isinstance(ts, (int, float, np.floating, np.integer)) or math.isnan(float(ts)):
            raise ValueError(f"t_step must be a number, got {ts!r}")
        object.__setattr__(self, "t_step", float(ts))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.c)

    @classmethod
    def paper(cls, n: int = 2, D: float = 0.5) -> "Case":
        """The paper's case study, generalised to n joints.

        ``c_k = 1``, ``a_k = 0.2 (-1)^k`` (k from 0), ``omega = pi``, ``D_k = D`` (0.5),
        ``omega_d = pi``.  For n = 2: ``q_d = [1 + 0.2 sin(pi t), 1 - 0.2 sin(pi t)]`` and
        ``d = [0.5 sin(pi t), 0.5 sin(pi t)]``.  ``D=0`` gives the undisturbed case.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        n = int(n)
        return cls(c=(1.0,) * n, a=tuple(0.2 * (-1) ** k for k in range(n)), D=(float(D),) * n)

    def with_disturbance(self, D: Sequence[float] | float) -> "Case":
        """A copy with disturbance amplitudes ``D`` (a scalar applies to every joint)."""
        if np.ndim(D) == 0:
            D = (float(D),) * self.n
        return Case(
            c=self.c, a=self.a, D=tuple(D), omega=self.omega, omega_d=self.omega_d, step=self.step, t_step=self.t_step
        )

    def reference(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration.

        Parameters
        ----------
        t : float or array_like of shape (N,)

        Returns
        -------
        qd, qd_dot, qd_ddot : numpy.ndarray
            Each of shape (n,) for a scalar ``t``, (N, n) for an array.
        """
        t = np.asarray(t, dtype=float)
        w = self.omega
        if t.ndim == 0:
            s, co = math.sin(w * float(t)), math.cos(w * float(t))
        else:
            wt = w * t.reshape(-1, 1)
            s, co = np.sin(wt), np.cos(wt)
        a = self._a
        return self._c + a * s, (a * w) * co, (-a * (w * w)) * s

    def disturbance(self, t) -> np.ndarray:
        """Disturbance ``d(t)`` at the joints: shape (n,) for scalar t, (N, n) for an array."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            d = self._D * math.sin(self.omega_d * float(t))
            return d + self._step if float(t) >= self.t_step else d
        tt = t.reshape(-1, 1)
        return self._D * np.sin(self.omega_d * tt) + self._step * (tt >= self.t_step)

    def as_dict(self) -> dict:
        """Plain JSON-able description."""
        out = {"c": list(self.c), "a": list(self.a), "omega": self.omega, "D": list(self.D), "omega_d": self.omega_d}
        if math.isfinite(self.t_step) and any(self.step):
            out.update(step=list(self.step), t_step=self.t_step)
        return out

    @classmethod
    def from_dict(cls, d: dict, n: int) -> "Case":
        """A Case from a robot file's ``[case]`` table; missing keys take the paper's values."""
        base = cls.paper(n)
        return cls(
            c=d.get("c", base.c),
            a=d.get("a", base.a),
            D=d.get("D", base.D),
            omega=d.get("omega", base.omega),
            omega_d=d.get("omega_d", base.omega_d),
            step=d.get("step"),
            t_step=d.get("t_step", math.inf),
        )


def reference_header(n: int) -> list[str]:
    """Names of the optional reference columns ``q_d1..q_dn, dq_d1..dq_dn`` of a CSV record."""
    return [f"q_d{k}" for k in range(1, n + 1)] + [f"dq_d{k}" for k in range(1, n + 1)]


def csv_header(n: int) -> list[str]:
    """Column names ``t, q1..qn, dq1..dqn, tau1..taun, tausw1..tauswn, s1..sn``."""
    names = ["t"]
    for prefix in ("q", "dq", "tau", "tausw", "s"):
        names += [f"{prefix}{k}" for k in range(1, n + 1)]
    return names


@dataclass(eq=False)
class SimResult:
    """Closed-loop record, one row per sample ``t_k = t0 + k dt``, ``k = 0 .. N``.

    Attributes
    ----------
    t : numpy.ndarray, shape (N+1,)
    q, qd : numpy.ndarray, shape (N+1, n)
        Joint angles and rates (the integrated state).
    tau, tausw, s : numpy.ndarray, shape (N+1, n)
        Total torque, switching torque and sliding variable S of the stage-1 evaluation
        ``f(t_k, x_k)`` of row k.
    z : numpy.ndarray of shape (N+1, n), or None
        Switching state (zeros for ``law="ct"``).  It is not part of the CSV, so a result
        read by :meth:`from_csv` has ``z = None``.
    meta : dict
        How the run was made (law, switching, dt, t0, alpha, W, ...); not written to CSV.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tausw: np.ndarray
    s: np.ndarray
    z: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q.shape[1]

    def errors(self, case: Case) -> tuple[np.ndarray, np.ndarray]:
        """Tracking errors ``e = q - q_d(t)`` and ``ed = qd - q_d'(t)``, each (N+1, n)."""
        qr, qr_d, _ = case.reference(self.t)
        return self.q - qr, self.qd - qr_d

    def columns(self) -> np.ndarray:
        """The CSV table as an array of shape (N+1, 1 + 5n)."""
        return np.column_stack([self.t, self.q, self.qd, self.tau, self.tausw, self.s])

    def to_csv(self, path: str | Path, reference: "Case | None" = None) -> None:
        """Write the record as CSV with a header row and exact ('%.17g') numbers.

        Columns: ``t, q1..qn, dq1..dqn, tau1..taun, tausw1..tauswn, s1..sn``, then, with a
        ``reference``, its ``q_d1..q_dn, dq_d1..dq_dn`` at the same times (so that the tracking
        error is a column difference).  Reading the file back with :meth:`from_csv` reproduces
        every number bit for bit.
        """
        data = self.columns()
        header = csv_header(self.n)
        if reference is not None:
            qr, qr_d, _ = reference.reference(self.t)
            data = np.column_stack([data, qr, qr_d])
            header = header + reference_header(self.n)
        with open(path, "w", encoding="ascii", newline="") as fh:
            fh.write(",".join(header) + "\n")
            np.savetxt(fh, data, fmt="%.17g", delimiter=",")

    @classmethod
    def from_csv(cls, path: str | Path) -> "SimResult":
        """Read a file written by :meth:`to_csv` (``z`` is None; ``meta`` holds the path).

        Raises
        ------
        ValueError
            If the header is not ``t, q1..qn, dq1..dqn, tau1..taun, tausw1..tauswn, s1..sn``
            or a row has the wrong number of fields.
        """
        with open(path, newline="", encoding="ascii") as fh:
            first = fh.readline()
            if not first:
                raise ValueError(f"{path}: empty file")
            header = [h.strip() for h in next(csv.reader([first]))]
            width = len(header)
            n5 = (width - 1) // 5 if (width - 1) % 5 == 0 else 0
            n7 = (width - 1) // 7 if (width - 1) % 7 == 0 else 0
            if n7 and header == csv_header(n7) + reference_header(n7):
                n = n7  # with the reference columns (ignored: the record does not need them)
            elif n5 and header == csv_header(n5):
                n = n5
            elif not (n5 or n7):
                raise ValueError(f"{path}: expected 1 + 5n columns, got {width}")
            else:
                n = n5 or n7
                raise ValueError(f"{path}: unexpected header {header} (expected {csv_header(n)})")
            # numpy's C reader (correctly rounded, like Python's float(); nan, inf, -0.0 kept):
            # a 10 s run at dt = 1e-4 reads in 0.27 s instead of 0.61 s with csv and float()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # a header with no rows: no data
                try:
                    data = np.loadtxt(fh, delimiter=",", dtype=float, ndmin=2, comments=None)
                except ValueError as e:
                    raise ValueError(f"{path}: after the header, {e}") from None
        if data.size == 0:
            data = np.empty((0, width))
        elif data.shape[1] != width:
            raise ValueError(f"{path}: expected {width} fields a row, got {data.shape[1]}")
        return cls.from_rows(data, n, meta={"source": str(path)})

    @classmethod
    def from_rows(cls, data: np.ndarray, n: int, meta: dict | None = None) -> "SimResult":
        """The record of rows ``t, q1..qn, dq1..dqn, tau1..taun, tausw1..tauswn, s1..sn`` (the
        columns of :meth:`to_csv`; more columns after them are ignored); ``z`` is None."""
        cols = [data[:, 1 + i * n : 1 + (i + 1) * n].copy() for i in range(5)]
        return cls(
            t=data[:, 0].copy(),
            q=cols[0],
            qd=cols[1],
            tau=cols[2],
            tausw=cols[3],
            s=cols[4],
            z=None,
            meta={} if meta is None else meta,
        )


def simulate(
    nominal: PlanarChain,
    actual: PlanarChain,
    alpha,
    W,
    switching: str = "lyapunov",
    dt: float = 1e-3,
    T: float = 10.0,
    t0: float = 0.0,
    case: Case | None = None,
    q0=None,
    qd0=None,
    law: str = "dsmc",
    c=None,
    phi=None,
    tau_max=None,
    z_max=None,
    freeze: bool = False,
    friction_width: float = FRICTION_WIDTH,
    k1=None,
    k3=None,
    friction: str = FRICTION_COMPENSATION,
) -> SimResult:
    """Simulate the closed loop (controller on ``nominal``, plant ``actual``) with RK4.

    Parameters
    ----------
    nominal : PlanarChain
        The controller's model (H0, M0, G0).
    actual : PlanarChain
        The simulated plant (H, M, G); same n as ``nominal``.
    alpha : sequence of float, length n
        Sliding-surface eigenvalues (> 0): ``Kv = 2 alpha``, ``Kp = alpha^2``.
    W : sequence of float, length n
        Switching weights (>= 0).  Ignored for ``law="ct"`` (may be None there).
    switching : {"lyapunov", "step3", "paper-literal"}
        Reading of the switching term (module docstring).
    dt : float
        Fixed step [s], > 0.
    T : float
        Duration [s], >= 0; ``N = round(T / dt)`` steps are taken.
    t0 : float
        Start time [s] (the paper's first sample is 0.01).
    case : Case, optional
        Reference and disturbance; default :meth:`Case.paper` for this n.
    q0, qd0 : sequence of float, optional
        Initial joint angles and rates; default zeros (so ``e(t0) = -q_d(t0)``).
    law : {"dsmc", "smc-sgn", "smc-sat", "smc-tanh", "ct"}
        The paper's dynamic sliding mode, the conventional sliding mode with sgn, sat or tanh,
        or computed torque alone (``tau_sw = 0``).
    c : sequence of float, optional
        Slope of the conventional surface ``S = ed + c e`` (default: alpha).
    phi : sequence of float, optional
        Boundary layer of ``smc-sat`` / ``smc-tanh`` (default 0.05).
    tau_max, z_max : sequence of float, optional
        Torque limit and anti-windup bound on |z| per joint (None: off).
    freeze : bool
        Hold z while any joint saturates.
    friction_width : float
        Width [rad/s] of the smooth sign tanh(qd / width) in the controller's friction
        compensation (> 0; used only when the nominal chain has Coulomb friction; default
        FRICTION_WIDTH, as the generated C).
    k1, k3 : sequence of float, optional
        Super-twisting (``law="sta"``) gains of the square-root term (> 0; default
        1.5 sqrt(W / 1.1), Levant's pair read from k2 = W) and of the linear term (>= 0; default 0).
    friction : {"reference", "measured"}
        The velocity the controller's friction compensation is computed from: the reference
        velocity q_d' (default; fed forward) or the measured qd.

    Returns
    -------
    SimResult
        Rows ``k = 0 .. N`` at ``t_k = t0 + k dt``.

    Raises
    ------
    ValueError
        On an unknown law or switching reading, wrong vector lengths, alpha <= 0, W < 0,
        non-finite inputs, dt <= 0 or T < 0.
    """
    if law not in LAWS:
        raise ValueError(f"unknown control law {law!r} (choose from {', '.join(LAWS)})")
    if switching not in SWITCHING:
        raise ValueError(f"unknown switching reading {switching!r} (choose from {', '.join(SWITCHING)})")
    if not isinstance(nominal, PlanarChain) or not isinstance(actual, PlanarChain):
        raise ValueError("nominal and actual must be PlanarChain instances")
    n = nominal.n
    if actual.n != n:
        raise ValueError(f"actual plant has n = {actual.n} links but the nominal model has n = {n}")
    alpha = _vector("alpha", alpha, n)
    if np.any(alpha <= 0):
        raise ValueError(f"alpha entries must be > 0, got {alpha.tolist()}")
    if law == "ct" and W is None:
        W = np.zeros(n)
    W = _vector("W", W, n)
    if np.any(W < 0):
        raise ValueError(f"W entries must be >= 0, got {W.tolist()}")
    for name, v in (("dt", dt), ("T", T), ("t0", t0)):
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float, np.floating, np.integer))
            or not math.isfinite(float(v))
        ):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    dt, T, t0 = float(dt), float(T), float(t0)
    if dt <= 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if T < 0:
        raise ValueError(f"T must be >= 0, got {T!r}")
    if case is None:
        case = Case.paper(n)
    if not isinstance(case, Case):
        raise ValueError("case must be a Case")
    if case.n != n:
        raise ValueError(f"case has n = {case.n} joints but the chain has n = {n} links")
    c_gain = alpha.copy() if c is None else _vector("c", c, n)
    phi_v = np.full(n, 0.05) if phi is None else _vector("phi", phi, n)
    if np.any(phi_v <= 0):
        raise ValueError(f"phi entries must be > 0, got {phi_v.tolist()}")
    tmax = np.full(n, np.inf) if tau_max is None else _vector("tau_max", tau_max, n)
    zmax = np.full(n, np.inf) if z_max is None else _vector("z_max", z_max, n)
    if np.any(tmax <= 0) or np.any(zmax <= 0):
        raise ValueError("tau_max and z_max entries must be > 0")
    q0 = np.zeros(n) if q0 is None else _vector("q0", q0, n)
    qd0 = np.zeros(n) if qd0 is None else _vector("qd0", qd0, n)
    sta = law == "sta"
    k1_v = 1.5 * np.sqrt(W / 1.1) if k1 is None else _vector("k1", k1, n)
    k3_v = np.zeros(n) if k3 is None else _vector("k3", k3, n)
    if sta and (np.any(k1_v <= 0) or np.any(k3_v < 0)):
        raise ValueError("k1 entries must be > 0 and k3 entries >= 0")

    N = int(round(T / dt))
    model = derive_dynamics(n)
    nom = model.numeric(nominal)
    nom_hmg = nom.hmg
    # identical numbers: evaluate once, reuse for the plant
    act = None if actual == nominal else model.numeric(actual)
    # joint terms (friction): the controller compensates with its nominal model's smooth sign,
    # the plant feels the sign of the actual chain's
    if not (isinstance(friction_width, (int, float)) and math.isfinite(friction_width) and friction_width > 0):
        raise ValueError(f"friction_width must be a finite number > 0, got {friction_width!r}")
    if friction not in FRICTION_MODES:
        raise ValueError(f"friction must be one of {', '.join(FRICTION_MODES)}, got {friction!r}")
    fr0 = (lambda qd_: nom.friction(qd_, friction_width)) if nom.has_joint_terms else None
    ff_ref = friction == "reference"
    plant_num = nom if act is None else act
    frp = plant_num.friction if plant_num.has_joint_terms else None
    Kv = 2.0 * alpha
    Kp = alpha * alpha
    solve = np.linalg.solve
    sign = np.sign
    dsmc = law == "dsmc"
    conventional = law.startswith("smc-")
    sigma_kind = law[4:] if conventional else None
    reading = switching
    zeros_n = np.zeros(n)

    # Per-step precomputation of the reference and the disturbance at the stage times.
    k_idx = np.arange(N + 1, dtype=float)
    t = t0 + k_idx * dt
    th = t[:-1] + 0.5 * dt
    t1 = t[:-1] + dt
    refs = {}
    for key, times in (("0", t), ("h", th), ("1", t1)):
        qr, qr_d, qr_dd = case.reference(times)
        refs[key] = (qr, qr_d, qr_dd, case.disturbance(times))

    def f(x, qr, qr_d, qr_dd, d):
        q = x[:n]
        qd = x[n : 2 * n]
        z = x[2 * n :]
        e = q - qr
        ed = qd - qr_d
        H0, M0, G0 = nom_hmg(q, qd)
        if conventional:
            Sc = ed + c_gain * e
            if sigma_kind == "sgn":
                sig = sign(Sc)
            elif sigma_kind == "sat":
                sig = np.clip(Sc / phi_v, -1.0, 1.0)
            else:
                sig = np.tanh(Sc / phi_v)
            tau_eq = H0 @ (qr_dd - c_gain * ed) + M0 @ qd + G0
            tau_sw = -(H0 @ (sig * W))
        elif sta:
            Sc = ed + c_gain * e
            u_sta = -(k1_v * (sign(Sc) * np.sqrt(np.abs(Sc))) + k3_v * Sc + z)
            tau_eq = H0 @ (qr_dd - c_gain * ed) + M0 @ qd + G0
            tau_sw = H0 @ u_sta
        else:
            tau_eq = H0 @ (qr_dd - Kv * ed - Kp * e) + M0 @ qd + G0
            if not dsmc:
                tau_sw = zeros_n
            elif reading == "lyapunov":
                tau_sw = -(H0 @ z)
            else:
                tau_sw = -z
        if fr0 is not None:
            tau_eq = tau_eq + fr0(qr_d if ff_ref else qd)
        tau_u = tau_eq + tau_sw
        tau = np.clip(tau_u, -tmax, tmax)
        if act is None:
            H, M, G = H0, M0, G0
        else:
            H, M, G = act.hmg(q, qd)
        rhs = tau + d - M @ qd - G
        if frp is not None:
            rhs = rhs - frp(qd)
        qdd = solve(H, rhs)
        if conventional:
            return np.concatenate((qd, qdd, zeros_n)), tau, tau_sw, Sc
        if sta:
            S = Sc
        else:
            S = (qdd - qr_dd) + Kv * ed + Kp * e
        if not (dsmc or sta):
            zdot = zeros_n
        else:
            sg = sign(S)
            if sta:
                zdot = sg * W
            elif reading == "lyapunov":
                zdot = sg * W
            elif reading == "step3":
                zdot = H0 @ (sg * W)
            else:  # paper-literal
                zdot = sg * (H0 @ W)
            zdot = np.where((np.abs(z) >= zmax) & (z * zdot > 0), 0.0, zdot)
            if freeze and np.any(np.abs(tau_u) > tmax):
                zdot = zeros_n
        return np.concatenate((qd, qdd, zdot)), tau, tau_sw, S

    X = np.empty((N + 1, 3 * n))
    tau_out = np.empty((N + 1, n))
    tausw_out = np.empty((N + 1, n))
    s_out = np.empty((N + 1, n))
    x = np.concatenate((q0, qd0, np.zeros(n)))
    X[0] = x
    r0, rh, r1 = refs["0"], refs["h"], refs["1"]
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for k in range(N):
        k1, tau_out[k], tausw_out[k], s_out[k] = f(x, r0[0][k], r0[1][k], r0[2][k], r0[3][k])
        a_h = (rh[0][k], rh[1][k], rh[2][k], rh[3][k])
        k2 = f(x + h2 * k1, *a_h)[0]
        k3 = f(x + h2 * k2, *a_h)[0]
        k4 = f(x + dt * k3, r1[0][k], r1[1][k], r1[2][k], r1[3][k])[0]
        x = x + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[2 * n :] = np.clip(x[2 * n :], -zmax, zmax)
        X[k + 1] = x
    _, tau_out[N], tausw_out[N], s_out[N] = f(x, r0[0][N], r0[1][N], r0[2][N], r0[3][N])

    meta = {
        "law": law,
        "switching": switching if dsmc else None,
        "dt": dt,
        "T": T,
        "t0": t0,
        "N": N,
        "alpha": alpha.tolist(),
        "W": W.tolist(),
        "c": c_gain.tolist(),
        "phi": phi_v.tolist(),
        "tau_max": tmax.tolist(),
        "z_max": zmax.tolist(),
        "freeze": bool(freeze),
        "friction": friction,
        "case": case.as_dict(),
        **({"k1": k1_v.tolist(), "k3": k3_v.tolist()} if sta else {}),
        "nominal": nominal.as_dict(),
        "actual": actual.as_dict(),
    }
    return SimResult(
        t=t,
        q=X[:, :n].copy(),
        qd=X[:, n : 2 * n].copy(),
        tau=tau_out,
        tausw=tausw_out,
        s=s_out,
        z=X[:, 2 * n :].copy(),
        meta=meta,
    )
