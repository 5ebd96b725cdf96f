#!/usr/bin/env python
"""Benchmark the generated C: speed against hand-written C, and the cost of generating it.

Prints, in one run:

1. n = 2 controller step, law dsmc, switching reading 'lyapunov': the generated kernel
   (``smc2_k_step_dsmc_lyapunov``; found in the plan by kind, law and reading) called
   directly, the API ``smc2_step`` (with its input validation), and a hand-written
   closed-form step (``tools/cortexm/c/hand_ctrl2.c``); targets: kernel <= 1.1x the bare
   hand-written step, API <= 1.3x the checked one; and the same kernel and API generated with ``--specialize`` (the
   paper's nominal model baked in: a second executable whose table uses that model); and
   the same kernel and API generated with ``--protections tau_max`` (a third executable).
   The hand-written steps have exactly the protections of the library they are built with
   (they read its ``SMC2_HAS_Z_MAX``/``SMC2_HAS_FREEZE``): the default library's rows are
   measured against hand-written steps with the z_max bound and the freeze anti-windup
   (a third of the table's entries bounded, a quarter frozen while saturating), the
   ``--protections tau_max`` rows against hand-written steps that only limit the torque;
1b. n = 2, 3, 6, 12 (``--quick``: 2, 6) the API ``smcN_step`` (and its kernel) against a
   hand-written controller built on the O(n) recursive Newton-Euler
   (``tools/cortexm/c/hand_ctrl.c`` with ``-DHAND_RNEA``: set up once from the same
   ``smcN_params``, a step with the same input/output checks as the checked n = 2 step);
   target: ``smcN_step`` <= 1.3x at n = 6 and 12;
2. n = 2, 3, 6, 12 (``--quick``: 2, 6) inverse dynamics tau = H v + M qd + G: the generated
   kernel ``smcN_k_inverse_dynamics`` (the cost of tau_eq) against a hand-written O(n)
   recursive Newton-Euler (``tools/cortexm/c/hand_rnea.c``); target: <= 1.2x at n = 6 and 12;
3. the generated step's cost per n, to show that it grows about linearly (ns per call, per
   link, a least-squares line, and the step's cost relative to the hand-written RNEA of the
   same n, measured side by side);
4. per n: generation time (plan + render + write, cold: derivation caches cleared), compile
   time of ``smcN_kernels.c`` (``gcc -O2 -std=c99 -c``; both medians of 3 for n <= 3), lines
   and bytes of the emitted C (kernels: ``smcN_kernels.c/.h``; API: ``smcN.c/.h``), and
   CasADi's instruction count (``casadi.Function.n_instructions()``) of every kernel.

Usage::

    python benchmarks/bench_c.py [--quick] [--json PATH]

Everything is generated into ``build/bench/gen/nN/`` and compiled into ``build/bench/obj/``
(git-ignored), never into ``generated/``.  Every C file -- generated, hand-written and the
harness ``benchmarks/c/bench_main.c`` -- is compiled with the same ``gcc -O2 -std=c99``
(no ``-march=native``, so the default x86-64 baseline ISA; no LTO: no inlining across files)
and double precision.

Timing (``bench_main.c``): a table of random states (angles, rates, accelerations,
references, switching state, link parameters, gains, torque limits) is precomputed; every
call takes the next entry and outputs go into a volatile sink, so nothing is constant-folded.
The variants are interleaved: a *round* runs one chunk (~300 us of calls) of every variant
in an order rotated each round; a *batch* is 21 rounds.  ns per call of a batch is the
median over its rounds, and the figure printed is the median over 15 batches (5 batches in
each of 3 passes over the n's, so that the cross-n comparison is interleaved too).  Ratios
are *paired*: per round the generated time over the hand-written time measured
microseconds apart, median over the rounds of a batch, then median over batches; on this
shared machine absolute ns per call drift by up to 2x with the load, the paired ratios by
a few percent.

Before timing, the harness checks on every entry of the tables of four seeds that the
hand-written references agree with the generated kernels, the hand-written RNEA controller
with the API ``smcN_step`` (tau, z, s, tau_sw), and the API with its kernel: max abs difference and
relative difference (max abs / max |generated|); above 1e-9 relative it fails, and this
script exits with status 1.  Missed speed targets are reported, not an error.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import casadi as ca  # noqa: E402
import sympy as sp  # noqa: E402

from derive.atomic import write_files  # noqa: E402
from derive.codegen.config import GenerateConfig, default_robot  # noqa: E402
from derive.codegen.plan import plan  # noqa: E402
from derive.codegen.render import render  # noqa: E402
from derive.model.dynamics import derive_dynamics  # noqa: E402
from derive.model.params import PARAM_LAYOUT  # noqa: E402

CDIR = ROOT / "benchmarks" / "c"
# the hand-written references (hand_rnea.c, hand_ctrl2.c, hand_ctrl.c and their headers), one set
# shared with the Cortex-M4F firmwares and the tests
HAND_DIR = ROOT / "tools" / "cortexm" / "c"
RUNTIME_DIR = ROOT / "runtime_c"  # smc_n.h, which hand_ctrl.h includes
BUILD = ROOT / "build" / "bench"
CC = os.environ.get("CC", "gcc")
CFLAGS = ["-O2", "-std=c99"]

FULL_N, QUICK_N = (2, 3, 6, 12), (2, 6)
STEP_TARGET = 1.1  # kernel step / hand-written step at n = 2 (issue 9)
ID_TARGET = 1.2  # kernel inverse dynamics / hand-written RNEA at n = 6, 12
ID_TARGET_N = (6, 12)
RNEA_STEP_TARGET = 1.3  # smcN_step / hand-written RNEA step (checked) at n = 6, 12 (issue 9)
RNEA_STEP_TARGET_N = (6, 12)
# (passes over the n's, batches per pass, rounds per batch, chunk microseconds)
FULL_TIMING = (3, 5, 21, 300.0)
QUICK_TIMING = (1, 7, 11, 200.0)


def fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def median(xs):
    return statistics.median(xs)


def quartiles(xs) -> tuple[float, float]:
    if len(xs) < 2:
        return xs[0], xs[0]
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return q[0], q[2]


def run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(
            f"command failed ({proc.returncode}): {' '.join(map(str, cmd))}\n"
            f"{proc.stderr.strip()}\n{proc.stdout.strip()[-2000:]}"
        )
    return proc


# --------------------------------------------------------------------------------------------
# generation and build
# --------------------------------------------------------------------------------------------
# kernel input name -> (expression for entry *e in bench_main.c, size as a function of n)
_ARG_FIELDS = {
    "in": ("(e)->in", lambda n: 6 * n),  # q, qd, qdd, q_ref, qd_ref, qdd_ref: smcN_input's layout
    "q": ("(e)->q", lambda n: n),
    "qd": ("(e)->qd", lambda n: n),
    "qdd": ("(e)->qdd", lambda n: n),
    "v": ("(e)->v", lambda n: n),
    "ref": ("(e)->ref", lambda n: 3 * n),
    "z": ("(e)->z", lambda n: n),
    "q_ref": ("(e)->ref", lambda n: n),
    "qd_ref": ("(e)->ref + NQ", lambda n: n),
    "qdd_ref": ("(e)->ref + 2 * NQ", lambda n: n),
    "dt": ("&(e)->dt", lambda n: 1),
    "p": ("(e)->pk", None),  # size: the rows not folded
    "pk": ("(e)->blk", "blk"),  # the step kernel's parameters packed [p, kp, kv, ...] (BENCH_FILL_BLK)
    "dk": ("(e)->dblk", "dblk"),  # what the step kernel uses of them: its derive kernel of blk (BENCH_FILL_DBLK)
    "kp": ("(e)->kp", lambda n: n),
    "kv": ("(e)->kv", lambda n: n),
    "w": ("(e)->w", lambda n: n),
    "tau_max": ("(e)->tau_max", lambda n: n),
    "c": ("(e)->c", lambda n: n),
    "phi": ("(e)->phi", lambda n: n),
    "z_max": ("(e)->z_max", lambda n: n),
    "freeze": ("&(e)->freeze", lambda n: 1),
}


def bench_kernels(p) -> dict:
    """The kernels the harness times: inverse dynamics and the dsmc/lyapunov controller step."""
    found = {}
    for s in p.functions:
        if s.kind == "id":
            found["id"] = s
        elif s.kind == "step" and s.reading == "lyapunov" and getattr(s, "law", None) in (None, "dsmc"):
            found["step"] = s
    missing = {"id", "step"} - set(found)
    if missing:
        raise RuntimeError(
            f"no {' / '.join(sorted(missing))} kernel in the plan (benchmarks/bench_c.py needs "
            "the inverse dynamics and the lyapunov controller step)"
        )
    return found


def _kept_indices(n: int, folded) -> list:
    """Indices in the full PARAM_LAYOUT vector of the kernels' p (the rows not folded)."""
    out, k = [], 0
    for name, per_joint, *_ in PARAM_LAYOUT:
        width = n if per_joint else 1
        if name not in folded:
            out += list(range(k, k + width))
        k += width
    return out


