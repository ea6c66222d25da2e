"""Self-collision avoidance: velocity dampers on the distances between pairs of collision geometries.

Distances, witness points and normals come from coal (hpp-fcl) through Pinocchio's ``GeometryModel`` (the
robot model's ``collision_model``): coal is Pinocchio's own dependency, so the task needs nothing beyond the
core's Pinocchio model and stays in sync with its kinematics. Points and normals are in the base (world) frame
[m]; the rows are on the joint velocity ``qdot`` [rad/s] and bound the rate of change of a distance [m/s].
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from taskctl.model import RobotModel, support_columns
from taskctl.task import Constraint, Rows, State
from tasks._arrays import frozen

_NO_PAIR = frozen(np.empty(0, dtype=np.int64))
"""No pair index (read-only)."""
_NONE_FOUND = frozen(np.empty((0, 10)))
"""No pair's coal results (read-only; see :meth:`SelfCollisionAvoidance._query`)."""


@dataclass(eq=False)
class SelfCollisionAvoidance(Constraint):
    """Keep pairs of collision geometries at least ``security_distance`` apart (an inequality task).

    For a pair at distance ``d`` with witness points ``p_a``, ``p_b`` and unit normal ``n`` (from ``p_b`` to
    ``p_a``, so that ``ḋ = nᵀ(ṗ_a − ṗ_b)``), one row while ``d < d_i``::

        nᵀ (J_a(p_a) − J_b(p_b)) qdot ≥ −ξ (d − d_s)/(d_i − d_s)

    (the velocity damper: approach at ``ξ`` [m/s] at the influence distance ``d_i``, slowing to 0 at the
    security distance ``d_s``, and separation at up to ``ξ·(d_s − d)/(d_i − d_s)`` below it). Rows: one per
    pair closer than ``d_i``, nearest first (none when every pair is farther); ``upper`` is +inf.
    ``activation`` ``a`` is the raised cosine of ``(d_i − d)/(d_i − d_s)``: 0 at ``d_i``, 1 at ``d_s`` and
    below, so a solver that blends rows by activation (iCAT) takes them in without a jump. ``reference`` is
    ``max(lower, 0)``: 0 in the influence band (stop approaching), the push-back rate below ``d_s``.

    Smooth entry: a row that appeared with the bound ``−ξ`` while the pair approaches faster than ``ξ``
    would cut the approach at once, a step in ``qdot`` in every solver that holds the bound (HQP, the
    pose followers). So the bound is relaxed near ``d_i``, with the entry speed ``v_e ≥ ξ`` and the plain
    distance ``d_p`` in ``[d_s, d_i)``::

        lower = −ξ (d − d_s)/(d_i − d_s) − (v_e − ξ)·sin²(π/2 · max(d − d_p, 0)/(d_i − d_p))

    It is ``−v_e`` at ``d_i`` (a pair approaching slower than ``v_e`` enters with an inactive row), rises
    continuously (C¹ in ``d``) as the pair closes in, and is the plain damper at and below ``d_p``, so the
    last part of the approach to ``d_s`` is as before (with ``d_p = d_s`` and ``v_e`` = 1 m/s, the servos'
    lag of the simulated Baxter carried the arm 1.6 mm inside ``d_s``). As ``sin² y ≤ y``, one tick ``dt``
    on the bound cannot carry a pair past ``d_s`` (to first order) while
    ``ξ·dt/(d_i − d_s) + (π/2)(v_e − ξ)·dt/(d_i − d_p) ≤ 1`` (the defaults at 100 Hz: ``v_e`` up to
    2 m/s). ``v_e = ξ`` gives the plain damper everywhere (the hard entry). ``activation`` (iCAT's blend)
    is not changed by this.

    A broad phase skips pairs whose bounding spheres (of each shape's local AABB) are ``d_i`` or more apart;
    the others go to coal's exact distance (negative: penetration depth), unless the joints have moved too
    little since coal last measured the pair for it to be within ``d_i`` now (revolute joints: see
    ``_SeenDistances``, in the broad phase's compiled pass; the rows are the same either way). A non-finite
    distance or witness point is a ``ValueError`` from :meth:`rows`, i.e. a failed solve.

    Args:
        model: the robot; its ``collision_model`` supplies the geometry (and, with ``pairs=None``, the pairs:
            its ``collisionPairs``). The task serves this model only.
        pairs: pairs of names, each a geometry object's name or a frame (link) name standing for every
            geometry attached to it; a pair expands to every geometry pair of its two sides. Pairs whose
            geometries move with the same joint (their distance cannot change) are dropped.
        security_distance: ``d_s`` [m], ≥ 0.
        influence_distance: ``d_i`` [m], above ``d_s``.
        approach_speed: ``ξ`` [m/s], positive. The default keeps the simulated Baxter (position servos)
            outside ``d_s`` on the ``self-collision`` benchmark: the faster the approach, the deeper the
            servos' lag carries the arm past the commanded stop (0.3 m/s: 9.93 mm of the 10; 0.8: 7.2 mm).
        entry_speed: ``v_e`` [m/s], at least ``approach_speed``: the approach speed the bound admits at
            ``d_i`` (see above). The default is above the gripper speeds of the benchmarks (up to about
            0.65 m/s) and within the one-tick limit.
        plain_distance: ``d_p`` [m] in ``[d_s, d_i)``, below which the bound is the plain damper; None
            (default): a quarter into the band, ``d_s + (d_i − d_s)/4`` (20 mm with the default distances,
            which keep ``d_s`` on ``self-collision`` in physics).

    Raises:
        ValueError: on bad distances, a model without collision geometry, or no pair left;
        KeyError: on a name that is neither a geometry nor a frame with geometry.
    """

    model: RobotModel
    pairs: Sequence[tuple[str, str]] | None = None
    security_distance: float = 0.01
    influence_distance: float = 0.05
    approach_speed: float = 0.15
    entry_speed: float = 0.8
    plain_distance: float | None = None
    _geometry: pin.GeometryModel = field(init=False, repr=False)
    _data: pin.GeometryData = field(init=False, repr=False)
    _broad: _BroadPhase = field(init=False, repr=False)
    _no_rows: Rows = field(init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        d_s, d_i, xi = self.security_distance, self.influence_distance, self.approach_speed
        if not (np.isfinite(d_s) and np.isfinite(d_i) and 0.0 <= d_s < d_i):
            raise ValueError(f"need 0 <= security_distance < influence_distance, got {d_s}, {d_i}")
        if not (np.isfinite(xi) and xi > 0.0):
            raise ValueError(f"approach_speed must be positive and finite, got {xi}")
        if not (np.isfinite(self.entry_speed) and self.entry_speed >= xi):
            raise ValueError(f"entry_speed must be finite and >= approach_speed {xi}, got {self.entry_speed}")
        if self.plain_distance is None:
            self.plain_distance = d_s + 0.25 * (d_i - d_s)
        if not (np.isfinite(self.plain_distance) and d_s <= self.plain_distance < d_i):
            raise ValueError(f"need security <= plain < influence distance, got plain {self.plain_distance}")
        source = self.model.collision_model
        if source is None:
            raise ValueError(f"{self.model.name} has no collision_model")
        index = _pair_indices(self.model.model, source, self.pairs)
        if not index:
            raise ValueError(f"no pair of {self.name} can move relative to each other in {self.model.name}")
        self._geometry = pin.GeometryModel()
        for obj in source.geometryObjects:
            self._geometry.addGeometryObject(obj)
        for a, b in index:
            self._geometry.addCollisionPair(pin.CollisionPair(a, b))
        self._data = pin.GeometryData(self._geometry)
        with warnings.catch_warnings():  # (deprecated in coal, but Pinocchio's GeometryData turns it on)
            warnings.simplefilter("ignore", DeprecationWarning)
            for request in self._data.distanceRequests:
                request.enable_cached_gjk_guess = False  # rows: a pure function of the state
        laid_out = np.array([(p.first, p.second) for p in self._geometry.collisionPairs])
        self._broad = _BroadPhase(self.model.model, self._geometry, laid_out)
        empty, n = frozen(np.empty(0)), self.model.nq
        self._no_rows = Rows(frozen(np.empty((0, n))), empty, frozen(np.empty(0)), empty, empty)
        """The rows when no pair is near (read-only)."""

    @property
    def pair_names(self) -> tuple[tuple[str, str], ...]:
        """The geometry pairs checked, by geometry object name."""
        objects = self._geometry.geometryObjects
        return tuple((objects[p.first].name, objects[p.second].name) for p in self._geometry.collisionPairs)

    def rows(self, state: State) -> Rows:
        """One velocity-damper row per pair closer than ``d_i`` (see the class docstring)."""
        candidates, found = self._query(state, self.influence_distance)
        if candidates.size == 0:
            return self._no_rows
        J = self.model.joint_jacobians
        joints, support = self._broad.pair_joints, self._broad.support
        gains = (self.security_distance, self.influence_distance, self.approach_speed)
        entry = (self.entry_speed, self.plain_distance)
        A, lower, upper, activation, reference = _damper_rows(
            J, joints, support, candidates, found, *gains, *entry
        )
        if lower.size == 0:
            return self._no_rows
        return Rows(A, lower, upper, activation, reference, jacobian=A)

    def bound(self, d: float) -> float:
        """The lower bound [m/s] of a pair's row at distance ``d`` [m] (the relaxed damper, see above; a row
        exists only below ``d_i``)."""
        d_s, d_i, xi = self.security_distance, self.influence_distance, self.approach_speed
        return float(_bound(float(d), d_s, d_i, xi, self.entry_speed, self.plain_distance))

    def distances(
        self, state: State, below: float = np.inf
    ) -> tuple[tuple[tuple[str, str], ...], np.ndarray]:
        """The pairs (by geometry name) whose distance is below ``below`` [m], and those distances [m],
        nearest first (``below=inf``: every pair). Raises ``ValueError`` like :meth:`rows`."""
        near, d, *_ = self.nearest(state, below)
        names = self.pair_names
        return tuple(names[k] for k in near), d

    def nearest(self, state: State, below: float) -> tuple[np.ndarray, ...]:
        """The pairs closer than ``below`` [m], nearest first: their indices in :attr:`pair_names`, distances
        (k,) [m], coal normals (unit, from a to b; k×3) and witness points on a and on b (k×3 each, base
        frame [m]). Raises ``ValueError`` like :meth:`rows`."""
        candidates, found = self._query(state, below)
        order = np.argsort(found[:, 0])
        near = found[order]
        return candidates[order], near[:, 0], near[:, 1:4], near[:, 4:7], near[:, 7:]

    def _query(self, state: State, below: float) -> tuple[np.ndarray, np.ndarray]:
        """The pairs (k,) closer than ``below`` [m] and coal's results for them (k×10, a row per pair:
        distance, normal, witness points on a and on b), in the broad phase's order; ``ValueError`` on a
        foreign model or anything non-finite."""
        model = state.model
        if model is not self.model:
            raise ValueError(f"{self.name} serves {self.model.name}, not the model of this state")
        q = model.update(state.q)
        try:
            candidates = self._broad.candidates(q, model.data, below)
        except ValueError as exc:
            raise ValueError(f"{self.name}: {exc}") from None
        if candidates.size == 0:
            return _NO_PAIR, _NONE_FOUND
        seen = self._broad.seen
        geometry, data = self._geometry, self._data
        pin.updateGeometryPlacements(model.model, model.data, geometry, data)
        pairs, distances, normals, on_a, on_b = [], [], [], [], []
        for pair in candidates.tolist():
            result = pin.computeDistance(geometry, data, pair)
            if seen is not None:
                seen.record(pair, q, result.min_distance)
            if result.min_distance >= below:  # (a candidate of the broad phase only; NaN is kept)
                continue
            pairs.append(pair)
            distances.append(result.min_distance)
            normals.append(result.normal)
            on_a.append(result.getNearestPoint1())
            on_b.append(result.getNearestPoint2())
        found = np.empty((len(pairs), 10))  # per pair: d, normal, p_a, p_b
        candidates = np.array(pairs, dtype=np.int64)
        if pairs:
            found[:, 0], found[:, 1:4], found[:, 4:7], found[:, 7:] = distances, normals, on_a, on_b
            if not math.isfinite(found.sum()):
                bad = candidates[~np.isfinite(found.sum(axis=1))]
                names = [self.pair_names[j] for j in bad]
                raise ValueError(f"{self.name}: non-finite distance for pairs {names}")
        return candidates, found


class _BroadPhase:
    """Bounds from below on each pair's distance: each geometry is enclosed in its local AABB (a box in its
    own frame) and in that box's circumscribed sphere; a pair is at least as far apart as either box from the
    other's sphere, and as the two boxes along any of their face normals."""

    def __init__(self, model: pin.Model, geometry: pin.GeometryModel, pairs: np.ndarray) -> None:
        objects = geometry.geometryObjects
        joints = np.array([obj.parentJoint for obj in objects])
        self.boxes = np.zeros((len(objects), 4, 4))
        """Per geometry, its AABB in its joint's frame: ``[R | centre]`` (3×4), ``[half extents, radius]``."""
        for g, obj in enumerate(objects):
            shape = obj.geometry
            shape.computeLocalAABB()
            aabb = shape.aabb_local
            half = 0.5 * (np.asarray(aabb.max_, dtype=float) - np.asarray(aabb.min_, dtype=float))
            centre = 0.5 * (np.asarray(aabb.max_, dtype=float) + np.asarray(aabb.min_, dtype=float))
            self.boxes[g, :3, :3] = obj.placement.rotation
            self.boxes[g, :3, 3] = obj.placement.act(centre)
            self.boxes[g, 3] = (*half, np.linalg.norm(half))
        self._joints = np.unique(joints[joints > 0])
        """The moving joints (Pinocchio ids) that carry geometry; slot 0 of the placements is the base."""
        self._slots = list(enumerate(self._joints.tolist(), start=1))
        self._slot = np.searchsorted(self._joints, joints) + 1
        self._slot[joints == 0] = 0
        self.pairs = pairs
        """Per pair, its geometries a and b (indices of the geometry objects)."""
        self.pair_joints = joints[pairs]
        """Per pair, the Pinocchio ids of the joints moving geometries a and b."""
        self.support = np.array([support_columns(model, j) for j in range(model.njoints)], dtype=float)
        """Per joint, 1 in the velocity columns of the joints that move it (its support), else 0."""
        self._placements = np.zeros((self._joints.size + 1, 3, 4))
        self._placements[0, :, :3] = np.eye(3)
        self._world = np.zeros((len(objects), 3, 4))
        self._found = np.empty(pairs.shape[0], dtype=np.int64)
        self.chain = _RevoluteChain.of(model, self._joints)
        """The joints' kinematics for the compiled forward kinematics, or None (a joint it does not model)."""
        self.seen = None if self.chain is None else _SeenDistances.of(model, geometry, self)
        """For a revolute chain, each pair's last distance from coal (its user records them), or None."""

    def candidates(self, q: np.ndarray, data: pin.Data, below: float) -> np.ndarray:
        """Indices of the pairs whose bound is below ``below`` [m] at ``q`` [rad] and, for a revolute chain,
        that :attr:`seen` does not prove still that far (joint placements, bounds and that proof in one
        compiled pass; for other joints the placements come from ``data``, updated at ``q``)."""
        placements, chain, seen, found = self._placements, self.chain, self.seen, self._found
        boxes = (placements, self._slot, self.boxes, self.pairs, below, self._world, found)
        if chain is not None:
            record = (seen.q, seen.distance, seen.reach, below + seen.MARGIN)
            count = _chain_candidates(q, *chain, *boxes, *record)
        else:  # (about a microsecond a joint: Pinocchio's placements one by one)
            oMi = data.oMi
            for i, joint in self._slots:
                placements[i] = oMi[joint].homogeneous[:3]
            count = _broad_phase(*boxes)
        if count < 0:
            raise ValueError("non-finite geometry placements or sizes")
        return found[:count].copy() if count else _NO_PAIR


class _SeenDistances:
    """Each pair's last distance from coal and the configuration it was measured at, to skip the pairs that
    cannot have come within the asked distance since (conservative advancement).

    Between two configurations of revolute joints, a point moves at most ``Σ_c |Δq_c|·ρ_c`` [m], with ρ_c a
    bound on its distance from joint c's axis in any configuration: the lengths of the joint offsets from c
    to the point's joint plus the distance of its geometry's bounding sphere from that joint (so ``reach``,
    per pair and joint, is the sum of both geometries' ρ). A pair last measured at ``d`` is still at least
    ``d − moved − MARGIN`` apart.
    """

    MARGIN = 1e-4
    """Allowance [m] for coal's distance error (its GJK tolerance is 1e-6 by default)."""

    def __init__(self, reach: np.ndarray) -> None:
        self.reach = reach
        self.q = np.zeros(reach.shape)
        """Per pair, the configuration of its last measured distance [rad]."""
        self.distance = np.full(reach.shape[0], -np.inf)
        """Per pair, its last measured distance [m] (−inf: never measured)."""

    @classmethod
    def of(cls, model: pin.Model, geometry: pin.GeometryModel, broad: _BroadPhase) -> _SeenDistances:
        """The record of the broad phase's pairs (its boxes give the geometries' spheres; revolute joints)."""
        rho = np.zeros((len(geometry.geometryObjects), model.nv))
        for g, obj in enumerate(geometry.geometryObjects):
            extent = np.linalg.norm(broad.boxes[g, :3, 3]) + broad.boxes[g, 3, 3]  # (its sphere's reach)
            chain = model.supports[obj.parentJoint].tolist()[1:]  # (the moving joints, base first)
            offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in chain]
            for i, joint in enumerate(chain):
                rho[g, model.joints[joint].idx_v] = sum(offsets[i + 1 :]) + extent
        pairs = broad.pairs
        return cls(rho[pairs[:, 0]] + rho[pairs[:, 1]])

    def record(self, pair: int, q: np.ndarray, distance: float) -> None:
        """Remember a pair's distance [m] measured at ``q`` [rad]."""
        self.q[pair] = q
        self.distance[pair] = distance


