"""Worst-case stack of every exported function of a Cortex-M4F build (``make size``).

Sources of the figures:

* the library's own frames: GCC's ``-fstack-usage`` (``.su``, bytes per function, qualifier
  ``static`` required: a ``dynamic`` frame has no bound) and its call graph
  ``-fcallgraph-info=su`` (``.ci``, direct calls after inlining);
* indirect calls (``__indirect_call`` in the ``.ci`` graph, the API calling its kernels through
  pointers): resolved to every function whose address the library takes, read from the objects'
  relocations (a reference to a function that is not a branch relocation), so the bound holds
  whichever pointer is called; an exported function taking a function pointer would let a
  caller hide calls, so the header must declare none (``function_pointer_parameters``);
* functions the library calls but does not define (newlib's ``sinf``, ``memcpy`` ...): their
  frames and calls read from the disassembly of a firmware that links every library function
  (``push``/``vpush``/``stmdb``, ``sub sp``, pre-indexed stores to sp; all of a function's
  allocations summed, which bounds every path through it), their callees from ``bl``/``b``
  targets.  A ``blx``/``bx`` through a register or an ``sp`` adjusted by a register in such a
  function is reported (``problems``) as a call or frame the analysis cannot bound.

A cycle in the combined graph is recursion: no static bound, reported as a problem.  The worst
path of an exported function is the largest sum of frames from it to a leaf.  Calls into the
C library's startup, semihosting or exit never happen from the library and are not followed.
Standard library only.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

INDIRECT = "__indirect_call"
_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
_BRANCH_RELOCS = {
    "R_ARM_THM_CALL",
    "R_ARM_THM_JUMP24",
    "R_ARM_THM_JUMP19",
    "R_ARM_CALL",
    "R_ARM_JUMP24",
    "R_ARM_THM_JUMP11",
    "R_ARM_THM_JUMP8",
}


class StackError(RuntimeError):
    """A tool failed."""


def _run(cmd) -> str:
    proc = subprocess.run([str(c) for c in cmd], check=False, capture_output=True, text=True)
    if proc.returncode != 0:
        raise StackError(f"{' '.join(map(str, cmd))}: exit {proc.returncode}: {proc.stderr[-2000:]}")
    return proc.stdout


def short(title: str) -> str:
    """``file.c:name`` (a static function's node title) -> ``name``."""
    return title.rsplit(":", 1)[-1]


def read_su(su_files) -> dict:
    """{title: (bytes, qualifier)} keyed like the .ci titles (``file.c:name`` for static functions)."""
    out = {}
    for p in su_files:
        for line in Path(p).read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 3:
                loc = parts[0].split(":")
                out[(loc[0], loc[-1])] = (int(parts[1]), parts[2])
    return out


def read_ci(ci_files) -> tuple:
    """(frames {title: bytes or None when not defined here}, edges {title: set}, file {title: source})."""
    frames, edges, files = {}, {}, {}
    for p in ci_files:
        text = Path(p).read_text()
        for title, label in _NODE.findall(text):
            m = re.search(r"(\d+) bytes", label)
            if m:
                frames[title] = int(m.group(1))
                parts = label.split("\\n")
                files[title] = parts[1].rsplit(":", 2)[0] if len(parts) > 1 else ""
            else:
                frames.setdefault(title, None)
        for src, dst in _EDGE.findall(text):
            edges.setdefault(src, set()).add(dst)
    return frames, edges, files


def address_taken(objects, nm: str, objdump: str) -> set:
    """Names of the objects' functions referenced other than by a branch (their address taken)."""
    funcs, taken = set(), set()
    for obj in objects:
        for line in _run([nm, obj]).splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[1] in "tT":
                funcs.add(parts[2])
        for line in _run([objdump, "-r", obj]).splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[1].startswith("R_ARM_") and parts[1] not in _BRANCH_RELOCS:
                taken.add(parts[2].split("+")[0])
    return taken & funcs


def exported(objects, nm: str) -> list:
    """Global functions the objects define."""
    out = set()
    for obj in objects:
        for line in _run([nm, "-g", "--defined-only", obj]).splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[1] == "T":
                out.add(parts[2])
    return sorted(out)


_PUSH = re.compile(r"^(push(?:\.w)?|stmdb(?:\.w)?\s+sp!,|vpush)\s*\{([^}]*)\}")
_SUB_SP = re.compile(r"^(?:sub|subw|sub\.w)\s+sp,\s*(?:sp,\s*)?#(\d+)")
_SUB_SP_REG = re.compile(r"^(?:sub|sub\.w)\s+sp,\s*(?:sp,\s*)?r\d+|^mov\s+sp,\s*r(?!7\b)\d+")
_PRE = re.compile(r"^(?:str|strd|str\.w|vstr|vstmdb)\S*\s+.*\[sp,\s*#-(\d+)\]!")
_CALL = re.compile(r"^(bl|b|b\.w|b\.n)\s+[0-9a-f]+\s+<([^>+]+)>")
_BCOND = re.compile(r"^b(?:eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|hs|lo)(?:\.w|\.n)?\s+[0-9a-f]+\s+<([^>+]+)>")
_INDIRECT = re.compile(r"^(blx\s+r\d+|bx\s+r(?!14\b)\d+)|^(?:ldr|ldr\.w)\s+pc,\s*\[(?!sp\b)|^mov\s+pc,")


def _regs(body: str) -> int:
    n = 0
    for item in body.split(","):
        item = item.strip()
        m = re.fullmatch(r"([rsd])(\d+)-[rsd](\d+)", item)
        n += (
            (int(m.group(3)) - int(m.group(2)) + 1) * (8 if m.group(1) == "d" else 4)
            if m
            else (8 if item.startswith("d") else 4)
            if item
            else 0
        )
    return n


def elf_functions(elf: Path, objdump: str) -> dict:
    """{name: {"bytes": sum of allocations, "calls": set, "indirect": bool, "dynamic": bool}}
    from the disassembly of a linked ELF."""
    out, cur, cur_name = {}, None, None
    for line in _run([objdump, "-d", "--no-show-raw-insn", elf]).splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            cur_name = m.group(1)
            cur = out.setdefault(cur_name, {"bytes": 0, "calls": set(), "indirect": False, "dynamic": False})
            continue
        if cur is None or "\t" not in line:
            continue
        ins = line.split("\t", 1)[1].strip()
        ins = ins.split(";")[0].split("@")[0].strip()
        if m := _PUSH.match(ins):
            cur["bytes"] += _regs(m.group(2))
        elif (m := _SUB_SP.match(ins)) or (m := _PRE.match(ins)):
            cur["bytes"] += int(m.group(1))
        elif _SUB_SP_REG.match(ins):
            cur["dynamic"] = True
        if (m := _CALL.match(ins)) or (m := _BCOND.match(ins)):
            target = m.group(m.lastindex)
            if target != cur_name:
                cur["calls"].add(target)
        elif _INDIRECT.match(ins):
            cur["indirect"] = True
    return out


def analyse(objects, su_files, ci_files, elf: Path, nm: str, objdump: str, roots=None) -> dict:
    """Worst-case stack of each root (default: every exported function); see the module docstring.

    Returns {"functions": {name: {"bytes", "library_bytes", "path"}}, "address_taken": [...],
    "externals": {name: bytes}, "problems": [...]} where ``bytes`` counts every frame on the
    worst path (newlib's included) and ``library_bytes`` the library's own frames of that path."""
    frames, edges, _ = read_ci(ci_files)
    su = read_su(su_files)
    problems = []
    for (src, fn), (b, qual) in sorted(su.items()):
        if qual != "static":
            problems.append(f"{src}:{fn}: frame is {qual} ({b} bytes): no static bound")
    defined = {t for t, b in frames.items() if b is not None}
    by_short = {}
    for t in defined:
        by_short.setdefault(short(t), []).append(t)
    taken_names = address_taken(objects, nm, objdump)
    taken = sorted(t for name in taken_names for t in by_short.get(name, []))
    ext = elf_functions(elf, objdump) if elf is not None else {}
    memo, externals = {}, {}

    def callees(t):
        out = set()
        for c in edges.get(t, ()):
            if c == INDIRECT and not taken:
                problems.append(f"{short(t)}: indirect call, but no function of the library has its address taken")
            out |= set(taken) if c == INDIRECT else {c}
        return sorted(out)

    def visit(t, on_path):
        """(total bytes, library bytes, path) of the deepest path from t."""
        if t in memo:
            return memo[t]
        if t in defined:
            own, lib, kids = frames[t], frames[t], callees(t)
        else:
            name = short(t)
            e = ext.get(name)
            if e is None:
                problems.append(f"{name}: called but neither in the library nor in the linked firmware")
                return 0, 0, [name]
            if e["indirect"]:
                problems.append(f"{name} (C library): calls through a register: not bounded")
            if e["dynamic"]:
                problems.append(f"{name} (C library): adjusts sp by a register: not bounded")
            own, lib, kids = e["bytes"], 0, sorted(e["calls"])
            externals[name] = own
        best = (0, 0, [])
        for c in kids:
            if c in on_path:
                problems.append(f"recursion: {' -> '.join(short(x) for x in on_path)} -> {short(c)}")
                continue
            sub = visit(c, on_path + (c,))
            if sub[0] > best[0] or not best[2]:
                best = sub
        memo[t] = (own + best[0], lib + best[1], [short(t)] + best[2])
        return memo[t]

    names = roots if roots is not None else exported(objects, nm)
    out = {}
    for name in names:
        cands = by_short.get(name, [])
        if not cands:
            problems.append(f"{name}: no call-graph node (not compiled with -fcallgraph-info=su?)")
            continue
        total, lib, path = visit(cands[0], (cands[0],))
        out[name] = {"bytes": total, "library_bytes": lib, "path": path}
    return {
        "functions": out,
        "address_taken": sorted(short(t) for t in taken),
        "externals": dict(sorted(externals.items())),
        "problems": sorted(set(problems)),
    }


def function_pointer_parameters(header: Path) -> list:
    """Prototypes in a header that take a function pointer (a caller could hide calls)."""
    text = re.sub(r"/\*.*?\*/", "", Path(header).read_text(), flags=re.DOTALL)
    return [m.group(0) for m in re.finditer(r"^[^#\n][^;{]*\(\s*\*\s*\w*\s*\)\s*\([^;]*;", text, flags=re.MULTILINE)]
