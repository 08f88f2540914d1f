"""A failed operator leaves the file as it found it: no new data-block of any kind, and the
source armatures keep their actions, key for key.

Every failure here goes through bpy.ops, which raises RuntimeError carrying the text of the
operator's ERROR report. The state compared before and after is the name of every data-block
in every ID collection of bpy.data, the add-on's settings (sources and result), and each
source's assigned action with all its keyframe coordinates.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.blender


@pytest.fixture
def settings(scene):
    return scene.pca_blend


@pytest.fixture
def imported(settings, samples, bpy_module):
    """The samples imported as A and B."""
    path_a, path_b = samples
    assert bpy_module.ops.pca_blend.import_pair(filepath_a=str(path_a), filepath_b=str(path_b)) == {'FINISHED'}
    return settings


@pytest.fixture
def baked(imported, bpy_module):
    """The samples imported and blended into a result armature."""
    assert bpy_module.ops.pca_blend.bake() == {'FINISHED'}
    assert imported.result.name.startswith("walk_a+walk_b eq11 n=")  # the new armature, named for the blend
    return imported


# --- what must not change -----------------------------------------------------------------


def id_collections(bpy) -> list[str]:
    """Every collection of bpy.data that holds data-blocks (objects, meshes, actions, texts...)."""
    names = []
    for name in dir(bpy.data):
        if name.startswith("_"):
            continue
        value = getattr(bpy.data, name, None)
        if not isinstance(value, bpy.types.bpy_prop_collection):
            continue
        kind = bpy.types.BlendData.bl_rna.properties[name].fixed_type
        if issubclass(getattr(bpy.types, kind.identifier), bpy.types.ID):
            names.append(name)
    return names


def all_datablocks(bpy) -> dict[str, list[str]]:
    return {name: sorted(block.name for block in getattr(bpy.data, name)) for name in id_collections(bpy)}


def action_keys(obj) -> tuple[str | None, dict]:
    """The object's assigned action and every keyframe coordinate of its F-curves."""
    from pca_blend.blender import compat

    action = compat.assigned_action(obj)
    keys = {}
    for curve in compat.fcurves_of(obj):
        co = np.empty(2 * len(curve.keyframe_points), dtype=np.float32)
        curve.keyframe_points.foreach_get("co", co)
        keys[(curve.data_path, curve.array_index)] = co
    return (action.name if action else None), keys


def snapshot(bpy, settings) -> dict:
    state = {"datablocks": all_datablocks(bpy)}
    for label in ("source_a", "source_b", "result"):
        obj = getattr(settings, label)
        state[label] = None if obj is None else (obj.name, *action_keys(obj))
    return state


def assert_unchanged(before: dict, after: dict) -> None:
    assert after["datablocks"] == before["datablocks"]
    for label in ("source_a", "source_b", "result"):
        if before[label] is None:
            assert after[label] is None, label
            continue
        (name, action, keys), (name_after, action_after, keys_after) = before[label], after[label]
        assert (name_after, action_after) == (name, action), label
        assert keys_after.keys() == keys.keys(), label
        assert all(np.array_equal(keys_after[k], keys[k]) for k in keys), f"{label}: keys changed"


def assert_fails_and_changes_nothing(bpy, settings, operator, message: str, **properties) -> None:
    """``operator`` raises RuntimeError matching ``message`` and leaves everything as it was."""
    before = snapshot(bpy, settings)
    with pytest.raises(RuntimeError, match=message):
        operator(**properties)
    assert_unchanged(before, snapshot(bpy, settings))


def test_the_comparison_sees_every_kind_of_data_block(scene, bpy_module):
    """Not a test that cannot fail: a new text, image or world counts as a change."""
    kinds = id_collections(bpy_module)
    assert {"objects", "armatures", "actions", "meshes", "collections", "materials", "images", "texts",
            "worlds", "scenes", "node_groups"} <= set(kinds)
    before = all_datablocks(bpy_module)
    bpy_module.data.texts.new("stray")
    assert all_datablocks(bpy_module) != before


# --- import -------------------------------------------------------------------------------


def _damaged(samples, tmp_path, name: str, damage) -> str:
    path = tmp_path / name
    data = damage(samples[1].read_text())
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return str(path)


def _frame_value(text: str, value: str) -> str:
    """The text with the fifth value of the tenth frame line replaced."""
    lines = text.split("\n")
    first = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    words = lines[first + 9].split()
    words[4] = value
    lines[first + 9] = " ".join(words)
    return "\n".join(lines)


