"""What a first user tripped on (issue 10), each pinned down.

An embedded engineer with a 3-link arm and a CMake firmware: a missing ``g``, ``make`` with
only ``ROBOT=``, a simulation summary that hid a joint that never tracked, a bare-metal CMake
build without libm, ``--out`` problems found after the work, help without defaults, a fixed
``--jobs``, silent long generations and multi-line warnings.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from derive.cli import _build_parser, _DefaultsFormatter, main
from derive.codegen.config import GenerateConfig, default_robot
from derive.codegen.render import generate
from derive.sim.metrics import PAPER_REQUIREMENTS, settling_time
from derive.sim.reference import SimResult, csv_header, reference_header

ROOT = Path(__file__).resolve().parents[1]
SMCGEN = [sys.executable, "-m", "derive.cli"]

ARM3 = """name = "arm3"
[nominal]
l = [0.4, 0.3, 0.2]
m = [2.0, 1.5, 0.8]
lc = [0.2, 0.15, 0.1]
I = [0.03, 0.012, 0.003]
g = 9.81

[actual]
l = [0.4, 0.3, 0.2]
m = [2.2, 1.5, 1.0]
lc = [0.21, 0.15, 0.12]
I = [0.03, 0.012, 0.004]
g = 9.81

[controller]
alpha = [4.0, 4.0, 4.0]
W = [20.0, 20.0, 20.0]
"""


def _cli(*args, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SMCGEN, *map(str, args)], capture_output=True, text=True, cwd=kw.pop("cwd", ROOT), timeout=timeout, **kw
    )


def _one_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture()
def arm3(tmp_path) -> Path:
    p = tmp_path / "arm3.toml"
    p.write_text(ARM3)
    return p


# ---------------------------------------------------------------------------------------
# g is required
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("table", ["nominal", "actual"])
@pytest.mark.parametrize(
    "cmd", [["simulate", "--engine", "python", "--T", "0.01", "--out", "x.csv"], ["generate", "--out", "gen"]]
)
def test_missing_g_is_one_line_naming_file_and_table(tmp_path, table, cmd):
    """Without g the file is refused: one line with the file, the table's line and the table."""
    lines = ARM3.splitlines(keepends=True)
    start = lines.index(f"[{table}]\n")
    g_line = next(i for i in range(start, len(lines)) if lines[i].startswith("g ="))
    path = tmp_path / "nog.toml"
    path.write_text("".join(lines[:g_line] + lines[g_line + 1 :]))
    line = _one_error(_cli(*cmd[:-1], tmp_path / cmd[-1], "--robot", path))
    assert line == (
        f"smcgen: error: {path}:{start + 1}: [{table}] missing key 'g' (gravity along -y in m/s^2; "
        "write g = 0.0 for a horizontal arm)"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nog.toml"]


# ---------------------------------------------------------------------------------------
# make wrappers: n from ROBOT=, outputs named by the n used
# ---------------------------------------------------------------------------------------
def test_make_generate_takes_n_from_the_robot_file(arm3, tmp_path):
    """make generate ROBOT=arm3.toml (no N) writes OUT/n3/, the 3-link library."""
    out = tmp_path / "gen"
    proc = subprocess.run(
        ["make", "-s", "generate", f"ROBOT={arm3}", f"OUT={out}"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["n3"]
    assert "#define SMC3_NQ 3" in (out / "n3" / "smc3.h").read_text()


@pytest.mark.parametrize(
    "target, expect",
    [
        ("simulate", ["--n '3'", "build/simulate_n3.csv"]),
        ("size", ["--n '3'", "--gen build/size/gen/n3", "--out build/size/n3"]),
        ("fuzz", ["--n '3'", "build/fuzz/n3/"]),
    ],
)
def test_make_wrappers_name_outputs_by_the_robot_files_n(arm3, target, expect):
    """Dry runs (make -n) of the wrappers with only ROBOT=: every command uses n = 3."""
    proc = subprocess.run(
        ["make", "-n", target, f"ROBOT={arm3}"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    cmds = [ln for ln in proc.stdout.splitlines() if "smcgen " in ln or "size.py" in ln or "fuzz_smc" in ln]
    text = "\n".join(cmds).replace(str(arm3), "ROBOT")
    for frag in expect:
        assert frag in text, (frag, proc.stdout)
    assert "n2" not in text and "--n '2'" not in text, proc.stdout


def test_make_n_given_wins_and_a_contradiction_is_one_line(arm3):
    """N= given with a robot file of another n: smcgen's one-line error, no silent choice."""
    proc = subprocess.run(
        ["make", "-s", "simulate", "N=2", f"ROBOT={arm3}"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode != 0
    assert f"{arm3} describes n = 3 links but --n 2 was given" in proc.stderr


# ---------------------------------------------------------------------------------------
# simulate: per-joint summary, reference columns
# ---------------------------------------------------------------------------------------
def _summary_rows(stdout: str) -> dict:
    rows = {}
    for ln in stdout.splitlines():
        m = re.match(r"\s+(\d+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(tracks|does NOT track)$", ln)
        if m:
            rows[int(m.group(1))] = m.groups()[1:]
    return rows


@pytest.mark.slow
@pytest.mark.parametrize("W, tracking", [("40,220", [True, True]), ("1,3", [False, False]), ("40,0", [True, False])])
def test_simulate_summary_matches_the_csv(tmp_path, W, tracking):
    """The printed per-joint numbers are those of the CSV (steady window = second half of the
    run, settling into ±0.005 rad, max |tau|), and every joint that misses the requirement is
    named in a sentence."""
    out = tmp_path / "run.csv"
    proc = _cli("simulate", "--engine", "c", "--W", W, "--out", out)
    assert proc.returncode == 0, proc.stderr
    rows = _summary_rows(proc.stdout)
    assert sorted(rows) == [1, 2], proc.stdout
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    n = 2
    t = data[:, 0]
    q, qd, tau = data[:, 1 : 1 + n], data[:, 1 + n : 1 + 2 * n], data[:, 1 + 2 * n : 1 + 3 * n]
    qr, qr_d = data[:, 1 + 5 * n : 1 + 6 * n], data[:, 1 + 6 * n : 1 + 7 * n]
    e, ed = q - qr, qd - qr_d
    win = t >= t[0] + (t[-1] - t[0]) / 2
    st = settling_time(t, e, 0.005)
    for j in range(n):
        e_ss, ed_ss, settle, tmax, verdict = rows[j + 1]
        # printed with 3 (4 for tau) significant digits
        assert float(e_ss) == pytest.approx(np.abs(e[win, j]).max(), rel=5e-3)
        assert float(ed_ss) == pytest.approx(np.abs(ed[win, j]).max(), rel=5e-3)
        assert float(tmax) == pytest.approx(np.abs(tau[:, j]).max(), rel=5e-4)
        assert (settle == "never") == (not np.isfinite(st[j]))
        if np.isfinite(st[j]):
            assert float(settle) == pytest.approx(st[j], rel=5e-3)
        meets = (
            np.abs(e[win, j]).max() < PAPER_REQUIREMENTS["steady_abs_e_rad"]
            and np.abs(ed[win, j]).max() < PAPER_REQUIREMENTS["steady_abs_ed_rad_s"]
        )
        assert meets == tracking[j]
        assert (verdict == "tracks") == tracking[j]
        sentence = f"smcgen: joint {j + 1} does not track: steady max |e| = "
        assert (sentence in proc.stdout) == (not tracking[j]), proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["python", "c"])
def test_simulate_csv_carries_the_reference(tmp_path, arm3, engine):
    """The CSV keeps its columns and appends q_d, q_d' of the case (for a robot file without a
    [case], the one scaled to the robot); SimResult.from_csv reads it."""
    out = tmp_path / "run.csv"
    proc = _cli("simulate", "--engine", engine, "--robot", arm3, "--T", "0.5", "--out", out)
    assert proc.returncode == 0, proc.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert header == csv_header(3) + reference_header(3)
    assert reference_header(3) == ["q_d1", "q_d2", "q_d3", "dq_d1", "dq_d2", "dq_d3"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    from derive import load_robot
    from derive.studies.defaults import robot_case

    qr, qr_d, _ = robot_case(load_robot(arm3)).case.reference(data[:, 0])
    np.testing.assert_array_equal(data[:, 16:19], qr)
    np.testing.assert_array_equal(data[:, 19:22], qr_d)
    back = SimResult.from_csv(out)
    np.testing.assert_array_equal(back.q, data[:, 1:4])
    np.testing.assert_array_equal(back.s, data[:, 13:16])


# ---------------------------------------------------------------------------------------
# generated CMake project: alias target, libm on a bare-metal toolchain, build type
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def gen2(smc) -> Path:
    """The session's generation of n = 2 (the CMake builds write only into their build folders)."""
    return smc.gen(2)


def _cmake(src: Path, build: Path, *defs: str) -> None:
    for cmd in (["cmake", "-S", src, "-B", build, *defs], ["cmake", "--build", build, "-j", "2"]):
        proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
def test_cmake_alias_target_and_libm_on_the_host(gen2, tmp_path):
    """A parent project links the namespaced alias smc2::smc2 and runs a step in float."""
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
        f"add_subdirectory({gen2} smc2)\nadd_executable(app {gen2}/example_main.c)\n"
        "target_link_libraries(app PRIVATE smc2::smc2)\n"
    )
    _cmake(tmp_path, tmp_path / "b", "-DSMC_REAL_FLOAT=ON", "-DCMAKE_BUILD_TYPE=MinSizeRel")
    assert not (tmp_path / "b" / "smc2" / "smc2_example").exists()  # the example target is the project's own
    run = subprocess.run([str(tmp_path / "b" / "app")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and run.stdout, run.stdout + run.stderr


ARM_TOOLCHAIN = """set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_C_FLAGS_INIT "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -ffunction-sections -fdata-sections")
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nosys.specs -Wl,--gc-sections")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
"""


@pytest.mark.cross
def test_cmake_bare_metal_toolchain_links_libm(gen2, tmp_path):
    """Cross-built with a bare-metal toolchain file (where find_library(m) finds nothing), the
    example links: newlib's libm provides sinf/cosf (undefined references before)."""
    tc = tmp_path / "arm.cmake"
    tc.write_text(ARM_TOOLCHAIN)
    build = tmp_path / "b"
    _cmake(gen2, build, f"-DCMAKE_TOOLCHAIN_FILE={tc}", "-DSMC_REAL_FLOAT=ON", "-DCMAKE_BUILD_TYPE=MinSizeRel")
    elf = build / "smc2_example"
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    defined = {ln.split()[-1] for ln in nm.splitlines() if re.match(r"^[0-9a-f]+ [Tt] ", ln)}
    assert {"sinf", "cosf", "smc2_step"} <= defined


def test_cmake_defaults_to_release_on_its_own(gen2, tmp_path):
    """Configured on its own without a build type, the project builds Release (optimised kernels)."""
    build = tmp_path / "b"
    proc = subprocess.run(["cmake", "-S", str(gen2), "-B", str(build)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "CMAKE_BUILD_TYPE:STRING=Release" in (build / "CMakeCache.txt").read_text()
    text = (gen2 / "CMakeLists.txt").read_text()
    assert "SMC_REAL_FLOAT" in text and "CMAKE_BUILD_TYPE" in text and "ALIAS" in text
    readme = (gen2 / "README.md").read_text()
    assert "target_link_libraries(my_firmware PRIVATE smc2::smc2)" in readme and "libm" in readme


# ---------------------------------------------------------------------------------------
# --out checked before any work
# ---------------------------------------------------------------------------------------
def _unwritable_dir(tmp_path: Path) -> Path:
    """A folder this process cannot create files in: a read-only one when not root, else /sys."""
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir()
        d.chmod(0o555)
        return d
    try:
        fd, probe = tempfile.mkstemp(dir="/sys")
    except OSError:
        return Path("/sys")
    os.close(fd)
    os.unlink(probe)
    pytest.skip("no unwritable folder available to root here")


@pytest.mark.parametrize(
    "cmd",
    [
        ["montecarlo", "--runs", "1000000"],
        ["generate", "--n", "2"],
        ["simulate", "--T", "1000"],
        ["design"],
        ["paper"],
        ["compare"],
        ["sampled"],
    ],
)
def test_out_unwritable_fails_before_work(tmp_path, cmd):
    """--out inside an unwritable folder: exit 2 at once (a million runs would time out), one
    line naming the path as given, nothing created."""
    target = _unwritable_dir(tmp_path) / "sub" / "out"
    proc = _cli(*cmd, "--out", target, timeout=120)
    line = _one_error(proc)
    assert line.startswith(f"smcgen: error: --out {target}: cannot write into "), line
    assert ".tmp" not in line
    assert not target.parent.exists()


@pytest.mark.parametrize("cmd", [["montecarlo", "--runs", "1000000"], ["paper"], ["generate", "--n", "2"]])
def test_out_existing_file_for_a_folder_output(tmp_path, cmd):
    """--out naming an existing file where a folder is written: a clear sentence, not 'File exists'."""
    f = tmp_path / "afile"
    f.write_text("keep")
    line = _one_error(_cli(*cmd, "--out", f, timeout=120))
    assert (
        line == f"smcgen: error: --out {f}: exists and is a file; give a folder path (it is created or "
        "replaced as a whole)"
    )
    assert f.read_text() == "keep"


# ---------------------------------------------------------------------------------------
# --help defaults, --jobs, progress, warnings
# ---------------------------------------------------------------------------------------
def _subparsers():
    p = _build_parser()
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            return a.choices
    raise AssertionError("no subcommands")


def test_help_shows_every_options_default():
    """Every option of every subcommand says its default (or that it is required)."""
    for name, sp in _subparsers().items():
        text = sp.format_help()
        for act in sp._actions:
            if not act.option_strings or "--help" in act.option_strings:
                continue
            shown = _DefaultsFormatter(name)._get_help_string(act)
            assert "default" in shown or "(required)" in shown, (name, act.option_strings, shown)
        for act in sp._actions:
            if act.option_strings and act.default not in (None, False, argparse.SUPPRESS) and act.help:
                flat = " ".join(text.split())
                assert str(act.default) in flat or "default" in act.help, (name, act.option_strings)


def test_jobs_default_is_the_cpus_available():
    args = _build_parser().parse_args(["montecarlo"])
    assert int(args.jobs) == len(os.sched_getaffinity(0))


@pytest.mark.slow
def test_long_generation_prints_stages_as_lines_and_writes_the_same(tmp_path):
    """n = 4: stage lines on stderr (no carriage returns), stdout unchanged, and the output is
    byte-identical to a plain generate(); n = 2 stays silent on stderr."""
    proc = _cli("generate", "--n", "4", "--out", tmp_path / "a")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 4 and all(ln.startswith("smcgen generate: ") for ln in lines), proc.stderr
    assert "\r" not in proc.stderr
    assert proc.stdout.startswith("smcgen: wrote ")
    ref = generate(GenerateConfig(n=4, robot=default_robot(4)), tmp_path / "b")
    got = tmp_path / "a" / "n4"
    assert sorted(p.name for p in got.iterdir()) == sorted(p.name for p in ref.iterdir())
    for p in ref.iterdir():
        assert (got / p.name).read_bytes() == p.read_bytes(), p.name
    quiet = _cli("generate", "--n", "2", "--out", tmp_path / "c")
    assert quiet.returncode == 0 and quiet.stderr == ""


@pytest.mark.slow
def test_montecarlo_progress_is_lines_when_not_a_terminal(tmp_path):
    proc = _cli("montecarlo", "--runs", "200", "--T", "0.05", "--jobs", "2", "--out", tmp_path / "mc")
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert lines and all(re.fullmatch(r"smcgen montecarlo: \d+/200 runs", ln) for ln in lines), proc.stderr
    assert lines[-1] == "smcgen montecarlo: 200/200 runs"


def test_warning_is_one_line_like_an_error(tmp_path):
    """lc beyond the link: one 'smcgen: warning:' line with file, line and table; no Python
    warning format, no internal path."""
    path = tmp_path / "lc.toml"
    path.write_text(ARM3.replace("lc = [0.2, 0.15, 0.1]", "lc = [0.5, 0.15, 0.1]"))
    proc = _cli("simulate", "--engine", "python", "--robot", path, "--T", "0.01", "--out", tmp_path / "x.csv")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == [
        f"smcgen: warning: {path}:5: [nominal] lc[1] = 0.5 lies outside [0, l[1]] = [0, 0.4] "
        "(a counterweight? kept as given)"
    ]
    assert "UserWarning" not in proc.stderr and ".py" not in proc.stderr


def test_links_prints_n_and_bad_files_are_one_line(arm3, tmp_path):
    assert main(["links", str(arm3)]) == 0
    line = _one_error(_cli("links", tmp_path / "missing.toml"))
    assert str(tmp_path / "missing.toml") in line
