#!/usr/bin/env python3
"""MISRA C:2012 (cppcheck's open MISRA addon) and cppcheck's own checks on a generated library.

    python tools/misra/check.py                      # n = 2 and 6, float and double (make misra)
    python tools/misra/check.py --gen generated/n2   # an existing library folder
    python tools/misra/check.py --update-known       # rewrite tools/misra/known.toml
    python tools/misra/check.py --write-docs         # regenerate docs/misra.md's tables

For each library (n) and precision (``-DSMC_REAL_FLOAT`` or not) one cppcheck run covers the
four translation units together (``smcN.c``, ``smcN_describe.c``, ``smcN_kernels.c``,
``smc_runtime.c``), so the
addon's cross-unit rules (2.3 to 2.5, 5.x, 8.x) see the whole library::

    cppcheck --addon=misra --enable=warning,style,portability --std=c99 --language=c
             -D__STDC_VERSION__=199901L [-DSMC_REAL_FLOAT | -USMC_REAL_FLOAT] -U__cplusplus

The addon runs through ``tools/misra/linear_addon.py`` when the installed ``misra.py`` is the
version it was written for: the addon's own code with rule 8.2's raw-token lookup made linear
(quadratic in the file's size as shipped; the same findings, a third less time at n = 2).

Every line cppcheck writes is parsed (rule or check id, file, line): a line that is neither a
finding nor a known progress message is an error, because some failures of the addon do
not set cppcheck's exit status.  Findings are deduplicated over the two precisions and
classified by origin:

* ``runtime``: the hand-written ``smc_runtime.c`` / ``smc_runtime.h``;
* ``api``: the API layer rendered from the templates, ``smcN.c`` / ``smcN.h`` and the
  self-description ``smcN_describe.c`` / ``smcN_describe.h``;
* ``kernels``: the CasADi kernels ``smcN_kernels.c`` / ``smcN_kernels.h``.

Each finding is then either covered by a justified deviation (``tools/misra/deviations.toml``:
rule, origin, file pattern, optional source-line pattern, reason, why safe) or counted
against the *known, to-be-fixed* list (``tools/misra/known.toml``: counts per origin, rule
and n; these are not accepted, they are the open work).  Exit status 1 when a finding is
neither, when a known count grew or shrank (the list is a ratchet: refresh it with
``--update-known`` when findings are fixed), when the addon's list of checked rules differs
from ``tools/misra/checkers.txt``, or when docs/misra.md's tables disagree with the two TOML
files; 2 when cppcheck is missing or its output cannot be read.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport (a dependency there, pyproject.toml)
    import tomli as tomllib


REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import linear_addon as LINEAR  # noqa: E402

DEVIATIONS = HERE / "deviations.toml"
KNOWN = HERE / "known.toml"
CHECKERS = HERE / "checkers.txt"
DOC = REPO / "docs" / "misra.md"
CPPCHECK = os.environ.get("CPPCHECK", "cppcheck")
PRECISIONS = {"float": ["-DSMC_REAL_FLOAT"], "double": ["-USMC_REAL_FLOAT"]}
BASE_FLAGS = [
    "--enable=warning,style,portability",
    "--std=c99",
    "--language=c",
    "--inline-suppr",
    "--suppress=missingIncludeSystem",
    "-D__STDC_VERSION__=199901L",
    "-U__cplusplus",
    "--error-exitcode=0",
]
TEMPLATE = "@@{file}\t{line}\t{severity}\t{id}\t{message}"
_FINDING = re.compile(r"^@@(?P<file>[^\t]*)\t(?P<line>\d+)\t(?P<sev>\w+)\t(?P<id>[\w.-]+)\t(?P<msg>.*)$")
# cppcheck lines that are not findings and not failures
_BENIGN = re.compile(r"^(Checking |\d+/\d+ files checked|Active checkers|nofile:0:0: information:|$)")
ORIGINS = ("runtime", "api", "kernels")


class CheckError(RuntimeError):
    """cppcheck missing, failed, or wrote something that is not a finding."""


@dataclass(frozen=True)
class Finding:
    rule: str  # "15.5" for MISRA, "cppcheck:knownConditionTrueFalse" otherwise
    origin: str  # runtime, api, kernels
    file: str  # basename (smc2.c, smc_runtime.h, ...)
    line: int
    text: str  # the source line (stripped), for deviation patterns


def origin_of(name: str) -> str:
    """Which part of the library a file belongs to (see the module docstring)."""
    if re.fullmatch(r"smc_runtime\.[ch]", name):
        return "runtime"
    if re.fullmatch(r"smc\d+_kernels\.[ch]", name):
        return "kernels"
    if re.fullmatch(r"smc\d+(_describe)?\.[ch]", name):
        return "api"
    return "other"


def rule_of(check_id: str) -> str:
    m = re.fullmatch(r"misra-c2012-(\d+\.\d+)", check_id)
    return m.group(1) if m else f"cppcheck:{check_id}"


def _rule_key(rule: str):
    if rule.startswith("cppcheck:"):
        return (1, 0, 0, rule)
    a, b = rule.split(".")
    return (0, int(a), int(b), "")


def cppcheck_version() -> str:
    if shutil.which(CPPCHECK) is None:
        raise CheckError(f"{CPPCHECK} not found (apt-get install cppcheck)")
    return subprocess.run([CPPCHECK, "--version"], check=False, capture_output=True, text=True).stdout.strip()


def _addon_flag(tmp: Path) -> tuple[str, dict | None]:
    """``--addon=misra``, or (when the installed addon is the one linear_addon.py was written
    for) the same addon run through linear_addon.py, whose rule-8.2 lookup is linear: a JSON
    addon file in ``tmp`` naming the script, ``"ctu": true`` so that cppcheck also runs its
    whole-program phase (rules 2.3-2.5, 5.x, 8.x), and the addon's path in the environment."""
    try:
        addon = addon_path()
    except CheckError:
        return "--addon=misra", None
    if LINEAR.patched_source(addon.read_text()) is None:
        return "--addon=misra", None
    spec = tmp / "misra-linear.json"
    spec.write_text(json.dumps({"script": str(HERE / "linear_addon.py"), "ctu": True}))
    return f"--addon={spec}", {**os.environ, "SMC_MISRA_ADDON": str(addon)}


