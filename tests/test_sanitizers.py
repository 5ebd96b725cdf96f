"""The generated C library and the simulation program under ASan + UBSan and valgrind.

* the paper case (and a few variants) simulated by runtime_c/smc_sim.c built with
  ``-fsanitize=address,undefined -fno-sanitize-recover=all`` runs clean and gives the same
  numbers as the normal build (to 1e-12);
* tools/fuzz/c/random_calls.c makes hundreds of thousands of seeded random calls (random
  bytes, random perturbations, valid-ish random parameters with step sequences) to every
  entry point under ASan + UBSan, n = 2 and 3, with the contract checks of fuzz_smc.c;
* the simulation program and random_calls (without sanitizers) run clean under
  ``valgrind --error-exitcode=1 --leak-check=full``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from conftest import SANITIZE  # noqa: E402
from derive import PlanarChain  # noqa: E402
from derive.sim.csim import build_sim_program, sim_command, simulate_c  # noqa: E402
from derive.sim.reference import Case  # noqa: E402

pytestmark = pytest.mark.fuzz

SAN = SANITIZE
SAN_ENV = {
    "ASAN_OPTIONS": "abort_on_error=0:detect_leaks=1:strict_string_checks=1",
    "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1",
}
VALGRIND = ["valgrind", "--error-exitcode=1", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible"]
RANDOM_CALLS = {2: 200_000, 3: 100_000}  # inputs per n under the sanitizers
VALGRIND_CALLS = 1500

# paper case (Table A, alpha = 2, W = [1, 3]) and variants: (switching, keyword arguments)
VARIANTS = {
    "lyapunov": ("lyapunov", {}),
    "paper-literal": ("paper-literal", {}),
    "step3": ("step3", {}),
    "smc-sat-tau-max": ("lyapunov", {"law": "smc-sat", "tau_max": [3.0, 2.0]}),
    "dsmc-protections": ("lyapunov", {"tau_max": [3.0, 1.0], "z_max": [0.5, 0.5], "freeze": True}),
}


@pytest.fixture(autouse=True)
def _sanitizer_env(monkeypatch):
    for k, v in SAN_ENV.items():
        monkeypatch.setenv(k, v)


@pytest.fixture(scope="module")
def sim_exes():
    """(normal, sanitized) simulation programs for n = 2 (gcc)."""
    return build_sim_program(2, cc="gcc"), build_sim_program(2, cc="gcc", extra_flags=SAN, tag="-asan")


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_paper_case_under_sanitizers_matches_normal_build(sim_exes, variant):
    normal, asan = sim_exes
    switching, kw = VARIANTS[variant]
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    a = simulate_c(nom, act, [2.0, 2.0], [1.0, 3.0], switching, dt=1e-3, T=10.0, exe=normal, **kw)
    b = simulate_c(nom, act, [2.0, 2.0], [1.0, 3.0], switching, dt=1e-3, T=10.0, exe=asan, **kw)
    assert np.array_equal(a.t, b.t)
    for name in ("q", "qd", "tau", "tausw", "s"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.all(np.isfinite(y)), name
        err = float(np.abs(x - y).max())
        assert err <= 1e-12, f"{variant}: max |{name} normal - {name} asan| = {err:.3e}"


@pytest.fixture(scope="module")
def gens(tmp_path_factory, smc):
    """A folder for the builds, and the session's generations of n = 2 and 3."""
    return tmp_path_factory.mktemp("sanitizers"), {n: smc.gen(n) for n in (2, 3)}


def _build_random_calls(base: Path, gen: Path, n: int, flags: list, tag: str) -> Path:
    exe = base / f"random_calls{n}{tag}"
    cmd = [
        "gcc",
        *flags,
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        f"-DSMC_N={n}",
        f"-I{gen}",
        f"-I{REPO / 'runtime_c'}",
        str(REPO / "tools" / "fuzz" / "c" / "random_calls.c"),
        str(gen / f"smc{n}.c"),
        str(gen / f"smc{n}_kernels.c"),
        str(gen / "smc_runtime.c"),
        "-lm",
        "-o",
        str(exe),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"$ {' '.join(cmd)}\n{proc.stderr[-4000:]}"
    return exe


def _counts(stdout: str) -> dict:
    out = {}
    for line in stdout.splitlines():
        name, _, calls, _, ok, _, err = line.split()
        out[name] = (int(calls), int(ok), int(err))
    return out


@pytest.mark.parametrize("n", [2, 3])
def test_random_calls_under_sanitizers(gens, n):
    """Every entry point, successes and errors alike, with no sanitizer report or violation."""
    base, g = gens
    exe = _build_random_calls(base, g[n], n, SAN, "-asan")
    proc = subprocess.run([str(exe), str(1000 + n), str(RANDOM_CALLS[n])], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stderr[-5000:]}"
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr, proc.stderr[-5000:]
    counts = _counts(proc.stdout)
    print(f"n={n}: {counts}")
    assert set(counts) == {"step", "forward_dynamics", "inverse_dynamics", "sim_step", "setup", "update"}
    for name, (calls, ok, err) in counts.items():
        least = 100 if name == "update" else 1000  # update: op-0 records and gain-scheduling sequences
        assert calls >= 10 * least and ok >= least and err >= least, (name, calls, ok, err)


def test_random_calls_under_valgrind(gens):
    base, g = gens
    exe = _build_random_calls(base, g[2], 2, ["-g", "-O1"], "-plain")
    proc = subprocess.run([*VALGRIND, str(exe), "7", str(VALGRIND_CALLS)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-5000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr, proc.stderr[-5000:]
    assert sum(c[1] for c in _counts(proc.stdout).values()) > 100


def test_sim_program_under_valgrind():
    """The paper case for 0.5 s: no invalid access, no uninitialised value, no leak."""
    exe = build_sim_program(2, cc="gcc", extra_flags=["-g"], tag="-g")
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    with tempfile.TemporaryDirectory(prefix="smcgen-vg-") as tmp:
        out = Path(tmp) / "sim.csv"
        cmd = sim_command(
            exe,
            nom,
            act,
            np.array([2.0, 2.0]),
            [1.0, 3.0],
            "lyapunov",
            1e-3,
            0.5,
            0.0,
            Case.paper(2),
            [0.0, 0.0],
            [0.0, 0.0],
            out,
            tau_max=[3.0, 3.0],
            z_max=[1.0, 1.0],
        )
        proc = subprocess.run(
            [*VALGRIND, *cmd],
            capture_output=True,
            text=True,
            timeout=600,
            env={k: v for k, v in os.environ.items() if k not in SAN_ENV},
        )
        assert proc.returncode == 0, proc.stderr[-5000:]
        assert "ERROR SUMMARY: 0 errors" in proc.stderr, proc.stderr[-5000:]
        rows = out.read_text().splitlines()
        assert len(rows) == 1 + 501
