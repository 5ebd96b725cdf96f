"""The generated C builds cleanly everywhere it is promised to.

* strict host C99 (``gcc -std=c99 -Wall -Wextra -Werror -pedantic -Wshadow
  -Wdouble-promotion -Wfloat-conversion -c``) of smcN.c, smcN_kernels.c, smc_runtime.c and
  example_main.c, in double and with -DSMC_REAL_FLOAT, n = 1, 2, 3, 6 (and n = 12 in double);
* the same sources (without example_main.c, which uses C99 designated initialisers) as C++
  with ``g++ -x c++`` and the same warnings, both precisions;
* the Cortex-M4F cross build (``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16
  -mfloat-abi=hard -Os -std=c99 -DSMC_REAL_FLOAT`` + the warnings);
* the host objects of those strict builds (gcc, g++ and clang, unoptimised) linked with the
  example program print the same numbers as the example built by ``make example`` (gcc -O2);
* float objects reference no double math function (``nm``: no undefined sin, cos, sqrt,
  fabs, ...; the float ones are used instead), and the Cortex-M4F library objects call no
  soft-float double helper (``__aeabi_d*``, ``__aeabi_f2d``, ...);
* the generated ``make example`` builds and runs in both precisions and prints 'step: ok';
* runtime_c/smc_sim.c builds (strict warnings, -O2, both precisions) against a generated
  folder and writes the documented CSV: header t,q1..,dq1..,tau1..,tausw1..,s1.., one row per
  step k = 0 ... round(T/dt) at t0 + k dt, the first step agreeing with smcN_sim_step; bad
  arguments give exit status 2.

Every compilation is run once per session (two at a time) and its result shared by the tests.
"""

from __future__ import annotations

import csv
import io
import math
import re

import numpy as np
import pytest

from conftest import ARM_FLAGS, PRECISIONS, REPO, SMC_OK, WARN, check, precision_flags, run
from derive.model.chain import PlanarChain

NS = (1, 2, 3, 6)
N_BIG = 12
MODES = ("c", "c++", "arm", "clang")
DOUBLE_MATH = {
    "sin",
    "cos",
    "tan",
    "sqrt",
    "fabs",
    "exp",
    "log",
    "tanh",
    "fmin",
    "fmax",
    "pow",
    "floor",
    "ceil",
    "sincos",
    "atan2",
    "atan",
    "asin",
    "acos",
    "hypot",
    "cbrt",
    "round",
    "trunc",
    "fmod",
    "sinh",
    "cosh",
    "expm1",
    "log1p",
    "log10",
    "log2",
    "exp2",
    "copysign",
    "nearbyint",
    "rint",
    "lround",
}
SOFT_DOUBLE = re.compile(r"^__aeabi_(d\w+|[a-z0-9]+2d|[a-z0-9]+2dz?)$")


def lib_files(n):
    return [f"smc{n}.c", f"smc{n}_kernels.c", "smc_runtime.c", f"smc{n}_describe.c"]


def mode_files(n, mode):
    """example_main.c is C only (designated initialisers)."""
    return lib_files(n) + ([] if mode == "c++" else ["example_main.c"])


def compile_argv(mode, precision, gen, src, obj):
    if mode == "c":
        return ["gcc", "-std=c99", *WARN, *precision_flags(precision), f"-I{gen}", "-c", gen / src, "-o", obj]
    if mode == "c++":
        return ["g++", "-x", "c++", *WARN, *precision_flags(precision), f"-I{gen}", "-c", gen / src, "-o", obj]
    if mode == "clang":
        return ["clang", "-std=c99", *WARN, *precision_flags(precision), f"-I{gen}", "-c", gen / src, "-o", obj]
    if mode == "arm":
        assert precision == "float"
        return ["arm-none-eabi-gcc", *ARM_FLAGS, *WARN, f"-I{gen}", "-c", gen / src, "-o", obj]
    raise ValueError(mode)


def combos(n):
    for mode in MODES:
        for precision in ("float",) if mode == "arm" else PRECISIONS:
            yield mode, precision


_BUILDS: dict = {}
#: the compilations above and below are cached per process: the module runs on one worker
PROCESS_CACHE = True


