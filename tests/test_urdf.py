"""``smcgen import-urdf`` (derive/model/urdf.py) against Pinocchio loading the same URDF.

The tests write URDFs with every feature the importer handles: a tilted motion plane (the
base link rotated in the root frame and the joint frames rotated arbitrarily about and off the
axis), reversed axes, continuous joints, centres of mass off the joint line and out of the
plane, rotated inertial frames with full inertia tensors, fixed joints both between moving
joints and as leaves (a flange with a mass, a massless tool frame), joint origins off the plane.
``pinocchio.buildModelFromUrdf`` builds its own model of the file (it merges fixed joints
itself); H = crba, M qd = nonLinearEffects - G and G = computeGeneralizedGravity must equal
the imported robot's model at random q within 1e-9 relative.  Pinocchio's continuous joints
have the configuration (cos q, sin q), so the same joint position q is given to both.

The refusals (one line naming the element, exit 2) and the safe XML parse are tested on
small hand-written files.
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from derive import derive_dynamics
from derive.cli import main
from derive.codegen.plan import c_list
from derive.model.robotfile import load_robot
from derive.model.urdf import MAX_BYTES, UrdfError, import_urdf

RTOL = 1e-9


# ---------------------------------------------------------------------------------------
# writing test URDFs
# ---------------------------------------------------------------------------------------
def _rot(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _rpy_of(R: np.ndarray) -> tuple:
    """URDF rpy of R = Rz(y) Ry(p) Rx(r) (away from the pitch singularity)."""
    p = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    r = math.atan2(R[2, 1], R[2, 2])
    y = math.atan2(R[1, 0], R[0, 0])
    return r, p, y


def _v(x) -> str:
    return " ".join(repr(float(v)) for v in x)


def _origin(R, t) -> str:
    return f'<origin xyz="{_v(t)}" rpy="{_v(_rpy_of(R))}"/>'


def _inertial(rng, scale=1.0) -> str:
    m = float(rng.uniform(0.3, 3.0)) * scale
    A = rng.normal(size=(3, 3))
    Ic = 0.05 * m * (A @ A.T + 0.3 * np.eye(3))
    R = _rot(rng)
    # the tag's inertia is in the inertial frame: R Ic R^T in the link frame
    com = rng.uniform(-0.3, 0.3, 3)
    Ic = [[float(x) for x in row] for row in Ic]
    return (
        f'<inertial>{_origin(R, com)}<mass value="{m!r}"/>'
        f'<inertia ixx="{Ic[0][0]!r}" ixy="{Ic[0][1]!r}" ixz="{Ic[0][2]!r}" iyy="{Ic[1][1]!r}" '
        f'iyz="{Ic[1][2]!r}" izz="{Ic[2][2]!r}"/></inertial>'
    )


def write_urdf(
    path: Path, n: int, seed: int, features: bool = True, dynamics: bool = False, rotors: bool = False
) -> dict:
    """A planar n-joint chain with every feature; returns what was written (joint names...).
    ``dynamics`` gives each moving joint a ``<dynamics damping friction>``, ``rotors`` a
    transmission with Drake's rotor inertia and gear ratio (the first joint's without a gear
    ratio: 1) next to a ROS transmission without them; both drawn after everything else, so the
    rest of the file is the same as without them."""
    rng = np.random.default_rng(seed)
    links, joints = [], []
    links.append('<link name="world"/>')
    # base link rotated (and moved) in the world: the plane is tilted
    Rb = _rot(rng) if features else np.eye(3)
    links.append(f'<link name="base_link">{_inertial(rng)}</link>')
    joints.append(
        f'<joint name="world_fix" type="fixed"><parent link="world"/><child link="base_link"/>'
        f"{_origin(Rb, rng.uniform(-1, 1, 3))}</joint>"
    )
    nrm = _rot(rng)[:, 0] if features else np.array([0.0, 0.0, 1.0])  # plane normal in base_link's frame
    R_abs = np.eye(3)  # orientation of the current parent frame in base_link's frame
    parent = "base_link"
    names = []
    for k in range(n):
        # a fixed intermediate link before the joint (k > 0), carrying mass
        if features and k > 0 and k % 2 == 0:
            Rf = _rot(rng)
            mid = f"mid{k}"
            links.append(f'<link name="{mid}">{_inertial(rng, 0.3)}</link>')
            joints.append(
                f'<joint name="fix_mid{k}" type="fixed"><parent link="{parent}"/><child link="{mid}"/>'
                f"{_origin(Rf, rng.uniform(-0.2, 0.4, 3))}</joint>"
            )
            R_abs = R_abs @ Rf
            parent = mid
        Rj = _rot(rng) if features else np.eye(3)
        t = rng.uniform(0.2, 0.8, 3) if k > 0 else rng.uniform(-0.2, 0.2, 3)
        if not features:
            t[2] = 0.0
        R_child = R_abs @ Rj
        sign = -1.0 if (features and rng.random() < 0.5) else 1.0
        axis = sign * (R_child.T @ nrm)
        jtype = "continuous" if (features and k % 3 == 1) else "revolute"
        limit = (
            f'<limit lower="-2.5" upper="2.0" effort="{float(10 + k)!r}" velocity="3.0"/>'
            if jtype == "revolute"
            else f'<limit effort="{float(20 + k)!r}" velocity="4.0"/>'
        )
        child = f"link{k + 1}"
        name = f"joint{k + 1}"
        names.append(name)
        links.append(f'<link name="{child}">{_inertial(rng)}</link>')
        joints.append(
            f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'{_origin(Rj, t)}<axis xyz="{_v(axis)}"/>{limit}@DYN{k}@</joint>'
        )
        R_abs = R_child
        parent = child
        if features and k % 2 == 1:  # a sensor hanging off this link through a fixed joint
            links.append(f'<link name="sensor{k + 1}">{_inertial(rng, 0.2)}</link>')
            joints.append(
                f'<joint name="fix_sensor{k + 1}" type="fixed"><parent link="{child}"/>'
                f'<child link="sensor{k + 1}"/>{_origin(_rot(rng), rng.uniform(-0.3, 0.3, 3))}</joint>'
            )
    # flange with a mass and a massless tool frame at the tip
    tip = parent
    if features:
        links.append(f'<link name="flange">{_inertial(rng, 0.2)}</link>')
        joints.append(
            f'<joint name="fix_flange" type="fixed"><parent link="{parent}"/><child link="flange"/>'
            f"{_origin(_rot(rng), rng.uniform(0.05, 0.2, 3))}</joint>"
        )
        links.append('<link name="tool0"/>')
        joints.append(
            f'<joint name="fix_tool" type="fixed"><parent link="flange"/><child link="tool0"/>'
            f"{_origin(_rot(rng), rng.uniform(0.0, 0.1, 3))}</joint>"
        )
        tip = "tool0"
    drng = np.random.default_rng(1000 + seed)
    damping, friction, rotor, gear = [], [], [], []
    trans = []
    for k in range(n):
        if rotors:
            rotor.append(float(drng.uniform(1e-6, 1e-4)))
            gear.append(1.0 if k == 0 else float(drng.uniform(10.0, 160.0)) * (-1.0 if k == 2 else 1.0))
            ratio = "" if k == 0 else f'<drake:gear_ratio value="{gear[-1]!r}"/>'
            trans.append(
                f'<transmission name="t{k + 1}"><type>transmission_interface/SimpleTransmission</type>'
                f'<joint name="{names[k]}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
                f'<actuator name="m{k + 1}"><mechanicalReduction>{abs(gear[-1])!r}</mechanicalReduction>'
                f'<drake:rotor_inertia value="{rotor[-1]!r}"/>{ratio}</actuator></transmission>'
            )
    if rotors:  # a ROS transmission without Drake's tags: ignored
        trans.append(
            f'<transmission name="ros_only"><joint name="{names[-1]}"/><actuator name="extra">'
            "<mechanicalReduction>50</mechanicalReduction></actuator></transmission>"
        )
    ns = ' xmlns:drake="http://drake.mit.edu"' if rotors else ""
    text = (
        f'<?xml version="1.0"?>\n<robot name="test_{n}_{seed}"{ns}>\n'
        + "\n".join(links + joints + trans)
        + "\n</robot>\n"
    )
    for k in range(n):
        tag = ""
        if dynamics:
            damping.append(float(drng.uniform(0.0, 2.0)))
            friction.append(float(drng.uniform(0.0, 0.5)))
            tag = f'<dynamics damping="{damping[-1]!r}" friction="{friction[-1]!r}"/>'
        text = text.replace(f"@DYN{k}@", tag)
    path.write_text(text)
    return {"names": names, "tip": tip, "damping": damping, "friction": friction, "rotor": rotor, "gear": gear}


# ---------------------------------------------------------------------------------------
# Pinocchio
# ---------------------------------------------------------------------------------------
def pin_terms(urdf: Path, q, qd):
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    cfg = np.zeros(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        k = jm.idx_v
        if jm.nq == 2:  # continuous: (cos q, sin q)
            cfg[jm.idx_q], cfg[jm.idx_q + 1] = math.cos(q[k]), math.sin(q[k])
        else:
            cfg[jm.idx_q] = q[k]
    H = pin.crba(model, data, cfg).copy()
    H = np.triu(H) + np.triu(H, 1).T
    nle = pin.nonLinearEffects(model, data, cfg, np.asarray(qd, float)).copy()
    G = pin.computeGeneralizedGravity(model, data, cfg).copy()
    return H, nle - G, G, [model.names[j] for j in range(1, model.njoints)]


def _rel_err(a, b, floor: float = 1e-300) -> float:
    """max |a - b| relative to max |b|, or to ``floor`` when b is smaller (terms that vanish:
    M qd of one joint, G of a horizontal plane)."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), floor))


