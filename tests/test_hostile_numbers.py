"""Numbers from a robot file (issue 11): what cannot make a usable model is refused at load with
the reason; what passes load gives status codes at run time, never undefined behaviour.

The rule (derive/model/validate.py, docs/trust.md): every nonzero number within BAND = [1e-6, 1e6]
of its SI unit (I and tau_max, of dimension kg m^2, within [1e-18, 1e18]); H(q) positive definite
with condition number <= 1 / (4 n eps) at q = 0, pi and 32 fixed q (double at load; float for
``simulate --precision float``).
"""

from __future__ import annotations

import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from conftest import SANITIZE
from derive.cli import main
from derive.codegen.limits import MAX_N
from derive.model.chain import PlanarChain
from derive.model.dynamics import derive_dynamics
from derive.model.inertia import mass_matrix
from derive.model.robotfile import load_robot
from derive.model.validate import BAND, RobotError, check_usable
from derive.sim.csim import build_sim_program, sim_command
from derive.sim.reference import Case

SAN = SANITIZE
F32_MAX = float(np.finfo(np.float32).max)


def _file(tmp_path: Path, nominal: dict, controller: str = "", name: str = "r.toml") -> Path:
    nominal = {**nominal, "g": nominal.get("g", 0.0)}  # g is required in a robot file
    text = "[nominal]\n" + "".join(f"{k} = {v!r}\n" for k, v in nominal.items())
    if controller:
        text += "[controller]\n" + controller
    p = tmp_path / name
    p.write_text(text)
    return p


def _uniform(l: float, m: float, n: int = 2, g: float = 0.0) -> dict:
    c = PlanarChain.uniform(n, l=l, m=m, g=g)
    return {"l": list(c.l), "m": list(c.m), "lc": list(c.lc), "I": list(c.I), "g": c.g}


