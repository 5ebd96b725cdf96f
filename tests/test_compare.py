"""make compare: the controller family's report holds the numbers its runs give."""

from __future__ import annotations

import json

import numpy as np
import pytest

from derive import RobotSpec
from derive.sim.csim import simulate_c
from derive.sim.metrics import case_metrics, hf_power_share
from derive.sim.reference import Case
from derive.studies.compare import CONTROLLERS, designed_W, write_compare_report

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "compare"
    write_compare_report(out, RobotSpec.paper())
    return out, json.loads((out / "compare.json").read_text())


def test_every_controller_at_both_W_sets(report):
    out, data = report
    labels = {(r["controller"], r["W_set"]) for r in data["results"].values()}
    for label, law, _ in CONTROLLERS:
        assert (label, "published") in labels
        assert (label, "designed") in labels or law == "ct"
    for f in data["figures"]:
        assert (out / f).read_bytes()[:4] == b"\x89PNG"
    # compare.md: one row per result, printing its numbers (3 significant digits), and the claims
    md = (out / "compare.md").read_text().splitlines()
    for r in data["results"].values():
        row = [ln for ln in md if ln.startswith(f"| {r['controller']} ({r['W_set']}) |")]
        assert len(row) == 1, (r["controller"], r["W_set"])
        cells = [c.strip() for c in row[0].strip().strip("|").split(" | ")]
        for cell, key in ((cells[2], "steady_max_abs_e_rad"), (cells[9], "rms_tau")):
            printed = [float(x) for x in cell.split(", ")]
            assert printed == pytest.approx(r[key], rel=5e-3), (r["controller"], key, cell)
    for c in data["claims"]:
        assert f"| {c['claim']} | {'yes' if c['supported'] else '**no**'} |" in "\n".join(md)
    assert len(data["claims"]) == 5 and all(isinstance(c["supported"], bool) for c in data["claims"])


def test_entries_are_what_the_runs_give(report):
    _, data = report
    robot = RobotSpec.paper()
    case = Case.paper(2)
    r = data["results"]["smc-sat @ designed W"]
    W = designed_W(robot, "smc-sat", "lyapunov")
    assert W == pytest.approx(r["W"], rel=1e-12)
    res = simulate_c(robot.nominal, robot.actual, [2, 2], W, law="smc-sat", case=case, c=[2, 2], phi=[0.05, 0.05])
    m = case_metrics(res, case)
    assert r["steady_max_abs_e_rad"] == pytest.approx([j["steady_max_abs_e_rad"] for j in m["joints"]], rel=1e-12)
    assert r["hf_share_above_10Hz"]["0.001"] == pytest.approx(list(hf_power_share(res.t, res.tau)), rel=1e-9)


def test_chattering_of_sgn_grows_as_dt_shrinks_and_dsmc_does_not_chatter(report):
    _, data = report
    sgn = data["results"]["smc-sgn @ published W"]
    assert np.all(np.array(sgn["tv_tau_per_s"]["0.0001"]) > 3 * np.array(sgn["tv_tau_per_s"]["0.001"]))
    for k, r in data["results"].items():
        if r["law"] == "dsmc":
            assert max(r["hf_share_above_10Hz"]["0.0001"]) < 1e-3, k
