"""Rest-pose alignment: a reference clip on another rig (T- vs A-pose, other frames, names and
rotation orders) rewritten as channel rows of the input's skeleton, before its statistics.

The correction
--------------
In BVH every joint frame is aligned with the world at zero rotation, so a rig's rest pose is
its OFFSETs, and the same local rotation means another pose on a rig with another rest pose.
For each paired input joint j a constant rotation G_j turns the input's rest directions of
j's children onto the reference's (``G_j · dir_in ≈ dir_ref``): the shortest arc for one child,
the best rotation for several (Kabsch, weighted by bone length; collinear children use the
biggest branch), the parent's G for a leaf. A pose that looks the same on both rigs then has
world rotations ``W_in,j = W_ref,k · G_j`` and local rotations

    L_in,j = G_a⁻¹ · (W_ref,m(a)⁻¹ · W_ref,k) · G_j

with k the reference partner of j, a its nearest paired ancestor (m(a) that one's partner, G
and W the identity above the roots); with the same parents on both rigs the middle factor is
just L_ref,k. Reference joints left out (CMU's ``LHipJoint``, a third spine joint) are thus
composed in, and every paired joint keeps its world rotation. Position channels likewise
keep world positions: a paired joint takes the reference partner's position relative to
m(a), in a's frame (the root: the reference root's position, in reference units); unpaired
joints take zero rotations and their OFFSET as position, so forward kinematics draws the
input's rest bones there.

Twist about a bone cannot be seen in offsets; the shortest arc (no twist) is the default BVH's
world-aligned convention calls for. G within ``tolerance_deg`` of the identity is taken as
exactly the identity, so joints that agree on both rigs are copied bit for bit, and the same
rig costs nothing.

Examples
--------
>>> import motionstyle as ms
>>> walk = ms.demo_walk()
>>> pairs = {name: name for name in walk.skeleton.names}
>>> align = RigAlignment().fit(walk.skeleton, walk.skeleton, pairs)
>>> align.identity_, align.G_.shape
(True, (21, 4))
>>> bool((align.transform(walk.channels) == walk.channels).all())
True
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import MotionError, NotFittedError, SkeletonError, printable
from .groups import BodyGroups
from .motion import ClipSource, Motion
from .rotations import (
    euler_to_quat,
    order_axes,
    quat_apply,
    quat_between,
    quat_conjugate,
    quat_from_matrix,
    quat_multiply,
    quat_to_euler_near,
    quaternion_scatter,
    rotation_from_scatter,
)
from .skeleton import Skeleton

_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
STEADY_DEG = 2.0
"""A reference joint without a partner whose rotation stays this close to its mean (degrees,
root mean square) holds a rest rotation (a roll) that its rig's rest directions include."""


@dataclass(frozen=True)
class _Path:
    """How one paired input joint's local transform is built from reference joints:
    ``left · R(lca→x)⁻¹ · R(lca→k) · right`` (see the module docstring); ``left`` also undoes
    the rest rotations of the unpaired input joints between a and j."""

    joint: int
    left: np.ndarray | None  # G_a⁻¹, None for the identity
    right: np.ndarray | None  # G_j
    up: tuple[int, ...]  # reference joints from below the common ancestor down to m(a)
    down: tuple[int, ...]  # ... and down to k
    shift: np.ndarray  # R⁻¹·T of the unpaired input joints between a and j (rotation R, translation T)
    copy: bool  # the identity recipe (L_in,j = L_ref,k), the rotation channels copied as they are


