"""Shared helpers for the foundation tests: random chains, random states, tolerances.

The repository root is put on ``sys.path`` so that ``import derive`` works whether or not
the package is installed (``make test`` installs it editable; a bare ``pytest`` may not).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from derive import PlanarChain  # noqa: E402


def make_random_chain(rng: np.random.Generator, n: int, g: float | None = 9.81) -> PlanarChain:
    """A random, physically valid n-link chain.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness.
    n : int
        Number of links.
    g : float or None
        Gravity; None draws it from [0, 20].

    Returns
    -------
    PlanarChain
        l in [0.3, 1.5], m in [0.2, 3], lc in [0.05 l, 0.95 l], I in [0.01, 0.3] m l^2.
    """
    l = rng.uniform(0.3, 1.5, n)
    m = rng.uniform(0.2, 3.0, n)
    lc = rng.uniform(0.05, 0.95, n) * l
    I = rng.uniform(0.01, 0.3, n) * m * l * l
    gg = float(rng.uniform(0.0, 20.0)) if g is None else float(g)
    return PlanarChain(l=l.tolist(), m=m.tolist(), lc=lc.tolist(), I=I.tolist(), g=gg)


def make_random_state(rng: np.random.Generator, n: int, scale: float = 2.0):
    """Random (q, qd, qdd), each of shape (n,): q in [-pi, pi], rates in [-scale, scale]."""
    q = rng.uniform(-np.pi, np.pi, n)
    qd = rng.uniform(-scale, scale, n)
    qdd = rng.uniform(-scale, scale, n)
    return q, qd, qdd


def assert_rel_close(actual, expected, rtol: float, what: str = "") -> None:
    """Assert ``|actual - expected| <= rtol * max(|expected|_max, 1e-300)`` entrywise.

    The tolerance is relative to the largest entry of ``expected`` (a norm-wise relative
    error), so that entries that are exactly zero in one route and 1e-17 in another pass.
    """
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = max(float(np.max(np.abs(expected))) if expected.size else 0.0, 1e-300)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= rtol * scale, f"{what}: max abs error {err:.3e} > {rtol:.1e} * {scale:.3e}"
