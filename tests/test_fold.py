"""Folding defaulted chain terms at generation (``smcgen generate`` without ``--no-fold``).

A row of PARAM_LAYOUT with a default (the value that makes its term vanish) that the robot's
nominal and actual chains hold everywhere becomes constants in every kernel.  Checked here:

* which rows fold: every row with a default is treated alike (none is named), and a row that
  either chain sets is not folded;
* the kernels of a folded library are smaller, and equal to the --no-fold ones when nothing
  folds;
* a folded library refuses a folded field holding anything else with ``SMC_E_FOLDED`` in every
  function that takes a chain (state and outputs untouched, safe torque out), and otherwise
  computes what the --no-fold library and the independent references compute (1e-9), on random
  paper-link chains and on a general robot (only its default rows folded).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from test_c_api import (
    READINGS,
    call_sim,
    call_step,
    make_case,
    make_input,
    make_params,
    make_sim_case,
    ref_sim,
    ref_step,
)
from test_general_link import random_general_chain, rnea_general

from conftest import SMC_E_FOLDED, SMC_E_PARAM, SMC_OK, Lib, assert_rel_close, make_random_state, raw, to_np
from derive import load_library
from derive.codegen.config import GenerateConfig, default_robot
from derive.codegen.plan import plan
from derive.codegen.plant import foldable_rows
from derive.codegen.render import generate
from derive.model.chain import PlanarChain
from derive.model.params import PARAM_LAYOUT, param_count
from derive.model.spec import ControllerSpec, RobotSpec

NS = (2, 3)
TOL = 1e-9
DEFAULTED = [(name, per_joint, default) for name, per_joint, *_r, default in PARAM_LAYOUT if default is not None]


def _non_default(default: float) -> float:
    """A valid value other than the default (a sign row admits only -1 besides +1)."""
    return -default if default in (1.0, -1.0) else default + 0.25


def _with(chain: PlanarChain, name: str, per_joint: bool, value: float, k: int = 0) -> PlanarChain:
    """chain with entry k of the row ``name`` set to ``value`` (through the flat layout)."""
    v = list(chain.as_vector())
    off = 0
    for nm, pj, *_ in PARAM_LAYOUT:
        if nm == name:
            v[off + (k if pj else 0)] = value
            break
        off += chain.n if pj else 1
    return PlanarChain.from_vector(chain.n, v)


def _setting_every_row(chain: PlanarChain) -> PlanarChain:
    """chain with entry 0 of every defaulted row off its default (a random draw may leave one)."""
    for name, per_joint, default in DEFAULTED:
        chain = _with(chain, name, per_joint, _non_default(default))
    return chain


def _header_folded(gen) -> set:
    h = (gen / f"smc{gen.name[1:]}.h").read_text()
    return {m.group(1).lower() for m in re.finditer(r"#define SMC\d+_FOLDED_(\w+) 1\b", h)}


# ---------------------------------------------------------------------------------------
# which rows fold
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", (1, 2, 3))
def test_every_defaulted_row_folds_unless_a_chain_sets_it(n):
    base = default_robot(n).nominal
    all_rows = tuple(name for name, _, _ in DEFAULTED)
    assert foldable_rows(base, base) == all_rows
    for name, per_joint, default in DEFAULTED:
        for k in range(n if per_joint else 1):
            other = _with(base, name, per_joint, _non_default(default), k)
            expect = tuple(r for r in all_rows if r != name)
            assert foldable_rows(other, base) == expect, (name, k)  # the nominal sets it
            assert foldable_rows(base, other) == expect, (name, k)  # the actual sets it
    # a general chain sets every row: nothing folds
    gen = _setting_every_row(random_general_chain(np.random.default_rng(n), n))
    assert foldable_rows(gen, gen) == ()


def _instructions(config) -> dict:
    # (the estimators' gains kernels read only their gains and dt, and their constant-model steps
    # only the gains and the B0 that setup computed: they never read the chain, nothing folds)
    return {
        s.name: (s.function.expand() if s.function.is_a("MXFunction") else s.function).n_instructions()
        for s in plan(config).functions
        if s.kind not in ("estg", "estb")
    }


@pytest.mark.parametrize("n", (2, 3, 6))
def test_folded_kernels_are_smaller_and_no_fold_keeps_them(n):
    """Every kernel of the folded library has fewer instructions than the --no-fold one (the
    simulation kernels, MX Functions calling SX ones, counted with every call inlined); a robot
    that sets every row folds nothing, and its kernels are the --no-fold ones."""
    robot = default_robot(n)
    folded = _instructions(GenerateConfig(n, robot))
    kept = _instructions(GenerateConfig(n, robot, fold=False))
    assert folded.keys() == kept.keys()
    for name in folded:
        assert folded[name] < kept[name], (name, folded[name], kept[name])
    g = _setting_every_row(random_general_chain(np.random.default_rng(7), n))
    general = replace(robot, nominal=g, actual=g)
    assert _instructions(GenerateConfig(n, general)) == _instructions(GenerateConfig(n, general, fold=False))


# ---------------------------------------------------------------------------------------
# the folded library against --no-fold and the references
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pair(smc):
    """{n: (folded Lib, --no-fold Lib)} of the default robots (double)."""
    out = {}
    for n in NS:
        assert _header_folded(smc.gen(n)) == {name for name, _, _ in DEFAULTED}
        assert _header_folded(smc.gen(n, fold=False)) == set()
        out[n] = (smc.lib(n, "double"), smc.lib(n, "double", fold=False))
    return out


@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", NS)
def test_folded_step_matches_no_fold_and_reference(pair, n, seed, reading):
    folded, kept = pair[n]
    c = make_case(n, seed, "double")
    (tau, z_next, S, tau_sw), _ = ref_step(c, reading)
    outs = []
    for lib in (folded, kept):
        st, got, state = call_step(lib, c, reading)
        assert st == SMC_OK
        outs.append((to_np(got), to_np(state.z), to_np(state.s), to_np(state.tau_sw)))
        assert_rel_close(outs[-1][0], tau, TOL, "tau vs reference")
        assert_rel_close(outs[-1][1], z_next, TOL, "z_next vs reference")
        assert_rel_close(outs[-1][3], tau_sw, TOL, "tau_sw vs reference")
    for a, b, what in zip(outs[0], outs[1], ("tau", "z", "s", "tau_sw")):
        assert_rel_close(a, b, TOL, f"{what}: folded vs --no-fold")


@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", NS)
def test_folded_dynamics_match_no_fold_and_newton_euler(pair, n, seed):
    folded, kept = pair[n]
    rng = np.random.default_rng([n, seed, 31])
    c = make_case(n, seed, "double").chain
    q, qd, qdd = make_random_state(rng, n)
    tau_ref = rnea_general(c, q, qd, qdd)
    res = []
    for lib in (folded, kept):
        t = lib.t
        tau, acc = t.array(), t.array()
        assert lib.inverse_dynamics(t.make_chain(c), t.vec(q), t.vec(qd), t.vec(qdd), tau) == SMC_OK
        assert_rel_close(to_np(tau), tau_ref, TOL, "inverse dynamics vs Newton-Euler")
        assert lib.forward_dynamics(t.make_chain(c), t.vec(q), t.vec(qd), t.vec(tau_ref), acc) == SMC_OK
        assert_rel_close(to_np(acc), qdd, 1e-8, "forward dynamics inverts Newton-Euler")
        res.append((to_np(tau), to_np(acc)))
    assert_rel_close(res[0][0], res[1][0], TOL, "inverse dynamics: folded vs --no-fold")
    assert_rel_close(res[0][1], res[1][1], TOL, "forward dynamics: folded vs --no-fold")


@pytest.mark.parametrize("reading", READINGS)
@pytest.mark.parametrize("n", NS)
def test_folded_sim_step_matches_no_fold_and_reference(pair, n, reading):
    folded, kept = pair[n]
    s = make_sim_case(n, 0, "double", reading)
    x_next, tau, _, _, _, _ = ref_sim(s, reading)
    got = []
    for lib in (folded, kept):
        st, x, out = call_sim(lib, s, reading)
        assert st == SMC_OK
        assert_rel_close(x, x_next, TOL, "x_next vs reference")
        assert_rel_close(to_np(out.tau), tau, TOL, "tau vs reference")
        got.append(x)
    assert_rel_close(got[0], got[1], TOL, "x_next: folded vs --no-fold")


@pytest.mark.parametrize("n", NS)
def test_folded_library_refuses_a_non_default_field(pair, n):
    """Each folded field off its default, in each function taking a chain: SMC_E_FOLDED, nothing
    written (ctrl but its status, tau_out = the safe torque, x, qdd_out, tau_out of the
    dynamics); the --no-fold library takes the same chain."""
    folded, kept = pair[n]
    t = folded.t
    assert b"--no-fold" in folded.status_str(SMC_E_FOLDED)
    c = make_case(n, 0, "double")
    st, tau_ok, state = call_step(folded, c, "lyapunov")
    assert st == SMC_OK
    s = make_sim_case(n, 0, "double", "lyapunov")
    q, qd, qdd = make_random_state(np.random.default_rng(n), n)
    for name, per_joint, default in DEFAULTED:
        for k in sorted({0, (n - 1) if per_joint else 0}):
            other = _with(c.chain, name, per_joint, _non_default(default), k)
            what = f"{name}[{k}]"
            params = make_params(t, other, c, "lyapunov")
            fresh = t.ctrl()
            blank = raw(fresh)
            assert folded.setup(fresh, params) == SMC_E_FOLDED, what
            assert fresh.status == SMC_E_FOLDED
            fresh.status = 0
            assert raw(fresh) == blank, what
            before = raw(state)
            assert folded.update(state, params) == SMC_E_FOLDED, what
            assert state.status == SMC_E_FOLDED
            state.status = SMC_OK
            assert raw(state) == before, what
            # the controller set up before steps on with its own parameters
            tau = t.array()
            assert folded.step(state, make_input(t, c), c.dt, tau) == SMC_OK
            state = call_step(folded, c, "lyapunov")[2]
            for fn, arg3 in ((folded.inverse_dynamics, qdd), (folded.forward_dynamics, qd)):
                out = t.vec([7.0] * n)
                assert fn(t.make_chain(other), t.vec(q), t.vec(qd), t.vec(arg3), out) == SMC_E_FOLDED, what
                assert to_np(out).tolist() == [7.0] * n
            reg = folded.lib.fn("regressor")
            y = (t.real * (n * 7 * n))(*([7.0] * (7 * n * n)))
            assert reg(t.make_chain(other), t.vec(q), t.vec(qd), t.vec(qdd), y) == SMC_E_FOLDED, what
            assert list(y) == [7.0] * (7 * n * n)
            # sim_step: a folded field off its default in the plant, then in the controller's model
            for sim in (
                replace(s, actual=_with(s.actual, name, per_joint, _non_default(default), k)),
                replace(s, c=replace(s.c, chain=_with(s.c.chain, name, per_joint, _non_default(default), k))),
            ):
                st, x, _ = call_sim(folded, sim, "lyapunov")
                assert st == SMC_E_FOLDED, what
                assert x.tolist() == s.x.tolist()
            # the --no-fold library takes it
            kt = kept.t
            assert kept.setup(kt.ctrl(), make_params(kt, other, c, "lyapunov")) == SMC_OK, what
        # NaN in a folded field is SMC_E_FOLDED too (anything but the default); in another field
        # it stays SMC_E_PARAM
        params = make_params(t, c.chain, c, "lyapunov")
        if per_joint:
            getattr(params.model, name)[n - 1] = math.nan
        else:
            setattr(params.model, name, math.nan)
        assert folded.setup(t.ctrl(), params) == SMC_E_FOLDED, name
    params = make_params(t, c.chain, c, "lyapunov")
    params.model.m[0] = math.nan
    assert folded.setup(t.ctrl(), params) == SMC_E_PARAM


# ---------------------------------------------------------------------------------------
# a general robot: only the rows it leaves at their defaults fold
# ---------------------------------------------------------------------------------------
def _general_robot(n: int, seed: int) -> RobotSpec:
    """Nominal and actual general chains with gx = 0 and offset = 0 (those rows fold; lcy and
    sense are set and stay runtime inputs)."""
    rng = np.random.default_rng([n, seed, 5])
    nom, act = (replace(random_general_chain(rng, n), gx=0.0, offset=(0.0,) * n) for _ in range(2))
    return RobotSpec(f"general_{n}", nom, act, ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n))


@pytest.fixture(scope="module")
def general(tmp_path_factory):
    """{n: (robot, folded Lib, --no-fold Lib)} of _general_robot (double)."""
    out = {}
    for n in NS:
        robot = _general_robot(n, 0)
        base = tmp_path_factory.mktemp(f"fold-general-{n}")
        libs = []
        for fold in (True, False):
            gen = generate(GenerateConfig(n, robot, fold=fold), base / ("fold" if fold else "nofold"))
            libs.append(Lib(load_library(gen, "double")))
            assert _header_folded(gen) == (set(foldable_rows(robot.nominal, robot.actual)) if fold else set())
        out[n] = (robot, *libs)
    return out


@pytest.mark.parametrize("seed", (0, 1, 2))
@pytest.mark.parametrize("n", NS)
def test_general_robot_folds_only_its_default_rows(general, n, seed):
    robot, folded, kept = general[n]
    # gx and offset at 0 here, and the robot has no friction nor armature
    assert set(foldable_rows(robot.nominal, robot.actual)) == {"gx", "offset", "fv", "fc", "armature"} & {
        r for r, _, _ in DEFAULTED
    }
    rng = np.random.default_rng([n, seed, 17])
    # another general chain of the same kind: lcy and sense at run time, gx and offset at 0
    chain = replace(random_general_chain(rng, n), gx=0.0, offset=(0.0,) * n)
    q, qd, qdd = make_random_state(rng, n)
    tau_ref = rnea_general(chain, q, qd, qdd)
    got = []
    for lib in (folded, kept):
        t = lib.t
        tau = t.array()
        assert lib.inverse_dynamics(t.make_chain(chain), t.vec(q), t.vec(qd), t.vec(qdd), tau) == SMC_OK
        assert_rel_close(to_np(tau), tau_ref, TOL, "general robot: inverse dynamics vs Newton-Euler")
        got.append(to_np(tau))
    assert_rel_close(got[0], got[1], TOL, "general robot: folded vs --no-fold")
    # the controller step on that chain, against the reference
    c = replace(make_case(n, seed, "double"), chain=chain)
    (tau, z_next, _, tau_sw), _ = ref_step(c, "lyapunov")
    for lib in (folded, kept):
        st, out, state = call_step(lib, c, "lyapunov")
        assert st == SMC_OK
        assert_rel_close(to_np(out), tau, TOL, "general robot: step tau vs reference")
        assert_rel_close(to_np(state.tau_sw), tau_sw, TOL, "general robot: step tau_sw vs reference")
    # a folded row set: refused by the folded library only
    t = folded.t
    moved = replace(chain, gx=1.5)
    assert folded.inverse_dynamics(t.make_chain(moved), t.vec(q), t.vec(qd), t.vec(qdd), t.array()) == SMC_E_FOLDED
    kt = kept.t
    assert kept.inverse_dynamics(kt.make_chain(moved), kt.vec(q), kt.vec(qd), kt.vec(qdd), kt.array()) == SMC_OK


def test_cli_no_fold(tmp_path):
    """``smcgen generate --no-fold`` keeps every field a runtime input (header, README, the
    banner's regeneration hint); without it the paper robot's defaulted fields are folded."""
    import subprocess
    import sys

    from conftest import REPO

    def cli(*args):
        return subprocess.run(
            [sys.executable, "-m", "derive.cli", "generate", "--n", "2", *args],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )

    for opts, folded in (((), {name for name, _, _ in DEFAULTED}), (("--no-fold",), set())):
        out = tmp_path / ("nofold" if opts else "fold")
        p = cli("--out", str(out), *opts)
        assert p.returncode == 0, p.stderr
        gen = out / "n2"
        assert _header_folded(gen) == folded
        h = (gen / "smc2.h").read_text()
        readme = (gen / "README.md").read_text()
        banner = h.split("*/", 1)[0]
        np_ = int(re.search(r"#define SMC2_NP (\d+)", h).group(1))
        nchain = int(re.search(r"#define SMC2_NCHAIN (\d+)", h).group(1))
        skipped = sum(2 if pj else 1 for name, pj, _ in DEFAULTED if name in folded)
        assert nchain == param_count(2) and np_ == nchain - skipped
        if opts:
            assert "--no-fold" in banner and "none (`--no-fold`)" in readme
        else:
            assert "make generate N=2`" in banner and "`gx` = 0.0" in readme
