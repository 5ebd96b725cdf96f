"""The paper's closed loop on an emulated Cortex-M4F (QEMU mps2-an386) against the host float build.

tools/cortexm/c/firmware_main.c runs 10 s of smcN_sim_step (dt = 1e-3, float, from
q = q' = z = 0, SMCN_PARAMS_DEFAULT / SMCN_PLANT_DEFAULT) plus a shadow smcN_step and 100
one-step probes; the same source is built for the target (arm-none-eabi-gcc -std=c99 -Os,
newlib, semihosting) and for the host (gcc -std=c99, float).  The bounds and why they are what
they are: the docstring of tools/cortexm/fwtools.py (16 float ulps of the size of the terms
where both runs took the same sgn(S) decisions; 1e-3 of the scale after a decision at S within
rounding of 0 went differently).

No skips: the tools are a requirement of the suite (.ci/run installs gcc-arm-none-eabi,
libnewlib-arm-none-eabi and qemu-system-arm).  n = 2 and n = 3 take about 10 s each.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools" / "cortexm"))

import fwtools as F  # noqa: E402

pytestmark = pytest.mark.cross

NS = (2, 3)
_CASES: dict = {}
#: the builds and QEMU runs below are cached per process: the module runs on one worker
PROCESS_CACHE = True


def _case(n: int, tmp_path_factory, smc) -> dict:
    """The session's generation of n (default robot: the paper's for n = 2), built, run and
    compared; once per n."""
    if n not in _CASES:
        assert not F.missing_tools(), f"missing tools: {F.missing_tools()}"
        base = tmp_path_factory.mktemp(f"qemu-n{n}")
        gdir = smc.gen(n)
        tb = F.build_target(gdir, n, base / "target")
        target = F.run_qemu(tb.elf)
        host = F.run_host(F.build_host(gdir, n, base / "host", "float"))
        _CASES[n] = {
            "build": tb,
            "target": target,
            "host": host,
            "cmp": F.compare(target, host),
            "gen": gdir,
            "base": base,
        }
    return _CASES[n]


def test_tools_installed():
    assert F.missing_tools() == [], (
        "install with: apt-get install --no-install-recommends gcc-arm-none-eabi libnewlib-arm-none-eabi "
        "qemu-system-arm"
    )


@pytest.mark.parametrize("n", NS)
def test_firmware_runs_to_completion(n, tmp_path_factory, smc):
    c = _case(n, tmp_path_factory, smc)
    t = c["target"]
    assert t.returncode == 0, f"QEMU exit {t.returncode}\n{t.text[-2000:]}\n{t.errors}"
    assert t.done and not t.errors, t.errors
    assert t.header["build"] == "cortex-m4f" and c["host"].header["build"] == "host"
    assert len(t.rows) == 101 and t.rows[-1][:2] == [10000.0, 10.0]
    assert len(t.probes) == 100


@pytest.mark.parametrize("n", NS)
def test_controller_firmware_links_no_simulation_kernels(n, tmp_path_factory, smc):
    """A firmware calling only smcN_setup + smcN_step keeps no smcN_k_sim_* (--gc-sections): the
    API selects the step and the sim kernels separately (size_main.c, make size)."""
    c = _case(n, tmp_path_factory, smc)
    step = F.link_size_firmware(c["gen"], n, c["build"].lib_objects, c["base"], with_sim=False)
    both = F.link_size_firmware(c["gen"], n, c["build"].lib_objects, c["base"], with_sim=True)
    assert f"smc{n}_k_step_dsmc_lyapunov" in step["kernels"]
    assert not [k for k in step["kernels"] if "_k_sim_" in k], step["kernels"]
    assert f"smc{n}_k_sim_dsmc_lyapunov" in both["kernels"]
    assert 0 < step["library"]["text"] < both["library"]["text"]
    assert step["library"]["data"] == step["library"]["bss"] == 0


@pytest.mark.parametrize("n", NS)
def test_torques_match_host_float(n, tmp_path_factory, smc):
    c = _case(n, tmp_path_factory, smc)["cmp"]
    assert c["ok"], F.format_comparison(c)
    # the same, spelled out: the library's arithmetic at identical inputs ...
    for g in ("tau", "step_tau", "q", "qd", "z"):
        e = c["probe"][g]
        assert e["max_deviation"] <= F.ULPS * F.EPS_FLOAT * e["scale"], (g, e)
    # ... and the closed loop's torques where both took the same sgn(S) decisions
    for g in ("tau", "step_tau", "q"):
        e = c["closed_loop"][g]
        assert e["rows_same_decisions"] >= 1
        assert e["max_deviation_same_decisions"] <= F.ULPS * F.EPS_FLOAT * e["scale"], (g, e)
    for g in ("tau", "q"):
        e = c["closed_loop"][g]
        assert e["max_deviation_other"] <= F.BEHAVIOUR * e["scale"], (g, e)


def test_paper_case_agrees_to_rounding_almost_everywhere(tmp_path_factory, smc):
    """n = 2: one sgn(S) crossing at t = 2.4 s goes differently (2 rows); the rest is rounding."""
    c = _case(2, tmp_path_factory, smc)["cmp"]
    e = c["closed_loop"]["tau"]
    assert e["rows_same_decisions"] >= 90, F.format_comparison(c)
    assert c["final_deviation"]["q"] <= F.ULPS * F.EPS_FLOAT * c["closed_loop"]["q"]["scale"]


@pytest.mark.parametrize("n", NS)
def test_instruction_counts_reported(n, tmp_path_factory, smc):
    t = _case(n, tmp_path_factory, smc)["target"]
    assert t.instructions_line.startswith("instructions:") and "not cycles" in t.instructions_line
    assert abs(t.calibration["ticks_per_instruction"] - F.TICKS_PER_INSTRUCTION) < 0.01, t.calibration
    for name in (f"smc{n}_step", f"smc{n}_sim_step"):
        d = t.instructions[name]
        assert 0 < d["min"] <= d["mean"] <= d["max"], (name, d)
        assert d["calls"] > 9000
    assert t.instructions[f"smc{n}_sim_step"]["mean"] > t.instructions[f"smc{n}_step"]["mean"]


@pytest.mark.parametrize("n", NS)
def test_stack_measured(n, tmp_path_factory, smc):
    c = _case(n, tmp_path_factory, smc)
    t, tb = c["target"], c["build"]
    static = F.static_stack(tb.ci_files, n)
    frames = F.stack_usage(tb.su_files)
    for name in ("sim_step", "step"):
        painted = t.stack[f"smc{n}_{name}"]
        assert painted >= frames[f"smc{n}_{name}"][0] > 0, (name, painted)
        assert static[name]["bytes"] >= frames[f"smc{n}_{name}"][0]
        assert painted < 64 * 1024


def test_library_is_float_clean_without_fma(tmp_path_factory, smc):
    """-std=c99: no contraction into FMA (which would differ from x86-64); no soft doubles."""
    tb = _case(2, tmp_path_factory, smc)["build"]
    assert F.fma_instructions(tb.lib_objects) == 0
    assert F.double_helpers(tb.lib_objects) == []


@pytest.mark.parametrize("n", NS)
def test_hand_written_step_agrees_and_is_counted(n, tmp_path_factory, smc):
    """make target-report puts the hand-written step (hand_ctrl.c: closed form at n = 2, RNEA at
    n = 3) beside smcN_step: the firmware calls it on smcN_step's inputs and z at every loop step
    and probe and reports the deviation, which stays within the target-vs-host bound on the
    target and on the host; its instructions are counted like smcN_step's."""
    c = _case(n, tmp_path_factory, smc)
    for run in (c["target"], c["host"]):
        h = F.compare_hand(run)
        assert h["ok"], h["problems"]
        assert h["calls"] == 10001
        for g, e in h["groups"].items():
            assert 0.0 < e["scale"] and e["max_deviation"] <= F.ULPS * F.EPS_FLOAT * e["scale"], (g, e)
        # different formulas: rounding differences somewhere, not a copy compared with itself
        assert any(e["max_deviation"] > 0.0 for e in h["groups"].values()), h
    d = c["target"].instructions["hand_step"]
    assert 0 < d["min"] <= d["mean"] <= d["max"] and d["calls"] > 9000, d


