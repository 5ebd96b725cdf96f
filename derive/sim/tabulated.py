"""A reference trajectory read from a table (``smcgen simulate --reference FILE.csv``).

The table is what ``smcgen excite`` writes: ``t, q1..qn, dq1..dqn, ddq1..ddqn`` at a uniform
step.  :class:`TabulatedCase` is a :class:`~derive.sim.reference.Case` whose reference is
the table, so every engine that takes a case at the RK4 stage times follows it: between two
rows q and q' are cubic Hermite interpolants (q from q and q', q' from q' and q''; exact at the
rows), q'' is linear.  The disturbance is zero unless given.

:func:`read_reference` checks the file before anything runs: every column present, numbers
finite, time strictly increasing at a uniform step, and no step of q larger than the joint's
speed limit allows (``[limits] velocity`` x the time step); each failure is one line naming
the row and the column (:class:`ReferenceError`).
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from .reference import Case

__all__ = ["ReferenceError", "TabulatedCase", "read_reference", "REFERENCE_LIMIT"]

#: Largest reference file accepted [bytes].
REFERENCE_LIMIT = 256 << 20


class ReferenceError(ValueError):
    """A reference table that cannot be followed; the message is one line."""


class TabulatedCase(Case):
    """A case whose reference is a table (rows at a uniform step) and whose disturbance is
    ``D sin(omega_d t)`` (zero by default).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
    q, qd, qdd : numpy.ndarray, shape (N, n)
    """

    def __init__(self, t, q, qd, qdd, D=None, omega_d: float = math.pi):
        t = np.asarray(t, float)
        q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
        n = q.shape[1]
        super().__init__(
            c=tuple(float(v) for v in q[0]),
            a=(0.0,) * n,
            D=tuple(float(v) for v in (np.zeros(n) if D is None else D)),
            omega_d=omega_d,
        )
        for name, val in (("_t", t), ("_q", q), ("_qd", qd), ("_qdd", qdd)):
            object.__setattr__(self, name, val)

    @property
    def t_range(self) -> tuple[float, float]:
        """First and last time of the table [s]."""
        return float(self._t[0]), float(self._t[-1])

    def reference(self, t):
        """q_d, q_d', q_d'' at ``t`` (scalar or array), held at the table's ends outside it."""
        tt = np.asarray(t, float)
        scalar = tt.ndim == 0
        tt = np.clip(tt.reshape(-1), self._t[0], self._t[-1])
        k = np.clip(np.searchsorted(self._t, tt, side="right") - 1, 0, self._t.size - 2)
        h = (self._t[k + 1] - self._t[k]).reshape(-1, 1)
        s = ((tt - self._t[k]).reshape(-1, 1)) / h

        def hermite(y, dy):
            y0, y1, d0, d1 = y[k], y[k + 1], dy[k], dy[k + 1]
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            val = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
            der = (
                (6 * s**2 - 6 * s) * y0
                + (3 * s**2 - 4 * s + 1) * h * d0
                + (-6 * s**2 + 6 * s) * y1
                + (3 * s**2 - 2 * s) * h * d1
            ) / h
            return val, der

        q, _ = hermite(self._q, self._qd)
        qd, _ = hermite(self._qd, self._qdd)
        qdd = (1 - s) * self._qdd[k] + s * self._qdd[k + 1]
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def read_reference(path, n: int, velocity=None, where: str | None = None) -> TabulatedCase:
    """Read and check an ``excite`` table for an n-joint robot (module docstring).

    Parameters
    ----------
    path : str or Path
    n : int
    velocity : sequence of float, optional
        Per joint speed limit [rad/s] (``[limits] velocity``; inf or None: no limit).

    Raises
    ------
    ReferenceError
        One line: unreadable file, missing or non-numeric columns, NaN or inf, fewer than two
        rows, time not strictly increasing or not at a uniform step, a step of q too large.
    """
    from ..model.safeio import InputError, read_text_limited, shown_path

    ps = where or shown_path(path)
    try:
        text = read_text_limited(path, REFERENCE_LIMIT, "reference")
    except InputError as exc:
        raise ReferenceError(str(exc)) from None
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        raise ReferenceError(
            f"{ps}: empty file (expected the header t, q1..q{n}, dq1..dq{n}, ddq1..ddq{n} that smcgen excite writes)"
        )
    head = [c.strip() for c in rows[0]]
    col = {name: j for j, name in enumerate(head)}
    need = ["t"] + [f"{p}{i}" for p in ("q", "dq", "ddq") for i in range(1, n + 1)]
    for name in need:
        if name not in col:
            raise ReferenceError(
                f"{ps}:1: missing column {name!r} (a reference needs t, q1..q{n}, dq1..dq{n}, "
                f"ddq1..ddq{n}, as smcgen excite writes)"
            )
    data = np.empty((len(rows) - 1, len(need)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(head):
            raise ReferenceError(f"{ps}:{r}: {len(row)} fields but the header has {len(head)}")
        for i, name in enumerate(need):
            cell = row[col[name]].strip()
            try:
                v = float(cell)
            except ValueError:
                raise ReferenceError(f"{ps}:{r}: column {name!r} is not a number: {ascii(cell[:40])}") from None
            if not math.isfinite(v):
                raise ReferenceError(f"{ps}:{r}: column {name!r} is {cell} (NaN and inf are refused)")
            data[r - 2, i] = v
    if data.shape[0] < 2:
        raise ReferenceError(f"{ps}: {data.shape[0]} data rows, at least 2 needed")
    t = data[:, 0]
    dts = np.diff(t)
    bad = np.nonzero(dts <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise ReferenceError(f"{ps}:{k + 3}: time does not increase (t = {float(t[k + 1])!r} after {float(t[k])!r})")
    dt = float(np.median(dts))
    off = np.nonzero(np.abs(dts - dt) > 1e-6 * dt)[0]
    if off.size:
        k = int(off[0])
        raise ReferenceError(
            f"{ps}:{k + 3}: the time step {float(dts[k])!r} s differs from the table's "
            f"{dt!r} s (the reference must be sampled at a uniform step)"
        )
    q, qd, qdd = data[:, 1 : 1 + n], data[:, 1 + n : 1 + 2 * n], data[:, 1 + 2 * n : 1 + 3 * n]
    if velocity is not None:
        vmax = np.asarray(velocity, float)
        step = np.abs(np.diff(q, axis=0))
        allowed = vmax * dts.reshape(-1, 1) * (1 + 1e-9)
        over = np.argwhere(step > allowed)
        if over.size:
            k, j = (int(x) for x in over[0])
            raise ReferenceError(
                f"{ps}:{k + 3}: q{j + 1} steps by {float(step[k, j]):.6g} rad in "
                f"{float(dts[k]):.6g} s, more than its speed limit {float(vmax[j]):.6g} rad/s "
                f"allows ({float(vmax[j] * dts[k]):.6g} rad)"
            )
    return TabulatedCase(t, q, qd, qdd)