@pytest.mark.parametrize("n,seed", [(1, 0), (2, 1), (3, 2), (4, 3), (5, 4), (6, 5), (3, 7), (2, 8)])
def test_import_matches_pinocchio(tmp_path, n, seed):
    """H, M qd, G of the imported chain equal Pinocchio's on the same URDF (1e-9 relative)."""
    urdf = tmp_path / "r.urdf"
    info = write_urdf(urdf, n, seed)
    imp = import_urdf(urdf)
    assert imp.joints == tuple(info["names"]) and imp.tip == f"link{n}" and imp.base == "world"
    nm = derive_dynamics(n).numeric(imp.chain)
    # the tip frame chosen (tool0) changes the last link's frame, not the dynamics
    nm_tool = derive_dynamics(n).numeric(import_urdf(urdf, tip=info["tip"]).chain)
    rng = np.random.default_rng(100 + seed)
    for _ in range(4):
        q = rng.uniform(-math.pi, math.pi, n)
        qd = rng.uniform(-2, 2, n)
        H, Mqd, G, names = pin_terms(urdf, q, qd)
        assert names == info["names"]
        # floors: |M qd| <~ |dH/dq| |qd|^2 and |G| <~ |H| |g| / (1 m), sizes of the terms
        fM, fG = np.max(np.abs(H)) * np.max(np.abs(qd)) ** 2, np.max(np.abs(H)) * 9.81
        assert _rel_err(nm.H(q), H) <= RTOL
        assert _rel_err(nm.M(q, qd) @ qd, Mqd, fM) <= RTOL
        assert _rel_err(nm.G(q), G, fG) <= RTOL
        assert _rel_err(nm_tool.H(q), H) <= RTOL and _rel_err(nm_tool.G(q), G, fG) <= RTOL


