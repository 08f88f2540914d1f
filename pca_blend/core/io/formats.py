"""Which kind of file a path names, from its extension: what the batch command reads and writes.

Inputs: .fbx, .glb, .gltf and .blend go to Blender's own importers; any other name is read as
BVH (as 0.1 read every input). Outputs: .bvh, .glb, .gltf, .fbx and .blend, each with its
writer; any other extension is refused before any work.
"""

from __future__ import annotations

import os

from ..errors import PcaBlendError
from .inputs import check_input_file
from .messages import quote

INPUT_KINDS = {".fbx": "FBX", ".glb": "glTF", ".gltf": "glTF", ".blend": ".blend"}  # any other: BVH
OUTPUT_KINDS = {".bvh": "BVH", ".glb": "glTF binary", ".gltf": "glTF", ".fbx": "FBX", ".blend": ".blend"}


def _extension(path: str | os.PathLike) -> str:
    return os.path.splitext(os.fsdecode(path))[1].lower()


def input_kind(path: str | os.PathLike) -> str:
    """'BVH', 'FBX', 'glTF' or '.blend', from the file name's extension (any other: BVH)."""
    return INPUT_KINDS.get(_extension(path), "BVH")


def check_input(path: str | os.PathLike) -> None:
    """Refuse an input that is not a regular file pca_blend can read (`check_input_file`)."""
    check_input_file(path, kind=input_kind(path))


def output_kind(path: str | os.PathLike) -> str:
    """The writer an output's extension picks: 'BVH', 'glTF binary', 'glTF', 'FBX' or '.blend'."""
    extension = _extension(path)
    kind = OUTPUT_KINDS.get(extension)
    if kind is None:
        named = quote(extension) if extension else "no extension"
        raise PcaBlendError(f"-o {quote(path)}: pca_blend writes {', '.join(OUTPUT_KINDS)} files, and {named} "
                            "is none of them")
    return kind
