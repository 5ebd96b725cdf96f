"""What a robot description may be: its errors, names, magnitude bands and usability.

Every number and string of a robot file or option is checked once, where it enters
(docs/trust.md): :class:`RobotError` says why in one line, :class:`RobotWarning` flags what is
usable but unusual.  Here live the rules that are not a single field's: the name rule, the
magnitude bands of every SI quantity, the conditioning of H(q) (:func:`check_usable`), and the
checks of a robot file's ``[case]``, ``[limits]`` and ``joints``.  Numbers only: no sympy, no
CasADi.
"""

from __future__ import annotations

import math
import re
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from .inertia import mass_matrix
from .params import PARAM_LAYOUT

if TYPE_CHECKING:
    from .chain import PlanarChain

__all__ = [
    "RobotError",
    "RobotWarning",
    "NAME_RULE",
    "check_name",
    "derived_name",
    "BAND",
    "check_band",
    "as_floats",
    "check_usable",
    "validate_case",
    "validate_limits",
    "validate_joint_names",
    "CASE_VECTORS",
    "CASE_SCALARS",
    "LIMIT_KEYS",
]


class RobotError(ValueError):
    """A robot description (arguments or file) that cannot be used; the message says why."""


class RobotWarning(UserWarning):
    """A robot description that is usable but unusual (e.g. a centre of mass beyond the link);
    from a robot file the message starts with ``FILE:LINE: [table]`` like a :class:`RobotError`."""


# --- what input may be (docs/trust.md) ------------------------------------------------------
#: A robot's ``name`` lands in C comments, Markdown, Make/CMake comments and TOML: it must match
#: this pattern (whole string), which no context can misread.
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
NAME_RULE = "1 to 64 ASCII characters: a letter, then letters, digits, '_' or '-'"


def check_name(value: Any, what: str = "'name'") -> str:
    """Return ``value`` if it obeys :data:`NAME_RULE`.

    Raises
    ------
    RobotError
        ``WHAT must be <the rule>; got <value, escaped>`` otherwise (also for non-strings).
    """
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        shown = ascii(value) if len(ascii(value)) <= 80 else ascii(value)[:70] + "..."
        raise RobotError(f"{what} must be {NAME_RULE}; got {shown}")
    return value


def derived_name(base: str, suffix: str) -> str:
    """``base + suffix`` within the 64 characters of :data:`NAME_RULE` (``base`` is shortened).

    Used for the names ``design`` (``_design``) and ``montecarlo`` (``_runK``) write back.
    """
    return check_name(base[: 64 - len(suffix)] + suffix)


#: Every nonzero number a robot file or an option gives lies in a magnitude band of its SI unit
#: (docs/trust.md).  Top edge 1e6 (1e18 for I and tau_max, of dimension kg m^2): with n <= 30 (the
#: generator's MAX_N) every entry of H is at most n^3 * 1e18 ~ 2.7e22, so the largest torque term
#: H0 (Kp |e| + W) with |e| <= pi, Kp = alpha^2 <= 1e12, is ~3e35, inside float's 3.4e38 (one
#: decade more overflows).  Bottom edge 1e-6 for the strictly positive l, m and gains (a micrometre, a
#: milligram: below that it is no arm, and m l^2 Kp >= 1e-30 stays a normal float); quantities
#: that may be 0 (lc, I, g, W, the case) only need a normal float (>= 1.18e-38) when nonzero.
BAND = (1e-6, 1e6)
_TINY = float(np.finfo(np.float32).tiny)
_BANDS = {
    "I": (_TINY, 1e18),
    "tau_max": (1e-18, 1e18),
    "lc": (_TINY, 1e6),
    "g": (_TINY, 1e6),
    "W": (_TINY, 1e6),
    "k3": (_TINY, 1e6),
    "case": (_TINY, 1e6),
    "lcy": (_TINY, 1e6),
    "gx": (_TINY, 1e6),
    "offset": (_TINY, 1e6),
    "fv": (_TINY, 1e18),
    "fc": (_TINY, 1e18),
    "armature": (_TINY, 1e18),
}
_EPS = {"double": 2.0**-52, "float": 2.0**-23}
_WHY_BAND = "so that H, tau and the gains stay finite and normal in single precision"


def check_band(name: str, vals: Iterable[float], kind: str | None = None) -> None:
    """Raise a :class:`RobotError` naming ``NAME[k]`` if a nonzero entry of ``vals`` lies outside
    the magnitude band of ``kind`` (default: of ``name``; :data:`BAND` when it has none)."""
    lo, hi = _BANDS.get(kind or name, BAND)
    for k, v in enumerate(vals):
        if v != 0.0 and not lo <= abs(v) <= hi:
            raise RobotError(
                f"'{name}[{k + 1}]' = {v!r} is outside the usable range: a nonzero magnitude must "
                f"lie in [{lo:g}, {hi:g}] ({_WHY_BAND})"
            )


