"""--scheduler: the studies' runs on a Dask cluster give the numbers of the local run, bit for
bit, whatever the number of workers; a missing extra or a bad address is one line, exit 2."""

from __future__ import annotations

import json
import socket
import sys

import numpy as np
import pytest
from distributed import Client, LocalCluster

from derive import PlanarChain, RobotSpec
from derive.cli import main
from derive.sim.csim import CEngineError, build_sim_program, sim_program_path
from derive.studies import cluster
from derive.studies.design import UncertaintyBox
from derive.studies.montecarlo import DisturbanceBox, batch_task, montecarlo, sample_runs
from derive.studies.sampled import SENSORS, run_study

BOX = UncertaintyBox(PlanarChain.paper_nominal(), rel={"m": 0.3, "I": 0.3}, abs={"lc": 0.1})
DIST = DisturbanceBox(d_max=0.5, omega=(1.5, 6.0), step_max=0.3, t_step=(2.0, 5.0))
RUNS, T = 10, 6.0


def _cluster(workers: int, **kw) -> LocalCluster:
    kw.setdefault("processes", False)
    return LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None, **kw)


def _same_rows(a: list, b: list) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            assert np.array_equal(ra[k], rb[k]), k  # bit for bit, inf and all


@pytest.fixture(scope="module")
def local():
    return {seed: montecarlo(RobotSpec.paper(), BOX, DIST, runs=RUNS, seed=seed, T=T, jobs=2) for seed in (0, 7)}


@pytest.mark.parametrize("workers", [1, 3])
def test_montecarlo_on_a_cluster_equals_the_local_run(local, workers):
    with _cluster(workers) as cl, Client(cl, set_as_default=False) as client:
        for seed, loc in local.items():
            res = montecarlo(RobotSpec.paper(), BOX, DIST, runs=RUNS, seed=seed, T=T, scheduler=client)
            assert [s.line() for s in res["samples"]] == [s.line() for s in loc["samples"]]
            _same_rows(res["rows"], loc["rows"])
            assert res["worst_idx"] == loc["worst_idx"]
            assert res["summary"]["cluster_threads"] == workers
            assert res["summary"]["share_meeting_requirement"] == loc["summary"]["share_meeting_requirement"]
    # the runs differ between samples (the comparison above is not between constants)
    assert len({float(r["ss_e"][1]) for r in local[0]["rows"]}) == RUNS


def test_a_sample_depends_only_on_the_seed_and_its_index(local):
    """One SeedSequence.spawn stream per sample: a shorter study is a prefix of a longer one."""
    short = sample_runs(BOX, DIST, 4, seed=7)
    assert [s.line() for s in short] == [s.line() for s in local[7]["samples"][:4]]
    assert [s.line() for s in short] != [s.line() for s in local[0]["samples"][:4]]


@pytest.mark.slow
def test_a_worker_process_builds_its_own_program(local, tmp_path):
    """A worker process with an empty cache (as on another machine) generates and compiles the
    simulation program itself and gives the same rows."""
    with (
        _cluster(1, processes=True, env={"SMCGEN_CACHE_DIR": str(tmp_path)}) as cl,
        Client(cl, set_as_default=False) as client,
    ):
        res = montecarlo(RobotSpec.paper(), BOX, DIST, runs=RUNS, seed=7, T=T, scheduler=client)
    _same_rows(res["rows"], local[7]["rows"])
    built = list((tmp_path / "engine").glob("n2-*/smc_sim_double-*"))
    assert [p.name for p in built] == [sim_program_path(2).name]


def test_a_worker_with_another_program_refuses():
    with pytest.raises(CEngineError, match="differ"):
        batch_task(2, "smc_sim_double-00000000", [], ["0"])
    assert build_sim_program(2).name == sim_program_path(2).name


def test_a_failing_task_stops_the_study_with_its_message(monkeypatch):
    """A worker whose build differs (faked in-process) stops the study with that task's error."""
    import derive.studies.montecarlo as mc

    monkeypatch.setattr(mc, "build_sim_program", lambda n: sim_program_path(n).with_name("smc_sim_double-ffffffff"))
    with _cluster(2) as cl, Client(cl, set_as_default=False) as client:
        with pytest.raises(CEngineError, match="smc_sim_double-ffffffff"):
            montecarlo(RobotSpec.paper(), BOX, DIST, runs=RUNS, seed=0, T=T, scheduler=client)


def test_sampled_grid_on_a_cluster_equals_the_local_run():
    robot = RobotSpec.paper()
    kw = {"rates": (500.0, 1000.0), "filters": (0.0, 50.0), "sensors": SENSORS, "T": 1.5}
    loc = run_study(robot, [1.0, 3.0], **kw)
    with _cluster(2) as cl, Client(cl, set_as_default=False) as client:
        dist = run_study(robot, [1.0, 3.0], scheduler=client, **kw)
    assert len(loc["runs"]) == 8
    assert json.dumps(dist) == json.dumps(loc)


def _cli(args, capsys):
    rc = main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err.strip().splitlines()


def test_montecarlo_cli_scheduler_writes_the_local_report(tmp_path, capsys):
    args = ["montecarlo", "--runs", "8", "--T", str(T), "--seed", "3", "--quiet"]
    rc, _, err = _cli([*args, "--out", str(tmp_path / "local")], capsys)
    assert rc == 0, err
    with _cluster(2, protocol="tcp") as cl:
        rc, out, err = _cli([*args, "--scheduler", cl.scheduler_address, "--out", str(tmp_path / "dask")], capsys)
    assert rc == 0, err
    assert "2 worker threads at " + cl.scheduler_address in out
    assert (tmp_path / "dask" / "runs.csv").read_text() == (tmp_path / "local" / "runs.csv").read_text()
    for f in ("worst_1.toml", "worst_5.toml"):
        assert (tmp_path / "dask" / f).read_text() == (tmp_path / "local" / f).read_text()
    assert json.loads((tmp_path / "dask" / "summary.json").read_text())["cluster_threads"] == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", ["montecarlo", "sampled"])
@pytest.mark.parametrize("address", ["nope://host:1", "", "closed"])
def test_bad_scheduler_address_is_one_line(tmp_path, capsys, monkeypatch, command, address):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)
    address = f"tcp://127.0.0.1:{_free_port()}" if address == "closed" else address
    rc, out, err = _cli([command, "--scheduler", address, "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and len(err) == 1 and err[0].startswith("smcgen: error: --scheduler"), err
    assert not (tmp_path / "r").exists() and out == ""


@pytest.mark.parametrize("command", ["montecarlo", "sampled"])
def test_missing_extra_names_it(tmp_path, capsys, monkeypatch, command):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    rc, out, err = _cli([command, "--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and err == [f"smcgen: error: {cluster.EXTRA_HINT}"], err
    assert "smcgen[dask]" in err[0]
    assert not (tmp_path / "r").exists()
