r"""The robot file's chain as MuJoCo MJCF, and MJCF planar chains back into robot files.

``smcgen export-mjcf`` and ``smcgen import-mjcf`` (docs/mujoco.md).  MuJoCo (the optional
extra ``smcgen[mujoco]``) is imported only when one of these functions runs.

Export (:func:`chain_spec`, :func:`export_mjcf`)
------------------------------------------------
The model is built with MuJoCo's model-editing API (``mujoco.MjSpec``), one body per link in
MuJoCo's x-y plane (plane normal +z, so smcgen's plane coordinates are MuJoCo's world x, y):

* body k sits at ``(l[k-1], 0, 0)`` in body k-1 (body 1 at the origin), turned about z by
  ``offset[k]``; its hinge ``joint k`` is at the body origin with axis ``(0, 0, sense[k])``, so
  that link k's angle is ``phi[k-1] + sense[k] q[k] + offset[k]`` and MuJoCo's ``qpos`` is q;
* ``<inertial>``: mass ``m[k]`` at ``(lc[k], lcy[k], 0)``, principal inertia ``I[k]`` about z
  (also about x and y, which planar motion never excites; MuJoCo refuses a principal inertia
  below 1e-15, so ``I = 0`` is written as :data:`MIN_INERTIA`);
* joint ``armature`` = ``armature[k]``, ``damping`` = ``fv[k]``, ``frictionloss`` = ``fc[k]``,
  ``range`` from ``[limits] lower/upper`` where finite;
* one ``motor`` per joint (gear 1, ``ctrl`` = torque [N m]) with ``forcerange`` =
  ``[-tau_max, tau_max]`` when the robot file has ``[controller] tau_max``;
* gravity ``(gx, -g, 0)``, contacts disabled, RK4 integrator, ``compiler angle="radian"`` and
  ``inertiafromgeom="false"`` (the capsules drawn along the links carry no mass).

MuJoCo's XML writer prints 6 significant digits; :func:`export_mjcf` rewrites every number it
set with 17 and checks that the written text compiles to exactly the model the spec compiles
to, so the file reloads bit for bit.

Import (:func:`import_mjcf`)
----------------------------
Masses, centres of mass and inertias are read from MuJoCo's *compiled* model (``mj_kinematics``
at ``qpos = 0``): inertia computed from geoms, armature, and fixed bodies (a body without a
joint belongs to the nearest ancestor that has one) come out as MuJoCo sees them.  The arm is
the subtree of the world that holds the actuated joints; it must be a chain of hinges, each
driven by exactly one joint motor; other subtrees without actuators (dm_control's reacher
target) are left out with a note.  The plane and link frames follow the URDF importer
(docs/general_link.md): normal = joint 1's axis, x = world x projected (world y if x is
normal), link k from joint k's anchor to joint k+1's, the last link to the origin of its last
fixed descendant body off the axis (reacher's ``finger``), else along its own x-axis with
``l[n] = 1``.  ``gear * ctrlrange`` (and ``forcerange`` where tighter) becomes ``tau_max``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from .chain import PlanarChain
from .robotfile import dump_robot
from .spec import ControllerSpec, RobotSpec
from .validate import RobotError, check_name

#: a float array (annotations)
FloatArray = NDArray[np.float64]

__all__ = [
    "MjcfError",
    "MujocoMissing",
    "require_mujoco",
    "chain_spec",
    "export_mjcf",
    "import_mjcf",
    "mjcf_to_toml",
    "MIN_INERTIA",
    "load_plant",
    "URDF_JOINT_TERMS",
]

#: Principal inertia written for I = 0 (MuJoCo refuses moving bodies with one below 1e-15).
MIN_INERTIA = 1e-14
#: Default tolerance on the sine of the angle between joint axes (as import-urdf).
AXIS_TOL = 1e-6
EXTRA_HINT = "pip install 'smcgen[mujoco]'"


class MjcfError(RobotError):
    """An MJCF file that cannot be imported or a model MuJoCo refuses (one line)."""


class MujocoMissing(RobotError):
    """The optional dependency ``mujoco`` is not installed."""


def require_mujoco() -> Any:
    """``import mujoco``, or :class:`MujocoMissing` naming the extra."""
    try:
        import mujoco
    except ImportError:
        raise MujocoMissing(
            f"MuJoCo is not installed: it is the optional extra smcgen[mujoco] ({EXTRA_HINT})"
        ) from None
    return mujoco


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or exc.__class__.__name__


def joint_names(spec: RobotSpec) -> list[str]:
    """The robot file's ``joints`` names, else ``joint1 .. jointN``."""
    names = getattr(spec, "joints", None)
    return list(names) if names else [f"joint{k + 1}" for k in range(spec.n)]


