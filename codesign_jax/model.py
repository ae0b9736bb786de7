"""Multibody model: a hashable static topology plus an array parameter pytree.

A :class:`Model` is a frozen pytree whose only traced leaves are the arrays in
:class:`Params`; the :class:`Topology` (names, parents, joint types and axes,
visual shape kinds) is static metadata. A batch of designs or humans of one
topology is a ``Model`` whose leaves carry leading batch axes, so ``jax.vmap``
maps over designs, humans and configurations alike.

Configuration and velocity layout (floating base):

* ``q  = [p_world_base (3), quat_world_base (w, x, y, z) (4), s (num_dofs)]``
* ``nu = [v_base (3), omega_base (3), s_dot (num_dofs)]`` in the *mixed*
  representation: the linear velocity of the base origin and the angular
  velocity, both in world coordinates.

A fixed-base model has ``q = s`` and ``nu = s_dot``; its base link sits at
``Params.base_pos`` / ``Params.base_rot``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .errors import ModelError
from .spatial import axis_angle_to_matrix

JOINT_TYPES = ("root", "revolute", "continuous", "prismatic", "fixed")
MOVABLE = ("revolute", "continuous", "prismatic")
SHAPES = ("none", "box", "cylinder", "sphere")


@dataclasses.dataclass(frozen=True)
class Topology:
    """Static structure of a kinematic tree (hashable, never traced).

    Links are stored in topological order: ``parents[i] < i`` and link 0 is the
    base. Entry ``i`` of the joint tuples describes the joint between link ``i``
    and its parent (link 0 has type ``"root"``).

    Attributes:
        name: model name.
        link_names: names of the links, base first.
        parents: parent link index of each link (-1 for the base).
        joint_names: name of the joint above each link ("" for the base).
        joint_types: one of ``JOINT_TYPES`` per link.
        joint_axes: unit joint axis of each link in the joint frame.
        visual_shapes: primitive of each link's visual: none, box, cylinder, sphere.
        floating_base: True for a free-floating base, False for a fixed base.
    """

    name: str
    link_names: tuple[str, ...]
    parents: tuple[int, ...]
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    joint_axes: tuple[tuple[float, float, float], ...]
    visual_shapes: tuple[str, ...]
    floating_base: bool = True

    def __post_init__(self) -> None:
        n = len(self.link_names)
        for field in ("parents", "joint_names", "joint_types", "joint_axes", "visual_shapes"):
            if len(getattr(self, field)) != n:
                raise ModelError(
                    f"topology '{self.name}': {field} has {len(getattr(self, field))} entries, expected {n}"
                )
        if n == 0 or self.parents[0] != -1 or self.joint_types[0] != "root":
            raise ModelError(f"topology '{self.name}': link 0 must be the base (parent -1, joint type 'root')")
        for i in range(1, n):
            if not 0 <= self.parents[i] < i:
                raise ModelError(
                    f"topology '{self.name}': link '{self.link_names[i]}' has parent index {self.parents[i]}; links must be in topological order"
                )
            if self.joint_types[i] not in JOINT_TYPES[1:]:
                raise ModelError(
                    f"topology '{self.name}': joint '{self.joint_names[i]}' has unknown type '{self.joint_types[i]}'"
                )
        for s in self.visual_shapes:
            if s not in SHAPES:
                raise ModelError(f"topology '{self.name}': unknown visual shape '{s}'")
        if len(set(self.link_names)) != n:
            raise ModelError(f"topology '{self.name}': duplicate link names")

    # ---- sizes -----------------------------------------------------------------
    @property
    def num_links(self) -> int:
        return len(self.link_names)

    @functools.cached_property
    def dof_links(self) -> np.ndarray:
        """Link index of each degree of freedom (num_dofs,)."""
        return np.array([i for i, t in enumerate(self.joint_types) if t in MOVABLE], dtype=np.int32)

    @functools.cached_property
    def link_dof(self) -> np.ndarray:
        """Dof index of each link's joint, -1 for fixed joints and the base (num_links,)."""
        out = -np.ones(self.num_links, dtype=np.int32)
        out[self.dof_links] = np.arange(len(self.dof_links))
        return out

    @property
    def num_dofs(self) -> int:
        return int(len(self.dof_links))

    @property
    def dof_names(self) -> tuple[str, ...]:
        return tuple(self.joint_names[i] for i in self.dof_links)

    @property
    def nq(self) -> int:
        """Length of the configuration vector."""
        return self.num_dofs + (7 if self.floating_base else 0)

    @property
    def nv(self) -> int:
        """Length of the velocity vector."""
        return self.num_dofs + (6 if self.floating_base else 0)

    @property
    def base_nv(self) -> int:
        return 6 if self.floating_base else 0

    # ---- tree structure --------------------------------------------------------
    @functools.cached_property
    def ancestors(self) -> np.ndarray:
        """``A[i, j]`` is True when link i is link j or one of its ancestors (L, L)."""
        n = self.num_links
        A = np.zeros((n, n), dtype=bool)
        for j in range(n):
            i = j
            while i >= 0:
                A[i, j] = True
                i = self.parents[i]
        return A

    @functools.cached_property
    def depth(self) -> np.ndarray:
        d = np.zeros(self.num_links, dtype=np.int32)
        for i in range(1, self.num_links):
            d[i] = d[self.parents[i]] + 1
        return d

    @functools.cached_property
    def levels(self) -> tuple[np.ndarray, ...]:
        """Link indices grouped by depth (level 0 is the base)."""
        return tuple(np.nonzero(self.depth == k)[0].astype(np.int32) for k in range(int(self.depth.max()) + 1))

    @functools.cached_property
    def velocity_links(self) -> np.ndarray:
        """Link whose motion each velocity coordinate moves (nv,): the base for base coordinates."""
        return np.concatenate([np.zeros(self.base_nv, dtype=np.int32), self.dof_links])

    @functools.cached_property
    def axes_array(self) -> np.ndarray:
        return np.asarray(self.joint_axes, dtype=np.float64)

    # ---- names -----------------------------------------------------------------
    @functools.cached_property
    def _link_lookup(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.link_names)}

    @functools.cached_property
    def _dof_lookup(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.dof_names)}

    def link_index(self, name: str) -> int:
        """Index of a link or frame by name; raises ModelError naming unknown names."""
        try:
            return self._link_lookup[name]
        except KeyError:
            raise ModelError(f"model '{self.name}' has no link or frame named '{name}'") from None

    def dof_index(self, name: str) -> int:
        """Index of a movable joint in ``s`` by name."""
        try:
            return self._dof_lookup[name]
        except KeyError:
            raise ModelError(f"model '{self.name}' has no movable joint named '{name}'") from None

    def velocity_index(self, name: str) -> int:
        """Index of a movable joint in ``nu`` (base coordinates first)."""
        return self.base_nv + self.dof_index(name)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Params:
    """Array parameters of a model (a pytree); leading axes may be batch axes.

    Shapes are for one model; L = num_links, D = num_dofs. Lengths in metres,
    masses in kg, inertias in kg m^2.

    Attributes:
        joint_pos: (L, 3) joint origin of each link in its parent's frame.
        joint_rot: (L, 3, 3) joint frame orientation in the parent's frame.
        mass: (L,) link masses.
        com: (L, 3) centre of mass in the link frame.
        inertia: (L, 3, 3) rotational inertia about the CoM, link-frame axes.
        visual_size: (L, 3) box (x, y, z) / cylinder (radius, length, 0) / sphere (radius, 0, 0).
        visual_pos: (L, 3) visual origin in the link frame.
        visual_rot: (L, 3, 3) visual orientation in the link frame.
        lower, upper: (D,) joint limits (rad or m; +-inf for continuous joints).
        effort: (D,) torque limits (N m or N); inf where none is given.
        velocity: (D,) velocity limits; inf where none is given.
        base_pos: (3,) base position for fixed-base models.
        base_rot: (3, 3) base orientation for fixed-base models.
    """

    joint_pos: jax.Array
    joint_rot: jax.Array
    mass: jax.Array
    com: jax.Array
    inertia: jax.Array
    visual_size: jax.Array
    visual_pos: jax.Array
    visual_rot: jax.Array
    lower: jax.Array
    upper: jax.Array
    effort: jax.Array
    velocity: jax.Array
    base_pos: jax.Array
    base_rot: jax.Array

    def replace(self, **changes) -> Params:
        return dataclasses.replace(self, **changes)

    def astype(self, dtype) -> Params:
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=dtype), self)


