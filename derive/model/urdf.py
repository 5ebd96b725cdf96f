r"""Import a planar serial chain from a URDF file into a robot file (``smcgen import-urdf``).

What is read
------------
The chain is the path of joints from the ``base`` link (default: the URDF's root link) to the
``tip`` link (default: where the only chain of moving joints ends).  Its ``revolute`` and
``continuous`` joints are the model's joints, in order; its ``fixed`` joints, and every subtree
hanging off a moving link through fixed joints only, are rigid parts of the link they hang
from and are lumped into it:

* mass :math:`m = \sum_i m_i`, centre of mass :math:`c = \sum_i m_i c_i / m`;
* inertia about the plane normal :math:`\hat n` through c:
  :math:`I = \sum_i \hat n^T R_i I_i R_i^T \hat n + m_i \lVert (c_i - c) - ((c_i - c)\cdot\hat n)\hat n\rVert^2`
  with :math:`R_i` the orientation of body i's ``<inertial>`` frame (its rpy applied).

All geometry is evaluated at q = 0 in the base link's frame.  A moving joint's
``<dynamics damping friction>`` become its ``fv`` and ``fc``; a ``<transmission>`` whose
``<actuator>`` carries Drake's ``<drake:rotor_inertia value>`` (and ``<drake:gear_ratio
value>``, default 1; prefix ``drake:``, namespace :data:`DRAKE_NS`) gives the joint it names the armature
``gear_ratio^2 * rotor_inertia``, the rotor inertia reflected through the gear.

The plane and the general planar link (derive/model/chain.py, docs/general_link.md)
------------------------------------------------------------------------------------
* The joint axes must be parallel: :math:`\lVert \hat a_k \times \hat a_1\rVert \le`
  ``axis_tol`` (default :data:`AXIS_TOL` = 1e-6, the sine of the angle between them).  The
  plane normal is :math:`\hat n = \hat a_1`; joint k's ``sense`` is the sign of
  :math:`\hat a_k\cdot\hat n` (so ``sense[1] = +1``).
* Plane coordinates: origin at joint 1, x-axis the base x-axis projected on the plane (the
  base y-axis if x is normal to it), y-axis :math:`\hat n\times\hat x`.  Every point is
  projected on the plane: offsets along the normal do not enter planar dynamics.
* Link k's frame: origin at joint k, x-axis towards joint k+1; ``l[k]`` is that distance.  For
  the last link the x-axis points to the tip link's origin when it is off the last joint's
  axis, and ``l[n]`` is that distance; otherwise the x-axis is the last moving link's own
  URDF x-axis (y-axis if x is normal to the plane) projected, and ``l[n] = 1`` (the last
  link's length does not enter the dynamics).
* ``offset[k]`` is link k's angle relative to link k-1 at q = 0 (wrapped to (-pi, pi]); with
  ``sense`` it makes the model's joint coordinate q exactly the URDF joint position, so
  encoder readings go straight in.
* ``lc[k]``, ``lcy[k]``: the lumped centre of mass in link k's frame; ``I[k]`` as above.
* Gravity: the URDF root frame's vector (default ``(0, 0, -9.81)``, the URDF/ROS
  convention; ``gravity=`` to give another), rotated into the base frame and projected on
  the plane: ``gx`` its x component, ``g`` minus its y component.

Refused, with one line naming the element: prismatic, floating and planar joints (on the
chain or in a lumped subtree), moving joints beyond the tip or branching off the chain,
mimic joints, a moving link with no mass (missing ``<inertial>``), non-parallel axes,
two consecutive joints on one axis (l = 0), moving joints between the root and the base,
malformed numbers, and (through derive.model.safeio) XML with a DOCTYPE, so no entity can be
declared or expanded, or
larger than :data:`MAX_BYTES`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence, cast, overload

import numpy as np
from numpy.typing import NDArray

from .chain import PlanarChain
from .robotfile import dump_robot
from .safeio import InputError, parse_xml, read_bytes_limited, shown_path
from .spec import ControllerSpec, RobotSpec
from .validate import NAME_RULE, RobotError, check_name

#: a float array (annotations)
FloatArray = NDArray[np.float64]

__all__ = [
    "UrdfError",
    "AXIS_TOL",
    "MAX_BYTES",
    "DEFAULT_GRAVITY",
    "DRAKE_NS",
    "read_urdf",
    "joint_terms",
    "is_urdf",
    "import_urdf",
    "urdf_to_toml",
]

#: Largest URDF accepted [bytes].
MAX_BYTES = 16 * 1024 * 1024
#: Default tolerance on the sine of the angle between two joint axes.
AXIS_TOL = 1e-6
#: The URDF/ROS world gravity, in the root link's frame [m/s^2].
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
_LEN_EPS = 1e-12  # [m] below this two points count as one


class UrdfError(RobotError):
    """A URDF that cannot be imported; the message names the element."""


# ---------------------------------------------------------------------------------------------
# reading: safeio's size-limited read and DTD-refusing parser (docs/trust.md)
# ---------------------------------------------------------------------------------------------
def _read_bytes(path: Path) -> bytes:
    """The file's bytes, at most :data:`MAX_BYTES` (one line on any failure)."""
    try:
        return read_bytes_limited(path, MAX_BYTES, "URDF file")
    except InputError as exc:
        raise UrdfError(str(exc)) from None