def chain_spec(
    chain: PlanarChain,
    name: str = "smcgen",
    joints: Sequence[str] | None = None,
    tau_max: Sequence[float] | None = None,
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
    timestep: float = 1e-3,
) -> tuple[Any, dict[tuple[str, str], dict[str, list[float]]]]:
    """A ``mujoco.MjSpec`` of ``chain`` (module docstring for the mapping).

    Returns
    -------
    spec : mujoco.MjSpec
    numbers : dict
        ``{(tag, key): {attribute: values}}``: every number set, for the full-precision writer.
    """
    mj = require_mujoco()
    n = chain.n
    joints = list(joints) if joints else [f"joint{k + 1}" for k in range(n)]
    s = mj.MjSpec()
    s.modelname = name
    s.compiler.degree = False
    s.compiler.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    s.option.gravity = [float(chain.gx), -float(chain.g), 0.0]
    s.option.integrator = mj.mjtIntegrator.mjINT_RK4
    s.option.timestep = float(timestep)
    s.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)
    nums: dict[tuple[str, str], dict[str, list[float]]] = {
        ("option", ""): {"gravity": [float(chain.gx), -float(chain.g), 0.0], "timestep": [float(timestep)]}
    }
    radius = 0.02 * max(chain.l)
    parent = s.worldbody
    for k in range(n):
        pos = [float(chain.l[k - 1]) if k else 0.0, 0.0, 0.0]
        half = 0.5 * float(chain.offset[k])
        quat = [math.cos(half), 0.0, 0.0, math.sin(half)]
        b = parent.add_body(name=f"link{k + 1}", pos=pos, quat=quat)
        b.mass = float(chain.m[k])
        b.ipos = [float(chain.lc[k]), float(chain.lcy[k]), 0.0]
        b.iquat = [1.0, 0.0, 0.0, 0.0]
        inertia = max(float(chain.I[k]), MIN_INERTIA)
        b.inertia = [inertia] * 3
        b.explicitinertial = True
        nums[("body", b.name)] = {"pos": pos, "quat": quat}
        nums[("inertial", b.name)] = {"pos": list(b.ipos), "mass": [b.mass], "diaginertia": [inertia] * 3}
        j = b.add_joint(name=joints[k], type=mj.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, float(chain.sense[k])])
        j.armature = float(chain.armature[k])
        try:
            j.damping = [float(chain.fv[k]), 0.0, 0.0]  # MuJoCo 4: [linear, polynomial terms]
        except TypeError:
            j.damping = float(chain.fv[k])
        j.frictionloss = float(chain.fc[k])
        jn = {"armature": [j.armature], "damping": [float(chain.fv[k])], "frictionloss": [j.frictionloss]}
        lo = -math.inf if lower is None else float(lower[k])
        hi = math.inf if upper is None else float(upper[k])
        if math.isfinite(lo) or math.isfinite(hi):
            lo = lo if math.isfinite(lo) else -1e10
            hi = hi if math.isfinite(hi) else 1e10
            j.limited = mj.mjtLimited.mjLIMITED_TRUE
            j.range = [lo, hi]
            jn["range"] = [lo, hi]
        else:
            j.limited = mj.mjtLimited.mjLIMITED_FALSE
        nums[("joint", j.name)] = jn
        tip = float(chain.l[k])
        b.add_geom(
            name=f"link{k + 1}",
            type=mj.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, tip, 0, 0],
            size=[radius, 0, 0],
            contype=0,
            conaffinity=0,
            rgba=[0.5, 0.6, 0.8, 1.0],
        )
        parent = b
    parent.add_site(name="tip", pos=[float(chain.l[n - 1]), 0.0, 0.0])
    for k in range(n):
        a = s.add_actuator(name=f"motor{k + 1}", target=joints[k], trntype=mj.mjtTrn.mjTRN_JOINT)
        a.set_to_motor()
        if tau_max is not None:
            a.forcelimited = mj.mjtLimited.mjLIMITED_TRUE
            a.forcerange = [-float(tau_max[k]), float(tau_max[k])]
            nums[("motor", a.name)] = {"forcerange": list(a.forcerange)}
    return s, nums


