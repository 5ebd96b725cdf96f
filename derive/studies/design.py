r"""Design tools: gains from a settling requirement, and W from the sliding condition (22).

Gains (design step 2)
---------------------
The ideal sliding motion :math:`S = \ddot e + K_v\dot e + K_p e = 0` with critical damping
(:math:`K_v = 2\alpha`, :math:`K_p = \alpha^2`) from the initial error :math:`(e_0, \dot e_0)` is
:math:`e(t) = (e_0 + (\dot e_0 + \alpha e_0)t)e^{-\alpha t}`.  :func:`alpha_for_settling` finds
per joint the smallest :math:`\alpha` whose settling time (last exit from the band) meets the
requirement.

W (design step 1, condition 22)
-------------------------------
With :math:`\Delta H = H_0 - H` etc., the lumped uncertainty is
:math:`\varphi = \Delta H\ddot q + \Delta M\dot q + \Delta G + d`, and on the sliding surface
:math:`\ddot q` is the commanded acceleration, so :math:`\varphi` is explicit along the ideal
sliding motion :math:`q = q_d + e`.  The condition for the sliding mode to exist (each
:math:`S_i` driven back to zero while the others stay on the surface) depends on the reading:

* ``lyapunov`` (:math:`S = H_0^{-1}\varphi - z`, eq. 19 exactly):
  :math:`W_i \ge |\tfrac{d}{dt}(H_0^{-1}\varphi)_i|` -- design step (1);
* ``step3`` (:math:`H_0 S = \varphi - \xi`, :math:`\dot\xi = H_0\,\mathrm{sgn}(S)W`):
  :math:`W_i \ge |(H_0^{-1}\dot\varphi)_i|` -- eq. (22) as printed;
* ``conventional`` (the laws ``smc-*``, :math:`S = \dot e + c e`, :math:`\tau_{sw} = -H_0\sigma(S)W`):
  :math:`\dot S = H_0^{-1}\varphi - \sigma(S)\circ W`, so :math:`W_i \ge |(H_0^{-1}\varphi)_i|` (no time
  derivative), evaluated along the first-order sliding motion :math:`e = e_0 e^{-ct}`;
* ``paper-literal`` (:math:`\dot\xi = \mathrm{sgn}(S)\circ(H_0 W)`): with only :math:`S_i \ne 0`,
  :math:`\dot S_i = (H_0^{-1}\dot\varphi)_i - \mathrm{sgn}(S_i)(H_0^{-1})_{ii}(H_0W)_i`, so
  :math:`(H_0 W)_i \ge |(H_0^{-1}\dot\varphi)_i| / (H_0^{-1})_{ii}`; W is proposed by scaling
  the step3 bound until this holds.

Joint terms (friction and armature): :math:`H_0, H` carry their chains' armature on the
diagonal, and :math:`\varphi` holds the friction mismatch between the compensation compiled
into the controller and the plant, :math:`f_{v0}u + f_{c0}\tanh(u/w) - f_v\dot q -
f_c\,\mathrm{sgn}(\dot q)` (:math:`w` = ``FRICTION_WIDTH``), where u is the velocity the
compensation uses (``[controller] friction_compensation``): the reference velocity
:math:`\dot q_d` (``reference``, the default) or the measured :math:`\dot q` (``measured``).
The bound is evaluated with the compensation actually compiled in, because the two differ
exactly where friction sets W.  The plant's sign jumps at every velocity reversal: its
derivative there (a Dirac impulse) is not in the bound, which holds between reversals only.
The smooth compensation's derivative :math:`f_{c0}\dot u/w` near :math:`u = 0` is its mirror
image: along the sliding motion :math:`\dot q = \dot q_d`, so with ``reference`` the
compensation and the plant's sign switch together and their difference is one pulse of
height at most :math:`f_c` and width about :math:`6w/|\ddot q_d|` per reversal, which the
feedback absorbs; counting its slope and not the jump it mirrors would make W a multiple of
:math:`f_{c0}/w` (thousands for a geared joint) for nothing.  With ``reference`` the slope is
therefore reported apart (``WBound.excluded``) and not part of W.  With ``measured`` the
compensation's velocity is the plant's own, which lags the reference at a reversal, and the
slope stays in the bound, as before (the evaluation grid ``dt_eval`` must then resolve the
time :math:`w / |\ddot q|` it takes to cross the smooth sign's width).  Each joint's
requirement where it binds is split into the terms of :data:`TERMS` (``WBound.terms``,
``WBound.shares``): rigid-body mismatch, friction, disturbance, compensation slope.

The time derivatives come from CasADi's forward-mode AD (``jtimes``) along the trajectory,
not from finite differences.  The disturbance enters either as the case's own signal or as
a worst case :math:`|d_j| \le \bar D_j`, :math:`|\dot d_j| \le \dot D_j`; the uncertainty is
a box of link parameters (explicit actual values, or intervals) whose corners and random
samples are all evaluated.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..codegen.plant import inverse_dynamics, mass_matrix
from ..model.chain import PlanarChain
from ..model.dynamics import derive_dynamics
from ..model.joint_terms import FRICTION_COMPENSATION, FRICTION_MODES, FRICTION_WIDTH
from ..model.params import param_count
from ..model.validate import RobotError
from .sliding import ideal_error, ideal_error_scalar

__all__ = [
    "ideal_error",
    "settling_time_ideal",
    "alpha_for_settling",
    "UncertaintyBox",
    "WBound",
    "condition_bound",
    "design_W",
    "sliding_trajectory",
]


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------
def settling_time_ideal(e0: float, ed0: float, alpha: float, band: float) -> float:
    """Last time |e(t)| >= band for the critically damped motion (0 if never), to 1e-9 s."""
    if band <= 0:
        raise ValueError("band must be > 0")
    a = float(alpha)

    def f(t):
        return abs(ideal_error_scalar(t, e0, ed0, a)) - band

    # |e| has at most one interior maximum and one zero: scan, then bisect the last crossing
    t_hi = 1.0 / a
    while f(t_hi) >= 0 or t_hi < 2.0 / a:
        t_hi *= 2.0
        if t_hi > 1e6:
            return math.inf
    grid = np.linspace(0.0, t_hi, 4001)
    vals = np.array([f(t) for t in grid])
    above = np.nonzero(vals >= 0)[0]
    if above.size == 0:
        return 0.0
    lo, hi = grid[above[-1]], grid[min(above[-1] + 1, grid.size - 1)]
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if f(mid) >= 0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return hi


def alpha_for_settling(e0: float, ed0: float, Ts: float, band: float, lo: float = 1e-3, hi: float = 1e4) -> float:
    """Smallest alpha (to 1e-9 relative) whose ideal settling time into ``band`` is <= Ts."""
    if settling_time_ideal(e0, ed0, hi, band) > Ts:
        raise RobotError(f"no alpha <= {hi:g} settles into ±{band:g} within {Ts:g} s from e0 = {e0:g}")
    if settling_time_ideal(e0, ed0, lo, band) <= Ts:
        return lo
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if settling_time_ideal(e0, ed0, mid, band) <= Ts:
            hi = mid
        else:
            lo = mid
        if hi / lo - 1 < 1e-10:
            break
    return hi


# ---------------------------------------------------------------------------------------------
# uncertainty
# ---------------------------------------------------------------------------------------------
#: The parameters an :class:`UncertaintyBox` may vary.
UNCERTAIN_FIELDS = ("l", "m", "lc", "I", "fv", "fc", "armature")


@dataclass(frozen=True)
class UncertaintyBox:
    """Intervals of the actual link parameters around the nominal ones.

    Parameters
    ----------
    nominal : PlanarChain
    rel : dict of str to float
        Relative half-widths, e.g. ``{"m": 0.3, "I": 0.3}`` (±30 %).
    abs : dict of str to float
        Absolute half-widths, e.g. ``{"lc": 0.1}`` (±0.1 m).  The uncertain parameters are
        ``l, m, lc, I`` and the joint terms ``fv, fc, armature`` (kept >= 0); the general link's
        lcy, offsets, senses and gx stay the nominal's.
    explicit : tuple of PlanarChain
        Explicit actual plants evaluated as well (e.g. Table A's actual column).
    """

    nominal: PlanarChain
    rel: dict = field(default_factory=dict)
    abs: dict = field(default_factory=dict)
    explicit: tuple = ()

    def intervals(self) -> dict:
        """{(name, k): (lo, hi)} of every uncertain parameter."""
        out = {}
        for name in UNCERTAIN_FIELDS:
            base = getattr(self.nominal, name)
            for k, v in enumerate(base):
                hw = self.rel.get(name, 0.0) * abs(v) + self.abs.get(name, 0.0)
                if hw > 0:
                    lo = v - hw
                    if name in ("l", "m"):
                        lo = max(lo, 1e-6 * max(abs(v), 1e-6))
                    if name in ("I", "fv", "fc", "armature"):
                        lo = max(lo, 0.0)
                    out[(name, k)] = (lo, v + hw)
        return out

    def _chain(self, values: dict) -> PlanarChain:
        d = {name: list(getattr(self.nominal, name)) for name in UNCERTAIN_FIELDS}
        for (name, k), v in values.items():
            d[name][k] = v
        import dataclasses
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # the geometry the box does not vary (offsets, senses, gravity) stays the nominal's
            return dataclasses.replace(self.nominal, **d)

    def samples(self, n_random: int = 200, seed: int = 0, max_corners: int = 4096) -> list:
        """Explicit plants, then the box's corners (all, or ``max_corners`` random ones), then
        ``n_random`` uniform samples; each a (label, PlanarChain)."""
        out = [(f"explicit[{i}]", c) for i, c in enumerate(self.explicit)]
        iv = self.intervals()
        keys = sorted(iv)
        if not keys:
            return out
        rng = np.random.default_rng(seed)
        n_corner = 2 ** len(keys)
        if n_corner <= max_corners:
            corners = itertools.product((0, 1), repeat=len(keys))
        else:
            corners = (tuple(rng.integers(0, 2, len(keys))) for _ in range(max_corners))
        for bits in corners:
            vals = {k: iv[k][b] for k, b in zip(keys, bits)}
            out.append(("corner " + "".join(map(str, bits)), self._chain(vals)))
        for i in range(n_random):
            vals = {k: float(rng.uniform(*iv[k])) for k in keys}
            out.append((f"random[{i}]", self._chain(vals)))
        return out


# ---------------------------------------------------------------------------------------------
# the bound
# ---------------------------------------------------------------------------------------------
def sliding_trajectory(case, alpha, t, q0=None, qd0=None):
    """q, q', q'', q''' along the ideal sliding motion from (q0, qd0) at t[0] (arrays (N, n))."""
    n = case.n
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    qd0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
    t = np.asarray(t, float)
    qr, qr_d, qr_dd = case.reference(t)
    w = case.omega
    qr_ddd = -np.asarray(case.a) * w**3 * np.cos(w * t.reshape(-1, 1))
    e0 = q0 - qr[0]
    ed0 = qd0 - qr_d[0]
    e, ed, edd, eddd = ideal_error(t - t[0], e0, ed0, alpha)
    return qr + e, qr_d + ed, qr_dd + edd, qr_ddd + eddd


def first_order_trajectory(case, c, t, q0=None, qd0=None):
    """q and its first three derivatives along the conventional sliding motion e = e0 exp(-c t)."""
    n = case.n
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    t = np.asarray(t, float)
    qr, qr_d, qr_dd = case.reference(t)
    w = case.omega
    qr_ddd = -np.asarray(case.a) * w**3 * np.cos(w * t.reshape(-1, 1))
    c = np.asarray(c, float)
    e0 = q0 - qr[0]
    ex = e0 * np.exp(-c * (t - t[0]).reshape(-1, 1))
    return qr + ex, qr_d - c * ex, qr_dd + c * c * ex, qr_ddd - c**3 * ex


_BOUND_CACHE: dict = {}

#: The terms of the lumped uncertainty a W requirement is split into (:attr:`WBound.terms`):
#: the rigid-body mismatch dH q'' + dM q' + dG (armature included), the friction mismatch
#: between the compensation and the plant (but the compensation's slope), the disturbance, and
#: the slope of the compensation's smooth sign, fc0 d/dt tanh(u / w).
TERMS = ("mismatch", "friction", "disturbance", "compensation slope")


def _bound_function(n: int) -> ca.Function:
    """CasADi Function of the terms the conditions need, for n links (cached).

    Inputs: the motion q and its first three derivatives, the velocity u of the friction
    compensation and its rate (the reference velocity and acceleration when the compensation
    is fed forward, q' and q'' when it is measured), the nominal and the actual chain.
    Outputs: for the rigid-body mismatch, the friction mismatch and the compensation's slope,
    d/dt(H0^-1 phi) (``dpsi_*``) and H0^-1 d/dt phi (``bphid_*``); H0^-1 phi of the first two
    (``psi_*``); A = d/dt H0^-1, B = H0^-1 and H0."""
    if n in _BOUND_CACHE:
        return _BOUND_CACHE[n]
    from ..codegen.plant import joint_friction, layout_slices

    model = derive_dynamics(n)
    sym = ca.SX.sym
    q, qd, qdd, qddd = sym("q", n), sym("qd", n), sym("qdd", n), sym("qddd", n)
    u, ud = sym("u", n), sym("ud", n)
    p0, pa = sym("p0", param_count(n)), sym("pa", param_count(n))
    zero = ca.SX.zeros(n)
    # the rigid-body mismatch: friction evaluated at zero velocity vanishes (tanh(0) = sgn(0) = 0)
    phi_r = inverse_dynamics(model, q, qd, qdd, p0, friction_width=FRICTION_WIDTH, friction_qd=zero) - inverse_dynamics(
        model, q, qd, qdd, pa, friction_qd=zero
    )
    # the controller's compensation (smooth sign, at u) minus the plant's friction (sign, at q')
    phi_f = joint_friction(u, p0, n, FRICTION_WIDTH) - joint_friction(qd, pa, n, 0.0)
    fc0 = layout_slices(p0, n)["fc"]
    comp_c = ca.vertcat(*[fc0[j] * ca.tanh(u[j] / FRICTION_WIDTH) for j in range(n)])
    H0 = mass_matrix(model, q, p0)
    B = ldl_inverse(H0)
    x = ca.vertcat(q, qd, qdd, u)
    xdot = ca.vertcat(qd, qdd, qddd, ud)
    slope = ca.mtimes(B, ca.jtimes(comp_c, x, xdot))  # the compensation's slope, its own term
    outs = {"dpsi_slope": slope, "bphid_slope": slope}
    for tag, phi in (("mismatch", phi_r), ("friction", phi_f)):
        psi = ca.mtimes(B, phi)
        off = slope if tag == "friction" else 0
        outs[f"dpsi_{tag}"] = ca.jtimes(psi, x, xdot) - off
        outs[f"bphid_{tag}"] = ca.mtimes(B, ca.jtimes(phi, x, xdot)) - off
        outs[f"psi_{tag}"] = psi
    H0dot = ca.reshape(ca.jtimes(ca.vec(H0), q, qd), n, n)
    A = -ca.mtimes(ca.mtimes(B, H0dot), B)
    names = [
        "dpsi_mismatch",
        "dpsi_friction",
        "dpsi_slope",
        "bphid_mismatch",
        "bphid_friction",
        "bphid_slope",
        "psi_mismatch",
        "psi_friction",
    ]
    f = ca.Function(
        "condition_terms",
        [q, qd, qdd, qddd, u, ud, p0, pa],
        [ca.cse(outs[k]) for k in names] + [ca.cse(A), ca.cse(B), ca.cse(H0)],
        ["q", "qd", "qdd", "qddd", "u", "ud", "p0", "pa"],
        names + ["A", "B", "H0"],
    )
    _BOUND_CACHE[n] = f
    return f


def ldl_inverse(H: ca.SX) -> ca.SX:
    """H^-1 of a symmetric positive definite SX matrix by LDL^T (for the design tool only)."""
    from ..codegen.plant import ldl_solve

    n = H.shape[0]
    cols = [ldl_solve(H, ca.DM.eye(n)[:, j])[0] for j in range(n)]
    return ca.horzcat(*cols)


@dataclass
class WBound:
    """The bound a reading's sliding condition puts on W, over time and uncertainty samples.

    Attributes
    ----------
    reading : str
    bound : numpy.ndarray, shape (n,)
        max over samples and time of the per-joint requirement (for ``paper-literal`` the
        torque-space requirement r_i; see the module docstring).
    where : list of (str, float)
        Per joint, the sample label and time at which the bound binds.
    per_sample : dict
        label -> per-joint maxima.
    t : numpy.ndarray
    worst_series : numpy.ndarray, shape (N, n)
        The requirement along the trajectory for the binding sample of each joint.
    h0 : list of numpy.ndarray
        For ``paper-literal``: H0(q(t)) along the trajectory (for checking a W).
    r_all : numpy.ndarray
        For ``paper-literal``: max over samples of r_i(t), shape (N, n).
    terms : list of dict
        Per joint, the magnitude of each of :data:`TERMS` where the bound binds.
    friction : str
        The friction compensation evaluated (``reference`` or ``measured``).
    excluded : dict
        Terms left out of the bound (the compensation's slope, per joint max, when the
        compensation is fed forward).
    """

    reading: str
    bound: np.ndarray
    where: list
    per_sample: dict
    t: np.ndarray
    worst_series: np.ndarray
    h0: list | None = None
    r_all: np.ndarray | None = None
    series: dict = field(default_factory=dict)
    terms: list = field(default_factory=list)
    friction: str = FRICTION_COMPENSATION
    excluded: dict = field(default_factory=dict)

    def shares(self, j: int) -> dict:
        """Joint j's requirement where it binds, split into :data:`TERMS`: each term's share of
        the sum of their magnitudes (the requirement is at most that sum, equal to it in the
        worst-case disturbance)."""
        tot = sum(self.terms[j].values())
        return {k: (v / tot if tot > 0 else 0.0) for k, v in self.terms[j].items()}

    def bound_after(self, t_from: float) -> np.ndarray:
        """The bound over t >= t_from only (e.g. after the initial transient)."""
        mask = self.t >= t_from - 1e-12
        if not mask.any():
            raise ValueError(f"no evaluation time at or after {t_from}")
        return np.max(np.stack([v[mask].max(axis=0) for v in self.series.values()]), axis=0)

    def satisfied_by(self, W) -> np.ndarray:
        """Per joint: does W meet the condition everywhere evaluated?"""
        W = np.asarray(W, float)
        if self.reading == "paper-literal":
            lhs = np.stack([h @ W for h in self.h0])  # (N, n)
            return np.all(lhs >= self.r_all, axis=0)
        return W >= self.bound

    def propose(self, margin: float) -> np.ndarray:
        """W meeting the condition with a factor ``margin`` (> 1) to spare."""
        if self.reading != "paper-literal":
            return margin * self.bound
        base = np.maximum(self.bound, 1e-12)
        lhs = np.stack([h @ base for h in self.h0])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(lhs > 0, self.r_all / lhs, np.inf)
        kappa = float(np.max(ratio))
        if not math.isfinite(kappa):
            raise RobotError("paper-literal: H0(q) W > 0 cannot be reached along this trajectory")
        return margin * kappa * base


def condition_bound(
    nominal: PlanarChain,
    samples: Sequence,
    case,
    alpha,
    reading: str = "lyapunov",
    T: float = 10.0,
    dt_eval: float = 0.01,
    t0: float = 0.0,
    disturbance: str = "bound",
    d_max=None,
    d_rate=None,
    q0=None,
    qd0=None,
    friction: str = FRICTION_COMPENSATION,
) -> WBound:
    """Evaluate the sliding condition of ``reading`` along the ideal sliding motion.

    Parameters
    ----------
    nominal : PlanarChain
        The controller's model H0, M0, G0.
    samples : sequence of (str, PlanarChain)
        Actual plants to evaluate (see :meth:`UncertaintyBox.samples`).
    case : derive.sim.reference.Case
        Reference and disturbance signal.
    alpha : sequence of float
    reading : {"lyapunov", "step3", "paper-literal", "conventional"}
        ``conventional`` is the condition of the laws ``smc-*`` (``alpha`` is then c); ``sta`` the
        bound L on |d/dt (H0^-1 phi)_i| of the super-twisting law, along the first-order sliding
        motion of S = e' + c e (``alpha`` is c; :mod:`~derive.studies.design_sta`).
    disturbance : {"bound", "case"}
        ``bound``: worst case over |d| <= d_max, |d'| <= d_rate (default: the case's
        amplitude D and D omega_d); ``case``: the case's own d(t).
    friction : {"reference", "measured"}
        The friction compensation compiled into the controller
        (``[controller] friction_compensation``): its velocity u is the reference's q_d'
        (``reference``) or the motion's q' (``measured``).  With ``reference`` the slope of
        the compensation's smooth sign is not part of the bound (module docstring: it is the
        reversal pulse, like the plant's jump); it is reported in :attr:`WBound.excluded`.
    """
    if reading not in ("lyapunov", "step3", "paper-literal", "conventional", "sta"):
        raise ValueError(f"unknown switching reading {reading!r}")
    if disturbance not in ("bound", "case"):
        raise ValueError(f"disturbance must be 'bound' or 'case', got {disturbance!r}")
    if friction not in FRICTION_MODES:
        raise ValueError(f"friction must be one of {', '.join(FRICTION_MODES)}, got {friction!r}")
    n = nominal.n
    N = int(round(T / dt_eval)) + 1
    t = t0 + dt_eval * np.arange(N)
    if reading in ("conventional", "sta"):
        q, qd, qdd, qddd = first_order_trajectory(case, alpha, t, q0, qd0)
    else:
        q, qd, qdd, qddd = sliding_trajectory(case, alpha, t, q0, qd0)
    if friction == "reference":
        _, u, ud = case.reference(t)
    else:
        u, ud = qd, qdd
    with_slope = friction == "measured"
    f = _bound_function(n).map(N)
    p0 = np.tile(np.asarray(nominal.as_vector()).reshape(-1, 1), (1, N))
    Dbar = np.abs(np.asarray(case.D, float)) if d_max is None else np.asarray(d_max, float)
    Drate = np.abs(np.asarray(case.D, float)) * abs(case.omega_d) if d_rate is None else np.asarray(d_rate, float)
    d = case.disturbance(t)
    ddot = np.asarray(case.D) * case.omega_d * np.cos(case.omega_d * t.reshape(-1, 1))
    per_sample, series, parts = {}, {}, {}
    h0_list = None
    r_all = None
    slope_max = np.zeros(n)
    for label, chain in samples:
        pa = np.tile(np.asarray(chain.as_vector()).reshape(-1, 1), (1, N))
        o = [np.asarray(v) for v in f(q.T, qd.T, qdd.T, qddd.T, np.asarray(u).T, np.asarray(ud).T, p0, pa)]
        dpsi_m, dpsi_f, dpsi_s, bphid_m, bphid_f, bphid_s, psi_m, psi_f, A, B, H0 = o
        A = A.reshape(n, N, n).transpose(1, 0, 2)  # (N, n, n)
        B = B.reshape(n, N, n).transpose(1, 0, 2)
        if reading == "conventional":
            mis, fri, slo = psi_m.T, psi_f.T, np.zeros((N, n))
            dist = np.einsum("kij,kj->ki", B, d) if disturbance == "case" else None
            dist_abs = np.abs(B) @ Dbar
        else:
            lyap = reading in ("lyapunov", "sta")
            mis, fri, slo = (dpsi_m.T, dpsi_f.T, dpsi_s.T) if lyap else (bphid_m.T, bphid_f.T, bphid_s.T)
            if disturbance == "case":
                dist = np.einsum("kij,kj->ki", B, ddot) + (np.einsum("kij,kj->ki", A, d) if lyap else 0)
            else:
                dist = None
                dist_abs = np.abs(B) @ Drate + (np.abs(A) @ Dbar if lyap else 0)
        slope_max = np.maximum(slope_max, np.abs(slo).max(axis=0))
        signed = mis + fri + (slo if with_slope else 0)
        req = np.abs(signed + dist) if dist is not None else np.abs(signed) + dist_abs
        comp = {
            "mismatch": np.abs(mis),
            "friction": np.abs(fri),
            "disturbance": np.abs(dist) if dist is not None else dist_abs,
            "compensation slope": np.abs(slo) if with_slope else np.zeros((N, n)),
        }
        if reading == "paper-literal":
            diag = np.einsum("kii->ki", B)
            req = req / diag
            comp = {k: v / diag for k, v in comp.items()}
            if h0_list is None:
                H0 = H0.reshape(n, N, n).transpose(1, 0, 2)
                h0_list = list(H0)
            r_all = req if r_all is None else np.maximum(r_all, req)
        per_sample[label] = req.max(axis=0)
        series[label] = req
        parts[label] = comp
    labels = list(per_sample)
    mat = np.stack([per_sample[lb] for lb in labels])  # (S, n)
    worst = mat.argmax(axis=0)
    bound = mat.max(axis=0)
    where, terms = [], []
    worst_series = np.empty((N, n))
    for j in range(n):
        lb = labels[worst[j]]
        k = int(np.argmax(series[lb][:, j]))
        where.append((lb, float(t[k])))
        worst_series[:, j] = series[lb][:, j]
        terms.append({name: float(parts[lb][name][k, j]) for name in TERMS})
    return WBound(
        reading=reading,
        bound=bound,
        where=where,
        per_sample=per_sample,
        t=t,
        worst_series=worst_series,
        h0=h0_list,
        r_all=r_all,
        series=series,
        terms=terms,
        friction=friction,
        excluded={} if with_slope else {"compensation slope": slope_max},
    )


def design_W(
    nominal: PlanarChain,
    box: UncertaintyBox,
    case,
    alpha,
    reading: str = "lyapunov",
    margin: float = 1.2,
    n_random: int = 200,
    seed: int = 0,
    **kw,
) -> tuple[np.ndarray, WBound]:
    """Propose W = margin x the bound over the box (corners + random samples + explicit)."""
    if not margin >= 1.0:
        raise ValueError(f"margin must be >= 1, got {margin!r}")
    wb = condition_bound(nominal, box.samples(n_random=n_random, seed=seed), case, alpha, reading, **kw)
    return wb.propose(margin), wb
