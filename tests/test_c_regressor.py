"""smcN_regressor, the C joint-torque regressor (derive.codegen.regressor), compiled and run.

Compared with the Python regressor (derive.model.regressor: the sympy Jacobian of the composite
parameters, an independent construction) and, through Y theta, with the compiled
smcN_inverse_dynamics plus the friction and armature terms, on chains of general links.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from test_regressor import general_chain

from conftest import SMC_E_INPUT, SMC_E_NULL, SMC_E_PARAM, assert_rel_close, raw, rounded
from derive import PlanarChain
from derive.model import regressor as rg


def _python_Y(chain, q, qd, qdd):
    gm = rg.geometry(chain)
    return rg.regressor(gm.pop("l"), gm.pop("g"), q, qd, qdd, **gm)[0]


@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("n", (2, 3, 6))
def test_c_regressor_matches_python_and_inverse_dynamics(smc, n, seed):
    """Y of smcN_regressor equals the Python regressor (1e-9 relative) at random states of a
    random general chain (lcy, offset, sense, gx); Y theta equals smcN_inverse_dynamics plus
    ia qdd + fv qd + fc sign(qd) (1e-9), with sign(0) = 0 on a joint at rest."""
    lib = smc.lib(n, fold=False).lib  # general chains: every field a runtime input
    rng = np.random.default_rng(4100 + 10 * n + seed)
    chain = general_chain(rng, n)
    fv, fc, ia = rng.uniform(0.0, 0.5, n), rng.uniform(0.0, 0.8, n), rng.uniform(0.0, 0.2, n)
    th = rg.phys_vector(chain, fv, fc, ia)
    for k in range(4):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n)
        if k == 3:
            qd[0] = 0.0  # the Coulomb column is sign(0) = 0 there, as in the plant
        Y = lib.regressor(chain, q, qd, qdd)
        assert Y.shape == (n, 7 * n)
        assert_rel_close(Y, _python_Y(chain, q, qd, qdd), 1e-9, f"Y n={n} sample {k}")
        tau_c = lib.inverse_dynamics(chain, q, qd, qdd) + ia * qdd + fv * qd + fc * np.sign(qd)
        assert_rel_close(Y @ th, tau_c, 1e-9, f"Y theta n={n} sample {k}")
        assert Y[0, 5] == (0.0 if k == 3 else np.sign(qd[0]))


def test_c_regressor_payload_is_last_link(smc):
    """Y theta with a payload composed into the last link's m, h, hy, Ibar is the C inverse
    dynamics of the composed chain (payload linear in theta)."""
    lib = smc.lib(3, fold=False).lib
    rng = np.random.default_rng(7)
    chain = general_chain(rng, 3)
    q, qd, qdd = rng.uniform(-2.0, 2.0, (3, 3))
    Y = lib.regressor(chain, q, qd, qdd)
    mp, px, py, Ip = 0.7, 0.9 * chain.l[2], -0.1, 0.01
    th = rg.phys_vector(chain)
    th[14:18] += [mp, mp * px, mp * py, Ip + mp * (px * px + py * py)]
    m2 = chain.m[2] + mp
    lc2 = (chain.m[2] * chain.lc[2] + mp * px) / m2
    lcy2 = (chain.m[2] * chain.lcy[2] + mp * py) / m2
    I2 = th[17] - m2 * (lc2**2 + lcy2**2)
    comp = PlanarChain(
        l=chain.l,
        m=chain.m[:2] + (m2,),
        lc=chain.lc[:2] + (lc2,),
        I=chain.I[:2] + (I2,),
        g=chain.g,
        gx=chain.gx,
        lcy=chain.lcy[:2] + (lcy2,),
        offset=chain.offset,
        sense=chain.sense,
    )
    assert_rel_close(Y @ th, lib.inverse_dynamics(comp, q, qd, qdd), 1e-9, "payload")


def test_c_regressor_status_codes(smc):
    """NULL pointers, non-finite inputs and an invalid chain give their codes; Y_out untouched."""
    L = smc.lib(2)
    lib, t = L.lib, L.t
    fn = lib.fn("regressor")
    ch = lib.chain(PlanarChain.paper_nominal())
    q, qd, qdd = t.vec([0.1, 0.2]), t.vec([0.3, -0.4]), t.vec([0.5, 0.6])
    out = (t.real * (2 * 14))(*([7.0] * 28))
    before = raw(out)
    assert fn(None, q, qd, qdd, out) == SMC_E_NULL
    assert fn(ch, q, qd, qdd, None) == SMC_E_NULL
    assert fn(ch, t.vec([np.nan, 0.0]), qd, qdd, out) == SMC_E_INPUT
    assert fn(ch, q, qd, t.vec([0.0, np.inf]), out) == SMC_E_INPUT
    bad = lib.chain(PlanarChain.paper_nominal())
    bad.m[1] = 0.0
    assert fn(bad, q, qd, qdd, out) == SMC_E_PARAM
    assert raw(out) == before
    assert fn(ch, q, qd, qdd, out) == 0 and raw(out) != before
    assert ctypes.sizeof(out) == 28 * ctypes.sizeof(t.real)


def test_c_regressor_float(smc):
    """In float (SMC_REAL_FLOAT) Y agrees with the double-precision Python regressor on the
    float-rounded inputs within 2e-5 relative (a few hundred float ulps of the largest entry)."""
    lib = smc.lib(2, "float", fold=False).lib
    rng = np.random.default_rng(4242)
    chain = general_chain(rng, 2)
    chain = PlanarChain(
        **{
            k: (np.asarray(v, np.float32).astype(float).tolist() if isinstance(v, tuple) else float(np.float32(v)))
            for k, v in rg.geometry(chain).items()
        },
        m=chain.m,
        lc=chain.lc,
        I=chain.I,
        lcy=chain.lcy,
    )
    for _ in range(4):
        q, qd, qdd = (rounded(rng.uniform(-2.0, 2.0, 2), "float") for _ in range(3))
        assert_rel_close(lib.regressor(chain, q, qd, qdd), _python_Y(chain, q, qd, qdd), 2e-5, "float Y")
