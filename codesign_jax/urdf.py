"""URDF reader and writer for :class:`~codesign_jax.model.Model`."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import URDFError
from .model import Model, Topology, make_params
from .spatial import matrix_to_rpy, rpy_to_matrix

_SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")


def _floats(text: str | None, n: int, what: str, default=None) -> np.ndarray:
    if text is None:
        if default is None:
            raise URDFError(f"{what}: missing value")
        return np.asarray(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise URDFError(f"{what}: cannot read numbers from '{text}'") from None
    if values.shape != (n,):
        raise URDFError(f"{what}: expected {n} numbers, got '{text}'")
    return values


def _origin(elem: ET.Element | None, what: str) -> tuple[np.ndarray, np.ndarray]:
    if elem is None:
        return np.zeros(3), np.eye(3)
    xyz = _floats(elem.get("xyz"), 3, f"{what} origin xyz", default=np.zeros(3))
    rpy = _floats(elem.get("rpy"), 3, f"{what} origin rpy", default=np.zeros(3))
    if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(rpy))):
        raise URDFError(f"{what} origin is not finite: xyz={xyz}, rpy={rpy}")
    return xyz, rpy_to_matrix(rpy)


def _attr_float(elem: ET.Element, name: str, what: str, default: float | None = None) -> float:
    text = elem.get(name)
    if text is None:
        if default is None:
            raise URDFError(f"{what}: missing attribute '{name}'")
        return default
    try:
        return float(text)
    except ValueError:
        raise URDFError(f"{what}: attribute {name}='{text}' is not a number") from None


def _parse_root(source) -> ET.Element:
    """The ``<robot>`` element of a URDF file (path) or XML string."""
    text = str(source)
    if not text.lstrip().startswith("<"):
        path = Path(source)
        if not path.is_file():
            raise URDFError(f"URDF file not found: {path}")
        text = path.read_text()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise URDFError(f"malformed URDF XML: {e}") from None
    if root.tag != "robot":
        raise URDFError(f"URDF root element is <{root.tag}>, expected <robot>")
    return root


def _tree(root: ET.Element) -> tuple[dict[str, ET.Element], dict[str, ET.Element], list[str]]:
    """(links by name, joints by child link, links in depth-first order from the one root)."""
    links = {}
    for le in root.findall("link"):
        lname = le.get("name")
        if not lname:
            raise URDFError("a <link> has no name")
        if lname in links:
            raise URDFError(f"duplicate link '{lname}'")
        links[lname] = le
    if not links:
        raise URDFError("URDF has no links")
    joints_by_child: dict[str, ET.Element] = {}
    children: dict[str, list[str]] = {n: [] for n in links}
    for je in root.findall("joint"):
        jname = je.get("name")
        jtype = je.get("type")
        if not jname:
            raise URDFError("a <joint> has no name")
        if jtype not in _SUPPORTED_JOINTS:
            raise URDFError(
                f"joint '{jname}' has unsupported type '{jtype}' (supported: {', '.join(_SUPPORTED_JOINTS)})"
            )
        pe, ce = je.find("parent"), je.find("child")
        if pe is None or ce is None:
            raise URDFError(f"joint '{jname}' needs <parent> and <child>")
        parent, child = pe.get("link"), ce.get("link")
        for ln in (parent, child):
            if ln not in links:
                raise URDFError(f"joint '{jname}' refers to unknown link '{ln}'")
        if child in joints_by_child:
            raise URDFError(f"link '{child}' is the child of two joints")
        joints_by_child[child] = je
        children[parent].append(child)
    roots = [n for n in links if n not in joints_by_child]
    if len(roots) != 1:
        raise URDFError(f"URDF must have exactly one root link, found {roots}")
    order: list[str] = []
    stack = [roots[0]]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children[n]))
    if len(order) != len(links):
        missing = sorted(set(links) - set(order))
        raise URDFError(f"links not connected to the root (cycle?): {missing}")
    return links, joints_by_child, order


def _inertial(le: ET.Element, lname: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass (kg), CoM (3,), inertia about the CoM in link axes (3, 3)) of a link; zeros without ``<inertial>``."""
    ie = le.find("inertial")
    if ie is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    me = ie.find("mass")
    m = _attr_float(me, "value", f"link '{lname}' mass") if me is not None else 0.0
    if not np.isfinite(m) or m < 0:
        raise URDFError(f"link '{lname}' has invalid mass {m}")
    xyz, R = _origin(ie.find("origin"), f"link '{lname}' inertial")
    iel = ie.find("inertia")
    I = np.zeros((3, 3))
    if iel is not None:
        g = {k: _attr_float(iel, k, f"link '{lname}' inertia", 0.0) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    return m, xyz, R @ I @ R.T


def _visual(le: ET.Element, lname: str) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(shape, size (3,), origin (3,), rotation (3, 3)) of a link's first visual (``none`` unless a box,
    cylinder or sphere; size: box sides, cylinder (radius, length, 0), sphere (radius, 0, 0))."""
    size, pos, rot = np.zeros(3), np.zeros(3), np.eye(3)
    ve = le.find("visual")
    ge = ve.find("geometry") if ve is not None else None
    prim = ge[0] if ge is not None and len(ge) else None
    if prim is None or prim.tag not in ("box", "cylinder", "sphere"):
        return "none", size, pos, rot
    shape, what = prim.tag, f"link '{lname}' visual {prim.tag}"
    if shape == "box":
        size = np.asarray(_floats(prim.get("size"), 3, what + " size"), float)
    elif shape == "cylinder":
        size = np.array([_attr_float(prim, "radius", what), _attr_float(prim, "length", what), 0.0])
    else:
        size = np.array([_attr_float(prim, "radius", what), 0.0, 0.0])
    pos, rot = _origin(ve.find("origin"), f"link '{lname}' visual")
    return shape, size, pos, rot


def _axis(je: ET.Element, jname: str) -> tuple[float, float, float]:
    """A moving joint's unit axis (default x)."""
    ae = je.find("axis")
    axis = _floats(ae.get("xyz") if ae is not None else None, 3, f"joint '{jname}' axis", default=[1.0, 0.0, 0.0])
    norm = np.linalg.norm(axis)
    if not np.isfinite(norm) or norm < 1e-12:
        raise URDFError(f"joint '{jname}' has a zero or non-finite axis {axis}")
    # Dividing an axis that is already unit length (e.g. one write_urdf wrote)
    # changes its last bits, and a read-back model would not equal (or stack
    # with) the one written.
    if abs(norm - 1.0) > 1e-12:
        axis = axis / norm
    return tuple(float(a) for a in axis)


