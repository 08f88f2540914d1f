"""Long arrays a block at a time along their first axis (frames).

The element-wise chains of the rotation maths (exp, log, Euler angles, geodesic angles)
make a dozen temporaries each; on a 100k-frame clip every one of them is a clip-long array
(16 MB a component at 20 joints) that runs out of the cache, and numpy then waits on memory.
A block of about BLOCK_ITEMS items keeps them in the cache; each item is computed as before,
so the values are the same bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterator
from math import prod

BLOCK_ITEMS = 4096  # items (rotations, joint frames) per block: a few dozen 32 kB temporaries


def blocks(count: int, per_row: int = 1, items: int = BLOCK_ITEMS) -> Iterator[slice]:
    """Slices covering range(count), each of about ``items`` items at ``per_row`` items a row."""
    step = max(1, items // max(1, per_row))
    return (slice(start, min(start + step, count)) for start in range(0, count, step))


def leading_blocks(batch_shape: tuple[int, ...], items: int = BLOCK_ITEMS) -> Iterator:
    """Index of blocks along the first axis of an array with leading ``batch_shape`` (the
    item dimensions after it are left whole); a single Ellipsis for an empty batch shape."""
    if not batch_shape:
        return iter((Ellipsis,))
    return blocks(batch_shape[0], prod(batch_shape[1:]), items)
