"""Cross-check of H, M qd + G and G against Pinocchio for n = 1 ... 12.

The Pinocchio model is built here from the same numbers: revolute-Z joints, each joint
placed ``l`` along the previous link's x-axis, a body with its centre of mass at
``[lc, 0, 0]`` and ``Izz = I``, gravity ``[0, -g, 0]``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import assert_rel_close, make_random_chain, make_random_state
from derive import PlanarChain, derive_dynamics

RTOL = 1e-10


def pinocchio_chain(chain: PlanarChain) -> pin.Model:
    """The planar chain as a Pinocchio model (x along each link, z normal to the plane).

    Parameters
    ----------
    chain : PlanarChain
        Link numbers and gravity.

    Returns
    -------
    pinocchio.Model
        n revolute-Z joints; gravity ``[0, -g, 0]``.
    """
    model = pin.Model()
    parent = 0
    for k in range(chain.n):
        offset = np.array([chain.l[k - 1], 0.0, 0.0]) if k > 0 else np.zeros(3)
        placement = pin.SE3(np.eye(3), offset)
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k + 1}")
        # Ixx, Iyy play no role in planar motion; give them plausible positive values
        Izz = chain.I[k]
        rot = np.diag([0.5 * Izz + 1e-6, 0.5 * Izz + 1e-6, Izz])
        inertia = pin.Inertia(chain.m[k], np.array([chain.lc[k], 0.0, 0.0]), rot)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, -chain.g, 0.0])
    return model


def pin_terms(chain: PlanarChain, q, qd):
    """(H, M qd + G, G) from Pinocchio's CRBA, nonLinearEffects and generalized gravity."""
    model = pinocchio_chain(chain)
    data = model.createData()
    H = pin.crba(model, data, np.asarray(q, float)).copy()
    H = np.triu(H) + np.triu(H, 1).T  # crba fills the upper triangle only
    nle = pin.nonLinearEffects(model, data, np.asarray(q, float), np.asarray(qd, float)).copy()
    G = pin.computeGeneralizedGravity(model, data, np.asarray(q, float)).copy()
    return H, nle, G


def test_pinocchio_model_geometry():
    """The Pinocchio model's tip position matches the planar forward kinematics."""
    chain = PlanarChain(l=[1.0, 0.7, 0.4], m=[1.0, 1.0, 1.0], lc=[0.5, 0.3, 0.2], I=[0.1, 0.1, 0.1], g=9.81)
    model = pinocchio_chain(chain)
    data = model.createData()
    q = np.array([0.3, -0.8, 1.1])
    pin.forwardKinematics(model, data, q)
    phi = np.cumsum(q)
    # origin of joint 3 = end of link 2
    expected = np.array([np.cos(phi[0]) + 0.7 * np.cos(phi[1]), np.sin(phi[0]) + 0.7 * np.sin(phi[1]), 0.0])
    np.testing.assert_allclose(data.oMi[3].translation, expected, atol=1e-14)
    assert model.nq == model.nv == 3


def test_pinocchio_pendulum_closed_form():
    """For n = 1, Pinocchio gives H = I + m lc^2 and G = m g lc cos q (the builder is right)."""
    chain = PlanarChain(l=[1.2], m=[2.0], lc=[0.3], I=[0.07], g=9.81)
    H, nle, G = pin_terms(chain, [0.4], [1.5])
    assert H[0, 0] == pytest.approx(0.07 + 2.0 * 0.09, rel=1e-14)
    assert G[0] == pytest.approx(2.0 * 9.81 * 0.3 * np.cos(0.4), rel=1e-14)
    assert nle[0] == pytest.approx(G[0], rel=1e-14)  # no Coriolis term for one link


@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("n", tuple(range(1, 13)))
def test_against_pinocchio(n, seed):
    """H, M qd + G and G match Pinocchio to ~1e-10 relative at random chains and states."""
    rng = np.random.default_rng(1000 * n + seed)
    chain = make_random_chain(rng, n, g=None)
    nm = derive_dynamics(n).numeric(chain)
    for _ in range(2):
        q, qd, _ = make_random_state(rng, n, scale=3.0)
        H_pin, nle_pin, G_pin = pin_terms(chain, q, qd)
        assert_rel_close(nm.H(q), H_pin, RTOL, f"H, n={n}")
        assert_rel_close(nm.M(q, qd) @ qd + nm.G(q), nle_pin, RTOL, f"M qd + G, n={n}")
        assert_rel_close(nm.G(q), G_pin, RTOL, f"G, n={n}")


