"""Render the README's picture of "Your own character": the Fox's Walk, Run and their blend.

    python tools/fox_picture.py [RIGS_DIR] [OUT.jpg]

RIGS_DIR defaults to $PCA_BLEND_RIGS_DIR, else the rigs folder beside $PCA_BLEND_MOCAP_DIR
(as the tests find it), else ../shared/rigs; OUT to docs/fox_blend.jpg.

Runs what a user does in the panel: the Fox imported with Blender's glTF importer, A = its
Walk, B = its Run (one armature, two actions), base A, the default settings, Target "Onto
the base rig", Bake Blend. Then each of the three tracks (Walk, Run, the blend) is soloed in
turn and the Fox's own mesh rendered with Cycles at four phases of its cycle; the rows are
Walk, Run and the blend. The Fox: model by PixelMannen (CC0), rigging and animation by
@tomkranis (CC BY 4.0), glTF conversion by @AsoboStudio and @scurest (CC BY 4.0).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="pca_blend_picture_"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Vector  # noqa: E402

PHASES = (0.0, 0.25, 0.5, 0.75)  # of each clip's cycle, one column each
TILE = (240, 150)  # pixels
LENGTHS = {"Walk": 18.0, "Run": 27.8}  # frames of the glTF actions in a 24 fps scene (rigs/README.md)


def _action(name: str):
    return next(a for a in bpy.data.actions if a.name in (name, f"{name}_root"))


def _stage(scene) -> None:
    """A camera from the Fox's left and in front, a sun, a light grey world; Cycles on the CPU."""
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(camera)
    camera.location = (-230.0, -100.0, 50.0)
    camera.rotation_euler = (Vector((0.0, 0.0, 35.0)) - camera.location).to_track_quat('-Z', 'Y').to_euler()
    scene.camera = camera
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    scene.collection.objects.link(sun)
    sun.rotation_euler, sun.data.energy = (0.8, 0.2, -0.6), 4.0
    scene.world = bpy.data.worlds.new("world")
    if scene.world.node_tree is None:  # Blender 5 makes worlds with nodes (and deprecates use_nodes)
        scene.world.use_nodes = True
    background = scene.world.node_tree.nodes["Background"]
    background.inputs[0].default_value, background.inputs[1].default_value = (0.9, 0.9, 0.92, 1.0), 0.8
    scene.render.engine, scene.cycles.device, scene.cycles.samples = 'CYCLES', 'CPU', 32
    scene.cycles.use_denoising = True  # flat areas stay flat (and the PNG small)
    scene.render.resolution_x, scene.render.resolution_y = TILE


def _render(scene, frame: float, folder: str) -> np.ndarray:
    """(h, w, 4) the scene rendered at `frame`, bottom row first (as Blender keeps pixels)."""
    scene.frame_set(int(frame), subframe=frame - int(frame))
    scene.render.filepath = os.path.join(folder, "tile.png")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath)
    pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    shape = (image.size[1], image.size[0], 4)
    bpy.data.images.remove(image)
    return pixels.reshape(shape)


def main(rigs: Path, out: Path) -> None:
    import pca_blend.blender as layer
    from pca_blend.blender import workflow

    layer.register()
    try:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.import_scene.gltf(filepath=str(rigs / "Fox.glb"))
        fox = bpy.data.objects["root"]
        scene = bpy.context.scene
        settings = scene.pca_blend
        settings.source_a = settings.source_b = fox
        settings.action_a, settings.action_b = _action("Walk"), _action("Run")
        settings.base, settings.target = 'A', 'BASE'
        baked = workflow.bake_scene(bpy.context)
        print(f"baked {baked.action.name!r} onto {fox.name!r}")
        _stage(scene)
        tracks = fox.animation_data.nla_tracks
        rows = [(tracks[_action("Walk").name], LENGTHS["Walk"]), (tracks[_action("Run").name], LENGTHS["Run"]),
                (tracks[baked.action.name], LENGTHS["Walk"])]  # the blend keeps its base's (Walk's) timeline
        with tempfile.TemporaryDirectory() as folder:
            sheet = []
            for track, length in rows:
                track.is_solo = True
                start = track.strips[0].frame_start
                sheet.append(np.concatenate([_render(scene, start + phase * length, folder) for phase in PHASES],
                                            axis=1))
        pixels = np.concatenate(sheet[::-1], axis=0)  # bottom row first
        image = bpy.data.images.new("fox_blend", pixels.shape[1], pixels.shape[0], alpha=False)
        image.pixels.foreach_set(pixels.ravel())
        scene.render.image_settings.file_format, scene.render.image_settings.color_mode = 'JPEG', 'RGB'
        scene.render.image_settings.quality = 85  # a third of the PNG's bytes, no visible loss
        image.save_render(str(out), scene=scene)
        print(f"wrote {out}")
    finally:
        layer.unregister()


def default_rigs_dir() -> Path:
    if os.environ.get("PCA_BLEND_RIGS_DIR"):
        return Path(os.environ["PCA_BLEND_RIGS_DIR"])
    if os.environ.get("PCA_BLEND_MOCAP_DIR"):
        return Path(os.environ["PCA_BLEND_MOCAP_DIR"]).parent / "rigs"
    return ROOT.parent / "shared" / "rigs"


if __name__ == "__main__":
    arguments = sys.argv[1:]
    rigs = Path(arguments[0]) if arguments else default_rigs_dir()
    if not (rigs / "Fox.glb").is_file():
        sys.exit(f"fox_picture: no Fox.glb in {str(rigs)!r}: give the rigs folder")
    main(rigs, Path(arguments[1]) if len(arguments) > 1 else ROOT / "docs" / "fox_blend.jpg")