def _limits(je: ET.Element, jname: str, jtype: str) -> tuple[float, float, float, float]:
    """A moving joint's (lower, upper, effort, velocity) limits; infinite where not given."""
    lim = je.find("limit")
    lo, hi, ef, vel = -np.inf, np.inf, np.inf, np.inf
    if lim is not None:
        ef = _attr_float(lim, "effort", f"joint '{jname}' limit", np.inf)
        vel = _attr_float(lim, "velocity", f"joint '{jname}' limit", np.inf)
        if jtype != "continuous":
            lo = _attr_float(lim, "lower", f"joint '{jname}' limit", -np.inf)
            hi = _attr_float(lim, "upper", f"joint '{jname}' limit", np.inf)
    # The writer stores unbounded values as +-1e30 (URDF has no infinity).
    lo, hi, ef, vel = (np.sign(v) * np.inf if abs(v) >= 1e30 else v for v in (lo, hi, ef, vel))
    if lo > hi:
        raise URDFError(f"joint '{jname}' has lower limit {lo} above upper limit {hi}")
    return lo, hi, ef, vel


def read_urdf(source: str | os.PathLike, floating_base: bool = True) -> Model:
    """Read a URDF file (path) or URDF XML string into a float64 Model.

    Supported: revolute, continuous, prismatic and fixed joints; fixed-joint
    frames become massless links; inertial origins with rotation; the first
    visual's box/cylinder/sphere (other visuals are kept as ``none``); limits.

    Raises:
        URDFError: malformed XML, unsupported joint types, missing links,
            several roots or a cycle, non-numeric values.
    """
    root = _parse_root(source)
    links, joints_by_child, order = _tree(root)
    index = {n: i for i, n in enumerate(order)}
    L = len(order)
    parents, jnames, jtypes, axes, shapes = [-1], [""], ["root"], [(1.0, 0.0, 0.0)], []
    joint_pos = np.zeros((L, 3))
    joint_rot = np.broadcast_to(np.eye(3), (L, 3, 3)).copy()
    mass, com, inertia = np.zeros(L), np.zeros((L, 3)), np.zeros((L, 3, 3))
    vsize, vpos = np.zeros((L, 3)), np.zeros((L, 3))
    vrot = np.broadcast_to(np.eye(3), (L, 3, 3)).copy()
    limits: list[tuple[float, float, float, float]] = []
    for i, lname in enumerate(order):
        mass[i], com[i], inertia[i] = _inertial(links[lname], lname)
        shape, vsize[i], vpos[i], vrot[i] = _visual(links[lname], lname)
        shapes.append(shape)
        if i == 0:
            continue
        je = joints_by_child[lname]
        jname, jtype = je.get("name"), je.get("type")
        parents.append(index[je.find("parent").get("link")])
        jnames.append(jname)
        jtypes.append(jtype)
        joint_pos[i], joint_rot[i] = _origin(je.find("origin"), f"joint '{jname}'")
        if jtype == "fixed":
            axes.append((1.0, 0.0, 0.0))
            continue
        axes.append(_axis(je, jname))
        limits.append(_limits(je, jname, jtype))
    topo = Topology(
        name=root.get("name", "robot"),
        link_names=tuple(order),
        parents=tuple(parents),
        joint_names=tuple(jnames),
        joint_types=tuple(jtypes),
        joint_axes=tuple(axes),
        visual_shapes=tuple(shapes),
        floating_base=floating_base,
    )
    lower, upper, effort, velocity = (np.asarray(v) for v in zip(*limits)) if limits else [np.zeros(0)] * 4
    params = make_params(
        L,
        topo.num_dofs,
        joint_pos=joint_pos,
        joint_rot=joint_rot,
        mass=mass,
        com=com,
        inertia=inertia,
        visual_size=vsize,
        visual_pos=vpos,
        visual_rot=vrot,
        lower=lower,
        upper=upper,
        effort=effort,
        velocity=velocity,
    )
    return Model(topo, params)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def _origin_elem(parent: ET.Element, xyz, R) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(matrix_to_rpy(R)))


