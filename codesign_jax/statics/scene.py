"""Coupled static scene: agents (robot, human, load) and the named contacts that tie them together.

A :class:`Scene` is static (hashable, never traced): agent names and
topologies, which agents are actuated, and the contacts. :func:`assemble`
turns it, for given models and configurations, into the arrays of the coupled
statics ``B tau + Q^T f = g``:

* ``g`` (n,): the agents' gravity vectors stacked in agent order
  (``n = sum nv_i``; each agent's velocity layout is the mixed one of
  :mod:`codesign_jax.model`);
* ``Q`` (m, n): one row block per contact, in contact order. A ground contact
  adds the 6 rows ``J_agent`` of its frame (the ground wrench on the foot, force
  and moment about the frame origin, world axes); a grasp contact adds
  ``J_agent nu_agent - J_load nu_load`` (3 linear rows by default, as in the
  paper; 6 with ``dim=6``), so its ``f`` is the force (and moment) the load
  applies to the agent's hand, and ``-f`` acts on the load's handle;
* ``B`` (n, n_a): selects the actuated coordinates (the joints of actuated
  agents); the base rows of every agent and all rows of free agents (the load)
  are unactuated.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics import gravity_from_kinematics, mass_matrix_from_kinematics
from ..errors import ModelError
from ..kinematics import Kinematics, forward_kinematics, frame_jacobians
from ..model import Model, Topology


class SceneError(ModelError):
    """A scene whose agents, contacts or frames do not fit together, or inputs that do not match it."""


@dataclasses.dataclass(frozen=True)
class Agent:
    """One body tree of the scene.

    Attributes:
        name: agent name (e.g. ``"robot"``, ``"human"``, ``"load"``).
        topology: the agent's model topology (models passed later must have it).
        actuated: True for agents with joint torques (robot, human); False for a
            free (passive) body such as the load.
    """

    name: str
    topology: Topology
    actuated: bool = True


@dataclasses.dataclass(frozen=True)
class GroundContact:
    """A foot flat on the ground: a 6D wrench at an agent frame (e.g. ``l_sole``).

    Attributes:
        name: contact name (e.g. ``"robot_left_foot"``).
        agent: name of the agent.
        frame: the agent's contact frame; its z axis is the sole normal and its
            origin the centre of the foot rectangle.
        size: (length along frame x, width along frame y) of the foot
            rectangle in m, centred at the frame origin; used for the centre of
            pressure check; None when unknown.
    """

    name: str
    agent: str
    frame: str
    size: tuple[float, float] | None = None

    @property
    def dim(self) -> int:
        return 6


@dataclasses.dataclass(frozen=True)
class GraspContact:
    """A hand holding a handle of a load: ``J_agent nu_agent = J_load nu_load``.

    Attributes:
        name: contact name (e.g. ``"robot_left_hand"``).
        agent: name of the (actuated) agent whose hand holds.
        frame: the agent's hand frame.
        load: name of the held agent.
        load_frame: the load's handle frame.
        dim: 3 (a point force, as in the paper) or 6 (force and moment).
    """

    name: str
    agent: str
    frame: str
    load: str
    load_frame: str
    dim: int = 3


Contact = GroundContact | GraspContact


def _frame_error(scene_agent: Agent, frame: str, what: str) -> SceneError:
    close = difflib.get_close_matches(frame, scene_agent.topology.link_names, n=3)
    hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
    return SceneError(
        f"{what}: agent '{scene_agent.name}' (model '{scene_agent.topology.name}') has no frame '{frame}'{hint}"
    )


@dataclasses.dataclass(frozen=True)
class Scene:
    """Agents and contacts of a coupled static problem (static, hashable).

    Raises:
        SceneError: duplicate agent or contact names, a contact naming an
            unknown agent or frame, a grasp of an agent by itself, a contact
            dimension other than 3 or 6, or a non-finite ground height.
    """

    agents: tuple[Agent, ...]
    contacts: tuple[Contact, ...]
    ground_height: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "agents", tuple(self.agents))
        object.__setattr__(self, "contacts", tuple(self.contacts))
        names = [a.name for a in self.agents]
        if not names:
            raise SceneError("a scene needs at least one agent")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SceneError(f"duplicate agent names: {dup}")
        cnames = [c.name for c in self.contacts]
        dup = sorted({n for n in cnames if cnames.count(n) > 1})
        if dup:
            raise SceneError(f"duplicate contact names: {dup}")
        if not np.isfinite(self.ground_height):
            raise SceneError(f"ground height must be finite, got {self.ground_height}")
        by_name = {a.name: a for a in self.agents}
        for c in self.contacts:
            what = f"contact '{c.name}'"
            if c.agent not in by_name:
                raise SceneError(f"{what} names agent '{c.agent}', but the scene has agents {names}")
            agent = by_name[c.agent]
            if c.frame not in agent.topology.link_names:
                raise _frame_error(agent, c.frame, what)
            if isinstance(c, GraspContact):
                if c.dim not in (3, 6):
                    raise SceneError(f"{what}: dim must be 3 (force) or 6 (wrench), got {c.dim}")
                if c.load not in by_name:
                    raise SceneError(f"{what} names load '{c.load}', but the scene has agents {names}")
                if c.load == c.agent:
                    raise SceneError(f"{what}: agent '{c.agent}' cannot grasp itself")
                if c.load_frame not in by_name[c.load].topology.link_names:
                    raise _frame_error(by_name[c.load], c.load_frame, what)
            elif isinstance(c, GroundContact):
                if c.size is not None and (len(c.size) != 2 or not all(s > 0 for s in c.size)):
                    raise SceneError(f"{what}: foot size must be (length, width) > 0, got {c.size}")
            else:
                raise SceneError(f"{what}: unknown contact type {type(c).__name__}")

    # ---- static layout ---------------------------------------------------------------
    def agent(self, name: str) -> Agent:
        for a in self.agents:
            if a.name == name:
                return a
        raise SceneError(f"scene has no agent '{name}' (agents: {[a.name for a in self.agents]})")

    def contact(self, name: str) -> Contact:
        for c in self.contacts:
            if c.name == name:
                return c
        raise SceneError(f"scene has no contact '{name}' (contacts: {[c.name for c in self.contacts]})")

    @functools.cached_property
    def layout(self) -> Layout:
        return _layout(self)

    @property
    def ground_contacts(self) -> tuple[GroundContact, ...]:
        return tuple(c for c in self.contacts if isinstance(c, GroundContact))


class Layout(NamedTuple):
    """Static index bookkeeping of a scene (numpy / Python ints)."""

    nv: int  # total velocity size n
    num_rows: int  # total constraint rows m
    velocity_slices: dict[str, slice]  # agent -> its coordinates in nu
    torque_slices: dict[str, slice]  # actuated agent -> its joints in tau
    contact_slices: dict[str, slice]  # contact -> its rows in f
    actuated: np.ndarray  # (n_a,) indices of actuated coordinates
    unactuated: np.ndarray  # (n_u,) indices of unactuated coordinates
    ground_rows: np.ndarray  # (n_ground, 6) rows of each ground contact's wrench


def _layout(scene: Scene) -> Layout:
    vs, ts, cs = {}, {}, {}
    act, unact = [], []
    off = toff = 0
    for a in scene.agents:
        topo = a.topology
        vs[a.name] = slice(off, off + topo.nv)
        base = list(range(off, off + topo.base_nv))
        joints = list(range(off + topo.base_nv, off + topo.nv))
        if a.actuated:
            unact += base
            act += joints
            ts[a.name] = slice(toff, toff + topo.num_dofs)
            toff += topo.num_dofs
        else:
            unact += base + joints
        off += topo.nv
    row = 0
    for c in scene.contacts:
        cs[c.name] = slice(row, row + c.dim)
        row += c.dim
    ground = np.array(
        [np.arange(cs[c.name].start, cs[c.name].stop) for c in scene.ground_contacts], dtype=np.int32
    ).reshape(-1, 6)
    return Layout(off, row, vs, ts, cs, np.asarray(act, np.int32), np.asarray(unact, np.int32), ground)


class Assembly(NamedTuple):
    """Arrays of the coupled statics at one configuration (shapes for one scene instance).

    Attributes:
        g: (n,) stacked gravity vectors (N, N m).
        Q: (m, n) coupling matrix (contact Jacobians).
        M: (n, n) block-diagonal mass matrix, or None when not requested.
        ground_R: (n_ground, 3, 3) world rotation of each ground contact frame.
    """

    g: jax.Array
    Q: jax.Array
    M: jax.Array | None
    ground_R: jax.Array


def check_inputs(scene: Scene, models: Mapping[str, Model], qs: Mapping[str, jax.Array]) -> None:
    """Raise SceneError when models or configurations do not match the scene's agents."""
    names = [a.name for a in scene.agents]
    for what, given in (("model", models), ("configuration", qs)):
        missing = [n for n in names if n not in given]
        extra = [n for n in given if n not in names]
        if missing or extra:
            raise SceneError(
                f"{what}s given for agents {sorted(given)}; scene agents are {names} (missing {missing}, unknown {extra})"
            )
    for a in scene.agents:
        m = models[a.name]
        if m.topology != a.topology:
            raise SceneError(
                f"agent '{a.name}': model '{m.topology.name}' has a different topology than the scene's ('{a.topology.name}')"
            )
        if np.shape(qs[a.name])[-1:] != (a.topology.nq,):
            raise SceneError(
                f"agent '{a.name}': configuration has shape {np.shape(qs[a.name])}, expected (..., {a.topology.nq})"
            )