def _fmt(values: Iterable[float]) -> str:
    return " ".join(
        repr(float(v)) if float(v) != int(float(v)) or abs(float(v)) >= 1e15 else str(int(float(v))) for v in values
    )


def _full_precision(xml: str, nums: dict[tuple[str, str], dict[str, list[float]]]) -> str:
    """MuJoCo's XML with the numbers of ``nums`` written with 17 significant digits."""
    root = ET.fromstring(xml)
    for el in root.iter():
        tag = el.tag
        if tag == "option":
            key = ("option", "")
        elif tag == "inertial":
            continue
        elif tag in ("body", "joint", "motor", "general"):
            key = ("motor" if tag in ("motor", "general") else tag, el.get("name", ""))
        else:
            continue
        for attr, vals in nums.get(key, {}).items():
            el.set(attr, _fmt(vals))
        if tag == "body":
            inert = el.find("inertial")
            assert inert is not None, "MuJoCo writes every body of chain_spec with its <inertial>"
            for attr, vals in nums.get(("inertial", el.get("name", "")), {}).items():
                inert.set(attr, _fmt(vals))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="unicode") + "\n"


_COMPARE = (
    "body_pos",
    "body_quat",
    "body_mass",
    "body_ipos",
    "body_iquat",
    "body_inertia",
    "jnt_axis",
    "jnt_range",
    "dof_armature",
    "dof_damping",
    "dof_frictionloss",
    "actuator_forcerange",
    "actuator_gear",
)


def export_mjcf(spec: RobotSpec, table: str = "actual", timestep: float = 1e-3) -> str:
    """MJCF text of the robot file's ``[actual]`` (or ``[nominal]``) chain.

    Raises
    ------
    MjcfError
        When MuJoCo refuses the model, or the written text does not reload to the same numbers.
    """
    if table not in ("actual", "nominal"):
        raise MjcfError(f"--table must be actual or nominal, got {table!r}")
    mj = require_mujoco()
    chain = getattr(spec, table)
    limits = spec.limits or {}
    s, nums = chain_spec(
        chain, spec.name, joint_names(spec), spec.controller.tau_max, limits.get("lower"), limits.get("upper"), timestep
    )
    try:
        model = s.compile()
    except ValueError as exc:
        raise MjcfError(f"MuJoCo refuses the exported model of {spec.source}: {_one_line(exc)}") from None
    text = _full_precision(s.to_xml(), nums)
    back = mj.MjModel.from_xml_string(text)
    for name in _COMPARE:
        if not np.array_equal(getattr(back, name), getattr(model, name)):
            raise MjcfError(f"internal: the written MJCF does not reload to the same {name}")
    if not np.array_equal(back.opt.gravity, model.opt.gravity):
        raise MjcfError("internal: the written MJCF does not reload to the same gravity")
    return text


# ---------------------------------------------------------------------------------------------
# import
# ---------------------------------------------------------------------------------------------
def load_model(path: str | Path) -> Any:
    """``mujoco.MjModel`` of an MJCF or URDF file; MuJoCo's errors as one :class:`MjcfError` line."""
    from .safeio import shown_path

    mj = require_mujoco()
    p = Path(path)
    shown = shown_path(p)
    if not p.is_file():
        raise MjcfError(f"{shown}: no such file")
    try:
        return mj.MjModel.from_xml_path(str(p))
    except Exception as exc:  # MuJoCo raises ValueError with its own multi-line text
        raise MjcfError(f"{shown}: MuJoCo cannot load it: {_one_line(exc)}") from None


#: The URDF joint terms MuJoCo's URDF reader may drop, as (joint_terms key, MjSpec joint
#: attribute, robot-file name): the rotor inertia of Drake's transmission tags above all.
URDF_JOINT_TERMS = (
    ("armature", "armature", "armature"),
    ("damping", "damping", "fv"),
    ("friction", "frictionloss", "fc"),
)


def _spec_value(v: Any) -> float:
    """A joint attribute of MjSpec as one number (MuJoCo 4's damping is [linear, ...])."""
    return float(np.ravel(np.asarray(v, float))[0])


