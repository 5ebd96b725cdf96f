"""Build, run and compare the Cortex-M4F firmware (firmware_main.c) against the host float build.

Used by ``compare.py`` (``make qemu``), ``report.py`` (``make target-report``) and
``tests/test_qemu.py``; the compiler flags live here and nowhere else.  Standard library only.

The comparison (compare())
--------------------------
Target (arm-none-eabi-gcc, newlib, QEMU) and host (gcc, glibc) run the same float program.
With ``-std=c99`` (no FMA contraction) every float +, -, *, /, sqrt is IEEE-exact on both, so
the only source of difference is the C library's ``sinf``/``cosf`` (newlib's and glibc's
differ by up to 1 ulp on some inputs: EMBEDDED_NOTES.md), used by the kernels on q and by the
reference on pi t.  A 1-ulp change in sin or cos perturbs each term of tau (H0 v, M0 q', the
switching part ...) by about eps |term|, so errors are measured against the size of the
terms, not the result: ``scale`` = the largest |value| of the group (tau, q, ...) over the run.

1. Probes: 100 one-step calls of smcN_sim_step and smcN_step at inputs built from an integer
   LCG (bit-identical on both).  This is the library's arithmetic itself; bound
   ``ULPS * 2^-23 * scale`` with ULPS = 16: a sum of a few terms, each off by <= 1 ulp from
   sin/cos and rounded a few times, is off by a few ulp of the largest term; 16 leaves room for
   the larger n and the LDL solve of the forward dynamics, and is ~16x above what is observed
   (<= 1.01 ulp of scale for n = 2, 3, 6).
2. Closed loop, rows reached with the same discrete decisions: the same bound.  The loop does
   not amplify rounding: it is exponentially stable (error poles at -alpha = -2, time constant
   0.5 s) and tau_eq cancels what a torque perturbation causes, so the perturbations of
   different steps do not pile up (observed <= 1.7 ulp of scale over 10 s).
   sgn(S) is discontinuous, though: where S_i sits within rounding of 0 -- which the sliding
   motion does all the time -- a crossing decided differently at one RK4 stage moves z_i by
   W_i dt / 3, which no ulp bound covers.  The firmware therefore hashes the decisions
   themselves (z's increments on the W dt / 6 lattice, see firmware_main.c) per window between
   printed rows; a row gets the strict bound when the previous row agreed to the bound and the
   window's decisions are identical (same start, same decisions, stable loop => same end).
3. Closed loop, the other rows: two valid float realisations of a switching controller.  They
   are held together by the sliding dynamics, not by rounding; the bound there is behavioural:
   ``BEHAVIOUR * scale`` = 1e-3 of the largest |tau| (|q|), ~10x above the observed
   (<= 1e-4 of scale for n = 2, 3, 6, as large as float vs double of the same program).  The
   open-loop shadow controller (smcN_step fed the simulated state, torque not applied) has no
   restoring force on its z, so its rows after a differing decision are reported, not bounded.

What this catches: a port that computes something else (a changed constant or parameter, a
double promotion changing a branch, a miscompiled kernel) differs by far more than 16 ulp of
the scale in the probes.  What it cannot see: errors of the order of rounding itself (a
relative error of 1e-6 planted in one squared term shows as ~4 ulp of scale and passes; the
same with 1e-5 fails).  FMA contraction is checked separately (fma_instructions() on the
library objects must be 0) because its effect is also rounding-sized.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HERE = REPO / "tools" / "cortexm" / "c"  # the C sources: startup, linker script, firmwares, hand-written references
RUNTIME_DIR = REPO / "runtime_c"  # smc_n.h, which the firmwares and the references include

ARM_CC = os.environ.get("ARM_CC", "arm-none-eabi-gcc")
ARM_SIZE = os.environ.get("ARM_SIZE", "arm-none-eabi-size")
ARM_OBJDUMP = os.environ.get("ARM_OBJDUMP", "arm-none-eabi-objdump")
ARM_NM = os.environ.get("ARM_NM", "arm-none-eabi-nm")
HOST_CC = os.environ.get("HOST_CC", "gcc")
QEMU = os.environ.get("QEMU", "qemu-system-arm")

ARM_CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
# -std=c99: ISO mode, so no a*b+c -> FMA contraction (GNU modes contract on the M4, not on x86-64)
ARM_FLAGS = ARM_CPU + ["-Os", "-std=c99", "-DSMC_REAL_FLOAT", "-ffunction-sections", "-fdata-sections"]
HOST_FLAGS = ["-O2", "-std=c99", "-DSMC_REAL_FLOAT"]
WARN = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", "-Wdouble-promotion", "-Wfloat-conversion"]
LINK = ["-T", str(HERE / "mps2_an386.ld"), "-nostartfiles", "--specs=rdimon.specs", "-Wl,--gc-sections"]
QEMU_ARGS = [
    "-M",
    "mps2-an386",
    "-icount",
    "shift=10",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-semihosting-config",
    "enable=on,target=native",
]
QEMU_TIMEOUT = 120

EPS_FLOAT = 2.0**-23
ULPS = 16
BEHAVIOUR = 1e-3
TICKS_PER_INSTRUCTION = 25.6  # 25 MHz SysTick, 2^10 ns per instruction under -icount shift=10


class FirmwareError(RuntimeError):
    """A build or run failed; the message carries the command and its output."""


def _run(cmd, timeout=600, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def _check(proc: subprocess.CompletedProcess, what: str) -> subprocess.CompletedProcess:
    if proc.returncode != 0:
        raise FirmwareError(
            f"{what}: exit {proc.returncode}\n$ {' '.join(proc.args)}\n"
            f"--- stdout\n{proc.stdout[-4000:]}\n--- stderr\n{proc.stderr[-4000:]}"
        )
    return proc


def library_sources(gen: Path, n: int) -> list:
    """The generated library's C sources (without its example)."""
    gen = Path(gen)
    return [gen / f"smc{n}.c", gen / f"smc{n}_kernels.c", gen / "smc_runtime.c", *gen.glob(f"smc{n}_describe.c")]