@njit(cache=True)
def _chain_candidates(
    q: np.ndarray,
    parents: np.ndarray,
    local: np.ndarray,
    axis: np.ndarray,
    index: np.ndarray,
    slots: np.ndarray,
    world: np.ndarray,
    placements: np.ndarray,
    slot: np.ndarray,
    boxes: np.ndarray,
    pairs: np.ndarray,
    below: float,
    boxes_world: np.ndarray,
    found: np.ndarray,
    seen_q: np.ndarray,
    seen: np.ndarray,
    reach: np.ndarray,
    settled: float,
) -> int:
    """:func:`_revolute_placements`, then :func:`_broad_phase`, then :func:`_unsettled` of its pairs with
    ``settled`` (``below`` plus the margin) in one call (compiled: it runs at every tick); returns the count
    of pairs left at the front of ``found`` (-1: see :func:`_broad_phase`)."""
    _revolute_placements(q, parents, local, axis, index, slots, world, placements)
    count = _broad_phase(placements, slot, boxes, pairs, below, boxes_world, found)
    if count <= 0:
        return count
    return _unsettled(found[:count], q, seen_q, seen, reach, settled)


@njit(cache=True)
def _unsettled(
    candidates: np.ndarray,
    q: np.ndarray,
    seen_q: np.ndarray,
    seen: np.ndarray,
    reach: np.ndarray,
    below: float,
) -> int:
    """Keeps at the front of ``candidates`` those whose last distance, less how far their points may have
    moved since, is not ``below`` or more (NaN: kept); returns their count."""
    count = 0
    for k in candidates:
        moved = 0.0
        for c in range(q.shape[0]):
            moved += abs(q[c] - seen_q[k, c]) * reach[k, c]
        if not seen[k] - moved >= below:
            candidates[count] = k
            count += 1
    return count


