"""The general planar link's inertia matrix H(q) in numpy, for the checks at load.

The conventions of the link are those of ``derive.model.chain`` (docs/general_link.md); the
symbolic model (``derive.model.dynamics``) derives the same H with sympy.  Here it is the plain
numeric sum that :func:`derive.model.validate.check_usable` needs to judge a chain's
conditioning and that tests compare models against.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterable

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .chain import PlanarChain

__all__ = ["FloatArray", "mass_matrix"]

#: a float array (annotations)
FloatArray = NDArray[np.float64]


def mass_matrix(chain: "PlanarChain", q: Iterable[float]) -> FloatArray:
    """The inertia matrix H(q) in numpy, for the checks at load (no sympy, no CasADi).

    Parameters
    ----------
    chain : PlanarChain
        The chain.
    q : sequence of float
        Joint angles [rad], length n.

    Returns
    -------
    numpy.ndarray
        (n, n): the sum over links k of m_k Jv_k^T Jv_k + I_k Jw_k^T Jw_k, with Jv_k the Jacobian
        of link k's centre of mass and Jw_k = [sense_1 .. sense_k 0 .. 0] (the general link:
        absolute angles cumsum(sense q + offset), centre of mass at (lc, lcy) in the link frame),
        plus diag(armature).
    """
    sense = np.asarray(chain.sense, dtype=float)
    th = np.cumsum(sense * np.asarray(q, dtype=float) + np.asarray(chain.offset, dtype=float))
    H = np.zeros((chain.n, chain.n))
    for k in range(chain.n):
        perp = np.stack([-np.sin(th[: k + 1]), np.cos(th[: k + 1])], 1)
        arm = np.append(chain.l[:k], chain.lc[k])[:, None] * perp
        arm[k] -= chain.lcy[k] * np.array([np.cos(th[k]), np.sin(th[k])])  # d/dphi of lcy * perp
        Jv = np.cumsum(arm[::-1], axis=0)[::-1] * sense[: k + 1, None]  # row i: d(centre of mass k)/d q_i
        H[: k + 1, : k + 1] += chain.m[k] * (Jv @ Jv.T) + chain.I[k] * np.outer(sense[: k + 1], sense[: k + 1])
    return H + np.diag(chain.armature)