def missing_tools(tools=(ARM_CC, ARM_SIZE, ARM_OBJDUMP, ARM_NM, HOST_CC, QEMU)) -> list:
    """Names of the external tools (by default all this module uses) that are not on PATH."""
    return [t for t in tools if shutil.which(t) is None]


# ---------------------------------------------------------------------------------------
# building
# ---------------------------------------------------------------------------------------
@dataclass
class TargetBuild:
    elf: Path
    lib_objects: list  # the library's objects (size, stack, instruction checks)
    su_files: list  # -fstack-usage output of the library
    ci_files: list  # -fcallgraph-info=su output of the library
    hand_object: Path = None  # hand_ctrl.o: the hand-written controller, same flags


HAND_SOURCE = HERE / "hand_ctrl.c"  # hand-written setup + step (closed form at n = 2, else RNEA)


def _target_flags(gen: Path, n: int, extra_flags=()) -> list:
    return ARM_FLAGS + WARN + list(extra_flags) + [f"-DSMC_N={n}", f"-I{gen}", f"-I{RUNTIME_DIR}", f"-I{HERE}"]


def compile_library(gen: Path, n: int, out: Path, extra_flags=()) -> list:
    """Cross-compile the library's sources into out/lib/ (objects, .su and .ci files)."""
    gen, out = Path(gen), Path(out)
    (out / "lib").mkdir(parents=True, exist_ok=True)
    flags = _target_flags(gen, n, extra_flags)
    objs = []
    for src in library_sources(gen, n):
        obj = out / "lib" / (src.stem + ".o")
        _check(
            _run([ARM_CC, *flags, "-fstack-usage", "-fcallgraph-info=su", "-c", src, "-o", obj]),
            f"cross-compile {src.name}",
        )
        objs.append(obj)
    return objs


def build_target(gen: Path, n: int, out: Path, extra_flags=()) -> TargetBuild:
    """Cross-compile the library (objects, .su, .ci kept in out/lib/) and link the firmware."""
    gen, out = Path(gen), Path(out)
    objs = compile_library(gen, n, out, extra_flags)
    flags = _target_flags(gen, n, extra_flags)
    fw_objs = []
    for src in (HERE / "firmware_main.c", HERE / "startup.c", HAND_SOURCE):
        obj = out / (src.stem + ".o")
        _check(_run([ARM_CC, *flags, "-c", src, "-o", obj]), f"cross-compile {src.name}")
        fw_objs.append(obj)
    elf = out / f"smc{n}_fw.elf"
    _check(
        _run([ARM_CC, *ARM_CPU, *fw_objs, *objs, *LINK, f"-Wl,-Map={out / 'firmware.map'}", "-lm", "-o", elf]),
        "link firmware",
    )
    su = [o.with_suffix(".su") for o in objs]
    ci = [o.with_suffix(".ci") for o in objs]
    return TargetBuild(
        elf, objs, [p for p in su if p.exists()], [p for p in ci if p.exists()], out / (HAND_SOURCE.stem + ".o")
    )


def build_host(gen: Path, n: int, out: Path, precision: str = "float") -> Path:
    """The same firmware_main.c for the host (gcc -std=c99 -O2 [-DSMC_REAL_FLOAT])."""
    gen, out = Path(gen), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    flags = HOST_FLAGS if precision == "float" else [f for f in HOST_FLAGS if f != "-DSMC_REAL_FLOAT"]
    exe = out / f"smc{n}_fw_host_{precision}"
    _check(
        _run(
            [
                HOST_CC,
                *flags,
                *WARN,
                f"-DSMC_N={n}",
                f"-I{gen}",
                f"-I{RUNTIME_DIR}",
                HERE / "firmware_main.c",
                HAND_SOURCE,
                *library_sources(gen, n),
                "-lm",
                "-o",
                exe,
            ]
        ),
        f"host {precision} build",
    )
    return exe


