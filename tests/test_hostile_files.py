"""Files read and folders written (issue 11).

* robot files: a size limit, no hang on a FIFO, no device, deep nesting is one line;
* XML (for URDFs): no DTD, so no billion laughs and no external entity, checked on such files;
* outputs: ``--out`` never makes the generator write or delete outside the folder named; a
  symbolic link inside an existing output is removed as a link, never followed; an output path
  that is itself a link is refused; an ``--out`` root that is a link is followed (the user's path).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from derive.atomic import atomic_dir, atomic_file
from derive.cli import main
from derive.model.robotfile import load_robot
from derive.model.safeio import ROBOT_FILE_LIMIT, InputError, parse_xml, read_text_limited
from derive.model.validate import RobotError

ROBOT = "[nominal]\nl = [1.0]\nm = [1.0]\nlc = [0.5]\nI = [0.1]\ng = 0.0\n"


def _one_line_exit_2(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("smcgen: error: "), (rc, err)
    return err


# --- robot files --------------------------------------------------------------------------------
def test_robot_file_size_limit(tmp_path, capsys):
    f = tmp_path / "big.toml"
    body = ROBOT + "#"
    f.write_text(body + "x" * (ROBOT_FILE_LIMIT - len(body) - 1) + "\n")
    assert f.stat().st_size == ROBOT_FILE_LIMIT
    assert load_robot(f).n == 1  # at the limit: read
    with f.open("a") as fh:
        fh.write("\n")
    err = _one_line_exit_2(capsys, ["generate", "--robot", str(f), "--out", str(tmp_path / "o")])
    assert f"more than the limit of {ROBOT_FILE_LIMIT} bytes" in err


def test_fifo_device_and_folder_are_refused_without_waiting(tmp_path):
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    # in a child process with a timeout: a blocking open would hang the test otherwise
    for path in (fifo, Path("/dev/zero"), tmp_path):
        proc = subprocess.run(
            [sys.executable, "-m", "derive.cli", "generate", "--robot", str(path), "--out", str(tmp_path / "o")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 2 and "not a regular file" in proc.stderr, proc.stderr
        assert proc.stderr.count("\n") == 1


@pytest.mark.parametrize("value", ["[" * 100_000, "{x = " * 100_000])
def test_deeply_nested_toml_is_one_line(tmp_path, value):
    f = tmp_path / "deep.toml"
    f.write_text("a = " + value + "\n")
    with pytest.raises(RobotError, match="nested too deeply|malformed TOML"):
        load_robot(f)


def test_read_text_limited_for_other_inputs(tmp_path):
    log = tmp_path / "run.csv"
    log.write_bytes(b"t,q1\n0,1\n")
    assert read_text_limited(log, 100, "log") == "t,q1\n0,1\n"
    with pytest.raises(InputError, match=r"run.csv: log is 9 bytes, more than the limit of 8 bytes"):
        read_text_limited(log, 8, "log")
    log.write_bytes(b"t\xff\n")
    with pytest.raises(InputError, match=r"not UTF-8 text \(byte 0xff at offset 1\)"):
        read_text_limited(log, 100, "log")
    with pytest.raises(InputError, match="no such URDF"):
        read_text_limited(tmp_path / "none.urdf", 100, "URDF")


# --- XML ----------------------------------------------------------------------------------------
LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<robot name="&lol9;"/>
"""


def test_billion_laughs_is_refused_before_expansion(tmp_path):
    with pytest.raises(InputError, match=r"laughs.urdf:2: document type declaration \(<!DOCTYPE>\) not accepted"):
        parse_xml(LAUGHS.encode(), "laughs.urdf")


