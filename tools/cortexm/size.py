#!/usr/bin/env python3
"""Cortex-M4F code and data size of one generated library (``make size N=2``).

    python tools/cortexm/size.py --gen build/size/gen/n2 --n 2 --out build/size/n2

Cross-compiles the float library (``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
-mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os -std=c99 -ffunction-sections -fdata-sections``) and
prints .text/.data/.bss of

* the library objects (``smcN.c``, ``smcN_kernels.c``, ``smc_runtime.c``, ``smcN_describe.c``):
  everything compiled in, every law and switching reading, the simulator and the
  self-description included;
* minimal firmwares linked with ``--gc-sections`` (``size_main.c``): one calling
  ``smcN_setup`` + ``smcN_step`` (a controller), one also calling ``smcN_sim_step``, and where
  the library has the estimator one calling ``smcN_estimator_setup`` + ``smcN_estimate``
  besides setup + step (encoder-only sensing); for each
  the library's share that the linker kept and the whole ELF with newlib and libm;
* for comparison, the same firmware calling the hand-written ``hand_setup`` + ``hand_step`` of
  ``tools/cortexm/c/hand_ctrl.c`` instead (closed form at n = 2, recursive Newton-Euler
  otherwise; the same law and checks; compiled with the same flags).

Where the library has the estimator and ``qemu-system-arm`` is installed, it also runs the QEMU
firmware of ``make qemu`` (the paper case, ``tools/cortexm/c/firmware_main.c``, which calls
``smcN_estimate`` with the default params beside ``smcN_step`` at every sample) and prints the
instructions per call (-icount; instructions, not cycles) of the step, the estimate and both,
with the ratio (estimate + step) / step (issue 20's target: <= 1.5x).

With ``--record`` it measures only the worst-case stack of the exported API functions and
records it for exactly this C in ``derive/codegen/stack_record.json`` (``make stack-record``),
where a later generation of the same C finds it and prints it in its README; the cross test
``tests/test_stack.py`` recomputes generated/n2's figure and compares it with that record.

The step-only firmware must link no simulation kernel (``smcN_k_sim_*``): exit status 1 if it
does.  Exit status 2 when a tool is missing or a build fails.  Writes OUT/size.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import fwtools as F  # noqa: E402

from derive.codegen import stack_record  # noqa: E402


def toolchain() -> str:
    """The compiler and flags the stack figures hold for (printed beside them in the README)."""
    version = F._run([F.ARM_CC, "-dumpversion"]).stdout.strip()
    return f"{Path(F.ARM_CC).name} {version}, -Os, float"


def api_stack(gen: Path, n: int, out: Path) -> tuple:
    """(worst-case stack in bytes of every exported API function, problems) of the library."""
    objs = F.compile_library(gen, n, out)
    st = F.worst_stack(gen, n, objs, out)
    fns = {
        k: v["bytes"]
        for k, v in st["functions"].items()
        if k.startswith(f"smc{n}_") and not k.startswith((f"smc{n}_k_", f"smc{n}_kernels_"))
    }
    return fns, st["problems"]


#: (estimate + step) / step, instructions per call on the Cortex-M4F (issue 20)
ESTIMATE_TARGET = 1.5


def instructions(gen: Path, n: int, out: Path) -> dict:
    """Instructions per call of smcN_step and smcN_estimate under QEMU (the firmware of
    ``make qemu``); {} without qemu-system-arm or without the estimator."""
    if F.missing_tools((F.QEMU,)) or "estimator_setup" not in (Path(gen) / f"smc{n}.h").read_text():
        return {}
    tb = F.build_target(gen, n, out / "qemu")
    run = F.run_qemu(tb.elf)
    ins = run.instructions
    step, est = ins.get(f"smc{n}_step", {}), ins.get(f"smc{n}_estimate", {})
    if not step.get("mean") or not est.get("mean"):
        raise F.FirmwareError(f"the QEMU run gave no instruction counts of smc{n}_step / smc{n}_estimate")
    return {
        "step": step,
        "estimate": est,
        "both_mean": step["mean"] + est["mean"],
        "ratio": (step["mean"] + est["mean"]) / step["mean"],
        "target": ESTIMATE_TARGET,
    }


def instruction_lines(r: dict) -> list:
    """The instruction counts of measure()'s result as lines (none without them)."""
    ins, n = r.get("instructions"), r["n"]
    if not ins:
        return []
    st, es = ins["step"], ins["estimate"]
    return [
        "instructions per call on the Cortex-M4F (QEMU -icount, the paper case of make qemu; instructions, "
        "not cycles), min / mean / max:",
        f"  smc{n}_step      {st['min']:.0f} / {st['mean']:.1f} / {st['max']:.0f}",
        f"  smc{n}_estimate  {es['min']:.0f} / {es['mean']:.1f} / {es['max']:.0f}  (default params)",
        f"  estimate + step {ins['both_mean']:.1f} = {ins['ratio']:.2f}x the step alone "
        f"(target <= {ins['target']}x: {'met' if ins['ratio'] <= ins['target'] else 'NOT met'})",
    ]


