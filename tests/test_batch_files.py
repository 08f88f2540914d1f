"""The batch command on files with several actions: FBX, glTF, .blend and Z-up BVH in, any writer out.

The inputs are made here through Blender's own exporters (`file_fixtures`): the samples on a
character with quaternion bones, Blender's bone rolls, a ``mixamorig:`` prefix and a skinned
mesh, keyed at 30 fps; one .glb, .gltf, .fbx and .blend holding both walks as two actions of
one armature, and each walk as a Z-up BVH of Blender's exporter. Runs go through
`cli.main` in this process (the whole command, a few tenths of a second each); a few run as
a user does, in a subprocess.
"""

import hashlib
import os
import re
import subprocess
import sys
import tempfile

import numpy as np
import pytest

import file_fixtures as ff
from conftest import ROOT, SAMPLE_DIR, mocap_dir
from helpers import max_rotation_difference_by_name_deg
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.motion.axes import find_up_axis

pytestmark = pytest.mark.blender

ROTATION_TOLERANCE_DEG = 0.05
GLTF_TOLERANCE_DEG = np.degrees(1e-4)  # 1e-4 rad
IDENTITY = ("--recipe", "eq13", "--no-foot-lock", "--no-clamp")  # eq13 at n = K gives B
KINDS = ("glb", "gltf", "fbx", "blend")
GLTF_NAME = r"(?:_Char)?"  # Blender 4.2's glTF importer names an animation's action 'walk_a_Char'


@pytest.fixture(scope="module")
def made(bpy_module, tmp_path_factory):
    """The character's files (made in a process of their own) and the walks keyed into them."""
    sources = [SAMPLE_DIR / "walk_a.bvh", SAMPLE_DIR / "walk_b.bvh"]
    paths = ff.character_files(tmp_path_factory.mktemp("character"), sources)
    return ff.Character("Char", ("walk_a", "walk_b"), ff.keyed_clips(sources)), paths


def batch(*args) -> int:
    """The batch command in this process; returns its exit status. (glTF outputs go through
    `batch_process`: the test process never loads Blender's glTF exporter, see `file_fixtures`.)"""
    from pca_blend import cli

    return cli.main([str(a) for a in args])


def batch_process(*args, folder) -> subprocess.CompletedProcess:
    """The batch command as a user runs it: `python -m pca_blend ARGS`."""
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(folder / "blender_user"), PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "pca_blend", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def error_line(capfd) -> str:
    lines = [line for line in capfd.readouterr().err.splitlines() if "error" in line]
    assert len(lines) == 1, lines
    return lines[0]


def k_of(clip) -> int:
    return int(clip.skeleton.rotation_columns().size)


def read_pair(bpy, path_a, path_b, action_a=None, action_b=None, base="b"):
    """The two sources as the batch reads them (same functions), in a fresh session."""
    from pca_blend.blender import files

    loaded = files.load_inputs(bpy.context, str(path_a), str(path_b))
    source_a = files.pick_source(loaded[0], "A", None, action_a)
    source_b = files.pick_source(loaded[1], "B", None, action_b)
    return files.read_pair(bpy.context, *loaded, source_a, source_b, base)


def open_result(bpy, path):
    """(result armature, its action read as a clip) of a saved .blend."""
    from pca_blend.blender import channels, compat, pipeline

    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    obj = next(o for o in bpy.data.objects if o.get(pipeline.RESULT_PROPERTY))
    return obj, channels.read_action(obj, compat.assigned_action(obj))


def digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def root_positions(clip):
    index = 0
    joint = clip.skeleton.joints[index]
    columns = [c for c, name in zip(clip.skeleton.channel_columns(index), joint.channels) if name.endswith("position")]
    return clip.motion[:, columns]


