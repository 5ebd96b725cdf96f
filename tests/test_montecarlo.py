"""Monte Carlo robustness study: reproducible, C-side metrics equal derive.sim.metrics, worst
cases reproducible from their robot files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO as ROOT
from derive import PlanarChain, RobotSpec, load_robot
from derive.model.params import PARAM_LAYOUT
from derive.sim.csim import build_sim_program, simulate_c
from derive.sim.metrics import PAPER_REQUIREMENTS, case_metrics
from derive.sim.reference import Case, simulate
from derive.studies.design import UncertaintyBox
from derive.studies.montecarlo import METRICS, DisturbanceBox, montecarlo, run_batch, sample_runs, write_report

BOX = UncertaintyBox(PlanarChain.paper_nominal(), rel={"m": 0.3, "I": 0.3}, abs={"lc": 0.1})
DIST = DisturbanceBox(d_max=0.5, omega=(1.5, 6.0), step_max=0.3, t_step=(2.0, 8.0))


def test_same_seed_same_study():
    a = montecarlo(RobotSpec.paper(), BOX, DIST, runs=12, seed=7, T=6.0)
    b = montecarlo(RobotSpec.paper(), BOX, DIST, runs=12, seed=7, T=6.0, jobs=1)
    assert [s.line() for s in a["samples"]] == [s.line() for s in b["samples"]]
    for ra, rb in zip(a["rows"], b["rows"]):
        for k in ra:
            assert np.array_equal(ra[k], rb[k])
    c = sample_runs(BOX, DIST, 12, seed=8)
    assert [s.line() for s in c] != [s.line() for s in a["samples"]]


@pytest.mark.slow
def test_batch_metrics_equal_python_metrics_of_the_same_run():
    """The C batch summaries equal derive.sim.metrics on the full C trajectory, and on the
    independent reference's trajectory of the same sampled plant and disturbance."""
    robot = RobotSpec.paper()
    samples = sample_runs(BOX, DIST, 4, seed=3)
    rows = run_batch(build_sim_program(2), robot, samples, 1e-3, 10.0, jobs=2, chunks=2)
    for s, row in zip(samples, rows):
        case = s.case(Case.paper(2))
        assert row["status"] == 0
        for res in (
            simulate_c(robot.nominal, s.plant, [2, 2], [1, 3], case=case),
            simulate(robot.nominal, s.plant, [2, 2], [1, 3], case=case),
        ):
            m = case_metrics(res, case)
            for j, mj in enumerate(m["joints"]):
                assert row["ss_e"][j] == pytest.approx(mj["steady_max_abs_e_rad"], rel=1e-7, abs=1e-12)
                assert row["ss_ed"][j] == pytest.approx(mj["steady_max_abs_ed_rad_s"], rel=1e-7, abs=1e-12)
                assert row["max_tau"][j] == pytest.approx(mj["max_abs_tau"], rel=1e-9)
                assert row["max_s"][j] == pytest.approx(mj["max_abs_s_window"], rel=1e-7, abs=1e-12)
                assert row["tv_tau"][j] == pytest.approx(mj["tau_total_variation_per_s"], rel=1e-7)
                for key, mkey in (("settle_abs", "abs_0.005rad"), ("settle_pct5", "pct_5")):
                    expect = mj["settling_time_s"][mkey]
                    expect = np.inf if expect is None else expect
                    assert row[key][j] == pytest.approx(expect, abs=1.5e-3)


