"""libFuzzer + ASan + UBSan on the generated C API (tools/fuzz/c/fuzz_smc.c).

The harness calls every entry point of a freshly generated smcN library with fuzzed bytes
(raw struct contents and perturbed valid defaults) and aborts on any violation of the
documented contract; see the comment at the top of fuzz_smc.c.  The fuzzer runs for
``$SMC_FUZZ_SECONDS`` (default 20; ``.ci/run`` sets 15) on n = 2 in double, and a quarter
of that on n = 2 in float and on n = 3.  It starts from a copy of the checked-in seed corpus
``tools/fuzz/corpus`` (never written to).  Two mutated libraries prove that the harness
catches a broken contract.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

pytestmark = pytest.mark.fuzz

FUZZ_SRC = REPO / "tools" / "fuzz" / "c"
CORPUS = REPO / "tools" / "fuzz" / "corpus"
CLANG = os.environ.get("SMC_FUZZ_CC", "clang")
FUZZ_FLAGS = [
    "-g",
    "-O1",
    "-fsanitize=fuzzer,address,undefined",
    "-fno-sanitize-recover=all",
    "-std=c99",
    "-Wall",
    "-Wextra",
]
SECONDS = float(os.environ.get("SMC_FUZZ_SECONDS", "20"))
MIN_EXECS_PER_SECOND = 100  # far below what any machine does (~10^4/s); catches a stuck run

# (n, precision, share of SECONDS)
RUNS = [(2, "double", 1.0), (2, "float", 0.25), (3, "double", 0.25)]
# mutants: (name, replace this in smcN.c, by this, the violation the fuzzer must report)
MUTANTS = {
    "adaptive-lo-unchecked": (
        "((i >= SMC2_NQ) || (ap->lo[i] > SMC_LIT(0.0)))",
        "(i >= 0)",
        "SMC_OK from adaptive_setup for invalid params",
    ),
    "safe-torque-zero": (
        "tau_out[i] =\n            ((ctrl != NULL) && (isfinite(ctrl->tau[i]) != 0)) ? ctrl->tau[i] : SMC_LIT(0.0);",
        "tau_out[i] = SMC_LIT(0.0);",
        "error without the safe torque in tau_out",
    ),
    "no-dt-check": (
        "if ((isfinite(dt) != 0) && (dt > SMC_LIT(0.0))) {\n            dt_ok = 1;",
        "if (isfinite(dt) != 0) {\n            dt_ok = 1;",
        "SMC_OK for a dt that is not finite and > 0",
    ),
}


class _Builds:
    """Kernel objects (per n, precision) and fuzzer binaries of the session's generations."""

    def __init__(self, base: Path, smc):
        self.base = base
        self.smc = smc
        self.gens: dict = {}

    def gen(self, n: int) -> Path:
        if n not in self.gens:
            self.gens[n] = self.smc.gen(n)
        return self.gens[n]

    def kernels(self, n: int, precision: str) -> Path:
        """The kernels, the bulk of the compile time, as one object per n and precision."""
        gen = self.gens[n]
        obj = self.base / f"kernels-n{n}-{precision}.o"
        _cc([*_flags(precision), f"-DSMC_N={n}", f"-I{gen}", "-c", str(gen / f"smc{n}_kernels.c"), "-o", str(obj)])
        return obj

    def build(self, n: int, precision: str, mutant: str | None, kernels: Path) -> Path:
        gen = self.gens[n]
        tag = f"n{n}-{precision}" + (f"-{mutant}" if mutant else "")
        out = self.base / tag
        out.mkdir(parents=True, exist_ok=True)
        lib_c = gen / f"smc{n}.c"
        if mutant:
            old, new, _ = MUTANTS[mutant]
            text = lib_c.read_text()
            assert text.count(old) == 1, f"mutant {mutant}: the pattern is not in smc{n}.c (update MUTANTS)"
            lib_c = out / f"smc{n}.c"
            lib_c.write_text(text.replace(old, new))
        exe = out / f"fuzz_smc{n}"
        _cc(
            [
                *_flags(precision),
                f"-DSMC_N={n}",
                f"-I{gen}",
                f"-I{REPO / 'runtime_c'}",
                str(FUZZ_SRC / "fuzz_smc.c"),
                str(lib_c),
                str(gen / "smc_runtime.c"),
                str(kernels),
                "-lm",
                "-o",
                str(exe),
            ]
        )
        return exe


def _flags(precision: str) -> list:
    return FUZZ_FLAGS + (["-DSMC_REAL_FLOAT"] if precision == "float" else [])


