"""MISRA C:2012 harness (tools/misra/check.py, ``make misra``).

* The committed library (generated/n2, every law, float and double) has no finding outside the
  justified deviations and the known to-be-fixed list, with the known counts exact; the
  hand-written runtime source has no finding at all and its header only the deviated ones.
* A fresh n = 6 generation passes the same gate (``slow``: about 55 s of CPU on top of the
  30 s of the n = 2 gate, more than this file's budget).
* The classifier on a planted library: a new violation in the API layer is reported, one
  in CasADi's kernels of a deviated rule is covered, and cppcheck lines that are not findings
  are refused.
* docs/misra.md's tables are those rendered from deviations.toml / known.toml, and the
  addon's checked rules are those of tools/misra/checkers.txt.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools" / "misra"))

import check as M


@pytest.fixture(scope="module")
def n2_findings():
    return M.findings(REPO / "generated" / "n2")


def test_docs_and_checkers_report_agree():
    devs, known = M.load_deviations(), M.load_known()
    assert M.rendered_doc(M.DOC.read_text(), devs, known) == M.DOC.read_text()
    assert M.checkers_report() == M.CHECKERS.read_text()
    # the deviation ids are unique and every one is used by the committed library
    ids = [d["id"] for d in devs]
    assert len(ids) == len(set(ids))


def test_generated_n2_gate(n2_findings):
    devs, known = M.load_deviations(), M.load_known()
    deviated, open_ = M.classify(n2_findings, devs)
    assert M.compare_known({2: open_}, known) == []
    assert set(deviated) == {d["id"] for d in devs}  # no deviation is stale
    assert sum(deviated.values()) + sum(open_.values()) == len(n2_findings)
    assert not any(o == "runtime" for o, _ in open_)  # the runtime is never on the to-fix list


def test_runtime_source_clean(n2_findings):
    rt = [f for f in n2_findings if f.origin == "runtime"]
    assert [f for f in rt if f.file == "smc_runtime.c"] == []
    devs = M.load_deviations()
    assert rt and all(M.covering(f, devs)["id"].startswith("R") for f in rt)


@pytest.mark.slow
def test_fresh_n6_gate(smc):
    gen = smc.gen(6)
    found = M.findings(gen)
    _, open_ = M.classify(found, M.load_deviations())
    assert M.compare_known({6: open_}, M.load_known()) == []


API_C = """#include "smc_runtime.h"
int smc2_planted(int x);
int smc2_planted(int x)
{
    int y = x;
    if (y > 3) {
        goto out;
    }
    y = y + 1;
out:
    return y;
}
"""

KERNELS_C = """#include "smc_runtime.h"
int smc2_k_planted(int i);
int smc2_k_planted(int i)
{
    if (i > 0) {
        return 1;
    }
    return 0;
}
"""


def _planted(tmp_path: Path, api_c: str, kernels_c: str) -> Path:
    """A library folder n2/: the runtime as it ships, smc2.c and smc2_kernels.c as given."""
    gen = tmp_path / "n2"
    gen.mkdir()
    for f in ("smc_runtime.c", "smc_runtime.h"):
        shutil.copy(REPO / "runtime_c" / f, gen / f)
    (gen / "smc2.c").write_text(api_c)
    (gen / "smc2_kernels.c").write_text(kernels_c)
    return gen


def test_classifier_on_planted_library(tmp_path):
    gen = _planted(tmp_path, API_C, KERNELS_C)
    found = M.findings(gen, ("float",))
    devs = M.load_deviations()
    api = {(f.rule, f.line) for f in found if f.origin == "api"}
    assert ("15.1", 7) in api  # goto
    kern = [f for f in found if f.origin == "kernels" and f.rule == "15.5"]
    assert kern and all(M.covering(f, devs)["id"] == "K1" for f in kern)
    # the runtime source as it is in runtime_c/: no finding (its header's unused-macro findings
    # depend on what the rest of a library uses: judged on generated/n2 above)
    assert not [f for f in found if f.file == "smc_runtime.c"]
    _, open_ = M.classify(found, devs)
    problems = M.compare_known({2: open_}, {})
    assert any("15.1 in the api code" in p for p in problems)
    assert not any("kernels" in p and "15.5" in p for p in problems)
    # a ratchet: a known count above the measured one is a problem too
    assert M.compare_known({2: {("api", "15.1"): 1}}, {("api", "15.1"): {"n2": 2}})
    assert M.compare_known({2: {("api", "15.1"): 1}}, {("api", "15.1"): {"n2": 1}}) == []


def test_unreadable_output_is_refused(monkeypatch, tmp_path):
    gen = _planted(tmp_path, '#include "smc_runtime.h"\n', '#include "smc_runtime.h"\n')
    real = M.subprocess.run

    def fake(cmd, **kw):
        proc = real(cmd, **kw)
        proc.stderr += "misra.py: Traceback (most recent call last)\n"
        return proc

    monkeypatch.setattr(M.subprocess, "run", fake)
    with pytest.raises(M.CheckError, match="not a finding"):
        M.run_cppcheck(gen, "float")


POINTERS_C = """#include "smc_runtime.h"
int smc2_planted(int x);
static int twice(int v);
static int twice(int v)
{
    return 2 * v;
}
int smc2_planted(int x)
{
    int (*named)(int v) = &twice;
    int (*bare)() = 0;
    int y = named(x);
    if (bare != 0) {
        y = 0;
    }
    return y;
}
"""


def test_linear_addon_reports_what_the_addon_reports(monkeypatch, tmp_path):
    """tools/misra/linear_addon.py (rule 8.2's lookup made linear) is the route the gate takes
    here, and it gives the shipped addon's findings line for line, rule 8.2's among them."""
    assert M._addon_flag(tmp_path)[0] != "--addon=misra"  # the installed addon is the one it patches
    gen = _planted(tmp_path, POINTERS_C, KERNELS_C)
    fast = M.run_cppcheck(gen, "float")
    monkeypatch.setattr(M, "_addon_flag", lambda tmp: ("--addon=misra", None))
    shipped = M.run_cppcheck(gen, "float")
    assert fast == shipped
    assert ("smc2.c", 11) in {(f["file"], f["line"]) for f in fast if f["id"] == "misra-c2012-8.2"}
    # the whole-program phase ran too: the runtime header's unused macros and types (2.3, 2.5)
    assert {"misra-c2012-2.3", "misra-c2012-2.5"} <= {f["id"] for f in fast}
