"""Tests of ``smcgen derive`` (derive/cli.py), in process and as a subprocess."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest
import sympy as sp

from conftest import REPO
from derive import derive_dynamics
from derive.cli import main

N = 3


def _locals(model) -> dict:
    """Names -> the model's own symbols (with their assumptions), for sympify."""
    syms = model.q + model.qd + model.params
    return {str(s): s for s in syms}


def _same(text: str, expr: sp.Expr, model) -> bool:
    """True if the printed ``text`` parses to an expression identical to ``expr``."""
    return sp.expand(sp.sympify(text, locals=_locals(model)) - expr) == 0


def _run(args: list[str]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "derive.cli", *args], capture_output=True, text=True, cwd=REPO, env=env, timeout=120
    )


def _check_json(out: str, n: int) -> None:
    model = derive_dynamics(n)
    data = json.loads(out)
    assert data["n"] == n
    assert data["q"] == [str(s) for s in model.q] and data["qd"] == [str(s) for s in model.qd]
    assert data["params"] == [str(s) for s in model.params]
    assert len(data["H"]) == n and all(len(row) == n for row in data["H"])
    assert len(data["M"]) == n and all(len(row) == n for row in data["M"])
    assert len(data["G"]) == n
    for i in range(n):
        assert _same(data["G"][i], model.G[i, 0], model)
        for j in range(n):
            assert _same(data["H"][i][j], model.H[i, j], model), ("H", i, j)
            assert _same(data["M"][i][j], model.M[i, j], model), ("M", i, j)
    # a wrong entry is detected (the comparison is not vacuous)
    assert not _same(data["H"][0][0], model.H[0, 0] + model.l[0], model)


def _check_text(out: str, n: int) -> None:
    model = derive_dynamics(n)
    lines = out.splitlines()
    assert lines[0].startswith(f"# planar {n}-link chain")
    assert lines[1] == "# parameters: " + " ".join(str(s) for s in model.params)
    seen = set()
    pat = re.compile(r"^([HMG])\[(\d+)(?:,(\d+))?\] = (.+)$")
    for line in lines[2:]:
        mt = pat.match(line)
        assert mt, line
        name, i, j, rhs = mt.group(1), int(mt.group(2)) - 1, mt.group(3), mt.group(4)
        if name == "G":
            assert j is None
            assert _same(rhs, model.G[i, 0], model)
            seen.add(("G", i))
        else:
            j = int(j) - 1
            assert _same(rhs, getattr(model, name)[i, j], model), line
            seen.add((name, i, j))
    expected = {("H", i, j) for i in range(n) for j in range(i, n)}  # upper triangle of H
    expected |= {("M", i, j) for i in range(n) for j in range(n)} | {("G", i) for i in range(n)}
    assert seen == expected


def _check_latex(out: str, n: int) -> None:
    model = derive_dynamics(n)
    lines = out.splitlines()
    assert lines[0].startswith("% planar")
    assert lines[1:] == ["H = " + sp.latex(model.H), "M = " + sp.latex(model.M), "G = " + sp.latex(model.G)]
    assert lines[1].count(r"\\") == n - 1  # n rows
    assert r"\begin{matrix}" in lines[1]


CHECKS = {"json": _check_json, "text": _check_text, "latex": _check_latex}


@pytest.mark.parametrize("fmt", ["text", "latex", "json"])
def test_derive_in_process(capsys, fmt):
    """main(['derive', '--n', '3', '--format', fmt]) prints H, M, G and returns 0."""
    rc = main(["derive", "--n", str(N), "--format", fmt])
    out, err = capsys.readouterr()
    assert rc == 0
    assert err == ""
    CHECKS[fmt](out, N)


def test_derive_default_format_is_text(capsys):
    """Without --format the text form is printed."""
    assert main(["derive", "--n", "2"]) == 0
    out, _ = capsys.readouterr()
    _check_text(out, 2)


@pytest.mark.parametrize("fmt", ["text", "latex", "json"])
def test_derive_subprocess(fmt):
    """python -m derive.cli derive --n 3 --format fmt exits 0 and prints the same as in process."""
    proc = _run(["derive", "--n", str(N), "--format", fmt])
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    CHECKS[fmt](proc.stdout, N)


@pytest.mark.parametrize("n", [1, 2, 5])
def test_derive_json_other_n(capsys, n):
    """JSON output is right for other n too."""
    assert main(["derive", "--n", str(n), "--format", "json"]) == 0
    _check_json(capsys.readouterr().out, n)


BAD = [
    (["derive", "--n", "0"], "n must be in 1"),
    (["derive", "--n", "-1"], "n must be in 1"),
    (["derive", "--n", "abc"], "n must be an integer"),
    (["derive", "--n", "1000"], "n must be in 1"),
    (["derive", "--n", "2.5"], "n must be an integer"),
    (["derive", "--n", "3", "--format", "xml"], "invalid choice: 'xml'"),
    (["derive"], "--n"),
    (["derive", "--n", "3", "--bogus"], "unrecognized arguments"),
    ([], "missing command"),
]


@pytest.mark.parametrize("argv, fragment", BAD, ids=[" ".join(a) or "<none>" for a, _ in BAD])
def test_bad_input_in_process(capsys, argv, fragment):
    """Bad input: status 2, nothing on stdout, exactly one stderr line 'smcgen: error: ...'."""
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("smcgen: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err


SUBPROCESS_BAD = [["derive", "--n", "0"], ["derive", "--n", "abc"], ["derive", "--n", "1000"], ["derive", "--n", "-1"]]
SUBPROCESS_BAD += [["derive", "--n", "3", "--format", "xml"]]


@pytest.mark.parametrize(
    "argv, fragment",
    [b for b in BAD if b[0] in SUBPROCESS_BAD],
    ids=lambda x: " ".join(x) if isinstance(x, list) else None,
)
def test_bad_input_subprocess(argv, fragment):
    """The same through a real process: exit status 2, one error line that says what is wrong,
    no traceback."""
    proc = _run(argv)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("smcgen: error: ") and fragment in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_version(capsys):
    """--version prints the package version and exits 0."""
    from derive import __version__

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"smcgen {__version__}"
