"""The wheel: built from the repository, installed into a fresh venv with no checkout in reach,
every subcommand runs from a temporary folder and writes only what it is asked to.

The wheel is built from a copy of the repository's files (so the worktree gets no ``build/``
or ``*.egg-info``); pip may take the dependencies from its local cache.  The installed
``smcgen`` then runs with the temporary folder as working directory, its own cache and home
directories, and no ``PYTHONPATH``: it must find templates, the C runtime and the robot presets
inside the installed package.  ``compare`` and ``sampled`` have no duration option and take
minutes, so they are imported here rather than run (``test_compare.py``, ``test_sampled.py``
run them from the checkout).
"""

from __future__ import annotations

import email
import os
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]

#: what the wheel's metadata must require at run time, and what only the test extra adds
RUNTIME_DEPS = {"sympy", "casadi", "numpy", "jinja2", "matplotlib", "tomli"}
TEST_EXTRA = {"pytest", "pin", "hypothesis", "pytest-xdist", "dask[distributed]", "mujoco", "ruff", "mypy"}


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def _repo_files() -> list[str]:
    """The repository's files as git sees them (tracked, plus new files not ignored)."""
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.decode()
    return sorted(f for f in out.split("\0") if f and (ROOT / f).is_file())


def _expected_wheel_files() -> set[str]:
    """Every module of derive/, the recorded stack figures (derive/codegen/stack_record.json, read
    by the generator), and the data the build maps into derive/_data/."""
    files = {f for f in _repo_files() if f.startswith("derive/") and f.endswith(".py")}
    files.add("derive/codegen/stack_record.json")
    for folder, patterns in (("templates", ("*.j2",)), ("runtime_c", ("*.c", "*.h")), ("robots", ("*.toml",))):
        for pat in patterns:
            files |= {f"derive/_data/{folder}/{p.name}" for p in (ROOT / folder).glob(pat)}
    return files


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for f in _repo_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp / "dist", src])
    wheels = list((tmp / "dist").glob("smcgen-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_wheel_holds_the_package_and_its_data(wheel):
    """The wheel's files are exactly derive/'s modules plus templates, the top-level C files of
    runtime_c/ (smc_sim.c included) and the robot presets, under derive/_data/."""
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        meta_name = next(n for n in names if n.endswith(".dist-info/METADATA"))
        meta = email.message_from_string(zf.read(meta_name).decode())
        entry = zf.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
    files = {n for n in names if ".dist-info/" not in n}
    expected = _expected_wheel_files()
    assert files == expected, f"missing: {sorted(expected - files)}; unexpected: {sorted(files - expected)}"
    assert "derive/_data/runtime_c/smc_sim.c" in files and "derive/_data/robots/paper_2link.toml" in files
    assert "smcgen = derive.cli:main" in entry
    reqs = meta.get_all("Requires-Dist")
    runtime = {
        r.split(";")[0].split(">")[0].split("=")[0].split("<")[0].strip().lower() for r in reqs if "extra ==" not in r
    }
    test = {r.split(";")[0].split(">")[0].strip().lower() for r in reqs if 'extra == "test"' in r}
    assert runtime == RUNTIME_DEPS, reqs
    assert test == TEST_EXTRA, reqs
    assert {r.split(";")[0].split(">")[0].strip().lower() for r in reqs if 'extra == "mujoco"' in r} == {"mujoco"}


def _tree(path: Path, bytecode: bool = True) -> dict:
    """{file: (size, mtime)} under path (without Python's bytecode when ``bytecode`` is False)."""
    return {
        str(p.relative_to(path)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in path.rglob("*")
        if p.is_file() and (bytecode or (p.suffix != ".pyc" and "__pycache__" not in p.parts))
    }


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """A fresh venv (no pip of its own: the test's pip installs into it) with the wheel and its
    dependencies, and a clean environment to run it in."""
    tmp = tmp_path_factory.mktemp("venv")
    venv = tmp / "v"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    _run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "-q", "--no-compile", wheel])
    env = {
        k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SMCGEN_CACHE_DIR", "VIRTUAL_ENV", "PYTHONHOME")
    }
    env.update(
        HOME=str(tmp / "home"),
        XDG_CACHE_HOME=str(tmp / "cache"),
        MPLCONFIGDIR=str(tmp / "mpl"),
        PYTHONDONTWRITEBYTECODE="1",
    )
    (tmp / "home").mkdir()
    # What a user's first run does: Python writes the bytecode of the modules it imports (here
    # every module of the package, and matplotlib's pyplot), so that each of the test's dozen
    # smcgen processes starts in under a second instead of compiling sympy again (4 s each);
    # the runs below then write none (PYTHONDONTWRITEBYTECODE) and must leave the package as is.
    warm = (
        "import importlib, pkgutil, derive, matplotlib.pyplot\n"
        "for m in pkgutil.walk_packages(derive.__path__, 'derive.'):\n"
        "    importlib.import_module(m.name)\n"
    )
    site = next((venv / "lib").glob("python3*/site-packages"))
    installed_files = _tree(site, bytecode=False)  # importing the package may write nothing else
    _run(
        [venv / "bin" / "python", "-c", warm],
        cwd=tmp,
        env={k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"},
    )
    assert _tree(site, bytecode=False) == installed_files, "importing smcgen changed the installed package"
    return venv, env, tmp, site


def test_installed_wheel_runs_every_subcommand_from_a_temporary_folder(installed, smc):
    venv, env, tmp, site = installed
    smcgen = venv / "bin" / "smcgen"
    work = tmp / "work"
    work.mkdir()
    before = _tree(site)

    def sm(*args) -> subprocess.CompletedProcess:
        return _run([smcgen, *args], cwd=work, env=env)

    where = _run(
        [
            venv / "bin" / "python",
            "-c",
            "import derive, derive.resources as r; print(derive.__file__); print(r.SOURCE_ROOT); print(r.TEMPLATES)",
        ],
        cwd=work,
        env=env,
    )
    mod, source_root, templates = where.stdout.split("\n")[:3]
    assert Path(mod).is_relative_to(site) and source_root == "None", where.stdout
    assert Path(templates) == site / "derive" / "_data" / "templates"

    assert "H[1,1] = " in sm("derive", "--n", "2").stdout
    sm("generate", "--n", "2", "--out", "gen")
    # the installed package generates what the checkout generates, byte for byte
    ref = smc.gen(2)  # the checkout's generate(GenerateConfig(2, default_robot(2)))
    got = work / "gen" / "n2"
    assert sorted(p.name for p in got.iterdir()) == sorted(p.name for p in ref.iterdir())
    for p in ref.iterdir():
        assert (got / p.name).read_bytes() == p.read_bytes(), p.name
    # it compiles and its example runs
    cc = shutil.which("cc") or shutil.which("gcc")
    _run([cc, "-std=c99", "-O1", f"-I{got}", *sorted(got.glob("*.c")), "-lm", "-o", work / "example"])
    _run([work / "example"], cwd=work)

    # the rest, two at a time (the C engine's cache is locked per n, so concurrent runs are safe)
    with ThreadPoolExecutor(max_workers=2) as ex:
        list(
            ex.map(
                lambda a: sm(*a),
                [
                    ("simulate", "--engine", "c", "--T", "1", "--out", "c.csv"),
                    ("simulate", "--engine", "python", "--T", "1", "--out", "p.csv"),
                    ("paper", "--T", "1", "--out", "paper"),
                    ("montecarlo", "--runs", "2", "--T", "1", "--quiet", "--out", "mc"),
                    ("design", "--out", "design.toml", "--samples", "0"),
                ],
            )
        )
    c = np.loadtxt(work / "c.csv", delimiter=",", skiprows=1)
    p = np.loadtxt(work / "p.csv", delimiter=",", skiprows=1)
    assert c.shape == p.shape == (1001, 1 + 7 * 2)
    assert np.max(np.abs(c[:, 1:5] - p[:, 1:5])) < 1e-9  # q, dq: compiled C vs the numpy reference
    _run([venv / "bin" / "python", "-c", "import derive.studies.compare, derive.studies.sampled"], cwd=work, env=env)

    assert sorted(p.name for p in work.iterdir()) == sorted(
        ["gen", "example", "c.csv", "p.csv", "design.toml", "paper", "mc"]
    )
    assert (work / "paper" / "metrics.json").is_file() and (work / "mc" / "summary.json").is_file()
    assert _tree(site) == before, "running smcgen changed the installed package"
    engine = tmp / "cache" / "smcgen" / "engine"
    assert engine.is_dir() and any(engine.iterdir()), "the C engine's cache is not under XDG_CACHE_HOME/smcgen"
