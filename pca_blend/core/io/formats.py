"""Which kind of file a path names, from its extension: what the batch command reads and writes.

Inputs: .fbx, .glb, .gltf and .blend go to Blender's own importers; any other name is read as
BVH (as 0.1 read every input). Outputs: .bvh, .glb, .gltf, .fbx and .blend, each with its
writer; any other name is written as BVH, as 0.1 wrote every output.
"""

from __future__ import annotations

import os

from .inputs import check_input_file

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
    """The writer an output's extension picks: 'BVH', 'glTF binary', 'glTF', 'FBX' or '.blend'
    (any other name: BVH)."""
    return OUTPUT_KINDS.get(_extension(path), "BVH")
