r"""The ideal sliding motion, in one place (numpy only).

On the paper's sliding surface :math:`S = \ddot e + K_v \dot e + K_p e = 0` with the critically
damped gains :math:`K_v = 2\alpha`, :math:`K_p = \alpha^2` every joint's error obeys
:math:`\ddot e + 2\alpha\dot e + \alpha^2 e = 0`, whose solution from :math:`(e_0, \dot e_0)` is

.. math::  e(t) = (c_1 + c_2 t)\,e^{-\alpha t},\qquad c_1 = e_0,\quad c_2 = \dot e_0 + \alpha e_0.

The design (:mod:`derive.studies.design`: gains from a settling requirement, the sliding
condition along this motion) and the reports (:mod:`derive.studies.report`,
:mod:`derive.studies.compare`: distance of a run from it) all use these functions.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ideal_coefficients", "ideal_error", "ideal_error_scalar", "ideal_sliding_trajectory"]


def ideal_coefficients(e0, ed0, alpha):
    """``(c1, c2)`` of :math:`e(t) = (c_1 + c_2 t) e^{-\\alpha t}` (arrays or floats, per joint)."""
    a = np.asarray(alpha, float)
    c1 = np.asarray(e0, float)
    return c1, np.asarray(ed0, float) + a * c1


def ideal_error(t, e0, ed0, alpha):
    """e, e', e'', e''' of the ideal sliding motion at times ``t`` since its start.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time since the start of the motion [s] (``t = 0`` is ``(e0, ed0)``).
    e0, ed0, alpha : array_like, shape (n,)
        Initial error, its rate, and the surface eigenvalue per joint.

    Returns
    -------
    (e, ed, edd, eddd) : numpy.ndarray, each of shape (N, n)
    """
    t = np.asarray(t, float).reshape(-1, 1)
    a = np.asarray(alpha, float)
    c1, c2 = ideal_coefficients(e0, ed0, alpha)
    ex = np.exp(-a * t)
    e = (c1 + c2 * t) * ex
    ed = (c2 - a * (c1 + c2 * t)) * ex
    edd = -2 * a * ed - a * a * e
    eddd = -2 * a * edd - a * a * ed
    return e, ed, edd, eddd


def ideal_error_scalar(t: float, e0: float, ed0: float, alpha: float) -> float:
    """e(t) of one joint (a float; what root finding on the settling time evaluates)."""
    a = float(alpha)
    c1, c2 = float(e0), float(ed0) + a * float(e0)
    return (c1 + c2 * t) * math.exp(-a * t)


def ideal_sliding_trajectory(t, e0, ed0, alpha):
    """``(e, ed)`` of the ideal sliding motion started at ``t[0]`` (absolute sample times).

    Returns
    -------
    (e, ed) : numpy.ndarray, each of shape (len(t), n)
    """
    t = np.asarray(t, float)
    e, ed, _, _ = ideal_error(t - float(t[0]), e0, ed0, alpha)
    return e, ed
