"""The code generator (derive/codegen/config.py, plan.py, cleanup.py, render.py) and its command line.

* determinism: two generations (one in this process, one by the CLI in a fresh interpreter
  with another PYTHONHASHSEED) into two temporary folders are byte-identical; no file holds
  an absolute path (the output folder, the repository, '/work', '/tmp') or a date/time;
* the committed generated/n2/ is exactly what the generator emits now (same file set, same
  bytes): a stale commit fails;
* provenance: every emitted C/C++ file carries the banner with the inputs' sha256, which is
  ``input_hash(config)`` and ``SMCN_INPUTS_SHA256``;
* ``sanitize_casadi_c`` on small inputs (literals, math calls, comments, helper names);
* bad input: ``smcgen generate`` with n = 0, -1, abc, 1000, MAX_N + 1, a malformed robot file, a
  negative mass, a robot whose n contradicts --n, a missing file -> exit status 2, exactly one
  line on stderr starting 'smcgen: error:', no traceback, and an existing OUT/n2 left
  byte-identical (and nothing else created in OUT); plan() refuses the same n.
"""

from __future__ import annotations

import datetime as _dt
import fnmatch
import os
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conftest import REPO
from derive.codegen.cleanup import sanitize_casadi_c
from derive.codegen.config import GenerateConfig, default_robot, input_hash
from derive.codegen.limits import MAX_N
from derive.codegen.plan import plan
from derive.codegen.render import generate

DET_N = 3