def builds(smc, n: int) -> dict:
    """{(mode, precision, file): (CompletedProcess, object path)} for one n, compiled once."""
    if n not in _BUILDS:
        gen = smc.gen(n)
        out = smc.base / "objs" / f"n{n}"
        jobs, objs = {}, {}
        for mode, precision in combos(n) if n != N_BIG else [("c", "double")]:
            d = out / f"{mode}-{precision}"
            d.mkdir(parents=True, exist_ok=True)
            for src in mode_files(n, mode):
                obj = d / (src[:-2] + ".o")
                jobs[(mode, precision, src)] = compile_argv(mode, precision, gen, src, obj)
                objs[(mode, precision, src)] = obj
        res = smc.compile_many(jobs)
        _BUILDS[n] = {k: (res[k], objs[k]) for k in jobs}
    return _BUILDS[n]


def _assert_clean(proc, what):
    check(proc, what)
    assert proc.stderr.strip() == "", f"{what}: diagnostics on stderr:\n{proc.stderr}"


@pytest.mark.parametrize("mode,precision", list(combos(0)), ids=[f"{m}-{p}" for m, p in combos(0)])
@pytest.mark.parametrize("n", NS)
def test_strict_build(smc, n, mode, precision):
    """Every source compiles with the strict warnings as errors, and says nothing; the host
    objects (C, C++ and clang, unoptimised) linked with the example program print what the
    example built by gcc -O2 prints (for C++ the example's C object calls the C++ library
    through the header's extern "C"): the numbers depend on neither compiler nor optimisation."""
    b = builds(smc, n)
    files = mode_files(n, mode)
    for src in files:
        proc, obj = b[(mode, precision, src)]
        _assert_clean(proc, f"n={n} {mode} {precision} {src}")
        assert obj.stat().st_size > 0
    if mode == "arm":  # run on the emulated Cortex-M4F in test_qemu.py
        return
    got = _example_output(strict_example(smc, n, mode, precision).stdout)
    assert got[0].startswith("step: ok") and len(got) == 2, got
    if n in EXAMPLE_NS:
        assert got == _example_output(examples(smc)[(n, precision)].stdout)
    else:
        assert got == _example_output(strict_example(smc, n, "c", precision).stdout)


def strict_example(smc, n: int, mode: str, precision: str):
    """The example program linked from the strict objects of one mode and run (C++: the
    library's C++ objects with the C object of example_main.c)."""
    b = builds(smc, n)
    objs = [b[(mode, precision, src)][1] for src in lib_files(n)]
    objs.append(b[("c" if mode == "c++" else mode, precision, "example_main.c")][1])
    exe = objs[0].parent / f"example-{mode}"
    link = "g++" if mode == "c++" else ("clang" if mode == "clang" else "gcc")
    check(run([link, *objs, "-lm", "-o", exe]), f"link {mode} {precision} n={n}")
    return check(run([exe]), f"example {mode} {precision} n={n}")


def _example_output(stdout: str) -> list:
    """The example program's result lines (make also echoes its commands)."""
    return [ln for ln in stdout.splitlines() if ln.startswith(("step: ", "after 1 s: q ="))]


def test_strict_build_n12_double(smc):
    """n = 12 (the largest n), host C99 in double (about 1.8 MB of kernels; ~3 s at -O0)."""
    b = builds(smc, N_BIG)
    for src in mode_files(N_BIG, "c"):
        proc, obj = b[("c", "double", src)]
        _assert_clean(proc, f"n=12 c double {src}")
        assert obj.stat().st_size > 0


def _undefined(nm, obj):
    proc = check(run([nm, "-u", obj]), f"{nm} -u {obj}")
    return {line.split()[-1] for line in proc.stdout.splitlines() if line.strip()}


@pytest.mark.parametrize("mode", ("c", "c++", "arm"))
@pytest.mark.parametrize("n", NS)
def test_float_objects_use_no_double_math(smc, n, mode):
    """In float mode no undefined reference to sin/cos/sqrt/fabs/... (the f versions instead)."""
    b = builds(smc, n)
    nm = "arm-none-eabi-nm" if mode == "arm" else "nm"
    kernel_syms = set()
    for src in lib_files(n):
        proc, obj = b[(mode, "float", src)]
        check(proc, f"n={n} {mode} float {src}")
        und = _undefined(nm, obj)
        bad = sorted(s for s in und if s in DOUBLE_MATH)
        assert not bad, f"{mode} float {src} references double math {bad}"
        if mode == "arm":
            soft = sorted(s for s in und if SOFT_DOUBLE.match(s))
            assert not soft, f"arm float {src} calls soft-float double helpers {soft}"
        if src.endswith("_kernels.c"):
            kernel_syms = und
    # the check looks at real references: the kernels do call the float trigonometry
    assert kernel_syms & {"sinf", "cosf", "sincosf"}, sorted(kernel_syms)


