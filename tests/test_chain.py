"""Tests of the robot description (derive/model/chain.py, validate.py, spec.py,
robotfile.py): validation, presets, TOML files, and the key tables the docs are made from."""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from pathlib import Path

import pytest

from conftest import REPO
from derive import PlanarChain, RobotError, RobotSpec, load_robot
from derive.model.robotfile import dump_robot
from derive.model.spec import ControllerSpec
from derive.model.validate import RobotWarning

GOOD = dict(l=[1.0, 0.8], m=[1.0, 2.0], lc=[0.5, 0.4], I=[0.1, 0.05], g=9.81)


def _chain(**overrides) -> PlanarChain:
    return PlanarChain(**(GOOD | overrides))


# ---------------------------------------------------------------------------------------
# validation of PlanarChain
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "overrides, pattern",
    [
        (dict(l=[], m=[], lc=[], I=[]), r"at least one link \(n >= 1\), got n = 0"),
        (dict(m=[1.0, -2.0]), r"'m\[2\]' must be > 0, got -2\.0"),
        (dict(m=[0.0, 2.0]), r"'m\[1\]' must be > 0"),
        (dict(l=[1.0, 0.0]), r"'l\[2\]' must be > 0, got 0\.0"),
        (dict(l=[-1.0, 0.8]), r"'l\[1\]' must be > 0"),
        (dict(I=[0.1, -0.01]), r"'I\[2\]' must be >= 0, got -0\.01"),
        (dict(m=[1.0, 2.0, 3.0]), r"'m' has 3 entries but 'l' has 2"),
        (dict(lc=[0.5]), r"'lc' has 1 entries but 'l' has 2"),
        (dict(I=[0.1, math.nan]), r"'I\[2\]' must be finite, got nan"),
        (dict(l=[math.inf, 1.0]), r"'l\[1\]' must be finite, got inf"),
        (dict(m=[1.0, -math.inf]), r"'m\[2\]' must be finite"),
        (dict(lc=[0.5, "0.4"]), r"'lc\[2\]' must be a number, got '0\.4'"),
        (dict(m=[None, 2.0]), r"'m\[1\]' must be a number, got None"),
        (dict(I=[True, 0.1]), r"'I\[1\]' must be a number, got True"),
        (dict(l=1.0), r"'l' must be a list of numbers, got 1\.0"),
        (dict(l="12"), r"'l' must be a list of numbers"),
        (dict(g=math.nan), r"'g' must be a finite number, got nan"),
        (dict(g=math.inf), r"'g' must be a finite number, got inf"),
        (dict(g="9.81"), r"'g' must be a finite number, got '9\.81'"),
        (dict(g=None), r"'g' must be a finite number, got None"),
    ],
)
def test_invalid_chain_raises_robot_error(overrides, pattern):
    """Invalid numbers raise RobotError (a ValueError) whose message names the entry."""
    with pytest.raises(RobotError, match=pattern) as info:
        _chain(**overrides)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("lc, index", [([1.2, 0.4], 1), ([0.5, -0.1], 2)])
def test_lc_outside_link_only_warns(lc, index):
    """An lc outside [0, l] is a counterweight: it warns (UserWarning) and builds the chain."""
    with pytest.warns(UserWarning, match=rf"lc\[{index}\] = .* lies outside \[0, l\[{index}\]\]"):
        chain = _chain(lc=lc)
    assert chain.lc == tuple(lc)


