"""Names and text (issue 8, rows "a file name with a non-UTF-8 byte crashes", "a newline in a
name cuts the message", "error lines of 200,000 characters", "--recipe '1e300*A' --report
r.json writes Infinity into the JSON and numpy overflow warnings on stderr")."""

import json
import math
import os
import shutil

import pytest

from pca_blend.core.io.messages import blender_text, cut_message, json_text, quote
from pca_blend.core.io.report import report_json
from pca_blend.core.method.recipes import parse_recipe
from pca_blend.core.errors import PcaBlendError
from safety_helpers import Workspace, assert_one_line_error

BAD_BYTE = os.fsdecode(b"bad\xff")  # how Python holds the name $'bad\xff'


@pytest.fixture
def work(tmp_path):
    return Workspace(tmp_path)


def test_quote_shows_every_byte_on_one_line():
    assert quote(b"bad\xff.bvh") == quote(BAD_BYTE + ".bvh") == r"'bad\xff.bvh'"
    assert quote("new\nline.bvh") == r"'new\nline.bvh'"
    assert quote("it's a\\b\t\x00") == r"'it\'s a\\b\t\x00'"
    assert quote("é walk.bvh") == "'é walk.bvh'"


def test_names_for_blender_and_json_are_valid_unicode():
    assert blender_text(BAD_BYTE) == "bad\ufffd"
    assert json_text(BAD_BYTE + ".bvh") == "bad\\xff.bvh"
    for text in (blender_text(BAD_BYTE), json_text(BAD_BYTE)):
        text.encode("utf-8")  # would raise for a lone surrogate


def test_a_long_error_is_cut_to_300_characters_keeping_its_column():
    message = "recipe 'A+" + "A+" * 4000 + ")': unexpected ')' at column 8001"
    cut = cut_message(message)
    assert len(cut) == 300 and "\n" not in cut
    assert cut.startswith("recipe 'A+A+") and cut.endswith("')' at column 8001")


def test_a_long_recipe_error_stays_short_and_keeps_its_column():
    text = "A+" * 2000 + ")"
    with pytest.raises(PcaBlendError) as caught:
        parse_recipe(text)
    first_line = str(caught.value).splitlines()[0]
    assert len(first_line) <= 300 and "at column 4001" in first_line


def test_a_message_that_fits_stays_whole_and_a_column_near_the_start_stays_too():
    assert cut_message("short\n  drawing\n  ^") == "short\n  drawing\n  ^"
    line = "recipe 'A)': unmatched ')' at column 2 " + "x" * 400
    cut = cut_message(line)
    assert len(cut) == 300 and "at column 2" in cut and cut.endswith("…")


@pytest.mark.blender
def test_a_100000_character_recipe_gives_one_short_line(work):
    # 100,000 characters: about the most one argument may hold (Linux takes 131,072 bytes).
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--recipe", "A+" * 50_000 + ")"])
    line = assert_one_line_error(result)
    assert len(line) <= len("pca_blend: error: ") + 300
    assert work.left_in_out() == [] and work.left_in_tmp() == []


def _named_copy(work, name: str):
    path = os.path.join(os.fsencode(work.inputs), os.fsencode(name))
    shutil.copyfile(work.a, path)
    return path


@pytest.mark.blender
@pytest.mark.parametrize("name", [BAD_BYTE + ".bvh", "new\nline.bvh"])
def test_any_bytes_in_an_input_name_blend(work, name, bpy_module):
    path = _named_copy(work, name)
    before = work.hashes()
    report_path, blend = work.out / "r.json", work.out / "out.blend"
    result = work.run([path, work.b, "-o", work.out / "out.bvh", "--report", report_path, "--save-blend", blend])
    assert result.returncode == 0, result.stderr
    assert all(line.startswith("pca_blend: ") for line in result.stderr.splitlines()), result.stderr
    report = json.loads(report_path.read_bytes().decode("utf-8"))  # strict UTF-8
    assert report["inputs"][0]["path"] == json_text(os.fsdecode(path))
    stem = blender_text(os.path.splitext(name)[0])
    assert report["inputs"][0]["name"] == stem and report["result_object"].startswith(stem + "+walk_b")
    bpy_module.ops.wm.open_mainfile(filepath=str(blend))
    try:
        assert stem in {o.name for o in bpy_module.data.objects}
        assert any(a.name.startswith(stem) for a in bpy_module.data.actions)
    finally:
        bpy_module.ops.wm.read_factory_settings(use_empty=True)
    assert work.hashes() == before and work.left_in_tmp() == []


@pytest.mark.blender
@pytest.mark.parametrize("name, shown", [(BAD_BYTE + ".bvh", r"bad\xff.bvh'"), ("new\nline.bvh", r"new\nline.bvh'")])
def test_a_bad_file_with_any_bytes_in_its_name_is_one_quoted_line(work, name, shown):
    path = _named_copy(work, name)
    with open(path, "r+b") as handle:  # damage it: the message must name it, on one line
        handle.truncate(200)
    result = work.run([path, work.b, "-o", work.out / "out.bvh"])
    assert_one_line_error(result, shown)
    assert work.left_in_out() == [] and work.left_in_tmp() == []


@pytest.mark.blender
def test_a_recipe_that_overflows_is_one_line_and_no_numpy_warning(work):
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--report", work.out / "r.json",
                       "--recipe", "1e300*A"])
    assert_one_line_error(result, "is not a finite number", before_any_work=False)
    assert "RuntimeWarning" not in result.stderr and "overflow" not in result.stderr
    assert "] bake" not in result.stderr  # refused before Blender keys a single value
    assert work.left_in_out() == [] and work.left_in_tmp() == []


@pytest.mark.blender
def test_a_report_is_strict_json(work):
    result = work.run([work.a, work.b, "-o", work.out / "out.bvh", "--report", work.out / "r.json"])
    assert result.returncode == 0, result.stderr

    def refuse(constant):
        raise AssertionError(f"{constant} is not JSON")

    report = json.loads((work.out / "r.json").read_text(), parse_constant=refuse)
    json.dumps(report, allow_nan=False)
    assert "non_finite" not in report


def test_non_finite_figures_become_null_with_a_note_naming_them():
    import numpy as np

    report = {"sigma": float("nan"), "figures": {"distance": {"a": math.inf, "b": 1.5}},
              "eigenvalues": np.array([1.0, -np.inf]), "n": np.int64(3), "ok": np.bool_(True), "notes": ["kept"],
              "path": BAD_BYTE}
    text = report_json(report)
    strict = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the report"))
    assert strict["sigma"] is None and strict["figures"]["distance"] == {"a": None, "b": 1.5}
    assert strict["eigenvalues"] == [1.0, None] and strict["n"] == 3 and strict["ok"] is True
    assert strict["non_finite"] == ["sigma", "figures.distance.a", "eigenvalues[1]"]
    assert strict["notes"] == ["kept", "figures that are not finite numbers are written as null: "
                                       "sigma, figures.distance.a, eigenvalues[1]"]
    assert strict["path"] == "bad\\xff"
    text.encode("utf-8")
