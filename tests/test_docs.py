"""The README's layout tour names every module of the package, and only modules that exist."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _layout_rows() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    start = text.index("## Layout")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def test_readme_layout_names_every_module():
    rows = _layout_rows()
    named = set()
    # a row names modules as `derive/a/b.py` or, after one such, as `c.py` of the same folder
    for line in rows.splitlines():
        if not line.startswith("| `"):
            continue
        first = line.split("|")[1]
        folder = None
        for ref in re.findall(r"`([^`]+)`", first):
            if "/" in ref:
                folder = ref.rsplit("/", 1)[0]
                named.add(ref)
            elif folder is not None and ref.endswith(".py"):
                named.add(f"{folder}/{ref}")
    modules = {
        p.relative_to(REPO).as_posix()
        for p in (REPO / "derive").rglob("*.py")
        if p.name != "__init__.py" and "_data" not in p.parts
    }
    missing = sorted(modules - named)
    assert not missing, f"README's layout table does not name {missing}"
    stale = sorted(m for m in named if m.endswith(".py") and not (REPO / m).is_file())
    assert not stale, f"README's layout table names modules that do not exist: {stale}"


# --- names of files and modules in the prose ------------------------------------------------
# Where the docs, docstrings, comments and build files name a repository path or a module of
# the package, it exists: a move (runtime_c/cortexm -> tools/cortexm/c, the flat derive.chain
# -> derive.model.chain) leaves no stale pointer behind.
_SCANNED = (
    "README.md",
    "Makefile",
    "pyproject.toml",
    "docs",
    "derive",
    "templates",
    "tools",
    "benchmarks",
    "runtime_c",
)
_TEXT_SUFFIXES = {".py", ".md", ".j2", ".c", ".h", ".toml", ".ld", ""}
_PATH = re.compile(r"(?<![\w./-])((?:derive|runtime_c|tools|templates|benchmarks|tests|docs)/[\w./-]*\w)")
_MODULE = re.compile(r"(?<![\w./-])derive((?:\.\w+)+)")


def _scanned_files():
    for name in _SCANNED:
        p = REPO / name
        files = [p] if p.is_file() else sorted(q for q in p.rglob("*") if q.is_file())
        for f in files:
            if f.suffix in _TEXT_SUFFIXES and "__pycache__" not in f.parts and "corpus" not in f.parts:
                yield f


def _names_a_module(dotted: str) -> bool:
    """``derive.a.b.c``: some prefix of a.b.c is a module or package of derive/ (what follows is
    an attribute), or a is one of the package's lazy entry points."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        base = REPO.joinpath("derive", *parts[:k])
        if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
            return True
    init = (REPO / "derive" / "__init__.py").read_text(encoding="utf-8")
    return f'"{parts[0]}":' in init  # derive.load_library and the other entry points


