"""The coordinates the PCA sees: the paper's Euler channels, or each joint's tangent space.

METHOD.md, "Rotation spaces". A pair's K rotation channels keep their columns in both spaces
(A's column order): in ``euler`` they hold the channels themselves (radians, continuous
along time, B on A's branch); in ``tangent`` the three columns of a joint with three
rotation channels hold ``v = log(R̄ᵀ R)``, its rotation relative to the intrinsic mean of
both clips' analysis frames, and joints with one or two rotation channels keep their Euler
channels. The PCA, σ, the terms and the recipes run on these rows unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..align.modes import sample_frames
from ..rotations.blocks import blocks
from ..cleanup.limits import BlockBasis
from ..errors import PcaBlendError
from ..rotations import so3
from ..rotations.continuity import make_continuous, nearest_triples
from ..rotations.euler import euler_to_matrix, matrix_to_euler, nearest_branch

SPACES = ("tangent", "euler")
DEFAULT_SPACE = "tangent"


@dataclass(frozen=True)
class Layout:
    """The analysis' K rotation channels, in A's column order, and which joints they belong to."""

    labels: tuple[str, ...]  # K channel labels, e.g. 'Hips.Zrotation'
    joints: tuple[str, ...]  # joints with three rotation channels, in channel order
    orders: tuple[str, ...]  # their rotation orders (file order, e.g. 'ZXY')
    triple_columns: np.ndarray  # (J3, 3) their columns among the K
    single_columns: np.ndarray  # columns of joints with one or two rotation channels

    @property
    def channel_count(self) -> int:
        return len(self.labels)

    def joint_index(self, name: str) -> int | None:
        """Index among ``joints`` of a joint with three rotation channels, or None."""
        return self.joints.index(name) if name in self.joints else None


def layout_of(skeleton) -> Layout:
    """The layout of a skeleton's rotation channels (a `Skeleton` of the clip whose order counts)."""
    all_labels = skeleton.channel_labels()
    labels = tuple(all_labels[i] for i in skeleton.rotation_columns())
    joints, orders, triples, singles = [], [], [], []
    for name, order, columns in skeleton.rotation_triples():
        if len(columns) == 3:
            joints.append(name)
            orders.append(order)
            triples.append(columns)
        else:
            singles.extend(columns)
    return Layout(labels, tuple(joints), tuple(orders), np.array(triples, dtype=int).reshape(-1, 3),
                  np.array(singles, dtype=int))


@dataclass(frozen=True)
class Poses:
    """A clip's rotations as the analysis reads them: per frame the K Euler channels
    (continuous along time) and the rotation matrices of the joints with three channels."""

    angles: np.ndarray  # (F, K) radians
    rotations: np.ndarray  # (F, J3, 3, 3), local, in the file's convention

    @property
    def frame_count(self) -> int:
        return int(self.angles.shape[0])


def _triples_view(layout: Layout, rows: np.ndarray) -> np.ndarray | None:
    """(F, J3, 3) a view of the (F, K) rows' triple columns (``rows[:, triple_columns]``
    without the copy), where those columns are one run in joint order (as in most files);
    None otherwise."""
    columns = layout.triple_columns
    if rows.ndim != 2 or columns.size == 0:
        return None
    start = int(columns[0, 0])
    if not np.array_equal(columns, start + np.arange(columns.size).reshape(columns.shape)):
        return None
    view = rows[:, start:start + columns.size].reshape(rows.shape[0], *columns.shape)
    return view if np.shares_memory(view, rows) else None


def _order_groups(layout: Layout) -> list[tuple[str, list[int] | slice, np.ndarray]]:
    """Each rotation order of the layout's joints with three channels: the order, those joints
    (a slice where they are all of them, which indexes without a copy) and their columns."""
    groups = []
    for order in sorted(set(layout.orders)):
        joints = [j for j, o in enumerate(layout.orders) if o == order]
        chosen = slice(None) if len(joints) == len(layout.orders) else joints
        groups.append((order, chosen, layout.triple_columns[joints]))
    return groups


def poses_from_angles(layout: Layout, angles: np.ndarray) -> Poses:
    """Poses whose rotations are the Euler channels' (file order, R = R_0 R_1 R_2)."""
    angles = np.asarray(angles, dtype=float)
    rotations = np.empty((angles.shape[0], len(layout.joints), 3, 3))
    groups = _order_groups(layout)
    for part in blocks(angles.shape[0], len(layout.joints)):  # a block of frames at a time
        for order, joints, columns in groups:
            rotations[part, joints] = euler_to_matrix(angles[part][:, columns], order)
    return Poses(angles, rotations)