class _RevoluteChain(NamedTuple):
    """A kinematic tree of revolute joints (Pinocchio's RX, RY, RZ and unaligned revolute joints), laid out
    for :func:`_revolute_placements`."""

    parents: np.ndarray
    """Per joint (Pinocchio id; 0 is the universe), its parent's id."""
    local: np.ndarray
    """Per joint, its placement in its parent's frame ``[R | p]`` (njoints×3×4)."""
    axis: np.ndarray
    """Per joint, its unit rotation axis in its own frame (njoints×3)."""
    index: np.ndarray
    """Per joint, its coordinate in ``q``."""
    slots: np.ndarray
    """The joints whose world placements are written, in slot order from slot 1."""
    world: np.ndarray
    """Scratch: every joint's world placement (njoints×3×4)."""

    @classmethod
    def of(cls, model: pin.Model, slots: np.ndarray) -> _RevoluteChain | None:
        """The chain of ``model``, or None when a joint is not revolute."""
        n = model.njoints
        local, axis, index = np.zeros((n, 3, 4)), np.zeros((n, 3)), np.zeros(n, dtype=np.int64)
        named = {
            "JointModelRX": (1.0, 0.0, 0.0),
            "JointModelRY": (0.0, 1.0, 0.0),
            "JointModelRZ": (0, 0, 1.0),
        }
        for j in range(1, n):
            joint = model.joints[j]
            kind = joint.shortname()
            if kind == "JointModelRevoluteUnaligned":
                axis[j] = joint.extract().axis
            elif kind in named:
                axis[j] = named[kind]
            else:
                return None
            local[j] = model.jointPlacements[j].homogeneous[:3]
            index[j] = joint.idx_q
        parents = np.array(model.parents, dtype=np.int64)
        return cls(parents, local, axis, index, np.asarray(slots, dtype=np.int64), np.zeros((n, 3, 4)))