@pytest.mark.parametrize("n", (2, 7, 12))
def test_against_pinocchio_rnea(n):
    """inverse_dynamics matches pin.rnea, and forward_dynamics matches pin.aba."""
    rng = np.random.default_rng(77 + n)
    chain = make_random_chain(rng, n)
    nm = derive_dynamics(n).numeric(chain)
    q, qd, qdd = make_random_state(rng, n)
    model = pinocchio_chain(chain)
    data = model.createData()
    tau_pin = pin.rnea(model, data, q, qd, qdd).copy()
    assert_rel_close(nm.inverse_dynamics(q, qd, qdd), tau_pin, RTOL, "rnea")
    qdd_pin = pin.aba(model, data, q, qd, tau_pin).copy()
    assert_rel_close(nm.forward_dynamics(q, qd, tau_pin), qdd_pin, 1e-8, "aba")


def test_against_pinocchio_paper_and_uniform():
    """The presets (Table A nominal and actual, uniform rods with gravity) match Pinocchio."""
    q, qd = np.array([1.0, 1.0]), np.array([0.628, -0.628])
    for chain in (PlanarChain.paper_nominal(), PlanarChain.paper_actual(), PlanarChain.uniform(2, g=9.81)):
        nm = derive_dynamics(2).numeric(chain)
        H_pin, nle_pin, G_pin = pin_terms(chain, q, qd)
        assert_rel_close(nm.H(q), H_pin, RTOL, "H preset")
        assert_rel_close(nm.M(q, qd) @ qd + nm.G(q), nle_pin, RTOL, "M qd + G preset")
    # g = 0 presets have no gravity at all
    _, _, G0 = pin_terms(PlanarChain.paper_nominal(), q, qd)
    np.testing.assert_array_equal(G0, 0.0)


def test_pinocchio_detects_a_wrong_parameter():
    """The comparison is sensitive: a 1 % change of one inertia is visible in H."""
    chain = PlanarChain.uniform(4, g=9.81)
    other = PlanarChain(l=chain.l, m=chain.m, lc=chain.lc, I=chain.I[:3] + (chain.I[3] * 1.01,), g=9.81)
    q, qd, _ = make_random_state(np.random.default_rng(5), 4)
    H_pin, _, _ = pin_terms(other, q, qd)
    H = derive_dynamics(4).numeric(chain).H(q)
    with pytest.raises(AssertionError):
        assert_rel_close(H, H_pin, RTOL, "perturbed")


@pytest.mark.parametrize("n", (1, 3, 8))
def test_armature_against_pinocchio(n):
    """With ``model.armature`` set, pin.crba's H and pin.aba's accelerations match the numpy
    model's H + diag(armature) and the CasADi plant's O(n) forward dynamics (the articulated
    inertias carry the armature) with the rigid chain's torque (no friction)."""
    import casadi as ca

    from derive.codegen.plant import forward_dynamics
    from derive.model.params import param_count

    rng = np.random.default_rng(500 + n)
    base = make_random_chain(rng, n)
    ia = rng.uniform(0.05, 0.5, n)
    chain = PlanarChain(l=base.l, m=base.m, lc=base.lc, I=base.I, g=base.g, armature=ia)
    q, qd, tau = make_random_state(rng, n, scale=3.0)
    model = pinocchio_chain(chain)
    model.armature = ia
    data = model.createData()
    H_pin = pin.crba(model, data, q).copy()
    H_pin = np.triu(H_pin) + np.triu(H_pin, 1).T
    assert_rel_close(derive_dynamics(n).numeric(chain).H(q), H_pin, RTOL, f"H with armature, n={n}")
    qdd_pin = pin.aba(model, data, q, qd, tau).copy()
    sq, sqd, stau, sp_ = (ca.SX.sym(s, k) for s, k in (("q", n), ("qd", n), ("tau", n), ("p", param_count(n))))
    fd = ca.Function("fd", [sq, sqd, stau, sp_], [forward_dynamics(derive_dynamics(n), sq, sqd, stau, sp_)[0]])
    qdd = np.asarray(fd(q, qd, tau, chain.as_vector())).ravel()
    assert_rel_close(qdd, qdd_pin, 1e-9, f"aba with armature, n={n}")
    # the armature is visible: the rigid chain's accelerations differ
    model.armature = np.zeros(n)
    assert np.max(np.abs(pin.aba(model, model.createData(), q, qd, tau) - qdd_pin)) > 1e-3 * np.max(np.abs(qdd_pin))
