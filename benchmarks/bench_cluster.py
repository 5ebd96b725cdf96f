"""What running the Monte Carlo study on a Dask cluster costs and gains (``--scheduler``).

Measures, on a cluster (``--scheduler ADDRESS``, else a LocalCluster of ``--workers``
single-threaded worker processes started here):

* the cost of one task: ``--tasks`` empty tasks submitted at once, wall time per task;
* the Monte Carlo study of the paper's arm (``--runs`` runs of ``--T`` s at dt = 1 ms) with the
  local ``--jobs`` processes and on the cluster: runs per minute each, and whether the two
  gave the same rows bit for bit (exit status 1 if not).

The first cluster study also pays the workers' imports and, on a fresh machine, their build
of the simulation program; a warm-up study of a few runs is run first and not counted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from derive import PlanarChain, RobotSpec  # noqa: E402
from derive.studies.design import UncertaintyBox  # noqa: E402
from derive.studies.montecarlo import DisturbanceBox, montecarlo  # noqa: E402


def _noop(x):
    return x


def _same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(np.array_equal(ra[k], rb[k]) for ra, rb in zip(a, b) for k in ra)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scheduler", help="a running cluster's scheduler (default: a LocalCluster started here)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (default 2)")
    ap.add_argument("--jobs", type=int, default=2, help="local processes of the comparison (default 2)")
    ap.add_argument("--runs", type=int, default=400, help="Monte Carlo runs (default 400)")
    ap.add_argument("--T", type=float, default=10.0, help="duration of a run [s] (default 10)")
    ap.add_argument("--tasks", type=int, default=1000, help="empty tasks for the per-task cost (default 1000)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    args = ap.parse_args(argv)

    from distributed import Client, LocalCluster
    from distributed import __version__ as dist_version

    box = UncertaintyBox(PlanarChain.paper_nominal(), rel={"m": 0.3, "I": 0.3}, abs={"lc": 0.1})
    dist = DisturbanceBox()
    robot = RobotSpec.paper()
    cluster = None
    if args.scheduler:
        client = Client(args.scheduler, timeout=10, set_as_default=False)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster, set_as_default=False)
    try:
        threads = sum(client.nthreads().values())
        montecarlo(robot, box, dist, 8, 0, T=1.0, scheduler=client)  # warm-up: imports, the program's build
        t = time.perf_counter()
        client.gather(client.map(_noop, range(args.tasks), pure=False))
        per_task = (time.perf_counter() - t) / args.tasks

        t = time.perf_counter()
        local = montecarlo(robot, box, dist, args.runs, 0, T=args.T, jobs=args.jobs)
        t_local = time.perf_counter() - t
        t = time.perf_counter()
        remote = montecarlo(robot, box, dist, args.runs, 0, T=args.T, scheduler=client)
        t_cluster = time.perf_counter() - t
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    same = _same(local["rows"], remote["rows"])
    res = {
        "python": platform.python_version(),
        "distributed": dist_version,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg()[0],
        "cluster": args.scheduler or f"LocalCluster({args.workers} processes)",
        "worker_threads": threads,
        "task_ms": 1e3 * per_task,
        "runs": args.runs,
        "T": args.T,
        "local_jobs": args.jobs,
        "local_runs_per_min": args.runs / t_local * 60,
        "cluster_runs_per_min": args.runs / t_cluster * 60,
        "identical": same,
    }
    print(
        f"# Python {res['python']}, distributed {res['distributed']}, {res['cpus']} CPUs, "
        f"load average {res['load_average']:.1f}; cluster: {res['cluster']}, {threads} worker threads"
    )
    print(f"one task: {res['task_ms']:.2f} ms (wall per task, {args.tasks} empty tasks at once)")
    print(
        f"montecarlo, {args.runs} runs of {args.T:g} s: {res['local_runs_per_min']:.0f} runs/min on {args.jobs} "
        f"local processes, {res['cluster_runs_per_min']:.0f} runs/min on the cluster; rows identical: "
        f"{'yes' if same else 'NO'}"
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
