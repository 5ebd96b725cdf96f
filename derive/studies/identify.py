r"""Identification of the base parameters from logged runs: excitation, filtering, least squares.

Pipeline (docs/identification.md)
---------------------------------
1. :func:`design_excitation`: a finite Fourier series per joint (period ``T``, ``harmonics``
   harmonics of ``wf = 2 pi / T``) around ``q0``, scaled into the joint limits ``|q - q0| <= qlim``
   and the rate limit ``|qd| <= qd_max``; among seeded random coefficient sets, refined by a
   seeded random search, the one whose base regressor (:mod:`derive.model.regressor`) on the
   trajectory has the smallest condition number.
2. :func:`read_log`: a CSV log with columns ``t, q1..qn, tau1..taun`` and optionally
   ``dq1..dqn``, ``ddq1..ddqn``.
3. :func:`estimate_derivatives`: rates and accelerations the log lacks are estimated from q by a
   centred Savitzky-Golay filter (least-squares polynomial of degree 4 over a window of ``w``
   samples, ``w`` odd, evaluated at the centre): zero phase, exact for polynomials of degree
   <= 4, implemented with numpy only (used by :func:`predict`); the ``(w - 1) / 2`` samples at
   either end are dropped.
4. :func:`identify`: weighted least squares of the base parameters on *parallel-filtered* data.
   The regressor is evaluated on every raw sample (rates and accelerations the log lacks from
   the central first and second differences of q), then one zero-phase low-pass filter ``S``
   (:func:`smoothing_coefficients`) is applied to the torque and to every regressor column, so
   that both sides of ``tau = Y theta`` see the same filter even where Y is nonlinear in q, qd,
   qdd.  ``S`` is the smoother for which ``S`` after the central second difference *is* the
   degree-4 Savitzky-Golay second derivative of window ``w``: the acceleration columns carry
   that filter's (small) noise, and ``S[Y]`` is exact through the jumps of qdd at the
   rate reversals, where the Coulomb torque jumps by ``2 fc``.  The torque is the one a digital
   controller logs, held over ``[t_k, t_k+1)``: the second difference at ``t_k`` averages qdd
   over ``[t_k-1, t_k+1]``, i.e. the held torques ``(tau_k-1 + tau_k) / 2`` (``torque_hold``;
   off for torques sampled from a continuous signal).  Near a rate reversal the Coulomb term
   ``fc sign(qd)`` is not what the joint feels (stiction, a sign the noise decides), so each
   joint's rows are left out of the fit wherever the filter's support holds a sample whose rate
   (a short Savitzky-Golay derivative, about w / 5 samples) is below ``REVERSAL_FRACTION`` of
   that joint's RMS rate: the standard exclusion of low-velocity samples.  Ordinary least
   squares, then each joint's rows weighted by the inverse of its residual variance.  Standard
   errors from a heteroscedasticity- and autocorrelation-consistent (Newey-West, Bartlett
   weights, lag ``w``) covariance, because the filtered residuals are correlated over one
   window (measured: conservative, the noise-induced scatter is 0.2 - 0.7 of it).
5. :func:`consistent_chain`: a physically consistent chain (m > 0, I >= 0, fv, fc, armature >= 0)
   whose base parameters are the identified ones, chosen next to the prior (the robot file's
   masses; the unidentifiable beta_1 (g = 0) and the split of J_1 + ia_1 from the prior).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from ..model import regressor as rg
from ..model.chain import PlanarChain
from ..model.validate import RobotError

__all__ = [
    "LogError",
    "Excitation",
    "Log",
    "Identification",
    "fourier",
    "design_excitation",
    "savgol_coefficients",
    "savgol",
    "smoothing_coefficients",
    "estimate_derivatives",
    "read_log",
    "identify",
    "consistent_chain",
    "predict",
    "LOG_LIMIT",
    "REVERSAL_FRACTION",
]

#: Largest log accepted [bytes].
LOG_LIMIT = 256 << 20

#: Default Savitzky-Golay polynomial degree.
SG_DEGREE = 4

#: A joint's rows are left out of the fit where the filter's support holds a rate below this
#: fraction of the joint's RMS rate (:func:`identify`: the Coulomb model fails at reversals).
REVERSAL_FRACTION = 0.05


class LogError(ValueError):
    """A log that cannot be used; the message (one line) says which row or column and why."""


# --- excitation ------------------------------------------------------------------------------
def fourier(a: np.ndarray, b: np.ndarray, q0: np.ndarray, wf: float, t: np.ndarray):
    """A finite Fourier series and its derivatives.

    ``q_i = q0_i + sum_k a_ik / (wf k) sin(wf k t) - b_ik / (wf k) cos(wf k t)``, so that the
    rate is ``sum_k a_ik cos(wf k t) + b_ik sin(wf k t)``.

    Parameters
    ----------
    a, b : numpy.ndarray
        Coefficients, shape (n, harmonics).
    q0 : numpy.ndarray
        Offsets, shape (n,).
    wf : float
        Fundamental angular frequency [rad/s].
    t : numpy.ndarray
        Times [s], shape (N,).

    Returns
    -------
    (q, qd, qdd)
        Each (N, n).
    """
    k = np.arange(1, a.shape[1] + 1, dtype=float)
    wt = wf * np.outer(t, k)  # (N, H)
    s, c = np.sin(wt), np.cos(wt)
    wk = wf * k
    q = q0 + s @ (a / wk).T - c @ (b / wk).T
    qd = c @ a.T + s @ b.T
    qdd = -s @ (a * wk).T + c @ (b * wk).T
    return q, qd, qdd


@dataclass(frozen=True)
class Excitation:
    """An excitation trajectory and the conditioning of its base regressor.

    Attributes
    ----------
    t, q, qd, qdd : numpy.ndarray
        Samples (N,) and (N, n).
    a, b : numpy.ndarray
        Fourier coefficients (n, harmonics).
    cond : float
        Condition number of the base regressor on the search grid.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    a: np.ndarray
    b: np.ndarray
    cond: float

    def csv_text(self) -> str:
        """The trajectory as CSV: ``t, q1..qn, dq1..dqn, ddq1..ddqn``, numbers by repr."""
        n = self.q.shape[1]
        head = (
            ["t"]
            + [f"q{i}" for i in range(1, n + 1)]
            + [f"dq{i}" for i in range(1, n + 1)]
            + [f"ddq{i}" for i in range(1, n + 1)]
        )
        rows = [",".join(head)]
        for k in range(self.t.size):
            vals = [self.t[k], *self.q[k], *self.qd[k], *self.qdd[k]]
            rows.append(",".join(repr(float(v)) for v in vals))
        return "\n".join(rows) + "\n"


