"""Untrusted strings (issue 11): nothing from a robot file or an option reaches an emitted file
unchecked.

* string level (many hypothesis examples, no compiler): arbitrary Unicode in every string field
  of a robot file (``name``, ``switching``, ``law``) and in every string option of ``smcgen
  generate`` either exits 2 with one printable line on stderr, or is accepted as one of the
  canonical values (a name obeying the rule, a known law, an int n); what reaches the
  generator is captured and checked;
* render level (a dozen examples): the emitted files of a library with an accepted name are
  those of a plain-named library with the name (and the inputs hash) substituted, and do not
  depend on the ``--out`` path;
* build level (a few examples, tests/test_hostile_build.py) compiles them.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from derive.cli import main
from derive.codegen import config as gen_config
from derive.codegen import plan as gen_plan
from derive.codegen import render as gen_render
from derive.codegen.limits import MAX_N
from derive.model.robotfile import load_robot, toml_string
from derive.model.safeio import shown_path
from derive.model.spec import CONTROL_LAWS, SWITCHING_READINGS

NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

BASE = """[nominal]
l = [1.0, 1.0]
m = [1.0, 1.0]
lc = [0.5, 0.5]
I = [0.1, 0.1]
g = 0.0
"""

HOSTILE = [
    'x */ int evil = 1; /* \n#include "payload.h"\n',
    "a\rb",
    "a$(shell id)",
    "a\n\t$(shell id)",
    "a`b`",
    "a]]\nexecute_process(COMMAND id)",
    "a\\",
    "a\u2028b",
    "a\x00b",
    "a\x1b[2Jb",
    "é",
    "a" * 65,
    "-a",
    "_a",
    "a b",
    "a/b",
    "a..b",
    ".",
    "",
]


@pytest.fixture
def captured(monkeypatch):
    """Replace the generator by a recorder: (config, out_root) of each accepted request."""
    calls = []

    def fake(config, out_root="generated", progress=None):
        calls.append((config, out_root))
        return Path(out_root) / f"n{config.n}"

    monkeypatch.setattr(gen_render, "generate", fake)
    return calls


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_refused_in_one_line(rc, err):
    assert rc == 2, err
    assert err.endswith("\n") and err.count("\n") == 1 and "\r" not in err, repr(err)
    assert err.startswith("smcgen: error: ") and "Traceback" not in err
    assert err[:-1].isprintable(), repr(err)  # escaped: no control characters reach the terminal either


def _robot_file(d: Path, top: str = "", controller: str = "", fname: str = "robot.toml") -> Path:
    p = d / fname
    p.write_text(top + BASE + ("[controller]\n" + controller if controller else ""), encoding="utf-8")
    return p


@pytest.mark.slow
@FAST
@given(name=st.text(max_size=80))
@example(name="paper_2link")
@example(name="Z" * 64)
def test_any_name_is_refused_in_one_line_or_obeys_the_rule(capsys, captured, name):
    """``name = <any Unicode>`` (escaped into a valid TOML string): exit 2 with one line, or the
    generator receives exactly that name and it obeys the rule."""
    with tempfile.TemporaryDirectory() as d:
        f = _robot_file(Path(d), f"name = {toml_string(name)}\n")
        rc, out, err = _run(capsys, ["generate", "--robot", str(f), "--out", str(Path(d) / "out")])
    if NAME_RE.fullmatch(name):
        assert rc == 0 and err == "", err
        assert captured[-1][0].robot.name == name
    else:
        _assert_refused_in_one_line(rc, err)
        assert "'name' must be 1 to 64 ASCII characters: a letter, then letters, digits, '_' or '-'" in err


@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_names_are_refused(capsys, captured, tmp_path, name):
    f = _robot_file(tmp_path, f"name = {toml_string(name)}\n")
    rc, _, err = _run(capsys, ["generate", "--robot", str(f), "--out", str(tmp_path / "out")])
    _assert_refused_in_one_line(rc, err)
    assert not captured


@FAST
@given(stem=st.text(st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)), min_size=1, max_size=40))
def test_a_file_without_name_takes_its_stem_only_if_it_obeys_the_rule(capsys, captured, stem):
    """The default name is the file's stem: a stem outside the rule is refused (with the rule
    and the fix in the message), never pasted into the output."""
    with tempfile.TemporaryDirectory() as d:
        try:
            f = _robot_file(Path(d), fname=stem + ".toml")
        except OSError:  # not a possible file name here (too long in bytes, '.', '..')
            return
        rc, _, err = _run(capsys, ["generate", "--robot", str(f), "--out", str(Path(d) / "out")])
    if NAME_RE.fullmatch(f.stem):
        assert rc == 0 and captured[-1][0].robot.name == f.stem
    else:
        _assert_refused_in_one_line(rc, err)
        assert "the file has no 'name'" in err


@FAST
@given(field=st.sampled_from(["switching", "law"]), value=st.text(max_size=30))
@example(field="law", value="dsmc")
@example(field="switching", value="step3")
def test_any_switching_or_law_string_is_refused_or_canonical(capsys, captured, field, value):
    with tempfile.TemporaryDirectory() as d:
        f = _robot_file(Path(d), 'name = "r"\n', f"{field} = {toml_string(value)}\n")
        rc, _, err = _run(capsys, ["generate", "--robot", str(f), "--out", str(Path(d) / "out")])
    allowed = SWITCHING_READINGS if field == "switching" else CONTROL_LAWS
    if value in allowed:
        assert rc == 0
        assert getattr(captured[-1][0].robot.controller, field) == value
    else:
        _assert_refused_in_one_line(rc, err)


ARGV_TEXT = st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=30)


@FAST
@given(opt=st.sampled_from(["--n", "--law", "--laws", "--robot", "--specialize"]), value=ARGV_TEXT)
@example(opt="--n", value=" \u0661 ")  # int() reads Arabic-Indic digits: n = 1, a number, not the text
@example(opt="--laws", value=" ct , dsmc")
@example(opt="--law", value="smc-sat")
def test_any_generate_option_string_is_refused_or_canonical(capsys, captured, monkeypatch, opt, value):
    """Every string option of ``generate``: exit 2 with one line, or what reaches the generator
    is canonical (an int n, laws from the table in the table's order); no option text itself."""
    with tempfile.TemporaryDirectory() as d:
        monkeypatch.chdir(d)  # relative file names resolve inside the empty folder
        argv = ["generate", f"{opt}={value}"] + ([] if opt == "--n" else ["--n", "2"])
        rc, _, err = _run(capsys, argv)
    if rc != 0:
        _assert_refused_in_one_line(rc, err)
        return
    config, _ = captured[-1]
    assert opt in ("--n", "--law", "--laws"), "an empty folder has no robot file to accept"
    assert isinstance(config.n, int) and 1 <= config.n <= MAX_N
    assert set(config.laws) <= set(CONTROL_LAWS) and list(config.laws) == [x for x in CONTROL_LAWS if x in config.laws]
    assert config.robot.controller.law in CONTROL_LAWS
    if opt == "--n":
        assert config.n == int(value)


@FAST
@given(value=ARGV_TEXT.filter(lambda s: s not in ("", ".", "..")))
def test_the_out_option_is_passed_as_given_and_never_enters_the_config(capsys, captured, monkeypatch, value):
    with tempfile.TemporaryDirectory() as d:
        monkeypatch.chdir(d)
        rc, _, err = _run(capsys, ["generate", "--n", "2", f"--out={value}"])
    if rc != 0:  # a place that cannot be written (checked before any work): one line naming it
        _assert_refused_in_one_line(rc, err)
        expect = " ".join(f"smcgen: error: --out {shown_path(value)}:".split())  # messages collapse blanks
        assert " ".join(err.split()).startswith(expect), err
        return
    config, out_root = captured[-1]
    assert out_root == Path(value)


# ---------------------------------------------------------------------------------------------
# render level: an accepted name lands where the name goes, and nowhere else
# ---------------------------------------------------------------------------------------------
PLAIN = "PlainRobotName0"


def _files(name: str, specialize: bool = False) -> dict:
    robot = gen_config.default_robot(1)
    import dataclasses

    robot = dataclasses.replace(robot, name=name)
    p = gen_plan.plan(gen_config.GenerateConfig(1, robot, specialize=specialize))
    return p.context.input_hash, gen_render.render(p)


@pytest.fixture(scope="module")
def plain_files():
    return {s: _files(PLAIN, s) for s in (False, True)}


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.from_regex(NAME_RE, fullmatch=True), specialize=st.booleans())
@example(name="a", specialize=False)
@example(name="z" * 64, specialize=True)
@example(name="A-_-9", specialize=False)
def test_an_accepted_name_only_replaces_the_plain_name(plain_files, name, specialize):
    """The files of a library named N are the plain library's with the plain name replaced by N
    and the inputs hash by its own: the name enters no other place (and matches the rule, so it
    cannot end a comment, a code span, a Make/CMake line or a string there)."""
    h0, plain = plain_files[specialize]
    h1, files = _files(name, specialize)
    assert sorted(files) == sorted(plain)
    for fname, text in plain.items():
        assert PLAIN in text or fname.startswith("smc_runtime"), fname  # the probe does reach every emitted file
        assert files[fname] == text.replace(PLAIN, name).replace(h0, h1), fname