@functools.partial(jax.tree_util.register_dataclass, data_fields=["params"], meta_fields=["topology"])
@dataclasses.dataclass(frozen=True)
class Model:
    """A kinematic tree: static ``topology`` + array ``params``."""

    topology: Topology
    params: Params

    @property
    def name(self) -> str:
        return self.topology.name

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.params.mass.shape[:-1])

    def replace_params(self, **changes) -> Model:
        return Model(self.topology, self.params.replace(**changes))

    def astype(self, dtype) -> Model:
        """The same model with every parameter cast to ``dtype`` (float32 or float64)."""
        return Model(self.topology, self.params.astype(dtype))

    def total_mass(self) -> jax.Array:
        return jnp.sum(self.params.mass, axis=-1)

    def neutral(self, dtype=None) -> jax.Array:
        """Neutral configuration: base at the origin, identity orientation, joints at 0."""
        dtype = dtype or self.params.mass.dtype
        q = jnp.zeros(self.topology.nq, dtype=dtype)
        if self.topology.floating_base:
            q = q.at[3].set(1.0)
        return q

    def check_configuration(self, q) -> None:
        """Raise ModelError when ``q`` does not have the model's configuration size."""
        nq = self.topology.nq
        if np.shape(q)[-1:] != (nq,):
            raise ModelError(
                f"model '{self.name}': configuration has shape {np.shape(q)}, expected (..., {nq}) = 7 base + {self.topology.num_dofs} joints"
                if self.topology.floating_base
                else f"model '{self.name}': configuration has shape {np.shape(q)}, expected (..., {nq})"
            )


