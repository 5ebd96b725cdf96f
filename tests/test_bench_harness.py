"""The C benchmark's harness as a correctness check (no timing is asserted).

``benchmarks/bench_c.py`` compares the generated kernels with hand-written C before it
times anything: ``hand_rnea.c`` (an O(n) recursive Newton-Euler written separately) against
``smcN_k_inverse_dynamics``, ``hand_ctrl2.c`` (the paper's controller step in closed form)
against ``smc2_k_step_dsmc_lyapunov``, the hand-written controller on the O(n) recursive
Newton-Euler (``tools/cortexm/c/hand_ctrl.c``, set up from the same ``smcN_params``) against
the API ``smcN_step``, and the API against its kernel, on the tables of random states,
parameters and gains of four seeds.  Here the harness is built and run with the
smallest timing budget; what is asserted is its agreement report, so a change of the kernels'
calling convention or of the generated step shows up in ``make test``, not first in
``make bench``.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the harness's agreement checks do not depend on optimisation (ISO C: no contraction, no fast
# math), so they are built at -O0 here (n = 12's kernels: 2 s instead of 8 s at the benchmark's -O2)
CHECK_FLAGS = ("-O0", "-std=c99")


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_c", ROOT / "benchmarks" / "bench_c.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("bench_c", mod)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("n,specialize", [(2, False), (3, False), (6, False), (12, False), (2, True)])
def test_hand_written_references_agree_with_generated_kernels(n, specialize, tmp_path):
    bench = _bench_module()
    gen_root, obj_root = tmp_path / "gen", tmp_path / "obj"
    gen = bench.generate_timed(n, gen_root, 1, specialize=specialize)
    exe, _ = bench.build(n, gen_root, obj_root, 1, gen["args_header"], cflags=CHECK_FLAGS)
    data = bench.time_once(exe, 1, 1, 1.0, seed=0)  # raises unless every check passed
    checks = data["checks"]
    expected = {
        "inverse_dynamics: kernel vs hand_rnea",
        "api smc_step tau vs kernel",
        "api smc_step z vs kernel z_next",
    }
    expected |= {f"step {o}: api smc_step vs hand_ctrl rnea" for o in ("tau", "z", "s", "tau_sw")}
    if n == 2:
        expected |= {f"step {o}: kernel vs hand_ctrl2" for o in ("tau", "z_next", "s", "tau_sw")}
    assert set(checks) == expected
    for name, c in checks.items():
        assert c["ok"] and c["rel"] <= 1e-9, (name, c)
        assert c["max_gen"] > 0.0, f"{name}: all-zero outputs compare trivially"
    # the API runs exactly the kernel: bit-identical outputs
    assert checks["api smc_step tau vs kernel"]["max_abs"] == 0.0
    assert data["check_seeds"] >= 2
    # timed variants include the hand-written RNEA step (bench_c.py pairs smcN_step with it)
    assert "hand_rnea_step" in data["variants"]


@pytest.mark.slow
def test_harness_fails_loudly_when_the_hand_written_step_disagrees(tmp_path, monkeypatch):
    """The agreement check is live: the hand-written RNEA controller with one inertia off by
    1e-6 (relative) is caught (exit status 3, ChecksFailed) before anything is timed."""
    bench = _bench_module()
    src = (bench.HAND_DIR / "hand_ctrl.c").read_text()
    needle = "h.J[i] = p->model.I[i] + h.mlc[i] * p->model.lc[i];"
    assert src.count(needle) == 1
    wrong = tmp_path / "hand"
    shutil.copytree(bench.HAND_DIR, wrong)
    (wrong / "hand_ctrl.c").write_text(
        src.replace(needle, "h.J[i] = (1 + 1e-6) * p->model.I[i] + h.mlc[i] * p->model.lc[i];")
    )
    monkeypatch.setattr(bench, "HAND_DIR", wrong)
    gen_root, obj_root = tmp_path / "gen", tmp_path / "obj"
    gen = bench.generate_timed(3, gen_root, 1)
    exe, _ = bench.build(3, gen_root, obj_root, 1, gen["args_header"], cflags=CHECK_FLAGS)
    with pytest.raises(bench.ChecksFailed, match="hand_ctrl rnea"):
        bench.time_once(exe, 1, 1, 1.0, seed=0)
