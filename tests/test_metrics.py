"""derive.sim.metrics on signals whose answers are known."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from derive.sim.metrics import (
    PAPER_REQUIREMENTS,
    band_absolute,
    band_percent_of_initial,
    case_metrics,
    hf_power_share,
    max_abs_window,
    settling_time,
    steady_state_max,
    total_variation_per_second,
)
from derive.sim.reference import Case, SimResult

DT = 1e-3


def grid(T: float, dt: float = DT, t0: float = 0.0) -> np.ndarray:
    N = int(round(T / dt))
    return t0 + np.arange(N + 1) * dt


# --- settling time ------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [0.3, 0.5, 1.7])
@pytest.mark.parametrize("band", [0.05, 0.02, 0.005])
def test_settling_time_of_decaying_exponential(tau, band):
    t = grid(20.0)
    e = np.exp(-t / tau)
    exact = tau * math.log(1.0 / band)
    ts = settling_time(t, e, band)
    # sample resolution: the first sample at or after the exact crossing
    assert exact <= ts + 1e-12
    assert ts <= exact + DT + 1e-12
    # sign does not matter
    assert settling_time(t, -e, band) == ts


def test_settling_time_percent_band_and_columns():
    t = grid(10.0, t0=0.01)  # measured from t[0], not from 0
    tau = np.array([0.4, 0.8])
    e = np.array([-1.0, 2.0]) * np.exp(-(t[:, None] - t[0]) / tau)
    band = band_percent_of_initial(e, 2.0)
    np.testing.assert_allclose(band, [0.02, 0.04])
    ts = settling_time(t, e, band)
    exact = tau * math.log(50.0)
    assert ts.shape == (2,)
    assert np.all(exact <= ts + 1e-12) and np.all(ts <= exact + DT + 1e-12)
    assert band_percent_of_initial(e[:, 0], 5.0) == pytest.approx(0.05)


def test_settling_time_edge_cases():
    t = grid(1.0)
    assert settling_time(t, 0.001 * np.sin(t), 0.005) == 0.0  # always inside
    assert settling_time(t, np.ones_like(t), 0.5) == math.inf  # never settles
    late = np.zeros_like(t)
    late[-1] = 1.0
    assert settling_time(t, late, 0.5) == math.inf  # leaves the band at the last sample
    x = np.zeros_like(t)
    x[-1] = np.nan
    assert settling_time(t, x, 0.5) == math.inf  # NaN counts as outside
    x = np.zeros_like(t)
    x[100] = 1.0
    assert settling_time(t, x, 0.5) == pytest.approx(t[101])
    assert band_absolute(0.005) == 0.005
    with pytest.raises(ValueError):
        band_absolute(-1.0)
    with pytest.raises(ValueError):
        settling_time(t, x, -0.1)
    with pytest.raises(ValueError):
        settling_time(t[:-1], x, 0.1)


# --- windows ------------------------------------------------------------------------------
def test_steady_state_max_of_known_signals():
    t = grid(10.0)
    assert steady_state_max(t, np.exp(-t)) == pytest.approx(math.exp(-5.0), rel=1e-12)
    # |0.3 cos(2 pi t)| peaks at the integer times 5 ... 10, which are samples
    x = np.column_stack([0.3 * np.cos(2 * np.pi * t), -2.0 * np.exp(-t) + 0.0 * t])
    np.testing.assert_allclose(steady_state_max(t, x), [0.3, 2.0 * math.exp(-5.0)], rtol=1e-12)
    # the window is closed at both ends: a spike at exactly t = 10 is seen, one just before 5 is not
    y = np.zeros_like(t)
    y[-1] = 7.0
    y[4999] = 9.0
    assert steady_state_max(t, y) == 7.0
    assert max_abs_window(t, y, 4.999, 5.0) == 9.0
    # a ramp: max |x| over [2, 3] is at t = 3
    assert max_abs_window(t, -t, 2.0, 3.0) == pytest.approx(3.0)
    with pytest.raises(ValueError):
        max_abs_window(t, y, 20.0, 30.0)
    with pytest.raises(ValueError):
        max_abs_window(t, y, 3.0, 2.0)


# --- chattering measures ------------------------------------------------------------------
@pytest.mark.parametrize("A,f", [(1.0, 1.0), (2.0, 3.0), (0.5, 50.0)])
def test_total_variation_of_sine(A, f):
    T = 2.0  # whole periods of every f above
    t = grid(T)
    x = A * np.sin(2 * np.pi * f * t)
    tv = total_variation_per_second(t, x)
    # a sampled sine misses its peaks by at most dt/2: relative error <= (2 pi f dt/2)^2 / 2
    rel = (np.pi * f * DT) ** 2 / 2 + 1e-12
    assert tv == pytest.approx(4 * A * f, rel=max(rel, 1e-9))
    both = total_variation_per_second(t, np.column_stack([x, 2 * x]))
    np.testing.assert_allclose(both, [tv, 2 * tv], rtol=1e-12)
    with pytest.raises(ValueError):
        total_variation_per_second(t[:1], x[:1])


@pytest.mark.parametrize("window", ["hann", None])
def test_hf_power_share_of_sines(window):
    t = grid(2.0)[:-1]  # 2000 samples = whole periods of 3 Hz and 50 Hz
    lo = np.sin(2 * np.pi * 3.0 * t)
    hi = np.sin(2 * np.pi * 50.0 * t)
    assert hf_power_share(t, 1.5 + 2.0 * lo, f_cut=10.0, window=window) < 1e-9  # np.hanning is symmetric: tiny leakage
    assert hf_power_share(t, 0.7 * hi, f_cut=10.0, window=window) > 1 - 1e-9
    mix = 2.0 * lo + 0.5 * hi
    rel = 1e-6 if window else 1e-12  # Parseval is exact for the rectangular window
    assert hf_power_share(t, mix, 10.0, window=window) == pytest.approx(0.25 / 4.25, rel=rel)
    cols = hf_power_share(t, np.column_stack([lo, hi]), 10.0, window=window)
    np.testing.assert_allclose(cols, [0.0, 1.0], atol=1e-9)
    assert hf_power_share(t, np.ones_like(t), 10.0, window=window) == 0.0  # no power at all
    assert hf_power_share(t, hi, 600.0, window=window) == 0.0  # f_cut above Nyquist (500 Hz)


def test_hf_power_share_not_whole_periods_and_errors():
    t = grid(1.234)
    # 3.3 Hz over a non-integer number of periods: the Hann window keeps the leakage small
    assert hf_power_share(t, np.sin(2 * np.pi * 3.3 * t), 10.0) < 1e-4
    assert hf_power_share(t, np.sin(2 * np.pi * 77.7 * t), 10.0) > 1 - 1e-4
    with pytest.raises(ValueError):
        hf_power_share(np.array([0.0, 0.1, 0.3, 0.4, 0.5]), np.zeros(5))
    with pytest.raises(ValueError):
        hf_power_share(t, np.sin(t), window="kaiser")


# --- case_metrics -------------------------------------------------------------------------
def synthetic_result(case: Case, T: float = 10.0, alpha: float = 2.0) -> SimResult:
    """A record whose error is exactly e(t) = e0 exp(-alpha t) per joint."""
    t = grid(T)
    qr, qr_d, _ = case.reference(t)
    e0 = np.array([-1.0, 0.5])
    e = e0 * np.exp(-alpha * t[:, None])
    ed = -alpha * e
    tau = np.column_stack([np.sin(2 * np.pi * t), 0.1 * np.sin(2 * np.pi * 50 * t)])
    s = np.zeros_like(e)
    s[3500] = [0.25, -0.5]
    return SimResult(t=t, q=qr + e, qd=qr_d + ed, tau=tau, tausw=0 * tau, s=s)


def test_case_metrics_on_a_known_record():
    case = Case.paper(2)
    res = synthetic_result(case)
    m = case_metrics(res, case, PAPER_REQUIREMENTS)
    json.dumps(m, allow_nan=False)  # plain JSON
    assert m["n"] == 2 and m["t0"] == 0.0 and m["t_end"] == pytest.approx(10.0)
    j1, j2 = m["joints"]
    assert j1["e0"] == pytest.approx(-1.0) and j2["e0"] == pytest.approx(0.5)
    # settling: |e0| exp(-2 t) = band
    assert j1["settling_time_s"]["abs_0.005rad"] == pytest.approx(math.log(200.0) / 2, abs=DT)
    assert j2["settling_time_s"]["abs_0.005rad"] == pytest.approx(math.log(100.0) / 2, abs=DT)
    for jt in (j1, j2):
        assert jt["settling_time_s"]["pct_2"] == pytest.approx(math.log(50.0) / 2, abs=DT)
        assert jt["settling_time_s"]["pct_5"] == pytest.approx(math.log(20.0) / 2, abs=DT)
    assert j1["bands_rad"]["pct_2"] == pytest.approx(0.02)
    assert j2["bands_rad"]["pct_5"] == pytest.approx(0.025)
    assert j1["steady_max_abs_e_rad"] == pytest.approx(math.exp(-10.0))
    assert j2["steady_max_abs_ed_rad_s"] == pytest.approx(2 * 0.5 * math.exp(-10.0))
    assert j1["max_abs_tau"] == pytest.approx(1.0, rel=1e-6)
    assert j1["tau_total_variation_per_s"] == pytest.approx(4.0, rel=1e-4)
    assert j2["tau_total_variation_per_s"] == pytest.approx(4 * 0.1 * 50, rel=1e-3)
    assert j1["tau_hf_power_share"] < 1e-6 and j2["tau_hf_power_share"] > 1 - 1e-6
    assert j1["max_abs_s_window"] == 0.25 and j2["max_abs_s_window"] == 0.5
    # joint 1: 2 % band settles at ln(50)/2 = 1.96 s < 3, absolute band at 2.65 s < 3
    assert j1["met"] == {
        "settling_abs_0.005rad": True,
        "settling_pct_2": True,
        "settling_pct_5": True,
        "steady_abs_e": True,
        "steady_abs_ed": True,
    }
    assert m["all_met"]["all"] is True
    strict = case_metrics(res, case, {"settling_time_s": 2.0})
    assert strict["joints"][0]["met"]["settling_abs_0.005rad"] is False
    assert strict["joints"][0]["met"]["settling_pct_2"] is True
    assert strict["all_met"]["all"] is False
    with pytest.raises(ValueError):
        case_metrics(res, case, {"settling": 3.0})


def test_case_metrics_unsettled_and_short_records():
    case = Case.paper(2)
    res = synthetic_result(case, T=4.0)
    res.q[-1] += 1.0  # leaves every band at the last sample
    m = case_metrics(res, case)
    json.dumps(m, allow_nan=False)
    for jt in m["joints"]:
        assert jt["settling_time_s"]["abs_0.005rad"] is None
        assert jt["met"]["settling_pct_2"] is False
        # the steady-state window [5, 10] has no samples in a 4 s record
        assert jt["steady_max_abs_e_rad"] is None and jt["met"]["steady_abs_e"] is False
        assert jt["max_abs_s_window"] is not None  # [3, 4] of [3, 10] is covered