def test_valid_chain_boundaries_do_not_warn():
    """lc = 0, lc = l and I = 0 are valid without any warning; ints become floats."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        chain = PlanarChain(l=[1, 2], m=[3, 4], lc=[0, 2], I=[0, 0], g=0)
    assert chain.l == (1.0, 2.0) and all(isinstance(x, float) for x in chain.l + chain.m)
    assert isinstance(chain.g, float)
    assert chain.n == 2


def test_chain_is_frozen_and_vector_layout():
    """PlanarChain is immutable; as_vector is [l, m, lc, I, g, gx, lcy, offset, sense, fv, fc,
    armature] (the general link's entries at the paper's link, the joint terms 0 here); as_dict
    holds lists."""
    chain = _chain()
    with pytest.raises(dataclasses.FrozenInstanceError):
        chain.g = 0.0  # type: ignore[misc]
    assert (
        chain.as_vector()
        == (1.0, 0.8, 1.0, 2.0, 0.5, 0.4, 0.1, 0.05, 9.81, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0) + (0.0,) * 6
    )
    assert chain.as_dict() == {"l": [1.0, 0.8], "m": [1.0, 2.0], "lc": [0.5, 0.4], "I": [0.1, 0.05], "g": 9.81}
    assert PlanarChain(**chain.as_dict()) == chain


# ---------------------------------------------------------------------------------------
# presets (Table A of the paper, docs/conventions.md)
# ---------------------------------------------------------------------------------------
def test_preset_paper_nominal():
    """Nominal column of Table A, horizontal arm."""
    c = PlanarChain.paper_nominal()
    assert (c.l, c.m, c.lc, c.I, c.g) == ((1.0, 1.0), (1.0, 1.0), (0.5, 0.5), (0.0833, 0.0833), 0.0)


def test_preset_paper_actual():
    """Actual column of Table A (lc1 = 0.7), and the appendix reading lc1 = 0.5 as an option."""
    c = PlanarChain.paper_actual()
    assert (c.l, c.m, c.lc, c.I, c.g) == ((1.0, 1.0), (1.0, 1.5), (0.7, 0.7), (0.0833, 0.1513), 0.0)
    assert PlanarChain.paper_actual(lc1=0.5).lc == (0.5, 0.7)


@pytest.mark.parametrize("n", [1, 3, 12])
def test_preset_uniform(n):
    """uniform(n): slender rods, lc = l/2, I = m l^2 / 12."""
    c = PlanarChain.uniform(n, l=0.6, m=2.0, g=9.81)
    assert c.n == n
    assert c.l == (0.6,) * n and c.m == (2.0,) * n and c.lc == (0.3,) * n
    assert c.I == pytest.approx((2.0 * 0.36 / 12.0,) * n, rel=1e-15)
    assert c.g == 9.81
    assert PlanarChain.uniform(n).g == 0.0


@pytest.mark.parametrize("bad", [0, -2, 1.5, "3", True])
def test_preset_uniform_rejects_bad_n(bad):
    """uniform(n) needs an integer n >= 1."""
    with pytest.raises(RobotError, match="n must be an integer >= 1"):
        PlanarChain.uniform(bad)


def test_robot_spec_paper():
    """RobotSpec.paper(): Table A with alpha = [2, 2], W = [1, 3], reading 'lyapunov'."""
    s = RobotSpec.paper()
    assert s.n == 2 and s.name == "paper_2link"
    assert s.nominal == PlanarChain.paper_nominal() and s.actual == PlanarChain.paper_actual()
    assert s.controller.alpha == (2.0, 2.0) and s.controller.W == (1.0, 3.0)
    assert s.controller.switching == "lyapunov" and s.controller.law == "dsmc"
    assert s.controller.Kv == (4.0, 4.0) and s.controller.Kp == (4.0, 4.0)
    assert s.controller.tau_max is None


# ---------------------------------------------------------------------------------------
# TOML files
# ---------------------------------------------------------------------------------------
def test_paper_robot_file_equals_builtin():
    """robots/paper_2link.toml loads and equals RobotSpec.paper()."""
    path = REPO / "robots" / "paper_2link.toml"
    spec = load_robot(path)
    assert spec == RobotSpec.paper()
    assert spec.source == str(path)
    assert load_robot(str(path)) == spec


NOMINAL = """\
[nominal]
l = [1.0, 1.0]
m = [1.0, 1.0]
lc = [0.5, 0.5]
I = [0.1, 0.1]
g = 0.0
"""


def _write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_minimal_file_defaults(tmp_path):
    """Only [nominal]: actual = nominal, paper controller, name from the file stem."""
    spec = load_robot(_write(tmp_path, NOMINAL, "arm.toml"))
    assert spec.name == "arm"
    assert spec.actual == spec.nominal
    assert spec.nominal.g == 0.0
    assert spec.controller == ControllerSpec.paper()


def test_three_link_file_controller_default(tmp_path):
    """A 3-link file without [controller] gets alpha = 2 and W = 1 per joint."""
    text = "[nominal]\nl = [1.0, 1.0, 1.0]\nm = [1.0, 1.0, 1.0]\nlc = [0.5, 0.5, 0.5]\nI = [0.1, 0.1, 0.1]\ng = 9.81\n"
    spec = load_robot(_write(tmp_path, text))
    assert spec.n == 3 and spec.nominal.g == 9.81
    assert spec.controller.alpha == (2.0, 2.0, 2.0) and spec.controller.W == (1.0, 1.0, 1.0)


def test_lc_outside_in_file_warns(tmp_path):
    """An lc outside [0, l] in a file warns but loads; the warning names the file, the line of
    lc and the table, like an error."""
    text = NOMINAL.replace("lc = [0.5, 0.5]", "lc = [0.5, 1.5]")
    path = _write(tmp_path, text)
    with pytest.warns(RobotWarning, match=r"lc\[2\]") as rec:
        spec = load_robot(path)
    assert spec.nominal.lc == (0.5, 1.5)
    assert [str(w.message) for w in rec] == [
        f"{path}:4: [nominal] lc[2] = 1.5 lies outside [0, l[2]] = [0, 1.0] (a counterweight? kept as given)"
    ]


@pytest.mark.parametrize("table", ["nominal", "actual"])
def test_g_is_required(tmp_path, table):
    """A table without g is an error naming the file, the table's line and the table: a missing
    g is not silently 0 (a vertical arm would be modelled without gravity)."""
    actual = NOMINAL.replace("[nominal]", "[actual]")
    text = NOMINAL + "\n" + actual
    lines = text.splitlines(keepends=True)
    start = text.splitlines().index(f"[{table}]")
    g_line = next(i for i in range(start, len(lines)) if lines[i].startswith("g ="))
    del lines[g_line]
    path = _write(tmp_path, "".join(lines))
    with pytest.raises(RobotError) as err:
        load_robot(path)
    msg = str(err.value)
    assert msg == (
        f"{path}:{start + 1}: [{table}] missing key 'g' (gravity along -y in m/s^2; write g = 0.0 for a horizontal arm)"
    )
    assert "\n" not in msg


BROKEN = [
    # (id, file text, line of the error, message fragment)
    (
        "syntax-double-equals",
        'name = "x"\n\n[nominal]\nl = [1.0, 1.0]\nm == 3\nlc = [0.5, 0.5]\nI = [0.1, 0.1]\n',
        5,
        "malformed TOML",
    ),
    (
        "syntax-extra-bracket",
        'name = "x"\n\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, 1.0]]\nlc = [0.5, 0.5]\nI = [0.1, 0.1]\n',
        5,
        "malformed TOML",
    ),
    ("syntax-duplicate-key", NOMINAL + "m = [2.0, 2.0]\n", 7, "malformed TOML"),
    (
        "negative-mass",
        '# a comment\nname = "x"\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, -1.0]\nlc = [0.5, 0.5]\nI = [0.1, 0.1]\n',
        5,
        "'m[2]' must be > 0",
    ),
    (
        "negative-inertia-in-actual",
        NOMINAL + "\n[actual]\nl = [1.0, 1.0]\nm = [1.0, 1.0]\nlc = [0.5, 0.5]\nI = [0.1, -0.1]\n",
        12,
        "[actual] 'I[2]' must be >= 0",
    ),
    ("zero-length", NOMINAL.replace("l = [1.0, 1.0]", "l = [0.0, 1.0]"), 2, "'l[1]' must be > 0"),
    ("nan-mass", NOMINAL.replace("m = [1.0, 1.0]", "m = [nan, 1.0]"), 3, "'m[1]' must be finite"),
    ("non-number", NOMINAL.replace("m = [1.0, 1.0]", 'm = [1.0, "heavy"]'), 3, "'m[2]' must be a number"),
    (
        "wrong-array-length",
        NOMINAL.replace("lc = [0.5, 0.5]", "lc = [0.5, 0.5, 0.5]"),
        4,
        "'lc' has 3 entries but 'l' has 2",
    ),
    ("unknown-key-in-nominal", NOMINAL + "mass = 3.0\n", 7, "unknown key 'mass'"),
    ("unknown-top-level-key", 'name = "x"\ncolour = "red"\n' + NOMINAL, 2, "unknown top-level key 'colour'"),
    ("unknown-controller-key", NOMINAL + "[controller]\nalpha = [2.0, 2.0]\nspeed = 3.0\n", 9, "unknown key 'speed'"),
    ("missing-key", "# header\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, 1.0]\nlc = [0.5, 0.5]\n", 2, "missing key 'I'"),
    (
        "actual-n-mismatch",
        NOMINAL + "[actual]\nl = [1.0]\nm = [1.0]\nlc = [0.5]\nI = [0.1]\ng = 0.0\n",
        8,
        "[actual] has n = 1 links",
    ),
    ("controller-W-length", NOMINAL + "[controller]\nalpha = [2.0, 2.0]\nW = [1.0]\n", 9, "'W' has 1 entries"),
    (
        "controller-bad-switching",
        NOMINAL + '[controller]\nW = [1.0, 1.0]\nswitching = "fast"\n',
        9,
        "unknown switching reading 'fast'",
    ),
    ("controller-negative-alpha", NOMINAL + "[controller]\nalpha = [2.0, -2.0]\n", 8, "'alpha' entries must be > 0"),
    ("bad-gravity", NOMINAL.replace("g = 0.0", "g = inf"), 6, "'g' must be a finite number"),
]


@pytest.mark.parametrize("text, line, fragment", [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_broken_file_reports_file_and_line(tmp_path, text, line, fragment):
    """Broken robot files raise RobotError starting with 'FILE:LINE: ' at the right line."""
    path = _write(tmp_path, text)
    with pytest.raises(RobotError) as info:
        load_robot(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}:{line}: "), msg
    assert fragment in msg, msg
    assert "\n" not in msg


def test_missing_nominal_table(tmp_path):
    """A file without [nominal] raises RobotError 'FILE:1: missing [nominal] table'."""
    text = 'name = "x"\n[actual]\nl = [1.0]\nm = [1.0]\nlc = [0.5]\nI = [0.1]\n'
    path = _write(tmp_path, text)
    with pytest.raises(RobotError, match=re.escape(f"{path}:1: missing [nominal] table")):
        load_robot(path)
    empty = _write(tmp_path, "", "empty.toml")
    with pytest.raises(RobotError, match=re.escape(f"{empty}:1: missing [nominal] table")):
        load_robot(empty)


def test_missing_and_unreadable_files(tmp_path):
    """A missing file and a non-UTF-8 file give RobotError naming the file."""
    with pytest.raises(RobotError, match="no such robot file"):
        load_robot(tmp_path / "nope.toml")
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(RobotError, match=re.escape(str(p)) + ": cannot read robot file"):
        load_robot(p)


# ---------------------------------------------------------------------------------------
# dump_robot round trip
# ---------------------------------------------------------------------------------------
def _roundtrip(tmp_path: Path, spec: RobotSpec) -> RobotSpec:
    return load_robot(_write(tmp_path, dump_robot(spec), "dumped.toml"))


def test_dump_roundtrip_paper(tmp_path):
    """dump_robot(RobotSpec.paper()) loads back equal, and equals the shipped file's content."""
    spec = RobotSpec.paper()
    assert _roundtrip(tmp_path, spec) == spec
    assert _roundtrip(tmp_path, load_robot(REPO / "robots" / "paper_2link.toml")) == spec