def write_urdf(model: Model, path: str | os.PathLike | None = None) -> str:
    """Write an unbatched model as URDF; returns the XML text (and writes ``path`` if given).

    Inertias are written about the CoM in link-frame axes (inertial origin
    without rotation); visuals keep their primitive, size and pose.
    """
    if model.batch_shape:
        raise URDFError(f"write_urdf takes one model, got a batch of shape {model.batch_shape}")
    topo = model.topology
    p = {k: np.asarray(v, dtype=float) for k, v in vars(model.params).items()}
    robot = ET.Element("robot", name=topo.name)
    for i, lname in enumerate(topo.link_names):
        le = ET.SubElement(robot, "link", name=lname)
        ie = ET.SubElement(le, "inertial")
        ET.SubElement(ie, "origin", xyz=_fmt(p["com"][i]), rpy="0.0 0.0 0.0")
        ET.SubElement(ie, "mass", value=repr(float(p["mass"][i])))
        I = p["inertia"][i]
        ET.SubElement(
            ie,
            "inertia",
            ixx=repr(float(I[0, 0])),
            ixy=repr(float(I[0, 1])),
            ixz=repr(float(I[0, 2])),
            iyy=repr(float(I[1, 1])),
            iyz=repr(float(I[1, 2])),
            izz=repr(float(I[2, 2])),
        )
        shape = topo.visual_shapes[i]
        if shape != "none":
            for tag in ("visual", "collision"):
                ve = ET.SubElement(le, tag)
                _origin_elem(ve, p["visual_pos"][i], p["visual_rot"][i])
                ge = ET.SubElement(ve, "geometry")
                s = p["visual_size"][i]
                if shape == "box":
                    ET.SubElement(ge, "box", size=_fmt(s))
                elif shape == "cylinder":
                    ET.SubElement(ge, "cylinder", radius=repr(float(s[0])), length=repr(float(s[1])))
                else:
                    ET.SubElement(ge, "sphere", radius=repr(float(s[0])))
    for i in range(1, topo.num_links):
        jtype = topo.joint_types[i]
        je = ET.SubElement(robot, "joint", name=topo.joint_names[i], type=jtype)
        ET.SubElement(je, "parent", link=topo.link_names[topo.parents[i]])
        ET.SubElement(je, "child", link=topo.link_names[i])
        _origin_elem(je, p["joint_pos"][i], p["joint_rot"][i])
        if jtype == "fixed":
            continue
        ET.SubElement(je, "axis", xyz=_fmt(topo.joint_axes[i]))
        d = topo.link_dof[i]
        attrs = {}
        for key in ("effort", "velocity"):
            v = p[key][d]
            attrs[key] = repr(float(v)) if np.isfinite(v) else "1e30"
        if jtype != "continuous":
            for key in ("lower", "upper"):
                v = p[key][d]
                attrs[key] = repr(float(v)) if np.isfinite(v) else ("-1e30" if key == "lower" else "1e30")
        ET.SubElement(je, "limit", **attrs)
    ET.indent(robot)
    text = ET.tostring(robot, encoding="unicode")
    if path is not None:
        Path(path).write_text(text)
    return text