# --- reading the files ------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_each_file_reads_back_as_the_walks_keyed_into_it(made, empty_blender, kind):
    character, paths = made
    read = read_pair(empty_blender, paths[kind], paths[kind], "walk_a", "walk_b")
    for clip, keyed in ((read.clip_a, character.clips[0]), (read.clip_b, character.clips[1])):
        assert clip.frame_count == keyed.frame_count
        assert clip.frame_time == pytest.approx(1 / 30, rel=1e-5)
        assert max_rotation_difference_by_name_deg(clip, keyed) < ROTATION_TOLERANCE_DEG
        np.testing.assert_allclose(root_positions(clip), root_positions(keyed), atol=1e-3)  # cm
    assert {j.rotation_order for j in read.clip_b.skeleton.joints} == {"ZXY"}  # quaternion bones


def test_gltf_keys_come_back_every_0_8_frames_of_a_24_fps_scene(made, empty_blender):
    _, paths = made
    read = read_pair(empty_blender, paths["glb"], paths["glb"], "walk_a", "walk_b")
    assert empty_blender.context.scene.render.fps == 24
    np.testing.assert_allclose(np.diff(read.frames_b), 0.8, atol=1e-4)


def test_fbx_leaf_bones_are_dropped_against_a_rig_without_them(made, empty_blender, capfd, tmp_path):
    character, paths = made
    read = read_pair(empty_blender, paths["fbx"], paths["glb"], "walk_a", "walk_b")
    assert sorted(read.dropped_a) == sorted(ff.PREFIX + name for name in
                                             ("Head_end", "LeftHand_end", "RightHand_end", "LeftToeBase_end",
                                              "RightToeBase_end"))
    assert read.dropped_b == () and set(read.clip_a.skeleton.joint_names) == set(read.clip_b.skeleton.joint_names)
    assert any("helper leaf bones" in note for note in read.notes)
    out = tmp_path / "out.bvh"
    assert batch(paths["fbx"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_b", "-o", out) == 0
    assert "helper leaf bones" in capfd.readouterr().err
    assert len(read_bvh(out).skeleton.joints) == len(character.clips[0].skeleton.joints)


# --- blending them: the same file twice, two actions ------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_two_actions_of_one_file_blend_and_n_equal_k_gives_b_on_the_rig(made, empty_blender, tmp_path, kind):
    _, paths = made
    read = read_pair(empty_blender, paths[kind], paths[kind], "walk_a", "walk_b")
    out = tmp_path / "out.blend"
    assert batch(paths[kind], paths[kind], "--action-a", "walk_a", "--action-b", "walk_b", "-o", out,
                 *IDENTITY, "--n", k_of(read.clip_b)) == 0
    obj, result = open_result(empty_blender, out)
    assert result.clip.frame_count == read.clip_b.frame_count
    assert max_rotation_difference_by_name_deg(result.clip, read.clip_b) < ROTATION_TOLERANCE_DEG
    # keyed on B's own timeline, so it plays at B's rate in the saved scene
    np.testing.assert_allclose(result.frames, read.frames_b, atol=1e-3)
    assert result.clip.frame_time == pytest.approx(read.clip_b.frame_time, rel=1e-5)


def test_base_a_keeps_as_layout_and_gives_a_back(made, empty_blender, tmp_path):
    _, paths = made
    read = read_pair(empty_blender, paths["fbx"], paths["glb"], "walk_a", "walk_b", base="a")
    out = tmp_path / "out.bvh"
    assert batch(paths["fbx"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_b", "--base", "a",
                 "--recipe", "eq10", "--no-foot-lock", "--no-clamp", "--n", k_of(read.clip_a), "-o", out) == 0
    written = read_bvh(out)
    assert written.skeleton.joint_names == read.clip_a.skeleton.joint_names
    assert max_rotation_difference_by_name_deg(written, read.clip_a) < ROTATION_TOLERANCE_DEG


def test_an_armature_alone_in_an_fbx_blends_its_takes(made, empty_blender, tmp_path):
    # No mesh, so no bind pose: Blender's importer takes the exported frame's pose as rest.
    # The clips are then read against that rest; the pair still blends, and n = K gives B.
    _, paths = made
    read = read_pair(empty_blender, paths["bare_fbx"], paths["bare_fbx"], "walk_a", "walk_b")
    out = tmp_path / "out.blend"
    assert batch(paths["bare_fbx"], paths["bare_fbx"], "--action-a", "walk_a", "--action-b", "walk_b", "-o", out,
                 *IDENTITY, "--n", k_of(read.clip_b)) == 0
    _, result = open_result(empty_blender, out)
    assert max_rotation_difference_by_name_deg(result.clip, read.clip_b) < ROTATION_TOLERANCE_DEG


# --- the writers ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def written(made, tmp_path_factory, bpy_module):
    """One blend of the .glb's two walks written by every writer, and the result as baked."""
    _, paths = made
    folder = tmp_path_factory.mktemp("written")
    args = (paths["glb"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_b", "--recipe", "eq11",
            "--n", "6")
    outputs = {kind: folder / f"out.{kind}" for kind in ("bvh", "glb", "gltf", "fbx", "blend")}
    for kind, path in outputs.items():
        if kind in ("glb", "gltf"):
            done = batch_process(*args, "-o", path, folder=tmp_path_factory.mktemp("user"))
            assert done.returncode == 0, done.stderr
        else:
            assert batch(*args, "-o", path) == 0
    _, reference = open_result(bpy_module, outputs["blend"])
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
    return outputs, reference


def test_every_output_kind_leaves_only_its_own_file(written):
    outputs, _ = written
    folder = outputs["bvh"].parent
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in outputs.values())


def test_the_bvh_output_is_the_rigs_own_hierarchy_y_up_zxy_for_quaternion_bones(written):
    outputs, reference = written
    clip = read_bvh(outputs["bvh"])
    assert clip.skeleton.joint_names == reference.clip.skeleton.joint_names
    assert {j.rotation_order for j in clip.skeleton.joints} == {"ZXY"}
    assert [j.has_position for j in clip.skeleton.joints] == [True] + [False] * (len(clip.skeleton.joints) - 1)
    assert find_up_axis(clip.skeleton) == "y"
    assert clip.frame_time == pytest.approx(1 / 30, rel=1e-5)
    assert max_rotation_difference_by_name_deg(clip, reference.clip) < ROTATION_TOLERANCE_DEG


@pytest.mark.parametrize("kind", ["glb", "gltf"])
def test_the_gltf_output_reimports_with_the_results_keys(written, empty_blender, kind):
    from pca_blend.blender import channels, compat

    outputs, reference = written
    empty_blender.ops.import_scene.gltf(filepath=str(outputs[kind]))
    armatures = [o for o in empty_blender.data.objects if o.type == 'ARMATURE']
    assert len(armatures) == 1 and len(empty_blender.data.actions) == 1  # the result action only
    obj = armatures[0]
    back = channels.read_action(obj, empty_blender.data.actions[0])
    assert back.clip.frame_count == reference.clip.frame_count
    assert back.clip.frame_time == pytest.approx(reference.clip.frame_time, rel=1e-5)
    np.testing.assert_allclose(back.frames, 0.8 * np.arange(back.clip.frame_count), atol=1e-4)  # 30 fps in 24
    assert max_rotation_difference_by_name_deg(back.clip, reference.clip) < GLTF_TOLERANCE_DEG
    assert compat.assigned_action(obj).name.startswith(reference.clip.name[:20])


def test_the_fbx_output_reimports_with_its_rest_pose_and_the_results_keys(written, empty_blender):
    from pca_blend.blender import channels

    outputs, reference = written
    empty_blender.ops.import_scene.fbx(filepath=str(outputs["fbx"]))
    obj = next(o for o in empty_blender.data.objects if o.type == 'ARMATURE')
    assert not [b.name for b in obj.data.bones if b.name.endswith("_end")]  # no leaf bones added
    assert len(empty_blender.data.actions) == 1
    back = channels.read_action(obj, empty_blender.data.actions[0])
    assert empty_blender.context.scene.render.fps == 30
    assert back.clip.frame_count == reference.clip.frame_count
    assert max_rotation_difference_by_name_deg(back.clip, reference.clip) < GLTF_TOLERANCE_DEG
    np.testing.assert_allclose(root_positions(back.clip), root_positions(reference.clip), atol=1e-3)


def test_the_blend_output_holds_the_sources_and_the_result(written, empty_blender):
    from pca_blend.blender import compat

    outputs, reference = written
    empty_blender.ops.wm.open_mainfile(filepath=str(outputs["blend"]), load_ui=False)
    names = {o.name for o in empty_blender.data.objects if o.type == 'ARMATURE'}
    assert names == {"Char", reference.clip.name}
    result = empty_blender.data.objects[reference.clip.name]
    assert compat.assigned_action(result).name == reference.clip.name
    assert not result.animation_data.nla_tracks  # it plays the result only


def test_onto_base_keys_the_base_rig_on_a_new_track_and_exports_it_with_its_mesh(made, empty_blender, tmp_path):
    from pca_blend.blender import channels, compat

    _, paths = made
    blend, glb = tmp_path / "out.blend", tmp_path / "out.glb"
    args = (paths["glb"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_b", "--onto-base")
    assert batch(*args, "-o", blend) == 0
    done = batch_process(*args, "-o", glb, folder=tmp_path)
    assert done.returncode == 0, done.stderr
    empty_blender.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    armatures = [o for o in empty_blender.data.objects if o.type == 'ARMATURE']
    assert [o.name for o in armatures] == ["Char"]
    char = armatures[0]
    track = char.animation_data.nla_tracks[-1]
    result_action = track.strips[0].action
    assert track.name == result_action.name and not re.fullmatch(f"walk_[ab]{GLTF_NAME}", result_action.name)
    assert re.fullmatch(f"walk_[ab]{GLTF_NAME}", compat.assigned_action(char).name)  # its own action kept
    baked = channels.read_action(char, result_action).clip
    empty_blender.ops.wm.read_factory_settings(use_empty=True)
    empty_blender.ops.import_scene.gltf(filepath=str(glb))
    assert {o.name for o in empty_blender.data.objects if o.type == 'MESH'} >= {"Char_body"}
    obj = next(o for o in empty_blender.data.objects if o.type == 'ARMATURE')
    back = channels.read_action(obj, empty_blender.data.actions[0]).clip
    assert max_rotation_difference_by_name_deg(back, baked) < GLTF_TOLERANCE_DEG


# --- choosing actions and armatures -----------------------------------------------------------

def test_a_file_with_two_actions_and_no_choice_is_refused_listing_them(made, capfd, tmp_path):
    _, paths = made
    assert batch(paths["glb"], paths["glb"], "--action-b", "walk_b", "-o", tmp_path / "out.bvh") == 2
    line = error_line(capfd)
    assert re.search(f"has 2 actions for armature 'Char': 'walk_a{GLTF_NAME}', 'walk_b{GLTF_NAME}'; "
                     "pick one with --action-a", line)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", KINDS)
def test_an_unknown_action_is_refused_listing_the_files_actions(made, capfd, tmp_path, kind):
    _, paths = made
    assert batch(paths[kind], paths[kind], "--action-a", "walk_a", "--action-b", "jog", "-o",
                 tmp_path / "out.bvh") == 2
    line = error_line(capfd)
    assert "B (" in line and "has no action 'jog' for armature 'Char'" in line
    assert "walk_a" in line and "walk_b" in line


def test_the_same_action_twice_is_refused(made, capfd, tmp_path):
    _, paths = made
    assert batch(paths["glb"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_a", "-o",
                 tmp_path / "out.bvh") == 2
    assert re.search(f"same action 'walk_a{GLTF_NAME}'", error_line(capfd))


@pytest.fixture(scope="module")
def two_characters(bpy_module, tmp_path_factory):
    """A .blend with two characters of one skeleton, each playing its own walk, and a prop
    (another armature: one bone, one action)."""
    from pca_blend.blender import channels, compat

    bpy = bpy_module
    folder = tmp_path_factory.mktemp("two")
    ff.make_character(bpy, [SAMPLE_DIR / "walk_a.bvh"], name="Hero")
    hero = bpy.data.objects["Hero"]
    other = hero.copy()
    other.data = hero.data.copy()
    other.name = other.data.name = "Villain"
    other.animation_data_clear()
    bpy.context.scene.collection.objects.link(other)
    bpy.context.view_layer.update()
    clip = ff.prefixed(ff.at_rate(read_bvh(SAMPLE_DIR / "walk_b.bvh")), ff.PREFIX)
    action = bpy.data.actions.new("villain_walk")
    channels.write_action(other, clip, action, frames=1.0 + np.arange(clip.frame_count))
    compat.assign(other, action)
    prop = bpy.data.objects.new("Prop", bpy.data.armatures.new("Prop"))
    bpy.context.scene.collection.objects.link(prop)
    bpy.context.view_layer.objects.active = prop
    bpy.ops.object.mode_set(mode='EDIT')
    lid = prop.data.edit_bones.new("lid")
    lid.head, lid.tail = (0, 0, 0), (0, 0, 1)
    bpy.ops.object.mode_set(mode='OBJECT')
    prop.animation_data_create()
    opening = bpy.data.actions.new("lid_open")
    compat.assign(prop, opening)
    for frame, angle in ((1, 0.0), (10, 1.0)):
        prop.pose.bones["lid"].rotation_quaternion = (np.cos(angle / 2), np.sin(angle / 2), 0, 0)
        prop.pose.bones["lid"].keyframe_insert("rotation_quaternion", frame=frame)
    path = ff.save_blend(bpy, folder / "two.blend")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return path


WALKS = ("--armature-a", "Hero", "--action-a", "walk_a", "--armature-b", "Villain", "--action-b", "villain_walk")


def test_several_armatures_need_a_choice_and_get_it(two_characters, capfd, tmp_path):
    out = tmp_path / "out.bvh"
    assert batch(two_characters, two_characters, "-o", out) == 2
    assert "has 3 armatures: 'Hero', 'Prop', 'Villain'; pick one with --armature-a" in error_line(capfd)
    assert batch(two_characters, two_characters, *WALKS, "-o", out) == 0
    assert read_bvh(out).frame_count > 0


def test_one_skeleton_two_armatures_each_lists_every_action_that_fits_it(two_characters, capfd, tmp_path):
    assert batch(two_characters, two_characters, *WALKS[:2], *WALKS[4:], "-o", tmp_path / "out.bvh") == 2
    assert "has 2 actions for armature 'Hero': 'villain_walk', 'walk_a'; pick one with --action-a" in error_line(capfd)


def test_an_unknown_armature_is_refused_listing_the_files_armatures(two_characters, capfd, tmp_path):
    assert batch(two_characters, two_characters, "--armature-a", "Goblin", *WALKS[2:], "-o",
                 tmp_path / "out.bvh") == 2
    assert "has no armature 'Goblin'; its armatures: 'Hero', 'Prop', 'Villain'" in error_line(capfd)


def test_an_action_picks_the_one_armature_that_plays_it(two_characters, tmp_path):
    import json

    # villain_walk fits Hero's bones too, but only Villain plays it
    report = tmp_path / "report.json"
    assert batch(two_characters, two_characters, "--action-a", "villain_walk", "--armature-b", "Hero",
                 "--action-b", "walk_a", "-o", tmp_path / "out.bvh", "--report", report) == 0
    sources = json.loads(report.read_text())["sources"]
    assert sources == {"a": {"armature": "Villain", "action": "villain_walk"},
                       "b": {"armature": "Hero", "action": "walk_a"}}


def test_an_action_of_another_armature_is_refused(two_characters, capfd, tmp_path):
    assert batch(two_characters, two_characters, "--armature-a", "Hero", "--action-a", "lid_open", *WALKS[4:], "-o", tmp_path / "out.bvh") == 2
    line = error_line(capfd)
    assert "action 'lid_open' does not animate armature 'Hero'; its actions: 'villain_walk', 'walk_a'" in line


def test_two_different_blend_files_open_one_and_append_the_other(made, two_characters, empty_blender, tmp_path):
    _, paths = made
    out = tmp_path / "out.blend"
    assert batch(paths["blend"], two_characters, "--action-a", "walk_b", "--armature-b", "Hero", "--action-b", "walk_a",
                 "-o", out) == 0
    empty_blender.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    names = {o.name for o in empty_blender.data.objects if o.type == 'ARMATURE'}
    assert {"Char", "Villain"} <= names and any(name.startswith("Hero") for name in names)


# --- outputs never touch inputs ---------------------------------------------------------------

@pytest.mark.parametrize("kind, flag", [("glb", "-o"), ("fbx", "-o"), ("blend", "-o"), ("blend", "--save-blend")])
def test_an_output_that_is_an_input_is_refused(made, capfd, kind, flag, tmp_path):
    _, paths = made
    before = digest(paths[kind])
    extra = ("-o", tmp_path / "out.bvh") if flag == "--save-blend" else ()
    assert batch(paths[kind], paths[kind], "--action-a", "walk_a", "--action-b", "walk_b", *extra,
                 flag, paths[kind], "--force") == 2
    assert "an output must never replace an input" in error_line(capfd)
    assert digest(paths[kind]) == before


def test_an_output_of_another_extension_is_a_bvh_as_in_0_1(made, tmp_path):
    _, paths = made
    out = tmp_path / "out.txt"
    assert batch(paths["glb"], paths["glb"], "--action-a", "walk_a", "--action-b", "walk_b", "-o", out) == 0
    assert read_bvh(out).frame_count > 0


def test_an_input_whose_name_is_not_utf8_is_read_through_a_link_with_a_valid_name(made, tmp_path, capfd):
    import shutil

    _, paths = made
    odd = os.path.join(os.fsencode(tmp_path), b"walks\xff.glb")
    shutil.copyfile(paths["glb"], odd)
    out = tmp_path / "out.bvh"
    name = os.fsdecode(odd)
    assert batch(name, name, "--action-a", "walk_a", "--action-b", "walk_b", "-o", out) == 0
    assert read_bvh(out).frame_count > 0
    assert batch(name, name, "--action-a", "walk_a", "--action-b", "jog", "-o", out, "--force") == 2
    assert "walks\\xff.glb" in error_line(capfd)  # the name as the user typed it, quoted
    mine = f"pca_blend_import_{os.getpid()}_"  # the link's private folder is gone
    assert not [p for p in os.listdir(tempfile.gettempdir()) if p.startswith(mine)]


def test_a_user_run_of_a_glb_exits_2_with_one_line_and_leaves_nothing(made, tmp_path):
    _, paths = made
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"), PYTHONPATH=str(ROOT))
    out = tmp_path / "out" / "result.fbx"
    out.parent.mkdir()
    command = [sys.executable, "-m", "pca_blend", str(paths["glb"]), str(paths["glb"]), "--action-a", "walk_a",
               "--action-b", "run", "-o", str(out)]
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr and "has no action 'run'" in lines[-1]
    assert list(out.parent.iterdir()) == []
    command[command.index("run")] = "walk_b"
    result = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert [p.name for p in out.parent.iterdir()] == ["result.fbx"]


# --- Z-up BVH, as Blender's exporter writes it ------------------------------------------------

def test_a_z_up_bvh_is_imported_standing_up_and_reads_as_its_file(made, empty_blender):
    from pca_blend.blender import channels, pipeline, rigs

    _, paths = made
    clip = read_bvh(paths["zup_b"])
    assert find_up_axis(clip.skeleton) == "z"
    obj = pipeline.import_bvh(empty_blender.context, str(paths["zup_b"]))
    assert rigs.stored_axes(obj) == rigs.Z_UP_AXES
    heads = {b.name: np.array(b.head_local) for b in obj.data.bones}
    assert heads[ff.PREFIX + "Head"][2] > heads[ff.PREFIX + "Hips"][2] > heads[ff.PREFIX + "LeftFoot"][2]
    assert max_rotation_difference_by_name_deg(channels.read_clip(obj), clip) < ROTATION_TOLERANCE_DEG


def test_z_up_bvh_files_blend_in_their_own_axes(made, tmp_path):
    _, paths = made
    b = read_bvh(paths["zup_b"])
    out = tmp_path / "out.bvh"
    assert batch(paths["zup_a"], paths["zup_b"], "-o", out, *IDENTITY, "--n", k_of(b)) == 0
    written = read_bvh(out)
    assert find_up_axis(written.skeleton) == "z"
    for joint, own in zip(written.skeleton.joints, b.skeleton.joints):
        assert joint.channels == own.channels
        np.testing.assert_allclose(joint.offset, own.offset, atol=1e-5)
    assert max_rotation_difference_by_name_deg(written, b) < ROTATION_TOLERANCE_DEG


def test_a_z_up_bvh_blends_with_a_y_up_rig_turned_into_the_bases_axes(made, empty_blender, tmp_path):
    _, paths = made
    read = read_pair(empty_blender, paths["zup_a"], paths["glb"], None, "walk_b")
    out = tmp_path / "out.bvh"
    # base B, the rig: the result is B, in its own Y-up hierarchy
    assert batch(paths["zup_a"], paths["glb"], "--action-b", "walk_b", "-o", out, *IDENTITY,
                 "--n", k_of(read.clip_b)) == 0
    written = read_bvh(out)
    assert find_up_axis(written.skeleton) == "y"
    assert max_rotation_difference_by_name_deg(written, read.clip_b) < ROTATION_TOLERANCE_DEG
    # base A, the Z-up file: the result is A, in the file's own axes and layout
    a = read_bvh(paths["zup_a"])
    assert batch(paths["zup_a"], paths["glb"], "--action-b", "walk_b", "-o", out, "--force", "--base", "a",
                 "--recipe", "eq10", "--no-foot-lock", "--no-clamp", "--n", k_of(a)) == 0
    written = read_bvh(out)
    assert find_up_axis(written.skeleton) == "z"
    assert [j.channels for j in written.skeleton.joints] == [j.channels for j in a.skeleton.joints]
    assert max_rotation_difference_by_name_deg(written, a) < ROTATION_TOLERANCE_DEG


# --- a real clip ------------------------------------------------------------------------------

@pytest.mark.mocap
def test_a_real_clip_on_a_character_blends_from_its_files(bpy_module, mocap, tmp_path):
    bpy = bpy_module
    sources = [mocap / "131_01.bvh", mocap / "131_02.bvh"]
    paths = ff.character_files(tmp_path, sources)
    keyed = ff.keyed_clips(sources)
    for kind in ("glb", "fbx"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        read = read_pair(bpy, paths[kind], paths[kind], "131_01", "131_02")
        assert max_rotation_difference_by_name_deg(read.clip_b, keyed[1]) < ROTATION_TOLERANCE_DEG
        out = tmp_path / f"out_{kind}.blend"
        assert batch(paths[kind], paths[kind], "--action-a", "131_01", "--action-b", "131_02", "-o", out, *IDENTITY,
                     "--n", k_of(read.clip_b)) == 0
        _, result = open_result(bpy, out)
        assert max_rotation_difference_by_name_deg(result.clip, read.clip_b) < ROTATION_TOLERANCE_DEG
    bpy.ops.wm.read_factory_settings(use_empty=True)