def test_double_objects_do_reference_double_math(smc):
    """Control for the test above: the same nm check sees sin/cos in a double object."""
    b = builds(smc, 2)
    proc, obj = b[("c", "double", "smc2_kernels.c")]
    check(proc, "n=2 c double kernels")
    assert _undefined("nm", obj) & {"sin", "cos", "sincos"}


# ---------------------------------------------------------------------------------------
# make example
# ---------------------------------------------------------------------------------------
EXAMPLE_NS = (1, 2, 3)
_EXAMPLES: dict = {}


def examples(smc) -> dict:
    """Run `make -C <copy> example PRECISION=...` for every n and precision, two at a time."""
    if not _EXAMPLES:
        jobs = {}
        for n in EXAMPLE_NS:
            for precision in PRECISIONS:
                d = smc.copy_gen(n, f"example-n{n}-{precision}")
                jobs[(n, precision)] = ["make", "-C", d, "example", f"PRECISION={precision}"]
        _EXAMPLES.update(smc.compile_many(jobs))
    return _EXAMPLES


@pytest.mark.slow
@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", EXAMPLE_NS)
def test_make_example(smc, n, precision):
    proc = examples(smc)[(n, precision)]
    check(proc, f"make example n={n} {precision}")
    lines = proc.stdout.splitlines()
    step = [ln for ln in lines if ln.startswith("step: ")]
    assert len(step) == 1 and step[0].startswith("step: ok"), proc.stdout
    taus = [float(x) for x in step[0].split("=", 1)[1].split()]
    assert len(taus) == n and all(math.isfinite(x) for x in taus)
    after = [ln for ln in lines if ln.startswith("after 1 s: q =")]
    assert len(after) == 1, proc.stdout
    q = [float(x) for x in after[0].split("=", 1)[1].split()]
    assert len(q) == n and all(math.isfinite(x) for x in q)
    # the example program really was compiled in the asked precision
    assert ("-DSMC_REAL_FLOAT" in proc.stdout) == (precision == "float"), proc.stdout


def test_make_example_switching_precision_rebuilds(smc):
    """The same folder built in double, then with PRECISION=float, must rebuild in float."""
    d = smc.copy_gen(1, "example-switch")
    check(run(["make", "-C", d, "example"]), "make example (double)")
    proc = check(run(["make", "-C", d, "example", "PRECISION=float"]), "make example PRECISION=float")
    assert "-DSMC_REAL_FLOAT" in proc.stdout, proc.stdout


# ---------------------------------------------------------------------------------------
# runtime_c/smc_sim.c
# ---------------------------------------------------------------------------------------
SIM_NS = (1, 2, 3)
_SIMS: dict = {}


def sim_program(smc, n):
    if n not in _SIMS:
        gen = smc.gen(n, fold=False)  # the tests pass a general link (gx, lcy, offset, sense)
        exe = smc.base / "sim" / f"smc_sim{n}"
        exe.parent.mkdir(parents=True, exist_ok=True)
        # built with the strict warnings too (double; float: test_sim_program_float_builds_strict)
        _assert_clean(
            run(
                [
                    "gcc",
                    "-std=c99",
                    "-O2",
                    *WARN,
                    f"-DSMC_N={n}",
                    f"-I{gen}",
                    REPO / "runtime_c" / "smc_sim.c",
                    *[gen / f for f in lib_files(n)],
                    "-lm",
                    "-o",
                    exe,
                ]
            ),
            f"smc_sim.c n={n}",
        )
        _SIMS[n] = exe
    return _SIMS[n]


def _header(n):
    cols = ["t"]
    for name in ("q", "dq", "tau", "tausw", "s"):
        cols += [f"{name}{i}" for i in range(1, n + 1)]
    return cols


def _nominal(n):
    l, m = [0.8 + 0.1 * i for i in range(n)], [1.0 + 0.2 * i for i in range(n)]
    lc, I = [0.4 * x for x in l], [0.05 + 0.01 * i for i in range(n)]
    # the general link's entries too (PARAM_LAYOUT): gx, lcy, offset, sense, then the joint terms
    # fv, fc, armature
    return (
        l
        + m
        + lc
        + I
        + [9.81, 0.5]
        + [0.02 * (i + 1) for i in range(n)]
        + [0.1 * i for i in range(n)]
        + [1.0 if i % 2 == 0 else -1.0 for i in range(n)]
        + [0.1 + 0.05 * i for i in range(n)]
        + [0.2 + 0.1 * i for i in range(n)]
        + [0.03 + 0.01 * i for i in range(n)]
    )