def load_plant(path: str | Path, raw: bool = False) -> tuple[Any, list[tuple[str, str, float]]]:
    """The MuJoCo model of a plant file, and what smcgen added to it.

    An MJCF file, or a URDF with ``raw=True``, is MuJoCo's own load (:func:`load_model`).  A
    URDF is loaded by MuJoCo's parser (``mujoco.MjSpec.from_file``) and then completed with the
    joint terms the URDF states but MuJoCo's reader leaves at 0, read by the URDF importer's
    own reader (:func:`derive.model.urdf.joint_terms`): the armature ``gear_ratio^2 *
    rotor_inertia`` of Drake's transmission tags (MuJoCo does not know them), and ``<dynamics
    damping friction>`` as joint ``damping`` / ``frictionloss`` should a MuJoCo version drop
    them.  Nothing MuJoCo read is changed.

    Returns
    -------
    model : mujoco.MjModel
    added : list of (joint name, robot-file term, value)
        The terms set on top of MuJoCo's load, in joint then term order (empty for MJCF, raw).

    Raises
    ------
    MjcfError
        A file MuJoCo cannot load, or a URDF the importer's reader refuses (one line).
    """
    from .safeio import shown_path
    from .urdf import UrdfError, is_urdf, joint_terms

    p = Path(path)
    if raw or not p.is_file() or not is_urdf(p):
        return load_model(p), []
    mj = require_mujoco()
    shown = shown_path(p)
    try:
        terms = joint_terms(p)
    except UrdfError as exc:
        raise MjcfError(f"{exc} (--plant-raw loads it as MuJoCo reads it)") from None
    try:
        spec = mj.MjSpec.from_file(str(p))
    except Exception as exc:
        raise MjcfError(f"{shown}: MuJoCo cannot load it: {_one_line(exc)}") from None
    added: list[tuple[str, str, float]] = []
    for j in spec.joints:
        want = terms.get(j.name)
        if want is None:
            continue
        for key, attr, term in URDF_JOINT_TERMS:
            if want[key] > 0 and _spec_value(getattr(j, attr)) == 0.0:
                if attr == "damping":
                    try:
                        j.damping = [want[key], 0.0, 0.0]
                    except TypeError:
                        j.damping = want[key]
                else:
                    setattr(j, attr, want[key])
                added.append((j.name, term, want[key]))
    try:
        return spec.compile(), added
    except ValueError as exc:
        raise MjcfError(f"{shown}: MuJoCo refuses it completed with its joint terms: {_one_line(exc)}") from None


def _joint_kind(mj: Any, t: int) -> str:
    return {
        int(mj.mjtJoint.mjJNT_HINGE): "hinge",
        int(mj.mjtJoint.mjJNT_SLIDE): "slide",
        int(mj.mjtJoint.mjJNT_BALL): "ball",
        int(mj.mjtJoint.mjJNT_FREE): "free",
    }.get(int(t), str(t))


def _name(mj: Any, model: Any, objtype: Any, i: int, fallback: str) -> str:
    nm: str | None = mj.mj_id2name(model, objtype, i)
    return nm if nm else fallback