def assemble(
    scene: Scene,
    models: Mapping[str, Model],
    qs: Mapping[str, jax.Array],
    *,
    gravity=None,
    mass_matrix: bool = False,
    kinematics: Mapping[str, Kinematics] | None = None,
) -> Assembly:
    """Gravity vector, coupling matrix (and mass matrix) of the scene at configurations ``qs``.

    Args:
        scene: the scene.
        models: {agent name: unbatched Model} (vmap outside for batches).
        qs: {agent name: configuration (nq,)}.
        gravity: (3,) gravity acceleration (m/s^2), default (0, 0, -9.81).
        mass_matrix: also build the block-diagonal mass matrix (reference path).
        kinematics: {agent name: Kinematics at ``qs``} already computed by the caller
            (e.g. an optimizer that also evaluates constraints), reused instead of
            running forward kinematics again.
    """
    check_inputs(scene, models, qs)
    lay = scene.layout
    dtype = jnp.result_type(*[models[a.name].params.mass.dtype for a in scene.agents])
    frames: dict[str, list[str]] = {a.name: [] for a in scene.agents}
    for c in scene.contacts:
        frames[c.agent].append(c.frame)
        if isinstance(c, GraspContact):
            frames[c.load].append(c.load_frame)
    gs, Ms, jac, rot = [], [], {}, {}
    for a in scene.agents:
        model = models[a.name]
        if kinematics is not None and a.name in kinematics:
            kin = kinematics[a.name]
        else:
            kin = forward_kinematics(model, jnp.asarray(qs[a.name], dtype))
        gs.append(gravity_from_kinematics(model, kin, gravity))
        if mass_matrix:
            Ms.append(mass_matrix_from_kinematics(model, kin))
        names = list(dict.fromkeys(frames[a.name]))
        if names:
            J = frame_jacobians(model, kin, names)
            for k, fname in enumerate(names):
                jac[a.name, fname] = J[k]
                rot[a.name, fname] = kin.R[a.topology.link_index(fname)]
    n = lay.nv
    blocks = []
    for c in scene.contacts:
        row = jnp.zeros((c.dim, n), dtype)
        sa = lay.velocity_slices[c.agent]
        # Ground wrench rows are [force; moment] = [linear; angular] Jacobian rows.
        row = row.at[:, sa].set(jac[c.agent, c.frame][: c.dim])
        if isinstance(c, GraspContact):
            sl = lay.velocity_slices[c.load]
            row = row.at[:, sl].add(-jac[c.load, c.load_frame][: c.dim])
        blocks.append(row)
    Q = jnp.concatenate(blocks, 0) if blocks else jnp.zeros((0, n), dtype)
    M = jax.scipy.linalg.block_diag(*Ms) if mass_matrix else None
    ground = scene.ground_contacts
    ground_R = jnp.stack([rot[c.agent, c.frame] for c in ground]) if ground else jnp.zeros((0, 3, 3), dtype)
    return Assembly(jnp.concatenate(gs), Q, M, ground_R)
