"""Design spaces: named groups of links whose lengths (and densities) a design vector sets.

A design vector ``pi`` holds one length multiplier per group, then (when the
space has densities) one density multiplier per group. Applying it to the
nominal model (the paper's eq. 1):

* each scaled link is a solid box, cylinder or sphere of uniform density
  ``rho = rho_0 * density_multiplier`` (``rho_0`` = nominal mass / nominal volume);
* its principal length (box z, cylinder length, sphere diameter, along the
  visual's z axis ``u``) is multiplied by the length multiplier;
* mass, inertia and CoM (the shape's centre) follow from shape and density;
* the end of the shape nearer to the link's own joint stays in place and every
  child joint keeps its offset to the far end, so child joint origins move by
  the full length change along ``u``; a link whose joint sits at the shape's
  centre (e.g. a pelvis) stretches symmetrically, and its children follow the
  end on their side (children at the centre stay).

``DesignSpace.apply`` is a pure JAX function of the design vector: ``jit``,
``vmap`` over candidates and ``grad`` all apply.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from . import shapes
from .errors import DesignError
from .model import Model, Params


@dataclasses.dataclass(frozen=True)
class DesignGroup:
    """One design parameter: links that share a length multiplier (e.g. left/right)."""

    name: str
    links: tuple[str, ...]
    lower: float = 0.6
    upper: float = 1.8
    default: float = 1.0


def _scaled_links(topo, groups, anchors) -> tuple[list[int], list[int]]:
    """(scaled link indices, the group of each) of a design space's groups, each link checked: known,
    in one group only, a box, cylinder or sphere; anchors only for scaled links."""
    scaled, group_of, seen = [], [], {}
    for gi, g in enumerate(groups):
        if not g.links:
            raise DesignError(f"design parameter '{g.name}' names no links")
        for ln in g.links:
            if ln not in topo.link_names:
                raise DesignError(f"design parameter '{g.name}': model '{topo.name}' has no link '{ln}'")
            if ln in seen:
                raise DesignError(f"link '{ln}' is in both '{seen[ln]}' and '{g.name}'")
            seen[ln] = g.name
            i = topo.link_index(ln)
            if topo.visual_shapes[i] not in ("box", "cylinder", "sphere"):
                raise DesignError(
                    f"design parameter '{g.name}': link '{ln}' has visual '{topo.visual_shapes[i]}', but only box, cylinder or sphere links can be scaled"
                )
            scaled.append(i)
            group_of.append(gi)
    unknown_anchor = set(anchors) - set(seen)
    if unknown_anchor:
        raise DesignError(f"anchors given for links that are not scaled: {sorted(unknown_anchor)}")
    return scaled, group_of


def _anchoring(topo, scaled, u, p, anchors):
    """Where each point of a scaled link moves per unit length change (``shift = coeff * delta * u``):
    the sign of the far end per scaled link (0: stretched symmetrically about its centre), and the
    child joints that move with it as (child links, owning scaled link, coefficient) arrays."""
    center_t = np.einsum("sk,sk->s", u, np.stack([p["visual_pos"][i] for i in scaled]))
    sigma = np.zeros(len(scaled))
    for k, i in enumerate(scaled):
        mode = anchors.get(topo.link_names[i], "auto")
        if mode not in ("auto", "start", "center"):
            raise DesignError(f"anchor of link '{topo.link_names[i]}' must be 'start' or 'center', got '{mode}'")
        at_center = abs(center_t[k]) < 1e-9
        if mode == "center" or (mode == "auto" and at_center):
            sigma[k] = 0.0
        else:
            sigma[k] = 1.0 if center_t[k] > 0 else -1.0
    child_link, child_owner, child_coeff = [], [], []
    for k, i in enumerate(scaled):
        for c in range(topo.num_links):
            if topo.parents[c] != i:
                continue
            if sigma[k] != 0.0:
                # Anchored at the start: every child keeps its offset to the far end.
                coeff = sigma[k]
            else:
                # Symmetric stretch: children follow the end on their side; centred ones stay.
                t = float(u[k] @ p["joint_pos"][c]) - center_t[k]
                coeff = 0.0 if abs(t) < 1e-9 else np.sign(t) / 2.0
            child_link.append(c)
            child_owner.append(k)
            child_coeff.append(coeff)
    children = (
        np.asarray(child_link, dtype=np.int32),
        np.asarray(child_owner, dtype=np.int32),
        np.asarray(child_coeff),
    )
    return sigma, children


class DesignSpace:
    """Length (and optionally density) multipliers over groups of links of a nominal model.

    Args:
        model: the nominal (multiplier 1) unbatched model.
        groups: the design groups, in design-vector order.
        densities: add one density multiplier per group after the lengths.
        density_bounds: (low, high) bounds of density multipliers.
        anchors: per link, ``"start"`` (the end nearer the joint stays) or
            ``"center"`` (stretch symmetrically); default: chosen from geometry.

    Raises:
        DesignError: unknown link names, a link in two groups, a scaled link
            whose visual is not a box/cylinder/sphere or has no volume, bad bounds.
    """

    def __init__(
        self,
        model: Model,
        groups: Sequence[DesignGroup],
        *,
        densities: bool = False,
        density_bounds: tuple[float, float] = (0.5, 2.0),
        anchors: Mapping[str, str] | None = None,
    ) -> None:
        if model.batch_shape:
            raise DesignError("a design space is built on one unbatched nominal model")
        if not groups:
            raise DesignError("a design space needs at least one group")
        topo = model.topology
        self.model = model
        self.groups = tuple(groups)
        self.densities = bool(densities)
        anchors = dict(anchors or {})
        names = [g.name for g in self.groups]
        if len(set(names)) != len(names):
            raise DesignError(f"duplicate design parameter names: {names}")
        for g in self.groups:
            if not (0 < g.lower <= g.default <= g.upper):
                raise DesignError(
                    f"design parameter '{g.name}': bounds must satisfy 0 < lower <= default <= upper, got lower={g.lower}, default={g.default}, upper={g.upper}"
                )
        lo, hi = density_bounds
        if not 0 < lo <= 1.0 <= hi:
            raise DesignError(f"density bounds must satisfy 0 < low <= 1 <= high, got {density_bounds}")
        self.density_bounds = (float(lo), float(hi))

        p = {k: np.asarray(v, dtype=float) for k, v in vars(model.params).items()}
        scaled, group_of = _scaled_links(topo, self.groups, anchors)
        self._scaled = np.asarray(scaled, dtype=np.int32)
        self._group_of = np.asarray(group_of, dtype=np.int32)
        self._shape = tuple(topo.visual_shapes[i] for i in scaled)

        u = np.stack([p["visual_rot"][i][:, 2] for i in scaled])  # principal axis in the link frame
        length0 = np.array(
            [float(shapes.principal_length(s, jnp.asarray(p["visual_size"][i]))) for s, i in zip(self._shape, scaled)]
        )
        vol0 = np.array(
            [float(shapes.volume(s, jnp.asarray(p["visual_size"][i]))) for s, i in zip(self._shape, scaled)]
        )
        if np.any(vol0 <= 0):
            bad = [topo.link_names[i] for i, v in zip(scaled, vol0) if v <= 0]
            raise DesignError(f"scaled links with zero-volume visuals: {bad}")
        self._rho0 = np.array([p["mass"][i] for i in scaled]) / vol0
        self._u, self._length0 = u, length0
        sigma, children = _anchoring(topo, scaled, u, p, anchors)
        self._center_coeff = sigma / 2.0
        self._child_link, self._child_owner, self._child_coeff = children

    # ---- the design vector -----------------------------------------------------
    @property
    def num_groups(self) -> int:
        return len(self.groups)

    @property
    def size(self) -> int:
        """Length of the design vector."""
        return self.num_groups * (2 if self.densities else 1)

    @property
    def names(self) -> tuple[str, ...]:
        lengths = tuple(g.name for g in self.groups)
        return lengths + tuple(f"{n}_density" for n in lengths) if self.densities else lengths

    @property
    def lower(self) -> np.ndarray:
        lo = [g.lower for g in self.groups]
        return np.asarray(lo + [self.density_bounds[0]] * self.num_groups if self.densities else lo)

    @property
    def upper(self) -> np.ndarray:
        hi = [g.upper for g in self.groups]
        return np.asarray(hi + [self.density_bounds[1]] * self.num_groups if self.densities else hi)

    @property
    def default(self) -> np.ndarray:
        d = [g.default for g in self.groups]
        return np.asarray(d + [1.0] * self.num_groups if self.densities else d)

    def with_bounds(self, lower: float | Sequence[float], upper: float | Sequence[float]) -> DesignSpace:
        """The same space with other length-multiplier bounds."""
        lo = np.broadcast_to(np.asarray(lower, float), (self.num_groups,))
        hi = np.broadcast_to(np.asarray(upper, float), (self.num_groups,))
        groups = []
        for g, a, b in zip(self.groups, lo, hi):
            if not 0 < a <= b:
                raise DesignError(
                    f"design parameter '{g.name}': bounds must satisfy 0 < lower <= upper, got [{a}, {b}]"
                )
            groups.append(
                dataclasses.replace(g, lower=float(a), upper=float(b), default=float(np.clip(g.default, a, b)))
            )
        new = object.__new__(DesignSpace)
        new.__dict__.update(self.__dict__)
        new.groups = tuple(groups)
        return new

    def vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """A design vector from {name: value} (others at their defaults)."""
        out = self.default.copy()
        index = {n: i for i, n in enumerate(self.names)}
        for k, v in (values or {}).items():
            if k not in index:
                raise DesignError(f"unknown design parameter '{k}' (known: {', '.join(self.names)})")
            out[index[k]] = v
        return out

    def validate(self, pi, check_bounds: bool = True) -> np.ndarray:
        """Host-side check of concrete design vectors (..., size); returns them as float arrays.

        Raises:
            DesignError: wrong length, non-finite or non-positive entries, or
                (with ``check_bounds``) entries outside the bounds, naming the parameter.
        """
        arr = np.asarray(pi, dtype=float)
        if arr.shape[-1:] != (self.size,):
            raise DesignError(
                f"design vector has shape {arr.shape}, expected (..., {self.size}) for parameters {self.names}"
            )
        flat = arr.reshape(-1, self.size)
        for j, name in enumerate(self.names):
            col = flat[:, j]
            if not np.all(np.isfinite(col)) or np.any(col <= 0):
                raise DesignError(
                    f"design parameter '{name}' must be positive and finite, got {col[~(np.isfinite(col) & (col > 0))][:3]}"
                )
            if check_bounds and (np.any(col < self.lower[j] - 1e-12) or np.any(col > self.upper[j] + 1e-12)):
                raise DesignError(
                    f"design parameter '{name}' outside its bounds [{self.lower[j]}, {self.upper[j]}]: {col[(col < self.lower[j]) | (col > self.upper[j])][:3]}"
                )
        return arr

    # ---- applying a design -----------------------------------------------------
    def apply(self, pi: jax.Array) -> Params:
        """Model parameters of design ``pi`` (size,): pure, jit/vmap/grad-able."""
        p = self.model.params
        dtype = p.mass.dtype
        pi = jnp.asarray(pi, dtype)
        lm = pi[self._group_of]
        dm = pi[self.num_groups + self._group_of] if self.densities else jnp.ones_like(lm)
        sl = self._scaled
        size0 = p.visual_size[sl]
        u = jnp.asarray(self._u, dtype)
        delta = (lm - 1.0) * jnp.asarray(self._length0, dtype)

        sizes, masses, inert = [], [], []
        for k, shape in enumerate(self._shape):
            size = shapes.stretch(shape, size0[k], lm[k])
            mass = jnp.asarray(self._rho0[k], dtype) * dm[k] * shapes.volume(shape, size)
            sizes.append(size)
            masses.append(mass)
            inert.append(shapes.inertia_diagonal(shape, size, mass))
        size = jnp.stack(sizes)
        mass = jnp.stack(masses)
        Rv = p.visual_rot[sl]
        inertia = jnp.einsum("sij,sj,skj->sik", Rv, jnp.stack(inert), Rv)
        vpos = p.visual_pos[sl] + (jnp.asarray(self._center_coeff, dtype) * delta)[:, None] * u
        jpos = p.joint_pos
        if len(self._child_link):
            shift = (jnp.asarray(self._child_coeff, dtype) * delta[self._child_owner])[:, None] * u[self._child_owner]
            jpos = jpos.at[self._child_link].add(shift)
        return p.replace(
            visual_size=p.visual_size.at[sl].set(size),
            visual_pos=p.visual_pos.at[sl].set(vpos),
            com=p.com.at[sl].set(vpos),
            mass=p.mass.at[sl].set(mass),
            inertia=p.inertia.at[sl].set(inertia),
            joint_pos=jpos,
        )

    def apply_model(self, pi) -> Model:
        """The model of design ``pi``; a batch ``(..., size)`` gives a batched model."""
        pi = jnp.asarray(pi, self.model.params.mass.dtype)
        if pi.ndim == 1:
            return Model(self.model.topology, self.apply(pi))
        flat = pi.reshape(-1, self.size)
        params = jax.vmap(self.apply)(flat)
        params = jax.tree_util.tree_map(lambda x: x.reshape(pi.shape[:-1] + x.shape[1:]), params)
        return Model(self.model.topology, params)

    def multipliers_between(self, other: Model) -> np.ndarray:
        """Length multipliers that take the nominal model's visuals to those of ``other``.

        Reads each group's principal-length ratio from the first link of the group
        (e.g. to express the paper's design C relative to its original robot).
        """
        out = []
        for g in self.groups:
            i0 = self.model.topology.link_index(g.links[0])
            i1 = other.topology.link_index(g.links[0])
            shape = self.model.topology.visual_shapes[i0]
            l0 = shapes.principal_length(shape, jnp.asarray(self.model.params.visual_size[i0]))
            l1 = shapes.principal_length(shape, jnp.asarray(other.params.visual_size[i1]))
            out.append(float(l1 / l0))
        return np.asarray(out)
