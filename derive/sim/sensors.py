r"""What the controller sees: a sensor model between the plant and the sampled controller step.

Used by the MuJoCo engine (:mod:`derive.sim.mujoco`, docs/mujoco.md).  At every control
sample k (period dt) the plant's true joint angles q(t_k) go through

1. **quantisation** (``kind="encoder"``): an incremental encoder of ``counts_per_rev[i]``
   counts per revolution reads ``q_m = s floor(q / s)``, s = 2 pi / counts (a count is
   reported once the shaft has passed it);
2. **delay** of ``delay`` samples: the controller gets ``q_m[k - delay]`` (``q_m[0]`` before
   that), the latency of a bus or a filter;
3. **velocity and acceleration**: with ``signal = "exact"`` (the default of the ideal sensor)
   the plant's own q' and q'' at the sample (in MuJoCo ``qvel`` and ``qacc`` at t_k, the
   acceleration under the torque held over the interval that ends there); with ``signal =
   "difference"`` (the default, and the only choice, of the encoder) backward differences of
   what it got::

       qd_k  = (q_m[k] - q_m[k-1]) / dt,      qdd_k = (qd_k - qd_{k-1}) / dt

   (zero at the first sample(s): the run starts at rest), so the velocity lags by dt/2 and the
   acceleration by dt; then (after the differencing) Gaussian noise of standard deviation ``noise_qd`` [rad/s] and
   ``noise_qdd`` [rad/s^2] is added to each (seeded by ``seed``, one stream per run).

An **estimator** replaces step 3: any object with ``reset()`` and
``estimate(q_meas, tau_applied, dt) -> (q, qd, qdd)`` (``q_meas`` the quantised, delayed angles,
``tau_applied`` the torque held over the last sample interval); its outputs go to the
controller unchanged (the noise options apply to the exact and differenced signals, not to an
estimator's).

``kind="ideal"`` is exact angles (no quantisation); delay and noise still apply if given (the
exact signal is delayed with the angles).

A third signal models a velocity sensor, as the C engine's sampled mode (``smcgen sampled``)
does: ``signal = "velocity"``: q gets Gaussian noise ``noise_q`` and is rounded to a multiple of
``quant_q`` (0: not); q' is the plant's velocity with noise ``noise_qd`` rounded to
``quant_qd``; q'' is a first-order low-pass (cutoff ``filter_hz``, 0: none) of the difference of
that measured velocity, ``a += (1 - exp(-2 pi f dt)) ((v_k - v_{k-1}) / dt - a)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from ..model.validate import RobotError

__all__ = ["SensorModel", "SensorError", "Estimator", "Measurement", "SENSOR_KINDS", "SIGNALS"]

SENSOR_KINDS = ("ideal", "encoder")
SIGNALS = ("exact", "difference", "velocity")


class SensorError(RobotError):
    """A sensor model that cannot be used (one line)."""


class Estimator(Protocol):
    """What the engine accepts as a state estimator (replaces the differencing)."""

    def reset(self) -> None: ...

    def estimate(self, q_meas: np.ndarray, tau_applied: np.ndarray, dt: float) -> tuple: ...


@dataclass(frozen=True)
class SensorModel:
    """Sensor settings (module docstring).

    Parameters
    ----------
    kind : {"ideal", "encoder"}
    counts_per_rev : sequence of float, optional
        Encoder counts per revolution per joint (``kind="encoder"``; > 0).
    delay : int
        Samples of delay (>= 0).
    noise_qd, noise_qdd : float
        Standard deviations of the noise on the velocity and acceleration signals (>= 0).
    seed : int
        Seed of the noise.
    """

    kind: str = "ideal"
    counts_per_rev: tuple | None = None
    delay: int = 0
    noise_qd: float = 0.0
    noise_qdd: float = 0.0
    seed: int = 0
    signal: str | None = None
    noise_q: float = 0.0
    quant_q: float = 0.0
    quant_qd: float = 0.0
    filter_hz: float = 0.0

    def validate(self, n: int) -> "SensorModel":
        """Check against an n-joint robot; return self (SensorError, one line, otherwise)."""
        if self.kind not in SENSOR_KINDS:
            raise SensorError(f"unknown sensor {self.kind!r} (choose from {', '.join(SENSOR_KINDS)})")
        if self.kind == "encoder":
            if self.counts_per_rev is None:
                raise SensorError("the encoder sensor needs --counts-per-rev (counts per revolution per joint)")
            cpr = tuple(float(c) for c in self.counts_per_rev)
            if len(cpr) == 1 and n > 1:
                cpr = cpr * n
            if len(cpr) != n:
                raise SensorError(f"--counts-per-rev needs {n} values (one per joint), got {len(cpr)}")
            if not all(math.isfinite(c) and c > 0 for c in cpr):
                raise SensorError(f"encoder resolution must be > 0 counts per revolution, got {list(cpr)}")
            object.__setattr__(self, "counts_per_rev", cpr)
        elif self.counts_per_rev is not None:
            raise SensorError("--counts-per-rev needs --sensor encoder")
        sig = self.signal or ("exact" if self.kind == "ideal" else "difference")
        if sig not in SIGNALS:
            raise SensorError(f"unknown signal {sig!r} (choose from {', '.join(SIGNALS)})")
        if sig == "exact" and self.kind == "encoder":
            raise SensorError("an encoder measures angles only: its rates come from differences (signal 'difference')")
        object.__setattr__(self, "signal", sig)
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) or self.delay < 0:
            raise SensorError(f"the delay must be a whole number of samples >= 0, got {self.delay!r}")
        if sig != "velocity" and (self.noise_q or self.quant_q or self.quant_qd or self.filter_hz):
            raise SensorError("noise_q, quant_q, quant_qd and filter_hz belong to the velocity signal")
        if sig == "velocity" and self.kind == "encoder":
            raise SensorError("the velocity signal quantises q by quant_q: use it with the ideal sensor")
        for name in ("noise_qd", "noise_qdd", "noise_q", "quant_q", "quant_qd", "filter_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise SensorError(f"{name} must be a finite number >= 0, got {v!r}")
        return self

    def describe_q(self) -> str:
        """What the controller's q is (the sensor, its resolution and delay)."""
        q = (
            "exact q"
            if self.kind == "ideal"
            else "encoder q (" + ", ".join(f"{c:g}" for c in self.counts_per_rev) + " counts/rev)"
        )
        if self.delay:
            q += f" delayed {self.delay} samples"
        return q

    def acceleration(self, estimator_label: str | None = None) -> str:
        """Where the controller's q'' comes from (one phrase)."""
        if estimator_label is not None:
            return f"the estimator {estimator_label.split(' ')[0]}'s q''"
        if self.signal == "velocity":
            return "the low-passed difference of the measured velocity"
        if self.signal == "exact":
            return "the plant's acceleration at the sample (exact)"
        return "the second backward difference of the measured q"

    def describe(self, estimator: Any = None, label: str | None = None) -> str:
        """One phrase for the summary: what the controller's q, q' and q'' are."""
        q = self.describe_q()
        if estimator is not None:
            return f"{q}; q, q', q'' from the estimator {label or type(estimator).__name__}"
        if self.signal == "velocity":

            def extra(sd, step, unit):
                parts = ([f"noise sd {sd:g}"] if sd else []) + ([f"rounded to {step:g} {unit}"] if step else [])
                return (" with " + ", ".join(parts)) if parts else ""

            return (
                f"q{extra(self.noise_q, self.quant_q, 'rad')}; q' the plant's velocity"
                f"{extra(self.noise_qd, self.quant_qd, 'rad/s')}; q'' the backward difference of that q' through "
                + (f"a {self.filter_hz:g} Hz first-order low-pass" if self.filter_hz else "no filter")
                + (f"; delayed {self.delay} samples" if self.delay else "")
            )
        sig = (
            "q' and q'' exact (the plant's velocity and its acceleration at the sample under the held torque)"
            if self.signal == "exact"
            else "q' and q'' by backward differences of the measured q"
        )
        noise = [f"{name} noise sd {v:g}" for name, v in (("q'", self.noise_qd), ("q''", self.noise_qdd)) if v]
        return f"{q}; {sig}" + (" + " + ", ".join(noise) if noise else "")

    def measurement(self, n: int, q0: Sequence[float], dt: float, estimator: Any = None) -> "Measurement":
        """A fresh per-run measurement pipeline."""
        return Measurement(self.validate(n), n, np.asarray(q0, float), dt, estimator)