def test_dump_roundtrip_general(tmp_path):
    """Round trip with gravity, awkward floats, tau_max, another reading and a hyphenated name."""
    nominal = PlanarChain(
        l=[0.1 + 0.2, 1e-3, 1.2345678], m=[1 / 3, 2.0, 7e-2], lc=[0.1, 5e-4, 0.0], I=[0.0, 1e-12, 2 / 7], g=9.80665
    )
    actual = PlanarChain.uniform(3, l=0.9, m=1.3, g=9.81)
    ctl = ControllerSpec(
        alpha=(1.5, 2.0, 2.5), W=(0.0, 1.0, 3.25), switching="paper-literal", tau_max=(10.0, 5.0, 2.5)
    ).validate(3)
    spec = RobotSpec("odd-Name_2", nominal, actual, ctl)
    back = _roundtrip(tmp_path, spec)
    assert back == spec
    assert back.nominal.as_vector() == nominal.as_vector()  # bit-exact floats


@pytest.mark.parametrize(
    "name",
    [
        "two\nlines",
        "ctrl\x01\x7f",
        "caf\u00e9",
        "arm \U0001f916",
        'odd "name"',
        "x */ int evil = 1; /*",
        "9lives",
        "",
        "a" * 65,
        "a$(shell id)",
        "a`b`",
    ],
)
def test_names_outside_the_rule_are_refused(name):
    """A name that could break out of a C comment, a Markdown code span, a Make or CMake line or a
    TOML string never makes a RobotSpec; the message states the rule and shows the name escaped."""
    with pytest.raises(RobotError, match=r"'name' must be 1 to 64 ASCII characters") as info:
        dataclasses.replace(RobotSpec.paper(), name=name)
    assert "\n" not in str(info.value) and "\r" not in str(info.value)