def test_emitted_files_do_not_depend_on_the_out_path(tmp_path):
    """Two --out folders with odd names give byte-identical libraries (no path is emitted)."""
    outs = [tmp_path / "plain", tmp_path / "we\u00efrd $(x) `y` */ \u2028 dir"]
    for o in outs:
        assert main(["generate", "--n", "1", "--out", str(o)]) == 0
    a, b = (sorted(p.relative_to(o / "n1") for p in (o / "n1").rglob("*")) for o in outs)
    assert a == b
    for rel in a:
        assert (outs[0] / "n1" / rel).read_bytes() == (outs[1] / "n1" / rel).read_bytes(), rel
    text = "".join((outs[1] / "n1" / rel).read_text() for rel in a)
    assert str(tmp_path) not in text and os.sep + "home" not in text


def test_loaded_name_is_exact(tmp_path):
    f = _robot_file(tmp_path, 'name = "Arm-7_b"\n')
    assert load_robot(f).name == "Arm-7_b"


# ---------------------------------------------------------------------------------------------
# TOML written back: design and montecarlo
# ---------------------------------------------------------------------------------------------
LONG = "L" * 64


def _written_back_ok(path: Path, suffix: str) -> None:
    text = path.read_text(encoding="utf-8")
    for line in text.splitlines():
        assert line == "" or line.startswith(("#", "[")) or re.match(r"[A-Za-z_]+ = ", line), repr(line)
    back = load_robot(path)
    assert back.name.endswith(suffix) and len(back.name) == 64 and NAME_RE.fullmatch(back.name)


