"""Layout of the emitted C (``.clang-format``; docs/misra.md, "Layout of the emitted C").

* Every C source and header of the committed ``generated/n2`` (and, ``slow``, of a fresh n = 6)
  has lines of at most 100 columns: the API layer, the estimator, CasADi's kernels after the
  clean-up's wrap (``wrap_long_lines``) and the runtime.
* ``clang-format --dry-run --Werror`` with the repository's style changes nothing in the
  runtime that ships (``runtime_c/smc_runtime.[ch]``), in ``example_main.c`` and in the
  emitted API, ``smcN.c`` and ``smcN.h`` whole (the committed n = 2 here; ``slow``, a fresh
  n = 6; a one-law library without protections in tests/test_lean_options.py); a planted
  misformatted line is reported (the check can fail).
* The layout helpers of the templates (derive/codegen/layout.py) on planted text: trailing
  comments aligned per run, a run broken where clang-format breaks it, the code unchanged.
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
from derive.codegen.layout import align_comments, format_guard  # noqa: E402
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
def test_fresh_n6_within_100_columns_and_clang_format_clean(smc):
    gen = smc.gen(6)
    assert long_lines(gen) == []
    for name in ("smc6.c", "smc6.h"):
        assert clang_format_diff(gen / name) == "", name


@pytest.mark.parametrize("name", ["smc_runtime.c", "smc_runtime.h", "example_main.c"])
def test_clang_format_clean(name):
    src = (REPO / "runtime_c" / name) if name.startswith("smc_runtime") else GEN2 / name
    assert clang_format_diff(src) == ""
    if name.startswith("smc_runtime"):  # what ships is the runtime as it is in runtime_c/
        assert (GEN2 / name).read_text() == src.read_text()


@pytest.mark.parametrize("name", ["smc2.c", "smc2.h"])
def test_api_clang_format_clean(name):
    assert clang_format_diff(GEN2 / name) == ""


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


def test_align_comments_planted():
    text = "\n".join(
        [
            "    int a; /* one */",
            "    smc_real long_name[N]; /* two */",
            "    int b;",  # no comment: the run ends
            "    int c;      /* three */",
            "",
            "    x = 1;  /* " + "w" * 80 + " */",  # cannot reach the next one's column
            "    some_longer_call(x, y, z); /* four */",
            "    /* a comment on its own line */",
            '    s = "/* not a comment */";',
        ]
    )
    out = align_comments(text).split("\n")
    assert out[0] == "    int a;".ljust(len("    smc_real long_name[N]; ")) + "/* one */"
    assert out[1] == "    smc_real long_name[N]; /* two */"
    assert out[3] == "    int c; /* three */"
    assert out[5] == "    x = 1; /* " + "w" * 80 + " */"
    assert out[6] == "    some_longer_call(x, y, z); /* four */"
    assert out[2] == text.split("\n")[2] and out[7:] == text.split("\n")[7:]
    assert _unbroken(re.sub(r" +", " ", "\n".join(out))) == _unbroken(re.sub(r" +", " ", text))
    assert clang_format_diff_text("\n".join(["void f(void)", "{", *out[:2], "}", ""])) == ""


def test_format_guard_planted():
    one = "    static const int a[2] = { 1, 2 };\n    /* c */\n"
    assert format_guard(one) == one  # nothing wrapped: left to clang-format
    wrapped = "    static const int a[9] = { 1, 2,\n                              3 };\n"
    out = format_guard(wrapped)
    assert out.startswith("    /* clang-format off */\n" + wrapped)
    assert out.endswith("    /* clang-format on */\n")


def clang_format_diff_text(text: str) -> str:
    """clang-format's complaints about C text (through a temporary file)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "t.c"
        path.write_text(text)
        return clang_format_diff(path)
