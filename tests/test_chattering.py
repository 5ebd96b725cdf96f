"""The chattering benchmark's measurements: the metrics on signals whose values are known in
closed form, and the actuator lag of the sampled loop against its exact discretisation."""

from __future__ import annotations

import numpy as np
import pytest

from derive import PlanarChain
from derive.sim.reference import Case
from derive.studies.chattering import designed_gains, metrics, run_loop


class _Flat:
    n = 1

    def reference(self, t):
        z = np.zeros((np.size(t), 1))
        return z, z, z


@pytest.mark.parametrize("f_hz,amp", [(3.0, 2.0), (40.0, 0.5)])
def test_metrics_of_a_sine(f_hz, amp):
    """tau = A sin(2 pi f t): TV per second 4 A f, the power share above 10 Hz 0 or 1, peak A;
    q = 1e-3 sin(...) gives the steady max|e|, tau q' the work."""
    Ts = 1e-3
    t = Ts * np.arange(10001)
    tau = amp * np.sin(2 * np.pi * f_hz * t)[:, None]
    q = 1e-3 * np.cos(2 * np.pi * f_hz * t)[:, None]
    qd = np.ones_like(q)
    m = metrics(t, q, qd, tau, tau, _Flat(), t_ss=5.0)
    assert m["tv_per_s"] == pytest.approx(4 * amp * f_hz, rel=2e-3)
    assert m["hf_share"] == pytest.approx(1.0 if f_hz > 10 else 0.0, abs=1e-6)
    assert m["peak_tau"] == pytest.approx(amp, rel=5e-3)  # the sampled sine misses its crest by < 0.3 %
    assert m["ss_max_e"] == pytest.approx(1e-3, rel=1e-6)
    assert m["work"] == pytest.approx(Ts * np.abs(tau).sum(), rel=1e-12)


def test_actuator_lag_is_the_first_order_response(smc):
    """Over one sample the applied torque moves towards the held command as 1 - exp(-Ts / T_a)
    (the plant's RK4 integrates the lag to about (Ts / T_a)^5)."""
    lib = smc.lib(2).lib
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    case = Case.paper(2)
    g = designed_gains(nom, act, case, T=1.0)
    Ts, lag = 1e-3, 3e-3
    t, Q, QD, TC, TA = run_loop(lib, nom, act, case, "sta", None, g["sta-ss"], Ts=Ts, T=0.2, lag=lag, tau_limit=50.0)
    decay = np.exp(-Ts / lag)
    pred = TC[:-1] + (TA[:-1] - TC[:-1]) * decay
    assert np.abs(TA[1:] - pred).max() <= 1e-4 * np.abs(TC).max()
    assert np.abs(TC).max() <= 50.0 and np.abs(TA - TC).max() > 0.1  # the lag is really there
