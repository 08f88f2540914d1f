"""The batch command as a user runs it: a subprocess, exit status, stderr and the files left behind."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from pca_blend.core.io.bvh import read_bvh

pytestmark = pytest.mark.blender

REPORT_KEYS = {"K", "n", "sigma", "eigenvalues", "recipe", "expression", "frame_count", "frame_time", "base",
               "inputs", "timings"}


def run_command(args, tmp_path, *, as_blender_script=False):
    """`python -m pca_blend ARGS`, or the Blender form `... pca_blend/batch.py -- ARGS`."""
    pytest.importorskip("bpy")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender_user"), PYTHONPATH=str(ROOT))
    if as_blender_script:
        # What `blender -b --python pca_blend/batch.py -- ARGS` does: run the file as a script,
        # with Blender's own arguments before '--'.
        code = ("import runpy, sys; sys.argv = ['blender', '-b', '--python', 'pca_blend/batch.py', '--'] + "
                "sys.argv[1:]; runpy.run_path('pca_blend/batch.py', run_name='__main__')")
        command = [sys.executable, "-c", code, *map(str, args)]
    else:
        command = [sys.executable, "-m", "pca_blend", *map(str, args)]
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def _blend_contents(path):
    """(object names, action names) of a saved .blend, opened in this process's Blender."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(path))
    try:
        return {o.name for o in bpy.data.objects}, {a.name for a in bpy.data.actions}
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)


def outputs(tmp_path):
    return tmp_path / "out.bvh", tmp_path / "report.json", tmp_path / "out.blend"


def full_args(samples, tmp_path, *extra):
    bvh, report, blend = outputs(tmp_path)
    return [samples[0], samples[1], "-o", bvh, "--report", report, "--save-blend", blend, *extra]


def assert_bad_input(result, tmp_path, message):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert lines and message in lines[-1], result.stderr
    assert "Traceback" not in result.stderr
    for path in outputs(tmp_path):
        assert not path.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary files left behind"


def test_blends_the_samples_into_a_bvh_a_report_and_a_blend_file(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path, "--recipe", "eq13", "--n", "4"), tmp_path)
    assert result.returncode == 0, result.stderr
    bvh, report_path, blend = outputs(tmp_path)
    report = json.loads(report_path.read_text())
    assert REPORT_KEYS <= report.keys()
    assert (report["K"], report["n"], report["recipe"], report["base"]) == (60, 4, "eq13", "b")
    assert len(report["eigenvalues"]) == 60
    assert report["sigma"] == pytest.approx(sum(report["eigenvalues"][:4]) / sum(report["eigenvalues"]))
    assert {"read", "import", "extract", "analyze", "bake", "write"} <= report["timings"].keys()
    written, base = read_bvh(bvh), read_bvh(samples[1])
    assert written.frame_count == base.frame_count == report["frame_count"]
    assert written.frame_time == pytest.approx(base.frame_time)
    # B's root path: the foot lock may only lower the root, by at most 5% of the leg's length.
    np.testing.assert_allclose(written.motion[:, [0, 2]], base.motion[:, [0, 2]], atol=1e-3)
    drop = base.motion[:, 1] - written.motion[:, 1]
    assert drop.min() > -1e-3 and drop.max() <= 0.05 * 91.0 + 1e-3  # the samples' legs: 91 cm
    assert _blend_contents(blend) == ({"walk_a", "walk_b", "walk_a+walk_b eq13 n=4"},
                                      {"walk_a", "walk_b", "walk_a+walk_b eq13 n=4"})
    for stage in ("read", "import", "extract", "analyze", "bake", "write"):
        assert f"] {stage}" in result.stderr  # progress, one line a stage


def test_the_blender_script_form_takes_its_arguments_after_the_double_dash(samples, tmp_path):
    bvh = tmp_path / "out.bvh"
    result = run_command([samples[0], samples[1], "-o", bvh, "--sigma", "0.8", "--no-foot-lock"], tmp_path,
                         as_blender_script=True)
    assert result.returncode == 0, result.stderr
    written, base = read_bvh(bvh), read_bvh(samples[1])
    assert written.frame_count == base.frame_count
    np.testing.assert_allclose(written.motion[:, :3], base.motion[:, :3], atol=1e-3)  # no lock: B's root exactly