def _fit_limits(a, b, q0, wf, tg, qlim, qd_max):
    q, qd, _ = fourier(a, b, q0, wf, tg)
    sq = np.max(np.abs(q - q0), axis=0) / qlim
    sd = np.max(np.abs(qd), axis=0) / qd_max
    scale = 1.0 / np.maximum(np.maximum(sq, sd), 1e-300)
    return a * scale[:, None], b * scale[:, None]


def _base_regressor(chain, q, qd, qdd, lateral: bool) -> np.ndarray:
    """The base regressor (N, n, nb) of ``chain``'s geometry (l, offset, sense, g, gx)."""
    gm = rg.geometry(chain)
    return rg.base_regressor(gm.pop("l"), gm.pop("g"), q, qd, qdd, lateral=lateral, **gm)


def _cond(chain, a, b, q0, wf, tg) -> float:
    q, qd, qdd = fourier(a, b, q0, wf, tg)
    lateral = rg.is_lateral(chain)
    Yb = _base_regressor(chain, q, qd, qdd, lateral).reshape(
        -1, len(rg.base_names(chain.n, rg.has_gravity(chain), lateral))
    )
    sv = np.linalg.svd(Yb, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf


def design_excitation(
    chain: PlanarChain,
    qlim,
    qd_max,
    q0=None,
    T: float = 10.0,
    harmonics: int = 4,
    dt: float = 1e-3,
    candidates: int = 40,
    refine: int = 60,
    seed: int = 0,
) -> Excitation:
    """Fourier excitation within the limits with a small base-regressor condition number.

    Parameters
    ----------
    chain : PlanarChain
        Geometry (l, offset, sense, g, gx) of the regressor and, through ``lcy != 0``, whether
        the gamma are base parameters; the link masses play no role.
    qlim, qd_max : sequence of float
        Per joint: largest excursion |q - q0| [rad] and rate |qd| [rad/s].
    q0 : sequence of float, optional
        Centre of the excursions (default 0).
    T : float
        Period and duration [s]; ``wf = 2 pi / T``.
    harmonics : int
        Harmonics per joint.
    dt : float
        Sample step of the written trajectory [s].
    candidates, refine : int
        Seeded random coefficient sets tried, then random-search refinement steps.
    seed : int
        Seed: the same arguments give the same trajectory.

    Returns
    -------
    Excitation
        Samples ``t = 0, dt, ..., T`` and the condition number of the base regressor there
        (evaluated on 400 samples of one period).
    """
    n = chain.n
    qlim, qd_max = np.asarray(qlim, float), np.asarray(qd_max, float)
    q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    wf = 2.0 * math.pi / T
    tg = np.linspace(0.0, T, 400, endpoint=False)
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(candidates):
        a, b = _fit_limits(*rng.normal(size=(2, n, harmonics)), q0, wf, tg, qlim, qd_max)
        c = _cond(chain, a, b, q0, wf, tg)
        if best is None or c < best[0]:
            best = (c, a, b)
    step = 0.3
    for _ in range(refine):
        c0, a0, b0 = best
        scale = np.max(np.abs(np.concatenate([a0, b0], axis=1)))
        a, b = _fit_limits(
            a0 + step * scale * rng.normal(size=a0.shape),
            b0 + step * scale * rng.normal(size=b0.shape),
            q0,
            wf,
            tg,
            qlim,
            qd_max,
        )
        c = _cond(chain, a, b, q0, wf, tg)
        if c < c0:
            best = (c, a, b)
        else:
            step *= 0.97
    c, a, b = best
    N = int(round(T / dt))
    t = np.arange(N + 1) * dt
    # the limits were met on the search grid; make them hold on the written samples too
    a2, b2 = _fit_limits(a, b, q0, wf, t, qlim, qd_max)
    if np.any(np.abs(a2) < np.abs(a)) or np.any(np.abs(b2) < np.abs(b)):
        shrink = np.minimum(
            1.0, np.max(np.abs(np.concatenate([a2, b2], 1)), 1) / np.max(np.abs(np.concatenate([a, b], 1)), 1)
        )
        a, b = a * shrink[:, None], b * shrink[:, None]
        c = _cond(chain, a, b, q0, wf, tg)
    q, qd, qdd = fourier(a, b, q0, wf, t)
    return Excitation(t=t, q=q, qd=qd, qdd=qdd, a=a, b=b, cond=c)


# --- filtering -------------------------------------------------------------------------------
def savgol_coefficients(window: int, degree: int, deriv: int, dt: float) -> np.ndarray:
    """Centred Savitzky-Golay weights.

    Parameters
    ----------
    window : int
        Odd number of samples w; h = (w - 1) / 2.
    degree : int
        Degree of the least-squares polynomial.
    deriv : int
        Order of the derivative (0: smoothing).
    dt : float
        Sample step [s].

    Returns
    -------
    numpy.ndarray
        c (w,): ``sum_j c_j x[k + j - h]`` is the ``deriv``-th derivative at sample k of the
        least-squares polynomial through samples k - h .. k + h.
    """
    h = (window - 1) // 2
    x = np.arange(-h, h + 1, dtype=float)
    V = np.vander(x, degree + 1, increasing=True)  # (w, d+1)
    pinv = np.linalg.pinv(V)  # row r: coefficient of x^r
    return pinv[deriv] * math.factorial(deriv) / dt**deriv


def savgol(x: np.ndarray, window: int, degree: int, deriv: int, dt: float) -> np.ndarray:
    """Apply the centred Savitzky-Golay filter along axis 0.

    Parameters
    ----------
    x : numpy.ndarray
        Samples, shape (N, ...).
    window, degree, deriv, dt
        As in :func:`savgol_coefficients`.

    Returns
    -------
    numpy.ndarray
        The N - window + 1 interior samples (the first is sample h).
    """
    c = savgol_coefficients(window, degree, deriv, dt)
    N = x.shape[0]
    out = np.zeros((N - window + 1,) + x.shape[1:])
    for j in range(window):
        out += c[j] * x[j : N - window + 1 + j]
    return out


def smoothing_coefficients(window: int, degree: int = SG_DEGREE) -> np.ndarray:
    """The parallel filter of :func:`identify`: the smoother behind the Savitzky-Golay second derivative.

    The centred SG second-derivative weights ``d`` (window w, unit step) annihilate constants and
    ramps, so they factor as ``d = [1, -2, 1] * k`` (a convolution) with ``k`` of length w - 2:
    ``k`` is their double cumulative sum.  Applied after the central second difference of the
    samples, ``k`` *is* the SG second derivative; applied to the torque and to the regressor's
    columns it is a zero-phase low-pass filter: ``sum k = 1``, first moment 0, second moment
    -1/6 sample^2 (a signal's curvature moves it by -dt^2/6 times that curvature, the central
    second difference's own error with the opposite sign), and for long windows its weights
    fall towards 0 at the ends (w = 101: end weights about 0.6 % of the largest).

    Parameters
    ----------
    window : int
        Odd SG window w (at least degree + 2).
    degree : int
        SG polynomial degree.

    Returns
    -------
    numpy.ndarray
        k, shape (w - 2,), symmetric.
    """
    d = savgol_coefficients(window, degree, 2, 1.0)
    return np.cumsum(np.cumsum(d))[: window - 2]


def _fir(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``sum_j c_j x[k + j]`` along axis 0: the N - len(c) + 1 samples where it is defined."""
    N, w = x.shape[0], c.size
    out = np.zeros((N - w + 1,) + x.shape[1:])
    for j in range(w):
        out += c[j] * x[j : N - w + 1 + j]
    return out


def _sampling(t, window: int, degree: int) -> float:
    """The log's step; LogError on a bad window, too few rows or non-uniform sampling."""
    if window % 2 == 0 or window < degree + 2:
        raise LogError(f"the filter window must be odd and at least {degree + 2} samples, got {window}")
    if t.size < window + 1:
        raise LogError(f"the log has {t.size} rows, fewer than the filter window + 1 = {window + 1}")
    dts = np.diff(t)
    dt = float(np.mean(dts))
    if np.max(np.abs(dts - dt)) > 0.01 * dt:
        raise LogError("the time steps of the log vary by more than 1 %: the derivative filter needs uniform sampling")
    return dt


def estimate_derivatives(t, q, tau, dq=None, ddq=None, window: int = 101, degree: int = SG_DEGREE):
    """Rates and accelerations from q where the log lacks them, all on the interior samples.

    The same centred window smooths tau, q and any given rates and accelerations, so that every
    column of the regression sees the same zero-phase filter.

    Parameters
    ----------
    t : numpy.ndarray
        Times (N,), uniformly spaced within 1 %.
    q, tau : numpy.ndarray
        (N, n).
    dq, ddq : numpy.ndarray, optional
        Logged rates and accelerations (N, n).
    window : int
        Odd window in samples.
    degree : int
        Polynomial degree.

    Returns
    -------
    (t, q, qd, qdd, tau)
        On samples h .. N - 1 - h.

    Raises
    ------
    LogError
        On a bad window, too few rows or non-uniform sampling.
    """
    dt = _sampling(t, window, degree)
    h = (window - 1) // 2
    sm = lambda x: savgol(x, window, degree, 0, dt)  # noqa: E731
    qd = savgol(q, window, degree, 1, dt) if dq is None else sm(dq)
    qdd = savgol(q, window, degree, 2, dt) if ddq is None else sm(ddq)
    return t[h : t.size - h], sm(q), qd, qdd, sm(tau)


# --- logs ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Log:
    """A parsed log: time, joint angles, optional rates, accelerations and torques.

    Attributes
    ----------
    t : numpy.ndarray
        (N,), strictly increasing.
    q : numpy.ndarray
        (N, n).
    dq, ddq, tau : numpy.ndarray or None
        (N, n) when logged.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray | None
    ddq: np.ndarray | None
    tau: np.ndarray | None


def read_log(path, n: int, need_tau: bool = True, min_rows: int = 10) -> Log:
    """Read a CSV log (header row, then numbers) for an n-joint robot.

    Parameters
    ----------
    path : str or Path
        The log (read with :func:`derive.model.safeio.read_text_limited`, at most LOG_LIMIT bytes).
    n : int
        Number of joints.
    need_tau : bool
        Whether ``tau1..taun`` are required.
    min_rows : int
        Fewest data rows accepted.

    Returns
    -------
    Log

    Raises
    ------
    LogError
        One line: unreadable file, missing or non-numeric columns, NaN or inf, too few rows,
        non-increasing time.
    """
    from ..model.safeio import InputError, read_text_limited, shown_path

    ps = shown_path(path)
    try:
        text = read_text_limited(path, LOG_LIMIT, "log")
    except InputError as exc:
        raise LogError(str(exc)) from None
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise LogError(f"{ps}: empty log (expected a header t, q1..q{n}, tau1..tau{n})")
    head = [c.strip() for c in rows[0]]
    col = {}
    for j, name in enumerate(head):
        if name in col:
            raise LogError(f"{ps}:1: column {ascii(name)} appears twice")
        col[name] = j
    need = ["t"] + [f"q{i}" for i in range(1, n + 1)] + ([f"tau{i}" for i in range(1, n + 1)] if need_tau else [])
    for name in need:
        if name not in col:
            raise LogError(
                f"{ps}:1: missing column {name!r} (a log needs t, q1..q{n}{', tau1..tau' + str(n) if need_tau else ''})"
            )
    data = np.empty((len(rows) - 1, len(head)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(head):
            raise LogError(f"{ps}:{r}: {len(row)} fields but the header has {len(head)}")
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise LogError(
                    f"{ps}:{r}: column {ascii(head[j])} is not a number: {ascii(cell.strip()[:40])}"
                ) from None
            if not math.isfinite(v):
                raise LogError(f"{ps}:{r}: column {ascii(head[j])} is {cell.strip()} (NaN and inf are refused)")
            data[r - 2, j] = v
    if data.shape[0] < min_rows:
        raise LogError(f"{ps}: {data.shape[0]} data rows, fewer than the {min_rows} needed")
    t = data[:, col["t"]]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        raise LogError(f"{ps}:{bad[0] + 3}: time does not increase (t = {t[bad[0] + 1]!r} after {t[bad[0]]!r})")

    def block(prefix, required):
        names = [f"{prefix}{i}" for i in range(1, n + 1)]
        present = [nm in col for nm in names]
        if not any(present) and not required:
            return None
        if not all(present):
            raise LogError(
                f"{ps}:1: missing column {names[present.index(False)]!r} (give all of {prefix}1..{prefix}{n} or none)"
            )
        return data[:, [col[nm] for nm in names]]

    return Log(t=t, q=block("q", True), dq=block("dq", False), ddq=block("ddq", False), tau=block("tau", False))


# --- least squares ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Identification:
    """Identified base parameters and their statistics.

    Attributes
    ----------
    names : list of str
        Base parameter names (:func:`derive.model.regressor.base_names`).
    theta, se : numpy.ndarray
        Estimates and standard errors.
    cond : float
        Condition number of the (unweighted) base regressor.
    rms : numpy.ndarray
        Residual RMS per joint [N m] (against the filtered torque).
    t, tau, tau_pred : numpy.ndarray
        The samples used, filtered measured and predicted torque.
    window : int
        Filter window in samples.
    """

    names: list
    theta: np.ndarray
    se: np.ndarray
    cond: float
    rms: np.ndarray
    t: np.ndarray
    tau: np.ndarray
    tau_pred: np.ndarray
    window: int

    def summary(self) -> str:
        """Table of the base parameters with standard errors, condition number, residual RMS."""
        lines = [f"{'parameter':>10} {'value':>14} {'std error':>12}"]
        for nm, v, s in zip(self.names, self.theta, self.se):
            lines.append(f"{nm:>10} {v:14.6g} {s:12.3g}")
        lines.append(f"condition number of the base regressor: {self.cond:.4g}")
        lines.append("residual RMS per joint [N m]: " + ", ".join(f"{r:.4g}" for r in self.rms))
        return "\n".join(lines)


def _raw_samples(log: Log, window: int, torque_hold: bool):
    """The raw samples 1 .. N0 - 2 that :func:`identify` and :func:`predict` both evaluate the
    model on, paired with the torques the same way: q; rates and accelerations as logged or by
    central differences of q; the torque, averaged over the two samples the second difference
    spans when it is held (``torque_hold``; not when accelerations are logged), None without
    torques; and the rate that decides the Coulomb sign (logged, or a short Savitzky-Golay
    derivative, about w / 5 samples: little noise, little smearing of the reversal)."""
    dt = _sampling(log.t, window, SG_DEGREE)
    Q = log.q
    N0 = log.t.size
    q = Q[1:-1]
    qd = (Q[2:] - Q[:-2]) / (2.0 * dt) if log.dq is None else log.dq[1:-1]
    tau = None
    if log.ddq is None:
        qdd = (Q[2:] - 2.0 * Q[1:-1] + Q[:-2]) / (dt * dt)
        if log.tau is not None:
            tau = 0.5 * (log.tau[:-2] + log.tau[1:-1]) if torque_hold else log.tau[1:-1]
    else:
        qdd = log.ddq[1:-1]
        tau = None if log.tau is None else log.tau[1:-1]
    if log.dq is None:
        ws = max(SG_DEGREE + 3, (window // 5) | 1)
        hs = (ws - 1) // 2
        vs = np.empty_like(q)
        vs[hs - 1 : N0 - 1 - hs] = savgol(Q, ws, SG_DEGREE, 1, dt)
        vs[: hs - 1], vs[N0 - 1 - hs :] = vs[hs - 1], vs[N0 - 2 - hs]
    else:
        vs = qd
    return q, qd, qdd, tau, vs


def identify(
    chain: PlanarChain, log: Log, window: int = 101, lateral: bool | None = None, torque_hold: bool = True
) -> Identification:
    """Weighted least squares of the base parameters of ``chain``'s geometry from ``log``.

    Parallel filtering (module docstring, docs/identification.md): the base regressor on every
    raw sample (q; rates and accelerations as logged or from central differences of q; the
    Coulomb columns the sign of a short Savitzky-Golay rate), then the torque and every column
    filtered by :func:`smoothing_coefficients`; each joint's rows near its rate reversals are
    left out (:data:`REVERSAL_FRACTION`).

    Parameters
    ----------
    chain : PlanarChain
        Gives the geometry: l, offset, sense and gravity g, gx (the prior's masses play no role
        here).  A payload is part of its last link.
    log : Log
        Must have tau.
    window : int
        Savitzky-Golay window in samples (odd): the acceleration filter is the SG second
        derivative of this window.
    lateral : bool, optional
        Whether the first moments across the links (gamma = m lcy) are base parameters; default:
        when the prior has some ``lcy != 0`` (a prior with every ``lcy = 0`` asserts the paper's
        link, centres of mass on the joint lines).
    torque_hold : bool
        Whether ``tau_k`` is held over ``[t_k, t_k+1)`` (a digital controller's command, the
        default): then the accelerations estimated from q at ``t_k`` are paired with
        ``(tau_k-1 + tau_k) / 2``.  False: torques sampled from a continuous signal, used as
        logged.  Without estimated accelerations (``ddq`` logged) the torques are used as logged.

    Returns
    -------
    Identification

    Raises
    ------
    LogError
        No torques, too few rows, non-uniform sampling, a joint whose rate never leaves the
        reversal band (its friction cannot be identified).
    """
    if log.tau is None:
        raise LogError("the log has no tau1..taun columns: nothing to identify from")
    n = chain.n
    lateral = rg.is_lateral(chain) if lateral is None else bool(lateral)
    names = rg.base_names(n, rg.has_gravity(chain), lateral)
    nb = len(names)
    N0 = log.t.size
    q, qd, qdd, tau, vs = _raw_samples(log, window, torque_hold)
    Y = _base_regressor(chain, q, qd, qdd, lateral)  # (N0 - 2, n, nb)
    fcs = slice(nb - n, nb)
    Y[:, :, fcs] = np.eye(n)[None] * np.sign(vs)[:, None, :]
    # the parallel filter on torque and columns: samples h .. N0 - 1 - h of the log
    c = smoothing_coefficients(window)
    Yf, tauf = _fir(Y, c), _fir(tau, c)
    h = (window - 1) // 2
    t = log.t[h : N0 - h]
    N = t.size
    # reversal band: joint j's row at sample k is left out when the filter's support holds a
    # rate of joint j below REVERSAL_FRACTION of its RMS rate
    vmin = REVERSAL_FRACTION * np.sqrt(np.mean(vs * vs, axis=0))
    keep = _fir((np.abs(vs) <= vmin).astype(float), np.ones(c.size)) == 0.0  # (N, n)
    if (t.size - window) * n < 2 * nb or int(np.sum(keep)) < 2 * nb:
        raise LogError(f"after filtering {t.size} samples remain, too few for {nb} base parameters")
    for j in range(n):
        if not np.any(keep[:, j]):
            raise LogError(
                f"joint {j + 1}'s rate never leaves the reversal band (|qd| <= {vmin[j]:.3g} "
                f"rad/s within every filter window): its friction cannot be identified"
            )
    X = Yf.reshape(-1, nb)
    y = tauf.reshape(-1)
    m = keep.reshape(-1).astype(float)
    colscale = np.maximum(np.sqrt(np.mean((X * X) * m[:, None], axis=0)), 1e-300)
    Xs = X / colscale * m[:, None]
    ym = y * m
    th0 = np.linalg.lstsq(Xs, ym, rcond=None)[0] / colscale
    res0 = (ym - (X * m[:, None]) @ th0).reshape(N, n)
    cnt = np.maximum(np.sum(keep, axis=0), 1)
    var = np.maximum(np.sum(res0 * res0, axis=0) / cnt, 1e-300)
    wj = np.tile(1.0 / np.sqrt(var), N)  # row weights (sqrt of 1/sigma^2); left-out rows are 0 in Xs
    Xw, yw = Xs * wj[:, None], ym * wj
    ths, *_ = np.linalg.lstsq(Xw, yw, rcond=None)
    theta = ths / colscale
    ew = yw - Xw @ ths
    # Newey-West covariance of the scaled estimate: the scores s_t = sum over joints x e
    sc = (Xw * ew[:, None]).reshape(N, n, nb).sum(axis=1)
    S = sc.T @ sc
    L = window
    for lag in range(1, min(L, N - 1) + 1):
        w = 1.0 - lag / (L + 1.0)
        G = sc[:-lag].T @ sc[lag:]
        S += w * (G + G.T)
    Ainv = np.linalg.inv(Xw.T @ Xw)
    cov = Ainv @ S @ Ainv
    se = np.sqrt(np.maximum(np.diag(cov), 0.0)) / colscale
    sv = np.linalg.svd(X, compute_uv=False)
    pred = (X @ theta).reshape(N, n)
    rms = np.sqrt(np.mean((tauf - pred) ** 2, axis=0))
    return Identification(
        names=names,
        theta=theta,
        se=se,
        cond=float(sv[0] / sv[-1]),
        rms=rms,
        t=t,
        tau=tauf,
        tau_pred=pred,
        window=window,
    )


def consistent_chain(prior: PlanarChain, names, theta, margin: float = 1e-3) -> tuple[PlanarChain, list]:
    """A physically consistent chain with base parameters ``theta`` (as far as they allow).

    Masses, from the tip inwards: ``max(lam * prior mass, the least mass that keeps the link's
    inertia about its centre of mass >= 0)``, with ``lam = 1`` if the masses beyond every link a
    leave at least 5 % of J_a to the link itself, else the largest lam in [0, 1] that does
    (bisection); ``h_1`` and ``hy_1`` (unidentifiable without gravity), the ``hy`` when the gamma
    were not identified, and the armature of joint 1 are taken from the prior; negative friction
    or armature estimates are set to 0.  The geometry (l, offset, sense, g, gx) is the prior's;
    the centres of mass across the links are ``lcy = hy / m``.  A payload of the prior is
    identified as part of the last link: the chain returned has none (its last link is the
    composite).

    Returns
    -------
    (PlanarChain, notes)
        The chain and the list of adjustments made (for the user).

    Raises
    ------
    RobotError
        When no positive masses reproduce the identified J and beta.
    """
    n, l = prior.n, np.asarray(prior.l)
    v = dict(zip(names, np.asarray(theta, float)))
    notes = []

    def nonneg(key, default=0.0):
        x = v.get(key, default)
        if x < 0:
            notes.append(f"{key} = {x:.4g} < 0 set to 0")
            return 0.0
        return float(x)

    fv = [nonneg(f"fv{k}") for k in range(1, n + 1)]
    fc = [nonneg(f"fc{k}") for k in range(1, n + 1)]
    ia = [prior.armature[0]] + [nonneg(f"ia{k}") for k in range(2, n + 1)]
    J = [v["J1+ia1"] - ia[0]] + [v[f"J{k}"] for k in range(2, n + 1)]
    m_prior = np.asarray(prior.m, float)
    beta1 = v.get("beta1", prior.m[0] * prior.lc[0] + l[0] * float(np.sum(m_prior[1:])))
    beta = [beta1] + [v[f"beta{k}"] for k in range(2, n + 1)]
    hy = np.array([v.get(f"gamma{a + 1}", prior.m[a] * prior.lcy[a]) for a in range(n)])
    keep = 0.05  # each link keeps at least 5 % of J_a as its own inertia about its joint
    for a in range(n):
        if J[a] <= 0:
            raise RobotError(
                f"the identified J{a + 1} = {J[a]:.4g} is not positive: no physical chain gives these base parameters"
            )

    def attempt(lam):
        """From the tip: m_a = max(lam * prior, the least mass with I_a >= 0); None if a J_a is exceeded."""
        m, h, Ib, tail = np.zeros(n), np.zeros(n), np.zeros(n), 0.0
        for a in range(n - 1, -1, -1):
            Ib[a] = J[a] - l[a] ** 2 * tail
            if Ib[a] < keep * J[a]:
                return None
            h[a] = prior.m[0] * prior.lc[0] if a == 0 and "beta1" not in v else beta[a] - l[a] * tail
            # I = Ib - (h^2 + hy^2) / m >= 0
            m[a] = max(lam * m_prior[a], (h[a] ** 2 + hy[a] ** 2) / Ib[a] * (1.0 + margin), 1e-6)
            tail += m[a]
        return m, h, Ib

    got = attempt(1.0)
    if got is None:  # the prior's masses are too heavy for the identified J: the largest scale that fits
        if attempt(0.0) is None:
            raise RobotError(
                "no positive masses with inertias >= 0 give the identified base parameters (J and "
                "beta out of proportion)"
            )
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if attempt(mid) is not None else (lo, mid)
        got = attempt(lo)
    m, h, Ib = got
    for a in range(n):
        if not math.isclose(m[a], m_prior[a], rel_tol=1e-12):
            notes.append(f"m{a + 1} = {m[a]:.4g} instead of the prior's {m_prior[a]:.4g} so that every I >= 0")
    lc, lcy = h / m, hy / m
    I = np.maximum(Ib - (h * h + hy * hy) / m, 0.0)
    ch = PlanarChain(
        l=prior.l,
        m=m.tolist(),
        lc=lc.tolist(),
        I=I.tolist(),
        g=prior.g,
        gx=prior.gx,
        lcy=lcy.tolist(),
        offset=prior.offset,
        sense=prior.sense,
        fv=fv,
        fc=fc,
        armature=ia,
    )
    return ch, notes


def write_figure(res: Identification, path) -> None:
    """Measured (filtered) against predicted torque per joint, as a PNG without metadata.

    Parameters
    ----------
    res : Identification
        The result to plot.
    path : str or Path
        The PNG (written atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_file

    n = res.tau.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.2 * n), sharex=True, squeeze=False)
    for j in range(n):
        ax = axes[j, 0]
        ax.plot(res.t, res.tau[:, j], lw=1.0, label="measured (filtered)")
        ax.plot(res.t, res.tau_pred[:, j], lw=0.8, ls="--", label="identified model")
        ax.set_ylabel(f"tau{j + 1} [N m]")
        ax.set_title(f"joint {j + 1}: residual RMS {res.rms[j]:.3g} N m", fontsize=9)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png", metadata={"Software": None})
    plt.close(fig)


def predict(chain: PlanarChain, log: Log, window: int = 101, torque_hold: bool = True):
    """Torques ``chain`` (with its joint terms) predicts on a log, paired with the logged
    torques exactly as :func:`identify` pairs them.

    The model torque is evaluated on the same raw samples as :func:`identify`'s regressor
    (:func:`_raw_samples`: central differences where the log lacks rates or accelerations, the
    Coulomb sign of the short Savitzky-Golay rate), and the same zero-phase filter S
    (:func:`smoothing_coefficients`) is applied to it and to the logged torque, held-averaged
    when ``torque_hold``.  So the RMS of ``tau_logged - tau_pred`` of the chain ``identify``
    returns, on its training log, is ``identify``'s residual RMS.

    Parameters
    ----------
    chain : PlanarChain
        The model.
    log : Log
        Angles (and rates, accelerations if logged); torques optional.
    window : int
        Savitzky-Golay window in samples, as in :func:`identify`.
    torque_hold : bool
        As in :func:`identify` (``--torque held`` / ``sampled``).

    Returns
    -------
    (t, tau_pred, tau_logged)
        On the samples the filter leaves (``(window - 1) / 2`` dropped at either end);
        ``tau_logged`` is the filtered logged torque there, or None.
    """
    q, qd, qdd, tau, vs = _raw_samples(log, window, torque_hold)
    fc = np.asarray(getattr(chain, "fc", None) or np.zeros(chain.n), float)
    model = rg.torque(chain, q, qd, qdd, fc=np.zeros(chain.n)) + fc * np.sign(vs)
    c = smoothing_coefficients(window)
    h = (window - 1) // 2
    t = log.t[h : log.t.size - h]
    return t, _fir(model, c), None if tau is None else _fir(tau, c)