def _cc(args: list) -> None:
    cmd = [CLANG, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    hint = (
        "\n(libFuzzer's runtime is missing: apt-get install libclang-rt-14-dev)"
        if "libclang_rt.fuzzer" in proc.stderr
        else ""
    )
    assert proc.returncode == 0, f"building the fuzzer failed:\n$ {' '.join(cmd)}\n{proc.stderr[-4000:]}{hint}"


@pytest.fixture(scope="module")
def fuzzers(tmp_path_factory, smc):
    """{(n, precision, mutant): fuzzer binary}, compiled in parallel."""
    b = _Builds(tmp_path_factory.mktemp("fuzz"), smc)
    keys = [(n, p, None) for n, p, _ in RUNS] + [(2, "double", m) for m in MUTANTS]
    objs = sorted({(n, p) for n, p, _ in keys})
    for n in sorted({n for n, _ in objs}):
        b.gen(n)
    with ThreadPoolExecutor(max_workers=min(4, os.cpu_count() or 1)) as ex:
        kern = dict(zip(objs, ex.map(lambda k: b.kernels(*k), objs)))
        futs = {k: ex.submit(b.build, *k, kern[k[:2]]) for k in keys}
        return {k: f.result() for k, f in futs.items()}


def run_fuzzer(exe: Path, work: Path, args: list) -> subprocess.CompletedProcess:
    """Run exe on a copy of the seed corpus in work/ (artifacts land there too)."""
    corpus = work / "corpus"
    shutil.rmtree(corpus, ignore_errors=True)
    shutil.copytree(CORPUS, corpus)
    cmd = [str(exe), *args, "-print_final_stats=1", "-timeout=10", f"-artifact_prefix={work}/", str(corpus)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=600 + 2 * SECONDS)


def _executed(stderr: str) -> int:
    m = re.search(r"stat::number_of_executed_units:\s*(\d+)", stderr)
    assert m, f"libFuzzer printed no final stats:\n{stderr[-3000:]}"
    return int(m.group(1))


def _findings(work: Path) -> list:
    return sorted(p.name for p in work.iterdir() if re.match(r"(crash|leak|timeout|oom|slow-unit)-", p.name))


def test_corpus_is_what_the_script_writes(tmp_path):
    """The checked-in seeds are exactly make_corpus.py's output (deterministic)."""
    subprocess.run([sys.executable, str(REPO / "tools" / "fuzz" / "make_corpus.py"), str(tmp_path)], check=True)
    want = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    have = {p.name: p.read_bytes() for p in CORPUS.iterdir()}
    assert sorted(have) == sorted(want), "corpus out of date: python3 tools/fuzz/make_corpus.py"
    assert all(have[k] == want[k] for k in want), "corpus out of date: python3 tools/fuzz/make_corpus.py"
    assert len(want) >= 20


@pytest.mark.parametrize("n,precision,share", RUNS, ids=[f"n{n}-{p}" for n, p, _ in RUNS])
def test_fuzz_finds_nothing(fuzzers, tmp_path, n, precision, share):
    """A bounded libFuzzer run: exit status 0, no artifact, and really many executions."""
    seconds = max(5, int(round(SECONDS * share)))
    proc = run_fuzzer(fuzzers[(n, precision, None)], tmp_path, [f"-max_total_time={seconds}"])
    found = _findings(tmp_path)
    violation = [
        ln for ln in proc.stderr.splitlines() if "CONTRACT VIOLATION" in ln or "ERROR:" in ln or "runtime error" in ln
    ]
    assert proc.returncode == 0 and not found, (
        f"fuzzer n={n} {precision}: exit {proc.returncode}, artifacts {found} in {tmp_path}\n"
        + "\n".join(violation[:5])
        + "\n--- stderr tail\n"
        + proc.stderr[-4000:]
    )
    execs = _executed(proc.stderr)
    rate = execs / seconds
    print(f"fuzz n={n} {precision}: {execs} executions in {seconds} s ({rate:.0f}/s)")
    assert execs >= MIN_EXECS_PER_SECOND * seconds, f"only {execs} executions in {seconds} s"


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_fuzzer_catches_a_broken_library(fuzzers, tmp_path, mutant):
    """With a contract broken in smc2.c, replaying the seed corpus already aborts."""
    proc = run_fuzzer(fuzzers[(2, "double", mutant)], tmp_path, ["-runs=0"])
    assert proc.returncode != 0, f"mutant {mutant} survived the seed corpus:\n{proc.stderr[-3000:]}"
    assert MUTANTS[mutant][2] in proc.stderr, proc.stderr[-3000:]
    assert _findings(tmp_path), "no crash artifact written"
