"""Every CLI command: bad input gives one line on stderr and exit 2, and nothing it writes
is ever half-written (a killed `make generate` leaves the previous output intact)."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO as ROOT

BAD_TOML = 'name = "x"\n[nominal]\nl = [1.0, 1.0\nm = [1.0, 1.0]\n'
NEG_MASS = 'name = "x"\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, -1.0]\nlc = [0.5, 0.5]\nI = [0.1, 0.1]\n'


def _cli(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "derive.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def _one_error_line(p):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error:"), p.stderr
    assert "Traceback" not in p.stderr


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "broken.toml").write_text(BAD_TOML)
    (d / "negative.toml").write_text(NEG_MASS)
    (d / "adir.toml").mkdir()
    (d / "binary.toml").write_bytes(b"\xff\xfe\x00garbage")
    return d


COMMANDS = {
    "derive": [],
    "generate": ["--n", "2"],
    "simulate": ["--T", "0.1"],
    "design": [],
    "paper": [],
    "compare": [],
    "sampled": [],
    "montecarlo": ["--runs", "2"],
}


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_unknown_option(cmd, tmp_path):
    """An option the command does not have: the one line names it (and the value after it),
    and nothing is written where --out points."""
    p = _cli(cmd, "--no-such-option", "1", *_out_args(cmd, tmp_path))
    _one_error_line(p)
    assert "unrecognized arguments: --no-such-option 1" in p.stderr, p.stderr
    assert p.stdout == "" and not any(tmp_path.iterdir()), list(tmp_path.iterdir())


def _out_args(cmd, tmp_path):
    if cmd == "derive":
        return ["--n", "2"]
    if cmd in ("generate", "paper", "compare", "sampled", "montecarlo"):
        return ["--out", str(tmp_path / "out")]
    return ["--out", str(tmp_path / "out.csv" if cmd == "simulate" else tmp_path / "out.toml")]


@pytest.mark.parametrize("cmd", sorted(c for c in COMMANDS if c != "derive"))
@pytest.mark.parametrize("which", ["broken", "negative", "adir", "binary", "missing"])
def test_bad_robot_files(cmd, which, bad_files, tmp_path):
    path = bad_files / f"{which}.toml"
    p = _cli(cmd, *COMMANDS[cmd], "--robot", str(path), *_out_args(cmd, tmp_path))
    _one_error_line(p)
    assert str(path) in p.stderr
    if which in ("broken", "negative"):
        assert f"{path}:" in p.stderr and any(ch.isdigit() for ch in p.stderr.split(str(path))[1][:4])
    assert not any((tmp_path).iterdir()), list(tmp_path.iterdir())


CONTRADICTIONS = [
    (["generate", "--n", "3", "--robot", "robots/paper_2link.toml"], "describes n = 2 links but --n 3 was given"),
    (["generate", "--n", "2", "--laws", "dsmc", "--law", "ct"], "the default law 'ct' is not among --laws dsmc"),
    (["generate", "--n", "2", "--laws", "nope"], "--laws: unknown entry 'nope' (choose from dsmc,"),
    (["design", "--settling", "3", "--band", "0.01", "--band-pct", "5"], "give --band or --band-pct, not both"),
    (["design", "--band", "0.01"], "--band / --band-pct need --settling"),
    (["montecarlo", "--d-omega", "3,1"], "--d-omega: expected lo,hi with lo <= hi, got '3,1'"),
    (["simulate", "--n", "3", "--W", "1,2"], "--W needs 3 values (one per joint), got 2"),
    (["paper", "--W", "1,2,3"], "--W needs 2 values (one per joint), got 3"),
    (["sampled", "--W", "-1"], "--W entries must be >= 0, got '-1'"),
]


@pytest.mark.parametrize("args, says", CONTRADICTIONS, ids=[" ".join(a) for a, _ in CONTRADICTIONS])
def test_contradictory_options(args, says, tmp_path):
    """Options that contradict each other (or the robot file): the one line says which, and
    nothing is written."""
    p = _cli(*args, *_out_args(args[0], tmp_path))
    _one_error_line(p)
    assert says in p.stderr, p.stderr
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())


@pytest.mark.parametrize("cmd", sorted(c for c in COMMANDS if c != "derive"))
def test_out_of_the_wrong_kind(cmd, tmp_path):
    """--out naming a folder where a file is written (or a file where a folder is): one line
    that names the path, and the thing in the way left as it was."""
    if cmd in ("simulate", "design"):
        blocker = tmp_path / "a_folder"
        blocker.mkdir()
        (blocker / "keep").write_text("x")
    else:
        blocker = tmp_path / "a_file"
        blocker.write_text("x")
    p = _cli(cmd, *COMMANDS[cmd], "--out", str(blocker))
    _one_error_line(p)
    assert str(blocker) in p.stderr and "Error" not in p.stderr, p.stderr
    assert sorted(q.name for q in tmp_path.rglob("*")) == (["a_folder", "keep"] if blocker.is_dir() else ["a_file"])


def test_negative_list_value_is_read_as_a_value(tmp_path):
    """`--W -1,2` is the value -1,2 (argparse alone would take it for an option)."""
    p = _cli("simulate", "--T", "0.01", "--W", "-1,2", "--out", str(tmp_path / "x.csv"))
    _one_error_line(p)
    assert "'W' entries must be >= 0" in p.stderr, p.stderr
    ok = _cli("simulate", "--T", "0.01", "--t0", "-0.5", "--out", str(tmp_path / "y.csv"))
    assert ok.returncode == 0, ok.stderr


def test_outputs_follow_the_umask(tmp_path):
    """Files and folders written via a temporary path get the usual modes, not mkstemp's 0600."""
    env = {**os.environ}
    code = "import os, sys; os.umask(0o022); from derive.cli import main; sys.exit(main(sys.argv[1:]))"
    for args, path, mode in (
        (
            ["simulate", "--engine", "python", "--T", "0.01", "--out", str(tmp_path / "x.csv")],
            tmp_path / "x.csv",
            0o644,
        ),
        (["generate", "--n", "1", "--out", str(tmp_path / "gen")], tmp_path / "gen" / "n1", 0o755),
    ):
        p = subprocess.run(
            [sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, env=env, timeout=300
        )
        assert p.returncode == 0, p.stderr
        assert path.stat().st_mode & 0o777 == mode, (path, oct(path.stat().st_mode))
    assert (tmp_path / "gen" / "n1" / "smc1.h").stat().st_mode & 0o777 == 0o644


def _tree_digest(d: Path) -> dict:
    return {
        str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*")) if p.is_file()
    }


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.5, 1.5, 3.0])
def test_killed_make_generate_leaves_previous_output_intact(smc, tmp_path, delay):
    """The previous output is the session's generation of n = 3 (what ``make generate N=3``
    writes: the last step below checks it byte for byte)."""
    out = tmp_path / "gen"
    shutil.copytree(smc.gen(3), out / "n3")
    before = _tree_digest(out / "n3")
    # the same N with another default law changes every file's hash line: a finished run would differ
    proc = subprocess.Popen(
        ["make", "-s", "generate", "N=3", "LAW=smc-sat", f"OUT={out}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    after = _tree_digest(out / "n3")
    finished = after != before
    if finished:  # it completed before the kill: then it must be whole and fresh
        assert set(after) == set(before)
        assert "SMC_LAW_SMC_SAT" in (out / "n3" / "smc3.h").read_text()
    else:
        assert after == before
    names = sorted(p.name for p in out.iterdir())
    assert "n3" in names
    # at most a stray temporary folder, which the next run removes
    assert all(n == "n3" or n.startswith(".n3.tmp-") for n in names), names
    again = subprocess.run(["make", "-s", "generate", "N=3", f"OUT={out}"], cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["n3"]
    assert _tree_digest(out / "n3") == before