@pytest.mark.parametrize("n,seed", [(2, 3), (4, 6)])
def test_joint_dynamics_become_friction(tmp_path, n, seed):
    """<dynamics damping friction> become fv and fc, as Pinocchio reads them (model.damping,
    model.friction); the rigid-body terms are those of the same file without them."""
    urdf, plain = tmp_path / "d.urdf", tmp_path / "p.urdf"
    info = write_urdf(urdf, n, seed, dynamics=True)
    write_urdf(plain, n, seed)
    chain = import_urdf(urdf).chain
    model = pin.buildModelFromUrdf(str(urdf))
    assert list(chain.fv) == info["damping"] == list(model.damping)
    assert list(chain.fc) == info["friction"] == list(model.friction)
    assert not any(chain.armature)
    rigid = import_urdf(plain).chain
    assert chain.as_vector()[: 7 * n + 2] == rigid.as_vector()[: 7 * n + 2]
    bad = tmp_path / "bad.urdf"
    bad.write_text(urdf.read_text().replace(f'damping="{info["damping"][0]!r}"', 'damping="-1.0"', 1))
    with pytest.raises(UrdfError, match="joint 'joint1' <dynamics damping> must be >= 0"):
        import_urdf(bad)


@pytest.mark.parametrize("n,seed", [(1, 4), (3, 5), (4, 6)])
def test_transmission_rotor_inertia_becomes_armature(tmp_path, n, seed):
    """Drake's <drake:rotor_inertia> and <drake:gear_ratio> (default 1) in a transmission become
    the joint's armature gear_ratio^2 * rotor_inertia; H of the import equals Pinocchio's crba on
    the same URDF with model.armature set to those values (Pinocchio's parser does not read
    them); a ROS transmission without the tags changes nothing; the rest equals the plain file."""
    urdf, plain = tmp_path / "a.urdf", tmp_path / "p.urdf"
    info = write_urdf(urdf, n, seed, rotors=True)
    write_urdf(plain, n, seed)
    chain = import_urdf(urdf).chain
    want = [r * g * g for r, g in zip(info["rotor"], info["gear"])]
    assert list(chain.armature) == want and all(a > 0 for a in want)
    rigid = import_urdf(plain).chain
    assert chain.as_vector()[:-n] == rigid.as_vector()[:-n]
    model = pin.buildModelFromUrdf(str(urdf))
    model.armature = np.array(want)
    data = model.createData()
    nm = derive_dynamics(n).numeric(chain)
    rng = np.random.default_rng(200 + seed)
    for _ in range(3):
        q = rng.uniform(-math.pi, math.pi, n)
        cfg = np.zeros(model.nq)
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nq == 2:
                cfg[jm.idx_q], cfg[jm.idx_q + 1] = math.cos(q[jm.idx_v]), math.sin(q[jm.idx_v])
            else:
                cfg[jm.idx_q] = q[jm.idx_v]
        H = pin.crba(model, data, cfg).copy()
        H = np.triu(H) + np.triu(H, 1).T
        assert _rel_err(nm.H(q), H) <= RTOL  # the numpy model's H carries the armature
        assert _rel_err(derive_dynamics(n).numeric(rigid).H(q), H) > 100 * RTOL  # and it is visible


