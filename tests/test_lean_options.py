"""Only what was asked is compiled in (issue 9): --readings, --protections, --prefix.

* a one-law, one-reading library holds one step kernel and no selector, and computes what
  the full library computes for that law and reading;
* --protections none: no saturation code in the step, tau_max/z_max/freeze refused by setup;
* --prefix: a --specialize'd and a general library of the same n compile into one program
  (strict flags), and both are called from it and agree on the paper case;
* derive.load_library: numpy in, numpy out, SmcError with code and text on an error.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from conftest import REPO, SMC_E_NOT_PD, SMC_E_PARAM, WARN, check, run
from derive import PlanarChain, SmcError, derive_dynamics, load_library
from derive.codegen.config import GenerateConfig, default_robot
from derive.codegen.render import generate
from derive.model.robotfile import load_robot


@pytest.fixture(scope="module")
def lean(tmp_path_factory):
    base = tmp_path_factory.mktemp("lean")
    robot = default_robot(2)
    return {
        "small": generate(
            GenerateConfig(2, robot, laws=("dsmc",), readings=("lyapunov",), protections=(), estimators=()),
            base / "small",
        ),
        "spec": generate(
            GenerateConfig(2, load_robot(REPO / "robots" / "paper_2link.toml"), specialize=True, name="smc2s"),
            base / "spec",
        ),
    }


def _inputs(n, seed):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, n) for _ in range(6)]


@pytest.mark.slow
def test_one_law_one_reading_holds_one_step_kernel(lean, smc):
    gen = lean["small"]
    text = (gen / "smc2.c").read_text()
    assert len(re.findall(r"smc2_k_step_\w+_direct\(", text)) == 1
    assert "switch (ctrl->kernel)" not in text
    kernels = (gen / "smc2_kernels.c").read_text()
    assert re.findall(r"^int (smc2_k_step_\w+)\(const", kernels, re.M) == ["smc2_k_step_dsmc_lyapunov"]
    small, full = load_library(gen), load_library(smc.gen(2))
    a, b = small.controller(), full.controller()
    for k in range(5):
        ins = _inputs(2, k)
        ta, tb = a.step(*ins, dt=1e-3), b.step(*ins, dt=1e-3)
        assert np.max(np.abs(ta - tb)) <= 1e-12 * max(1.0, np.max(np.abs(tb)))
        assert np.max(np.abs(a.z - b.z)) <= 1e-12
        # the torque before the limit: kept where the limit is compiled in (no limit set: = tau)
        assert a.tau_unsat is None and np.array_equal(b.tau_unsat, b.tau)
    assert np.max(np.abs(a.z)) > 0


def test_leanest_library_builds_strict_without_an_estimator(lean, tmp_path):
    """One law, one reading, no protection, no estimator: no estimator API or kernel is left
    (an unused kernel wrapper was a -Werror failure), and the library compiles under the strict
    flags in both precisions."""
    gen = lean["small"]
    assert "k_estimat" not in (gen / "smc2_kernels.c").read_text()
    assert "smc2_estimate" not in (gen / "smc2.h").read_text()
    for extra in ([], ["-DSMC_REAL_FLOAT"]):
        for src in ("smc2.c", "smc2_kernels.c", "smc_runtime.c"):
            obj = tmp_path / f"{src}{len(extra)}.o"
            proc = check(run(["gcc", "-std=c99", *WARN, *extra, "-O1", "-I", gen, "-c", gen / src, "-o", obj]), src)
            assert proc.stderr == "", proc.stderr


def test_protections_left_out_cost_nothing_and_are_refused(lean):
    gen = lean["small"]
    h = (gen / "smc2_kernels.h").read_text()
    assert "SMC2_STEP_IN_TAU_MAX" not in h and "SMC2_STEP_IN_Z_MAX" not in h and "SMC2_STEP_IN_FREEZE" not in h
    # the step kernel's parameter input pk: the model and kp, kv, w, c, phi; none of the
    # protections (the full library's also holds tau_max, z_max and freeze); then dk, what the
    # step computes from them alone (its derive kernel, run by setup)
    np_ = int(re.search(r"#define SMC2_NP (\d+)", (gen / "smc2.h").read_text())[1])
    sig = re.search(r"/\* smc2_k_step_dsmc_lyapunov:\(([^)]*)\)", (gen / "smc2_kernels.c").read_text())[1]
    assert re.search(rf",pk\[{np_ + 5 * 2}\],dk\[\d+\]$", sig), sig
    derive_sig = re.search(r"/\* smc2_k_derive_dsmc_lyapunov:\(([^)]*)\)", (gen / "smc2_kernels.c").read_text())[1]
    assert derive_sig == f"pk[{np_ + 5 * 2}]", derive_sig
    lib = load_library(gen)
    for field, value in (("tau_max", [1.0, 0.0]), ("z_max", [0.0, 2.0]), ("freeze_on_saturation", 1)):
        with pytest.raises(SmcError) as exc:
            lib.controller(**{field: value})
        assert exc.value.code == SMC_E_PARAM and "parameter" in exc.value.text
    lib.controller(tau_max=[0.0, 0.0])  # the off value is accepted


@pytest.mark.parametrize("law", ("smc-sat", "smc-sgn"))
def test_one_conventional_law_builds_strict_and_steps(tmp_path, law, capsys):
    """A library of one conventional law (no dsmc reading: step_index's reading is unused)
    compiles under the strict flags, in both precisions, and steps like the full library."""
    from derive.cli import main

    out = tmp_path / "g"
    assert main(["generate", "--n", "2", "--laws", law, "--law", law, "--out", str(out)]) == 0
    capsys.readouterr()
    gen = out / "n2"
    for extra in ([], ["-DSMC_REAL_FLOAT"]):
        for src in ("smc2.c", "smc2_kernels.c", "smc_runtime.c"):
            check(
                run(
                    [
                        "gcc",
                        "-std=c99",
                        *WARN,
                        *extra,
                        "-O2",
                        "-I",
                        str(gen),
                        "-c",
                        str(gen / src),
                        "-o",
                        str(tmp_path / (src + ".o")),
                    ]
                ),
                f"{law} {src} {extra}",
            )
    lib = load_library(gen)
    c = lib.controller()
    tau = c.step(*_inputs(2, 3), dt=1e-3)
    assert np.all(np.isfinite(tau)) and np.max(np.abs(tau)) > 0


@pytest.mark.slow
def test_prefix_links_specialized_and_general_into_one_program(lean, smc, tmp_path):
    """Both libraries of n = 2 in one strict -Werror program; smc_runtime.c compiled once."""
    spec, gen = lean["spec"], smc.gen(2)
    assert (spec / "smc2s.h").is_file() and "SMC2S_NQ" in (spec / "smc2s.h").read_text()
    main = tmp_path / "both.c"
    main.write_text(r"""
#include <stdio.h>
#include "smc2.h"
#include "smc2s.h"
int main(void)
{
    const smc2_params pg = SMC2_PARAMS_DEFAULT;
    const smc2s_params ps = SMC2S_PARAMS_DEFAULT;
    smc2_ctrl cg;
    smc2s_ctrl cs;
    smc2_input ig;
    smc2s_input is;
    smc_real tg[SMC2_NQ], ts[SMC2S_NQ];
    int i, k;
    if (smc2_setup(&cg, &pg) != SMC_OK || smc2s_setup(&cs, &ps) != SMC_OK) return 3;
    for (k = 0; k < 50; ++k) {
        for (i = 0; i < SMC2_NQ; ++i) {
            ig.q[i] = is.q[i] = (smc_real)(0.01 * k * (i + 1));
            ig.qd[i] = is.qd[i] = (smc_real)0.1;
            ig.qdd[i] = is.qdd[i] = (smc_real)(-0.2 * i);
            ig.q_ref[i] = is.q_ref[i] = (smc_real)1.0;
            ig.qd_ref[i] = is.qd_ref[i] = (smc_real)0.0;
            ig.qdd_ref[i] = is.qdd_ref[i] = (smc_real)0.0;
        }
        if (smc2_step(&cg, &ig, (smc_real)1e-3, tg) != SMC_OK) return 4;
        if (smc2s_step(&cs, &is, (smc_real)1e-3, ts) != SMC_OK) return 5;
    }
    printf("%.17g %.17g %.17g %.17g %d\n", tg[0], tg[1], ts[0], ts[1], SMC2S_SPECIALIZED);
    return 0;
}
""")
    exe = tmp_path / "both"
    check(
        run(
            [
                "gcc",
                "-std=c99",
                *WARN,
                "-O2",
                f"-I{gen}",
                f"-I{spec}",
                main,
                gen / "smc2.c",
                gen / "smc2_kernels.c",
                spec / "smc2s.c",
                spec / "smc2s_kernels.c",
                gen / "smc_runtime.c",
                "-lm",
                "-o",
                exe,
            ]
        ),
        "one program with both libraries",
    )
    vals = check(run([exe]), "run").stdout.split()
    tg, ts = np.array(vals[:2], float), np.array(vals[2:4], float)
    assert vals[4] == "1"
    assert np.max(np.abs(tg - ts)) <= 1e-10 * np.max(np.abs(tg)) and np.max(np.abs(tg)) > 0.1


@pytest.mark.slow
@pytest.mark.parametrize("n", (2, 3))
def test_load_library_numpy_api(smc, n):
    """inverse/forward dynamics with PlanarChain and arrays against the sympy model; SmcError
    carries the code and smc_status_str."""
    lib = load_library(smc.gen(n))
    rng = np.random.default_rng(n)
    chain = PlanarChain(
        l=rng.uniform(0.5, 1.5, n).tolist(),
        m=rng.uniform(0.5, 2, n).tolist(),
        lc=rng.uniform(0.1, 0.4, n).tolist(),
        I=rng.uniform(0.01, 0.1, n).tolist(),
        g=9.81,
    )
    q, qd, qdd = (rng.uniform(-1, 1, n) for _ in range(3))
    num = derive_dynamics(n).numeric(chain)
    tau = lib.inverse_dynamics(chain, q, qd, qdd)
    ref = num.H(q) @ qdd + num.M(q, qd) @ qd + num.G(q)
    assert isinstance(tau, np.ndarray) and tau.shape == (n,)
    assert np.max(np.abs(tau - ref)) <= 1e-12 * np.max(np.abs(ref))
    back = lib.forward_dynamics(chain, q, qd, tau)
    assert np.max(np.abs(back - qdd)) <= 1e-10
    bad = PlanarChain(l=[1.0] * n, m=[1.0] * n, lc=[0.0] * n, I=[0.0] * n, g=0.0)
    with pytest.raises(SmcError) as exc:
        lib.forward_dynamics(bad, q, qd, tau)
    assert exc.value.code == SMC_E_NOT_PD and exc.value.text == lib.status_str(SMC_E_NOT_PD)
    ctl = lib.controller()
    with pytest.raises(SmcError):
        ctl.step(q, qd, [math.nan] * n, q, qd, qdd, dt=1e-3)
    x1, out = lib.sim_step(None, None, np.zeros(3 * n), [(q, qd, qdd)] * 3, np.zeros((3, n)), 1e-3)
    assert x1.shape == (3 * n,) and np.all(np.isfinite(x1)) and set(out) == {"tau", "tau_sw", "s"}


def test_one_law_no_protections_clang_format_clean(lean):
    """The emitted API of a one-law library without protections (other blocks of the templates
    than the default's) is laid out as .clang-format asks (tests/test_format.py)."""
    from test_format import clang_format_diff

    gen = lean["small"]
    for name in ("smc2.c", "smc2.h"):
        assert clang_format_diff(gen / name) == "", name