def snapshot(folder: Path) -> dict:
    """{relative path: bytes} of every file below folder (hidden ones included)."""
    folder = Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def listing(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


def cli(*args, env=None, timeout=300) -> subprocess.CompletedProcess:
    e = dict(os.environ)
    if env:
        e.update(env)
    return subprocess.run(
        [sys.executable, "-m", "derive.cli", *map(str, args)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=e,
    )


# ---------------------------------------------------------------------------------------
# determinism
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def two_generations(smc, tmp_path_factory):
    """n = 3 generated in this process and by the CLI in a fresh interpreter (other hash seed)."""
    a = smc.gen(DET_N)
    out_b = tmp_path_factory.mktemp("det-cli")
    proc = cli("generate", "--n", DET_N, "--out", out_b, env={"PYTHONHASHSEED": "12345"})
    assert proc.returncode == 0, proc.stderr
    return a, out_b / f"n{DET_N}"


def test_generation_is_deterministic(two_generations):
    a, b = two_generations
    sa, sb = snapshot(a), snapshot(b)
    assert sorted(sa) == sorted(sb)
    differ = [name for name in sa if sa[name] != sb[name]]
    assert not differ, f"files differ between two generations: {differ}"
    expected = {
        f"smc{DET_N}.c",
        f"smc{DET_N}.h",
        f"smc{DET_N}_kernels.c",
        f"smc{DET_N}_kernels.h",
        "smc_runtime.c",
        "smc_runtime.h",
        "example_main.c",
        f"smc{DET_N}.mk",
        "Makefile",
        "CMakeLists.txt",
        "README.md",
        ".gitignore",
    }
    assert expected <= set(sa), sorted(expected - set(sa))
    # the write was atomic: no temporary folder left beside the target
    for folder in (a, b):
        assert [p.name for p in folder.parent.iterdir() if p.name.startswith(".")] == []


def test_no_absolute_paths_or_timestamps(two_generations):
    a, b = two_generations
    today = _dt.date.today()
    forbidden = {
        str(a),
        str(b),
        str(a.parent),
        str(b.parent),
        str(REPO),
        "/work",
        "/tmp/",
        str(Path.home()),
        os.getcwd(),
        today.isoformat(),
        today.strftime("%Y/%m/%d"),
        today.strftime("%d.%m.%Y"),
        today.strftime("%b %d %Y"),
        today.strftime("%b %e %Y"),
        today.strftime("%d %b %Y"),
    }
    forbidden.discard("/")
    date_re = re.compile(r"\b(19|20)\d\d[-/.][01]\d[-/.][0-3]\d\b")
    time_re = re.compile(r"\b[0-2]\d:[0-5]\d:[0-5]\d\b")
    for folder in (a, b):
        for name, data in snapshot(folder).items():
            text = data.decode("utf-8")
            for s in forbidden:
                assert s not in text, f"{folder.name}/{name} contains {s!r}"
            m = date_re.search(text) or time_re.search(text)
            assert m is None, f"{folder.name}/{name} contains a date/time {m.group(0)!r}"


def test_committed_n2_is_fresh(smc):
    """generated/n2/ as committed equals generate(GenerateConfig(2, default_robot(2)), tmp)."""
    fresh = snapshot(smc.gen(2))
    # what the folder's own .gitignore names (the example binaries of `make example`) is not output
    ignored = [ln[1:] for ln in fresh[".gitignore"].decode().splitlines() if ln.startswith("/")]
    committed = {
        k: v
        for k, v in snapshot(REPO / "generated" / "n2").items()
        if not any(fnmatch.fnmatch(k, pat) for pat in ignored)
    }
    assert sorted(committed) == sorted(fresh), "file sets differ: run `make generate N=2`"
    stale = [name for name in fresh if fresh[name] != committed[name]]
    assert not stale, f"generated/n2 is stale in {stale}: run `make generate N=2` and commit"


@pytest.mark.parametrize("n", (2, DET_N))
def test_provenance_banner(smc, n):
    """Every generated C/C++ file opens with the banner carrying input_hash(config)."""
    digest = input_hash(GenerateConfig(n, default_robot(n)))
    assert re.fullmatch(r"[0-9a-f]{64}", digest)
    files = snapshot(smc.gen(n))
    header = files[f"smc{n}.h"].decode()
    assert f'#define SMC{n}_INPUTS_SHA256 "{digest}"' in header
    for name in (f"smc{n}.c", f"smc{n}.h", f"smc{n}_kernels.c", f"smc{n}_kernels.h", "example_main.c"):
        text = files[name].decode()
        assert text.startswith("/* Generated by smcgen"), name
        assert f"inputs sha256: {digest}" in text.split("*/", 1)[0], name
    # the runtime files are copied verbatim from runtime_c/
    for name in ("smc_runtime.c", "smc_runtime.h"):
        assert files[name] == (REPO / "runtime_c" / name).read_bytes()


def test_input_hash_follows_the_inputs():
    base = GenerateConfig(2, default_robot(2))
    assert input_hash(base) == input_hash(GenerateConfig(2, default_robot(2)))
    assert input_hash(base) != input_hash(GenerateConfig(2, default_robot(2), readings=("lyapunov",)))
    assert input_hash(GenerateConfig(3, default_robot(3))) != input_hash(base)


def test_provenance_covers_every_file_that_was_read(tmp_path, monkeypatch):
    """The inputs hash is collected from what the generator reads: every module of the package,
    every template and every runtime C file -- and a one-byte edit of any of them changes it."""
    from derive.codegen import config as gen_config

    expected = (
        {f"derive/{p.relative_to(REPO / 'derive').as_posix()}" for p in (REPO / "derive").rglob("*.py")}
        | {f"templates/{p.name}" for p in (REPO / "templates").glob("*.j2")}
        | {f"runtime_c/{p.name}" for p in (REPO / "runtime_c").iterdir() if p.suffix in (".c", ".h")}
    )
    names = [name for name, _ in gen_config.provenance_files()]
    assert len(names) == len(set(names))
    assert set(names) == expected
    assert "derive/codegen/hoist.py" in names  # the module the old hand-kept list missed
    # a private copy of the three trees, so that edits cannot touch the checkout
    for folder in ("derive", "templates", "runtime_c"):
        shutil.copytree(REPO / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(gen_config, "PACKAGE", tmp_path / "derive")
    monkeypatch.setattr(gen_config, "TEMPLATES", tmp_path / "templates")
    monkeypatch.setattr(gen_config, "RUNTIME", tmp_path / "runtime_c")
    config = GenerateConfig(2, default_robot(2))
    base = input_hash(config)
    assert base == input_hash(GenerateConfig(2, default_robot(2)))
    for name, path in gen_config.provenance_files():
        original = path.read_bytes()
        path.write_bytes(original + b" ")
        try:
            assert input_hash(config) != base, f"editing {name} left the inputs hash unchanged"
        finally:
            path.write_bytes(original)
    assert input_hash(config) == base


# ---------------------------------------------------------------------------------------
# sanitize_casadi_c
# ---------------------------------------------------------------------------------------
def test_sanitize_literals_math_and_helpers():
    src = (
        "/* a comment with 1.5 and sin(x) */\n"
        "#define X 2.0\n"
        "casadi_real casadi_sq(casadi_real x) { return x*x;}\n"
        "  a0=2.9999999999999999e-01; a1=sin(a0); a2=cos(a1); a3=sqrt(a2); a4=fabs(a3);\n"
        "  a5=1e-3; a6=.5; a7=x1; a8=casadi_sign(a7); a9=a8+3.;\n"
        "void _casadi_version(int* major) {}\n"
    )
    out = sanitize_casadi_c(src, "smc9_")
    lines = out.splitlines()
    assert lines[0] == "/* a comment with 1.5 and sin(x) */"  # comments untouched
    assert lines[1] == "#define X 2.0"  # preprocessor untouched
    assert lines[2].startswith("static casadi_real casadi_sq(")  # helpers become static
    body = lines[3] + lines[4]
    for lit in ("2.9999999999999999e-01", "1e-3", ".5", "3."):
        assert f"SMC_LIT({lit})" in body, lit
    for fn in ("SIN", "COS", "SQRT", "FABS"):
        assert f"SMC_{fn}(" in body, fn
    assert not re.search(r"(?<![\w.])(sin|cos|sqrt|fabs)\(", body)
    assert "a7=x1;" in body and "casadi_sign(a7)" in body  # identifiers untouched
    assert "smc9_casadi_version" in out and "_casadi_version(" not in out.replace("smc9_casadi_version(", "")


def test_emitted_kernels_are_sanitized(smc):
    """No bare double literal or math call survives in the emitted kernels (outside comments)."""
    text = (smc.gen(DET_N) / f"smc{DET_N}_kernels.c").read_text()
    code = [ln for ln in text.splitlines() if not ln.lstrip().startswith(("/*", "*", "//", "#"))]
    bare_lit = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
    bare_math = re.compile(r"(?<![\w.])(sin|cos|tan|sqrt|fabs|exp|log|tanh|fmin|fmax|pow|floor|ceil)\(")
    for ln in code:
        stripped = re.sub(r"SMC_LIT\([^)]*\)", "", ln)
        assert not bare_lit.search(stripped), ln
        assert not bare_math.search(ln), ln


# ---------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------
GOOD_ROBOT_3 = """name = "three"
[nominal]
l = [1.0, 1.0, 1.0]
m = [1.0, 1.0, 1.0]
lc = [0.5, 0.5, 0.5]
I = [0.08, 0.08, 0.08]
g = 0.0
"""

BAD_ROBOTS = {
    "malformed": 'name = "x"\n[nominal\nl = [1.0, 1.0\n',
    "negative-mass": ("[nominal]\nl = [1.0, 1.0]\nm = [-1.0, 1.0]\nlc = [0.5, 0.5]\nI = [0.08, 0.08]\n"),
    "too-many-links": (
        "[nominal]\nl = ["
        + ", ".join(["1.0"] * (MAX_N + 1))
        + "]\nm = ["
        + ", ".join(["1.0"] * (MAX_N + 1))
        + "]\nlc = ["
        + ", ".join(["0.5"] * (MAX_N + 1))
        + "]\nI = ["
        + ", ".join(["0.08"] * (MAX_N + 1))
        + "]\ng = 0.0\n"
    ),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """OUT/n2 from a good CLI generation, then every bad command against OUT (two at a time)."""
    root = tmp_path_factory.mktemp("badinput")
    out = root / "out"
    good = cli("generate", "--n", 2, "--out", out)
    assert good.returncode == 0, good.stderr
    assert good.stdout.startswith("smcgen: wrote ") and good.stderr == ""
    before, names = snapshot(out / "n2"), listing(out)
    robots = root / "robots"
    robots.mkdir()
    (robots / "three.toml").write_text(GOOD_ROBOT_3)
    for k, text in BAD_ROBOTS.items():
        (robots / f"{k}.toml").write_text(text)
    cases = {f"n={x}": ["generate", "--n", x, "--out", out] for x in ("0", "-1", "abc", "1000", str(MAX_N + 1))}
    cases.update(
        {f"robot-{k}": ["generate", "--n", "2", "--robot", robots / f"{k}.toml", "--out", out] for k in BAD_ROBOTS}
    )
    cases["robot-too-many-links-no-n"] = ["generate", "--robot", robots / "too-many-links.toml", "--out", out]
    cases["robot-n-contradicts"] = ["generate", "--n", "2", "--robot", robots / "three.toml", "--out", out]
    cases["robot-missing"] = ["generate", "--n", "2", "--robot", robots / "nope.toml", "--out", out]
    with ThreadPoolExecutor(max_workers=2) as ex:
        futs = {k: ex.submit(cli, *argv) for k, argv in cases.items()}
        results = {k: f.result() for k, f in futs.items()}
    return out, before, names, results


BAD_CASES = (
    ["n=0", "n=-1", "n=abc", "n=1000", f"n={MAX_N + 1}"]
    + [f"robot-{k}" for k in BAD_ROBOTS]
    + ["robot-too-many-links-no-n", "robot-n-contradicts", "robot-missing"]
)


@pytest.mark.parametrize("case", BAD_CASES)
def test_cli_bad_input(bad_runs, case):
    out, before, names, results = bad_runs
    proc = results[case]
    assert proc.returncode == 2, (case, proc.returncode, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error:"), (case, proc.stderr)
    assert len(lines[0]) > len("smcgen: error: ")
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stdout == "", (case, proc.stdout)


def test_cli_bad_input_leaves_output_untouched(bad_runs):
    out, before, names, _ = bad_runs
    assert listing(out) == names, "a bad command created or removed files in OUT"
    after = snapshot(out / "n2")
    assert sorted(after) == sorted(before)
    assert all(after[k] == before[k] for k in before), "OUT/n2 changed"


def test_cli_messages_name_the_problem(bad_runs):
    _, _, _, r = bad_runs
    assert "abc" in r["n=abc"].stderr
    big = f"n={MAX_N + 1}"
    assert str(MAX_N + 1) in r[big].stderr and str(MAX_N) in r[big].stderr
    assert "malformed" in r["robot-malformed"].stderr.lower()
    assert "m[1]" in r["robot-negative-mass"].stderr
    assert "3" in r["robot-n-contradicts"].stderr and "2" in r["robot-n-contradicts"].stderr


@pytest.mark.parametrize("n", (0, -1, MAX_N + 1, 1000))
def test_plan_refuses_n_out_of_range(n):
    with pytest.raises(ValueError):
        plan(GenerateConfig(n, default_robot(2)))


def test_plan_refuses_robot_of_other_n(tmp_path):
    with pytest.raises(ValueError, match="n = 3"):
        plan(GenerateConfig(2, default_robot(3)))
    with pytest.raises(ValueError):
        generate(GenerateConfig(2, default_robot(3)), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_direct_form_computes_what_the_casadi_entry_point_computes(tmp_path):
    """cleanup.direct_forms on a small kernel with a work vector: NAME_direct(arg0, arg1, res0,
    res1, w) compiled and run gives CasADi's own numbers, and so does the rewritten NAME(arg,
    res, iw, w, mem) that now calls it; a kernel that calls another (not straight-line code)
    and a text without the kernel are refused."""
    import casadi as ca
    import numpy as np

    from derive.codegen.cleanup import DirectKernel, casadi_sources, direct_forms

    x, y = ca.MX.sym("x", 3), ca.MX.sym("y")  # MX: the kernel has a work vector w
    f = ca.Function("k_f", [x, y], [ca.sin(x) * y + ca.cos(x[::-1]), ca.sum1(x * x) * y], {"never_inline": True})
    c, h = casadi_sources([f], "smcq", "smcq_", tmp_path, direct=["k_f"])
    (tmp_path / "k.c").write_text('#include "k.h"\n' + c + "\n")
    (tmp_path / "k.h").write_text('#include <math.h>\n#include "smc_runtime.h"\n' + h + "\n")
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "k.h"\n'
        "int main(void) {\n"
        "  const casadi_real x[3] = {0.3, -1.25, 2.5}, y = 0.75; casadi_real a[3], b, c2[3], d, w[k_f_SZ_W + 1];\n"
        "  const casadi_real *arg[2] = {x, &y}; casadi_real *res[2] = {c2, &d}; casadi_int iw[1];\n"
        "  k_f_direct(x, &y, a, &b, w);\n"
        "  if (k_f(arg, res, iw, w, 0) != 0) return 1;\n"
        '  printf("%.17g %.17g %.17g %.17g\\n", a[0], a[1], a[2], b);\n'
        '  printf("%.17g %.17g %.17g %.17g\\n", c2[0], c2[1], c2[2], d);\n'
        "  return 0;\n}\n"
    )
    exe = tmp_path / "k"
    subprocess.run(
        ["cc", "-std=c99", "-Wall", "-Werror", f"-I{REPO / 'runtime_c'}", f"-I{tmp_path}",
         tmp_path / "main.c", tmp_path / "k.c", "-lm", "-o", exe],
        check=True, capture_output=True,
    )  # fmt: skip
    direct, entry = (np.array(ln.split(), float) for ln in subprocess.run([exe], check=True, capture_output=True,
                                                                          text=True).stdout.splitlines())  # fmt: skip
    want = np.concatenate([np.ravel(v) for v in f([0.3, -1.25, 2.5], 0.75)])
    np.testing.assert_allclose(direct, want, rtol=1e-15, atol=1e-15)
    assert np.array_equal(direct, entry)

    g = ca.Function("k_g", [x, y], [f(x, y)[1] * 2.0])  # calls k_f: not straight-line code
    with pytest.raises(ValueError, match="k_g"):
        casadi_sources([f, g], "smcq", "smcq_", tmp_path, direct=["k_g"])
    with pytest.raises(ValueError, match="not among the functions: \\['k_h'\\]"):
        casadi_sources([f], "smcq", "smcq_", tmp_path, direct=["k_f", "k_h"])
    with pytest.raises(ValueError, match="expected form"):
        direct_forms("int other(void) { return 0; }\n", "", [DirectKernel("k_f", 2, 2)])
