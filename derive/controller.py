r"""The dynamic sliding mode controller and its closed loop, as CasADi Functions.

Control law (paper eqs. 13-15), with :math:`e = q - q_d`, :math:`\dot e = \dot q - \dot q_d`:

.. math::
    \tau_{eq} = H_0(q)(\ddot q_d - K_v\dot e - K_p e) + M_0(q,\dot q)\dot q + G_0(q), \qquad
    S = \ddot e + K_v\dot e + K_p e ,

and a switching term with an n-vector state z, in one of three readings
(``shared/PAPER_NOTES.md``):

============== ========================== ==================================
reading        :math:`\tau_{sw}`           :math:`\dot z`
============== ========================== ==================================
lyapunov       :math:`-H_0(q) z`           :math:`\mathrm{sgn}(S) \circ W`
paper-literal  :math:`-z`                  :math:`\mathrm{sgn}(S) \circ (H_0(q) W)`
step3          :math:`-z`                  :math:`H_0(q)(\mathrm{sgn}(S) \circ W)`
============== ========================== ==================================

S uses the *measured* acceleration (an input of the controller step; in the closed loop the
plant's acceleration at every integrator stage).  In the ``lyapunov`` reading the whole
torque is one :math:`O(n)` pass, :math:`\tau = H_0(\ddot q_d - K_v\dot e - K_p e - z) +
M_0\dot q + G_0`.

The sampled controller step updates the switching state by forward Euler at the sample
time, :math:`z_{k+1} = z_k + \Delta t\,\dot z(S_k)`: the torque applied during a sample
uses :math:`z_k` only, so the law stays causal with the acceleration measured at the start
of the sample.  An optional torque limit saturates each joint (``tau_max``; +inf disables).
"""
from __future__ import annotations

import casadi as ca

from .chain import SWITCHING_READINGS
from .dynamics import DynamicsModel
from .plant import forward_dynamics, inertia_times, inverse_dynamics

__all__ = ["control", "closed_loop_rhs", "build_functions", "FunctionSpec"]


def _saturate(tau, tau_max):
    return ca.fmin(ca.fmax(tau, -tau_max), tau_max)


def control(model: DynamicsModel, reading: str, q, qd, ref, z, p0, kp, kv, tau_max):
    """Torque and switching torque at one instant.

    Returns
    -------
    (tau, tau_sw, e, ed)
        ``tau`` saturated by ``tau_max``.
    """
    n = model.n
    qr, qr_d, qr_dd = ref[0:n], ref[n:2 * n], ref[2 * n:3 * n]
    e = q - qr
    ed = qd - qr_d
    v = qr_dd - kv * ed - kp * e
    if reading == "lyapunov":
        tau_sw = -inertia_times(model, q, z, p0)
        tau = inverse_dynamics(model, q, qd, v - z, p0)
    elif reading in ("paper-literal", "step3"):
        tau_sw = -z
        tau = inverse_dynamics(model, q, qd, v, p0) + tau_sw
    else:
        raise ValueError(f"unknown switching reading {reading!r}")
    return _saturate(tau, tau_max), tau_sw, e, ed


def sliding_variable(qdd, ref, e, ed, kp, kv, n):
    """S = (qdd - qdd_ref) + Kv ed + Kp e."""
    return (qdd - ref[2 * n:3 * n]) + kv * ed + kp * e


def switching_rate(model: DynamicsModel, reading: str, q, s, p0, w):
    """zdot for the reading, from the sign of S."""
    sg = ca.sign(s)
    if reading == "lyapunov":
        return sg * w
    if reading == "paper-literal":
        return sg * inertia_times(model, q, w, p0)
    if reading == "step3":
        return inertia_times(model, q, sg * w, p0)
    raise ValueError(f"unknown switching reading {reading!r}")


def closed_loop_rhs(model, reading, x, ref, d, p0, pa, kp, kv, w, tau_max):
    """f(x) = [qd, qdd, zdot] of the closed loop, with the controller's outputs."""
    n = model.n
    q, qd, z = x[0:n], x[n:2 * n], x[2 * n:3 * n]
    tau, tau_sw, e, ed = control(model, reading, q, qd, ref, z, p0, kp, kv, tau_max)
    qdd, dmin = forward_dynamics(model, q, qd, tau + d, pa)
    s = sliding_variable(qdd, ref, e, ed, kp, kv, n)
    zdot = switching_rate(model, reading, q, s, p0, w)
    return ca.vertcat(qd, qdd, zdot), tau, tau_sw, s, dmin


