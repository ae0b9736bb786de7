"""Viser scene nodes of a model's shapes, torque colours, CoM, support polygon and foot wrench markers.

Every link gets a frame node ``<prefix>/links/<link>`` at its world pose, and a
link with a visual gets a shape child ``.../visual`` at the visual's pose in
the link frame, so the drawn pose is link pose ∘ visual pose. Nodes are made
once per topology and then updated in place (poses, sizes, colours) when the
candidate, height or human changes, so switching candidates never rebuilds
the scene.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np
import viser
import viser.transforms as vtf

from ..kinematics import Kinematics, center_of_mass, forward_kinematics
from ..model import Model, Topology
from ..precision import precise_jit

GREY = (150, 150, 155)
GROUND_EPS = 0.002  # m: markers on the ground are drawn this far above it, so they are not hidden by the grid

#: Sole frame pairs the viewer knows (robot, human); an agent with one of them gets statics terms.
SOLE_FRAMES = (("l_sole", "r_sole"), ("LeftSole", "RightSole"))


def sole_frames(topo: Topology) -> tuple[str, ...]:
    """The known sole frames of a topology, () when it has none (the load)."""
    for pair in SOLE_FRAMES:
        if all(f in topo.link_names for f in pair):
            return pair
    return ()


@functools.partial(precise_jit, static_argnames=("soles",))
def _terms(model: Model, q: jax.Array, soles: tuple[str, ...]):
    from ..dynamics import gravity_from_kinematics
    from ..kinematics import frame_jacobians

    kin = forward_kinematics(model, q)
    com = center_of_mass(model, kin)
    if not soles:
        return kin, com, None, None
    J = frame_jacobians(model, kin, soles)
    return kin, com, gravity_from_kinematics(model, kin), J.reshape(-1, J.shape[-1])


def agent_terms(model: Model, q: np.ndarray):
    """(Kinematics, CoM (3,), gravity vector (nv,) or None, sole Jacobians (6k, nv) or None) as NumPy.

    One jitted function per topology computes all of them, so the viewer compiles
    each agent once (compile time dominates the first scene).
    """
    kin, com, g, J = _terms(model, np.asarray(q, dtype=model.params.mass.dtype), sole_frames(model.topology))

    def as_np(x):
        return None if x is None else np.asarray(x, dtype=float)

    return Kinematics(*(as_np(x) for x in kin)), as_np(com), as_np(g), as_np(J)


def kinematics(model: Model, q: np.ndarray) -> Kinematics:
    """Forward kinematics as NumPy arrays."""
    return agent_terms(model, q)[0]


def wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    return np.asarray(vtf.SO3.from_matrix(np.asarray(R, dtype=float)).wxyz)


def colormap(values: np.ndarray, vmax: float, name: str = "viridis") -> np.ndarray:
    """RGB (n, 3) uint8 of ``values / vmax`` through a matplotlib colour map (NaN -> grey)."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=float)
    t = np.clip(v / vmax if vmax > 0 else np.zeros_like(v), 0.0, 1.0)
    rgb = (np.asarray(colormaps[name](np.nan_to_num(t)))[:, :3] * 255).astype(np.uint8)
    rgb[~np.isfinite(v)] = GREY
    return rgb


def link_torques(topo: Topology, tau: np.ndarray) -> np.ndarray:
    """|tau| of the joint that moves each link (L,): own joint, else inherited across fixed joints; NaN for the base."""
    out = np.full(topo.num_links, np.nan)
    for i in range(topo.num_links):  # topological order: parents are done first
        d = topo.link_dof[i]
        if d >= 0:
            out[i] = abs(float(tau[d]))
        elif topo.parents[i] >= 0:
            out[i] = out[topo.parents[i]]
    return out


