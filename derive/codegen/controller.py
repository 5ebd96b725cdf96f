r"""The dynamic sliding mode controller and its closed loop, as CasADi Functions.

Control law (paper eqs. 13-15), with :math:`e = q - q_d`, :math:`\dot e = \dot q - \dot q_d`:

.. math::
    \tau_{eq} = H_0(q)(\ddot q_d - K_v\dot e - K_p e) + M_0(q,\dot q)\dot q + G_0(q), \qquad
    S = \ddot e + K_v\dot e + K_p e ,

and a switching term with an n-vector state z, in one of three readings
(``docs/conventions.md``):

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

The conventional sliding mode of the paper's section 2 (eqs. 5-6) is also built, with
:math:`S = \dot e + c\,e` and :math:`\tau = H_0(\ddot q_d - c\dot e - \sigma(S)\circ W) + M_0\dot q
+ G_0`, where :math:`\sigma` is ``sgn`` (``smc-sgn``), ``sat(S/phi)`` (``smc-sat``) or
``tanh(S/phi)`` (``smc-tanh``); it has no switching state.

Protections (off by default): ``tau_max`` saturates each joint's torque; ``z_max`` bounds
:math:`|z_i|` (the rate is zeroed when pushing outwards, the state clipped); ``freeze = 1``
stops the whole switching state while any joint saturates (conditional integration).

Joint terms: the nominal model :math:`H_0, M_0, G_0` is the chain ``p``'s with its armature on
:math:`H_0`'s diagonal, and :math:`\tau_{eq}` also compensates its friction,
:math:`f_{v0}u + f_{c0}\tanh(u / w)` with u the reference velocity :math:`\dot q_d` (fed
forward, the default) or the measured :math:`\dot q` (``friction="measured"``), with the smooth sign's width
:math:`w` = :data:`~derive.model.joint_terms.FRICTION_WIDTH` (:func:`nominal_inverse_dynamics`, as
in the numpy reference); the plant (``pa``) feels :math:`f_v\dot q + f_c\,\mathrm{sgn}(\dot q)`.

The sampled controller step updates the switching state by forward Euler at the sample
time, :math:`z_{k+1} = z_k + \Delta t\,\dot z(S_k)`: the torque applied during a sample
uses :math:`z_k` only, so the law stays causal with the acceleration measured at the start
of the sample.  An optional torque limit saturates each joint (``tau_max``; +inf disables).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import casadi as ca

from ..model import laws
from ..model.dynamics import DynamicsModel
from ..model.joint_terms import FRICTION_COMPENSATION, FRICTION_MODES, FRICTION_WIDTH
from ..model.params import param_count
from ..model.spec import CONTROL_LAWS, SWITCHING_READINGS
from . import laws_sta
from .dense import dense_model
from .hoist import hoist_parameters
from .plant import (
    articulated_body,
    expand_params,
    forward_dynamics,
    inertia_times,
    joint_friction,
    kept_count,
    planar_links,
    vec,
)
from .plant import inverse_dynamics as _plant_inverse_dynamics

__all__ = [
    "control",
    "closed_loop_rhs",
    "stage_functions",
    "sim_kernel",
    "build_functions",
    "kernel_variants",
    "kernel_tag",
    "FunctionSpec",
    "GAIN_NAMES",
    "PROTECTIONS",
    "STEP_CALL_INPUTS",
    "pivots_at_zero",
]


def nominal_inverse_dynamics(
    model: DynamicsModel, q: ca.SX, qd: ca.SX, v: ca.SX, p0: ca.SX, friction_qd: ca.SX | None = None
) -> ca.SX:
    """The controller's nominal model: ``H0 v + M0 qd + G0 + fv0 u + fc0 tanh(u / w)``
    (armature in H0, w = :data:`~derive.model.joint_terms.FRICTION_WIDTH`), with u = ``friction_qd``
    (the reference velocity when the compensation is fed forward), qd when None."""
    return _plant_inverse_dynamics(model, q, qd, v, p0, friction_width=FRICTION_WIDTH, friction_qd=friction_qd)


_nominal_id = nominal_inverse_dynamics

#: up to this n, the controller forms H0(q) once (n (n + 1) / 2 entries, :mod:`.dense`) and
#: multiplies it by the vectors it needs (v - z and z in the lyapunov step), with M0 qd + G0 in
#: closed form, as one writes the two-link controller by hand; above it, O(n) passes
DENSE_H_MAX_N = 2


def _h0_times(model: DynamicsModel, q: ca.SX, x: ca.SX, p0: ca.SX) -> ca.SX:
    """H0(q) x: the dense H0 of :mod:`.dense` up to :data:`DENSE_H_MAX_N` links, else O(n)."""
    n = model.n
    if n > DENSE_H_MAX_N:
        return inertia_times(model, q, x, p0)
    H, _ = dense_model(q, None, p0, n)
    return vec([_row_times(H[i], x, n) for i in range(n)])


def _row_times(row: list[ca.SX], x: ca.SX, n: int) -> ca.SX:
    acc = row[0] * x[0]
    for j in range(1, n):
        acc = acc + row[j] * x[j]
    return acc


def _saturate(tau: ca.SX, tau_max: ca.SX | None) -> ca.SX:
    if tau_max is None:  # protection not compiled in
        return tau
    return ca.fmin(ca.fmax(tau, -tau_max), tau_max)


def _sigma(s: ca.SX, phi: ca.SX, mode: str) -> ca.SX:
    """Switching function of the conventional law: sgn, sat(S/phi) or tanh(S/phi)."""
    if mode == "sgn":
        return ca.sign(s)
    if mode == "sat":
        return ca.fmin(ca.fmax(s / phi, -1), 1)
    if mode == "tanh":
        return ca.tanh(s / phi)
    raise ValueError(f"unknown switching function {mode!r}")


def control(
    model: DynamicsModel,
    law: str,
    reading: str | None,
    q: ca.SX,
    qd: ca.SX,
    ref: ca.SX,
    z: ca.SX,
    p0: ca.SX,
    gains: Mapping[str, Any],
    friction: str = FRICTION_COMPENSATION,
) -> dict[str, ca.SX]:
    """Torque at one instant, before the switching state is advanced.

    Parameters
    ----------
    law : str
        One of :data:`~derive.model.spec.CONTROL_LAWS`.
    reading : str
        Switching reading (``dsmc`` only).
    gains : dict of casadi.SX
        ``kp, kv, w, c, phi, tau_max`` (n each).
    friction : {"reference", "measured"}
        The velocity of the friction compensation: the reference's q_d' (fed forward) or qd.

    Returns
    -------
    dict
        ``tau`` (saturated), ``tau_u`` (before saturation), ``tau_sw``, ``e``, ``ed`` and, for
        the conventional laws, ``s`` (S = e' + c e, which needs no acceleration).
    """
    n = model.n
    qr, qr_d, qr_dd = ref[0:n], ref[n : 2 * n], ref[2 * n : 3 * n]
    e = q - qr
    ed = qd - qr_d
    out: dict[str, ca.SX] = {"e": e, "ed": ed}
    kp, kv, w = gains["kp"], gains["kv"], gains["w"]
    if friction not in FRICTION_MODES:
        raise ValueError(f"unknown friction compensation {friction!r}")
    fq = qr_d if friction == "reference" else None

    if n <= DENSE_H_MAX_N:  # H0 x + M0 qd + G0 in closed form (dense), the friction compensation
        H0, h0 = dense_model(q, qd, p0, n)
        fric = joint_friction(qd if fq is None else fq, p0, n, FRICTION_WIDTH)

        def h0_times(x_: ca.SX) -> ca.SX:
            return vec([_row_times(H0[i], x_, n) for i in range(n)])

        def nominal_inverse_dynamics(model_: DynamicsModel, q_: ca.SX, qd_: ca.SX, v_: ca.SX, p_: ca.SX) -> ca.SX:
            return vec([_row_times(H0[i], v_, n) + h0[i] + fric[i] for i in range(n)])

    else:

        def h0_times(x_: ca.SX) -> ca.SX:
            return inertia_times(model, q, x_, p0)

        def nominal_inverse_dynamics(model_: DynamicsModel, q_: ca.SX, qd_: ca.SX, v_: ca.SX, p_: ca.SX) -> ca.SX:
            return _nominal_id(model_, q_, qd_, v_, p_, friction_qd=fq)

    if law == "dsmc":
        v = qr_dd - kv * ed - kp * e
        if reading == "lyapunov":
            tau_sw = -h0_times(z)
            tau = nominal_inverse_dynamics(model, q, qd, v - z, p0)
        elif reading in ("paper-literal", "step3"):
            tau_sw = -z
            tau = nominal_inverse_dynamics(model, q, qd, v, p0) + tau_sw
        else:
            raise ValueError(f"unknown switching reading {reading!r}")
    elif law.startswith("smc-"):
        c = gains["c"]
        s = ed + c * e
        sig = _sigma(s, gains["phi"], law[4:])
        v = qr_dd - c * ed
        tau_sw = -h0_times(sig * w)
        tau = nominal_inverse_dynamics(model, q, qd, v - sig * w, p0)
        out["s"] = s
    elif law == "sta":  # super-twisting (laws_sta): z = -v, tau_sw = H0 u
        s = laws_sta.sta_surface(e, ed, gains)
        u_sta = laws_sta.sta_u(s, z, gains)
        tau_sw = h0_times(u_sta)
        tau = nominal_inverse_dynamics(model, q, qd, qr_dd - gains["c"] * ed + u_sta, p0)
        out["s"] = s
    else:
        raise ValueError(f"unknown control law {law!r}")
    out.update(tau=_saturate(tau, gains["tau_max"]), tau_u=tau, tau_sw=tau_sw)
    return out


def sliding_variable(qdd: ca.SX, ref: ca.SX, e: ca.SX, ed: ca.SX, kp: ca.SX, kv: ca.SX, n: int) -> ca.SX:
    """S = (qdd - qdd_ref) + Kv ed + Kp e."""
    return (qdd - ref[2 * n : 3 * n]) + kv * ed + kp * e


def switching_rate(model: DynamicsModel, reading: str | None, q: ca.SX, s: ca.SX, p0: ca.SX, w: ca.SX) -> ca.SX:
    """zdot for the reading, from the sign of S."""
    sg = ca.sign(s)
    if reading == "lyapunov":
        return sg * w
    if reading == "paper-literal":
        return sg * _h0_times(model, q, w, p0)
    if reading == "step3":
        return _h0_times(model, q, sg * w, p0)
    raise ValueError(f"unknown switching reading {reading!r}")


def anti_windup(zdot: ca.SX, z: ca.SX, tau_u: ca.SX, gains: Mapping[str, Any]) -> ca.SX:
    """Conditional integration: zdot_i = 0 where |z_i| >= z_max_i pushing outwards, and all of
    zdot = 0 while any joint saturates if ``freeze`` is 1 (both off by default).  For the
    continuous-time closed loop (the RK4 stages).  The sampled step (``smc_protect`` in
    runtime_c/smc_runtime.c, after the step kernel, which returns zdot) computes z[k+1] =
    clip(z + dt zdot, -z_max, z_max) with zdot frozen as :func:`freeze_hold` does, and no
    outward stop: the clip implies it, bit for bit.  Where |z_i| >= z_max_i and z_i zdot_i > 0,
    z_i + dt zdot_i lies beyond z_i on the same side, so the clip gives sign(z_i) z_max_i, which
    is also the clip of z_i + dt 0 = z_i (z_i is not 0, as z_max_i > 0); elsewhere the two agree
    term by term."""
    zmax = gains["z_max"]
    if zmax is not None:
        outward = ca.logic_and(ca.fabs(z) >= zmax, z * zdot > 0)
        zdot = ca.if_else(outward, 0, zdot)
    return freeze_hold(zdot, tau_u, gains)


def freeze_hold(zdot: ca.SX, tau_u: ca.SX, gains: Mapping[str, Any]) -> ca.SX:
    """zdot, or 0 while any joint saturates (|tau_u_i| > tau_max_i) when ``freeze`` is 1.

    One comparison for the whole vector: ``freeze * max_i(|tau_u_i| - tau_max_i) > 0``, which
    is ``freeze > 0 and max > 0`` for freeze in {0, 1} (freeze = 0 with every limit +inf gives
    0 * -inf = NaN, and NaN > 0 is false)."""
    if gains.get("freeze") is None or gains["tau_max"] is None:  # not compiled in
        return zdot
    hold = gains["freeze"] * ca.mmax(ca.fabs(tau_u) - gains["tau_max"]) > 0
    return ca.if_else(hold, ca.SX.zeros(zdot.shape[0]), zdot)


def clamp_state(z: ca.SX, gains: Mapping[str, Any]) -> ca.SX:
    """z clipped to [-z_max, z_max] (z_max = +inf: off; None: not compiled in)."""
    if gains["z_max"] is None:
        return z
    return ca.fmin(ca.fmax(z, -gains["z_max"]), gains["z_max"])


def closed_loop_rhs(
    model: DynamicsModel,
    law: str,
    reading: str | None,
    x: ca.SX,
    ref: ca.SX,
    d: ca.SX,
    p0: ca.SX,
    pa: ca.SX,
    gains: Mapping[str, Any],
    friction: str = FRICTION_COMPENSATION,
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """f(x) = [qd, qdd, zdot] of the closed loop, with the controller's outputs (inline SX;
    the simulation kernels use :func:`stage_functions` instead, which shares the pieces)."""
    n = model.n
    q, qd, z = x[0:n], x[n : 2 * n], x[2 * n : 3 * n]
    u = control(model, law, reading, q, qd, ref, z, p0, gains, friction)
    qdd, dmin = forward_dynamics(model, q, qd, u["tau"] + d, pa)
    if law == "dsmc":
        s = sliding_variable(qdd, ref, u["e"], u["ed"], gains["kp"], gains["kv"], n)
        zdot = anti_windup(switching_rate(model, reading, q, s, p0, gains["w"]), z, u["tau_u"], gains)
    elif law == "sta":
        s = u["s"]
        zdot = anti_windup(laws_sta.sta_rate(s, gains), z, u["tau_u"], gains)
    else:
        s = u["s"]
        zdot = ca.SX.zeros(n)
    return ca.vertcat(qd, qdd, zdot), u["tau"], u["tau_sw"], s, dmin, u["tau_u"]


def _gain_symbols(n: int, kind: Any = ca.SX) -> tuple[list[Any], dict[str, Any]]:
    syms = [kind.sym(name, n) for name in GAIN_NAMES] + [kind.sym("freeze")]
    gains = dict(zip(GAIN_NAMES, syms[:-1]))
    gains["freeze"] = syms[-1]
    return syms, gains


def stage_functions(
    model: DynamicsModel,
    prefix: str,
    law: str,
    reading: str | None,
    fd: ca.Function,
    p_fixed: Sequence[float] | None = None,
    folded: Sequence[str] = (),
    friction: str = FRICTION_COMPENSATION,
) -> ca.Function:
    """The closed loop's right-hand side at one integrator stage, as one MX Function that
    calls three shared ones: the controller (SX), the plant's forward dynamics ``fd`` (the
    ``k_forward_dynamics`` kernel itself) and, for ``dsmc``, the switching rate (SX).

    Every output of the three inner functions is used here, so the MX code passes a buffer
    for each of them: ``sanitize_casadi_c`` drops the NULL checks of the SX functions' outputs,
    so a called SX function must never get a NULL result pointer (inlining this Function into
    the RK4 step with ``always_inline`` would, for the unused outputs of stages 2-4).

    ``p`` and ``pa`` hold the chain's entries but those of the rows ``folded`` (constants:
    :func:`~derive.codegen.plant.expand_params`).

    Returns
    -------
    casadi.Function
        ``(x, ref, d, p, pa, kp, kv, w, c, phi, tau_max, z_max, freeze) ->
        (xdot, tau, tau_sw, s, dmin, tau_unsat)``.
    """
    n = model.n
    np_ = kept_count(n, folded)
    tag = kernel_tag(law, reading)
    sx = ca.SX.sym
    x, ref, p0, qdd = sx("x", 3 * n), sx("ref", 3 * n), sx("p", np_), sx("qdd", n)
    g_in, gains = _gain_symbols(n)
    p_ctl = expand_params(p0, n, folded) if p_fixed is None else ca.SX(ca.DM([float(v) for v in p_fixed]))
    q, qd, z = x[0:n], x[n : 2 * n], x[2 * n : 3 * n]
    u = control(model, law, reading, q, qd, ref, z, p_ctl, gains, friction)
    ctrl_out = [u["tau"], u["tau_sw"], u["tau_u"]] + ([u["s"]] if law != "dsmc" else [])
    if law == "sta":  # its rate needs no acceleration: part of the controller Function
        ctrl_out.append(anti_windup(laws_sta.sta_rate(u["s"], gains), z, u["tau_u"], gains))
    ctrl = ca.Function(f"{prefix}stage_ctrl_{tag}", [x, ref, p0] + g_in, _cse(ctrl_out))
    if law == "dsmc":
        tau_u = sx("tau_u", n)
        s = sliding_variable(qdd, ref, u["e"], u["ed"], gains["kp"], gains["kv"], n)
        zdot = anti_windup(switching_rate(model, reading, q, s, p_ctl, gains["w"]), z, tau_u, gains)
        rate = ca.Function(f"{prefix}stage_rate_{tag}", [x, ref, qdd, tau_u, p0] + g_in, _cse([zdot, s]))
    mx = ca.MX.sym
    X, R, Dst, P0, PA = mx("x", 3 * n), mx("ref", 3 * n), mx("d", n), mx("p", np_), mx("pa", np_)
    G_in, _ = _gain_symbols(n, ca.MX)
    c_out = ctrl(X, R, P0, *G_in)
    tau, tau_sw, tau_u = c_out[0], c_out[1], c_out[2]
    Q, QD = X[0:n], X[n : 2 * n]
    QDD, DMIN = fd(Q, QD, tau + Dst, PA)
    if law == "dsmc":
        ZDOT, S = rate(X, R, QDD, tau_u, P0, *G_in)
    elif law == "sta":
        ZDOT, S = c_out[4], c_out[3]
    else:
        ZDOT, S = ca.MX.zeros(n), c_out[3]
    return ca.Function(
        f"{prefix}stage_{tag}",
        [X, R, Dst, P0, PA] + G_in,
        [ca.vertcat(QD, QDD, ZDOT), tau, tau_sw, S, DMIN, tau_u],
        ["x", "ref", "d", "p", "pa"] + list(GAIN_NAMES) + ["freeze"],
        ["xdot", "tau", "tau_sw", "s", "dmin", "tau_unsat"],
    )


def sim_kernel(
    model: DynamicsModel,
    prefix: str,
    law: str,
    reading: str | None,
    fd: ca.Function,
    p_fixed: Sequence[float] | None = None,
    folded: Sequence[str] = (),
    friction: str = FRICTION_COMPENSATION,
) -> ca.Function:
    """One classic RK4 step of the closed loop: four calls of one stage Function
    (:func:`stage_functions`), so that the emitted C holds the controller and the forward
    dynamics once, not four times.

    Returns
    -------
    casadi.Function
        ``k_sim_{tag}(x, refs, ds, dt, p, pa, gains...) -> (x_next, tau, tau_sw, s, dmin,
        tau_unsat)``; ``refs`` and ``ds`` hold the reference and the disturbance at t,
        t + dt/2 and t + dt; ``dmin`` is the smallest articulated inertia of the four stages and
        ``tau_unsat`` the unsaturated torques of the four stages.
    """
    n = model.n
    np_ = kept_count(n, folded)
    stage = stage_functions(model, prefix, law, reading, fd, p_fixed, folded, friction)
    mx = ca.MX.sym
    x, refs, ds, dt = mx("x", 3 * n), mx("refs", 9 * n), mx("ds", 3 * n), mx("dt")
    p0, pa = mx("p", np_), mx("pa", np_)
    g_in, gains = _gain_symbols(n, ca.MX)
    ref = [refs[0 : 3 * n], refs[3 * n : 6 * n], refs[6 * n : 9 * n]]
    d = [ds[0:n], ds[n : 2 * n], ds[2 * n : 3 * n]]

    def f(xx: ca.MX, i: int) -> Any:
        return stage(xx, ref[i], d[i], p0, pa, *g_in)

    k1, tau1, tausw1, s1, d1, g1 = f(x, 0)
    k2, _, _, _, d2, g2 = f(x + dt / 2 * k1, 1)
    k3, _, _, _, d3, g3 = f(x + dt / 2 * k2, 1)
    k4, _, _, _, d4, g4 = f(x + dt * k3, 2)
    x_next = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x_next = ca.vertcat(x_next[0 : 2 * n], clamp_state(x_next[2 * n : 3 * n], gains))
    # stage 1 first: a NaN of a later stage (new < acc fails) never hides an earlier pivot <= 0
    dmin_all = ca.fmin(d4, ca.fmin(d3, ca.fmin(d2, d1)))
    tag = kernel_tag(law, reading)
    return ca.Function(
        f"{prefix}k_sim_{tag}",
        [x, refs, ds, dt, p0, pa] + g_in,
        [x_next, tau1, tausw1, s1, dmin_all, ca.vertcat(g1, g2, g3, g4)],
        ["x", "refs", "ds", "dt", "p", "pa"] + list(GAIN_NAMES) + ["freeze"],
        ["x_next", "tau", "tau_sw", "s", "dmin", "tau_unsat"],
    )


class FunctionSpec:
    """A CasADi Function to emit, with the documentation of its arguments.

    Attributes
    ----------
    function : casadi.Function
    kind : str
        What the C API does with it (``step``, ``sim``, ``fd``, ``id``).
    law : str or None
    reading : str or None
    """

    def __init__(
        self,
        function: ca.Function,
        kind: str,
        law: str | None,
        reading: str | None,
        doc: str,
        pk_parts: Sequence[tuple[str, int]] | None = None,
        out_blocks: Sequence[str] | None = None,
    ) -> None:
        self.function = function
        self.kind = kind
        self.law = law
        self.reading = reading
        self.doc = doc
        #: step kernels: the parameters packed into their one input ``pk``, in order, as
        #: ``(name, size)`` (None for the other kernels)
        self.pk_parts = pk_parts
        #: step kernels: the names of the n-blocks of their one output ``out``, in order
        self.out_blocks = list(out_blocks) if out_blocks is not None else None

    @property
    def name(self) -> str:
        name: str = self.function.name()
        return name


def _cse(outs: Sequence[Any]) -> list[ca.SX]:
    """Common subexpressions eliminated over all outputs together: the outputs of one kernel
    share their kinematics (in the ``lyapunov`` step, tau = tau_eq + tau_sw = H0 (v - z) + M0 qd
    + G0 and tau_sw = -H0 z use the same sines, cosines, composite inertias and link
    accelerations; one pass computes both)."""
    outs = [ca.SX(o) for o in outs]
    joint = ca.cse(ca.vertcat(*[ca.vec(o) for o in outs]))
    res: list[ca.SX] = []
    k = 0
    for o in outs:
        size = o.numel()
        res.append(ca.reshape(joint[k : k + size], o.size1(), o.size2()))
        k += size
    return res


def pivots_at_zero(model: DynamicsModel, p: ca.SX, folded: Sequence[str] = ()) -> ca.SX:
    """The pivots of ``H(q = 0)`` (H with the armature) of the chain ``p``, for the setup's
    check that the nominal inertia is positive definite: the articulated inertias
    :math:`D_i` of :func:`~derive.codegen.plant.articulated_body` at q = 0 (tip first), all
    positive exactly when H(0) is.  O(n) straight-line code (the trigonometry folds away at
    q = 0), so neither a dense H nor an LDL^T in C, and no n x n work array.  ``p`` holds the
    entries of the rows not ``folded`` (:func:`~derive.codegen.plant.expand_params`).  Each
    derive kernel returns them beside ``dk`` (one pass: they share the composite inertias)."""
    n = model.n
    if n <= DENSE_H_MAX_N:  # the step's own dense H0 at q = 0, pivoted tip first
        H, _ = dense_model(ca.SX.zeros(n), None, expand_params(p, n, folded), n)
        return vec(tip_first_pivots(H))
    links, gravity = planar_links(expand_params(p, n, folded), n)
    zero = [ca.SX(0.0)] * n
    _, D = articulated_body(zero, zero, zero, links, gravity)
    return vec(D)


def tip_first_pivots(H: list[list[Any]]) -> list[Any]:
    """The pivots D of H = U D U^T (U unit upper triangular), eliminated from the last row and
    column up: the articulated inertias of :func:`pivots_at_zero` when H is the chain's
    inertia matrix.  For the dense H0(0) of a short chain: its entries are the coefficients
    the derive kernel computes for the step (J1 + J2, 2 l1 beta2, ...), so the pivots share
    them (at n = 2: D2 = H22, D1 = H11 - H12^2 / H22)."""
    n = len(H)
    A = [list(row) for row in H]
    D: list[Any] = [None] * n
    for k in range(n - 1, -1, -1):
        D[k] = A[k][k]
        for i in range(k):
            for j in range(i + 1):
                A[i][j] = A[i][j] - A[i][k] * A[j][k] / D[k]
    return D


def kernel_variants(laws: Sequence[str], readings: Sequence[str]) -> list[tuple[str, str | None]]:
    """The (law, reading) kernel pairs for the given laws and dsmc readings, in fixed order."""
    out: list[tuple[str, str | None]] = []
    for law in laws:
        if law == "dsmc":
            out += [("dsmc", r) for r in readings]
        else:
            out.append((law, None))
    return out


def kernel_tag(law: str, reading: str | None) -> str:
    """C-identifier fragment naming a kernel variant (``dsmc_lyapunov``, ``smc_sat``, ...)."""
    return (law if reading is None else f"{law}_{reading}").replace("-", "_")


GAIN_NAMES = laws.GAIN_NAMES  # the gains' one table: derive/model/laws.py

#: The protections that can be compiled into the controller step (``smcgen generate
#: --protections``): the torque limit, the anti-windup bound on z, and the freeze of z while
#: a joint saturates (which needs the torque limit).
PROTECTIONS = ("tau_max", "z_max", "freeze")

#: The step kernel's inputs that change at every call (``in``: q, qd, qdd, q_ref, qd_ref, qdd_ref,
#: the layout of smcN_input); its one other input ``dk`` holds what it
#: needs of the parameters: ``smcN_setup`` validates and packs them once into ``pk`` (the model
#: ``p``, then the gains and the protections compiled in, see ``FunctionSpec.pk_parts``) and the
#: variant's derive kernel computes ``dk`` from ``pk`` (:mod:`~derive.codegen.hoist`), so that
#: the API passes one pointer and the step repeats no parameter-only arithmetic.
STEP_CALL_INPUTS = ("in", "z", "dt")


def build_functions(
    model: DynamicsModel,
    prefix: str,
    readings: Sequence[str] = SWITCHING_READINGS,
    laws: Sequence[str] = CONTROL_LAWS,
    p_fixed: Sequence[float] | None = None,
    protections: Sequence[str] = PROTECTIONS,
    folded: Sequence[str] = (),
    friction: str = FRICTION_COMPENSATION,
) -> list[FunctionSpec]:
    """Register every kernel the C API needs, for one n.

    Parameters
    ----------
    model : DynamicsModel
    prefix : str
        C prefix, e.g. ``smc2_``; kernels are named ``{prefix}k_...``.
    readings : sequence of str
        Switching readings of the dynamic sliding mode to emit.
    laws : sequence of str
        Control laws to emit.  ``ct`` has no kernels of its own: computed torque is the
        dsmc/lyapunov kernel with W = 0 and z = 0 (then tau_sw = -H0 0 = 0 exactly).
    p_fixed : sequence of float, optional
        The nominal model ``[l, m, lc, I, g]`` to bake into the controller (``--specialize``):
        the step and sim kernels then compute with these constants, folded by CasADi, and
        ignore their input ``p`` (kept, so that the kernels' signature does not change).  The
        plant (``pa``; inverse and forward dynamics) stays a runtime input.
    protections : sequence of str
        The protections of :data:`PROTECTIONS` compiled into the controller step; the step
        kernel of a protection left out has neither its input nor its code (the simulation
        kernels keep every protection input: the API passes the 'off' value).
    folded : sequence of str
        Rows of :data:`~derive.model.params.PARAM_LAYOUT` (with a default) whose entries are
        constants in every kernel (:func:`~derive.codegen.plant.foldable_rows`): the inputs
        ``p`` and ``pa`` then hold only the other rows' entries, in layout order, and CasADi
        folds the terms that vanish.
    friction : {"reference", "measured"}
        The velocity the controller's friction compensation is computed from
        (:data:`~derive.model.joint_terms.FRICTION_MODES`): the reference velocity q_d' (fed
        forward) or the measured qd.

    Returns
    -------
    list of FunctionSpec
        In a fixed order: inverse dynamics, forward dynamics, then per variant step and sim.
    """
    n = model.n
    np_ = kept_count(n, folded)
    sym = ca.SX.sym
    q, qd, v = sym("q", n), sym("qd", n), sym("v", n)
    z, ref, dt = sym("z", n), sym("ref", 3 * n), sym("dt")
    p0 = sym("p", np_)
    p_full = expand_params(p0, n, folded)
    if p_fixed is not None and len(p_fixed) != param_count(n):
        raise ValueError(f"p_fixed needs {param_count(n)} values (PARAM_LAYOUT), got {len(p_fixed)}")
    p_ctl = p_full if p_fixed is None else ca.SX(ca.DM([float(v) for v in p_fixed]))
    gain_syms = [sym(name, n) for name in GAIN_NAMES]
    freeze = sym("freeze")
    gains = dict(zip(GAIN_NAMES, gain_syms))
    gains["freeze"] = freeze
    g_in = gain_syms + [freeze]
    g_names = list(GAIN_NAMES) + ["freeze"]
    tau_in = sym("tau", n)
    specs: list[FunctionSpec] = []
    unknown = sorted(set(protections) - set(PROTECTIONS))
    if unknown:
        raise ValueError(f"unknown protection {unknown[0]!r}")
    # the step kernel's gains: a protection not compiled in has no input and no code
    step_gains: dict[str, Any] = dict(gains)
    step_in: list[ca.SX] = []
    step_names: list[str] = []
    for name, s_ in zip(g_names, g_in):
        if name in PROTECTIONS and name not in protections:
            step_gains[name] = None
        else:
            step_in.append(s_)
            step_names.append(name)

    tau_id = _plant_inverse_dynamics(model, q, qd, v, p_full)  # friction with the sign, like the numpy model
    specs.append(
        FunctionSpec(
            ca.Function(f"{prefix}k_inverse_dynamics", [q, qd, v, p0], _cse([tau_id]), ["q", "qd", "v", "p"], ["tau"]),
            "id",
            None,
            None,
            "tau = H(q) v + M(q, qd) qd + G(q) + fv qd + fc sgn(qd) (H with the armature)",
        )
    )

    qdd_fd, dmin = forward_dynamics(model, q, qd, tau_in, p_full)
    fd_kernel = ca.Function(
        f"{prefix}k_forward_dynamics",
        [q, qd, tau_in, p0],
        _cse([qdd_fd, dmin]),
        ["q", "qd", "tau", "p"],
        ["qdd", "dmin"],
    )
    specs.append(
        FunctionSpec(
            fd_kernel,
            "fd",
            None,
            None,
            "qdd = H(q)^-1 (tau - M(q, qd) qd - G(q) - fv qd - fc sgn(qd)) in O(n) (articulated bodies); "
            "dmin = smallest articulated "
            "inertia, > 0 exactly when H(q) is positive definite",
        )
    )

    laws_emitted = [lw for lw in laws if lw != "ct"]
    if "ct" in laws and "dsmc" not in laws_emitted:
        laws_emitted.insert(0, "dsmc")
        readings = tuple(readings) if "lyapunov" in readings else ("lyapunov",) + tuple(readings)
    for law, reading in kernel_variants(laws_emitted, readings):
        tag = kernel_tag(law, reading)
        what = f"law '{law}'" + (f", switching reading '{reading}'" if reading else "")
        # the measurements and the reference as one input ``in`` in smcN_input's layout (q, qd,
        # qdd, q_ref, qd_ref, qdd_ref): the API passes the struct itself, one pointer
        x_in = sym("in", 6 * n)
        xq, xqd, xqdd, ref = x_in[0:n], x_in[n : 2 * n], x_in[2 * n : 3 * n], x_in[3 * n : 6 * n]
        u = control(model, law, reading, xq, xqd, ref, z, p_ctl, step_gains, friction)
        if law == "dsmc":
            s = sliding_variable(xqdd, ref, u["e"], u["ed"], gains["kp"], gains["kv"], n)
            zdot = switching_rate(model, reading, xq, s, p_ctl, gains["w"])
        elif law == "sta":  # forward Euler of z' = k2 sgn(S) at the sample time, as dsmc's z
            s = u["s"]
            zdot = laws_sta.sta_rate(s, gains)
        else:
            s = u["s"]
            zdot = ca.SX.zeros(n)
        # s, tau_sw, tau before the limit, z': the protections (the torque limit, the freeze of
        # z' while a joint saturates, the bound on z: see anti_windup) are a loop of smcN_step
        # over the joints (smc_protect), not n copies of straight-line code in the kernel.  The
        # API checks the first three blocks and z[k+1]; tau, the clamp of tau_unsat, is finite
        # when it is
        step_outs = [s, u["tau_sw"], u["tau_u"], zdot]
        step_out_names = ["s", "tau_sw", "tau_unsat" if step_gains["tau_max"] is not None else "tau", "zdot"]
        # the parameters as one input pk = [p, gains...]; what the step computes from them alone
        # is hoisted into the derive kernel, run by smcN_setup/smcN_update into smcN_ctrl.dk.
        # The outputs as one vector ``out``, blocks of n in the order of step_out_names: the
        # order of the fields s ... tau of smcN_ctrl (z' where tau goes), so that the API writes
        # z[k+1] and tau in place and stores all with one copy
        pk_in = ca.vertcat(p0, *step_in)
        full = ca.Function(
            f"{prefix}k_step_{tag}",
            [x_in, z, dt, pk_in],
            [ca.vertcat(*_cse(step_outs))],
            list(STEP_CALL_INPUTS) + ["pk"],
            ["out"],
        )
        step_fn, derive_fn = hoist_parameters(full, "pk", "dk", f"{prefix}k_derive_{tag}")
        if p_fixed is None:  # and the pivots of H0(q = 0), for the setup's positive-definite check
            pk_sym = ca.SX.sym("pk", derive_fn.numel_in(0))
            derive_fn = ca.Function(
                derive_fn.name(),
                [pk_sym],
                _cse([derive_fn(pk_sym), pivots_at_zero(model, pk_sym[0:np_], folded)]),
                ["pk"],
                ["dk", "piv"],
            )
        pk_parts = [("p", np_)] + [(nm, s_.numel()) for nm, s_ in zip(step_names, step_in)]
        specs.append(
            FunctionSpec(
                derive_fn,
                "derive",
                law,
                reading,
                f"the parameter-only part of the controller step ({what}): dk from the packed parameters pk"
                + (
                    ""
                    if p_fixed is not None
                    else "; piv: the pivots of H0(q = 0), all > 0 exactly when it is "
                    "positive definite (the setup's check)"
                ),
                pk_parts=pk_parts,
            )
        )
        specs.append(
            FunctionSpec(
                step_fn,
                "step",
                law,
                reading,
                f"controller step, {what}; out = " + ", ".join(f"{nm}[{n}]" for nm in step_out_names),
                pk_parts=pk_parts,
                out_blocks=step_out_names,
            )
        )

        specs.append(
            FunctionSpec(
                sim_kernel(model, prefix, law, reading, fd_kernel, p_fixed, folded, friction),
                "sim",
                law,
                reading,
                f"closed-loop RK4 step, {what}",
            )
        )
    return specs