@njit(cache=True)
def _row_column(P: np.ndarray, r: int, L: np.ndarray, col: int) -> float:
    """Entry (r, col) of ``P[:, :3]·L`` (3 rows each)."""
    return P[r, 0] * L[0, col] + P[r, 1] * L[1, col] + P[r, 2] * L[2, col]


@njit(cache=True)
def _rodrigues(k: np.ndarray, r: int, col: int, c: float) -> float:
    """Entry (r, col) of ``c·I + (1 − c)·k kᵀ`` (the rotation about the unit axis k by angle θ, c = cos θ,
    before its ``s·[k]ₓ`` part)."""
    return (1.0 - c) * k[r] * k[col] + (c if r == col else 0.0)


@njit(cache=True)
def _revolute_placements(
    q: np.ndarray,
    parents: np.ndarray,
    local: np.ndarray,
    axis: np.ndarray,
    index: np.ndarray,
    slots: np.ndarray,
    world: np.ndarray,
    placements: np.ndarray,
) -> None:
    """Writes the world placements ``[R | p]`` of the ``slots`` joints at ``q`` into ``placements[1:]``
    (forward kinematics of a revolute tree: ``ᵒMⱼ = ᵒM_parent · local_j · Rot(axis_j, q_j)``, parents first
    as in Pinocchio; ``world``: scratch for every joint; compiled: it runs at every tick)."""
    world[0] = 0.0
    world[0, 0, 0] = world[0, 1, 1] = world[0, 2, 2] = 1.0
    for j in range(1, parents.shape[0]):
        P, L, k = world[parents[j]], local[j], axis[j]
        c, s = np.cos(q[index[j]]), np.sin(q[index[j]])
        # Rodrigues: c·I + s·[k]ₓ + (1 − c)·k kᵀ
        r00, r11, r22 = _rodrigues(k, 0, 0, c), _rodrigues(k, 1, 1, c), _rodrigues(k, 2, 2, c)
        r01, r02 = _rodrigues(k, 0, 1, c) - s * k[2], _rodrigues(k, 0, 2, c) + s * k[1]
        r10, r12 = _rodrigues(k, 1, 0, c) + s * k[2], _rodrigues(k, 1, 2, c) - s * k[0]
        r20, r21 = _rodrigues(k, 2, 0, c) - s * k[1], _rodrigues(k, 2, 1, c) + s * k[0]
        for r in range(3):  # row r of P·L, then of P·L·rotation
            pl0, pl1 = _row_column(P, r, L, 0), _row_column(P, r, L, 1)
            pl2, pl3 = _row_column(P, r, L, 2), _row_column(P, r, L, 3)
            world[j, r, 0] = pl0 * r00 + pl1 * r10 + pl2 * r20
            world[j, r, 1] = pl0 * r01 + pl1 * r11 + pl2 * r21
            world[j, r, 2] = pl0 * r02 + pl1 * r12 + pl2 * r22
            world[j, r, 3] = pl3 + P[r, 3]
    for i in range(slots.shape[0]):
        placements[i + 1] = world[slots[i]]