def _blk_fill(spec, n: int, kept) -> tuple[list, int]:
    """memcpy statements packing the entry's fields into blk (the layout of spec.pk_parts)."""
    copies, off = [], 0
    for part, width in spec.pk_parts:
        src, psize = _ARG_FIELDS[part]
        pw = len(kept) if psize is None else psize(n)
        if width != pw:
            raise RuntimeError(f"{spec.name}: pk part '{part}' has {width} elements, expected {pw}")
        copies.append(f"memcpy((e)->blk + {off}, {src}, {width} * sizeof(double));")
        off += width
    return copies, off


def _derive_lines(p, spec) -> list:
    """BENCH_DBLK_LEN / BENCH_FILL_DBLK: the step's derive kernel run on its packed parameters
    blk (what smcN_setup does), for each table entry."""
    derive = next(
        (s for s in p.functions if s.kind == "derive" and s.law == spec.law and s.reading == spec.reading), None
    )
    if derive is None:
        raise RuntimeError(f"{spec.name}: input 'dk' but no derive kernel in the plan")
    d = derive.name
    f = derive.function
    # every output gets a buffer (the kernels take no NULL result): dk, and the pivots of H0(0)
    # where the derive kernel returns them (not read here)
    extra = [f.name_out(i) for i in range(1, f.n_out())]
    if extra not in ([], ["piv"]):
        raise RuntimeError(f"{d}: outputs {[f.name_out(i) for i in range(f.n_out())]}, expected dk[, piv]")
    piv = f"double dpiv_[{f.numel_out(1)}]; " if extra else ""
    res = "(e)->dblk" + (", dpiv_" if extra else "")
    call = (
        f"const double *da_[WLEN({d}_SZ_ARG)] = {{ (e)->blk }}; {piv}double *dr_[WLEN({d}_SZ_RES)] = {{ {res} }}; "
        f"casadi_int diw_[WLEN({d}_SZ_IW)]; double dw_[WLEN({d}_SZ_W)]; "
        f"(void){d}(da_, dr_, diw_, dw_, 0);"
    )
    return [
        f"#define BENCH_DBLK_LEN {derive.function.numel_out(0)}",
        f"#define BENCH_FILL_DBLK(e) do {{ {call} }} while (0)",
    ]