def test_design_writes_back_numbers_not_option_text(tmp_path, capsys):
    """--band-pct text with whitespace (float() accepts it) lands in the comment as the number;
    a 64-character name gets its '_design' suffix within the rule."""
    src = tmp_path / "r.toml"
    src.write_text(
        Path(__file__)
        .resolve()
        .parents[1]
        .joinpath("robots", "paper_2link.toml")
        .read_text()
        .replace('name = "paper_2link"', f'name = "{LONG}"')
    )
    out = tmp_path / "designed.toml"
    rc = main(
        [
            "design",
            "--robot",
            str(src),
            "--settling",
            " 2\n",
            "--band-pct",
            "5\n\r ",
            "--samples",
            "0",
            "--T",
            "1",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    _written_back_ok(out, "_design")
    assert "5 % of |e(t0)|" in out.read_text()


def test_montecarlo_worst_files_keep_the_name_rule(tmp_path, capsys):
    src = tmp_path / "r.toml"
    src.write_text(
        Path(__file__)
        .resolve()
        .parents[1]
        .joinpath("robots", "paper_2link.toml")
        .read_text()
        .replace('name = "paper_2link"', f'name = "{LONG}"')
    )
    rc = main(
        [
            "montecarlo",
            "--robot",
            str(src),
            "--runs",
            "2",
            "--T",
            "0.2",
            "--jobs",
            "1",
            "--quiet",
            "--out",
            str(tmp_path / "mc"),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    files = sorted((tmp_path / "mc").glob("worst_*.toml"))
    assert files
    for f in files:
        _written_back_ok(f, "_run" + load_robot(f).name.rsplit("_run", 1)[1])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    opt=st.sampled_from(["--settling", "--band", "--band-pct", "--margin", "--uncertainty", "--d-max"]), value=ARGV_TEXT
)
@example(opt="--band-pct", value="\u0665")  # float() reads an Arabic-Indic five
@example(opt="--margin", value=" 1.5\t")
def test_any_design_option_string_is_refused_or_written_as_numbers(capsys, monkeypatch, opt, value):
    with tempfile.TemporaryDirectory() as d:
        monkeypatch.chdir(d)
        extra = ["--settling", "2"] if opt in ("--band", "--band-pct") else []
        rc, _, err = _run(
            capsys, ["design", *extra, f"{opt}={value}", "--samples", "0", "--T", "1", "--out", "designed.toml"]
        )
        if rc != 0:
            _assert_refused_in_one_line(rc, err)
            assert not Path("designed.toml").exists()
            return
        text = Path("designed.toml").read_text(encoding="utf-8")
        for line in text.splitlines():
            assert line == "" or line.startswith(("#", "[")) or re.match(r"[A-Za-z_]+ = ", line), repr(line)
            assert line.isprintable() and {ch for ch in line if not ch.isascii()} <= {"\u00b1"}, repr(line)
        assert load_robot(Path("designed.toml")).name == "paper_2link_design"


@FAST
@given(table=st.sampled_from(["", "nominal", "controller", "case"]), key=st.text(max_size=30))
def test_any_key_is_refused_in_one_line_or_known(capsys, captured, table, key):
    """Keys are strings from the file too: an unknown one is named, escaped, in one line."""
    known = {
        "": {"name", "nominal", "actual", "controller", "case"},
        "nominal": {"l", "m", "lc", "I", "g", "fv", "fc", "armature"},
        "controller": {"alpha", "W", "switching", "law", "tau_max", "c", "phi", "z_max", "freeze_on_saturation"},
        "case": {"c", "a", "D", "step", "omega", "omega_d", "t_step"},
    }[table]
    if key in known:
        return
    line = f"{toml_string(key)} = 1.0\n"
    top = line if table == "" else ""
    text = top + 'name = "r"\n' + BASE.replace("[nominal]\n", "[nominal]\n" + (line if table == "nominal" else ""))
    if table in ("controller", "case"):
        text += f"[{table}]\n" + line
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "robot.toml"
        f.write_text(text, encoding="utf-8")
        rc, _, err = _run(capsys, ["generate", "--robot", str(f), "--out", str(Path(d) / "out")])
    _assert_refused_in_one_line(rc, err)
    assert "unknown" in err and not captured