@pytest.mark.parametrize(
    "old,new,msg",
    [
        (
            '<drake:rotor_inertia value="{r}"/>',
            '<drake:rotor_inertia value="-1e-5"/>',
            "transmission 't1' <drake:rotor_inertia value> must be >= 0",
        ),
        (
            '<drake:rotor_inertia value="{r}"/>',
            "<drake:rotor_inertia/>",
            "transmission 't1' <drake:rotor_inertia value> is missing",
        ),
        ('<drake:rotor_inertia value="{r}"/>', '<drake:rotor_inertia value="nan"/>', "must be a finite number"),
        ('<drake:rotor_inertia value="{r}"/>', "", None),
        (
            '<joint name="joint1"><hardwareInterface>',
            '<joint name="nope"><hardwareInterface>',
            "transmission 't1' names joint 'nope', which is not defined",
        ),
        (
            '<joint name="joint1"><hardwareInterface>',
            '<joint name="joint2"/><joint name="joint1"><hardwareInterface>',
            "transmission 't1' carries a rotor inertia but names 2 joints",
        ),
        (
            '<drake:rotor_inertia value="{r}"/>',
            '<drake:rotor_inertia value="{r}"/><drake:gear_ratio value="2.0"/><drake:gear_ratio value="3.0"/>',
            "transmission 't1' has more than one <drake:gear_ratio>",
        ),
        (
            '<drake:rotor_inertia value="{r}"/></actuator>',
            '<drake:rotor_inertia value="{r}"/></actuator>'
            '<actuator name="b"><drake:gear_ratio value="3.0"/></actuator>',
            "transmission 't1' has Drake rotor terms in 2 actuators",
        ),
    ],
)
def test_transmission_errors(tmp_path, old, new, msg):
    """A negative, missing or non-finite rotor inertia, a transmission naming an unknown joint or
    several joints: one line naming it (UrdfError); without its rotor inertia a joint has none."""
    urdf = tmp_path / "a.urdf"
    info = write_urdf(urdf, 2, 9, rotors=True)
    text = urdf.read_text()
    old = old.format(r=repr(info["rotor"][0]))
    assert old in text
    urdf.write_text(text.replace(old, new.format(r=repr(info["rotor"][0])), 1))
    if msg is None:
        assert import_urdf(urdf).chain.armature[0] == 0.0
        return
    with pytest.raises(UrdfError, match=re.escape(msg)):
        import_urdf(urdf)