def args_header(p) -> str:
    """bench_args.h: the kernels' names, work sizes and arguments by name (see bench_main.c)."""
    n = p.config.n
    lines = ["/* bench_args.h -- written by benchmarks/bench_c.py from the kernels' signatures. */"]
    kept = _kept_indices(n, p.config.folded)
    lines.append(f"#define BENCH_P_KEPT {{ {', '.join(map(str, kept))} }}")
    for tag, spec in sorted(bench_kernels(p).items()):
        f, name, T = spec.function, spec.name, tag.upper()
        lines.append(f"#define {T}_K {name}")
        for sz in ("ARG", "RES", "IW", "W"):
            lines.append(f"#define {T}_SZ_{sz} {name}_SZ_{sz}")
        fills = []
        for i in range(f.n_in()):
            nm = f.name_in(i)
            if nm not in _ARG_FIELDS:
                raise RuntimeError(
                    f"{name}: input '{nm}' unknown to benchmarks/bench_c.py (_ARG_FIELDS) and "
                    "benchmarks/c/bench_main.c (entry); add it there"
                )
            expr, size = _ARG_FIELDS[nm]
            if size == "dblk":  # the derive kernel of the step's packed parameters, run once per entry
                lines += _derive_lines(p, spec)
                want = f.nnz_in(i)
            elif size == "blk":  # one input holding the parameters spec.pk_parts, in order
                copies, off = _blk_fill(spec, n, kept)
                lines.append(f"#define BENCH_BLK_LEN {off}")
                lines.append(f"#define BENCH_FILL_BLK(e) do {{ {' '.join(copies)} }} while (0)")
                want = off
            else:
                want = len(kept) if size is None else size(n)
            if f.nnz_in(i) != want:
                raise RuntimeError(f"{name}: input '{nm}' has {f.nnz_in(i)} elements, expected {want}")
            fills.append(f"(a)[{i}] = {expr};")
        lines.append(f"#define {T}_FILL_ARGS(a, e) do {{ {' '.join(fills)} }} while (0)")
        names = [f.name_out(i) for i in range(f.n_out())]
        if tag == "step":  # one output out: blocks of n (spec.out_blocks) written from o's second
            blocks = spec.out_blocks or []
            if names != ["out"] or f.nnz_out(0) != n * len(blocks) or blocks[-1:] != ["zdot"]:
                raise RuntimeError(f"{name}: outputs {names}, expected one 'out' of the blocks {blocks}")
            # then STEP_PROTECT(o, e), smcN_step's smc_protect, writes z[k+1] to the first block
            # and tau over z' where the torque limit is compiled in: o is z_next, s, tau_sw,
            # [tau_unsat,] tau as in smcN_ctrl
            layout = ["z_next"] + blocks[:-1] + (["tau"] if "tau_unsat" in blocks else [])
            for o in ("tau", "z_next", "s", "tau_sw"):
                lines.append(f"#define {T}_OFF_{o.upper()} ({layout.index(o)} * NQ)")
            lines.append(f"#define {T}_OUT_LEN {5 * n}")
            pk_names = [nm_ for nm_, _ in spec.pk_parts or []]
            tmax = "(e)->tau_max" if "tau_max" in pk_names else "NULL"
            zmax = "(e)->z_max" if "z_max" in pk_names else "NULL"
            frz = "((e)->freeze > 0.0)" if "freeze" in pk_names and "tau_max" in pk_names else "0"
            lines.append(
                f"#define {T}_PROTECT(o, e) ((void)smc_protect(NQ, (e)->dt, (e)->z, {tmax}, {zmax}, {frz}, (o)))"
            )
            lines.append(f"#define {T}_FILL_RES(r, o) do {{ (r)[0] = (o) + NQ; }} while (0)")
            continue
        outs = ("tau",)
        for o in outs:
            if o not in names or f.nnz_out(names.index(o)) != n:
                raise RuntimeError(f"{name}: no output '{o}' with {n} elements (outputs: {names})")
        res = " ".join(f"(r)[{names.index(o)}] = ({o});" for o in outs)
        lines.append(f"#define {T}_FILL_RES(r, {', '.join(outs)}) do {{ {res} }} while (0)")
    if p.config.specialize:  # the kernels ignore their p: every table entry gets the baked model
        vals = ", ".join(repr(float(v)) for v in p.config.robot.nominal.as_vector())
        lines.append(f"#define BENCH_P_FIXED {{ {vals} }}")
    return "\n".join(lines) + "\n"