def measure(gen: Path, n: int, out: Path) -> dict:
    """Sizes of the library objects and of the two linked firmwares (see the module docstring)."""
    objs = F.compile_library(gen, n, out)
    return {
        "instructions": instructions(gen, n, out),
        "n": n,
        "objects": F.sizes(objs),
        "step": F.link_size_firmware(gen, n, objs, out, with_sim=False),
        "step_sim": F.link_size_firmware(gen, n, objs, out, with_sim=True),
        **(
            {"step_est": F.link_size_firmware(gen, n, objs, out, with_sim=False, with_estimator=True)}
            if "estimator_setup" in (Path(gen) / f"smc{n}.h").read_text()
            else {}
        ),
        "hand": F.link_size_hand(gen, n, out),
        "stack_worst": F.worst_stack(gen, n, objs, out),
    }


def table(r: dict) -> str:
    n = r["n"]
    rows = [(f"library objects (smc{n}.c, smc{n}_kernels.c, smc_runtime.c, smc{n}_describe.c)", r["objects"])]
    for key, what in (
        ("step", f"smc{n}_setup + smc{n}_step"),
        ("step_sim", f"+ smc{n}_sim_step"),
        ("step_est", f"setup + step + smc{n}_estimator_setup + smc{n}_estimate"),
    ):
        if key not in r:
            continue
        rows.append((f"firmware {what}: library part kept", r[key]["library"]))
        rows.append((f"firmware {what}: whole ELF (newlib, libm)", r[key]["elf"]))
    if "hand" in r:
        rows.append((f"hand-written hand_setup + hand_step ({r['hand']['kind']}): kept", r["hand"]["library"]))
        rows.append(("hand-written firmware: whole ELF (newlib, libm)", r["hand"]["elf"]))
    w = max(len(x[0]) for x in rows)
    lines = [f"{'':<{w}}  {'.text':>7}  {'.data':>6}  {'.bss':>6}"]
    lines += [f"{name:<{w}}  {s['text']:>7}  {s['data']:>6}  {s['bss']:>6}" for name, s in rows]
    return "\n".join(lines)


def stack_table(r: dict) -> str:
    """Worst-case stack of the exported API functions (kernels: the deepest one)."""
    n, st = r["n"], r["stack_worst"]
    fns = st["functions"]
    api = [k for k in fns if not k.startswith(f"smc{n}_k_") and not k.startswith(f"smc{n}_kernels_")]
    kern = [k for k in fns if k not in api]
    lines = [
        f"worst-case stack (bytes; library frames from -fstack-usage, newlib's from the disassembly; "
        f"indirect calls -> all {len(st['address_taken'])} address-taken functions):"
    ]
    w = max((len(k) for k in api), default=10)
    for k in sorted(api, key=lambda k: -fns[k]["bytes"]):
        f = fns[k]
        lines.append(f"  {k:<{w}}  {f['bytes']:>6}  (library {f['library_bytes']:>5})  {' -> '.join(f['path'])}")
    if kern:
        k = max(kern, key=lambda k: fns[k]["bytes"])
        lines.append(
            f"  deepest of {len(kern)} kernel entry points: {k} {fns[k]['bytes']} (library {fns[k]['library_bytes']})"
        )
    lines.append("  recursion / unbounded frames / hidden calls: " + ("; ".join(st["problems"]) or "none"))
    return "\n".join(lines)