def test_hand_written_check_fails_on_a_wrong_step():
    """compare_hand rejects what a wrong hand-written step would report: a deviation of 1e-4 of
    the scale, a refused setup, or a run without the hand line."""
    good = (
        "hand,setup=0,calls=10,errors=0,loop_tau_dev=1e-6,loop_tau_scale=10,probe_tau_dev=1e-6,"
        "probe_tau_scale=10,probe_tau_sw_dev=0,probe_tau_sw_scale=1,probe_s_dev=0,probe_s_scale=1,"
        "probe_z_dev=0,probe_z_scale=1,probe_sgn_differ=0\n"
    )
    assert F.compare_hand(F.parse(good))["ok"]
    assert not F.compare_hand(F.parse(good.replace("loop_tau_dev=1e-6", "loop_tau_dev=1e-3")))["ok"]
    assert not F.compare_hand(F.parse(good.replace("setup=0", "setup=2")))["ok"]
    assert not F.compare_hand(F.parse(good.replace("probe_z_dev=0", "probe_z_dev=nan")))["ok"]
    assert not F.compare_hand(F.parse(""))["ok"]


@pytest.mark.parametrize("n", NS)
def test_size_reports_the_hand_written_controller(n, tmp_path_factory, smc):
    """make size links the hand-written hand_setup + hand_step the same way as the library's."""
    c = _case(n, tmp_path_factory, smc)
    h = F.link_size_hand(c["gen"], n, c["base"] / "size-hand")
    assert h["kind"] == ("closed form" if n == 2 else "RNEA")
    assert 0 < h["library"]["text"] < h["elf"]["text"]
    assert h["library"]["data"] == h["library"]["bss"] == 0


