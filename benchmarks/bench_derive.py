#!/usr/bin/env python
"""Benchmark the symbolic derivation: smcgen's structured route vs sympy's LagrangesMethod.

Prints, for a planar n-link chain with symbolic parameters (l, m, lc, I per link, g):

1. our structured derivation (``derive_dynamics``): seconds (median of fresh runs) and the
   expression size of H, M and G;
2. ``sympy.physics.mechanics.LagrangesMethod`` on the same chain for small n, each n in its
   own subprocess with a time cap on the derivation itself (default 60 s; interpreter start-up
   and imports excluded), and the ratio LagrangesMethod time / ours; for n <= 3 the
   LagrangesMethod mass matrix and forcing are checked numerically against our H and
   -(M qd + G) at a random point, so that both sides derive the same thing;
3. the cost of a second, cached call ``derive_dynamics(2)``.

Usage::

    python benchmarks/bench_derive.py [--quick] [--json PATH] [--timeout SECONDS]

Expression size is the number of tree nodes, ``len(list(sympy.preorder_traversal(e)))``
summed over the matrix entries (a subtree that occurs several times counts each time).
``sympy.count_ops`` is about ten times slower (several seconds at n = 20), so it is not used.

Every timed run starts with ``sympy.core.cache.clear_cache()`` after a small warm-up
derivation, in the parent for our derivation and in the child for LagrangesMethod, so that
neither side is helped by sympy's global cache or hurt by one-time import costs.

Exit status: 0, or 1 if a numerical cross-check fails.  The n = 6 speed-up target (>= 100x)
is reported but does not change the exit status (timings are machine-dependent).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402

from derive.model.dynamics import derive_dynamics  # noqa: E402

FULL_N = (1, 2, 3, 4, 6, 8, 10, 12, 16, 20)
QUICK_N = (1, 2, 3, 4, 6)
FULL_LM_MAX, QUICK_LM_MAX = 6, 4
FULL_TIMEOUT, QUICK_TIMEOUT = 60.0, 10.0
VERIFY_MAX_N = 3
TARGET_N, TARGET_RATIO = 6, 100.0
CHECK_RTOL = 1e-9


def fmt(x: float | None) -> str:
    """Three significant digits."""
    return "-" if x is None else f"{x:.3g}"


def runs_for(n: int, quick: bool) -> int:
    if quick:
        return 3 if n <= 6 else 1
    if n <= 8:
        return 5
    if n <= 12:
        return 3
    return 1


def tree_size(mat) -> int:
    """Number of expression-tree nodes summed over the entries of a matrix."""
    return sum(sum(1 for _ in sp.preorder_traversal(e)) for e in mat)


# --------------------------------------------------------------------------------------------
# sympy.physics.mechanics reference
# --------------------------------------------------------------------------------------------
def lagranges_chain(n: int):
    """Planar n-link chain by LagrangesMethod; returns (LagrangesMethod, q, parameter symbols).

    Relative joint angles q_i (frame A_i rotated by q_i about A_{i-1}.z), link i a RigidBody of
    mass m_i with centre of mass lc_i along A_i.x and inertia I_i about it (axis z), the next
    joint at l_i along A_i.x, gravity g along -N.y.  Symbols (names and assumptions) are the
    same as in derive.model.dynamics.  No simplification anywhere.
    """
    import sympy.physics.mechanics as me

    q = me.dynamicsymbols(f"q1:{n + 1}")
    l = sp.symbols(f"l1:{n + 1}", positive=True)
    m = sp.symbols(f"m1:{n + 1}", positive=True)
    lc = sp.symbols(f"lc1:{n + 1}", real=True)
    inertias = sp.symbols(f"I1:{n + 1}", nonnegative=True)
    g = sp.Symbol("g", real=True)
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    prev, joint, bodies = N, O, []
    for k in range(n):
        A = prev.orientnew(f"A{k + 1}", "Axis", (q[k], prev.z))
        com = joint.locatenew(f"G{k + 1}", lc[k] * A.x)
        com.v2pt_theory(joint, N, A)
        body = me.RigidBody(f"B{k + 1}", com, A, m[k], (me.inertia(A, 0, 0, inertias[k]), com))
        body.potential_energy = m[k] * g * com.pos_from(O).dot(N.y)
        bodies.append(body)
        tip = joint.locatenew(f"P{k + 1}", l[k] * A.x)
        tip.v2pt_theory(joint, N, A)
        prev, joint = A, tip
    L = me.Lagrangian(N, *bodies)
    return me.LagrangesMethod(L, q), q, (l, m, lc, inertias, g)


def run_lagranges(n: int):
    """Build, form the equations and extract the mass matrix and forcing."""
    lm, q, params = lagranges_chain(n)
    lm.form_lagranges_equations()
    return lm.mass_matrix, lm.forcing, q, params


def verify(n: int, mass_matrix, forcing, q, params, seed: int = 12345) -> dict:
    """Relative errors of the LagrangesMethod result against ours at a random point."""
    import sympy.physics.mechanics as me

    rng = np.random.default_rng(seed + n)
    qv = rng.uniform(-np.pi, np.pi, n)
    qdv = rng.uniform(-2.0, 2.0, n)
    l, m, lc, inertias, g = params
    pvals = {}
    for syms, lo, hi in ((l, 0.3, 1.2), (m, 0.5, 3.0), (lc, 0.1, 0.6), (inertias, 0.01, 0.3)):
        for s in syms:
            pvals[s.name] = float(rng.uniform(lo, hi))
    pvals[g.name] = 9.81
    t = me.dynamicsymbols._t
    sub_lm = {s: pvals[s.name] for s in (*l, *m, *lc, *inertias, g)}
    for k in range(n):
        sub_lm[q[k].diff(t)] = float(qdv[k])
        sub_lm[q[k]] = float(qv[k])
    H_lm = np.array(mass_matrix.xreplace(sub_lm).evalf(), dtype=float)
    F_lm = np.array(forcing.xreplace(sub_lm).evalf(), dtype=float).reshape(n)

    ours = derive_dynamics(n)
    sub = {s: pvals[s.name] for s in ours.params}
    sub.update({s: float(v) for s, v in zip(ours.q, qv)})
    sub.update({s: float(v) for s, v in zip(ours.qd, qdv)})
    H = np.array(ours.H.xreplace(sub).evalf(), dtype=float)
    Mq = np.array(ours.M.xreplace(sub).evalf(), dtype=float) @ qdv
    G = np.array(ours.G.xreplace(sub).evalf(), dtype=float).reshape(n)
    F = -(Mq + G)  # LagrangesMethod: mass_matrix * qdd = forcing (no applied torques)
    err_H = float(np.max(np.abs(H_lm - H)) / max(np.max(np.abs(H)), 1e-300))
    err_F = float(np.max(np.abs(F_lm - F)) / max(np.max(np.abs(F)), 1e-300))
    return {"H_rel_err": err_H, "forcing_rel_err": err_F, "ok": bool(err_H < CHECK_RTOL and err_F < CHECK_RTOL)}


class _CapExceeded(Exception):
    pass


def _on_alarm(signum, frame):
    raise _CapExceeded


def lm_child(n: int, do_verify: bool, cap: float) -> None:
    """Entry point of the subprocess: print one JSON line with the result for this n.

    The cap is enforced here with SIGALRM, so that it covers the derivation only (not the
    interpreter start-up, imports and warm-up); the parent keeps a looser hard timeout.
    """
    import signal

    run_lagranges(1)  # warm-up: one-time costs of sympy.physics.mechanics
    sp.core.cache.clear_cache()
    use_alarm = hasattr(signal, "setitimer")
    if use_alarm:
        signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, cap)
    t0 = time.perf_counter()
    try:
        mass_matrix, forcing, q, params = run_lagranges(n)
    except _CapExceeded:
        print(json.dumps({"n": n, "status": "timeout", "seconds": None, "timeout": cap}), flush=True)
        return
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
    seconds = time.perf_counter() - t0
    out = {
        "n": n,
        "status": "ok",
        "seconds": seconds,
        "size_mass_matrix": tree_size(mass_matrix),
        "size_forcing": tree_size(forcing),
    }
    if do_verify:
        out["check"] = verify(n, mass_matrix, forcing, q, params)
    print(json.dumps(out), flush=True)


def lm_in_subprocess(n: int, timeout: float, do_verify: bool) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--_lm-child", str(n), "--timeout", repr(timeout)]
    if do_verify:
        cmd.append("--_verify")
    wall0 = time.perf_counter()
    try:  # hard limit: the cap plus slack for start-up, warm-up and the numerical check
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 60.0, cwd=str(ROOT))
    except subprocess.TimeoutExpired:  # subprocess.run kills the child it started
        return {"n": n, "status": "timeout", "seconds": None, "timeout": timeout}
    wall = time.perf_counter() - wall0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return {"n": n, "status": "error", "seconds": None, "error": " | ".join(tail)}
    res = json.loads(lines[-1])
    res["wall_seconds"] = wall
    return res


# --------------------------------------------------------------------------------------------
# our derivation
# --------------------------------------------------------------------------------------------
def bench_ours(n: int, runs: int) -> dict:
    times = []
    model = None
    for _ in range(runs):
        sp.core.cache.clear_cache()
        t0 = time.perf_counter()
        model = derive_dynamics.__wrapped__(n)
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    sizes = {"H": tree_size(model.H), "M": tree_size(model.M), "G": tree_size(model.G)}
    size_seconds = time.perf_counter() - t0
    return {
        "n": n,
        "seconds": statistics.median(times),
        "runs": runs,
        "all_seconds": times,
        "size_H": sizes["H"],
        "size_M": sizes["M"],
        "size_G": sizes["G"],
        "size_total": sum(sizes.values()),
        "size_seconds": size_seconds,
    }


def bench_cache() -> dict:
    derive_dynamics.cache_clear()
    sp.core.cache.clear_cache()
    t0 = time.perf_counter()
    first = derive_dynamics(2)
    t1 = time.perf_counter()
    second = derive_dynamics(2)
    t2 = time.perf_counter()
    return {"first_seconds": t1 - t0, "second_seconds": t2 - t1, "same_object": first is second}


# --------------------------------------------------------------------------------------------
def header() -> dict:
    return {
        "python": platform.python_version(),
        "sympy": sp.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpus": os.cpu_count(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help=f"n in {QUICK_N}, LagrangesMethod only for n <= {QUICK_LM_MAX}, {QUICK_TIMEOUT:g} s cap",
    )
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    ap.add_argument(
        "--timeout",
        type=float,
        default=None,
        help=f"cap per n for LagrangesMethod, seconds (default {FULL_TIMEOUT:g}, --quick {QUICK_TIMEOUT:g})",
    )
    ap.add_argument("--_lm-child", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--_verify", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args._lm_child is not None:
        lm_child(args._lm_child, args._verify, args.timeout if args.timeout is not None else FULL_TIMEOUT)
        return 0

    quick = args.quick
    ns = QUICK_N if quick else FULL_N
    lm_max = QUICK_LM_MAX if quick else FULL_LM_MAX
    timeout = args.timeout if args.timeout is not None else (QUICK_TIMEOUT if quick else FULL_TIMEOUT)
    hdr = header()
    print(
        f"# bench_derive: python {hdr['python']}, sympy {hdr['sympy']}, numpy {hdr['numpy']}, "
        f"{hdr['platform']}, {hdr['cpus']} cpus{' (quick)' if quick else ''}"
    )
    wall0 = time.perf_counter()

    # --- ours -------------------------------------------------------------------------------
    derive_dynamics.__wrapped__(1)  # warm-up
    print("\nStructured derivation (derive_dynamics, fresh: lru_cache bypassed, sympy cache cleared)")
    print("size = expression-tree nodes (preorder_traversal) summed over entries")
    cols = (
        f"{'n':>3}  {'seconds':>9}  {'runs':>4}  {'size H':>9}  {'size M':>9}  {'size G':>7}  "
        f"{'size total':>10}  {'size s':>7}"
    )
    print(cols)
    print("-" * len(cols))
    ours = {}
    for n in ns:
        r = bench_ours(n, runs_for(n, quick))
        ours[n] = r
        print(
            f"{n:>3}  {fmt(r['seconds']):>9}  {r['runs']:>4}  {r['size_H']:>9}  {r['size_M']:>9}  "
            f"{r['size_G']:>7}  {r['size_total']:>10}  {fmt(r['size_seconds']):>7}",
            flush=True,
        )

    # --- LagrangesMethod ------------------------------------------------------------------
    print(
        f"\nsympy.physics.mechanics.LagrangesMethod (form_lagranges_equations + mass_matrix + "
        f"forcing, no simplification; subprocess per n, cap {timeout:g} s)"
    )
    print(f"check (n <= {VERIFY_MAX_N}): max relative error vs our H and -(M qd + G) at a random point")
    cols = f"{'n':>3}  {'ours s':>9}  {'LM s':>9}  {'LM/ours':>9}  {'LM size MM':>10}  {'LM size F':>10}  check"
    print(cols)
    print("-" * len(cols))
    lagr, ratios = {}, {}
    checks_ok = True
    for n in [k for k in ns if k <= lm_max]:
        r = lm_in_subprocess(n, timeout, n <= VERIFY_MAX_N)
        lagr[n] = r
        if r["status"] == "ok":
            ratios[n] = r["seconds"] / ours[n]["seconds"]
            lm_s, ratio = fmt(r["seconds"]), fmt(ratios[n]) + "x"
            smm, sf = str(r["size_mass_matrix"]), str(r["size_forcing"])
        else:
            lm_s, ratio, smm, sf = r["status"], "-", "-", "-"
            if r["status"] == "timeout":
                ratio = f">{fmt(timeout / ours[n]['seconds'])}x"
        chk = "-"
        if "check" in r:
            c = r["check"]
            chk = f"{'ok' if c['ok'] else 'MISMATCH'} (H {c['H_rel_err']:.1e}, F {c['forcing_rel_err']:.1e})"
            checks_ok &= c["ok"]
        elif r["status"] == "error":
            chk = r.get("error", "")[:80]
        print(f"{n:>3}  {fmt(ours[n]['seconds']):>9}  {lm_s:>9}  {ratio:>9}  {smm:>10}  {sf:>10}  {chk}", flush=True)

    # --- target, cache ------------------------------------------------------------------------
    if TARGET_N in lagr:
        r = lagr[TARGET_N]
        if r["status"] == "ok":
            met = ratios[TARGET_N] >= TARGET_RATIO
            target = {"n": TARGET_N, "ratio": ratios[TARGET_N], "required": TARGET_RATIO, "met": met}
            verdict = f"{fmt(ratios[TARGET_N])}x -> {'met' if met else 'NOT met'}"
        elif r["status"] == "timeout":
            lower = timeout / ours[TARGET_N]["seconds"]
            met = lower >= TARGET_RATIO
            target = {"n": TARGET_N, "ratio_lower_bound": lower, "required": TARGET_RATIO, "met": met}
            verdict = f"LagrangesMethod timed out, ratio > {fmt(lower)}x -> {'met' if met else 'undecided'}"
        else:
            target = {"n": TARGET_N, "required": TARGET_RATIO, "met": None}
            verdict = "LagrangesMethod failed, not evaluated"
    else:
        target = {"n": TARGET_N, "required": TARGET_RATIO, "met": None}
        verdict = f"not evaluated (LagrangesMethod not run at n = {TARGET_N})"
    print(f"\ntarget LagrangesMethod/ours >= {TARGET_RATIO:g}x at n = {TARGET_N}: {verdict}")

    cache = bench_cache()
    print(
        f"derive_dynamics(2): first call {fmt(cache['first_seconds'])} s, second (cached) call "
        f"{fmt(cache['second_seconds'])} s, same object: {cache['same_object']}"
    )
    total = time.perf_counter() - wall0
    print(f"total benchmark wall time {fmt(total)} s")
    if not checks_ok:
        print("ERROR: LagrangesMethod and derive_dynamics disagree numerically", file=sys.stderr)

    if args.json:
        result = {
            "header": hdr,
            "quick": quick,
            "timeout_seconds": timeout,
            "size_measure": "preorder_traversal tree nodes summed over matrix entries",
            "ours": [ours[n] for n in ns],
            "lagranges_method": [lagr[n] for n in sorted(lagr)],
            "ratio_lm_over_ours": {str(n): v for n, v in ratios.items()},
            "target": target,
            "cache": cache,
            "checks_ok": checks_ok,
            "total_seconds": total,
        }
        path = Path(args.json)
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {path}")
    return 0 if checks_ok else 1


if __name__ == "__main__":
    sys.exit(main())