def test_external_entity_is_refused_and_not_read(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP SECRET")
    doc = f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>\n<robot name="a">&x;</robot>\n'
    with pytest.raises(InputError, match="not accepted") as info:
        parse_xml(doc, "ext.urdf")
    assert "SECRET" not in str(info.value)
    # a parameter entity / external DTD subset: also a DOCTYPE
    with pytest.raises(InputError, match="not accepted"):
        parse_xml(f'<!DOCTYPE r SYSTEM "file://{secret}"><r/>', "dtd.urdf")


def test_undeclared_entity_and_malformed_xml_are_one_line():
    with pytest.raises(InputError, match=r"u.urdf:1: malformed XML: undefined entity"):
        parse_xml("<robot>&nope;</robot>", "u.urdf")
    with pytest.raises(InputError, match=r"m.urdf:2: malformed XML"):
        parse_xml("<robot>\n</rob>", "m.urdf")


def test_plain_xml_parses_with_predefined_entities():
    root = parse_xml(
        b'<?xml version="1.0" encoding="UTF-8"?>\n<!-- c -->\n<robot name="a&amp;b">'
        b'<link name="l1"><inertial><mass value="1.5"/></inertial></link>x&#65;</robot>',
        "ok.urdf",
    )
    assert root.tag == "robot" and root.get("name") == "a&b"
    assert root.find("link/inertial/mass").get("value") == "1.5"
    assert root.text is None and root.find("link").tail == "xA"


# --- outputs ------------------------------------------------------------------------------------
@pytest.fixture
def outside(tmp_path):
    d = tmp_path / "outside"
    d.mkdir()
    (d / "precious.txt").write_text("keep me")
    return d


def _snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_symlinks_inside_an_existing_output_are_not_followed(tmp_path, outside):
    out = tmp_path / "gen"
    assert main(["generate", "--n", "1", "--out", str(out)]) == 0
    fresh = _snapshot(out / "n1")
    before = _snapshot(outside)
    (out / "n1" / "evil_dir").symlink_to(outside, target_is_directory=True)
    (out / "n1" / "smc1.h").unlink()
    (out / "n1" / "smc1.h").symlink_to(outside / "precious.txt")  # a generated name pointing out
    (out / "n1" / "sub").mkdir()
    (out / "n1" / "sub" / "deep").symlink_to(outside, target_is_directory=True)
    assert main(["generate", "--n", "1", "--out", str(out)]) == 0
    assert _snapshot(outside) == before  # nothing written or deleted through the links
    assert not (out / "n1" / "smc1.h").is_symlink() and _snapshot(out / "n1") == fresh
    assert sorted(p.name for p in out.iterdir()) == ["n1"]  # and no temporary left behind


def test_an_output_folder_that_is_a_symlink_is_refused(tmp_path, outside, capsys):
    out = tmp_path / "gen"
    out.mkdir()
    (out / "n1").symlink_to(outside, target_is_directory=True)
    before = _snapshot(outside)
    err = _one_line_exit_2(capsys, ["generate", "--n", "1", "--out", str(out)])
    assert "is a symbolic link" in err
    assert _snapshot(outside) == before and (out / "n1").is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["n1"]


def test_an_out_root_that_is_a_symlink_is_followed(tmp_path, outside):
    """--out names the folder that gets nN/: a link there is the user's path, used as given."""
    (tmp_path / "link").symlink_to(outside, target_is_directory=True)
    assert main(["generate", "--n", "1", "--out", str(tmp_path / "link")]) == 0
    assert (outside / "n1" / "smc1.h").is_file() and (outside / "precious.txt").read_text() == "keep me"


def test_stale_temporaries_that_are_links_are_unlinked_not_followed(tmp_path, outside):
    out = tmp_path / "gen"
    out.mkdir()
    (out / ".n1.tmp-stale").symlink_to(outside, target_is_directory=True)
    (out / ".n1.tmp-old").symlink_to(outside / "precious.txt")
    before = _snapshot(outside)
    assert main(["generate", "--n", "1", "--out", str(out)]) == 0
    assert _snapshot(outside) == before
    assert sorted(p.name for p in out.iterdir()) == ["n1"]


def test_atomic_file_refuses_a_symlink_target(tmp_path, outside):
    link = tmp_path / "result.csv"
    link.symlink_to(outside / "precious.txt")
    with pytest.raises(OSError, match="is a symbolic link"):
        with atomic_file(link) as tmp:
            tmp.write_text("new")
    assert (outside / "precious.txt").read_text() == "keep me" and link.is_symlink()
    with pytest.raises(OSError, match="is a symbolic link"):
        with atomic_dir(link):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outside", "result.csv"]


def test_simulate_out_that_is_a_symlink_exits_2(tmp_path, outside, capsys):
    link = tmp_path / "sim.csv"
    link.symlink_to(outside / "precious.txt")
    err = _one_line_exit_2(capsys, ["simulate", "--engine", "python", "--T", "0.01", "--out", str(link)])
    assert "is a symbolic link" in err and (outside / "precious.txt").read_text() == "keep me"