# --- one table per fact: the records, the reader, the writer and the docs read the same tables ----
def test_records_are_the_tables():
    """PlanarChain's fields are PARAM_LAYOUT's rows (in the constructor's order, older than the
    table's); ControllerSpec's fields are
    CONTROLLER_KEYS' rows, each once; a payload key's rule and band name a rule and a row."""
    from derive.model.params import PARAM_LAYOUT, PARAM_RULES
    from derive.model.payload import PAYLOAD_KEYS
    from derive.model.spec import CONTROLLER_KEYS

    fields = [f.name for f in dataclasses.fields(PlanarChain)]
    assert len(fields) == len(PARAM_LAYOUT) and set(fields) == {r[0] for r in PARAM_LAYOUT}
    names = [r[0] for r in CONTROLLER_KEYS]
    assert len(names) == len(set(names)) and set(names) == {f.name for f in dataclasses.fields(ControllerSpec)}
    assert all(rule in PARAM_RULES and band in {r[0] for r in PARAM_LAYOUT} for *_r, rule, band in PAYLOAD_KEYS)
    assert all(rule in PARAM_RULES for *_r, rule, _default in PARAM_LAYOUT)


def _unknown_key_message(tmp_path: Path, table: str | None) -> str:
    """The message for a key ``bogus`` at the top level (None), in [nominal] or in [controller]."""
    text = {
        None: "bogus = 1\n" + NOMINAL,
        "nominal": NOMINAL.replace("[nominal]\n", "[nominal]\nbogus = 1\n"),
        "controller": NOMINAL + "\n[controller]\nbogus = 1\n",
    }[table]
    with pytest.raises(RobotError) as info:
        load_robot(_write(tmp_path, text))
    return str(info.value)


