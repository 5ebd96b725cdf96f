#!/usr/bin/env python
"""Encoder-only closed loop on MuJoCo: the generated estimators against ideal sensors and differencing.

The paper's arm (Table A: nominal model in the controller and the estimator), the designed W
(``smcgen design``'s module: [34.93, 215.6]), the paper's reference and disturbance, 1 kHz
control with a zero-order hold, 10 s from rest at q = 0.  The plant is MuJoCo's model of the
actual chain (the exported [actual] table, MuJoCo's RK4, one sub-step per sample): the MuJoCo
engine of ``smcgen simulate --engine mujoco`` (``derive.studies.encoder.run_encoder``).  q comes
only from an incremental encoder of 16 or 12 bits (floor of q over one count), with 0 or 1
sample of delay.  Estimators: the generated ``smc2_estimate`` of the controller's own library
with ``eso`` and ``red`` (gains from ``smcgen design``'s rule,
``derive.studies.encoder.design_estimator``), each with the default known acceleration
(``use_model = "constant"``: f0 = B0 tau, B0 = H0^-1 at the reference's centre) and with the
full forward dynamics (``use_model = true``), the eso also kinematic (``use_model = false``),
and plain backward differencing of the samples.  The ideal-sensor loop: exact q,
q' and the plant's q'' at the sample (under the torque held over the last sample).

Per run it prints the steady-state (second half) max |e| per joint and the torque chatter,
the RMS of the torque change per sample, as a ratio to the ideal loop's; then the targets of
issue 20 (16 bits: max |e| <= 3e-3 rad every joint; 12 bits: <= 1.5e-2; one sample of delay
within 2x of no delay; chatter <= 2x ideal) for the default estimator, and which estimator
is best by the figures.  A missed target is reported, not an error.

``--engine python`` or ``c`` runs the same loop on the built-in engines instead
(``smcgen simulate --engine python|c --sensor encoder``): the plant the RK4 of the [actual]
chain in numpy, the controller step and the estimator the numpy references (python) or the
generated C (c).

Usage::

    python benchmarks/bench_estimator.py [--T 10] [--json PATH] [--quick] [--spread] [--engine mujoco|python|c]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from derive.model.sensors import DEFAULT_ESTIMATOR, DEFAULT_USE_MODEL  # noqa: E402
from derive.model.spec import RobotSpec  # noqa: E402
from derive.sim.reference import Case  # noqa: E402
from derive.studies.design import condition_bound  # noqa: E402
from derive.studies.encoder import chatter, estimator_fields, run_encoder, steady_max_error  # noqa: E402

#: the row labels of the estimator's known acceleration (use_model)
MODEL_LABEL = {True: "model", False: "kinematic", "constant": "constant B0"}


def designed_W(robot) -> list:
    """W as ``smcgen design`` proposes it for the robot (margin 1.2 over the sliding condition)."""
    ctl = robot.controller
    wb = condition_bound(robot.nominal, [("actual", robot.actual)], Case.paper(robot.n), ctl.alpha, ctl.switching)
    return [float(w) for w in wb.propose(1.2)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=float, default=10.0, help="seconds simulated (steady state: the second half)")
    ap.add_argument("--json", help="also write the figures as JSON")
    ap.add_argument("--quick", action="store_true", help="the default estimator and differencing only")
    ap.add_argument(
        "--spread",
        action="store_true",
        help="also the default estimator with W scaled by 0.99 ... 1.01: how much the quantisation-"
        "driven steady max |e| moves with a small change of the loop",
    )
    ap.add_argument(
        "--engine",
        choices=("mujoco", "python", "c"),
        default="mujoco",
        help="the plant and the controller: MuJoCo with the generated C (default), or the sampled loop on the "
        "RK4 of the [actual] chain with the numpy references (python) or the generated C (c)",
    )
    args = ap.parse_args(argv)
    robot = RobotSpec.paper()
    W = designed_W(robot)
    alpha = robot.controller.alpha
    case = Case.paper(robot.n)
    rows = []

    def run(label, est_factory, bits, delay):
        t0 = time.perf_counter()
        counts = None if est_factory is None else 2.0**bits
        r = run_encoder(
            robot,
            W=W,
            counts_per_rev=counts,
            delay=delay,
            estimator=None if est_factory is None else est_factory(bits, delay),
            T=args.T,
            case=case,
            engine=args.engine,
        )
        row = {
            "estimator": label,
            "bits": bits,
            "delay": delay,
            "max_e": steady_max_error(r, case).tolist(),
            "chatter": chatter(r).tolist(),
            "seconds": time.perf_counter() - t0,
        }
        rows.append(row)
        return row

    def c_est(method, use_model):
        def make(bits, delay):
            return estimator_fields(method, 2.0**bits, alpha, 1000.0, delay, use_model=use_model)

        return make

    ideal = run("ideal sensors", None, 16, 0)
    d = f"{DEFAULT_ESTIMATOR} ({MODEL_LABEL[DEFAULT_USE_MODEL]})"
    ests = [(d, c_est(DEFAULT_ESTIMATOR, DEFAULT_USE_MODEL))]
    if not args.quick:
        other = "red" if DEFAULT_ESTIMATOR == "eso" else "eso"
        # (the kinematic red is left out: its L must bound |q'''| through the transient from rest,
        # which the design rule for sigma' does not give; with it the loop diverges)
        ests += [
            (f"{DEFAULT_ESTIMATOR} (model)", c_est(DEFAULT_ESTIMATOR, True)),
            (f"{other} ({MODEL_LABEL[DEFAULT_USE_MODEL]})", c_est(other, DEFAULT_USE_MODEL)),
            (f"{other} (model)", c_est(other, True)),
            (f"{DEFAULT_ESTIMATOR} (kinematic)", c_est(DEFAULT_ESTIMATOR, False)),
        ]
    ests.append(("differencing", lambda bits, delay: None))
    for label, make in ests:
        for bits, delay in ((16, 0), (12, 0), (16, 1), (12, 1)):
            if args.quick and delay and label == "differencing":
                continue
            run(label, make, bits, delay)
    ic = np.asarray(ideal["chatter"])
    print(
        (
            "paper arm on MuJoCo (exported [actual], RK4, 1 sub-step)"
            if args.engine == "mujoco"
            else f"paper arm on the {args.engine} engine's sampled loop ([actual] chain, numpy RK4, 1 sub-step)"
        )
        + f", designed W = [{W[0]:.4g}, {W[1]:.4g}], "
        f"1 kHz ZOH, T = {args.T:g} s; steady state = second half"
    )
    print(f"{'estimator':<22} {'bits':>4} {'delay':>5}  {'max|e1|':>9} {'max|e2|':>9}  {'chatter/ideal':>14}  s")
    for r in rows:
        ch = np.asarray(r["chatter"]) / ic
        print(
            f"{r['estimator']:<22} {r['bits']:>4} {r['delay']:>5}  {r['max_e'][0]:9.3g} {r['max_e'][1]:9.3g}  "
            f"{ch[0]:6.2f} {ch[1]:6.2f}  {r['seconds']:.0f}"
        )
    print(f"ideal chatter (RMS of the torque change per sample): [{ic[0]:.4g}, {ic[1]:.4g}] N m")

    def get(label, bits, delay):
        return next(r for r in rows if r["estimator"] == label and r["bits"] == bits and r["delay"] == delay)

    checks = []
    for bits, bound in ((16, 3e-3), (12, 1.5e-2)):
        e = np.asarray(get(d, bits, 0)["max_e"])
        checks.append((f"{bits}-bit steady max|e| <= {bound:g} every joint", bool(np.all(e <= bound)), e))
        e1 = np.asarray(get(d, bits, 1)["max_e"])
        checks.append((f"{bits}-bit, 1 sample delay, within 2x the target", bool(np.all(e1 <= 2 * bound)), e1))
        checks.append(
            (
                f"{bits}-bit, 1 sample delay, within 2x the no-delay run's max|e| (ratio)",
                bool(np.all(e1 <= 2 * e)),
                e1 / e,
            )
        )
        ch = np.asarray(get(d, bits, 0)["chatter"]) / ic
        checks.append((f"{bits}-bit torque chatter <= 2x ideal", bool(np.all(ch <= 2.0)), ch))
    print(f"targets (issue 20) for the default estimator '{d}':")
    for what, ok, v in checks:
        print(f"  {'met   ' if ok else 'MISSED'} {what}: [{', '.join(f'{x:.3g}' for x in v)}]")
    score = {}
    for label, _ in ests:
        score[label] = max(
            max(get(label, b, dl)["max_e"]) / (3e-3 if b == 16 else 1.5e-2)
            for b in (16, 12)
            for dl in (0, 1)
            if any(r["estimator"] == label and r["bits"] == b and r["delay"] == dl for r in rows)
        )
    best = min(score, key=score.get)
    print(
        "worst max|e| over the runs as a fraction of its target: "
        + ", ".join(f"{k} {v:.3g}" for k, v in score.items())
        + f"; best: {best}"
    )
    if best != d:
        print(
            f"the default is '{d}', not the most accurate: it meets the targets above at a fraction of the "
            "Cortex-M4F instructions of the full model (make size; docs/estimator.md)"
        )
    if args.spread:
        print(f"spread: '{d}' with W scaled by f (16 and 12 bits, no delay):")
        for bits, bound in ((16, 3e-3), (12, 1.5e-2)):
            es = []
            for f in (0.99, 0.998, 0.999, 0.9995, 1.0, 1.0005, 1.001, 1.002, 1.01):
                r = run_encoder(
                    robot,
                    W=[w * f for w in W],
                    counts_per_rev=2.0**bits,
                    estimator=c_est(DEFAULT_ESTIMATOR, DEFAULT_USE_MODEL)(bits, 0),
                    T=args.T,
                    case=case,
                )
                es.append(steady_max_error(r, case))
                print(f"  {bits:>2}-bit f = {f:<6g} max|e| = [{es[-1][0]:.3g}, {es[-1][1]:.3g}]")
            es = np.array(es)
            print(
                f"  {bits}-bit: max|e| per joint from [{', '.join(f'{x:.3g}' for x in es.min(axis=0))}] to "
                f"[{', '.join(f'{x:.3g}' for x in es.max(axis=0))}]; {int(np.sum(np.any(es > bound, axis=1)))} of "
                f"{len(es)} over the target {bound:g}"
            )
    if args.json:
        Path(args.json).write_text(
            json.dumps({"W": W, "rows": rows, "checks": [(w, ok) for w, ok, _ in checks], "best": best}, indent=1)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