def test_transmission_overflow_and_joint_off_the_chain(tmp_path):
    """gear_ratio^2 * rotor_inertia that overflows is one line naming the transmission; a rotor
    inertia on a joint that is not a moving joint of the chain is ignored with a note."""
    urdf = tmp_path / "a.urdf"
    info = write_urdf(urdf, 3, 11, rotors=True)
    text = urdf.read_text()
    r1 = f'<drake:rotor_inertia value="{info["rotor"][1]!r}"/>'
    assert r1 in text
    urdf.write_text(
        text.replace(r1, '<drake:rotor_inertia value="1e300"/>', 1).replace(
            f'<drake:gear_ratio value="{info["gear"][1]!r}"/>', '<drake:gear_ratio value="1e10"/>', 1
        )
    )
    with pytest.raises(UrdfError, match=re.escape("transmission 't2': gear_ratio^2 * rotor_inertia is not finite")):
        import_urdf(urdf)
    fixed = text.replace(
        "</robot>",
        '<transmission name="tool"><joint name="fix_tool"/><actuator name="x">'
        '<drake:rotor_inertia value="0.5"/></actuator></transmission>\n</robot>',
    )
    urdf.write_text(fixed)
    imp = import_urdf(urdf)
    assert list(imp.chain.armature) == [r * g * g for r, g in zip(info["rotor"], info["gear"])]
    assert any("joint 'fix_tool' has a rotor inertia" in note for note in imp.notes), imp.notes


@pytest.mark.parametrize("n,seed", [(2, 1), (3, 2), (5, 4)])
def test_regressor_of_imported_chain(tmp_path, n, seed):
    """The regressor (derive.model.regressor) of an imported general-link chain: Y theta equals
    Pinocchio's H qdd + nonLinearEffects on the same URDF (1e-9 relative), and its lateral base
    regressor has full column rank, so the import can be identified."""
    from derive.model import regressor as rg

    urdf = tmp_path / "r.urdf"
    write_urdf(urdf, n, seed)
    chain = import_urdf(urdf).chain
    gm = rg.geometry(chain)
    l, g = gm.pop("l"), gm.pop("g")
    rng = np.random.default_rng(300 + seed)
    th = rg.phys_vector(chain)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-math.pi, math.pi, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        H, Mqd, G, _ = pin_terms(urdf, q, qd)
        tau = H @ qdd + Mqd + G
        assert _rel_err(rg.regressor(l, g, q, qd, qdd, **gm)[0] @ th, tau, np.max(np.abs(H)) * 9.81) <= RTOL
    q, qd, qdd = (rng.uniform(-math.pi, math.pi, (8 * n + 10, n)) for _ in range(3))
    Yb = rg.base_regressor(l, g, q, qd, qdd, lateral=True, **gm)
    nb = len(rg.base_names(n, rg.has_gravity(chain), True))
    assert rg.is_lateral(chain) and np.linalg.matrix_rank(Yb.reshape(-1, nb)) == nb