def arm_joints(model: Any, where: str) -> tuple[list[int], list[str], list[str]]:
    """The arm's joint ids in chain order, their names, and notes; :class:`MjcfError` when the
    model is not a fully actuated planar-candidate chain of hinges (names the joint)."""
    mj = require_mujoco()
    jname: Callable[[int], str] = lambda j: _name(mj, model, mj.mjtObj.mjOBJ_JOINT, j, f"#{j}")  # noqa: E731
    bname: Callable[[int], str] = lambda b: _name(mj, model, mj.mjtObj.mjOBJ_BODY, b, f"#{b}")  # noqa: E731
    if model.njnt == 0:
        raise MjcfError(f"{where}: the model has no joints")
    # actuated joints
    act_of: dict[int, list[int]] = {}
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mj.mjtTrn.mjTRN_JOINT):
            raise MjcfError(
                f"{where}: actuator '{_name(mj, model, mj.mjtObj.mjOBJ_ACTUATOR, a, f'#{a}')}' does not "
                "drive a joint directly (tendon, site or slider-crank transmission)"
            )
        j = int(model.actuator_trnid[a, 0])
        act_of.setdefault(j, []).append(a)
    if not act_of:
        raise MjcfError(f"{where}: the model has no actuators: a planar chain of actuated hinges is needed")

    def top(b: int) -> int:  # the world's child that holds body b
        while int(model.body_parentid[b]) != 0:
            b = int(model.body_parentid[b])
        return b

    roots = sorted({top(int(model.jnt_bodyid[j])) for j in act_of})
    if len(roots) > 1:
        raise MjcfError(
            f"{where}: actuated joints in {len(roots)} separate subtrees (bodies "
            f"'{bname(roots[0])}', '{bname(roots[1])}'): one chain is needed"
        )
    root = roots[0]
    joints = [j for j in range(model.njnt) if top(int(model.jnt_bodyid[j])) == root]
    notes = []
    others = [j for j in range(model.njnt) if j not in joints]
    if others:
        notes.append(
            f"joints {', '.join(repr(jname(j)) for j in others)} (no actuator, not part of the arm "
            f"under body '{bname(root)}') left out"
        )
    for j in joints:
        kind = _joint_kind(mj, model.jnt_type[j])
        if kind != "hinge":
            raise MjcfError(f"{where}: joint '{jname(j)}' is a {kind} joint: only hinge joints make a planar chain")
    bodies = [int(model.jnt_bodyid[j]) for j in joints]
    for j, b in zip(joints, bodies):
        if bodies.count(b) > 1:
            raise MjcfError(
                f"{where}: joint '{jname(j)}' shares body '{bname(b)}' with another joint: one hinge per body is needed"
            )

    # chain order: each joint body's nearest jointed ancestor is the previous one
    def jointed_ancestor(b: int) -> int | None:
        b = int(model.body_parentid[b])
        while b != 0:
            if b in bodies:
                return b
            b = int(model.body_parentid[b])
        return None

    prev = {b: jointed_ancestor(b) for b in bodies}
    firsts = [b for b in bodies if prev[b] is None]
    if len(firsts) != 1:
        raise MjcfError(
            f"{where}: joints '{jname(joints[bodies.index(firsts[0])])}' and "
            f"'{jname(joints[bodies.index(firsts[1])])}' both start a chain: a tree is not a chain"
        )
    order = [firsts[0]]
    while True:
        nxt = [b for b in bodies if prev[b] == order[-1]]
        if len(nxt) > 1:
            raise MjcfError(
                f"{where}: joints '{jname(joints[bodies.index(nxt[0])])}' and "
                f"'{jname(joints[bodies.index(nxt[1])])}' branch off one link: a tree is not a chain"
            )
        if not nxt:
            break
        order.append(nxt[0])
    ids = [joints[bodies.index(b)] for b in order]
    for j in ids:
        acts = act_of.get(j, [])
        if not acts:
            raise MjcfError(
                f"{where}: joint '{jname(j)}' has no actuator: the chain is underactuated (smcgen's "
                "controller drives every joint)"
            )
        if len(acts) > 1:
            raise MjcfError(f"{where}: joint '{jname(j)}' has {len(acts)} actuators (one is needed)")
    return ids, [jname(j) for j in ids], notes


def _motor_limit(mj: Any, model: Any, a: int, where: str, jn: str) -> float:
    """|gear| x the control range (and the force range, where tighter), inf without limits."""
    if (
        int(model.actuator_gaintype[a]) != int(mj.mjtGain.mjGAIN_FIXED)
        or int(model.actuator_biastype[a]) != int(mj.mjtBias.mjBIAS_NONE)
        or int(model.actuator_dyntype[a]) != int(mj.mjtDyn.mjDYN_NONE)
    ):
        raise MjcfError(
            f"{where}: the actuator of joint '{jn}' is not a motor (a position, velocity or filtered "
            "actuator): a torque source is needed"
        )
    gain = abs(float(model.actuator_gainprm[a, 0]) * float(model.actuator_gear[a, 0]))
    lim = math.inf
    if model.actuator_ctrllimited[a]:
        lim = gain * float(np.max(np.abs(model.actuator_ctrlrange[a])))
    if model.actuator_forcelimited[a]:
        lim = min(lim, float(np.max(np.abs(model.actuator_forcerange[a]))))
    return lim