def check_usable(chain: "PlanarChain", precision: str = "double", where: str = "") -> None:
    """Check that ``chain`` makes a usable model in ``precision``.

    Rule (docs/trust.md): every number in its magnitude band (:data:`BAND`, ``_BANDS``); H(q)
    positive definite with condition number at most 1 / (4 n eps) at q = 0, q = pi and 32 fixed
    pseudo-random q: the rounding of H (norm ~ n eps |H|) then moves no eigenvalue by more than a
    quarter of the smallest one, so H and the LDL^T pivots of the solve stay positive.

    Parameters
    ----------
    chain : PlanarChain
        The chain (nominal or actual).
    precision : {"double", "float"}
        Whose unit roundoff eps applies.
    where : str
        Prefix of the message (e.g. ``"[nominal] "``).

    Raises
    ------
    RobotError
        One line with the entry or the q, the condition number and the limit.
    """
    for name, per_joint, *_ in PARAM_LAYOUT:
        v = getattr(chain, name)
        check_band(name, v if per_joint else (v,))
    n, kmax = chain.n, 1.0 / (4.0 * chain.n * _EPS[precision])
    qs = [np.zeros(n), np.full(n, np.pi)] + list(np.random.default_rng(20021).uniform(-np.pi, np.pi, (32, n)))
    for q in qs:
        lam = np.linalg.eigvalsh(mass_matrix(chain, q))
        if not (np.all(np.isfinite(lam)) and lam[0] > 0.0 and lam[-1] <= kmax * lam[0]):
            cond = lam[-1] / lam[0] if lam[0] > 0.0 else float("inf")
            raise RobotError(
                f"{where}the inertia matrix H(q) at q = [{', '.join(f'{x:.3g}' for x in q)}] has "
                f"condition number {cond:.3g}, more than 1/(4 n eps) = {kmax:.3g} in {precision}: "
                "rounding can make it lose positive definiteness (masses, inertias or lengths out "
                "of proportion)"
            )


def as_floats(name: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats; a :class:`RobotError` naming ``NAME[k]`` otherwise."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise RobotError(f"'{name}' must be a list of numbers, got {values!r}")
    out = []
    for k, v in enumerate(values):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise RobotError(f"'{name}[{k + 1}]' must be a number, got {v!r}")
        fv = float(v)
        if not math.isfinite(fv):
            raise RobotError(f"'{name}[{k + 1}]' must be finite, got {v!r}")
        out.append(fv)
    return tuple(out)


#: Keys of a robot file's ``[case]`` table: per joint, then scalar.
CASE_VECTORS = ("c", "a", "D", "step")
CASE_SCALARS = ("omega", "omega_d", "t_step")


def validate_case(d: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Check a ``[case]`` table (reference q_d = c + a sin(omega t); disturbance
    d = D sin(omega_d t) + step [t >= t_step]); returns it with floats."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k in CASE_VECTORS:
            vals = as_floats(k, v)
            if len(vals) != n:
                raise RobotError(f"'{k}' has {len(vals)} entries but the chain has n = {n} links")
            check_band(k, vals, "case")
            out[k] = list(vals)
        elif k in CASE_SCALARS:
            vals = as_floats(k, [v])
            check_band(k, vals, "case")
            out[k] = vals[0]
        else:
            raise RobotError(f"unknown key {k!r} (expected {', '.join(CASE_VECTORS + CASE_SCALARS)})")
    return out


#: Keys of a robot file's ``[limits]`` table (each per joint).
LIMIT_KEYS = ("lower", "upper", "velocity")


def validate_limits(d: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Check a ``[limits]`` table: per-joint ``lower``, ``upper`` position limits [rad] and
    ``velocity`` limits [rad/s] (``smcgen import-urdf`` copies them from the URDF; ``-inf`` /
    ``inf`` for none).  Recorded for the user; the generated controller does not enforce them."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k not in LIMIT_KEYS:
            raise RobotError(f"unknown key '{k}' (expected {', '.join(LIMIT_KEYS)})")
        if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
            raise RobotError(f"'{k}' must be a list of numbers, got {v!r}")
        vals = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(x):
                raise RobotError(f"'{k}[{i + 1}]' must be a number, got {x!r}")
            vals.append(float(x))
        if len(vals) != n:
            raise RobotError(f"'{k}' has {len(vals)} entries but the chain has n = {n} links")
        out[k] = vals
    if "velocity" in out and any(x <= 0 for x in out["velocity"]):
        raise RobotError(f"'velocity' entries must be > 0, got {out['velocity']}")
    if "lower" in out and "upper" in out:
        for i, (lo, hi) in enumerate(zip(out["lower"], out["upper"])):
            if lo > hi:
                raise RobotError(f"'lower[{i + 1}]' = {lo!r} exceeds 'upper[{i + 1}]' = {hi!r}")
    return out


def validate_joint_names(names: Any, n: int) -> tuple[str, ...]:
    """Check a robot file's ``joints``: n distinct names, each 1 to 64 printable ASCII characters."""
    if isinstance(names, (str, bytes)) or not isinstance(names, Iterable):
        raise RobotError(f"'joints' must be a list of names, got {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise RobotError(f"'joints' has {len(out)} entries but the chain has n = {n} links")
    for k, v in enumerate(out):
        if not (
            isinstance(v, str)
            and 1 <= len(v) <= 64
            and v.isascii()
            and v.isprintable()
            and '"' not in v
            and "\\" not in v
        ):
            raise RobotError(
                f"'joints[{k + 1}]' must be 1 to 64 printable ASCII characters (no quote or backslash), "
                f"got {ascii(v)[:80]}"
            )
    if len(set(out)) != n:
        raise RobotError(f"'joints' names a joint twice: {list(out)}")
    return out