@pytest.mark.parametrize("n", NS)
def test_cost_campaign_covers_every_branch(n, tmp_path_factory, smc):
    """The firmware's cost campaign (run_costs): every law and reading set up and stepped, the
    torque saturated, z clipped at z_max and frozen while saturated (dynamic sliding mode), the
    error returns checked on the target; instructions per call counted for each, the worst case
    at least the mean, and the refused calls within the worst successful step (a NaN
    measurement runs the step kernel before the step looks for the cause, smcN_step's
    step_error: a refusal costs at most a step)."""
    t = _case(n, tmp_path_factory, smc)["target"]
    assert F.cost_problems(t.costs, t.branches, n) == []
    laws = {"dsmc/lyapunov", "dsmc/paper-literal", "dsmc/step3", "smc-sgn", "smc-sat", "smc-tanh", "ct"}
    assert set(t.branches) == laws
    for law in laws:
        step, setup, err = (t.costs[f"smc{n}_{k}"] for k in (f"step {law}", f"setup {law}", f"step {law} errors"))
        assert step["calls"] == 100 and setup["calls"] == 4 and err["calls"] == 3
        assert 0 < step["min"] <= step["mean"] <= step["max"]
        assert err["min"] < step["min"] and err["max"] <= step["max"], (law, err, step)
    for fn in ("forward_dynamics", "inverse_dynamics"):
        c = t.costs[f"smc{n}_{fn} plant"]
        assert c["calls"] == 100 and 0 < c["min"] <= c["max"]


@pytest.mark.parametrize("n", NS)
def test_estimate_counted_beside_the_step(n, tmp_path_factory, smc):
    """The QEMU run counts smcN_estimate (the default params: the constant model) at every sample
    beside smcN_step, and make size's lines (tools/cortexm/size.py) state step, estimate and
    their ratio from those counts; the estimator's firmware keeps the constant-model kernel."""
    import size as S

    c = _case(n, tmp_path_factory, smc)
    t = c["target"]
    est, step = t.instructions[f"smc{n}_estimate"], t.instructions[f"smc{n}_step"]
    assert 0 < est["min"] <= est["mean"] <= est["max"] and est["calls"] > 9000, est
    ins = {
        "step": step,
        "estimate": est,
        "both_mean": step["mean"] + est["mean"],
        "ratio": (step["mean"] + est["mean"]) / step["mean"],
        "target": S.ESTIMATE_TARGET,
    }
    lines = S.instruction_lines({"n": n, "instructions": ins})
    assert f"smc{n}_estimate  {est['min']:.0f} / {est['mean']:.1f}" in lines[2]
    assert f"{ins['ratio']:.2f}x the step alone" in lines[3]
    fw = F.link_size_firmware(c["gen"], n, c["build"].lib_objects, c["base"], with_sim=False, with_estimator=True)
    assert f"smc{n}_k_estimate_eso_b0" in fw["kernels"] and f"smc{n}_k_estimator_b0" in fw["kernels"], fw["kernels"]
