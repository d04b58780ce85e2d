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
world-aligned convention calls for. Capture rigs whose rest poses differ often differ by such a
roll too (another axis convention, a rest taken from a first pose), so with both clips' rests
(:meth:`RigRest.of_clip`) the roll is read from their mean poses: from the bend of the joint
after the bone when that joint is a hinge (a knee: the way it bends is anatomy, not style;
rolls over :data:`ROLL_DEG`), else from the clips' mean local rotations (over
:data:`TURN_DEG`). Rigs whose rest directions agree are taken as one rig, frames included.
G within ``tolerance_deg`` of the identity is taken as exactly the identity, so joints that
agree on both rigs are copied bit for bit, and the same rig costs nothing.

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

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from .errors import MotionError, NotFittedError, SkeletonError, printable
from .fk import Chain
from .groups import BodyGroups
from .motion import ClipSource, Motion
from .posture import measure_posture, posture_problems
from .root import up_axis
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
BENT_DEG = 12.0
"""The bones after a bone must bend off it by this much (degrees) in a clip's mean pose to
show which way the bone is rolled (:meth:`RigAlignment.fit`)."""
ROLL_DEG = 20.0
"""A bone's roll between two rigs read from the bends of their clips' mean poses is taken only
beyond this (degrees): less is the styles' own difference, not the rigs'."""
HINGE_DEG = 2.5
"""The joint at the end of a bone shows the bone's roll by the bones after it only if it turns
about one axis this closely (degrees, :attr:`RigRest.spread`) in both clips: a knee, not a
shoulder, whose mean direction is the style's."""
SAME_REST_DEG = 1.0
"""Rigs whose paired joints have the same names and rest directions this close (degrees) are one
rig: takes of one rig by other actors differ by hundredths of a degree. Such a reference is used
as it is; reading rolls from its clips would take a style's constant turn (hands held turned
through a whole wave) for the rig's rest and undo it."""
TURN_DEG = 40.0
"""Where no bend shows it (a leaf, a straight limb), a joint's turn between two rigs read from
their clips' mean local rotations is taken only beyond this (degrees), as the styles' own
difference there is larger."""
NOTED_TURN_DEG = 10.0
"""Such a turn under :data:`TURN_DEG` but beyond this (degrees) is named
(:attr:`RigAlignment.kept_turns_`): style or rig, the clips cannot tell."""