def run_cppcheck(gen: Path, precision: str) -> list:
    """One cppcheck run over the library in gen; returns the raw findings (dicts)."""
    gen = Path(gen)
    srcs = sorted(p.name for p in gen.glob("*.c") if origin_of(p.name) != "other")
    if len([s for s in srcs if not s.endswith("_describe.c")]) != 3:  # (and smcN_describe.c, when given)
        raise CheckError(f"{gen}: expected smcN.c, smcN_kernels.c, smc_runtime.c [, smcN_describe.c], found {srcs}")
    with tempfile.TemporaryDirectory(prefix="misra-") as tmp:
        addon, env = _addon_flag(Path(tmp))
        cmd = [
            CPPCHECK,
            addon,
            *BASE_FLAGS,
            *PRECISIONS[precision],
            f"--cppcheck-build-dir={tmp}",
            "-I.",
            f"--template={TEMPLATE}",
            "-q",
            *srcs,
        ]
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, cwd=gen, timeout=1800, env=env)
    if proc.returncode != 0:
        raise CheckError(f"cppcheck exit {proc.returncode}: {proc.stderr[-2000:]}")
    out = []
    for line in (proc.stdout + "\n" + proc.stderr).splitlines():
        m = _FINDING.match(line)
        if m:
            out.append(
                {
                    "file": Path(m["file"]).name,
                    "line": int(m["line"]),
                    "id": m["id"],
                    "severity": m["sev"],
                    "message": m["msg"],
                }
            )
        elif not _BENIGN.match(line.strip()) and not line.startswith(" "):
            raise CheckError(f"cppcheck ({gen}, {precision}) wrote a line that is not a finding: {line!r}")
    if any(f["id"] in ("syntaxError", "internalAstError", "cppcheckError", "preprocessorErrorDirective") for f in out):
        raise CheckError(
            f"cppcheck could not analyse {gen}: "
            + "; ".join(f"{f['file']}:{f['line']} {f['id']}" for f in out if "rror" in f["id"])
        )
    return out