def make_params(
    num_links: int,
    num_dofs: int,
    *,
    dtype=None,
    **arrays,
) -> Params:
    """Params with defaults (identity rotations, zeros, infinite limits) and given arrays.

    ``dtype`` defaults to JAX's default float: float64 when x64 is enabled, else float32.
    """
    dtype = dtype or jax.dtypes.canonicalize_dtype(np.float64)
    L, D = num_links, num_dofs
    eye = np.broadcast_to(np.eye(3), (L, 3, 3)).copy()
    defaults = dict(
        joint_pos=np.zeros((L, 3)),
        joint_rot=eye,
        mass=np.zeros(L),
        com=np.zeros((L, 3)),
        inertia=np.zeros((L, 3, 3)),
        visual_size=np.zeros((L, 3)),
        visual_pos=np.zeros((L, 3)),
        visual_rot=eye.copy(),
        lower=np.full(D, -np.inf),
        upper=np.full(D, np.inf),
        effort=np.full(D, np.inf),
        velocity=np.full(D, np.inf),
        base_pos=np.zeros(3),
        base_rot=np.eye(3),
    )
    unknown = set(arrays) - set(defaults)
    if unknown:
        raise ModelError(f"unknown parameter arrays: {sorted(unknown)}")
    defaults.update(arrays)
    return Params(**{k: jnp.asarray(np.asarray(v, dtype=float), dtype=dtype) for k, v in defaults.items()})


def stack_models(models: Sequence[Model]) -> Model:
    """Stack models of one topology into one batched model (leading axis = model).

    Raises:
        ValueError: when the models' topologies differ (named in the message).
    """
    if not models:
        raise ModelError("stack_models needs at least one model")
    topo = models[0].topology
    for m in models[1:]:
        if m.topology != topo:
            diff = [
                f.name for f in dataclasses.fields(Topology) if getattr(m.topology, f.name) != getattr(topo, f.name)
            ]
            raise ModelError(f"cannot stack model '{m.name}' with '{topo.name}': topologies differ in {diff}")
    params = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[m.params for m in models])
    return Model(topo, params)


def index_model(model: Model, i) -> Model:
    """Model ``i`` of a batched model."""
    return Model(model.topology, jax.tree_util.tree_map(lambda x: x[i], model.params))