def test_report_and_worst_case_files_reproduce(tmp_path):
    """The folder holds the study's numbers: runs.csv every run's sample and metrics (to the
    bit), summary.json the summary (its share recomputed here from the rows and the paper's
    requirement), summary.md the same share and the worst runs' figures; the worst case's
    robot file reproduces that run."""
    robot = RobotSpec.paper()
    res = montecarlo(robot, BOX, DIST, runs=20, seed=1)
    out = write_report(res, robot, tmp_path / "mc")
    rows, samples = res["rows"], res["samples"]
    # runs.csv: one line per run, the sample's plant and disturbance and the C metrics, repr'd
    head, *lines = (out / "runs.csv").read_text().splitlines()
    cols = head.split(",")
    assert len(lines) == 20
    plant_cols = [f"{k}{j + 1}" if per else k for k, per, *_ in PARAM_LAYOUT for j in range(2 if per else 1)]
    for line, s, r in zip(lines, samples, rows):
        assert len(line.split(",")) == len(cols), "a row's values and the header's names disagree"
        rec = dict(zip(cols, line.split(",")))
        assert rec["label"] == s.label and int(rec["status"]) == r["status"]
        assert [float(rec[c]) for c in plant_cols] == list(s.plant.as_vector())
        assert [float(rec[f"D{j + 1}"]) for j in range(2)] == list(s.D) and float(rec["omega_d"]) == s.omega_d
        for m in METRICS:
            assert [float(rec[f"{m}{j + 1}"]) for j in range(2)] == [float(v) for v in r[m]], m
    # summary.json: the summary as computed, plus its files; the share is what the rows meet
    summary = json.loads((out / "summary.json").read_text())
    req = PAPER_REQUIREMENTS
    share = np.mean(
        [
            r["status"] == 0
            and np.all(np.asarray(r["ss_e"]) < req["steady_abs_e_rad"])
            and np.all(np.asarray(r["ss_ed"]) < req["steady_abs_ed_rad_s"])
            for r in rows
        ]
    )
    assert summary["runs"] == 20 and summary["seed"] == 1
    assert summary["share_meeting_requirement"] == share == res["summary"]["share_meeting_requirement"]
    assert summary["failed_runs"] == sum(r["status"] != 0 for r in rows)
    ranked = sorted(range(20), key=lambda k: -np.nan_to_num(np.max(rows[k]["ss_e"]), nan=np.inf))
    assert [w["label"] for w in summary["worst"]] == [samples[k].label for k in ranked[:5]]
    assert summary["worst"][0]["max_ss_e"] == [float(v) for v in rows[ranked[0]]["ss_e"]]
    assert summary["worst_files"] == [f"worst_{k}.toml" for k in range(1, 6)]
    for f in summary["figures"]:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
    assert {"hist_ss_e.png", "hist_ss_ed.png", "hist_settle_pct5.png"} <= set(summary["figures"])
    # summary.md: the same share and the worst runs' figures as printed
    md = (out / "summary.md").read_text()
    assert f"- share meeting the requirement: **{100 * share:.1f} %**" in md
    w = summary["worst"][0]
    assert f"| 1 | {w['label']} | {', '.join(f'{x:.3g}' for x in w['max_ss_e'])} |" in md
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["runs.csv", "summary.json", "summary.md", *summary["figures"], *summary["worst_files"]]
    )
    w = load_robot(out / "worst_1.toml")
    i = res["worst_idx"][0]
    case = Case.from_dict(w.case, 2)
    m = case_metrics(simulate_c(w.nominal, w.actual, w.controller.alpha, w.controller.W, case=case), case)
    assert [j["steady_max_abs_e_rad"] for j in m["joints"]] == pytest.approx(list(res["rows"][i]["ss_e"]), rel=1e-7)
    worst = max(max(r["ss_e"]) for r in res["rows"])
    assert max(res["rows"][i]["ss_e"]) == worst
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "derive.cli",
            "simulate",
            "--robot",
            str(out / "worst_1.toml"),
            "--T",
            "1",
            "--out",
            str(tmp_path / "w.csv"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr


MONTECARLO_BAD = [
    (["--runs", "0"], "--runs must be in 1 ... "),
    (["--runs", "x"], "--runs must be an integer, got 'x'"),
    (["--uncertainty", "q=1"], "--uncertainty: unknown parameter 'q'"),
    (["--d-omega", "3,1"], "--d-omega: expected lo,hi with lo <= hi, got '3,1'"),
    (["--jobs", "0"], "--jobs must be in 1 ... "),
    (["--t-step", "1"], "--t-step: expected two numbers lo,hi, got '1'"),
    (["--robot", "nope.toml"], "nope.toml: no such robot file"),
]


@pytest.mark.parametrize("args, says", MONTECARLO_BAD, ids=[" ".join(a) for a, _ in MONTECARLO_BAD])
def test_montecarlo_cli_bad_input(tmp_path, args, says):
    """One line that names what is wrong, and no report folder."""
    p = subprocess.run(
        [sys.executable, "-m", "derive.cli", "montecarlo", *args, "--out", str(tmp_path / "mc")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smcgen: error:"), p.stderr
    assert says in lines[0], p.stderr
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())


def test_a_robot_other_than_the_papers_runs_its_own_scaled_case(tmp_path):
    """Without a [case] a robot's Monte Carlo follows the reference scaled to it (not the
    paper's c = 1 rad) and draws disturbances up to its scaled bound (10 % of its gravity
    torque), as simulate and design do; the paper's arm keeps the paper's case and 0.5 N m."""
    from derive.studies.defaults import robot_case
    from derive.studies.montecarlo import _worst_robot

    robot = load_robot(ROOT / "robots" / "paper_2link.toml")
    light = robot.__class__(
        name="light2",
        nominal=PlanarChain.uniform(2, g=9.81),
        actual=PlanarChain.uniform(2, g=9.81),
        controller=robot.controller,
    )
    own = robot_case(light).case
    assert not np.allclose(own.c, Case.paper(2).c)
    s = sample_runs(UncertaintyBox(light.nominal), DisturbanceBox(d_max=0.1), 1, 0)[0]
    worst = _worst_robot(light, s)
    assert worst.case["c"] == list(own.c) and worst.case["a"] == list(own.a)
    assert _worst_robot(robot, s).case["c"] == list(Case.paper(2).c)
    f = tmp_path / "light2.toml"
    f.write_text(
        'name = "light2"\n[nominal]\nl = [1.0, 1.0]\nm = [1.0, 1.0]\nlc = [0.5, 0.5]\nI = [0.0833, 0.0833]\ng = 9.81\n'
        "[controller]\nalpha = [2.0, 2.0]\nW = [5.0, 5.0]\n"
    )
    out = tmp_path / "mc"
    p = subprocess.run(
        [sys.executable, "-m", "derive.cli", "montecarlo", "--robot", f, "--runs", "2", "--T", "1", "--out", out],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads((out / "summary.json").read_text())["disturbance"]
    scaled = max(robot_case(load_robot(f)).case.D)
    assert d["d_max"] == pytest.approx(scaled, rel=1e-12) and d["step_max"] == pytest.approx(0.4 * scaled, rel=1e-12)
    assert scaled != 0.5  # not the paper's bound
