"""smcN_step runs its kernel before it looks at z and the input (derive/codegen/coverage.py).

The step checks the kernel's outputs and, only on a failure, looks for the cause in the API's
order; a non-finite entry of z or of the input must therefore make a checked output non-finite,
which the generator proves for each kernel from its instructions, or be checked before the
kernel (``unread_finite``).  Checked here:

* the analysis against the kernels themselves: every entry it calls covered, set to NaN, +inf
  or -inf at random valid points, makes a checked output non-finite (CasADi's evaluation, IEEE
  doubles), for every step kernel at n = 2 and 3, with and without the protections;
* the C API, every law: each entry of each input field and of z, and dt, set to NaN, +inf or
  -inf gives the status the API documents (SMC_E_INPUT, SMC_E_STATE, SMC_E_DT), the safe
  torque, and the controller untouched; two faults at once give the first in the API's order;
  finite inputs whose outputs overflow give SMC_E_NONFINITE.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_c_api import make_case, make_input, make_params

from conftest import SMC_E_DT, SMC_E_INPUT, SMC_E_NONFINITE, SMC_E_STATE, SMC_OK, raw, to_np
from derive.codegen import coverage
from derive.codegen import plan as gen_plan
from derive.codegen.clib import LAWS
from derive.codegen.config import GenerateConfig, default_robot

BAD = (math.nan, math.inf, -math.inf)


def _step_kernels(n, protections):
    plan = gen_plan.plan(GenerateConfig(n=n, robot=default_robot(n), protections=protections))
    return [s for s in plan.functions if s.kind == "step"], plan


@pytest.mark.parametrize("n", (2, 3))
@pytest.mark.parametrize("protections", (("tau_max", "z_max", "freeze"), ()), ids=("all", "none"))
def test_covered_entries_make_a_checked_output_non_finite(n, protections):
    rng = np.random.default_rng(20 + n)
    specs, _ = _step_kernels(n, protections)
    for s in specs:
        f = s.function
        blocks = s.out_blocks
        checked = blocks.index("zdot") * n  # s, tau_sw, tau_unsat (or tau); then z[k+1] in C
        un = coverage.step_uncovered(s, n)
        names = [f.name_in(i) for i in range(f.n_in())]

        def checked_outputs(a, f=f, names=names, checked=checked):
            """What smcN_step checks: the kernel's first blocks and z[k+1] = z + dt z' (its
            clip to z_max, where compiled in, proves nothing and is left out)."""
            out = np.asarray(f(*[a[nm] for nm in names])).ravel()
            z_next = a["z"] + a["dt"][0] * out[checked:] if "z_max" not in protections else []
            return np.concatenate((out[:checked], z_next))

        for _trial in range(3):
            args = {nm: rng.uniform(0.3, 1.5, f.nnz_in(i)) for i, nm in enumerate(names)}
            args["dt"] = np.array([1e-3])
            good = checked_outputs(args)
            assert np.all(np.isfinite(good)), s.name
            for inp in ("in", "z"):
                for k in range(f.nnz_in(names.index(inp))):
                    if k in un[inp]:
                        continue
                    for bad in BAD:
                        a = {nm: v.copy() for nm, v in args.items()}
                        a[inp][k] = bad
                        out = checked_outputs(a)
                        assert not np.all(np.isfinite(out)), (s.name, inp, k, bad)
        # every law reads q, qd and their references; dsmc and sta read z, the conventional laws
        # do not, and z[k+1] = z + dt 0 covers it only without the clip to z_max
        z_unread = s.law.startswith("smc-") and "z_max" in protections
        assert all(k >= 2 * n and k < 3 * n for k in un["in"]), (s.name, un)
        assert un["z"] == (list(range(n)) if z_unread else []), (s.name, un)


def _setup(lib, law):
    t = lib.t
    c = make_case(t.n, 3, "double")
    params = make_params(t, c.chain, c, "lyapunov")
    params.law = LAWS[law]
    params.phi[:] = [0.05] * t.n
    params.c[:] = [2.0] * t.n
    ctrl = t.ctrl()
    assert lib.setup(ctrl, params) == SMC_OK, law
    ctrl.z[:] = [0.25, -0.5, 0.75][: t.n] if t.n <= 3 else [0.1] * t.n
    tau = t.array()
    assert lib.step(ctrl, make_input(t, c), c.dt, tau) == SMC_OK
    return ctrl, make_input(t, c), c.dt


def _expect(lib, ctrl, inp, dt, code):
    t = lib.t
    tau = t.array(*([9.0] * t.n))
    before = raw(ctrl)
    st = lib.step(ctrl, inp, dt, tau)
    assert st == code, (st, lib.status_str(st))
    assert ctrl.status == code
    off = type(ctrl).status.offset
    assert raw(ctrl)[:off] == before[:off], "the controller was changed on an error"
    assert to_np(tau).tolist() == to_np(ctrl.tau).tolist(), "tau_out is not the safe torque"


@pytest.mark.parametrize("law", sorted(LAWS))
def test_every_non_finite_entry_gets_its_status(smc, law):
    lib = smc.lib(2)
    t = lib.t
    fields = ("q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref")
    for bad in BAD:
        for fld in fields:
            for k in range(t.n):
                ctrl, inp, dt = _setup(lib, law)
                getattr(inp, fld)[k] = bad
                _expect(lib, ctrl, inp, dt, SMC_E_INPUT)
                _expect(lib, ctrl, inp, 0.0, SMC_E_DT)  # dt comes before the input
                ctrl.z[k] = bad
                _expect(lib, ctrl, inp, 0.0, SMC_E_STATE)  # and z before dt
        for k in range(t.n):
            ctrl, inp, dt = _setup(lib, law)
            ctrl.z[k] = bad
            _expect(lib, ctrl, inp, dt, SMC_E_STATE)
        ctrl, inp, dt = _setup(lib, law)
        _expect(lib, ctrl, inp, bad, SMC_E_DT)
    # finite inputs whose torque overflows: the outputs are refused, not the input
    ctrl, inp, dt = _setup(lib, law)
    inp.qd[0] = 1e300
    _expect(lib, ctrl, inp, dt, SMC_E_NONFINITE)
