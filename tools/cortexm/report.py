#!/usr/bin/env python3
"""Cortex-M4F footprint and cost of the generated library, for several n (``make target-report``).

    python tools/cortexm/report.py --gen-root build/qemu/gen --n 2 6 --out build/qemu

For each n: .text/.data/.bss of the float library cross-compiled for a Cortex-M4F (the three
objects, as ``make size``; and what the linker keeps in the firmware), stack (static: deepest
path of -fcallgraph-info=su frames from smcN_sim_step / smcN_step through the kernels,
newlib's frames excluded; painted: measured on the target around real calls, newlib
included), instructions per call under QEMU's -icount (not cycles), and the comparison with
the host float build (compare.py).  Beside smcN_step: the hand-written controller of
tools/cortexm/c/hand_ctrl.c (closed form at n = 2, recursive Newton-Euler otherwise; built
with the same flags, called in the same firmware on the same inputs and z right after
smcN_step), its instructions per call, the ratio of the means (target at n = 2: <= 1.3x;
reported, not an error), and its agreement with smcN_step (fwtools.compare_hand, on the
target and the host float run: a disagreement is a mismatch).  Prints a table and writes
OUT/report.json.
Exit status: 0 all comparisons match, 1 a mismatch, 2 a tool is missing or a build failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import compare as C  # noqa: E402
import fwtools as F  # noqa: E402

HAND_TARGET = 1.3  # smc2_step / hand-written 2-link step, instructions per call (issue 9)


def one(n: int, gen: Path, out: Path) -> dict:
    c = C.run_case(n, gen, out)
    tb = c.pop("target_build")
    lib = F.sizes(tb.lib_objects)
    linked = F.linked_library_size(tb.elf.parent / "firmware.map", tb.elf.parent / "lib")
    static = F.static_stack(tb.ci_files, n)
    su = F.stack_usage(tb.su_files)
    ins = c["instructions"]
    step, hand = ins.get(f"smc{n}_step", {}), ins.get("hand_step", {})
    ratio = step["mean"] / hand["mean"] if step.get("mean") and hand.get("mean") else None
    return {
        "hand": {
            "source": "tools/cortexm/c/hand_ctrl.c",
            "kind": "closed form" if n == 2 else "RNEA",
            "object": F.sizes([tb.hand_object]),
            "instructions": hand,
            "step_over_hand_mean": ratio,
            "target": HAND_TARGET if n == 2 else None,
            "check_target": c["hand_target"],
            "check_host": c["hand_host"],
        },
        "n": n,
        "library_objects": lib,
        "library_linked": linked,
        "firmware_elf": F.sizes([tb.elf]),
        "stack_static": static,
        "largest_frames": sorted(
            ({"function": k, "bytes": v[0], "kind": v[1]} for k, v in su.items()), key=lambda d: -d["bytes"]
        )[:5],
        "stack_painted": c["stack_painted"],
        "instructions": c["instructions"],
        "costs": c.get("costs", {}),
        "branches": c.get("branches", {}),
        "cost_problems": F.cost_problems(c.get("costs", {}), c.get("branches", {}), n),
        "fma_instructions_in_library": F.fma_instructions(tb.lib_objects),
        "double_helpers_in_library": F.double_helpers(tb.lib_objects),
        "comparison": c,
    }


def table(rows: list) -> str:
    head = (
        "n",
        ".text",
        ".data",
        ".bss",
        "linked .text",
        "stack sim_step static/painted",
        "stack step static/painted",
        "instr step min/mean/max",
        "instr sim_step min/mean/max",
        "probe tau |dev| (ulp)",
        "loop tau |dev| same sgn / all",
        "QEMU s",
    )
    body = []
    for r in rows:
        n, ins, c = r["n"], r["instructions"], r["comparison"]
        st, sm = ins.get(f"smc{n}_step", {}), ins.get(f"smc{n}_sim_step", {})
        pt = c.get("probe", {}).get("tau", {})
        lt = c.get("closed_loop", {}).get("tau", {})
        body.append(
            (
                str(n),
                str(r["library_objects"]["text"]),
                str(r["library_objects"]["data"]),
                str(r["library_objects"]["bss"]),
                str(r["library_linked"]["text"]),
                f"{r['stack_static']['sim_step']['bytes']} / {r['stack_painted'].get(f'smc{n}_sim_step', '?')}",
                f"{r['stack_static']['step']['bytes']} / {r['stack_painted'].get(f'smc{n}_step', '?')}",
                f"{st.get('min', 0):.0f} / {st.get('mean', 0):.0f} / {st.get('max', 0):.0f}",
                f"{sm.get('min', 0):.0f} / {sm.get('mean', 0):.0f} / {sm.get('max', 0):.0f}",
                f"{pt.get('max_deviation', float('nan')):.2e} ({pt.get('ulps_of_scale', float('nan')):.2f})",
                f"{lt.get('max_deviation_same_decisions', float('nan')):.2e} / "
                f"{lt.get('max_deviation', float('nan')):.2e}",
                f"{c.get('qemu_seconds', 0):.1f}",
            )
        )
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = " | ".join(f"{{:>{w}}}" for w in widths)
    lines = [fmt.format(*head), "-+-".join("-" * w for w in widths)] + [fmt.format(*b) for b in body]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gen-root", type=Path, required=True, help="folder holding nN/ generated libraries")
    ap.add_argument("--n", type=int, nargs="+", default=[2, 6])
    ap.add_argument("--out", type=Path, default=Path("build/qemu"))
    args = ap.parse_args(argv)
    missing = F.missing_tools()
    if missing:
        print(f"report: missing tools: {', '.join(missing)}", file=sys.stderr)
        return 2
    rows = []
    try:
        for n in args.n:
            rows.append(one(n, args.gen_root / f"n{n}", args.out / f"n{n}"))
    except F.FirmwareError as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    print("Cortex-M4F (arm-none-eabi-gcc -Os -std=c99, float, fpv4-sp-d16 hard-float) under QEMU mps2-an386")
    print(
        "sizes in bytes (library = smcN.c + smcN_kernels.c + smc_runtime.c objects; linked = kept by "
        "--gc-sections); stack in bytes (static: library frames only; painted: measured, newlib included);"
    )
    print("instructions per call counted with SysTick under -icount shift=10 (instructions, NOT cycles)")
    print(table(rows))
    print(
        "smcN_step against the hand-written step (tools/cortexm/c/hand_ctrl.c, same flags, same firmware, same "
        "inputs and z), instructions per call (mean over the loop):"
    )
    for r in rows:
        h, n = r["hand"], r["n"]
        st, hi = r["instructions"].get(f"smc{n}_step", {}), h["instructions"]
        chk = h["check_target"]
        worst = max((g["ulps_of_scale"] for g in chk.get("groups", {}).values()), default=float("nan"))
        ratio = h["step_over_hand_mean"]
        line = (
            f"  n={n}: smc{n}_step {st.get('mean', 0):.0f}, hand_step ({h['kind']}) {hi.get('mean', 0):.0f} "
            f"(min {hi.get('min', 0):.0f}, max {hi.get('max', 0):.0f}): " + (f"{ratio:.2f}x" if ratio else "ratio n/a")
        )
        if h["target"] and ratio:
            line += f" (target <= {h['target']}x: {'met' if ratio <= h['target'] else 'NOT met'})"
        line += (
            f"; hand_ctrl.o (setup + step) .text {h['object']['text']} B; agrees with smc{n}_step to "
            f"{worst:.2f} ulp of scale "
            f"(bound {F.ULPS}) on target and host: "
            f"{'yes' if chk.get('ok') and h['check_host'].get('ok') else 'NO'}"
        )
        print(line)
        for name, cc in (("target", chk), ("host float", h["check_host"])):
            for prob in cc.get("problems", []):
                print(f"  n={n}: MISMATCH hand_step vs smc{n}_step ({name}): {prob}")
    for r in rows:
        s = r["stack_static"]["sim_step"]
        print(
            f"n={r['n']}: deepest static path {' -> '.join(s['path'])}; not counted: {', '.join(s['externals'])}; "
            f"FMA instructions in the library: {r['fma_instructions_in_library']}; "
            f"soft-double helpers: {r['double_helpers_in_library'] or 'none'}"
        )
        if not r["comparison"].get("ok"):
            print(f"n={r['n']}: MISMATCH: {r['comparison'].get('problems')}")
    print(
        "instructions per call under QEMU (-icount; instructions, NOT cycles: QEMU models no pipeline, "
        "flash wait states or FPU latency), setup and step of each law and reading over inputs that "
        "take every branch (torque saturation, anti-windup clipping, freeze on saturation, the error "
        "returns), and the dynamics functions; max = the worst case over those inputs:"
    )
    for r in rows:
        print(f" n={r['n']}:")
        print(F.format_costs(r["costs"], r["branches"]))
        for prob in r["cost_problems"]:
            print(f"  n={r['n']}: COST CAMPAIGN INCOMPLETE: {prob}")
    F.dump_json({"rows": rows}, args.out / "report.json")
    print(f"wrote {args.out / 'report.json'}")
    return (
        0
        if all(
            r["comparison"].get("ok")
            and r["hand"]["check_target"].get("ok")
            and r["hand"]["check_host"].get("ok")
            and not r["cost_problems"]
            for r in rows
        )
        else 1
    )


if __name__ == "__main__":
    sys.exit(main())