def legend_html(vmax: float, name: str = "viridis") -> str:
    """An HTML colour bar from 0 to ``vmax`` N m."""
    stops = colormap(np.linspace(0, 1, 9) * max(vmax, 1e-9), max(vmax, 1e-9), name)
    grad = ", ".join(f"rgb({r},{g},{b})" for r, g, b in stops)
    return (
        '<div style="font-size:0.8em;padding:0 0.5em">joint torque |tau| (N m)'
        f'<div style="height:12px;border-radius:3px;background:linear-gradient(to right, {grad})"></div>'
        f'<div style="display:flex;justify-content:space-between"><span>0</span><span>{vmax / 2:.3g}</span>'
        f"<span>{vmax:.3g}</span></div></div>"
    )


class ModelNodes:
    """The shapes of one model under a scene-tree prefix.

    Args:
        scene: the viser scene API.
        prefix: scene-tree path of this model (``/robot``).
        model: an unbatched model.
        color: initial RGB colour of every shape.
        opacity: None for opaque, else 0-1 (a ghost).
    """

    def __init__(
        self, scene: viser.SceneApi, prefix: str, model: Model, color=GREY, opacity: float | None = None
    ) -> None:
        self.scene, self.prefix, self.opacity = scene, prefix, opacity
        self.topology = model.topology
        self.root = scene.add_frame(prefix, show_axes=False)
        self.frames: dict[str, viser.FrameHandle] = {}
        self.visuals: dict[str, Any] = {}
        for i, name in enumerate(self.topology.link_names):
            self.frames[name] = scene.add_frame(f"{prefix}/links/{name}", show_axes=False)
            shape = self.topology.visual_shapes[i]
            path = f"{prefix}/links/{name}/visual"
            common = dict(color=color, opacity=opacity, cast_shadow=opacity is None)
            if shape == "box":
                self.visuals[name] = scene.add_box(path, dimensions=(1.0, 1.0, 1.0), **common)
            elif shape == "cylinder":
                self.visuals[name] = scene.add_cylinder(path, radius=1.0, height=1.0, **common)
            elif shape == "sphere":
                self.visuals[name] = scene.add_icosphere(path, radius=1.0, subdivisions=2, **common)
        self.set_model(model)

    def set_model(self, model: Model) -> None:
        """Shape sizes and visual poses of ``model`` (same topology)."""
        if model.topology != self.topology:
            raise ValueError(
                f"{self.prefix}: model topology '{model.topology.name}' differs from the nodes' '{self.topology.name}'"
            )
        p = model.params
        size, pos, rot = (np.asarray(x, dtype=float) for x in (p.visual_size, p.visual_pos, p.visual_rot))
        for i, name in enumerate(self.topology.link_names):
            h = self.visuals.get(name)
            if h is None:
                continue
            shape = self.topology.visual_shapes[i]
            if shape == "box":
                h.dimensions = tuple(float(s) for s in size[i])
            elif shape == "cylinder":
                h.radius, h.height = float(size[i, 0]), float(size[i, 1])
            else:
                h.radius = float(size[i, 0])
            h.position, h.wxyz = pos[i], wxyz(rot[i])

    def set_pose(self, kin: Kinematics) -> None:
        """World poses of the link frames."""
        for i, name in enumerate(self.topology.link_names):
            f = self.frames[name]
            f.position, f.wxyz = kin.p[i], wxyz(kin.R[i])

    def set_colors(self, colors: np.ndarray | Sequence[int]) -> None:
        """RGB per link (L, 3) or one RGB for all."""
        c = np.asarray(colors, dtype=np.uint8)
        for i, name in enumerate(self.topology.link_names):
            h = self.visuals.get(name)
            if h is not None:
                h.color = tuple(int(x) for x in (c[i] if c.ndim == 2 else c))

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = bool(value)

    def remove(self) -> None:
        self.root.remove()


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (h, 2) of 2D points (n, 2) (Andrew's monotone chain)."""
    pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
    if len(pts) < 3:
        return pts

    def cross(o, a, b) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    def half(seq):
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def foot_corners(model: Model, kin: Kinematics, foot_links: Sequence[str]) -> np.ndarray:
    """World corners (8 per box, (n, 3)) of the box visuals of ``foot_links``; links without a box are skipped."""
    topo, p = model.topology, model.params
    size, pos, rot = (np.asarray(x, dtype=float) for x in (p.visual_size, p.visual_pos, p.visual_rot))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    out = []
    for name in foot_links:
        if name not in topo.link_names:
            continue
        i = topo.link_index(name)
        if topo.visual_shapes[i] != "box":
            continue
        local = pos[i] + (signs * size[i] / 2) @ rot[i].T
        out.append(kin.p[i] + local @ kin.R[i].T)
    return np.concatenate(out) if out else np.zeros((0, 3))


def support_polygon(model: Model, kin: Kinematics, foot_links: Sequence[str], ground: float = 0.0) -> np.ndarray:
    """Closed loop (h + 1, 3) of the convex hull of the feet rectangles on the ground plane."""
    corners = foot_corners(model, kin, foot_links)
    if len(corners) == 0:
        return np.zeros((0, 3))
    hull = convex_hull(corners[:, :2])
    loop = np.concatenate([hull, hull[:1]])
    return np.concatenate([loop, np.full((len(loop), 1), ground + GROUND_EPS)], axis=1)


def center_of_pressure(wrench: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Point on the horizontal plane through ``origin`` where the wrench's moment has no horizontal part.

    ``wrench`` = [force; torque about origin] (6,), world axes; for a (near) zero
    normal force the origin itself is returned.
    """
    f, tau = np.asarray(wrench[:3], float), np.asarray(wrench[3:], float)
    if abs(f[2]) < 1e-9:
        return np.asarray(origin, float)
    return np.asarray(origin, float) + np.array([-tau[1] / f[2], tau[0] / f[2], 0.0])


class AgentMarkers:
    """CoM sphere with its ground projection, support polygon and foot wrench arrows of one agent."""

    def __init__(self, scene: viser.SceneApi, prefix: str, color: tuple[int, int, int]) -> None:
        self.scene, self.prefix, self.color = scene, prefix, color
        self.root = scene.add_frame(prefix, show_axes=False)
        self.com = scene.add_icosphere(f"{prefix}/com", radius=0.03, color=color, subdivisions=2)
        self.com_ground = scene.add_icosphere(f"{prefix}/com_ground", radius=0.02, color=color, subdivisions=1)
        self.com_line: Any = None
        self.polygon: Any = None
        self.arrows: Any = None

    def update(
        self,
        model: Model,
        q: np.ndarray,
        foot_links: Sequence[str],
        wrenches: dict[str, np.ndarray] | None,
        newtons_per_m: float = 500.0,
    ) -> None:
        """Place the markers for ``model`` at ``q``; arrows are the ground wrenches' forces from their CoP."""
        kin, c, _, _ = agent_terms(model, q)
        self.com.position = c
        self.com_ground.position = np.array([c[0], c[1], GROUND_EPS])
        drop = np.array([[c, [c[0], c[1], GROUND_EPS]]])
        self.com_line = self.scene.add_line_segments(
            f"{self.prefix}/com_line", points=drop, colors=self.color, thickness=0.006
        )
        loop = support_polygon(model, kin, foot_links)
        if len(loop) >= 2:
            seg = np.stack([loop[:-1], loop[1:]], axis=1)
            self.polygon = self.scene.add_line_segments(
                f"{self.prefix}/support_polygon", points=seg, colors=self.color, thickness=0.01
            )
        if wrenches:
            starts, ends = [], []
            for frame, w in wrenches.items():
                i = model.topology.link_index(frame)
                cop = center_of_pressure(np.asarray(w, float), kin.p[i])
                starts.append(cop)
                ends.append(cop + np.asarray(w[:3], float) / newtons_per_m)
            pts = np.stack([np.array(starts), np.array(ends)], axis=1)
            self.arrows = self.scene.add_arrows(
                f"{self.prefix}/foot_wrenches",
                points=pts,
                colors=self.color,
                shaft_radius=0.008,
                head_radius=0.02,
                head_length=0.05,
            )
        elif self.arrows is not None:
            self.arrows.remove()
            self.arrows = None

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = bool(value)