# ---------------------------------------------------------------------------------------
# running and parsing
# ---------------------------------------------------------------------------------------
@dataclass
class Run:
    text: str
    returncode: int
    seconds: float
    header: dict = field(default_factory=dict)
    columns: list = field(default_factory=list)
    rows: list = field(default_factory=list)  # list of float lists (k, t, q.., tau.., step_tau..)
    final: list = field(default_factory=list)  # k, t, q.., qd.., z..
    scale: dict = field(default_factory=dict)
    switching: dict = field(default_factory=dict)  # name -> (changes, hash)
    calibration: dict = field(default_factory=dict)
    instructions: dict = field(default_factory=dict)  # name -> {min, mean, max, calls}
    stack: dict = field(default_factory=dict)  # name -> bytes (painted)
    decisions: dict = field(default_factory=dict)  # row k -> (hash_sim, hash_step, lattice)
    probes: list = field(default_factory=list)  # float lists: j, tau.., step_tau.., q.., qd.., z.., s.., step_s..
    instructions_line: str = ""
    hand: dict = field(default_factory=dict)  # the "hand,..." line: hand_step vs smcN_step
    costs: dict = field(default_factory=dict)  # "function case" -> {min, mean, max, calls} or {status}
    branches: dict = field(default_factory=dict)  # law -> {steps, saturated, clipped, frozen}
    done: bool = False
    errors: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.header["n"])

    def block(self, name: str) -> list:
        """Rows restricted to one group of columns (lists of n values):
        'q', 'tau', 'step_tau', 'qd', 'z', 'step_z'."""
        n = self.n
        i = ("q", "tau", "step_tau", "qd", "z", "step_z").index(name)
        return [r[2 + i * n : 2 + (i + 1) * n] for r in self.rows]

    def probe_block(self, name: str) -> list:
        """Probe columns of one group: tau, step_tau, q, qd, z, s, step_s."""
        n = self.n
        i = ("tau", "step_tau", "q", "qd", "z", "s", "step_s").index(name)
        return [r[1 + i * n : 1 + (i + 1) * n] for r in self.probes]


def _kv(fields) -> dict:
    out = {}
    for f in fields:
        if "=" in f:
            key, val = f.split("=", 1)
            out[key.strip()] = val.strip()
    return out


def parse(text: str, returncode: int = 0, seconds: float = 0.0) -> Run:
    r = Run(text, returncode, seconds)
    for line in text.splitlines():
        tag, _, rest = line.partition(",")
        if line.startswith("instructions:"):
            r.instructions_line = line
            for name, body in re.findall(r"((?:smc\d+|hand)_\w+) (min=[^;]*);", line):
                r.instructions[name] = {k: float(v) for k, v in _kv(body.split()).items()}
        elif line.startswith("stack:"):
            for name, val in re.findall(r"(smc\d+_\w+) bytes=(\d+)", line):
                r.stack[name] = int(val)
        elif tag == "smcfw":
            r.header = _kv(rest.split(","))
        elif tag == "columns":
            r.columns = rest.split(",")
        elif tag == "row":
            r.rows.append([float(v) for v in rest.split(",")])
        elif tag == "decisions":
            k, hs, hst, lat = rest.split(",")
            r.decisions[int(k)] = (hs, hst, lat == "1")
        elif tag == "probe":
            r.probes.append([float(v) for v in rest.split(",")])
        elif tag == "final":
            r.final = [float(v) for v in rest.split(",")]
        elif tag == "scale":
            r.scale = {k: float(v) for k, v in _kv(rest.split(",")).items()}
        elif tag == "switching":
            name, _, kv = rest.partition(",")
            d = _kv(kv.split(","))
            r.switching[name] = (int(d["changes"]), d["hash"])
        elif tag == "calibration":
            r.calibration = {k: float(v) for k, v in _kv(rest.split(",")).items()}
        elif tag == "hand":
            r.hand = {k: float(v) for k, v in _kv(rest.split(",")).items()}
        elif tag == "cost":
            fn, case, kv = (rest.split(",", 2) + ["", ""])[:3]
            r.costs[f"{fn} {case}"] = {
                k: float(v.split(",")[0]) if k != "status" else v for k, v in _kv(kv.split(",")).items()
            }
        elif tag == "branches":
            law, _, kv = rest.partition(",")
            r.branches[law] = {k: int(v) for k, v in _kv(kv.split(",")).items()}
        elif tag == "done":
            r.done = True
        elif tag == "error":
            r.errors.append(line)
    return r


def run_qemu(elf: Path, timeout: int = QEMU_TIMEOUT) -> Run:
    """Run the firmware under QEMU (instruction counting on); never raises on a bad exit."""
    import time

    t0 = time.perf_counter()
    try:
        proc = _run(["timeout", str(timeout), QEMU, *QEMU_ARGS, "-kernel", elf], timeout=timeout + 30)
    except subprocess.TimeoutExpired as exc:  # pragma: no cover - timeout(1) kills first
        raise FirmwareError(f"qemu did not finish in {timeout} s") from exc
    r = parse(proc.stdout, proc.returncode, time.perf_counter() - t0)
    if proc.stderr.strip():
        r.errors.append("qemu stderr: " + proc.stderr.strip()[-2000:])
    return r


