"""Do two clips share a skeleton? Joints are matched by name; layouts must agree."""

from __future__ import annotations

import numpy as np

from ..motion.clip import Clip
from ..errors import PcaBlendError

MAX_DIFFERENCES_SHOWN = 3


def layout_differences(clip_a: Clip, clip_b: Clip) -> list[str]:
    """Every way the two hierarchies differ in joints, channel layout or rotation order."""
    joints_a = {j.name: j for j in clip_a.skeleton.joints}
    joints_b = {j.name: j for j in clip_b.skeleton.joints}
    differences = []
    for name in joints_a:
        if name not in joints_b:
            differences.append(f"joint '{name}' is in A but not in B")
    for name in joints_b:
        if name not in joints_a:
            differences.append(f"joint '{name}' is in B but not in A")
    for name, joint_a in joints_a.items():
        joint_b = joints_b.get(name)
        if joint_b is None:
            continue
        order_a, order_b = joint_a.rotation_order, joint_b.rotation_order
        if order_a != order_b:
            differences.append(
                f"joint '{name}' rotates {order_a or 'not at all'} in A but {order_b or 'not at all'} in B"
            )
        elif joint_a.channels != joint_b.channels:
            differences.append(
                f"joint '{name}' has channels {' '.join(joint_a.channels)} in A "
                f"but {' '.join(joint_b.channels)} in B"
            )
    return differences


def check_same_layout(clip_a: Clip, clip_b: Clip) -> None:
    """Raise naming the first differences if the clips cannot be blended channel by channel."""
    differences = layout_differences(clip_a, clip_b)
    if differences:
        shown = "; ".join(differences[:MAX_DIFFERENCES_SHOWN])
        more = len(differences) - MAX_DIFFERENCES_SHOWN
        suffix = f" (and {more} more)" if more > 0 else ""
        raise PcaBlendError(
            f"the skeletons of A ({clip_a.source or clip_a.name}) and B "
            f"({clip_b.source or clip_b.name}) differ: {shown}{suffix}"
        )


def rotation_columns_matching(reference: Clip, other: Clip) -> np.ndarray:
    """Rotation columns of `other`, ordered to line up with `reference`'s rotation columns.

    The layouts must already agree (`check_same_layout`); only the joint order may differ.
    """
    columns_by_label = {label: i for i, label in enumerate(other.skeleton.channel_labels())}
    reference_labels = reference.skeleton.channel_labels()
    return np.array(
        [columns_by_label[reference_labels[i]] for i in reference.skeleton.rotation_columns()], dtype=int
    )