def findings(gen: Path, precisions=("float", "double")) -> list:
    """The library's findings over the precisions, deduplicated, with their source lines."""
    gen = Path(gen)
    lines, seen, out = {}, set(), []
    for prec in precisions:
        for f in run_cppcheck(gen, prec):
            if f["id"] in ("misra-config", "unmatchedSuppression"):
                continue
            origin = origin_of(f["file"])
            key = (rule_of(f["id"]), origin, f["file"], f["line"])
            if key in seen:
                continue
            seen.add(key)
            if f["file"] not in lines:
                p = gen / f["file"]
                lines[f["file"]] = p.read_text().splitlines() if p.exists() else []
            src = lines[f["file"]]
            text = src[f["line"] - 1].strip() if 0 < f["line"] <= len(src) else ""
            out.append(Finding(key[0], origin, f["file"], f["line"], text))
    return sorted(out, key=lambda f: (f.origin, f.file, f.line, _rule_key(f.rule)))


# ---------------------------------------------------------------------------------------
# deviations and the known list
# ---------------------------------------------------------------------------------------
def load_deviations(path: Path = DEVIATIONS) -> list:
    devs = tomllib.loads(Path(path).read_text())["deviation"]
    for d in devs:
        missing = [k for k in ("id", "rule", "origin", "file", "reason", "safe") if not d.get(k)]
        if missing or d["origin"] not in ORIGINS:
            raise CheckError(f"{path}: deviation {d.get('id')} lacks {missing} or has a bad origin")
    return devs


def load_known(path: Path = KNOWN) -> dict:
    """{(origin, rule): {"n2": count, ...}} of the to-be-fixed findings."""
    if not Path(path).exists():
        return {}
    return {
        (k["origin"], k["rule"]): {key: v for key, v in k.items() if re.fullmatch(r"n\d+", key)}
        for k in tomllib.loads(Path(path).read_text()).get("known", [])
    }


def covering(f: Finding, devs: list):
    for d in devs:
        if (
            d["rule"] == f.rule
            and d["origin"] == f.origin
            and fnmatch.fnmatch(f.file, d["file"])
            and (not d.get("pattern") or re.search(d["pattern"], f.text))
        ):
            return d
    return None


def classify(found: list, devs: list) -> tuple:
    """(deviated: {id: count}, open: {(origin, rule): count}) of one library's findings."""
    deviated, open_ = {}, {}
    for f in found:
        d = covering(f, devs)
        if d is not None:
            deviated[d["id"]] = deviated.get(d["id"], 0) + 1
        else:
            open_[(f.origin, f.rule)] = open_.get((f.origin, f.rule), 0) + 1
    return deviated, open_


def compare_known(open_by_n: dict, known: dict) -> list:
    """Problems: an open (origin, rule) not in the known list, or a count that differs."""
    problems = []
    for n, open_ in sorted(open_by_n.items()):
        key_n = f"n{n}"
        for (origin, rule), count in sorted(open_.items(), key=lambda kv: (kv[0][0], _rule_key(kv[0][1]))):
            was = known.get((origin, rule), {}).get(key_n)
            if was is None:
                problems.append(
                    f"n={n}: {count} new finding(s) of {rule} in the {origin} code "
                    "(neither a deviation nor on the known list)"
                )
            elif count > was:
                problems.append(f"n={n}: {rule} in the {origin} code: {count} findings, known {was}")
            elif count < was:
                problems.append(
                    f"n={n}: {rule} in the {origin} code: {count} findings, fewer than the known "
                    f"{was}: refresh the list (--update-known)"
                )
        for (origin, rule), counts in sorted(known.items()):
            if counts.get(key_n) and (origin, rule) not in open_:
                problems.append(
                    f"n={n}: {rule} in the {origin} code: fixed (known {counts[key_n]}): "
                    "refresh the list (--update-known)"
                )
    return problems