class RigAlignment:
    """Rewrites a reference's channel rows for the input's skeleton, rest poses aligned.

    Parameters
    ----------
    tolerance_deg : float, default 1e-4
        A G_j turning by less than this (round-off of the fit) is taken as the identity (same-rig joints are then
        copied exactly).

    Attributes
    ----------
    G_ : ndarray of shape (n_input_joints, 4)
        Quaternion (x, y, z, w) of each input joint's G; an unpaired joint has its nearest
        paired ancestor's (identity without one).
    pairs_ : dict of str to str
        The pairs fitted, input joint name to reference joint name.
    identity_ : bool
        Whether the rigs are the same, every joint paired with itself and every G the
        identity: ``transform`` then returns the rows as given.
    input_skeleton_, reference_skeleton_ : Skeleton
    """

    def __init__(self, tolerance_deg: float = 1e-4) -> None:
        self.tolerance_deg = tolerance_deg

    def fit(self, input_skeleton: Skeleton, reference_skeleton: Skeleton, pairs: Mapping[str, str],
            input_rest: RigRest | None = None, reference_rest: RigRest | None = None) -> RigAlignment:
        """Find each G_j from the rest poses of the paired joints (``pairs``: input joint name to
        reference joint name, as :func:`motionstyle.roles.match_joints` gives); returns ``self``.

        ``input_rest`` and ``reference_rest`` (:meth:`RigRest.of_clip`) give each rig's bones as
        its clip holds them: the translations its position channels carry (which replace the
        OFFSETs) and the rotations of the joints without a partner (CMU's ``LHipJoint`` with
        its constant roll, a third spine joint). The input's are what the transfer keeps, so
        the rows written hold them too, and each paired joint's rotation makes up for them:
        nothing is applied twice. Default: the OFFSETs and zero rotations.

        Raises
        ------
        SkeletonError
            If a pair names a joint missing from its skeleton.
        """
        ours, theirs = input_skeleton, reference_skeleton
        partner = np.full(ours.n_joints, -1, dtype=np.intp)
        for name, other in pairs.items():
            if name not in ours:
                raise SkeletonError(printable(f"pairs: no joint {name!r} in the input skeleton"))
            if other not in theirs:
                raise SkeletonError(printable(f"pairs: no joint {other!r} in the reference skeleton"))
            partner[ours.index(name)] = theirs.index(other)
        above = np.full(ours.n_joints, -1, dtype=np.intp)  # nearest paired ancestor
        for j, p in enumerate(ours.parents):
            above[j] = -1 if p < 0 else p if partner[p] >= 0 else above[p]
        own = input_rest if input_rest is not None else RigRest.of_skeleton(ours)
        other = reference_rest if reference_rest is not None else RigRest.of_skeleton(theirs)
        for rest, skeleton, which in ((own, ours, "input"), (other, theirs, "reference")):
            if rest.rotations.shape != (skeleton.n_joints, 4):
                raise SkeletonError(f"the {which} rest is of another skeleton")
        paired_ref = np.zeros(theirs.n_joints, dtype=bool)
        paired_ref[partner[partner >= 0]] = True
        world_in, rest_in = own.pose(ours, partner >= 0)
        world_ref, rest_ref = other.pose(theirs, paired_ref)
        # a root chain joint placed by position channels (Hips under joint_Root) is where the take
        # starts, not a bone: its offset says nothing about the rest pose
        placed = {j for j in BodyGroups.from_skeleton(ours).groups["root"] if len(ours.position_axes(j)) == 3}
        g = np.tile(_IDENTITY, (ours.n_joints, 1))
        for j in range(ours.n_joints):
            inherited = g[above[j]] if above[j] >= 0 else _IDENTITY
            directions = (_directions(ours, theirs, partner, (world_in, rest_in), (world_ref, rest_ref), j, placed)
                          if partner[j] >= 0 else [])
            g[j] = _snap(_best_rotation(directions), self.tolerance_deg) if directions else inherited
        self.G_ = g
        self.pairs_ = dict(pairs)
        self.input_skeleton_, self.reference_skeleton_ = ours, theirs
        self._placed = placed
        self._paths = [
            _path(ours, theirs, partner, above, g, j, own)
            for j in range(ours.n_joints)
            if partner[j] >= 0 and (ours.has_rotation(j) or (j in placed))
        ]
        self.identity_ = (ours == theirs and bool(np.all(partner == np.arange(ours.n_joints)))
                          and all(p.copy for p in self._paths))
        self._rest_rows = _rest_rows(ours, own, partner < 0)
        return self

    @property
    def largest_turn_deg(self) -> float:
        """The largest angle of any G, degrees: 0 when the rigs' rest poses agree and each paired
        joint's rotation means the same on both (only names and rotation orders may differ)."""
        return float(2.0 * np.degrees(np.arccos(np.clip(np.abs(self.G_[:, 3]), 0.0, 1.0))).max())

    def transform(self, reference_rows: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        """The input skeleton's channel rows for a block of the reference's rows.

        Parameters
        ----------
        reference_rows : ndarray of shape (n_frames, n_reference_channels)
            Degrees and file units, as :attr:`Motion.channels` holds them. Each frame is
            converted on its own, so a clip in chunks gives the same rows as all at once.
        near : ndarray of shape (n_input_channels,) or (n_frames, n_input_channels), optional
            Input rows whose Euler angles the computed triples are written closest to
            (default zeros); joints copied from the reference keep the reference's numbers.

        Returns
        -------
        ndarray of shape (n_frames, n_input_channels)
        """
        if not hasattr(self, "G_"):
            raise NotFittedError("RigAlignment used before fit()")
        rows = np.asarray(reference_rows, dtype=np.float64)
        theirs, ours = self.reference_skeleton_, self.input_skeleton_
        if rows.ndim != 2 or rows.shape[1] != theirs.n_channels:
            raise MotionError(f"reference rows must have shape (n_frames, {theirs.n_channels}), got {rows.shape}")
        if self.identity_:
            return rows
        n = rows.shape[0]
        out = np.empty((n, ours.n_channels), order="F")  # column by column, as Motion stores them
        out[:] = self._rest_rows
        local = _Locals(theirs, rows)
        turned, joints = [], []
        for path in self._paths:
            j, k = path.joint, path.down[-1]
            placed = j in self._placed  # the take's trajectory; other bones keep the input's own translations
            rotates = ours.has_rotation(j) and not path.copy
            if ours.has_rotation(j) and path.copy:
                out[:, ours.rotation_index[j]] = rows[:, theirs.rotation_index[k]]
            if not (rotates or placed):
                continue
            q, d = local.along(path.down, rotates, placed)
            if path.up:
                q_up, d_up = local.along(path.up, True, placed)
                inverse = quat_conjugate(q_up) if q_up is not None else None
                q = _mul(inverse, q)
                d = _rotate(inverse, d - d_up) if placed else d
            if rotates:
                turned.append(_or_identity(_mul(_mul(path.left, q), path.right)))
                joints.append(j)
            if placed:
                out[:, ours.position_xyz(j)] = _rotate(path.left, d) - path.shift
        if joints:
            quats = np.stack([np.broadcast_to(q, (n, 4)) for q in turned], axis=1)
            columns = ours.rotation_index[joints]
            start = np.zeros((n, len(joints), 3)) if near is None else \
                np.broadcast_to(np.asarray(near, dtype=np.float64), (n, ours.n_channels))[:, columns]
            from .kernels import euler_near  # compiled on first use

            out[:, columns] = euler_near(quats, order_axes(tuple(ours.rotation_order(j) for j in joints)), start)
        return out


def align_reference(reference: Motion, input_skeleton: Skeleton, pairs: Mapping[str, str],
                    input_rest: RigRest | None = None) -> Motion:
    """``reference`` on ``input_skeleton``: :class:`RigAlignment` fitted on the two rigs (the
    reference's rest from its own frames, the input's ``input_rest``) and applied to all its
    frames (same frame time).

    Examples
    --------
    >>> import motionstyle as ms
    >>> walk = ms.demo_walk()
    >>> align_reference(walk, walk.skeleton, {"Hips": "Hips", "Spine": "Spine"})
    Motion(120 frames at 30 fps, 21 joints, 66 channels)
    """
    alignment = RigAlignment().fit(input_skeleton, reference.skeleton, pairs, input_rest,
                                          RigRest.of_clip(reference, STEADY_DEG))
    rows = alignment.transform(reference.channels)
    return Motion(input_skeleton, rows, reference.frame_time, reference.frame_time_text, reference.newline)


class _Locals:
    """The reference's local rotations (quaternions) and translations of one block, each
    computed once when first needed."""

    def __init__(self, skeleton: Skeleton, rows: np.ndarray) -> None:
        self.skeleton, self.rows = skeleton, rows
        self._quats: dict[int, np.ndarray] = {}

    def rotation(self, k: int) -> np.ndarray | None:
        if not self.skeleton.has_rotation(k):
            return None
        if k not in self._quats:  # one joint at a time: its three columns are contiguous rows
            angles = self.rows[:, self.skeleton.rotation_index[k]][:, None]
            self._quats[k] = euler_to_quat(angles, (self.skeleton.rotation_order(k),))[:, 0]
        return self._quats[k]

    def translation(self, k: int) -> np.ndarray:
        """Position channels as X, Y, Z, else the OFFSET."""
        if len(self.skeleton.position_axes(k)) == 3:
            return self.rows[:, self.skeleton.position_xyz(k)]
        return self.skeleton.offsets[k]

    def along(self, path: tuple[int, ...], rotation: bool, position: bool) -> tuple[np.ndarray | None, np.ndarray]:
        """Rotation (None: identity; only if ``rotation``) and position (only if ``position``)
        of the path's last joint in the frame of the joint above its first."""
        q: np.ndarray | None = None
        d = np.zeros(3)
        for step, k in enumerate(path):
            if position:
                d = d + _rotate(q, self.translation(k))
            if rotation or step < len(path) - 1:
                q = _mul(q, self.rotation(k))
        return q, d


def _or_identity(q: np.ndarray | None) -> np.ndarray:
    return _IDENTITY if q is None else q


def _mul(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """``a ⊗ b`` with None as the identity."""
    return b if a is None else a if b is None else quat_multiply(a, b)


def _rotate(q: np.ndarray | None, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (..., 3) turned by unit quaternions ``q`` (..., 4); None is the identity."""
    return v if q is None else quat_apply(q, v)


def _directions(ours: Skeleton, theirs: Skeleton, partner: np.ndarray, pose_in: tuple[np.ndarray, np.ndarray],
                pose_ref: tuple[np.ndarray, np.ndarray], j: int,
                placed: set[int]) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """(input direction, reference direction, branch size) from joint ``j`` to each nearest
    paired joint below it, on both rigs, in the frames of ``j`` and its partner (``pose_*``:
    world rotations and positions of :meth:`RigRest.pose`); joints at the same place as ``j``
    are looked past, and ``placed`` joints are no bone ends."""
    k = partner[j]
    (world_in, rest_in), (world_ref, rest_ref) = pose_in, pose_ref
    to_j, to_k = quat_conjugate(world_in[j]), quat_conjugate(world_ref[k])
    size_in = max(float(np.ptp(rest_in, axis=0).max()), 1e-300)
    size_ref = max(float(np.ptp(rest_ref, axis=0).max()), 1e-300)
    found = []
    for child in ours.children[j]:
        if child in placed:
            continue
        branch, stack = len(ours.subtree(child)), [child]
        while stack:
            d = stack.pop()
            if partner[d] >= 0:
                a = quat_apply(to_j, rest_in[d] - rest_in[j])
                b = quat_apply(to_k, rest_ref[partner[d]] - rest_ref[k])
                if np.linalg.norm(a) > 1e-9 * size_in and np.linalg.norm(b) > 1e-9 * size_ref:
                    found.append((a, b, branch))
                    continue
            stack.extend(reversed(ours.children[d]))
    return found


def _best_rotation(directions: list[tuple[np.ndarray, np.ndarray, int]]) -> np.ndarray:
    """The quaternion G with ``G · a ≈ b`` for the (a, b, branch) directions: Kabsch weighted by
    bone length, or the shortest arc of the biggest branch's first one if they are collinear."""
    a = np.array([d[0] for d in directions])
    b = np.array([d[1] for d in directions])
    weights = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    u, s, vt = np.linalg.svd((weights[:, None] * b).T @ a)
    if s[1] <= 1e-6 * s[0]:
        main = max(range(len(directions)), key=lambda i: directions[i][2])
        return quat_between(a[main], b[main])
    fix = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return quat_from_matrix(u @ fix @ vt)


def _snap(q: np.ndarray, tolerance_deg: float) -> np.ndarray:
    """``q`` with w ≥ 0, or exactly the identity if it turns by less than the tolerance."""
    q = q if q[3] >= 0 else -q
    return _IDENTITY.copy() if 2.0 * np.degrees(np.arccos(min(q[3], 1.0))) < tolerance_deg else q


def _path(ours: Skeleton, theirs: Skeleton, partner: np.ndarray, above: np.ndarray, g: np.ndarray,
          j: int, rest: RigRest) -> _Path:
    """The recipe of paired input joint ``j`` (see :class:`_Path`)."""
    a, k = int(above[j]), int(partner[j])
    x = int(partner[a]) if a >= 0 else -1

    def chain(joint: int) -> list[int]:  # the joint and its ancestors, bottom up
        out = []
        while joint >= 0:
            out.append(joint)
            joint = int(theirs.parents[joint])
        return out

    over_x = chain(x)
    over_k = chain(k)
    common = next((c for c in over_k if c in over_x), -1)
    up = tuple(reversed(over_x[:over_x.index(common)] if common >= 0 else over_x))
    down = tuple(reversed(over_k[:over_k.index(common)] if common >= 0 else over_k))
    unpaired = []  # the input joints between a and j, top down
    p = int(ours.parents[j])
    while p >= 0 and p != a:
        unpaired.insert(0, p)
        p = int(ours.parents[p])
    turn, move = _IDENTITY, np.zeros(3)  # their rotation and translation, composed
    for u in unpaired:
        move = move + quat_apply(turn, rest.translations[u])
        turn = quat_multiply(turn, rest.rotations[u])
    before = (g[a] if a >= 0 else _IDENTITY)
    shift = quat_apply(quat_conjugate(turn), move)
    turn = quat_multiply(before, turn)
    left = None if np.array_equal(turn, _IDENTITY) else quat_conjugate(turn)
    right = None if np.array_equal(g[j], _IDENTITY) else g[j]
    same = left is None and right is None and not up and down == (k,) and not shift.any()
    copies = not ours.has_rotation(j) or ours.rotation_order(j) == theirs.rotation_order(k)
    return _Path(j, left, right, up, down, shift, same and copies)


def _rest_rows(skeleton: Skeleton, rest: RigRest, unpaired: np.ndarray) -> np.ndarray:
    """One row with the rest's translations in the position channels, its rotations on the
    ``unpaired`` joints and zero rotations elsewhere."""
    row = np.zeros(skeleton.n_channels)
    for j in range(skeleton.n_joints):
        if len(skeleton.position_axes(j)) == 3:
            row[skeleton.position_xyz(j)] = rest.translations[j]
    turning = [j for j in range(skeleton.n_joints) if unpaired[j] and skeleton.has_rotation(j)
               and not np.array_equal(rest.rotations[j], _IDENTITY)]
    if turning:
        orders = tuple(skeleton.rotation_order(j) for j in turning)
        angles = quat_to_euler_near(rest.rotations[None, turning], orders, np.zeros((1, len(turning), 3)))
        row[skeleton.rotation_index[turning]] = angles[0]
    return row


@dataclass(frozen=True, eq=False)
class RigRest:
    """A rig's bones as one clip holds them: the mean local rotation of each joint and the
    mean translation (its position channels, which replace the OFFSET, else the OFFSET).

    Attributes
    ----------
    rotations : ndarray of shape (n_joints, 4)
        Chordal mean quaternions (x, y, z, w); the identity for joints without rotations.
    translations : ndarray of shape (n_joints, 3)
        File units.
    """

    rotations: np.ndarray
    translations: np.ndarray

    @classmethod
    def of_skeleton(cls, skeleton: Skeleton) -> RigRest:
        """Zero rotations and the OFFSETs: the rest pose as the hierarchy gives it."""
        return cls(np.tile(_IDENTITY, (skeleton.n_joints, 1)), np.array(skeleton.offsets, dtype=np.float64))

    @classmethod
    def of_clip(cls, source: ClipSource, steady_deg: float | None = None) -> RigRest:
        """The means over all frames of ``source`` (read once, chunk by chunk); with
        ``steady_deg``, only the rotations of joints that stay that close to their mean (root
        mean square) are kept, the others are zero: a rest rotation or roll, not a movement.

        Examples
        --------
        >>> import motionstyle as ms
        >>> walk = ms.demo_walk()
        >>> rest = RigRest.of_clip(walk)
        >>> rest.rotations.shape, bool((rest.translations[1:] == walk.skeleton.offsets[1:]).all())
        ((21, 4), True)
        """
        skeleton = source.skeleton
        turning = [j for j in range(skeleton.n_joints) if skeleton.has_rotation(j)]
        placed = [j for j in range(skeleton.n_joints) if len(skeleton.position_axes(j)) == 3]
        orders = tuple(skeleton.rotation_order(j) for j in turning)
        scatter = np.zeros((len(turning), 4, 4))
        sums = np.zeros((len(placed), 3))
        frames = 0
        for rows in source.chunks():
            if turning:
                scatter += quaternion_scatter(euler_to_quat(rows[:, skeleton.rotation_index[turning]], orders))
            if placed:
                sums += rows[:, np.concatenate([skeleton.position_xyz(j) for j in placed])].reshape(
                    len(rows), len(placed), 3).sum(axis=0)
            frames += len(rows)
        rest = cls.of_skeleton(skeleton)
        if frames and turning:
            means = rotation_from_scatter(scatter)
            if steady_deg is not None:  # the scatter's top eigenvalue per frame is the mean cos² of half the angle off
                near = np.einsum("ja,jab,jb->j", means, scatter, means) / frames
                means[near < np.cos(np.radians(steady_deg) / 2.0) ** 2] = _IDENTITY
            rest.rotations[turning] = means
        if frames and placed:
            rest.translations[placed] = sums / frames
        return rest

    def pose(self, skeleton: Skeleton, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (n_joints, 4) and positions (n_joints, 3) with these translations,
        these rotations on joints where ``keep`` is False and zero rotations where it is True."""
        world = np.tile(_IDENTITY, (skeleton.n_joints, 1))
        positions = np.zeros((skeleton.n_joints, 3))
        for j, p in enumerate(skeleton.parents):
            local = _IDENTITY if keep[j] else self.rotations[j]
            above = world[p] if p >= 0 else _IDENTITY
            positions[j] = (positions[p] if p >= 0 else 0.0) + quat_apply(above, self.translations[j])
            world[j] = quat_multiply(above, local)
        return world, positions