@njit(cache=True)
def _broad_phase(
    placements: np.ndarray,
    slot: np.ndarray,
    boxes: np.ndarray,
    pairs: np.ndarray,
    below: float,
    world: np.ndarray,
    found: np.ndarray,
) -> int:
    """Writes into ``found`` the pairs whose bound (see :class:`_BroadPhase`) is below ``below``; returns
    their count, or -1 on a non-finite placement or size (compiled: it runs at every tick over every pair).
    ``world`` receives each box's world placement ``[R | centre]``. The spheres' gap is tried first (cheaper,
    and looser: a pair they keep far is far)."""
    total = 0.0  # (of every placement and size: finite exactly when each is)
    for g in range(slot.shape[0]):
        H, B = placements[slot[g]], boxes[g]
        for r in range(3):
            for c in range(4):
                value = H[r, 0] * B[0, c] + H[r, 1] * B[1, c] + H[r, 2] * B[2, c]
                world[g, r, c] = value + H[r, 3] if c == 3 else value
                total += 0.0 * world[g, r, c]
        total += 0.0 * (B[3, 0] + B[3, 1] + B[3, 2] + B[3, 3])
    if not np.isfinite(total):
        return -1
    count = 0
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        dx, dy, dz = (
            world[a, 0, 3] - world[b, 0, 3],
            world[a, 1, 3] - world[b, 1, 3],
            world[a, 2, 3] - world[b, 2, 3],
        )
        reach = boxes[a, 3, 3] + boxes[b, 3, 3] + below  # (the spheres' gap ≥ below: centres ≥ reach apart)
        if reach >= 0.0 and dx * dx + dy * dy + dz * dz >= reach * reach:
            continue
        bound = max(
            _box_gap(world[a], boxes[a, 3], world[b], boxes[b, 3, 3]),
            _box_gap(world[b], boxes[b, 3], world[a], boxes[a, 3, 3]),
        )
        if bound < below:
            bound = max(bound, _face_gap(world[a], boxes[a, 3], world[b], boxes[b, 3]))
        if bound < below:
            found[count] = k
            count += 1
    return count