def test_the_issue_example_is_refused_with_the_reason(tmp_path, capsys):
    f = _file(tmp_path, {"l": [1.0, 1.0], "m": [1e308, 1.0], "lc": [0.5, 0.5], "I": [0.1, 0.1]})
    assert main(["generate", "--robot", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{f}:3: 'm[1]' = 1e+308 is outside the usable range" in err
    assert "[1e-06, 1e+06]" in err and "single precision" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "field, ok, bad",
    [
        ("l", [1e-6, 1e6], [0.99e-6, 1.01e6]),
        ("m", [1e-6, 1e6], [0.99e-6, 1.01e6]),
    ],
)
def test_length_and_mass_band_edges(tmp_path, field, ok, bad):
    """Inside the band (scaled together so that H stays well conditioned) loads; just outside
    is refused naming the entry."""
    for v in ok + bad:
        d = _uniform(v, 1.0) if field == "l" else _uniform(1.0, v)
        f = _file(tmp_path, d)
        if v in ok:
            load_robot(f)
        else:
            with pytest.raises(RobotError, match=rf"'{field}\[1\]' = .* is outside the usable range"):
                load_robot(f)


@pytest.mark.parametrize(
    "key, value, ok",
    [
        ("I", [0.0, 0.0], True),
        ("I", [1e-30, 0.1], True),
        ("I", [1e3, 1e3], True),
        ("I", [1e-39, 0.1], False),
        ("I", [2e18, 0.1], False),
        ("lc", [0.0, 0.5], True),
        ("lc", [1e-7, 0.5], True),
        ("lc", [1e-39, 0.5], False),
        ("lc", [2e6, 0.5], False),
        ("g", 1e6, True),
        ("g", -1.01e6, False),
        ("g", 1e-39, False),
    ],
)
@pytest.mark.filterwarnings("ignore:lc")
def test_inertia_lc_and_gravity_bands(tmp_path, key, value, ok):
    d = {"l": [1.0, 1.0], "m": [1.0, 1.0], "lc": [0.5, 0.5], "I": [0.1, 0.1], key: value}
    f = _file(tmp_path, d)
    if ok:
        load_robot(f)
    else:
        with pytest.raises(RobotError, match=rf"'{key}(\[\d\])?' = .* is outside the usable range"):
            load_robot(f)


@pytest.mark.parametrize(
    "line, ok",
    [
        ("alpha = [1e6, 1e-6]", True),
        ("alpha = [1.1e6, 2.0]", False),
        ("W = [0.0, 1e6]", True),
        ("W = [1e-7, 1.0]", True),
        ("W = [1e-39, 1.0]", False),
        ("tau_max = [1e-18, 1e18]", True),
        ("tau_max = [1e19, 1.0]", False),
        ("phi = [1e-6, 1.0]", True),
        ("phi = [1e-9, 1.0]", False),
        ("z_max = [1e7, 1.0]", False),
        ("c = [2e6, 1.0]", False),
    ],
)
def test_gain_bands(tmp_path, line, ok):
    f = _file(tmp_path, _uniform(1.0, 1.0), line + "\n")
    if ok:
        load_robot(f)
    else:
        with pytest.raises(RobotError, match=r"\[controller\] '\w+\[\d\]' = .* is outside the usable range"):
            load_robot(f)


def test_case_numbers_obey_the_band(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[nominal]\nl = [1.0]\nm = [1.0]\nlc = [0.5]\nI = [0.1]\ng = 0.0\n[case]\nomega = 1e9\n")
    with pytest.raises(RobotError, match=r"\[case\] 'omega\[1\]' = 1000000000.0 is outside"):
        load_robot(f)


def test_simulate_options_obey_the_band(tmp_path, capsys):
    assert main(["simulate", "--engine", "python", "--alpha", "1e7", "--out", str(tmp_path / "x.csv")]) == 2
    assert "'alpha[1]' = 10000000.0 is outside the usable range" in capsys.readouterr().err


@pytest.mark.parametrize(
    "nominal, what",
    [
        ({"l": [1.0, 1.0], "m": [1.0, 1.0], "lc": [0.5, 0.0], "I": [0.1, 0.0]}, "singular: a point mass on joint 2"),
        ({"l": [1e6, 1e-6], "m": [1e6, 1e-6], "lc": [5e5, 5e-7], "I": [1e17, 0.0]}, "out of proportion"),
    ],
)
def test_ill_conditioned_inertia_is_refused_with_the_reason(tmp_path, nominal, what):
    with pytest.raises(
        RobotError,
        match=r"\[nominal\] the inertia matrix H\(q\) at q = \[.*\] has condition "
        r"number .* more than 1/\(4 n eps\) = .* in double",
    ):
        load_robot(_file(tmp_path, nominal))


def test_float_rule_applies_to_float_simulation_and_warns_on_generate(tmp_path, capsys):
    """Heavy base, light tip: fine in double (cond 1.6e9), refused for --precision float, and
    generate (whose library may be built with SMC_REAL_FLOAT) warns."""
    f = _file(
        tmp_path, {"l": [2.0, 0.05], "m": [1e4, 1e-2], "lc": [1.0, 0.025], "I": [1e4 * 4 / 12, 1e-2 * 0.0025 / 12]}
    )
    load_robot(f)
    assert (
        main(["simulate", "--precision", "float", "--robot", str(f), "--T", "0.01", "--out", str(tmp_path / "x.csv")])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in float: rounding can make it lose positive definiteness" in err
    with pytest.warns(UserWarning, match="SMC_REAL_FLOAT builds of this library: .* in float"):
        from derive.cli import _warn_if_not_float_usable

        _warn_if_not_float_usable(load_robot(f))


def test_mass_matrix_matches_the_symbolic_model():
    rng = np.random.default_rng(3)
    for n in (1, 2, 4):
        chain = PlanarChain(
            l=rng.uniform(0.2, 2, n), m=rng.uniform(0.2, 2, n), lc=rng.uniform(0, 0.2, n), I=rng.uniform(0, 1, n)
        )
        num = derive_dynamics(n).numeric(chain)
        for _ in range(3):
            q = rng.uniform(-np.pi, np.pi, n)
            assert np.allclose(mass_matrix(chain, q), num.H(q), rtol=1e-13, atol=1e-13)


def test_the_band_keeps_the_largest_torque_term_finite_in_float():
    """Why 1e6: at n = MAX_N with every number at the band's top, H0 (Kp pi + W) in float32 is
    finite; one decade more (built without the check) overflows."""
    n = MAX_N
    for top, finite in ((BAND[1], True), (10 * BAND[1], False)):
        chain = PlanarChain.uniform(n, l=top, m=top)
        H = np.float32(mass_matrix(chain, np.zeros(n)))
        with np.errstate(over="ignore"):
            tau = H @ (np.float32(top) ** 2 * np.float32(math.pi) + np.full(n, np.float32(top)))
        assert bool(np.all(np.isfinite(tau))) == finite, (top, tau.max())
    check_usable(PlanarChain.uniform(n, l=BAND[1], m=BAND[1]), "double")


NUM = st.one_of(
    st.floats(),
    st.floats(1e-9, 1e9),
    st.floats(-1e9, 1e9),
    st.sampled_from([0.0, 1e-6, 1e6, 1e-18, 1e18, 1e308, 5e-324, -1.0]),
)


@pytest.mark.filterwarnings("ignore:lc")
@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 4), data=st.data())
@example(n=2, data=None)
def test_whatever_passes_the_rule_is_usable_in_its_precision(n, data):
    """Arbitrary numbers in every chain field: refused with a RobotError, or H is finite and
    positive definite in float64; and if the float rule passes, the float32-rounded H factors
    (Cholesky in float32) and the band-top torque term stays finite in float32."""
    if data is None:
        vals = {"l": [1.0, 1.0], "m": [1e308, 1.0], "lc": [0.5, 0.5], "I": [0.1, 0.1], "g": 0.0}
    else:
        vals = {k: [data.draw(NUM) for _ in range(n)] for k in ("l", "m", "lc", "I")}
        vals["g"] = data.draw(NUM)
    try:
        chain = PlanarChain(**vals)
        check_usable(chain, "double")
    except RobotError as exc:
        assert "\n" not in str(exc)
        return
    assert data is not None, "m = 1e308 must be refused"
    for q in (np.zeros(n), np.full(n, 0.7)):
        H = mass_matrix(chain, q)
        np.linalg.cholesky(H)
        try:
            check_usable(chain, "float")
        except RobotError:
            continue
        H32 = H.astype(np.float32)
        np.linalg.cholesky(H32)
        tau = H32 @ np.full(n, np.float32(BAND[1]) ** 2 * np.float32(math.pi) + np.float32(BAND[1]))
        assert np.all(np.isfinite(tau))


# ---------------------------------------------------------------------------------------------
# run time: edge-of-range robots under ASan + UBSan
# ---------------------------------------------------------------------------------------------
EDGE = {
    "band-top": (
        {"l": [1e6] * 2, "m": [1e6] * 2, "lc": [5e5] * 2, "I": [1e18] * 2, "g": 1e6},
        "alpha = [1e6, 1e6]\nW = [1e6, 1e6]\n",
    ),
    "band-bottom": (
        {"l": [1e-6] * 2, "m": [1e-6] * 2, "lc": [1e-6] * 2, "I": [0.0] * 2, "g": 1e-6},
        "alpha = [1e-6, 1e-6]\nW = [0.0, 1e-6]\nphi = [1e-6, 1e-6]\n",
    ),
    "tiny-arm-huge-gains": (
        {"l": [1e-3] * 2, "m": [1e-3] * 2, "lc": [5e-4] * 2, "I": [1e-10] * 2, "g": 9.81},
        "alpha = [1e6, 1e6]\nW = [1e6, 1e6]\ntau_max = [1e-18, 1e18]\nz_max = [1e-6, 1e6]\n",
    ),
    "heavy-base-light-tip": (
        {"l": [2.0, 0.05], "m": [1e4, 1e-2], "lc": [1.0, 0.025], "I": [3333.0, 2e-6], "g": 9.81},
        'law = "smc-tanh"\nphi = [1e-6, 1e6]\n',
    ),
}


@pytest.fixture(scope="module")
def san_exes():
    return {p: build_sim_program(2, p, cc="gcc", extra_flags=SAN, tag="-asan") for p in ("double", "float")}


@pytest.mark.fuzz
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("edge", list(EDGE))
def test_edge_robots_give_status_codes_not_undefined_behaviour(san_exes, tmp_path, monkeypatch, edge, precision):
    """A robot that passes load, simulated by the sanitized C engine: either a finite result or
    the library's status code (exit 3 with its message), never a sanitizer report."""
    monkeypatch.setenv("ASAN_OPTIONS", "abort_on_error=0:detect_leaks=1")
    monkeypatch.setenv("UBSAN_OPTIONS", "print_stacktrace=1:halt_on_error=1")
    nominal, ctl = EDGE[edge]
    robot = load_robot(_file(tmp_path, nominal, ctl))
    c = robot.controller
    out = tmp_path / "sim.csv"
    cmd = sim_command(
        san_exes[precision],
        robot.nominal,
        robot.actual,
        c.alpha,
        c.W,
        c.switching,
        1e-3,
        0.2,
        0.0,
        Case.paper(2),
        np.zeros(2),
        np.zeros(2),
        out,
        law=c.law,
        c=c.c_eff,
        phi=c.phi_eff,
        tau_max=c.tau_max,
        z_max=c.z_max,
    )
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr, proc.stderr[-3000:]
    assert proc.returncode in (0, 3), (proc.returncode, proc.stderr[-3000:])
    if proc.returncode == 3:
        assert proc.stderr.startswith("smc_sim: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    else:
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        assert data.shape[0] > 100 and np.all(np.isfinite(data))
    print(f"{edge}/{precision}: exit {proc.returncode} {proc.stderr.strip()}")


def test_design_refuses_to_write_gains_outside_the_band(tmp_path, capsys):
    """A margin so large that the proposed W leaves the band: exit 2, no file (dump_robot
    validates the controller it writes back)."""
    out = tmp_path / "d.toml"
    assert main(["design", "--margin", "1e12", "--samples", "0", "--T", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'W[1]'" in err and "outside the usable range" in err
    assert not out.exists()


GAIN = st.one_of(st.floats(), st.floats(-1e7, 1e7), st.sampled_from([0.0, 1e-6, 1e6, 1e-39, 1e18, 1e19, -0.0]))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["alpha", "W", "tau_max", "c", "phi", "z_max"]), a=GAIN, b=GAIN)
def test_any_controller_numbers_are_refused_in_one_line_or_in_the_band(capsys, monkeypatch, key, a, b):
    """Arbitrary floats (TOML has inf and nan) in each controller vector, through the CLI:
    exit 2 with one line, or the generator receives values inside the documented band."""
    from derive.codegen import render

    seen = []
    monkeypatch.setattr(
        render, "generate", lambda config, out_root, progress=None: seen.append(config) or Path(out_root)
    )

    def fmt(v):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))

    with tempfile.TemporaryDirectory() as d:
        f = _file(Path(d), _uniform(1.0, 1.0), f"{key} = [{fmt(a)}, {fmt(b)}]\n")
        rc = main(["generate", "--robot", str(f), "--out", str(Path(d) / "o")])
    err = capsys.readouterr().err
    if rc == 2:
        assert err.count("\n") == 1 and err.startswith("smcgen: error: ")
        return
    assert rc == 0 and seen, err
    lo, hi = {"tau_max": (1e-18, 1e18), "W": (1.1754943508222875e-38, 1e6)}.get(key, BAND)
    for v in getattr(seen[-1].robot.controller, key):
        assert v == 0.0 and key == "W" or lo <= v <= hi, (key, v)