def write_known(open_by_n: dict, path: Path = KNOWN, keep: dict | None = None) -> None:
    """Rewrite the known list from measured open findings (other n's counts kept)."""
    merged = {k: dict(v) for k, v in (keep or {}).items()}
    for n in open_by_n:
        for counts in merged.values():
            counts.pop(f"n{n}", None)
    for n, open_ in open_by_n.items():
        for key, count in open_.items():
            merged.setdefault(key, {})[f"n{n}"] = count
    lines = [
        "# Findings of tools/misra/check.py that are NOT accepted: known, to be fixed (the API layer",
        "# rendered from templates/, and what derive/codegen could emit differently).  Written by",
        "# `python tools/misra/check.py --update-known`; counts per origin, rule and n (float and",
        "# double together, each finding counted once).  Justified deviations: deviations.toml.",
        "",
    ]
    for (origin, rule), counts in sorted(merged.items(), key=lambda kv: (kv[0][0], _rule_key(kv[0][1]))):
        counts = {k: v for k, v in counts.items() if v}
        if not counts:
            continue
        lines += ["[[known]]", f'origin = "{origin}"', f'rule = "{rule}"']
        lines += [f"{k} = {v}" for k, v in sorted(counts.items(), key=lambda kv: int(kv[0][1:]))]
        lines.append("")
    Path(path).write_text("\n".join(lines))


# ---------------------------------------------------------------------------------------
# the checkers report: which rules the installed addon runs
# ---------------------------------------------------------------------------------------
def addon_path() -> Path:
    """misra.py of the installed cppcheck (next to the binary's data files)."""
    for cand in (
        Path("/usr/lib/x86_64-linux-gnu/cppcheck/addons/misra.py"),
        Path("/usr/share/cppcheck/addons/misra.py"),
        *Path("/usr/lib").glob("*/cppcheck/addons/misra.py"),
    ):
        if cand.exists():
            return cand
    raise CheckError("cppcheck's MISRA addon (addons/misra.py) not found")


def checkers_report() -> str:
    """The rules the installed addon dispatches (its executeCheck calls), one a line."""
    src = addon_path().read_text()
    nums = sorted({int(x) for x in re.findall(r"self\.executeCheck\((\d+),", src)})
    rules = [f"{x // 100}.{x % 100}" for x in nums]
    head = [
        f"# {cppcheck_version()}, addon misra.py (rules dispatched by its executeCheck calls);",
        "# written by `python tools/misra/check.py --write-checkers`; a change shows in review.",
        f"# {len(rules)} rules, no directives",
    ]
    return "\n".join(head + rules) + "\n"


# ---------------------------------------------------------------------------------------
# docs/misra.md's tables
# ---------------------------------------------------------------------------------------
def _md(s: str) -> str:
    return " ".join(s.split()).replace("|", "\\|")


def deviation_table(devs: list) -> str:
    rows = ["| id | rule | where | reason | why safe |", "|---|---|---|---|---|"]
    for d in devs:
        where = f"{d['origin']}: `{d['file']}`" + (f", lines matching `{d['pattern']}`" if d.get("pattern") else "")
        rows.append(f"| {d['id']} | {d['rule']} | {_md(where)} | {_md(d['reason'])} | {_md(d['safe'])} |")
    return "\n".join(rows)


def known_table(known: dict) -> str:
    ns = sorted({int(k[1:]) for v in known.values() for k in v})
    if not ns:
        return "None: every finding of the checked libraries is a deviation listed above."
    rows = ["| origin | rule | " + " | ".join(f"n = {n}" for n in ns) + " |", "|---|---|" + "---|" * len(ns)]
    for (origin, rule), counts in sorted(known.items(), key=lambda kv: (kv[0][0], _rule_key(kv[0][1]))):
        rows.append(f"| {origin} | {rule} | " + " | ".join(str(counts.get(f"n{n}", 0)) for n in ns) + " |")
    tot = " | ".join(str(sum(c.get(f"n{n}", 0) for c in known.values())) for n in ns)
    rows.append(f"| **total** | | {tot} |")
    return "\n".join(rows)


def _replace_block(text: str, name: str, body: str) -> str:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise CheckError(f"{DOC}: markers {begin} / {end} missing")
    return text[: i + len(begin)] + "\n" + body + "\n" + text[j:]


def rendered_doc(doc_text: str, devs: list, known: dict) -> str:
    text = _replace_block(doc_text, "deviations", deviation_table(devs))
    return _replace_block(text, "known", known_table(known))


