"""A payload at the tip (derive.model.payload.compose_payload, [nominal.payload] / [actual.payload]).

The composed chain's H and G are compared with a numpy model that carries the payload as an extra
rigid body on the last link; the regressor's payload columns with the composed parameters; a
payload robot file is loaded, written back, generated and simulated.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_regressor import general_chain

from conftest import assert_rel_close
from derive import PlanarChain, derive_dynamics, load_robot
from derive.cli import main
from derive.model import regressor as rg
from derive.model.payload import compose_payload
from derive.model.robotfile import dump_robot
from derive.model.validate import RobotError


def bodies_H_G(chain, payload, q):
    """H(q), G(q) of the links of ``chain`` plus the payload as its own body fixed to the last
    link: sum over bodies of m Jv^T Jv + I Jw^T Jw and m (g Jv_y - gx Jv_x) (gravity (gx, -g))."""
    n = chain.n
    sense, off = np.asarray(chain.sense), np.asarray(chain.offset)
    phi = np.cumsum(sense * q + off)
    joints = [np.zeros(2)]
    for k in range(n - 1):
        joints.append(joints[-1] + chain.l[k] * np.array([np.cos(phi[k]), np.sin(phi[k])]))
    bodies = [(k, chain.m[k], chain.lc[k], chain.lcy[k], chain.I[k]) for k in range(n)]
    bodies.append((n - 1, payload["mass"], payload["x"], payload["y"], payload["I"]))
    H, G = np.zeros((n, n)), np.zeros(n)
    for k, m, x, y, I in bodies:
        c, s = np.cos(phi[k]), np.sin(phi[k])
        p = joints[k] + np.array([c * x - s * y, s * x + c * y])
        Jv, Jw = np.zeros((2, n)), np.zeros(n)
        for j in range(k + 1):  # joint j turns everything beyond it about its axis, at rate sense_j
            r = p - joints[j]
            Jv[:, j] = sense[j] * np.array([-r[1], r[0]])
            Jw[j] = sense[j]
        H += m * Jv.T @ Jv + I * np.outer(Jw, Jw)
        G += m * (chain.g * Jv[1] - chain.gx * Jv[0])
    return H, G


@pytest.mark.parametrize("seed", (0, 1))
@pytest.mark.parametrize("n", (1, 2, 3, 5))
def test_composed_chain_matches_extra_body(n, seed):
    """H, G of the chain composed with a payload equal those of the links plus the payload as an
    extra body (numpy, 1e-12), at random q of random general chains; and differ without it."""
    rng = np.random.default_rng(5100 + 10 * n + seed)
    chain = general_chain(rng, n)
    payload = {
        "mass": float(rng.uniform(0.2, 2.0)),
        "x": float(rng.uniform(0.5, 1.2) * chain.l[-1]),
        "y": float(rng.uniform(-0.2, 0.2)),
        "I": float(rng.uniform(0.0, 0.05)),
    }
    comp = compose_payload(chain, payload)
    nm = derive_dynamics(n).numeric(comp)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, n)
        H, G = bodies_H_G(chain, payload, q)
        assert_rel_close(nm.H(q), H, 1e-12, "H")
        assert_rel_close(nm.G(q), G, 1e-12, "G")
        H0, _ = bodies_H_G(chain, {"mass": 0.0, "x": 0.0, "y": 0.0, "I": 0.0}, q)
        assert np.max(np.abs(H0 - H)) > 1e-3 * np.max(np.abs(H))


def test_payload_columns_are_linear():
    """Y with the payload's columns, times [theta of the links, (mp, mp x, mp y, Ip + mp (x^2 + y^2))],
    is the composed chain's torque."""
    rng = np.random.default_rng(9)
    chain = general_chain(rng, 3)
    pl = {"mass": 0.8, "x": 0.4, "y": -0.05, "I": 0.02}
    gm = rg.geometry(chain)
    q, qd, qdd = rng.uniform(-2.0, 2.0, (3, 5, 3))
    Y = rg.regressor(gm.pop("l"), gm.pop("g"), q, qd, qdd, payload=True, **gm)
    th = np.concatenate(
        [
            rg.phys_vector(chain),
            [
                pl["mass"],
                pl["mass"] * pl["x"],
                pl["mass"] * pl["y"],
                pl["I"] + pl["mass"] * (pl["x"] ** 2 + pl["y"] ** 2),
            ],
        ]
    )
    assert_rel_close(Y @ th, rg.torque(compose_payload(chain, pl), q, qd, qdd), 1e-12, "payload columns")