def reduce_model(model: Model, joints: Sequence[str], locked: dict[str, float] | None = None) -> Model:
    """Keep only ``joints`` movable; lock every other movable joint at a value.

    Locked joints become fixed joints whose origin includes the locked motion,
    so kinematics at the locked value are unchanged.

    Args:
        model: an unbatched model.
        joints: names of the joints that stay movable (any order; the model's
            joint order is kept).
        locked: values (rad or m) of locked joints; default 0.

    Raises:
        ModelError: a name in ``joints`` or ``locked`` is not a movable joint.
    """
    topo, p = model.topology, model.params
    locked = dict(locked or {})
    movable = set(topo.dof_names)
    unknown = [j for j in list(joints) + list(locked) if j not in movable]
    if unknown:
        raise ModelError(
            f"model '{topo.name}': joint list names joints it does not have (or that are fixed): {unknown}"
        )
    both = set(joints) & set(locked)
    if both:
        raise ModelError(f"model '{topo.name}': joints both kept and locked: {sorted(both)}")
    keep = set(joints)
    types = list(topo.joint_types)
    axes = list(topo.joint_axes)
    joint_pos = np.array(p.joint_pos, dtype=float)
    joint_rot = np.array(p.joint_rot, dtype=float)
    keep_dofs = []
    for d, link in enumerate(topo.dof_links):
        name = topo.joint_names[link]
        if name in keep:
            keep_dofs.append(d)
            continue
        value = float(locked.get(name, 0.0))
        axis = topo.axes_array[link]
        if types[link] == "prismatic":
            joint_pos[link] = joint_pos[link] + joint_rot[link] @ (axis * value)
        else:
            joint_rot[link] = joint_rot[link] @ np.asarray(axis_angle_to_matrix(jnp.asarray(axis), jnp.asarray(value)))
        types[link] = "fixed"
        # Fixed joints carry the axis read_urdf gives them, so that a reduced model
        # written to URDF and read back has the same (stackable) topology.
        axes[link] = (1.0, 0.0, 0.0)
    new_topo = dataclasses.replace(topo, joint_types=tuple(types), joint_axes=tuple(axes))
    keep_dofs = np.asarray(keep_dofs, dtype=np.int32)
    dtype = p.mass.dtype
    new_params = p.replace(
        joint_pos=jnp.asarray(joint_pos, dtype),
        joint_rot=jnp.asarray(joint_rot, dtype),
        lower=p.lower[keep_dofs],
        upper=p.upper[keep_dofs],
        effort=p.effort[keep_dofs],
        velocity=p.velocity[keep_dofs],
    )
    return Model(new_topo, new_params)


def add_frame(model: Model, name: str, parent: str, xyz=(0.0, 0.0, 0.0), rot=None) -> Model:
    """Append a massless frame rigidly attached to link ``parent``."""
    topo, p = model.topology, model.params
    if name in topo.link_names:
        raise ModelError(f"model '{topo.name}' already has a link or frame named '{name}'")
    parent_index = topo.link_index(parent)
    new_topo = dataclasses.replace(
        topo,
        link_names=topo.link_names + (name,),
        parents=topo.parents + (parent_index,),
        joint_names=topo.joint_names + (f"{name}_fixed_joint",),
        joint_types=topo.joint_types + ("fixed",),
        joint_axes=topo.joint_axes + ((1.0, 0.0, 0.0),),
        visual_shapes=topo.visual_shapes + ("none",),
    )
    dtype = p.mass.dtype
    rot = np.eye(3) if rot is None else np.asarray(rot, dtype=float)

    def app(x, v):
        return jnp.concatenate([x, jnp.asarray(v, dtype)[None]], axis=0)

    new_params = p.replace(
        joint_pos=app(p.joint_pos, xyz),
        joint_rot=app(p.joint_rot, rot),
        mass=app(p.mass, 0.0),
        com=app(p.com, np.zeros(3)),
        inertia=app(p.inertia, np.zeros((3, 3))),
        visual_size=app(p.visual_size, np.zeros(3)),
        visual_pos=app(p.visual_pos, np.zeros(3)),
        visual_rot=app(p.visual_rot, np.eye(3)),
    )
    return Model(new_topo, new_params)


def configuration(
    model: Model, base_pos=None, base_quat=None, joints: dict[str, float] | None = None, dtype=None
) -> jax.Array:
    """Build ``q`` from a base pose and a {joint name: value} dict (others 0)."""
    topo = model.topology
    q = np.array(model.neutral(dtype), dtype=float)
    off = 7 if topo.floating_base else 0
    if topo.floating_base:
        if base_pos is not None:
            q[:3] = base_pos
        if base_quat is not None:
            q[3:7] = base_quat
    for name, value in (joints or {}).items():
        q[off + topo.dof_index(name)] = value
    return jnp.asarray(q, dtype=dtype or model.params.mass.dtype)
