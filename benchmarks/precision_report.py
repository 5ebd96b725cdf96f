"""Float versus double: how far the float build of the generated C drifts from the double one.

    .venv/bin/python benchmarks/precision_report.py            # paper case, three readings, 10 s
    .venv/bin/python benchmarks/precision_report.py --T 2 --json out.json

Runs the paper's case (Table A: nominal controls actual, alpha = [2, 2], W = [1, 3],
dt = 1e-3) with the C engine (``derive.sim.csim.simulate_c``) compiled in double and in float
(``-DSMC_REAL_FLOAT``), for each switching reading, and prints per reading: the largest
|dq|, |dqd| and |dtau| over the run, when and at which joint each occurs, the rows at which
the two runs' stage-1 sgn(S) differ (count, first one), the first jump of |dtau_sw| past
1e-4 N m (the signature of a sign flip at any RK4 stage), and the largest |dq| before the first
differing row.  Writes everything to
``build/precision.json`` (or ``--json``).  The bounds these are tested against are derived in
``tests/test_precision.py``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from derive import PlanarChain  # noqa: E402
from derive.atomic import atomic_file  # noqa: E402
from derive.model.spec import SWITCHING_READINGS  # noqa: E402
from derive.sim.csim import simulate_c  # noqa: E402

ALPHA, W, DT = [2.0, 2.0], [1.0, 3.0], 1e-3


def _where(err: np.ndarray, t: np.ndarray) -> dict:
    k, j = np.unravel_index(int(np.argmax(err)), err.shape)
    return {
        "max": float(err[k, j]),
        "t": float(t[k]),
        "joint": int(j) + 1,
        "per_joint": [float(v) for v in err.max(axis=0)],
    }


def measure(switching: str, T: float) -> dict:
    nom, act = PlanarChain.paper_nominal(), PlanarChain.paper_actual()
    t0 = time.perf_counter()
    d = simulate_c(nom, act, ALPHA, W, switching, dt=DT, T=T, precision="double")
    f = simulate_c(nom, act, ALPHA, W, switching, dt=DT, T=T, precision="float")
    seconds = time.perf_counter() - t0
    finite = bool(np.all(np.isfinite(f.columns())))
    mism = np.nonzero(np.any(np.sign(f.s) != np.sign(d.s), axis=1))[0]
    eq = np.abs(f.q - d.q)
    first = int(mism[0]) if len(mism) else None
    # a sign flip at one RK4 stage moves z by >= (1/3) dt min|z'| (3e-4 here), far above the
    # smooth float error of tau_sw (~1e-6): the first jump of |dtau_sw| past 1e-4 dates the
    # first flip, also when it happened at stage 2-4 only (invisible in the stage-1 S record)
    jump = np.nonzero(np.abs(f.tausw - d.tausw).max(axis=1) > 1e-4)[0]
    return {
        "switching": switching,
        "finite": finite,
        "q": _where(eq, d.t),
        "qd": _where(np.abs(f.qd - d.qd), d.t),
        "tau": _where(np.abs(f.tau - d.tau), d.t),
        "tau_sw": _where(np.abs(f.tausw - d.tausw), d.t),
        "max_abs_tau_double": float(np.abs(d.tau).max()),
        "sgn_mismatch_rows": int(len(mism)),
        "first_mismatch_t": None if first is None else float(d.t[first]),
        "first_flip_t": float(d.t[jump[0]]) if len(jump) else None,
        "max_dq_before_first_mismatch": float(eq[: (first if first is not None else len(eq))].max()),
        "seconds": seconds,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=float, default=10.0, help="duration [s] (default 10)")
    ap.add_argument("--json", type=Path, default=ROOT / "build" / "precision.json", help="output file")
    args = ap.parse_args(argv)
    print(
        f"float vs double, paper case (Table A), alpha = {ALPHA}, W = {W}, dt = {DT}, T = {args.T} s; "
        f"u = 2^-24 = {2.0**-24:.3g}"
    )
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.platform()}")
    rows = []
    hdr = (
        f"{'reading':<14} {'max|dq| rad':>12} {'at t, joint':>13} {'max|dqd|':>10} {'max|dtau| Nm':>13} "
        f"{'at t, joint':>13} {'sgn(S) diff':>11} {'first at':>9} {'1st flip':>9} {'dq before':>10}"
    )
    print(hdr)
    for sw in SWITCHING_READINGS:
        r = measure(sw, args.T)
        rows.append(r)
        first = "-" if r["first_mismatch_t"] is None else f"{r['first_mismatch_t']:.3f}"
        flip = "-" if r["first_flip_t"] is None else f"{r['first_flip_t']:.3f}"
        print(
            f"{sw:<14} {r['q']['max']:>12.3g} {r['q']['t']:>8.3f} s, {r['q']['joint']} "
            f"{r['qd']['max']:>10.3g} {r['tau']['max']:>13.3g} {r['tau']['t']:>8.3f} s, {r['tau']['joint']} "
            f"{r['sgn_mismatch_rows']:>11d} {first:>9} {flip:>9} {r['max_dq_before_first_mismatch']:>10.3g}"
            + ("" if r["finite"] else "   NON-FINITE in float")
        )
    out = {
        "case": {
            "nominal": PlanarChain.paper_nominal().as_dict(),
            "actual": PlanarChain.paper_actual().as_dict(),
            "alpha": ALPHA,
            "W": W,
            "dt": DT,
            "T": args.T,
        },
        "unit_roundoff_float": 2.0**-24,
        "readings": rows,
    }
    with atomic_file(args.json) as tmp:
        tmp.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0 if all(r["finite"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