@njit(cache=True)
def _face_gap(box: np.ndarray, size: np.ndarray, other: np.ndarray, other_size: np.ndarray) -> float:
    """The largest gap [m] between two boxes (world ``[R | centre]``, half extents ``size[:3]``) along the
    face normals of either: their projections on each axis are intervals, and two sets at least that far apart
    along a unit axis are at least that far apart (a separating-axis bound; negative: it proves nothing)."""
    best = -np.inf
    for side in range(2):
        first, second = (box, other) if side == 0 else (other, box)
        first_size, second_size = (size, other_size) if side == 0 else (other_size, size)
        for axis in range(3):  # the first box's face normal R[:, axis]
            centres = 0.0
            reach = first_size[axis]
            for r in range(3):
                centres += first[r, axis] * (second[r, 3] - first[r, 3])
            for c in range(3):
                along = 0.0
                for r in range(3):
                    along += first[r, axis] * second[r, c]
                reach += abs(along) * second_size[c]
            best = max(best, abs(centres) - reach)
    return best


@njit(cache=True)
def _box_gap(box: np.ndarray, size: np.ndarray, other: np.ndarray, radius: float) -> float:
    """Distance [m] from a box (world ``[R | centre]``, half extents ``size[:3]``) to the sphere of ``radius``
    about the centre of ``other`` (a world ``[R | centre]``); negative when they may overlap."""
    squared = 0.0
    for c in range(3):  # the sphere's centre in the box frame: Rᵀ·(p − centre), beyond the faces
        along = 0.0
        for r in range(3):
            along += box[r, c] * (other[r, 3] - box[r, 3])
        beyond = abs(along) - size[c]
        if beyond > 0.0:
            squared += beyond * beyond
    return np.sqrt(squared) - radius