def test_zero_payload_changes_nothing():
    """An absent or all-zero payload returns the chain itself (the paper case unchanged)."""
    c = PlanarChain.paper_actual()
    assert compose_payload(c, {}) is c and compose_payload(c, {"mass": 0, "x": 0.3}) is c
    assert compose_payload(c, {"I": 0.01}).I == (c.I[0], c.I[1] + 0.01)


PAYLOAD_FILE = """name = "payload_arm"

[nominal]
l = [1.0, 1.0]
m = [1.0, 1.0]
lc = [0.5, 0.5]
I = [0.0833, 0.0833]
g = 9.81

[nominal.payload]
mass = 0.5
x = 1.0
I = 0.001

[actual]
l = [1.0, 1.0]
m = [1.0, 1.5]
lc = [0.7, 0.7]
I = [0.0833, 0.1513]
g = 9.81

[actual.payload]
mass = 0.8
x = 0.9
y = 0.05
I = 0.002
"""


def test_payload_robot_file(tmp_path, capsys):
    """A robot file's payload tables are composed at load; the file written back holds the
    composed last link and loads to the same chains; bad payloads are one line and exit 2."""
    f = tmp_path / "p.toml"
    f.write_text(PAYLOAD_FILE)
    spec = load_robot(f)
    base = PlanarChain(l=[1.0, 1.0], m=[1.0, 1.5], lc=[0.7, 0.7], I=[0.0833, 0.1513], g=9.81)
    assert spec.actual == compose_payload(base, {"mass": 0.8, "x": 0.9, "y": 0.05, "I": 0.002})
    assert spec.nominal.m == (1.0, 1.5) and spec.actual.m == (1.0, 2.3)
    back = tmp_path / "back.toml"
    back.write_text(dump_robot(spec))
    assert load_robot(back).nominal == spec.nominal and load_robot(back).actual == spec.actual
    assert "[nominal.payload]" not in back.read_text() and "mass" not in back.read_text()
    for bad, msg in (
        ("mass = -0.5", "'payload.mass' must be >= 0"),
        ("mas = 0.5", "unknown key 'mas'"),
        ('mass = "a"', "must be a finite number"),
    ):
        g = tmp_path / "bad.toml"
        g.write_text(PAYLOAD_FILE.replace("mass = 0.5", bad))
        with pytest.raises(RobotError, match=msg):
            load_robot(g)
        assert (
            main(["simulate", "--engine", "python", "--robot", str(g), "--T", "0.1", "--out", str(tmp_path / "x.csv")])
            == 2
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg.strip("'") in err[0] and "bad.toml:11:" in err[0], err


@pytest.mark.slow
def test_payload_robot_generates_and_simulates(tmp_path, capsys):
    """smcgen generate bakes the composed chains into the defaults; smcgen simulate with the
    payload file equals (python engine, byte for byte) the run of a file holding the composed
    links, the C engine agrees with it, and the payload changes the run."""
    f = tmp_path / "p.toml"
    f.write_text(PAYLOAD_FILE)
    spec = load_robot(f)
    assert main(["generate", "--robot", str(f), "--out", str(tmp_path / "gen")]) == 0
    h = (tmp_path / "gen" / "n2" / "smc2.h").read_text()
    assert f".m = {{ SMC_LIT({spec.actual.m[0]!r}), SMC_LIT({spec.actual.m[1]!r}) }}" in h
    assert f"SMC_LIT({spec.actual.lc[1]!r})" in h and f"SMC_LIT({spec.nominal.I[1]!r})" in h
    composed = tmp_path / "composed.toml"
    composed.write_text(dump_robot(spec))
    plain = tmp_path / "plain.toml"
    plain.write_text("\n".join(ln for ln in PAYLOAD_FILE.split("\n\n") if "payload]" not in ln))
    runs = {}
    for name, robot, engine in (
        ("p", f, "python"),
        ("comp", composed, "python"),
        ("plain", plain, "python"),
        ("c", f, "c"),
    ):
        out = tmp_path / f"{name}.csv"
        assert main(["simulate", "--engine", engine, "--robot", str(robot), "--T", "1", "--out", str(out)]) == 0
        runs[name] = out
    capsys.readouterr()
    assert runs["p"].read_bytes() == runs["comp"].read_bytes()

    def cols(path):
        return np.genfromtxt(path, delimiter=",", names=True)

    p, c, plain_ = cols(runs["p"]), cols(runs["c"]), cols(runs["plain"])
    for k in ("q1", "q2"):
        assert_rel_close(c[k], p[k], 1e-6, k)
        assert np.max(np.abs(plain_[k] - p[k])) > 1e-4, k