def run_host(exe: Path, timeout: int = 120) -> Run:
    import time

    t0 = time.perf_counter()
    proc = _run([exe], timeout=timeout)
    return parse(proc.stdout, proc.returncode, time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------
# comparing
# ---------------------------------------------------------------------------------------
def _maxdev(a: list, b: list) -> float:
    m = 0.0
    for ra, rb in zip(a, b):
        for x, y in zip(ra, rb):
            d = abs(x - y)
            if math.isnan(d):
                return math.inf
            m = max(m, d)
    return m


def _maxabs(a: list) -> float:
    return max((abs(x) for r in a for x in r), default=0.0)


def _synchronised(target: Run, host: Run, groups: tuple, windows: tuple, unit: float) -> list:
    """Per printed row: True when the strict bound applies to it.

    Row 0 starts from the same state.  Row j > 0 qualifies when, at row j-1, the two runs'
    states (``groups``) agree within ``unit`` * scale, and the decision digests (``windows``:
    0 sim_step, 1 step) of every step in between are equal and valid: same start to rounding
    plus the same discrete decisions, through a stable loop, gives the same end to rounding."""
    ks = [r[0] for r in target.rows]
    close = []
    for j in range(len(ks)):
        ok = True
        for g in groups:
            tb, hb = target.block(g), host.block(g)
            scale = max(_maxabs(tb), _maxabs(hb))
            ok = ok and _maxdev([tb[j]], [hb[j]]) <= unit * scale
        close.append(ok)
    sync = []
    for j, k in enumerate(ks):
        if j == 0:
            sync.append(True)
            continue
        da, db = target.decisions.get(int(k)), host.decisions.get(int(k))
        same = da is not None and db is not None and da[2] and db[2] and all(da[w] == db[w] for w in windows)
        sync.append(bool(same and close[j - 1]))
    return sync


def _ok(run: Run) -> bool:
    return run.returncode == 0 and run.done and not run.errors


def compare(
    target: Run, host: Run, double: Run | None = None, ulps: float = ULPS, behaviour: float = BEHAVIOUR
) -> dict:
    """Target vs host float; the three checks of the module docstring.  ``double`` (the host
    double build) only adds the float-vs-double distance to the result, for context."""
    problems = []
    runs = (("target", target), ("host float", host)) + ((("host double", double),) if double else ())
    for name, r in runs:
        if not _ok(r):
            problems.append(f"{name} run failed (exit {r.returncode}, done={r.done}): {r.errors}")
    if problems:
        return {"ok": False, "problems": problems}
    n = target.n
    if (
        host.n != n
        or len(target.rows) != len(host.rows)
        or not target.rows
        or len(target.probes) != len(host.probes)
        or not target.probes
    ):
        return {"ok": False, "problems": ["row or probe sets differ between the runs"]}
    if [r[:2] for r in target.rows] != [r[:2] for r in host.rows]:
        problems.append("the (k, t) columns differ: the float time grid should be bit-identical")
    ratio = target.calibration.get("ticks_per_instruction", 0.0)
    if abs(ratio - TICKS_PER_INSTRUCTION) > 0.01:
        problems.append(
            f"SysTick calibration {ratio:g} ticks per instruction, expected "
            f"{TICKS_PER_INSTRUCTION} (QEMU not run with -icount shift=10?)"
        )
    unit = ulps * EPS_FLOAT

    # 1. probes: the library's arithmetic at identical inputs
    probe = {}
    for g in ("tau", "step_tau", "q", "qd", "z"):
        tp, hp = target.probe_block(g), host.probe_block(g)
        scale = max(_maxabs(tp), _maxabs(hp))
        dev = _maxdev(tp, hp)
        probe[g] = {
            "max_deviation": dev,
            "bound": unit * scale,
            "scale": scale,
            "ulps_of_scale": dev / (EPS_FLOAT * scale) if scale else 0.0,
        }
        if not dev <= probe[g]["bound"]:
            problems.append(f"probe {g}: max deviation {dev:.3e} > bound {probe[g]['bound']:.3e}")
    sg = [[(v > 0) - (v < 0) for v in r] for r in target.probe_block("s") + target.probe_block("step_s")]
    sh = [[(v > 0) - (v < 0) for v in r] for r in host.probe_block("s") + host.probe_block("step_s")]
    if sg != sh:
        problems.append("probe: sgn(S) differs at a probe (|S| within rounding of 0): change the LCG seed")

    # 2./3. the closed loop: rows where both runs took the same decisions since an agreeing row
    sync_sim = _synchronised(target, host, ("q", "qd", "z"), (0,), unit)
    sync_all = _synchronised(target, host, ("q", "qd", "z", "step_z"), (0, 1), unit)
    scales = {
        "q": max(host.scale["max_abs_q"], target.scale["max_abs_q"]),
        "tau": max(host.scale["max_abs_tau"], target.scale["max_abs_tau"]),
        "step_tau": max(host.scale["max_abs_step_tau"], target.scale["max_abs_step_tau"]),
    }
    ks = [int(r[0]) for r in target.rows]
    loop = {}
    for g, sync in (("q", sync_sim), ("tau", sync_sim), ("step_tau", sync_all)):
        tb, hb = target.block(g), host.block(g)
        strict = [j for j, s_ in enumerate(sync) if s_]
        other = [j for j, s_ in enumerate(sync) if not s_]
        e = {
            "scale": scales[g],
            "bound": unit * scales[g],
            "max_deviation": _maxdev(tb, hb),
            "rows_same_decisions": len(strict),
            "rows_other": len(other),
            "rows_other_k": [ks[j] for j in other],
            "max_deviation_same_decisions": _maxdev([tb[j] for j in strict], [hb[j] for j in strict]),
            "max_deviation_other": _maxdev([tb[j] for j in other], [hb[j] for j in other]),
        }
        e["ulps_of_scale"] = e["max_deviation"] / (EPS_FLOAT * scales[g]) if scales[g] else 0.0
        e["ulps_of_scale_same_decisions"] = (
            e["max_deviation_same_decisions"] / (EPS_FLOAT * scales[g]) if scales[g] else 0.0
        )
        if not e["max_deviation_same_decisions"] <= e["bound"]:
            problems.append(
                f"closed loop {g}: max deviation {e['max_deviation_same_decisions']:.3e} on rows "
                f"with identical sgn(S) decisions > bound {e['bound']:.3e}"
            )
        if g != "step_tau":  # the open-loop smcN_step's z has no restoring force: reported only
            e["other_bound"] = behaviour * scales[g]
            if other and not e["max_deviation_other"] <= e["other_bound"]:
                problems.append(
                    f"closed loop {g}: max deviation {e['max_deviation_other']:.3e} on rows after "
                    f"differing sgn(S) decisions > {behaviour:g} * scale = {e['other_bound']:.3e}"
                )
        if double is not None:
            e["host_vs_double"] = _maxdev(hb, double.block(g))
        loop[g] = e
    fin = {
        "q": _maxdev([target.final[2 : 2 + n]], [host.final[2 : 2 + n]]),
        "qd": _maxdev([target.final[2 + n : 2 + 2 * n]], [host.final[2 + n : 2 + 2 * n]]),
        "z": _maxdev([target.final[2 + 2 * n :]], [host.final[2 + 2 * n :]]),
    }
    return {
        "ok": not problems,
        "problems": problems,
        "n": n,
        "rows": len(target.rows),
        "every": int(target.header.get("every", 0)),
        "probes": len(target.probes),
        "ulps": ulps,
        "behaviour": behaviour,
        "eps_float": EPS_FLOAT,
        "probe": probe,
        "closed_loop": loop,
        "final_deviation": fin,
        "switching_changes": {
            "target": {k: v[0] for k, v in target.switching.items()},
            "host": {k: v[0] for k, v in host.switching.items()},
        },
        "same_decisions": all(sync_all),
        "bit_identical_rows": target.rows == host.rows,
        "bit_identical_probes": target.probes == host.probes,
    }


HAND_GROUPS = ("loop_tau", "probe_tau", "probe_tau_sw", "probe_s", "probe_z")


def compare_hand(r: Run, ulps: float = ULPS, eps: float = EPS_FLOAT) -> dict:
    """hand_step (hand_ctrl.c) against smcN_step in one float run, from its "hand,..." line.

    Both are fed the same inputs and z; they compute the same law by different formulas
    (closed form or recursive Newton-Euler against CasADi's expression graph), so they agree
    to rounding: per group (the loop's torques, the probes' tau, tau_sw, s and z_next where
    both took the same sgn(S) decision) max |difference| <= ulps * eps * scale, scale = the
    largest |smcN_step value| of the group, as for the target-vs-host comparison.  A hand_setup
    that refuses the parameters (another law, general link terms), an error of hand_step or
    no call at all is a problem."""
    h = r.hand
    if not h:
        return {"ok": False, "problems": ["no hand,... line (hand_step not run)"]}
    problems = []
    if h.get("setup") != 0:
        problems.append(f"hand_setup refused the parameters (status {h.get('setup'):.0f})")
    if not h.get("calls", 0) > 0 or h.get("errors", 0) != 0:
        problems.append(f"hand_step: {h.get('calls', 0):.0f} calls, {h.get('errors', 0):.0f} errors")
    groups = {}
    for g in HAND_GROUPS:
        dev, scale = h.get(f"{g}_dev", math.nan), h.get(f"{g}_scale", 0.0)
        bound = ulps * eps * scale
        groups[g] = {
            "max_deviation": dev,
            "scale": scale,
            "bound": bound,
            "ulps_of_scale": dev / (eps * scale) if scale else math.nan,
        }
        if not (scale > 0.0 and dev <= bound):
            problems.append(f"hand_step vs smcN_step {g}: max deviation {dev:.3e} > bound {bound:.3e}")
    return {
        "ok": not problems,
        "problems": problems,
        "groups": groups,
        "sgn_differ": h.get("probe_sgn_differ", 0.0),
        "calls": h.get("calls", 0.0),
    }


def cost_problems(costs: dict, branches: dict, n: int) -> list:
    """What the firmware's cost campaign (run_costs in firmware_main.c) failed to cover: a law
    whose setup was refused, a step that did not saturate the torque, or (dynamic sliding mode)
    did not clip z at z_max or freeze z while saturated; no dynamics figures."""
    problems = [f"{k}: status {v['status']}" for k, v in costs.items() if "status" in v]
    for law, b in branches.items():
        need = ("saturated", "clipped", "frozen") if law.startswith("dsmc") else ("saturated",)
        problems += [f"cost inputs of {law}: no step took the {what} branch" for what in need if not b.get(what)]
    for fn in ("forward_dynamics", "inverse_dynamics"):
        if not costs.get(f"smc{n}_{fn} plant", {}).get("calls"):
            problems.append(f"no instruction count of smc{n}_{fn}")
    if not branches:
        problems.append("no cost campaign output (cost,... / branches,... lines)")
    return problems


def format_costs(costs: dict, branches: dict) -> str:
    """Instructions per call of the cost campaign, one line per function and case."""
    lines = []
    for key, c in costs.items():
        fn, _, case = key.partition(" ")
        if "status" in c:
            lines.append(f"  {fn:<24} {case:<26} refused: status {c['status']}")
        elif c.get("calls"):
            lines.append(
                f"  {fn:<24} {case:<26} {c['min']:>7.0f} {c['mean']:>9.1f} {c['max']:>7.0f} {c['calls']:>6.0f}"
            )
    head = f"  {'function':<24} {'law / case':<26} {'min':>7} {'mean':>9} {'max':>7} {'calls':>6}"
    cov = "; ".join(
        f"{law}: {b.get('saturated', 0)} saturated, {b.get('clipped', 0)} clipped, "
        f"{b.get('frozen', 0)} frozen of {b.get('steps', 0)} steps"
        for law, b in branches.items()
    )
    return "\n".join([head] + lines + [f"  branches taken (joint-steps): {cov}"])


def format_comparison(c: dict) -> str:
    if "closed_loop" not in c:
        return "qemu compare: FAILED\n  " + "\n  ".join(c["problems"])
    lines = [
        f"qemu compare n={c['n']}: Cortex-M4F (QEMU, newlib) vs host float (gcc, glibc); "
        f"bound = {c['ulps']:g} * 2^-23 * scale, scale = largest |value| of the group"
    ]
    lines.append(
        f"  probes: {c['probes']} one-step calls at identical inputs (bit-identical: {c['bit_identical_probes']})"
    )
    for g, e in c["probe"].items():
        lines.append(
            f"    {g:9s} max |dev| {e['max_deviation']:.3e} <= {e['bound']:.3e}  "
            f"({e['ulps_of_scale']:.3f} ulp of scale {e['scale']:.4g})"
        )
    lp = c["closed_loop"]
    if c["same_decisions"]:
        state = "identical sgn(S) decisions at every RK4 stage and step"
    else:

        def _rows(ks):
            return f"{len(ks)} rows" + (f" from k = {ks[0]}" if ks else "")

        state = (
            f"after differing sgn(S) decisions: sim_step {_rows(lp['q']['rows_other_k'])}, "
            f"with step {_rows(lp['step_tau']['rows_other_k'])}"
        )
    lines.append(f"  closed loop: {c['rows']} rows (every {c['every']} steps); {state}")
    for g, e in lp.items():
        s = (
            f"    {g:9s} same decisions: max |dev| {e['max_deviation_same_decisions']:.3e} <= {e['bound']:.3e} "
            f"({e['ulps_of_scale_same_decisions']:.2f} ulp of scale {e['scale']:.4g})"
        )
        if e["rows_other"]:
            s += f"; other rows: {e['max_deviation_other']:.3e}"
            s += f" <= {e['other_bound']:.3e}" if "other_bound" in e else " (open loop: reported only)"
        if "host_vs_double" in e:
            s += f"; host float vs double {e['host_vs_double']:.3e}"
        lines.append(s)
    f = c["final_deviation"]
    lines.append(f"  final state (t = 10 s): |dev| q {f['q']:.3e}  qd {f['qd']:.3e}  z {f['z']:.3e}")
    lines.append("  OK" if c["ok"] else "  MISMATCH:\n    " + "\n    ".join(c["problems"]))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# static facts of the library objects: size, stack, FMA, double arithmetic
# ---------------------------------------------------------------------------------------
def sizes(objects) -> dict:
    """Berkeley .text/.data/.bss summed over the objects (arm-none-eabi-size -t)."""
    out = _check(_run([ARM_SIZE, "-t", *objects]), "size").stdout.splitlines()
    total = out[-1].split()
    return {"text": int(total[0]), "data": int(total[1]), "bss": int(total[2])}


def stack_usage(su_files) -> dict:
    """{function: (bytes, qualifier)} from -fstack-usage files."""
    out = {}
    for p in su_files:
        for line in Path(p).read_text().splitlines():
            parts = line.split("\t")
            if len(parts) >= 3:
                func = parts[0].rsplit(":", 1)[-1]
                out[func] = (int(parts[1]), parts[2])
    return out


_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"')
INDIRECT = "__indirect_call"


def call_graph(ci_files) -> tuple:
    """(frames, edges, files) from -fcallgraph-info=su: frames {fn: bytes, or None for a
    function defined elsewhere (newlib)}, edges {fn: set of callees}, files {fn: source}."""
    frames, edges, files = {}, {}, {}
    for p in ci_files:
        text = Path(p).read_text()
        for title, label in _NODE.findall(text):
            parts = label.split("\\n")
            m = re.search(r"(\d+) bytes", label)
            if m:
                frames[title] = int(m.group(1))
                if len(parts) > 1:
                    files[title] = parts[1].rsplit(":", 2)[0]
            else:
                frames.setdefault(title, None)
        for src, dst in _EDGE.findall(text):
            edges.setdefault(src, set()).add(dst)
    return frames, edges, files


def _short(fn: str) -> str:
    return fn.rsplit(":", 1)[-1]


def worst_path(root: str, frames: dict, edges: dict, files: dict) -> dict:
    """Deepest static stack path from root over the library's own frames.

    An indirect call (the API calls its kernels through pointers chosen by the law) is resolved
    to the ``call_*`` trampolines of the caller's source file, the functions whose addresses the
    API takes: for ``smcN_step`` those of the step kernels (``call_smcN_k_step_*``), for
    ``smcN_sim_step`` those of the sim kernels (``call_smcN_k_sim_*``), all of them for any
    other caller or when no name matches (a naming convention of templates/smc.c.j2).  Functions
    without frame information (newlib's sinf, cosf, memcpy, ...)
    count 0 and are listed in ``externals``: the static figure is a bound on the library's
    frames only; the painted measurement on the target includes everything."""
    externals, memo = set(), {}

    def callees(fn):
        out = set()
        for c in edges.get(fn, ()):
            if c == INDIRECT:
                tramp = {t for t in frames if files.get(t) == files.get(fn) and _short(t).startswith("call_")}
                m = re.fullmatch(r"smc(\d+)_(sim_step|step)", _short(fn))
                if m:
                    kind = "sim" if m.group(2) == "sim_step" else "step"
                    narrow = {t for t in tramp if _short(t).startswith(f"call_smc{m.group(1)}_k_{kind}_")}
                    tramp = narrow or tramp
                out |= tramp
            else:
                out.add(c)
        return sorted(out)

    def visit(fn, stack):
        if fn in memo:
            return memo[fn]
        own = frames.get(fn)
        if own is None:
            externals.add(_short(fn))
            return 0, [_short(fn)]
        best = (0, [])
        for c in callees(fn):
            if c in stack:
                raise FirmwareError(f"recursion through {c}: no static stack bound")
            sub = visit(c, stack | {c})
            if sub[0] > best[0] or not best[1]:
                best = sub
        memo[fn] = (own + best[0], [_short(fn)] + best[1])
        return memo[fn]

    total, path = visit(root, {root})
    return {"bytes": total, "path": path, "externals": sorted(externals)}


def static_stack(ci_files, n: int) -> dict:
    frames, edges, files = call_graph(ci_files)
    return {name: worst_path(f"smc{n}_{name}", frames, edges, files) for name in ("sim_step", "step")}


def linked_library_size(map_file: Path, lib_dir: Path) -> dict:
    """.text (code + rodata) / .data / .bss of the library's input sections that the linker kept
    (-ffunction-sections, --gc-sections: unused laws and helpers are dropped)."""
    text = Path(map_file).read_text()
    text = text[text.find("Linker script and memory map") :]
    out = {"text": 0, "data": 0, "bss": 0}
    lib = str(Path(lib_dir).resolve())
    pending = None
    row = re.compile(r"^\s*(\S+)?\s+0x[0-9a-fA-F]+\s+0x([0-9a-fA-F]+)\s+(\S+\.o)\s*$")
    for line in text.splitlines():
        m = row.match(line)
        if m is None:
            t = line.strip()
            pending = t if t.startswith(".") and " " not in t else None
            continue
        name = m.group(1) or pending
        pending = None
        if name is None or not str(Path(m.group(3)).resolve()).startswith(lib):
            continue
        size = int(m.group(2), 16)
        if name.startswith((".text", ".rodata")):
            out["text"] += size
        elif name.startswith(".data"):
            out["data"] += size
        elif name.startswith((".bss", "COMMON")):
            out["bss"] += size
    return out


def link_size_firmware(gen: Path, n: int, lib_objects, out: Path, with_sim: bool, with_estimator: bool = False) -> dict:
    """Link size_main.c (smcN_setup + smcN_step, with_sim: + smcN_sim_step) against the library
    objects with --gc-sections (newlib's nosys stubs: linked, never run).

    Returns the library's share that the linker kept (``library``), the whole ELF (``elf``,
    newlib and libm included) and the kernels kept (``kernels``, from the ELF's symbols)."""
    out = Path(out)
    tag = ("step_sim" if with_sim else "step") + ("_est" if with_estimator else "")
    elf = out / f"size_{tag}.elf"
    mapf = out / f"size_{tag}.map"
    flags = (
        _target_flags(gen, n)
        + (["-DSIZE_WITH_SIM"] if with_sim else [])
        + (["-DSIZE_WITH_ESTIMATOR"] if with_estimator else [])
    )
    _check(
        _run(
            [
                ARM_CC,
                *flags,
                HERE / "size_main.c",
                *lib_objects,
                "--specs=nosys.specs",
                "-Wl,--gc-sections",
                f"-Wl,-Map={mapf}",
                "-lm",
                "-o",
                elf,
            ]
        ),
        f"link {elf.name}",
    )
    declared = re.findall(
        rf"^int (smc{n}_k_\w+)\(const casadi_real\*\* arg,", (Path(gen) / f"smc{n}_kernels.h").read_text(), flags=re.M
    )
    syms = set(_check(_run([ARM_NM, elf]), "nm").stdout.split())
    # a kernel is kept when its CasADi entry point or its direct form (NAME_direct, which the
    # API calls for the step and derive kernels) is linked
    kernels = sorted(k for k in declared if k in syms or f"{k}_direct" in syms)
    return {"library": linked_library_size(mapf, Path(lib_objects[0]).parent), "elf": sizes([elf]), "kernels": kernels}


def link_size_hand(gen: Path, n: int, out: Path) -> dict:
    """The hand-written controller's firmware: size_main.c with SIZE_HAND (hand_setup +
    hand_step of hand_ctrl.c, compiled with the library's flags into out/hand/) linked with
    --gc-sections; returns what the linker kept of hand_ctrl.o (``library``), the whole ELF
    (``elf``) and which implementation it is (``kind``: closed form at n = 2, else RNEA)."""
    out = Path(out)
    (out / "hand").mkdir(parents=True, exist_ok=True)
    flags = _target_flags(gen, n)
    obj = out / "hand" / (HAND_SOURCE.stem + ".o")
    _check(_run([ARM_CC, *flags, "-c", HAND_SOURCE, "-o", obj]), f"cross-compile {HAND_SOURCE.name}")
    elf, mapf = out / "size_hand.elf", out / "size_hand.map"
    _check(
        _run(
            [
                ARM_CC,
                *flags,
                "-DSIZE_HAND",
                HERE / "size_main.c",
                obj,
                "--specs=nosys.specs",
                "-Wl,--gc-sections",
                f"-Wl,-Map={mapf}",
                "-lm",
                "-o",
                elf,
            ]
        ),
        f"link {elf.name}",
    )
    return {
        "library": linked_library_size(mapf, obj.parent),
        "elf": sizes([elf]),
        "kind": "closed form" if n == 2 else "RNEA",
        "source": "tools/cortexm/c/hand_ctrl.c",
    }


def link_all_firmware(gen: Path, n: int, lib_objects, out: Path) -> Path:
    """size_main.c linked with every library function kept (no --gc-sections): the ELF whose
    disassembly gives the C library functions the library can call (stack analysis)."""
    out = Path(out)
    elf = out / "stack_all.elf"
    _check(
        _run(
            [
                ARM_CC,
                *_target_flags(gen, n),
                "-DSIZE_WITH_SIM",
                HERE / "size_main.c",
                *lib_objects,
                "--specs=nosys.specs",
                "-lm",
                "-o",
                elf,
            ]
        ),
        f"link {elf.name}",
    )
    return elf


def worst_stack(gen: Path, n: int, lib_objects, out: Path) -> dict:
    """Worst-case stack of every exported function (tools/cortexm/stack.py): the library's
    -fstack-usage frames over its -fcallgraph-info graph, indirect calls resolved to every
    address-taken function, newlib's frames from the disassembly; plus the header's
    function-pointer parameters (must be none)."""
    import stack as S

    objs = [Path(o) for o in lib_objects]
    elf = link_all_firmware(gen, n, objs, out)
    r = S.analyse(
        objs, [o.with_suffix(".su") for o in objs], [o.with_suffix(".ci") for o in objs], elf, ARM_NM, ARM_OBJDUMP
    )
    fp = S.function_pointer_parameters(Path(gen) / f"smc{n}.h")
    if fp:
        r["problems"].append(f"smc{n}.h declares function-pointer parameters: {fp}")
    return r


def fma_instructions(objects) -> int:
    """Count of fused multiply-add instructions in the objects (contraction check)."""
    text = _check(_run([ARM_OBJDUMP, "-d", *objects]), "objdump").stdout
    return len(re.findall(r"\bv(fma|fms|fnma|fnms)\.", text))


def double_helpers(objects) -> list:
    """Undefined soft-double helpers (__aeabi_d*) the objects need: none in a float-clean build."""
    text = _check(_run([ARM_NM, "-u", *objects]), "nm").stdout
    return sorted({s for s in text.split() if s.startswith("__aeabi_d") or s in ("__aeabi_f2d", "__aeabi_d2f")})


def dump_json(obj, path: Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")