def test_features_are_exercised(tmp_path):
    """The feature URDFs do contain reversed axes, offsets, off-line centres of mass, gravity
    off -y and continuous joints (so the comparison above is not on a paper chain)."""
    senses, offsets, lcys, gxs = [], [], [], []
    for n, seed in [(3, 2), (4, 3), (5, 4), (6, 5)]:
        urdf = tmp_path / f"r{seed}.urdf"
        write_urdf(urdf, n, seed)
        c = import_urdf(urdf).chain
        senses += c.sense
        offsets += c.offset
        lcys += c.lcy
        gxs.append(c.gx)
        assert "continuous" in urdf.read_text()
    assert -1.0 in senses and 1.0 in senses
    assert min(abs(o) for o in offsets[1:]) > 0 and max(abs(v) for v in lcys) > 0.01 and max(map(abs, gxs)) > 0.1


def test_plain_urdf_is_the_paper_link(tmp_path):
    """A URDF with z axes, joints along x and centres of mass on the x-axis (inertial frames
    unrotated) imports as the paper's link: sense +1, zero offsets, lcy = 0; g along -y when
    the plane is vertical (base rotated so that z_base is horizontal)."""
    urdf = tmp_path / "plain.urdf"
    links = ['<link name="base"/>']
    joints = []
    parent = "base"
    for k in range(3):
        links.append(
            f'<link name="l{k + 1}"><inertial><origin xyz="0.25 0 0"/><mass value="1.5"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>'
        )
        x = 0.0 if k == 0 else 0.5
        joints.append(
            f'<joint name="j{k + 1}" type="revolute"><parent link="{parent}"/><child link="l{k + 1}"/>'
            f'<origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>'
        )
        parent = f"l{k + 1}"
    urdf.write_text('<robot name="plain">' + "".join(links + joints) + "</robot>")
    c = import_urdf(urdf, gravity=(0.0, -9.81, 0.0)).chain
    assert c.sense == (1.0, 1.0, 1.0) and c.offset == (0.0, 0.0, 0.0) and c.lcy == (0.0, 0.0, 0.0)
    assert c.l == (0.5, 0.5, 1.0) and c.lc == (0.25, 0.25, 0.25) and c.I == (0.03, 0.03, 0.03)
    assert c.g == 9.81 and c.gx == 0.0
    horizontal = import_urdf(urdf).chain  # URDF default gravity -z: normal to this plane
    assert horizontal.g == 0.0 and horizontal.gx == 0.0


# ---------------------------------------------------------------------------------------
# the CLI and the robot file
# ---------------------------------------------------------------------------------------
def test_cli_writes_a_robot_file_that_loads(tmp_path, capsys):
    """smcgen import-urdf writes a robot file; it loads back to the imported chain, with the
    URDF's efforts as tau_max and its position/velocity limits (continuous: -inf, inf)."""
    urdf = tmp_path / "r.urdf"
    write_urdf(urdf, 3, 2)
    out = tmp_path / "r.toml"
    assert main(["import-urdf", str(urdf), "--out", str(out), "--no-design"]) == 0
    spec = load_robot(out)
    imp = import_urdf(urdf)
    assert spec.nominal.as_vector() == imp.chain.as_vector() and spec.actual == spec.nominal
    assert spec.controller.tau_max == (10.0, 21.0, 12.0)
    assert spec.limits["lower"] == [-2.5, -math.inf, -2.5] and spec.limits["upper"] == [2.0, math.inf, 2.0]
    assert spec.limits["velocity"] == [3.0, 4.0, 3.0]
    text = out.read_text()
    assert text.startswith("# Imported from r.urdf") and "joint1, joint2, joint3" in text
    # deterministic: a second import writes the same bytes
    out2 = tmp_path / "r2.toml"
    assert main(["import-urdf", str(urdf), "--out", str(out2), "--no-design"]) == 0
    assert out2.read_bytes() == out.read_bytes()