DAMAGE = {
    "truncated": lambda text: text[:-777],
    "NaN": lambda text: _frame_value(text, "nan"),
    "junk token": lambda text: _frame_value(text, "1.2.3"),
    "huge value": lambda text: _frame_value(text, "1e308"),
    "missing brace": lambda text: text.replace("\t{\n", "\n", 1),
    "empty MOTION": lambda text: text.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.04\n",
    "UTF-16": lambda text: text.encode("utf-16"),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_importing_a_damaged_file_as_b_fails_naming_it_and_adds_nothing(damage, scene, settings, samples,
                                                                        tmp_path, bpy_module):
    path = _damaged(samples, tmp_path, "damaged.bvh", DAMAGE[damage])
    assert_fails_and_changes_nothing(bpy_module, settings, bpy_module.ops.pca_blend.import_pair, "damaged.bvh",
                                     filepath_a=str(samples[0]), filepath_b=path)


def test_importing_a_damaged_file_as_a_fails_naming_it_and_adds_nothing(scene, settings, samples, tmp_path,
                                                                        bpy_module):
    path = _damaged(samples, tmp_path, "damaged.bvh", DAMAGE["truncated"])
    assert_fails_and_changes_nothing(bpy_module, settings, bpy_module.ops.pca_blend.import_pair, "damaged.bvh",
                                     filepath_a=path, filepath_b=str(samples[1]))


def test_a_failed_import_keeps_the_pair_imported_before(imported, samples, tmp_path, bpy_module):
    path = _damaged(samples, tmp_path, "damaged.bvh", DAMAGE["junk token"])
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.import_pair,
                                     "damaged.bvh':.*expected a finite number, found '1.2.3'",
                                     filepath_a=str(samples[0]), filepath_b=path)
    assert imported.filepath_b == str(samples[1])


def test_importing_clips_of_different_skeletons_fails_naming_the_joint_and_adds_nothing(imported, samples,
                                                                                         tmp_path, bpy_module):
    path = _damaged(samples, tmp_path, "renamed.bvh", lambda text: text.replace("LeftHand", "LeftPaw"))
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.import_pair,
                                     "joint 'LeftHand' is in A but not in B",
                                     filepath_a=str(samples[0]), filepath_b=path)


def test_a_failure_importing_b_after_a_was_imported_leaves_no_armature_of_a(scene, settings, samples,
                                                                            monkeypatch, bpy_module):
    from pca_blend.blender import pipeline
    from pca_blend.core.errors import PcaBlendError

    original = pipeline.import_bvh
    calls = []

    def import_then_fail_on_b(context, filepath, clip=None, *rest):
        obj = original(context, filepath, clip, *rest)  # B's armature exists when the failure comes
        calls.append(obj.name)
        if len(calls) == 2:
            raise PcaBlendError(f"{filepath}: simulated failure after Blender's importer ran")
        return obj

    monkeypatch.setattr(pipeline, "import_bvh", import_then_fail_on_b)
    assert_fails_and_changes_nothing(bpy_module, settings, bpy_module.ops.pca_blend.import_pair,
                                     "simulated failure", filepath_a=str(samples[0]), filepath_b=str(samples[1]))
    assert calls == ["walk_a", "walk_b"]


def test_an_unexpected_error_in_blenders_importer_for_b_leaves_nothing(scene, settings, samples, monkeypatch,
                                                                       bpy_module):
    """Not a PcaBlendError: the importer itself raises (as it does on input it cannot parse)."""
    from pca_blend.blender import channels

    original = channels.store_skeleton
    calls = []

    def fail_on_second(obj, clip, *rest):
        calls.append(obj.name)
        if len(calls) == 2:
            raise ValueError("Matrix.invert(ed): matrix does not have an inverse")
        original(obj, clip, *rest)

    monkeypatch.setattr(channels, "store_skeleton", fail_on_second)
    assert_fails_and_changes_nothing(bpy_module, settings, bpy_module.ops.pca_blend.import_pair, "inverse",
                                     filepath_a=str(samples[0]), filepath_b=str(samples[1]))


