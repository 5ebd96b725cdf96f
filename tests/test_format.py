"""Layout of the emitted C (``.clang-format``; docs/misra.md, "Layout of the emitted C").

* Every C source and header of the committed ``generated/n2`` (and, ``slow``, of a fresh n = 6)
  has lines of at most 100 columns: the API layer, the estimator, CasADi's kernels after the
  clean-up's wrap (``wrap_long_lines``) and the runtime.
* ``clang-format --dry-run --Werror`` with the repository's style changes nothing in the
  runtime that ships (``runtime_c/smc_runtime.[ch]``), in ``example_main.c`` and in the
  estimator's functions of ``smcN.c``; a planted misformatted line is reported (the check
  can fail).
* The two wrapping helpers on planted long lines: every line within the width, and the text
  the same once the breaks are taken out.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from derive.codegen.cleanup import wrap_long_lines  # noqa: E402
from derive.codegen.render import wrap_list  # noqa: E402

WIDTH = 100
STYLE = f"--style=file:{REPO / '.clang-format'}"
GEN2 = REPO / "generated" / "n2"


def long_lines(gen: Path) -> list:
    """(file, line number, length) of every line over WIDTH in the library's C files."""
    out = []
    for p in sorted(gen.glob("*.[ch]")):
        for k, line in enumerate(p.read_text().splitlines(), 1):
            if len(line) > WIDTH:
                out.append((p.name, k, len(line)))
    return out


def clang_format_diff(path: Path, lines: tuple | None = None) -> str:
    """clang-format's complaints about path (empty when it would change nothing)."""
    exe = shutil.which("clang-format")
    assert exe, "clang-format is not installed (.ci/run installs the Debian package)"
    cmd = [exe, STYLE, "--dry-run", "--Werror"]
    if lines:
        cmd.append(f"--lines={lines[0]}:{lines[1]}")
    proc = subprocess.run([*cmd, str(path)], capture_output=True, text=True, check=False)
    return proc.stderr if proc.returncode != 0 else ""


def estimator_lines(c_file: Path) -> tuple:
    """First and last line of the estimator's functions in smcN.c (the section runs to the end)."""
    text = c_file.read_text().splitlines()
    first = next(k for k, line in enumerate(text, 1) if line.startswith("/* ---- State estimator"))
    return first, len(text)


def test_generated_n2_within_100_columns():
    files = sorted(p.name for p in GEN2.glob("*.[ch]"))
    assert {"smc2.c", "smc2.h", "smc2_kernels.c", "smc2_kernels.h", "smc_runtime.c"} <= set(files)
    assert long_lines(GEN2) == []


@pytest.mark.slow
def test_fresh_n6_within_100_columns(smc):
    assert long_lines(smc.gen(6)) == []


@pytest.mark.parametrize("name", ["smc_runtime.c", "smc_runtime.h", "example_main.c"])
def test_clang_format_clean(name):
    src = (REPO / "runtime_c" / name) if name.startswith("smc_runtime") else GEN2 / name
    assert clang_format_diff(src) == ""
    if name.startswith("smc_runtime"):  # what ships is the runtime as it is in runtime_c/
        assert (GEN2 / name).read_text() == src.read_text()


def test_estimator_functions_clang_format_clean():
    assert clang_format_diff(GEN2 / "smc2.c", estimator_lines(GEN2 / "smc2.c")) == ""


def test_clang_format_check_can_fail(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("int f(int x)\n{\n    return x;  /* two spaces before a block comment */\n}\n")
    assert "bad.c:3" in clang_format_diff(bad)


def _unbroken(text: str) -> str:
    return re.sub(r"\s*\n\s*", " ", text).replace(", ", ",").replace(" ,", ",")


def test_wrap_long_lines_planted():
    sig = "int smc2_k_x(" + ", ".join(f"const casadi_real** arg{i}" for i in range(8)) + ") {"
    comment = "  /* #3: {@1, @2} = f(" + ",".join(f"@{i}" for i in range(60)) + ") */"
    decl = "  casadi_real " + ", ".join(f"*w{i}=w+{i}" for i in range(20)) + ";"
    string = '  return "' + "x, " * 40 + '";'
    text = "\n".join([sig, comment, decl, string, "#define A " + "1 + " * 40 + "1", "short"])
    out = wrap_long_lines(text, WIDTH).split("\n")
    kept = [ln for ln in out if len(ln) > WIDTH]
    assert kept == [string, "#define A " + "1 + " * 40 + "1"]  # no break in a string or a #define
    assert out[-1] == "short"
    assert _unbroken("\n".join(out)) == _unbroken(text)
    assert out[1].startswith("    const casadi_real**")  # code: four more columns
    first_comment = next(k for k, ln in enumerate(out) if ln.startswith("  /* #3"))
    assert out[first_comment + 1].startswith("     @")  # comment: under its text
    assert wrap_long_lines(text, WIDTH) == wrap_long_lines(text, WIDTH)  # deterministic


def test_wrap_list_planted():
    items = ", ".join(f"SMC_LIT({0.1 * k!r})" for k in range(1, 30))
    lead = "    static const smc_real d_x[SMC2_NQ] = { "
    out = (lead + wrap_list(items, len(lead), " };")).split("\n")
    assert all(len(ln) <= WIDTH for ln in out) and len(out) > 3
    assert all(ln.startswith(" " * len(lead) + "SMC_LIT(") for ln in out[1:])
    assert out[-1].endswith(" };")
    macro = "    .omega = { "
    m = (macro + wrap_list(items, len(macro), " }, \\", cont=" \\")).split("\n")
    assert all(ln.endswith(" \\") and len(ln) <= WIDTH for ln in m)
    assert _unbroken("\n".join(m).replace(" \\", "")) == _unbroken(macro + items + " },")