def import_mjcf(path: str | Path, axis_tol: float = AXIS_TOL) -> dict[str, Any]:
    """The planar chain of an MJCF (or URDF) file as MuJoCo compiles it.

    Returns
    -------
    dict
        ``chain`` (PlanarChain), ``joints`` (names), ``tau_max`` (tuple or None), ``lower``,
        ``upper`` (tuples, +-inf where unlimited), ``notes``, ``name``.

    Raises
    ------
    MjcfError
        One line naming the file and the joint or body (module docstring for what is refused).
    """
    from .safeio import shown_path

    mj = require_mujoco()
    where = shown_path(path)
    model = load_model(path)
    ids, names, notes = arm_joints(model, where)
    n = len(ids)
    data = mj.MjData(model)
    data.qpos[:] = 0.0
    mj.mj_kinematics(model, data)
    axes = np.array([data.xaxis[j] for j in ids])
    anchors = np.array([data.xanchor[j] for j in ids])
    nrm = axes[0] / np.linalg.norm(axes[0])
    sense = []
    for k in range(len(ids)):
        a = axes[k] / np.linalg.norm(axes[k])
        s = float(np.linalg.norm(np.cross(a, nrm)))
        if s > axis_tol:
            raise MjcfError(
                f"{where}: joint '{names[k]}' axis is not parallel to joint '{names[0]}' axis (sin of the "
                f"angle {s:.3g} > {axis_tol:g}): the chain is not planar"
            )
        sense.append(1.0 if float(a @ nrm) > 0 else -1.0)
    ex = np.array([1.0, 0.0, 0.0]) - nrm[0] * nrm
    if np.linalg.norm(ex) < 1e-9:
        ex = np.array([0.0, 1.0, 0.0]) - nrm[1] * nrm
    ex /= np.linalg.norm(ex)
    ey = np.cross(nrm, ex)
    o = anchors[0]

    def plane(p: Any) -> FloatArray:
        d = np.asarray(p, float) - o
        return np.array([d @ ex, d @ ey])

    # bodies of each link: the jointed body and its descendants up to the next jointed body
    jbodies = [int(model.jnt_bodyid[j]) for j in ids]
    owner = {}
    for b in range(1, model.nbody):
        up = b
        while up != 0 and up not in jbodies:
            up = int(model.body_parentid[up])
        if up != 0:
            owner[b] = jbodies.index(up)
    pts = [plane(a) for a in anchors]
    lengths, phis = [], []
    for k in range(n):
        if k + 1 < n:
            d = pts[k + 1] - pts[k]
            if np.linalg.norm(d) < 1e-9:
                raise MjcfError(f"{where}: joints '{names[k]}' and '{names[k + 1]}' lie on one axis (zero link length)")
            lengths.append(float(np.linalg.norm(d)))
            phis.append(math.atan2(d[1], d[0]))
            continue
        tips = [b for b, kk in owner.items() if kk == k and b != jbodies[k]]
        far = max(tips, key=lambda b: float(np.linalg.norm(plane(data.xpos[b]) - pts[k])), default=None)
        if far is not None and np.linalg.norm(plane(data.xpos[far]) - pts[k]) > 1e-9:
            d = plane(data.xpos[far]) - pts[k]
            lengths.append(float(np.linalg.norm(d)))
            phis.append(math.atan2(d[1], d[0]))
            notes.append(
                f"the last link points to body '{_name(mj, model, mj.mjtObj.mjOBJ_BODY, far, '')}' "
                f"(l[{n}] = {lengths[-1]!r})"
            )
        else:
            R = data.xmat[jbodies[k]].reshape(3, 3)
            x = R[:, 0] - (R[:, 0] @ nrm) * nrm
            if np.linalg.norm(x) < 1e-9:
                x = R[:, 1] - (R[:, 1] @ nrm) * nrm
            lengths.append(1.0)
            phis.append(math.atan2(float(x @ ey), float(x @ ex)))
            notes.append(
                f"the last link has no body beyond its joint: its x-axis is body "
                f"'{_name(mj, model, mj.mjtObj.mjOBJ_BODY, jbodies[k], '')}''s own, l[{n}] = 1 (no dynamics "
                "depend on it)"
            )
    offset = []
    for k in range(n):
        r = phis[k] - (phis[k - 1] if k else 0.0)
        offset.append(float(math.remainder(r, 2 * math.pi)))
    m_, lc_, lcy_, I_ = [], [], [], []
    for k in range(n):
        members = [b for b, kk in owner.items() if kk == k]
        mass = float(sum(model.body_mass[b] for b in members))
        if not mass > 0:
            raise MjcfError(f"{where}: the link moved by joint '{names[k]}' has no mass")
        com = sum(model.body_mass[b] * data.xipos[b] for b in members) / mass
        inertia = 0.0
        for b in members:
            R = data.ximat[b].reshape(3, 3)
            nn = R.T @ nrm
            d = data.xipos[b] - com
            d -= (d @ nrm) * nrm
            inertia += float(nn @ (model.body_inertia[b] * nn)) + float(model.body_mass[b]) * float(d @ d)
        c = plane(com) - pts[k]
        cph, sph = math.cos(phis[k]), math.sin(phis[k])
        m_.append(mass)
        lc_.append(float(c[0] * cph + c[1] * sph))
        lcy_.append(float(-c[0] * sph + c[1] * cph))
        I_.append(inertia)
    dofs = [int(model.jnt_dofadr[j]) for j in ids]
    g3 = np.asarray(model.opt.gravity, float)
    gx, gy, gn = float(g3 @ ex), float(g3 @ ey), float(g3 @ nrm)
    if gn != 0.0:
        notes.append(f"gravity's component along the plane normal ({gn!r} m/s^2) is carried by the joints' bearings")
    try:
        chain = PlanarChain(
            l=lengths,
            m=m_,
            lc=lc_,
            I=I_,
            g=0.0 - gy,
            gx=gx + 0.0,
            lcy=lcy_,
            offset=offset,
            sense=sense,
            fv=[float(model.dof_damping[d]) for d in dofs],
            fc=[float(model.dof_frictionloss[d]) for d in dofs],
            armature=[float(model.dof_armature[d]) for d in dofs],
        )
    except RobotError as exc:
        raise MjcfError(f"{where}: {exc}") from None
    acts = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    lim = [_motor_limit(mj, model, acts[j], where, nm) for j, nm in zip(ids, names)]
    tau_max = tuple(lim) if all(math.isfinite(x) and x > 0 for x in lim) else None
    if tau_max is None:
        notes.append("no tau_max: a motor has no control or force range")
    lower = tuple(float(model.jnt_range[j, 0]) if model.jnt_limited[j] else -math.inf for j in ids)
    upper = tuple(float(model.jnt_range[j, 1]) if model.jnt_limited[j] else math.inf for j in ids)
    mname = bytes(model.names).split(b"\0", 1)[0].decode("utf-8", "replace")  # the model's name comes first
    return {
        "chain": chain,
        "joints": tuple(names),
        "tau_max": tau_max,
        "lower": lower,
        "upper": upper,
        "notes": tuple(notes),
        "name": mname or Path(path).stem,
        "normal": tuple(float(x) for x in nrm),
    }


