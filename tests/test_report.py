"""`make paper`'s report: metrics.json is what the CSVs yield, metrics.md prints metrics.json's
numbers and verdicts, the figures are the PNGs it lists."""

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


def _md_tables(md: str) -> dict:
    """metrics.md's tables: {W section title: {(quantity, joint): {law: cell}}}."""
    out, title, labels = {}, None, None
    for line in md.splitlines():
        if line.startswith("## W = "):
            title, labels = line[3:], None
            out[title] = {}
        elif title and line.startswith("| quantity | joint |"):
            labels = [c.strip() for c in line.strip("|").split("|")][2:]
        elif title and labels and line.startswith("| ") and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            out[title][(cells[0], int(cells[1]))] = dict(zip(labels, cells[2:]))
        elif not line.strip():
            labels = None
    return out


def _cell_is(cell: str, value) -> bool:
    """A table cell prints ``value`` (4 significant digits, '—' for none or non-finite, met / not met)."""
    if isinstance(value, bool):
        return cell == ("met" if value else "**not met**")
    if value is None or not math.isfinite(value):
        return cell == "—"
    return cell != "—" and float(cell) == pytest.approx(value, rel=5e-4, abs=1e-300)


def test_report_files_hold_what_metrics_json_holds(report):
    """metrics.md has one table per W of metrics.json, with a cell per law and joint, and each
    printed number and verdict is metrics.json's; the figures it lists are PNGs."""
    data = json.loads((report / "metrics.json").read_text())
    md = (report / "metrics.md").read_text()
    tables = _md_tables(md)
    assert list(tables) == [f"W = {blk['W']}" for blk in data["runs"]]
    picks = {
        "settling time, ±0.005 rad [s]": lambda j: j["settling_time_s"]["abs_0.005rad"],
        "steady max \\|e\\| [rad]": lambda j: j["steady_max_abs_e_rad"],
        "max \\|tau\\| [N m]": lambda j: j["max_abs_tau"],
        "power share of tau above 10 Hz": lambda j: j["tau_hf_power_share"],
        "steady \\|e\\| < 0.005 rad": lambda j: j["met"]["steady_abs_e"],
    }
    for blk in data["runs"]:
        table = tables[f"W = {blk['W']}"]
        for law, entry in blk["laws"].items():
            for k, joint in enumerate(entry["metrics"]["joints"], start=1):
                for name, get in picks.items():
                    cell = table[(name, k)][law]
                    assert _cell_is(cell, get(joint)), (blk["W"], law, k, name, cell, get(joint))
                cell = table[("max \\|e − e_ideal\\| [rad]", k)][law]
                assert _cell_is(cell, entry["invariance_max_abs_e_dev_rad"][k - 1]), (law, k, cell)
    assert f"Figures: {', '.join(f'`{f}`' for f in data['figures'])}" in md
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