@pytest.mark.parametrize("T,dt,t0", [(0.05, 0.01, 0.0), (0.1, 0.03, 0.25), (0.0, 0.01, 1.0)])
@pytest.mark.parametrize("n", SIM_NS)
def test_sim_program_csv(smc, n, T, dt, t0):
    """Header t,q1..,dq1..,tau1..,tausw1..,s1..; rows k = 0 ... round(T/dt), t_k = t0 + k dt;
    row 0 is the initial state; numbers are %.17g."""
    exe = sim_program(smc, n)
    out = smc.base / "sim" / f"n{n}-{T}-{dt}-{t0}.csv"
    q0 = [0.1 * (i + 1) for i in range(n)]
    proc = run(
        [
            exe,
            "--nominal",
            ",".join(map(repr, _nominal(n))),
            "--T",
            repr(T),
            "--dt",
            repr(dt),
            "--t0",
            repr(t0),
            "--q0",
            ",".join(map(repr, q0)),
            "--out",
            out,
        ]
    )
    check(proc, "smc_sim")
    rows = list(csv.reader(io.StringIO(out.read_text())))
    assert rows[0] == _header(n)
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    steps = round(T / dt)
    assert data.shape == (steps + 1, 1 + 5 * n)
    assert np.all(np.isfinite(data))
    np.testing.assert_allclose(data[:, 0], t0 + np.arange(steps + 1) * dt, rtol=0, atol=1e-15)
    assert data[0, 1 : 1 + n].tolist() == q0 and data[0, 1 + n : 1 + 2 * n].tolist() == [0.0] * n