def generate_timed(n: int, out_root: Path, repeats: int, specialize: bool = False, protections=None) -> dict:
    """Plan, render and write n{N}; each repeat cold (derivation caches cleared).  ``protections``:
    ``GenerateConfig.protections`` (None: the default, every protection compiled in)."""
    times = []
    p = None
    for _ in range(repeats):
        derive_dynamics.cache_clear()
        sp.core.cache.clear_cache()
        t0 = time.perf_counter()
        kw = {} if protections is None else {"protections": tuple(protections)}
        p = plan(GenerateConfig(n, default_robot(n), specialize=specialize, **kw))
        t1 = time.perf_counter()
        files = render(p)
        t2 = time.perf_counter()
        write_files(files, out_root / f"n{n}")
        t3 = time.perf_counter()
        times.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))
    row = {
        "step_kernel": bench_kernels(p)["step"].name,
        "args_header": args_header(p),
        "plan_s": median([t[0] for t in times]),
        "render_s": median([t[1] for t in times]),
        "write_s": median([t[2] for t in times]),
        "total_s": median([t[3] for t in times]),
        "repeats": repeats,
        "all_total_s": [t[3] for t in times],
    }
    instr = {}
    prefix = f"smc{n}_k_"
    for s in p.functions:
        name = s.name[len(prefix) :] if s.name.startswith(prefix) else s.name
        instr[name] = s.function.n_instructions()
    row["instructions"] = instr
    gen = out_root / f"n{n}"
    size = {}
    for label, names in (("kernels", (f"smc{n}_kernels.c", f"smc{n}_kernels.h")), ("api", (f"smc{n}.c", f"smc{n}.h"))):
        texts = [(gen / f).read_text() for f in names]
        size[label] = {
            "lines": sum(t.count("\n") for t in texts),
            "bytes": sum(len(t.encode()) for t in texts),
            "files": list(names),
        }
    row["size"] = size
    return row


def build(
    n: int, gen_root: Path, obj_root: Path, compile_repeats: int, args_h: str, cflags: Sequence[str] = tuple(CFLAGS)
) -> tuple[Path, dict]:
    """Compile everything for n with the same flags (``cflags``: the benchmark's CFLAGS; the
    harness test checks the agreement at -O0, which builds n = 12 in a quarter of the time);
    returns (executable, compile times)."""
    gen = gen_root / f"n{n}"
    obj = obj_root / f"n{n}"
    if obj.exists():
        shutil.rmtree(obj)
    obj.mkdir(parents=True)
    (obj / "bench_args.h").write_text(args_h)
    inc = ["-I", str(gen), "-I", str(CDIR), "-I", str(obj), "-I", str(HAND_DIR), "-I", str(RUNTIME_DIR)]
    kern_times = []
    for _ in range(compile_repeats):
        t0 = time.perf_counter()
        run([CC, *cflags, *inc, "-c", str(gen / f"smc{n}_kernels.c"), "-o", str(obj / "kernels.o")])
        kern_times.append(time.perf_counter() - t0)
    # -DHAND_RNEA: hand_ctrl.c's recursive Newton-Euler step at every n (n = 2 included)
    defs = [f"-DNQ={n}", f"-DSMC_N={n}", "-DHAND_RNEA", f'-DSMC_H="smc{n}.h"', f'-DSMC_KH="smc{n}_kernels.h"']
    units = [
        (gen / f"smc{n}.c", "api.o"),
        (gen / "smc_runtime.c", "runtime.o"),
        (HAND_DIR / "hand_rnea.c", "hand_rnea.o"),
        (HAND_DIR / "hand_ctrl.c", "hand_ctrl.o"),
        (CDIR / "bench_main.c", "bench_main.o"),
    ]
    if n == 2:
        units.append((HAND_DIR / "hand_ctrl2.c", "hand_ctrl2.o"))
    objs = [obj / "kernels.o"]
    for src, o in units:
        run([CC, *cflags, *defs, *inc, "-c", str(src), "-o", str(obj / o)])
        objs.append(obj / o)
    exe = obj / "bench"
    run([CC, *cflags, *map(str, objs), "-lm", "-o", str(exe)])
    return exe, {
        "kernels_compile_s": median(kern_times),
        "kernels_compile_all_s": kern_times,
        "kernels_o_bytes": (obj / "kernels.o").stat().st_size,
    }


# --------------------------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------------------------
class ChecksFailed(RuntimeError):
    pass