# Files the strict reader accepts but Blender's line-based importer cannot parse: the reader
# reads words, Blender's importer reads lines and expects 'HIERARCHY' as the very first bytes.
READER_ONLY_LAYOUTS = {
    "UTF-8 byte order mark": lambda text: "\ufeff" + text,
    "OFFSET values on the next line": lambda text: text.replace("OFFSET 0.0 10.0 0.0", "OFFSET\n0.0 10.0 0.0", 1),
    "brace on the JOINT line": lambda text: text.replace("JOINT Spine\n\t{", "JOINT Spine {", 1),
    "End and Site on two lines": lambda text: text.replace("End Site", "End\nSite", 1),
    "the hierarchy on one line": lambda text: " ".join(text.split("MOTION")[0].split()) + "\nMOTION"
                                              + text.split("MOTION")[1],
}


@pytest.mark.parametrize("layout", list(READER_ONLY_LAYOUTS))
def test_a_file_blenders_importer_cannot_parse_fails_cleanly_or_imports(layout, scene, settings, samples,
                                                                        tmp_path, bpy_module):
    """Whatever Blender's importer makes of it, a failure adds nothing."""
    path = _damaged(samples, tmp_path, "odd_layout.bvh", READER_ONLY_LAYOUTS[layout])
    before = snapshot(bpy_module, settings)
    try:
        result = bpy_module.ops.pca_blend.import_pair(filepath_a=str(samples[0]), filepath_b=path)
    except RuntimeError:
        assert_unchanged(before, snapshot(bpy_module, settings))
    else:
        assert result == {'FINISHED'}


def _imports(layout, settings, samples, tmp_path, bpy) -> None:
    path = _damaged(samples, tmp_path, "odd_layout.bvh", READER_ONLY_LAYOUTS[layout])
    assert bpy.ops.pca_blend.import_pair(filepath_a=str(samples[0]), filepath_b=path) == {'FINISHED'}
    assert settings.source_b.name == "odd_layout"
    assert len(settings.source_b.data.bones) == len(settings.source_a.data.bones)


def test_a_file_with_a_utf8_byte_order_mark_imports(scene, settings, samples, tmp_path, bpy_module):
    _imports("UTF-8 byte order mark", settings, samples, tmp_path, bpy_module)


@pytest.mark.parametrize("layout", [name for name in READER_ONLY_LAYOUTS if name != "UTF-8 byte order mark"])
def test_every_file_the_reader_accepts_imports(layout, scene, settings, samples, tmp_path, bpy_module):
    _imports(layout, settings, samples, tmp_path, bpy_module)


# --- analyse and bake ---------------------------------------------------------------------


def test_a_bake_with_a_bad_custom_recipe_fails_and_adds_nothing(imported, bpy_module):
    imported.recipe = "CUSTOM"
    imported.custom_recipe = "A.top + B.rst"
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "unknown name 'B.rst'")


def test_a_bake_with_n_beyond_k_fails_and_adds_nothing(imported, bpy_module):
    imported.pick_n_by_sigma = False
    imported.n_components = 61
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "between 0 and K=60")


def test_a_failed_bake_keeps_the_result_baked_before(baked, bpy_module):
    # (n beyond K no longer fails once analysed: the panel limits n to K; a bad recipe does)
    baked.recipe, baked.custom_recipe = "CUSTOM", "A.top + B.rst"
    assert_fails_and_changes_nothing(bpy_module, baked, bpy_module.ops.pca_blend.bake, "unknown name 'B.rst'")


@pytest.mark.parametrize("operator", ["analyze", "bake"])
def test_a_source_with_a_damaged_stored_layout_fails_and_changes_nothing(operator, imported, bpy_module):
    imported.source_b["pca_blend_skeleton"] = '{"joints": [{"name": "Hips"}]}'
    assert_fails_and_changes_nothing(bpy_module, imported, getattr(bpy_module.ops.pca_blend, operator),
                                     "stored BVH layout is damaged")


def test_a_source_that_lost_a_bone_fails_the_bake_and_changes_nothing(imported, bpy_module):
    imported.source_a.data.bones["LeftHand"].name = "LeftPaw"
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "no bone 'LeftHand'")


def test_a_source_in_quaternion_mode_fails_the_bake_and_changes_nothing(imported, bpy_module):
    imported.source_a.pose.bones["Spine"].rotation_mode = 'QUATERNION'
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "QUATERNION mode")


def _fail_after(curves: int, error: Exception):
    """A stand-in for compat.fcurve_maker whose maker raises once ``curves`` curves exist."""
    from pca_blend.blender import compat

    original = compat.fcurve_maker
    made = []

    def fcurve_maker(obj):
        make = original(obj)

        def make_then_fail(data_path, index, group_name):
            if len(made) == curves:
                raise error
            made.append(data_path)
            return make(data_path, index, group_name)

        return make_then_fail

    return fcurve_maker, made


