"""Worst-case stack analysis (tools/cortexm/stack.py, printed by ``make size``).

On hand-made C files with a known call graph the analysis must return the sum of GCC's own
frames along the deepest path, follow a call through a function pointer to the largest
address-taken function, count newlib's frames, and refuse recursion and dynamic frames.  On
the generated library (every law compiled in) every exported API function gets a figure that
equals the sum of the frames on its reported path, and nothing is unbounded; those figures are
the ones recorded for generated/n2's C (derive/codegen/stack_record.json, ``make stack-record``)
and printed in its README, so a change of the code or the compiler that moves them fails here
until it is recorded again.  The record's key ignores the generator's input hash but no byte
of the code.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools" / "cortexm"))

import fwtools as F
import stack as S

from derive.codegen import stack_record

GRAPH_C = r"""
typedef int (*fp)(int);
int chain_c(int x);
__attribute__((noinline)) int chain_c(int x) { volatile int b[8]; b[x & 7] = x; return b[(x + 1) & 7]; }
__attribute__((noinline)) int chain_b(int x) { volatile int b[16]; b[x & 15] = chain_c(x); return b[3]; }
__attribute__((noinline)) int shallow(int x) { volatile int b[2]; b[x & 1] = x; return b[0]; }
__attribute__((noinline)) static int big(int x) { volatile int b[40]; b[x % 40] = x; return b[1]; }
__attribute__((noinline)) static int small(int x) { return x * 3; }
static const fp table[2] = { big, small };
__attribute__((noinline)) int chain_a(int x) { volatile int b[4]; b[0] = chain_b(x) + shallow(x); return b[0]; }
__attribute__((noinline)) int through_pointer(int x) { volatile int b[2]; b[0] = table[x & 1](x); return b[0]; }
__attribute__((noinline)) float uses_libm(float x) { volatile float b[3]; b[0] = __builtin_sinf(x); return b[0]; }
int main(void) { return chain_a(3) + through_pointer(1) + (int)uses_libm(1.0f); }
"""

RECURSIVE_C = r"""
int odd(int x);
__attribute__((noinline)) int even(int x) { volatile int b[4]; b[0] = x; return x == 0 ? 1 : odd(b[0] - 1); }
__attribute__((noinline)) int odd(int x) { return x == 0 ? 0 : even(x - 1); }
__attribute__((noinline)) int vla(int n) { volatile int b[n]; b[0] = n; return b[0]; }
int main(void) { return even(7) + vla(3); }
"""


def _build(tmp: Path, source: str) -> tuple:
    tmp.mkdir(parents=True, exist_ok=True)
    src = tmp / "t.c"
    src.write_text(source)
    obj = tmp / "t.o"
    subprocess.run(
        [F.ARM_CC, *F.ARM_FLAGS, "-fstack-usage", "-fcallgraph-info=su", "-c", src, "-o", obj],
        check=True,
        capture_output=True,
    )
    elf = tmp / "t.elf"
    subprocess.run(
        [F.ARM_CC, *F.ARM_CPU, obj, "--specs=nosys.specs", "-lm", "-o", elf], check=True, capture_output=True
    )
    frames = {fn: b for (_, fn), (b, _) in S.read_su([tmp / "t.su"]).items()}
    return obj, elf, frames


def _analyse(obj: Path, elf: Path, roots=None) -> dict:
    return S.analyse(
        [obj], [obj.with_suffix(".su")], [obj.with_suffix(".ci")], elf, F.ARM_NM, F.ARM_OBJDUMP, roots=roots
    )


def test_known_call_graph(tmp_path):
    obj, elf, su = _build(tmp_path, GRAPH_C)
    r = _analyse(obj, elf, roots=["chain_a", "chain_b", "shallow", "through_pointer", "uses_libm"])
    assert r["problems"] == []
    fns = r["functions"]
    # the frames GCC gives differ in size, so the deepest path is the heaviest, not the first
    assert su["chain_b"] + su["chain_c"] > su["shallow"]
    assert fns["chain_a"]["bytes"] == su["chain_a"] + su["chain_b"] + su["chain_c"]
    assert fns["chain_a"]["path"] == ["chain_a", "chain_b", "chain_c"]
    assert fns["chain_b"]["bytes"] == su["chain_b"] + su["chain_c"]
    assert fns["shallow"]["bytes"] == su["shallow"]
    # the call through the table reaches the larger of the two address-taken functions
    assert set(r["address_taken"]) == {"big", "small"}
    assert su["big"] > su["small"]
    assert fns["through_pointer"]["bytes"] == su["through_pointer"] + su["big"]
    # newlib's sinf is counted from the disassembly, beyond the library's own frame
    lib = fns["uses_libm"]
    assert lib["library_bytes"] == su["uses_libm"]
    assert lib["path"][:2] == ["uses_libm", "sinf"]
    ext = r["externals"]
    assert ext["sinf"] > 0
    assert lib["bytes"] == su["uses_libm"] + sum(ext[f] for f in lib["path"][1:])


def test_recursion_and_dynamic_frames_are_refused(tmp_path):
    obj, elf, _ = _build(tmp_path, RECURSIVE_C)
    r = _analyse(obj, elf, roots=["even", "vla"])
    assert any(p.startswith("recursion:") and "even" in p and "odd" in p for p in r["problems"])
    assert any("vla" in p and "dynamic" in p for p in r["problems"])


def test_generated_library_bounds(tmp_path):
    gen = REPO / "generated" / "n2"
    objs = F.compile_library(gen, 2, tmp_path)
    r = F.worst_stack(gen, 2, objs, tmp_path)
    assert r["problems"] == []
    fns = r["functions"]
    su = {fn: b for (_, fn), (b, _) in S.read_su([o.with_suffix(".su") for o in objs]).items()}
    api = ("setup", "step", "update", "reset", "sim_step", "forward_dynamics", "inverse_dynamics", "regressor")
    for name in api:
        f = fns[f"smc2_{name}"]
        # the figure is the sum of the frames on the reported path (library from .su, newlib from the ELF)
        # (.su names GCC's clones f.constprop.isra where the call graph says f.constprop.0.isra.0)
        frames = [su.get(re.sub(r"\.\d+", "", p), r["externals"].get(p, -(10**6))) for p in f["path"]]
        assert f["bytes"] == sum(frames), name
        assert f["bytes"] >= f["library_bytes"] >= su[f"smc2_{name}"] > 0 or name == "reset"
    # the step evaluates sin/cos: newlib's argument reduction is on its worst path
    assert fns["smc2_step"]["bytes"] > fns["smc2_step"]["library_bytes"]
    assert fns["smc2_sim_step"]["bytes"] > fns["smc2_step"]["bytes"]
    # the figures printed last (make stack-record N=2): recorded for this C and in the README
    entry = stack_record.load().get(stack_record.digest_of_folder(gen))
    assert entry is not None, "no stack figure recorded for generated/n2's C: run make stack-record N=2"
    exported = {k: v["bytes"] for k, v in fns.items() if k in entry["functions"]}
    assert exported == entry["functions"]
    assert set(entry["functions"]) >= {f"smc2_{name}" for name in api}
    readme = (gen / "README.md").read_text()
    assert entry["toolchain"] in readme
    for k, v in entry["functions"].items():
        assert f"  - `{k}` {v}\n" in readme, k


def test_stack_record_key():
    """The record's key changes with any byte of the C, not with the generator's input hash."""
    files = {"smc2.c": "/* inputs sha256 " + "a" * 64 + " */\nint x;\n", "smc2.h": "int y;\n", "README.md": "r"}
    key = stack_record.digest(files)
    assert stack_record.digest({**files, "smc2.c": files["smc2.c"].replace("a" * 64, "b" * 64)}) == key
    assert stack_record.digest({**files, "README.md": "other"}) == key
    assert stack_record.digest({**files, "smc2.c": files["smc2.c"].replace("int x", "int z")}) != key
    assert stack_record.digest({**files, "smc2.h": "int y ;\n"}) != key


@pytest.mark.parametrize("header, hidden", [("int f(int (*cb)(int), int x);", 1), ("int f(int x);", 0)])
def test_function_pointer_parameters(tmp_path, header, hidden):
    h = tmp_path / "x.h"
    h.write_text("/* int g(void (*p)(void)); in a comment */\n" + header + "\n")
    assert len(S.function_pointer_parameters(h)) == hidden