def _robot_name(text: str) -> str:
    out = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in text)[:64]
    if not out or not out[0].isalpha():
        out = ("robot_" + out)[:64]
    return check_name(out)


def mjcf_to_toml(path: str | Path, name: str | None = None, axis_tol: float = AXIS_TOL) -> str:
    """Robot-file text of an MJCF file's planar chain, with a header saying how it was made."""
    imp = import_mjcf(path, axis_tol)
    n = imp["chain"].n
    ctl = ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n, tau_max=imp["tau_max"]).validate(n)
    rname = check_name(name, "--name") if name is not None else _robot_name(imp["name"])
    limits: dict[str, Any] = {"lower": list(imp["lower"]), "upper": list(imp["upper"]), "velocity": [math.inf] * n}
    spec = RobotSpec(
        name=rname, nominal=imp["chain"], actual=imp["chain"], controller=ctl, limits=limits, joints=imp["joints"]
    )
    head = [
        f"# Imported from {Path(path).name} by smcgen import-mjcf (docs/mujoco.md): masses, centres of mass "
        "and inertias as MuJoCo compiles them.",
        f"# Joints (q = MuJoCo's qpos): {', '.join(imp['joints'])}; plane normal = joint '{imp['joints'][0]}' "
        f"axis = {list(imp['normal'])}.",
        "# [controller] alpha and W are placeholders: design them (smcgen design).",
    ]
    head += [f"# Note: {note}" for note in imp["notes"]]
    return "\n".join(head) + "\n" + dump_robot(spec)