def test_cli_base_tip_and_gravity(tmp_path):
    """--base/--tip choose a sub-chain (links beyond the tip must then be rigid: refused when a
    moving joint follows); --gravity gives the root frame's gravity."""
    urdf = tmp_path / "r.urdf"
    write_urdf(urdf, 3, 4)
    full = import_urdf(urdf)
    sub = import_urdf(urdf, base="base_link", tip="link3")
    assert sub.base == "base_link" and sub.tip == full.tip == "link3"
    nf, ns = (derive_dynamics(3).numeric(c) for c in (full.chain, sub.chain))
    q = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(ns.H(q), nf.H(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ns.G(q), nf.G(q), rtol=1e-12, atol=1e-12)
    with pytest.raises(UrdfError, match="joint 'joint3' .* moves link 'link3', which is not on the chain"):
        import_urdf(urdf, tip="link2")
    g2 = import_urdf(urdf, gravity=(0.0, 0.0, -19.62)).chain
    assert math.isclose(g2.g, 2 * full.chain.g, rel_tol=1e-12, abs_tol=1e-12)
    out = tmp_path / "r.toml"
    assert main(["import-urdf", str(urdf), "--out", str(out), "--gravity", "0,0"]) == 2


def _plain(
    joint_extra: str = "", jtype: str = "revolute", inertial: bool = True, axis2: str = "0 0 1", head: str = ""
) -> str:
    iner = (
        '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
        if inertial
        else ""
    )
    return (
        f'{head}<robot name="x"><link name="b"/><link name="a1"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
        f'<link name="a2">{iner}</link>'
        '<joint name="j1" type="revolute"><parent link="b"/><child link="a1"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        f'<joint name="j2" type="{jtype}"><parent link="a1"/><child link="a2"/><origin xyz="1 0 0"/>'
        f'<axis xyz="{axis2}"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{joint_extra}</joint>'
        "</robot>"
    )


@pytest.mark.parametrize(
    "text, msg",
    [
        (_plain(jtype="prismatic"), "joint 'j2' is prismatic"),
        (_plain(jtype="floating"), "joint 'j2' is floating"),
        (_plain(jtype="planar"), "joint 'j2' is planar"),
        (_plain(joint_extra='<mimic joint="j1"/>'), "joint 'j2' has a <mimic>"),
        (_plain(inertial=False), "link 'a2' .*joint 'j2'.* missing <inertial>"),
        (_plain(axis2="0 1 0"), "joint 'j2' axis is not parallel to joint 'j1' axis"),
        (_plain(axis2="0 0.0001 1"), "joint 'j2' axis is not parallel"),
        (
            _plain(head='<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa">]>'),
            r"document type declaration \(<!DOCTYPE>\) not accepted",
        ),
        (_plain().replace("</robot>", ""), "malformed XML"),
        (_plain().replace('xyz="1 0 0"', 'xyz="1 0"'), "joint 'j2' <origin xyz> must be 3 finite numbers"),
        (_plain().replace('<mass value="1"/>', '<mass value="nan"/>', 1), "link 'a1' <inertial> <mass value>"),
        (_plain().replace('<link name="b"/>', '<link name="b"/><link name="b"/>'), "link 'b' is defined twice"),
        (_plain().replace('<link name="b"/>', '<link name="b"/><link/>'), "a <link> has no name"),
        (_plain().replace('name="j2"', 'name="j1"'), "joint 'j1' is defined twice"),
        (_plain().replace('name="j2"', 'name=""'), "a <joint> has no name"),
    ],
)
def test_refusals_one_line_exit_2(tmp_path, capsys, text, msg):
    """Each refusal: exit 2, one line on stderr naming the element; no output file written."""
    import re

    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text)
    out = tmp_path / "bad.toml"
    assert main(["import-urdf", str(urdf), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("smcgen: error: ") and re.search(msg, err), err
    assert not out.exists()


def test_accepts_small_axis_deviation_within_tolerance(tmp_path):
    """An axis 1e-8 off parallel imports (tolerance 1e-6); --axis-tol 1e-9 refuses it."""
    urdf = tmp_path / "r.urdf"
    urdf.write_text(_plain(axis2="0 1e-8 1"))
    assert import_urdf(urdf).chain.n == 2
    assert main(["import-urdf", str(urdf), "--out", str(tmp_path / "o.toml"), "--axis-tol", "1e-9"]) == 2


def test_oversized_and_entity_files_are_refused(tmp_path):
    """Files over MAX_BYTES are refused before parsing; a billion-laughs file is refused at its
    DOCTYPE without expanding anything."""
    big = tmp_path / "big.urdf"
    with open(big, "wb") as fh:
        fh.write(b"<robot>")
        fh.seek(MAX_BYTES + 10)
        fh.write(b"</robot>")
    with pytest.raises(UrdfError, match="more than the limit"):
        import_urdf(big)
    lol = tmp_path / "lol.urdf"
    ents = "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))
    lol.write_text(f'<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY l0 "lol">{ents}]><robot name="&l9;"/>')
    with pytest.raises(UrdfError, match=r"\(<!DOCTYPE>\) not accepted"):
        import_urdf(lol)
    ext = tmp_path / "ext.urdf"
    ext.write_text('<?xml version="1.0"?><!DOCTYPE robot SYSTEM "file:///etc/passwd"><robot name="x"/>')
    with pytest.raises(UrdfError, match=r"\(<!DOCTYPE>\) not accepted"):
        import_urdf(ext)


# ---------------------------------------------------------------------------------------
# the imported robot through the pipeline
# ---------------------------------------------------------------------------------------
STRICT = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-Wshadow",
    "-Wdouble-promotion",
    "-Wfloat-conversion",
]


@pytest.mark.parametrize("n,seed", [(2, 1), (3, 2)])
def test_imported_robot_generates_compiles_and_simulates(tmp_path, n, seed):
    """import-urdf -> generate -> strict C build -> simulate --engine c equals the numpy
    reference (--engine python) on the imported robot, whose dynamics equal Pinocchio's."""
    urdf = tmp_path / "arm.urdf"
    write_urdf(urdf, n, seed)
    toml = tmp_path / "arm.toml"
    # placeholder gains (--no-design): the designed, stiffer loop switches sgn(S) so often that
    # one rounding difference between the engines flips a switch and the runs part by O(dt W);
    # this test is about the pipeline, the designed gains are tested in test_friction_design
    assert main(["import-urdf", str(urdf), "--no-design", "--out", str(toml)]) == 0
    gen = tmp_path / "gen"
    assert main(["generate", "--robot", str(toml), "--out", str(gen)]) == 0
    d = gen / f"n{n}"
    header = (d / f"smc{n}.h").read_text()
    # the imported geometry is runtime data: the default chain of the header carries it
    nominal = load_robot(toml).nominal
    assert not nominal.is_paper_link
    # the initialisers as C reads them: long ones run over continued lines (100 columns)
    flat = " ".join(header.replace("\\\n", " ").split())
    for name in ("lcy", "offset", "sense"):
        assert f".{name} = {{ {c_list(getattr(nominal, name))} }}" in flat
    for src in (f"smc{n}.c", f"smc{n}_kernels.c", "smc_runtime.c"):
        for cc, extra in (("gcc", []), ("g++", ["-x", "c++", "-std=c++11"])):
            flags = STRICT if cc == "gcc" else [f for f in STRICT if f != "-std=c99"] + extra
            proc = subprocess.run(
                [cc, *flags, "-c", str(d / src), "-o", str(tmp_path / "o.o")], capture_output=True, text=True
            )
            assert proc.returncode == 0, proc.stderr[:2000]
    runs = {}
    for engine in ("c", "python"):
        out = tmp_path / f"{engine}.csv"
        assert main(["simulate", "--robot", str(toml), "--engine", engine, "--T", "1", "--out", str(out)]) == 0
        runs[engine] = np.loadtxt(out, delimiter=",", skiprows=1)
    a, b = runs["c"], runs["python"]
    assert a.shape == b.shape and a.shape[0] == 1001 and a.shape[1] >= 1 + 5 * n
    assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(b)))
    # the run is not trivial: the arm moves and the torques are those of the general model
    assert np.ptp(b[:, 1 : 1 + n], axis=0).min() > 1e-2
