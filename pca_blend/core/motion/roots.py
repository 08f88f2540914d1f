"""Where a skeleton starts: its top joint."""

from __future__ import annotations

from ..errors import PcaBlendError
from .clip import Skeleton


def top_joint(skeleton: Skeleton) -> int:
    """Index of the skeleton's top joint (a BVH file has one ROOT; were there more, the first)."""
    for index, joint in enumerate(skeleton.joints):
        if joint.parent < 0:
            return index
    raise PcaBlendError("the skeleton has no top joint (every joint has a parent)")
