"""`make paper`'s report: files exist, are non-empty, and metrics.json is what the CSVs yield."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from derive import RobotSpec
from derive.sim.metrics import case_metrics
from derive.sim.reference import Case, SimResult
from derive.studies.report import ideal_sliding_trajectory, write_paper_report

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "paper_case"
    write_paper_report(out, RobotSpec.paper(), extra_W=[3.0, 8.0])
    return out


def _same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, float) and isinstance(b, float):
        assert a == b or (math.isnan(a) and math.isnan(b)), (a, b)
    else:
        assert a == b


def test_report_files_exist_and_are_non_empty(report):
    data = json.loads((report / "metrics.json").read_text())
    assert (report / "metrics.md").stat().st_size > 1000
    assert len(data["figures"]) == 8
    for name in data["figures"]:
        png = (report / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert [blk["W"] for blk in data["runs"]] == [[1.0, 3.0], [3.0, 8.0]]


def test_metrics_json_holds_what_the_csv_yields(report):
    data = json.loads((report / "metrics.json").read_text())
    case = Case.paper(2)
    for blk in data["runs"]:
        tag = "W" + "_".join(f"{w:g}" for w in blk["W"])
        assert set(blk["laws"]) == {"lyapunov", "paper-literal", "step3", "computed-torque"}
        for law, entry in blk["laws"].items():
            res = SimResult.from_csv(report / f"run_{tag}_{law}.csv")
            fresh = json.loads(json.dumps(case_metrics(res, case)))
            _same(entry["metrics"], fresh)
            e, ed = res.errors(case)
            ei, _ = ideal_sliding_trajectory(res.t, e[0], ed[0], [2.0, 2.0])
            assert entry["invariance_max_abs_e_dev_rad"] == pytest.approx(np.abs(e - ei).max(axis=0), rel=1e-12)


def test_report_states_the_measured_verdicts(report):
    data = json.loads((report / "metrics.json").read_text())
    md = (report / "metrics.md").read_text()
    for blk in data["runs"]:
        for law, entry in blk["laws"].items():
            verdict = "meets" if entry["metrics"]["all_met"]["all"] else "does NOT meet"
            assert f"W = {blk['W']}, {law}: {verdict}" in md


def test_ideal_sliding_trajectory_solves_the_surface_ode():
    t = np.linspace(0, 5, 50001)
    e, ed = ideal_sliding_trajectory(t, np.array([-1.0, 0.3]), np.array([-0.6, 0.2]), np.array([2.0, 3.0]))
    assert np.allclose(e[0], [-1.0, 0.3]) and np.allclose(ed[0], [-0.6, 0.2])
    edd = np.gradient(ed, t, axis=0)
    a = np.array([2.0, 3.0])
    resid = edd + 2 * a * ed + a * a * e
    assert np.abs(resid[5:-5]).max() < 1e-6
