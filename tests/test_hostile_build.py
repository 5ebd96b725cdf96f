"""Libraries generated from robot files with unusual (accepted) names build like a plain-named
one (issue 11): the C compiles with -Werror (double and float), the objects define exactly
the plain library's symbols (nm), and ``make -n`` / a ``cmake`` configure of the generated
folder run exactly the plain library's commands.  A handful of examples: each compiles C.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from derive.cli import main
from derive.model.robotfile import toml_string

NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", "-Wdouble-promotion", "-Wfloat-conversion"]
ROBOT = """[nominal]
l = [0.8]
m = [1.2]
lc = [0.4]
I = [0.05]
g = 9.81
"""


def _generate(base: Path, name: str) -> Path:
    base.mkdir(parents=True, exist_ok=True)
    f = base / "robot.toml"
    f.write_text(f"name = {toml_string(name)}\n" + ROBOT, encoding="utf-8")
    assert main(["generate", "--robot", str(f), "--out", str(base / "gen")]) == 0
    return base / "gen" / "n1"


def _symbols(gen: Path, build: Path, precision: str) -> dict:
    build.mkdir(parents=True, exist_ok=True)
    out = {}
    for src in ("smc1.c", "smc1_kernels.c", "smc_runtime.c", "example_main.c"):
        obj = build / f"{src}.{precision}.o"
        flags = WARN + (["-DSMC_REAL_FLOAT"] if precision == "float" else [])
        subprocess.run(["gcc", *flags, "-O1", f"-I{gen}", "-c", str(gen / src), "-o", str(obj)], check=True)
        nm = subprocess.run(["nm", "-g", "--defined-only", str(obj)], check=True, capture_output=True, text=True)
        out[src] = sorted(line.split()[-1] for line in nm.stdout.splitlines() if line.strip())
    return out


def _make_n(gen: Path) -> dict:
    return {
        tgt: subprocess.run(
            ["make", "-n", "-C", str(gen), *([tgt] if tgt else [])], check=True, capture_output=True, text=True
        ).stdout.replace(str(gen), "<GEN>")
        for tgt in ("", "example", "clean")
    }


def _cmake_trace(gen: Path, build: Path) -> list:
    """The commands a cmake configure of the folder runs (its CMakeLists.txt lines, expanded)."""
    proc = subprocess.run(
        ["cmake", "-S", str(gen), "-B", str(build), "--trace-expand"], check=True, capture_output=True, text=True
    )
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(str(gen / "CMakeLists.txt") + "(")]
    return [ln.replace(str(gen), "<GEN>").replace(str(build), "<BUILD>") for ln in lines]


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    base = tmp_path_factory.mktemp("plain")
    gen = _generate(base, "plain")
    return {
        "syms": {p: _symbols(gen, base / "obj", p) for p in ("double", "float")},
        "make": _make_n(gen),
        "cmake": _cmake_trace(gen, base / "cmake"),
    }


@pytest.mark.slow
@settings(max_examples=1, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.from_regex(NAME_RE, fullmatch=True))
@example(name="Z" * 64)
@example(name="a-_-")
def test_odd_accepted_names_build_like_a_plain_named_library(plain, tmp_path_factory, name):
    base = tmp_path_factory.mktemp("named")
    gen = _generate(base, name)
    assert {p: _symbols(gen, base / "obj", p) for p in ("double", "float")} == plain["syms"]
    assert _make_n(gen) == plain["make"]
    trace = _cmake_trace(gen, base / "cmake")
    assert trace == plain["cmake"]
    assert any("add_library(smc1 STATIC" in ln for ln in trace)  # the trace does list the commands