@njit(cache=True)
def _damper_rows(
    J: np.ndarray,
    pair_joints: np.ndarray,
    support: np.ndarray,
    candidates: np.ndarray,
    found: np.ndarray,
    d_s: float,
    d_i: float,
    xi: float,
    v_e: float,
    d_p: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, lower, upper, activation, reference)`` of the candidates closer than ``d_i``, nearest first
    (compiled: it runs at every tick). ``found[k]``: candidate k's distance, normal, witness points p_a, p_b
    (see ``_query``). Row i of ``A`` is ``normalᵢᵀ(J_b(p_b) − J_a(p_a))``, where ``J`` (6×n,
    ``[linear; angular]``) is the world-frame (spatial, at the world origin) Jacobian of
    ``computeJointJacobians``: the velocity of a point ``p`` moved by joint j is ``[I, −[p]ₓ]·J·qdot`` over
    the columns of j's support (``support[j]``), and ``normalᵀ[I, −[p]ₓ] = [normal; p × normal]ᵀ``.
    ``pair_joints[pair]``: the joints moving a and b; ``lower`` is the relaxed damper of
    :class:`SelfCollisionAvoidance` (entry speed ``v_e``, plain distance ``d_p``), ``upper`` +inf,
    ``reference`` ``max(lower, 0)``."""
    d = found[:, 0]
    order = np.argsort(d)
    m = 0
    while m < d.shape[0] and d[order[m]] < d_i:
        m += 1
    A, lower, upper = np.empty((m, J.shape[1])), np.empty(m), np.full(m, np.inf)
    activation, reference = np.empty(m), np.empty(m)
    w = np.empty((2, 6))
    for row in range(m):
        i = order[row]
        n = found[i, 1:4]
        for side in range(2):
            p = found[i, 4:7] if side == 0 else found[i, 7:10]
            w[side, 0], w[side, 1], w[side, 2] = n[0], n[1], n[2]
            w[side, 3] = p[1] * n[2] - p[2] * n[1]
            w[side, 4] = p[2] * n[0] - p[0] * n[2]
            w[side, 5] = p[0] * n[1] - p[1] * n[0]
        a, b = pair_joints[candidates[i], 0], pair_joints[candidates[i], 1]
        for c in range(J.shape[1]):
            v_a = 0.0
            v_b = 0.0
            for r in range(6):
                v_a += w[0, r] * J[r, c]
                v_b += w[1, r] * J[r, c]
            A[row, c] = v_b * support[b, c] - v_a * support[a, c]
        depth = min(max((d_i - d[i]) / (d_i - d_s), 0.0), 1.0)
        activation[row] = 0.5 - 0.5 * np.cos(np.pi * depth)
        lower[row] = _bound(d[i], d_s, d_i, xi, v_e, d_p)
        reference[row] = max(lower[row], 0.0)
    return A, lower, upper, activation, reference


@njit(cache=True)
def _bound(d: float, d_s: float, d_i: float, xi: float, v_e: float, d_p: float) -> float:
    """The relaxed damper's lower bound [m/s] at distance ``d`` [m] (see :class:`SelfCollisionAvoidance`)."""
    entry = min(max((d - d_p) / (d_i - d_p), 0.0), 1.0)
    return -xi * (d - d_s) / (d_i - d_s) - (v_e - xi) * np.sin(0.5 * np.pi * entry) ** 2