@pytest.mark.parametrize("error", ["PcaBlendError", "RuntimeError"])
def test_a_failure_in_the_middle_of_a_bake_leaves_no_new_object_armature_or_action(error, imported, monkeypatch,
                                                                                   bpy_module):
    from pca_blend.blender import compat
    from pca_blend.core.errors import PcaBlendError

    kind = {"PcaBlendError": PcaBlendError, "RuntimeError": RuntimeError}[error]
    fcurve_maker, made = _fail_after(25, kind("simulated failure while baking curves"))
    monkeypatch.setattr(compat, "fcurve_maker", fcurve_maker)
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "simulated failure")
    assert len(made) == 25  # the failure came after some curves existed


def test_a_failure_after_the_curves_are_written_leaves_nothing(imported, monkeypatch, bpy_module):
    from pca_blend.blender import channels
    from pca_blend.core.errors import PcaBlendError

    original = channels.write_clip

    def write_then_fail(obj, clip, action_name, *args, **kwargs):
        original(obj, clip, action_name, *args, **kwargs)
        raise PcaBlendError("simulated failure after the bake")

    monkeypatch.setattr(channels, "write_clip", write_then_fail)
    assert_fails_and_changes_nothing(bpy_module, imported, bpy_module.ops.pca_blend.bake, "simulated failure")


# --- export -------------------------------------------------------------------------------


def _folder_listing(folder):
    return sorted((p.name, p.read_bytes()) for p in folder.iterdir())


def test_export_to_a_folder_that_does_not_exist_fails_and_writes_nothing(baked, tmp_path, bpy_module):
    path = tmp_path / "missing" / "out.bvh"
    assert_fails_and_changes_nothing(bpy_module, baked, bpy_module.ops.pca_blend.export_bvh, "does not exist",
                                     filepath=str(path))
    assert list(tmp_path.iterdir()) == []


def test_export_over_an_existing_file_without_overwrite_fails_and_keeps_it(baked, tmp_path, bpy_module):
    path = tmp_path / "out.bvh"
    path.write_text("mine")
    assert_fails_and_changes_nothing(bpy_module, baked, bpy_module.ops.pca_blend.export_bvh, "exists",
                                     filepath=str(path))
    assert _folder_listing(tmp_path) == [("out.bvh", b"mine")]


def test_an_export_that_fails_while_writing_keeps_the_old_file_and_leaves_no_temporary(baked, tmp_path,
                                                                                    monkeypatch, bpy_module):
    from pca_blend.core.io import atomic

    path = tmp_path / "out.bvh"
    path.write_text("mine")

    def disk_full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    assert_fails_and_changes_nothing(bpy_module, baked, bpy_module.ops.pca_blend.export_bvh,
                                     "out.bvh': cannot write: No space left on device",
                                     filepath=str(path), overwrite=True)
    assert _folder_listing(tmp_path) == [("out.bvh", b"mine")]


def test_exporting_a_result_with_a_damaged_layout_fails_and_writes_nothing(baked, tmp_path, bpy_module):
    baked.result["pca_blend_skeleton"] = "not json"
    assert_fails_and_changes_nothing(bpy_module, baked, bpy_module.ops.pca_blend.export_bvh,
                                     "stored BVH layout is damaged", filepath=str(tmp_path / "out.bvh"))
    assert list(tmp_path.iterdir()) == []


def test_without_its_clean_up_a_failed_bake_would_leave_data_blocks_behind(imported, monkeypatch, bpy_module):
    """The comparison can fail: with the pipeline's clean-up switched off, the same failure
    in the middle of a bake leaves the new object, armature and action."""
    import contextlib

    from pca_blend.blender import compat, pipeline
    from pca_blend.core.errors import PcaBlendError

    monkeypatch.setattr(pipeline, "nothing_left_on_failure", contextlib.nullcontext)
    fcurve_maker, _ = _fail_after(25, PcaBlendError("simulated failure while baking curves"))
    monkeypatch.setattr(compat, "fcurve_maker", fcurve_maker)
    before = all_datablocks(bpy_module)
    with pytest.raises(RuntimeError, match="simulated failure"):
        bpy_module.ops.pca_blend.bake()
    after = all_datablocks(bpy_module)
    added = {kind: set(after[kind]) - set(before[kind]) for kind in before}
    assert added["objects"] and added["armatures"] and added["actions"]