def test_named_paths_and_modules_exist():
    stale = []
    for f in _scanned_files():
        rel = f.relative_to(REPO).as_posix()
        for i, line in enumerate(f.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            for m in _PATH.finditer(line):
                path, after = m.group(1), line[m.end() : m.end() + 2].lstrip(".")[:1]
                if after in ("[", "*", "{", "<") or path.startswith("derive/_data"):
                    continue  # patterns, placeholders and the wheel's mapped folders
                if not (REPO / path).exists():
                    stale.append(f"{rel}:{i}: {path}")
            for dotted in _MODULE.findall(line):
                dotted = dotted[1:]
                if dotted.startswith("_data.") or rel.startswith("benchmarks/"):
                    continue  # the wheel's data packages; the benches name a variable `derive`
                if not _names_a_module(dotted):
                    stale.append(f"{rel}:{i}: derive.{dotted}")
    assert not stale, "named but missing:\n" + "\n".join(stale)


def test_runtime_c_holds_only_what_ships():
    """runtime_c/ is what the wheel carries (its top-level C files, pyproject.toml's package data):
    no subfolder (the Cortex-M harness and the fuzz targets live in tools/), and every file is
    read by the generator or the C engine."""
    entries = sorted(p.name for p in (REPO / "runtime_c").iterdir())
    assert all((REPO / "runtime_c" / e).is_file() for e in entries), entries
    used = {"smc_runtime.c", "smc_runtime.h", "smc_sim.c", "smc_n.h"}
    assert set(entries) == used, entries
    config = (REPO / "derive" / "codegen" / "config.py").read_text(encoding="utf-8")
    csim = (REPO / "derive" / "sim" / "csim.py").read_text(encoding="utf-8")
    assert '"smc_runtime.h", "smc_runtime.c"' in config
    assert '"smc_sim.c"' in csim and '"smc_n.h"' in csim


def test_robot_file_key_tables_are_made_from_the_code():
    """docs/robot-files.md's key tables are those tools/docs/robot_keys.py renders from
    PARAM_LAYOUT, PAYLOAD_KEYS and CONTROLLER_KEYS: a key added, renamed or re-ranged in the
    code fails here until the docs are rewritten (``python tools/docs/robot_keys.py --write``)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("robot_keys", REPO / "tools" / "docs" / "robot_keys.py")
    assert spec is not None and spec.loader is not None
    rk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rk)
    found = rk.blocks((REPO / "docs" / "robot-files.md").read_text(encoding="utf-8"))
    assert sorted(found) == sorted(rk.TABLES)
    for name, make in rk.TABLES.items():
        assert found[name] == make(), f"docs/robot-files.md's key table {name!r} differs from the code's"


def test_case_table_names_the_readers_keys():
    """docs/robot-files.md's [case] table has a row for each key validate_case takes, "per joint"
    exactly for its per-joint keys."""
    from derive.model.validate import CASE_SCALARS, CASE_VECTORS

    text = (REPO / "docs" / "robot-files.md").read_text(encoding="utf-8")
    section = text[text.index("## `[case]`") :]
    section = section[: section.index("\n## ")]
    rows = dict(re.findall(r"^\| `(\w+)` \| ([^|]*) \|", section, re.M))
    assert sorted(rows) == sorted(CASE_VECTORS + CASE_SCALARS)
    assert {k for k, kind in rows.items() if kind.startswith("per joint")} == set(CASE_VECTORS)


def _enums_tool():
    import importlib.util

    spec = importlib.util.spec_from_file_location("runtime_enums", REPO / "tools" / "runtime" / "enums.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_runtime_enums_are_made_from_the_tables():
    """runtime_c's enums (status codes, laws, readings, estimators), SMC_STATUS_COUNT and
    SMC_LAW_COUNT, smc_status_str's messages and the name functions smc_law_str and
    smc_switching_str are what tools/runtime/enums.py renders from derive/codegen/status.py and
    derive/model/laws.py: a code or law added, renamed or reworded in a table fails here until
    the runtime is rewritten (``python tools/runtime/enums.py --write``)."""
    tool = _enums_tool()
    sources = {f: (REPO / "runtime_c" / f).read_text(encoding="utf-8") for f in ("smc_runtime.h", "smc_runtime.c")}
    assert tool.drifted(sources) == []
    assert {b.file for b in tool.BLOCKS.values()} == set(sources)


def test_runtime_enum_drift_is_found_and_rewritten():
    """A planted drift (a value, a message, a name) is named by the check, and --write's rewrite
    restores the file: the check can fail, and the rewrite touches only the blocks."""
    tool = _enums_tool()
    h = (REPO / "runtime_c" / "smc_runtime.h").read_text(encoding="utf-8")
    c = (REPO / "runtime_c" / "smc_runtime.c").read_text(encoding="utf-8")
    plants = [
        ("smc_runtime.h", "SMC_E_JUMP = 12", "SMC_E_JUMP = 13", "status"),
        ("smc_runtime.h", "#define SMC_LAW_COUNT 6", "#define SMC_LAW_COUNT 7", "law"),
        ("smc_runtime.h", "SMC_SWITCHING_STEP3 = 2 ", "SMC_SWITCHING_STEP3 = 1 ", "switching"),
        ("smc_runtime.h", "SMC_ESTIMATOR_RED = 1 ", "SMC_ESTIMATOR_LEVANT = 1 ", "estimator"),
        ("smc_runtime.c", '"a computed result is not finite",', '"a result is not finite",', "status_text"),
        ("smc_runtime.c", 'name = "smc-tanh";', 'name = "smc_tanh";', "law_str"),
        ("smc_runtime.c", 'name = "paper-literal";', 'name = "paper";', "switching_str"),
    ]
    for file, old, new, block in plants:
        sources = {"smc_runtime.h": h, "smc_runtime.c": c}
        assert sources[file].count(old) == 1, old
        sources[file] = sources[file].replace(old, new)
        assert tool.drifted(sources) == [block], (old, new)
        assert tool.rewrite(sources[file], file) == {"smc_runtime.h": h, "smc_runtime.c": c}[file]


def test_generated_readme_lists_every_status_code():
    """The generated README's list of error codes names every error of the status table
    (derive/codegen/status.py), in the order of their values."""
    from derive.codegen.status import STATUSES

    text = (REPO / "templates" / "README.md.j2").read_text(encoding="utf-8")
    start = text.index("Every function returns `SMC_OK` (0) or an `smc_status` error (1 …):")
    para = text[start : text.index("\n\n", start)]
    listed = re.findall(r"`(SMC_E_\w+)`", para[: para.index("jump check).") + 1])
    assert STATUSES[0].enum == "SMC_OK"
    assert listed == [s.enum for s in STATUSES[1:]]
