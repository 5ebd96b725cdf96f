"""``smcgen generate --specialize FILE``: the nominal model baked into the controller kernels.

The specialized library must compute what the general one computes for that model (the same
numpy statements of the equations as tests/test_c_api.py, and the general library itself on
identical inputs), must refuse any other ``params.model`` with ``SMC_E_SPECIALIZED`` (state
untouched, safe torque out), and its kernels must be smaller: CasADi folds the constants.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from test_c_api import (
    READINGS,
    SimCase,
    assert_close,
    call_sim,
    call_step,
    make_case,
    make_input,
    make_params,
    make_sim_case,
    ref_sim,
    ref_step,
)

from conftest import PRECISIONS, REPO, SMC_E_SPECIALIZED, SMC_OK, raw, rounded, to_np
from derive.codegen.config import GenerateConfig, default_robot
from derive.codegen.plan import plan

NS = (2, 3)


@pytest.fixture(scope="module")
def libs(smc):
    for n in NS:
        smc.gen(n, specialize=True)
    return smc


def baked(n: int, precision: str):
    """The model baked in (the default robot's nominal), as the library's precision holds it."""
    c = default_robot(n).nominal
    return replace(
        c,
        l=tuple(rounded(c.l, precision)),
        m=tuple(rounded(c.m, precision)),
        lc=tuple(rounded(c.lc, precision)),
        I=tuple(rounded(c.I, precision)),
        g=float(rounded([c.g], precision)[0]),
    )


def step_case(n: int, seed: int, precision: str):
    """make_case with the baked nominal model, redrawn until |S| >= 0.05 on every joint."""
    for salt in range(200):
        c = replace(make_case(n, seed, precision, salt=7000 + salt), chain=baked(n, precision))
        (_, _, S, _), _ = ref_step(c, "lyapunov")
        if np.min(np.abs(S)) >= 0.05:
            return c
    raise AssertionError("no case")


def sim_case(n: int, seed: int, precision: str, reading: str) -> SimCase:
    for salt in range(200):
        s = make_sim_case(n, seed + 1000 * salt, precision, reading)
        s = replace(s, c=replace(s.c, chain=baked(n, precision)))
        S_all = ref_sim(s, reading)[5]
        if s.stage_size < 0.5 and min(np.min(np.abs(S)) for S in S_all) >= 0.05:
            return s
    raise AssertionError("no case")


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("n", NS)
def test_specialized_step_matches_reference_and_general_library(libs, n, seed, reading, precision):
    lib = libs.lib(n, precision, specialize=True)
    gen_lib = libs.lib(n, precision)
    c = step_case(n, seed, precision)
    (tau, z_next, S, tau_sw), sc = ref_step(c, reading)
    st, got, state = call_step(lib, c, reading)
    assert st == SMC_OK
    assert_close(to_np(got), tau, sc["tau"], precision, n, "tau (specialized)")
    assert_close(to_np(state.z), z_next, sc["z"], precision, n, "z_next (specialized)")
    assert_close(to_np(state.tau_sw), tau_sw, sc["tau_sw"], precision, n, "tau_sw (specialized)")
    st2, got2, _ = call_step(gen_lib, c, reading)
    assert st2 == SMC_OK
    assert_close(to_np(got), to_np(got2), sc["tau"], precision, n, "tau: specialized vs general library")


@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("n", NS)
def test_specialized_sim_step_matches_reference(libs, n, reading):
    lib = libs.lib(n, "double", specialize=True)
    s = sim_case(n, 0, "double", reading)
    x_next, tau, _, _, sc, _ = ref_sim(s, reading)
    st, got, out = call_sim(lib, s, reading)
    assert st == SMC_OK
    assert_close(got, x_next, sc["x"], "double", n, "x_next (specialized)")
    assert_close(to_np(out.tau), tau, sc["tau"], "double", n, "tau (specialized)")


LAWS = {"smc-sgn": 1, "smc-sat": 2, "smc-tanh": 3, "ct": 4}  # smc_law (smc_runtime.h)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("n", NS)
def test_specialized_other_laws_match_general_library(libs, n, law, precision):
    """The conventional laws and computed torque, step and sim_step: specialized == general
    library on the baked model, within the float bound of test_c_api (double: 1e-12)."""
    spec, general = libs.lib(n, precision, specialize=True), libs.lib(n, precision)
    s = sim_case(n, 0, precision, "lyapunov")
    c = s.c
    results = []
    for lib in (spec, general):
        t = lib.t
        params = make_params(t, c.chain, c, "lyapunov")
        params.law = LAWS[law]
        params.c[:] = [2.0] * n
        params.phi[:] = [0.25] * n
        state = t.ctrl()
        assert lib.setup(state, params) == SMC_OK
        tau = t.array()
        assert lib.step(state, make_input(t, c), c.dt, tau) == SMC_OK
        st, x_next, out = call_sim(lib, s, "lyapunov", params=params)
        assert st == SMC_OK
        results.append((to_np(tau), x_next, to_np(out.tau)))
    (tau_s, x_s, simtau_s), (tau_g, x_g, simtau_g) = results
    scale = np.abs(tau_g) + 1.0
    assert_close(tau_s, tau_g, scale, precision, n, f"{law} step tau")
    assert_close(x_s, x_g, np.abs(x_g) + 1.0, precision, n, f"{law} sim x_next")
    assert_close(simtau_s, simtau_g, np.abs(simtau_g) + 1.0, precision, n, f"{law} sim tau")
    assert np.max(np.abs(tau_g)) > 0.1


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", NS)
def test_specialized_library_refuses_another_model(libs, n, precision):
    lib = libs.lib(n, precision, specialize=True)
    t = lib.t
    c = step_case(n, 0, precision)
    st, tau_ok, state = call_step(lib, c, "lyapunov")
    assert st == SMC_OK
    assert b"--specialize" in lib.status_str(SMC_E_SPECIALIZED)
    # one field of the model changed: setup and update refuse it, the controller stays and steps on
    for field, k in (("m", 0), ("lc", n - 1), ("I", 0), ("l", 1), ("g", None)):
        other = c.chain
        if k is None:
            other = replace(other, g=other.g + 1.0)
        else:
            vals = list(getattr(other, field))
            vals[k] = float(rounded([vals[k] * 1.5], precision)[0])
            other = replace(other, **{field: tuple(vals)})
        params = make_params(t, other, c, "lyapunov")
        assert lib.setup(t.ctrl(), params) == SMC_E_SPECIALIZED, field
        before = raw(state)
        assert lib.update(state, params) == SMC_E_SPECIALIZED, field
        assert state.status == SMC_E_SPECIALIZED
        state.status = SMC_OK
        assert raw(state) == before
        assert to_np(state.tau).tolist() == to_np(tau_ok).tolist()
    # the general library takes any model
    gen_lib = libs.lib(n, precision)
    assert gen_lib.setup(gen_lib.t.ctrl(), make_params(gen_lib.t, other, c, "lyapunov")) == SMC_OK


@pytest.mark.parametrize("n", (2, 3, 6))
def test_specialized_kernels_are_smaller(n):
    """CasADi folds the baked constants: fewer instructions in every step and sim kernel (the sim
    kernels are MX Functions calling SX ones: counted with every call inlined, ``expand()``)."""

    def instructions(f):
        return (f.expand() if f.is_a("MXFunction") else f).n_instructions()

    robot = default_robot(n)
    gen = {s.name: instructions(s.function) for s in plan(GenerateConfig(n, robot)).functions}
    spec = {s.name: instructions(s.function) for s in plan(GenerateConfig(n, robot, specialize=True)).functions}
    # the same kernels; the general library's derive kernels also return the pivots of H0(q = 0)
    # for the setup's check, which the specialized one does not need (its model was checked once)
    assert gen.keys() == spec.keys()
    for name in spec:
        if "_k_step_" in name or "_k_sim_" in name or "_k_derive_" in name:
            assert spec[name] < gen[name], (name, spec[name], gen[name])
        else:  # inverse/forward dynamics take the chain explicitly (the plant): unchanged
            assert spec[name] == gen[name], name


def test_baked_model_must_have_positive_definite_inertia():
    """setup of a specialized library does not check H0(q = 0) (the model is fixed): plan does, once.
    One link with its mass at the joint and no inertia has H0 = 0."""
    from derive.codegen.config import ConfigError
    from derive.model.chain import PlanarChain
    from derive.model.spec import ControllerSpec, RobotSpec

    chain = PlanarChain(l=[1.0], m=[1.0], lc=[0.0], I=[0.0], g=0.0)
    robot = RobotSpec("point_at_joint", chain, chain, ControllerSpec(alpha=(2.0,), W=(1.0,)))
    plan(GenerateConfig(1, robot))  # the general library takes it (its setup says SMC_E_NOT_PD)
    with pytest.raises(ConfigError, match="not positive definite"):
        plan(GenerateConfig(1, robot, specialize=True))


def test_cli_specialize(tmp_path):
    def cli(*args):
        return subprocess.run(
            [sys.executable, "-m", "derive.cli", "generate", *args],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )

    robot = str(REPO / "robots" / "paper_2link.toml")
    p = cli("--specialize", robot, "--out", str(tmp_path / "g"))
    assert p.returncode == 0, p.stderr
    h = (tmp_path / "g" / "n2" / "smc2.h").read_text()
    assert "#define SMC2_SPECIALIZED 1" in h
    # the banner says how to regenerate it (not the plain `make generate N=2` of the defaults)
    assert "--specialize" in h.split("*/", 1)[0] and "make generate N=2`" not in h.split("*/", 1)[0]
    general = cli("--n", "2", "--out", str(tmp_path / "h"))
    assert general.returncode == 0 and "#define SMC2_SPECIALIZED 0" in (tmp_path / "h" / "n2" / "smc2.h").read_text()
    for args in (
        ["--specialize", robot, "--robot", robot],
        ["--specialize", robot, "--n", "3"],
        ["--specialize", str(tmp_path / "missing.toml")],
    ):
        bad = cli(*args, "--out", str(tmp_path / "bad"))
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, (args, bad.stderr)
        assert not (tmp_path / "bad").exists()