def _parse_xml(data: bytes, where: str) -> ET.Element:
    """Element tree of ``data``, refusing any DOCTYPE (hence every entity declaration, internal
    or external)."""
    try:
        return parse_xml(data, where)
    except InputError as exc:
        raise UrdfError(str(exc)) from None


# ---------------------------------------------------------------------------------------------
# the URDF's content
# ---------------------------------------------------------------------------------------------
def _floats(text: str | None, k: int, what: str, default: Sequence[float] | None = None) -> FloatArray:
    if text is None:
        if default is None:
            raise UrdfError(f"{what} is missing")
        return np.array(default, float)
    parts = text.split()
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) != k or not all(math.isfinite(v) for v in vals):
        raise UrdfError(f"{what} must be {'a finite number' if k == 1 else f'{k} finite numbers'}, got {text!r}")
    return np.array(vals, float)


def _rpy(r: float, p: float, y: float) -> FloatArray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
            [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
            [-sp_, cp * sr, cp * cr],
        ]
    )


def _origin(el: ET.Element | None, what: str) -> tuple[FloatArray, FloatArray]:
    """(R, t) of an ``<origin>`` element (identity when absent)."""
    if el is None:
        return np.eye(3), np.zeros(3)
    xyz = _floats(el.get("xyz"), 3, f"{what} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = _floats(el.get("rpy"), 3, f"{what} <origin rpy>", (0.0, 0.0, 0.0))
    return _rpy(*rpy), xyz


@dataclass
class _Body:
    """A link's inertial: mass, centre of mass and inertia (about the CoM) in the link frame."""

    mass: float
    com: FloatArray
    inertia: FloatArray


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    R: FloatArray
    t: FloatArray
    axis: FloatArray
    limit: dict[str, float] = field(default_factory=dict)
    mimic: bool = False
    dynamics: dict[str, float] = field(default_factory=dict)
    armature: float = 0.0


@dataclass
class Urdf:
    """The parts of a URDF the importer uses."""

    name: str
    links: dict[str, _Body | None]
    joints: dict[str, _Joint]
    source: str

    def child_joints(self, link: str) -> list[_Joint]:
        return [j for j in self.joints.values() if j.parent == link]


def _body(link: ET.Element, lname: str) -> _Body | None:
    inert = link.find("inertial")
    if inert is None:
        return None
    what = f"link '{lname}' <inertial>"
    mass_el = inert.find("mass")
    if mass_el is None:
        raise UrdfError(f"{what} has no <mass>")
    mass = _floats(mass_el.get("value"), 1, f"{what} <mass value>")[0]
    if mass < 0:
        raise UrdfError(f"{what} <mass value> must be >= 0, got {float(mass)!r}")
    R, t = _origin(inert.find("origin"), what)
    iel = inert.find("inertia")
    if iel is None:
        raise UrdfError(f"{what} has no <inertia>")
    v = {}
    for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        v[k] = _floats(iel.get(k), 1, f"{what} <inertia {k}>", (0.0,))[0]
    Ic = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    return _Body(mass=float(mass), com=t, inertia=R @ Ic @ R.T)


def _named(root: ET.Element, tag: str, p: Path) -> Iterator[tuple[str, ET.Element]]:
    """(name, element) of every ``<tag>`` child of ``root``, in file order; a missing or repeated
    name is an error (the chain is built by name, so neither can be guessed)."""
    seen = set()
    for el in root.findall(tag):
        name = el.get("name")
        if not name:
            raise UrdfError(f"{p}: a <{tag}> has no name")
        if name in seen:
            raise UrdfError(f"{p}: {tag} '{name}' is defined twice")
        seen.add(name)
        yield name, el


def read_urdf(path: str | Path) -> Urdf:
    """Parse a URDF file (links, joints, inertials) safely.

    Raises
    ------
    UrdfError
        On an unreadable, oversized or malformed file, a DOCTYPE, or a malformed element.
    """
    p = Path(path)
    root = _parse_xml(_read_bytes(p), shown_path(p))
    if root.tag != "robot":
        raise UrdfError(f"{p}: the root element is <{root.tag}>, not <robot>")
    links = {lname: _body(el, lname) for lname, el in _named(root, "link", p)}
    joints: dict[str, _Joint] = {}
    for jname, el in _named(root, "joint", p):
        what = f"joint '{jname}'"
        jtype = el.get("type")
        par, chi = el.find("parent"), el.find("child")
        if par is None or chi is None or not par.get("link") or not chi.get("link"):
            raise UrdfError(f"{p}: {what} needs <parent link=...> and <child link=...>")
        for lk in (par.get("link"), chi.get("link")):
            if lk not in links:
                raise UrdfError(f"{p}: {what} names link '{lk}', which is not defined")
        R, t = _origin(el.find("origin"), what)
        ax_el = el.find("axis")
        axis = _floats(ax_el.get("xyz") if ax_el is not None else None, 3, f"{what} <axis xyz>", (1.0, 0.0, 0.0))
        limit = {}
        lim = el.find("limit")
        if lim is not None:
            for k in ("lower", "upper", "effort", "velocity"):
                if lim.get(k) is not None:
                    limit[k] = _floats(lim.get(k), 1, f"{what} <limit {k}>")[0]
        dyn = {}
        dyn_el = el.find("dynamics")
        if dyn_el is not None:
            for k in ("damping", "friction"):
                if dyn_el.get(k) is not None:
                    dyn[k] = _floats(dyn_el.get(k), 1, f"{what} <dynamics {k}>")[0]
                    if dyn[k] < 0:
                        raise UrdfError(f"{p}: {what} <dynamics {k}> must be >= 0, got {float(dyn[k])!r}")
        joints[jname] = _Joint(
            jname,
            jtype or "",
            par.get("link", ""),
            chi.get("link", ""),
            R,
            t,
            axis,
            limit,
            el.find("mimic") is not None,
            dyn,
        )
    children = [j.child for j in joints.values()]
    for c in set(children):
        if children.count(c) > 1:
            raise UrdfError(f"{p}: link '{c}' is the child of more than one joint")
    _read_transmissions(root, joints, p)
    return Urdf(name=root.get("name") or p.stem, links=links, joints=joints, source=shown_path(p))


#: The namespace of Drake's URDF extensions (``xmlns:drake="http://drake.mit.edu"``).
DRAKE_NS = "http://drake.mit.edu"


def _read_transmissions(root: ET.Element, joints: dict[str, _Joint], p: Path) -> None:
    """Each joint's armature (reflected rotor inertia) from the transmissions that carry Drake's
    ``<drake:rotor_inertia value>`` and ``<drake:gear_ratio value>`` (default 1) in their
    ``<actuator>``: armature = rotor_inertia * gear_ratio^2, set on the one joint the
    transmission names.  Transmissions without them (the usual ROS ones) are ignored."""
    # the XML is read without namespace processing (derive.model.safeio), so the tags keep their
    # prefix, ``drake:`` as Drake's own files write it (with xmlns:drake = DRAKE_NS)
    tags = {
        "drake:rotor_inertia": "rotor_inertia",
        "drake:gear_ratio": "gear_ratio",
        f"{{{DRAKE_NS}}}rotor_inertia": "rotor_inertia",
        f"{{{DRAKE_NS}}}gear_ratio": "gear_ratio",
    }
    seen: dict[str, str] = {}
    for k, tr in enumerate(root.findall("transmission")):
        what = f"transmission '{tr.get('name') or k + 1}'"
        vals: dict[str, float] = {}
        carriers = 0
        for act in tr.findall("actuator"):
            found = False
            for el in act:
                key = tags.get(el.tag)
                if key is None:
                    continue
                if key in vals:
                    raise UrdfError(f"{p}: {what} has more than one <drake:{key}>")
                vals[key] = float(_floats(el.get("value"), 1, f"{what} <drake:{key} value>")[0])
                found = True
            carriers += found
        if carriers > 1:
            raise UrdfError(f"{p}: {what} has Drake rotor terms in {carriers} actuators (one is needed)")
        if "rotor_inertia" not in vals:
            if "gear_ratio" in vals:
                raise UrdfError(f"{p}: {what} has <drake:gear_ratio> but no <drake:rotor_inertia>")
            continue
        if vals["rotor_inertia"] < 0:
            raise UrdfError(f"{p}: {what} <drake:rotor_inertia value> must be >= 0, got {vals['rotor_inertia']!r}")
        names = [j.get("name") for j in tr.findall("joint")]
        if len(names) != 1 or not names[0]:
            raise UrdfError(f"{p}: {what} carries a rotor inertia but names {len(names)} joints (one is needed)")
        jname = names[0]
        if jname not in joints:
            raise UrdfError(f"{p}: {what} names joint '{jname}', which is not defined")
        if jname in seen:
            raise UrdfError(f"{p}: joint '{jname}' has a rotor inertia in {seen[jname]} and in {what}")
        seen[jname] = what
        gr = vals.get("gear_ratio", 1.0)
        arm = vals["rotor_inertia"] * gr * gr  # Python floats: an overflow is inf, refused below
        if not math.isfinite(arm):
            raise UrdfError(f"{p}: {what}: gear_ratio^2 * rotor_inertia is not finite")
        # the URDF's own decimals (2e-5 * 50^2 = 0.05, not 0.05000000000000001): the importer and the
        # MuJoCo engine's completion of MuJoCo's load (joint_terms) read this one value
        joints[jname].armature = _decimal_clean(arm)


def joint_terms(path: str | Path) -> dict[str, Any]:
    """The joint terms a URDF states for each moving joint, read as :func:`import_urdf` reads
    them (one parser for both): ``{joint name: {"armature": gear_ratio^2 * rotor_inertia,
    "damping": fv, "friction": fc}}`` (0 where the file has none).

    The MuJoCo engine completes MuJoCo's own load of a URDF plant with them
    (:func:`derive.model.mjcf.load_plant`): MuJoCo's URDF reader takes ``<dynamics>`` but not
    Drake's transmission tags.

    Raises
    ------
    UrdfError
        As :func:`read_urdf`.
    """
    u = read_urdf(path)
    return {
        j.name: {
            "armature": float(j.armature),
            "damping": float(j.dynamics.get("damping", 0.0)),
            "friction": float(j.dynamics.get("friction", 0.0)),
        }
        for j in u.joints.values()
        if j.type in _MOVING
    }


def is_urdf(path: str | Path) -> bool:
    """Whether ``path`` is an XML file whose root element is ``<robot>`` (a URDF, as MuJoCo
    decides it); False for anything else, unreadable or malformed files included."""
    p = Path(path)
    try:
        return _parse_xml(_read_bytes(p), shown_path(p)).tag == "robot"
    except (UrdfError, OSError):
        return False


# ---------------------------------------------------------------------------------------------
# the chain
# ---------------------------------------------------------------------------------------------
_MOVING = ("revolute", "continuous")
_REFUSED = ("prismatic", "floating", "planar")


def _check_type(j: _Joint, where: str) -> None:
    if j.mimic:
        raise UrdfError(f"{where}: joint '{j.name}' has a <mimic>: mimic joints are not supported")
    if j.type in _REFUSED:
        raise UrdfError(
            f"{where}: joint '{j.name}' is {j.type}: only revolute, continuous and fixed joints can be imported"
        )
    if j.type not in _MOVING + ("fixed",):
        raise UrdfError(f"{where}: joint '{j.name}' has unknown type {j.type!r}")


def _subtree_has_moving(u: Urdf, link: str) -> _Joint | None:
    for j in u.child_joints(link):
        if j.type != "fixed":
            return j
        found = _subtree_has_moving(u, j.child)
        if found is not None:
            return found
    return None


def _path(u: Urdf, base: str, tip: str | None) -> list[_Joint]:
    """Joints from base to tip (tip None: follow the only branch with moving joints)."""
    where = u.source
    if tip is not None:
        path, link = [], tip
        parent_of = {j.child: j for j in u.joints.values()}
        while link != base:
            if link not in parent_of:
                raise UrdfError(f"{where}: link '{tip}' is not below link '{base}'")
            j = parent_of[link]
            path.append(j)
            link = j.parent
        return path[::-1]
    path, link = [], base
    while True:
        moving = [j for j in u.child_joints(link) if j.type != "fixed" or _subtree_has_moving(u, j.child)]
        if not moving:
            return path
        if len(moving) > 1:
            raise UrdfError(
                f"{where}: link '{link}' branches into more than one chain of moving joints "
                f"(joints '{moving[0].name}', '{moving[1].name}'): give --tip"
            )
        path.append(moving[0])
        link = moving[0].child


def _pose_of(u: Urdf, link: str) -> tuple[FloatArray, FloatArray]:
    """Pose of ``link`` in the root frame through fixed joints (for gravity)."""
    parent_of = {j.child: j for j in u.joints.values()}
    R, t = np.eye(3), np.zeros(3)
    while link in parent_of:
        j = parent_of[link]
        if j.type != "fixed":
            raise UrdfError(
                f"{u.source}: joint '{j.name}' moves the base link: the joints between the URDF's root "
                "and --base must be fixed"
            )
        R, t = j.R @ R, j.R @ t + j.t
        link = j.parent
    return R, t


def _lumped(
    u: Urdf, link: str, R: FloatArray, t: FloatArray, skip: str | None, out: list[tuple[float, FloatArray, FloatArray]]
) -> None:
    """Collect (mass, com, inertia) in the base frame of ``link`` and its fixed subtree (not the
    child joint ``skip``, the chain's next one)."""
    b = u.links[link]
    if b is not None and b.mass > 0:
        out.append((b.mass, R @ b.com + t, R @ b.inertia @ R.T))
    for j in u.child_joints(link):
        if j.name == skip:
            continue
        _check_type(j, u.source)
        if j.type != "fixed":
            raise UrdfError(
                f"{u.source}: joint '{j.name}' ({j.type}) moves link '{j.child}', which is not on the "
                "chain: branches of moving joints are not supported (choose --base/--tip)"
            )
        _lumped(u, j.child, R @ j.R, R @ j.t + t, None, out)


@dataclass(frozen=True)
class ImportedChain:
    """The result of an import: the chain, the joint names and limits, and how it was built."""

    chain: PlanarChain
    joints: tuple[str, ...]
    base: str
    tip: str
    normal: tuple[float, ...]
    tau_max: tuple[float, ...] | None
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    notes: tuple[str, ...]


def import_urdf(
    path: str | Path,
    base: str | None = None,
    tip: str | None = None,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    axis_tol: float = AXIS_TOL,
) -> ImportedChain:
    """Build the planar chain of a URDF (module docstring for the conventions).

    Parameters
    ----------
    path : str or Path
    base, tip : str, optional
        Link names; default the root link and the end of the only moving chain.
    gravity : sequence of 3 float
        Gravity in the URDF root frame [m/s^2].
    axis_tol : float
        Largest sine of the angle between two joint axes that counts as parallel.

    Raises
    ------
    UrdfError
        One line naming the offending element.
    """
    u = read_urdf(path)
    where = u.source
    roots = [lk for lk in u.links if lk not in {j.child for j in u.joints.values()}]
    if base is None:
        if len(roots) != 1:
            raise UrdfError(f"{where}: the URDF has {len(roots)} root links ({', '.join(roots[:3])}): give --base")
        base = roots[0]
    if base not in u.links:
        raise UrdfError(f"{where}: no link '{base}' (--base)")
    if tip is not None and tip not in u.links:
        raise UrdfError(f"{where}: no link '{tip}' (--tip)")
    R_root_base, _ = _pose_of(u, base)
    path_joints = _path(u, base, tip)
    for j in path_joints:
        _check_type(j, where)
    moving = [j for j in path_joints if j.type in _MOVING]
    if not moving:
        raise UrdfError(
            f"{where}: no revolute or continuous joint between link '{base}' and "
            f"{'link ' + repr(tip) if tip else 'the tip'}"
        )
    tip = path_joints[-1].child if tip is None else tip
    # poses (in the base frame, q = 0) of each path joint's child frame
    R, t = np.eye(3), np.zeros(3)
    frames = []
    for j in path_joints:
        R, t = R @ j.R, R @ j.t + t
        frames.append((R.copy(), t.copy()))
    idx = [k for k, j in enumerate(path_joints) if j.type in _MOVING]
    axes = []
    for k in idx:
        a = frames[k][0] @ path_joints[k].axis
        na = float(np.linalg.norm(a))
        if not na > 0:
            raise UrdfError(f"{where}: joint '{path_joints[k].name}' <axis xyz> is the zero vector")
        axes.append(a / na)
    nrm = axes[0]
    for k, a in zip(idx, axes):
        s = float(np.linalg.norm(np.cross(a, nrm)))
        if s > axis_tol:
            raise UrdfError(
                f"{where}: joint '{path_joints[k].name}' axis is not parallel to joint "
                f"'{path_joints[idx[0]].name}' axis (sin of the angle {s:.3g} > {axis_tol:g}): "
                "the chain is not planar"
            )
    sense = [1.0 if float(a @ nrm) > 0 else -1.0 for a in axes]
    # plane coordinates
    ex = np.array([1.0, 0.0, 0.0]) - nrm[0] * nrm
    if np.linalg.norm(ex) < 1e-6:
        ex = np.array([0.0, 1.0, 0.0]) - nrm[1] * nrm
    ex /= np.linalg.norm(ex)
    ey = np.cross(nrm, ex)
    origin = frames[idx[0]][1]

    def plane(pt: FloatArray) -> FloatArray:
        d = pt - origin
        return np.array([float(d @ ex), float(d @ ey)])

    J = [plane(frames[k][1]) for k in idx]
    names = [path_joints[k].name for k in idx]
    notes = []
    # directions of the links
    n = len(idx)
    theta, lengths = [], []
    fallback = False
    for a in range(n):
        if a < n - 1:
            d = J[a + 1] - J[a]
            if np.hypot(*d) <= _LEN_EPS:
                raise UrdfError(
                    f"{where}: joints '{names[a]}' and '{names[a + 1]}' lie on one axis (zero link "
                    "length): not supported"
                )
        else:
            tip_pt = plane(frames[-1][1])
            d = tip_pt - J[a]
            fallback = bool(np.hypot(*d) <= _LEN_EPS)
            if fallback:
                Rk = frames[idx[a]][0]
                d3 = Rk[:, 0] - (Rk[:, 0] @ nrm) * nrm
                if np.linalg.norm(d3) < 1e-6:
                    d3 = Rk[:, 1] - (Rk[:, 1] @ nrm) * nrm
                d = np.array([float(d3 @ ex), float(d3 @ ey)])
                d = d / np.hypot(*d)
                notes.append(
                    f"l[{n}] = 1: the tip's origin is on the last joint's axis; the last link's x-axis "
                    f"is link '{path_joints[idx[a]].child}''s x-axis (l[{n}] does not enter the dynamics)"
                )
        theta.append(math.atan2(d[1], d[0]))
        lengths.append(1.0 if (a == n - 1 and fallback) else float(np.hypot(*d)))
    offset = []
    for a in range(n):
        o = theta[a] - (theta[a - 1] if a else 0.0)
        o = math.atan2(math.sin(o), math.cos(o))
        offset.append(0.0 if abs(o) < 1e-15 else o)
    # lumped bodies: link a = the child of moving joint a and everything rigidly attached to it
    m_, lc_, lcy_, I_ = [], [], [], []
    for a in range(n):
        k0 = idx[a]
        k1 = idx[a + 1] if a + 1 < n else len(path_joints)
        parts: list[tuple[float, FloatArray, FloatArray]] = []
        for k in range(k0, k1):
            child = path_joints[k].child
            skip = path_joints[k + 1].name if k + 1 < len(path_joints) else None
            Rk, tk = frames[k]
            _lumped(u, child, Rk, tk, skip, parts)
        mass = sum(p[0] for p in parts)
        if not mass > 0:
            raise UrdfError(
                f"{where}: link '{path_joints[k0].child}' (moved by joint '{names[a]}') has no mass: missing <inertial>"
            )
        com = cast(FloatArray, sum(p[0] * p[1] for p in parts) / mass)  # sum() starts from 0: say it is an array
        Izz = 0.0
        for mi, ci, Ii in parts:
            d = ci - com
            d = d - (d @ nrm) * nrm
            Izz += float(nrm @ Ii @ nrm) + mi * float(d @ d)
        c2 = plane(com) - J[a]
        ct, st = math.cos(theta[a]), math.sin(theta[a])
        m_.append(float(mass))
        lc_.append(float(ct * c2[0] + st * c2[1]))
        lcy_.append(float(-st * c2[0] + ct * c2[1]))
        I_.append(max(Izz, 0.0))
    gvec = np.asarray(gravity, float)
    if gvec.shape != (3,) or not np.all(np.isfinite(gvec)):
        raise UrdfError(f"gravity must be 3 finite numbers, got {list(np.ravel(gvec))}")
    gb = R_root_base.T @ gvec
    gx, gy = float(gb @ ex), float(gb @ ey)
    gn = float(gb @ nrm)
    if abs(gn) > 0:
        notes.append(
            f"gravity's component along the plane normal ({gn!r} m/s^2) is carried by the joints' "
            "bearings and does not enter the planar dynamics"
        )
    lim = [path_joints[k].limit for k in idx]
    chain_joints = {path_joints[k].name for k in idx}
    for j in u.joints.values():
        if j.armature > 0 and j.name not in chain_joints:
            notes.append(
                f"joint '{j.name}' has a rotor inertia (transmission) but is not a moving joint of the chain: ignored"
            )
    efforts = [d.get("effort") for d in lim]
    # (the filter keeps every entry: it only tells the type checker that none is None)
    tau_max = tuple(e for e in efforts if e is not None) if all(e is not None and e > 0 for e in efforts) else None
    if tau_max is None:
        missing = [nm for nm, e in zip(names, efforts) if not (e is not None and e > 0)]
        notes.append(f"no tau_max: joint '{missing[0]}' has no positive <limit effort>")
    lower, upper = [], []
    for j, jl in zip((path_joints[k] for k in idx), lim):
        if j.type == "continuous":
            lower.append(-math.inf)
            upper.append(math.inf)
        else:
            if "lower" not in jl or "upper" not in jl:
                notes.append(f"joint '{j.name}' is revolute without <limit lower/upper>: taken as 0, 0 (URDF default)")
            lo, hi = jl.get("lower", 0.0), jl.get("upper", 0.0)
            if lo > hi:
                raise UrdfError(f"{where}: joint '{j.name}' <limit> has lower {lo!r} > upper {hi!r}")
            lower.append(lo)
            upper.append(hi)
    velocity = tuple(d["velocity"] if d.get("velocity", 0.0) > 0 else math.inf for d in lim)
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a centre of mass behind the joint is common here
            # URDF <dynamics damping friction> are the joint's viscous [N m s/rad] and Coulomb
            # [N m] friction, smcgen's fv and fc (docs/general_link.md)
            fv = [path_joints[k].dynamics.get("damping", 0.0) for k in idx]
            fc = [path_joints[k].dynamics.get("friction", 0.0) for k in idx]
            # a transmission's Drake rotor inertia and gear ratio: the reflected inertia gr^2 I_rotor
            armature = [path_joints[k].armature for k in idx]
            c = _decimal_clean
            # a centre of mass's round-off across the link (cos(pi/2) = 6e-17 of its distance)
            # is read against the link's size, the gravity's against g's magnitude
            size = [max(abs(a), abs(b), abs(d)) for a, b, d in zip(lc_, lcy_, lengths)]
            gmag = math.hypot(gx, gy)
            chain = PlanarChain(
                l=c(lengths),
                m=c(m_),
                lc=c(_snap_zero(lc_, size)),
                I=c(I_),
                g=c(_snap_zero([-gy], [gmag])[0]),
                lcy=c(_snap_zero(lcy_, size)),
                offset=c(_snap_zero(offset, [math.pi] * len(offset))),
                sense=sense,
                gx=c(_snap_zero([gx], [gmag])[0]),
                fv=c(fv),
                fc=c(fc),
                armature=c(armature),
            )
    except RobotError as exc:
        raise UrdfError(f"{where}: {exc}") from None
    return ImportedChain(
        chain=chain,
        joints=tuple(names),
        base=base,
        tip=tip,
        normal=tuple(float(x) for x in nrm),
        tau_max=tau_max,
        lower=tuple(lower),
        upper=tuple(upper),
        velocity=velocity,
        notes=tuple(notes),
    )


#: How far (in units in the last place) a computed number may lie from a decimal of at most
#: :data:`CLEAN_DIGITS` significant digits and still be taken as that decimal's round-off
#: (:func:`_decimal_clean`; a random double is that close to one with odds of about 1e-3).
CLEAN_ULPS = 4
CLEAN_DIGITS = 12


@overload
def _decimal_clean(x: float) -> float: ...
@overload
def _decimal_clean(x: Sequence[float]) -> list[float]: ...
def _decimal_clean(x: Any) -> float | list[float]:
    """The shortest decimal of at most :data:`CLEAN_DIGITS` digits within :data:`CLEAN_ULPS`
    units in the last place of ``x`` (a number or a list of them), else ``x``: the URDF's own
    decimals back where the import's arithmetic left round-off (0.25000000000000006 -> 0.25,
    0.07499999999999996 -> 0.075), while a number that needs its 17 digits (1/3) keeps them."""
    if isinstance(x, (list, tuple)):
        return [_decimal_clean(v) for v in x]
    v = float(x)
    if v == 0.0 or not math.isfinite(v):
        return v
    tol = CLEAN_ULPS * math.ulp(v)
    for digits in range(1, CLEAN_DIGITS + 1):
        r = float(f"{v:.{digits}g}")
        if abs(r - v) <= tol:
            return r
    return v


def _snap_zero(values: Sequence[float], scales: Sequence[float]) -> list[float]:
    """``values`` with each entry within :data:`CLEAN_ULPS` units in the last place of its
    ``scale`` set to 0: the round-off a rotation leaves where the URDF has an exact zero."""
    return [0.0 if abs(v) <= CLEAN_ULPS * math.ulp(sc) else float(v) for v, sc in zip(values, scales)]


def _name(text: str) -> tuple[str, str | None]:
    """A robot name obeying NAME_RULE made from the URDF's, and a note when it had to change.

    Characters outside letters, digits, '_' and '-' become '_'; a name that does not start with
    a letter (example-robot-data's "2dof_planar") gets the prefix ``robot_``; at most 64
    characters."""
    out = "".join(ch if (ch.isascii() and ch.isalnum()) or ch in "_-" else "_" for ch in text)
    if not out:
        out = "robot"
    if not out[0].isalpha():
        out = "robot_" + out
    out = out[:64]
    note = (
        None
        if out == text
        else (
            f"robot name {text!r} is not a valid robot-file name ({NAME_RULE}): "
            f"written as '{out}' (import-urdf --name to choose)"
        )
    )
    return out, note


def urdf_to_robot(
    path: str | Path,
    base: str | None = None,
    tip: str | None = None,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    axis_tol: float = AXIS_TOL,
    name: str | None = None,
) -> tuple[RobotSpec, list[str]]:
    """The URDF's planar chain as a RobotSpec (placeholder gains alpha = 2, W = 1) and the
    header lines (comments, without '#') saying how it was made.

    ``name`` overrides the robot name (checked against NAME_RULE); without it the URDF's name
    is made valid (:func:`_name`) and a note says so when it changed."""
    imp = import_urdf(path, base, tip, gravity, axis_tol)
    n = imp.chain.n
    notes = list(imp.notes)
    if name is not None:
        try:
            rname = check_name(name, "--name")
        except RobotError as exc:
            raise UrdfError(str(exc)) from None
    else:
        rname, note = _name(read_urdf(path).name)
        if note:
            notes.insert(0, note)
    ctl = ControllerSpec(alpha=(2.0,) * n, W=(1.0,) * n, tau_max=imp.tau_max).validate(n)
    spec = RobotSpec(
        name=rname,
        nominal=imp.chain,
        actual=imp.chain,
        controller=ctl,
        limits={"lower": list(imp.lower), "upper": list(imp.upper), "velocity": list(imp.velocity)},
    )
    gplane = imp.chain.g
    head = [
        f"Imported from {Path(path).name} by smcgen import-urdf (docs/general_link.md).",
        f"Chain: base link '{imp.base}', tip link '{imp.tip}'; joints (q = the URDF joint positions): "
        f"{', '.join(imp.joints)}.",
        f"Plane normal (base frame) = joint '{imp.joints[0]}' axis = {list(imp.normal)}; gravity "
        f"{list(map(float, gravity))} (root frame) projected on the plane.",
        f"Sign of g: the gravity vector in the plane is (gx, -g), so g > 0 pulls along the plane's -y axis; "
        f"here g = {gplane!r}"
        + (": the plane's y axis (normal x x-axis) points down, along gravity." if gplane < 0 else "."),
    ]
    head += [f"Note: {note}" for note in notes]
    return spec, head


def urdf_to_toml(
    path: str | Path,
    base: str | None = None,
    tip: str | None = None,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    axis_tol: float = AXIS_TOL,
    name: str | None = None,
) -> str:
    """Robot-file text (TOML) of the URDF's planar chain with placeholder gains, with a header
    saying how it was made (``smcgen import-urdf --no-design``; the command designs by default)."""
    spec, head = urdf_to_robot(path, base, tip, gravity, axis_tol, name)
    head.append("[controller] alpha and W are placeholders: design them (smcgen design).")
    return "".join(f"# {h}\n" for h in head) + dump_robot(spec)