def summary(paths) -> str:
    """One line per size.json: the library share of the setup + step firmware."""
    import json

    lines = [
        "Cortex-M4F float -Os --gc-sections, firmware calling setup + step: library .text "
        "(code + read-only data; newlib and libm not counted); beside it the hand-written "
        "hand_setup + hand_step (tools/cortexm/c/hand_ctrl.c) linked the same way"
    ]
    for path in paths:
        r = json.loads(Path(path).read_text())
        lib = r["step"]["library"]
        line = (
            f"  n = {r['n']:>2}: {lib['text']:>7,} B .text, {lib['data']} B .data, {lib['bss']} B .bss; "
            f"kernels {', '.join(r['step']['kernels'])}"
        )
        if "hand" in r:
            h = r["hand"]["library"]
            line += (
                f"; hand-written ({r['hand']['kind']}) {h['text']:,} B .text, {h['data']} B .data, "
                f"{h['bss']} B .bss: generated/hand {lib['text'] / h['text']:.1f}x"
            )
        if "step_est" in r:
            e = r["step_est"]["library"]
            line += f"; with the estimator {e['text']:,} B .text (+{e['text'] - lib['text']:,} B)"
        ins = r.get("instructions")
        if ins:
            line += (
                f"; instructions step {ins['step']['mean']:.0f}, estimate {ins['estimate']['mean']:.0f}, "
                f"both {ins['ratio']:.2f}x the step"
            )
        st = r.get("stack_worst", {}).get("functions", {})
        if st:
            n = r["n"]
            line += "; worst stack " + ", ".join(
                f"{k.replace(f'smc{n}_', '')} {st[k]['bytes']} B"
                for k in (f"smc{n}_setup", f"smc{n}_step", f"smc{n}_sim_step")
                if k in st
            )
        lines.append(line)
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gen", type=Path, help="a generated library folder (holding smcN.h)")
    ap.add_argument("--n", type=int)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--summary", nargs="+", type=Path, help="print the size.json files' setup + step lines")
    ap.add_argument("--record", action="store_true", help="record the API's worst-case stack (stack_record.json)")
    args = ap.parse_args(argv)
    if args.summary:
        print(summary(args.summary))
        return 0
    if args.gen is None or args.n is None or args.out is None:
        ap.error("--gen, --n and --out are required (or --summary)")
    missing = F.missing_tools((F.ARM_CC, F.ARM_SIZE, F.ARM_NM))
    if missing:
        print(
            f"make size: missing tools: {', '.join(missing)} (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi)",
            file=sys.stderr,
        )
        return 2
    if args.record:
        try:
            fns, problems = api_stack(args.gen, args.n, args.out)
        except F.FirmwareError as exc:
            print(f"make stack-record: {exc}", file=sys.stderr)
            return 2
        if problems:
            print(f"make stack-record: no static stack bound: {'; '.join(problems)}", file=sys.stderr)
            return 1
        key = stack_record.record(args.gen, args.n, fns, toolchain())
        print(", ".join(f"{k} {v} B" for k, v in sorted(fns.items())))
        print(f"recorded for the C of {args.gen} (digest {key[:12]}) in {stack_record.RECORD}")
        return 0
    try:
        r = measure(args.gen, args.n, args.out)
    except F.FirmwareError as exc:
        print(f"make size: {exc}", file=sys.stderr)
        return 2
    n = args.n
    print(f"Cortex-M4F, float: {' '.join(F.ARM_FLAGS)}; sizes in bytes (.text = code + read-only data)")
    print(table(r))
    sim = [k for k in r["step"]["kernels"] if k.startswith(f"smc{n}_k_sim_")]
    print(f"kernels linked by setup + step: {', '.join(r['step']['kernels'])}")
    print(stack_table(r))
    for line in instruction_lines(r):
        print(line)
    F.dump_json(r, args.out / "size.json")
    print(f"wrote {args.out / 'size.json'}")
    if sim:
        print(f"make size: the step-only firmware links simulation kernels: {', '.join(sim)}", file=sys.stderr)
        return 1
    if r["stack_worst"]["problems"]:
        print(f"make size: no static stack bound: {'; '.join(r['stack_worst']['problems'])}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