def time_once(exe: Path, batches: int, rounds: int, chunk_us: float, seed: int) -> dict:
    proc = subprocess.run(
        [str(exe), str(batches), str(rounds), repr(chunk_us), str(seed)], capture_output=True, text=True
    )
    try:
        data = json.loads(proc.stdout)
    except json.JSONDecodeError:
        raise RuntimeError(f"{exe}: no result (exit {proc.returncode}): {proc.stderr.strip()}") from None
    if proc.returncode != 0 or not data.get("ok"):
        raise ChecksFailed(
            f"{exe}: hand-written and generated outputs disagree:\n{proc.stderr.strip()}\n"
            + json.dumps(data.get("checks"), indent=1)
        )
    return data


def summarize(runs: list[dict]) -> dict:
    """Pool the batches of several runs of one executable: medians and paired ratios."""
    names = list(runs[0]["variants"])
    per_batch = {v: [] for v in names}  # per batch: median over rounds
    rounds_raw = {v: [] for v in names}  # list of batches, each a list of round times
    for r in runs:
        for v in names:
            for b in r["variants"][v]["ns"]:
                per_batch[v].append(median(b))
                rounds_raw[v].append(b)
    out = {
        "ns": {v: median(per_batch[v]) for v in names},
        "ns_quartiles": {v: quartiles(per_batch[v]) for v in names},
        "ns_batches": per_batch,
        "checks": runs[0]["checks"],
        "check_seeds": runs[0].get("check_seeds"),
        "batches": len(per_batch[names[0]]),
        "rounds": runs[0]["rounds"],
        "chunk_us": runs[0]["chunk_us"],
        "reps": {v: runs[0]["variants"][v]["reps"] for v in names},
    }

    def paired(a, b):
        ratios = [median([x / y for x, y in zip(ba, bb)]) for ba, bb in zip(rounds_raw[a], rounds_raw[b])]
        lo, hi = quartiles(ratios)
        return {"median": median(ratios), "q1": lo, "q3": hi, "batches": ratios}

    pairs = [
        ("k_id", "hand_rnea"),
        ("k_step", "hand_rnea"),
        ("api_step", "k_step"),
        ("api_step", "hand_rnea_step"),
        ("k_step", "hand_rnea_step"),
    ]
    if "hand_step" in names:
        pairs += [
            ("k_step", "hand_step"),
            ("api_step", "hand_step"),
            ("api_step", "hand_step_checked"),
            ("hand_step_checked", "hand_step"),
        ]
    out["ratios"] = {f"{a}/{b}": paired(a, b) for a, b in pairs}
    return out