class Measurement:
    """The per-run state of a :class:`SensorModel` (ring buffer, last differences, noise stream).

    ``read(q_true, tau_applied)`` fills and returns the arrays ``q, qd, qdd`` (reused between
    calls: copy them to keep a value); ``q_meas`` is then the angle the sensor reported at that
    sample (quantised, delayed, with the velocity signal's noise and rounding), before any
    estimator: what a robot's log records.
    """

    def __init__(self, model: SensorModel, n: int, q0: np.ndarray, dt: float, estimator: Any = None):
        self.model, self.n, self.dt, self.estimator = model, n, float(dt), estimator
        self.step = None if model.kind == "ideal" else 2.0 * math.pi / np.asarray(model.counts_per_rev, float)
        self.ring = np.empty((model.delay + 1, n))
        self.exact = model.signal == "exact"
        self.ring_v = np.empty((model.delay + 1, n))
        self.ring_a = np.empty((model.delay + 1, n))
        self.k = 0
        self.q = np.empty(n)
        self.qd = np.zeros(n)
        self.qdd = np.zeros(n)
        self._q_prev = np.empty(n)
        self._v_prev = np.zeros(n)
        self._v = np.zeros(n)
        self.rng = np.random.default_rng(model.seed)
        self.noisy = model.noise_qd > 0 or model.noise_qdd > 0
        self.q_meas = self.q
        if estimator is not None:
            estimator.reset()

    def _velocity(self, q_true: np.ndarray, qd_true: np.ndarray):
        m, d = self.model, self.model.delay
        q = q_true + m.noise_q * self.rng.standard_normal(self.n) if m.noise_q else np.array(q_true)
        v = qd_true + m.noise_qd * self.rng.standard_normal(self.n) if m.noise_qd else np.array(qd_true)
        if m.quant_q:
            q = m.quant_q * np.floor(q / m.quant_q + 0.5)
        if m.quant_qd:
            v = m.quant_qd * np.floor(v / m.quant_qd + 0.5)
        slot, old = self.k % (d + 1), max(self.k - d, 0) % (d + 1)
        self.ring[slot] = q
        self.ring_v[slot] = v
        q, v = self.ring[old], self.ring_v[old]
        if self.k:
            a = 1.0 - math.exp(-2.0 * math.pi * m.filter_hz * self.dt) if m.filter_hz > 0 else 1.0
            self.qdd += a * ((v - self._v_prev) / self.dt - self.qdd)
        self._v_prev[:] = v
        self.q[:] = q
        self.qd[:] = v
        self.q_meas = self.q
        self.k += 1
        return self.q, self.qd, self.qdd

    def _quantised(self, q_true: np.ndarray) -> np.ndarray:
        if self.step is None:
            return q_true
        return self.step * np.floor(q_true / self.step)

    def read(self, q_true: np.ndarray, tau_applied: np.ndarray, qd_true=None, qdd_true=None):
        """The controller's ``(q, qd, qdd)`` at this sample (``qd_true``, ``qdd_true``: the
        plant's rates, used by the exact signal)."""
        d = self.model.delay
        qm = self._quantised(q_true)
        slot, old = self.k % (d + 1), max(self.k - d, 0) % (d + 1)
        self.ring[slot] = qm  # slot of sample j lives until sample j + d + 1 overwrites it
        seen = self.ring[old]
        self.q_meas = seen  # what the sensor reports at this sample (before any estimator)
        if self.model.signal == "velocity" and self.estimator is None:
            return self._velocity(q_true, qd_true)
        if self.exact and self.estimator is None:
            if d:
                self.ring_v[slot] = qd_true
                self.ring_a[slot] = qdd_true
                qd_true, qdd_true = self.ring_v[old], self.ring_a[old]
            self.q[:] = seen
            self.qd[:] = qd_true
            self.qdd[:] = qdd_true
            return self._noisy_out()
        if self.estimator is not None:
            q, qd, qdd = self.estimator.estimate(np.array(seen), np.array(tau_applied, dtype=float), self.dt)
            self.q[:], self.qd[:], self.qdd[:] = q, qd, qdd
            self.k += 1
            return self.q, self.qd, self.qdd
        if self.k == 0:
            self._v[:] = 0.0
            self._v_prev[:] = 0.0
        else:
            np.subtract(seen, self._q_prev, out=self._v)
            self._v /= self.dt
        np.subtract(self._v, self._v_prev, out=self.qdd)
        self.qdd /= self.dt
        self._v_prev[:] = self._v
        self._q_prev[:] = seen
        self.q[:] = seen
        self.qd[:] = self._v
        return self._noisy_out()

    def _noisy_out(self):
        """The rate and acceleration noise of the model added (seeded), the sample counted; the
        measured (q, qd, qdd)."""
        if self.noisy:
            if self.model.noise_qd:
                self.qd += self.model.noise_qd * self.rng.standard_normal(self.n)
            if self.model.noise_qdd:
                self.qdd += self.model.noise_qdd * self.rng.standard_normal(self.n)
        self.k += 1
        return self.q, self.qd, self.qdd