def joints_taken_from(layout: Layout, poses: Poses, source: Poses, joints) -> Poses:
    """``poses`` with the named joints' channels and rotations those of ``source`` (the same
    frames): where one clip leaves a joint unanimated and the other moves it, the pair then
    agrees there and any blend keeps the moving one's motion."""
    names = set(joints)
    columns = [k for k, label in enumerate(layout.labels) if label.rsplit(".", 1)[0] in names]
    triples = [j for j, name in enumerate(layout.joints) if name in names]
    if not columns:
        return poses
    angles, rotations = poses.angles.copy(), poses.rotations.copy()
    angles[:, columns] = source.angles[:, columns]
    rotations[:, triples] = source.rotations[:, triples]
    return Poses(angles, rotations)


def nearest_angles(layout: Layout, rotations: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(F, K) ``reference`` with each joint's triple replaced by the Euler triple of
    ``rotations`` nearest it (the same rotation, on the reference's branch)."""
    angles = np.array(reference, dtype=float)
    groups = _order_groups(layout)
    for part in blocks(angles.shape[0], len(layout.joints)):  # a block of frames at a time
        block = angles[part]
        for order, joints, columns in groups:
            block[:, columns] = nearest_triples(rotations[part, joints], order, block[:, columns])
    return angles


def seam_row(layout: Layout, poses: Poses) -> np.ndarray:
    """(K,) the first frame's channels on the branch nearest the last frame's: what follows
    the last frame of a loop, so that angles interpolated across the seam stay continuous."""
    last = poses.angles[-1:]
    row = nearest_angles(layout, poses.rotations[:1], last)
    row[:, layout.single_columns] = nearest_branch(poses.angles[:1, layout.single_columns],
                                                   last[:, layout.single_columns])
    return row[0]


def sample_poses(layout: Layout, poses: Poses, positions: np.ndarray, *, cyclic: bool, slerp: bool,
                 euler: bool = True) -> Poses:
    """Poses at fractional frame positions: channels interpolated linearly (across the seam
    of a loop with `seam_row`), rotations by slerp where ``slerp`` (the tangent space) or as
    the interpolated channels' rotations (the Euler space). Without ``euler`` (with ``slerp``)
    only the lone channels are interpolated and the columns of the joints with three are NaN:
    for a tangent space's `encode`, which replaces them with the slerped rotations' logs."""
    positions = np.asarray(positions, dtype=float)
    if slerp and not euler:
        singles = layout.single_columns
        angles = np.full((positions.shape[0], poses.angles.shape[1]), np.nan)
        if singles.size:  # each column interpolated on its own: the same values as all of them together
            lone = poses.angles[:, singles]
            if cyclic:
                extended = np.vstack([lone, seam_row(layout, poses)[singles]])
                angles[:, singles] = sample_frames(extended, np.mod(positions, poses.frame_count))
            else:
                angles[:, singles] = sample_frames(lone, positions)
        return Poses(angles, so3.sample_rotations(poses.rotations, positions, cyclic=cyclic))
    if cyclic:
        count = poses.frame_count
        wrapped = np.mod(positions, count)
        extended = np.vstack([poses.angles, seam_row(layout, poses)])
        angles = sample_frames(extended, wrapped)  # position F - 1 + t runs into the seam row
    else:
        angles = sample_frames(poses.angles, positions)
    if not slerp:
        return poses_from_angles(layout, angles)
    rotations = so3.sample_rotations(poses.rotations, positions, cyclic=cyclic)
    return Poses(nearest_angles(layout, rotations, angles) if euler else angles, rotations)


def rows_taken_from(layout: Layout, rows: np.ndarray, source: np.ndarray, joints) -> np.ndarray:
    """`joints_taken_from` on rows of a space (a joint's coordinates are its own columns in
    every space): ``rows`` with the named joints' columns those of ``source``."""
    names = set(joints)
    columns = [k for k, label in enumerate(layout.labels) if label.rsplit(".", 1)[0] in names]
    if not columns:
        return rows
    rows = rows.copy()
    rows[:, columns] = source[:, columns]
    return rows


class EulerSpace:
    """The paper's space: the Euler channels themselves."""

    name = "euler"
    slerp = False

    def __init__(self, layout: Layout):
        self.layout = layout

    def encode(self, poses: Poses) -> np.ndarray:
        return np.array(poses.angles, dtype=float)

    def decode(self, rows: np.ndarray) -> Poses:
        return poses_from_angles(self.layout, rows)

    def decode_rotations(self, rows: np.ndarray) -> np.ndarray:
        """(F, J3, 3, 3) the rotations of `decode`, without its Euler channels."""
        return poses_from_angles(self.layout, rows).rotations

    def coordinate_labels(self) -> tuple[str, ...]:
        return self.layout.labels

    def limit_basis(self, *rows: np.ndarray) -> None:
        """Joint limits hold each Euler channel on its own (no change of basis)."""
        return None


class TangentSpace:
    """Each joint's rotation as a rotation vector in the tangent space at its intrinsic mean."""

    name = "tangent"
    slerp = True

    def __init__(self, layout: Layout, means: np.ndarray):
        self.layout = layout
        self.means = np.asarray(means, dtype=float)  # (J3, 3, 3) the Karcher mean of each joint
        if self.means.shape != (len(layout.joints), 3, 3):
            raise PcaBlendError(f"a tangent space needs one mean rotation per joint, got shape {self.means.shape}")

    @classmethod
    def fit(cls, layout: Layout, *poses: Poses) -> TangentSpace:
        """The space at the Karcher mean of each joint over all frames of ``poses`` (both
        clips' analysis frames)."""
        return cls(layout, so3.karcher_mean([p.rotations for p in poses]))

    def encode(self, poses: Poses) -> np.ndarray:
        layout = self.layout
        angles = np.asarray(poses.angles, dtype=float)
        rows = np.empty(angles.shape)
        rows[:, layout.single_columns] = angles[:, layout.single_columns]
        triples = _triples_view(layout, rows)
        if triples is not None:  # the logs written straight into the rows (no (F, J3, 3) copy)
            so3.log_relative(self.means, poses.rotations, out=triples)  # a block at a time
        else:
            rows[:, layout.triple_columns] = so3.log_relative(self.means, poses.rotations)
        return rows

    def decode_rotations(self, rows: np.ndarray) -> np.ndarray:
        """(F, J3, 3, 3) the rotations R̄ exp(v) of `decode`, without its Euler channels (the
        figures need no more, and the channels cost more than the rotations)."""
        rows = np.asarray(rows, dtype=float)
        triples = _triples_view(self.layout, rows)
        vectors = rows[:, self.layout.triple_columns] if triples is None else triples
        return so3.exp_from(self.means, vectors)  # a block at a time

    def decode(self, rows: np.ndarray) -> Poses:
        """Rotations R̄ exp(v); each joint's Euler channels continuous along time."""
        rows = np.asarray(rows, dtype=float)
        rotations = self.decode_rotations(rows)
        layout = self.layout
        angles = np.empty(rows.shape)
        angles[:, layout.single_columns] = rows[:, layout.single_columns]
        triples = _triples_view(layout, angles)
        for order, joints, columns in _order_groups(layout):
            euler = matrix_to_euler(rotations[:, joints], order)
            if triples is not None and joints == slice(None):  # one order: written straight into the angles
                make_continuous(euler, order, out=triples)
            else:
                angles[:, columns] = make_continuous(euler, order)
        return Poses(angles, rotations)

    def limit_basis(self, *rows: np.ndarray) -> BlockBasis:
        """Each joint's principal axes over ``rows`` (both inputs), so that joint limits hold
        a knee along the axis it bends about rather than along x, y and z; lone Euler
        channels keep their own axis."""
        stacked = np.concatenate(rows, axis=0)
        blocks = []
        for columns in self.layout.triple_columns:
            values = stacked[:, columns] - stacked[:, columns].mean(axis=0)
            _, vectors = np.linalg.eigh(values.T @ values)
            blocks.append((np.asarray(columns), vectors[:, ::-1]))
        return BlockBasis(tuple(blocks))

    def coordinate_labels(self) -> tuple[str, ...]:
        labels = list(self.layout.labels)
        for joint, columns in zip(self.layout.joints, self.layout.triple_columns):
            for axis, column in zip("xyz", columns):
                labels[column] = f"{joint}.v{axis}"
        return tuple(labels)