@pytest.mark.parametrize("n", (2, 3))
def test_sim_program_matches_sim_step(smc, n):
    """Row 1 of the CSV is one smcN_sim_step (via ctypes) from row 0 with the program's
    default reference c + a sin(omega t), disturbance D sin(omega_d t), defaults of smc_sim.c."""
    exe = sim_program(smc, n)
    out = smc.base / "sim" / f"n{n}-match.csv"
    q0 = [0.1 * (i + 1) for i in range(n)]
    nominal = _nominal(n)
    actual = [x * 1.1 for x in nominal[: 4 * n]] + nominal[4 * n :]
    dt = 0.01
    check(
        run(
            [
                exe,
                "--nominal",
                ",".join(map(repr, nominal)),
                "--actual",
                ",".join(map(repr, actual)),
                "--T",
                "0.02",
                "--dt",
                repr(dt),
                "--q0",
                ",".join(map(repr, q0)),
                "--switching",
                "step3",
                "--out",
                out,
            ]
        ),
        "smc_sim",
    )
    data = np.array([[float(x) for x in r] for r in list(csv.reader(io.StringIO(out.read_text())))[1:]])
    lib = smc.lib(n, "double", fold=False)
    t = lib.t
    params = t.params()
    params.model = t.make_chain(PlanarChain.from_vector(n, nominal))
    params.kp[:], params.kv[:], params.w[:] = [4.0] * n, [4.0] * n, [1.0] * n
    params.switching = 2
    if hasattr(params, "c"):  # the conventional laws' gains, at smc_sim.c's defaults (unused by dsmc)
        params.c[:], params.phi[:] = [2.0] * n, [0.05] * n
    plant = t.make_chain(PlanarChain.from_vector(n, actual))
    inp = t.sim_input()
    omega = math.pi
    for j in range(3):
        tj = 0.5 * dt * j
        for i in range(n):
            a = 0.2 if i % 2 == 0 else -0.2
            inp.ref[j].q[i] = 1.0 + a * math.sin(omega * tj)
            inp.ref[j].qd[i] = a * omega * math.cos(omega * tj)
            inp.ref[j].qdd[i] = -a * omega * omega * math.sin(omega * tj)
            inp.d[j][i] = 0.5 * math.sin(omega * tj)
    x = t.sim_state()
    x.q[:] = q0
    o = t.sim_output()
    assert lib.sim_step(params, plant, inp, dt, x, o) == SMC_OK
    np.testing.assert_allclose(data[0, 1 + 2 * n : 1 + 3 * n], list(o.tau), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(data[0, 1 + 4 * n : 1 + 5 * n], list(o.s), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(data[1, 1 : 1 + n], list(x.q), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(data[1, 1 + n : 1 + 2 * n], list(x.qd), rtol=1e-12, atol=1e-14)


def test_sim_program_float_builds_strict(smc):
    """smc_sim.c is clean under the strict warnings in float too (double: sim_program above)."""
    gen = smc.gen(2, fold=False)  # _nominal is a general link
    exe = smc.base / "sim" / "strict-float"
    exe.parent.mkdir(parents=True, exist_ok=True)
    proc = run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            *WARN,
            "-DSMC_REAL_FLOAT",
            "-DSMC_N=2",
            f"-I{gen}",
            REPO / "runtime_c" / "smc_sim.c",
            *[gen / f for f in lib_files(2)],
            "-lm",
            "-o",
            exe,
        ]
    )
    _assert_clean(proc, "smc_sim.c float")
    rows = check(
        run([exe, "--nominal", ",".join(map(repr, _nominal(2))), "--T", "0.01", "--dt", "0.005"]), "smc_sim float"
    ).stdout.splitlines()
    assert rows[0].split(",") == _header(2) and len(rows) == 1 + 3


def test_sim_program_bad_arguments(smc):
    """Documented exit status 2 for bad arguments, with one 'smc_sim: error:' line that names
    what is wrong, and no CSV row on stdout."""
    exe = sim_program(smc, 2)
    nominal = ",".join(map(repr, _nominal(2)))
    for argv, says in (
        (["--dt", "abc", "--nominal", nominal], "--dt: bad number in 'abc'"),
        (["--nominal", "1,2,3"], f"--nominal needs {len(_nominal(2))} comma-separated numbers, got '1,2,3'"),
        (["--T", "1"], "--nominal is required"),
        (["--nominal", nominal, "--switching", "nope"], "unknown switching reading 'nope'"),
        (["--nominal", nominal, "--dt", "-1"], "need dt > 0"),
    ):
        proc = run([exe, *argv])
        assert proc.returncode == 2, (argv, proc.returncode, proc.stderr)
        lines = proc.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("smc_sim: error:"), (argv, proc.stderr)
        assert says in lines[0] and proc.stdout == "", (argv, proc.stderr, proc.stdout[:200])


CXX_DEFAULTS_MAIN = r"""
#include <cstdio>
#include "smc2.h"
int main()
{
    smc2_params p;
    smc2_chain plant;
    smc2_ctrl st;
    smc2_input in = smc2_input();
    smc_real tau[SMC2_NQ];
    if (smc2_params_default(0) != SMC_E_NULL || smc2_plant_default(0) != SMC_E_NULL) return 3;
    if (smc2_params_default(&p) != SMC_OK || smc2_plant_default(&plant) != SMC_OK) return 4;
    if (smc2_setup(&st, &p) != SMC_OK) return 5;
    in.q_ref[0] = 1.0;
    if (smc2_step(&st, &in, 1e-3, tau) != SMC_OK) return 6;
    std::printf("w %.17g %.17g\nm %.17g %.17g\nplant_m %.17g %.17g\nplant_lc %.17g %.17g\nlaw %d\ntau %.17g %.17g\n",
                p.w[0], p.w[1], p.model.m[0], p.model.m[1], plant.m[0], plant.m[1], plant.lc[0], plant.lc[1],
                (int)p.law, tau[0], tau[1]);
    return 0;
}
"""


def test_defaults_as_functions_from_cxx11(smc, tmp_path):
    """C++ before C++20 cannot use SMCN_PARAMS_DEFAULT (designated initialisers): the functions
    smc2_params_default / smc2_plant_default give the same values, from a -std=c++11 -pedantic
    program linked against the C library."""
    from derive.model.robotfile import load_robot

    b = builds(smc, 2)
    objs = [b[("c", "double", f)][1] for f in lib_files(2)]
    src = tmp_path / "defaults.cpp"
    src.write_text(CXX_DEFAULTS_MAIN)
    exe = tmp_path / "defaults"
    _assert_clean(
        run(
            [
                "g++",
                "-std=c++11",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                f"-I{smc.gen(2)}",
                src,
                *objs,
                "-lm",
                "-o",
                exe,
            ]
        ),
        "C++11 program using the defaults functions",
    )
    proc = run([exe])
    check(proc, "C++11 defaults program")
    got = {ln.split()[0]: [float(x) for x in ln.split()[1:]] for ln in proc.stdout.splitlines()}
    robot = load_robot(REPO / "robots" / "paper_2link.toml")
    assert got["w"] == list(robot.controller.W)
    assert got["m"] == list(robot.nominal.m)
    assert got["plant_m"] == list(robot.actual.m) and got["plant_lc"] == list(robot.actual.lc)
    assert got["law"] == [0.0]  # SMC_LAW_DSMC
    # a real step ran: tracking an error of 1 rad on joint 1 needs torque
    assert abs(got["tau"][0]) > 0.1 and all(math.isfinite(t) for t in got["tau"])