def test_an_existing_output_is_refused_without_force(samples, tmp_path):
    bvh = tmp_path / "out.bvh"
    bvh.write_text("mine")
    result = run_command([samples[0], samples[1], "-o", bvh], tmp_path)
    assert result.returncode == 2
    assert "exists" in result.stderr and "--force" in result.stderr
    assert bvh.read_text() == "mine"


def test_force_replaces_outputs_and_leaves_no_blend1_backup(samples, tmp_path):
    for path in outputs(tmp_path):
        path.write_text("old")
    result = run_command(full_args(samples, tmp_path, "--force"), tmp_path)
    assert result.returncode == 0, result.stderr
    bvh, report, blend = outputs(tmp_path)
    assert read_bvh(bvh).frame_count > 0 and json.loads(report.read_text())["K"] == 60
    assert _blend_contents(blend)[0] >= {"walk_a", "walk_b"}
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["out.blend", "out.bvh", "report.json"]


def test_a_missing_input_file_is_bad_input(samples, tmp_path):
    result = run_command(full_args((samples[0], tmp_path / "nowhere.bvh"), tmp_path), tmp_path)
    assert_bad_input(result, tmp_path, "nowhere.bvh")


def test_a_malformed_bvh_is_bad_input_naming_file_and_line(samples, tmp_path):
    broken = tmp_path / "broken.bvh"
    broken.write_text(samples[1].read_text().replace("OFFSET", "OFSET", 3))
    result = run_command(full_args((samples[0], broken), tmp_path), tmp_path)
    assert_bad_input(result, tmp_path, "broken.bvh':")


def test_a_truncated_bvh_is_bad_input(samples, tmp_path):
    broken = tmp_path / "short.bvh"
    broken.write_text(samples[1].read_text()[:-500])
    result = run_command(full_args((samples[0], broken), tmp_path), tmp_path)
    assert_bad_input(result, tmp_path, "short.bvh")


def test_skeletons_that_differ_are_bad_input_naming_the_joint(samples, tmp_path):
    other = tmp_path / "other.bvh"
    other.write_text(samples[1].read_text().replace("RightHand", "RightPaw"))
    result = run_command(full_args((samples[0], other), tmp_path), tmp_path)
    assert_bad_input(result, tmp_path, "joint 'RightHand' is in A but not in B")


@pytest.mark.parametrize("n", ["61", "-1"])
def test_n_out_of_range_is_bad_input(samples, tmp_path, n):
    result = run_command(full_args(samples, tmp_path, "--n", n), tmp_path)
    assert_bad_input(result, tmp_path, "--n must be between 0 and K")


@pytest.mark.parametrize("sigma", ["0", "1.5", "-0.2"])
def test_sigma_outside_zero_one_is_bad_input(samples, tmp_path, sigma):
    result = run_command(full_args(samples, tmp_path, "--sigma", sigma), tmp_path)
    assert_bad_input(result, tmp_path, "--sigma must be in (0, 1]")


def test_a_bad_recipe_is_bad_input_pointing_at_the_character(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path, "--recipe", "A.top + B.rest / 2"), tmp_path)
    assert result.returncode == 2
    assert "column 16" in result.stderr and "Traceback" not in result.stderr