@dataclass(frozen=True)
class JointRecipe:
    """How one paired input joint's local transform is built from reference joints:
    ``left · R(lca→x)⁻¹ · R(lca→k) · right`` (see the module docstring); ``left`` also undoes
    the rest rotations of the unpaired input joints between a and j. With R(·) the product of
    the reference joints' local rotations along ``up`` and ``down``, the rotation is
    ``left · R(up)⁻¹ · R(down) · right``: constant rotations about the reference partner's own."""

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
    kept_turns_ : dict of str to float
        Input joints where no bone shows the frames (a leaf, a straight limb) and the clips'
        mean local rotations differ by :data:`NOTED_TURN_DEG` to :data:`TURN_DEG` degrees:
        taken as the styles' difference, kept; wrong where the rigs' frames differ there.
    recipes_ : dict of int to JointRecipe
        How each paired input joint with rotations (or the root's position) is built.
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
        for name, counterpart in pairs.items():
            if name not in ours:
                raise SkeletonError(printable(f"pairs: no joint {name!r} in the input skeleton"))
            if counterpart not in theirs:
                raise SkeletonError(printable(f"pairs: no joint {counterpart!r} in the reference skeleton"))
            partner[ours.index(name)] = theirs.index(counterpart)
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
        postures = all(r.posed is not None and r.spread is not None for r in (own, other))  # clips show the rolls
        # a root chain joint placed by position channels (Hips under joint_Root) is where the take
        # starts, not a bone: its offset says nothing about the rest pose
        placed = {j for j in BodyGroups.from_skeleton(ours).groups["root"] if len(ours.position_axes(j)) == 3}
        self.kept_turns_: dict[str, float] = {}
        g = self._frames(ours, theirs, partner, above, (world_in, rest_in), (world_ref, rest_ref), placed)
        if postures and not np.array_equal(g, np.tile(_IDENTITY, (ours.n_joints, 1))):
            # other rest poses: the rolls the rest cannot show are read from the clips' mean poses (the same
            # bones in the same rest pose are taken as the same rig, its joint frames included)
            g = self._frames(ours, theirs, partner, above, (world_in, rest_in), (world_ref, rest_ref), placed,
                             (own, other))
        self.G_ = g
        self.pairs_ = dict(pairs)
        self.input_skeleton_, self.reference_skeleton_ = ours, theirs
        self._placed = placed
        self.recipes_ = {
            j: _recipe(ours, theirs, partner, above, g, j, own)
            for j in range(ours.n_joints)
            if partner[j] >= 0 and (ours.has_rotation(j) or (j in placed))
        }
        self.identity_ = (ours == theirs and bool(np.all(partner == np.arange(ours.n_joints)))
                          and all(p.copy for p in self.recipes_.values()))
        self._rest_rows = own.rows(ours, partner < 0)
        return self

    def _frames(self, ours: Skeleton, theirs: Skeleton, partner: np.ndarray, above: np.ndarray,
                pose_in: tuple[np.ndarray, np.ndarray], pose_ref: tuple[np.ndarray, np.ndarray], placed: set[int],
                clips: tuple[RigRest, RigRest] | None = None) -> np.ndarray:
        """Each input joint's G (n_joints, 4) from the rest directions; with the two ``clips``'
        rests (mean poses and spreads), also the rolls that the rest directions leave open."""
        mean_in, mean_ref = (clips[0].mean_pose(ours), clips[1].mean_pose(theirs)) if clips else (None, None)
        g = np.tile(_IDENTITY, (ours.n_joints, 1))
        for j in range(ours.n_joints):
            if partner[j] < 0:
                g[j] = g[above[j]] if above[j] >= 0 else _IDENTITY
                continue
            directions = _directions(ours, theirs, partner, pose_in, pose_ref, j, placed)
            inherited = g[above[j]] if above[j] >= 0 else _IDENTITY
            g[j], main = _best_rotation(directions) if directions else (inherited, None)
            if clips and mean_in is not None and mean_ref is not None and (not directions or main is not None):
                # a bone's roll (a leaf's whole turn) is not in the rest pose: the clips' mean poses show it
                spread_in, spread_ref = (np.zeros(r.rotations.shape[0]) if r.spread is None else r.spread
                                         for r in clips)
                x = int(partner[above[j]]) if above[j] >= 0 else -1
                means = (_local_between(mean_ref[0], x, int(partner[j]), inherited, g[j]),
                         _local_between(mean_in[0], int(above[j]), j, None, None))
                bone = directions[main][1] if main is not None else None
                c = directions[main][3] if main is not None else -1
                hinge = c >= 0 and max(spread_in[c], spread_ref[partner[c]]) <= HINGE_DEG
                after = _next_bones(ours, partner, mean_in, mean_ref, j, c) if hinge else []
                g[j], kept = _rolled(g[j], bone, after, means)
                if kept is not None and kept >= NOTED_TURN_DEG:
                    self.kept_turns_[ours.names[j]] = kept
            g[j] = _snap(g[j], self.tolerance_deg)
        return g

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
        turned, joints = [], []
        for path in self.recipes_.values():
            j, k = path.joint, path.down[-1]
            placed = j in self._placed  # the take's trajectory; other bones keep the input's own translations
            rotates = ours.has_rotation(j) and not path.copy
            if ours.has_rotation(j) and path.copy:
                out[:, ours.rotation_index[j]] = rows[:, theirs.rotation_index[k]]
            if not (rotates or placed):
                continue
            q, d = _along(theirs, rows, path.down, rotates)
            if path.up:
                q_up, d_up = _along(theirs, rows, path.up, True)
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


def same_rig(input_skeleton: Skeleton, reference_skeleton: Skeleton, pairs: Mapping[str, str]) -> bool:
    """Whether the reference's rig is the input's: every pair of joints by one name, under
    parents that pair too (no joint inserted or left out between), rest directions within
    :data:`SAME_REST_DEG` (their offsets' lengths may differ)."""
    if any(pairs[name] != name for name in pairs):
        return False
    ours, theirs = input_skeleton, reference_skeleton
    for name in pairs:
        p, q = ours.parents[ours.index(name)], theirs.parents[theirs.index(name)]
        if (p < 0) != (q < 0) or (p >= 0 and pairs.get(ours.names[p]) != theirs.names[q]):
            return False
    return RigAlignment().fit(input_skeleton, reference_skeleton, pairs).largest_turn_deg < SAME_REST_DEG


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


class AlignedClip:
    """A reference clip of another rig, read as rows of the input's skeleton (a :class:`ClipSource`):
    each block of the reference converted by a fitted :class:`~motionstyle.rig.RigAlignment`."""

    def __init__(self, reference: ClipSource, alignment: RigAlignment) -> None:
        self.reference, self.alignment = reference, alignment

    @property
    def skeleton(self) -> Skeleton:
        return self.alignment.input_skeleton_

    @property
    def frame_time(self) -> float:
        return self.reference.frame_time

    def chunks(self) -> Iterator[np.ndarray]:
        for rows in self.reference.chunks():
            yield self.alignment.transform(rows)


def check_aligned_posture(reference: ClipSource, alignment: RigAlignment, max_frames: int = 300) -> None:
    """Refuse an alignment whose reference, played on the input's rig as the transfer writes
    it (the input's bones, the aligned rotations), does not keep the reference's world posture
    on its own rig (segment directions, shoulders against hips, trunk lean, knees, feet:
    :func:`motionstyle.posture.posture_problems`; every ``n // max_frames``-th frame).

    Raises
    ------
    SkeletonError
        Naming what differs and the remedies.
    """
    rows = np.concatenate(list(reference.chunks()))
    if len(rows) < 1:
        return
    rows = rows[::-(-len(rows) // max_frames)]
    own = Motion(reference.skeleton, rows, reference.frame_time)
    aligned = Motion(alignment.input_skeleton_, alignment.transform(rows), reference.frame_time)
    up = up_axis(own)
    problems = posture_problems(measure_posture(aligned, up), measure_posture(own, up))
    if problems:
        raise SkeletonError("the reference aligned onto the input's rig does not keep its posture: "
                            + "; ".join(problems) + ". Pair the joints in a joint map (--map FILE) or use a "
                            "reference of the input's rig")


def _along(skeleton: Skeleton, rows: np.ndarray, path: tuple[int, ...],
           rotation: bool) -> tuple[np.ndarray | None, np.ndarray]:
    """Rotation (None: identity; with the last joint's own only if ``rotation``) and position
    of the path's last joint in the frame of the joint above its first (:class:`~motionstyle.fk.Chain`)."""
    _, world, position = Chain(skeleton, path).world(rows, libm=True)
    q = world[:, -1] if rotation else world[:, -2] if len(path) > 1 else None
    return q, position[:, -1]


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
                placed: set[int]) -> list[tuple[np.ndarray, np.ndarray, int, int]]:
    """(input direction, reference direction, branch size, input joint) from joint ``j`` to each
    nearest paired joint below it, on both rigs, in the frames of ``j`` and its partner (``pose_*``:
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
                    found.append((a, b, branch, d))
                    continue
            stack.extend(reversed(ours.children[d]))
    return found


def _best_rotation(directions: list[tuple[np.ndarray, np.ndarray, int, int]]) -> tuple[np.ndarray, int | None]:
    """The quaternion G with ``G · a ≈ b`` for the (a, b, branch, joint) directions: Kabsch
    weighted by bone length, or the shortest arc of the biggest branch's first one if they are
    collinear, with that one's index (None for Kabsch)."""
    a = np.array([d[0] for d in directions])
    b = np.array([d[1] for d in directions])
    weights = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    u, s, vt = np.linalg.svd((weights[:, None] * b).T @ a)
    if s[1] <= 1e-6 * s[0]:
        main = max(range(len(directions)), key=lambda i: directions[i][2])
        return quat_between(a[main], b[main]), main
    fix = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return quat_from_matrix(u @ fix @ vt), None


def _next_bones(ours: Skeleton, partner: np.ndarray, mean_in: tuple[np.ndarray, np.ndarray],
                mean_ref: tuple[np.ndarray, np.ndarray], j: int, c: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(input, reference) vectors of the bones after the one bone from paired joint ``j`` to
    paired joint ``c``: from ``c`` to each nearest paired joint below it, else to its End Site;
    in the frames of ``j`` and its partner in the mean poses ``mean_*``
    (:meth:`RigRest.mean_pose`, End Sites after the joints)."""
    (world_in, at_in), (world_ref, at_ref) = mean_in, mean_ref
    c_ref = int(partner[c])
    found, stack = [], list(reversed(ours.children[c]))
    while stack:
        d = stack.pop()
        if partner[d] >= 0:
            found.append((d, int(partner[d])))
        else:
            stack.extend(reversed(ours.children[d]))
    to_j, to_k = quat_conjugate(world_in[j]), quat_conjugate(world_ref[partner[j]])
    pairs = found or [(len(world_in) + c, len(world_ref) + c_ref)]  # End Sites: NaN where there is none
    out = [(quat_apply(to_j, at_in[d] - at_in[c]), quat_apply(to_k, at_ref[e] - at_ref[c_ref])) for d, e in pairs]
    return [(a, b) for a, b in out if np.isfinite(a).all() and np.isfinite(b).all()]


def _local_between(world: np.ndarray, a: int, j: int, g_a: np.ndarray | None, g_j: np.ndarray | None) -> np.ndarray:
    """The rotation from joint ``a``'s frame (the world for -1) to joint ``j``'s, of world
    rotations ``world`` (n_joints, 4) whose frames are turned by ``g_a`` and ``g_j`` (None: not)."""
    upper = _or_identity(_mul(world[a] if a >= 0 else None, g_a))
    return _or_identity(_mul(quat_conjugate(upper), _mul(world[j], g_j)))


def _rolled(g: np.ndarray, bone: np.ndarray | None, after: list[tuple[np.ndarray, np.ndarray]],
            means: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, float | None]:
    """``g`` turned about the reference ``bone`` (the direction ``g`` aligns; None for a leaf,
    which turns whole) by the roll the rest pose cannot show.

    Where the bones ``after`` it (:func:`_next_bones`) bend off it by :data:`BENT_DEG` or
    more, the roll turns the input's onto the reference's, seen across the bone: an elbow or
    knee bends the same way on both rigs; unchanged under :data:`ROLL_DEG`. Otherwise (a
    leaf, a straight limb) the turn makes the two clips' mean local rotations ``means``
    (aligned reference, input) agree, beyond :data:`TURN_DEG` only. Also returns the turn
    (degrees) left as the styles' difference under that, or None.
    """
    if bone is not None:
        u = bone / np.linalg.norm(bone)
        dot = cross = 0.0
        bent = np.sin(np.radians(BENT_DEG))
        for a, b in after:
            a = quat_apply(g, a)
            a_across, b_across = a - (a @ u) * u, b - (b @ u) * u
            if min(np.linalg.norm(a_across) - bent * np.linalg.norm(a),
                   np.linalg.norm(b_across) - bent * np.linalg.norm(b)) > 0.0:
                dot += float(a_across @ b_across)
                cross += float(np.cross(a_across, b_across) @ u)
        if dot or cross:
            angle = float(np.arctan2(cross, dot))
            if abs(np.degrees(angle)) < ROLL_DEG:
                return g, None
            return quat_multiply(np.append(np.sin(angle / 2.0) * u, np.cos(angle / 2.0)), g), None
    aligned, own = means
    d = quat_multiply(quat_conjugate(aligned), own)  # in the input's frame: g·d takes the aligned mean onto the input's
    if bone is not None:  # only its twist about the bone
        d = _twist(d, quat_apply(quat_conjugate(g), bone / np.linalg.norm(bone)))
    turn = 2.0 * np.degrees(np.arccos(min(1.0, abs(float(d[3])))))
    if turn < TURN_DEG:
        return g, turn
    return quat_multiply(g, d), None


def _twist(q: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The twist of ``q`` about the unit ``axis`` (swing-twist split)."""
    t = np.append((q[:3] @ axis) * axis, q[3])
    norm = np.linalg.norm(t)
    return t / norm if norm > 1e-12 else _IDENTITY.copy()


def _snap(q: np.ndarray, tolerance_deg: float) -> np.ndarray:
    """``q`` with w ≥ 0, or exactly the identity if it turns by less than the tolerance."""
    q = q if q[3] >= 0 else -q
    return _IDENTITY.copy() if 2.0 * np.degrees(np.arccos(min(q[3], 1.0))) < tolerance_deg else q


def _recipe(ours: Skeleton, theirs: Skeleton, partner: np.ndarray, above: np.ndarray, g: np.ndarray,
          j: int, rest: RigRest) -> JointRecipe:
    """The recipe of paired input joint ``j`` (see :class:`JointRecipe`)."""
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
    unpaired: list[int] = []  # the input joints between a and j, top down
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
    return JointRecipe(j, left, right, up, down, shift, same and copies)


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
    posed : ndarray of shape (n_joints, 4) or None
        The mean local rotation of every joint, steady or not (None: only the rest is known);
        its :meth:`mean_pose` shows which way the clip's elbows and knees bend.
    spread : ndarray of shape (n_joints,) or None
        How far (degrees, root mean square) each joint's rotations stray from turning about one
        axis: about 0 for a hinge (a knee) or a joint that hardly moves.
    """

    rotations: np.ndarray
    translations: np.ndarray
    posed: np.ndarray | None = None
    spread: np.ndarray | None = None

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
        posed, spread = np.tile(_IDENTITY, (skeleton.n_joints, 1)), np.zeros(skeleton.n_joints)
        rest = cls(np.tile(_IDENTITY, (skeleton.n_joints, 1)), np.array(skeleton.offsets, dtype=np.float64),
                   posed, spread)
        if frames and turning:
            means = rotation_from_scatter(scatter)
            posed[turning] = means
            # rotations about one axis lie on a great circle: two of the scatter's eigenvalues hold them
            off = np.clip(np.linalg.eigvalsh(scatter / frames)[:, :2].sum(axis=1), 0.0, 1.0)
            spread[turning] = 2.0 * np.degrees(np.arcsin(np.sqrt(off)))
            if steady_deg is not None:  # the scatter's top eigenvalue per frame is the mean cos² of half the angle off
                near = np.einsum("ja,jab,jb->j", means, scatter, means) / frames
                means[near < np.cos(np.radians(steady_deg) / 2.0) ** 2] = _IDENTITY
            rest.rotations[turning] = means
        if frames and placed:
            rest.translations[placed] = sums / frames
        return rest

    def rows(self, skeleton: Skeleton, turned: np.ndarray) -> np.ndarray:
        """One channel row of ``skeleton``: these translations in the position channels, these
        rotations on the joints where ``turned`` is True (Euler, nearest zero), zero rotations
        elsewhere."""
        row = np.zeros(skeleton.n_channels)
        for j in range(skeleton.n_joints):
            if len(skeleton.position_axes(j)) == 3:
                row[skeleton.position_xyz(j)] = self.translations[j]
        turning = [j for j in range(skeleton.n_joints) if turned[j] and skeleton.has_rotation(j)
                   and not np.array_equal(self.rotations[j], _IDENTITY)]
        if turning:
            orders = tuple(skeleton.rotation_order(j) for j in turning)
            angles = quat_to_euler_near(self.rotations[None, turning], orders, np.zeros((1, len(turning), 3)))
            row[skeleton.rotation_index[turning]] = angles[0]
        return row

    def mean_pose(self, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (n_joints, 4) and positions of the joints and then their End Sites
        (n_joints + n_joints, 3; NaN where a joint has none) with these translations and the
        clip's mean rotations (:attr:`posed`) on every joint."""
        everything = np.zeros(skeleton.n_joints, dtype=bool)
        world, positions = self.pose(skeleton, everything, self.posed if self.posed is not None else self.rotations)
        ends = np.array([np.full(3, np.nan) if e is None else positions[j] + quat_apply(world[j], np.asarray(e))
                         for j, e in enumerate(skeleton.end_sites)]).reshape(-1, 3)
        return world, np.concatenate([positions, ends])

    def pose(self, skeleton: Skeleton, keep: np.ndarray,
             rotations: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (n_joints, 4) and positions (n_joints, 3) with these translations,
        these rotations (or ``rotations``) on joints where ``keep`` is False and zero rotations
        where it is True."""
        chosen = self.rotations if rotations is None else rotations
        world = np.tile(_IDENTITY, (skeleton.n_joints, 1))
        positions = np.zeros((skeleton.n_joints, 3))
        for j, p in enumerate(skeleton.parents):
            local = _IDENTITY if keep[j] else chosen[j]
            above = world[p] if p >= 0 else _IDENTITY
            positions[j] = (positions[p] if p >= 0 else 0.0) + quat_apply(above, self.translations[j])
            world[j] = quat_multiply(above, local)
        return world, positions
