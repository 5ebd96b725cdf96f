#!/usr/bin/env python
"""How the emitted C grows with n: generation time, kernel lines and compile time.

For n = 2, 6, 12, 20, 30 (default; ``--n`` picks others) it generates the default library
(all laws and readings, ``default_robot(n)``) into ``build/bench/growth/gen/nN/`` (never
into ``generated/``) and prints, per n:

* generation time: plan + render + write, cold (the derivation caches are cleared first);
* the emitted kernel C: lines and bytes of ``smcN_kernels.c`` + ``smcN_kernels.h``, and
  lines per link;
* ``gcc -O2 -std=c99 -c smcN_kernels.c`` time (median of 3 for n <= 6, one run above) and
  the object's size;
* ns per call of two kernels the growth is about, called through their CasADi signature by
  ``benchmarks/c/bench_kernel.c`` linked with that object: the plant's forward dynamics
  ``smcN_k_forward_dynamics`` and the closed-loop RK4 step ``smcN_k_sim_dsmc_lyapunov``
  (minimum over 9 alternating rounds of ~0.1 s each: absolute figures, which move with the
  machine's load; the controller step and the inverse dynamics are timed, paired with
  hand-written C, by ``bench_c.py``).

Then it evaluates the growth targets of issue 9 against the n = 2 row of the same run:
lines per link at n = 12 within 1.5x those at n = 2, and compile time at n = 12 <= 8x that
at n = 2.  A missed target is reported, not an error (timing varies with the machine's
load); a generation or compile failure exits with status 1.

Usage::

    python benchmarks/bench_growth.py [--n 2 6 12 20 30] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import sympy as sp  # noqa: E402

from derive.atomic import write_files  # noqa: E402
from derive.codegen.config import GenerateConfig, default_robot  # noqa: E402
from derive.codegen.limits import MAX_N  # noqa: E402
from derive.codegen.plan import plan  # noqa: E402
from derive.codegen.render import render  # noqa: E402
from derive.model.dynamics import derive_dynamics  # noqa: E402

CC = os.environ.get("CC", "gcc")
HARNESS = REPO / "benchmarks" / "c" / "bench_kernel.c"
CFLAGS = ["-O2", "-std=c99"]
OUT = REPO / "build" / "bench" / "growth"
DEFAULT_N = (2, 6, 12, 20, 30)
TARGET_LINES = 1.5  # lines per link at n = 12 / at n = 2
TARGET_COMPILE = 8.0  # gcc -c time at n = 12 / at n = 2


def measure(n: int, root: Path) -> dict:
    """Generate n{N} cold, count its kernel C and compile it; returns one table row."""
    derive_dynamics.cache_clear()
    sp.core.cache.clear_cache()
    t0 = time.perf_counter()
    p = plan(GenerateConfig(n, default_robot(n)))
    files = render(p)
    gen = root / "gen" / f"n{n}"
    write_files(files, gen)
    gen_s = time.perf_counter() - t0
    names = (f"smc{n}_kernels.c", f"smc{n}_kernels.h")
    lines = sum(files[f].count("\n") for f in names)
    nbytes = sum(len(files[f].encode()) for f in names)
    obj = root / "obj"
    obj.mkdir(parents=True, exist_ok=True)
    out_o = obj / f"smc{n}_kernels.o"
    times = []
    for _ in range(3 if n <= 6 else 1):
        t1 = time.perf_counter()
        proc = subprocess.run(
            [CC, *CFLAGS, "-I", str(gen), "-c", str(gen / names[0]), "-o", str(out_o)], capture_output=True, text=True
        )
        times.append(time.perf_counter() - t1)
        if proc.returncode != 0:
            raise RuntimeError(f"gcc failed for n = {n}:\n{proc.stderr[-2000:]}")
    row = {
        "n": n,
        "generate_s": gen_s,
        "kernel_lines": lines,
        "kernel_bytes": nbytes,
        "lines_per_link": lines / n,
        "compile_s": statistics.median(times),
        "compile_all_s": times,
        "object_bytes": out_o.stat().st_size,
        "kernels": [s.name for s in p.functions],
    }
    row.update(time_kernels(n, gen, out_o, obj))
    return row


def time_kernels(n: int, gen: Path, kernels_o: Path, obj: Path) -> dict:
    """ns per call of smcN_k_forward_dynamics and smcN_k_sim_dsmc_lyapunov (bench_kernel.c)."""
    fd, sim = f"smc{n}_k_forward_dynamics", f"smc{n}_k_sim_dsmc_lyapunov"
    exe = obj / f"bench_kernel{n}"
    proc = subprocess.run(
        [
            CC,
            *CFLAGS,
            "-I",
            str(gen),
            f'-DKH="smc{n}_kernels.h"',
            f"-DK1={fd}",
            f"-DK2={sim}",
            str(HARNESS),
            str(kernels_o),
            "-lm",
            "-o",
            str(exe),
        ],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"bench_kernel.c failed to build for n = {n}:\n{proc.stderr[-2000:]}")
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"bench_kernel failed for n = {n}:\n{proc.stderr[-2000:]}")
    t_fd, t_sim = (float(v) for v in proc.stdout.split())
    return {"fd_ns": t_fd, "sim_ns": t_sim}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=list(DEFAULT_N), help="numbers of links")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    ns = [n for n in args.n if 1 <= n <= MAX_N]
    skipped = [n for n in args.n if n not in ns]
    if skipped:
        print(f"skipping n = {', '.join(map(str, skipped))} (MAX_N = {MAX_N})")
    if OUT.exists():
        shutil.rmtree(OUT)
    gcc = subprocess.run([CC, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"Growth of the emitted kernels ({CC}: {gcc}; {' '.join(CFLAGS)} -c smcN_kernels.c)")
    print(
        f"{'n':>3}  {'generate s':>10}  {'kernel lines':>12}  {'lines/link':>10}  {'kernel KB':>9}  "
        f"{'gcc -c s':>8}  {'.o KB':>7}  {'fd ns':>7}  {'sim ns':>8}"
    )
    rows = []
    for n in ns:
        try:
            r = measure(n, OUT)
        except RuntimeError as exc:
            print(exc, file=sys.stderr)
            return 1
        rows.append(r)
        print(
            f"{n:>3}  {r['generate_s']:>10.2f}  {r['kernel_lines']:>12,}  {r['lines_per_link']:>10,.0f}  "
            f"{r['kernel_bytes'] / 1024:>9.0f}  {r['compile_s']:>8.2f}  {r['object_bytes'] / 1024:>7.0f}  "
            f"{r['fd_ns']:>7.0f}  {r['sim_ns']:>8.0f}",
            flush=True,
        )
    print(
        "(generate = plan + render + write, cold; lines/bytes: smcN_kernels.c + .h; "
        "gcc -c: median of 3 for n <= 6, one run above;\n fd / sim ns: smcN_k_forward_dynamics / "
        "smcN_k_sim_dsmc_lyapunov per call, minimum over 9 rounds)"
    )
    by = {r["n"]: r for r in rows}
    if 2 in by and 12 in by:
        lr = by[12]["lines_per_link"] / by[2]["lines_per_link"]
        cr = by[12]["compile_s"] / by[2]["compile_s"]
        print(
            f"target: lines per link n = 12 / n = 2 = {lr:.2f} (<= {TARGET_LINES}: "
            f"{'met' if lr <= TARGET_LINES else 'MISSED'})"
        )
        print(
            f"target: gcc -c time    n = 12 / n = 2 = {cr:.2f} (<= {TARGET_COMPILE}: "
            f"{'met' if cr <= TARGET_COMPILE else 'MISSED'})"
        )
    if args.json:
        args.json.write_text(json.dumps({"cc": gcc, "cflags": CFLAGS, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