def test_an_output_folder_that_does_not_exist_is_refused_before_any_work(samples, tmp_path):
    result = run_command([samples[0], samples[1], "-o", tmp_path / "no" / "out.bvh"], tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "] import" not in result.stderr


def test_the_report_has_the_alignment_and_the_figures(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path), tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(outputs(tmp_path)[1].read_text())
    assert report["align"]["mode"] == "cycle" and report["align"]["facing"] is True
    assert report["align"]["cycles_a"] >= 3 and report["align"]["cycles_b"] >= 3
    figures = report["figures"]
    for key in ("geodesic_to_a_deg", "geodesic_to_b_deg", "contact_frames"):
        assert np.isfinite(figures[key])
    assert figures["contact_frames"] > 0
    assert set(figures["foot_skate"]) >= {"result_leg_lengths_per_s", "result_units_per_s", "raw_leg_lengths_per_s",
                                          "base_leg_lengths_per_s", "base_units_per_s"}
    assert "figures" in report["timings"]


def test_align_dtw_and_no_align_facing_reach_the_report(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path, "--align", "dtw", "--no-align-facing"), tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(outputs(tmp_path)[1].read_text())
    assert report["align"]["mode"] == "dtw" and report["align"]["facing"] is False


def test_a_clip_without_gait_cycles_falls_back_with_a_warning_not_a_failure(samples, tmp_path):
    text = samples[0].read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip().splitlines()
    standing = tmp_path / "standing.bvh"
    standing.write_text(head + "MOTION\n" + "\n".join(lines[:2] + [lines[2]] * (len(lines) - 2)) + "\n")
    result = run_command(full_args((standing, samples[1]), tmp_path), tmp_path)
    assert result.returncode == 0, result.stderr
    assert "warning: no whole gait cycle found in A" in result.stderr and "standing.bvh" in result.stderr
    assert json.loads(outputs(tmp_path)[1].read_text())["align"]["mode"] == "resample"


def test_clean_up_flags_and_the_preview_reach_the_outputs(samples, tmp_path):
    preview = tmp_path / "preview.svg"
    result = run_command(full_args(samples, tmp_path, "--smooth", "4", "--clamp", "0", "--preview", preview),
                         tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads(outputs(tmp_path)[1].read_text())
    cleanup = report["figures"]["cleanup"]
    assert cleanup["smooth_hz"] == 4.0 and cleanup["jerk_after"] < cleanup["jerk_before"]
    # With no widening, a blend that leaves the inputs' range anywhere has values held.
    assert cleanup["clamp_deg"] == 0.0 and cleanup["clamp_held"] > 0
    assert cleanup["foot_lock"] and cleanup["locked_frames"] > 0
    skate = report["figures"]["foot_skate"]
    assert skate["result_leg_lengths_per_s"] < skate["raw_leg_lengths_per_s"]
    import xml.etree.ElementTree as ElementTree

    root = ElementTree.fromstring(preview.read_text())
    assert root.tag.endswith("svg") and f"n = {report['n']}" in preview.read_text()
    assert report["outputs"]["preview"] == str(preview)


def test_no_foot_lock_keeps_the_base_root_path_exactly(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path, "--no-foot-lock"), tmp_path)
    assert result.returncode == 0, result.stderr
    written, base = read_bvh(outputs(tmp_path)[0]), read_bvh(samples[1])
    np.testing.assert_allclose(written.motion[:, :3], base.motion[:, :3], atol=1e-3)
    assert json.loads(outputs(tmp_path)[1].read_text())["figures"]["cleanup"]["foot_lock"] is False


@pytest.mark.parametrize("flag, value, message", [
    ("--smooth", "0", "--smooth must be a finite cut-off above 0 Hz"),
    ("--smooth", "45", "--smooth 45 Hz must be below half the base clip's frame rate"),
    ("--clamp", "-1", "--clamp must be a finite 0 degrees or more"),
    ("--clamp", "inf", "--clamp must be a finite 0 degrees or more"),
])
def test_bad_clean_up_settings_are_bad_input(samples, tmp_path, flag, value, message):
    result = run_command(full_args(samples, tmp_path, flag, value), tmp_path)
    assert_bad_input(result, tmp_path, message)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_dtw_band_that_is_no_positive_number_of_seconds_is_bad_input(samples, tmp_path, value):
    result = run_command(full_args(samples, tmp_path, "--align", "dtw", f"--dtw-band={value}"), tmp_path)
    assert_bad_input(result, tmp_path, "--dtw-band must be a finite number of seconds above 0")


def test_the_dtw_band_reaches_the_time_warp_and_the_report(samples, tmp_path):
    result = run_command(full_args(samples, tmp_path, "--align", "dtw", "--dtw-band", "0.3"), tmp_path)
    assert result.returncode == 0, result.stderr
    align = json.loads(outputs(tmp_path)[1].read_text())["align"]
    assert align["mode"] == "dtw" and align["dtw_band_seconds"] == 0.3


def test_an_existing_preview_is_refused_without_force(samples, tmp_path):
    preview = tmp_path / "preview.svg"
    preview.write_text("mine")
    result = run_command([samples[0], samples[1], "-o", tmp_path / "out.bvh", "--preview", preview], tmp_path)
    assert result.returncode == 2 and "exists" in result.stderr
    assert preview.read_text() == "mine" and not (tmp_path / "out.bvh").exists()


@pytest.mark.parametrize("where", ["/proc/pca_blend_report.json", ""])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(samples, tmp_path, where):
    result = run_command([samples[0], samples[1], "-o", tmp_path / "out.bvh", "--report", where], tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "] import" not in result.stderr and not (tmp_path / "out.bvh").exists()


def assert_only_own_lines(result):
    """Nothing on stdout; every stderr line is one of pca_blend's."""
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    foreign = [line for line in result.stderr.splitlines() if not line.startswith("pca_blend:")]
    assert not foreign, result.stderr


def test_a_batch_run_prints_only_its_own_lines(samples, tmp_path):
    # The importer prints "parsing bvh" and timings; saving the .blend prints "Info: Saved".
    assert_only_own_lines(run_command(full_args(samples, tmp_path), tmp_path))


@pytest.mark.mocap
def test_a_batch_run_on_real_clips_prints_only_its_own_lines(mocap, tmp_path):
    # CMU's zero-length thumb and wrist bones make the importer print "zero length node found".
    clips = (mocap / "131_01.bvh", mocap / "131_02.bvh")
    if not all(path.is_file() for path in clips):
        pytest.skip(f"{mocap} lacks 131_01.bvh and 131_02.bvh")
    assert_only_own_lines(run_command(full_args(clips, tmp_path), tmp_path))


TWO_ROTATION_CHANNELS = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 2 Zrotation Xrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 10 20
0 90 1 5 0 0 15 25
"""


def test_a_failing_importer_is_silenced_but_its_error_reaches_the_message(empty_blender, tmp_path, capfd):
    from pca_blend.blender import pipeline
    from pca_blend.core.errors import PcaBlendError

    path = tmp_path / "two.bvh"
    path.write_text(TWO_ROTATION_CHANNELS)
    clip = read_bvh(path)  # the strict reader takes it; read_checked would refuse it before Blender
    with pytest.raises(PcaBlendError) as caught:
        pipeline.import_bvh(empty_blender.context, str(path), clip)
    first_line = str(caught.value).splitlines()[0]
    assert first_line.startswith(f"'{path}': Blender's BVH importer failed: KeyError"), first_line
    assert "Traceback" not in str(caught.value)
    os.write(1, b"out after\n")
    os.write(2, b"err after\n")
    # Blender printed its traceback inside the silenced block; both descriptors work again after it.
    assert capfd.readouterr() == ("out after\n", "err after\n")
    assert not empty_blender.data.objects and not empty_blender.data.actions


def test_a_failed_save_names_the_output_and_blenders_reason(empty_blender, tmp_path, capfd):
    from pca_blend.blender import pipeline
    from pca_blend.core.errors import PcaBlendError

    target = tmp_path / "no" / "out.blend"
    with pytest.raises(PcaBlendError) as caught:
        pipeline.save_blend_copy(str(target), named="OUT.blend")
    message = str(caught.value)
    assert message.startswith("'OUT.blend': cannot save: Cannot open file") and str(target) in message, message
    assert capfd.readouterr() == ("", "")
    assert not target.parent.exists()


def test_silenced_output_is_restored_when_the_block_raises(capfd):
    from pca_blend.blender import pipeline

    print("before", flush=False)  # buffered: must come out before the block, not vanish
    with pytest.raises(ZeroDivisionError):
        with pipeline.blender_output_silenced():
            print("inside")
            os.write(2, b"inside\n")
            1 / 0
    print("after")
    assert capfd.readouterr() == ("before\nafter\n", "")
