#!/usr/bin/env python3
"""Cortex-M4F instructions per call of the generated super-twisting and adaptive steps beside the
hand-written ones (tools/cortexm/c/hand_laws.c), n = 2, the paper's arm (docs/laws.md).

    python tools/cortexm/laws_count.py --gen generated/n2 --out build/qemu/laws

Cross-compiles the float library and ``laws_count_main.c`` with the firmware's flags
(``fwtools``), runs it under QEMU (``-icount shift=10``: the counts are instructions, not
cycles), and prints the mean instructions per call of ``smcN_step`` (law SMC_LAW_STA),
``hl_sta_step``, ``smcN_adaptive_step`` and ``hl_adaptive_step``, their ratios, and the largest
difference between the hand-written and the generated results (float, the same inputs).
Writes OUT/laws.json.  Exit status 1 when the results differ by more than 1e-4 of the torque
scale, 2 when a tool is missing or a build or run fails.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools as F


def measure(gen: Path, out: Path) -> dict:
    """Build, run and parse (module docstring)."""
    gen, out = Path(gen), Path(out)
    objs = F.compile_library(gen, 2, out)
    flags = F._target_flags(gen, 2)
    fw = []
    for src in (F.HERE / "laws_count_main.c", F.HERE / "startup.c", F.HERE / "hand_laws.c"):
        obj = out / (src.stem + ".o")
        F._check(F._run([F.ARM_CC, *flags, "-c", src, "-o", obj]), f"cross-compile {src.name}")
        fw.append(obj)
    elf = out / "laws_count.elf"
    F._check(F._run([F.ARM_CC, *F.ARM_CPU, *fw, *objs, *F.LINK, "-lm", "-o", elf]), "link")
    proc = F._run(["timeout", str(F.QEMU_TIMEOUT), F.QEMU, *F.QEMU_ARGS, "-kernel", elf], timeout=F.QEMU_TIMEOUT + 30)
    res: dict = {}
    for line in proc.stdout.splitlines():
        head, _, rest = line.partition(",")
        if head in ("dev", "instructions"):
            res[head] = {k: float(v) for k, v in (kv.split("=") for kv in rest.split(","))}
        elif head == "error":
            raise F.FirmwareError(line)
    if "instructions" not in res:
        raise F.FirmwareError(f"no counts in the output (exit {proc.returncode}): {proc.stdout[-2000:]}")
    ins = res["instructions"]
    res["ratio"] = {"sta": ins["gen_sta"] / ins["hand_sta"], "adaptive": ins["gen_adaptive"] / ins["hand_adaptive"]}
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gen", default="generated/n2")
    ap.add_argument("--out", default="build/qemu/laws")
    args = ap.parse_args(argv)
    missing = F.missing_tools()
    if missing:
        print(f"laws_count: missing tools: {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        res = measure(Path(args.gen), Path(args.out))
    except F.FirmwareError as exc:
        print(f"laws_count: {exc}", file=sys.stderr)
        return 2
    ins, r, d = res["instructions"], res["ratio"], res["dev"]
    print(
        f"super-twisting: smc2_step {ins['gen_sta']:.0f} instructions, hand-written {ins['hand_sta']:.0f} "
        f"(ratio {r['sta']:.3f})"
    )
    print(
        f"adaptive:       smc2_adaptive_step {ins['gen_adaptive']:.0f}, hand-written {ins['hand_adaptive']:.0f} "
        f"(ratio {r['adaptive']:.3f})"
    )
    print(
        f"hand vs generated (float): |tau| {d['sta_tau']:.3g} / {d['ad_tau']:.3g} of scale {d['tau_scale']:.3g}, "
        f"|z| {d['sta_z']:.3g}, |theta| {d['ad_theta']:.3g}"
    )
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "laws.json").write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
    ok = max(d["sta_tau"], d["ad_tau"]) <= 1e-4 * d["tau_scale"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
