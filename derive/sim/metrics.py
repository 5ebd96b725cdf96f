"""Performance metrics of closed-loop records: settling, steady state, chattering.

Pure numpy.  Every signal function takes a time vector ``t`` of shape (N,) and a signal ``x``
of shape (N,) or (N, n); a 2-D signal is treated column by column (one column per joint) and
gives an array of n results, a 1-D signal gives a float.

Conventions
-----------
* Time windows ``[t_from, t_to]`` are closed; a sample counts as inside if it lies within
  ``1e-6`` of a sample spacing of the window (so that ``t = 5.000000000000001`` is in
  ``[5, 10]``).  Windows only see the samples the record has: a record that ends at 8 s
  reports the steady state over [5, 8] s.
* Settling time is measured from the first sample, ``t[0]``, and has the resolution of one
  sample (no interpolation).
* The paper's requirements (section 5): settling time < 3 s; steady-state tracking errors
  |e| < 0.005 rad and |ė| < 0.1 rad/s.  "Settling time" is not defined there, so
  :func:`case_metrics` reports it for the ±0.005 rad band and for bands of 2 % and 5 % of the
  initial error, and "steady state" is t in [5, 10] s (see ``docs/conventions.md``).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

__all__ = [
    "PAPER_REQUIREMENTS",
    "band_absolute",
    "band_percent_of_initial",
    "settling_time",
    "max_abs_window",
    "steady_state_max",
    "total_variation_per_second",
    "hf_power_share",
    "case_metrics",
    "tracking_summary",
]

#: The paper's performance specifications (section 5 (b), (c)).
PAPER_REQUIREMENTS: dict[str, float] = {
    "settling_time_s": 3.0,  # settling time < 3 s
    "steady_abs_e_rad": 0.005,  # steady-state |e| < 0.005 rad
    "steady_abs_ed_rad_s": 0.1,  # steady-state |ė| < 0.1 rad/s
}


def _signal(t, x) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate; return (t, x as 2-D (N, n), was_1d)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    one_d = x.ndim == 1
    if one_d:
        x = x.reshape(-1, 1)
    if x.ndim != 2:
        raise ValueError(f"x must be 1-D or 2-D (N, n), got shape {x.shape}")
    if x.shape[0] != t.shape[0]:
        raise ValueError(f"t has {t.shape[0]} samples but x has {x.shape[0]}")
    if t.shape[0] == 0:
        raise ValueError("empty signal")
    return t, x, one_d


def _out(values: np.ndarray, one_d: bool):
    return float(values[0]) if one_d else values


def _window_mask(t: np.ndarray, t_from: float, t_to: float) -> np.ndarray:
    if t_to < t_from:
        raise ValueError(f"empty window: t_to = {t_to!r} < t_from = {t_from!r}")
    if t.shape[0] > 1:
        steps = np.diff(t)
        pos = steps[steps > 0]
        tol = 1e-6 * float(pos.min()) if pos.size else 0.0
    else:
        tol = 0.0
    return (t >= t_from - tol) & (t <= t_to + tol)


def band_absolute(value: float) -> float:
    """Band of ``±value`` in the signal's own unit (e.g. ``band_absolute(0.005)`` for ±0.005 rad).

    Parameters
    ----------
    value : float
        Half-width of the band, >= 0.

    Returns
    -------
    float
        ``value``, checked.
    """
    value = float(value)
    if not value >= 0 or not math.isfinite(value):
        raise ValueError(f"a band must be a finite number >= 0, got {value!r}")
    return value


def band_percent_of_initial(e, percent: float):
    """Band of ``percent`` % of the initial error magnitude, ``|e(t0)| * percent / 100``.

    Parameters
    ----------
    e : array_like, shape (N,) or (N, n)
        Error signal; its first sample (row) is the initial error.
    percent : float
        Band as a percentage (e.g. 2.0 for 2 %), >= 0.

    Returns
    -------
    float or numpy.ndarray of shape (n,)
        The band per column.  A zero initial error gives a zero band, which only a signal that
        is exactly zero from some time on settles into.
    """
    e = np.asarray(e, dtype=float)
    if e.ndim not in (1, 2) or e.shape[0] == 0:
        raise ValueError(f"e must be a non-empty 1-D or 2-D array, got shape {e.shape}")
    percent = float(percent)
    if not percent >= 0 or not math.isfinite(percent):
        raise ValueError(f"percent must be a finite number >= 0, got {percent!r}")
    b = np.abs(e[0]) * (percent / 100.0)
    return float(b) if e.ndim == 1 else b


def settling_time(t, e, band):
    """Time after which ``|e|`` stays within ``band`` for the rest of the record.

    With ``j`` the first sample index such that ``|e[i]| <= band`` for every ``i >= j``, the
    settling time is ``t[j] - t[0]`` (measured from the start of the record, with the
    resolution of one sample; no interpolation between samples).

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, increasing.
    e : array_like, shape (N,) or (N, n)
        Error signal (one column per joint).
    band : float or array_like of shape (n,)
        Half-width of the band (>= 0), per column or one for all.

    Returns
    -------
    float or numpy.ndarray of shape (n,)
        ``0.0`` if the signal is inside the band at every sample; ``numpy.inf`` if it never
        settles, i.e. the last sample is outside the band (a NaN sample counts as outside, so a
        signal ending in NaN gives ``inf`` too).
    """
    t, x, one_d = _signal(t, e)
    band = np.broadcast_to(np.asarray(band, dtype=float), (x.shape[1],))
    if np.any(~(band >= 0)):
        raise ValueError(f"band must be >= 0, got {band.tolist()}")
    out = np.empty(x.shape[1])
    for j in range(x.shape[1]):
        inside = np.abs(x[:, j]) <= band[j]
        outside = np.flatnonzero(~inside)
        if outside.size == 0:
            out[j] = 0.0
        elif outside[-1] == x.shape[0] - 1:
            out[j] = np.inf
        else:
            out[j] = t[outside[-1] + 1] - t[0]
    return _out(out, one_d)


def max_abs_window(t, x, t_from: float, t_to: float):
    """Maximum of ``|x|`` over the samples with ``t_from <= t <= t_to``.

    Parameters
    ----------
    t : array_like, shape (N,)
    x : array_like, shape (N,) or (N, n)
    t_from, t_to : float
        Closed window (see the module's conventions for the tolerance).

    Returns
    -------
    float or numpy.ndarray of shape (n,)
        NaN samples propagate (the result is NaN).

    Raises
    ------
    ValueError
        If no sample lies in the window.
    """
    t, xx, one_d = _signal(t, x)
    mask = _window_mask(t, float(t_from), float(t_to))
    if not mask.any():
        raise ValueError(f"no samples in the window [{t_from}, {t_to}] (record spans [{t[0]}, {t[-1]}])")
    return _out(np.max(np.abs(xx[mask]), axis=0), one_d)


def steady_state_max(t, x, t_from: float = 5.0, t_to: float = 10.0):
    """Steady-state peak: ``max |x|`` over ``t in [t_from, t_to]`` (default [5, 10] s).

    Parameters
    ----------
    t : array_like, shape (N,)
    x : array_like, shape (N,) or (N, n)
    t_from, t_to : float
        The steady-state window.

    Returns
    -------
    float or numpy.ndarray of shape (n,)

    See Also
    --------
    max_abs_window
    """
    return max_abs_window(t, x, t_from, t_to)


def total_variation_per_second(t, x):
    """Total variation per unit time, ``sum_k |x[k+1] - x[k]| / (t[-1] - t[0])``.

    A chattering measure: for ``A sin(2 pi f t)`` over whole periods it is ``4 A f``.

    Parameters
    ----------
    t : array_like, shape (N,), N >= 2
    x : array_like, shape (N,) or (N, n)

    Returns
    -------
    float or numpy.ndarray of shape (n,)
        In units of x per second.

    Raises
    ------
    ValueError
        If the record has fewer than two samples or zero duration.
    """
    t, xx, one_d = _signal(t, x)
    duration = float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0
    if not duration > 0:
        raise ValueError("total variation per second needs a record of positive duration")
    return _out(np.sum(np.abs(np.diff(xx, axis=0)), axis=0) / duration, one_d)


def hf_power_share(t, x, f_cut: float = 10.0, window: str | None = "hann"):
    """Share of a signal's power at frequencies above ``f_cut`` [Hz].

    The mean is removed, the signal is optionally multiplied by a window, and its one-sided
    power spectrum is taken with the FFT (``numpy.fft.rfft``) of the uniformly sampled
    record.  The result is ``sum of P(f) over f > f_cut`` divided by the sum over all f, with
    the one-sided weights (bins other than 0 and Nyquist counted twice).  With
    ``window=None`` this is, by Parseval, exactly the fraction of the (mean-removed) signal's
    energy above ``f_cut``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Uniformly spaced sample times (relative spread of the steps below 1e-6).
    x : array_like, shape (N,) or (N, n)
    f_cut : float
        Cut-off frequency [Hz], >= 0.
    window : {"hann", None}
        ``"hann"`` (default) tapers the record with a Hann window (``numpy.hanning``) before
        the FFT, which keeps the jump between the record's end and start (the FFT treats the
        record as periodic) from spreading spurious power to high frequencies; ``None`` uses
        the record as it is (rectangular window).

    Returns
    -------
    float or numpy.ndarray of shape (n,)
        In [0, 1]; 0 for a constant signal (no power at all).  0 when ``f_cut`` is at or
        above the Nyquist frequency.

    Raises
    ------
    ValueError
        On non-uniform sampling, fewer than 4 samples or an unknown window.
    """
    t, xx, one_d = _signal(t, x)
    N = t.shape[0]
    if N < 4:
        raise ValueError("hf_power_share needs at least 4 samples")
    steps = np.diff(t)
    h = float(np.mean(steps))
    if not h > 0 or np.max(np.abs(steps - h)) > 1e-6 * h:
        raise ValueError("hf_power_share needs uniformly sampled, increasing times")
    f_cut = float(f_cut)
    if not f_cut >= 0:
        raise ValueError(f"f_cut must be >= 0, got {f_cut!r}")
    y = xx - np.mean(xx, axis=0)
    if window == "hann":
        y = y * np.hanning(N)[:, None]
    elif window is not None:
        raise ValueError(f"unknown window {window!r} (choose 'hann' or None)")
    X = np.fft.rfft(y, axis=0)
    f = np.fft.rfftfreq(N, h)
    w = np.full(f.shape, 2.0)
    w[0] = 1.0
    if N % 2 == 0:
        w[-1] = 1.0
    P = (np.abs(X) ** 2) * w[:, None]
    total = P.sum(axis=0)
    high = P[f > f_cut].sum(axis=0)
    share = np.divide(high, total, out=np.zeros_like(total), where=total > 0)
    return _out(share, one_d)


def _num(v) -> float | None:
    """A JSON-able float: None for NaN and infinities."""
    v = float(v)
    return v if math.isfinite(v) else None


def case_metrics(
    result,
    case,
    requirements: Mapping[str, float] | None = None,
    *,
    steady_window: tuple[float, float] = (5.0, 10.0),
    s_window: tuple[float, float] = (3.0, 10.0),
    band_rad: float = 0.005,
    band_percents: tuple[float, ...] = (2.0, 5.0),
    f_cut: float = 10.0,
) -> dict[str, Any]:
    """All per-joint metrics of a closed-loop run, and the paper's requirements, as a dict.

    Parameters
    ----------
    result : derive.sim.reference.SimResult
        The record (``t``, ``q``, ``qd``, ``tau``, ``s`` are used).
    case : derive.sim.reference.Case
        Its reference; ``e = q - q_d(t)`` and ``ė = q̇ - q̇_d(t)`` are computed from it.
    requirements : mapping, optional
        Thresholds ``settling_time_s``, ``steady_abs_e_rad``, ``steady_abs_ed_rad_s``;
        missing keys default to :data:`PAPER_REQUIREMENTS`.
    steady_window : (float, float)
        Steady-state window [s] for |e| and |ė| (the paper's "steady state"; default [5, 10]).
    s_window : (float, float)
        Window [s] for max |S| (default [3, 10]).
    band_rad : float
        Absolute settling band [rad] (default 0.005).
    band_percents : tuple of float
        Settling bands as percentages of |e(t0)| (default 2 % and 5 %).
    f_cut : float
        Frequency [Hz] above which tau's power share is reported (default 10).

    Returns
    -------
    dict
        Plain JSON-able data::

            {"n", "t0", "t_end", "dt", "windows", "requirements",
             "joints": [{"joint", "e0", "ed0", "bands_rad", "settling_time_s",
                         "steady_max_abs_e_rad", "steady_max_abs_ed_rad_s", "max_abs_tau",
                         "tau_total_variation_per_s", "tau_hf_power_share",
                         "max_abs_s_window", "met"}, ...],
             "all_met"}

        ``settling_time_s`` and ``bands_rad`` are keyed ``"abs_0.005rad"``, ``"pct_2"``,
        ``"pct_5"``; a run that never settles has ``None`` there.  ``met`` holds booleans
        ``settling_<band>`` (settling time < the requirement), ``steady_abs_e`` and
        ``steady_abs_ed`` (strictly below the thresholds); a quantity that could not be
        measured (empty window, no settling) counts as not met.  ``all_met`` is per
        requirement kind over all joints, and ``"all"`` over every entry.
    """
    req = dict(PAPER_REQUIREMENTS)
    if requirements is not None:
        unknown = set(requirements) - set(PAPER_REQUIREMENTS)
        if unknown:
            raise ValueError(f"unknown requirement(s) {sorted(unknown)} (expected {sorted(PAPER_REQUIREMENTS)})")
        req.update({k: float(v) for k, v in requirements.items()})
    t = np.asarray(result.t, dtype=float)
    n = result.q.shape[1]
    qr, qr_d, _ = case.reference(t)
    e = result.q - qr
    ed = result.qd - qr_d

    band_keys = [f"abs_{band_rad:g}rad"] + [f"pct_{p:g}" for p in band_percents]
    bands = [np.full(n, band_absolute(band_rad))] + [band_percent_of_initial(e, p) for p in band_percents]
    settle = [settling_time(t, e, b) for b in bands]

    def windowed(x, win):
        try:
            return max_abs_window(t, x, *win)
        except ValueError:
            return np.full(n, np.nan)

    ss_e = windowed(e, steady_window)
    ss_ed = windowed(ed, steady_window)
    s_max = windowed(result.s, s_window)
    tau_max = np.max(np.abs(result.tau), axis=0)
    if t.shape[0] > 1:
        tv = total_variation_per_second(t, result.tau)
    else:
        tv = np.full(n, np.nan)
    try:
        hf = hf_power_share(t, result.tau, f_cut=f_cut)
    except ValueError:
        hf = np.full(n, np.nan)

    joints: list[dict[str, Any]] = []
    for j in range(n):
        met = {}
        for key, st in zip(band_keys, settle):
            met[f"settling_{key}"] = bool(np.isfinite(st[j]) and st[j] < req["settling_time_s"])
        met["steady_abs_e"] = bool(np.isfinite(ss_e[j]) and ss_e[j] < req["steady_abs_e_rad"])
        met["steady_abs_ed"] = bool(np.isfinite(ss_ed[j]) and ss_ed[j] < req["steady_abs_ed_rad_s"])
        joints.append(
            {
                "joint": j + 1,
                "e0": _num(e[0, j]),
                "ed0": _num(ed[0, j]),
                "bands_rad": {k: _num(b[j]) for k, b in zip(band_keys, bands)},
                "settling_time_s": {k: _num(st[j]) for k, st in zip(band_keys, settle)},
                "steady_max_abs_e_rad": _num(ss_e[j]),
                "steady_max_abs_ed_rad_s": _num(ss_ed[j]),
                "max_abs_tau": _num(tau_max[j]),
                "tau_total_variation_per_s": _num(tv[j]),
                "tau_hf_power_share": _num(hf[j]),
                "max_abs_s_window": _num(s_max[j]),
                "met": met,
            }
        )
    all_met = {k: all(jt["met"][k] for jt in joints) for k in joints[0]["met"]}
    all_met["all"] = all(all_met.values())
    dt = float(np.mean(np.diff(t))) if t.shape[0] > 1 else None
    return {
        "n": n,
        "t0": float(t[0]),
        "t_end": float(t[-1]),
        "dt": dt,
        "windows": {
            "steady_s": [float(v) for v in steady_window],
            "s_s": [float(v) for v in s_window],
            "f_cut_hz": float(f_cut),
        },
        "requirements": req,
        "joints": joints,
        "all_met": all_met,
    }


def tracking_summary(
    result, case, requirements: Mapping[str, float] | None = None, band_rad: float = 0.005
) -> dict[str, Any]:
    """Per-joint tracking verdict of a run of any length (what ``smcgen simulate`` prints).

    The steady state is the second half of the record, ``[t0 + (t_end - t0) / 2, t_end]``
    (the paper's [5, 10] s for its 10 s run from t0 = 0); a joint *tracks* when its steady
    max |e| and max |ė| are below the paper's thresholds (or ``requirements``).

    Parameters
    ----------
    result : derive.sim.reference.SimResult
    case : derive.sim.reference.Case
        The reference the errors are measured against.
    requirements : mapping, optional
        ``steady_abs_e_rad`` and ``steady_abs_ed_rad_s``; default :data:`PAPER_REQUIREMENTS`.
    band_rad : float
        Settling band [rad] (default 0.005).

    Returns
    -------
    dict
        ``{"steady_window": [a, b], "band_rad", "requirements", "joints": [{"joint",
        "steady_max_abs_e", "steady_max_abs_ed", "settling_time", "max_abs_tau", "tracks"}]}``;
        ``settling_time`` is None when the joint never settles into the band.
    """
    req = dict(PAPER_REQUIREMENTS)
    req.update(requirements or {})
    t = np.asarray(result.t, dtype=float)
    qr, qr_d, _ = case.reference(t)
    e = np.asarray(result.q) - qr
    ed = np.asarray(result.qd) - qr_d
    win = (float(t[0] + (t[-1] - t[0]) / 2.0), float(t[-1]))
    ss_e = np.atleast_1d(max_abs_window(t, e, *win))
    ss_ed = np.atleast_1d(max_abs_window(t, ed, *win))
    settle = np.atleast_1d(settling_time(t, e, band_rad))
    tau = np.max(np.abs(np.asarray(result.tau)), axis=0)
    joints = []
    for j in range(e.shape[1]):
        tracks = bool(ss_e[j] < req["steady_abs_e_rad"] and ss_ed[j] < req["steady_abs_ed_rad_s"])
        joints.append(
            {
                "joint": j + 1,
                "steady_max_abs_e": float(ss_e[j]),
                "steady_max_abs_ed": float(ss_ed[j]),
                "settling_time": _num(settle[j]),
                "max_abs_tau": float(tau[j]),
                "tracks": tracks,
            }
        )
    return {"steady_window": list(win), "band_rad": band_rad, "requirements": req, "joints": joints}