def linear_fit(xs, ys) -> tuple[float, float, float]:
    """Least squares y = a + b x; returns (a, b, max relative residual)."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    a = my - b * mx
    res = max(abs(a + b * x - y) / y for x, y in zip(xs, ys))
    return a, b, res


# --------------------------------------------------------------------------------------------
def header() -> dict:
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gcc = run([CC, "--version"]).stdout.splitlines()[0]
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "sympy": sp.__version__,
        "cc": gcc,
        "cflags": " ".join(CFLAGS),
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "loadavg_start": load,
    }


def ratio_str(r: dict) -> str:
    return f"{r['median']:.3f}x [{r['q1']:.2f}-{r['q3']:.2f}]"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--quick", action="store_true", help=f"n in {QUICK_N}, fewer batches and no repeated generation/compilation"
    )
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    args = ap.parse_args(argv)
    quick = args.quick
    ns = QUICK_N if quick else FULL_N
    passes, batches, rounds, chunk_us = QUICK_TIMING if quick else FULL_TIMING
    wall0 = time.perf_counter()
    hdr = header()
    print(
        f"# bench_c: {hdr['cc']}, flags {hdr['cflags']} (no -march=native, no LTO; double), "
        f"casadi {hdr['casadi']}, python {hdr['python']}"
    )
    print(
        f"# {hdr['cpu']}, {hdr['cpus']} cpus, {hdr['platform']}, load average at start "
        f"{', '.join(f'{x:.2f}' for x in hdr['loadavg_start']) if hdr['loadavg_start'] else '?'}"
        f"{' (quick)' if quick else ''}"
    )

    gen_root, obj_root = BUILD / "gen", BUILD / "obj"
    gen_root.mkdir(parents=True, exist_ok=True)

    # --- generate and build -----------------------------------------------------------------
    gen, comp, exes = {}, {}, {}
    for n in ns:
        reps = 1 if (quick or n > 3) else 3
        gen[n] = generate_timed(n, gen_root, reps)
        exes[n], comp[n] = build(n, gen_root, obj_root, reps, gen[n].pop("args_header"))
        print(
            f"  n = {n:>2}: generated in {gen[n]['total_s']:.2f} s, kernels compiled in "
            f"{comp[n]['kernels_compile_s']:.2f} s",
            flush=True,
        )

    # n = 2 once more with --specialize (the paper's nominal model baked into the kernels)
    SPEC = "2-specialized"
    gen[SPEC] = generate_timed(2, BUILD / "gen-specialized", 1, specialize=True)
    exes[SPEC], comp[SPEC] = build(
        2, BUILD / "gen-specialized", BUILD / "obj-specialized", 1, gen[SPEC].pop("args_header")
    )
    print(
        f"  n =  2, --specialize: generated in {gen[SPEC]['total_s']:.2f} s, kernels compiled in "
        f"{comp[SPEC]['kernels_compile_s']:.2f} s",
        flush=True,
    )

    # n = 2 once more with --protections tau_max: the protections the hand-written steps have (a
    # torque limit; no z_max clamp, no freeze anti-windup), so that kernel and API are compared
    # with hand-written code of the same features
    TAU = "2-tau_max"
    gen[TAU] = generate_timed(2, BUILD / "gen-tau_max", 1, protections=("tau_max",))
    exes[TAU], comp[TAU] = build(2, BUILD / "gen-tau_max", BUILD / "obj-tau_max", 1, gen[TAU].pop("args_header"))
    print(
        f"  n =  2, --protections tau_max: generated in {gen[TAU]['total_s']:.2f} s, kernels compiled in "
        f"{comp[TAU]['kernels_compile_s']:.2f} s",
        flush=True,
    )

    # --- time: passes over the n's (order rotated), batches pooled ---------------------------
    keys = list(ns) + [SPEC, TAU]
    raw = {k: [] for k in keys}
    try:
        for pss in range(passes):
            order = keys[pss % len(keys) :] + keys[: pss % len(keys)]
            for key in order:
                raw[key].append(time_once(exes[key], batches, rounds, chunk_us, seed=pss))
    except ChecksFailed as exc:
        print(f"\nERROR: {exc}", file=sys.stderr)
        return 1
    res = {k: summarize(raw[k]) for k in keys}
    nb = res[ns[0]]["batches"]
    print(
        f"\ntiming: ns per call, median over {nb} batches (each the median of {rounds} interleaved "
        f"rounds of ~{chunk_us:g} us chunks); ratios paired per round, median [quartiles over batches]"
    )

    # --- checks -----------------------------------------------------------------------------
    print("\nchecks on the random table (max abs difference, relative to max |generated|; limit 1e-9):")
    for n in ns:
        parts = [
            f"{'smcN_step vs hand RNEA ' if 'hand_ctrl rnea' in k else ''}{k.split(':')[0]} "
            f"{v['max_abs']:.1e} ({v['rel']:.1e})"
            for k, v in res[n]["checks"].items()
            if "hand" in k
        ]
        print(f"  n = {n:>2}: " + "; ".join(parts))
    print(
        "  API smcN_step vs its kernel: identical outputs"
        if all(v["max_abs"] == 0.0 for n in ns for k, v in res[n]["checks"].items() if k.startswith("api"))
        else "  API smcN_step vs its kernel: "
        + "; ".join(
            f"n={n} {k} {v['max_abs']:.1e}" for n in ns for k, v in res[n]["checks"].items() if k.startswith("api")
        )
    )

    # --- 1. n = 2 step ------------------------------------------------------------------------
    targets = {}
    r2 = res[2]
    print("\n1. controller step, n = 2, reading 'lyapunov'")
    cols = f"{'variant':<48} {'ns/call':>8}  {'vs hand-written':>24}"
    print(cols)
    print("-" * len(cols))
    print(f"{'hand-written closed form (hand_ctrl2.c)':<48} {r2['ns']['hand_step']:>8.1f}  {'1':>24}")
    print(
        f"{'generated kernel ' + gen[2]['step_kernel']:<48} {r2['ns']['k_step']:>8.1f}  "
        f"{ratio_str(r2['ratios']['k_step/hand_step']):>24}  all protections (tau_max, z_max, freeze)"
    )
    print(
        f"{'generated API smc2_step (validation)':<48} {r2['ns']['api_step']:>8.1f}  "
        f"{ratio_str(r2['ratios']['api_step/hand_step']):>24}  all protections"
    )
    rt = res[TAU]
    print(
        f"{'generated kernel, --protections tau_max':<48} {rt['ns']['k_step']:>8.1f}  "
        f"{ratio_str(rt['ratios']['k_step/hand_step']):>24}  tau_max only, as hand-written"
    )
    print(
        f"{'generated API smc2_step, --protections tau_max':<48} {rt['ns']['api_step']:>8.1f}  "
        f"{ratio_str(rt['ratios']['api_step/hand_step']):>24}  tau_max only, as hand-written"
    )
    print(
        f"{'hand-written step with input/output checks':<48} {r2['ns']['hand_step_checked']:>8.1f}  "
        f"{ratio_str(r2['ratios']['hand_step_checked/hand_step']):>24}"
    )
    a = r2["ratios"]["api_step/hand_step_checked"]["median"]
    targets["api_step_n2"] = {"ratio": a, "required": 1.3, "met": a <= 1.3}
    at = rt["ratios"]["api_step/hand_step_checked"]["median"]
    targets["api_step_n2_tau_max"] = {"ratio": at, "required": 1.3, "met": at <= 1.3}
    print(
        f"target smc2_step <= 1.3x the checked hand-written step (paired): all protections {a:.3f}x -> "
        f"{'met' if a <= 1.3 else 'NOT met'}; --protections tau_max (same features) {at:.3f}x -> "
        f"{'met' if at <= 1.3 else 'NOT met'}"
    )
    print(
        "(the hand-written steps have the protections of the library they are paired with: the rows above\n"
        " 'tau_max' against hand-written steps with the z_max bound and freeze anti-windup (the hand-written rows\n"
        " shown), the --protections tau_max rows against hand-written steps that only limit the torque, paired in\n"
        " their own executable)"
    )
    rs = res[SPEC]
    print(
        f"{'generated kernel, --specialize':<48} {rs['ns']['k_step']:>8.1f}  "
        f"{ratio_str(rs['ratios']['k_step/hand_step']):>24}"
    )
    print(
        f"{'generated API smc2_step, --specialize':<48} {rs['ns']['api_step']:>8.1f}  "
        f"{ratio_str(rs['ratios']['api_step/hand_step']):>24}"
    )
    print(
        f"(--specialize: the paper's nominal model baked in, CasADi instructions "
        f"{gen[SPEC]['instructions'][gen[SPEC]['step_kernel'][len('smc2_k_') :]]} vs "
        f"{gen[2]['instructions'][gen[2]['step_kernel'][len('smc2_k_') :]]}; its ratio is paired with the "
        f"hand-written step in its own executable, on the baked model; checks vs hand_ctrl2: "
        f"{max(v['rel'] for k_, v in rs['checks'].items() if 'hand' in k_):.1e} relative)"
    )
    k = r2["ratios"]["k_step/hand_step"]["median"]
    kt = rt["ratios"]["k_step/hand_step"]["median"]
    targets["step_n2"] = {"ratio": k, "required": STEP_TARGET, "met": k <= STEP_TARGET}
    targets["step_n2_tau_max"] = {"ratio": kt, "required": STEP_TARGET, "met": kt <= STEP_TARGET}

    def verdict(x):
        return "met" if x <= STEP_TARGET else "NOT met (by %.0f%%)" % (100 * (x / STEP_TARGET - 1))

    print(
        f"target kernel <= {STEP_TARGET}x hand-written: all protections {k:.3f}x -> {verdict(k)}; "
        f"--protections tau_max {kt:.3f}x -> {verdict(kt)}; "
        f"API overhead over the kernel {r2['ns']['api_step'] - r2['ns']['k_step']:.0f} ns "
        f"({r2['ratios']['api_step/k_step']['median']:.2f}x), --protections tau_max "
        f"{rt['ns']['api_step'] - rt['ns']['k_step']:.0f} ns ({rt['ratios']['api_step/k_step']['median']:.2f}x)"
    )

    # --- 1b. the step per n against the hand-written RNEA controller ----------------------------
    print(
        "\n1b. controller step per n against a hand-written controller on the O(n) recursive Newton-Euler\n"
        "    (tools/cortexm/c/hand_ctrl.c, -DHAND_RNEA: validated once by hand_setup; hand_step checks its\n"
        "    inputs, z and dt, computes tau = sat(ID(q, qd, qdd_ref - Kv ed - Kp e - z)) and tau_sw = -H0 z in\n"
        "    one pass, one sin/cos pair per link, and checks its outputs; paper links)"
    )
    cols = (
        f"{'n':>3}  {'hand RNEA step ns':>17}  {'smcN_step ns':>12}  {'smcN_step/hand':>22}  "
        f"{'kernel ns':>9}  {'kernel/hand':>22}  target"
    )
    print(cols)
    print("-" * len(cols))
    for n in ns:
        r = res[n]
        rat = r["ratios"]["api_step/hand_rnea_step"]
        tgt = "-"
        if n in RNEA_STEP_TARGET_N:
            met = rat["median"] <= RNEA_STEP_TARGET
            targets[f"api_step_rnea_n{n}"] = {"ratio": rat["median"], "required": RNEA_STEP_TARGET, "met": met}
            tgt = f"smcN_step <= {RNEA_STEP_TARGET}x: " + ("met" if met else "NOT met")
        print(
            f"{n:>3}  {r['ns']['hand_rnea_step']:>17.1f}  {r['ns']['api_step']:>12.1f}  {ratio_str(rat):>22}  "
            f"{r['ns']['k_step']:>9.1f}  {ratio_str(r['ratios']['k_step/hand_rnea_step']):>22}  {tgt}"
        )
    print(
        "(checked before timing on the tables of "
        f"{res[ns[0]]['check_seeds']} seeds per pass: smcN_step vs hand_step, tau, z, s, tau_sw; max relative "
        f"difference {max(v['rel'] for n in ns for k_, v in res[n]['checks'].items() if 'hand_ctrl rnea' in k_):.1e})"
    )

    # --- 2. inverse dynamics --------------------------------------------------------------------
    print("\n2. inverse dynamics tau = H v + M qd + G: generated kernel vs hand-written O(n) RNEA")
    cols = f"{'n':>3}  {'kernel ns':>9}  {'RNEA ns':>8}  {'kernel/RNEA':>22}  target"
    print(cols)
    print("-" * len(cols))
    for n in ns:
        r = res[n]
        rat = r["ratios"]["k_id/hand_rnea"]
        tgt = "-"
        if n in ID_TARGET_N:
            met = rat["median"] <= ID_TARGET
            targets[f"id_n{n}"] = {"ratio": rat["median"], "required": ID_TARGET, "met": met}
            tgt = f"<= {ID_TARGET}x: " + ("met" if met else "NOT met")
        print(f"{n:>3}  {r['ns']['k_id']:>9.1f}  {r['ns']['hand_rnea']:>8.1f}  {ratio_str(rat):>22}  {tgt}")

    # --- 3. step cost per n -----------------------------------------------------------------------
    print(
        f"\n3. generated controller step per n (kernel {gen[ns[0]]['step_kernel'].replace(f'smc{ns[0]}_', 'smcN_')}; "
        "API smcN_step)"
    )
    cols = (
        f"{'n':>3}  {'kernel ns':>9}  {'ns/link':>7}  {'kernel/RNEA(n)':>20}  {'kernel/id kernel':>16}  "
        f"{'API ns':>7}  {'API/kernel':>10}"
    )
    print(cols)
    print("-" * len(cols))
    for n in ns:
        r = res[n]
        kid = r["ns"]["k_step"] / r["ns"]["k_id"]
        print(
            f"{n:>3}  {r['ns']['k_step']:>9.1f}  {r['ns']['k_step'] / n:>7.1f}  "
            f"{ratio_str(r['ratios']['k_step/hand_rnea']):>20}  {kid:>15.2f}x  {r['ns']['api_step']:>7.1f}  "
            f"{r['ratios']['api_step/k_step']['median']:>9.2f}x"
        )
    fit = None
    if len(ns) >= 3:
        a, b, resid = linear_fit(list(ns), [res[n]["ns"]["k_step"] for n in ns])
        fit = {"intercept_ns": a, "slope_ns_per_link": b, "max_rel_residual": resid}
        print(
            f"least squares: kernel step ~ {a:.1f} ns + {b:.1f} ns x n (max deviation {100 * resid:.0f}%); "
            f"a constant kernel/RNEA ratio means the same O(n) growth as the RNEA"
        )

    # --- 4. generation ------------------------------------------------------------------------------
    print("\n4. generation (plan + render + write, cold) and emitted C")
    cols = (
        f"{'n':>3}  {'plan s':>6}  {'render s':>8}  {'write s':>7}  {'total s':>7}  {'gcc -c s':>8}  "
        f"{'kern lines':>10}  {'kern bytes':>10}  {'API lines':>9}  {'API bytes':>9}  {'kern .o':>8}"
    )
    print(cols)
    print("-" * len(cols))
    for n in ns:
        g, c = gen[n], comp[n]
        print(
            f"{n:>3}  {g['plan_s']:>6.2f}  {g['render_s']:>8.2f}  {g['write_s']:>7.3f}  {g['total_s']:>7.2f}  "
            f"{c['kernels_compile_s']:>8.2f}  {g['size']['kernels']['lines']:>10}  "
            f"{g['size']['kernels']['bytes']:>10}  {g['size']['api']['lines']:>9}  {g['size']['api']['bytes']:>9}  "
            f"{c['kernels_o_bytes']:>8}"
        )
    print(
        "(medians of 3 for n <= 3, one run for n >= 6 and --quick; gcc -c = smcN_kernels.c with "
        f"{' '.join(CFLAGS)}; kern = smcN_kernels.c/.h, API = smcN.c/.h)"
    )
    print("\nCasADi instructions per kernel (casadi.Function.n_instructions())")
    kernels = list(gen[ns[0]]["instructions"])
    cols = f"{'kernel (smcN_k_...)':<26}" + "".join(f"{'n = ' + str(n):>10}" for n in ns)
    print(cols)
    print("-" * len(cols))
    for k in kernels:
        print(f"{k:<26}" + "".join(f"{gen[n]['instructions'].get(k, '-'):>10}" for n in ns))

    # --- verdict ------------------------------------------------------------------------------------
    print(
        "\ntargets: "
        + "; ".join(
            f"{name} {t['ratio']:.3f}x (<= {t['required']}x) {'met' if t['met'] else 'NOT met'}"
            for name, t in targets.items()
        )
    )
    total = time.perf_counter() - wall0
    try:
        load_end = os.getloadavg()
    except OSError:
        load_end = None
    print(
        f"total benchmark wall time {total:.0f} s"
        + (f"; load average at end {', '.join(f'{x:.2f}' for x in load_end)}" if load_end else "")
    )

    if args.json:
        result = {
            "header": hdr,
            "quick": quick,
            "ns": list(ns),
            "timing": {"passes": passes, "batches_per_pass": batches, "rounds_per_batch": rounds, "chunk_us": chunk_us},
            "generation": {str(n): gen[n] for n in ns},
            "compile": {str(n): comp[n] for n in ns},
            "timings": {str(n): res[n] for n in ns},
            "specialized_n2": {"generation": gen[SPEC], "compile": comp[SPEC], "timing": res[SPEC]},
            "tau_max_n2": {"generation": gen[TAU], "compile": comp[TAU], "timing": res[TAU]},
            "step_linear_fit": fit,
            "targets": targets,
            "total_seconds": total,
            "loadavg_end": load_end,
        }
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
