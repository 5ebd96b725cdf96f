"""A payload at the tip: the keys of a chain table's ``payload`` sub-table and their merge.

A payload rigidly fixed to the last link (a tool, a gripped object) is composed into that link
when a robot file is read (:func:`compose_payload`, called by ``PlanarChain.from_mapping``) and
is not kept apart: everything downstream sees an ordinary chain (docs/robot-files.md).  The
generated C's ``smcN_chain_add_payload`` performs the same merge at run time.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .validate import RobotError, RobotWarning, check_band

if TYPE_CHECKING:
    from .chain import PlanarChain

__all__ = ["PAYLOAD_KEYS", "compose_payload"]

#: Keys of a chain table's optional ``payload`` sub-table (``[nominal.payload]``,
#: ``[actual.payload]``): name, unit, meaning, the rule a valid value obeys (a key of
#: ``derive.model.params.PARAM_RULES``) and the chain field whose magnitude band it shares
#: (``derive.model.validate.check_band``).  All default to 0 (no payload).
PAYLOAD_KEYS = (
    ("mass", "kg", "payload mass", "nonneg", "m"),
    ("x", "m", "payload centre of mass from joint n, along the last link", "finite", "lc"),
    ("y", "m", "payload centre of mass across the last link (+90 degrees from it)", "finite", "lc"),
    ("I", "kg m^2", "payload inertia about its own centre of mass (axis normal to the plane)", "nonneg", "I"),
)


def compose_payload(chain: "PlanarChain", payload: Mapping[str, Any], where: str = "") -> "PlanarChain":
    """``chain`` with a payload rigidly fixed to its last link composed into that link.

    The payload (:data:`PAYLOAD_KEYS`: ``mass`` m_p, centre of mass ``(x, y)`` in the last link's
    frame, inertia ``I`` about its own centre) and link n make one rigid body, exactly:
    ``m' = m + m_p``, ``lc' = (m lc + m_p x) / m'``, ``lcy' = (m lcy + m_p y) / m'`` and, by the
    parallel-axis theorem about the new centre,
    ``I' = I + I_p + m ((lc - lc')^2 + (lcy - lcy')^2) + m_p ((x - lc')^2 + (y - lcy')^2)``
    (a sum of terms >= 0, no cancellation).  A payload of zero mass adds only its inertia; an
    absent or all-zero payload returns ``chain`` itself, so the paper case is unchanged.  The
    result is an ordinary chain: the payload is not kept apart (docs/robot-files.md).

    Parameters
    ----------
    chain : PlanarChain
        The links without the payload.
    payload : mapping
        Keys of :data:`PAYLOAD_KEYS`, each optional (default 0).
    where : str
        Prefix of error messages (e.g. ``"[nominal] "``).

    Raises
    ------
    RobotError
        Unknown keys, non-numbers, a negative mass or inertia, a value outside its band.
    """
    if not isinstance(payload, Mapping):
        raise RobotError(f"{where}'payload' must be a table (keys {', '.join(k for k, *_ in PAYLOAD_KEYS)})")
    names = tuple(k for k, *_ in PAYLOAD_KEYS)
    unknown = sorted(set(payload) - set(names))
    if unknown:
        raise RobotError(f"{where}[payload] unknown key {unknown[0]!r} (expected {', '.join(names)})")
    v: dict[str, float] = {}
    for k in names:
        x = payload.get(k, 0.0)
        if (
            isinstance(x, (bool, np.bool_))
            or not isinstance(x, (int, float, np.integer, np.floating))
            or not math.isfinite(x)
        ):
            raise RobotError(f"{where}[payload] 'payload.{k}' must be a finite number, got {x!r}")
        v[k] = float(x)
    for k, _unit, _meaning, rule, _band in PAYLOAD_KEYS:
        if rule == "nonneg" and v[k] < 0:
            raise RobotError(f"{where}[payload] 'payload.{k}' must be >= 0, got {v[k]!r}")
    for k, *_r, kind in PAYLOAD_KEYS:
        try:
            check_band(f"payload.{k}", (v[k],), kind)
        except RobotError as exc:
            raise RobotError(f"{where}[payload] " + str(exc).replace("[1]'", "'", 1)) from None
    mp, px, py, Ip = v["mass"], v["x"], v["y"], v["I"]
    if mp == 0.0 and Ip == 0.0:
        return chain
    tip = chain.n - 1
    m, lc, lcy, I = chain.m[tip], chain.lc[tip], chain.lcy[tip], chain.I[tip]
    if mp == 0.0:
        m2, lc2, lcy2, I2 = m, lc, lcy, I + Ip
    else:
        m2 = m + mp
        lc2 = (m * lc + mp * px) / m2
        lcy2 = (m * lcy + mp * py) / m2
        I2 = I + Ip + m * ((lc - lc2) ** 2 + (lcy - lcy2) ** 2) + mp * ((px - lc2) ** 2 + (py - lcy2) ** 2)

    def last(t: tuple[float, ...], x: float) -> tuple[float, ...]:
        return tuple(t[:tip]) + (x,)

    with warnings.catch_warnings():  # a payload beyond the tip moves lc past l: not a counterweight
        warnings.simplefilter("ignore", RobotWarning)
        return dataclasses.replace(
            chain, m=last(chain.m, m2), lc=last(chain.lc, lc2), lcy=last(chain.lcy, lcy2), I=last(chain.I, I2)
        )