def _pair_indices(
    model: pin.Model, geometry: pin.GeometryModel, pairs: Sequence[tuple[str, str]] | None
) -> list[tuple[int, int]]:
    """Geometry index pairs of ``pairs`` (names of geometries or frames; None: the geometry's own pairs),
    without pairs moved by one joint and without repeats, in order."""
    objects = geometry.geometryObjects
    if pairs is None:
        found = [(p.first, p.second) for p in geometry.collisionPairs]
    else:
        by_name = {obj.name: [i] for i, obj in enumerate(objects)}
        by_frame: dict[str, list[int]] = {}
        for i, obj in enumerate(objects):
            by_frame.setdefault(model.frames[obj.parentFrame].name, []).append(i)
        found = []
        for pair in pairs:
            if len(pair) != 2:
                raise ValueError(f"a collision pair names two geometries or links, got {pair!r}")
            sides = [_named(name, by_name, by_frame) for name in pair]
            found += list(product(*sides))
    moved = [(a, b) for a, b in found if a != b and objects[a].parentJoint != objects[b].parentJoint]
    return list(dict.fromkeys(tuple(sorted(p)) for p in moved))


def _named(name: str, by_name: dict[str, list[int]], by_frame: dict[str, list[int]]) -> list[int]:
    if name in by_name:
        return by_name[name]
    if name in by_frame:
        return by_frame[name]
    raise KeyError(
        f"collision pair names {name!r}, neither a collision geometry nor a link with geometry; "
        f"links: {sorted(by_frame)}"
    )
