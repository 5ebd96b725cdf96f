"""The ``[sensors]`` table of a robot file: encoders, sample rate, delay, the state estimator.

::

    [sensors]
    counts_per_rev = [65536, 65536]   # encoder counts per joint revolution (one per joint, or one for all)
    rate_hz = 1000.0                  # sample rate of the control loop [Hz]
    delay_samples = 0                 # samples between measuring q and the controller using it
    velocity_noise = 1e-3             # optional: rad/s, arms with a velocity sensor
    estimator = "eso"                 # smcN_estimate's method: "eso" or "red"
    gains = [100.0, 100.0]            # optional: its gain per joint (eso: omega [rad/s]; red: L [rad/s^3])
    use_model = "constant"            # optional: the known acceleration: "constant" (default) B0 tau with
                                      #   B0 = H0(model_q)^-1; true: the nominal forward dynamics; false: none
    model_q = [1.0, 1.0]              # optional: the angles of B0 [rad] (default 1.0: the paper case's centre)
    lead = 1.0                        # optional: eso's output acceleration leads by this many samples

Everything but ``counts_per_rev`` has a default.  ``smcgen generate`` writes the estimator's
defaults into ``smcN_estimator_params`` (``{PU}ESTIMATOR_PARAMS_DEFAULT``), ``smcgen design``
chooses the gains from the encoder and the closed loop (docs/estimator.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from .laws import ESTIMATOR_NAMES as _ESTIMATOR_NAMES

__all__ = [
    "SensorSpec",
    "validate_sensors",
    "ESTIMATOR_NAMES",
    "DEFAULT_ESTIMATOR",
    "DEFAULT_GAIN",
    "MAX_DELAY_SAMPLES",
    "USE_MODEL_CODES",
    "DEFAULT_USE_MODEL",
    "DEFAULT_MODEL_Q",
]

#: the estimators of the generated C (derive.model.laws.ESTIMATORS, same order)
ESTIMATOR_NAMES = _ESTIMATOR_NAMES
#: the default estimator (chosen from benchmarks/bench_estimator.py, docs/estimator.md)
DEFAULT_ESTIMATOR = "eso"
#: the default gain per joint of each estimator (eso: omega [rad/s]; red: L [rad/s^3])
DEFAULT_GAIN = {"eso": 100.0, "red": 200.0}
#: the largest delay_samples accepted
MAX_DELAY_SAMPLES = 100

_KEYS = (
    "counts_per_rev",
    "rate_hz",
    "delay_samples",
    "velocity_noise",
    "estimator",
    "gains",
    "use_model",
    "model_q",
    "lead",
)
#: use_model's values and the C field's codes (smcN_estimator_params.use_model)
USE_MODEL_CODES = {False: 0, True: 1, "constant": 2}
#: the default use_model (benchmarks/bench_estimator.py: as accurate as the full model on MuJoCo,
#: at a fraction of the instructions; docs/estimator.md)
DEFAULT_USE_MODEL = "constant"
#: the default angles of the constant model [rad]: the centre c_k = 1 of the paper case's reference
DEFAULT_MODEL_Q = 1.0


@dataclass(frozen=True)
class SensorSpec:
    """The sensors of an arm and the estimator the generated C runs on them.

    Attributes
    ----------
    counts_per_rev : tuple of float
        Encoder counts per revolution, per joint (> 0).
    rate_hz : float
        Sample rate [Hz] (> 0).
    delay_samples : int
        Samples of measurement delay (0 ... MAX_DELAY_SAMPLES).
    velocity_noise : float or None
        Velocity sensor noise [rad/s] (None: no velocity sensor).
    estimator : str
        One of :data:`ESTIMATOR_NAMES`.
    gains : tuple of float or None
        The estimator's gain per joint; None: chosen by ``smcgen design`` (default
        :data:`DEFAULT_GAIN`).
    use_model : bool or "constant"
        The known acceleration of the prediction: ``"constant"`` B0 tau with the constant
        B0 = H0(model_q)^-1; True the nominal forward dynamics; False none (kinematic).
    model_q : tuple of float or None
        The angles of B0 [rad] (None: :data:`DEFAULT_MODEL_Q` for every joint).
    lead : float
        eso: samples by which the output acceleration leads (f0 + sigma + lead dt sigma').
    """

    counts_per_rev: tuple[float, ...]
    rate_hz: float = 1000.0
    delay_samples: int = 0
    velocity_noise: float | None = None
    estimator: str = DEFAULT_ESTIMATOR
    gains: tuple[float, ...] | None = None
    use_model: bool | str = DEFAULT_USE_MODEL
    lead: float = 1.0
    model_q: tuple[float, ...] | None = None

    @property
    def use_model_code(self) -> int:
        """use_model as the C field's code: 0 kinematic, 1 forward dynamics, 2 constant B0."""
        return USE_MODEL_CODES[self.use_model]

    def model_angles(self, n: int | None = None) -> tuple[float, ...]:
        """The angles of B0 [rad], per joint."""
        return self.model_q if self.model_q is not None else (DEFAULT_MODEL_Q,) * (n or self.n)

    @property
    def n(self) -> int:
        return len(self.counts_per_rev)

    @property
    def resolution(self) -> tuple[float, ...]:
        """One count [rad] per joint: 2 pi / counts_per_rev."""
        return tuple(2.0 * math.pi / c for c in self.counts_per_rev)

    @property
    def gain(self) -> tuple[float, ...]:
        """The gains, or the default of the estimator."""
        return self.gains if self.gains is not None else (DEFAULT_GAIN[self.estimator],) * self.n

    @classmethod
    def default(cls, n: int) -> "SensorSpec":
        """16-bit encoders at 1 kHz, no delay, the default estimator."""
        return cls(counts_per_rev=(65536.0,) * n)

    def as_dict(self) -> dict[str, Any]:
        return {
            "counts_per_rev": list(self.counts_per_rev),
            "rate_hz": self.rate_hz,
            "delay_samples": self.delay_samples,
            "velocity_noise": self.velocity_noise,
            "estimator": self.estimator,
            "gains": None if self.gains is None else list(self.gains),
            "use_model": self.use_model,
            "model_q": None if self.model_q is None else list(self.model_q),
            "lead": self.lead,
        }


def _number(k: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"'{k}' must be a finite number, got {v!r}")
    return float(v)


def _per_joint(k: str, v: Any, n: int) -> tuple[float, ...]:
    vals = v if isinstance(v, list) else [v]
    vals = [_number(f"{k}[{i + 1}]" if isinstance(v, list) else k, x) for i, x in enumerate(vals)]
    if len(vals) == 1:
        vals = vals * n
    if len(vals) != n:
        raise ValueError(f"'{k}' has {len(vals)} entries but the chain has n = {n} links")
    if any(x <= 0 for x in vals):
        raise ValueError(f"'{k}' entries must be > 0, got {vals}")
    return tuple(vals)


def validate_sensors(d: Mapping[str, Any], n: int) -> SensorSpec:
    """A ``[sensors]`` table as a :class:`SensorSpec`; ValueError with a one-line message
    (the key named in quotes) otherwise."""
    for k in d:
        if k not in _KEYS:
            raise ValueError(f"unknown key '{k}' (expected {', '.join(_KEYS)})")
    if "counts_per_rev" not in d:
        raise ValueError("'counts_per_rev' is required (encoder counts per revolution, per joint)")
    counts = _per_joint("counts_per_rev", d["counts_per_rev"], n)
    out: dict[str, Any] = {"counts_per_rev": counts}
    if "rate_hz" in d:
        out["rate_hz"] = _number("rate_hz", d["rate_hz"])
        if out["rate_hz"] <= 0:
            raise ValueError(f"'rate_hz' must be > 0, got {d['rate_hz']!r}")
    if "delay_samples" in d:
        v = d["delay_samples"]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_DELAY_SAMPLES:
            raise ValueError(f"'delay_samples' must be an integer in 0 ... {MAX_DELAY_SAMPLES}, got {v!r}")
        out["delay_samples"] = int(v)
    if "velocity_noise" in d:
        out["velocity_noise"] = _number("velocity_noise", d["velocity_noise"])
        if out["velocity_noise"] < 0:
            raise ValueError(f"'velocity_noise' must be >= 0, got {d['velocity_noise']!r}")
    if "estimator" in d:
        if d["estimator"] not in ESTIMATOR_NAMES:
            raise ValueError(f"unknown 'estimator' {d['estimator']!r} (known: {', '.join(ESTIMATOR_NAMES)})")
        out["estimator"] = d["estimator"]
    if "gains" in d:
        out["gains"] = _per_joint("gains", d["gains"], n)
    if "use_model" in d:
        if not (isinstance(d["use_model"], bool) or d["use_model"] == "constant"):
            raise ValueError(f"'use_model' must be true, false or \"constant\", got {d['use_model']!r}")
        out["use_model"] = d["use_model"]
    if "model_q" in d:
        v = d["model_q"]
        vals = v if isinstance(v, list) else [v] * n
        vals = [_number(f"model_q[{i + 1}]" if isinstance(v, list) else "model_q", x) for i, x in enumerate(vals)]
        if len(vals) != n:
            raise ValueError(f"'model_q' has {len(vals)} entries but the chain has n = {n} links")
        out["model_q"] = tuple(vals)
    if "lead" in d:
        out["lead"] = _number("lead", d["lead"])
        if not 0 <= out["lead"] <= MAX_DELAY_SAMPLES + 1:
            raise ValueError(f"'lead' must be in 0 ... {MAX_DELAY_SAMPLES + 1} samples, got {d['lead']!r}")
    return SensorSpec(**out)
