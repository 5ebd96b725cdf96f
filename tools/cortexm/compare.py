#!/usr/bin/env python3
"""Run the paper's closed loop on the emulated Cortex-M4F and compare it with the host float build.

    python tools/cortexm/compare.py --n 2 --gen build/qemu/gen/n2 --out build/qemu/n2

Builds firmware_main.c for the target (arm-none-eabi-gcc, newlib, mps2_an386.ld) and for the
host (gcc, float; and double, for context), runs the target under QEMU with instruction
counting and the host builds natively, and compares them as fwtools.py's docstring explains
(probes and rows with identical sgn(S) decisions within 16 float ulps of the terms' size).
Writes OUT/target.out, OUT/host_float.out, OUT/host_double.out and OUT/compare.json.
Exit status: 0 match, 1 mismatch, 2 a tool is missing or a build/run failed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools as F  # noqa: E402


def run_case(n: int, gen: Path, out: Path) -> dict:
    """Build, run and compare; returns the comparison plus the target's counts and timings."""
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tb = F.build_target(gen, n, out / "target")
    hf = F.build_host(gen, n, out / "host", "float")
    hd = F.build_host(gen, n, out / "host", "double")
    t_build = time.perf_counter() - t0
    target = F.run_qemu(tb.elf)
    host, double = F.run_host(hf), F.run_host(hd)
    for name, r in (("target", target), ("host_float", host), ("host_double", double)):
        (out / f"{name}.out").write_text(r.text)
    c = F.compare(target, host, double)
    c.update(
        {
            "build_seconds": t_build,
            "qemu_seconds": target.seconds,
            "host_seconds": host.seconds,
            "instructions": target.instructions,
            "instructions_line": target.instructions_line,
            "calibration": target.calibration,
            "stack_painted": target.stack,
            "costs": target.costs,
            "branches": target.branches,
            "elf": str(tb.elf),
            "target_build": tb,
            "hand_target": F.compare_hand(target),
            "hand_host": F.compare_hand(host),
        }
    )
    return c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, required=True, help="number of links")
    ap.add_argument("--gen", type=Path, required=True, help="generated folder smcN/ (…/nN)")
    ap.add_argument("--out", type=Path, required=True, help="build folder")
    args = ap.parse_args(argv)
    missing = F.missing_tools()
    if missing:
        print(
            f"compare: missing tools: {', '.join(missing)} (apt-get install --no-install-recommends "
            "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)",
            file=sys.stderr,
        )
        return 2
    try:
        c = run_case(args.n, args.gen, args.out)
    except F.FirmwareError as exc:
        print(f"compare: {exc}", file=sys.stderr)
        return 2
    print(F.format_comparison(c))
    if c.get("instructions_line"):
        print("  " + c["instructions_line"])
    for name in ("hand_target", "hand_host"):
        h = c.get(name, {})
        worst = max((g["ulps_of_scale"] for g in h.get("groups", {}).values()), default=float("nan"))
        print(
            f"  hand_step (hand_ctrl.c) vs smc{args.n}_step, {name[5:]}: "
            + (f"agree ({worst:.2f} ulp of scale at most)" if h.get("ok") else f"DISAGREE: {h.get('problems')}")
        )
    if c.get("stack_painted"):
        print(f"  stack (painted on the target): {c['stack_painted']}")
    print(
        f"  time: build {c['build_seconds']:.1f} s, QEMU run {c['qemu_seconds']:.1f} s, "
        f"host run {c['host_seconds']:.2f} s"
    )
    c.pop("target_build", None)
    F.dump_json(c, args.out / "compare.json")
    if "closed_loop" not in c:
        return 2
    return 0 if c["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