class FunctionSpec:
    """A CasADi Function to emit, with the documentation of its arguments.

    Attributes
    ----------
    function : casadi.Function
    kind : str
        What the C API does with it (``step``, ``sim``, ``fd``, ``id``).
    reading : str or None
    """

    def __init__(self, function: ca.Function, kind: str, reading: str | None, doc: str):
        self.function = function
        self.kind = kind
        self.reading = reading
        self.doc = doc

    @property
    def name(self) -> str:
        return self.function.name()


def _cse(outs):
    return [ca.cse(o) for o in outs]


def build_functions(model: DynamicsModel, prefix: str, readings=SWITCHING_READINGS) -> list:
    """Register every kernel the C API needs, for one n.

    Parameters
    ----------
    model : DynamicsModel
    prefix : str
        C prefix, e.g. ``smc2_``; kernels are named ``{prefix}k_...``.
    readings : sequence of str
        Switching readings to emit (one step and one closed-loop kernel each).

    Returns
    -------
    list of FunctionSpec
        In a fixed order: inverse dynamics, forward dynamics, then per reading step and sim.
    """
    n = model.n
    np_ = 4 * n + 1
    sym = ca.SX.sym
    q, qd, qdd, v = sym("q", n), sym("qd", n), sym("qdd", n), sym("v", n)
    z, ref, dt = sym("z", n), sym("ref", 3 * n), sym("dt")
    p0, pa = sym("p", np_), sym("pa", np_)
    kp, kv, w, tmax = sym("kp", n), sym("kv", n), sym("w", n), sym("tau_max", n)
    tau_in = sym("tau", n)
    specs = []

    tau_id = inverse_dynamics(model, q, qd, v, p0)
    specs.append(FunctionSpec(
        ca.Function(f"{prefix}k_inverse_dynamics", [q, qd, v, p0], _cse([tau_id]),
                    ["q", "qd", "v", "p"], ["tau"]),
        "id", None, "tau = H(q) v + M(q, qd) qd + G(q)"))

    qdd_fd, dmin = forward_dynamics(model, q, qd, tau_in, p0)
    specs.append(FunctionSpec(
        ca.Function(f"{prefix}k_forward_dynamics", [q, qd, tau_in, p0], _cse([qdd_fd, dmin]),
                    ["q", "qd", "tau", "p"], ["qdd", "dmin"]),
        "fd", None, "qdd = H(q)^-1 (tau - M(q, qd) qd - G(q)); dmin = smallest LDL pivot"))

    for reading in readings:
        tag = reading.replace("-", "_")
        tau, tau_sw, e, ed = control(model, reading, q, qd, ref, z, p0, kp, kv, tmax)
        s = sliding_variable(qdd, ref, e, ed, kp, kv, n)
        z_next = z + dt * switching_rate(model, reading, q, s, p0, w)
        specs.append(FunctionSpec(
            ca.Function(f"{prefix}k_step_{tag}", [q, qd, qdd, ref, z, dt, p0, kp, kv, w, tmax],
                        _cse([tau, z_next, s, tau_sw]),
                        ["q", "qd", "qdd", "ref", "z", "dt", "p", "kp", "kv", "w", "tau_max"],
                        ["tau", "z_next", "s", "tau_sw"]),
            "step", reading, f"controller step, switching reading '{reading}'"))

        x = sym("x", 3 * n)
        refs = sym("refs", 9 * n)   # reference at t, t + dt/2, t + dt
        ds = sym("ds", 3 * n)       # disturbance at t, t + dt/2, t + dt
        stage_ref = [refs[0:3 * n], refs[3 * n:6 * n], refs[6 * n:9 * n]]
        stage_d = [ds[0:n], ds[n:2 * n], ds[2 * n:3 * n]]

        def f(xx, i):
            return closed_loop_rhs(model, reading, xx, stage_ref[i], stage_d[i], p0, pa, kp, kv, w, tmax)

        k1, tau1, tausw1, s1, d1 = f(x, 0)
        k2, _, _, _, d2 = f(x + dt / 2 * k1, 1)
        k3, _, _, _, d3 = f(x + dt / 2 * k2, 1)
        k4, _, _, _, d4 = f(x + dt * k3, 2)
        x_next = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        dmin_all = ca.fmin(ca.fmin(d1, d2), ca.fmin(d3, d4))
        specs.append(FunctionSpec(
            ca.Function(f"{prefix}k_sim_{tag}", [x, refs, ds, dt, p0, pa, kp, kv, w, tmax],
                        _cse([x_next, tau1, tausw1, s1, dmin_all]),
                        ["x", "refs", "ds", "dt", "p", "pa", "kp", "kv", "w", "tau_max"],
                        ["x_next", "tau", "tau_sw", "s", "dmin"]),
            "sim", reading, f"closed-loop RK4 step, switching reading '{reading}'"))
    return specs