# ---------------------------------------------------------------------------------------
def generate(n: int, out: Path) -> Path:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [sys.executable, "-m", "derive.cli", "generate", "--n", str(n), "--out", str(out)],
        check=False,
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
    )
    if proc.returncode != 0:
        raise CheckError(f"generate --n {n}: {proc.stderr[-2000:]}")
    return Path(out) / f"n{n}"


def summarise(found: list, devs: list) -> dict:
    by = {}
    for f in found:
        d = covering(f, devs)
        key = f"{f.origin} {f.rule}"
        e = by.setdefault(key, {"origin": f.origin, "rule": f.rule, "count": 0, "deviation": None})
        e["count"] += 1
        e["deviation"] = d["id"] if d else e["deviation"]
    return by


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gen", type=Path, nargs="+", help="library folders (nN/) to check instead of generating")
    ap.add_argument("--n", type=int, nargs="+", default=[2, 6], help="n to generate and check (default 2 6)")
    ap.add_argument("--precision", nargs="+", choices=sorted(PRECISIONS), default=["float", "double"])
    ap.add_argument("--update-known", action="store_true", help="rewrite known.toml from this run")
    ap.add_argument("--write-docs", action="store_true", help="regenerate docs/misra.md's tables and exit")
    ap.add_argument("--write-checkers", action="store_true", help="rewrite checkers.txt and exit")
    ap.add_argument("--json", type=Path, help="write the findings' breakdown here")
    args = ap.parse_args(argv)
    try:
        devs, known = load_deviations(), load_known()
        if args.write_docs:
            DOC.write_text(rendered_doc(DOC.read_text(), devs, known))
            print(f"wrote {DOC}")
            return 0
        if args.write_checkers:
            CHECKERS.write_text(checkers_report())
            print(f"wrote {CHECKERS}")
            return 0
        problems = []
        if checkers_report() != CHECKERS.read_text():
            problems.append(
                f"the addon's checked rules differ from {CHECKERS.relative_to(REPO)} (review, then --write-checkers)"
            )
        if rendered_doc(DOC.read_text(), devs, known) != DOC.read_text():
            problems.append("docs/misra.md's tables differ from deviations.toml / known.toml (--write-docs)")
        print(cppcheck_version() + ", addon misra; --addon=misra " + " ".join(BASE_FLAGS))
        with tempfile.TemporaryDirectory(prefix="misra-gen-") as tmp:
            gens = args.gen or [generate(n, Path(tmp)) for n in args.n]
            open_by_n, report = {}, {}
            for gen in gens:
                n = int(re.fullmatch(r"n(\d+)", Path(gen).name).group(1))
                found = findings(gen, args.precision)
                deviated, open_ = classify(found, devs)
                open_by_n[n] = open_
                report[n] = {
                    "findings": len(found),
                    "deviated": deviated,
                    "open": {f"{o} {r}": c for (o, r), c in open_.items()},
                    "by_rule": summarise(found, devs),
                }
                per = {o: sum(1 for f in found if f.origin == o) for o in ORIGINS}
                print(
                    f"n={n} ({', '.join(args.precision)}): {len(found)} findings "
                    f"(runtime {per['runtime']}, api {per['api']}, kernels {per['kernels']}); "
                    f"under deviations {sum(deviated.values())}, known to-be-fixed {sum(open_.values())}"
                )
                for o in ORIGINS:
                    rules = sorted(((r, c) for (oo, r), c in open_.items() if oo == o), key=lambda rc: -rc[1])
                    if rules:
                        print(f"  {o} to fix: " + ", ".join(f"{r} x{c}" for r, c in rules))
                if deviated:
                    print("  deviations used: " + ", ".join(f"{k} x{v}" for k, v in sorted(deviated.items())))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
        if args.update_known:
            write_known(open_by_n, keep=known)
            print(f"wrote {KNOWN}")
            return 0
        problems += compare_known(open_by_n, known)
    except CheckError as exc:
        print(f"misra: {exc}", file=sys.stderr)
        return 2
    for p in problems:
        print(f"misra: {p}", file=sys.stderr)
    print(
        "misra: OK (every finding is a documented deviation or on the known to-be-fixed list)"
        if not problems
        else f"misra: FAILED ({len(problems)} problem(s))"
    )
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