def test_reader_lists_the_tables_keys(tmp_path):
    """An unknown key's message lists exactly the keys of the table the reader takes them from,
    and a file with every one of them is read."""
    from derive.model.params import PARAM_LAYOUT
    from derive.model.robotfile import TOP_LEVEL_KEYS
    from derive.model.spec import CONTROLLER_KEYS

    def expected(msg: str) -> list[str]:
        return re.search(r"\(expected ([^)]*)\)$", msg).group(1).split(", ")

    assert expected(_unknown_key_message(tmp_path, "nominal")) == [r[0] for r in PARAM_LAYOUT] + ["payload"]
    assert expected(_unknown_key_message(tmp_path, "controller")) == sorted(r[0] for r in CONTROLLER_KEYS)
    assert expected(_unknown_key_message(tmp_path, None)) == [f"[{k}]" if t else k for k, t in TOP_LEVEL_KEYS]


def test_every_controller_key_round_trips(tmp_path):
    """A controller with every key of CONTROLLER_KEYS away from its default is written in the
    table's order, each key once, and reads back equal; the default one writes only the keys the
    table writes always."""
    from derive.model.spec import CONTROLLER_KEYS

    full = ControllerSpec(
        alpha=(1.5, 2.5),
        W=(0.5, 0.25),
        switching="step3",
        law="sta",
        tau_max=(9.0, 8.0),
        c=(3.0, 4.0),
        phi=(0.1, 0.2),
        z_max=(5.0, 6.0),
        freeze_on_saturation=True,
        k1=(1.25, 1.5),
        k3=(0.5, 0.0),
        adaptive_k=(7.0, 8.0),
        adaptive_gamma=(1.0, 2.0, 3.0),
        theta_lo=(0.1, 0.2, 0.3),
        theta_hi=(1.1, 1.2, 1.3),
        friction_compensation="measured",
    )
    spec = dataclasses.replace(RobotSpec.paper(), controller=full)
    text = dump_robot(spec)
    ctl_lines = text.split("[controller]\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert [line.split(" = ")[0] for line in ctl_lines] == [r[0] for r in CONTROLLER_KEYS]
    assert load_robot(_write(tmp_path, text)) == spec
    plain = dump_robot(RobotSpec.paper()).split("[controller]\n", 1)[1].splitlines()
    assert [line.split(" = ")[0] for line in plain] == [r[0] for r in CONTROLLER_KEYS if r[1]]


def test_controller_key_docs_name_every_choice():
    """The meanings of switching, law and friction_compensation (docs/robot-files.md is made from
    them) name every reading, law and compensation mode the validation accepts."""
    from derive.model.joint_terms import FRICTION_MODES
    from derive.model.spec import CONTROLLER_KEYS, ROBOT_LAWS, SWITCHING_READINGS

    meaning = {r[0]: r[3] for r in CONTROLLER_KEYS}
    for key, choices in (
        ("switching", SWITCHING_READINGS),
        ("law", ROBOT_LAWS),
        ("friction_compensation", FRICTION_MODES),
    ):
        assert all(f"`{c}`" in meaning[key] for c in choices), key


def _controller_refusal(**kw) -> str:
    from derive.model.spec import ControllerSpec

    base = {"alpha": (2.0, 2.0), "W": (1.0, 3.0), "theta_lo": None, "theta_hi": None}
    base.update(kw)
    with pytest.raises(RobotError) as exc:
        ControllerSpec(**base).validate(2)
    return str(exc.value)


def test_controller_validation_follows_the_key_table():
    """ControllerSpec.validate checks what CONTROLLER_KEYS says of each key: a list key refuses a
    non-number and, per joint, a wrong length; a rule's key refuses an entry that breaks it with
    the rule's words; a flag refuses a non-bool; a choice refuses a value outside its choices;
    and a value that obeys every column passes (the paper's controller with every key given)."""
    from derive.model.spec import CONTROLLER_KEYS, ControllerSpec

    for k in CONTROLLER_KEYS:
        if k.kind == "floats":
            assert _controller_refusal(**{k.name: ("x", 1.0)}) == f"'{k.name}[1]' must be a number, got 'x'"
            if k.per_joint:
                assert _controller_refusal(**{k.name: (1.0,)}) == (
                    f"'{k.name}' has 1 entries but the chain has n = 2 links"
                )
            if k.rule is not None:
                bad = (-1.0, 1.0)
                words = "> 0" if k.rule == "pos" else ">= 0"
                assert _controller_refusal(**{k.name: bad}) == f"'{k.name}' entries must be {words}, got [-1.0, 1.0]"
                if k.rule == "pos":
                    assert "entries must be > 0" in _controller_refusal(**{k.name: (0.0, 1.0)})
        elif k.kind == "flag":
            assert _controller_refusal(**{k.name: 1}) == f"'{k.name}' must be true or false, got 1"
        else:
            text = _controller_refusal(**{k.name: "nope"})
            assert "'nope'" in text and ", ".join(k.choices) in text, text
    good = ControllerSpec(
        alpha=(2.0, 2.0), W=(1.0, 3.0), tau_max=(10, 10), c=(1, 1), phi=(0.1, 0.1), z_max=(5, 5),
        k1=(1, 1), k3=(0, 0), adaptive_k=(10, 10), adaptive_gamma=(5.0,), theta_lo=(0.1,),
        theta_hi=(1.0,), freeze_on_saturation=True, friction_compensation="measured", law="sta",
    ).validate(2)  # fmt: skip
    assert good.tau_max == (10.0, 10.0) and all(isinstance(v, float) for v in good.k1)
    # the phases: every banded list's length, then their bands, then their rules
    assert _controller_refusal(alpha=(-1.0, 1.0), W=(1e12, 1.0)).startswith("'W[1]' = 1000000000000.0 is outside")
    assert _controller_refusal(alpha=(1e12, 1.0), k3=(1.0,)) == "'k3' has 1 entries but the chain has n = 2 links"
